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
