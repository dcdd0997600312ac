#!/usr/bin/env python3
"""Exports a segment-anything SAM model to a core3d model folder: encoder.onnx (task
sam_encoder), decoder.onnx (task sam_decoder) and model.yaml.

    python tools/export_sam.py --model-type vit_b --checkpoint sam_vit_b_01ec64.pth --out models/sam-vit-b
    python tools/export_sam.py --model-type vit_h --checkpoint sam_vit_h_4b8939.pth --out models/sam-vit-h
    python tools/export_sam.py --random-init --out /tmp/sam-vit-b-random     # vit_b, random weights

Needs torch and segment-anything (a separate venv, not the project's .venv; see docs/models.md).

The encoder takes the preprocessed image [1, 3, 1024, 1024] (longest side resized to 1024,
normalised with SAM's pixel mean/std, zero-padded bottom-right) and returns the embedding
[1, 256, 64, 64]. The decoder is segment-anything's own ONNX wrapper (SamOnnxModel) with a
batch axis: point_coords [B, N, 2] (in the resized frame; core3d sends the point and SAM's
(0, 0) padding point with label -1), point_labels [B, N], mask_input [1, 1, 256, 256],
has_mask_input [1], orig_im_size [2] -> masks [B, 3, H, W] (logits at the frame's size) and
iou_predictions [B, 3]: SAM's three multimask outputs (what SamAutomaticMaskGenerator uses).
"""
import argparse
import hashlib
import os

import torch
from torch.nn import functional as F
from segment_anything import sam_model_registry
from segment_anything.utils.onnx import SamOnnxModel

OPSET = 17
SAM_MEAN = [123.675 / 255, 116.28 / 255, 103.53 / 255]
SAM_STD = [58.395 / 255, 57.12 / 255, 57.375 / 255]


class Encoder(torch.nn.Module):
    def __init__(self, sam):
        super().__init__()
        self.image_encoder = sam.image_encoder

    def forward(self, images):
        return self.image_encoder(images)


class MultimaskDecoder(SamOnnxModel):
    """SamOnnxModel returning SAM's three multimask outputs (drops the single-mask token 0).

    Its crop to the pre-padding size uses `int(tensor)`, which the tracer freezes to the
    example's size; here the crop indexes with `arange`, so it follows `orig_im_size`.
    """

    def mask_postprocessing(self, masks, orig_im_size):
        masks = F.interpolate(masks, size=(self.img_size, self.img_size), mode="bilinear", align_corners=False)
        prepadded = self.resize_longest_image_size(orig_im_size, self.img_size)
        masks = masks.index_select(2, torch.arange(prepadded[0]))
        masks = masks.index_select(3, torch.arange(prepadded[1]))
        orig = orig_im_size.to(torch.int64)
        return F.interpolate(masks, size=(orig[0], orig[1]), mode="bilinear", align_corners=False)

    def forward(self, image_embeddings, point_coords, point_labels, mask_input, has_mask_input, orig_im_size):
        masks, scores, _ = super().forward(
            image_embeddings, point_coords, point_labels, mask_input, has_mask_input, orig_im_size
        )
        return masks[:, 1:, :, :], scores[:, 1:]


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def export(sam, out, name):
    os.makedirs(out, exist_ok=True)
    size = sam.image_encoder.img_size
    embed_dim = sam.prompt_encoder.embed_dim
    grid = sam.prompt_encoder.image_embedding_size[0]
    low_res = 4 * grid
    encoder_path = os.path.join(out, "encoder.onnx")
    decoder_path = os.path.join(out, "decoder.onnx")
    with torch.no_grad():
        torch.onnx.export(
            Encoder(sam),
            (torch.randn(1, 3, size, size),),
            encoder_path,
            input_names=["images"],
            output_names=["image_embeddings"],
            opset_version=OPSET,
            dynamo=False,
        )
        decoder = MultimaskDecoder(sam, return_single_mask=False)
        dummy = (
            torch.randn(1, embed_dim, grid, grid),
            torch.randint(0, size, (2, 2, 2), dtype=torch.float),
            torch.tensor([[1, -1], [1, -1]], dtype=torch.float),
            torch.zeros(1, 1, low_res, low_res),
            torch.zeros(1),
            torch.tensor([680.0, 1200.0]),
        )
        torch.onnx.export(
            decoder,
            dummy,
            decoder_path,
            input_names=["image_embeddings", "point_coords", "point_labels", "mask_input", "has_mask_input", "orig_im_size"],
            output_names=["masks", "iou_predictions"],
            dynamic_axes={
                "point_coords": {0: "B", 1: "N"},
                "point_labels": {0: "B", 1: "N"},
                "masks": {0: "B", 2: "H", 3: "W"},
                "iou_predictions": {0: "B"},
            },
            opset_version=OPSET,
            dynamo=False,
        )
    fmt = lambda values: ", ".join(f"{v:.9g}" for v in values)
    manifest = f"""# Written by tools/export_sam.py.
format: 1
name: {name}
description: segment-anything SAM ({name}) image encoder and multimask prompt decoder
files:
  - path: encoder.onnx
    sha256: {sha256(encoder_path)}
  - path: decoder.onnx
    sha256: {sha256(decoder_path)}
networks:
  - task: sam_encoder
    file: encoder.onnx
    inputs:
      - {{name: images, dtype: float32, shape: [1, 3, {size}, {size}]}}
    outputs:
      - {{name: image_embeddings, dtype: float32, shape: [1, {embed_dim}, {grid}, {grid}]}}
    resolution: [{size}, {size}]
    mean: [{fmt(SAM_MEAN)}]
    std: [{fmt(SAM_STD)}]
  - task: sam_decoder
    file: decoder.onnx
    inputs:
      - {{name: image_embeddings, dtype: float32, shape: [1, {embed_dim}, {grid}, {grid}]}}
      - {{name: point_coords, dtype: float32, shape: [B, N, 2]}}
      - {{name: point_labels, dtype: float32, shape: [B, N]}}
      - {{name: mask_input, dtype: float32, shape: [1, 1, {low_res}, {low_res}]}}
      - {{name: has_mask_input, dtype: float32, shape: [1]}}
      - {{name: orig_im_size, dtype: float32, shape: [2]}}
    outputs:
      - {{name: masks, dtype: float32, shape: [B, 3, H, W]}}
      - {{name: iou_predictions, dtype: float32, shape: [B, 3]}}
    extra:
      # SAM's multimask outputs come finest first in practice: as granularity levels,
      # coarse to fine (an approximation of Semantic-SAM's levels; see docs/models.md).
      level_channels: [2, 1, 0]
"""
    with open(os.path.join(out, "model.yaml"), "w") as f:
        f.write(manifest)
    print(f"wrote {out}: encoder.onnx, decoder.onnx, model.yaml")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model-type", default="vit_b", choices=["vit_b", "vit_l", "vit_h"])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", help="segment-anything checkpoint (.pth)")
    source.add_argument("--random-init", action="store_true", help="random weights (checkpoint none), for contract checks")
    parser.add_argument("--seed", type=int, default=0, help="torch seed for --random-init")
    parser.add_argument("--out", required=True, help="model folder to write")
    parser.add_argument("--save-weights", help="also save the state dict (to rebuild the same model in PyTorch)")
    args = parser.parse_args()
    torch.manual_seed(args.seed)
    sam = sam_model_registry[args.model_type](checkpoint=None if args.random_init else args.checkpoint)
    sam.eval()
    if args.save_weights:
        torch.save(sam.state_dict(), args.save_weights)
    name = f"sam-{args.model_type.replace('_', '-')}" + ("-random" if args.random_init else "")
    export(sam, args.out, name)


if __name__ == "__main__":
    main()
