//! Checks of `machine:` placements: every machine is declared (when the graph lists its
//! `machines:`), names fit in a Zenoh key expression, and a graph is placed wholly or not at all.

use super::diagnostic::{Location, Problem};
use super::spec::{GraphSpec, NodeSpec};
use core3d_api::OperatorDescriptor;

/// Whether `name` can be one chunk of a key expression (see `docs/distributed.md`).
pub fn is_key_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

const KEY_NAME_RULE: &str = "use letters, digits, `_`, `-` or `.`";

/// Every placement problem, as (where, node, message).
pub(crate) fn check(spec: &GraphSpec, descriptors: &[Option<&OperatorDescriptor>]) -> Vec<Problem> {
    let mut problems = Vec::new();
    for machine in &spec.machines {
        if !is_key_name(machine) {
            problems.push((
                Location::default(),
                None,
                format!("machine name `{machine}` is not allowed: {KEY_NAME_RULE}"),
            ));
        }
    }
    check_external(spec, descriptors, &mut problems);
    let is_placed = |n: &NodeSpec| n.machine.is_some() || !n.replicas_by_machine.is_empty();
    if !spec.nodes.iter().any(is_placed) {
        return problems;
    }
    if let Some(name) = spec.name.as_deref().filter(|name| !is_key_name(name)) {
        problems.push((
            Location::default(),
            None,
            format!("graph name `{name}` is part of every key expression of a distributed run: {KEY_NAME_RULE}"),
        ));
    }
    for (index, node) in spec.nodes.iter().enumerate() {
        let id = Some(node.id.clone());
        if !node.replicas_by_machine.is_empty() {
            // A spread node's id is part of its deal and worker keys.
            if !is_key_name(&node.id) {
                problems.push((
                    node.location.clone(),
                    id.clone(),
                    format!(
                        "node id `{}` is part of key expressions: {KEY_NAME_RULE}",
                        node.id
                    ),
                ));
            }
            check_spread(spec, node, descriptors[index], &mut problems);
            continue;
        }
        let Some(machine) = &node.machine else {
            problems.push((
                node.location.clone(),
                id,
                "node has no `machine:`, but other nodes are placed on machines; place every node"
                    .into(),
            ));
            continue;
        };
        if !is_key_name(&node.id) {
            problems.push((
                node.location.clone(),
                id.clone(),
                format!(
                    "node id `{}` is part of key expressions: {KEY_NAME_RULE}",
                    node.id
                ),
            ));
        }
        if let Some(message) = machine_problem(spec, machine) {
            problems.push((node.machine_location.clone(), id, message));
        }
    }
    problems
}

fn machine_problem(spec: &GraphSpec, machine: &str) -> Option<String> {
    if !spec.machines.is_empty() && !spec.machines.iter().any(|m| m == machine) {
        Some(format!(
            "unknown machine `{machine}`; the graph's machines: {}",
            spec.machines.join(", ")
        ))
    } else if !is_key_name(machine) {
        Some(format!(
            "machine name `{machine}` is not allowed: {KEY_NAME_RULE}"
        ))
    } else {
        None
    }
}

/// A node whose workers are spread over machines: `replicas: {gpu1: 2, gpu2: 1}`.
fn check_spread(
    spec: &GraphSpec,
    node: &NodeSpec,
    descriptor: Option<&OperatorDescriptor>,
    problems: &mut Vec<(Location, Option<String>, String)>,
) {
    let mut report = |message: String| {
        problems.push((
            node.replicas_location.clone(),
            Some(node.id.clone()),
            message,
        ));
    };
    if node.machine.is_some() {
        report("a node whose replicas are spread over machines takes no `machine:`".into());
    }
    for (machine, count) in &node.replicas_by_machine {
        if let Some(message) = machine_problem(spec, machine) {
            report(message);
        }
        if *count == 0 {
            report(format!(
                "replicas on machine `{machine}` must be at least 1"
            ));
        }
    }
    // Any spread map, even `{a: 1}`: a spread node's workers only read their one input's
    // share, so a source would never run and a stateful node would lose all but one input.
    if let Some(descriptor) = descriptor {
        let spread = node
            .replicas_by_machine
            .iter()
            .map(|(machine, count)| format!("{machine}: {count}"))
            .collect::<Vec<_>>()
            .join(", ");
        if descriptor.is_source() {
            report(format!(
                "`{}` is a source and cannot be spread over machines (replicas: {{{spread}}}); place it with `machine:`",
                descriptor.kind
            ));
            return;
        }
        if !descriptor.replicable {
            report(format!(
                "`{}` is stateful and cannot be spread over machines (replicas: {{{spread}}}); place it with `machine:`",
                descriptor.kind
            ));
        }
    }
    if node.inputs.len() != 1 {
        report(format!(
            "a node spread over machines takes exactly one wired input ({} are wired)",
            node.inputs.len()
        ));
        return;
    }
    let from = node.inputs[0].from.split('/').next().unwrap_or_default();
    if spec
        .find(from)
        .is_some_and(|producer| !producer.replicas_by_machine.is_empty())
    {
        report(format!(
            "its input comes from `{from}`, which is spread over machines too; place one of them on a single machine"
        ));
    }
}

fn is_external(descriptor: Option<&OperatorDescriptor>) -> bool {
    descriptor.is_some_and(|d| d.process == core3d_api::Process::External)
}

/// An external node (a kind marked [`core3d_api::Process::External`], such as `operator:
/// external`) runs in a process of its own: it needs a machine
/// that holds no other node, one worker, and plain streams in and out (no spread neighbours).
fn check_external(
    spec: &GraphSpec,
    descriptors: &[Option<&OperatorDescriptor>],
    problems: &mut Vec<(Location, Option<String>, String)>,
) {
    let spread = |id: &str| {
        spec.find(id)
            .is_some_and(|node| !node.replicas_by_machine.is_empty())
    };
    for (index, node) in spec.nodes.iter().enumerate() {
        if !is_external(descriptors[index]) {
            continue;
        }
        let mut report = |location: &Location, message: String| {
            problems.push((location.clone(), Some(node.id.clone()), message));
        };
        if node.replicas != 1 || !node.replicas_by_machine.is_empty() {
            report(
                &node.replicas_location,
                "an external node runs as one process: it takes no `replicas:`".into(),
            );
        }
        let Some(machine) = &node.machine else {
            report(
                &node.location,
                "an external node runs in a process of its own: place it with `machine:` (and every other node too)".into(),
            );
            continue;
        };
        let sharing: Vec<&str> = spec
            .nodes
            .iter()
            .filter(|other| {
                other.id != node.id
                    && (other.machine.as_deref() == Some(machine)
                        || other.replicas_by_machine.iter().any(|(m, _)| m == machine))
            })
            .map(|other| other.id.as_str())
            .collect();
        if !sharing.is_empty() {
            report(
                &node.machine_location,
                format!(
                    "an external node needs a machine of its own, but `{machine}` also holds {}",
                    sharing
                        .iter()
                        .map(|id| format!("`{id}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            );
        }
        for edge in &node.inputs {
            let from = edge.from.split('/').next().unwrap_or_default();
            if spread(from) {
                report(
                    &edge.location,
                    format!(
                        "an external node cannot read from `{from}`, which is spread over machines"
                    ),
                );
            }
        }
        let prefix = format!("{}/", node.id);
        for consumer in &spec.nodes {
            if !consumer.replicas_by_machine.is_empty()
                && consumer.inputs.iter().any(|e| e.from.starts_with(&prefix))
            {
                report(
                    &consumer.location,
                    format!(
                        "`{}` is spread over machines and cannot read from the external node `{}`",
                        consumer.id, node.id
                    ),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::validate::tests::{validate_yaml, yaml_problems};

    const RULE: &str = "use letters, digits, `_`, `-` or `.`";

    fn owned(problems: &[(u64, &str)]) -> Vec<(u64, String)> {
        problems
            .iter()
            .map(|(line, message)| (*line, message.to_string()))
            .collect()
    }

    #[test]
    fn a_machine_the_graph_does_not_declare_is_reported_with_the_declared_ones() {
        let problems = yaml_problems(
            "machines: [gpu1, gpu2]
nodes:
  - id: cam
    operator: test/camera
    machine: gpu1
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
    machine: gpu3
",
        );
        assert_eq!(
            problems,
            owned(&[(
                9,
                "unknown machine `gpu3`; the graph's machines: gpu1, gpu2"
            )])
        );
    }

    #[test]
    fn a_partly_placed_graph_names_each_unplaced_node() {
        let problems = yaml_problems(
            "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
  - id: lift
    operator: test/lifter
    inputs: {frames: cam/frames, masks: mask/masks}
",
        );
        let unplaced =
            "node has no `machine:`, but other nodes are placed on machines; place every node";
        assert_eq!(problems, owned(&[(5, unplaced), (8, unplaced)]));
    }

    #[test]
    fn machine_graph_and_node_names_of_a_placed_graph_must_be_key_names() {
        let problems = yaml_problems(
            "name: my graph
machines: [gpu 1, a]
nodes:
  - id: cam 1
    operator: test/camera
    machine: a
  - id: mask
    operator: test/masker
    inputs: {frames: cam 1/frames}
    machine: gpu 1
",
        );
        assert_eq!(
            problems,
            vec![
                (0, format!("machine name `gpu 1` is not allowed: {RULE}")),
                (
                    0,
                    format!(
                        "graph name `my graph` is part of every key expression of a distributed run: {RULE}"
                    )
                ),
                (4, format!("node id `cam 1` is part of key expressions: {RULE}")),
                (10, format!("machine name `gpu 1` is not allowed: {RULE}")),
            ]
        );
    }

    #[test]
    fn an_unplaced_graph_may_have_any_name_and_node_ids() {
        let graph = validate_yaml(
            "name: my graph
nodes:
  - id: cam 1
    operator: test/camera
",
        );
        assert_eq!(graph.name, "my graph");
        assert_eq!(graph.nodes[0].machine, None);
    }

    #[test]
    fn a_spread_node_keeps_its_workers_per_machine_and_their_sum() {
        let graph = validate_yaml(
            "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
    replicas: {b: 1, a: 2}
",
        );
        let mask = &graph.nodes[graph.node_index("mask").unwrap()];
        assert_eq!(mask.replicas, 3);
        assert_eq!(
            mask.replicas_by_machine,
            [("a".to_string(), 2), ("b".to_string(), 1)]
        );
        assert_eq!(mask.machine, None);
        assert_eq!(graph.nodes[0].machine.as_deref(), Some("a"));
    }

    #[test]
    fn a_spread_node_s_id_must_be_a_key_name_too() {
        let problems = yaml_problems(
            "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: 'm*ask'
    operator: test/masker
    inputs: {frames: cam/frames}
    replicas: {a: 1, b: 1}
",
        );
        assert_eq!(problems.len(), 1, "{problems:?}");
        assert!(
            problems[0]
                .1
                .contains("node id `m*ask` is part of key expressions"),
            "{problems:?}"
        );
    }

    #[test]
    fn a_source_or_a_stateful_kind_cannot_be_spread_even_over_one_machine() {
        let problems = yaml_problems(
            "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: cam2
    operator: test/camera
    replicas: {a: 1}
  - id: sink
    operator: test/either
    inputs: {frames: cam/frames}
    replicas: {a: 1, b: 1}
",
        );
        assert_eq!(
            problems,
            owned(&[
                (
                    7,
                    "`test/camera` is a source and cannot be spread over machines (replicas: {a: 1}); place it with `machine:`"
                ),
                (
                    11,
                    "`test/either` is stateful and cannot be spread over machines (replicas: {a: 1, b: 1}); place it with `machine:`"
                ),
            ])
        );
    }

    #[test]
    fn a_spread_node_takes_no_machine_no_empty_share_and_no_spread_producer() {
        let problems = yaml_problems(
            "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: r1
    operator: test/relay
    inputs: {frames: cam/frames}
    machine: a
    replicas: {a: 1, b: 0}
  - id: r2
    operator: test/relay
    inputs: {frames: r1/frames}
    replicas: {b: 2}
",
        );
        assert_eq!(
            problems,
            owned(&[
                (
                    9,
                    "a node whose replicas are spread over machines takes no `machine:`"
                ),
                (9, "replicas on machine `b` must be at least 1"),
                (
                    13,
                    "its input comes from `r1`, which is spread over machines too; place one of them on a single machine"
                ),
            ])
        );
    }

    #[test]
    fn an_external_node_shares_its_machine_with_no_node_or_worker() {
        let problems = yaml_problems(
            "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: probe
    operator: test/probe
    inputs: {frames: cam/frames}
    machine: a
  - id: mask
    operator: test/masker
    inputs: {frames: cam/frames}
    replicas: {a: 1, b: 1}
",
        );
        assert_eq!(
            problems,
            owned(&[(
                8,
                "an external node needs a machine of its own, but `a` also holds `cam`, `mask`"
            )])
        );
        let alone = validate_yaml(
            "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: probe
    operator: test/probe
    inputs: {frames: cam/frames}
    machine: x
",
        );
        assert_eq!(alone.nodes[1].machine.as_deref(), Some("x"));
    }

    #[test]
    fn an_external_node_needs_a_machine_and_takes_no_replicas() {
        let problems = yaml_problems(
            "nodes:
  - id: cam
    operator: test/camera
  - id: probe
    operator: test/probe
    inputs: {frames: cam/frames}
    replicas: 2
",
        );
        assert_eq!(
            problems,
            owned(&[
                (
                    4,
                    "an external node runs in a process of its own: place it with `machine:` (and every other node too)"
                ),
                (
                    7,
                    "`test/probe` is stateful and cannot have replicas (replicas: 2)"
                ),
                (
                    7,
                    "an external node runs as one process: it takes no `replicas:`"
                ),
            ])
        );
    }

    #[test]
    fn an_external_node_neither_reads_from_nor_feeds_a_spread_node() {
        let problems = yaml_problems(
            "nodes:
  - id: cam
    operator: test/camera
    machine: a
  - id: before
    operator: test/relay
    inputs: {frames: cam/frames}
    replicas: {a: 1, b: 1}
  - id: probe
    operator: test/probe
    inputs: {frames: before/frames}
    machine: x
  - id: after
    operator: test/relay
    inputs: {frames: probe/frames}
    replicas: {a: 1, b: 1}
",
        );
        assert_eq!(
            problems,
            owned(&[
                (
                    11,
                    "an external node cannot read from `before`, which is spread over machines"
                ),
                (
                    13,
                    "`after` is spread over machines and cannot read from the external node `probe`"
                ),
            ])
        );
    }
}
