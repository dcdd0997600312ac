# Analytic SAM-contract test models, written by tools/make_sam_analytic.py (do not edit by hand).
format: 1
name: semantic-sam-analytic
description: analytic K = 3 granularity decoder (coarse to fine outputs) with closed-form masks, for tests only
files:
  - path: encoder.onnx
    sha256: d97c1c0fd3f21927586f8a191caa4d1d2560e6537e703e103e6656b8acf02a4f
  - path: decoder.onnx
    sha256: b99666a28d1ce30e9b471ada6613671ab2e7c11c6808779dcd75ae496f9945bf
networks:
  - task: sam_encoder
    file: encoder.onnx
    inputs:
      - {name: images, dtype: float32, shape: [1, 3, 64, 64]}
    outputs:
      - {name: image_embeddings, dtype: float32, shape: [1, 3, 16, 16]}
    resolution: [64, 64]
    mean: [0.485, 0.456, 0.406]
    std: [0.229, 0.224, 0.225]
  - task: semantic_sam
    file: decoder.onnx
    inputs:
      - {name: image_embeddings, dtype: float32, shape: [1, 3, 16, 16]}
      - {name: point_coords, dtype: float32, shape: [B, N, 2]}
      - {name: point_labels, dtype: float32, shape: [B, N]}
      - {name: mask_input, dtype: float32, shape: [1, 1, 64, 64]}
      - {name: has_mask_input, dtype: float32, shape: [1]}
      - {name: orig_im_size, dtype: float32, shape: [2]}
    outputs:
      - {name: masks, dtype: float32, shape: [B, 3, H, W]}
      - {name: iou_predictions, dtype: float32, shape: [B, 3]}
    extra:
      # Output channel of each granularity level, coarsest first.
      level_channels: [0, 1, 2]
