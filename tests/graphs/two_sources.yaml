nodes:
  - id: left
    operator: frame_source/replica
    params:
      path: a
  - id: right
    operator: frame_source/replica
    params:
      path: b
  - id: sink
    operator: util/discard_frames
    inputs:
      frames: left/frames
  - id: sink2
    operator: util/discard_frames
    inputs:
      frames: right/frames
