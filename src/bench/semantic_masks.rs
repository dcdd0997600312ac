//! The Semantic-SAM half of `core3d bench masks`: core3d's Semantic-SAM (ONNX Runtime) against
//! Semantic-SAM's own `SemanticSamAutomaticMaskGenerator` (PyTorch), on the same image, the same
//! random weights (Swin-T, seed 0) and the same 16 x 16 grid, median of 3 each, both in this
//! run. Like for like, core3d runs Semantic-SAM's procedure (all six levels' candidates, one box
//! NMS, batches of 200) on its decoder; the paper's progressive procedure
//! (`mask_generator/semantic_sam`: NMS within each level, the tau_k filter) is timed beside it.
//! Random weights predict IoUs near 0.05, so the score filters are off on both sides
//! (pred_iou_thresh / tau_cer and the stability threshold), NMS at 0.7, no small-region
//! clean-up.
//!
//! The image: the bundled Replica frame resized as Semantic-SAM's `prepare_image` does (short
//! side 640, Pillow's bicubic: 1129 x 640), so neither side resizes. The model folder:
//! `$CORE3D_BENCH_SEMANTIC_SAM`, else `target/bench-models/semantic-sam-t-random`, built on
//! demand by `$CORE3D_TORCH_PYTHON tools/export_semantic_sam.py --random-init`; the PyTorch side
//! runs `tools/semantic_sam_agreement.py --bench` with the same Python. Semantic-SAM's checkout:
//! `$CORE3D_SEMANTIC_SAM_ROOT` (docs/models.md).

use anyhow::{bail, Context, Result};
use core3d_models::resample::{resize_rgb, Filter};
use core3d_models::sam::semantic::short_side_shape;
use core3d_models::sam::{open_granularity, SemanticSamParams};
use core3d_models::SessionParams;
use core3d_operators::mask_generator::automatic::{ProgressiveSettings, SamAmgSettings};
use std::ffi::OsString;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

const FRAME: &str = "examples/data/replica-office0-4f/results/frame000000.jpg";
const GRID: u32 = 16;
const REPEATS: usize = 3;
const FOLDER: &str = "target/bench-models/semantic-sam-t-random";
const IMAGE: &str = "target/bench-models/replica-640.png";

fn torch_python() -> Result<OsString> {
    std::env::var_os("CORE3D_TORCH_PYTHON").context(
        "set CORE3D_TORCH_PYTHON to a Python with torch, Semantic-SAM's checkout and its \
         detectron2 fork (docs/models.md, \"Exporting Semantic-SAM\")",
    )
}

/// `--semantic-sam-root DIR` when `$CORE3D_SEMANTIC_SAM_ROOT` is set.
fn root_args() -> Vec<OsString> {
    match std::env::var_os("CORE3D_SEMANTIC_SAM_ROOT") {
        Some(root) => vec!["--semantic-sam-root".into(), root],
        None => Vec::new(),
    }
}

fn model_folder() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os("CORE3D_BENCH_SEMANTIC_SAM") {
        return Ok(PathBuf::from(dir));
    }
    let dir = Path::new(FOLDER);
    if dir.join("model.yaml").is_file() {
        return Ok(dir.to_path_buf());
    }
    eprintln!(
        "building {} (random-weight Semantic-SAM Swin-T)",
        dir.display()
    );
    let status = Command::new(torch_python()?)
        .args([
            "tools/export_semantic_sam.py",
            "--model-type",
            "T",
            "--random-init",
            "--seed",
            "0",
            "--out",
        ])
        .arg(dir)
        .args(root_args())
        .status()
        .context("cannot run tools/export_semantic_sam.py")?;
    if !status.success() {
        bail!("tools/export_semantic_sam.py failed ({status})");
    }
    Ok(dir.to_path_buf())
}

/// The Replica frame as Semantic-SAM prepares it, written for the PyTorch side too.
fn prepared_image() -> Result<(Vec<u8>, u32, u32)> {
    let frame = image::open(FRAME)
        .with_context(|| format!("cannot read {FRAME}"))?
        .to_rgb8();
    let (width, height) = frame.dimensions();
    let (new_h, new_w) = short_side_shape(height, width, 640);
    let rgb = resize_rgb(
        frame.as_raw(),
        width as usize,
        height as usize,
        [new_w as usize, new_h as usize],
        Filter::Bicubic,
    );
    let picture = image::RgbImage::from_raw(new_w, new_h, rgb.clone())
        .context("the resized frame does not fit its size")?;
    std::fs::create_dir_all("target/bench-models")?;
    picture
        .save(IMAGE)
        .with_context(|| format!("cannot write {IMAGE}"))?;
    Ok((rgb, new_w, new_h))
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Seconds per frame and masks of the PyTorch generator (filters off), the encoder's seconds
/// and torch's version, from the tool's `--json` line.
fn pytorch_side() -> Result<(f64, f64, usize, String)> {
    let output = Command::new(torch_python()?)
        .args([
            "-W",
            "ignore",
            "tools/semantic_sam_agreement.py",
            "--bench",
            "--json",
            "--image",
            IMAGE,
        ])
        .args([
            "--points-per-side",
            &GRID.to_string(),
            "--repeats",
            &REPEATS.to_string(),
        ])
        .args(["--model-type", "T", "--seed", "0"])
        .args(root_args())
        .output()
        .context("cannot run tools/semantic_sam_agreement.py")?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    if !output.status.success() {
        bail!(
            "tools/semantic_sam_agreement.py --bench failed ({}): {}{}",
            output.status,
            stdout,
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let line = stdout
        .lines()
        .rev()
        .find(|line| line.starts_with('{'))
        .context("tools/semantic_sam_agreement.py --bench --json printed no JSON line")?;
    let value: serde_json::Value = serde_json::from_str(line)?;
    let field = |name: &str| {
        value[name]
            .as_f64()
            .with_context(|| format!("the bench JSON has no `{name}`: {line}"))
    };
    Ok((
        field("generator_s")?,
        field("encoder_s")?,
        field("masks")? as usize,
        value["torch"].as_str().unwrap_or("?").to_string(),
    ))
}

/// The section of the report.
pub fn run(report: &mut String) -> Result<()> {
    let folder = model_folder()?;
    let (rgb, width, height) = prepared_image()?;
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let params = SemanticSamParams {
        session: SessionParams {
            model: folder.display().to_string(),
            intra_op_threads: threads,
            ..SemanticSamParams::default().session
        },
        generator: ProgressiveSettings {
            points_per_side: GRID,
            certainty_threshold: 0.0,
            stability_score_thresh: 0.0,
            ..ProgressiveSettings::default()
        },
        ..SemanticSamParams::default()
    };
    let semantic_sams_procedure = SamAmgSettings {
        points_per_side: GRID,
        points_per_batch: params.generator.points_per_batch,
        pred_iou_thresh: 0.0,
        stability_score_thresh: 0.0,
        min_mask_region_area: 0,
        ..SamAmgSettings::default()
    };
    let mut pair = open_granularity(&params)?;
    let levels = pair.level_channels().to_vec();
    let (mut one_nms, mut progressive) = (Vec::new(), Vec::new());
    let (mut one_nms_masks, mut progressive_masks) = (0, 0);
    for _ in 0..REPEATS {
        let started = Instant::now();
        let (found, _) = pair.with_frame(&rgb, width, height, |decoder| {
            semantic_sams_procedure.generate(decoder, width, height)
        })?;
        one_nms.push(started.elapsed().as_secs_f64());
        one_nms_masks = found.len();
        let started = Instant::now();
        let (found, _) = pair.with_frame(&rgb, width, height, |decoder| {
            params.generator.generate(decoder, &levels, width, height)
        })?;
        progressive.push(started.elapsed().as_secs_f64());
        progressive_masks = found.len();
    }
    let times = |values: &[f64]| {
        values
            .iter()
            .map(|t| format!("{t:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let core3d_s = median(one_nms.clone());
    let (torch_s, torch_encoder_s, torch_masks, torch) = pytorch_side()?;
    writeln!(
        report,
        "masks: Semantic-SAM Swin-T (random weights, seed 0; {}), {width}x{height} Replica frame (Semantic-SAM's prepare_image), grid {GRID}x{GRID}, six levels, score filters off, NMS 0.7, median of {REPEATS}, {}",
        folder.display(),
        super::machine()
    )?;
    writeln!(
        report,
        "  core3d (ONNX Runtime, {threads} threads, encoder included), Semantic-SAM's procedure: {core3d_s:.2} s/frame ({}), {one_nms_masks} masks",
        times(&one_nms)
    )?;
    writeln!(
        report,
        "  core3d, the paper's progressive procedure (mask_generator/semantic_sam): {:.2} s/frame ({}), {progressive_masks} masks",
        median(progressive.clone()),
        times(&progressive)
    )?;
    writeln!(
        report,
        "  Semantic-SAM's SemanticSamAutomaticMaskGenerator (PyTorch {torch}, CPU; one NMS over all levels): {torch_s:.2} s/frame, {torch_masks} masks (encoder alone {torch_encoder_s:.2} s)"
    )?;
    writeln!(
        report,
        "  PyTorch / core3d (the same procedure): {:.2}x",
        torch_s / core3d_s
    )?;
    Ok(())
}
