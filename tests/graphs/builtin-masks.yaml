# tests/graphs/python-masks.yaml with core3d's built-in depth-band generator, in one process.
name: builtin-masks
channel_capacity: 4
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: examples/data/replica-office0-4f

  - id: masks
    operator: mask_generator/depth_bands
    inputs:
      frames: frames/frames
    params: {band_m: 0.4, near_m: 0.1, far_m: 8.0, min_area: 400}

  - id: segments
    operator: back_projector/dbscan
    inputs:
      masks: masks/masks
    replicas: 2

  - id: merge
    operator: merger/iov
    inputs:
      segments: segments/segments

  - id: write
    operator: map_writer/files
    inputs:
      map: merge/map
