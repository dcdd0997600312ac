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
    descriptor.is_some_and(|d| d.kind == crate::distributed::external::KIND)
}

/// An external node (`operator: external`) runs in a process of its own: it needs a machine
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
