# Ablation (the paper's table "Context-aware CLIP embedding impact", row OvSeg): OvSeg's
# mask-adapted CLIP on one crop per mask, with the mask as the encoder's second input (mask
# prompt tuning) and OvSeg's own crop preprocessing, instead of the five-crop context-aware
# CLIP embedding. Differs from graphs/core3d.yaml in the `embed` node and in the `label` node's
# model: OvSeg's image embeddings live in OvSeg's text space, so the labels (and w_s) use the
# text tower of the same folder, with OvSeg's ensemble of 14 prompt templates. Export it as
# $CORE3D_MODELS/ovseg:
#   python tools/export_ovseg.py --checkpoint ovseg_swinbase_vitL14_ft_mpt.pth --out ~/models/ovseg
#   CORE3D_MODELS=~/models core3d run graphs/ablation-ovseg.yaml --out out-ovseg/
# (tests/models/ovseg is a tiny stand-in with the same contract, for the tests.)
name: ablation-ovseg
description: the paper's pipeline with OvSeg's mask-adapted CLIP embedder (ablation)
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
    operator: crop_embedder/mask_clip
    params:
      model: ovseg
      encoder: ovseg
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
      model: ovseg
      # Replica's classes (a scene's own: `core3d eval classes`), prompted with OvSeg's 14 ViLD templates
      # (open_vocab_seg/modeling/clip_adapter/text_template.py); the embedder's w_s follows
      classes: graphs/classes/replica.txt
      templates:
        - "a photo of a {}."
        - "This is a photo of a {}"
        - "There is a {} in the scene"
        - "There is the {} in the scene"
        - "a photo of a {} in the scene"
        - "a photo of a small {}."
        - "a photo of a medium {}."
        - "a photo of a large {}."
        - "This is a photo of a small {}."
        - "This is a photo of a medium {}."
        - "This is a photo of a large {}."
        - "There is a small {} in the scene."
        - "There is a medium {} in the scene."
        - "There is a large {} in the scene."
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
