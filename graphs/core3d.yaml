# The paper's pipeline (CORE-3D): progressive multi-granularity masks, DBSCAN split,
# five-crop context-aware CLIP on the refined masks, IoV merging, CLIP zero-shot labels.
#   frames -> progressive masks (Semantic-SAM's six granularity levels, 1 = coarsest; tau_cer,
#   and tau_k per level: the paper gives no values, these are core3d's, docs/ablations.md)
#   -> back-projection + DBSCAN split -> frame + segments paired -> context-aware CLIP of each
#   refined mask (and w_s) -> IoV merging -> CLIP labels -> map files, and scene.ply for
#   `core3d eval semseg` (ConceptGraphs' protocol)
# Exactly the paper (docs/paper.md holds every value with its section, and a test holds this
# file to it): the merger's and back-projector's refinements of core3d are off here and on in
# graphs/core3d-plus.yaml; labels prompt Replica's classes (a scene's own list: `core3d eval
# classes --gt DIR --out FILE`, then --set label.classes=FILE) as "a photo of <class>.".
# Models come from model folders (docs/models.md). With the model params empty, the mask
# generator takes the folder under $CORE3D_MODELS with Semantic-SAM's networks
# (tools/export_semantic_sam.py; semantic_sam_encoder + semantic_sam); the CLIP nodes take the
# CLIP folder. SAM's three multimask outputs can stand in for levels 1-3 only when asked for:
#   --set masks.levels_from=sam_multimask --set 'masks.levels=[1, 2, 3]' \
#   --set 'masks.overlap_thresholds=[0.3, 0.5, 0.7]'
#   CORE3D_MODELS=tests/models core3d run graphs/core3d.yaml --out out/   (test models)
#   CORE3D_MODELS=~/models core3d run graphs/core3d.yaml --out out/       (your exports)
# Ablations (each differs from this file only in the node it swaps; ablation-ovseg also in the
# labeler's model and templates, OvSeg's own text tower):
#   graphs/ablation-sam.yaml, graphs/ablation-ovseg.yaml, graphs/ablation-single-granularity.yaml,
#   graphs/ablation-neighbor-coverage.yaml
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
