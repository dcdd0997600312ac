#!/usr/bin/env python3
"""Writes a ViT-B/32-shaped CLIP image encoder with random weights for `core3d bench embed`:
pixel_values [N,3,224,224] float32 -> 32x32 patches (768 channels) -> 12 pre-norm transformer
blocks (12 heads, MLP 3072) -> mean over the 49 patch tokens -> projection -> [N,512]. That is
ViT-B/32's compute minus its class token. Python `onnx` + numpy only; ~340 MB, not committed.

    .venv/bin/python tools/make_bench_vit.py OUT_DIR
"""
import hashlib
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

WIDTH, LAYERS, HEADS, MLP, DIM, PATCH, SIZE = 768, 12, 12, 3072, 512, 32, 224
TOKENS = (SIZE // PATCH) ** 2


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(0)
    inits, nodes = [], []

    def weight(name, shape, scale):
        inits.append(numpy_helper.from_array((rng.standard_normal(shape) * scale).astype(np.float32), name))
        return name

    def const(name, values, dtype=np.int64):
        inits.append(numpy_helper.from_array(np.array(values, dtype=dtype), name))
        return name

    def node(op, inputs, output, **attrs):
        nodes.append(helper.make_node(op, inputs, [output], **attrs))
        return output

    x = node("Conv", ["pixel_values", weight("patch_w", (WIDTH, 3, PATCH, PATCH), 0.02)], "patches", strides=[PATCH, PATCH])
    x = node("Reshape", [x, const("flat_shape", [0, WIDTH, TOKENS])], "tokens_cf")
    x = node("Transpose", [x], "tokens", perm=[0, 2, 1])
    x = node("Add", [x, weight("pos", (TOKENS, WIDTH), 0.02)], "h0")
    ones, zeros = np.ones(WIDTH, np.float32), np.zeros(WIDTH, np.float32)
    head_shape = const("head_shape", [0, TOKENS, HEADS, WIDTH // HEADS])
    merge_shape = const("merge_shape", [0, TOKENS, WIDTH])
    scale = const("attn_scale", 1.0 / np.sqrt(WIDTH // HEADS), np.float32)
    gelu_k = const("gelu_k", 1.702, np.float32)
    for layer in range(LAYERS):
        p = f"l{layer}_"
        inits.append(numpy_helper.from_array(ones, p + "ln1_g"))
        inits.append(numpy_helper.from_array(zeros, p + "ln1_b"))
        inits.append(numpy_helper.from_array(ones, p + "ln2_g"))
        inits.append(numpy_helper.from_array(zeros, p + "ln2_b"))
        n = node("LayerNormalization", [x, p + "ln1_g", p + "ln1_b"], p + "n1", axis=-1)
        heads = []
        for part in ("q", "k", "v"):
            t = node("MatMul", [n, weight(p + part, (WIDTH, WIDTH), 0.02)], p + part + "_lin")
            t = node("Reshape", [t, head_shape], p + part + "_heads")
            heads.append(node("Transpose", [t], p + part + "_t", perm=[0, 2, 1, 3]))
        q, k, v = heads
        kt = node("Transpose", [k], p + "kt", perm=[0, 1, 3, 2])
        s = node("MatMul", [q, kt], p + "scores")
        s = node("Mul", [s, scale], p + "scaled")
        s = node("Softmax", [s], p + "probs", axis=-1)
        a = node("MatMul", [s, v], p + "attn")
        a = node("Transpose", [a], p + "attn_t", perm=[0, 2, 1, 3])
        a = node("Reshape", [a, merge_shape], p + "attn_m")
        a = node("MatMul", [a, weight(p + "o", (WIDTH, WIDTH), 0.02)], p + "attn_o")
        x = node("Add", [x, a], p + "res1")
        n = node("LayerNormalization", [x, p + "ln2_g", p + "ln2_b"], p + "n2", axis=-1)
        m = node("MatMul", [n, weight(p + "fc", (WIDTH, MLP), 0.02)], p + "fc_out")
        g = node("Mul", [m, gelu_k], p + "gelu_in")
        g = node("Sigmoid", [g], p + "gelu_sig")
        m = node("Mul", [m, g], p + "gelu")
        m = node("MatMul", [m, weight(p + "proj", (MLP, WIDTH), 0.02)], p + "mlp")
        x = node("Add", [x, m], p + "res2")
    x = node("ReduceMean", [x], "pooled", axes=[1], keepdims=0)
    node("MatMul", [x, weight("visual_proj", (WIDTH, DIM), 0.02)], "image_embeds")
    graph = helper.make_graph(
        nodes, "vit_b_32_shaped",
        [helper.make_tensor_value_info("pixel_values", TensorProto.FLOAT, ["N", 3, SIZE, SIZE])],
        [helper.make_tensor_value_info("image_embeds", TensorProto.FLOAT, ["N", DIM])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    path = os.path.join(out, "image.onnx")
    onnx.save(model, path)
    digest = hashlib.sha256(open(path, "rb").read()).hexdigest()
    with open(os.path.join(out, "model.yaml"), "w") as f:
        f.write(f"""format: 1
name: vit-b-32-shaped-random
description: ViT-B/32-shaped image encoder, random weights, for core3d bench embed
files:
  - {{path: image.onnx, sha256: {digest}}}
networks:
  - task: clip_image
    file: image.onnx
    inputs: [{{name: pixel_values, dtype: float32, shape: [N, 3, {SIZE}, {SIZE}]}}]
    outputs: [{{name: image_embeds, dtype: float32, shape: [N, {DIM}]}}]
    resolution: [{SIZE}, {SIZE}]
    mean: [0.48145466, 0.4578275, 0.40821073]
    std: [0.26862954, 0.26130258, 0.27577711]
    embedding_dim: {DIM}
""")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
