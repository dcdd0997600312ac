# Tiny OvSeg-contract test models, written by tools/make_test_models.py (do not edit by hand).
format: 1
name: ovseg-tiny
description: fixed-seed random weights with OvSeg's mask-adapted CLIP contract, for tests only
files:
  - path: image.onnx
    sha256: 7ebe0efcaf1b0025625309653970c80a4a083bbc28ee1a10598dee1bb169e2a9
  - path: text.onnx
    sha256: 8748102ac54b0d522fa8be0f7d22ff48e70b779e2e7468ffa1c191279bad6355
networks:
  - task: clip_masked_image
    file: image.onnx
    inputs:
      - {name: pixel_values_in, dtype: float32, shape: [N, 3, 32, 32]}
      - {name: mask, dtype: float32, shape: [N, 1, 32, 32]}
    outputs:
      - {name: image_embeds, dtype: float32, shape: [N, 16]}
    resolution: [32, 32]
    mean: [0.48145466, 0.4578275, 0.40821073]
    std: [0.26862954, 0.26130258, 0.27577711]
    embedding_dim: 16
    extra:
      mask_fill: [122.77093505859375, 116.74600982666016, 104.09373474121094]
      crop_expand_ratio: 1.0
      resize: {mode: bicubic, cubic_a: -0.75, align_corners: false, antialias: false}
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
