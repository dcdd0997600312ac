//! The hook that lets a recorder (or a live view) see every message an output port sends,
//! without the runtime knowing what it does with them.

use core3d_api::{AnyMessage, MessageType};
use std::fmt;
use std::sync::Arc;

/// Called with the `seq` and the shared message of every send on one output port, on the
/// producing node's thread (after order is restored, for replicated nodes) and before the
/// consumers get it. It should only queue the `Arc`: the producer waits while it runs.
pub type TapProbe = Box<dyn FnMut(u64, &AnyMessage) + Send>;

/// Chooses the output ports to tap, once per port before the run starts.
pub trait EdgeTap: Send + Sync {
    /// A probe for the port `port` of node `node`, or `None` to leave it untapped.
    fn tap(&self, node: &str, port: &str, message_type: MessageType) -> Option<TapProbe>;
}

/// An [`EdgeTap`] in [`super::RunOptions`].
#[derive(Clone)]
pub struct Taps(pub Arc<dyn EdgeTap>);

impl fmt::Debug for Taps {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Taps")
    }
}
