# The 3D stages alone, on a synthetic recording (core3d synth): ground-truth instance masks
# and ground-truth labels, so that any error comes from back-projection or merging.
# Run:  core3d synth --out DIR && core3d run graphs/synthetic-oracle.yaml --input DIR --out OUT
#       core3d eval instances --map OUT --gt DIR && core3d eval semseg --map OUT --gt DIR
name: synthetic-oracle
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: out/synth
  - id: masks
    operator: mask_generator/oracle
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
