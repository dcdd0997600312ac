# The geometric pipeline with the back-projector's workers on two machines: one on `sensor`,
# one on `mapper`. The masks are dealt round-robin to the two workers and gathered back in
# order on `mapper`, so the map is byte-identical to a single-process run (where the same node
# runs as 2 in-process replicas).
#   core3d run graphs/distributed-replicas.yaml --machine mapper --listen tcp/127.0.0.1:7447 --out out/
#   core3d run graphs/distributed-replicas.yaml --machine sensor --connect tcp/127.0.0.1:7447
# See docs/distributed.md.
name: distributed-replicas
description: Replica frames to a 3D object map, back-projection workers on two machines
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

  - id: segments
    operator: back_projector/dbscan
    inputs:
      masks: masks/masks
    replicas: {sensor: 1, mapper: 1}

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
