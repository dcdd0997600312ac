//! Distributed runs: one placed graph (`machine:` on every node) over several processes or
//! machines joined by Zenoh. Each process runs its machine's nodes on the in-process runtime;
//! every edge to another machine becomes a remote stream (`core3d-transport`), represented in
//! the local graph by a receiving source or a sending sink. Failures, stops and deaths cross
//! machines through status messages and liveliness tokens. See `docs/distributed.md`.

pub mod external;
mod lanes;
pub mod partition;
mod remote;

pub use core3d_transport::{NetworkOptions, PeerStatus, RemoteFailure, TransportError};
pub use partition::{machines, plan, Plan, PlanError};

use crate::graph::Graph;
use crate::runtime::{self, FailureHook, RunError, RunOptions, RunReport};
use core3d_api::{BuildContext, NodeInstance, OperatorDescriptor, PortSpec};
use core3d_transport::Peer;
use lanes::{InLane, LocalReceiver, OutLane};
use partition::{Incoming, Outgoing, Slot, Spread, SpreadOutput, StandIns};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// How long a machine that lost a peer waits for that peer's failure report, which may arrive
/// after its token's deletion, before it reports the peer as lost (a killed peer never sends
/// one, so this is the delay added to that report).
const STATUS_GRACE: Duration = Duration::from_secs(1);

/// How long a machine that reported a failure waits, at most, for its neighbours to answer it
/// (each publishes its stop within 50 ms of hearing it) or leave, before it leaves itself.
const FAILURE_HEARD: Duration = Duration::from_secs(5);

#[derive(Debug, thiserror::Error)]
pub enum DistributedError {
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error(transparent)]
    Run(#[from] RunError),
    /// A node on another machine failed; this machine drained and stopped.
    #[error("node `{}` ({}) on machine `{}` failed {}: {}", failure.node, failure.kind, failure.machine, runtime::at_frame(failure.frame), failure.message)]
    RemoteFailed {
        failure: RemoteFailure,
        report: Box<RunReport>,
    },
    /// A stream of another machine failed (it lost its own peer, or got a bad sample): what
    /// that machine saw, e.g. the death of a machine this one is not connected to.
    #[error("machine `{}` reports, on its stream `{}`{}: {}", failure.machine, failure.node, failure.frame.map(|f| format!(" at frame {f}")).unwrap_or_default(), failure.message)]
    RemoteStream {
        failure: RemoteFailure,
        report: Box<RunReport>,
    },
    /// Another machine disappeared mid-run.
    #[error("{lost}")]
    PeerLost {
        lost: TransportError,
        report: Box<RunReport>,
    },
    /// A consumer stopped before it took everything this machine sent it because machine
    /// `machine` was interrupted (Ctrl-C there); this machine stopped too (exit 130, like the
    /// interrupted one).
    #[error("machine `{machine}` was interrupted (Ctrl-C) before this machine's streams were taken to the end; this machine stopped too")]
    PeerInterrupted {
        machine: String,
        report: Box<RunReport>,
    },
}

impl DistributedError {
    /// What this machine did before the run ended, when it ran at all.
    pub fn report(&self) -> Option<&RunReport> {
        match self {
            DistributedError::Run(RunError::NodeFailed { report, .. })
            | DistributedError::RemoteFailed { report, .. }
            | DistributedError::RemoteStream { report, .. }
            | DistributedError::PeerLost { report, .. }
            | DistributedError::PeerInterrupted { report, .. } => Some(report),
            _ => None,
        }
    }
}

/// Runs machine `machine`'s part of `graph`, exchanging streams with the other machines.
pub fn run_on_machine(
    graph: &Graph,
    machine: &str,
    network: &NetworkOptions,
    options: &RunOptions,
) -> Result<RunReport, DistributedError> {
    let plan = partition::plan(graph, machine)?;
    let peer = Arc::new(Peer::open(&graph.name, machine, network)?);
    let mut stand_ins = Streams {
        graph,
        peer: &peer,
        options,
        // A remote stream holds as many messages in flight as a local channel of the receiving
        // machine: each receiver announces this window, and the sender obeys it.
        window: options
            .channel_capacity
            .unwrap_or(graph.channel_capacity)
            .max(1) as u64,
        deal_lanes: HashMap::new(),
        output_lanes: HashMap::new(),
    };
    let local = partition::local_graph(graph, &plan, &mut stand_ins)?;
    peer.wait_for(&plan.neighbours)?;
    let stop = options.stop.clone();
    peer.on_remote_stop(move || stop.request_stop());
    let publisher = peer.clone();
    let own = machine.to_string();
    let run_options = RunOptions {
        on_failure: FailureHook::new(move |failure| {
            let status = PeerStatus::Failed(RemoteFailure {
                machine: own.clone(),
                node: failure.node.clone(),
                kind: failure.kind.clone(),
                frame: failure.seq,
                message: failure.message.clone(),
            });
            if let Err(error) = publisher.publish_status(&status) {
                tracing::warn!("cannot tell the other machines of the failure: {error}");
            }
        }),
        ..options.clone()
    };
    let finished = Arc::new(AtomicBool::new(false));
    let watcher = announce_stop(peer.clone(), options.stop.clone(), finished.clone());
    let result = runtime::run(&local, &run_options);
    finished.store(true, Ordering::SeqCst);
    let announced = watcher.join().unwrap_or(false);
    // A stop that came just before the end of the run still reaches the others: a producer
    // waiting for this machine's credit must not wait for ever.
    if !announced && options.stop.is_stop_requested() {
        publish_stopped(&peer, &options.stop);
    }
    drop(run_options);
    // A node of this machine failed: the hook above published it.
    let failed_here = matches!(result, Err(RunError::NodeFailed { .. }));
    let outcome = conclude(result, &peer, graph, machine, options);
    if failed_here {
        peer.wait_until_heard(&plan.neighbours, FAILURE_HEARD);
    }
    outcome
}

/// What a machine's run comes to, once its own part has ended: its report, or the error to
/// give (a peer lost, another machine's failure or Ctrl-C, its own failure).
fn conclude(
    result: Result<RunReport, RunError>,
    peer: &Peer,
    graph: &Graph,
    machine: &str,
    options: &RunOptions,
) -> Result<RunReport, DistributedError> {
    let report = match &result {
        Ok(report) => report.clone(),
        Err(RunError::NodeFailed { report, .. }) => (**report).clone(),
        Err(_) => return result.map_err(DistributedError::from),
    };
    // A death this machine saw itself comes first: another machine's report of the same death
    // (a stand-in of its own that lost the peer) would name the wrong node and machine.
    if result.is_err() {
        peer.settle_lost(STATUS_GRACE);
        if let Some(machine) = peer.lost_machines().into_iter().next() {
            return Err(DistributedError::PeerLost {
                lost: TransportError::PeerLost {
                    key: core3d_transport::keys::alive(&graph.name, &machine),
                    machine,
                },
                report: Box::new(report),
            });
        }
    }
    if let Some(failure) = peer.remote_failure() {
        let report = Box::new(report);
        return Err(if failure.kind.starts_with(remote::KIND_PREFIX) {
            DistributedError::RemoteStream { failure, report }
        } else {
            DistributedError::RemoteFailed { failure, report }
        });
    }
    // A machine interrupted mid-stream that then left fails the streams waiting on it (they
    // must not hang), but its Ctrl-C is what to report, with its exit status. A peer's stop
    // otherwise only ends this machine's sources, and whether that came before or after this
    // machine's streams ended is a race: the run counts as interrupted here only when this
    // machine was interrupted itself (its own Ctrl-C), or when a stopped consumer left some of
    // what it sent undelivered, so the exit status does not depend on it.
    let interrupted_here = options.stop.is_interrupted();
    if !interrupted_here && (result.is_err() || peer.cut_short_by().is_some()) {
        if let Some(machine) = peer.interrupted_machine() {
            return Err(DistributedError::PeerInterrupted {
                machine,
                report: Box::new(report),
            });
        }
    }
    // A machine that was stopped did not run every node to the end: it stays `stopped`.
    if result.is_ok() && !options.stop.is_stop_requested() {
        let status = PeerStatus::Finished {
            machine: machine.to_string(),
        };
        if let Err(error) = peer.publish_status(&status) {
            tracing::warn!("cannot announce the end of the run: {error}");
        }
    }
    result
        .map(|mut report| {
            report.stopped_early &= interrupted_here;
            report
        })
        .map_err(DistributedError::from)
}

/// Declares the remote streams of one machine's stand-in nodes on its Zenoh session, and
/// joins the lanes of spread nodes that stay on this machine with in-process channels.
struct Streams<'a> {
    graph: &'a Graph,
    peer: &'a Peer,
    options: &'a RunOptions,
    window: u64,
    /// The receiving ends of in-process deal lanes, by (spread node, slot), until the worker
    /// input takes them.
    deal_lanes: HashMap<(usize, usize), LocalReceiver>,
    /// The receiving ends of in-process worker output lanes, by (spread node, slot, spread
    /// output), until the gather takes them.
    output_lanes: HashMap<(usize, usize, usize), LocalReceiver>,
}

impl Streams<'_> {
    fn here(&self) -> &str {
        self.peer.machine()
    }

    /// An in-process lane's receiving end that a stand-in built earlier left in `lanes`.
    fn take_lane<K: std::hash::Hash + Eq>(
        &self,
        lanes: &mut HashMap<K, LocalReceiver>,
        key: K,
        spread: &Spread,
        what: &str,
    ) -> Result<LocalReceiver, DistributedError> {
        let node = &self.graph.nodes[spread.node];
        lanes.remove(&key).ok_or_else(|| {
            RunError::Build {
                node: node.id.clone(),
                kind: node.descriptor.kind.clone(),
                message: format!("the in-process {what} lane was not built"),
            }
            .into()
        })
    }

    fn output(&self, node: usize, port: usize) -> PortSpec {
        self.graph.nodes[node].descriptor.outputs[port].clone()
    }

    /// The stream from worker `slot` of `spread` to the gather of `output`.
    fn worker_path(&self, spread: &Spread, slot: &Slot, output: &SpreadOutput) -> [String; 5] {
        [
            self.graph.nodes[spread.node].id.clone(),
            self.output(spread.node, output.port).name.to_string(),
            output.consumer.clone(),
            slot.machine.clone(),
            slot.index.to_string(),
        ]
    }

    fn deal_path(&self, spread: &Spread, slot: &Slot) -> [String; 4] {
        let node = &self.graph.nodes[spread.node];
        [
            node.id.clone(),
            node.descriptor.inputs[spread.to_port].name.to_string(),
            slot.machine.clone(),
            slot.index.to_string(),
        ]
    }
}

fn chunks<const N: usize>(path: &[String; N]) -> Vec<&str> {
    path.iter().map(String::as_str).collect()
}

impl StandIns for Streams<'_> {
    type Error = DistributedError;

    fn receiver(&mut self, stream: &Incoming) -> Result<OperatorDescriptor, DistributedError> {
        let port = self.output(stream.from, stream.from_port);
        let id = &self.graph.nodes[stream.from].id;
        let path = [id.as_str(), port.name, self.peer.machine()];
        let receiver = self.peer.receiver(&path, &stream.producer, self.window)?;
        Ok(remote::receiver(port, receiver, &stream.producer))
    }

    fn sender(&mut self, stream: &Outgoing) -> Result<OperatorDescriptor, DistributedError> {
        let port = self.output(stream.from, stream.from_port);
        let id = &self.graph.nodes[stream.from].id;
        let path = [id.as_str(), port.name, stream.consumer.as_str()];
        let sender = self.peer.sender(&path, &stream.consumer)?;
        Ok(remote::sender(port, sender, &stream.consumer))
    }

    fn deal(&mut self, spread: &Spread) -> Result<OperatorDescriptor, DistributedError> {
        let node = &self.graph.nodes[spread.node];
        let mut lanes = Vec::new();
        for (index, slot) in spread.slots.iter().enumerate() {
            if slot.machine == self.here() {
                let (sender, receiver) = lanes::local(self.window);
                self.deal_lanes.insert((spread.node, index), receiver);
                lanes.push(OutLane::Local(sender));
            } else {
                let path = self.deal_path(spread, slot);
                lanes.push(OutLane::Remote(Box::new(
                    self.peer.sender(&chunks(&path), &slot.machine)?,
                )));
            }
        }
        let port = node.descriptor.inputs[spread.to_port].clone();
        Ok(remote::deal(port, lanes, &node.id))
    }

    fn worker_input(
        &mut self,
        spread: &Spread,
        slot: usize,
    ) -> Result<OperatorDescriptor, DistributedError> {
        let node = &self.graph.nodes[spread.node];
        let lane = if spread.producer == self.here() {
            let mut pending = std::mem::take(&mut self.deal_lanes);
            let receiver = self.take_lane(&mut pending, (spread.node, slot), spread, "deal");
            self.deal_lanes = pending;
            InLane::Local {
                receiver: receiver?,
                from: format!("the deal of `{}`", node.id),
            }
        } else {
            let path = self.deal_path(spread, &spread.slots[slot]);
            InLane::Remote {
                receiver: Box::new(self.peer.receiver(
                    &chunks(&path),
                    &spread.producer,
                    self.window,
                )?),
                producer: spread.producer.clone(),
            }
        };
        let port = node.descriptor.inputs[spread.to_port].clone();
        Ok(remote::worker_input(port, lane))
    }

    fn worker(
        &mut self,
        spread: &Spread,
        slot: usize,
    ) -> Result<OperatorDescriptor, DistributedError> {
        let node = &self.graph.nodes[spread.node];
        let descriptor = &node.descriptor;
        let context = BuildContext::new(
            node.id.clone(),
            self.options.out_dir.clone(),
            slot as u32,
            spread.slots.len() as u32,
        );
        let build_error = |message: String| RunError::Build {
            node: node.id.clone(),
            kind: descriptor.kind.clone(),
            message,
        };
        let operator = match descriptor.build(&node.params, &context) {
            Ok(NodeInstance::Operator(operator)) => operator,
            Ok(NodeInstance::Source(_)) => {
                return Err(build_error("a source cannot be spread".into()).into())
            }
            Err(error) => return Err(build_error(error.to_string()).into()),
        };
        let mut lanes: Vec<Vec<_>> = descriptor.outputs.iter().map(|_| Vec::new()).collect();
        for (index, output) in spread.outputs.iter().enumerate() {
            if output.consumer == self.here() {
                let (sender, receiver) = lanes::local(self.window);
                self.output_lanes
                    .insert((spread.node, slot, index), receiver);
                lanes[output.port].push(OutLane::Local(sender));
            } else {
                let path = self.worker_path(spread, &spread.slots[slot], output);
                let sender = self.peer.sender(&chunks(&path), &output.consumer)?;
                lanes[output.port].push(OutLane::Remote(Box::new(sender)));
            }
        }
        let input = descriptor.inputs[spread.to_port].clone();
        Ok(remote::worker(
            &descriptor.kind,
            operator,
            input,
            descriptor.outputs.clone(),
            lanes,
        ))
    }

    fn gather(
        &mut self,
        spread: &Spread,
        output: usize,
    ) -> Result<OperatorDescriptor, DistributedError> {
        let index = output;
        let output = &spread.outputs[index];
        let id = &self.graph.nodes[spread.node].id;
        let mut lanes = Vec::new();
        for (slot_index, slot) in spread.slots.iter().enumerate() {
            if slot.machine == self.here() {
                let mut pending = std::mem::take(&mut self.output_lanes);
                let key = (spread.node, slot_index, index);
                let receiver = self.take_lane(&mut pending, key, spread, "worker output");
                self.output_lanes = pending;
                lanes.push(InLane::Local {
                    receiver: receiver?,
                    from: format!("worker {} of `{id}` on this machine", slot.index),
                });
            } else {
                let path = self.worker_path(spread, slot, output);
                lanes.push(InLane::Remote {
                    receiver: Box::new(self.peer.receiver(
                        &chunks(&path),
                        &slot.machine,
                        self.window,
                    )?),
                    producer: slot.machine.clone(),
                });
            }
        }
        let port = self.output(spread.node, output.port);
        Ok(remote::gather(port, lanes, id))
    }
}

fn publish_stopped(peer: &Peer, stop: &runtime::StopHandle) {
    let status = PeerStatus::Stopped {
        machine: peer.machine().to_string(),
        interrupted: stop.is_interrupted(),
    };
    if let Err(error) = peer.publish_status(&status) {
        tracing::warn!("cannot announce the stop: {error}");
    }
}

/// Tells the other machines when this one is asked to stop (Ctrl-C, or a failure anywhere);
/// `true` when it did.
fn announce_stop(
    peer: Arc<Peer>,
    stop: runtime::StopHandle,
    finished: Arc<AtomicBool>,
) -> std::thread::JoinHandle<bool> {
    std::thread::spawn(move || {
        while !finished.load(Ordering::SeqCst) {
            if stop.is_stop_requested() {
                publish_stopped(&peer, &stop);
                return true;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        false
    })
}
