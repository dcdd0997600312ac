//! The model layer end to end on the tiny CLIP pair: manifest, checksums, sessions, and the
//! outputs against onnxruntime-python on the same tensors.

use crate::support::*;
use core3d_models::{
    Manifest, ModelError, ModelSession, SessionConfig, Task, TensorData, TensorInput,
};

fn open(folder: &std::path::Path, task: Task) -> Result<ModelSession, ModelError> {
    let manifest = Manifest::load(folder)?;
    ModelSession::open(&manifest, task, &SessionConfig::default())
}

#[test]
fn image_encoder_matches_onnxruntime_python() {
    let mut session = open(&clip_tiny(), Task::ClipImage).unwrap();
    let shape = [3usize, 3, 32, 32];
    let pixels: Vec<f32> = (0..shape.iter().product::<usize>())
        .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
        .collect();
    let outputs = session
        .run(&[TensorInput {
            shape: &shape,
            data: TensorData::F32(&pixels),
        }])
        .unwrap();
    assert_eq!(outputs[0].shape, vec![3, 16]);
    let expected = reference_run(
        session.path(),
        "pixel_values",
        &shape,
        Reference::F32(&pixels),
    );
    let diff = max_abs_diff(outputs[0].f32().unwrap(), &expected);
    assert!(diff < 1e-5, "max abs diff {diff}");
    // Reused session, other batch size.
    let outputs = session
        .run(&[TensorInput {
            shape: &[1, 3, 32, 32],
            data: TensorData::F32(&pixels[..3 * 32 * 32]),
        }])
        .unwrap();
    assert_eq!(outputs[0].f32().unwrap(), &expected[..16]);
}

#[test]
fn text_encoder_matches_onnxruntime_python() {
    let mut session = open(&clip_tiny(), Task::ClipText).unwrap();
    let mut ids = vec![0i64; 2 * 77];
    for (i, id) in [49406, 320, 1125, 539, 320, 2368, 49407].iter().enumerate() {
        ids[i] = *id;
    }
    for (i, id) in [49406, 320, 2368, 49407].iter().enumerate() {
        ids[77 + i] = *id;
    }
    let outputs = session
        .run(&[TensorInput {
            shape: &[2, 77],
            data: TensorData::I64(&ids),
        }])
        .unwrap();
    let expected = reference_run(session.path(), "input_ids", &[2, 77], Reference::I64(&ids));
    let diff = max_abs_diff(outputs[0].f32().unwrap(), &expected);
    assert!(diff < 1e-5, "max abs diff {diff}");
    assert_ne!(
        &expected[..16],
        &expected[16..],
        "different texts, different embeddings"
    );
}

fn edit_manifest(dir: &std::path::Path, from: &str, to: &str) {
    let path = dir.join("model.yaml");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains(from), "{from} not in manifest");
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn wrong_input_name_names_field_and_files() {
    let dir = copy_clip_tiny();
    edit_manifest(dir.path(), "name: pixel_values", "name: pixels");
    let error = open(dir.path(), Task::ClipImage).unwrap_err();
    let text = error.to_string();
    assert!(matches!(error, ModelError::OnnxMismatch { .. }), "{text}");
    assert!(text.contains("inputs[0].name"), "{text}");
    assert!(
        text.contains("`pixels`") && text.contains("pixel_values"),
        "{text}"
    );
    assert!(
        text.contains("model.yaml") && text.contains("image.onnx"),
        "{text}"
    );
}

#[test]
fn wrong_input_dtype_names_field_and_files() {
    let dir = copy_clip_tiny();
    edit_manifest(
        dir.path(),
        "name: input_ids, dtype: int64",
        "name: input_ids, dtype: int32",
    );
    let error = open(dir.path(), Task::ClipText).unwrap_err();
    let text = error.to_string();
    assert!(
        text.contains("inputs[0].dtype") && text.contains("int32"),
        "{text}"
    );
    assert!(text.contains("text.onnx"), "{text}");
}

#[test]
fn wrong_rank_and_size_are_caught() {
    let dir = copy_clip_tiny();
    edit_manifest(dir.path(), "shape: [N, 3, 32, 32]", "shape: [N, 3, 48, 48]");
    edit_manifest(dir.path(), "resolution: [32, 32]", "resolution: [48, 48]");
    let text = open(dir.path(), Task::ClipImage).unwrap_err().to_string();
    assert!(
        text.contains("inputs[0].shape[2]") && text.contains("48 in the manifest but 32"),
        "{text}"
    );

    let dir = copy_clip_tiny();
    edit_manifest(dir.path(), "shape: [N, 77]", "shape: [N, 77, 1]");
    let text = Manifest::load(dir.path()).unwrap_err().to_string();
    assert!(
        text.contains("networks[1].inputs") && text.contains("[N, 77, 1]"),
        "{text}"
    );
}

#[test]
fn wrong_checksum_names_the_file() {
    let dir = copy_clip_tiny();
    let mut bytes = std::fs::read(dir.path().join("image.onnx")).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(dir.path().join("image.onnx"), bytes).unwrap();
    let error = open(dir.path(), Task::ClipImage).unwrap_err();
    let text = error.to_string();
    assert!(matches!(error, ModelError::Checksum { .. }), "{text}");
    assert!(
        text.contains("image.onnx") && text.contains("files[0].sha256"),
        "{text}"
    );
}

#[test]
fn manifest_field_errors_name_the_field() {
    let dir = copy_clip_tiny();
    edit_manifest(
        dir.path(),
        "    embedding_dim: 16\n  - task",
        "    embedding_dim: 8\n  - task",
    );
    let text = Manifest::load(dir.path()).unwrap_err().to_string();
    assert!(
        text.contains("networks[0].embedding_dim") && text.contains("model.yaml"),
        "{text}"
    );

    let dir = copy_clip_tiny();
    let text = std::fs::read_to_string(dir.path().join("model.yaml")).unwrap();
    let start = text.find("  - path: text.onnx").unwrap();
    let end = start + text[start..].find("networks:").unwrap();
    std::fs::write(
        dir.path().join("model.yaml"),
        format!("{}{}", &text[..start], &text[end..]),
    )
    .unwrap();
    let text = Manifest::load(dir.path()).unwrap_err().to_string();
    assert!(
        text.contains("networks[1].file") && text.contains("text.onnx"),
        "{text}"
    );

    let dir = copy_clip_tiny();
    edit_manifest(
        dir.path(),
        "resolution: [32, 32]",
        "resolution: [4294967295, 4294967295]",
    );
    let text = Manifest::load(dir.path()).unwrap_err().to_string();
    assert!(
        text.contains("networks[0].resolution") && text.contains("too large"),
        "{text}"
    );

    let dir = copy_clip_tiny();
    edit_manifest(dir.path(), "dtype: float32", "dtype: float33");
    let text = Manifest::load(dir.path()).unwrap_err().to_string();
    assert!(
        text.contains("model.yaml") && text.contains("float33"),
        "{text}"
    );
}

#[test]
fn missing_network_file_is_named() {
    let dir = copy_clip_tiny();
    std::fs::remove_file(dir.path().join("text.onnx")).unwrap();
    let text = open(dir.path(), Task::ClipText).unwrap_err().to_string();
    assert!(
        text.contains("text.onnx") && text.contains("files[1].path"),
        "{text}"
    );
}

#[test]
fn input_the_model_cannot_take_is_an_error() {
    let mut session = open(&clip_tiny(), Task::ClipImage).unwrap();
    let pixels = vec![0.0f32; 3 * 64 * 64];
    let error = session
        .run(&[TensorInput {
            shape: &[1, 3, 64, 64],
            data: TensorData::F32(&pixels),
        }])
        .unwrap_err();
    let text = error.to_string();
    assert!(
        text.contains("pixel_values") && text.contains("axis 2 must be 32"),
        "{text}"
    );
    let error = session
        .run(&[TensorInput {
            shape: &[1, 3, 32, 32],
            data: TensorData::F32(&pixels[..10]),
        }])
        .unwrap_err();
    assert!(
        error.to_string().contains("needs 3072 values, got 10"),
        "{error}"
    );
}

#[test]
fn wrong_output_name_names_field_and_files() {
    let dir = copy_clip_tiny();
    edit_manifest(dir.path(), "name: text_embeds", "name: text_features");
    let error = open(dir.path(), Task::ClipText).unwrap_err();
    let text = error.to_string();
    assert!(matches!(error, ModelError::OnnxMismatch { .. }), "{text}");
    assert!(text.contains("outputs[0].name"), "{text}");
    assert!(
        text.contains("`text_features`") && text.contains("text_embeds"),
        "{text}"
    );
    assert!(
        text.contains("model.yaml") && text.contains("text.onnx"),
        "{text}"
    );
}

/// The committed clip-tiny and ovseg (tiny) models are what `tools/make_test_models.py` writes,
/// byte for byte.
#[test]
fn committed_clip_tiny_matches_its_generator() {
    let out = tempfile::tempdir().expect("temp dir");
    let status = std::process::Command::new(python())
        .arg(repo_root().join("tools/make_test_models.py"))
        .arg("--out")
        .arg(out.path())
        .status()
        .expect("run the generator");
    assert!(
        status.success(),
        "tools/make_test_models.py failed; run scripts/setup"
    );
    for folder in ["clip-tiny", "ovseg"] {
        for file in ["image.onnx", "text.onnx", "model.yaml"] {
            let made = std::fs::read(out.path().join(folder).join(file)).expect("generated");
            let committed =
                std::fs::read(clip_tiny().join("..").join(folder).join(file)).expect("committed");
            assert!(
                made == committed,
                "{folder}/{file} differs from tools/make_test_models.py's output"
            );
        }
    }
}
