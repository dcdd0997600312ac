# ablation of clip-geometric: one zero-filled masked crop through a plain CLIP (crop_embedder/mask_clip,
# encoder: clip) instead of the five context crops; OvSeg's own encoder is graphs/ablation-ovseg.yaml.
#   frames -> geometric masks -> back-projection + DBSCAN split -> frame + segments paired
#   -> CLIP embedding of each refined mask (and w_s) -> IoV merging -> CLIP labels -> map files
# Models come from model folders (see docs/models.md); with the model params empty, the one
# CLIP folder under $CORE3D_MODELS is used:
#   CORE3D_MODELS=tests/models core3d run graphs/clip-geometric-maskcrop.yaml --out out/     (tiny test models)
#   CORE3D_MODELS=~/models core3d run graphs/clip-geometric-maskcrop.yaml --out out/         (your exports)
name: clip-geometric-maskcrop
description: Replica frames to a labelled 3D object map with CLIP
channel_capacity: 4
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: examples/data/replica-office0-4f

  - id: masks
    operator: mask_generator/geometric
    inputs:
      frames: frames/frames
    replicas: 2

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
