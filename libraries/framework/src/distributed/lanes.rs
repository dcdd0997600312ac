//! The lanes of a node spread over machines: its deal to each worker and each worker's outputs
//! to each gather. A lane between two places on the same machine is an in-process channel
//! carrying the messages themselves (no encoding, no Zenoh); every other lane is a remote
//! stream. Both carry the same items: messages, a worker's input-done marks, the end.

use core3d_api::{AnyMessage, OperatorError, PortSpec};
use core3d_transport::stream::Sent;
use core3d_transport::{Received, RemoteReceiver, RemoteSender, TransportError};

/// What travels on an in-process lane.
pub enum Item {
    Message {
        seq: u64,
        data: AnyMessage,
    },
    /// A worker finished one input (its outputs for it, if any, came before).
    Done,
    End,
}

pub type LocalSender = crossbeam_channel::Sender<Item>;
pub type LocalReceiver = crossbeam_channel::Receiver<Item>;

/// An in-process lane holding at most `capacity` items, like a local channel.
pub fn local(capacity: u64) -> (LocalSender, LocalReceiver) {
    crossbeam_channel::bounded(usize::try_from(capacity.max(1)).unwrap_or(usize::MAX))
}

pub(super) fn sent(result: Result<Sent, TransportError>) -> Result<(), OperatorError> {
    match result.map_err(OperatorError::invalid)? {
        Sent::Delivered => Ok(()),
        // The consuming machine stopped: like a local consumer that went away.
        Sent::ConsumerStopped => Err(OperatorError::OutputsClosed),
    }
}

/// The sending end of a lane.
pub enum OutLane {
    Remote(Box<RemoteSender>),
    Local(LocalSender),
}

impl OutLane {
    fn put(sender: &LocalSender, item: Item) -> Result<(), OperatorError> {
        // The receiving stand-in is gone (its node failed): like a closed local channel.
        sender.send(item).map_err(|_| OperatorError::OutputsClosed)
    }

    /// Sends `data`; `encoded` caches its codec bytes across the lanes of one message.
    pub fn send(
        &mut self,
        port: &PortSpec,
        seq: u64,
        data: &AnyMessage,
        encoded: &mut Option<Vec<u8>>,
    ) -> Result<(), OperatorError> {
        match self {
            OutLane::Remote(sender) => {
                let bytes = match encoded {
                    Some(bytes) => bytes.clone(),
                    None => encoded.insert(port.message.encode(data)?).clone(),
                };
                sent(sender.send(seq, bytes))
            }
            OutLane::Local(sender) => Self::put(
                sender,
                Item::Message {
                    seq,
                    data: data.clone(),
                },
            ),
        }
    }

    /// Marks input `seq` done (a remote lane sends an empty data sample).
    pub fn done(&mut self, seq: u64) -> Result<(), OperatorError> {
        match self {
            OutLane::Remote(sender) => sent(sender.send(seq, Vec::new())),
            OutLane::Local(sender) => Self::put(sender, Item::Done),
        }
    }

    pub fn finish(&mut self) -> Result<(), OperatorError> {
        match self {
            OutLane::Remote(sender) => sent(sender.finish()),
            OutLane::Local(sender) => Self::put(sender, Item::End),
        }
    }
}

/// The receiving end of a lane; `from` names where it comes from in errors.
pub enum InLane {
    Remote {
        receiver: Box<RemoteReceiver>,
        producer: String,
    },
    Local {
        receiver: LocalReceiver,
        from: String,
    },
}

impl InLane {
    pub fn name(&self) -> String {
        match self {
            InLane::Remote { receiver, producer } => {
                format!("`{}` from machine `{producer}`", receiver.key())
            }
            InLane::Local { from, .. } => format!("the in-process lane from {from}"),
        }
    }

    /// The next item, decoded (an empty remote sample is a done mark).
    pub fn recv(&mut self, port: &PortSpec) -> Result<Item, OperatorError> {
        match self {
            InLane::Remote { receiver, producer } => {
                match receiver.recv().map_err(OperatorError::invalid)? {
                    Received::Message { payload, .. } if payload.is_empty() => Ok(Item::Done),
                    Received::Message { seq, payload } => {
                        let data = port.message.decode(&payload).map_err(|error| {
                            OperatorError::invalid(format!(
                                "`{}` from machine `{producer}`, frame {seq}: {error}",
                                receiver.key()
                            ))
                        })?;
                        Ok(Item::Message { seq, data })
                    }
                    Received::End => Ok(Item::End),
                }
            }
            InLane::Local { receiver, from } => receiver.recv().map_err(|_| {
                // Only a failed node drops its lane without the end: that failure is reported.
                OperatorError::invalid(format!("{from} closed without its end of stream"))
            }),
        }
    }
}
