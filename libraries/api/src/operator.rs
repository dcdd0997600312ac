//! The traits an operator implements, by role: a [`Source`] produces messages, an [`Operator`]
//! turns inputs into outputs (a sink is an operator without outputs).

use crate::descriptor::PortSpec;
use crate::error::OperatorError;
use crate::message::{AnyMessage, Message};
use std::sync::Arc;

/// One message arriving on an input port.
pub struct Input {
    /// The input port's name, as declared by the operator.
    pub port: &'static str,
    /// Position of the originating frame in the stream (0, 1, 2, ...), kept across stages.
    pub seq: u64,
    pub data: AnyMessage,
}

impl Input {
    /// The message as `T`, or an error naming the port when it is another type.
    pub fn get<T: Message>(&self) -> Result<Arc<T>, OperatorError> {
        self.data
            .clone()
            .downcast::<T>()
            .map_err(|_| OperatorError::WrongMessageType {
                port: self.port.to_string(),
                expected: T::NAME,
            })
    }
}

/// Every consumer of an output has gone away.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Disconnected;

/// Where the runtime receives what an operator sends. Implemented by the runtime, not by
/// operators.
pub trait OutputSink {
    /// Sends on output port number `port`; `Err(Disconnected)` when no consumer is left.
    fn send(&mut self, port: usize, seq: u64, data: AnyMessage) -> Result<(), Disconnected>;
}

/// The outputs of one node, checked against its declared ports.
pub struct Outputs<'a> {
    ports: &'a [PortSpec],
    sink: &'a mut dyn OutputSink,
}

impl<'a> Outputs<'a> {
    pub fn new(ports: &'a [PortSpec], sink: &'a mut dyn OutputSink) -> Self {
        Self { ports, sink }
    }

    fn port(&self, port: &str) -> Result<(usize, &'a PortSpec), OperatorError> {
        self.ports
            .iter()
            .enumerate()
            .find(|(_, spec)| spec.name == port)
            .ok_or_else(|| OperatorError::NoSuchPort(port.to_string()))
    }

    /// Sends `message` on the port named `port`, tagged with stream position `seq`.
    pub fn send<T: Message>(
        &mut self,
        port: &str,
        seq: u64,
        message: impl Into<Arc<T>>,
    ) -> Result<(), OperatorError> {
        let (index, spec) = self.port(port)?;
        if spec.message.name != T::NAME {
            return Err(OperatorError::WrongMessageType {
                port: port.to_string(),
                expected: spec.message.name,
            });
        }
        let data: Arc<T> = message.into();
        self.sink
            .send(index, seq, data)
            .map_err(|Disconnected| OperatorError::OutputsClosed)
    }

    /// Sends on the port at `index` of the node's declared outputs, named `name`: what an
    /// [`crate::ports::Output`] handle found when the node was built.
    pub(crate) fn send_at<T: Message>(
        &mut self,
        index: usize,
        name: &'static str,
        seq: u64,
        message: impl Into<Arc<T>>,
    ) -> Result<(), OperatorError> {
        match self.ports.get(index) {
            Some(spec) if spec.name == name && spec.message.name == T::NAME => {}
            // Outputs of another descriptor than the one the node was built from: the name
            // path finds the port or names what is wrong.
            _ => return self.send(name, seq, message),
        }
        let data: Arc<T> = message.into();
        self.sink
            .send(index, seq, data)
            .map_err(|Disconnected| OperatorError::OutputsClosed)
    }

    /// Sends a type-erased message (decoded by a transport) on the port named `port`,
    /// checking that it holds the port's message type.
    pub fn send_any(
        &mut self,
        port: &str,
        seq: u64,
        data: AnyMessage,
    ) -> Result<(), OperatorError> {
        let (index, spec) = self.port(port)?;
        if !spec.message.holds(&data) {
            return Err(OperatorError::WrongMessageType {
                port: port.to_string(),
                expected: spec.message.name,
            });
        }
        self.sink
            .send(index, seq, data)
            .map_err(|Disconnected| OperatorError::OutputsClosed)
    }
}

/// Whether a source has more to give.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SourceStatus {
    Continue,
    Exhausted,
}

/// A node without inputs that produces a stream (frame sources).
pub trait Source: Send {
    /// Produces the next message(s). Called until it returns `Exhausted` or the run stops.
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError>;

    /// How many messages the stream will hold, when known (for progress).
    fn expected_len(&self) -> Option<u64> {
        None
    }
}

/// A node with inputs: a processing stage or a sink.
pub trait Operator: Send {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError>;

    /// Called once at end of stream (also when the run stops early), to emit accumulated state
    /// such as the merged map, or to flush what was written.
    fn finish(&mut self, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        Ok(())
    }
}

/// A constructed node, by role.
pub enum NodeInstance {
    Source(Box<dyn Source>),
    Operator(Box<dyn Operator>),
}
