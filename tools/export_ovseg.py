#!/usr/bin/env python3
"""Exports OvSeg's mask-adapted CLIP (ViT-L/14 with mask prompt tuning, Liang et al. 2023,
github.com/facebookresearch/ov-seg) to a core3d model folder, and proves the export and a numpy
restatement of OvSeg's region preprocessing against OvSeg's own PyTorch code.

The folder holds:
  image.onnx  task clip_masked_image: pixel_values [N,3,224,224] float32 (the preprocessed crop)
              + mask [N,1,224,224] float32 (the crop's binary mask, 1 inside) -> image_embeds
              [N,D] float32, NOT L2-normalised (OvSeg normalises after the encoder).
  text.onnx   task clip_text: input_ids [N,77] int64 -> text_embeds [N,D] (not normalised).
  bpe_simple_vocab_16e6.txt.gz, model.yaml (every preprocessing constant in `extra`).

This script contains no OvSeg code: it imports the user's OvSeg checkout (--ovseg-root, or
$OVSEG_ROOT, or an installed `open_vocab_seg` + OvSeg's modified `clip`), builds OvSeg's CLIP
with OvSeg's classes, and exports a restatement of its image forward (OvSeg's own forward
cannot run, nor be traced, with one region: `m.squeeze()` drops the batch axis).

Needs torch, onnx, onnxruntime, numpy, pillow, ftfy, regex, detectron2 (OvSeg's adapter imports
detectron2.structures) in a venv outside the repository; never needed by core3d or its CI.

Examples:
    # OvSeg's released checkpoint (detectron2 .pth with clip_adapter.clip_model.* keys), or a
    # mask-prompt-tuned open_clip checkpoint of OvSeg's training code
    python tools/export_ovseg.py --ovseg-root ~/src/ov-seg \\
        --checkpoint ovseg_swinbase_vitL14_ft_mpt.pth --out ~/models/ovseg-vit-l-14
    # the real architecture with random weights + the agreement check on a Replica frame
    python tools/export_ovseg.py --ovseg-root ~/src/ov-seg --random-init --seed 0 \\
        --out /tmp/ovseg-vit-l-14-random --check --ref-dir /tmp/ovseg-ref
    # a small variant (4 vision layers, same preprocessing and mask-prompt path), fast
    python tools/export_ovseg.py --ovseg-root ~/src/ov-seg --random-init --variant small \\
        --out /tmp/ovseg-small-random --check

--check: OvSeg's MaskFormerClipAdapter._preprocess_image + VisionTransformer.forward (batch of
the test masks) and its logits path (VILD prompt ensemble) against this script's numpy
preprocessing feeding image.onnx and text.onnx; prints cosine / max abs diff, fuzzes the
preprocessing against OvSeg's on random masks, and dumps one crop's exact tensors (--ref-dir).
"""
import argparse
import hashlib
import json
import os
import re
import shutil
import sys
import time
import types

import numpy as np
import torch
import torch.nn.functional as F

# --------------------------------------------------------------------------------------------
# Architectures (OpenAI CLIP ViT-L/14 as OvSeg's clip.load("ViT-L/14") builds it; MASK_PROMPT_DEPTH
# 3 from configs/ovseg_swinB_vitL_*.yaml). "small" keeps resolution, patch, grid and mask-prompt
# depth, so preprocessing and the mask path are identical; only the widths/depths shrink.
VARIANTS = {
    "vit-l-14": dict(embed_dim=768, image_resolution=224, vision_layers=24, vision_width=1024,
                     vision_patch_size=14, context_length=77, vocab_size=49408,
                     transformer_width=768, transformer_heads=12, transformer_layers=12),
    "small": dict(embed_dim=256, image_resolution=224, vision_layers=4, vision_width=256,
                  vision_patch_size=14, context_length=77, vocab_size=49408,
                  transformer_width=256, transformer_heads=4, transformer_layers=2),
}

# OvSeg's values (open_vocab_seg/modeling/clip_adapter/adapter.py and configs/); the ones that
# depend on the config are read from --ovseg-config at run time and these are the defaults.
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)  # adapter.py:15 PIXEL_MEAN
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)  # adapter.py:16 PIXEL_STD


def sha256(path):
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# --------------------------------------------------------------------------------------------
# Importing the user's OvSeg

PATCHES = []


def import_ovseg(root):
    """Returns (clip, adapter_module, text_template_module, package_dir). Records each
    process-local workaround in PATCHES."""
    if not hasattr(torch.jit, "script"):
        # torch >= 2.16 dropped the public torch.jit.script; fvcore (detectron2's dependency,
        # imported by detectron2.structures) calls it at import time.
        import importlib

        torch.jit.script = importlib.import_module("torch.jit._script").script
        PATCHES.append("torch.jit.script = torch.jit._script.script (torch %s has no public "
                       "torch.jit.script; fvcore.nn.focal_loss scripts two functions at import)"
                       % torch.__version__)
    if root:
        root = os.path.abspath(os.path.expanduser(root))
        clip_dir = os.path.join(root, "third_party", "CLIP")
        for path in (clip_dir, root):
            if os.path.isdir(path) and path not in sys.path:
                sys.path.insert(0, path)
    import clip  # OvSeg's modified OpenAI CLIP (third_party/CLIP)
    import inspect

    if "mask_prompt_depth" not in inspect.signature(clip.model.VisionTransformer.__init__).parameters:
        sys.exit(f"{clip.__file__} is not OvSeg's CLIP (no mask_prompt_depth): put "
                 "ov-seg/third_party/CLIP first on the path (--ovseg-root)")
    try:
        from open_vocab_seg.modeling.clip_adapter import adapter, text_template
    except Exception as error:  # noqa: BLE001 - any failure of the package __init__ chain
        reason = f"{type(error).__name__}: {error}"
        for name in [n for n in sys.modules if n == "open_vocab_seg" or n.startswith("open_vocab_seg.")]:
            del sys.modules[name]
        import importlib.util

        spec = importlib.util.find_spec("open_vocab_seg")
        if spec is None or not spec.submodule_search_locations:
            raise
        package = list(spec.submodule_search_locations)[0]
        for name, path in (("open_vocab_seg", package), ("open_vocab_seg.modeling", os.path.join(package, "modeling"))):
            stub = types.ModuleType(name)
            stub.__path__ = [path]
            sys.modules[name] = stub
        from open_vocab_seg.modeling.clip_adapter import adapter, text_template

        PATCHES.append("open_vocab_seg and open_vocab_seg.modeling imported as empty namespace "
                       "stubs, so only modeling/clip_adapter/ runs (its adapter.py, utils.py, "
                       "text_template.py unchanged); the full package __init__ failed: " + reason)
    package = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(adapter.__file__))))
    return clip, adapter, text_template, package


def read_clip_adapter_config(path):
    """MODEL.CLIP_ADAPTER of an OvSeg config (a plain-text read: the file has a python tag that
    safe YAML loaders refuse). Returns {KEY: value string} and the line number of each key."""
    values, lines = {}, {}
    inside = False
    with open(path) as f:
        for number, line in enumerate(f, 1):
            if re.match(r"^  CLIP_ADAPTER:\s*$", line):
                inside = True
                continue
            if inside:
                match = re.match(r"^    ([A-Z_]+):\s*([^#\n]*?)\s*(#.*)?$", line)
                if not match:
                    if line.strip() and not line.startswith("    "):
                        break
                    continue
                values[match.group(1)] = match.group(2).strip().strip('"')
                lines[match.group(1)] = number
    return values, lines


# --------------------------------------------------------------------------------------------
# Building OvSeg's CLIP

def clip_dims_from_state_dict(sd):
    """The dimensions OvSeg's clip.model.build_model infers (ViT only)."""
    if "visual.proj" not in sd:
        sys.exit("checkpoint's CLIP is not a ViT (no visual.proj); OvSeg's mask prompts need a ViT")
    width = sd["visual.conv1.weight"].shape[0]
    layers = len([k for k in sd if k.startswith("visual.") and k.endswith(".attn.in_proj_weight")])
    patch = sd["visual.conv1.weight"].shape[-1]
    grid = round((sd["visual.positional_embedding"].shape[0] - 1) ** 0.5)
    text_width = sd["ln_final.weight"].shape[0]
    return dict(embed_dim=sd["text_projection"].shape[1], image_resolution=patch * grid,
                vision_layers=layers, vision_width=width, vision_patch_size=patch,
                context_length=sd["positional_embedding"].shape[0],
                vocab_size=sd["token_embedding.weight"].shape[0], transformer_width=text_width,
                transformer_heads=text_width // 64,
                transformer_layers=len({k.split(".")[2] for k in sd if k.startswith("transformer.resblocks")}))


def load_checkpoint(path):
    """CLIP state dict (+ the adapter's non_object_embedding if present) from OvSeg's detectron2
    checkpoint (clip_adapter.clip_model.*) or an open_clip-format checkpoint (module.*)."""
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001
        print(f"note: weights_only load failed ({type(error).__name__}); loading {path} as a full "
              "pickle (only do this with a file you trust)")
        obj = torch.load(path, map_location="cpu", weights_only=False)
    sd = obj
    for key in ("model", "state_dict"):
        if isinstance(sd, dict) and key in sd and isinstance(sd[key], dict):
            sd = sd[key]
    for prefix in ("clip_adapter.clip_model.", "module.", ""):
        if prefix + "visual.proj" in sd:
            break
    else:
        sys.exit(f"{path}: no CLIP ViT weights (looked for clip_adapter.clip_model.visual.proj, "
                 "module.visual.proj, visual.proj)")

    def tensor(v):
        return torch.as_tensor(np.asarray(v)) if not torch.is_tensor(v) else v

    clip_sd = {k[len(prefix):]: tensor(v).float() for k, v in sd.items() if k.startswith(prefix)}
    for key in ("input_resolution", "context_length", "vocab_size"):
        clip_sd.pop(key, None)
    non_object = sd.get("clip_adapter.non_object_embedding")
    return clip_sd, (tensor(non_object).float() if non_object is not None else None), prefix


def build_clip(clip, args):
    """OvSeg's clip.model.CLIP in float32, eval mode. Returns (model, dims, origin)."""
    if args.checkpoint:
        clip_sd, non_object, prefix = load_checkpoint(args.checkpoint)
        dims = clip_dims_from_state_dict(clip_sd)
        emb = clip_sd.get("visual.mask_embedding")
        depth = 0 if emb is None else emb.shape[0]
        if depth == 0:
            sys.exit("the checkpoint has no visual.mask_embedding (no mask prompt tuning): it is a "
                     "plain CLIP ViT, export it with tools/export_clip.py (OvSeg then runs with "
                     "MASK_PROMPT_FWD False; its preprocessing is still the one in model.yaml)")
        model = clip.model.CLIP(**dims, mask_prompt_depth=depth)
        if emb.shape[1] != model.visual.mask_embedding.shape[1]:
            # OvSeg also supports one prompt shared by all patch tokens ([depth, 1, width])
            model.visual.mask_embedding = torch.nn.Parameter(torch.zeros_like(emb))
        missing, unexpected = model.load_state_dict(clip_sd, strict=False)
        if missing or unexpected:
            sys.exit(f"checkpoint does not match OvSeg's CLIP: missing {missing[:8]}, unexpected {unexpected[:8]}")
        origin = f"checkpoint {os.path.basename(args.checkpoint)} (keys {prefix or 'unprefixed'}*)"
    else:
        dims = dict(VARIANTS[args.variant])
        torch.manual_seed(args.seed)
        model = clip.model.CLIP(**dims, mask_prompt_depth=args.mask_prompt_depth)
        # OvSeg initialises the mask prompts to zero (model.py: nn.Parameter(torch.zeros(...)));
        # random values make the check exercise them.
        with torch.no_grad():
            model.visual.mask_embedding.normal_(std=dims["vision_width"] ** -0.5)
        non_object = None
        origin = f"random init (seed {args.seed}, {args.variant})"
    model = model.float().eval()
    for p in model.parameters():
        p.requires_grad_(False)
    return model, dims, origin, non_object


# --------------------------------------------------------------------------------------------
# The exported image network: OvSeg's VisionTransformer.forward(x, m) restated

class MaskedImageEncoder(torch.nn.Module):
    """pixel_values [N,3,R,R], mask [N,1,R,R] (0/1) -> image_embeds [N,D], unnormalised.

    Same computation as OvSeg's third_party/CLIP/clip/model.py VisionTransformer.forward with a
    mask: per patch token m = ceil(avgpool_patch(mask)) (1 where any pixel of the patch is in
    the mask); patch tokens outside the mask are replaced by the learned mask prompt
    mask_embedding[0] before the class token and positional embedding, and by mask_embedding[d]
    after resblock d for d = 1 .. depth-1. The mask's axes are kept explicitly (OvSeg's
    m.squeeze() removes the batch axis for N = 1 and its avg-pool then fails)."""

    def __init__(self, visual):
        super().__init__()
        self.visual = visual
        self.patch = visual.conv1.kernel_size[0]
        self.depth = visual.mask_prompt_depth

    def forward(self, pixel_values, mask):
        v = self.visual
        x = v.conv1(pixel_values)
        n, width = x.shape[0], x.shape[1]
        x = x.reshape(n, width, -1).permute(0, 2, 1)  # [N, G*G, width]
        m = F.avg_pool2d(mask, self.patch, self.patch)  # [N, 1, G, G]
        m = torch.ceil(m.reshape(n, -1, 1))  # [N, G*G, 1]
        prompts = v.mask_embedding
        if prompts.shape[1] == 1:
            prompts = prompts.expand(-1, x.shape[1], -1)
        x = x * m + prompts[0].unsqueeze(0) * (1 - m)
        cls = v.class_embedding.reshape(1, 1, width).expand(n, 1, width)
        x = torch.cat([cls, x], dim=1) + v.positional_embedding
        x = v.ln_pre(x).permute(1, 0, 2)  # LND
        mt = m.permute(1, 0, 2)  # [G*G, N, 1]
        for index, block in enumerate(v.transformer.resblocks):
            x = block(x)
            d = index + 1
            if d < self.depth:
                x = torch.cat([x[:1], x[1:] * mt + prompts[d].unsqueeze(1) * (1 - mt)], dim=0)
        return v.ln_post(x[0]) @ v.proj


class TextTower(torch.nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, input_ids):
        return self.model.encode_text(input_ids)


def export_onnx(module, example, path, input_names, output_name, opset):
    dynamic = {name: {0: "N"} for name in input_names}
    dynamic[output_name] = {0: "N"}
    torch.onnx.export(module, example, path, dynamo=False, input_names=input_names,
                      output_names=[output_name], dynamic_axes=dynamic, opset_version=opset)


# --------------------------------------------------------------------------------------------
# OvSeg's region preprocessing restated in numpy (what core3d ports to Rust)

F32 = np.float32


def _fma(a, b, c):
    """float32 fused multiply-add a*b + c, one rounding (emulated in float64: the product of two
    float32 is exact there). Rust: a.mul_add(b, c)."""
    return (np.asarray(a, np.float64) * np.asarray(b, np.float64) + np.asarray(c, np.float64)).astype(F32)


def _mad(a, b, c, fused):
    return _fma(a, b, c) if fused else (np.asarray(a, F32) * np.asarray(b, F32) + np.asarray(c, F32)).astype(F32)


def torch_cubic_table(in_size, out_size, fused=True):
    """Source indices [out,4] and float32 weights [out,4] of torch's bicubic interpolate
    (align_corners=False, antialias=False, A=-0.75, indices clamped to the border), as
    aten/src/ATen/native/cpu/UpSampleKernel.cpp HelperInterpCubic::compute_indices_weights
    computes them. fused=True reproduces where torch's x86-64 AVX2 build contracts to FMA (found
    by bit comparison with torch 2.16 on this CPU); fused=False is the plain float32 formula
    (differences <= ~1e-6)."""
    scale = F32(in_size) / F32(out_size)
    dst = np.arange(out_size, dtype=F32)
    real = _mad(scale, dst + F32(0.5), F32(-0.5), fused)
    index = np.minimum(np.floor(real).astype(np.int64), in_size - 1)
    t = np.clip(real - index.astype(F32), F32(0), F32(1)).astype(F32)

    def near(x):  # |x| <= 1: ((A + 2) x - (A + 3)) x x + 1 with A = -0.75
        return (_mad(F32(1.25), x, F32(-2.25), fused) * x * x + F32(1)).astype(F32)

    def far(x):  # 1 < |x| < 2: ((A x - 5A) x + 8A) x - 4A
        return (_mad(_mad(F32(-0.75), x, F32(3.75), fused), x, F32(-6.0), fused) * x + F32(3.0)).astype(F32)

    one = F32(1)
    weights = np.stack([far((t + one).astype(F32)), near(t), near((one - t).astype(F32)),
                        far(((one - t) + one).astype(F32))], axis=1).astype(F32)
    indices = np.clip(index[:, None] - 1 + np.arange(4)[None, :], 0, in_size - 1)
    return indices, weights


def _sum4(values, weights, fused):
    """torch's 4-tap sum: fused: fma(v3, w3, fma(v2, w2, fma(v0, w0, v1 * w1))); plain:
    ((v0 w0 + v1 w1) + v2 w2) + v3 w3."""
    if fused:
        s = _fma(values[0], weights[0], (values[1] * weights[1]).astype(F32))
        s = _fma(values[2], weights[2], s)
        return _fma(values[3], weights[3], s)
    s = (values[0] * weights[0]).astype(F32)
    for j in range(1, 4):
        s = (s + (values[j] * weights[j]).astype(F32)).astype(F32)
    return s


def resize_bicubic_torch(image, out_h, out_w, fused=True):
    """image [C,h,w] float32 -> [C,out_h,out_w] float32 as torch.nn.functional.interpolate(
    mode="bicubic", align_corners=False) on CPU: each output pixel is the 4-tap sum over rows of
    the 4-tap sums over columns (horizontal inner, vertical outer)."""
    yi, yw = torch_cubic_table(image.shape[1], out_h, fused)
    xi, xw = torch_cubic_table(image.shape[2], out_w, fused)
    rows = _sum4([image[:, :, xi[:, j]] for j in range(4)], [xw[:, j] for j in range(4)], fused)
    return _sum4([rows[:, yi[:, j], :] for j in range(4)], [yw[:, j, None] for j in range(4)], fused)


def torch_nearest_index(in_size, out_size):
    """torch interpolate mode="nearest" (legacy, not nearest-exact): src = min(floor(dst * s),
    in-1) with s = in/out in float32."""
    scale = F32(in_size) / F32(out_size)
    return np.minimum(np.floor(np.arange(out_size, dtype=F32) * scale).astype(np.int64), in_size - 1)


def ovseg_preprocess(frame, mask, config, fused=True):
    """frame [H,W,3] uint8 RGB, mask [H,W] (bool / integer: non-zero is in; float: > mask_thr
    is in) -> pixel_values [3,R,R] float32, mask_input [1,R,R] float32, box (l,t,r,b) with r, b
    exclusive; None for an empty mask (OvSeg drops it). Steps as in the spec."""
    res = config["resolution"]
    if mask.dtype.kind == "f":
        fg = mask > F32(config["mask_thr"])
    else:
        fg = mask != 0
    cols = np.flatnonzero(fg.any(axis=0))
    rows = np.flatnonzero(fg.any(axis=1))
    if cols.size == 0:
        return None
    x1, y1, x2, y2 = float(cols[0]), float(rows[0]), float(cols[-1] + 1), float(rows[-1] + 1)
    ratio = F32(config["mask_expand_ratio"])
    # utils.expand_box on float32 tensors, int() truncation, then crop_with_mask's clamping
    x1, y1, x2, y2 = F32(x1), F32(y1), F32(x2), F32(y2)
    cx, cy = F32(0.5) * (x1 + x2), F32(0.5) * (y1 + y2)
    w, h = (x2 - x1) * ratio, (y2 - y1) * ratio
    box = [int(cx - F32(0.5) * w), int(cy - F32(0.5) * h), int(cx + F32(0.5) * w), int(cy + F32(0.5) * h)]
    height, width = fg.shape
    l, t = max(box[0], 0), max(box[1], 0)
    r, b = min(box[2], width), min(box[3], height)
    crop = frame[t:b, l:r].astype(F32).transpose(2, 0, 1)  # [3,h,w]
    m = fg[t:b, l:r]
    fill = np.array(config["mask_fill"], dtype=np.float64).astype(F32)  # f32(255.0 * mean), f64 product
    filled = np.where(m[None], crop, fill[:, None, None]).astype(F32)
    mean = (np.array(CLIP_MEAN, dtype=F32) * F32(255.0)).astype(F32)  # f32 product
    std = (np.array(CLIP_STD, dtype=F32) * F32(255.0)).astype(F32)
    normalized = ((filled - mean[:, None, None]) / std[:, None, None]).astype(F32)
    pixel_values = resize_bicubic_torch(normalized, res, res, fused)
    yi, xi = torch_nearest_index(m.shape[0], res), torch_nearest_index(m.shape[1], res)
    mask_input = m[yi][:, xi].astype(F32)[None]
    return dict(pixel_values=pixel_values, mask_input=mask_input, box=(l, t, r, b),
                filled=filled, normalized=normalized, fill=fill, mean255=mean, std255=std,
                bicubic_y=torch_cubic_table(m.shape[0], res, fused), bicubic_x=torch_cubic_table(m.shape[1], res, fused),
                nearest_y=yi, nearest_x=xi)


# --------------------------------------------------------------------------------------------

def floats(values):
    return "[" + ", ".join(repr(float(v)) for v in values) + "]"


def manifest_text(args, origin, dims, config, config_lines, files, depth, templates):
    res, dim = dims["image_resolution"], dims["embed_dim"]
    context = dims["context_length"]
    listed = "\n".join(f"  - path: {f}\n    sha256: {sha256(os.path.join(args.out, f))}" for f in files)
    cfg = os.path.basename(config["config_file"])
    line = lambda key: f"{cfg}:{config_lines.get(key, '?')}"  # noqa: E731
    fill = [float(np.float32(v)) for v in config["mask_fill"]]
    quoted = "\n".join(f"          - {json.dumps(t)}" for t in templates)
    return f"""# Written by tools/export_ovseg.py: OvSeg mask-adapted CLIP (ViT, mask prompt depth {depth}), weights: {origin}.
format: 1
name: {os.path.basename(os.path.abspath(args.out))}
description: OvSeg mask-adapted CLIP ({origin}); image encoder takes the masked crop and its mask
files:
{listed}
networks:
  - task: clip_masked_image
    file: image.onnx
    inputs:
      - {{name: pixel_values, dtype: float32, shape: [N, 3, {res}, {res}]}}
      - {{name: mask, dtype: float32, shape: [N, 1, {res}, {res}]}}
    outputs:
      - {{name: image_embeds, dtype: float32, shape: [N, {dim}]}}
    resolution: [{res}, {res}]
    mean: {floats(CLIP_MEAN)}
    std: {floats(CLIP_STD)}
    embedding_dim: {dim}
    extra:
      source: "OvSeg open_vocab_seg/modeling/clip_adapter/adapter.py MaskFormerClipAdapter._preprocess_image + utils.crop_with_mask; third_party/CLIP/clip/model.py VisionTransformer.forward"
      frame: "RGB uint8, the frame the mask belongs to, at its own resolution (OvSeg's demo first resizes the frame to shortest edge 640, max 2560, PIL bilinear; the adapter itself takes any size)"
      mask_threshold: {config['mask_thr']}        # {line('MASK_THR')}: foreground = mask > threshold (soft masks); a binary mask is used as is
      mask_matting: false                         # {line('MASK_MATTING')}: the binarised mask, not the soft one, blends the crop
      crop_box: "tight box of the mask: x0 = min column, x1 = max column + 1, y0 = min row, y1 = max row + 1 (exclusive), then expanded"
      crop_expand_ratio: {config['mask_expand_ratio']}           # {line('MASK_EXPAND_RATIO')}: box scaled about its centre in float32, each side int()-truncated, clamped to [0,W]x[0,H]
      mask_fill: {floats(fill)}   # {line('MASK_FILL')} "mean": float32(255 * CLIP mean), on 0..255 pixels outside the mask (within the crop)
      normalize: "(x - float32(mean)*255) / (float32(std)*255) on the filled 0..255 crop, float32, BEFORE the resize"
      resize: {{library: torch.nn.functional.interpolate, mode: bicubic, cubic_a: -0.75, align_corners: false, antialias: false, border: clamp, keep_aspect: false, size: [{res}, {res}], output_clamp: none, order: "horizontal 4-tap sums, then vertical", source_index: "float32 fma(in/out, dst + 0.5, -0.5)"}}
      mask_resize: {{library: torch.nn.functional.interpolate, mode: nearest, index: "min(floor(dst * float32(in/out)), in-1)", values: "0/1 float32"}}
      patch_mask: "inside the network: ceil(avg_pool {dims['vision_patch_size']}x{dims['vision_patch_size']} stride {dims['vision_patch_size']}) of mask"
      mask_prompt_depth: {depth}                      # {line('MASK_PROMPT_DEPTH')}
      mask_prompt_fwd: true                       # {line('MASK_PROMPT_FWD')}
      embedding: "unnormalised; OvSeg L2-normalises it (adapter.py get_image_features)"
      logit_scale: 100.0                          # adapter.py get_sim_logits temperature
      empty_mask: "dropped (no embedding): OvSeg's valid flag = any pixel above the threshold"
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
    extra:
      prompt_ensemble:
        source: "OvSeg open_vocab_seg/modeling/clip_adapter/text_template.py VILD_PROMPT, PredefinedPromptExtractor ({line('TEXT_TEMPLATES')} TEXT_TEMPLATES: {config['text_templates']})"
        combine: "per template: L2-normalise the text embedding; mean over templates; L2-normalise"
        templates:
{quoted}
"""


def write_folder(args, model, dims, origin, config, config_lines, templates, vocab):
    os.makedirs(args.out, exist_ok=True)
    res = dims["image_resolution"]
    encoder = MaskedImageEncoder(model.visual).eval()
    example = (torch.zeros(2, 3, res, res), torch.ones(2, 1, res, res))
    timings = {}
    started = time.time()
    with torch.no_grad():
        export_onnx(encoder, example, os.path.join(args.out, "image.onnx"), ["pixel_values", "mask"], "image_embeds", args.opset)
        timings["image export s"] = time.time() - started
        if not args.no_text:
            started = time.time()
            tokens = torch.zeros(2, dims["context_length"], dtype=torch.int64)
            tokens[:, 0], tokens[:, 1] = 49406, 49407
            export_onnx(TextTower(model).eval(), (tokens,), os.path.join(args.out, "text.onnx"), ["input_ids"], "text_embeds", args.opset)
            timings["text export s"] = time.time() - started
    files = ["image.onnx"]
    if not args.no_text:
        shutil.copyfile(vocab, os.path.join(args.out, "bpe_simple_vocab_16e6.txt.gz"))
        files += ["text.onnx", "bpe_simple_vocab_16e6.txt.gz"]
    files += sorted(f for f in os.listdir(args.out) if f not in files and f != "model.yaml")
    text = manifest_text(args, origin, dims, config, config_lines, files, model.visual.mask_prompt_depth, templates)
    if args.no_text:
        text = text[: text.index("  - task: clip_text")]
    with open(os.path.join(args.out, "model.yaml"), "w") as f:
        f.write(text)
    sizes = ", ".join(f"{f} {os.path.getsize(os.path.join(args.out, f)) / 1e6:.1f} MB" for f in files)
    print(f"wrote {args.out}: {sizes}, model.yaml (D = {dims['embed_dim']}, {res}x{res})")
    for key, value in timings.items():
        print(f"  {key}: {value:.1f}")


def ort_session(path):
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = int(os.environ.get("ORT_THREADS", "2"))
    return ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])


def cosine(a, b):
    return float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))


def self_check(args, model, dims):
    """onnxruntime vs PyTorch (this script's encoder and OvSeg's own forward) on a batch."""
    res = dims["image_resolution"]
    generator = torch.Generator().manual_seed(1)
    pixels = torch.randn(2, 3, res, res, generator=generator)
    masks = torch.zeros(2, 1, res, res)
    masks[0, :, 20:150, 37:201] = 1
    masks[1, :, 100:, :90] = 1
    started = time.time()
    with torch.no_grad():
        ours = MaskedImageEncoder(model.visual)(pixels, masks).numpy()
        theirs = model.visual(pixels, masks).numpy()  # OvSeg's VisionTransformer.forward (N = 2)
    torch_s = time.time() - started
    session = ort_session(os.path.join(args.out, "image.onnx"))
    started = time.time()
    onnx = session.run(None, {"pixel_values": pixels.numpy(), "mask": masks.numpy()})[0]
    ort_s = time.time() - started
    single = session.run(None, {"pixel_values": pixels.numpy()[:1], "mask": masks.numpy()[:1]})[0]
    print(f"self-check image (random pixels, 2 masks): restated forward vs OvSeg forward max |diff| "
          f"{np.abs(ours - theirs).max():.3e}; onnxruntime vs OvSeg forward max |diff| {np.abs(onnx - theirs).max():.3e}, "
          f"cosine min {min(cosine(onnx[i], theirs[i]) for i in range(2)):.6f}; N=1 through onnxruntime "
          f"max |diff| {np.abs(single[0] - theirs[0]).max():.3e}  (torch {torch_s:.1f} s, ort {ort_s:.1f} s for N=2)")
    worst = np.abs(onnx - theirs).max()
    if not args.no_text:
        import clip

        tokens = clip.tokenize(["a photo of a chair.", "There is a large trash can in the scene."])
        with torch.no_grad():
            reference = model.encode_text(tokens).numpy()
        text = ort_session(os.path.join(args.out, "text.onnx")).run(None, {"input_ids": tokens.numpy()})[0]
        print(f"self-check text (2 prompts): onnxruntime vs OvSeg encode_text max |diff| {np.abs(text - reference).max():.3e}, "
              f"cosine min {min(cosine(text[i], reference[i]) for i in range(2)):.6f}")
    return worst


# --------------------------------------------------------------------------------------------
# Agreement check on a Replica frame

def test_masks(frame_path, depth_path):
    from PIL import Image

    frame = np.asarray(Image.open(frame_path).convert("RGB"))
    height, width = frame.shape[:2]
    masks = {}
    # "chair": the depth band of the front chair's backrest, inside a box, largest component
    depth = np.asarray(Image.open(depth_path)).astype(np.float64) / 6553.5
    box = np.zeros((height, width), bool)
    box[270:600, 560:870] = True
    band = box & (depth > 0)
    values = depth[band]
    lo, hi = np.percentile(values, 5), np.percentile(values, 60)
    chair = band & (depth >= lo) & (depth <= hi)
    try:
        from scipy import ndimage

        labels, count = ndimage.label(chair)
        if count > 1:
            sizes = ndimage.sum(chair, labels, range(1, count + 1))
            chair = labels == (1 + int(np.argmax(sizes)))
    except ImportError:
        pass
    masks["chair"] = chair
    # "bins": a plain rectangle (the two trash bins), wide aspect
    rect = np.zeros((height, width), bool)
    rect[231:333, 447:621] = True
    masks["bins"] = rect
    return frame, masks


def dump_reference(directory, frame, mask, prep, ovseg_pixels, ovseg_mask, onnx_embed, torch_embed, origin, patch):
    from PIL import Image

    os.makedirs(directory, exist_ok=True)
    Image.fromarray(frame).save(os.path.join(directory, "frame.png"))
    np.save(os.path.join(directory, "frame_rgb_u8.npy"), frame)
    Image.fromarray((mask.astype(np.uint8) * 255)).save(os.path.join(directory, "mask.png"))
    np.save(os.path.join(directory, "mask_bool.npy"), mask)
    np.save(os.path.join(directory, "crop_filled_f32.npy"), prep["filled"])
    np.save(os.path.join(directory, "crop_normalized_f32.npy"), prep["normalized"])
    np.save(os.path.join(directory, "pixel_values.npy"), prep["pixel_values"][None])
    np.save(os.path.join(directory, "mask_input.npy"), prep["mask_input"][None])
    np.save(os.path.join(directory, "ovseg_pixel_values.npy"), ovseg_pixels)
    np.save(os.path.join(directory, "ovseg_mask_input.npy"), ovseg_mask)
    np.save(os.path.join(directory, "bicubic_y_index.npy"), prep["bicubic_y"][0])
    np.save(os.path.join(directory, "bicubic_y_weight.npy"), prep["bicubic_y"][1])
    np.save(os.path.join(directory, "bicubic_x_index.npy"), prep["bicubic_x"][0])
    np.save(os.path.join(directory, "bicubic_x_weight.npy"), prep["bicubic_x"][1])
    np.save(os.path.join(directory, "nearest_y_index.npy"), prep["nearest_y"])
    np.save(os.path.join(directory, "nearest_x_index.npy"), prep["nearest_x"])
    res = prep["mask_input"].shape[-1]
    pooled = prep["mask_input"][0].reshape(res // patch, patch, res // patch, patch).mean(axis=(1, 3))
    np.save(os.path.join(directory, "patch_mask.npy"), np.ceil(pooled).reshape(-1).astype(np.float32))
    np.save(os.path.join(directory, "image_embeds_onnx.npy"), onnx_embed)
    np.save(os.path.join(directory, "image_embeds_torch_ovseg.npy"), torch_embed)
    l, t, r, b = prep["box"]
    info = dict(box_ltrb_exclusive=[l, t, r, b], crop_hw=[b - t, r - l], frame_hw=list(frame.shape[:2]),
                mask_pixels=int(mask.sum()), fill_f32=[float(v) for v in prep["fill"]],
                mean255_f32=[float(v) for v in prep["mean255"]], std255_f32=[float(v) for v in prep["std255"]])
    with open(os.path.join(directory, "crop.json"), "w") as f:
        json.dump(info, f, indent=2)
    with open(os.path.join(directory, "README.txt"), "w") as f:
        f.write("""Reference tensors for one OvSeg crop (tools/export_ovseg.py --check).
frame.png / frame_rgb_u8.npy   source frame, RGB uint8 [H,W,3]
mask.png / mask_bool.npy       source mask (255 / True inside) [H,W]
crop.json                      crop box [l,t,r,b) and the float32 constants used
crop_filled_f32.npy            [3,h,w] crop, 0..255, pixels outside the mask = fill
crop_normalized_f32.npy        [3,h,w] (filled - mean255) / std255
pixel_values.npy               [1,3,224,224] this script's numpy preprocessing (image.onnx input pixel_values)
mask_input.npy                 [1,1,224,224] this script's numpy mask resize (image.onnx input mask)
ovseg_pixel_values.npy         [1,3,224,224] the same from OvSeg's own _preprocess_image
ovseg_mask_input.npy           [1,1,224,224] the same from OvSeg's own _preprocess_image
bicubic_{y,x}_{index,weight}.npy  [224,4] source rows/cols and float32 weights of the bicubic resize
nearest_{y,x}_index.npy        [224] source rows/cols of the mask's nearest resize
image_embeds_onnx.npy          [1,D] image.onnx on pixel_values/mask_input (unnormalised)
image_embeds_torch_ovseg.npy   [1,D] OvSeg's VisionTransformer.forward on OvSeg's tensors (unnormalised)
patch_mask.npy                 [256] ceil(14x14 average) of mask_input per patch token (computed inside image.onnx)
Embeddings from: """ + origin + "\n")


def preprocessing_fuzz(adapter_module, adapter, config, count, seed):
    """OvSeg's _preprocess_image vs ovseg_preprocess on random frames and masks (incl. tiny,
    thin, up- and down-sampled crops); returns (max |diff| pixel_values, mask mismatches, boxes equal)."""
    rng = np.random.default_rng(seed)
    worst, mismatched, boxes_ok, exact = 0.0, 0, True, 0
    for _ in range(count):
        height, width = int(rng.integers(8, 700)), int(rng.integers(8, 1300))
        frame = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
        kind = rng.integers(0, 3)
        mask = np.zeros((height, width), bool)
        y0, x0 = int(rng.integers(0, height)), int(rng.integers(0, width))
        y1, x1 = int(rng.integers(y0 + 1, height + 1)), int(rng.integers(x0 + 1, width + 1))
        if kind == 0:
            mask[y0:y1, x0:x1] = True
        else:
            mask[y0:y1, x0:x1] = rng.random((y1 - y0, x1 - x0)) < (0.5 if kind == 1 else 0.05)
            mask[y0, x0] = True
        # two masks per call: OvSeg's encoder path is batched
        masks = torch.from_numpy(np.stack([mask, mask]).astype(np.float32))
        image = torch.from_numpy(frame).permute(2, 0, 1).float()
        with torch.no_grad():
            (regions, _), region_masks, valid = adapter._preprocess_image(image, masks, normalize=True)
        prep = ovseg_preprocess(frame, mask, config)
        diff = float(np.abs(regions[0].numpy() - prep["pixel_values"]).max())
        exact += int(diff == 0.0)
        worst = max(worst, diff)
        mismatched += int((region_masks[0].numpy() != prep["mask_input"]).sum())
        bbox = adapter_module.BitMasks(masks > config["mask_thr"]).get_bounding_boxes().tensor[0].tolist()
        boxes_ok &= [int(v) for v in bbox] == list(prep["box"])
    return worst, mismatched, boxes_ok, exact


def agreement_check(args, clip, adapter_module, text_module, model, dims, config, templates):
    # OvSeg's adapter, built by OvSeg's own __init__ with the config's values; its CLIP is ours
    # (clip.load would download OpenAI's weights).
    original = adapter_module.build_clip_model
    adapter_module.build_clip_model = lambda name, depth: model
    try:
        adapter = adapter_module.MaskFormerClipAdapter(
            "ViT-L/14", text_module.VILDPromptExtractor(), mask_fill=config["mask_fill_name"],
            mask_expand_ratio=config["mask_expand_ratio"], mask_thr=config["mask_thr"],
            mask_matting=False, region_resized=True, mask_prompt_depth=model.visual.mask_prompt_depth,
            mask_prompt_fwd=True).eval()
    finally:
        adapter_module.build_clip_model = original
    PATCHES.append("agreement check only: adapter.build_clip_model swapped for one that returns "
                   "the already built CLIP while MaskFormerClipAdapter.__init__ runs (OvSeg's "
                   "utils.build_clip_model calls clip.load('ViT-L/14'), a download)")
    frame, masks = test_masks(args.check_frame, args.check_depth)
    names = list(masks)
    image = torch.from_numpy(frame).permute(2, 0, 1).float()  # OvSeg: CHW float32 0..255 RGB
    stacked = torch.from_numpy(np.stack([masks[n] for n in names]).astype(np.float32))
    started = time.time()
    with torch.no_grad():
        (regions, _), region_masks, valid = adapter._preprocess_image(image, stacked, normalize=True)
        raw = model.visual(regions, region_masks).numpy()  # OvSeg's forward, N = len(names)
    torch_s = time.time() - started
    reference = raw / np.linalg.norm(raw, axis=1, keepdims=True)
    session = ort_session(os.path.join(args.out, "image.onnx"))
    print(f"\nagreement on {os.path.relpath(args.check_frame)} ({frame.shape[1]}x{frame.shape[0]}), "
          f"OvSeg path: MaskFormerClipAdapter._preprocess_image + VisionTransformer.forward "
          f"(mask_thr {config['mask_thr']}, fill {config['mask_fill_name']}, expand {config['mask_expand_ratio']}); "
          f"ours: numpy preprocessing + image.onnx")
    print(f"{'mask':6} {'box [l,t,r,b)':22} {'pix':>7} {'prep max|d|':>11} {'mask eq':>7} {'cosine':>10} {'max|d| norm':>11} {'max|d| raw':>11} {'ort s':>6}")
    preps, worst, unfused = {}, 1.0, []
    for index, name in enumerate(names):
        prep = ovseg_preprocess(frame, masks[name], config)
        preps[name] = prep
        started = time.time()
        ours_raw = session.run(None, {"pixel_values": prep["pixel_values"][None], "mask": prep["mask_input"][None]})[0][0]
        ort_s = time.time() - started
        ours = ours_raw / np.linalg.norm(ours_raw)
        prep_diff = float(np.abs(regions[index].numpy() - prep["pixel_values"]).max())
        mask_equal = bool((region_masks[index].numpy() == prep["mask_input"]).all())
        c = cosine(ours, reference[index])
        worst = min(worst, c)
        print(f"{name:6} {str(list(prep['box'])):22} {int(masks[name].sum()):7d} {prep_diff:11.3e} {str(mask_equal):>7} "
              f"{c:10.7f} {np.abs(ours - reference[index]).max():11.3e} {np.abs(ours_raw - raw[index]).max():11.3e} {ort_s:6.2f}")
        if index == 0 and args.ref_dir:
            dump_reference(args.ref_dir, frame, masks[name], prep, regions[index:index + 1].numpy(),
                           region_masks[index:index + 1].numpy(), ours_raw[None], raw[index:index + 1],
                           args.origin, dims["vision_patch_size"])
        plain = ovseg_preprocess(frame, masks[name], config, fused=False)
        plain_raw = session.run(None, {"pixel_values": plain["pixel_values"][None], "mask": plain["mask_input"][None]})[0][0]
        unfused.append((name, float(np.abs(regions[index].numpy() - plain["pixel_values"]).max()), cosine(plain_raw, raw[index])))
    print(f"(OvSeg torch forward for {len(names)} crops: {torch_s:.1f} s)")
    for name, diff, c in unfused:
        print(f"  {name}: with plain float32 resize arithmetic (no FMA): pixel_values max |diff| {diff:.3e}, cosine {c:.7f}")
    if args.ref_dir:
        print(f"reference tensors of crop '{names[0]}' in {args.ref_dir}")

    started = time.time()
    fuzz = preprocessing_fuzz(adapter_module, adapter, config, args.fuzz, args.seed)
    print(f"preprocessing fuzz ({args.fuzz} random frames/masks, OvSeg _preprocess_image vs numpy): "
          f"pixel_values max |diff| {fuzz[0]:.3e} ({fuzz[3]}/{args.fuzz} bit-exact), mask pixels differing {fuzz[1]}, "
          f"boxes equal {fuzz[2]} ({time.time() - started:.1f} s)")

    if not args.no_text:
        classes = ["chair", "trash can", "table", "sofa"]
        with torch.no_grad():
            logits, _, _ = adapter(image, classes, stacked, normalize=True)  # OvSeg's forward with text
        logits = logits.numpy()[:, :-1]  # OvSeg drops the non-object column before its softmax
        text_session = ort_session(os.path.join(args.out, "text.onnx"))
        buckets = []
        for template in templates:
            tokens = clip.tokenize([template.format(c) for c in classes]).numpy()
            t = text_session.run(None, {"input_ids": tokens})[0]
            buckets.append(t / np.linalg.norm(t, axis=1, keepdims=True))
        text = np.mean(buckets, axis=0)
        text /= np.linalg.norm(text, axis=1, keepdims=True)
        images = []
        for name in names:
            prep = preps[name]
            e = session.run(None, {"pixel_values": prep["pixel_values"][None], "mask": prep["mask_input"][None]})[0][0]
            images.append(e / np.linalg.norm(e))
        ours = 100.0 * np.stack(images) @ text.T
        print(f"logits (100 * cos, {len(templates)} VILD templates x {len(classes)} classes): OvSeg adapter forward vs "
              f"image.onnx + text.onnx max |diff| {np.abs(ours - logits).max():.3e}; argmax equal "
              f"{bool((ours.argmax(1) == logits.argmax(1)).all())}")
    if worst < 0.9999:
        sys.exit(f"agreement below 0.9999 (worst cosine {worst:.7f})")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    weights = parser.add_mutually_exclusive_group(required=True)
    weights.add_argument("--checkpoint", help="OvSeg checkpoint (.pth, detectron2 format) or OvSeg's open_clip mask-prompt-tuning checkpoint")
    weights.add_argument("--random-init", action="store_true", help="random weights: the real architecture, no download")
    parser.add_argument("--variant", choices=sorted(VARIANTS), default="vit-l-14", help="architecture for --random-init")
    parser.add_argument("--mask-prompt-depth", type=int, help="for --random-init (default: the config's MASK_PROMPT_DEPTH)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True, help="model folder to write")
    parser.add_argument("--ovseg-root", default=os.environ.get("OVSEG_ROOT"), help="OvSeg checkout (default $OVSEG_ROOT; else the installed open_vocab_seg and clip)")
    parser.add_argument("--ovseg-config", help="OvSeg config for the adapter values (default ROOT/configs/ovseg_swinB_vitL_bs32_120k.yaml)")
    parser.add_argument("--opset", type=int, default=17)
    parser.add_argument("--no-text", action="store_true", help="skip text.onnx")
    parser.add_argument("--skip-export", action="store_true", help="check the folder already at --out (same weights/seed/variant)")
    parser.add_argument("--check", action="store_true", help="agreement check against OvSeg's PyTorch code on a Replica frame")
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    data = os.path.join(here, "examples", "data", "replica-office0-4f", "results")
    parser.add_argument("--check-frame", default=os.path.join(data, "frame000000.jpg"))
    parser.add_argument("--check-depth", default=os.path.join(data, "depth000000.png"))
    parser.add_argument("--ref-dir", help="with --check: dump the first crop's exact tensors here")
    parser.add_argument("--fuzz", type=int, default=40, help="with --check: random masks for the preprocessing comparison")
    args = parser.parse_args()

    torch.set_num_threads(int(os.environ.get("TORCH_THREADS", "2")))
    clip, adapter_module, text_module, package = import_ovseg(args.ovseg_root)
    root = os.path.dirname(package)
    config_file = args.ovseg_config or os.path.join(root, "configs", "ovseg_swinB_vitL_bs32_120k.yaml")
    values, config_lines = read_clip_adapter_config(config_file)
    fill_name = values.get("MASK_FILL", "mean")
    if fill_name != "mean":
        sys.exit(f"MASK_FILL {fill_name}: only OvSeg's 'mean' fill is described here")
    if values.get("MASK_MATTING", "False") != "False" or values.get("REGION_RESIZED", "True") != "True":
        sys.exit("MASK_MATTING True / REGION_RESIZED False are not OvSeg's released setting; not supported")
    config = dict(config_file=config_file, mask_thr=float(values.get("MASK_THR", 0.4)),
                  mask_expand_ratio=float(values.get("MASK_EXPAND_RATIO", 1.0)),
                  mask_fill_name=fill_name, mask_fill=[255.0 * c for c in adapter_module.PIXEL_MEAN],
                  text_templates=values.get("TEXT_TEMPLATES", "vild"), resolution=224)
    if tuple(adapter_module.PIXEL_MEAN) != CLIP_MEAN or tuple(adapter_module.PIXEL_STD) != CLIP_STD:
        sys.exit("this OvSeg's adapter.py has other PIXEL_MEAN/PIXEL_STD than CLIP's; update the script")
    if config["text_templates"] != "vild":
        sys.exit(f"TEXT_TEMPLATES {config['text_templates']}: only 'vild' is written to the manifest")
    templates = list(text_module.VILD_PROMPT)
    if args.mask_prompt_depth is None:
        args.mask_prompt_depth = int(values.get("MASK_PROMPT_DEPTH", 3))
    vocab = os.path.join(os.path.dirname(clip.__file__), "bpe_simple_vocab_16e6.txt.gz")

    started = time.time()
    model, dims, origin, _ = build_clip(clip, args)
    args.origin = origin
    config["resolution"] = dims["image_resolution"]
    print(f"OvSeg: {package} (clip: {clip.__file__}); config {config_file}: MASK_THR {config['mask_thr']}, "
          f"MASK_EXPAND_RATIO {config['mask_expand_ratio']}, MASK_PROMPT_DEPTH {model.visual.mask_prompt_depth}")
    print(f"built {origin}: {sum(p.numel() for p in model.visual.parameters()) / 1e6:.1f} M vision, "
          f"{sum(p.numel() for n, p in model.named_parameters() if not n.startswith('visual.')) / 1e6:.1f} M text parameters "
          f"({time.time() - started:.1f} s)")
    if not args.skip_export:
        write_folder(args, model, dims, origin, config, config_lines, templates, vocab)
    worst = self_check(args, model, dims)
    if args.check:
        agreement_check(args, clip, adapter_module, text_module, model, dims, config, templates)
    for patch in PATCHES:
        print("patch:", patch)
    if worst > 1e-3:
        sys.exit(f"onnxruntime and PyTorch differ by {worst:.3e}")


if __name__ == "__main__":
    main()
