//! Tests of [`validate`]: every problem it reports, and the graph it resolves.

use super::*;
use crate::graph::parse_graph;
use core3d_api::{
    Frame, MaskSet, ObjectMap, OperatorError, ParamDocs, Params, PortSpec, Segments3D,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct NoParams {}

impl Params for NoParams {}

#[derive(Clone, Debug, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub(crate) struct CameraParams {
    /// frames per second
    fps: u32,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self { fps: 30 }
    }
}

impl Params for CameraParams {}

fn not_built<P: Params>(
    _: P,
    _: &core3d_api::BuildContext,
) -> Result<core3d_api::NodeInstance, OperatorError> {
    Err(OperatorError::invalid("test kinds are never built"))
}

fn kind(name: &str) -> OperatorDescriptor {
    OperatorDescriptor::new::<NoParams, _>(name, "a test kind", not_built::<NoParams>)
}

/// The test kinds, by role:
/// - `test/camera`: source of `frames` (Frame), param `fps`;
/// - `test/masker`: `frames` -> `masks` (MaskSet), replicable;
/// - `test/lifter`: `frames` + `masks` -> `segments` (Segments3D), stateful;
/// - `test/mapper`: `segments` -> `map` (ObjectMap), stateful;
/// - `test/relay`: `frames` -> `frames`, replicable;
/// - `test/either`: sink of `frames` or `masks` (exactly one), stateful;
/// - `test/probe`: `frames` -> `frames` in a process of its own (external).
pub(crate) fn registry() -> Registry {
    let frames = || PortSpec::of::<Frame>("frames", "");
    let mut registry = Registry::new();
    let kinds = [
        OperatorDescriptor::new::<CameraParams, _>(
            "test/camera",
            "a test source",
            not_built::<CameraParams>,
        )
        .output(frames()),
        kind("test/masker")
            .input(frames())
            .output(PortSpec::of::<MaskSet>("masks", ""))
            .replicable(),
        kind("test/lifter")
            .input(frames())
            .input(PortSpec::of::<MaskSet>("masks", ""))
            .output(PortSpec::of::<Segments3D>("segments", "")),
        kind("test/mapper")
            .input(PortSpec::of::<Segments3D>("segments", ""))
            .output(PortSpec::of::<ObjectMap>("map", "")),
        kind("test/relay")
            .input(frames())
            .output(frames())
            .replicable(),
        kind("test/either")
            .input(frames().optional())
            .input(PortSpec::of::<MaskSet>("masks", "").optional())
            .exactly_one_of(&["frames", "masks"]),
        kind("test/probe")
            .input(frames())
            .output(frames())
            .external_process(),
    ];
    for descriptor in kinds {
        registry.register(descriptor).unwrap();
    }
    registry
}

/// The diagnostics of a spec that must fail validation, as (line, node, message).
pub(crate) fn problems_of(spec: &GraphSpec) -> Vec<(u64, Option<String>, String)> {
    match validate(spec, &registry()) {
        Ok(graph) => panic!("graph `{}` was accepted", graph.name),
        Err(error) => error
            .diagnostics()
            .iter()
            .map(|d| (d.location.line, d.node.clone(), d.message.clone()))
            .collect(),
    }
}

/// The diagnostics of graph YAML that must fail validation, as (line, message).
pub(crate) fn yaml_problems(yaml: &str) -> Vec<(u64, String)> {
    let spec = parse_graph(yaml, Path::new("g.yaml")).unwrap();
    problems_of(&spec)
        .into_iter()
        .map(|(line, _, message)| (line, message))
        .collect()
}

pub(crate) fn validate_yaml(yaml: &str) -> Graph {
    let spec = parse_graph(yaml, Path::new("g.yaml")).unwrap();
    match validate(&spec, &registry()) {
        Ok(graph) => graph,
        Err(error) => panic!("{error}"),
    }
}

fn owned(problems: &[(u64, &str)]) -> Vec<(u64, String)> {
    problems
        .iter()
        .map(|(line, message)| (*line, message.to_string()))
        .collect()
}

#[test]
fn nodes_come_out_in_topological_order_with_edges_reindexed() {
    // Declared consumers first: lifter(0) <- camera(2), masker(1); masker(1) <- camera(2).
    let spec = GraphSpec::new("diamond")
        .node(
            NodeSpec::new("lift", "test/lifter")
                .input("frames", "cam/frames")
                .input("masks", "mask/masks"),
        )
        .node(
            NodeSpec::new("mask", "test/masker")
                .input("frames", "cam/frames")
                .replicas(3),
        )
        .node(NodeSpec::new("cam", "test/camera").param("fps", 10));
    let graph = match validate(&spec, &registry()) {
        Ok(graph) => graph,
        Err(error) => panic!("{error}"),
    };
    let ids: Vec<&str> = graph.nodes.iter().map(|n| n.id.as_str()).collect();
    assert_eq!(ids, ["cam", "mask", "lift"]);
    // Edges in the order they were checked (by consumer as declared, then by input), with
    // the new indices: cam 0, mask 1, lift 2.
    assert_eq!(
        graph.edges,
        [
            Edge {
                from: 0,
                from_port: 0,
                to: 2,
                to_port: 0
            },
            Edge {
                from: 1,
                from_port: 0,
                to: 2,
                to_port: 1
            },
            Edge {
                from: 0,
                from_port: 0,
                to: 1,
                to_port: 0
            },
        ]
    );
    assert_eq!(graph.nodes[1].replicas, 3);
    assert_eq!(graph.nodes[0].params["fps"], serde_json::json!(10));
    assert_eq!(graph.nodes[2].descriptor.kind, "test/lifter");
    assert_eq!(graph.name, "diamond");
    assert_eq!(graph.channel_capacity, DEFAULT_CHANNEL_CAPACITY);
    assert_eq!(graph.node_index("lift"), Some(2));
}

#[test]
fn a_chain_declared_backwards_runs_forwards() {
    let graph = validate_yaml(
        "nodes:
  - id: map
    operator: test/mapper
    inputs: {segments: lift/segments}
  - id: lift
    operator: test/lifter
    inputs: {frames: cam/frames, masks: mask/masks}
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
  - id: cam
    operator: test/camera
",
    );
    let ids: Vec<&str> = graph.nodes.iter().map(|n| n.id.as_str()).collect();
    assert_eq!(ids, ["cam", "mask", "lift", "map"]);
    // The name comes from the file's stem when the graph has none.
    assert_eq!(graph.name, "g");
    for edge in &graph.edges {
        assert!(edge.from < edge.to, "{edge:?} runs backwards");
    }
    assert_eq!(graph.edges.len(), 4);
}

#[test]
fn an_unknown_kind_is_reported_at_its_operator_line_with_every_known_kind() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
  - id: seg
    operator: test/segmenter
    inputs: {frames: cam/frames}
",
    );
    assert_eq!(
        problems,
        owned(&[(
            5,
            "unknown operator `test/segmenter`; known kinds: test/camera, test/either, \
             test/lifter, test/mapper, test/masker, test/probe, test/relay"
        )])
    );
}

#[test]
fn an_unknown_input_port_lists_the_inputs_and_leaves_the_required_one_missing() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
  - id: mask
    operator: test/masker
    inputs:
      images: cam/frames
",
    );
    assert_eq!(
        problems,
        owned(&[
            (4, "required input `frames` (core3d.Frame) is not connected"),
            (
                7,
                "`test/masker` has no input port `images`; its inputs: frames"
            ),
        ])
    );
}

#[test]
fn an_input_wired_into_a_source_says_the_kind_has_no_inputs() {
    let spec = GraphSpec::new("g")
        .node(NodeSpec::new("cam", "test/camera"))
        .node(NodeSpec::new("cam2", "test/camera").input("frames", "cam/frames"));
    assert_eq!(
        problems_of(&spec),
        [(
            0,
            Some("cam2".to_string()),
            "`test/camera` has no inputs, but input `frames` is wired".to_string()
        )]
    );
}

#[test]
fn an_unknown_output_port_lists_the_producer_s_outputs_or_none() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
  - id: mask
    operator: test/masker
    inputs:
      frames: cam/images
  - id: sink
    operator: test/either
    inputs:
      frames: cam/frames
  - id: relay
    operator: test/relay
    inputs:
      frames: sink/frames
",
    );
    assert_eq!(
        problems,
        owned(&[
            (
                7,
                "input `frames` is wired to `cam/images`, but node `cam` (test/camera) has no \
                 output `images`; its outputs: frames"
            ),
            (
                15,
                "input `frames` is wired to `sink/frames`, but node `sink` (test/either) has no \
                 output `frames`; its outputs: none"
            ),
        ])
    );
}

#[test]
fn a_wire_to_a_missing_node_or_without_an_output_name_is_reported() {
    let spec = GraphSpec::new("g")
        .node(NodeSpec::new("cam", "test/camera"))
        .node(NodeSpec::new("a", "test/relay").input("frames", "ghost/frames"))
        .node(NodeSpec::new("b", "test/relay").input("frames", "cam"));
    let messages: Vec<String> = problems_of(&spec).into_iter().map(|p| p.2).collect();
    assert_eq!(
        messages,
        [
            "input `frames` is wired to `ghost/frames`, but there is no node `ghost`",
            "input `frames` must be written `node/output`, not `cam`",
        ]
    );
}

#[test]
fn a_type_mismatch_names_both_types_at_the_edge_line_and_counts_as_connected() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
  - id: lift
    operator: test/lifter
    inputs:
      frames: cam/frames
      masks: cam/frames
",
    );
    // The mistyped `masks` is wired, so it is not also reported as missing.
    assert_eq!(
        problems,
        owned(&[(
            8,
            "type mismatch: input `masks` takes `core3d.MaskSet`, but `cam/frames` produces \
             `core3d.Frame`"
        )])
    );
}

#[test]
fn a_missing_required_input_is_reported_at_the_node_line() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
  - id: lift
    operator: test/lifter
    inputs: {frames: cam/frames}
  - id: map
    operator: test/mapper
",
    );
    assert_eq!(
        problems,
        owned(&[
            (
                4,
                "required input `masks` (core3d.MaskSet) is not connected"
            ),
            (
                7,
                "required input `segments` (core3d.Segments3D) is not connected"
            ),
        ])
    );
}

#[test]
fn exactly_one_of_rejects_none_and_both_but_accepts_one() {
    let group = |inputs: &[(&str, &str)]| {
        let mut sink = NodeSpec::new("sink", "test/either");
        for (port, from) in inputs {
            sink = sink.input(port, from);
        }
        GraphSpec::new("g")
            .node(NodeSpec::new("cam", "test/camera"))
            .node(NodeSpec::new("mask", "test/masker").input("frames", "cam/frames"))
            .node(sink)
    };
    let message = |count: usize| {
        vec![(
            0,
            Some("sink".to_string()),
            format!("exactly one of the inputs `frames`, `masks` must be connected ({count} are)"),
        )]
    };
    assert_eq!(problems_of(&group(&[])), message(0));
    assert_eq!(
        problems_of(&group(&[("frames", "cam/frames"), ("masks", "mask/masks")])),
        message(2)
    );
    for one in [("frames", "cam/frames"), ("masks", "mask/masks")] {
        assert!(validate(&group(&[one]), &registry()).is_ok(), "{one:?}");
    }
}

#[test]
fn a_cycle_is_reported_once_at_its_first_node() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
  - id: r1
    operator: test/relay
    inputs: {frames: r2/frames}
  - id: r2
    operator: test/relay
    inputs: {frames: r1/frames}
",
    );
    assert_eq!(problems, owned(&[(4, "cycle through nodes `r1`, `r2`")]));
}

#[test]
fn a_cycle_report_names_only_the_nodes_on_the_cycle_not_those_downstream() {
    // `down` is declared first and reads the cycle; it is not on it.
    let problems = yaml_problems(
        "nodes:
  - id: down
    operator: test/relay
    inputs: {frames: r2/frames}
  - id: r1
    operator: test/relay
    inputs: {frames: r2/frames}
  - id: r2
    operator: test/relay
    inputs: {frames: r1/frames}
",
    );
    assert_eq!(problems, owned(&[(5, "cycle through nodes `r1`, `r2`")]));
}

#[test]
fn replicas_of_zero_or_above_the_maximum_are_reported_at_the_replicas_line() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
  - id: none
    operator: test/masker
    inputs: {frames: cam/frames}
    replicas: 0
  - id: many
    operator: test/masker
    inputs: {frames: cam/frames}
    replicas: 257
",
    );
    assert_eq!(
        problems,
        owned(&[
            (7, "replicas must be at least 1"),
            (
                11,
                "257 replicas is more than the 256 a node may have (each is a thread with its \
                 own operator instance)"
            ),
        ])
    );
    let most = GraphSpec::new("g")
        .node(NodeSpec::new("cam", "test/camera"))
        .node(
            NodeSpec::new("mask", "test/masker")
                .input("frames", "cam/frames")
                .replicas(MAX_REPLICAS),
        );
    let graph = validate(&most, &registry()).ok().unwrap();
    assert_eq!(graph.nodes[1].replicas, 256);
}

#[test]
fn replicas_of_a_source_or_a_stateful_kind_are_rejected() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
    replicas: 2
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
    replicas: 4
  - id: lift
    operator: test/lifter
    inputs: {frames: cam/frames, masks: mask/masks}
    replicas: 3
",
    );
    // The replicable masker's 4 replicas are fine.
    assert_eq!(
        problems,
        owned(&[
            (4, "`test/camera` is a source; sources cannot have replicas"),
            (
                12,
                "`test/lifter` is stateful and cannot have replicas (replicas: 3)"
            ),
        ])
    );
}

#[test]
fn duplicate_ids_and_ids_with_a_slash_are_rejected() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
  - id: cam
    operator: test/camera
  - id: a/b
    operator: test/camera
",
    );
    assert_eq!(
        problems,
        owned(&[
            (4, "duplicate node id `cam` (first declared at line 2)"),
            (6, "node ids must be non-empty and must not contain `/`"),
        ])
    );
}

#[test]
fn an_empty_graph_and_a_channel_capacity_of_zero_are_rejected() {
    let mut spec = GraphSpec::new("empty");
    spec.channel_capacity = Some(0);
    let messages: Vec<String> = problems_of(&spec).into_iter().map(|p| p.2).collect();
    assert_eq!(
        messages,
        ["graph has no nodes", "channel_capacity must be at least 1"]
    );
}

#[test]
fn a_bad_or_unknown_param_is_reported_at_its_own_line() {
    let problems = yaml_problems(
        "nodes:
  - id: cam
    operator: test/camera
    params:
      fps: fast
      zoom: 2
",
    );
    assert_eq!(problems.len(), 2, "{problems:?}");
    assert_eq!(problems[0].0, 5);
    assert!(
        problems[0].1.starts_with("bad value for `fps`: "),
        "{problems:?}"
    );
    assert_eq!(
        problems[1],
        (6, "unknown param `zoom`; valid params: fps".to_string())
    );
}
