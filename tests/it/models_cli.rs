//! The model graphs and commands end to end on the tiny CLIP test models.

use crate::common::root;
use std::path::Path;
use std::process::Command;

/// Runs `core3d` in the repository root with extra environment: exit code, stdout, stderr.
fn core3d(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut command = core3d_test_support::core3d(args);
    command
        .env_remove("CORE3D_MODELS")
        .envs(env.iter().copied());
    core3d_test_support::run_to_end(&mut command)
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// `core3d run GRAPH --out TMP EXTRA...` with extra environment: the exit code, stderr and
/// the (temporary) output folder.
fn run_graph(
    graph: &str,
    extra: &[&str],
    env: &[(&str, &str)],
) -> (i32, String, tempfile::TempDir) {
    let out = tempfile::tempdir().unwrap();
    let out_dir = out.path().to_str().unwrap().to_string();
    let mut args = vec!["run", graph, "--out", &out_dir];
    args.extend_from_slice(extra);
    let (code, _, stderr) = core3d(&args, env);
    (code, stderr, out)
}

#[test]
fn clip_graph_labels_and_embeds_every_object() {
    let (code, stderr, out) = run_graph(
        "graphs/clip-geometric.yaml",
        &["-q"],
        &[("CORE3D_MODELS", "tests/models")],
    );
    assert_eq!(code, 0, "{stderr}");
    let out_dir = out.path().to_str().unwrap();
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
    // On the embedded map the resolver mines by CLIP similarity and shows the similarities.
    let (code, stdout, stderr) = core3d(
        &[
            "query",
            out_dir,
            "the chair closest to the table",
            "--model",
            "tests/models/clip-tiny",
            "--json",
        ],
        &[],
    );
    assert!(code == 0 || code == 1, "{stderr}");
    let answer: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let mined = &answer["trace"]["candidates"][0];
    assert_eq!(mined["name"], "chair");
    assert_eq!(mined["mode"], "embedding");
    let candidates = mined["candidates"].as_array().unwrap();
    assert_eq!(candidates.len(), 5, "top_k = 5");
    use core3d_query::map_view::TextEmbedder;
    let text = core3d::clip_text_embedder::ClipTextEmbedder::open(
        "tests/models/clip-tiny",
        &Default::default(),
    )
    .unwrap()
    .embed("a photo of a chair")
    .unwrap();
    let mut expected: Vec<(u32, f32)> = map
        .objects
        .iter()
        .map(|o| {
            (
                o.id,
                o.embedding
                    .as_ref()
                    .unwrap()
                    .0
                    .iter()
                    .zip(&text)
                    .map(|(a, b)| a * b)
                    .sum::<f32>(),
            )
        })
        .collect();
    expected.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    for (candidate, (id, score)) in candidates.iter().zip(&expected) {
        assert_eq!(candidate["id"].as_u64(), Some(*id as u64));
        assert!((candidate["score"].as_f64().unwrap() as f32 - score).abs() < 1e-4);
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
    let (code, stderr, out) = run_graph(
        "graphs/clip-geometric-maskcrop.yaml",
        &[],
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
    let (code, stderr, _) = run_graph("graphs/clip-geometric.yaml", &[], &[]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("CORE3D_MODELS") && stderr.contains("`model`"),
        "{stderr}"
    );
    assert!(stderr.contains("embed"), "names the node: {stderr}");
}

#[test]
fn model_graph_with_a_missing_folder_names_it() {
    let (code, stderr, _) = run_graph(
        "graphs/clip-geometric.yaml",
        &["--set", "embed.model=/no/such/clip"],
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
    let (code, stderr, _) = run_graph(
        "graphs/clip-geometric.yaml",
        &[],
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
    let (code, stderr, _) = run_graph(
        "graphs/geometric.yaml",
        &[],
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

/// `core3d embed --model MODEL --image IMAGE --mask MASK`, which must fail: its stderr.
fn embed_failure(model: &str, image: &str, mask: &str) -> String {
    let (code, _, stderr) = core3d(
        &["embed", "--model", model, "--image", image, "--mask", mask],
        &[],
    );
    assert_ne!(code, 0, "{stderr}");
    stderr
}

#[test]
fn embed_bad_inputs_name_what_to_fix() {
    let dir = tempfile::tempdir().unwrap();
    let tiny = "tests/models/clip-tiny";
    let empty = write_mask(dir.path(), true, (1200, 680));
    let stderr = embed_failure(tiny, FRAME, &empty);
    assert!(
        stderr.contains("mask.png") && stderr.contains("empty"),
        "{stderr}"
    );

    let small = write_mask(dir.path(), false, (64, 64));
    let stderr = embed_failure(tiny, FRAME, &small);
    assert!(
        stderr.contains("64x64") && stderr.contains("1200x680"),
        "{stderr}"
    );

    let mask = write_mask(dir.path(), false, (1200, 680));
    let not_image = dir.path().join("frame.jpg");
    std::fs::write(&not_image, b"not a jpeg").unwrap();
    let stderr = embed_failure(tiny, not_image.to_str().unwrap(), &mask);
    assert!(
        stderr.contains("frame.jpg") && stderr.contains("cannot read the image"),
        "{stderr}"
    );

    let stderr = embed_failure("/no/such/model", FRAME, &mask);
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

/// clip-geometric.yaml with a query source, `query_resolver` (its `model` param set to
/// `model`) and an answer writer on the labelled map, as a graph file in `dir`.
fn clip_query_graph(dir: &Path, model: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root().join("graphs/clip-geometric.yaml")).unwrap();
    let mut graph: serde_json::Value = serde_saphyr::from_str(&text).unwrap();
    let queries = dir.join("queries.txt");
    std::fs::write(
        &queries,
        "the chair closest to the table\nthe monitor above the desk\n",
    )
    .unwrap();
    let nodes = graph["nodes"].as_array_mut().unwrap();
    nodes.push(
        serde_json::json!({"id": "queries", "operator": "query_source/file",
        "params": {"path": queries.to_str().unwrap()}}),
    );
    nodes.push(
        serde_json::json!({"id": "resolve", "operator": "query_resolver/core3d",
        "params": {"model": model},
        "inputs": {"map": "label/map", "queries": "queries/queries"}}),
    );
    nodes.push(
        serde_json::json!({"id": "answers", "operator": "answer_writer/jsonl",
        "inputs": {"answers": "resolve/answers"}}),
    );
    let path = dir.join("clip-query.yaml");
    // JSON is YAML.
    std::fs::write(&path, serde_json::to_string_pretty(&graph).unwrap()).unwrap();
    path
}

/// `core3d run` of [`clip_query_graph`] with `model` (graph in `dir`), quiet, with
/// `CORE3D_MODELS=tests/models`: the exit code, stderr and the output folder.
fn run_clip_query(dir: &Path, model: &str) -> (i32, String, tempfile::TempDir) {
    let graph = clip_query_graph(dir, model);
    run_graph(
        graph.to_str().unwrap(),
        &["-q"],
        &[("CORE3D_MODELS", "tests/models")],
    )
}

#[test]
fn query_resolver_node_mines_by_clip_text_similarity_with_a_model() {
    let work = tempfile::tempdir().unwrap();
    let (code, stderr, out) = run_clip_query(work.path(), "tests/models/clip-tiny");
    assert_eq!(code, 0, "{stderr}");
    let map = core3d_operators::map_writer::read_map(out.path()).unwrap();
    let answers = std::fs::read_to_string(out.path().join("answers.jsonl")).unwrap();
    let answers: Vec<serde_json::Value> = answers
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(answers.len(), 2);
    use core3d_query::map_view::TextEmbedder;
    let text = core3d::clip_text_embedder::ClipTextEmbedder::open(
        "tests/models/clip-tiny",
        &Default::default(),
    )
    .unwrap();
    let mut checked = 0;
    for answer in &answers {
        for mined in answer["trace"]["candidates"].as_array().unwrap() {
            assert_eq!(mined["mode"], "embedding", "{mined}");
            let name = mined["name"].as_str().unwrap();
            // The resolver's text for a name is CLIP's prompt for it.
            let query = text.embed(&format!("a photo of a {name}")).unwrap();
            let mut expected: Vec<(u32, f32)> = map
                .objects
                .iter()
                .map(|o| {
                    let e = &o.embedding.as_ref().unwrap().0;
                    (o.id, e.iter().zip(&query).map(|(a, b)| a * b).sum::<f32>())
                })
                .collect();
            expected.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
            let candidates = mined["candidates"].as_array().unwrap();
            assert!(!candidates.is_empty());
            for (candidate, (id, score)) in candidates.iter().zip(&expected) {
                assert_eq!(candidate["id"].as_u64(), Some(*id as u64), "{name}");
                assert!((candidate["score"].as_f64().unwrap() as f32 - score).abs() < 1e-4);
            }
            checked += 1;
        }
    }
    assert!(checked >= 4, "two names per query, {checked} checked");
}

#[test]
fn query_resolver_node_without_model_mines_by_label() {
    let work = tempfile::tempdir().unwrap();
    let (code, stderr, out) = run_clip_query(work.path(), "");
    assert_eq!(code, 0, "{stderr}");
    let answers = std::fs::read_to_string(out.path().join("answers.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(answers.lines().next().unwrap()).unwrap();
    assert_ne!(
        first["trace"]["candidates"][0]["mode"], "embedding",
        "{first}"
    );
}

#[test]
fn query_resolver_node_with_a_missing_model_folder_names_it() {
    let work = tempfile::tempdir().unwrap();
    let (code, stderr, _) = run_clip_query(work.path(), "/no/such/clip-text");
    assert_ne!(code, 0);
    assert!(
        stderr.contains("resolve") && stderr.contains("/no/such/clip-text"),
        "{stderr}"
    );
}

#[test]
fn model_free_query_resolver_rejects_a_model_param() {
    let descriptor = core3d_query::operator::resolver_descriptor(None);
    let params = serde_json::json!({"model": "tests/models/clip-tiny"});
    let context = core3d_api::BuildContext::new("resolve", std::env::temp_dir(), 0, 1);
    let error = match descriptor.build(params.as_object().unwrap(), &context) {
        Ok(_) => panic!("built a CLIP resolver without the model layer"),
        Err(error) => error.to_string(),
    };
    assert!(error.contains("core3d-models"), "{error}");
    // The registry's query_resolver is the model layer's.
    let registry = core3d::builtin::registry();
    let built = registry
        .get("query_resolver/core3d")
        .unwrap()
        .build(params.as_object().unwrap(), &context);
    assert!(built.is_ok());
}

#[test]
fn embed_takes_crop_params_from_a_graph_node() {
    let dir = tempfile::tempdir().unwrap();
    let mask = write_mask(dir.path(), false, (1200, 680));
    let base = [
        "embed",
        "--model",
        "tests/models/clip-tiny",
        "--image",
        FRAME,
        "--mask",
        &mask,
        "--json",
        "--graph",
        "graphs/core3d.yaml",
    ];
    let mut args = base.to_vec();
    args.extend([
        "--node",
        "embed",
        "--set",
        "embed.scale_large=2",
        "--set",
        "embed.w_sur=0.5",
    ]);
    let (code, stdout, stderr) = core3d(&args, &[]);
    assert_eq!(code, 0, "{stderr}");
    let report: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // Mask box [100,50,200,150), centre (150, 100); scale 2: half 100 x 100.
    assert_eq!(
        report["crops"]["large"],
        serde_json::json!([50, 0, 250, 200])
    );
    assert_eq!(report["weights"]["sur"], serde_json::json!(0.5));
    // Default huge (4): half 200 -> [-50, -100, 350, 300) -> clamped.
    assert_eq!(report["crops"]["huge"], serde_json::json!([0, 0, 350, 300]));

    let mut args = base.to_vec();
    args.extend(["--node", "merge"]);
    let (code, _, stderr) = core3d(&args, &[]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("`merge`") && stderr.contains("crop_embedder/context_clip"),
        "{stderr}"
    );
}
