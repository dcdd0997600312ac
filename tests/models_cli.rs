//! The model graphs and commands end to end on the tiny CLIP test models.

mod common;

use common::root;
use std::path::Path;
use std::process::Command;

/// Runs `core3d` in the repository root with extra environment: exit code, stdout, stderr.
fn core3d(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_core3d"));
    command
        .args(args)
        .current_dir(root())
        .env_remove("RUST_LOG")
        .env_remove("CORE3D_MODELS");
    for (key, value) in env {
        command.env(key, value);
    }
    let output = command.output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (output.status.code().unwrap_or(-1), stdout, stderr)
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn clip_graph_labels_and_embeds_every_object() {
    let out = tempfile::tempdir().unwrap();
    let out_dir = out.path().to_str().unwrap();
    let (code, _, stderr) = core3d(
        &["run", "graphs/clip-geometric.yaml", "--out", out_dir],
        &[("CORE3D_MODELS", "tests/models")],
    );
    assert_eq!(code, 0, "{stderr}");
    let objects = read_json(&out.path().join("objects.json"));
    let objects = objects["objects"].as_array().unwrap();
    assert!(objects.len() >= 3, "{} objects", objects.len());
    let classes: Vec<String> =
        core3d_models::classes::parse_classes(core3d_models::classes::SCANNET200);
    for object in objects {
        let label = object["label"]
            .as_str()
            .unwrap_or_else(|| panic!("unlabelled: {object}"));
        assert!(classes.iter().any(|c| c == label), "{label}");
        let top = object["top_labels"].as_array().unwrap();
        assert_eq!(top.len(), 5);
        assert_eq!(top[0][0].as_str(), Some(label));
        assert_eq!(top[0][1].as_f64(), object["score"].as_f64());
        let scores: Vec<f64> = top.iter().map(|t| t[1].as_f64().unwrap()).collect();
        assert!(scores.windows(2).all(|w| w[0] >= w[1]), "{scores:?}");
        assert_eq!(object["embedding_dim"].as_u64(), Some(16));
    }
    let map = core3d_operators::map_writer::read_map(out.path()).unwrap();
    for object in &map.objects {
        let embedding = object
            .embedding
            .as_ref()
            .expect("every object has an embedding");
        let norm: f32 = embedding.0.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "norm {norm}");
        assert!(object.views.iter().all(|v| v.weight > 0.0));
    }
}

fn graph_without(path: &str, embed_kind: &mut Option<String>) -> serde_json::Value {
    let text = std::fs::read_to_string(root().join(path)).unwrap();
    let mut graph: serde_json::Value = serde_saphyr::from_str(&text).unwrap();
    let object = graph.as_object_mut().unwrap();
    object.remove("name");
    object.remove("description");
    for node in graph["nodes"].as_array_mut().unwrap() {
        if node["id"] == "embed" {
            *embed_kind = node["operator"].as_str().map(str::to_string);
            node.as_object_mut().unwrap().remove("operator");
        }
    }
    graph
}

#[test]
fn ablation_graph_differs_only_in_the_embedder() {
    let (mut context, mut maskcrop) = (None, None);
    let a = graph_without("graphs/clip-geometric.yaml", &mut context);
    let b = graph_without("graphs/clip-geometric-maskcrop.yaml", &mut maskcrop);
    assert_eq!(a, b);
    assert_eq!(context.as_deref(), Some("crop_embedder/context_clip"));
    assert_eq!(maskcrop.as_deref(), Some("crop_embedder/mask_clip"));
}

#[test]
fn maskcrop_graph_runs() {
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = core3d(
        &[
            "run",
            "graphs/clip-geometric-maskcrop.yaml",
            "--out",
            out.path().to_str().unwrap(),
        ],
        &[("CORE3D_MODELS", "tests/models")],
    );
    assert_eq!(code, 0, "{stderr}");
    let objects = read_json(&out.path().join("objects.json"));
    assert!(objects["objects"]
        .as_array()
        .unwrap()
        .iter()
        .all(|o| o["label"].is_string()));
}

#[test]
fn model_graph_without_model_folder_says_what_to_set() {
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = core3d(
        &[
            "run",
            "graphs/clip-geometric.yaml",
            "--out",
            out.path().to_str().unwrap(),
        ],
        &[],
    );
    assert_ne!(code, 0);
    assert!(
        stderr.contains("CORE3D_MODELS") && stderr.contains("`model`"),
        "{stderr}"
    );
    assert!(stderr.contains("embed"), "names the node: {stderr}");
}

#[test]
fn model_graph_with_a_missing_folder_names_it() {
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = core3d(
        &[
            "run",
            "graphs/clip-geometric.yaml",
            "--out",
            out.path().to_str().unwrap(),
            "--set",
            "embed.model=/no/such/clip",
        ],
        &[("CORE3D_MODELS", "tests/models")],
    );
    assert_ne!(code, 0);
    assert!(
        stderr.contains("/no/such/clip") && stderr.contains("not found"),
        "{stderr}"
    );
}

#[test]
fn model_graph_without_onnxruntime_names_the_setup_command() {
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = core3d(
        &[
            "run",
            "graphs/clip-geometric.yaml",
            "--out",
            out.path().to_str().unwrap(),
        ],
        &[
            ("CORE3D_MODELS", "tests/models"),
            ("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so"),
        ],
    );
    assert_ne!(code, 0);
    assert!(stderr.contains("scripts/setup"), "{stderr}");
}

#[test]
fn learning_free_graph_never_needs_onnxruntime() {
    let out = tempfile::tempdir().unwrap();
    let (code, _, stderr) = core3d(
        &[
            "run",
            "graphs/geometric.yaml",
            "--out",
            out.path().to_str().unwrap(),
        ],
        &[("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")],
    );
    assert_eq!(code, 0, "{stderr}");
}

const FRAME: &str = "examples/data/replica-office0-4f/results/frame000000.jpg";

/// A 1200x680 mask PNG: the rectangle [100,200) x [50,150) without its top-left 10x10 corner.
fn write_mask(dir: &Path, empty: bool, size: (u32, u32)) -> String {
    let mut mask = image::GrayImage::new(size.0, size.1);
    if !empty {
        for y in 50..150 {
            for x in 100..200 {
                if !(x < 110 && y < 60) && x < size.0 && y < size.1 {
                    mask.put_pixel(x, y, image::Luma([255]));
                }
            }
        }
    }
    let path = dir.join("mask.png");
    mask.save(&path).unwrap();
    path.to_str().unwrap().to_string()
}

fn venv_python() -> std::path::PathBuf {
    let python = std::env::var_os("CORE3D_PYTHON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let ok = Command::new(&python)
        .args(["-c", "import onnxruntime, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "{} cannot import onnxruntime and numpy: run scripts/setup",
        python.display()
    );
    python
}

#[test]
fn embed_shows_boxes_crops_and_an_independently_checked_combination() {
    let dir = tempfile::tempdir().unwrap();
    let mask = write_mask(dir.path(), false, (1200, 680));
    let dump = dir.path().join("crops.f32");
    let labels = dir.path().join("labels.txt");
    std::fs::write(&labels, "chair\ntable\nlamp\nsofa\nplant\nbook\n").unwrap();
    let (code, stdout, stderr) = core3d(
        &[
            "embed",
            "--model",
            "tests/models/clip-tiny",
            "--image",
            FRAME,
            "--mask",
            &mask,
            "--json",
            "--labels",
            labels.to_str().unwrap(),
            "--dump-crops",
            dump.to_str().unwrap(),
        ],
        &[],
    );
    assert_eq!(code, 0, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // Box [100,50,200,150): centre (150,100), w = h = 100; scaled boxes clamped to 1200x680.
    let expected = [
        ("mask", [100, 50, 200, 150]),
        ("bbox", [100, 50, 200, 150]),
        ("large", [25, 0, 275, 225]),
        ("huge", [0, 0, 350, 300]),
        ("sur", [0, 0, 300, 250]),
    ];
    for (name, bbox) in expected {
        let got: Vec<u64> = report["crops"][name]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(got, bbox, "{name}");
    }
    let labels = report["labels"].as_array().unwrap();
    assert_eq!(labels.len(), 5);
    // Independent side: onnxruntime-python on the very crops core3d fed, then the paper's
    // combination in numpy.
    let script = r#"
import sys, json, numpy as np, onnxruntime as ort
model, dump, report = sys.argv[1:4]
report = json.loads(report)
crops = np.fromfile(dump, dtype='<f4').reshape(5, 3, 32, 32)
out = ort.InferenceSession(model, providers=['CPUExecutionProvider']).run(None, {'pixel_values': crops})[0]
out = out / np.linalg.norm(out, axis=1, keepdims=True)
names = ['mask', 'bbox', 'large', 'huge', 'sur']
w = report['weights']
e = sum((-1.0 if n == 'sur' else 1.0) * w[n] * out[i] for i, n in enumerate(names))
e = e / np.linalg.norm(e)
crop_diff = max(float(np.max(np.abs(np.array(report['crop_embeddings'][n]) - out[i]))) for i, n in enumerate(names))
print(json.dumps({'crop_diff': crop_diff, 'diff': float(np.max(np.abs(np.array(report['embedding']) - e)))}))
"#;
    let output = Command::new(venv_python())
        .args([
            "-c",
            script,
            "tests/models/clip-tiny/image.onnx",
            dump.to_str().unwrap(),
            &stdout,
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let diffs: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert!(diffs["crop_diff"].as_f64().unwrap() < 1e-5, "{diffs}");
    assert!(diffs["diff"].as_f64().unwrap() < 1e-5, "{diffs}");
    // The mask crop's zeroed corner: the dumped mask crop has the normalised value of black
    // (-mean/std) where the mask is not (top-left of the 100x100 box maps into the 32x32 crop).
    let values: Vec<f32> = std::fs::read(&dump)
        .unwrap()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let black_red = -0.481_454_66f32 / 0.268_629_54;
    assert!((values[0] - black_red).abs() < 1e-4, "{}", values[0]);
}

#[test]
fn embed_bad_inputs_name_what_to_fix() {
    let dir = tempfile::tempdir().unwrap();
    let empty = write_mask(dir.path(), true, (1200, 680));
    let (code, _, stderr) = core3d(
        &[
            "embed",
            "--model",
            "tests/models/clip-tiny",
            "--image",
            FRAME,
            "--mask",
            &empty,
        ],
        &[],
    );
    assert_ne!(code, 0);
    assert!(
        stderr.contains("mask.png") && stderr.contains("empty"),
        "{stderr}"
    );

    let small = write_mask(dir.path(), false, (64, 64));
    let (code, _, stderr) = core3d(
        &[
            "embed",
            "--model",
            "tests/models/clip-tiny",
            "--image",
            FRAME,
            "--mask",
            &small,
        ],
        &[],
    );
    assert_ne!(code, 0);
    assert!(
        stderr.contains("64x64") && stderr.contains("1200x680"),
        "{stderr}"
    );

    let mask = write_mask(dir.path(), false, (1200, 680));
    let not_image = dir.path().join("frame.jpg");
    std::fs::write(&not_image, b"not a jpeg").unwrap();
    let (code, _, stderr) = core3d(
        &[
            "embed",
            "--model",
            "tests/models/clip-tiny",
            "--image",
            not_image.to_str().unwrap(),
            "--mask",
            &mask,
        ],
        &[],
    );
    assert_ne!(code, 0);
    assert!(
        stderr.contains("frame.jpg") && stderr.contains("cannot read the image"),
        "{stderr}"
    );

    let (code, _, stderr) = core3d(
        &[
            "embed",
            "--model",
            "/no/such/model",
            "--image",
            FRAME,
            "--mask",
            &mask,
        ],
        &[],
    );
    assert_ne!(code, 0);
    assert!(stderr.contains("/no/such/model"), "{stderr}");
}

#[test]
fn doctor_reports_library_and_model_folders() {
    let (code, stdout, stderr) = core3d(&["doctor", "--json", "--models", "tests/models"], &[]);
    assert_eq!(code, 0, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(report["library"]["found"], true);
    assert!(report["library"]["path"]
        .as_str()
        .unwrap()
        .contains("libonnxruntime.so"));
    assert!(report["library"]["version"]
        .as_str()
        .unwrap()
        .starts_with("1."));
    assert!(report["execution_providers"]
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p == "cpu"));
    let folder = &report["model_folders"][0];
    assert_eq!(folder["name"], "clip-tiny");
    assert_eq!(folder["checksums_ok"], true);
    assert_eq!(
        folder["tasks"],
        serde_json::json!(["clip_image", "clip_text"])
    );
    assert!(report["threads"]["cores"].as_u64().unwrap() >= 1);

    let (code, stdout, _) = core3d(
        &["doctor"],
        &[("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")],
    );
    assert_ne!(code, 0);
    assert!(
        stdout.contains("NOT AVAILABLE") && stdout.contains("scripts/setup"),
        "{stdout}"
    );
}
