//! Tests of [`plan`], [`machines`] and [`local_graph`] on small placed graphs.

use super::*;
use crate::graph::{parse_graph, validate};
use crate::registry::Registry;
use core3d_api::{Frame, MaskSet, OperatorError, ParamDocs, Params, PortSpec, Segments3D};
use serde::{Deserialize, Serialize};
use std::convert::Infallible;
use std::path::Path;

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
struct NoParams {}

impl Params for NoParams {}

fn kind(name: &str) -> OperatorDescriptor {
    OperatorDescriptor::new::<NoParams, _>(name, "a test kind", |_, _| {
        Err(OperatorError::invalid("test kinds are never built"))
    })
}

/// `test/camera` (source of `frames`), `test/masker` (`frames` -> `masks`, replicable),
/// `test/lifter` (`frames` + `masks` -> `segments`), `test/either` (sink of `frames` or
/// `masks`), and the real `external` kind.
fn registry() -> Registry {
    let frames = || PortSpec::of::<Frame>("frames", "");
    let masks = || PortSpec::of::<MaskSet>("masks", "");
    let mut registry = Registry::new();
    for descriptor in [
        kind("test/camera").output(frames()),
        kind("test/masker")
            .input(frames())
            .output(masks())
            .replicable(),
        kind("test/lifter")
            .input(frames())
            .input(masks())
            .output(PortSpec::of::<Segments3D>("segments", "")),
        kind("test/either")
            .input(frames().optional())
            .input(masks().optional())
            .exactly_one_of(&["frames", "masks"]),
        crate::distributed::external::descriptor(),
    ] {
        registry.register(descriptor).unwrap();
    }
    registry
}

fn graph(yaml: &str) -> Graph {
    let spec = parse_graph(yaml, Path::new("g.yaml")).unwrap();
    match validate(&spec, &registry()) {
        Ok(graph) => graph,
        Err(error) => panic!("{error}"),
    }
}

/// cam (a) -> mask (b) -> lift (c), and cam -> lift: nodes 0, 1, 2.
const CHAIN: &str = "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
    machine: b
  - id: lift
    operator: test/lifter
    inputs: {frames: cam/frames, masks: mask/masks}
    machine: c
";

/// cam (a) -> mask, spread with one worker on a and two on b -> sink (c): nodes 0, 1, 2.
const SPREAD: &str = "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
    replicas: {a: 1, b: 2}
  - id: sink
    operator: test/either
    inputs: {masks: mask/masks}
    machine: c
";

fn outgoing(from: usize, from_port: usize, consumer: &str) -> Outgoing {
    Outgoing {
        from,
        from_port,
        consumer: consumer.to_string(),
    }
}

fn incoming(from: usize, producer: &str, consumers: &[(usize, usize)]) -> Incoming {
    Incoming {
        from,
        from_port: 0,
        producer: producer.to_string(),
        consumers: consumers.to_vec(),
    }
}

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// Stand-ins that are plain descriptors whose kind says what was asked for.
#[derive(Default)]
struct Recorder {
    made: Vec<String>,
}

impl Recorder {
    fn make(&mut self, what: String) -> Result<OperatorDescriptor, Infallible> {
        self.made.push(what.clone());
        Ok(kind(&what))
    }
}

impl StandIns for Recorder {
    type Error = Infallible;
    fn receiver(&mut self, stream: &Incoming) -> Result<OperatorDescriptor, Infallible> {
        self.make(format!("receive {} from {}", stream.from, stream.producer))
    }
    fn sender(&mut self, stream: &Outgoing) -> Result<OperatorDescriptor, Infallible> {
        self.make(format!("send {} to {}", stream.from, stream.consumer))
    }
    fn deal(&mut self, spread: &Spread) -> Result<OperatorDescriptor, Infallible> {
        self.make(format!("deal {}", spread.node))
    }
    fn worker_input(&mut self, _: &Spread, slot: usize) -> Result<OperatorDescriptor, Infallible> {
        self.make(format!("worker input {slot}"))
    }
    fn worker(&mut self, _: &Spread, slot: usize) -> Result<OperatorDescriptor, Infallible> {
        self.make(format!("worker {slot}"))
    }
    fn gather(&mut self, _: &Spread, output: usize) -> Result<OperatorDescriptor, Infallible> {
        self.make(format!("gather {output}"))
    }
}

/// The local graph of `machine`: its node ids, its edges, and the stand-ins made for it.
fn local(graph: &Graph, machine: &str) -> (Vec<String>, Vec<Edge>, Vec<String>) {
    let plan = plan(graph, machine).unwrap();
    let mut recorder = Recorder::default();
    let local = local_graph(graph, &plan, &mut recorder).unwrap();
    for node in &local.nodes {
        assert_eq!(node.machine.as_deref(), Some(machine), "{}", node.id);
    }
    let ids = local.nodes.iter().map(|n| n.id.clone()).collect();
    (ids, local.edges, recorder.made)
}

fn edge(from: usize, from_port: usize, to: usize, to_port: usize) -> Edge {
    Edge {
        from,
        from_port,
        to,
        to_port,
    }
}

#[test]
fn machines_lists_the_machines_of_nodes_and_of_spread_workers_sorted_once() {
    let graph = graph(
        "nodes:
  - id: cam
    operator: test/camera
    machine: b
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
    replicas: {c: 1, a: 2}
  - id: sink
    operator: test/either
    inputs: {masks: mask/masks}
    machine: b
",
    );
    assert_eq!(machines(&graph), names(&["a", "b", "c"]));
    let unplaced = self::graph("nodes:\n  - id: cam\n    operator: test/camera\n");
    assert!(machines(&unplaced).is_empty());
}

#[test]
fn each_machine_of_a_chain_runs_its_node_and_sends_what_the_others_read() {
    let graph = graph(CHAIN);
    let ids: Vec<&str> = graph.nodes.iter().map(|n| n.id.as_str()).collect();
    assert_eq!(ids, ["cam", "mask", "lift"]);

    let a = plan(&graph, "a").unwrap();
    assert_eq!(a.machine, "a");
    assert_eq!(a.local, [0]);
    assert_eq!(a.outgoing, [outgoing(0, 0, "b"), outgoing(0, 0, "c")]);
    assert!(a.incoming.is_empty());
    assert!(a.spread.is_empty());
    assert_eq!(a.neighbours, names(&["b", "c"]));

    let b = plan(&graph, "b").unwrap();
    assert_eq!(b.local, [1]);
    assert_eq!(b.incoming, [incoming(0, "a", &[(1, 0)])]);
    assert_eq!(b.outgoing, [outgoing(1, 0, "c")]);
    assert_eq!(b.neighbours, names(&["a", "c"]));

    let c = plan(&graph, "c").unwrap();
    assert_eq!(c.local, [2]);
    // lift reads cam/frames on its port 0 and mask/masks on its port 1.
    assert_eq!(
        c.incoming,
        [incoming(0, "a", &[(2, 0)]), incoming(1, "b", &[(2, 1)])]
    );
    assert!(c.outgoing.is_empty());
    assert_eq!(c.neighbours, names(&["a", "b"]));
}

#[test]
fn a_stream_read_by_two_nodes_of_one_machine_crosses_once() {
    let graph = graph(
        "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
    machine: b
  - id: lift
    operator: test/lifter
    inputs: {frames: cam/frames, masks: mask/masks}
    machine: b
",
    );
    let a = plan(&graph, "a").unwrap();
    assert_eq!(a.outgoing, [outgoing(0, 0, "b")]);
    let b = plan(&graph, "b").unwrap();
    assert_eq!(b.local, [1, 2]);
    assert_eq!(b.incoming, [incoming(0, "a", &[(1, 0), (2, 0)])]);
    // mask -> lift stays on b.
    assert!(b.outgoing.is_empty());
    assert_eq!(b.neighbours, names(&["a"]));
}

#[test]
fn an_unknown_machine_or_an_unplaced_graph_cannot_be_planned() {
    let error = plan(&graph(CHAIN), "z").unwrap_err();
    assert_eq!(
        error.to_string(),
        "g.yaml: no node is placed on machine `z`; the graph's machines: a, b, c"
    );
    // A declared machine that holds nothing is not one of the graph's machines.
    let spare = graph(
        "machines: [a, spare]
nodes:
  - id: cam
    operator: test/camera
    machine: a
",
    );
    let error = plan(&spare, "spare").unwrap_err();
    assert_eq!(
        error.to_string(),
        "g.yaml: no node is placed on machine `spare`; the graph's machines: a"
    );
    let unplaced = graph("nodes:\n  - id: cam\n    operator: test/camera\n");
    let error = plan(&unplaced, "a").unwrap_err();
    assert_eq!(
        error.to_string(),
        "g.yaml: no node has a `machine:`, so there is nothing to split; run without --machine"
    );
}

const EXTERNAL: &str = "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: ext
    operator: external/process
    params:
      inputs: {frames: core3d.Frame}
      outputs: {masks: core3d.MaskSet}
    inputs: {frames: cam/frames}
    machine: x
  - id: sink
    operator: test/either
    inputs: {masks: ext/masks}
    machine: b
";

#[test]
fn the_machine_of_an_external_node_is_refused_and_its_neighbours_stream_to_it() {
    let graph = graph(EXTERNAL);
    let error = plan(&graph, "x").unwrap_err();
    assert!(matches!(
        &error,
        PlanError::ExternalMachine { machine, node, .. } if machine == "x" && node == "ext"
    ));
    assert_eq!(
        error.to_string(),
        "g.yaml: machine `x` holds the external node `ext`, which core3d does not run; start \
         the external operator there instead (python/README.md)"
    );
    let a = plan(&graph, "a").unwrap();
    assert_eq!(a.outgoing, [outgoing(0, 0, "x")]);
    assert_eq!(a.neighbours, names(&["x"]));
    let b = plan(&graph, "b").unwrap();
    assert_eq!(b.local, [2]);
    // sink's `masks` is its input port 1.
    assert_eq!(b.incoming, [incoming(1, "x", &[(2, 1)])]);
    assert_eq!(b.neighbours, names(&["x"]));
}

#[test]
fn a_spread_node_is_dealt_on_its_producer_s_machine_and_gathered_where_it_is_read() {
    let graph = graph(SPREAD);
    let expected = Spread {
        node: 1,
        from: 0,
        from_port: 0,
        to_port: 0,
        producer: "a".to_string(),
        slots: vec![
            Slot {
                machine: "a".to_string(),
                index: 0,
            },
            Slot {
                machine: "b".to_string(),
                index: 0,
            },
            Slot {
                machine: "b".to_string(),
                index: 1,
            },
        ],
        outputs: vec![SpreadOutput {
            port: 0,
            consumer: "c".to_string(),
            consumers: vec![(2, 1)],
        }],
    };
    for (machine, local, neighbours) in [
        ("a", vec![0], ["b", "c"]),
        ("b", vec![], ["a", "c"]),
        ("c", vec![2], ["a", "b"]),
    ] {
        let plan = plan(&graph, machine).unwrap();
        assert_eq!(plan.local, local, "{machine}");
        // Edges into and out of the spread node are not plain streams.
        assert!(plan.outgoing.is_empty(), "{machine}: {:?}", plan.outgoing);
        assert!(plan.incoming.is_empty(), "{machine}: {:?}", plan.incoming);
        assert_eq!(plan.spread, std::slice::from_ref(&expected), "{machine}");
        assert_eq!(plan.neighbours, names(&neighbours), "{machine}");
    }
}

#[test]
fn a_local_graph_stands_in_a_receiver_and_a_sender_for_remote_edges() {
    let graph = graph(CHAIN);
    let (ids, edges, made) = local(&graph, "b");
    assert_eq!(ids, names(&["mask", "a>cam.frames", "mask.masks>c"]));
    // receiver (1) -> mask (0) -> sender (2)
    assert_eq!(edges, [edge(1, 0, 0, 0), edge(0, 0, 2, 0)]);
    assert_eq!(made, names(&["receive 0 from a", "send 1 to c"]));

    let (ids, edges, made) = local(&graph, "c");
    assert_eq!(ids, names(&["lift", "a>cam.frames", "b>mask.masks"]));
    assert_eq!(edges, [edge(1, 0, 0, 0), edge(2, 0, 0, 1)]);
    assert_eq!(made, names(&["receive 0 from a", "receive 1 from b"]));

    // cam's one stream goes to b and to c: one sender each.
    let (ids, edges, _) = local(&graph, "a");
    assert_eq!(ids, names(&["cam", "cam.frames>b", "cam.frames>c"]));
    assert_eq!(edges, [edge(0, 0, 1, 0), edge(0, 0, 2, 0)]);
}

#[test]
fn a_local_graph_of_a_spread_node_has_its_deal_workers_and_gather() {
    let graph = graph(SPREAD);

    let (ids, edges, made) = local(&graph, "a");
    assert_eq!(ids, names(&["cam", "mask.deal", "mask.deal>0", "mask.0"]));
    // cam -> deal; the worker input of slot 0 -> worker 0.
    assert_eq!(edges, [edge(0, 0, 1, 0), edge(2, 0, 3, 0)]);
    assert_eq!(made, names(&["deal 1", "worker input 0", "worker 0"]));

    // b's workers are slots 1 and 2 of the spread, its workers 0 and 1.
    let (ids, edges, made) = local(&graph, "b");
    assert_eq!(
        ids,
        names(&["mask.deal>0", "mask.0", "mask.deal>1", "mask.1"])
    );
    assert_eq!(edges, [edge(0, 0, 1, 0), edge(2, 0, 3, 0)]);
    assert_eq!(
        made,
        names(&["worker input 1", "worker 1", "worker input 2", "worker 2"])
    );

    let (ids, edges, made) = local(&graph, "c");
    assert_eq!(ids, names(&["sink", "mask.masks.gather"]));
    // gather -> sink's `masks` (port 1).
    assert_eq!(edges, [edge(1, 0, 0, 1)]);
    assert_eq!(made, names(&["gather 0"]));
}
