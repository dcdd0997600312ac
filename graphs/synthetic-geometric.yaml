# The learning-free pipeline on a synthetic recording, labelled from ground truth: measures the
# geometric mask generator against the oracle masks of synthetic-oracle.yaml.
# Run:  core3d run graphs/synthetic-geometric.yaml --input DIR --out OUT
name: synthetic-geometric
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: out/synth
  - id: masks
    operator: mask_generator/geometric
    inputs:
      frames: frames/frames
    replicas: 2
  - id: segments
    operator: back_projector/dbscan
    inputs:
      masks: masks/masks
    replicas: 2
  - id: merge
    operator: merger/iov
    inputs:
      segments: segments/segments
  - id: label
    operator: labeler/oracle
    inputs:
      map: merge/map
  - id: write
    operator: map_writer/files
    inputs:
      map: label/map
  - id: scene
    operator: map_writer/scene
    inputs:
      frames: frames/frames
