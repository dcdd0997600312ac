//! Checks a graph spec against the registry and resolves it into a runnable [`Graph`].
//! Every problem is collected; nothing runs unless there are none.

use super::diagnostic::{Diagnostic, GraphError, Location};
use super::spec::{GraphSpec, NodeSpec};
use crate::registry::Registry;
use core3d_api::{MessageTypes, OperatorDescriptor};
use serde_json::{Map, Value};
use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

/// The most replicas a node may have, over all machines: each is a thread with its own
/// operator instance (a model session, say), and far more threads than any machine has cores
/// only costs memory.
pub const MAX_REPLICAS: u32 = 256;

/// Default bound of every channel, in messages.
pub const DEFAULT_CHANNEL_CAPACITY: usize = 4;

/// A validated node.
#[derive(Clone)]
pub struct Node {
    pub id: String,
    pub descriptor: OperatorDescriptor,
    pub params: Map<String, Value>,
    pub replicas: u32,
    pub machine: Option<String>,
    /// Workers per machine of a node spread over machines (`replicas: {a: 2, b: 1}`).
    pub replicas_by_machine: Vec<(String, u32)>,
}

/// A validated connection: output `from_port` of node `from` feeds input `to_port` of `to`
/// (indices into `Graph::nodes` and the descriptors' port lists).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Edge {
    pub from: usize,
    pub from_port: usize,
    pub to: usize,
    pub to_port: usize,
}

/// A graph that passed validation: nodes in topological order, typed edges.
#[derive(Clone)]
pub struct Graph {
    pub file: PathBuf,
    pub name: String,
    pub channel_capacity: usize,
    pub nodes: Vec<Node>,
    pub edges: Vec<Edge>,
}

impl Graph {
    pub fn node_index(&self, id: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.id == id)
    }
}

struct Checker<'a> {
    spec: &'a GraphSpec,
    diagnostics: Vec<Diagnostic>,
}

impl Checker<'_> {
    fn report(&mut self, location: &Location, node: Option<&str>, message: String) {
        self.diagnostics.push(Diagnostic {
            file: self.spec.file.clone(),
            location: location.clone(),
            node: node.map(str::to_string),
            message,
        });
    }
}

/// Validates `spec`; on success the nodes are in topological order.
pub fn validate(spec: &GraphSpec, registry: &Registry) -> Result<Graph, GraphError> {
    let mut checker = Checker {
        spec,
        diagnostics: Vec::new(),
    };
    if spec.nodes.is_empty() {
        checker.report(&Location::default(), None, "graph has no nodes".into());
    }
    if spec.channel_capacity == Some(0) {
        checker.report(
            &Location::default(),
            None,
            "channel_capacity must be at least 1".into(),
        );
    }

    let mut first_by_id: HashMap<&str, &NodeSpec> = HashMap::new();
    for node in &spec.nodes {
        if node.id.is_empty() || node.id.contains('/') {
            checker.report(
                &node.location,
                Some(&node.id),
                "node ids must be non-empty and must not contain `/`".into(),
            );
        }
        if let Some(first) = first_by_id.get(node.id.as_str()) {
            let message = format!(
                "duplicate node id `{}` (first declared at line {})",
                node.id, first.location.line
            );
            checker.report(&node.location, Some(&node.id), message);
        } else {
            first_by_id.insert(&node.id, node);
        }
    }

    // What a kind whose ports come from its params may name, gathered once for all nodes.
    let types = registry.message_types();
    let owned: Vec<Option<Cow<OperatorDescriptor>>> = spec
        .nodes
        .iter()
        .map(|node| check_node(&mut checker, node, registry, &types))
        .collect();
    let descriptors: Vec<Option<&OperatorDescriptor>> =
        owned.iter().map(|d| d.as_deref()).collect();

    let index_of: HashMap<&str, usize> = spec
        .nodes
        .iter()
        .enumerate()
        .rev()
        .map(|(index, node)| (node.id.as_str(), index))
        .collect();
    let mut edges = Vec::new();
    for (to, node) in spec.nodes.iter().enumerate() {
        let Some(descriptor) = descriptors[to] else {
            continue;
        };
        check_inputs(
            &mut checker,
            node,
            descriptor,
            to,
            &index_of,
            &descriptors,
            &mut edges,
        );
    }

    let order = topological_order(&mut checker, spec.nodes.len(), &edges);
    for (location, node, message) in super::placement::check(spec, &descriptors) {
        checker.report(&location, node.as_deref(), message);
    }
    let (fills, mismatches) = super::linked::resolve(spec, &descriptors);
    for (location, node, message) in mismatches {
        checker.report(&location, node.as_deref(), message);
    }

    if !checker.diagnostics.is_empty() {
        let mut diagnostics = checker.diagnostics;
        diagnostics.sort_by(|a, b| a.location.cmp(&b.location));
        return Err(GraphError::Invalid(diagnostics));
    }

    // Every descriptor is present once there are no diagnostics.
    let position: HashMap<usize, usize> = order
        .iter()
        .enumerate()
        .map(|(new, &old)| (old, new))
        .collect();
    let nodes = order
        .iter()
        .filter_map(|&old| {
            let node = &spec.nodes[old];
            let mut params: Map<String, Value> = node
                .params
                .iter()
                .map(|(name, value)| (name.clone(), value.value.clone()))
                .collect();
            for fill in fills.iter().filter(|fill| fill.node == old) {
                params.insert(fill.param.to_string(), fill.value.clone());
            }
            descriptors[old].map(|descriptor| Node {
                id: node.id.clone(),
                descriptor: descriptor.clone(),
                params,
                replicas: node.replicas,
                machine: node.machine.clone(),
                replicas_by_machine: node.replicas_by_machine.clone(),
            })
        })
        .collect();
    let edges = edges
        .into_iter()
        .map(|edge: Edge| Edge {
            from: position[&edge.from],
            to: position[&edge.to],
            ..edge
        })
        .collect();
    Ok(Graph {
        file: spec.file.clone(),
        name: spec.name.clone().unwrap_or_else(|| {
            spec.file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        }),
        channel_capacity: spec.channel_capacity.unwrap_or(DEFAULT_CHANNEL_CAPACITY),
        nodes,
        edges,
    })
}

fn check_node<'r>(
    checker: &mut Checker,
    node: &NodeSpec,
    registry: &'r Registry,
    types: &MessageTypes,
) -> Option<Cow<'r, OperatorDescriptor>> {
    let Some(descriptor) = registry.get(&node.operator) else {
        let message = format!(
            "unknown operator `{}`; known kinds: {}",
            node.operator,
            registry.kind_names().join(", ")
        );
        checker.report(&node.operator_location, Some(&node.id), message);
        return None;
    };
    if let Some(name) = registry.renamed(&node.operator) {
        tracing::warn!(
            "{}:{}: node `{}`: operator `{}` is now called `{name}`; the old name still works, but say `{name}` in the graph",
            checker.spec.file.display(),
            node.operator_location.line,
            node.id,
            node.operator
        );
    }
    let params: Map<String, Value> = node
        .params
        .iter()
        .map(|(name, value)| (name.clone(), value.value.clone()))
        .collect();
    let (descriptor, problems) = descriptor.for_node(&params, types);
    for problem in problems {
        let location = problem
            .param
            .as_ref()
            .and_then(|name| node.params.get(name))
            .map(|value| value.location.clone())
            .filter(|location| location.line > 0)
            .unwrap_or_else(|| node.location.clone());
        checker.report(&location, Some(&node.id), problem.message);
    }
    // An external node whose ports could not be read has nothing to check its wiring against.
    let descriptor = descriptor?;
    if node.replicas == 0 {
        checker.report(
            &node.replicas_location,
            Some(&node.id),
            "replicas must be at least 1".into(),
        );
    } else if node.replicas > MAX_REPLICAS {
        checker.report(
            &node.replicas_location,
            Some(&node.id),
            format!(
                "{} replicas is more than the {MAX_REPLICAS} a node may have (each is a thread with its own operator instance)",
                node.replicas
            ),
        );
    } else if !node.replicas_by_machine.is_empty() {
        // A spread map, whatever its total, is checked by `placement::check_spread`.
    } else if node.replicas > 1 && descriptor.is_source() {
        checker.report(
            &node.replicas_location,
            Some(&node.id),
            format!(
                "`{}` is a source; sources cannot have replicas",
                descriptor.kind
            ),
        );
    } else if node.replicas > 1 && !descriptor.replicable {
        checker.report(
            &node.replicas_location,
            Some(&node.id),
            format!(
                "`{}` is stateful and cannot have replicas (replicas: {})",
                descriptor.kind, node.replicas
            ),
        );
    }
    Some(descriptor)
}

fn check_inputs(
    checker: &mut Checker,
    node: &NodeSpec,
    descriptor: &OperatorDescriptor,
    to: usize,
    index_of: &HashMap<&str, usize>,
    descriptors: &[Option<&OperatorDescriptor>],
    edges: &mut Vec<Edge>,
) {
    let mut connected: BTreeMap<&str, bool> = BTreeMap::new();
    for edge in &node.inputs {
        let Some(to_port) = descriptor.inputs.iter().position(|p| p.name == edge.port) else {
            let ports: Vec<&str> = descriptor.inputs.iter().map(|p| p.name).collect();
            let message = if ports.is_empty() {
                format!(
                    "`{}` has no inputs, but input `{}` is wired",
                    descriptor.kind, edge.port
                )
            } else {
                format!(
                    "`{}` has no input port `{}`; its inputs: {}",
                    descriptor.kind,
                    edge.port,
                    ports.join(", ")
                )
            };
            checker.report(&edge.location, Some(&node.id), message);
            continue;
        };
        connected.insert(descriptor.inputs[to_port].name, true);
        let Some((from_id, from_port_name)) = edge.from.split_once('/') else {
            let message = format!(
                "input `{}` must be written `node/output`, not `{}`",
                edge.port, edge.from
            );
            checker.report(&edge.location, Some(&node.id), message);
            continue;
        };
        let Some(&from) = index_of.get(from_id) else {
            let message = format!(
                "input `{}` is wired to `{}`, but there is no node `{from_id}`",
                edge.port, edge.from
            );
            checker.report(&edge.location, Some(&node.id), message);
            continue;
        };
        let Some(from_descriptor) = descriptors[from] else {
            continue;
        };
        let Some(from_port) = from_descriptor
            .outputs
            .iter()
            .position(|p| p.name == from_port_name)
        else {
            let outputs: Vec<&str> = from_descriptor.outputs.iter().map(|p| p.name).collect();
            let message = format!(
                "input `{}` is wired to `{}`, but node `{from_id}` ({}) has no output `{from_port_name}`; its outputs: {}",
                edge.port,
                edge.from,
                from_descriptor.kind,
                if outputs.is_empty() { "none".to_string() } else { outputs.join(", ") }
            );
            checker.report(&edge.location, Some(&node.id), message);
            continue;
        };
        let produced = &from_descriptor.outputs[from_port].message;
        let expected = &descriptor.inputs[to_port].message;
        if !produced.same_as(expected) {
            let message = format!(
                "type mismatch: input `{}` takes `{}`, but `{}` produces `{}`",
                edge.port, expected.name, edge.from, produced.name
            );
            checker.report(&edge.location, Some(&node.id), message);
            continue;
        }
        edges.push(Edge {
            from,
            from_port,
            to,
            to_port,
        });
    }
    for port in &descriptor.inputs {
        if port.required && !connected.contains_key(port.name) {
            let message = format!(
                "required input `{}` ({}) is not connected",
                port.name, port.message.name
            );
            checker.report(&node.location, Some(&node.id), message);
        }
    }
    for group in &descriptor.exactly_one_of {
        let count = group.iter().filter(|p| connected.contains_key(*p)).count();
        if count != 1 {
            let message = format!(
                "exactly one of the inputs {} must be connected ({count} are)",
                group
                    .iter()
                    .map(|p| format!("`{p}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            checker.report(&node.location, Some(&node.id), message);
        }
    }
}

/// Kahn's algorithm; nodes on a cycle are reported.
fn topological_order(checker: &mut Checker, count: usize, edges: &[Edge]) -> Vec<usize> {
    let mut indegree = vec![0usize; count];
    let mut successors = vec![Vec::new(); count];
    for edge in edges {
        indegree[edge.to] += 1;
        successors[edge.from].push(edge.to);
    }
    let mut ready: Vec<usize> = (0..count).filter(|&n| indegree[n] == 0).rev().collect();
    let mut order = Vec::with_capacity(count);
    while let Some(node) = ready.pop() {
        order.push(node);
        for &next in successors[node].iter().rev() {
            indegree[next] -= 1;
            if indegree[next] == 0 {
                ready.push(next);
            }
        }
    }
    if order.len() < count {
        // What Kahn's algorithm leaves is the cycles and everything downstream of them; peel
        // off, from the other end, the nodes that feed nothing left: the rest lie on a cycle.
        let mut left: Vec<bool> = (0..count).map(|n| indegree[n] > 0).collect();
        loop {
            let feeds_nothing_left = |n: usize| successors[n].iter().all(|&next| !left[next]);
            let Some(sink) = (0..count).find(|&n| left[n] && feeds_nothing_left(n)) else {
                break;
            };
            left[sink] = false;
        }
        let spec = checker.spec;
        let on_cycle: Vec<&NodeSpec> = (0..count)
            .filter(|&n| left[n])
            .map(|n| &spec.nodes[n])
            .collect();
        let names: Vec<String> = on_cycle.iter().map(|n| format!("`{}`", n.id)).collect();
        let message = format!("cycle through nodes {}", names.join(", "));
        checker.report(&on_cycle[0].location, Some(&on_cycle[0].id), message);
    }
    order
}

#[cfg(test)]
pub(super) mod tests;
