# The learning-free CORE-3D pipeline: no model weights needed.
#   frames -> geometric masks -> back-projection + DBSCAN split -> IoV merging -> map files
# Run:  core3d run graphs/geometric.yaml --out out/
# Other Replica-layout recordings:  core3d run graphs/geometric.yaml --input DIR --out out/
name: geometric
description: Replica frames to a 3D object map with the learning-free mask generator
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
    replicas: 2

  - id: merge
    operator: merger/iov
    inputs:
      segments: segments/segments

  - id: write
    operator: map_writer/files
    inputs:
      map: merge/map
  - id: scene
    operator: map_writer/scene
    inputs:
      frames: frames/frames
