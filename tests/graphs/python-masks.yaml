# A Python operator in the geometric pipeline: the depth-band masks come from
# python/examples/depth_bands.py on machine `python`; everything else runs in core3d on `host`.
# tests/it/distributed_python.rs checks the map against tests/graphs/builtin-masks.yaml (the same
# graph with core3d's built-in mask_generator/depth_bands, in one process).
name: python-masks
channel_capacity: 4
machines: [host, python]
nodes:
  - id: frames
    operator: frame_source/replica
    machine: host
    params:
      path: examples/data/replica-office0-4f

  - id: masks
    operator: external/process
    machine: python
    inputs:
      frames: frames/frames
    params:
      inputs: {frames: core3d.Frame}
      outputs: {masks: core3d.MaskSet}
      config: {band_m: 0.4, near_m: 0.1, far_m: 8.0, min_area: 400}

  - id: segments
    operator: back_projector/dbscan
    machine: host
    inputs:
      masks: masks/masks
    replicas: 2

  - id: merge
    operator: merger/iov
    machine: host
    inputs:
      segments: segments/segments

  - id: write
    operator: map_writer/files
    machine: host
    inputs:
      map: merge/map
