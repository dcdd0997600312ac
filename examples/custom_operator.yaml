# A graph that uses `example/depth_histogram`, an operator defined in
# examples/custom_operator.rs rather than in the operators crate.
# Run: cargo run --example custom_operator
name: custom-operator
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: examples/data/replica-office0-4f
  - id: histogram
    operator: example/depth_histogram
    params:
      bin_m: 0.5
      max_m: 4.0
    inputs:
      frames: frames/frames
    replicas: 2
