//! The stand-in nodes of remote streams: a source that receives a stream from another machine
//! and decodes it, and a sink that encodes a stream and sends it; and the deal, worker inputs,
//! workers and gathers of nodes spread over machines, over [`super::lanes`]. The runtime sees
//! ordinary nodes; the codec is the one of every message (`docs/messages.md`).

use super::lanes::{sent, InLane, Item, OutLane};
use core3d_api::{
    Input, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs, ParamDocs, Params,
    PortSpec, Source, SourceStatus,
};
use core3d_transport::{Received, RemoteReceiver, RemoteSender};
use serde::{Deserialize, Serialize};
use std::sync::Mutex;

/// The kinds of every stand-in node start so.
pub const KIND_PREFIX: &str = "remote/";
pub const RECEIVER_KIND: &str = "remote/receiver";
pub const SENDER_KIND: &str = "remote/sender";

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
struct NoParams {}

impl Params for NoParams {}

/// A descriptor whose single instance is `node`, built once.
fn once<T: Send + 'static>(
    kind: &str,
    summary: String,
    node: T,
    wrap: fn(T) -> NodeInstance,
) -> OperatorDescriptor {
    let slot = Mutex::new(Some(node));
    OperatorDescriptor::new::<NoParams, _>(kind, &summary, move |_, _| {
        slot.lock()
            .ok()
            .and_then(|mut slot| slot.take())
            .map(wrap)
            .ok_or_else(|| OperatorError::invalid("a remote stream node can be built only once"))
    })
}

struct ReceiverNode {
    receiver: RemoteReceiver,
    port: PortSpec,
    producer: String,
}

impl Source for ReceiverNode {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        match self.receiver.recv().map_err(OperatorError::invalid)? {
            Received::Message { seq, payload } => {
                let data = self.port.message.decode(&payload).map_err(|error| {
                    OperatorError::invalid(format!(
                        "`{}` from machine `{}`, frame {seq}: {error}",
                        self.receiver.key(),
                        self.producer
                    ))
                })?;
                outputs.send_any(self.port.name, seq, data)?;
                Ok(SourceStatus::Continue)
            }
            Received::End => Ok(SourceStatus::Exhausted),
        }
    }
}

/// The source that stands in for output `port` of a node on machine `producer`.
pub fn receiver(port: PortSpec, receiver: RemoteReceiver, producer: &str) -> OperatorDescriptor {
    let summary = format!("receives `{}` from machine `{producer}`", receiver.key());
    let node = ReceiverNode {
        receiver,
        port: port.clone(),
        producer: producer.to_string(),
    };
    once(RECEIVER_KIND, summary, node, |node| {
        NodeInstance::Source(Box::new(node))
    })
    .output(port)
}

struct SenderNode {
    sender: RemoteSender,
    port: PortSpec,
}

impl Operator for SenderNode {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let bytes = self.port.message.encode(&input.data)?;
        sent(self.sender.send(input.seq, bytes))
    }

    fn finish(&mut self, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        sent(self.sender.finish())
    }
}

/// The sink that stands in for the consumers of `port` on machine `consumer`.
pub fn sender(port: PortSpec, sender: RemoteSender, consumer: &str) -> OperatorDescriptor {
    let summary = format!("sends `{}` to machine `{consumer}`", sender.key());
    let node = SenderNode {
        sender,
        port: port.clone(),
    };
    once(SENDER_KIND, summary, node, |node| {
        NodeInstance::Operator(Box::new(node))
    })
    .input(port)
}

pub const DEAL_KIND: &str = "remote/deal";
pub const GATHER_KIND: &str = "remote/gather";
pub const WORKER_INPUT_KIND: &str = "remote/worker-input";

/// A spread node's input, dealt round-robin over its workers' lanes.
struct DealNode {
    lanes: Vec<OutLane>,
    port: PortSpec,
    dealt: usize,
}

impl Operator for DealNode {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let slot = self.dealt % self.lanes.len();
        self.dealt += 1;
        self.lanes[slot].send(&self.port, input.seq, &input.data, &mut None)
    }

    fn finish(&mut self, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        self.lanes.iter_mut().try_for_each(OutLane::finish)
    }
}

pub fn deal(port: PortSpec, lanes: Vec<OutLane>, node: &str) -> OperatorDescriptor {
    let summary = format!(
        "deals the input of `{node}` over its {} workers",
        lanes.len()
    );
    let node = DealNode {
        lanes,
        port: port.clone(),
        dealt: 0,
    };
    once(DEAL_KIND, summary, node, |node| {
        NodeInstance::Operator(Box::new(node))
    })
    .input(port)
}

/// What the deal sends one worker, as a source on the worker's machine.
struct WorkerInputNode {
    lane: InLane,
    port: PortSpec,
}

impl Source for WorkerInputNode {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        match self.lane.recv(&self.port)? {
            Item::Message { seq, data } => {
                outputs.send_any(self.port.name, seq, data)?;
                Ok(SourceStatus::Continue)
            }
            Item::End => Ok(SourceStatus::Exhausted),
            Item::Done => Err(OperatorError::invalid(format!(
                "{} sent an input-done mark, which only workers send",
                self.lane.name()
            ))),
        }
    }
}

pub fn worker_input(port: PortSpec, lane: InLane) -> OperatorDescriptor {
    let summary = format!("receives a worker's inputs: {}", lane.name());
    let node = WorkerInputNode {
        lane,
        port: port.clone(),
    };
    once(WORKER_INPUT_KIND, summary, node, |node| {
        NodeInstance::Source(Box::new(node))
    })
    .output(port)
}

/// Where a worker's outputs go: every lane of the output port, followed after each input by
/// an input-done mark.
struct WorkerSink<'a> {
    ports: &'a [PortSpec],
    /// Per output port, one lane per consuming machine.
    lanes: &'a mut [Vec<OutLane>],
    error: Option<OperatorError>,
}

impl core3d_api::OutputSink for WorkerSink<'_> {
    fn send(
        &mut self,
        port: usize,
        seq: u64,
        data: core3d_api::AnyMessage,
    ) -> Result<(), core3d_api::Disconnected> {
        let (Some(spec), Some(lanes)) = (self.ports.get(port), self.lanes.get_mut(port)) else {
            return Err(core3d_api::Disconnected);
        };
        let mut encoded = None;
        let outcome = lanes
            .iter_mut()
            .try_for_each(|lane| lane.send(spec, seq, &data, &mut encoded));
        outcome.map_err(|error| {
            self.error.get_or_insert(error);
            core3d_api::Disconnected
        })
    }
}

/// One worker of a spread node: the node's own operator, its outputs sent to the gathers.
struct WorkerNode {
    operator: Box<dyn Operator>,
    ports: Vec<PortSpec>,
    lanes: Vec<Vec<OutLane>>,
}

impl WorkerNode {
    fn call(
        &mut self,
        step: impl FnOnce(&mut dyn Operator, &mut Outputs<'_>) -> Result<(), OperatorError>,
    ) -> Result<(), OperatorError> {
        let mut sink = WorkerSink {
            ports: &self.ports,
            lanes: &mut self.lanes,
            error: None,
        };
        let result = {
            let mut outputs = Outputs::new(&self.ports, &mut sink);
            step(self.operator.as_mut(), &mut outputs)
        };
        match sink.error {
            Some(error) => Err(error),
            None => result,
        }
    }
}

impl Operator for WorkerNode {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        self.call(|operator, outputs| operator.process(input, outputs))?;
        for lane in self.lanes.iter_mut().flatten() {
            lane.done(input.seq)?;
        }
        Ok(())
    }

    fn finish(&mut self, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        self.call(|operator, outputs| operator.finish(outputs))?;
        self.lanes
            .iter_mut()
            .flatten()
            .try_for_each(OutLane::finish)
    }
}

/// A worker of a spread node (`kind` is the node's own kind, so failures name it).
pub fn worker(
    kind: &str,
    operator: Box<dyn Operator>,
    input: PortSpec,
    ports: Vec<PortSpec>,
    lanes: Vec<Vec<OutLane>>,
) -> OperatorDescriptor {
    let summary = format!("one worker of a `{kind}` node spread over machines");
    let node = WorkerNode {
        operator,
        ports,
        lanes,
    };
    once(kind, summary, node, |node| {
        NodeInstance::Operator(Box::new(node))
    })
    .input(input)
}

/// A spread node's output gathered from its workers in dealing order: the messages of input
/// `n` come from worker `n % workers`, up to its input-done mark.
///
/// Limitation: what a worker emits in its operator's `finish()` follows its last done mark
/// and cannot be placed in input order, so it is an error (naming the lane), never silently
/// reordered. Only stateless kinds can be spread over machines, and they emit while processing.
struct GatherNode {
    lanes: Vec<InLane>,
    port: PortSpec,
    input: usize,
    /// Whether the current input's worker has sent a message since its last done mark.
    emitted: bool,
}

fn emitted_in_finish(lane: &InLane, seq: Option<u64>) -> OperatorError {
    let what = seq.map_or("messages".to_string(), |seq| format!("frame {seq}"));
    OperatorError::invalid(format!(
        "{} sent {what} after its last input (from its operator's finish()): a node spread over \
         machines must emit only while it processes an input, since the gather cannot order the rest",
        lane.name()
    ))
}

impl GatherNode {
    /// After the last input every worker ends its lane; take each end so it is acknowledged.
    fn drain(&mut self) -> Result<(), OperatorError> {
        for lane in &mut self.lanes {
            if let Item::Message { seq, .. } = lane.recv(&self.port)? {
                return Err(emitted_in_finish(lane, Some(seq)));
            }
        }
        Ok(())
    }
}

impl Source for GatherNode {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        loop {
            let slot = self.input % self.lanes.len();
            match self.lanes[slot].recv(&self.port)? {
                Item::Done => {
                    self.input += 1;
                    self.emitted = false;
                }
                Item::Message { seq, data } => {
                    self.emitted = true;
                    outputs.send_any(self.port.name, seq, data)?;
                    return Ok(SourceStatus::Continue);
                }
                Item::End if self.emitted => {
                    // Messages and then the end, without a done mark: they came from finish().
                    return Err(emitted_in_finish(&self.lanes[slot], None));
                }
                Item::End => {
                    // That worker got no input `self.input`: there are no more inputs.
                    let _ = self.lanes.remove(slot);
                    self.drain()?;
                    return Ok(SourceStatus::Exhausted);
                }
            }
        }
    }
}

pub fn gather(port: PortSpec, lanes: Vec<InLane>, node: &str) -> OperatorDescriptor {
    let summary = format!(
        "gathers output `{}` of `{node}` from its workers in order",
        port.name
    );
    let node = GatherNode {
        lanes,
        port: port.clone(),
        input: 0,
        emitted: false,
    };
    once(GATHER_KIND, summary, node, |node| {
        NodeInstance::Source(Box::new(node))
    })
    .output(port)
}

#[cfg(test)]
mod tests {
    use super::super::lanes::{self, Item};
    use super::*;
    use core3d_api::messages::Query;
    use std::sync::Arc;

    /// Records what a node sends: (seq, query id).
    #[derive(Default)]
    struct Collect(Vec<(u64, u64)>);

    impl core3d_api::OutputSink for Collect {
        fn send(
            &mut self,
            _port: usize,
            seq: u64,
            data: core3d_api::AnyMessage,
        ) -> Result<(), core3d_api::Disconnected> {
            let query = data.downcast_ref::<Query>().map_or(u64::MAX, |q| q.id);
            self.0.push((seq, query));
            Ok(())
        }
    }

    fn message(seq: u64) -> Item {
        Item::Message {
            seq,
            data: Arc::new(Query {
                id: seq * 10,
                text: String::new(),
            }),
        }
    }

    /// Two in-process lanes, filled with `items` each, gathered until the end or an error.
    fn gather_items(items: [Vec<Item>; 2]) -> (Vec<(u64, u64)>, Result<(), String>) {
        let port = PortSpec::of::<Query>("queries", "");
        let mut node = GatherNode {
            lanes: Vec::new(),
            port: port.clone(),
            input: 0,
            emitted: false,
        };
        for (worker, items) in items.into_iter().enumerate() {
            let (sender, receiver) = lanes::local(16);
            for item in items {
                sender.send(item).unwrap();
            }
            node.lanes.push(InLane::Local {
                receiver,
                from: format!("worker {worker}"),
            });
        }
        let ports = [port];
        let mut sink = Collect::default();
        let outcome = loop {
            let mut outputs = Outputs::new(&ports, &mut sink);
            match node.next(&mut outputs) {
                Ok(SourceStatus::Continue) => continue,
                Ok(SourceStatus::Exhausted) => break Ok(()),
                Err(error) => break Err(error.to_string()),
            }
        };
        (sink.0, outcome)
    }

    #[test]
    fn the_gather_restores_dealing_order_across_workers() {
        // Inputs 0..4 dealt to workers 0, 1, 0, 1, 0; input 1 has two outputs, input 3 none.
        let (sent, outcome) = gather_items([
            vec![
                message(0),
                Item::Done,
                message(2),
                Item::Done,
                message(4),
                Item::Done,
                Item::End,
            ],
            vec![message(1), message(1), Item::Done, Item::Done, Item::End],
        ]);
        outcome.unwrap();
        assert_eq!(sent, [(0, 0), (1, 10), (1, 10), (2, 20), (4, 40)]);
    }

    #[test]
    fn outputs_of_a_worker_s_finish_are_an_error_not_reordered() {
        // Worker 1 emits frame 9 after its last input (from finish()).
        let (_, outcome) = gather_items([
            vec![message(0), Item::Done, Item::End],
            vec![message(1), Item::Done, message(9), Item::End],
        ]);
        let error = outcome.unwrap_err();
        assert!(
            error.contains("worker 1 sent frame 9 after its last input"),
            "{error}"
        );
        // Worker 0 (whose turn it is when the inputs end) emits in finish() too.
        let (_, outcome) = gather_items([
            vec![message(0), Item::Done, message(8), Item::End],
            vec![message(1), Item::Done, Item::End],
        ]);
        let error = outcome.unwrap_err();
        assert!(
            error.contains("worker 0 sent messages after its last input"),
            "{error}"
        );
    }
}
