# The paper's pipeline with Semantic-SAM run in PyTorch by its own automatic generator, as a
# Python node (python/examples/semantic_sam.py) on machine `python`: it sends the candidate
# masks of each of the six granularity levels (level = Semantic-SAM's level number, score =
# predicted IoU), and core3d's mask_generator/progressive_filter keeps them level by level with
# the same tau_cer and tau_k as graphs/core3d.yaml. Everything else runs in core3d on `mapper`.
#   core3d run graphs/core3d-semantic-sam-python.yaml --machine mapper --listen tcp/127.0.0.1:7447 --out out/
#   python python/examples/semantic_sam.py --graph graphs/core3d-semantic-sam-python.yaml \
#       --node candidates --connect tcp/127.0.0.1:7447
# Needs Semantic-SAM and its detectron2 fork installed from their repositories (docs/models.md,
# "Exporting Semantic-SAM"; python/README.md has a recorded run) and CLIP for core3d.
name: core3d-semantic-sam-python
description: the paper's pipeline with Semantic-SAM's own PyTorch generator as a Python node
channel_capacity: 4
machines: [mapper, python]
nodes:
  - id: frames
    operator: frame_source/replica
    machine: mapper
    params:
      path: examples/data/replica-office0-4f

  - id: candidates
    operator: external/process
    machine: python
    inputs:
      frames: frames/frames
    params:
      inputs: {frames: core3d.Frame}
      outputs: {candidates: core3d.MaskSet}
      config:
        checkpoint: ""              # your Semantic-SAM .pth; empty = random weights (seed 0)
        model_type: T
        levels: [1, 2, 3, 4, 5, 6]
        points_per_side: 32
        pred_iou_thresh: 0.88
        stability_score_thresh: 0.92
        semantic_sam_root: ""       # your Semantic-SAM checkout (or $CORE3D_SEMANTIC_SAM_ROOT)

  - id: masks
    operator: mask_generator/progressive_filter
    machine: mapper
    inputs:
      candidates: candidates/candidates
    params:
      levels: [1, 2, 3, 4, 5, 6]
      certainty_threshold: 0.88
      overlap_thresholds: [0.3, 0.3, 0.4, 0.5, 0.6, 0.7]

  - id: segments
    operator: back_projector/dbscan
    machine: mapper
    params:
      require_occluder: false # the occluder guard: core3d's, not the paper's (core3d-plus.yaml)
    inputs:
      masks: masks/masks

  - id: pair
    operator: pair/frame_segments
    machine: mapper
    inputs:
      frames: frames/frames
      segments: segments/segments

  - id: embed
    operator: crop_embedder/context_clip
    machine: mapper
    params:
      model: ""
    inputs:
      framed: pair/framed

  - id: merge
    operator: merger/iov
    machine: mapper
    params:
      # The symmetric-balanced IoV criterion alone: core3d's refinements are off (core3d-plus.yaml)
      absorb_ratio: 1.0
      sibling_ratio: 0.0
      retire_covered: 0.0
    inputs:
      segments: embed/segments

  - id: label
    operator: labeler/clip
    machine: mapper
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
    machine: mapper
    inputs:
      map: label/map

  - id: scene
    operator: map_writer/scene
    machine: mapper
    inputs:
      frames: frames/frames
