# Ablation (the paper's table "Context-aware CLIP embedding impact", row OvSeg): one masked
# crop per mask (OvSeg-style) instead of the five-crop context-aware CLIP embedding. Differs
# from graphs/core3d.yaml only in the `embed` node. For OvSeg's own mask-adapted CLIP, point
# its `model` at an OvSeg export (docs/models.md).
name: ablation-ovseg
description: the paper's pipeline with the OvSeg-style masked-crop embedder (ablation)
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
    inputs:
      masks: masks/masks

  - id: pair
    operator: pair/frame_segments
    inputs:
      frames: frames/frames
      segments: segments/segments

  - id: embed
    operator: crop_embedder/mask_clip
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
