//! The maps of the bundled recordings do not change silently: each shipped geometric graph is
//! run on its bundled sample and its objects are compared with a stored compact reference
//! (object count; per object the point count, centroid and box within 1e-5 m, the label).
//! A deliberate change rewrites the references with `CORE3D_WRITE_MAP_REFERENCE=1 cargo test
//! --test it map_reference::` and explains itself in docs/map-reference.md.

use crate::common;

use core3d::graph::{apply_input_path, apply_set, parse_graph_file, parse_set, validate};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

const TOLERANCE: f64 = 1e-5;
const WRITE_VAR: &str = "CORE3D_WRITE_MAP_REFERENCE";

/// The compact form of a run's `objects.json`.
fn compact(objects_json: &Value) -> Value {
    let objects: Vec<Value> = objects_json["objects"]
        .as_array()
        .expect("objects.json has an objects array")
        .iter()
        .map(|o| {
            json!({
                "id": o["id"],
                "n_points": o["n_points"],
                "centroid": o["centroid"],
                "bbox_min": o["bbox_min"],
                "bbox_max": o["bbox_max"],
                "label": o.get("label").cloned().unwrap_or(Value::Null),
            })
        })
        .collect();
    json!({ "object_count": objects.len(), "objects": objects })
}

/// Every difference between a compact map and its reference, as readable lines.
fn differences(reference: &Value, today: &Value) -> Vec<String> {
    let mut found = Vec::new();
    if reference["object_count"] != today["object_count"] {
        found.push(format!(
            "object count {} -> {}",
            reference["object_count"], today["object_count"]
        ));
    }
    let empty = Vec::new();
    let (old, new) = (
        reference["objects"].as_array().unwrap_or(&empty),
        today["objects"].as_array().unwrap_or(&empty),
    );
    for (a, b) in old.iter().zip(new) {
        let id = &a["id"];
        for field in ["id", "n_points", "label"] {
            if a[field] != b[field] {
                found.push(format!("object {id}: {field} {} -> {}", a[field], b[field]));
            }
        }
        for field in ["centroid", "bbox_min", "bbox_max"] {
            let values = |v: &Value| -> Vec<f64> {
                v[field]
                    .as_array()
                    .map(|a| a.iter().filter_map(Value::as_f64).collect())
                    .unwrap_or_default()
            };
            let (x, y) = (values(a), values(b));
            let apart = x.len() != 3
                || y.len() != 3
                || x.iter().zip(&y).any(|(p, q)| (p - q).abs() > TOLERANCE);
            if apart {
                found.push(format!("object {id}: {field} {x:?} -> {y:?}"));
            }
        }
    }
    found
}

fn reference_path(name: &str) -> PathBuf {
    common::root()
        .join("tests/data/map-reference")
        .join(format!("{name}.json"))
}

/// Runs `graph` on `input` and checks its map against the stored reference `name`.
fn check(name: &str, graph: &str, input: &Path) {
    check_with(name, graph, input, &[]);
}

/// `check` with `--set node.param=value` overrides applied to the graph.
fn check_with(name: &str, graph: &str, input: &Path, sets: &[&str]) {
    let out = tempfile::tempdir().unwrap();
    let registry = core3d::builtin::registry();
    let mut spec = parse_graph_file(&common::root().join(graph)).unwrap();
    apply_input_path(&mut spec, &registry, input.to_str().unwrap()).unwrap();
    let overrides: Vec<_> = sets.iter().map(|s| parse_set(s).unwrap()).collect();
    apply_set(&mut spec, &overrides).unwrap();
    let graph = validate(&spec, &registry).unwrap();
    common::run_into(&graph, out.path());
    let objects: Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("objects.json")).unwrap())
            .unwrap();
    let today = compact(&objects);
    let path = reference_path(name);
    if std::env::var_os(WRITE_VAR).is_some() {
        // One object a line: a diff of the file reads as a diff of the map.
        let lines: Vec<String> = today["objects"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| format!("    {o}"))
            .collect();
        let text = format!(
            "{{\n  \"object_count\": {},\n  \"objects\": [\n{}\n  ]\n}}\n",
            today["object_count"],
            lines.join(",\n")
        );
        std::fs::write(&path, text).unwrap();
        return;
    }
    let reference: Value = serde_json::from_str(
        &std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e} (write it with {WRITE_VAR}=1)", path.display())),
    )
    .unwrap();
    let found = differences(&reference, &today);
    assert!(
        found.is_empty(),
        "the map of {name} differs from {} ({} differences; if deliberate, rewrite with {WRITE_VAR}=1 and explain in docs/map-reference.md):\n{}",
        path.display(),
        found.len(),
        found.iter().take(20).cloned().collect::<Vec<_>>().join("\n")
    );
}

#[test]
fn the_bundled_replica_map_is_unchanged() {
    check(
        "replica-office0-4f-geometric",
        "graphs/geometric.yaml",
        &common::replica_sample(),
    );
}

#[test]
fn the_bundled_3dmatch_map_is_unchanged() {
    check(
        "3dmatch-5f-geometric",
        "graphs/3dmatch.yaml",
        &common::threedmatch_sample(),
    );
}

#[test]
fn the_comparison_sees_a_moved_object_and_a_lost_one() {
    let reference = json!({"object_count": 2, "objects": [
        {"id": 0, "n_points": 10, "centroid": [0.0, 0.0, 0.0], "bbox_min": [0.0, 0.0, 0.0], "bbox_max": [1.0, 1.0, 1.0], "label": "chair"},
        {"id": 1, "n_points": 5, "centroid": [2.0, 0.0, 0.0], "bbox_min": [2.0, 0.0, 0.0], "bbox_max": [3.0, 1.0, 1.0], "label": null},
    ]});
    assert!(differences(&reference, &reference).is_empty());
    let mut moved = reference.clone();
    moved["objects"][0]["centroid"][1] = json!(2e-5);
    moved["objects"][0]["label"] = json!("table");
    let found = differences(&reference, &moved);
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(
        found[0].contains("label") && found[1].contains("centroid"),
        "{found:?}"
    );
    // Within 1e-5: the same.
    let mut close = reference.clone();
    close["objects"][1]["bbox_max"][0] = json!(3.000_009);
    assert!(differences(&reference, &close).is_empty());
    let mut fewer = reference.clone();
    fewer["object_count"] = json!(1);
    fewer["objects"].as_array_mut().unwrap().pop();
    assert_eq!(differences(&reference, &fewer), vec!["object count 2 -> 1"]);
}

/// Without the back-projector's occluder guard the 3DMatch map is main's before the guard
/// (2d90a7b, 443 objects): the reference was checked against that build's map
/// (docs/map-reference.md).
#[test]
fn the_bundled_3dmatch_map_without_the_occluder_guard_is_mains() {
    check_with(
        "3dmatch-5f-geometric-unguarded",
        "graphs/3dmatch.yaml",
        &common::threedmatch_sample(),
        &["segments.require_occluder=false"],
    );
}
