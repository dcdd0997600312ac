//! Validation reports every problem of a graph at once, each with file, line and node.

use crate::common;

use core3d::graph::{parse_graph_file, validate};

fn problems(name: &str) -> Vec<(u64, Option<String>, String)> {
    let path = common::root().join("tests/graphs").join(name);
    let spec = parse_graph_file(&path).unwrap();
    let error = match validate(&spec, &core3d::builtin::registry()) {
        Ok(_) => panic!("{name} should not validate"),
        Err(error) => error,
    };
    for diagnostic in error.diagnostics() {
        assert!(diagnostic.to_string().contains(name), "{diagnostic}");
    }
    error
        .diagnostics()
        .iter()
        .map(|d| (d.location.line, d.node.clone(), d.message.clone()))
        .collect()
}

fn find<'a>(
    found: &'a [(u64, Option<String>, String)],
    text: &str,
) -> &'a (u64, Option<String>, String) {
    found
        .iter()
        .find(|(_, _, message)| message.contains(text))
        .unwrap_or_else(|| panic!("no problem mentions `{text}`: {found:#?}"))
}

#[test]
fn every_problem_is_reported_with_its_line_and_node() {
    let found = problems("broken.yaml");
    let unknown_param = find(&found, "unknown param `strid`");
    assert_eq!(unknown_param.0, 7);
    assert_eq!(unknown_param.1.as_deref(), Some("frames"));
    assert!(unknown_param.2.contains(
        "valid params: depth_scale, depth_trunc, fps, max_frames, on_bad_frame, path, stride"
    ));

    assert_eq!(find(&found, "k must be positive").0, 11);
    let duplicate = find(&found, "duplicate node id `masks`");
    assert_eq!(duplicate.0, 14);
    assert!(duplicate.2.contains("first declared at line 8"));
    let unknown = find(&found, "unknown operator `mask_generator/nope`");
    assert_eq!(unknown.0, 15);
    assert!(unknown.2.contains("known kinds: ") && unknown.2.contains("back_projector/dbscan,"));
    assert!(unknown.2.contains("mask_generator/geometric"));
    let mismatch = find(&found, "type mismatch");
    assert_eq!(mismatch.0, 19);
    assert!(mismatch
        .2
        .contains("takes `core3d.MaskSet`, but `frames/frames` produces `core3d.Frame`"));
    let replicas = find(&found, "stateful and cannot have replicas");
    assert_eq!((replicas.0, replicas.1.as_deref()), (22, Some("merge")));
    assert_eq!(find(&found, "no node `ghost`").0, 24);
    let missing = find(&found, "required input `map`");
    assert_eq!(missing.1.as_deref(), Some("write"));
    let port = find(&found, "no input port `mapp`");
    assert_eq!(port.0, 28);
    assert!(port.2.contains("its inputs: map"));
    assert!(found.len() >= 9, "{found:#?}");
    // Sorted by line.
    assert!(found.windows(2).all(|w| w[0].0 <= w[1].0));
}

#[test]
fn cycles_are_reported() {
    let found = problems("cycle.yaml");
    let cycle = find(&found, "cycle through nodes");
    assert!(
        cycle.2.contains("`a`") && cycle.2.contains("`b`"),
        "{}",
        cycle.2
    );
}

#[test]
fn the_shipped_graphs_validate() {
    let registry = core3d::builtin::registry();
    for entry in std::fs::read_dir(common::root().join("graphs")).unwrap() {
        let path = entry.unwrap().path();
        // graphs/classes/ holds the class lists the graphs name.
        if path.extension().is_none_or(|e| e != "yaml") {
            continue;
        }
        let spec = parse_graph_file(&path).unwrap();
        if let Err(error) = validate(&spec, &registry) {
            panic!("{}: {error}", path.display());
        }
    }
}

/// A frames -> masks -> back_projector -> merger -> writers graph with the given params lines
/// under the back-projector and the scene writer.
fn scene_graph(projector_params: &str, scene_params: &str) -> String {
    format!(
        "name: linked
nodes:
  - id: frames
    operator: frame_source/replica
    params:
      path: examples/data/replica-office0-4f
  - id: masks
    operator: mask_generator/geometric
    inputs:
      frames: frames/frames
  - id: segments
    operator: back_projector/dbscan
    inputs:
      masks: masks/masks
{projector_params}
  - id: merge
    operator: merger/iov
    inputs:
      segments: segments/segments
  - id: write
    operator: map_writer/files
    inputs:
      map: merge/map
  - id: scene
    operator: map_writer/scene
    inputs:
      frames: frames/frames
{scene_params}
"
    )
}

fn scene_voxel(text: &str) -> Result<f64, Vec<String>> {
    let spec = core3d::graph::parse_graph(text, std::path::Path::new("linked.yaml")).unwrap();
    match validate(&spec, &core3d::builtin::registry()) {
        Ok(graph) => {
            let scene = &graph.nodes[graph.node_index("scene").unwrap()];
            Ok(scene.params["voxel_size"].as_f64().unwrap())
        }
        Err(error) => Err(error.diagnostics().iter().map(|d| d.to_string()).collect()),
    }
}

#[test]
fn the_scene_writer_follows_the_back_projectors_voxel_size() {
    // Neither sets it: the back-projector's default (0.01 m).
    let voxel = scene_voxel(&scene_graph("", "")).unwrap();
    assert!((voxel - 0.01).abs() < 1e-7, "{voxel}");
    // The back-projector sets it: the scene writer takes it.
    let voxel = scene_voxel(&scene_graph("    params:\n      voxel_size: 0.03", "")).unwrap();
    assert!((voxel - 0.03).abs() < 1e-7, "{voxel}");
    // Both set the same value: accepted.
    let voxel = scene_voxel(&scene_graph(
        "    params:\n      voxel_size: 0.03",
        "    params:\n      voxel_size: 0.03",
    ))
    .unwrap();
    assert!((voxel - 0.03).abs() < 1e-7, "{voxel}");
}

#[test]
fn a_scene_voxel_size_other_than_the_back_projectors_is_rejected_naming_both_nodes() {
    let problems =
        scene_voxel(&scene_graph("", "    params:\n      voxel_size: 0.05")).unwrap_err();
    assert_eq!(problems.len(), 1, "{problems:#?}");
    let problem = &problems[0];
    for part in [
        "`scene`",
        "`segments`",
        "0.05",
        "0.01",
        "back_projector",
        "linked.yaml:",
    ] {
        assert!(problem.contains(part), "no {part} in {problem}");
    }
    // Two back-projectors that disagree leave the scene writer nothing to follow.
    let mut text = scene_graph("    params:\n      voxel_size: 0.02", "");
    text.push_str(
        "  - id: segments_b
    operator: back_projector/dbscan
    params:
      voxel_size: 0.04
    inputs:
      masks: masks/masks
",
    );
    let problems = scene_voxel(&text).unwrap_err();
    let joined = problems.join("\n");
    assert!(
        joined.contains("`segments`") && joined.contains("`segments_b`") && joined.contains("0.04"),
        "{joined}"
    );
}

#[test]
fn renamed_kinds_keep_working_under_their_former_names_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("old-names.yaml");
    std::fs::write(
        &file,
        "nodes:\n  - id: frames\n    operator: frame_source/blank\n    params: {count: 2, width: 32, height: 24}\n  - id: masks\n    operator: mask_generator/geometric\n    inputs: {frames: frames/frames}\n  - id: segments\n    operator: back_projector\n    inputs: {masks: masks/masks}\n  - id: merge\n    operator: merger\n    inputs: {segments: segments/segments}\n  - id: write\n    operator: map_writer\n    inputs: {map: merge/map}\n  - id: scene\n    operator: scene_writer\n    inputs: {frames: frames/frames}\n",
    )
    .unwrap();
    let spec = parse_graph_file(&file).unwrap();
    let graph = validate(&spec, &core3d::builtin::registry()).unwrap();
    let kinds: Vec<&str> = graph
        .nodes
        .iter()
        .map(|n| n.descriptor.kind.as_str())
        .collect();
    for kind in [
        "back_projector/dbscan",
        "merger/iov",
        "map_writer/files",
        "map_writer/scene",
    ] {
        assert!(kinds.contains(&kind), "{kinds:?}");
    }
    let (code, _, stderr) = common::run_core3d(&["validate", file.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stderr.contains("node `merge`: operator `merger` is now called `merger/iov`")
            && stderr.contains("old-names.yaml:12"),
        "{stderr}"
    );
}
