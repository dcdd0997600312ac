//! Validation reports every problem of a graph at once, each with file, line and node.

mod common;

use core3d::graph::{parse_graph_file, validate};
use core3d::Registry;

fn problems(name: &str) -> Vec<(u64, Option<String>, String)> {
    let path = common::root().join("tests/graphs").join(name);
    let spec = parse_graph_file(&path).unwrap();
    let error = match validate(&spec, &Registry::builtin()) {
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
    assert!(unknown.2.contains("known kinds: ") && unknown.2.contains("back_projector,"));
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
    let registry = Registry::builtin();
    for entry in std::fs::read_dir(common::root().join("graphs")).unwrap() {
        let path = entry.unwrap().path();
        let spec = parse_graph_file(&path).unwrap();
        if let Err(error) = validate(&spec, &registry) {
            panic!("{}: {error}", path.display());
        }
    }
}
