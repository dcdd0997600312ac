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

Config (the node's `config` in the graph): `checkpoint` (Semantic-SAM's .pth), `model_type`
(T or L), `levels`, `points_per_side`, `short_side` (640). Semantic-SAM must be importable
(installed from its repository with its detectron2 fork; it moves the model to CUDA itself).

Graph: graphs/core3d-semantic-sam-python.yaml.

    core3d run graphs/core3d-semantic-sam-python.yaml --machine mapper --listen tcp/127.0.0.1:7447 --out out/
    python python/examples/semantic_sam.py --graph graphs/core3d-semantic-sam-python.yaml \
        --node candidates --connect tcp/127.0.0.1:7447
"""

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image
from torchvision import transforms

from core3d_operator import Mask, MaskSet, main, operator

# Semantic-SAM (github.com/UX-Decoder/Semantic-SAM) is installed from its repository, not PyPI.
from semantic_sam import SemanticSamAutomaticMaskGenerator, build_semantic_sam

_generators = {}


LEVELS = [1, 2, 3, 4, 5, 6]


def generators(config):
    """(level, generator) for each granularity level, built once."""
    levels = tuple(config.get("levels", LEVELS))
    key = (config.get("checkpoint", ""), config.get("model_type", "T"), levels, int(config.get("points_per_side", 32)))
    if key not in _generators:
        model = build_semantic_sam(model_type=key[1], ckpt=key[0])
        _generators[key] = [
            (
                level,
                SemanticSamAutomaticMaskGenerator(
                    model,
                    points_per_side=key[3],
                    pred_iou_thresh=0.88,
                    stability_score_thresh=0.92,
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
    device = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.from_numpy(np.asarray(image).copy()).permute(2, 0, 1).to(device)


def back_to_frame(segmentation, height: int, width: int) -> np.ndarray:
    mask = torch.as_tensor(segmentation, dtype=torch.float32)[None, None]
    return F.interpolate(mask, size=(height, width), mode="nearest")[0, 0].numpy() > 0.5


@operator(inputs={"frames": "core3d.Frame"}, outputs={"candidates": "core3d.MaskSet"})
def candidates(frame, context):
    image = to_model_input(frame.rgb, int(context.config.get("short_side", 640)))
    masks = []
    with torch.no_grad():
        for level, generator in generators(context.config):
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
