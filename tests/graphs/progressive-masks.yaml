# Test graph: the progressive multi-granularity masks in the learning-free pipeline (no CLIP).
#   CORE3D_MODELS=tests/models core3d run tests/graphs/progressive-masks.yaml --set masks.points_per_side=6
name: progressive-masks
description: progressive masks -> back-projection -> merge -> map (tests)
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: examples/data/replica-office0-4f
  - id: masks
    operator: mask_generator/semantic_sam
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
