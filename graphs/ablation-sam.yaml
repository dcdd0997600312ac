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
    inputs:
      segments: embed/segments

  - id: label
    operator: labeler/clip
    params:
      model: ""
    inputs:
      map: merge/map

  - id: write
    operator: map_writer/files
    inputs:
      map: label/map
