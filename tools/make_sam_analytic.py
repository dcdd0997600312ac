#!/usr/bin/env python3
"""Writes the analytic SAM-contract test models: ONNX graphs with SAM's real input/output
contract whose answers are known in closed form, so a mask generator's exact output can be
computed by hand.

Encoder (task sam_encoder): images [1,3,S,S] float32 -> image_embeddings [1,3,S/4,S/4]: the
preprocessed image averaged over 4x4 blocks (a downsampled pass-through). S = 64.

Decoder (task sam_decoder): SAM's ONNX decoder inputs (image_embeddings,
point_coords [B,N,2] in the encoder's resized frame, point_labels [B,N], mask_input
[1,1,S,S], has_mask_input [1], orig_im_size [2] = (H, W)) -> masks [B,3,H,W] (logits at full
frame resolution) and iou_predictions [B,3]. Only the first point of each prompt counts.
With L = max(H, W) and the prompt point p mapped back to frame pixels (SAM's resize
inverted: x * W / round(W * S / L), likewise y), output channel c is an L-infinity disk (a
square) of half-width r_c * L around the point snapped to a lattice of cell s_c * L:

    centre_c = (floor(p / (s_c L)) + 0.5) * s_c L
    logits_c(x, y) = g(p) * (r_c L - max(|x - centre_x|, |y - centre_y|))   (pixel x, y = index)
    g(p) = 10 if p_y < 0.75 H else 0.5   (the bottom quarter's masks are unstable)
    iou_c(p) = a_c - b_c * p_x / W

With s = (1/4, 1/4, 1/2), r = (2.5, 4.5, 8.5) / 32, a = (0.95, 0.99, 0.97) and
b = (0, 0.2, 0.2), on a 32 x 32 frame channel 0 is a 5x5 square on the point (sub-part),
channel 1 a 9x9 square on the point (part) and channel 2 a 17x17 square on a 16-pixel lattice
(whole): SAM's own multimask order, finest first. `sam-analytic/` holds this pair as a SAM
model (level_channels [2, 1, 0]: SAM's three outputs as three levels, coarse to fine).

`semantic-sam-analytic/` has Semantic-SAM's contract (tools/export_semantic_sam.py):
encoder (task semantic_sam_encoder): images [1,3,32,64] (the short side resized to 32, padded
to 32 x 64) -> mask_features [1,3,8,16] (4x4 block means) and pooled [1,3,1,1] (the image
mean; two feature maps, as Semantic-SAM's several). Decoder (task semantic_sam): the two
feature maps and points [B,4] = (x, y, w, h) normalised to the padded input, w = 0.005 x the
resized width / 64 (Semantic-SAM's point box) -> masks [B,6,32,64] (low-resolution logits at
the padded size, so the upscale is the identity) and iou_predictions [B,6]. The decoder reads
the resized image's size (W', H') back from the box (W' = w * 64 / 0.005), the point in
resized pixels (x * 64, y * 32), L = max(W', H'), and computes six levels with the formulas
above over the padded grid, coarse to fine (fractions of L = 32 in pixels):

    level 1: 17x17 on the 16-pixel lattice (as SAM's whole)  iou 0.97 - 0.2 x / W'
    level 2: 9x9 on the 8-lattice (the point)                iou 0.99 - 0.2 x / W'
    level 3: 5x5 on the 8-lattice                            iou 0.95
    level 4: 3x3 on the 8-lattice                            iou 0.93
    level 5: 1x1 on the 8-lattice                            iou 0.92
    level 6: 1x1 on the 4-lattice (2 px right and down)      iou 0.91

stored in the decoder's outputs in Semantic-SAM's query order: level_channels
[3, 2, 0, 4, 1, 5] (level 1 is output 3, ...), so a wrong level mapping shows.

Needs only the Python `onnx` package and numpy:
    .venv/bin/python tools/make_sam_analytic.py             # writes tests/models/sam-analytic*/
    .venv/bin/python tools/make_sam_analytic.py --out DIR   # elsewhere
    .venv/bin/python tools/make_sam_analytic.py --check     # also runs them in onnxruntime
Deterministic: regenerating gives the same bytes.
"""
import argparse
import hashlib
import os

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OPSET = 17
S = 64  # encoder input resolution
E = S // 4  # embedding grid
CHANNELS = 3
CELL = [0.25, 0.25, 0.5]  # lattice cell s_c, fraction of L; finest first (SAM's order)
HALF = [2.5 / 32, 4.5 / 32, 8.5 / 32]  # half-width r_c, fraction of L
IOU_BASE = [0.95, 0.99, 0.97]
IOU_SLOPE = [0.0, 0.2, 0.2]
STABLE_GAIN = 10.0
UNSTABLE_GAIN = 0.5
STABLE_ROWS = 0.75
# SAM's pixel normalisation (ImageNet mean/std) as fractions of 255.
SAM_MEAN = [0.485, 0.456, 0.406]
SAM_STD = [0.229, 0.224, 0.225]


def const(name, value, dtype=np.float32):
    return numpy_helper.from_array(np.array(value, dtype=dtype), name)


def encoder():
    nodes = [
        helper.make_node("AveragePool", ["images"], ["image_embeddings"], kernel_shape=[4, 4], strides=[4, 4]),
    ]
    return helper.make_graph(
        nodes,
        "sam_analytic_encoder",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, S, S])],
        [helper.make_tensor_value_info("image_embeddings", TensorProto.FLOAT, [1, 3, E, E])],
    )


def decoder(order):
    """`order[k]` = which geometric channel (0 finest .. 2 coarsest) output k holds."""
    init = [
        const("idx0", 0, np.int64),
        const("idx1", 1, np.int64),
        const("s_res", float(S)),
        const("half", 0.5),
        const("zero", 0.0),
        const("one", 1.0),
        const("stable_rows", STABLE_ROWS),
        const("gain_stable", STABLE_GAIN),
        const("gain_unstable", UNSTABLE_GAIN),
        const("axes0", [0], np.int64),
        const("axes1", [1], np.int64),
        const("axes2", [2], np.int64),
    ]
    n = []
    # Frame size and SAM's resize of it.
    n.append(helper.make_node("Gather", ["orig_im_size", "idx0"], ["h"], axis=0))
    n.append(helper.make_node("Gather", ["orig_im_size", "idx1"], ["w"], axis=0))
    n.append(helper.make_node("Max", ["h", "w"], ["long"]))
    n.append(helper.make_node("Div", ["s_res", "long"], ["scale"]))
    for side in ["h", "w"]:
        n.append(helper.make_node("Mul", [side, "scale"], [f"{side}_scaled"]))
        n.append(helper.make_node("Add", [f"{side}_scaled", "half"], [f"{side}_rounding"]))
        n.append(helper.make_node("Floor", [f"{side}_rounding"], [f"new_{side}"]))
    # The first point of each prompt, back in frame pixels: [B].
    n.append(helper.make_node("Gather", ["point_coords", "idx0"], ["first"], axis=1))  # [B,2]
    n.append(helper.make_node("Gather", ["first", "idx0"], ["px_in"], axis=1))
    n.append(helper.make_node("Gather", ["first", "idx1"], ["py_in"], axis=1))
    n.append(helper.make_node("Mul", ["px_in", "w"], ["px_num"]))
    n.append(helper.make_node("Div", ["px_num", "new_w"], ["px"]))
    n.append(helper.make_node("Mul", ["py_in", "h"], ["py_num"]))
    n.append(helper.make_node("Div", ["py_num", "new_h"], ["py"]))
    # Pixel index grids.
    n.append(helper.make_node("Range", ["zero", "w", "one"], ["xs"]))  # [W]
    n.append(helper.make_node("Range", ["zero", "h", "one"], ["ys"]))  # [H]
    n.append(helper.make_node("Unsqueeze", ["xs", "axes0"], ["xs_row"]))  # [1,W]
    n.append(helper.make_node("Unsqueeze", ["ys", "axes0"], ["ys_row"]))  # [1,H]
    # Gain: stable above 0.75 H.
    n.append(helper.make_node("Mul", ["h", "stable_rows"], ["stable_limit"]))
    n.append(helper.make_node("Less", ["py", "stable_limit"], ["is_stable"]))
    n.append(helper.make_node("Where", ["is_stable", "gain_stable", "gain_unstable"], ["gain"]))  # [B]
    n.append(helper.make_node("Unsqueeze", ["gain", "axes1"], ["gain_b1"]))
    n.append(helper.make_node("Unsqueeze", ["gain_b1", "axes2"], ["gain_b11"]))  # [B,1,1]
    n.append(helper.make_node("Div", ["px", "w"], ["px_rel"]))
    mask_outputs, iou_outputs = [], []
    for k, c in enumerate(order):
        init += [
            const(f"cell_frac{k}", CELL[c]),
            const(f"half_frac{k}", HALF[c]),
            const(f"iou_base{k}", IOU_BASE[c]),
            const(f"iou_slope{k}", IOU_SLOPE[c]),
        ]
        n.append(helper.make_node("Mul", [f"cell_frac{k}", "long"], [f"cell{k}"]))
        n.append(helper.make_node("Mul", [f"half_frac{k}", "long"], [f"radius{k}"]))
        dists = []
        for axis, point, grid in [("x", "px", "xs_row"), ("y", "py", "ys_row")]:
            p = f"{axis}{k}"
            n.append(helper.make_node("Div", [point, f"cell{k}"], [f"{p}_cells"]))
            n.append(helper.make_node("Floor", [f"{p}_cells"], [f"{p}_cell"]))
            n.append(helper.make_node("Add", [f"{p}_cell", "half"], [f"{p}_mid"]))
            n.append(helper.make_node("Mul", [f"{p}_mid", f"cell{k}"], [f"{p}_centre"]))  # [B]
            n.append(helper.make_node("Unsqueeze", [f"{p}_centre", "axes1"], [f"{p}_centre_b1"]))  # [B,1]
            n.append(helper.make_node("Sub", [grid, f"{p}_centre_b1"], [f"{p}_offset"]))  # [B,W|H]
            n.append(helper.make_node("Abs", [f"{p}_offset"], [f"{p}_dist"]))
            dists.append(f"{p}_dist")
        n.append(helper.make_node("Unsqueeze", [dists[0], "axes1"], [f"dx{k}_b1w"]))  # [B,1,W]
        n.append(helper.make_node("Unsqueeze", [dists[1], "axes2"], [f"dy{k}_bh1"]))  # [B,H,1]
        n.append(helper.make_node("Max", [f"dx{k}_b1w", f"dy{k}_bh1"], [f"chebyshev{k}"]))  # [B,H,W]
        n.append(helper.make_node("Sub", [f"radius{k}", f"chebyshev{k}"], [f"margin{k}"]))
        n.append(helper.make_node("Mul", ["gain_b11", f"margin{k}"], [f"logits{k}"]))
        n.append(helper.make_node("Unsqueeze", [f"logits{k}", "axes1"], [f"mask{k}"]))  # [B,1,H,W]
        mask_outputs.append(f"mask{k}")
        n.append(helper.make_node("Mul", ["px_rel", f"iou_slope{k}"], [f"iou_drop{k}"]))
        n.append(helper.make_node("Sub", [f"iou_base{k}", f"iou_drop{k}"], [f"iou{k}"]))
        n.append(helper.make_node("Unsqueeze", [f"iou{k}", "axes1"], [f"iou{k}_b1"]))
        iou_outputs.append(f"iou{k}_b1")
    n.append(helper.make_node("Concat", mask_outputs, ["masks"], axis=1))
    n.append(helper.make_node("Concat", iou_outputs, ["iou_predictions"], axis=1))
    inputs = [
        helper.make_tensor_value_info("image_embeddings", TensorProto.FLOAT, [1, 3, E, E]),
        helper.make_tensor_value_info("point_coords", TensorProto.FLOAT, ["B", "N", 2]),
        helper.make_tensor_value_info("point_labels", TensorProto.FLOAT, ["B", "N"]),
        helper.make_tensor_value_info("mask_input", TensorProto.FLOAT, [1, 1, S, S]),
        helper.make_tensor_value_info("has_mask_input", TensorProto.FLOAT, [1]),
        helper.make_tensor_value_info("orig_im_size", TensorProto.FLOAT, [2]),
    ]
    outputs = [
        helper.make_tensor_value_info("masks", TensorProto.FLOAT, ["B", CHANNELS, "H", "W"]),
        helper.make_tensor_value_info("iou_predictions", TensorProto.FLOAT, ["B", CHANNELS]),
    ]
    return helper.make_graph(n, "sam_analytic_decoder", inputs, outputs, init)


# Semantic-SAM-contract analytic model: levels 1..6, coarse to fine.
SEM_SHORT = 32
SEM_H, SEM_W = 32, 64  # padded encoder input
SEM_CELL = [0.5, 0.25, 0.25, 0.25, 0.25, 0.125]
SEM_HALF = [8.5 / 32, 4.5 / 32, 2.5 / 32, 1.5 / 32, 0.5 / 32, 0.5 / 32]
SEM_IOU_BASE = [0.97, 0.99, 0.95, 0.93, 0.92, 0.91]
SEM_IOU_SLOPE = [0.2, 0.2, 0.0, 0.0, 0.0, 0.0]
SEM_LEVEL_CHANNELS = [3, 2, 0, 4, 1, 5]  # Semantic-SAM's prompt_switch order
SEM_POINT_BOX = 0.005
SEM_MEAN = [123.675, 116.28, 103.53]
SEM_STD = [58.395, 57.12, 57.375]


def semantic_encoder():
    nodes = [
        helper.make_node("AveragePool", ["images"], ["mask_features"], kernel_shape=[4, 4], strides=[4, 4]),
        helper.make_node("GlobalAveragePool", ["images"], ["pooled"]),
    ]
    return helper.make_graph(
        nodes,
        "semantic_sam_analytic_encoder",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, SEM_H, SEM_W])],
        [
            helper.make_tensor_value_info("mask_features", TensorProto.FLOAT, [1, 3, SEM_H // 4, SEM_W // 4]),
            helper.make_tensor_value_info("pooled", TensorProto.FLOAT, [1, 3, 1, 1]),
        ],
    )


def semantic_decoder():
    init = [
        const("idx0", 0, np.int64),
        const("idx1", 1, np.int64),
        const("idx2", 2, np.int64),
        const("idx3", 3, np.int64),
        const("pad_w", float(SEM_W)),
        const("pad_h", float(SEM_H)),
        const("box", SEM_POINT_BOX),
        const("half", 0.5),
        const("zero", 0.0),
        const("one", 1.0),
        const("stable_rows", STABLE_ROWS),
        const("gain_stable", STABLE_GAIN),
        const("gain_unstable", UNSTABLE_GAIN),
        const("axes1", [1], np.int64),
        const("axes2", [2], np.int64),
    ]
    n = []
    # The point in resized-image pixels and the resized size read back from the box: [B].
    for index, name, scale in [("idx0", "px", "pad_w"), ("idx1", "py", "pad_h"), ("idx2", "bw", "pad_w"), ("idx3", "bh", "pad_h")]:
        n.append(helper.make_node("Gather", ["points", index], [f"{name}_in"], axis=1))
        n.append(helper.make_node("Mul", [f"{name}_in", scale], [name]))
    n.append(helper.make_node("Div", ["bw", "box"], ["w"]))
    n.append(helper.make_node("Div", ["bh", "box"], ["h"]))
    n.append(helper.make_node("Max", ["w", "h"], ["long"]))  # [B]
    n.append(helper.make_node("Unsqueeze", ["long", "axes1"], ["long_b1"]))  # [B,1]
    n.append(helper.make_node("Range", ["zero", "pad_w", "one"], ["xs"]))
    n.append(helper.make_node("Range", ["zero", "pad_h", "one"], ["ys"]))
    n.append(helper.make_node("Mul", ["h", "stable_rows"], ["stable_limit"]))
    n.append(helper.make_node("Less", ["py", "stable_limit"], ["is_stable"]))
    n.append(helper.make_node("Where", ["is_stable", "gain_stable", "gain_unstable"], ["gain"]))
    n.append(helper.make_node("Unsqueeze", ["gain", "axes1"], ["gain_b1"]))
    n.append(helper.make_node("Unsqueeze", ["gain_b1", "axes2"], ["gain_b11"]))  # [B,1,1]
    n.append(helper.make_node("Div", ["px", "w"], ["px_rel"]))
    by_channel = {}
    for level in range(6):
        k = f"l{level + 1}"
        init += [
            const(f"{k}_cell_frac", SEM_CELL[level]),
            const(f"{k}_half_frac", SEM_HALF[level]),
            const(f"{k}_iou_base", SEM_IOU_BASE[level]),
            const(f"{k}_iou_slope", SEM_IOU_SLOPE[level]),
        ]
        n.append(helper.make_node("Mul", [f"{k}_cell_frac", "long"], [f"{k}_cell"]))  # [B]
        n.append(helper.make_node("Mul", [f"{k}_half_frac", "long_b1"], [f"{k}_radius"]))  # [B,1]
        n.append(helper.make_node("Unsqueeze", [f"{k}_radius", "axes2"], [f"{k}_radius_b11"]))
        dists = []
        for axis, point, grid in [("x", "px", "xs"), ("y", "py", "ys")]:
            p = f"{k}{axis}"
            n.append(helper.make_node("Div", [point, f"{k}_cell"], [f"{p}_cells"]))
            n.append(helper.make_node("Floor", [f"{p}_cells"], [f"{p}_cell"]))
            n.append(helper.make_node("Add", [f"{p}_cell", "half"], [f"{p}_mid"]))
            n.append(helper.make_node("Mul", [f"{p}_mid", f"{k}_cell"], [f"{p}_centre"]))
            n.append(helper.make_node("Unsqueeze", [f"{p}_centre", "axes1"], [f"{p}_centre_b1"]))
            n.append(helper.make_node("Sub", [grid, f"{p}_centre_b1"], [f"{p}_offset"]))
            n.append(helper.make_node("Abs", [f"{p}_offset"], [f"{p}_dist"]))
            dists.append(f"{p}_dist")
        n.append(helper.make_node("Unsqueeze", [dists[0], "axes1"], [f"{k}_dx"]))  # [B,1,W]
        n.append(helper.make_node("Unsqueeze", [dists[1], "axes2"], [f"{k}_dy"]))  # [B,H,1]
        n.append(helper.make_node("Max", [f"{k}_dx", f"{k}_dy"], [f"{k}_chebyshev"]))
        n.append(helper.make_node("Sub", [f"{k}_radius_b11", f"{k}_chebyshev"], [f"{k}_margin"]))
        n.append(helper.make_node("Mul", ["gain_b11", f"{k}_margin"], [f"{k}_logits"]))
        n.append(helper.make_node("Unsqueeze", [f"{k}_logits", "axes1"], [f"{k}_mask"]))
        n.append(helper.make_node("Mul", ["px_rel", f"{k}_iou_slope"], [f"{k}_iou_drop"]))
        n.append(helper.make_node("Sub", [f"{k}_iou_base", f"{k}_iou_drop"], [f"{k}_iou"]))
        n.append(helper.make_node("Unsqueeze", [f"{k}_iou", "axes1"], [f"{k}_iou_b1"]))
        by_channel[SEM_LEVEL_CHANNELS[level]] = (f"{k}_mask", f"{k}_iou_b1")
    n.append(helper.make_node("Concat", [by_channel[c][0] for c in range(6)], ["masks"], axis=1))
    n.append(helper.make_node("Concat", [by_channel[c][1] for c in range(6)], ["iou_predictions"], axis=1))
    inputs = [
        helper.make_tensor_value_info("mask_features", TensorProto.FLOAT, [1, 3, SEM_H // 4, SEM_W // 4]),
        helper.make_tensor_value_info("pooled", TensorProto.FLOAT, [1, 3, 1, 1]),
        helper.make_tensor_value_info("points", TensorProto.FLOAT, ["B", 4]),
    ]
    outputs = [
        helper.make_tensor_value_info("masks", TensorProto.FLOAT, ["B", 6, SEM_H, SEM_W]),
        helper.make_tensor_value_info("iou_predictions", TensorProto.FLOAT, ["B", 6]),
    ]
    return helper.make_graph(n, "semantic_sam_analytic_decoder", inputs, outputs, init)


SEMANTIC_SPEC = """  - task: semantic_sam_encoder
    file: encoder.onnx
    inputs:
      - {{name: images, dtype: float32, shape: [1, 3, {h}, {w}]}}
    outputs:
      - {{name: mask_features, dtype: float32, shape: [1, 3, {h4}, {w4}]}}
      - {{name: pooled, dtype: float32, shape: [1, 3, 1, 1]}}
    resolution: [{h}, {w}]
    extra:
      preprocess: {{resize: short_side, short_side: {short}, interpolation: bicubic, size_divisibility: 32, pixel_mean: [{mean}], pixel_std: [{std}]}}
  - task: semantic_sam
    file: decoder.onnx
    inputs:
      - {{name: mask_features, dtype: float32, shape: [1, 3, {h4}, {w4}]}}
      - {{name: pooled, dtype: float32, shape: [1, 3, 1, 1]}}
      - {{name: points, dtype: float32, shape: [B, 4]}}
    outputs:
      - {{name: masks, dtype: float32, shape: [B, 6, {h}, {w}]}}
      - {{name: iou_predictions, dtype: float32, shape: [B, 6]}}
    extra:
      # Output channel of each granularity level, level 1 (coarsest) first.
      level_channels: [{levels}]
      upscale: {{mode: bilinear, align_corners: false, to: [{h}, {w}]}}
"""


def write_semantic_folder(folder):
    os.makedirs(folder, exist_ok=True)
    enc = save(semantic_encoder(), os.path.join(folder, "encoder.onnx"))
    dec = save(semantic_decoder(), os.path.join(folder, "decoder.onnx"))
    fmt = lambda values: ", ".join(repr(v) for v in values)
    text = (
        "# Analytic Semantic-SAM-contract test models, written by tools/make_sam_analytic.py (do not edit by hand).\n"
        "format: 1\nname: semantic-sam-analytic\n"
        "description: analytic six-level granularity decoder with Semantic-SAM's contract and closed-form masks, for tests only\n"
        f"files:\n  - path: encoder.onnx\n    sha256: {enc}\n  - path: decoder.onnx\n    sha256: {dec}\n"
        "networks:\n"
        + SEMANTIC_SPEC.format(
            h=SEM_H, w=SEM_W, h4=SEM_H // 4, w4=SEM_W // 4, short=SEM_SHORT,
            mean=fmt(SEM_MEAN), std=fmt(SEM_STD), levels=fmt(SEM_LEVEL_CHANNELS),
        )
    )
    with open(os.path.join(folder, "model.yaml"), "w") as f:
        f.write(text)


def check_semantic(folder):
    """Runs the Semantic-SAM-contract pair at one point of a 32 x 32 frame."""
    import onnxruntime as ort

    enc = ort.InferenceSession(os.path.join(folder, "encoder.onnx"))
    dec = ort.InferenceSession(os.path.join(folder, "decoder.onnx"))
    features, pooled = enc.run(None, {"images": np.ones((1, 3, SEM_H, SEM_W), np.float32)})
    box = [SEM_POINT_BOX * 32 / SEM_W, SEM_POINT_BOX * 32 / SEM_H]
    points = np.array([[12 / SEM_W, 4 / SEM_H, *box]], np.float32)
    masks, iou = dec.run(None, {"mask_features": features, "pooled": pooled, "points": points})
    assert masks.shape == (1, 6, SEM_H, SEM_W), masks.shape
    areas = [int((masks[0, c, :, :32] > 0).sum()) for c in SEM_LEVEL_CHANNELS]
    print(f"{folder}: areas of levels 1..6 at (12, 4) = {areas}, iou = {iou[0].tolist()}")
    # 17x17 on (8, 8) clipped to rows/columns 0..16; 9x9 on (12, 4) clipped to rows 0..8.
    assert areas == [289, 81, 25, 9, 1, 1], areas


def save(graph, path):
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="core3d")
    model.ir_version = 8
    onnx.checker.check_model(model, full_check=True)
    data = model.SerializeToString()
    with open(path, "wb") as f:
        f.write(data)
    return hashlib.sha256(data).hexdigest()


ENCODER_SPEC = """  - task: sam_encoder
    file: encoder.onnx
    inputs:
      - {{name: images, dtype: float32, shape: [1, 3, {s}, {s}]}}
    outputs:
      - {{name: image_embeddings, dtype: float32, shape: [1, 3, {e}, {e}]}}
    resolution: [{s}, {s}]
    mean: [{mean}]
    std: [{std}]
"""

DECODER_SPEC = """  - task: {task}
    file: decoder.onnx
    inputs:
      - {{name: image_embeddings, dtype: float32, shape: [1, 3, {e}, {e}]}}
      - {{name: point_coords, dtype: float32, shape: [B, N, 2]}}
      - {{name: point_labels, dtype: float32, shape: [B, N]}}
      - {{name: mask_input, dtype: float32, shape: [1, 1, {s}, {s}]}}
      - {{name: has_mask_input, dtype: float32, shape: [1]}}
      - {{name: orig_im_size, dtype: float32, shape: [2]}}
    outputs:
      - {{name: masks, dtype: float32, shape: [B, 3, H, W]}}
      - {{name: iou_predictions, dtype: float32, shape: [B, 3]}}
    extra:
      # Output channel of each granularity level, coarsest first.
      level_channels: [{levels}]
"""


def write_folder(folder, name, description, task, order, levels):
    os.makedirs(folder, exist_ok=True)
    enc = save(encoder(), os.path.join(folder, "encoder.onnx"))
    dec = save(decoder(order), os.path.join(folder, "decoder.onnx"))
    fmt = lambda values: ", ".join(repr(v) for v in values)
    text = (
        "# Analytic SAM-contract test models, written by tools/make_sam_analytic.py (do not edit by hand).\n"
        f"format: 1\nname: {name}\ndescription: {description}\n"
        f"files:\n  - path: encoder.onnx\n    sha256: {enc}\n  - path: decoder.onnx\n    sha256: {dec}\n"
        "networks:\n"
        + ENCODER_SPEC.format(s=S, e=E, mean=fmt(SAM_MEAN), std=fmt(SAM_STD))
        + DECODER_SPEC.format(task=task, s=S, e=E, levels=fmt(levels))
    )
    with open(os.path.join(folder, "model.yaml"), "w") as f:
        f.write(text)


def check(folder, width=32, height=32):
    """Runs the pair in onnxruntime and checks the closed form at one point."""
    import onnxruntime as ort

    enc = ort.InferenceSession(os.path.join(folder, "encoder.onnx"))
    dec = ort.InferenceSession(os.path.join(folder, "decoder.onnx"))
    emb = enc.run(None, {"images": np.ones((1, 3, S, S), np.float32)})[0]
    assert emb.shape == (1, 3, E, E)
    scale = S / max(width, height)
    coords = np.array([[[12 * round(width * scale) / width, 4 * round(height * scale) / height], [0, 0]]], np.float32)
    masks, iou = dec.run(
        None,
        {
            "image_embeddings": emb,
            "point_coords": coords,
            "point_labels": np.array([[1, -1]], np.float32),
            "mask_input": np.zeros((1, 1, S, S), np.float32),
            "has_mask_input": np.zeros(1, np.float32),
            "orig_im_size": np.array([height, width], np.float32),
        },
    )
    assert masks.shape == (1, 3, height, width), masks.shape
    areas = sorted(int((m > 0).sum()) for m in masks[0])
    print(f"{folder}: areas at (12, 4) = {areas}, iou = {iou[0].tolist()}")
    # 5x5; 9x9 clipped to rows 0..8 (9 rows); 17x17 on (8, 8) clipped to 0..16.
    assert areas == [25, 81, 289], areas


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "tests", "models"))
    parser.add_argument("--check", action="store_true", help="run the models in onnxruntime afterwards")
    args = parser.parse_args()
    sam = os.path.join(args.out, "sam-analytic")
    semantic = os.path.join(args.out, "semantic-sam-analytic")
    write_folder(
        sam,
        "sam-analytic",
        "analytic SAM-contract pair with closed-form masks (tools/make_sam_analytic.py), for tests only",
        "sam_decoder",
        order=[0, 1, 2],
        levels=[2, 1, 0],
    )
    write_semantic_folder(semantic)
    if args.check:
        check(sam)
        check_semantic(semantic)


if __name__ == "__main__":
    main()
