//! What all node threads of a run share: the stop request and the first failure.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// Asks a run to stop. [`request_stop`](Self::request_stop) stops the sources and lets every
/// node finish what is in flight (a failure does this). [`interrupt`](Self::interrupt) (Ctrl-C)
/// stops at the next frame boundary: the sources stop, every node finishes the frame it is on,
/// the frames still queued are dropped unprocessed, and then every node's `finish` runs as usual
/// (the merger emits what it has, sinks flush). Clone it into a Ctrl-C handler.
#[derive(Clone, Debug, Default)]
pub struct StopHandle(Arc<StopFlags>);

#[derive(Debug, Default)]
struct StopFlags {
    stop: AtomicBool,
    interrupt: AtomicBool,
}

impl StopHandle {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn request_stop(&self) {
        self.0.stop.store(true, Ordering::SeqCst);
    }
    /// Stops at the next frame boundary, dropping queued frames (see the type's docs).
    pub fn interrupt(&self) {
        self.0.interrupt.store(true, Ordering::SeqCst);
        self.0.stop.store(true, Ordering::SeqCst);
    }
    pub fn is_stop_requested(&self) -> bool {
        self.0.stop.load(Ordering::SeqCst)
    }
    /// Whether queued frames are to be dropped rather than processed.
    pub fn is_interrupted(&self) -> bool {
        self.0.interrupt.load(Ordering::SeqCst)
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
