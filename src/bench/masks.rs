//! `core3d bench masks`: SAM automatic masks on one bundled Replica frame (1200 x 680) with a
//! random-weight SAM vit_b (the real architecture, exported by `tools/export_sam.py
//! --random-init`): decoder calls per second and masks per frame at points_per_side 16 and 32,
//! and the share of the generator's wall time spent outside onnxruntime (preprocessing,
//! stability scores, binarising, NMS; target <= 10%).
//!
//! The model folder: `$CORE3D_BENCH_SAM`, else `target/bench-models/sam-vit-b-random`, built on
//! demand with `$CORE3D_TORCH_PYTHON tools/export_sam.py --random-init` (a Python with torch
//! and segment-anything, outside the project's venv; docs/models.md).

use anyhow::{bail, Context, Result};
use core3d_models::sam::networks::SamPair;
use core3d_models::{Manifest, SessionConfig, Task};
use core3d_operators::mask_generator::automatic::SamAmgSettings;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

const FRAME: &str = "examples/data/replica-office0-4f/results/frame000000.jpg";

fn model_folder() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os("CORE3D_BENCH_SAM") {
        return Ok(PathBuf::from(dir));
    }
    let dir = Path::new("target/bench-models/sam-vit-b-random");
    if dir.join("model.yaml").is_file() {
        return Ok(dir.to_path_buf());
    }
    let Some(python) = std::env::var_os("CORE3D_TORCH_PYTHON") else {
        bail!(
            "no SAM model for the benchmark: set CORE3D_BENCH_SAM to a folder written by \
             tools/export_sam.py, or CORE3D_TORCH_PYTHON to a Python with torch and \
             segment-anything to build {} on demand (docs/models.md)",
            dir.display()
        );
    };
    eprintln!("building {} (random-weight SAM vit_b)", dir.display());
    let status = std::process::Command::new(python)
        .args(["tools/export_sam.py", "--random-init", "--out"])
        .arg(dir)
        .status()
        .context("cannot run tools/export_sam.py")?;
    if !status.success() {
        bail!("tools/export_sam.py failed ({status})");
    }
    Ok(dir.to_path_buf())
}

/// The benchmark report: SAM's section and Semantic-SAM's (`semantic_masks.rs`); a section
/// whose model or Python is missing says why, and the benchmark fails when neither ran.
pub fn run() -> Result<String> {
    let mut report = String::new();
    let sam = sam_section(&mut report);
    if let Err(error) = &sam {
        writeln!(report, "masks: SAM not run: {error:#}")?;
    }
    let semantic = super::semantic_masks::run(&mut report);
    if let Err(error) = &semantic {
        writeln!(report, "masks: Semantic-SAM not run: {error:#}")?;
    }
    if sam.is_err() && semantic.is_err() {
        bail!("{report}neither section could run");
    }
    Ok(report)
}

fn sam_section(report: &mut String) -> Result<()> {
    let folder = model_folder()?;
    let manifest = Manifest::load(&folder)?;
    let image = image::open(FRAME)
        .with_context(|| format!("cannot read {FRAME}"))?
        .to_rgb8();
    let (width, height) = image.dimensions();
    let rgb = image.into_raw();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let config = SessionConfig {
        intra_op_threads: threads,
        ..SessionConfig::default()
    };
    writeln!(
        report,
        "masks: SAM automatic masks, {} ({}), one {width}x{height} Replica frame, {threads} onnxruntime threads, {}",
        manifest.name,
        folder.display(),
        super::machine()
    )?;
    // Random weights predict low IoUs: the permissive setting keeps every candidate, so the
    // post-processing does its most work; the SAM defaults show what a real run filters.
    let settings = [
        ("SAM defaults", SamAmgSettings::default()),
        (
            "every candidate kept",
            SamAmgSettings {
                pred_iou_thresh: f32::MIN,
                stability_score_thresh: f32::MIN,
                ..SamAmgSettings::default()
            },
        ),
    ];
    for points_per_side in [16u32, 32] {
        for (name, base) in &settings {
            let settings = SamAmgSettings {
                points_per_side,
                ..base.clone()
            };
            let mut pair = SamPair::open(&manifest, Task::SamDecoder, &config)?;
            let started = Instant::now();
            let before = pair.run_time();
            let mut decoder = pair.encode(&rgb, width, height)?;
            let encoded = started.elapsed();
            let (masks, counts) = settings.generate(&mut decoder, width, height)?;
            let wall = started.elapsed();
            let inside = pair.run_time() - before;
            let decode_wall = (wall - encoded).as_secs_f64();
            writeln!(
                report,
                "  points_per_side {points_per_side:>2}, {name:<21}: {:>4} decoder calls ({} prompts) at {:.2} calls/s, {:>4} masks/frame, frame {:.2} s (encoder {:.2} s); outside onnxruntime {:.1}% (target <= 10%)",
                counts.calls,
                counts.prompts,
                counts.calls as f64 / decode_wall,
                masks.len(),
                wall.as_secs_f64(),
                encoded.as_secs_f64(),
                100.0 * (1.0 - inside.as_secs_f64() / wall.as_secs_f64())
            )?;
        }
    }
    Ok(())
}
