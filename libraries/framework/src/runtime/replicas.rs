//! Replicated nodes: a dispatcher deals inputs round-robin to N workers, each with its own
//! operator instance, and a collector reads the workers' outputs back in dispatch order, so the
//! next node sees frames in the order they arrived.

use super::state::RunState;
use super::stats::NodeStats;
use super::wiring::{Delivery, Fanout};
use super::worker::{run_operator, thread_name, NodeLabel, TimedSink};
use super::NodeRun;
use core3d_api::{AnyMessage, Disconnected, NodeInstance, OutputSink};
use crossbeam_channel::{bounded, Receiver, Sender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

enum WorkerOutput {
    Message {
        port: usize,
        seq: u64,
        data: AnyMessage,
        closing: bool,
    },
    /// The worker finished one input; everything it sent for it came before.
    InputDone,
}

struct WorkerSink {
    outbox: Sender<WorkerOutput>,
    blocked: Duration,
    closing: bool,
}

impl OutputSink for WorkerSink {
    fn send(&mut self, port: usize, seq: u64, data: AnyMessage) -> Result<(), Disconnected> {
        let started = Instant::now();
        let sent = self
            .outbox
            .send(WorkerOutput::Message {
                port,
                seq,
                data,
                closing: self.closing,
            })
            .map_err(|_| Disconnected);
        self.blocked += started.elapsed();
        sent
    }
}

impl TimedSink for WorkerSink {
    fn blocked(&self) -> Duration {
        self.blocked
    }
    fn set_closing(&mut self, closing: bool) {
        self.closing = closing;
    }
    fn input_done(&mut self) -> Result<(), Disconnected> {
        self.outbox
            .send(WorkerOutput::InputDone)
            .map_err(|_| Disconnected)
    }
}

pub(crate) struct ReplicaHandles {
    workers: Vec<JoinHandle<NodeStats>>,
    collector: Option<JoinHandle<Duration>>,
    dispatcher: Option<JoinHandle<()>>,
    stats: NodeStats,
}

impl ReplicaHandles {
    pub(crate) fn join(mut self) -> NodeStats {
        if let Some(dispatcher) = self.dispatcher.take() {
            let _ = dispatcher.join();
        }
        for worker in self.workers.drain(..) {
            if let Ok(stats) = worker.join() {
                self.stats.absorb(stats);
            }
        }
        // Worker-side output waits are hand-offs to the collector; what counts is the
        // collector's wait on the next node.
        self.stats.blocked_on_output = Duration::ZERO;
        if let Some(collector) = self.collector.take() {
            self.stats.blocked_on_output = collector.join().unwrap_or_default();
        }
        self.stats
    }
}

pub(crate) fn spawn(
    node: NodeRun,
    label: NodeLabel,
    state: Arc<RunState>,
    capacity: usize,
) -> ReplicaHandles {
    let replicas = node.instances.len();
    let mut stats = NodeStats::new(&label.id, &label.kind, replicas as u32);
    stats.latencies.clear();
    let mut inboxes = Vec::with_capacity(replicas);
    let mut outboxes = Vec::with_capacity(replicas);
    let mut workers = Vec::with_capacity(replicas);
    let input_names = node.input_names.clone();
    for (index, instance) in node.instances.into_iter().enumerate() {
        let (inbox_sender, inbox) = bounded::<Delivery>(capacity);
        let (outbox, outbox_receiver) = bounded::<WorkerOutput>(capacity);
        inboxes.push(inbox_sender);
        outboxes.push(outbox_receiver);
        let worker_label = label.clone();
        let worker_state = state.clone();
        let input_names = input_names.clone();
        let ports = node.outputs.clone();
        let name = format!("{}:{index}", thread_name(&label.id));
        let spawned = std::thread::Builder::new().name(name).spawn(move || {
            let label = worker_label;
            let state = worker_state;
            let span =
                tracing::info_span!("node", id = %label.id, kind = %label.kind, replica = index);
            let _entered = span.enter();
            let mut stats = NodeStats::new(&label.id, &label.kind, 1);
            let mut sink = WorkerSink {
                outbox,
                blocked: Duration::ZERO,
                closing: false,
            };
            if let NodeInstance::Operator(mut operator) = instance {
                run_operator(
                    operator.as_mut(),
                    &inbox,
                    &input_names,
                    &ports,
                    &mut sink,
                    &label,
                    &state,
                    &mut stats,
                );
            }
            stats
        });
        match spawned {
            Ok(handle) => workers.push(handle),
            Err(error) => state.fail(label.failure(None, format!("cannot start thread: {error}"))),
        }
    }
    let dispatcher = node.inbound.and_then(|inbound| {
        std::thread::Builder::new()
            .name(format!("{}:dispatch", thread_name(&label.id)))
            .spawn(move || dispatch(&inbound, &inboxes))
            .ok()
    });
    let mut fanout = node.fanout;
    let collector = std::thread::Builder::new()
        .name(format!("{}:collect", thread_name(&label.id)))
        .spawn(move || {
            collect(&outboxes, &mut fanout);
            fanout.blocked
        })
        .ok();
    ReplicaHandles {
        workers,
        collector,
        dispatcher,
        stats,
    }
}

fn dispatch(inbound: &Receiver<Delivery>, inboxes: &[Sender<Delivery>]) {
    for (position, delivery) in inbound.iter().enumerate() {
        if inboxes[position % inboxes.len()].send(delivery).is_err() {
            // A worker is gone (it failed): stop feeding all of them.
            return;
        }
    }
}

fn collect(outboxes: &[Receiver<WorkerOutput>], fanout: &mut Fanout) {
    let mut position = 0usize;
    'inputs: loop {
        let outbox = &outboxes[position % outboxes.len()];
        loop {
            match outbox.recv() {
                Ok(WorkerOutput::Message {
                    port,
                    seq,
                    data,
                    closing,
                }) => {
                    fanout.closing = closing;
                    if fanout.send(port, seq, data).is_err() {
                        return;
                    }
                }
                Ok(WorkerOutput::InputDone) => {
                    position += 1;
                    continue 'inputs;
                }
                // This worker has no input at `position`, so the stream is over.
                Err(_) => break 'inputs,
            }
        }
    }
    // What the workers emitted from `finish`, in worker order.
    for outbox in outboxes {
        for output in outbox.iter() {
            if let WorkerOutput::Message {
                port,
                seq,
                data,
                closing,
            } = output
            {
                fanout.closing = closing;
                if fanout.send(port, seq, data).is_err() {
                    return;
                }
            }
        }
    }
}
