# The paper's pipeline (graphs/core3d.yaml) with core3d's refinements, which the paper does not
# have, turned on: containment absorption, occlusion siblings with their occluder guard, and the
# retirement of covered segments (docs/paper.md says what each does and what each buys on the
# synthetic graphs). Everything else is core3d.yaml's, held equal by tests/it/paper_graphs.rs.
#   CORE3D_MODELS=~/models core3d run graphs/core3d-plus.yaml --out out/
name: core3d-plus
description: the paper's pipeline with core3d's refinements on (docs/paper.md)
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
      require_occluder: true # the occluder guard of the sibling rule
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
      # core3d's refinements on top of the symmetric-balanced IoV criterion
      absorb_ratio: 0.8
      sibling_ratio: 0.5
      retire_covered: 0.9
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
