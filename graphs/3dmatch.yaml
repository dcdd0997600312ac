# The learning-free pipeline on a 3DMatch / 7-Scenes recording (seq-XX folders).
# Run:  core3d run graphs/3dmatch.yaml --input DIR --out out/
name: 3dmatch
nodes:
  - id: frames
    operator: frame_source/3dmatch
    params:
      path: tests/data/3dmatch-5f
  - id: masks
    operator: mask_generator/geometric
    inputs:
      frames: frames/frames
  - id: segments
    operator: back_projector/dbscan
    inputs:
      masks: masks/masks
  - id: merge
    operator: merger/iov
    inputs:
      segments: segments/segments
  - id: write
    operator: map_writer/files
    inputs:
      map: merge/map
  - id: scene
    operator: map_writer/scene
    inputs:
      frames: frames/frames
