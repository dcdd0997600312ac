# A graph that runs until interrupted (for the Ctrl-C test).
nodes:
  - id: source
    operator: frame_source/blank
    params:
      count: 1000000000
      width: 64
      height: 48
  - id: relay
    operator: util/relay_frames
    inputs:
      frames: source/frames
  - id: sink
    operator: util/discard_frames
    inputs:
      frames: relay/frames
