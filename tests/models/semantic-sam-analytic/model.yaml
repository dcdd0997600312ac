# Analytic Semantic-SAM-contract test models, written by tools/make_sam_analytic.py (do not edit by hand).
format: 1
name: semantic-sam-analytic
description: analytic six-level granularity decoder with Semantic-SAM's contract and closed-form masks, for tests only
files:
  - path: encoder.onnx
    sha256: 36535663751c360a5b5dac366dfcbefdcbc30452a777d1355279928b8f5f2bc8
  - path: decoder.onnx
    sha256: 3c58a59b45f057d9ca2f52148aed4d29a06579fc75516af21c6777aec3f9b32b
networks:
  - task: semantic_sam_encoder
    file: encoder.onnx
    inputs:
      - {name: images, dtype: float32, shape: [1, 3, 32, 64]}
    outputs:
      - {name: mask_features, dtype: float32, shape: [1, 3, 8, 16]}
      - {name: pooled, dtype: float32, shape: [1, 3, 1, 1]}
    resolution: [32, 64]
    extra:
      preprocess: {resize: short_side, short_side: 32, interpolation: bicubic, size_divisibility: 32, pixel_mean: [123.675, 116.28, 103.53], pixel_std: [58.395, 57.12, 57.375]}
  - task: semantic_sam
    file: decoder.onnx
    inputs:
      - {name: mask_features, dtype: float32, shape: [1, 3, 8, 16]}
      - {name: pooled, dtype: float32, shape: [1, 3, 1, 1]}
      - {name: points, dtype: float32, shape: [B, 4]}
    outputs:
      - {name: masks, dtype: float32, shape: [B, 6, 32, 64]}
      - {name: iou_predictions, dtype: float32, shape: [B, 6]}
    extra:
      # Output channel of each granularity level, level 1 (coarsest) first.
      level_channels: [3, 2, 0, 4, 1, 5]
      upscale: {mode: bilinear, align_corners: false, to: [32, 64]}
