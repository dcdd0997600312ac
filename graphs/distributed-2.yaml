# The geometric pipeline over two machines: frames and masks on `sensor`, back-projection,
# merging and writing on `mapper`. Same nodes, same params as graphs/geometric.yaml, so the
# map is byte-identical to a single-process run.
# One process (as geometric.yaml):  core3d run graphs/distributed-2.yaml --out out/
# Two processes on one host:
#   core3d run graphs/distributed-2.yaml --machine mapper --listen tcp/127.0.0.1:7447 --out out/
#   core3d run graphs/distributed-2.yaml --machine sensor --connect tcp/127.0.0.1:7447
# See docs/distributed.md for other hosts, key expressions and flow control.
name: distributed-2
description: Replica frames to a 3D object map, split over a sensor machine and a mapper machine
channel_capacity: 4
machines: [sensor, mapper]
nodes:
  - id: frames
    operator: frame_source/replica
    machine: sensor
    params:
      path: examples/data/replica-office0-4f

  - id: masks
    operator: mask_generator/geometric
    machine: sensor
    inputs:
      frames: frames/frames
    replicas: 2

  - id: segments
    operator: back_projector/dbscan
    machine: mapper
    inputs:
      masks: masks/masks
    replicas: 2

  - id: merge
    operator: merger/iov
    machine: mapper
    inputs:
      segments: segments/segments

  - id: write
    operator: map_writer/files
    machine: mapper
    inputs:
      map: merge/map
