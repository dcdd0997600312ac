#!/usr/bin/env python3
"""Semantic-SAM's own automatic mask generator as the reference for core3d's Semantic-SAM masks.

Three modes, all on an image whose short side is already 640 (Semantic-SAM's prepare_image
resize is then the identity, on both sides):

  reference (default): runs SemanticSamAutomaticMaskGenerator in PyTorch (Semantic-SAM's code,
      patched to run on the CPU as tools/export_semantic_sam.py patches it) for each level 1..6
      alone, and writes per level
        level<L>.npz          score filters off: pred_iou_thresh -1e9, stability_score_thresh 0,
                              min_mask_region_area 0 (NMS at box_nms_thresh 0.7 stays on)
        level<L>_all.npz      filters off and box_nms_thresh 1.0 (NMS drops nothing): the mask
                              of every prompt; random weights give full-frame boxes, which NMS
                              at 0.7 collapses to one mask, so this is the stronger check
        level<L>_default.npz  Semantic-SAM's default filters: 0.88 / 0.92, min_mask_region_area 10
      with masks (N, H, W) bool, predicted_iou, stability_score, bbox_xywh (the generator's),
      bbox_xyxy (x1, y1 exclusive, as core3d's masks.json), area and point_coords (the prompt,
      normalised to the image), in the generator's order; plus summary.json (counts, params).
  --compare CORE3D_DIR --level L: reads what `core3d masks` wrote for the same image and level
      (masks.json and its mask_NNN.png files; see src/cli/masks.rs) and prints the masks on each
      side, the share of reference masks whose one-to-one match has pixel IoU >= 0.99, and the
      largest |difference| of predicted IoU and stability score over matched pairs; --filters
      all / default compare level<L>_all.npz / level<L>_default.npz instead (run core3d with
      the same settings: box_nms_thresh 1.0, or 0.88 / 0.92 and min_mask_region_area 10).
      core3d must batch the prompts as the generator does (points_per_batch 200, grid order):
      the decoder's prompts attend to each other, so the batches change the masks.
  --bench: seconds per frame of the PyTorch generator (all six levels in one generator, its
      default), median of --repeats, and of the encoder alone (backbone + pixel decoder).

    python tools/export_semantic_sam.py --model-type T --random-init --seed 0 --out /tmp/ssam-T-random \\
        --semantic-sam-root ~/src/Semantic-SAM
    python tools/semantic_sam_agreement.py --make-image examples/data/replica-office0-4f/results/frame000000.jpg \\
        --out /tmp/ssam-ref --semantic-sam-root ~/src/Semantic-SAM       # writes and uses image.png
    python tools/semantic_sam_agreement.py --out /tmp/ssam-ref --compare /tmp/core3d-masks-l1 --level 1

The weights: a random init with --seed N (default 0; the same weights as export_semantic_sam.py
--random-init --seed N, compare the printed fingerprints), --checkpoint FILE, or --weights FILE
(a state dict). --emulate-core3d MODEL_DIR --level L --emulate-out DIR does core3d's part in
Python from an exported folder (ONNX Runtime, model.yaml's contract, this tool's own grid,
batching, upscale, stability, filters and NMS) and writes a `core3d masks`-style folder: a
stand-in to test --compare and the contract before the Rust side exists. Needs the venv of
export_semantic_sam.py (torch, torchvision, detectron2-xyz, Semantic-SAM's checkout).
"""
import argparse
import json
import os
import statistics
import sys
import time

import numpy as np

LEVELS = [1, 2, 3, 4, 5, 6]
FILTERS = {
    # name: (pred_iou_thresh, stability_score_thresh, min_mask_region_area, box_nms_thresh);
    # a None box_nms_thresh is --box-nms-thresh (Semantic-SAM's 0.7).
    "off": (-1e9, 0.0, 0, None),
    # Filters and NMS off (NMS at 1.0 drops nothing: torchvision drops box IoU > threshold):
    # every prompt's mask, the strongest check (random weights give full-frame boxes, which
    # NMS at 0.7 collapses to one mask).
    "all": (-1e9, 0.0, 0, 1.0),
    "default": (0.88, 0.92, 10, None),  # SemanticSamAutomaticMaskGenerator's and the demo's
}
IOU_MATCH = 0.99


class AgreementError(Exception):
    """A problem the user can fix (paths, arguments, files that do not fit)."""


def reference_file(folder, level, filters):
    return os.path.join(folder, f"level{level}.npz" if filters == "off" else f"level{level}_{filters}.npz")


# --------------------------------------------------------------------------------------------
# PyTorch side.
# --------------------------------------------------------------------------------------------


def load_model(args):
    import torch
    import export_semantic_sam as exporter

    ssam = exporter.import_semantic_sam(args.semantic_sam_root)
    model = exporter.build_model(ssam, args.model_type, args.checkpoint, args.seed)
    if args.weights:
        if not os.path.isfile(args.weights):
            raise AgreementError(f"no weights file {args.weights}")
        model.load_state_dict(torch.load(args.weights, map_location="cpu"))
    return ssam, model, exporter.weights_fingerprint(model)


def load_image(ssam, path):
    """Semantic-SAM's prepare_image on `path`; checks the resize is the identity."""
    from PIL import Image

    if not os.path.isfile(path):
        raise AgreementError(f"no image {path}")
    original = np.asarray(Image.open(path).convert("RGB"))
    image_ori, images = ssam.prepare_image(path)
    if image_ori.shape != original.shape or not np.array_equal(image_ori, original):
        raise AgreementError(
            f"{path} is {original.shape[1]}x{original.shape[0]}: Semantic-SAM resizes it to "
            f"{image_ori.shape[1]}x{image_ori.shape[0]}; give an image whose short side is 640 "
            "(--make-image SRC writes one)"
        )
    return images


def make_image(ssam, source, out):
    """Writes Semantic-SAM's prepare_image(source) as a PNG (lossless): short side 640."""
    from PIL import Image

    if not os.path.isfile(source):
        raise AgreementError(f"no image {source}")
    image_ori, _ = ssam.prepare_image(source)
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "image.png")
    Image.fromarray(image_ori).save(path)
    print(f"wrote {path}: {image_ori.shape[1]}x{image_ori.shape[0]}, Semantic-SAM's prepare_image of {source}")
    return path


def generator(ssam, model, args, levels, filters):
    pred_iou, stability, min_area, nms = FILTERS[filters]
    if filters == "default":
        min_area = args.default_min_area
    if nms is None:
        nms = args.box_nms_thresh
    return ssam.Generator(
        model,
        points_per_side=args.points_per_side,
        points_per_batch=args.points_per_batch,
        pred_iou_thresh=pred_iou,
        stability_score_thresh=stability,
        box_nms_thresh=nms,
        min_mask_region_area=min_area,
        level=levels,
    ), {
        "points_per_side": args.points_per_side,
        "points_per_batch": args.points_per_batch,
        "pred_iou_thresh": pred_iou,
        "stability_score_thresh": stability,
        "box_nms_thresh": nms,
        "min_mask_region_area": min_area,
        "levels": levels,
    }


def records_arrays(records, height, width):
    """The generator's records as arrays (masks bool, scores, boxes)."""
    n = len(records)
    masks = np.zeros((n, height, width), dtype=bool)
    bbox_xyxy = np.zeros((n, 4), dtype=np.int64)
    for i, record in enumerate(records):
        masks[i] = record["segmentation"]
        ys, xs = np.nonzero(masks[i])
        if len(xs):
            bbox_xyxy[i] = [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1]
    return {
        "masks": masks,
        "predicted_iou": np.array([r["predicted_iou"] for r in records], dtype=np.float64),
        "stability_score": np.array([r["stability_score"] for r in records], dtype=np.float64),
        "bbox_xywh": np.array([r["bbox"] for r in records], dtype=np.float64).reshape(n, 4),
        "bbox_xyxy": bbox_xyxy,
        "area": masks.reshape(n, height * width).sum(1).astype(np.int64),
        "point_coords": np.array([r["point_coords"][0][:2] for r in records], dtype=np.float64).reshape(n, 2),
    }


def run_reference(args):
    import torch

    ssam, model, fingerprint = load_model(args)
    image = make_image(ssam, args.make_image, args.out) if args.make_image else args.image
    if image is None:
        raise AgreementError("give --image (short side 640) or --make-image SRC")
    images = load_image(ssam, image)
    height, width = images.shape[1:]
    os.makedirs(args.out, exist_ok=True)
    summary = {
        "image": os.path.abspath(image),
        "size": [int(width), int(height)],
        "model_type": args.model_type,
        "weights": args.checkpoint or args.weights or f"random-init seed {args.seed}",
        "weights_fingerprint": fingerprint,
        "torch_threads": torch.get_num_threads(),
        "patches": ssam.patches,
        "runs": [],
    }
    summary_path = os.path.join(args.out, "summary.json")
    if os.path.isfile(summary_path):  # keep the runs of an earlier call with the same image and weights
        with open(summary_path) as f:
            earlier = json.load(f)
        if earlier.get("image") == summary["image"] and earlier.get("weights_fingerprint") == fingerprint:
            summary["runs"] = earlier.get("runs", [])
    print(f"image {image} ({width}x{height}), weights {summary['weights']} (fingerprint {fingerprint})")
    for filters in args.filters:
        for level in args.levels:
            gen, params = generator(ssam, model, args, [level], filters)
            start = time.perf_counter()
            with torch.no_grad():
                records = gen.generate(images)
            seconds = time.perf_counter() - start
            arrays = records_arrays(records, height, width)
            path = reference_file(args.out, level, filters)
            np.savez_compressed(path, **arrays, params=json.dumps(params), level=level)
            line = {
                "level": level, "filters": filters, "file": os.path.basename(path), "masks": len(records),
                "seconds": round(seconds, 2), "params": params,
            }
            if records:
                line["predicted_iou"] = [float(arrays["predicted_iou"].min()), float(arrays["predicted_iou"].max())]
                line["stability_score"] = [float(arrays["stability_score"].min()), float(arrays["stability_score"].max())]
            summary["runs"] = [r for r in summary["runs"] if (r["level"], r["filters"]) != (level, filters)] + [line]
            print(f"level {level}, filters {filters}: {len(records)} masks ({seconds:.1f} s) -> {path}")
    summary["runs"].sort(key=lambda r: (list(FILTERS).index(r["filters"]), r["level"]))
    with open(summary_path, "w") as f:
        json.dump(summary, f, indent=2)
        f.write("\n")


def run_bench(args):
    import torch
    import export_semantic_sam as exporter

    ssam, model, _ = load_model(args)
    images = load_image(ssam, args.image or os.path.join(args.out, "image.png"))
    height, width = images.shape[1:]
    print(f"CPU, torch {torch.__version__}, {torch.get_num_threads()} threads; image {width}x{height}; "
          f"grid {args.points_per_side}x{args.points_per_side}, all six levels in one generator")
    encoder = exporter.Encoder(model).eval()
    pixels = exporter.normalised_padded(ssam, model, images)
    result = {"torch": torch.__version__, "threads": torch.get_num_threads(), "image": [width, height],
              "points_per_side": args.points_per_side}
    for filters in ("default", "off"):
        gen, _ = generator(ssam, model, args, list(LEVELS), filters)
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            with torch.no_grad():
                records = gen.generate(images)
            times.append(time.perf_counter() - start)
        print(f"generator, filters {filters}: median {statistics.median(times):.2f} s/frame "
              f"({', '.join(f'{t:.2f}' for t in times)}), {len(records)} masks")
        if filters == "off":
            result.update(generator_s=statistics.median(times), masks=len(records))
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        with torch.no_grad():
            encoder(pixels)
        times.append(time.perf_counter() - start)
    print(f"encoder only (backbone + pixel decoder, {pixels.shape[-1]}x{pixels.shape[-2]}): median "
          f"{statistics.median(times):.2f} s ({', '.join(f'{t:.2f}' for t in times)})")
    result["encoder_s"] = statistics.median(times)
    if args.json:
        # One line for `core3d bench masks` (src/bench/semantic_masks.rs), last on stdout.
        print(json.dumps(result))


# --------------------------------------------------------------------------------------------
# Compare mode (needs only numpy and Pillow).
# --------------------------------------------------------------------------------------------


def read_core3d(folder, level, shape):
    """core3d's masks of `level` from `core3d masks` output: (masks bool, scores, stabilities)."""
    from PIL import Image

    path = os.path.join(folder, "masks.json")
    if not os.path.isfile(path):
        raise AgreementError(f"no masks.json in {folder}: give the --out folder of `core3d masks`")
    with open(path) as f:
        report = json.load(f)
    entries = report.get("masks")
    if not isinstance(entries, list):
        raise AgreementError(f"{path}: no `masks` list")
    levels = sorted({e.get("level") for e in entries if "level" in e})
    chosen = [e for e in entries if e.get("level") == level]
    if entries and not chosen:
        raise AgreementError(f"{path}: no mask of level {level} (levels present: {levels}); core3d numbers levels 1..6")
    masks = np.zeros((len(chosen), *shape), dtype=bool)
    scores = np.zeros(len(chosen))
    stabilities = np.full(len(chosen), np.nan)
    for i, entry in enumerate(chosen):
        for key in ("file", "score"):
            if key not in entry:
                raise AgreementError(f"{path}: masks[{entries.index(entry)}] has no `{key}`")
        picture = np.asarray(Image.open(os.path.join(folder, entry["file"])))
        if picture.shape[:2] != shape:
            raise AgreementError(f"{entry['file']} is {picture.shape[1]}x{picture.shape[0]}, the reference image {shape[1]}x{shape[0]}")
        masks[i] = (picture if picture.ndim == 2 else picture[..., 0]) > 0
        scores[i] = float(entry["score"])
        if entry.get("stability") is not None:
            stabilities[i] = float(entry["stability"])
        if "area" in entry and int(entry["area"]) != int(masks[i].sum()):
            raise AgreementError(f"{path}: {entry['file']} has {int(masks[i].sum())} pixels but area {entry['area']}")
    return masks, scores, stabilities, report.get("params", {})


def pixel_ious(a, b):
    """Pixel IoU of every mask of a (N, H, W) with every mask of b (M, H, W)."""
    if len(a) == 0 or len(b) == 0:
        return np.zeros((len(a), len(b)))
    fa = a.reshape(len(a), -1).astype(np.float32)
    fb = b.reshape(len(b), -1).astype(np.float32)
    inter = fa @ fb.T
    union = fa.sum(1)[:, None] + fb.sum(1)[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1), 1.0)


def match(ious, score_gaps):
    """One-to-one pairs, greedily by pixel IoU (highest first), ties by the smaller score gap:
    random weights give near-identical masks for many prompts, so the scores break the ties."""
    order = sorted(((-ious[i, j], score_gaps[i, j], i, j) for i in range(ious.shape[0]) for j in range(ious.shape[1])))
    used_i, used_j, pairs = set(), set(), []
    for _, _, i, j in order:
        if i not in used_i and j not in used_j:
            used_i.add(i)
            used_j.add(j)
            pairs.append((i, j))
    return pairs


def grid_points(n):
    """An n x n grid normalised to [0, 1], cell centres 1/(2n) .. 1 - 1/(2n), x fastest (the
    generator's grid)."""
    centres = np.linspace(1 / (2 * n), 1 - 1 / (2 * n), n)
    xs, ys = np.meshgrid(centres, centres)
    return np.stack([xs.reshape(-1), ys.reshape(-1)], axis=1)


def stability(logits, offset):
    """|logits > offset| / |logits > -offset| per mask (the stability score's definition)."""
    inner = (logits > offset).flatten(1).sum(1)
    outer = (logits > -offset).flatten(1).sum(1)
    return inner.float() / outer.clamp(min=1).float()


def run_emulate(args):
    """core3d's part, in Python, from the exported folder and its model.yaml alone: writes what
    `core3d masks` would write, to test --compare and the contract before the Rust side exists."""
    import onnxruntime as ort
    import torch
    import yaml
    from PIL import Image
    from torch.nn import functional as F
    from torchvision.ops import batched_nms

    folder = args.emulate_core3d
    with open(os.path.join(folder, "model.yaml")) as f:
        manifest = yaml.safe_load(f)
    nets = {n["task"]: n for n in manifest["networks"]}
    if "semantic_sam_encoder" not in nets or "semantic_sam" not in nets:
        raise AgreementError(f"{folder}/model.yaml has no semantic_sam_encoder + semantic_sam networks")
    enc_spec, dec_spec = nets["semantic_sam_encoder"], nets["semantic_sam"]
    prep = enc_spec["extra"]["preprocess"]
    up = dec_spec["extra"]["upscale"]
    h_r, w_r = prep["image_size"]
    hp, wp = enc_spec["resolution"]
    pred_iou, stab_thresh, min_area, nms = FILTERS[args.filters[0]]
    if args.filters[0] == "default":
        min_area = args.default_min_area
    nms = args.box_nms_thresh if nms is None else nms
    image = Image.open(args.image or os.path.join(args.out, "image.png")).convert("RGB")
    if image.size != (w_r, h_r):
        raise AgreementError(f"the image is {image.size[0]}x{image.size[1]}; the emulation takes the resized size {w_r}x{h_r}")
    pixels = np.asarray(image, dtype=np.float32)
    pixels = (pixels - np.array(prep["pixel_mean"], np.float32)) / np.array(prep["pixel_std"], np.float32)
    padded = np.zeros((1, 3, hp, wp), np.float32)
    padded[0, :, :h_r, :w_r] = pixels.transpose(2, 0, 1)
    options = ort.SessionOptions()
    options.log_severity_level = 3
    enc = ort.InferenceSession(os.path.join(folder, enc_spec["file"]), options, providers=["CPUExecutionProvider"])
    dec = ort.InferenceSession(os.path.join(folder, dec_spec["file"]), options, providers=["CPUExecutionProvider"])
    features = enc.run(None, {enc_spec["inputs"][0]["name"]: padded})
    channel = dec_spec["extra"]["level_channels"][args.level - 1]
    grid = grid_points(args.points_per_side)
    size = np.array([w_r, h_r, w_r, h_r], np.float32)
    padded_size = np.array([wp, hp, wp, hp], np.float32)
    logits, scores = [], []
    for start in range(0, len(grid), args.points_per_batch):
        chunk = grid[start:start + args.points_per_batch]
        points = np.concatenate([chunk, np.full_like(chunk, 0.005)], 1).astype(np.float32) * size / padded_size
        feeds = {spec["name"]: value for spec, value in zip(dec_spec["inputs"], features + [points])}
        masks, ious = dec.run(None, feeds)
        low = torch.from_numpy(masks[:, channel:channel + 1])
        full = F.interpolate(low, size=tuple(up["to"]), mode=up["mode"], align_corners=up["align_corners"])
        logits.append(full[:, 0, :up["crop"][0], :up["crop"][1]])
        scores.append(torch.from_numpy(ious[:, channel]))
    logits, scores = torch.cat(logits), torch.cat(scores)
    stab = stability(logits, 1.0)
    keep = (scores > pred_iou) & (stab >= stab_thresh)
    logits, scores, stab = logits[keep], scores[keep], stab[keep]
    binary = logits > 0
    boxes = torch.zeros(len(binary), 4)
    for i, m in enumerate(binary):
        ys, xs = torch.nonzero(m, as_tuple=True)
        if len(xs):  # (x0, y0, x_max, y_max), max inclusive, as the generator's NMS boxes
            boxes[i] = torch.tensor([xs.min(), ys.min(), xs.max(), ys.max()], dtype=torch.float32)
    order = batched_nms(boxes, scores, torch.zeros(len(boxes)), nms) if len(boxes) else torch.zeros(0, dtype=torch.long)
    if min_area > 0 and len(order):
        raise AgreementError("the emulation does not do min_mask_region_area; masks passed the filters")
    out = args.emulate_out
    os.makedirs(out, exist_ok=True)
    entries = []
    for k, i in enumerate(order.tolist()):
        m = binary[i].numpy()
        ys, xs = np.nonzero(m)
        file = f"mask_{k:03d}.png"
        Image.fromarray(m.astype(np.uint8) * 255).save(os.path.join(out, file))
        entries.append({"file": file, "bbox": [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1] if len(xs) else [0, 0, 0, 0],
                        "area": int(m.sum()), "score": float(scores[i]), "level": args.level, "stability": float(stab[i])})
    params = {"model": folder, "levels": [args.level], "points_per_side": args.points_per_side, "points_per_batch": args.points_per_batch,
              "pred_iou_thresh": pred_iou, "stability_score_thresh": stab_thresh, "box_nms_thresh": nms, "min_mask_region_area": min_area,
              "emulated": "tools/semantic_sam_agreement.py --emulate-core3d (ONNX Runtime)"}
    with open(os.path.join(out, "masks.json"), "w") as f:
        json.dump({"params": params, "masks": entries}, f, indent=2)
        f.write("\n")
    print(f"wrote {out}: {len(entries)} masks (level {args.level}, decoder channel {channel}, filters {args.filters[0]})")


def run_compare(args):
    filters = args.filters[0]
    path = reference_file(args.out, args.level, filters)
    if not os.path.isfile(path):
        raise AgreementError(f"no reference {path}: run this tool without --compare first (--out {args.out})")
    ref = np.load(path)
    masks = ref["masks"]
    shape = tuple(masks.shape[1:]) if masks.ndim == 3 else None
    if shape is None or len(masks) == 0:
        with open(os.path.join(args.out, "summary.json")) as f:
            width, height = json.load(f)["size"]
        shape = (height, width)
    core_masks, core_scores, core_stability, core_params = read_core3d(args.compare, args.level, shape)
    print(f"level {args.level}, filters {filters} ({str(ref['params'])})")
    print(f"  core3d params: {json.dumps(core_params)}")
    ref_params = json.loads(str(ref["params"]))
    for key in ("points_per_side", "points_per_batch", "pred_iou_thresh", "stability_score_thresh", "box_nms_thresh", "min_mask_region_area"):
        if key in core_params and core_params[key] != ref_params[key]:
            print(f"  note: core3d ran {key} = {core_params[key]}, the reference {ref_params[key]}")
    print(f"  masks: Semantic-SAM (PyTorch) {len(masks)}, core3d {len(core_masks)}")
    if len(masks) == 0 or len(core_masks) == 0:
        print("  nothing to match")
        return 0
    ious = pixel_ious(masks, core_masks)
    gaps = np.abs(ref["predicted_iou"][:, None] - core_scores[None, :])
    pairs = match(ious, gaps)
    pair_ious = np.array([ious[i, j] for i, j in pairs])
    close = [(i, j) for i, j in pairs if ious[i, j] >= IOU_MATCH]
    print(f"  matched pairs: {len(pairs)}; pixel IoU >= {IOU_MATCH}: {len(close)} "
          f"= {len(close) / len(masks):.1%} of the reference masks (mean IoU {pair_ious.mean():.4f}, lowest {pair_ious.min():.4f})")
    for label, subset in (("all matched pairs", pairs), (f"pairs with IoU >= {IOU_MATCH}", close)):
        if not subset:
            continue
        score = max(abs(ref["predicted_iou"][i] - core_scores[j]) for i, j in subset)
        stab = [abs(ref["stability_score"][i] - core_stability[j]) for i, j in subset if not np.isnan(core_stability[j])]
        stab_text = f"{max(stab):.3g}" if stab else "n/a (core3d wrote no stability)"
        print(f"  {label}: largest |predicted IoU difference| {score:.3g}, largest |stability difference| {stab_text}")
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="/tmp/ssam-ref", help="reference folder (written, or read by --compare); default /tmp/ssam-ref")
    parser.add_argument("--image", help="image with short side 640 (default for --bench: <out>/image.png)")
    parser.add_argument("--make-image", metavar="SRC", help="write Semantic-SAM's prepare_image(SRC) as <out>/image.png and use it")
    parser.add_argument("--compare", metavar="CORE3D_DIR", help="compare `core3d masks` output with the reference")
    parser.add_argument("--level", type=int, choices=LEVELS, help="the level core3d ran (with --compare)")
    parser.add_argument("--bench", action="store_true", help="time the PyTorch generator and encoder")
    parser.add_argument("--json", action="store_true", help="with --bench: end with one JSON line of the numbers")
    parser.add_argument(
        "--emulate-core3d", metavar="MODEL_DIR",
        help="write what core3d would, from an exported folder via ONNX Runtime (to --emulate-out; needs --level)",
    )
    parser.add_argument("--emulate-out", metavar="DIR", help="output folder of --emulate-core3d")
    parser.add_argument("--repeats", type=int, default=3, help="--bench runs (median), default 3")
    parser.add_argument("--levels", type=int, nargs="+", default=LEVELS, choices=LEVELS, help="levels to write (default 1..6)")
    parser.add_argument(
        "--filters", nargs="+", default=["off", "all", "default"], choices=list(FILTERS),
        help="settings to write (default all three: off, all, default); with --compare one of them (default off)",
    )
    parser.add_argument("--points-per-side", type=int, default=8, help="prompt grid n x n (default 8; Semantic-SAM's 32)")
    parser.add_argument("--points-per-batch", type=int, default=200, help="prompts a decoder call (Semantic-SAM's default 200)")
    parser.add_argument("--box-nms-thresh", type=float, default=0.7, help="NMS box IoU (Semantic-SAM's default 0.7)")
    parser.add_argument("--default-min-area", type=int, default=10, help="min_mask_region_area with --filters default (default 10)")
    parser.add_argument("--model-type", default="T", choices=["T", "L"], help="Swin-T or Swin-L config (default T)")
    weights = parser.add_mutually_exclusive_group()
    weights.add_argument("--checkpoint", help="Semantic-SAM checkpoint (.pth)")
    weights.add_argument("--weights", help="a state dict of the model type (export_semantic_sam.py --save-weights)")
    parser.add_argument("--seed", type=int, default=0, help="torch seed of the random init (default 0)")
    parser.add_argument("--semantic-sam-root", help="Semantic-SAM checkout (as export_semantic_sam.py)")
    args = parser.parse_args(argv)
    if sum(bool(m) for m in (args.compare, args.bench, args.emulate_core3d)) > 1:
        parser.error("--compare, --bench and --emulate-core3d are separate modes")
    if (args.compare or args.emulate_core3d) and args.level is None:
        parser.error("--compare and --emulate-core3d need --level L")
    if args.emulate_core3d and not args.emulate_out:
        parser.error("--emulate-core3d needs --emulate-out DIR")
    if (args.compare or args.emulate_core3d) and len(args.filters) > 1:
        if "--filters" in (argv or sys.argv):
            parser.error("--compare and --emulate-core3d take one --filters value")
        args.filters = ["off"]
    try:
        if args.compare:
            return run_compare(args)
        if args.emulate_core3d:
            run_emulate(args)
            return 0
        if args.bench:
            run_bench(args)
        else:
            run_reference(args)
    except AgreementError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except Exception as error:  # ExportError from the exporter's import helpers
        if type(error).__name__ == "ExportError":
            print(f"error: {error}", file=sys.stderr)
            return 2
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
