"""Semantic-SAM as a core3d node (PyTorch, your checkpoint): candidate masks at several
granularity levels, coarse to fine, for core3d's `mask_generator/progressive_filter`, which
keeps a level-k candidate only if its overlap with earlier levels' masks is below tau_k (the
paper's progressive multi-granularity generation). Not run in CI; see README.md.

Each output mask carries `level` = its position in `levels` (0 = coarsest) and `score` = its
predicted IoU (the certainty the filter compares with tau_cer).

Graph (excerpt):

    - id: candidates
      operator: external/process
      machine: gpu
      inputs: {frames: frames/frames}
      params:
        inputs: {frames: core3d.Frame}
        outputs: {candidates: core3d.MaskSet}
        config: {checkpoint: /models/swinl_only_sam_many2many.pth, model_type: L, levels: [1, 3, 6]}
    - id: masks
      operator: mask_generator/progressive_filter
      machine: mapper
      inputs: {candidates: candidates/candidates}
      params: {certainty_threshold: 0.88, overlap_thresholds: [0.3, 0.5, 0.7]}

    python python/examples/semantic_sam.py --graph GRAPH --node candidates --connect tcp/MAPPER:7447
"""

import numpy as np
import torch
import torch.nn.functional as F

from core3d_operator import Mask, MaskSet, main, operator

# Semantic-SAM (github.com/UX-Decoder/Semantic-SAM) is installed from its repository, not PyPI.
from semantic_sam import SemanticSamAutomaticMaskGenerator, build_semantic_sam

_generators = {}


def generators(config):
    """One automatic generator per granularity level, built once."""
    key = (config["checkpoint"], config.get("model_type", "L"), tuple(config.get("levels", [1, 3, 6])))
    if key not in _generators:
        model = build_semantic_sam(model_type=key[1], ckpt=key[0])
        _generators[key] = [SemanticSamAutomaticMaskGenerator(model, level=[level]) for level in key[2]]
    return _generators[key]


def to_model_input(rgb: np.ndarray, short_side: int) -> torch.Tensor:
    """(3, h', w') uint8 tensor with the short side resized to `short_side` (bicubic), as
    Semantic-SAM's own `prepare_image` does."""
    image = torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None].float()
    h, w = rgb.shape[:2]
    scale = short_side / min(h, w)
    size = (round(h * scale), round(w * scale))
    image = F.interpolate(image, size=size, mode="bicubic", align_corners=False)
    device = "cuda" if torch.cuda.is_available() else "cpu"
    return image[0].clamp(0, 255).round().to(torch.uint8).to(device)


def back_to_frame(segmentation, height: int, width: int) -> np.ndarray:
    mask = torch.as_tensor(segmentation, dtype=torch.float32)[None, None]
    return F.interpolate(mask, size=(height, width), mode="nearest")[0, 0].numpy() > 0.5


@operator(inputs={"frames": "core3d.Frame"}, outputs={"candidates": "core3d.MaskSet"})
def candidates(frame, context):
    image = to_model_input(frame.rgb, int(context.config.get("short_side", 640)))
    masks = []
    with torch.no_grad():
        for level, generator in enumerate(generators(context.config)):
            for found in generator.generate(image):
                mask = Mask.from_array(
                    back_to_frame(found["segmentation"], frame.height, frame.width),
                    score=float(found["predicted_iou"]),
                    level=level,
                )
                if mask is not None:
                    masks.append(mask)
    return MaskSet(frame, masks)


if __name__ == "__main__":
    main(candidates, description=__doc__)
