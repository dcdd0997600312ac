nodes:
  - id: a
    operator: util/relay_frames
    inputs:
      frames: b/frames
  - id: b
    operator: util/relay_frames
    inputs:
      frames: a/frames
