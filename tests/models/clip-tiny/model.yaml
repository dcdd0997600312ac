# Tiny CLIP-contract test models, written by tools/make_test_models.py (do not edit by hand).
format: 1
name: clip-tiny
description: fixed-seed random weights with the CLIP contract, for tests only
files:
  - path: image.onnx
    sha256: e56911cb26ceb03ac0577ab6dba5d73a89ce61aad287f0cc3713ea6c4c93051d
  - path: text.onnx
    sha256: 74e1ae8335095727933e5b0a7413d8569604fe8a9229e83dc5e7958ddb037ff6
networks:
  - task: clip_image
    file: image.onnx
    inputs:
      - {name: pixel_values, dtype: float32, shape: [N, 3, 32, 32]}
    outputs:
      - {name: image_embeds, dtype: float32, shape: [N, 16]}
    resolution: [32, 32]
    mean: [0.48145466, 0.4578275, 0.40821073]
    std: [0.26862954, 0.26130258, 0.27577711]
    embedding_dim: 16
  - task: clip_text
    file: text.onnx
    inputs:
      - {name: input_ids, dtype: int64, shape: [N, 77]}
    outputs:
      - {name: text_embeds, dtype: float32, shape: [N, 16]}
    embedding_dim: 16
    tokenizer:
      kind: clip_bpe
      context_length: 77
