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
