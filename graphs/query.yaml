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
    # The paper's LLM/VLM mode (docs/queries.md): parser: llm, selector: llm, verify: true,
    # orientation: vlm, with `llm` (or `parse_llm` and `select_llm`, the paper's two LLMs) and
    # `vlm` set to OpenAI-compatible endpoints, e.g.
    #   parse_llm: {base_url: "http://127.0.0.1:8080/v1", model: gpt-5-mini}
    #   select_llm: {base_url: "http://127.0.0.1:8081/v1", model: o4-mini}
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
