//! What all node threads of a run share: the stop request and the first failure.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Asks a run to stop gracefully: sources stop reading, every node finishes what is in flight,
/// sinks flush. Clone it into a Ctrl-C handler.
#[derive(Clone, Debug, Default)]
pub struct StopHandle(Arc<AtomicBool>);

impl StopHandle {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn request_stop(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    pub fn is_stop_requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// The first operator failure of a run.
#[derive(Clone, Debug)]
pub struct NodeFailure {
    pub node: String,
    pub kind: String,
    /// Stream position of the message being processed, `None` at end of stream.
    pub seq: Option<u64>,
    pub message: String,
}

type FailureCallback = dyn Fn(&NodeFailure) + Send + Sync;

/// Told of the first failure of a run as it happens, before the other nodes drain (a
/// distributed run tells the other machines through it).
#[derive(Clone, Default)]
pub struct FailureHook(Option<Arc<FailureCallback>>);

impl FailureHook {
    pub fn new(callback: impl Fn(&NodeFailure) + Send + Sync + 'static) -> Self {
        Self(Some(Arc::new(callback)))
    }
}

impl std::fmt::Debug for FailureHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "FailureHook(set)"
        } else {
            "FailureHook(none)"
        })
    }
}

#[derive(Default)]
pub(crate) struct RunState {
    pub(crate) stop: StopHandle,
    failure: Mutex<Option<NodeFailure>>,
    on_failure: FailureHook,
}

impl RunState {
    pub(crate) fn new(stop: StopHandle, on_failure: FailureHook) -> Self {
        Self {
            stop,
            failure: Mutex::new(None),
            on_failure,
        }
    }

    /// Records a failure (the first one wins) and stops the sources.
    pub(crate) fn fail(&self, failure: NodeFailure) {
        // The caller reports the failure once (the binary prints one error line); a log line
        // at error level would say the same thing twice.
        tracing::debug!(node = %failure.node, kind = %failure.kind, seq = ?failure.seq, "{}", failure.message);
        if let Ok(mut slot) = self.failure.lock() {
            if slot.is_none() {
                if let Some(callback) = &self.on_failure.0 {
                    callback(&failure);
                }
                *slot = Some(failure);
            }
        }
        self.stop.request_stop();
    }

    pub(crate) fn take_failure(&self) -> Option<NodeFailure> {
        self.failure.lock().ok().and_then(|mut slot| slot.take())
    }
}
