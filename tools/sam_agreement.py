#!/usr/bin/env python3
"""Compares core3d's `mask_generator/sam` (ONNX Runtime, Rust post-processing) with
segment-anything's SamAutomaticMaskGenerator in PyTorch on the same image, weights and params.

    python tools/export_sam.py --random-init --seed 0 --out /tmp/sam-b --save-weights /tmp/sam-b.pth
    python tools/sam_agreement.py --model /tmp/sam-b --weights /tmp/sam-b.pth \\
        --image examples/data/replica-office0-4f/results/frame000000.jpg --core3d target/debug/core3d

Needs torch and segment-anything (not the project's .venv; see docs/models.md). For every
setting of the thresholds it runs `core3d masks` and the PyTorch generator, matches each PyTorch
mask to a core3d twin (the mask of nearest predicted IoU) and prints: mask counts, how many
PyTorch masks have a core3d twin with IoU >= 0.99, the mean and lowest twin IoU, the largest
difference of predicted IoU between twins, and the stability scores compared as numbers:
core3d's (masks.json `stability`) against SamAutomaticMaskGenerator's `stability_score`, which
is segment-anything's own `calculate_stability_score` of the same mask's logits (max and mean
absolute difference over the twins, and over the twins with pixel IoU >= 0.99).
"""
import argparse
import json
import os
import subprocess
import tempfile

import numpy as np
import torch
from PIL import Image
from segment_anything import SamAutomaticMaskGenerator, sam_model_registry

GRAPH = """name: sam-agreement
nodes:
  - id: frames
    operator: frame_source/blank
  - id: masks
    operator: mask_generator/sam
    params:
      model: {model}
    inputs:
      frames: frames/frames
  - id: segments
    operator: back_projector/dbscan
    inputs:
      masks: masks/masks
  - id: merge
    operator: merger/iov
    inputs:
      segments: segments/segments
"""


def core3d_masks(core3d, graph, image, out, params):
    sets = []
    for name, value in params.items():
        sets += ["--set", f"masks.{name}={value}"]
    subprocess.run([core3d, "masks", graph, "masks", "--image", image, "--out", out] + sets, check=True)
    with open(os.path.join(out, "masks.json")) as f:
        report = json.load(f)
    masks = []
    for entry in report["masks"]:
        pixels = np.array(Image.open(os.path.join(out, entry["file"]))) > 0
        masks.append((pixels, entry["score"], entry.get("stability")))
    return masks


def iou(a, b):
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def compare(torch_masks, core_masks):
    """Each PyTorch mask's twin is the core3d mask with the nearest predicted IoU (random
    weights give near-identical masks for many prompts, so the scores, not the pixels, say
    which prompt and output a mask came from); reports the pixel IoU, score gap and stability
    gap of twins."""
    matched, ious, score_diffs, stability_diffs, close_stability_diffs = 0, [], [], [], []
    scores = np.array([score for _, score, _ in core_masks])
    for record in torch_masks:
        if not core_masks:
            ious.append(0.0)
            continue
        index = int(np.argmin(np.abs(scores - record["predicted_iou"])))
        pixels, score, stability = core_masks[index]
        value = iou(record["segmentation"], pixels)
        ious.append(value)
        score_diffs.append(abs(score - record["predicted_iou"]))
        if stability is None:
            raise SystemExit("core3d's masks.json has no stability score: rebuild core3d")
        gap = abs(stability - record["stability_score"])
        stability_diffs.append(gap)
        if value >= 0.99:
            close_stability_diffs.append(gap)
        matched += int(value >= 0.99)

    def stat(values, reduce):
        return float(reduce(values)) if values else None

    return {
        "pytorch_masks": len(torch_masks),
        "core3d_masks": len(core_masks),
        "pytorch_masks_with_core3d_twin_iou_0.99": matched,
        "mean_twin_iou": stat(ious, np.mean),
        "min_twin_iou": stat(ious, np.min),
        "max_predicted_iou_difference": stat(score_diffs, np.max),
        "stability_pairs": len(stability_diffs),
        "max_stability_difference": stat(stability_diffs, np.max),
        "mean_stability_difference": stat(stability_diffs, np.mean),
        "max_stability_difference_iou_0.99_twins": stat(close_stability_diffs, np.max),
        "mean_stability_difference_iou_0.99_twins": stat(close_stability_diffs, np.mean),
        "pytorch_stability_range": [
            stat([r["stability_score"] for r in torch_masks], np.min),
            stat([r["stability_score"] for r in torch_masks], np.max),
        ],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="core3d model folder written by tools/export_sam.py")
    parser.add_argument("--weights", required=True, help="the state dict export_sam.py saved (--save-weights)")
    parser.add_argument("--model-type", default="vit_b")
    parser.add_argument("--image", required=True)
    parser.add_argument("--core3d", default="target/debug/core3d")
    parser.add_argument("--points-per-side", type=int, default=8)
    parser.add_argument(
        "--stability-offset",
        type=float,
        default=0.05,
        help="random weights give logits within +-0.3, so SAM's offset 1.0 makes every stability score 0",
    )
    args = parser.parse_args()

    sam = sam_model_registry[args.model_type](checkpoint=None)
    sam.load_state_dict(torch.load(args.weights))
    sam.eval()
    work = tempfile.mkdtemp(prefix="sam-agreement-")
    # Lossless copy of the image, so both sides decode the same pixels.
    image = np.array(Image.open(args.image).convert("RGB"))
    png = os.path.join(work, "image.png")
    Image.fromarray(image).save(png)
    graph = os.path.join(work, "graph.yaml")
    with open(graph, "w") as f:
        f.write(GRAPH.format(model=os.path.abspath(args.model)))

    # Random weights predict low IoUs and small logits: the IoU threshold goes down to where
    # masks survive and the stability offset shrinks; the second setting puts the stability
    # threshold at the median of PyTorch's stability scores, so the stability scores decide.
    offset = args.stability_offset
    # First every prompt's three outputs (no IoU or stability filter, NMS at IoU 1.0 removes
    # nothing): the networks, prompts and binarising compared on many masks at once.
    settings = [
        {"pred_iou_thresh": -100.0, "stability_score_thresh": -1.0, "stability_score_offset": offset, "box_nms_thresh": 1.0},
        {"pred_iou_thresh": -100.0, "stability_score_thresh": 0.0, "stability_score_offset": offset},
    ]
    results = []
    with torch.no_grad():
        probe = None
        while settings:
            setting = settings.pop(0)
            generator = SamAutomaticMaskGenerator(sam, points_per_side=args.points_per_side, **setting)
            torch_masks = generator.generate(image)
            if probe is None and "box_nms_thresh" not in setting:
                probe = torch_masks
                stabilities = sorted(m["stability_score"] for m in probe)
                ious = sorted(m["predicted_iou"] for m in probe)
                if stabilities:
                    median = round(stabilities[len(stabilities) // 2], 3)
                    settings.append({"pred_iou_thresh": -100.0, "stability_score_thresh": median, "stability_score_offset": offset})
            out = os.path.join(work, f"core3d-{len(results)}")
            core = core3d_masks(args.core3d, graph, png, out, {"points_per_side": args.points_per_side, **setting})
            result = {"params": {"points_per_side": args.points_per_side, **setting}, **compare(torch_masks, core)}
            results.append(result)
            print(json.dumps(result))
    if probe:
        print(json.dumps({
            "pytorch_stability_range": [stabilities[0], stabilities[-1]],
            "pytorch_predicted_iou_range": [ious[0], ious[-1]],
        }))


if __name__ == "__main__":
    main()
