//! Shared by the model tests: the tiny models and the independent reference (onnxruntime-python
//! in the project venv that scripts/setup provisions).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn repo_root() -> PathBuf {
    core3d_test_support::root()
}

pub fn clip_tiny() -> PathBuf {
    repo_root().join("tests/models/clip-tiny")
}

/// The venv's Python, or a failure telling the user to provision it.
pub fn python() -> PathBuf {
    core3d_test_support::python(&["onnxruntime", "numpy"])
}

/// Runs a Python `script` with `args` in the venv and returns what it printed; a failure
/// shows its stderr followed by `hint`.
pub fn run_python_script(script: &str, args: &[&str], hint: &str) -> Vec<u8> {
    let output = Command::new(python())
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}{hint}",
        String::from_utf8_lossy(&output.stderr)
    );
    output.stdout
}

/// Runs `network` (an ONNX file) in onnxruntime-python on one input tensor, returns the first
/// output as f32.
pub fn reference_run(
    network: &Path,
    input_name: &str,
    shape: &[usize],
    data: Reference<'_>,
) -> Vec<f32> {
    let dir = tempfile::tempdir().unwrap();
    let input_path = dir.path().join("input.bin");
    let output_path = dir.path().join("output.bin");
    let (bytes, dtype): (Vec<u8>, &str) = match data {
        Reference::F32(values) => (
            values.iter().flat_map(|v| v.to_le_bytes()).collect(),
            "float32",
        ),
        Reference::I64(values) => (
            values.iter().flat_map(|v| v.to_le_bytes()).collect(),
            "int64",
        ),
    };
    std::fs::write(&input_path, bytes).unwrap();
    let shape_text: Vec<String> = shape.iter().map(usize::to_string).collect();
    let script = r#"
import sys, numpy as np, onnxruntime as ort
model, name, dtype, shape, src, dst = sys.argv[1:7]
x = np.fromfile(src, dtype=np.dtype(dtype).newbyteorder('<')).reshape([int(s) for s in shape.split(',')])
session = ort.InferenceSession(model, providers=['CPUExecutionProvider'])
out = session.run(None, {name: x})[0].astype('<f4')
out.tofile(dst)
"#;
    let status = Command::new(python())
        .args(["-c", script])
        .arg(network)
        .arg(input_name)
        .arg(dtype)
        .arg(shape_text.join(","))
        .arg(&input_path)
        .arg(&output_path)
        .status()
        .unwrap();
    assert!(status.success(), "reference run failed");
    std::fs::read(&output_path)
        .unwrap()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

pub enum Reference<'a> {
    F32(&'a [f32]),
    I64(&'a [i64]),
}

pub fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Copies the tiny CLIP folder so a test can damage it.
pub fn copy_clip_tiny() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for entry in std::fs::read_dir(clip_tiny()).unwrap().flatten() {
        std::fs::copy(entry.path(), dir.path().join(entry.file_name())).unwrap();
    }
    dir
}
