#!/usr/bin/env python3
"""Exports a Semantic-SAM model (UX-Decoder/Semantic-SAM) to a core3d model folder:
encoder.onnx (task semantic_sam_encoder), decoder.onnx (task semantic_sam) and model.yaml.

    python tools/export_semantic_sam.py --model-type T --checkpoint swint_only_sam_many2many.pth \\
        --out models/semantic-sam-t --semantic-sam-root ~/src/Semantic-SAM
    python tools/export_semantic_sam.py --model-type L --checkpoint swinl_only_sam_many2many.pth \\
        --out models/semantic-sam-l --semantic-sam-root ~/src/Semantic-SAM
    python tools/export_semantic_sam.py --model-type T --random-init --seed 0 --out /tmp/ssam-T-random \\
        --semantic-sam-root ~/src/Semantic-SAM        # Swin-T, random weights, for contract checks

Needs torch, onnx, onnxruntime, Semantic-SAM's source tree and its detectron2 fork
(MaureenZOU/detectron2-xyz) in a separate venv, not the project's .venv (see docs/models.md).
Semantic-SAM is imported from --semantic-sam-root (the checkout: semantic_sam/, tasks/,
utils/, configs/) or, without it, from an importable `semantic_sam` package whose parent folder
is such a checkout. Nothing of Semantic-SAM is copied: the networks are its own modules, run on
the CPU, with the import-time patches listed at `apply_patches` below.

What the two networks compute is what Semantic-SAM's `evaluate_demo` (the automatic mask
generator's call) computes, split at the image features:

* encoder: `images` [1, 3, Hp, Wp] -> `mask_features` and the four `multi_scale_features_<i>`
  (backbone + pixel_decoder.forward_features). The input is the frame after Semantic-SAM's
  prepare_image (short side resized to 640, bicubic: h_r x w_r), normalised with the model's
  PIXEL_MEAN / PIXEL_STD (0..255 pixel scale) and zero-padded bottom/right to multiples of
  SIZE_DIVISIBILITY (Hp x Wp), as detectron2's ImageList pads it.
* decoder: the encoder's outputs + `points` [B, 4] -> `masks` [B, 6, Hp/4, Wp/4] (the
  low-resolution logits of the six interactive queries, in the decoder's own query order) and
  `iou_predictions` [B, 6]. Each prompt row is what the predictor receives after
  evaluate_demo's scaling: (x_n * w_r / Wp, y_n * h_r / Hp, 0.005 * w_r / Wp, 0.005 * h_r / Hp)
  with (x_n, y_n) the point normalised to the resized image (the generator's grid point).
  The queries of all B prompts attend to each other in the decoder's self-attention
  (Semantic-SAM passes no attention mask), so a prompt's output depends on the other prompts
  of its call: to reproduce SemanticSamAutomaticMaskGenerator, send its batches (grid order,
  points_per_batch prompts a call, 200 by default).

model.yaml's `extra` says how to use them: `level_channels` (the decoder query of each
granularity level 1..6, coarse to fine, from Semantic-SAM's prompt_switch), `upscale` (bilinear,
align_corners false, to the padded size, then crop to the resized image) and, on the encoder,
`preprocess`. After the export the tool runs both networks in ONNX Runtime and in PyTorch on
one image and prints the largest differences, and checks that the PyTorch decoder wrapper,
upscaled as `upscale` says, reproduces evaluate_demo itself.
"""
import argparse
import hashlib
import importlib.util
import os
import sys
import tempfile
import time
import types

import numpy as np
import torch
from torch.nn import functional as F

OPSET = 17  # as tools/export_sam.py; the deformable attention's grid_sample needs >= 16
CONFIGS = {
    "T": os.path.join("configs", "semantic_sam_only_sa-1b_swinT.yaml"),
    "L": os.path.join("configs", "semantic_sam_only_sa-1b_swinL.yaml"),
}
NUM_LEVELS = 4  # multi_scale_features the decoder reads (checked against the config)
EXPORT_BATCH = 5  # prompts in the traced example; the exported B axis is dynamic
DEFAULT_IMAGE_SIZE = "1200x680"
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_VERIFY_IMAGE = os.path.join(REPO, "examples", "data", "replica-office0-4f", "results", "frame000000.jpg")


class ExportError(Exception):
    """A problem the user can fix (paths, arguments, an unexpected Semantic-SAM)."""


# --------------------------------------------------------------------------------------------
# Import-time patches. Semantic-SAM targets an old torch/Pillow on CUDA; these make its own code
# run (and trace) on the CPU with current packages. Each is process-wide and applied before
# Semantic-SAM is imported; none changes what the networks compute.
# --------------------------------------------------------------------------------------------

_PATCHES = []


def _cpu_device(value):
    if isinstance(value, str) and value.startswith("cuda"):
        return "cpu"
    if isinstance(value, torch.device) and value.type == "cuda":
        return torch.device("cpu")
    return value


def apply_patches():
    """Applies the patches once and returns their descriptions (also printed by the tools)."""
    if _PATCHES:
        return list(_PATCHES)
    import PIL.Image

    # 1. Pillow aliases: detectron2-xyz uses Image.LINEAR (and Semantic-SAM's requirements pin
    #    pillow 9.4) in default arguments, evaluated at import; Pillow 10 removed LINEAR,
    #    CUBIC and ANTIALIAS. They are restored as the names of the same filters.
    restored = []
    for old, new in (("LINEAR", "BILINEAR"), ("CUBIC", "BICUBIC"), ("ANTIALIAS", "LANCZOS")):
        if not hasattr(PIL.Image, old):
            setattr(PIL.Image, old, getattr(PIL.Image, new))
            restored.append(old)
    if restored:
        _PATCHES.append(f"PIL.Image.{'/'.join(restored)} restored as aliases (removed in Pillow 10; detectron2 uses them)")

    # 2. torch.jit.script: fvcore (detectron2's dependency) scripts a loss function at import;
    #    torch builds without TorchScript's frontend have no torch.jit.script. The function is
    #    kept unscripted (it is a training loss, never called here).
    if not hasattr(torch.jit, "script"):
        torch.jit.script = lambda obj=None, *args, **kwargs: obj
        _PATCHES.append("torch.jit.script made the identity (absent in this torch; fvcore calls it at import)")

    # 3. The compiled deformable-attention op: ms_deform_attn_func.py imports the CUDA extension
    #    MultiScaleDeformableAttention at import time and raises when it is not built. When it
    #    is missing, an empty module of that name stands in (never called: patch 4 routes
    #    around it).
    if importlib.util.find_spec("MultiScaleDeformableAttention") is None:
        sys.modules["MultiScaleDeformableAttention"] = types.ModuleType("MultiScaleDeformableAttention")
        _PATCHES.append("MultiScaleDeformableAttention (compiled CUDA op) replaced by an empty module at import")

    # 4. .cuda() / .to('cuda'): Semantic-SAM hard-codes CUDA in the inference path
    #    (evaluate_demo's `torch.tensor(level).cuda()`, the decoder's prepare_for_dn_mo_infer
    #    `.cuda()` and `.to('cuda')`, prepare_image's `.cuda()`). Tensor.cuda returns the tensor
    #    itself and Tensor.to maps a CUDA device to the CPU, so everything stays on the CPU.
    original_to = torch.Tensor.to

    def to_cpu_instead_of_cuda(self, *args, **kwargs):
        args = tuple(_cpu_device(a) for a in args)
        if "device" in kwargs:
            kwargs["device"] = _cpu_device(kwargs["device"])
        return original_to(self, *args, **kwargs)

    torch.Tensor.to = to_cpu_instead_of_cuda
    torch.Tensor.cuda = lambda self, *args, **kwargs: self
    _PATCHES.append("Tensor.cuda() is a no-op and Tensor.to('cuda') goes to the CPU (Semantic-SAM hard-codes .cuda())")
    return list(_PATCHES)


def route_deformable_attention(ms_deform_attn_module):
    """Patch 5 (after import): MSDeformAttn.forward calls MSDeformAttnFunction.apply (the CUDA
    op) and falls back to ms_deform_attn_core_pytorch on any exception. The Function is replaced
    by one whose apply calls that same pure-PyTorch reference directly (bilinear grid_sample,
    align_corners False, zero padding: what the CUDA kernel computes), so no exception drives
    the control flow and the exporter sees grid_sample (ONNX GridSample, opset 16+)."""
    core = ms_deform_attn_module.ms_deform_attn_core_pytorch

    class PytorchCore:
        @staticmethod
        def apply(value, spatial_shapes, level_start_index, sampling_locations, attention_weights, im2col_step):
            return core(value, spatial_shapes, sampling_locations, attention_weights)

    ms_deform_attn_module.MSDeformAttnFunction = PytorchCore
    note = "MSDeformAttnFunction routed to Semantic-SAM's ms_deform_attn_core_pytorch (grid_sample; exportable)"
    if note not in _PATCHES:
        _PATCHES.append(note)


def find_root(root):
    """The Semantic-SAM checkout: --semantic-sam-root or the parent of an importable package."""
    if root is None:
        spec = importlib.util.find_spec("semantic_sam")
        if spec is None or not spec.submodule_search_locations:
            raise ExportError(
                "Semantic-SAM not found: pass --semantic-sam-root DIR (a checkout of "
                "UX-Decoder/Semantic-SAM, holding semantic_sam/, tasks/, utils/ and configs/) "
                "or make the `semantic_sam` package importable"
            )
        root = os.path.dirname(list(spec.submodule_search_locations)[0])
    root = os.path.abspath(os.path.expanduser(root))
    missing = [d for d in ("semantic_sam", "tasks", "utils", "configs") if not os.path.isdir(os.path.join(root, d))]
    if missing:
        folders = ", ".join(f"{d}/" for d in missing)
        raise ExportError(f"{root} is not a Semantic-SAM checkout: it has no {folders}")
    return root


def import_semantic_sam(root=None):
    """Imports Semantic-SAM from its checkout, patched. Returns a namespace of what the tools use."""
    root = find_root(root)
    apply_patches()
    if root not in sys.path:
        sys.path.insert(0, root)
    try:
        import detectron2  # noqa: F401
    except ImportError as error:
        raise ExportError(
            f"cannot import detectron2 ({error}); install Semantic-SAM's fork: "
            "pip install -e <MaureenZOU/detectron2-xyz checkout> --no-build-isolation"
        ) from error
    try:
        import semantic_sam
        from semantic_sam.BaseModel import BaseModel
        from semantic_sam.body.encoder.ops.modules import ms_deform_attn
        from utils.arguments import load_opt_from_config_file
        from utils.sam_utils.amg import build_all_layer_point_grids
        from tasks import automatic_mask_generator
        from detectron2.structures import ImageList
    except ImportError as error:
        raise ExportError(f"cannot import Semantic-SAM from {root}: {error} (pip install its missing requirement)") from error
    route_deformable_attention(ms_deform_attn)
    return types.SimpleNamespace(
        root=root,
        build_model=semantic_sam.build_model,
        BaseModel=BaseModel,
        prepare_image=semantic_sam.prepare_image,
        load_opt=load_opt_from_config_file,
        point_grids=build_all_layer_point_grids,
        prompt_switch=automatic_mask_generator.prompt_switch,
        Generator=automatic_mask_generator.SemanticSamAutomaticMaskGenerator,
        ImageList=ImageList,
        patches=list(_PATCHES),
    )


def weights_fingerprint(model):
    """A short hash of the state dict: the same for the same weights (seed or checkpoint)."""
    digest = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]


def build_model(ssam, model_type, checkpoint=None, seed=0):
    """Semantic-SAM's BaseModel (eval, CPU), as build_semantic_sam builds it: from the config of
    model_type, with `checkpoint` or random weights (torch seed `seed`). The config's
    BACKBONE.LOAD_PRETRAINED is turned off: it downloads ImageNet Swin weights, which a
    checkpoint overwrites anyway and a random init must not have."""
    if model_type not in CONFIGS:
        raise ExportError(f"--model-type must be one of {', '.join(CONFIGS)}, not {model_type!r}")
    config = os.path.join(ssam.root, CONFIGS[model_type])
    if not os.path.isfile(config):
        raise ExportError(f"no config {config} in the Semantic-SAM checkout")
    if checkpoint is not None and not os.path.isfile(checkpoint):
        raise ExportError(f"no checkpoint file {checkpoint}")
    opt = ssam.load_opt(config)
    opt["MODEL"]["BACKBONE"]["LOAD_PRETRAINED"] = False
    torch.manual_seed(seed)
    model = ssam.BaseModel(opt, ssam.build_model(opt))
    if checkpoint is not None:
        model = model.from_pretrained(checkpoint)
    model.eval()
    levels = opt["MODEL"]["DECODER"]["TOTAL_NUM_FEATURE_LEVELS"]
    if levels != NUM_LEVELS:
        raise ExportError(f"{config}: the decoder reads {levels} feature levels; this tool exports {NUM_LEVELS}")
    return model


# --------------------------------------------------------------------------------------------
# The two networks.
# --------------------------------------------------------------------------------------------


class Encoder(torch.nn.Module):
    """images [1, 3, Hp, Wp] (normalised, padded) -> mask_features, multi_scale_features_0..3:
    what evaluate_demo computes before the predictor."""

    def __init__(self, model):
        super().__init__()
        self.backbone = model.model.backbone
        self.pixel_decoder = model.model.sem_seg_head.pixel_decoder

    def forward(self, images):
        features = self.backbone(images)
        mask_features, _, multi_scale_features = self.pixel_decoder.forward_features(features, None)
        return (mask_features, *multi_scale_features)


class Decoder(torch.nn.Module):
    """The encoder's outputs + points [B, 4] -> masks [B, 6, h, w], iou_predictions [B, 6]: the
    predictor as evaluate_demo calls it (task 'demo', every prompt a box with pb 0), before
    index_select and upsampling."""

    PREDICTION_SWITCH = {"part": False, "whole": False, "seg": True, "det": True}  # evaluate_demo's

    def __init__(self, model):
        super().__init__()
        self.predictor = model.model.sem_seg_head.predictor
        self.queries = self.predictor.num_mask_tokens
        # The low-resolution size as constants (set by `export` from an eager run), so the
        # exported outputs have fixed dims but B.
        self.low_res = None

    def forward(self, mask_features, ms0, ms1, ms2, ms3, points):
        # pb: zeros, one per prompt (the generator's points.new_tensor([0.] * len(points)));
        # written from `points` so the traced graph keeps B dynamic.
        targets = [{"points": points, "pb": points[:, 0] * 0.0}]
        outputs, _ = self.predictor(
            [ms0, ms1, ms2, ms3], mask_features, None, targets=targets, target_queries=None,
            target_vlp=None, task="demo", extra=dict(self.PREDICTION_SWITCH),
        )
        masks = outputs["pred_masks"]  # [1, B * queries, h, w], prompt-major
        ious = outputs["pred_ious"]  # [1, B, queries]
        low_res = self.low_res or tuple(masks.shape[-2:])
        return masks.reshape(-1, self.queries, *low_res), ious.reshape(-1, self.queries)


# --------------------------------------------------------------------------------------------
# Geometry and preprocessing, read from Semantic-SAM itself.
# --------------------------------------------------------------------------------------------


def parse_size(text):
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ExportError(f"--image-size must be WIDTHxHEIGHT (e.g. {DEFAULT_IMAGE_SIZE}), not {text!r}") from None
    if width <= 0 or height <= 0:
        raise ExportError(f"--image-size must be positive, not {text!r}")
    return width, height


def prepared(ssam, image):
    """Semantic-SAM's prepare_image on a PIL image (it reads a file): (HWC uint8, CHW tensor)."""
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "image.png")
        image.save(path)
        image_ori, images = ssam.prepare_image(path)
    return image_ori, images


def preprocessing(ssam, model, width, height):
    """The preprocessing of a width x height frame, measured on Semantic-SAM's own code:
    prepare_image gives the resized size (h_r, w_r); the model gives the mean, std and size
    divisibility. Also checks that prepare_image is the short-side bicubic resize the manifest
    describes (core3d reimplements it), on a noise image."""
    from PIL import Image
    from torchvision import transforms

    rng = np.random.default_rng(0)
    noise = Image.fromarray(rng.integers(0, 256, (height, width, 3), dtype=np.uint8))
    resized, _ = prepared(ssam, noise)
    h_r, w_r = resized.shape[:2]
    short_side = min(h_r, w_r)
    # torchvision's Resize(short_side, BICUBIC) on the PIL image: what the manifest says.
    expected = np.asarray(transforms.Resize(short_side, interpolation=transforms.InterpolationMode.BICUBIC)(noise))
    if expected.shape != resized.shape or not np.array_equal(expected, resized):
        raise ExportError(
            "Semantic-SAM's prepare_image is not the short-side bicubic resize this tool describes "
            f"(resized to {resized.shape}, expected {expected.shape}); the manifest would be wrong"
        )
    stride = int(model.model.size_divisibility)  # the config's MODEL.DECODER.SIZE_DIVISIBILITY
    padded = (-(-h_r // stride) * stride, -(-w_r // stride) * stride)
    # The config's INPUT.PIXEL_MEAN / PIXEL_STD (as written there, not their float32 buffers),
    # checked against the buffers evaluate_demo normalises with.
    mean = [float(v) for v in model.opt["INPUT"]["PIXEL_MEAN"]]
    std = [float(v) for v in model.opt["INPUT"]["PIXEL_STD"]]
    if not (np.allclose(mean, model.model.pixel_mean.flatten()) and np.allclose(std, model.model.pixel_std.flatten())):
        raise ExportError("the config's PIXEL_MEAN / PIXEL_STD differ from the model's buffers")
    return {
        "short_side": short_side,
        "image_size": (h_r, w_r),
        "padded_size": padded,
        "size_divisibility": stride,
        "pixel_mean": mean,
        "pixel_std": std,
    }


def normalised_padded(ssam, model, images):
    """evaluate_demo's network input from prepare_image's CHW tensor: (x - mean) / std, then
    detectron2's ImageList padding (zeros, bottom/right) to the size divisibility."""
    m = model.model
    image = (images.to(torch.float32) - m.pixel_mean) / m.pixel_std
    return ssam.ImageList.from_tensors([image], m.size_divisibility).tensor


def level_channels(ssam):
    """The decoder query of each granularity level 1..6 (coarse to fine), from prompt_switch."""
    return [int(ssam.prompt_switch(level)) for level in range(1, 7)]


def prompts(grid, prep):
    """The decoder's `points` for grid points (x_n, y_n) normalised to the resized image:
    evaluate_demo's box (x, y, 0.005, 0.005) times [w_r, h_r, w_r, h_r] / [Wp, Hp, Wp, Hp]."""
    h_r, w_r = prep["image_size"]
    hp, wp = prep["padded_size"]
    grid = np.asarray(grid, dtype=np.float32)
    boxes = torch.from_numpy(np.concatenate([grid, np.full_like(grid, 0.005)], axis=1))
    # In evaluate_demo's order (times the size, then over the padded size), so the float32
    # values are the same.
    return boxes * torch.tensor([w_r, h_r, w_r, h_r], dtype=torch.float32) / torch.tensor([wp, hp, wp, hp], dtype=torch.float32)


def upscale(masks, prep):
    """The manifest's `upscale`: bilinear (align_corners False) to [Hp, Wp], crop to [h_r, w_r]."""
    h_r, w_r = prep["image_size"]
    up = F.interpolate(masks, size=prep["padded_size"], mode="bilinear", align_corners=False)
    return up[..., :h_r, :w_r]


# --------------------------------------------------------------------------------------------
# Export, manifest, verification.
# --------------------------------------------------------------------------------------------


def sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def shape_text(shape):
    return "[" + ", ".join(str(d) for d in shape) + "]"


def declare_output_shapes(path, shapes):
    """Writes the output dims into the ONNX file's graph outputs (names or sizes)."""
    import onnx

    graph_model = onnx.load(path)
    for output in graph_model.graph.output:
        if output.name not in shapes:
            continue
        dims = output.type.tensor_type.shape.dim
        if len(dims) != len(shapes[output.name]):
            raise ExportError(f"{path}: output {output.name} has rank {len(dims)}, expected {len(shapes[output.name])}")
        for dim, value in zip(dims, shapes[output.name]):
            if isinstance(value, str):
                dim.dim_param = value
            else:
                dim.dim_value = int(value)
    onnx.checker.check_model(graph_model)
    onnx.save(graph_model, path)


def export(model, ssam, prep, out, name, description):
    os.makedirs(out, exist_ok=True)
    hp, wp = prep["padded_size"]
    encoder, decoder = Encoder(model).eval(), Decoder(model).eval()
    feature_names = ["mask_features"] + [f"multi_scale_features_{i}" for i in range(NUM_LEVELS)]
    encoder_path = os.path.join(out, "encoder.onnx")
    decoder_path = os.path.join(out, "decoder.onnx")
    example = torch.randn(1, 3, hp, wp)
    timings = {}
    with torch.no_grad():
        features = encoder(example)
        start = time.perf_counter()
        torch.onnx.export(
            encoder, (example,), encoder_path, input_names=["images"], output_names=feature_names,
            opset_version=OPSET, dynamo=False,
        )
        timings["encoder"] = time.perf_counter() - start
        grid = ssam.point_grids(EXPORT_BATCH, 0, 1)[0][:EXPORT_BATCH]
        points = prompts(grid, prep)
        masks, ious = decoder(*features, points)
        if masks.shape[1] != 6 or tuple(ious.shape[1:]) != (6,):
            raise ExportError(f"the decoder gives {masks.shape[1]} queries a prompt (masks {tuple(masks.shape)}); core3d expects six")
        decoder.low_res = tuple(int(d) for d in masks.shape[-2:])
        start = time.perf_counter()
        try:
            torch.onnx.export(
                decoder, (*features, points), decoder_path, input_names=feature_names + ["points"],
                output_names=["masks", "iou_predictions"],
                dynamic_axes={"points": {0: "B"}, "masks": {0: "B"}, "iou_predictions": {0: "B"}},
                opset_version=OPSET, dynamo=False,
            )
        except Exception as error:
            raise ExportError(f"the decoder does not export with a dynamic prompt axis: {type(error).__name__}: {error}") from error
        timings["decoder"] = time.perf_counter() - start
    low_res = decoder.low_res
    # The tracer leaves the outputs' dims symbolic (Reshape's shape is not folded); the file
    # says what they are: B, then fixed.
    declare_output_shapes(decoder_path, {"masks": ["B", 6, *low_res], "iou_predictions": ["B", 6]})
    feature_shapes = [tuple(f.shape) for f in features]
    if low_res != (hp // 4, wp // 4):
        print(f"note: the low-resolution masks are {low_res[0]}x{low_res[1]}, not Hp/4 x Wp/4")
    write_manifest(out, name, description, prep, ssam, feature_names, feature_shapes, low_res, encoder_path, decoder_path)
    return feature_names, feature_shapes, low_res, timings


def write_manifest(out, name, description, prep, ssam, feature_names, feature_shapes, low_res, encoder_path, decoder_path):
    hp, wp = prep["padded_size"]
    h_r, w_r = prep["image_size"]
    fmt = lambda values: ", ".join(f"{v:.9g}" for v in values)
    tensors = lambda indent: "".join(
        f"{indent}- {{name: {n}, dtype: float32, shape: {shape_text(s)}}}\n" for n, s in zip(feature_names, feature_shapes)
    )
    manifest = f"""# Written by tools/export_semantic_sam.py.
format: 1
name: {name}
description: {description}
files:
  - path: encoder.onnx
    sha256: {sha256(encoder_path)}
  - path: decoder.onnx
    sha256: {sha256(decoder_path)}
networks:
  - task: semantic_sam_encoder
    file: encoder.onnx
    inputs:
      - {{name: images, dtype: float32, shape: [1, 3, {hp}, {wp}]}}
    outputs:
{tensors("      ")}    resolution: [{hp}, {wp}]
    extra:
      # Semantic-SAM's prepare_image + evaluate_demo: resize the short side to short_side
      # (bicubic) -> image_size [h_r, w_r]; (pixel - mean) / std on the 0..255 scale; zero-pad
      # bottom/right to multiples of size_divisibility -> resolution.
      preprocess:
        resize: short_side
        short_side: {prep["short_side"]}
        interpolation: bicubic
        size_divisibility: {prep["size_divisibility"]}
        pixel_mean: [{fmt(prep["pixel_mean"])}]
        pixel_std: [{fmt(prep["pixel_std"])}]
        image_size: [{h_r}, {w_r}]
  - task: semantic_sam
    file: decoder.onnx
    inputs:
{tensors("      ")}      - {{name: points, dtype: float32, shape: [B, 4]}}
    outputs:
      - {{name: masks, dtype: float32, shape: [B, 6, {low_res[0]}, {low_res[1]}]}}
      - {{name: iou_predictions, dtype: float32, shape: [B, 6]}}
    extra:
      # points row: (x_n * w_r / Wp, y_n * h_r / Hp, 0.005 * w_r / Wp, 0.005 * h_r / Hp), (x_n, y_n)
      # the grid point normalised to the resized image. The prompts of one call attend to each
      # other: batch as SemanticSamAutomaticMaskGenerator does (points_per_batch 200, grid order).
      # Decoder query of granularity level 1..6 (coarse to fine), Semantic-SAM's prompt_switch.
      level_channels: [{", ".join(str(c) for c in level_channels(ssam))}]
      upscale: {{mode: bilinear, align_corners: false, to: [{hp}, {wp}], crop: [{h_r}, {w_r}]}}
"""
    with open(os.path.join(out, "model.yaml"), "w") as f:
        f.write(manifest)


def verify(model, ssam, prep, out, image_path, width, height):
    """ONNX Runtime against PyTorch on one image, and the PyTorch wrapper against evaluate_demo."""
    import onnxruntime as ort
    from PIL import Image

    if image_path and os.path.isfile(image_path):
        image = Image.open(image_path).convert("RGB")
        source = image_path
    else:
        if image_path:
            raise ExportError(f"no verification image {image_path}")
        yy, xx = np.mgrid[0:height, 0:width]
        image = Image.fromarray(np.stack([xx * 255 // width, yy * 255 // height, (xx + yy) % 256], -1).astype(np.uint8))
        source = "a synthetic gradient"
    if image.size != (width, height):
        image = image.resize((width, height), Image.BICUBIC)
        source += f" (resized to {width}x{height})"
    _, images = prepared(ssam, image)
    pixels = normalised_padded(ssam, model, images)
    encoder, decoder = Encoder(model).eval(), Decoder(model).eval()
    options = ort.SessionOptions()
    options.log_severity_level = 3
    enc = ort.InferenceSession(os.path.join(out, "encoder.onnx"), options, providers=["CPUExecutionProvider"])
    dec = ort.InferenceSession(os.path.join(out, "decoder.onnx"), options, providers=["CPUExecutionProvider"])
    print(f"verification image: {source}")
    with torch.no_grad():
        start = time.perf_counter()
        features = encoder(pixels)
        torch_encoder_s = time.perf_counter() - start
    start = time.perf_counter()
    ort_features = enc.run(None, {"images": pixels.numpy()})
    ort_encoder_s = time.perf_counter() - start
    print(f"encoder: PyTorch {torch_encoder_s:.2f} s, ONNX Runtime {ort_encoder_s:.2f} s")
    for meta, a, b in zip(enc.get_outputs(), features, ort_features):
        print(f"  {meta.name} {list(b.shape)}: max |ORT - PyTorch| = {np.abs(a.numpy() - b).max():.3g} (max |PyTorch| {a.abs().max():.3g})")
    grid = ssam.point_grids(8, 0, 1)[0]  # 64 points, SemanticSamAutomaticMaskGenerator's grid
    all_points = prompts(grid, prep)
    names = [i.name for i in dec.get_inputs()]
    worst = {"masks": 0.0, "iou_predictions": 0.0}
    for batch in (1, 3, 64):
        points = all_points[:batch]
        with torch.no_grad():
            masks, ious = decoder(*features, points)
        feeds = dict(zip(names, ort_features + [points.numpy()]))
        ort_masks, ort_ious = dec.run(None, feeds)
        if ort_masks.shape != tuple(masks.shape) or ort_ious.shape != tuple(ious.shape):
            raise ExportError(f"B={batch}: ONNX Runtime gave {ort_masks.shape}/{ort_ious.shape}, PyTorch {tuple(masks.shape)}/{tuple(ious.shape)}")
        dm, di = np.abs(ort_masks - masks.numpy()).max(), np.abs(ort_ious - ious.numpy()).max()
        worst["masks"], worst["iou_predictions"] = max(worst["masks"], dm), max(worst["iou_predictions"], di)
        print(
            f"decoder B={batch}: masks {list(ort_masks.shape)} max |ORT - PyTorch| = {dm:.3g} (max |logit| {masks.abs().max():.3g}), "
            f"iou_predictions {list(ort_ious.shape)} max diff = {di:.3g}"
        )
    # The wrapper against Semantic-SAM's own evaluate_demo (B = 64, all six queries in order).
    data = {"image": images, "height": images.shape[1], "width": images.shape[2]}
    grid_t = torch.as_tensor(np.asarray(grid), dtype=torch.float32)
    data["targets"] = [{"points": torch.cat([grid_t, grid_t.new_tensor([[0.005, 0.005]]).repeat(len(grid_t), 1)], -1),
                        "pb": grid_t.new_zeros(len(grid_t))}]
    with torch.no_grad():
        demo_masks, demo_ious = model.model.evaluate_demo([data], None, None, level=list(range(6)))
        masks, ious = decoder(*features, all_points)
        mine = upscale(masks, prep).flatten(0, 1)
    dm = (mine - demo_masks).abs().max().item()
    di = (ious - demo_ious.reshape(ious.shape)).abs().max().item()
    print(f"PyTorch wrapper + upscale vs evaluate_demo (B=64): masks max diff {dm:.3g}, IoUs max diff {di:.3g}")
    return worst, (dm, di)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--model-type", required=True, choices=sorted(CONFIGS), help="T (Swin-T) or L (Swin-L)")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", help="Semantic-SAM checkpoint (.pth) of that model type")
    source.add_argument("--random-init", action="store_true", help="random weights, for contract checks")
    parser.add_argument("--seed", type=int, default=0, help="torch seed for --random-init (default 0)")
    parser.add_argument("--out", required=True, help="model folder to write")
    parser.add_argument(
        "--image-size", default=DEFAULT_IMAGE_SIZE,
        help=f"frame size WIDTHxHEIGHT the model is exported for (default {DEFAULT_IMAGE_SIZE}, Replica)",
    )
    parser.add_argument("--semantic-sam-root", help="Semantic-SAM checkout (default: the importable semantic_sam package's)")
    parser.add_argument(
        "--verify-image", default=None,
        help="image for the ONNX-vs-PyTorch check (default: the repo's Replica frame, or a synthetic one)",
    )
    parser.add_argument("--no-verify", action="store_true", help="skip the ONNX Runtime check")
    parser.add_argument(
        "--save-weights", help="also save the state dict (semantic_sam_agreement.py --weights rebuilds the same model)"
    )
    args = parser.parse_args(argv)
    if args.seed != 0 and not args.random_init:
        parser.error("--seed only applies with --random-init")
    try:
        width, height = parse_size(args.image_size)
        ssam = import_semantic_sam(args.semantic_sam_root)
        print("Semantic-SAM from", ssam.root, "with patches:")
        for patch in ssam.patches:
            print("  -", patch)
        model = build_model(ssam, args.model_type, None if args.random_init else args.checkpoint, args.seed)
        print(f"Swin-{args.model_type}, weights fingerprint {weights_fingerprint(model)}")
        if args.save_weights:
            torch.save(model.state_dict(), args.save_weights)
            print(f"saved the state dict to {args.save_weights}")
        prep = preprocessing(ssam, model, width, height)
        name = f"semantic-sam-{args.model_type.lower()}" + ("-random" if args.random_init else "")
        weights = f"random weights (seed {args.seed})" if args.random_init else os.path.basename(args.checkpoint)
        description = (
            f"Semantic-SAM Swin-{args.model_type} ({weights}) image encoder and six-level interactive decoder, "
            f"for {width}x{height} frames"
        )
        start = time.perf_counter()
        names, shapes, low_res, timings = export(model, ssam, prep, args.out, name, description)
        total = time.perf_counter() - start
        print(f"wrote {args.out}: encoder.onnx, decoder.onnx, model.yaml (opset {OPSET}, {total:.1f} s: "
              f"encoder {timings['encoder']:.1f} s, decoder {timings['decoder']:.1f} s)")
        for file in ("encoder.onnx", "decoder.onnx"):
            print(f"  {file}: {os.path.getsize(os.path.join(args.out, file)) / 2**20:.1f} MiB")
        (h_r, w_r), (hp, wp) = prep["image_size"], prep["padded_size"]
        print(f"  image {width}x{height} -> resized {w_r}x{h_r} -> padded {wp}x{hp}")
        for n, s in zip(names, shapes):
            print(f"  {n}: {list(s)}")
        print(f"  masks: [B, 6, {low_res[0]}, {low_res[1]}], iou_predictions: [B, 6]; level_channels {level_channels(ssam)}")
        if not args.no_verify:
            image = args.verify_image or (DEFAULT_VERIFY_IMAGE if os.path.isfile(DEFAULT_VERIFY_IMAGE) else None)
            verify(model, ssam, prep, args.out, image, width, height)
    except ExportError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
