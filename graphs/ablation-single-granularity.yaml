# Ablation (the paper's table "Granularity-based mask generation impact", rows "Semantic-SAM
# (Granularity Level = k)"): one of Semantic-SAM's six granularity levels instead of the
# progressive refinement. Differs from graphs/core3d.yaml only in the `masks` node's params.
# Level 4 by default; the paper's three rows:
#   core3d run graphs/ablation-single-granularity.yaml --set 'masks.levels=[2]' --out out-l2/
#   core3d run graphs/ablation-single-granularity.yaml --set 'masks.levels=[4]' --out out-l4/
#   core3d run graphs/ablation-single-granularity.yaml --set 'masks.levels=[6]' --out out-l6/
name: ablation-single-granularity
description: the paper's pipeline with a single granularity level (ablation)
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
      levels: [4]
      certainty_threshold: 0.88
      overlap_thresholds: [1.0]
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
