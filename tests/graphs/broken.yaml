name: broken
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: somewhere
      strid: 2
  - id: masks
    operator: mask_generator/geometric
    params:
      k: -1
    inputs:
      frames: frames/frames
  - id: masks
    operator: mask_generator/nope
  - id: lift
    operator: back_projector/dbscan
    inputs:
      masks: frames/frames
  - id: merge
    operator: merger/iov
    replicas: 3
    inputs:
      segments: ghost/segments
  - id: write
    operator: map_writer/files
    inputs:
      mapp: merge/map
