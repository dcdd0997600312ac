# The paper's pipeline (CORE-3D): progressive multi-granularity masks, DBSCAN split,
# five-crop context-aware CLIP on the refined masks, IoV merging, CLIP zero-shot labels.
#   frames -> progressive masks (tau_cer, tau_k over granularity levels coarse to fine)
#   -> back-projection + DBSCAN split -> frame + segments paired -> context-aware CLIP of each
#   refined mask (and w_s) -> IoV merging -> CLIP labels -> map files
# Models come from model folders (docs/models.md). With the model params empty, the mask
# generator takes the folder under $CORE3D_MODELS with a semantic_sam decoder (K levels), else
# the one with a SAM decoder (SAM's 3 multimask outputs as 3 levels); the CLIP nodes take the
# CLIP folder.
#   CORE3D_MODELS=tests/models core3d run graphs/core3d.yaml --out out/   (test models)
#   CORE3D_MODELS=~/models core3d run graphs/core3d.yaml --out out/       (your exports)
# Ablations (each differs from this file only in the node it swaps):
#   graphs/ablation-sam.yaml, graphs/ablation-ovseg.yaml, graphs/ablation-single-granularity.yaml
name: core3d
description: Replica frames to a labelled 3D object map, the paper's full pipeline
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
      levels: [0, 1, 2]
      certainty_threshold: 0.88
      overlap_thresholds: [0.3, 0.5, 0.7]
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
