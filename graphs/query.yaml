# Map the bundled Replica frames and answer the queries in examples/queries.txt over the map.
# Run:  core3d run graphs/query.yaml --out out/     (answers in out/answers.jsonl)
name: query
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
  - id: queries
    operator: query_source/file
    params:
      path: examples/queries.txt
  - id: resolve
    operator: query_resolver/core3d
    params:
      parser: deterministic
      selector: geometric
    inputs:
      map: merge/map
      queries: queries/queries
  - id: answers
    operator: answer_writer/jsonl
    inputs:
      answers: resolve/answers
