"""An OpenCLIP / EVA-CLIP crop embedder as a core3d node (PyTorch, your checkpoint): the
paper's context-aware embedding of each 3D segment's mask, in place of core3d's
`crop_embedder/context_clip` (same input and output types). Not run in CI; see README.md.

Per segment: five crops around its mask box (mask only, tight box, box x2.5, box x4, and box x3
with the mask blacked out), each through CLIP's image encoder; e = sum_k w_k e_k with the
blacked-out crop's term subtracted, L2-normalised. w_s = max over the class prompts of
cos(e, t_class), at least 1e-3, as core3d computes it.

Graph (excerpt):

    - id: embed
      operator: external/process
      machine: gpu
      inputs: {framed: framed/framed}
      params:
        inputs: {framed: core3d.FramedSegments}
        outputs: {segments: core3d.Segments3D}
        config: {model: EVA02-L-14, pretrained: /models/eva02_l14.bin, classes: /data/scannet200.txt}

    python python/examples/clip_embedder.py --graph GRAPH --node embed --connect tcp/MAPPER:7447
"""

import numpy as np
import open_clip
import torch
from PIL import Image

from core3d_operator import Segments3D, main, operator

# (scale of the mask box, weight, which pixels are blacked out); the paper's values.
CROPS = [
    (1.0, 1.0, "outside"),   # mask only
    (1.0, 1.0, None),        # tight box
    (2.5, 0.75, None),       # large context
    (4.0, 0.5, None),        # huge context
    (3.0, -0.25, "inside"),  # surroundings, mask blacked out: subtracted
]
MIN_SEMANTIC_WEIGHT = 1e-3
_state = {}


def model(config):
    key = (config["model"], config["pretrained"], config.get("classes", ""))
    if key not in _state:
        device = "cuda" if torch.cuda.is_available() else "cpu"
        net, _, preprocess = open_clip.create_model_and_transforms(key[0], pretrained=key[1], device=device)
        net.eval()
        tokenizer = open_clip.get_tokenizer(key[0])
        names = [line.strip() for line in open(key[2], encoding="utf-8") if line.strip()] if key[2] else []
        template = config.get("template", "a photo of a {}")
        texts = None
        if names:
            with torch.no_grad():
                tokens = tokenizer([template.format(name) for name in names]).to(device)
                texts = torch.nn.functional.normalize(net.encode_text(tokens).float(), dim=-1)
        _state[key] = (net, preprocess, texts, device)
    return _state[key]


def scaled_box(box, scale, width, height):
    x0, y0, x1, y1 = box
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    hw, hh = (x1 - x0) * scale / 2, (y1 - y0) * scale / 2
    return (max(0, int(np.floor(cx - hw))), max(0, int(np.floor(cy - hh))),
            min(width, int(np.ceil(cx + hw))), min(height, int(np.ceil(cy + hh))))


def crops(rgb, mask_pixels, box):
    height, width = mask_pixels.shape
    for scale, weight, blacked in CROPS:
        x0, y0, x1, y1 = scaled_box(box, scale, width, height)
        image = rgb[y0:y1, x0:x1].copy()
        inside = mask_pixels[y0:y1, x0:x1]
        if blacked == "outside":
            image[~inside] = 0
        elif blacked == "inside":
            image[inside] = 0
        yield Image.fromarray(image), weight


@operator(inputs={"framed": "core3d.FramedSegments"}, outputs={"segments": "core3d.Segments3D"})
def embed(framed, context):
    net, preprocess, texts, device = model(context.config)
    frame, segments = framed.frame, framed.segments
    for segment in segments.segments:
        pixels = segment.mask.to_array(frame.width, frame.height)
        images, weights = zip(*crops(frame.rgb, pixels, segment.mask.bbox))
        batch = torch.stack([preprocess(image) for image in images]).to(device)
        with torch.no_grad():
            features = torch.nn.functional.normalize(net.encode_image(batch).float(), dim=-1)
        combined = (torch.tensor(weights, device=device)[:, None] * features).sum(0)
        embedding = torch.nn.functional.normalize(combined, dim=0)
        segment.embedding = embedding.cpu().numpy().astype(np.float32)
        segment.semantic_weight = (
            max(float((texts @ embedding).max()), MIN_SEMANTIC_WEIGHT) if texts is not None else 1.0
        )
    return Segments3D(segments.camera, segments.segments)


if __name__ == "__main__":
    main(embed, description=__doc__)
