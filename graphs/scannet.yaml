# The learning-free pipeline on a ScanNet scene exported by SensReader
# (color/, depth/, pose/, intrinsic/). Run:
#   core3d run graphs/scannet.yaml --input path/to/scene0011_00 --out out/
name: scannet
nodes:
  - id: frames
    operator: frame_source/scannet
    params:
      path: data/scannet/scene0011_00
      stride: 10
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
