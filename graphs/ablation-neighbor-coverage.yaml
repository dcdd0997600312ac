# Ablation (the paper's table "Extension mechanism impact", row "neighbor coverage"): the
# large and huge context crops of each mask scaled by the smallest ratio that covers its
# neighbouring masks (large) and also their neighbours (huge), instead of the mask-size ratios
# 2.5 and 4 of graphs/core3d.yaml (the row "mask size"). Neighbours: the other refined masks of
# the same frame whose pixels come within neighbor_dilation pixels; a mask without neighbours
# keeps the mask-size ratios. Differs from graphs/core3d.yaml only in the `embed` node's params.
#   CORE3D_MODELS=tests/models core3d run graphs/ablation-neighbor-coverage.yaml --out out/
name: ablation-neighbor-coverage
description: the paper's pipeline with the large and huge crops sized by neighbour coverage (ablation)
channel_capacity: 4
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: examples/data/replica-office0-4f

  - id: masks
    operator: mask_generator/semantic_sam
    params:
      model: ""
      levels_from: semantic_sam
      levels: [1, 2, 3, 4, 5, 6]
      certainty_threshold: 0.88
      overlap_thresholds: [0.3, 0.3, 0.4, 0.5, 0.6, 0.7]
    inputs:
      frames: frames/frames

  - id: segments
    operator: back_projector/dbscan
    params:
      require_occluder: false # the occluder guard: core3d's, not the paper's (core3d-plus.yaml)
    inputs:
      masks: masks/masks

  - id: pair
    operator: pair/frame_segments
    inputs:
      frames: frames/frames
      segments: segments/segments

  - id: embed
    operator: crop_embedder/context_clip
    params:
      model: ""
      extension: neighbor_coverage
      neighbor_dilation: 2
    inputs:
      framed: pair/framed

  - id: merge
    operator: merger/iov
    params:
      # The symmetric-balanced IoV criterion alone: core3d's refinements are off (core3d-plus.yaml)
      absorb_ratio: 1.0
      sibling_ratio: 0.0
      retire_covered: 0.0
    inputs:
      segments: embed/segments

  - id: label
    operator: labeler/clip
    params:
      model: ""
      # Replica's classes (a scene's own list, as the paper prompts: `core3d eval classes` writes
      # it, --set label.classes=FILE), prompted as the paper's appendix does; w_s follows
      classes: graphs/classes/replica.txt
      template: "a photo of {}."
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
