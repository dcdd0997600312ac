# Ablation (the paper's table "Granularity-based mask generation impact", row SAM): vanilla SAM
# automatic masks instead of the progressive multi-granularity generator. Differs from
# graphs/core3d.yaml only in the `masks` node. Needs a SAM folder (sam_encoder + sam_decoder).
#   CORE3D_MODELS=tests/models core3d run graphs/ablation-sam.yaml --out out/
name: ablation-sam
description: the paper's pipeline with SAM automatic masks (ablation)
channel_capacity: 4
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: examples/data/replica-office0-4f

  - id: masks
    operator: mask_generator/sam
    params:
      model: ""
      points_per_side: 32
      pred_iou_thresh: 0.88
      stability_score_thresh: 0.95
      box_nms_thresh: 0.7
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
