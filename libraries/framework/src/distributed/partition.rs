//! Which part of a placed graph one machine runs: its own nodes, the edges between them, and
//! the streams that cross to other machines. Nothing here touches the network: the stand-in
//! nodes for the streams come from a [`StandIns`].

use crate::graph::{Edge, Graph, Node};
use core3d_api::OperatorDescriptor;
use serde_json::Map;
use std::collections::BTreeSet;

/// Output `from_port` of local node `from`, consumed by nodes on machine `consumer`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Outgoing {
    pub from: usize,
    pub from_port: usize,
    pub consumer: String,
}

/// Output `from_port` of node `from` on machine `producer`, consumed here by `consumers`
/// (node index, input port).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Incoming {
    pub from: usize,
    pub from_port: usize,
    pub producer: String,
    pub consumers: Vec<(usize, usize)>,
}

/// One worker of a node spread over machines: the `index`-th on `machine`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Slot {
    pub machine: String,
    pub index: u32,
}

/// Output `port` of a spread node as consumed on machine `consumer` by `consumers`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SpreadOutput {
    pub port: usize,
    pub consumer: String,
    pub consumers: Vec<(usize, usize)>,
}

/// A node whose workers run on several machines. Its single input is dealt round-robin over
/// `slots` on the producer's machine; each consumer machine gathers the workers' outputs back
/// in the same order, so frame order is the same as in one process.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Spread {
    pub node: usize,
    /// The producer of its input (node, output port) and the input port it feeds.
    pub from: usize,
    pub from_port: usize,
    pub to_port: usize,
    pub producer: String,
    pub slots: Vec<Slot>,
    pub outputs: Vec<SpreadOutput>,
}

/// One machine's share of a graph (indices refer to the whole graph).
#[derive(Clone, Debug)]
pub struct Plan {
    pub machine: String,
    pub local: Vec<usize>,
    pub outgoing: Vec<Outgoing>,
    pub incoming: Vec<Incoming>,
    /// Every spread node of the graph (each machine takes its parts).
    pub spread: Vec<Spread>,
    /// The machines this one exchanges streams with.
    pub neighbours: Vec<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error(
        "{file}: no node has a `machine:`, so there is nothing to split; run without --machine"
    )]
    NotPlaced { file: String },
    #[error("{file}: no node is placed on machine `{machine}`; the graph's machines: {known}")]
    UnknownMachine {
        file: String,
        machine: String,
        known: String,
    },
    #[error("{file}: machine `{machine}` holds the external node `{node}`, which core3d does not run; start the external operator there instead (python/README.md)")]
    ExternalMachine {
        file: String,
        machine: String,
        node: String,
    },
}

/// Every machine some node or worker is placed on, sorted.
pub fn machines(graph: &Graph) -> Vec<String> {
    let mut names = BTreeSet::new();
    for node in &graph.nodes {
        names.extend(node.machine.iter().cloned());
        names.extend(node.replicas_by_machine.iter().map(|(m, _)| m.clone()));
    }
    names.into_iter().collect()
}

fn machine_of(graph: &Graph, node: usize) -> Option<&str> {
    graph.nodes[node].machine.as_deref()
}

fn spread_of(graph: &Graph, node: usize) -> Option<Spread> {
    let spec = &graph.nodes[node];
    if spec.replicas_by_machine.is_empty() {
        return None;
    }
    // Validation guarantees exactly one input, from a node on one machine.
    let input = graph.edges.iter().find(|e| e.to == node)?;
    let slots = spec
        .replicas_by_machine
        .iter()
        .flat_map(|(machine, count)| {
            (0..*count).map(|index| Slot {
                machine: machine.clone(),
                index,
            })
        })
        .collect();
    let mut outputs: Vec<SpreadOutput> = Vec::new();
    for edge in graph.edges.iter().filter(|e| e.from == node) {
        let consumer = machine_of(graph, edge.to).unwrap_or_default().to_string();
        let target = (edge.to, edge.to_port);
        match outputs
            .iter_mut()
            .find(|o| o.port == edge.from_port && o.consumer == consumer)
        {
            Some(output) => output.consumers.push(target),
            None => outputs.push(SpreadOutput {
                port: edge.from_port,
                consumer,
                consumers: vec![target],
            }),
        }
    }
    Some(Spread {
        node,
        from: input.from,
        from_port: input.from_port,
        to_port: input.to_port,
        producer: machine_of(graph, input.from)
            .unwrap_or_default()
            .to_string(),
        slots,
        outputs,
    })
}

impl Spread {
    /// The machines this spread node makes `machine` exchange streams with.
    fn neighbours_of(&self, machine: &str) -> BTreeSet<String> {
        let workers: BTreeSet<&str> = self.slots.iter().map(|s| s.machine.as_str()).collect();
        let consumers: BTreeSet<&str> = self.outputs.iter().map(|o| o.consumer.as_str()).collect();
        let mut neighbours = BTreeSet::new();
        if self.producer == machine {
            neighbours.extend(workers.iter().map(|m| m.to_string()));
        }
        if workers.contains(machine) {
            neighbours.insert(self.producer.clone());
            neighbours.extend(consumers.iter().map(|m| m.to_string()));
        }
        if consumers.contains(machine) {
            neighbours.extend(workers.iter().map(|m| m.to_string()));
        }
        neighbours
    }
}

pub fn plan(graph: &Graph, machine: &str) -> Result<Plan, PlanError> {
    let file = graph.file.display().to_string();
    let known = machines(graph);
    if known.is_empty() {
        return Err(PlanError::NotPlaced { file });
    }
    if !known.iter().any(|m| m == machine) {
        return Err(PlanError::UnknownMachine {
            file,
            machine: machine.to_string(),
            known: known.join(", "),
        });
    }
    let spread: Vec<Spread> = (0..graph.nodes.len())
        .filter_map(|node| spread_of(graph, node))
        .collect();
    let local: Vec<usize> = (0..graph.nodes.len())
        .filter(|&n| machine_of(graph, n) == Some(machine))
        .collect();
    // Validation gives an external node a machine of its own.
    if let Some(&node) = local
        .iter()
        .find(|&&n| graph.nodes[n].descriptor.process == core3d_api::Process::External)
    {
        return Err(PlanError::ExternalMachine {
            file,
            machine: machine.to_string(),
            node: graph.nodes[node].id.clone(),
        });
    }
    let mut outgoing: Vec<Outgoing> = Vec::new();
    let mut incoming: Vec<Incoming> = Vec::new();
    let mut neighbours = BTreeSet::new();
    for stream in &spread {
        neighbours.extend(stream.neighbours_of(machine));
    }
    for edge in &graph.edges {
        // Edges into and out of spread nodes travel on the spread node's own streams.
        let (Some(from_machine), Some(to_machine)) =
            (machine_of(graph, edge.from), machine_of(graph, edge.to))
        else {
            continue;
        };
        if from_machine == to_machine {
            continue;
        }
        if from_machine == machine {
            neighbours.insert(to_machine.to_string());
            let stream = Outgoing {
                from: edge.from,
                from_port: edge.from_port,
                consumer: to_machine.to_string(),
            };
            if !outgoing.contains(&stream) {
                outgoing.push(stream);
            }
        } else if to_machine == machine {
            neighbours.insert(from_machine.to_string());
            let consumer = (edge.to, edge.to_port);
            match incoming
                .iter_mut()
                .find(|s| s.from == edge.from && s.from_port == edge.from_port)
            {
                Some(stream) => stream.consumers.push(consumer),
                None => incoming.push(Incoming {
                    from: edge.from,
                    from_port: edge.from_port,
                    producer: from_machine.to_string(),
                    consumers: vec![consumer],
                }),
            }
        }
    }
    neighbours.remove(machine);
    Ok(Plan {
        machine: machine.to_string(),
        local,
        outgoing,
        incoming,
        spread,
        neighbours: neighbours.into_iter().collect(),
    })
}

/// Makes the stand-in nodes of remote streams (in `super`, with a Zenoh session).
pub trait StandIns {
    type Error;
    /// A source emitting `stream` as received from its producer.
    fn receiver(&mut self, stream: &Incoming) -> Result<OperatorDescriptor, Self::Error>;
    /// A sink sending `stream` to its consumer machine.
    fn sender(&mut self, stream: &Outgoing) -> Result<OperatorDescriptor, Self::Error>;
    /// A sink dealing a spread node's input round-robin to its workers.
    fn deal(&mut self, spread: &Spread) -> Result<OperatorDescriptor, Self::Error>;
    /// A source emitting what the deal sent to worker `slot`.
    fn worker_input(
        &mut self,
        spread: &Spread,
        slot: usize,
    ) -> Result<OperatorDescriptor, Self::Error>;
    /// A sink running worker `slot` of the spread node and sending its outputs on.
    fn worker(&mut self, spread: &Spread, slot: usize) -> Result<OperatorDescriptor, Self::Error>;
    /// A source emitting output `output` of the spread node, gathered in dealing order.
    fn gather(&mut self, spread: &Spread, output: usize)
        -> Result<OperatorDescriptor, Self::Error>;
}

/// A node standing in for a remote stream.
fn stand_in(id: String, descriptor: OperatorDescriptor, machine: &str) -> Node {
    Node {
        id,
        descriptor,
        params: Map::new(),
        replicas: 1,
        machine: Some(machine.to_string()),
        replicas_by_machine: Vec::new(),
    }
}

/// Builds the graph this machine runs: stand-in sources for what arrives from elsewhere,
/// the local nodes, and stand-in sinks for what leaves, wired with in-process channels.
pub fn local_graph<S: StandIns>(
    graph: &Graph,
    plan: &Plan,
    stand_ins: &mut S,
) -> Result<Graph, S::Error> {
    let here = plan.machine.as_str();
    let mut nodes: Vec<Node> = Vec::new();
    // Edges whose ends are given as (whole-graph node or stand-in), resolved at the end.
    let mut edges: Vec<Edge> = Vec::new();
    let mut local_index = vec![None; graph.nodes.len()];
    for &node in &plan.local {
        local_index[node] = Some(nodes.len());
        nodes.push(graph.nodes[node].clone());
    }
    for edge in &graph.edges {
        if let (Some(from), Some(to)) = (local_index[edge.from], local_index[edge.to]) {
            edges.push(Edge { from, to, ..*edge });
        }
    }
    let port_name = |node: usize, port: usize| graph.nodes[node].descriptor.outputs[port].name;
    for stream in &plan.incoming {
        let id = format!(
            "{}>{}.{}",
            stream.producer,
            graph.nodes[stream.from].id,
            port_name(stream.from, stream.from_port)
        );
        let index = nodes.len();
        nodes.push(stand_in(id, stand_ins.receiver(stream)?, here));
        for &(to, to_port) in &stream.consumers {
            if let Some(to) = local_index[to] {
                edges.push(Edge {
                    from: index,
                    from_port: 0,
                    to,
                    to_port,
                });
            }
        }
    }
    for stream in &plan.outgoing {
        let id = format!(
            "{}.{}>{}",
            graph.nodes[stream.from].id,
            port_name(stream.from, stream.from_port),
            stream.consumer
        );
        let index = nodes.len();
        nodes.push(stand_in(id, stand_ins.sender(stream)?, here));
        if let Some(from) = local_index[stream.from] {
            edges.push(Edge {
                from,
                from_port: stream.from_port,
                to: index,
                to_port: 0,
            });
        }
    }
    for spread in &plan.spread {
        let id = &graph.nodes[spread.node].id;
        if spread.producer == here {
            let index = nodes.len();
            nodes.push(stand_in(
                format!("{id}.deal"),
                stand_ins.deal(spread)?,
                here,
            ));
            if let Some(from) = local_index[spread.from] {
                edges.push(Edge {
                    from,
                    from_port: spread.from_port,
                    to: index,
                    to_port: 0,
                });
            }
        }
        for (slot_index, slot) in spread.slots.iter().enumerate() {
            if slot.machine != here {
                continue;
            }
            let input = nodes.len();
            nodes.push(stand_in(
                format!("{id}.deal>{}", slot.index),
                stand_ins.worker_input(spread, slot_index)?,
                here,
            ));
            let worker = nodes.len();
            nodes.push(stand_in(
                format!("{id}.{}", slot.index),
                stand_ins.worker(spread, slot_index)?,
                here,
            ));
            edges.push(Edge {
                from: input,
                from_port: 0,
                to: worker,
                to_port: 0,
            });
        }
        for (output_index, output) in spread.outputs.iter().enumerate() {
            if output.consumer != here {
                continue;
            }
            let index = nodes.len();
            nodes.push(stand_in(
                format!("{id}.{}.gather", port_name(spread.node, output.port)),
                stand_ins.gather(spread, output_index)?,
                here,
            ));
            for &(to, to_port) in &output.consumers {
                if let Some(to) = local_index[to] {
                    edges.push(Edge {
                        from: index,
                        from_port: 0,
                        to,
                        to_port,
                    });
                }
            }
        }
    }
    Ok(Graph {
        file: graph.file.clone(),
        name: graph.name.clone(),
        channel_capacity: graph.channel_capacity,
        nodes,
        edges,
    })
}

#[cfg(test)]
mod tests;
