//! `core3d bench backproject`: the back-projector on rendered synthetic frames with their
//! ground-truth instance masks, against two baselines measured on the same masks in the same
//! run: a lift-only pass (every mask pixel to a world point, nothing else: the floor), and
//! the path a user would otherwise take, ConceptGraphs' per-mask Open3D `voxel_down_sample` +
//! `cluster_dbscan` with the same voxel size, eps and min points. The Open3D side runs in a
//! Python that has `open3d` (PyPI `open3d-cpu`, which needs Debian's `libusb-1.0-0`), named by
//! `CORE3D_OPEN3D_PYTHON`; without it (unset, a path that does not run, or a Python lacking `open3d`) the report says "Open3D absent" and why, and the core3d rows stand. It is handed the lifted points
//! (lifting and colours are not timed there, which favours it).

use super::machine;
use anyhow::{bail, Context, Result};
use core3d_api::{Frame, Mask};
use core3d_operators::back_projector::{lift, BackProjector, BackProjectorParams};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub const OPEN3D_PYTHON_VAR: &str = "CORE3D_OPEN3D_PYTHON";
const WIDTH: u32 = 1200;
const HEIGHT: u32 = 680;
const FRAMES: u32 = 6;
const REPEATS: usize = 3;

/// One frame's masks, one per visible instance, as the oracle mask generator makes them.
fn instance_masks(frame: &Frame, instance: &[u16]) -> Vec<Mask> {
    let mut pixels: BTreeMap<u16, Vec<(u32, u32)>> = BTreeMap::new();
    for y in 0..frame.height {
        for x in 0..frame.width {
            let value = instance[(y * frame.width + x) as usize];
            if value > 0 && frame.depth_at(x, y) > 0.0 {
                pixels.entry(value).or_default().push((x, y));
            }
        }
    }
    pixels
        .values()
        .filter(|p| p.len() >= 50)
        .filter_map(|p| Mask::from_pixels(p, 1.0, 0))
        .collect()
}

/// Best of `REPEATS` runs of `work`.
fn best_of<T>(mut work: impl FnMut() -> T) -> (Duration, T) {
    let mut best = Duration::MAX;
    let mut result = None;
    for _ in 0..REPEATS {
        let started = Instant::now();
        let value = work();
        best = best.min(started.elapsed());
        result = Some(value);
    }
    (best, result.expect("REPEATS > 0"))
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}

const OPEN3D_SCRIPT: &str = r#"
import json, struct, sys, time
import numpy as np
import open3d as o3d
path, voxel, eps, min_points, min_segment, repeats = sys.argv[1:7]
voxel, eps, min_points, min_segment, repeats = float(voxel), float(eps), int(min_points), int(min_segment), int(repeats)
o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
data = open(path, "rb").read()
offset = 0
def u32():
    global offset
    value = struct.unpack_from("<I", data, offset)[0]
    offset += 4
    return value
result = []
for _ in range(u32()):
    masks = []
    for _ in range(u32()):
        n = u32()
        masks.append(np.frombuffer(data, dtype="<f4", count=3 * n, offset=offset).reshape(-1, 3).astype(np.float64))
        offset += 12 * n
    best, segments = float("inf"), 0
    for _ in range(repeats):
        started = time.perf_counter()
        segments = 0
        for points in masks:
            cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
            down = cloud.voxel_down_sample(voxel)
            labels = np.asarray(down.cluster_dbscan(eps=eps, min_points=min_points))
            if labels.size and labels.max() >= 0:
                segments += int((np.bincount(labels[labels >= 0]) >= min_segment).sum())
        best = min(best, time.perf_counter() - started)
    result.append({"seconds": best, "segments": segments})
print(json.dumps({"version": o3d.__version__, "frames": result}))
"#;

#[derive(serde::Deserialize)]
struct Open3dFrame {
    seconds: f64,
    segments: usize,
}

#[derive(serde::Deserialize)]
struct Open3dReport {
    version: String,
    frames: Vec<Open3dFrame>,
}

/// Runs the Open3D reference over the lifted points of every frame's masks.
fn open3d_reference(
    python: &Path,
    lifted: &[Vec<Vec<f32>>],
    params: &BackProjectorParams,
) -> Result<Open3dReport> {
    let dir = std::env::temp_dir().join(format!("core3d-bench-backproject-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let result = open3d_in(&dir, python, lifted, params);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn open3d_in(
    dir: &Path,
    python: &Path,
    lifted: &[Vec<Vec<f32>>],
    params: &BackProjectorParams,
) -> Result<Open3dReport> {
    let data = dir.join("masks.bin");
    let mut writer = std::io::BufWriter::new(std::fs::File::create(&data)?);
    writer.write_all(&(lifted.len() as u32).to_le_bytes())?;
    for masks in lifted {
        writer.write_all(&(masks.len() as u32).to_le_bytes())?;
        for points in masks {
            writer.write_all(&((points.len() / 3) as u32).to_le_bytes())?;
            for value in points {
                writer.write_all(&value.to_le_bytes())?;
            }
        }
    }
    writer.flush()?;
    drop(writer);
    let script = dir.join("open3d_reference.py");
    std::fs::write(&script, OPEN3D_SCRIPT)?;
    let output = std::process::Command::new(python)
        .arg(&script)
        .arg(&data)
        .arg(params.voxel_size.to_string())
        .arg(params.dbscan_eps.to_string())
        .arg(params.dbscan_min_points.to_string())
        .arg(params.min_segment_points.to_string())
        .arg(REPEATS.to_string())
        .output()
        .with_context(|| format!("cannot run {}", python.display()))?;
    if !output.status.success() {
        bail!(
            "the Open3D reference failed ({}): {}",
            python.display(),
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    serde_json::from_slice(&output.stdout).context("cannot read the Open3D reference's report")
}

pub fn run() -> Result<String> {
    let params = BackProjectorParams::default();
    let projector = BackProjector {
        params: params.clone(),
    };
    let mut lift_ms = Vec::new();
    let mut core3d_ms = Vec::new();
    let mut core3d_segments = Vec::new();
    let mut lifted_points = Vec::new();
    let mut mask_count = 0;
    for step in 0..FRAMES {
        // Spread over the camera's circle (the recording has 60 frames).
        let (frame, instance) = crate::synth::render_frame(0, step * 10, 60, WIDTH, HEIGHT);
        let masks = instance_masks(&frame, &instance);
        mask_count += masks.len();
        let (lift_time, points) = best_of(|| {
            masks
                .iter()
                .map(|mask| lift(&frame, mask).points)
                .collect::<Vec<_>>()
        });
        let (split_time, segments) = best_of(|| {
            masks
                .iter()
                .map(|mask| projector.split(&frame, mask).len())
                .sum::<usize>()
        });
        lift_ms.push(lift_time.as_secs_f64() * 1e3);
        core3d_ms.push(split_time.as_secs_f64() * 1e3);
        core3d_segments.push(segments);
        lifted_points.push(points);
    }
    let (lift, core3d) = (median(lift_ms), median(core3d_ms));
    let mut text = String::new();
    let _ = writeln!(
        text,
        "backproject: {FRAMES} synthetic {WIDTH}x{HEIGHT} frames, {mask_count} ground-truth masks, voxel {} m, eps {} m, min points {} ({})",
        params.voxel_size,
        params.dbscan_eps,
        params.dbscan_min_points,
        machine()
    );
    let _ = writeln!(
        text,
        "  core3d back_projector          {core3d:>9.1} ms/frame p50  ({} segments)",
        core3d_segments.iter().sum::<usize>()
    );
    let _ = writeln!(
        text,
        "  baseline: lift only            {lift:>9.1} ms/frame p50   core3d/lift = {:.1} (target <= 10: {})",
        core3d / lift,
        super::met(core3d / lift <= 10.0)
    );
    let python = std::env::var_os(OPEN3D_PYTHON_VAR).map(PathBuf::from);
    text.push_str(&open3d_row(
        python.as_deref(),
        &lifted_points,
        &params,
        core3d,
    ));
    Ok(text)
}

/// Why `python` cannot run the Open3D reference (it does not start, or has no `open3d`), or
/// `None` when it can.
fn open3d_absent(python: &Path) -> Option<String> {
    match std::process::Command::new(python)
        .args(["-c", "import open3d"])
        .output()
    {
        Err(error) => Some(format!("cannot run {}: {error}", python.display())),
        Ok(output) if !output.status.success() => {
            let stderr = String::from_utf8_lossy(&output.stderr);
            let reason = stderr
                .trim()
                .lines()
                .last()
                .unwrap_or("no message")
                .to_owned();
            Some(format!(
                "{} cannot import open3d: {reason}",
                python.display()
            ))
        }
        Ok(_) => None,
    }
}

/// The report's Open3D row: the measured ratio, or why the reference did not run. An absent
/// or broken Open3D never stops the bench: the core3d rows above stand on their own.
fn open3d_row(
    python: Option<&Path>,
    lifted: &[Vec<Vec<f32>>],
    params: &BackProjectorParams,
    core3d_ms: f64,
) -> String {
    let Some(python) = python else {
        return format!(
            "  baseline: Open3D absent (ConceptGraphs path not run): set {OPEN3D_PYTHON_VAR} to a Python with open3d (pip install open3d-cpu; apt-get install libusb-1.0-0)\n"
        );
    };
    if let Some(reason) = open3d_absent(python) {
        return format!(
            "  baseline: Open3D absent (ConceptGraphs path not run): {reason} ({OPEN3D_PYTHON_VAR}; pip install open3d-cpu; apt-get install libusb-1.0-0)\n"
        );
    }
    match open3d_reference(python, lifted, params) {
        Err(error) => format!("  baseline: Open3D reference FAILED: {error:#}\n"),
        Ok(report) => {
            let open3d = median(report.frames.iter().map(|f| f.seconds * 1e3).collect());
            let segments: usize = report.frames.iter().map(|f| f.segments).sum();
            format!(
                "  baseline: Open3D {} voxel_down_sample + cluster_dbscan {open3d:>9.1} ms/frame p50  ({segments} segments)   Open3D/core3d = {:.1}x (target >= 10: {})\n",
                report.version,
                open3d / core3d_ms,
                super::met(open3d / core3d_ms >= 10.0)
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_cloud() -> Vec<Vec<Vec<f32>>> {
        vec![vec![vec![0.0, 0.0, 1.0, 0.01, 0.0, 1.0]]]
    }

    #[test]
    fn a_missing_python_reads_as_open3d_absent() {
        let path = Path::new("/nonexistent/core3d-test/python");
        let row = open3d_row(
            Some(path),
            &one_cloud(),
            &BackProjectorParams::default(),
            1.0,
        );
        assert!(row.contains("Open3D absent"), "{row}");
        assert!(
            row.contains("cannot run /nonexistent/core3d-test/python"),
            "{row}"
        );
    }

    #[test]
    fn a_python_without_open3d_reads_as_open3d_absent() {
        // A stand-in Python that fails `import open3d` the way CPython does, whatever Python
        // packages this machine has.
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let python = dir.path().join("python");
        std::fs::write(
            &python,
            "#!/bin/sh\ncase \"$*\" in\n  *'import open3d'*)\n    echo 'Traceback (most recent call last):' >&2\n    echo \"ModuleNotFoundError: No module named 'open3d'\" >&2\n    exit 1;;\nesac\nexit 0\n",
        )
        .unwrap();
        std::fs::set_permissions(&python, std::fs::Permissions::from_mode(0o755)).unwrap();
        let row = open3d_row(
            Some(&python),
            &one_cloud(),
            &BackProjectorParams::default(),
            1.0,
        );
        assert!(row.contains("Open3D absent"), "{row}");
        assert!(row.contains("cannot import open3d"), "{row}");
        // The reason is the last line of the import's stderr.
        assert!(
            row.contains("ModuleNotFoundError: No module named 'open3d'"),
            "{row}"
        );
        assert!(!row.contains("Traceback"), "{row}");
    }

    #[test]
    fn no_variable_reads_as_open3d_absent() {
        let row = open3d_row(None, &one_cloud(), &BackProjectorParams::default(), 1.0);
        assert!(row.contains("Open3D absent"), "{row}");
        assert!(row.contains(OPEN3D_PYTHON_VAR), "{row}");
    }
}
