#!/usr/bin/env python3
"""Writes the tiny test models core3d's model tests run: real ONNX graphs with the real CLIP
contract (image [N,3,H,W] float32 -> [N,D], text [N,77] int64 -> [N,D]) and small fixed-seed
weights, so their outputs are genuine computations that onnxruntime-python can reproduce.
`ovseg/` has OvSeg's contract (tools/export_ovseg.py): the image network (task
clip_masked_image) also takes the crop's mask [N,1,H,W] and, like OvSeg's mask prompts,
replaces the pixels outside it by a learned colour before the same tiny network; its text
network is the same tiny text network with weights of its own.

Needs only the Python `onnx` package and numpy (scripts/setup puts both in .venv):
    .venv/bin/python tools/make_test_models.py            # writes tests/models/clip-tiny/ and ovseg/
    .venv/bin/python tools/make_test_models.py --out DIR  # elsewhere

The output is byte-for-byte deterministic: regenerate and `git diff` shows nothing.
"""
import argparse
import hashlib
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OPSET = 17
RESOLUTION = 32
EMBED_DIM = 16
CONTEXT = 77
TEXT_VOCAB = 997  # token ids are folded into this many rows (ids mod 997)
CLIP_MEAN = [0.48145466, 0.4578275, 0.40821073]
CLIP_STD = [0.26862954, 0.26130258, 0.27577711]


def image_encoder(rng):
    """pixel_values [N,3,32,32] -> 4x4 average pooling -> [N,192] -> tanh(x W1 + b1) W2 -> [N,16]."""
    pooled = 3 * (RESOLUTION // 4) ** 2
    w1 = (rng.standard_normal((pooled, 32)) / np.sqrt(pooled)).astype(np.float32)
    b1 = (rng.standard_normal(32) * 0.1).astype(np.float32)
    w2 = (rng.standard_normal((32, EMBED_DIM)) / np.sqrt(32)).astype(np.float32)
    nodes = [
        helper.make_node("AveragePool", ["pixel_values"], ["pooled"], kernel_shape=[4, 4], strides=[4, 4]),
        helper.make_node("Flatten", ["pooled"], ["flat"], axis=1),
        helper.make_node("MatMul", ["flat", "w1"], ["hidden_pre"]),
        helper.make_node("Add", ["hidden_pre", "b1"], ["hidden_biased"]),
        helper.make_node("Tanh", ["hidden_biased"], ["hidden"]),
        helper.make_node("MatMul", ["hidden", "w2"], ["image_embeds"]),
    ]
    graph = helper.make_graph(
        nodes,
        "clip_tiny_image",
        [helper.make_tensor_value_info("pixel_values", TensorProto.FLOAT, ["N", 3, RESOLUTION, RESOLUTION])],
        [helper.make_tensor_value_info("image_embeds", TensorProto.FLOAT, ["N", EMBED_DIM])],
        [numpy_helper.from_array(w1, "w1"), numpy_helper.from_array(b1, "b1"), numpy_helper.from_array(w2, "w2")],
    )
    return graph


def masked_image_encoder(rng):
    """pixel_values [N,3,32,32], mask [N,1,32,32] -> pixels outside the mask replaced by a
    prompt colour -> clip-tiny's image network (fresh weights)."""
    prompt = (rng.standard_normal((1, 3, 1, 1)) * 0.5).astype(np.float32)
    inner = image_encoder(rng)
    nodes = [
        helper.make_node("Mul", ["pixel_values_in", "mask"], ["kept"]),
        helper.make_node("Sub", ["one", "mask"], ["outside"]),
        helper.make_node("Mul", ["outside", "prompt"], ["prompted"]),
        helper.make_node("Add", ["kept", "prompted"], ["pixel_values"]),
    ] + list(inner.node)
    return helper.make_graph(
        nodes,
        "ovseg_tiny_image",
        [
            helper.make_tensor_value_info("pixel_values_in", TensorProto.FLOAT, ["N", 3, RESOLUTION, RESOLUTION]),
            helper.make_tensor_value_info("mask", TensorProto.FLOAT, ["N", 1, RESOLUTION, RESOLUTION]),
        ],
        list(inner.output),
        [numpy_helper.from_array(prompt, "prompt"), numpy_helper.from_array(np.array(1.0, np.float32), "one")]
        + list(inner.initializer),
    )


def text_encoder(rng):
    """input_ids [N,77] -> row (id mod 997) of a table -> mean over non-padding tokens -> x W -> [N,16]."""
    table = rng.standard_normal((TEXT_VOCAB, EMBED_DIM)).astype(np.float32)
    w = (rng.standard_normal((EMBED_DIM, EMBED_DIM)) / np.sqrt(EMBED_DIM)).astype(np.float32)
    nodes = [
        helper.make_node("Mod", ["input_ids", "vocab"], ["rows"]),
        helper.make_node("Gather", ["table", "rows"], ["tokens"], axis=0),
        helper.make_node("Equal", ["input_ids", "zero"], ["is_pad"]),
        helper.make_node("Not", ["is_pad"], ["is_token"]),
        helper.make_node("Cast", ["is_token"], ["weight"], to=TensorProto.FLOAT),
        helper.make_node("Unsqueeze", ["weight", "last_axis"], ["weight3"]),
        helper.make_node("Mul", ["tokens", "weight3"], ["weighted"]),
        helper.make_node("ReduceSum", ["weighted", "token_axis"], ["summed"], keepdims=0),
        helper.make_node("ReduceSum", ["weight", "token_axis"], ["count"], keepdims=1),
        helper.make_node("Max", ["count", "one"], ["count_safe"]),
        helper.make_node("Div", ["summed", "count_safe"], ["mean"]),
        helper.make_node("MatMul", ["mean", "w"], ["text_embeds"]),
    ]
    inits = [
        numpy_helper.from_array(table, "table"),
        numpy_helper.from_array(w, "w"),
        numpy_helper.from_array(np.array(TEXT_VOCAB, dtype=np.int64), "vocab"),
        numpy_helper.from_array(np.array(0, dtype=np.int64), "zero"),
        numpy_helper.from_array(np.array([2], dtype=np.int64), "last_axis"),
        numpy_helper.from_array(np.array([1], dtype=np.int64), "token_axis"),
        numpy_helper.from_array(np.array(1.0, dtype=np.float32), "one"),
    ]
    graph = helper.make_graph(
        nodes,
        "clip_tiny_text",
        [helper.make_tensor_value_info("input_ids", TensorProto.INT64, ["N", CONTEXT])],
        [helper.make_tensor_value_info("text_embeds", TensorProto.FLOAT, ["N", EMBED_DIM])],
        inits,
    )
    return graph


def save(graph, path):
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="core3d-make_test_models")
    model.ir_version = 8
    onnx.checker.check_model(model)
    with open(path, "wb") as out:
        out.write(model.SerializeToString())
    with open(path, "rb") as written:
        return hashlib.sha256(written.read()).hexdigest()


def floats(values):
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def write_clip_tiny(folder):
    os.makedirs(folder, exist_ok=True)
    rng = np.random.default_rng(20261214)
    image_sha = save(image_encoder(rng), os.path.join(folder, "image.onnx"))
    text_sha = save(text_encoder(rng), os.path.join(folder, "text.onnx"))
    manifest = f"""# Tiny CLIP-contract test models, written by tools/make_test_models.py (do not edit by hand).
format: 1
name: clip-tiny
description: fixed-seed random weights with the CLIP contract, for tests only
files:
  - path: image.onnx
    sha256: {image_sha}
  - path: text.onnx
    sha256: {text_sha}
networks:
  - task: clip_image
    file: image.onnx
    inputs:
      - {{name: pixel_values, dtype: float32, shape: [N, 3, {RESOLUTION}, {RESOLUTION}]}}
    outputs:
      - {{name: image_embeds, dtype: float32, shape: [N, {EMBED_DIM}]}}
    resolution: [{RESOLUTION}, {RESOLUTION}]
    mean: {floats(CLIP_MEAN)}
    std: {floats(CLIP_STD)}
    embedding_dim: {EMBED_DIM}
  - task: clip_text
    file: text.onnx
    inputs:
      - {{name: input_ids, dtype: int64, shape: [N, {CONTEXT}]}}
    outputs:
      - {{name: text_embeds, dtype: float32, shape: [N, {EMBED_DIM}]}}
    embedding_dim: {EMBED_DIM}
    tokenizer:
      kind: clip_bpe
      context_length: {CONTEXT}
"""
    with open(os.path.join(folder, "model.yaml"), "w") as out:
        out.write(manifest)


# OvSeg's fill: float32(255 * CLIP mean), the product in float64 (tools/export_ovseg.py).
OVSEG_FILL = [float(np.float32(255.0 * m)) for m in CLIP_MEAN]


def write_ovseg_tiny(folder):
    os.makedirs(folder, exist_ok=True)
    rng = np.random.default_rng(20261222)
    image_sha = save(masked_image_encoder(rng), os.path.join(folder, "image.onnx"))
    text_sha = save(text_encoder(np.random.default_rng(20261214 + 1)), os.path.join(folder, "text.onnx"))
    manifest = f"""# Tiny OvSeg-contract test models, written by tools/make_test_models.py (do not edit by hand).
format: 1
name: ovseg-tiny
description: fixed-seed random weights with OvSeg's mask-adapted CLIP contract, for tests only
files:
  - path: image.onnx
    sha256: {image_sha}
  - path: text.onnx
    sha256: {text_sha}
networks:
  - task: clip_masked_image
    file: image.onnx
    inputs:
      - {{name: pixel_values_in, dtype: float32, shape: [N, 3, {RESOLUTION}, {RESOLUTION}]}}
      - {{name: mask, dtype: float32, shape: [N, 1, {RESOLUTION}, {RESOLUTION}]}}
    outputs:
      - {{name: image_embeds, dtype: float32, shape: [N, {EMBED_DIM}]}}
    resolution: [{RESOLUTION}, {RESOLUTION}]
    mean: {floats(CLIP_MEAN)}
    std: {floats(CLIP_STD)}
    embedding_dim: {EMBED_DIM}
    extra:
      mask_fill: {floats(OVSEG_FILL)}
      crop_expand_ratio: 1.0
      resize: {{mode: bicubic, cubic_a: -0.75, align_corners: false, antialias: false}}
  - task: clip_text
    file: text.onnx
    inputs:
      - {{name: input_ids, dtype: int64, shape: [N, {CONTEXT}]}}
    outputs:
      - {{name: text_embeds, dtype: float32, shape: [N, {EMBED_DIM}]}}
    embedding_dim: {EMBED_DIM}
    tokenizer:
      kind: clip_bpe
      context_length: {CONTEXT}
"""
    with open(os.path.join(folder, "model.yaml"), "w") as out:
        out.write(manifest)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parser.add_argument("--out", default=os.path.join(root, "tests", "models"), help="folder that receives clip-tiny/ and ovseg/")
    args = parser.parse_args()
    for name, write in [("clip-tiny", write_clip_tiny), ("ovseg", write_ovseg_tiny)]:
        write(os.path.join(args.out, name))
        print(f"wrote {os.path.join(args.out, name)}")


if __name__ == "__main__":
    main()
