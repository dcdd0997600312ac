"""Semantic-SAM as a core3d node (PyTorch, Semantic-SAM's own automatic generator): the
candidate masks of each granularity level, for core3d's `mask_generator/progressive_filter`,
which keeps a level-k candidate only if its overlap with earlier levels' masks is below tau_k
(the paper's progressive multi-granularity generation). Not run in CI; see README.md.

Each output mask carries `level` = its Semantic-SAM granularity level (1 = coarsest ... 6 =
finest, as the paper and core3d's `mask_generator/semantic_sam` number them) and `score` = its
predicted IoU (the certainty the filter compares with tau_cer). The settings are those of
core3d's `mask_generator/semantic_sam` in graphs/core3d.yaml: all six levels, one generator per
level (so NMS runs within a level), predicted IoU > 0.88, stability >= 0.92, no small-region
clean-up (core3d's min_mask_region_area 0; Semantic-SAM's generator defaults to 10), the image
prepared as Semantic-SAM's `prepare_image` does (torchvision `Resize(640, BICUBIC)` of a PIL
image). Masks come back at the resized image's size and are scaled to the frame with nearest
neighbour; core3d's own node upscales the logits instead (docs/models.md).

Config (the node's `config` in the graph): `checkpoint` (Semantic-SAM's .pth; empty: random
weights with torch seed `seed`, for a run without trained weights), `model_type` (T or L),
`levels`, `points_per_side`, `pred_iou_thresh` (0.88) and `stability_score_thresh` (0.92;
random weights predict IoUs near 0.05, so a random-weight run turns both off), `short_side` (640), `semantic_sam_root` (the checkout of
UX-Decoder/Semantic-SAM; else $CORE3D_SEMANTIC_SAM_ROOT; or make `semantic_sam` importable). Semantic-SAM is imported through
tools/export_semantic_sam.py, with its import-time patches (docs/models.md), so it also runs on
a CPU; its detectron2 fork (MaureenZOU/detectron2-xyz) must be installed.

Graph: graphs/core3d-semantic-sam-python.yaml.

    core3d run graphs/core3d-semantic-sam-python.yaml --machine mapper --listen tcp/127.0.0.1:7447 --out out/
    python python/examples/semantic_sam.py --graph graphs/core3d-semantic-sam-python.yaml \
        --node candidates --connect tcp/127.0.0.1:7447
"""

import os
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image
from torchvision import transforms

from core3d_operator import Mask, MaskSet, main, operator

# Semantic-SAM (github.com/UX-Decoder/Semantic-SAM) is installed from its repository, not PyPI;
# the export tool imports it patched for the CPU and builds the model from its config.
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools"))
import export_semantic_sam  # noqa: E402

_generators = {}


LEVELS = [1, 2, 3, 4, 5, 6]


def generators(config):
    """(level, generator) for each granularity level, built once."""
    levels = tuple(config.get("levels", LEVELS))
    key = (
        config.get("checkpoint", ""),
        config.get("model_type", "T"),
        levels,
        int(config.get("points_per_side", 32)),
        float(config.get("pred_iou_thresh", 0.88)),
        float(config.get("stability_score_thresh", 0.92)),
    )
    if key not in _generators:
        root = config.get("semantic_sam_root") or os.environ.get("CORE3D_SEMANTIC_SAM_ROOT") or None
        ssam = export_semantic_sam.import_semantic_sam(root)
        model = export_semantic_sam.build_model(ssam, key[1], checkpoint=key[0] or None, seed=int(config.get("seed", 0)))
        _generators[key] = [
            (
                level,
                ssam.Generator(
                    model,
                    points_per_side=key[3],
                    pred_iou_thresh=key[4],
                    stability_score_thresh=key[5],
                    min_mask_region_area=0,
                    level=[level],
                ),
            )
            for level in levels
        ]
    return _generators[key]


def to_model_input(rgb: np.ndarray, short_side: int) -> torch.Tensor:
    """(3, h', w') uint8 tensor: torchvision's `Resize(short_side, BICUBIC)` of the PIL image,
    as Semantic-SAM's own `prepare_image` does."""
    image = transforms.Resize(short_side, interpolation=Image.BICUBIC)(Image.fromarray(np.ascontiguousarray(rgb)))
    # The patched import keeps Semantic-SAM on the CPU (its .cuda() calls are no-ops).
    return torch.from_numpy(np.asarray(image).copy()).permute(2, 0, 1)


def back_to_frame(segmentation, height: int, width: int) -> np.ndarray:
    mask = torch.as_tensor(segmentation, dtype=torch.float32)[None, None]
    return F.interpolate(mask, size=(height, width), mode="nearest")[0, 0].numpy() > 0.5


@operator(inputs={"frames": "core3d.Frame"}, outputs={"candidates": "core3d.MaskSet"})
def candidates(frame, context):
    started = time.perf_counter()
    image = to_model_input(frame.rgb, int(context.config.get("short_side", 640)))
    masks = []
    per_level = []
    with torch.no_grad():
        for level, generator in generators(context.config):
            found_at_level = 0
            for found in generator.generate(image):
                mask = Mask.from_array(
                    back_to_frame(found["segmentation"], frame.height, frame.width),
                    score=float(found["predicted_iou"]),
                    level=level,
                )
                if mask is not None:
                    masks.append(mask)
                    found_at_level += 1
            per_level.append(f"level {level}: {found_at_level}")
    print(
        f"frame {frame.index}: {', '.join(per_level)} candidate masks ({time.perf_counter() - started:.1f} s)",
        file=sys.stderr,
        flush=True,
    )
    return MaskSet(frame, masks)


if __name__ == "__main__":
    main(candidates, description=__doc__)
