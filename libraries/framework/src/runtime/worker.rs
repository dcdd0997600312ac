//! The loops that drive one source or one operator instance.

use super::replicas;
use super::state::{NodeFailure, RunState};
use super::stats::NodeStats;
use super::wiring::{Delivery, Fanout};
use super::NodeRun;
use core3d_api::{
    Disconnected, Input, NodeInstance, Operator, OperatorError, OutputSink, Outputs, PortSpec,
    Source, SourceStatus,
};
use crossbeam_channel::Receiver;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// An output sink that knows how long it waited for room downstream.
pub(crate) trait TimedSink: OutputSink {
    fn blocked(&self) -> Duration;
    /// Marks what is sent from now on as end-of-stream output or not (see `Delivery::closing`).
    fn set_closing(&mut self, closing: bool);
    /// Called after each input has been processed (replica workers mark it for reordering).
    fn input_done(&mut self) -> Result<(), Disconnected> {
        Ok(())
    }
}

impl TimedSink for Fanout {
    fn blocked(&self) -> Duration {
        self.blocked
    }
    fn set_closing(&mut self, closing: bool) {
        self.closing = closing;
    }
}

/// Who a loop runs for, for failure reports and tracing.
#[derive(Clone)]
pub(crate) struct NodeLabel {
    pub(crate) id: String,
    pub(crate) kind: String,
}

impl NodeLabel {
    pub(crate) fn failure(&self, seq: Option<u64>, message: String) -> NodeFailure {
        NodeFailure {
            node: self.id.clone(),
            kind: self.kind.clone(),
            seq,
            message,
        }
    }
}

/// How an operator loop ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Ending {
    /// End of stream reached and `finish` ran.
    Finished,
    /// The operator failed (already recorded in the run state).
    Failed,
    /// Every consumer went away.
    Abandoned,
}

/// The node's threads; `join` returns its stats.
pub(crate) enum NodeHandle {
    Single(JoinHandle<NodeStats>, NodeStats),
    Replicated(replicas::ReplicaHandles),
    /// The thread could not be started (the failure is already recorded).
    NotStarted(NodeStats),
}

impl NodeHandle {
    pub(crate) fn join(self) -> NodeStats {
        match self {
            NodeHandle::Single(handle, fallback) => handle.join().unwrap_or(fallback),
            NodeHandle::Replicated(handles) => handles.join(),
            NodeHandle::NotStarted(stats) => stats,
        }
    }
}

pub(crate) fn thread_name(id: &str) -> String {
    format!("core3d-node:{id}")
}

pub(crate) fn spawn(
    mut node: NodeRun,
    state: Arc<RunState>,
    frames: Arc<AtomicU64>,
    capacity: usize,
) -> NodeHandle {
    let label = NodeLabel {
        id: node.id.clone(),
        kind: node.kind.clone(),
    };
    let replica_count = node.instances.len() as u32;
    let fallback = NodeStats::new(&node.id, &node.kind, replica_count);
    if node.instances.len() > 1 {
        return NodeHandle::Replicated(replicas::spawn(node, label, state, capacity));
    }
    let instance = node.instances.pop();
    let frames = if node.counts_frames {
        frames
    } else {
        Arc::new(AtomicU64::new(0))
    };
    let builder = std::thread::Builder::new().name(thread_name(&node.id));
    let thread_state = state.clone();
    let spawned = builder.spawn(move || {
        let state = thread_state;
        let span = tracing::info_span!("node", id = %label.id, kind = %label.kind);
        let _entered = span.enter();
        let mut stats = NodeStats::new(&label.id, &label.kind, 1);
        let outputs = node.outputs;
        let mut fanout = node.fanout;
        match (instance, node.inbound) {
            (Some(NodeInstance::Source(mut source)), _) => {
                run_source(
                    source.as_mut(),
                    &outputs,
                    &mut fanout,
                    &label,
                    &state,
                    &frames,
                    &mut stats,
                );
            }
            (Some(NodeInstance::Operator(mut operator)), Some(inbound)) => {
                run_operator(
                    operator.as_mut(),
                    &inbound,
                    &node.input_names,
                    &outputs,
                    &mut fanout,
                    &label,
                    &state,
                    &mut stats,
                );
            }
            _ => state.fail(label.failure(None, "node has no instance or no input queue".into())),
        }
        stats.blocked_on_output = fanout.blocked;
        stats
    });
    match spawned {
        Ok(handle) => NodeHandle::Single(handle, fallback),
        Err(error) => {
            state.fail(NodeFailure {
                node: fallback.node.clone(),
                kind: fallback.kind.clone(),
                seq: None,
                message: format!("cannot start thread: {error}"),
            });
            NodeHandle::NotStarted(fallback)
        }
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    let text = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_string());
    format!("operator panicked: {text}")
}

/// Runs a closure that calls into an operator, turning panics into errors.
fn guarded<T>(call: impl FnOnce() -> Result<T, OperatorError>) -> Result<T, String> {
    match catch_unwind(AssertUnwindSafe(call)) {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(OperatorError::OutputsClosed)) => Err(String::new()),
        Ok(Err(error)) => Err(error.to_string()),
        Err(payload) => Err(panic_message(payload.as_ref())),
    }
}

fn run_source(
    source: &mut dyn Source,
    ports: &[PortSpec],
    sink: &mut dyn TimedSink,
    label: &NodeLabel,
    state: &RunState,
    frames: &AtomicU64,
    stats: &mut NodeStats,
) {
    let mut position = 0u64;
    while !state.stop.is_stop_requested() {
        let blocked_before = sink.blocked();
        let started = Instant::now();
        let step = {
            let _frame = tracing::debug_span!("frame", seq = position).entered();
            let mut outputs = Outputs::new(ports, &mut *sink);
            guarded(|| source.next(&mut outputs))
        };
        stats.record(
            started
                .elapsed()
                .saturating_sub(sink.blocked() - blocked_before),
        );
        match step {
            Ok(SourceStatus::Continue) => {
                frames.fetch_add(1, Ordering::SeqCst);
                position += 1;
            }
            Ok(SourceStatus::Exhausted) => {
                // The last call produced nothing.
                stats.messages -= 1;
                break;
            }
            Err(message) if message.is_empty() => break,
            Err(message) => {
                state.fail(label.failure(Some(position), message));
                break;
            }
        }
    }
}

/// Feeds every delivery of `inbound` to `operator`, then calls `finish` at end of stream.
/// Once the run is interrupted, the frames still queued are dropped unprocessed (only
/// end-of-stream output, such as the merger's map, still goes through), so that the run
/// ends at the next frame boundary instead of draining the pipeline.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_operator(
    operator: &mut dyn Operator,
    inbound: &Receiver<Delivery>,
    input_names: &[&'static str],
    ports: &[PortSpec],
    sink: &mut dyn TimedSink,
    label: &NodeLabel,
    state: &RunState,
    stats: &mut NodeStats,
) -> Ending {
    loop {
        let waiting = Instant::now();
        let received = inbound.recv();
        stats.blocked_on_input += waiting.elapsed();
        let Ok(delivery) = received else {
            break;
        };
        if state.stop.is_interrupted() && !delivery.closing {
            stats.dropped += 1;
            continue;
        }
        sink.set_closing(delivery.closing);
        let seq = delivery.seq;
        let input = Input {
            port: input_names.get(delivery.port).copied().unwrap_or("?"),
            seq,
            data: delivery.data,
        };
        let blocked_before = sink.blocked();
        let started = Instant::now();
        let result = {
            let _frame = tracing::debug_span!("frame", seq).entered();
            let mut outputs = Outputs::new(ports, &mut *sink);
            guarded(|| operator.process(&input, &mut outputs))
        };
        stats.record(
            started
                .elapsed()
                .saturating_sub(sink.blocked() - blocked_before),
        );
        match result {
            Ok(()) => {
                if sink.input_done().is_err() {
                    return Ending::Abandoned;
                }
            }
            Err(message) if message.is_empty() => return Ending::Abandoned,
            Err(message) => {
                state.fail(label.failure(Some(seq), message));
                return Ending::Failed;
            }
        }
    }
    sink.set_closing(true);
    let mut outputs = Outputs::new(ports, &mut *sink);
    match guarded(|| operator.finish(&mut outputs)) {
        Ok(()) => Ending::Finished,
        Err(message) if message.is_empty() => Ending::Abandoned,
        Err(message) => {
            state.fail(label.failure(None, message));
            Ending::Failed
        }
    }
}
