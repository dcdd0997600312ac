//! The paper's graph and its ablations: they differ only in the nodes they swap, each
//! validates and runs end to end on the bundled Replica frames with the test models
//! (`CORE3D_MODELS=tests/models`), and `core3d masks` writes the hand-computed masks of the
//! analytic SAM-contract models. Needs `scripts/setup` (the onnxruntime library).

use crate::common::root;
use core3d::graph::{parse_graph_file, GraphSpec, NodeSpec};
use std::path::{Path, PathBuf};

const PAPER: &str = "graphs/core3d.yaml";
/// The progressive generator in the learning-free pipeline (no CLIP nodes).
const MASKS_ONLY: &str = "tests/graphs/progressive-masks.yaml";
/// Each ablation and the node ids it swaps.
const ABLATIONS: [(&str, &[&str]); 4] = [
    ("graphs/ablation-sam.yaml", &["masks"]),
    ("graphs/ablation-ovseg.yaml", &["embed", "label"]),
    ("graphs/ablation-single-granularity.yaml", &["masks"]),
    ("graphs/ablation-neighbor-coverage.yaml", &["embed"]),
];

/// `core3d ARGS` with the analytic and tiny test models as CORE3D_MODELS.
fn core3d(args: &[&str]) -> (i32, String, String) {
    let mut command = core3d_test_support::core3d(args);
    command.env("CORE3D_MODELS", root().join("tests/models"));
    core3d_test_support::run_to_end(&mut command)
}

fn spec(file: &str) -> GraphSpec {
    parse_graph_file(&root().join(file)).expect("graph parses")
}

/// A node as written, every field but its places in the file. The destructuring names every
/// field, so a field added to `NodeSpec` must be added here (or the test stops compiling).
/// `swappable` leaves out what an ablation may swap: the operator and its params.
fn node_key(node: &NodeSpec, swappable: bool) -> String {
    let NodeSpec {
        id,
        operator,
        params,
        inputs,
        replicas,
        replicas_by_machine,
        machine,
        machine_location: _,
        location: _,
        operator_location: _,
        replicas_location: _,
    } = node;
    let params: Vec<String> = params
        .iter()
        .map(|(name, value)| format!("{name}={:?}", value.value))
        .collect();
    let inputs: Vec<String> = inputs
        .iter()
        .map(|edge| format!("{}<-{}", edge.port, edge.from))
        .collect();
    let (operator, params) = if swappable {
        (String::new(), Vec::new())
    } else {
        (operator.clone(), params)
    };
    format!(
        "{id}: {operator} [{}] ({}) x{replicas} {replicas_by_machine:?} @{machine:?}",
        params.join(", "),
        inputs.join(", "),
    )
}

#[test]
fn node_key_sees_every_field_but_the_places_in_the_file() {
    let base = || NodeSpec::new("masks", "mask_generator/sam").param("points_per_side", 8);
    let key = |node: &NodeSpec| node_key(node, false);
    let mut other_place = base();
    other_place.location.line = 40;
    assert_eq!(key(&base()), key(&other_place));
    let changes: Vec<(&str, NodeSpec)> = vec![
        (
            "operator",
            NodeSpec::new("masks", "mask_generator/semantic_sam").param("points_per_side", 8),
        ),
        ("param", base().param("points_per_side", 16)),
        (
            "replicas",
            NodeSpec {
                replicas: 2,
                ..base()
            },
        ),
        (
            "replicas_by_machine",
            NodeSpec {
                replicas_by_machine: vec![("gpu".into(), 1)],
                ..base()
            },
        ),
        (
            "machine",
            NodeSpec {
                machine: Some("gpu".into()),
                ..base()
            },
        ),
        ("input", {
            let mut node = base();
            node.inputs.push(core3d::graph::EdgeSpec {
                port: "frames".into(),
                from: "frames/frames".into(),
                location: Default::default(),
            });
            node
        }),
    ];
    for (what, changed) in &changes {
        assert_ne!(key(&base()), key(changed), "a different {what} must count");
    }
    // The swappable key ignores the operator and params only.
    assert_eq!(node_key(&base(), true), node_key(&changes[0].1, true));
    assert_eq!(node_key(&base(), true), node_key(&changes[1].1, true));
    for (what, changed) in &changes[2..] {
        assert_ne!(node_key(&base(), true), node_key(changed, true), "{what}");
    }
}

#[test]
fn each_ablation_differs_from_the_paper_graph_only_in_its_swapped_nodes() {
    let paper = spec(PAPER);
    let paper_ids: Vec<&str> = paper.nodes.iter().map(|n| n.id.as_str()).collect();
    let mask_kind = |graph: &GraphSpec| {
        graph
            .nodes
            .iter()
            .find(|n| n.id == "masks")
            .map(|n| n.operator.clone())
    };
    assert_eq!(
        mask_kind(&paper).as_deref(),
        Some("mask_generator/semantic_sam")
    );
    for (file, swapped) in ABLATIONS {
        let ablation = spec(file);
        // Graph-wide settings stay (the name and description say which graph it is).
        assert_eq!(ablation.channel_capacity, paper.channel_capacity, "{file}");
        assert_eq!(ablation.machines, paper.machines, "{file}");
        let ids: Vec<&str> = ablation.nodes.iter().map(|n| n.id.as_str()).collect();
        assert_eq!(ids, paper_ids, "{file}: same nodes in the same order");
        let differing: Vec<&str> = paper
            .nodes
            .iter()
            .zip(&ablation.nodes)
            .filter(|(a, b)| node_key(a, false) != node_key(b, false))
            .map(|(a, _)| a.id.as_str())
            .collect();
        assert_eq!(differing, swapped.to_vec(), "{file}");
        // A swapped node keeps its wiring, replicas and placement.
        for (a, b) in paper.nodes.iter().zip(&ablation.nodes) {
            assert_eq!(
                node_key(a, true),
                node_key(b, true),
                "{file}: node `{}`",
                a.id
            );
        }
    }
    let kinds = |file: &str, id: &str| {
        spec(file)
            .nodes
            .into_iter()
            .find(|n| n.id == id)
            .map(|n| n.operator)
    };
    assert_eq!(
        kinds("graphs/ablation-sam.yaml", "masks").as_deref(),
        Some("mask_generator/sam")
    );
    assert_eq!(
        kinds("graphs/ablation-ovseg.yaml", "embed").as_deref(),
        Some("crop_embedder/mask_clip")
    );
    assert_eq!(
        kinds("graphs/ablation-single-granularity.yaml", "masks").as_deref(),
        Some("mask_generator/semantic_sam")
    );
    // The extension ablation swaps how the crops are sized, nothing else of the embedder.
    let embed = |file: &str| {
        spec(file)
            .nodes
            .into_iter()
            .find(|n| n.id == "embed")
            .expect("an embed node")
    };
    let (paper_embed, coverage) = (
        embed(PAPER),
        embed("graphs/ablation-neighbor-coverage.yaml"),
    );
    assert_eq!(coverage.operator, paper_embed.operator);
    let extension = coverage.params.get("extension").map(|p| p.value.clone());
    assert_eq!(extension, Some(serde_json::json!("neighbor_coverage")));
    assert!(!paper_embed.params.contains_key("extension"));
    let values = |node: &NodeSpec, skip: &[&str]| -> Vec<(String, serde_json::Value)> {
        node.params
            .iter()
            .filter(|(name, _)| !skip.contains(&name.as_str()))
            .map(|(name, p)| (name.clone(), p.value.clone()))
            .collect()
    };
    let extension_params = ["extension", "neighbor_dilation"];
    assert_eq!(
        values(&coverage, &extension_params),
        values(&paper_embed, &extension_params)
    );
    // The single-granularity rows change the levels and their tau_k, nothing else.
    let masks = |file: &str| {
        spec(file)
            .nodes
            .into_iter()
            .find(|n| n.id == "masks")
            .expect("a masks node")
    };
    let level_params = ["levels", "overlap_thresholds"];
    assert_eq!(
        values(
            &masks("graphs/ablation-single-granularity.yaml"),
            &level_params
        ),
        values(&masks(PAPER), &level_params)
    );
    // The Python-node graph filters Semantic-SAM's candidates as the paper's graph does.
    let python = spec("graphs/core3d-semantic-sam-python.yaml");
    let filter = python
        .nodes
        .iter()
        .find(|n| n.id == "masks")
        .expect("the filter node");
    assert_eq!(filter.operator, "mask_generator/progressive_filter");
    let paper_masks = masks(PAPER);
    for name in ["levels", "certainty_threshold", "overlap_thresholds"] {
        assert_eq!(
            filter.params.get(name).map(|p| &p.value),
            paper_masks.params.get(name).map(|p| &p.value),
            "{name}"
        );
    }
    let candidates = python
        .nodes
        .iter()
        .find(|n| n.id == "candidates")
        .expect("the Python node");
    let config = &candidates.params.get("config").expect("config").value;
    assert_eq!(
        Some(&config["levels"]),
        paper_masks.params.get("levels").map(|p| &p.value)
    );
    // The OvSeg row runs OvSeg's mask-adapted encoder, and labels with the same folder's text.
    let ovseg = embed("graphs/ablation-ovseg.yaml");
    let encoder = ovseg.params.get("encoder").map(|p| p.value.clone());
    assert_eq!(encoder, Some(serde_json::json!("ovseg")));
    let label_model = spec("graphs/ablation-ovseg.yaml")
        .nodes
        .into_iter()
        .find(|n| n.id == "label")
        .and_then(|n| n.params.get("model").map(|p| p.value.clone()));
    assert_eq!(
        label_model,
        ovseg.params.get("model").map(|p| p.value.clone())
    );
    // ... and nothing else of the labeler changes (its ensemble stands in for the template); the
    // embedder's w_s follows the labels' class prompts.
    let label = |file: &str| {
        spec(file)
            .nodes
            .into_iter()
            .find(|n| n.id == "label")
            .expect("a label node")
    };
    let ovseg_label = label("graphs/ablation-ovseg.yaml");
    assert_eq!(ovseg_label.operator, label(PAPER).operator);
    let label_params = ["model", "template", "templates"];
    assert_eq!(
        values(&ovseg_label, &label_params),
        values(&label(PAPER), &label_params)
    );
    let templates = |node: &NodeSpec| node.params.get("templates").map(|p| p.value.clone());
    assert!(templates(&ovseg_label).is_some_and(|t| t.as_array().is_some_and(|a| a.len() == 14)));
    let followed = effective("graphs/ablation-ovseg.yaml", "embed", "templates");
    assert_eq!(Some(followed), templates(&ovseg_label));
}

/// The graphs that run the paper's method.
fn paper_graphs() -> Vec<&'static str> {
    std::iter::once(PAPER)
        .chain(ABLATIONS.iter().map(|(file, _)| *file))
        .chain(["graphs/core3d-semantic-sam-python.yaml"])
        .collect()
}

/// The paper graph or an ablation, validated as `core3d run` validates it.
fn validated(file: &str) -> core3d::Graph {
    core3d::graph::validate(&spec(file), &core3d::builtin::registry())
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

/// The value `node.param` runs with in `file`: set in the graph (or filled from its leader by
/// a linked param), else the operator's default.
fn effective(file: &str, node: &str, param: &str) -> serde_json::Value {
    effective_in(&validated(file), node, param)
}

fn effective_in(graph: &core3d::Graph, node: &str, param: &str) -> serde_json::Value {
    let file = graph.file.display();
    let node = graph
        .nodes
        .iter()
        .find(|n| n.id == node)
        .unwrap_or_else(|| panic!("{file}: no node `{node}`"));
    node.params
        .get(param)
        .cloned()
        .unwrap_or_else(|| default_in(&node.descriptor, param))
}

/// A kind's default of `param`.
fn default_of(kind: &str, param: &str) -> serde_json::Value {
    let registry = core3d::builtin::registry();
    let descriptor = registry
        .get(kind)
        .unwrap_or_else(|| panic!("no operator kind `{kind}`"));
    default_in(descriptor, param)
}

fn default_in(descriptor: &core3d::api::OperatorDescriptor, param: &str) -> serde_json::Value {
    descriptor
        .params
        .iter()
        .find(|p| p.name == param)
        .map(|p| p.default.clone())
        .unwrap_or_else(|| panic!("`{}` has no param `{param}`", descriptor.kind))
}

/// Numbers at f32 precision (as the operators read them), everything else as written.
fn same_value(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    match (a, b) {
        (serde_json::Value::Array(x), serde_json::Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same_value(a, b))
        }
        _ => match (a.as_f64(), b.as_f64()) {
            (Some(x), Some(y)) => x as f32 == y as f32,
            _ => a == b,
        },
    }
}

/// The text between the first pair of backticks in `cell`.
fn code_span(cell: &str) -> Option<&str> {
    let start = cell.find('`')? + 1;
    let end = start + cell[start..].find('`')?;
    Some(&cell[start..end])
}

/// One row of docs/paper.md's table: its rule, value cell and where cell.
struct PaperRow {
    rule: String,
    value: Option<serde_json::Value>,
    place: Option<String>,
}

/// The rows of the hyperparameter table in `text` (docs/paper.md).
fn paper_table(text: &str) -> Vec<PaperRow> {
    let start = text
        .find("| rule / hyperparameter |")
        .expect("the hyperparameter table");
    text[start..]
        .lines()
        .take_while(|line| line.starts_with('|'))
        .skip(2)
        .map(|line| {
            let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(cells.len(), 4, "a row of four cells: {line}");
            let value = code_span(cells[2]).map(|written| {
                serde_json::from_str(written)
                    .unwrap_or_else(|e| panic!("`{written}` in `{line}` is not a value: {e}"))
            });
            PaperRow {
                rule: cells[0].to_string(),
                value,
                place: code_span(cells[3]).map(str::to_string),
            }
        })
        .collect()
}

/// Params of the method's nodes that change how it runs, not what it computes.
const RUNTIME_PARAMS: [&str; 7] = [
    "model",
    "intra_op_threads",
    "execution_provider",
    "batch_size",
    "snapshot_every",
    "subdir",
    "path",
];

const RESOLVER: &str = "query_resolver/core3d";

/// Where the table `text` and what runs disagree: a row whose value is not the effective one
/// (`node.param` of the paper graph, or `kind param` defaults), and every param of the
/// method's nodes and of the resolver without a row.
fn paper_table_problems(text: &str) -> Vec<String> {
    let mut problems = Vec::new();
    let mut covered = Vec::new();
    let graph = validated(PAPER);
    for row in paper_table(text) {
        let Some(place) = &row.place else { continue };
        let Some(value) = &row.value else { continue };
        // `node.param` of the paper graph, or `kind param`; anything else names code.
        let word = |text: &str| {
            !text.is_empty() && text.bytes().all(|b| b.is_ascii_lowercase() || b == b'_')
        };
        let actual = match (place.split_once(' '), place.split_once('.')) {
            (Some((kind, param)), _) if kind.contains('/') && word(param) => {
                default_of(kind, param)
            }
            (None, Some((node, param))) if word(node) && word(param) => {
                effective_in(&graph, node, param)
            }
            _ => continue,
        };
        covered.push(place.clone());
        if !same_value(&actual, value) {
            problems.push(format!(
                "docs/paper.md says {} is {value} ({place}), but it runs with {actual}",
                row.rule
            ));
        }
    }
    let nodes = graph
        .nodes
        .iter()
        .filter(|n| n.id != "frames" && n.id != "write")
        .map(|node| (format!("{}.", node.id), &node.descriptor));
    let registry = core3d::builtin::registry();
    let resolver = registry.get(RESOLVER).expect("the resolver kind");
    for (prefix, descriptor) in nodes.chain([(format!("{RESOLVER} "), resolver)]) {
        for param in &descriptor.params {
            let place = format!("{prefix}{}", param.name);
            if !RUNTIME_PARAMS.contains(&param.name.as_str()) && !covered.contains(&place) {
                problems.push(format!("docs/paper.md has no row for `{place}`"));
            }
        }
    }
    problems
}

fn paper_md() -> String {
    std::fs::read_to_string(root().join("docs/paper.md")).expect("docs/paper.md")
}

#[test]
fn docs_paper_md_holds_every_param_of_the_paper_graph_at_its_effective_value() {
    let text = paper_md();
    assert!(paper_table(&text).len() > 40);
    let problems = paper_table_problems(&text);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_table_check_finds_a_drifted_value_and_a_missing_row() {
    let text = paper_md();
    let gamma = "| `0.3` | `merge.gamma` |";
    assert!(text.contains(gamma));
    let drifted = text.replace(gamma, "| `0.35` | `merge.gamma` |");
    let problems = paper_table_problems(&drifted);
    assert!(
        problems.len() == 1 && problems[0].contains("merge.gamma") && problems[0].contains("0.35"),
        "{problems:?}"
    );
    let row_start = text
        .find("| gamma: both IoVs above it")
        .expect("the gamma row");
    let row_end = row_start + text[row_start..].find('\n').expect("row end") + 1;
    let missing = format!("{}{}", &text[..row_start], &text[row_end..]);
    assert_eq!(
        paper_table_problems(&missing),
        vec!["docs/paper.md has no row for `merge.gamma`".to_string()]
    );
    assert!(same_value(
        &serde_json::json!([0.3, 0.5]),
        &serde_json::json!([0.3f32, 0.5])
    ));
    assert!(!same_value(
        &serde_json::json!([0.3]),
        &serde_json::json!([0.3, 0.5])
    ));
    assert_eq!(code_span("follows: `\"a\"` here"), Some("\"a\""));
    assert_eq!(code_span("no code"), None);
}

/// (node, param, the paper graphs' value, core3d-plus's value) of each refinement.
const REFINEMENTS: [(&str, &str, f32, f32); 4] = [
    ("merge", "absorb_ratio", 1.0, 0.8),
    ("merge", "sibling_ratio", 0.0, 0.5),
    ("merge", "retire_covered", 0.0, 0.9),
    ("segments", "require_occluder", 0.0, 1.0),
];

/// Numbers at f32 precision (as the operators read them), a bool as 0 or 1.
fn as_number(value: &serde_json::Value) -> f32 {
    value
        .as_f64()
        .map(|v| v as f32)
        .or_else(|| value.as_bool().map(|b| if b { 1.0 } else { 0.0 }))
        .expect("a number or a bool")
}

#[test]
fn the_refinements_are_off_in_every_paper_graph_and_on_in_core3d_plus() {
    for file in paper_graphs() {
        for (node, param, paper, _) in REFINEMENTS {
            let value = as_number(&effective(file, node, param));
            assert_eq!(value, paper, "{file}: {node}.{param}");
        }
    }
    const PLUS: &str = "graphs/core3d-plus.yaml";
    for (node, param, _, plus) in REFINEMENTS {
        let value = as_number(&effective(PLUS, node, param));
        assert_eq!(value, plus, "{PLUS}: {node}.{param}");
        // ... which are the operators' defaults: the learning-free graphs keep them.
        let kind = if node == "merge" {
            "merger/iov"
        } else {
            "back_projector/dbscan"
        };
        assert_eq!(as_number(&default_of(kind, param)), plus, "{kind} {param}");
    }
    // Everything else is the paper graph's.
    let (paper, plus) = (spec(PAPER), spec(PLUS));
    assert_eq!(paper.nodes.len(), plus.nodes.len());
    for (a, b) in paper.nodes.iter().zip(&plus.nodes) {
        let refined: Vec<&str> = REFINEMENTS
            .iter()
            .filter(|(node, ..)| *node == a.id)
            .map(|(_, param, ..)| *param)
            .collect();
        let without = |node: &NodeSpec| {
            let mut node = node.clone();
            node.params
                .retain(|name, _| !refined.contains(&name.as_str()));
            node_key(&node, false)
        };
        assert_eq!(without(a), without(b), "node `{}`", a.id);
    }
}

#[test]
fn every_paper_graph_writes_the_scene_for_eval_semseg_and_prompts_the_papers_template() {
    for file in paper_graphs() {
        let graph = spec(file);
        let scene = graph
            .nodes
            .iter()
            .find(|n| n.operator == "map_writer/scene")
            .unwrap_or_else(|| panic!("{file}: no map_writer/scene node"));
        assert!(
            scene.inputs.iter().any(|e| e.from == "frames/frames"),
            "{file}"
        );
        let classes = effective(file, "label", "classes");
        assert_eq!(classes, "graphs/classes/replica.txt", "{file}");
        assert!(root().join("graphs/classes/replica.txt").is_file());
        // The embedder's w_s reads the labeler's list and prompts.
        for param in ["classes", "template", "templates"] {
            assert_eq!(
                effective(file, "embed", param),
                effective(file, "label", param),
                "{file}: embed.{param}"
            );
        }
        if !file.contains("ovseg") {
            assert_eq!(
                effective(file, "label", "template"),
                "a photo of {}.",
                "{file}"
            );
            assert_eq!(effective(file, "label", "templates"), serde_json::json!([]));
        }
    }
}

#[test]
fn an_embedder_prompting_other_classes_than_the_labeler_is_rejected_naming_both() {
    let (code, stdout, stderr) =
        core3d(&["validate", PAPER, "--set", "embed.template=a {} in a room"]);
    assert_ne!(code, 0, "{stdout}{stderr}");
    let said = format!("{stdout}{stderr}");
    assert!(
        said.contains("template") && said.contains("`embed`") && said.contains("`label`"),
        "{said}"
    );
}

/// masks.json of `core3d masks FILE masks` on Replica frame 0 with a 6 x 6 grid (plus `sets`).
/// The analytic levels 4..6 are squares of a few resized pixels (the frame's short side goes
/// to 32) that upscale 21-fold with soft edges: their stability scores lie near 0.6-0.86, so
/// the stability filter is set to 0.5 here.
fn replica_masks_json(dir: &Path, file: &str, sets: &[&str]) -> serde_json::Value {
    replica_masks(dir, file, sets).0
}

/// masks.json and the log of `replica_masks_json`'s run.
fn replica_masks(dir: &Path, file: &str, sets: &[&str]) -> (serde_json::Value, String) {
    let out = dir.join("masks");
    let out_arg = out.display().to_string();
    let mut args = vec![
        "masks",
        file,
        "masks",
        "--image",
        "examples/data/replica-office0-4f/results/frame000000.jpg",
        "--out",
        &out_arg,
        "--set",
        "masks.points_per_side=6",
        "--set",
        "masks.stability_score_thresh=0.5",
    ];
    for set in sets {
        args.extend(["--set", set]);
    }
    let (code, stdout, stderr) = core3d(&args);
    assert_eq!(code, 0, "{file}: {stdout}{stderr}");
    let report =
        serde_json::from_str(&std::fs::read_to_string(out.join("masks.json")).expect("json"))
            .expect("masks.json is JSON");
    (report, stderr)
}

fn levels_of(report: &serde_json::Value) -> Vec<u64> {
    let mut levels: Vec<u64> = report["masks"]
        .as_array()
        .expect("masks list")
        .iter()
        .map(|m| m["level"].as_u64().expect("a level"))
        .collect();
    levels.sort_unstable();
    levels.dedup();
    levels
}

#[test]
fn the_single_granularity_ablation_gives_the_papers_rows_one_set_each() {
    const FILE: &str = "graphs/ablation-single-granularity.yaml";
    // The paper's rows "Granularity Level = 2 / 4 / 6", each by one --set.
    for level in [2u64, 4, 6] {
        let dir = tempfile::tempdir().expect("temp dir");
        let set = format!("masks.levels=[{level}]");
        let single = replica_masks_json(dir.path(), FILE, &[&set]);
        let params = &single["params"];
        assert_eq!(params["levels"], serde_json::json!([level]), "{params}");
        assert_eq!(
            params["overlap_thresholds"].as_array().map(Vec::len),
            Some(1)
        );
        assert!(
            !single["masks"].as_array().expect("masks").is_empty(),
            "level {level}"
        );
        // Every mask is of the one level asked for, numbered as the paper numbers them.
        assert_eq!(levels_of(&single), vec![level]);
        assert_eq!(single["model"]["name"], "semantic-sam-analytic");
    }
    // The paper's graph on the same frame and grid gives masks of several levels: the check
    // above can tell the two apart.
    let dir = tempfile::tempdir().expect("temp dir");
    let paper = replica_masks_json(dir.path(), PAPER, &[]);
    assert!(levels_of(&paper).len() > 1, "{:?}", levels_of(&paper));
    assert!(levels_of(&paper).iter().all(|l| (1..=6).contains(l)));
}

#[test]
fn without_a_semantic_sam_folder_the_error_names_both_ways_out() {
    // $CORE3D_MODELS holds a SAM folder only: the paper's graph does not fall back to it.
    let models = tempfile::tempdir().expect("temp dir");
    let sam = models.path().join("sam");
    std::fs::create_dir(&sam).expect("mkdir");
    for entry in std::fs::read_dir(root().join("tests/models/sam-analytic"))
        .expect("sam-analytic")
        .flatten()
    {
        std::fs::copy(entry.path(), sam.join(entry.file_name())).expect("copy");
    }
    let out = models.path().join("out").display().to_string();
    let mut command = core3d_test_support::core3d(&[
        "masks",
        PAPER,
        "masks",
        "--image",
        "examples/data/replica-office0-4f/results/frame000000.jpg",
        "--out",
        &out,
    ]);
    command.env("CORE3D_MODELS", models.path());
    let (code, stdout, stderr) = core3d_test_support::run_to_end(&mut command);
    assert_ne!(code, 0, "{stdout}{stderr}");
    assert!(
        stderr.contains("tools/export_semantic_sam.py")
            && stderr.contains("levels_from: sam_multimask"),
        "{stderr}"
    );
}

#[test]
fn sams_multimask_outputs_stand_in_only_when_asked_and_say_so() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (report, stderr) = replica_masks(
        dir.path(),
        PAPER,
        &[
            "masks.levels_from=sam_multimask",
            "masks.levels=[1, 2, 3]",
            "masks.overlap_thresholds=[0.3, 0.5, 0.7]",
        ],
    );
    assert!(
        stderr.contains("sam_multimask") && stderr.contains("not Semantic-SAM"),
        "the log says what stands in: {stderr}"
    );
    assert_eq!(report["model"]["levels_from"], "sam_multimask");
    assert_eq!(report["model"]["name"], "sam-analytic");
    assert!(levels_of(&report).iter().all(|l| (1..=3).contains(l)));
}

#[test]
fn the_paper_graph_and_every_ablation_validate() {
    for file in std::iter::once(PAPER).chain(ABLATIONS.iter().map(|(f, _)| *f)) {
        let (code, stdout, stderr) = core3d(&["validate", file]);
        assert_eq!(code, 0, "{file}: {stdout}{stderr}");
        assert!(stdout.contains(": ok"), "{stdout}");
    }
}

#[test]
fn the_progressive_generator_runs_end_to_end_on_the_replica_frames() {
    let out = tempfile::tempdir().expect("temp dir");
    let out_dir = out.path().display().to_string();
    let (code, stdout, stderr) = core3d(&[
        "run",
        MASKS_ONLY,
        "--out",
        &out_dir,
        "-q",
        "--stats",
        "--set",
        "masks.points_per_side=6",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stderr.contains("done: 4 frames"), "{stderr}");
    let objects = std::fs::read_to_string(out.path().join("objects.json")).expect("objects.json");
    assert!(objects.contains("\"id\""), "{objects}");
}

#[test]
fn the_paper_graph_and_every_ablation_run_on_the_replica_frames() {
    for file in std::iter::once(PAPER).chain(ABLATIONS.iter().map(|(f, _)| *f)) {
        let out = tempfile::tempdir().expect("temp dir");
        let out_dir = out.path().display().to_string();
        // A 6 x 6 prompt grid keeps the test short; the graph's own grid is 32 x 32. The
        // stability filter at 0.5 lets the analytic models' small levels through (see
        // `replica_masks_json`).
        let (code, stdout, stderr) = core3d(&[
            "run",
            file,
            "--out",
            &out_dir,
            "-q",
            "--set",
            "masks.points_per_side=6",
            "--set",
            "masks.stability_score_thresh=0.5",
        ]);
        assert_eq!(code, 0, "{file}: {stdout}{stderr}");
        assert!(stderr.contains("done: 4 frames"), "{file}: {stderr}");
        let objects: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join("objects.json")).expect("objects.json"),
        )
        .expect("objects.json is JSON");
        let list = objects
            .get("objects")
            .and_then(|o| o.as_array())
            .cloned()
            .unwrap_or_default();
        assert!(!list.is_empty(), "{file}: no objects");
        assert!(
            list.iter()
                .all(|o| o.get("label").is_some_and(|l| l.is_string())),
            "{file}: every object has a label"
        );
        assert!(out.path().join("map.ply").is_file(), "{file}");
        assert!(
            out.path().join("scene.ply").is_file(),
            "{file}: scene for eval semseg"
        );
        let record: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join("labels.json")).expect("labels.json"),
        )
        .expect("labels.json is JSON");
        assert_eq!(
            record["classes_file"], "graphs/classes/replica.txt",
            "{file}"
        );
        assert!(
            record["classes"]
                .as_array()
                .is_some_and(|c| c.len() > 90 && c.iter().any(|n| n == "wall-plug")),
            "{file}: {record}"
        );
        if !file.contains("ovseg") {
            assert_eq!(record["templates"], serde_json::json!(["a photo of {}."]));
        }
    }
}

#[test]
fn eval_semseg_says_which_class_list_the_map_was_labelled_with() {
    let dir = tempfile::tempdir().expect("temp dir");
    let synth = dir.path().join("synth");
    let synth_arg = synth.display().to_string();
    let (code, stdout, stderr) = core3d(&[
        "synth", "--out", &synth_arg, "--frames", "3", "--width", "80", "--height", "60",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    // The synthetic scene's own classes, as the paper's protocol prompts them.
    let classes = dir.path().join("classes.txt");
    let classes_arg = classes.display().to_string();
    let (code, stdout, stderr) =
        core3d(&["eval", "classes", "--gt", &synth_arg, "--out", &classes_arg]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let list = std::fs::read_to_string(&classes).expect("classes.txt");
    let names: Vec<&str> = list.lines().filter(|l| !l.starts_with('#')).collect();
    assert!(
        names.contains(&"wall") && names.contains(&"floor"),
        "{list}"
    );
    let out = dir.path().join("map");
    let out_arg = out.display().to_string();
    let set_classes = format!("label.classes={classes_arg}");
    let (code, stdout, stderr) = core3d(&[
        "run",
        PAPER,
        "--input",
        &synth_arg,
        "--out",
        &out_arg,
        "-q",
        "--set",
        "masks.points_per_side=6",
        "--set",
        "masks.stability_score_thresh=0.5",
        "--set",
        &set_classes,
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let report = dir.path().join("semseg.json");
    let report_arg = report.display().to_string();
    let (code, stdout, stderr) = core3d(&[
        "eval",
        "semseg",
        "--map",
        &out_arg,
        "--gt",
        &synth_arg,
        "--json",
        &report_arg,
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let line = format!("labelled with {} classes from {classes_arg}", names.len());
    assert!(stdout.contains(&line), "{stdout}");
    assert!(stdout.contains("template \"a photo of {}.\""), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("JSON");
    assert_eq!(json["labelled_with"]["classes_file"], classes_arg.as_str());
    assert!(json["mIoU"].is_number(), "{json}");
    // A later run into the same folder with another labeler leaves no stale record, and the
    // report says there is none.
    let (code, stdout, stderr) = core3d(&[
        "run",
        "graphs/synthetic-oracle.yaml",
        "--input",
        &synth_arg,
        "--out",
        &out_arg,
        "-q",
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(!out.join("labels.json").exists());
    let (code, stdout, _) = core3d(&["eval", "semseg", "--map", &out_arg, "--gt", &synth_arg]);
    assert_eq!(code, 0);
    assert!(stdout.contains("labelled with: not recorded"), "{stdout}");
}

#[test]
fn eval_classes_asks_for_a_table_where_the_ground_truth_has_ids_only() {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(
        dir.path().join("scene0000_00_vh_clean_2.labels.ply"),
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty ushort label\nend_header\n0 0 0 5\n1 0 0 0\n0 1 0 32\n",
    )
    .expect("labels.ply");
    let scene = dir.path().display().to_string();
    let (code, stdout, stderr) = core3d(&["eval", "classes", "--gt", &scene]);
    assert_ne!(code, 0, "{stdout}");
    assert!(
        stderr.contains("--classes") && stderr.contains("nyu40-ids.txt"),
        "{stderr}"
    );
    // With the shipped NYU40 table: named, in id order, unlabelled points left out.
    let (code, stdout, stderr) = core3d(&[
        "eval",
        "classes",
        "--gt",
        &scene,
        "--classes",
        "graphs/classes/nyu40-ids.txt",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let names: Vec<&str> = stdout.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(names, vec!["chair", "night stand"]);
}

#[test]
fn eval_classes_names_a_missing_ground_truth() {
    let dir = tempfile::tempdir().expect("temp dir");
    let missing = dir.path().join("nothing").display().to_string();
    let (code, stdout, stderr) = core3d(&["eval", "classes", "--gt", &missing]);
    assert_ne!(code, 0, "{stdout}");
    assert!(stderr.contains("nothing"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

fn write_test_image(path: &Path, width: u32, height: u32) {
    let image = image::RgbImage::from_fn(width, height, |x, y| {
        image::Rgb([(x * 7) as u8, (y * 5) as u8, 100])
    });
    image.save(path).expect("write image");
}

fn square(x: i64, y: i64, half: i64) -> [i64; 4] {
    let clip = |v: i64| v.clamp(0, 32);
    [
        clip(x - half),
        clip(y - half),
        clip(x + half + 1),
        clip(y + half + 1),
    ]
}

/// Runs `core3d masks` on the progressive test graph over the 32 x 32 test image with a 4 x 4
/// grid, levels 1..3 and tau_k = [1.0, 0.5, 0.8] (plus `extra` settings); returns masks.json
/// and its folder.
fn progressive_masks_json(dir: &Path, extra: &[&str]) -> (serde_json::Value, PathBuf) {
    let image = dir.join("image.png");
    write_test_image(&image, 32, 32);
    let out = dir.join("masks");
    let image_arg = image.display().to_string();
    let out_arg = out.display().to_string();
    let mut args = vec![
        "masks",
        MASKS_ONLY,
        "masks",
        "--image",
        &image_arg,
        "--out",
        &out_arg,
        "--set",
        "masks.points_per_side=4",
        "--set",
        "masks.levels=[1, 2, 3]",
        "--set",
        "masks.overlap_thresholds=[1.0, 0.5, 0.8]",
    ];
    args.extend_from_slice(extra);
    let (code, stdout, stderr) = core3d(&args);
    assert_eq!(code, 0, "{stdout}{stderr}");
    let report =
        serde_json::from_str(&std::fs::read_to_string(out.join("masks.json")).expect("json"))
            .expect("masks.json is JSON");
    (report, out)
}

/// Level 1: the 17x17 squares of cells (8, 8) and (8, 24); level 2: all inside them;
/// level 3: the 5x5 squares at x = 20 and 28 (those at x = 4, 12 lie inside level 1).
fn expected_progressive_masks() -> Vec<([i64; 4], i64)> {
    let mut expected = vec![(square(8, 8, 8), 1), (square(8, 24, 8), 1)];
    for y in [4, 12, 20] {
        for x in [20, 28] {
            expected.push((square(x, y, 2), 3));
        }
    }
    expected
}

#[test]
fn masks_command_writes_the_hand_computed_progressive_masks() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (report, out) = progressive_masks_json(dir.path(), &[]);
    // The effective params: what was set and every default.
    let params = &report["params"];
    assert_eq!(params["points_per_side"], 4);
    assert_eq!(params["levels"], serde_json::json!([1, 2, 3]));
    assert_eq!(params["levels_from"], "semantic_sam");
    // The model folder the levels came from.
    assert_eq!(report["model"]["name"], "semantic-sam-analytic");
    assert_eq!(report["model"]["levels_from"], "semantic_sam");
    assert!(report["model"]["folder"]
        .as_str()
        .is_some_and(|f| f.ends_with("semantic-sam-analytic")));
    assert_eq!(
        params["box_nms_thresh"]
            .as_f64()
            .map(|v| (v * 100.0).round()),
        Some(70.0)
    );
    let expected = expected_progressive_masks();
    let masks = report["masks"].as_array().expect("masks list");
    assert_eq!(masks.len(), expected.len());
    for (index, (mask, (bbox, level))) in masks.iter().zip(&expected).enumerate() {
        let file = format!("mask_{index:03}.png");
        assert_eq!(mask["file"], file.as_str());
        assert_eq!(mask["bbox"], serde_json::json!(bbox));
        assert_eq!(mask["level"], *level);
        let area = (bbox[2] - bbox[0]) * (bbox[3] - bbox[1]);
        assert_eq!(mask["area"], area);
        assert!(mask["score"].as_f64().is_some_and(|s| s > 0.88));
        // Logits 10 (h - d) at L-inf distance d (integer) from the centre, h = 2.5, 4.5 or 8.5:
        // above +1 and above -1 are the same pixels (d <= h - 0.5), so stability 1.
        assert_eq!(mask["stability"], 1.0, "{file}");
        let picture = image::open(out.join(&file)).expect("mask png").to_luma8();
        assert_eq!(picture.dimensions(), (32, 32));
        let set = picture.pixels().filter(|p| p[0] != 0).count() as i64;
        assert_eq!(set, area, "{file}");
        assert_ne!(picture.get_pixel(bbox[0] as u32, bbox[1] as u32)[0], 0);
    }
    let overlay = image::open(out.join("overlay.png"))
        .expect("overlay")
        .to_rgb8();
    assert_eq!(overlay.dimensions(), (32, 32));
    // The file keeps the key order: params, then masks with file, bbox, area, score,
    // level and (SAM's) stability.
    let text = std::fs::read_to_string(out.join("masks.json")).expect("masks.json");
    let masks_at = text.find("\"masks\"").expect("a masks key");
    assert!(text.find("\"params\"").is_some_and(|at| at < masks_at));
    let first = &text[masks_at..];
    let positions: Vec<usize> = ["file", "bbox", "area", "score", "level", "stability"]
        .iter()
        .map(|key| first.find(&format!("\"{key}\"")).expect(key))
        .collect();
    assert!(positions.windows(2).all(|w| w[0] < w[1]), "{first}");
}

#[test]
fn masks_command_writes_each_masks_stability_score() {
    // Offset 6 on logits 10 (h - d): above +6 is d <= h - 0.6, above -6 is d <= h + 0.6
    // (clipped to the frame), so by hand:
    //   17x17 at (8, 8), h = 8.5:  15 x 15 / (18 x 18 clipped at 0) = 225 / 324;
    //   17x17 at (8, 24):          15 x 15 / (18 x 17, clipped at 0 and 32) = 225 / 306;
    //   5x5, h = 2.5:              3 x 3 / 7 x 7 = 9 / 49.
    // The unstable bottom row (gain 0.5, logits <= 1.25) has stability 0 and stays out at
    // threshold 0.1, so the masks are those of the default run.
    let dir = tempfile::tempdir().expect("temp dir");
    let (report, _) = progressive_masks_json(
        dir.path(),
        &[
            "--set",
            "masks.stability_score_offset=6",
            "--set",
            "masks.stability_score_thresh=0.1",
        ],
    );
    let expected = expected_progressive_masks();
    let masks = report["masks"].as_array().expect("masks list");
    assert_eq!(masks.len(), expected.len());
    let mut want = vec![225.0 / 324.0, 225.0 / 306.0];
    want.resize(expected.len(), 9.0 / 49.0);
    for ((mask, (bbox, _)), want) in masks.iter().zip(&expected).zip(want) {
        assert_eq!(mask["bbox"], serde_json::json!(bbox));
        let got = mask["stability"].as_f64().expect("a stability score");
        assert!((got - want).abs() < 1e-6, "{bbox:?}: {got} vs {want}");
    }
}

#[test]
fn masks_command_bad_input_is_named() {
    let dir = tempfile::tempdir().expect("temp dir");
    let image = dir.path().join("image.png");
    write_test_image(&image, 32, 32);
    let depth = dir.path().join("depth.png");
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(16, 16)
        .save(&depth)
        .expect("write depth");
    let out = dir.path().join("out").display().to_string();
    let image_arg = image.display().to_string();
    let run = |node: &str, extra: &[&str]| {
        let mut args = vec![
            "masks", MASKS_ONLY, node, "--image", &image_arg, "--out", &out,
        ];
        args.extend_from_slice(extra);
        core3d(&args)
    };
    let (code, _, stderr) = run("merge", &[]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("`merge`") && stderr.contains("not a mask generator"),
        "{stderr}"
    );
    let (code, _, stderr) = run("nosuch", &[]);
    assert_ne!(code, 0);
    assert!(stderr.contains("no node `nosuch`"), "{stderr}");
    let depth_arg = depth.display().to_string();
    let (code, _, stderr) = run("masks", &["--depth", &depth_arg]);
    assert_ne!(code, 0);
    assert!(
        stderr.contains("16x16") && stderr.contains("32x32"),
        "{stderr}"
    );
    let (code, _, stderr) = core3d(&[
        "masks",
        MASKS_ONLY,
        "masks",
        "--image",
        "/no/such.png",
        "--out",
        &out,
    ]);
    assert_ne!(code, 0);
    assert!(stderr.contains("/no/such.png"), "{stderr}");
    // A bad param value is reported by validation, naming the param.
    let (code, _, stderr) = run("masks", &["--set", "masks.overlap_thresholds=[0.5]"]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("overlap_thresholds"), "{stderr}");
}
