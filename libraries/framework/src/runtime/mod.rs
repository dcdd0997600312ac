//! The threaded runtime: one thread per node (plus a dispatcher and a collector for replicated
//! nodes), bounded channels for backpressure, end of stream by channel disconnection.
//!
//! Invariants: messages move as `Arc`s, never deep copies; frame order is restored before
//! every node that follows a replicated one; a failing node stops the sources, and every other
//! node still finishes (sinks flush) before `run` returns.

mod progress;
mod replicas;
mod state;
mod stats;
mod tap;
mod wiring;
mod worker;

pub use state::{FailureHook, NodeFailure, StopHandle};
pub use stats::{format_table, quantile, to_json as stats_to_json, NodeStats};
pub use tap::{EdgeTap, TapProbe, Taps};

use crate::graph::Graph;
use core3d_api::{BuildContext, NodeInstance};
use crossbeam_channel::{bounded, Receiver, Sender};
use state::RunState;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use wiring::{Delivery, Fanout};

/// How to run a graph.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The output folder operators write into.
    pub out_dir: PathBuf,
    /// Overrides the graph's channel capacity.
    pub channel_capacity: Option<usize>,
    /// Show a progress line on stderr.
    pub progress: bool,
    /// Lets another thread (a Ctrl-C handler) stop the run gracefully.
    pub stop: StopHandle,
    /// Sees the messages of chosen output ports (`--record`, `--live`).
    pub tap: Option<Taps>,
    /// Told of the first failure as it happens.
    pub on_failure: FailureHook,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            out_dir: PathBuf::from("out"),
            channel_capacity: None,
            progress: false,
            stop: StopHandle::new(),
            tap: None,
            on_failure: FailureHook::default(),
        }
    }
}

/// What a finished run did.
#[derive(Clone, Debug)]
pub struct RunReport {
    pub nodes: Vec<NodeStats>,
    /// Frames produced by the frame sources (every source's messages when no source is
    /// marked as a frame source).
    pub frames: u64,
    pub elapsed: Duration,
    /// Whether the run was stopped by a [`StopHandle`] before the sources were exhausted.
    pub stopped_early: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("cannot build node `{node}` ({kind}): {message}")]
    Build {
        node: String,
        kind: String,
        message: String,
    },
    #[error("node `{}` ({}) failed {}: {}", failure.node, failure.kind, at_frame(failure.seq), failure.message)]
    NodeFailed {
        failure: NodeFailure,
        /// What the run did up to the failure; every other node finished and flushed.
        report: Box<RunReport>,
    },
}

pub(crate) fn at_frame(seq: Option<u64>) -> String {
    match seq {
        Some(seq) => format!("at frame {seq}"),
        None => "at end of stream".to_string(),
    }
}

/// The pieces of one node, ready to run on its threads.
pub(crate) struct NodeRun {
    pub(crate) id: String,
    pub(crate) kind: String,
    pub(crate) input_names: Vec<&'static str>,
    pub(crate) outputs: Vec<core3d_api::PortSpec>,
    pub(crate) instances: Vec<NodeInstance>,
    /// Whether this node's messages count as frames (see `OperatorDescriptor::counts_frames`).
    pub(crate) counts_frames: bool,
    pub(crate) inbound: Option<Receiver<Delivery>>,
    pub(crate) fanout: Fanout,
}

/// Runs `graph` to the end of its streams.
pub fn run(graph: &Graph, options: &RunOptions) -> Result<RunReport, RunError> {
    let capacity = options
        .channel_capacity
        .unwrap_or(graph.channel_capacity)
        .max(1);
    let mut nodes = build_nodes(graph, options)?;
    if let Some(Taps(tap)) = &options.tap {
        for node in &mut nodes {
            for (index, port) in node.outputs.iter().enumerate() {
                if let Some(probe) = tap.tap(&node.id, port.name, port.message) {
                    node.fanout.set_tap(index, probe);
                }
            }
        }
    }
    let mut senders: Vec<Option<Sender<Delivery>>> = Vec::with_capacity(nodes.len());
    for node in &mut nodes {
        if node.input_names.is_empty() {
            senders.push(None);
        } else {
            let (sender, receiver) = bounded(capacity);
            node.inbound = Some(receiver);
            senders.push(Some(sender));
        }
    }
    for edge in &graph.edges {
        if let Some(sender) = &senders[edge.to] {
            nodes[edge.from]
                .fanout
                .connect(edge.from_port, sender.clone(), edge.to_port);
        }
    }
    // Only fan-outs hold senders now: when every upstream ends, a node's queue disconnects.
    drop(senders);

    // Progress counts the frame sources, or every source when none is marked as one.
    if !nodes.iter().any(|n| n.counts_frames) {
        for node in nodes.iter_mut().filter(|n| n.input_names.is_empty()) {
            node.counts_frames = true;
        }
    }
    let expected = nodes
        .iter()
        .filter(|n| n.counts_frames)
        .flat_map(|n| n.instances.iter())
        .filter_map(|instance| match instance {
            NodeInstance::Source(source) => source.expected_len(),
            NodeInstance::Operator(_) => None,
        })
        .reduce(|a, b| a.max(b));
    let progress = progress::Progress::start(options.progress, expected);
    let state = Arc::new(RunState::new(
        options.stop.clone(),
        options.on_failure.clone(),
    ));
    let started = Instant::now();

    let handles: Vec<_> = nodes
        .into_iter()
        .map(|node| worker::spawn(node, state.clone(), progress.frames.clone(), capacity))
        .collect();
    let mut stats = Vec::with_capacity(handles.len());
    for handle in handles {
        stats.push(handle.join());
    }
    let frames = progress.frames.load(std::sync::atomic::Ordering::SeqCst);
    progress.finish();
    let failure = state.take_failure();
    let report = RunReport {
        nodes: stats,
        frames,
        elapsed: started.elapsed(),
        stopped_early: failure.is_none() && options.stop.is_stop_requested(),
    };
    match failure {
        Some(failure) => Err(RunError::NodeFailed {
            failure,
            report: Box::new(report),
        }),
        None => Ok(report),
    }
}

fn build_nodes(graph: &Graph, options: &RunOptions) -> Result<Vec<NodeRun>, RunError> {
    graph
        .nodes
        .iter()
        .map(|node| {
            let descriptor = &node.descriptor;
            let instances = (0..node.replicas)
                .map(|replica| {
                    let context = BuildContext::new(
                        node.id.clone(),
                        options.out_dir.clone(),
                        replica,
                        node.replicas,
                    );
                    descriptor
                        .build(&node.params, &context)
                        .map_err(|error| RunError::Build {
                            node: node.id.clone(),
                            kind: descriptor.kind.clone(),
                            message: error.to_string(),
                        })
                })
                .collect::<Result<Vec<_>, _>>()?;
            Ok(NodeRun {
                id: node.id.clone(),
                kind: descriptor.kind.clone(),
                input_names: descriptor.inputs.iter().map(|p| p.name).collect(),
                outputs: descriptor.outputs.clone(),
                instances,
                counts_frames: descriptor.counts_frames,
                inbound: None,
                fanout: Fanout::new(descriptor.outputs.len()),
            })
        })
        .collect()
}
