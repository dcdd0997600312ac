#!/usr/bin/env python3
"""Exports an OpenCLIP model to a core3d model folder: image.onnx (clip_image: pixel_values
[N,3,H,W] float32 -> image_embeds [N,D]), text.onnx (clip_text: input_ids [N,77] int64 ->
text_embeds [N,D]), the tokenizer vocabulary and model.yaml with every file's sha256.

Needs torch, open_clip_torch (and timm for EVA models), onnx; keep them in a venv of their own,
outside the repository (they are heavy and never needed by core3d itself or its CI):

    python3 -m venv ~/venv-torch-clip
    ~/venv-torch-clip/bin/pip install torch open-clip-torch timm onnx onnxruntime

Examples:
    # the paper's CLIP (EVA02-L/14), weights from a local open_clip checkpoint or a tag
    python tools/export_clip.py --model EVA02-L-14 --pretrained merged2b_s4b_b131k --out ~/models/eva02-l-14
    python tools/export_clip.py --model ViT-B-32 --pretrained /path/to/open_clip_pytorch_model.bin --out ~/models/vit-b-32
    # the real architecture with random weights: proves the export contract without weights
    python tools/export_clip.py --model ViT-B-32 --random-init --out /tmp/vit-b-32-random \
        --check-image examples/data/replica-office0-4f/results/frame000000.jpg --check-mask MASK.png

--check-image/--check-mask run `core3d embed --dump-crops` on the exported folder, feed the very
crops core3d built to the PyTorch model and print the agreement per crop (cosine similarity,
max abs difference); see docs/models.md.
"""
import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import torch


def sha256(path):
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class ImageTower(torch.nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, pixel_values):
        return self.model.encode_image(pixel_values)


class TextTower(torch.nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, input_ids):
        return self.model.encode_text(input_ids)


def export(module, example, path, input_name, output_name, opset):
    kwargs = dict(
        input_names=[input_name],
        output_names=[output_name],
        dynamic_axes={input_name: {0: "N"}, output_name: {0: "N"}},
        opset_version=opset,
    )
    try:
        torch.onnx.export(module, (example,), path, dynamo=False, **kwargs)
    except TypeError:
        torch.onnx.export(module, (example,), path, **kwargs)


def floats(values):
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def build(args):
    import open_clip

    torch.manual_seed(args.seed)
    pretrained = None if args.random_init else args.pretrained
    if not args.random_init and not pretrained:
        sys.exit("give --pretrained TAG_OR_CHECKPOINT, or --random-init")
    model = open_clip.create_model(args.model, pretrained=pretrained, device="cpu")
    model.eval()
    size = model.visual.image_size
    height, width = (size, size) if isinstance(size, int) else tuple(size)
    mean = getattr(model.visual, "image_mean", None) or open_clip.OPENAI_DATASET_MEAN
    std = getattr(model.visual, "image_std", None) or open_clip.OPENAI_DATASET_STD
    context = model.context_length if hasattr(model, "context_length") else 77
    return model, (height, width), mean, std, context


def write_folder(args, model, resolution, mean, std, context):
    import open_clip

    os.makedirs(args.out, exist_ok=True)
    height, width = resolution
    with torch.no_grad():
        image_example = torch.zeros(2, 3, height, width)
        dim = model.encode_image(image_example).shape[-1]
        export(ImageTower(model), image_example, os.path.join(args.out, "image.onnx"), "pixel_values", "image_embeds", args.opset)
        text_example = torch.zeros(2, context, dtype=torch.int64)
        text_example[:, 0] = 49406
        text_example[:, 1] = 49407
        export(TextTower(model), text_example, os.path.join(args.out, "text.onnx"), "input_ids", "text_embeds", args.opset)
    vocab = os.path.join(os.path.dirname(open_clip.__file__), "bpe_simple_vocab_16e6.txt.gz")
    shutil.copyfile(vocab, os.path.join(args.out, "bpe_simple_vocab_16e6.txt.gz"))
    files = ["image.onnx", "text.onnx", "bpe_simple_vocab_16e6.txt.gz"]
    # Large models keep their weights beside the graph (ONNX external data).
    files += sorted(f for f in os.listdir(args.out) if f not in files and f != "model.yaml")
    listed = "\n".join(f"  - path: {f}\n    sha256: {sha256(os.path.join(args.out, f))}" for f in files)
    origin = "random init (seed %d)" % args.seed if args.random_init else str(args.pretrained)
    manifest = f"""# Written by tools/export_clip.py: open_clip {args.model}, weights: {origin}.
format: 1
name: {os.path.basename(os.path.abspath(args.out))}
description: open_clip {args.model} ({origin})
files:
{listed}
networks:
  - task: clip_image
    file: image.onnx
    inputs:
      - {{name: pixel_values, dtype: float32, shape: [N, 3, {height}, {width}]}}
    outputs:
      - {{name: image_embeds, dtype: float32, shape: [N, {dim}]}}
    resolution: [{height}, {width}]
    mean: {floats(mean)}
    std: {floats(std)}
    embedding_dim: {dim}
  - task: clip_text
    file: text.onnx
    inputs:
      - {{name: input_ids, dtype: int64, shape: [N, {context}]}}
    outputs:
      - {{name: text_embeds, dtype: float32, shape: [N, {dim}]}}
    embedding_dim: {dim}
    tokenizer:
      kind: clip_bpe
      file: bpe_simple_vocab_16e6.txt.gz
      context_length: {context}
"""
    with open(os.path.join(args.out, "model.yaml"), "w") as f:
        f.write(manifest)
    print(f"wrote {args.out}: {', '.join(files)}, model.yaml (D = {dim}, {height}x{width})")


def check(args, model, resolution):
    core3d = args.core3d
    with tempfile.TemporaryDirectory() as scratch:
        dump = os.path.join(scratch, "crops.f32")
        result = subprocess.run(
            [core3d, "embed", "--model", args.out, "--image", args.check_image, "--mask", args.check_mask, "--json", "--dump-crops", dump],
            check=True, capture_output=True, text=True,
        )
        report = json.loads(result.stdout)
        height, width = resolution
        crops = np.fromfile(dump, dtype="<f4").reshape(-1, 3, height, width)
    names = ["mask", "bbox", "large", "huge", "sur"][: crops.shape[0]]
    with torch.no_grad():
        reference = model.encode_image(torch.from_numpy(crops)).numpy()
    reference /= np.linalg.norm(reference, axis=1, keepdims=True)
    worst = 1.0
    print(f"{'crop':6} {'cosine':>10} {'max |diff|':>12}")
    for index, name in enumerate(names):
        ours = np.asarray(report["crop_embeddings"][name], dtype=np.float32)
        cos = float(np.dot(ours, reference[index]) / (np.linalg.norm(ours) * np.linalg.norm(reference[index])))
        diff = float(np.max(np.abs(ours - reference[index])))
        worst = min(worst, cos)
        print(f"{name:6} {cos:10.6f} {diff:12.3e}")
    weights = report["weights"]
    combined = sum((-1 if n == "sur" else 1) * weights[n] * reference[i] for i, n in enumerate(names))
    combined /= np.linalg.norm(combined)
    ours = np.asarray(report["embedding"], dtype=np.float32)
    print(f"{'e(m)':6} {float(np.dot(ours, combined)):10.6f} {float(np.max(np.abs(ours - combined))):12.3e}")
    if worst < 0.999:
        sys.exit(f"agreement below 0.999 (worst cosine {worst:.6f})")


CHECK_TEXTS = [
    "a photo of a chair",
    "the trash can on your left, facing the cabinet",
    "A RED Sofa -- next to 2 lamps!",
    "caf\u00e9 table",
    "",
]


def check_text(args, model):
    """core3d's tokenizer + text.onnx (through `core3d embed --text`) against open_clip's
    tokenizer + model.encode_text on the same prompts."""
    import open_clip

    command = [args.core3d, "embed", "--model", args.out, "--image", args.check_image, "--mask", args.check_mask, "--json"]
    for text in CHECK_TEXTS:
        command += ["--text", text]
    report = json.loads(subprocess.run(command, check=True, capture_output=True, text=True).stdout)
    tokens = open_clip.get_tokenizer(args.model)(CHECK_TEXTS)
    with torch.no_grad():
        reference = model.encode_text(tokens).numpy()
    reference /= np.linalg.norm(reference, axis=1, keepdims=True)
    worst = 1.0
    print(f"{'text':48} {'ids equal':>9} {'cosine':>10} {'max |diff|':>12}")
    for index, entry in enumerate(report["texts"]):
        ours = np.asarray(entry["embedding"], dtype=np.float32)
        same = list(entry["tokens"]) == tokens[index].tolist()
        cos = float(np.dot(ours, reference[index]) / (np.linalg.norm(ours) * np.linalg.norm(reference[index])))
        diff = float(np.max(np.abs(ours - reference[index])))
        worst = min(worst, cos if same else -1.0)
        print(f"{repr(entry['text'])[:48]:48} {str(same):>9} {cos:10.6f} {diff:12.3e}")
    if worst < 0.999:
        sys.exit(f"text agreement below 0.999 or token ids differ (worst {worst:.6f})")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model", required=True, help="open_clip architecture: ViT-B-32, ViT-L-14, EVA02-L-14, ...")
    parser.add_argument("--pretrained", help="open_clip pretrained tag or a local checkpoint file")
    parser.add_argument("--random-init", action="store_true", help="random weights (pretrained=None): the real architecture, no download")
    parser.add_argument("--seed", type=int, default=0, help="torch seed for --random-init")
    parser.add_argument("--out", required=True, help="model folder to write")
    parser.add_argument("--opset", type=int, default=17)
    parser.add_argument("--check-image", help="after export: compare core3d and PyTorch on this image's crops")
    parser.add_argument("--check-mask", help="mask PNG for --check-image (non-zero pixels are in the mask)")
    parser.add_argument("--check-only", action="store_true", help="skip the export: check the folder already at --out (same --model/--seed)")
    parser.add_argument("--check-text", action="store_true", help="also compare the text tower (needs --check-image/--check-mask)")
    parser.add_argument("--core3d", default=os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "target", "release", "core3d"))
    args = parser.parse_args()
    model, resolution, mean, std, context = build(args)
    if not args.check_only:
        write_folder(args, model, resolution, mean, std, context)
    if args.check_image:
        if not args.check_mask:
            sys.exit("--check-image needs --check-mask")
        check(args, model, resolution)
        if args.check_text:
            check_text(args, model)


if __name__ == "__main__":
    main()
