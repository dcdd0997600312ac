//! One Zenoh session per process: its liveliness token, which other machines are alive, and
//! the status each one publishes, so that failures, stops and deaths cross machines.

use crate::config::NetworkOptions;
use crate::error::TransportError;
use crate::keys;
use crate::stream::{RemoteReceiver, RemoteSender};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::sample::SampleKind;
use zenoh::Wait;

/// A failure on another machine, as that machine reported it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RemoteFailure {
    pub machine: String,
    pub node: String,
    pub kind: String,
    /// The frame (`seq`) being processed; `None` at end of stream.
    pub frame: Option<u64>,
    pub message: String,
}

/// What a machine publishes on `core3d/<graph>/status/<machine>` (JSON, tagged by `state`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "lowercase")]
pub enum PeerStatus {
    /// A node failed; the machine drains and stops.
    Failed(RemoteFailure),
    /// The machine was asked to stop: `interrupted` when by its own Ctrl-C, otherwise by a
    /// stop or failure elsewhere that it passes on.
    Stopped {
        machine: String,
        #[serde(default)]
        interrupted: bool,
    },
    /// Every node ran to the end; the machine is about to leave.
    Finished { machine: String },
}

#[derive(Default)]
struct MachineState {
    alive: bool,
    /// Its token disappeared before it said it had finished.
    lost: bool,
    status: Option<PeerStatus>,
}

type StopCallback = Box<dyn Fn() + Send + Sync>;

pub(crate) struct Shared {
    pub(crate) graph: String,
    pub(crate) machine: String,
    pub(crate) peer_timeout: Duration,
    machines: Mutex<HashMap<String, MachineState>>,
    changed: Condvar,
    on_remote_stop: Mutex<Option<StopCallback>>,
    first_failure: Mutex<Option<RemoteFailure>>,
    /// The first machine that said it was interrupted (its own Ctrl-C).
    first_interrupted: Mutex<Option<String>>,
    /// The first consumer that stopped before it took everything this machine sent it.
    cut_short_by: Mutex<Option<String>>,
}

impl Shared {
    /// What one machine knows of the others, before it has heard from any.
    fn new(graph: &str, machine: &str, peer_timeout: Duration) -> Arc<Self> {
        Arc::new(Shared {
            graph: graph.to_string(),
            machine: machine.to_string(),
            peer_timeout,
            machines: Mutex::new(HashMap::new()),
            changed: Condvar::new(),
            on_remote_stop: Mutex::new(None),
            first_failure: Mutex::new(None),
            first_interrupted: Mutex::new(None),
            cut_short_by: Mutex::new(None),
        })
    }

    fn lock(&self) -> MutexGuard<'_, HashMap<String, MachineState>> {
        self.machines
            .lock()
            .unwrap_or_else(|poison| poison.into_inner())
    }

    /// `Err` when `machine` died before finishing.
    pub(crate) fn check_alive(&self, machine: &str) -> Result<(), TransportError> {
        match self.lock().get(machine) {
            Some(state) if state.lost => Err(TransportError::PeerLost {
                machine: machine.to_string(),
                key: keys::alive(&self.graph, machine),
            }),
            _ => Ok(()),
        }
    }

    /// Whether `machine` failed or was stopped (it will consume nothing more).
    pub(crate) fn is_stopping(&self, machine: &str) -> bool {
        matches!(
            self.lock().get(machine).and_then(|s| s.status.as_ref()),
            Some(PeerStatus::Failed(_) | PeerStatus::Stopped { .. })
        )
    }

    /// Records that consumer `machine` stopped with messages of this one undelivered.
    pub(crate) fn cut_short(&self, machine: &str) {
        first_of(&self.cut_short_by, machine);
    }

    /// Waits up to `grace` while a machine whose token disappeared has sent no status yet: a
    /// failing machine publishes its failure and then leaves, and the failure and the token's
    /// deletion travel apart, so the deletion may arrive first. Returns at once when every lost
    /// machine has spoken (or none is lost).
    pub(crate) fn settle_lost(&self, grace: Duration) {
        let waited = self
            .changed
            .wait_timeout_while(self.lock(), grace, |machines| {
                machines
                    .values()
                    .any(|state| state.lost && state.status.is_none())
            });
        drop(waited.unwrap_or_else(|poison| poison.into_inner()));
    }

    /// Waits up to `timeout` while one of `machines` is still there and has sent no status.
    /// A machine that reported its own failure stays until the others have answered it (their
    /// stop) or left: leaving at once, its status could still be queued when its session
    /// closes, while its token's deletion, which travels at a higher priority, reaches them,
    /// and they would report it as lost instead of naming the failure.
    pub(crate) fn wait_until_heard(&self, machines: &[String], timeout: Duration) {
        let waited = self
            .changed
            .wait_timeout_while(self.lock(), timeout, |state| {
                machines.iter().any(|machine| {
                    state
                        .get(machine.as_str())
                        .is_some_and(|s| s.alive && s.status.is_none())
                })
            });
        drop(waited.unwrap_or_else(|poison| poison.into_inner()));
    }

    /// See [`Peer::lost_machines`].
    fn lost_machines(&self) -> Vec<String> {
        let mut lost: Vec<String> = self
            .lock()
            .iter()
            .filter(|(_, state)| {
                state.lost
                    && !matches!(
                        state.status,
                        Some(
                            PeerStatus::Failed(_)
                                | PeerStatus::Stopped {
                                    interrupted: true,
                                    ..
                                }
                        )
                    )
            })
            .map(|(name, _)| name.clone())
            .collect();
        lost.sort();
        lost
    }

    fn on_liveliness(&self, machine: &str, kind: SampleKind) {
        let mut machines = self.lock();
        let state = machines.entry(machine.to_string()).or_default();
        match kind {
            SampleKind::Put => state.alive = true,
            SampleKind::Delete => {
                state.alive = false;
                if !matches!(state.status, Some(PeerStatus::Finished { .. })) {
                    tracing::warn!(machine, "peer disappeared");
                    state.lost = true;
                }
            }
        }
        self.changed.notify_all();
    }

    fn on_status(&self, machine: &str, status: PeerStatus) {
        let stopping = matches!(status, PeerStatus::Failed(_) | PeerStatus::Stopped { .. });
        if let PeerStatus::Failed(failure) = &status {
            let mut first = self
                .first_failure
                .lock()
                .unwrap_or_else(|poison| poison.into_inner());
            first.get_or_insert_with(|| failure.clone());
        }
        if let PeerStatus::Stopped {
            interrupted: true, ..
        } = &status
        {
            first_of(&self.first_interrupted, machine);
        }
        {
            let mut machines = self.lock();
            let state = machines.entry(machine.to_string()).or_default();
            // A failing machine also publishes its stop a moment later: the failure (or a
            // Ctrl-C) is what it said, and a later `stopped` must not hide it, or its token's
            // deletion would read as a lost machine.
            let telling = matches!(
                state.status,
                Some(
                    PeerStatus::Failed(_)
                        | PeerStatus::Stopped {
                            interrupted: true,
                            ..
                        }
                )
            );
            if !telling {
                state.status = Some(status);
            }
        }
        self.changed.notify_all();
        if stopping {
            if let Some(callback) = self
                .on_remote_stop
                .lock()
                .unwrap_or_else(|poison| poison.into_inner())
                .as_ref()
            {
                callback();
            }
        }
    }
}

fn first_of(slot: &Mutex<Option<String>>, machine: &str) {
    slot.lock()
        .unwrap_or_else(|poison| poison.into_inner())
        .get_or_insert_with(|| machine.to_string());
}

fn read(slot: &Mutex<Option<String>>) -> Option<String> {
    slot.lock()
        .unwrap_or_else(|poison| poison.into_inner())
        .clone()
}

/// The last chunk of a key expression (the machine name of alive and status keys).
fn last_chunk(key: &str) -> &str {
    key.rsplit('/').next().unwrap_or(key)
}

/// This process's membership in a distributed run of graph `graph` as machine `machine`.
pub struct Peer {
    pub(crate) session: zenoh::Session,
    pub(crate) shared: Arc<Shared>,
    status_publisher: zenoh::pubsub::Publisher<'static>,
    _token: LivelinessToken,
    _liveliness: Subscriber<()>,
    _status: Subscriber<()>,
}

impl Peer {
    /// Opens the Zenoh session, declares this machine's liveliness token and starts watching
    /// the others.
    pub fn open(
        graph: &str,
        machine: &str,
        options: &NetworkOptions,
    ) -> Result<Peer, TransportError> {
        keys::check_name(graph)?;
        keys::check_name(machine)?;
        let session = zenoh::open(options.zenoh_config()?)
            .wait()
            .map_err(TransportError::zenoh)?;
        let shared = Shared::new(graph, machine, options.peer_timeout);
        let watcher = shared.clone();
        let liveliness = session
            .liveliness()
            .declare_subscriber(format!("core3d/{graph}/alive/*"))
            .history(true)
            .callback(move |sample| {
                let machine = last_chunk(sample.key_expr().as_str()).to_string();
                watcher.on_liveliness(&machine, sample.kind());
            })
            .wait()
            .map_err(TransportError::zenoh)?;
        let watcher = shared.clone();
        let own = machine.to_string();
        let status = session
            .declare_subscriber(format!("core3d/{graph}/status/*"))
            .callback(move |sample| {
                let key = sample.key_expr().as_str().to_string();
                let machine = last_chunk(&key).to_string();
                if machine == own {
                    return;
                }
                match serde_json::from_slice::<PeerStatus>(&sample.payload().to_bytes()) {
                    Ok(status) => watcher.on_status(&machine, status),
                    Err(error) => tracing::warn!(%key, "ignoring a malformed status: {error}"),
                }
            })
            .wait()
            .map_err(TransportError::zenoh)?;
        let status_publisher = session
            .declare_publisher(keys::status(graph, machine))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(TransportError::zenoh)?;
        let token = session
            .liveliness()
            .declare_token(keys::alive(graph, machine))
            .wait()
            .map_err(TransportError::zenoh)?;
        Ok(Peer {
            session,
            shared,
            status_publisher,
            _token: token,
            _liveliness: liveliness,
            _status: status,
        })
    }

    pub fn machine(&self) -> &str {
        &self.shared.machine
    }

    pub fn graph(&self) -> &str {
        &self.shared.graph
    }

    /// Waits until every machine in `machines` is alive, or `--peer-timeout` passes.
    pub fn wait_for(&self, machines: &[String]) -> Result<(), TransportError> {
        let deadline = deadline_after(self.shared.peer_timeout);
        let mut state = self.shared.lock();
        loop {
            let missing = machines
                .iter()
                .find(|m| !state.get(m.as_str()).is_some_and(|s| s.alive || s.lost));
            let Some(missing) = missing else {
                return Ok(());
            };
            let now = Instant::now();
            if deadline.is_some_and(|deadline| now >= deadline) {
                return Err(TransportError::PeerTimeout {
                    machine: missing.clone(),
                    what: format!(
                        "no liveliness token `{}` appeared",
                        keys::alive(&self.shared.graph, missing)
                    ),
                    timeout: self.shared.peer_timeout,
                });
            }
            state = self
                .shared
                .changed
                .wait_timeout(
                    state,
                    deadline
                        .map_or(Duration::MAX, |deadline| deadline - now)
                        .min(Duration::from_millis(100)),
                )
                .unwrap_or_else(|poison| poison.into_inner())
                .0;
        }
    }

    /// Called (on a Zenoh thread) whenever another machine reports it failed or stopped.
    pub fn on_remote_stop(&self, callback: impl Fn() + Send + Sync + 'static) {
        *self
            .shared
            .on_remote_stop
            .lock()
            .unwrap_or_else(|poison| poison.into_inner()) = Some(Box::new(callback));
    }

    /// The first failure another machine reported.
    pub fn remote_failure(&self) -> Option<RemoteFailure> {
        self.shared
            .first_failure
            .lock()
            .unwrap_or_else(|poison| poison.into_inner())
            .clone()
    }

    /// The first consumer that stopped (it failed, or was asked to stop) before it had taken
    /// every message this machine sent it: this machine's part of the run was cut short.
    pub fn cut_short_by(&self) -> Option<String> {
        read(&self.shared.cut_short_by)
    }

    /// The first other machine that reported it was interrupted (Ctrl-C there).
    pub fn interrupted_machine(&self) -> Option<String> {
        read(&self.shared.first_interrupted)
    }

    /// Waits up to `grace` for the status of machines whose token disappeared first (see
    /// `Shared::settle_lost`).
    pub fn settle_lost(&self, grace: Duration) {
        self.shared.settle_lost(grace);
    }

    /// See `Shared::wait_until_heard`: after reporting a failure, waits up to `timeout` until
    /// each of `machines` has answered (a status) or left.
    pub fn wait_until_heard(&self, machines: &[String], timeout: Duration) {
        self.shared.wait_until_heard(machines, timeout);
    }

    /// The machines whose liveliness token disappeared before they finished, less those that
    /// reported a failure or their own Ctrl-C first (they left on purpose: their failure or
    /// interruption is what to report).
    pub fn lost_machines(&self) -> Vec<String> {
        self.shared.lost_machines()
    }

    pub fn publish_status(&self, status: &PeerStatus) -> Result<(), TransportError> {
        let json = serde_json::to_vec(status).map_err(TransportError::zenoh)?;
        self.status_publisher
            .put(json)
            .wait()
            .map_err(TransportError::zenoh)
    }

    /// The sending end of stream `path` (see [`keys::stream`]), consumed on machine `consumer`.
    /// Its window is the one the receiver announces.
    pub fn sender(&self, path: &[&str], consumer: &str) -> Result<RemoteSender, TransportError> {
        let keys = keys::stream(&self.shared.graph, path);
        RemoteSender::declare(self, keys, consumer)
    }

    /// The receiving end, on this machine, of stream `path` produced on machine `producer`;
    /// it lets at most `window` samples be in flight (announced to the sender).
    pub fn receiver(
        &self,
        path: &[&str],
        producer: &str,
        window: u64,
    ) -> Result<RemoteReceiver, TransportError> {
        let keys = keys::stream(&self.shared.graph, path);
        RemoteReceiver::declare(self, keys, producer, window)
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        // Let queued samples (status, credits) leave before the link closes.
        std::thread::sleep(Duration::from_millis(50));
        if let Err(error) = self.session.close().wait() {
            tracing::warn!("closing the zenoh session: {error}");
        }
    }
}

/// `timeout` from now; `None` (wait without end) where that instant is beyond what the
/// clock can represent.
fn deadline_after(timeout: Duration) -> Option<Instant> {
    Instant::now().checked_add(timeout)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared() -> Arc<Shared> {
        Shared::new("g", "a", Duration::from_secs(30))
    }

    /// Machine `b`'s failure at frame 2 of its frame source.
    fn b_failed() -> PeerStatus {
        PeerStatus::Failed(RemoteFailure {
            machine: "b".into(),
            node: "frames".into(),
            kind: "frame_source/replica".into(),
            frame: Some(2),
            message: "no depth".into(),
        })
    }

    #[test]
    fn a_failure_that_trails_the_token_s_deletion_is_waited_for() {
        let shared = shared();
        shared.on_liveliness("b", SampleKind::Put);
        shared.on_liveliness("b", SampleKind::Delete);
        let late = shared.clone();
        let sender = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            late.on_status("b", b_failed());
        });
        let started = Instant::now();
        shared.settle_lost(Duration::from_secs(5));
        let waited = started.elapsed();
        sender.join().unwrap();
        // hang bound: settling ends with the late report (100 ms), not the 5 s grace.
        assert!(waited >= Duration::from_millis(100), "{waited:?}");
        assert!(waited < Duration::from_secs(4), "{waited:?}");
        assert!(matches!(
            shared.lock()["b"].status,
            Some(PeerStatus::Failed(_))
        ));
    }

    #[test]
    fn a_failure_followed_by_its_stop_is_not_a_lost_machine() {
        let shared = shared();
        shared.on_liveliness("b", SampleKind::Put);
        shared.on_status("b", b_failed());
        // What a failing machine publishes next, then its token's deletion.
        let stopped = PeerStatus::Stopped {
            machine: "b".into(),
            interrupted: false,
        };
        shared.on_status("b", stopped);
        shared.on_liveliness("b", SampleKind::Delete);
        assert!(matches!(
            shared.lock()["b"].status,
            Some(PeerStatus::Failed(_))
        ));
        assert!(shared.lock()["b"].lost, "its token did disappear");
        assert!(
            shared.lost_machines().is_empty(),
            "its failure is what to report"
        );
    }

    #[test]
    fn a_failing_machine_waits_until_the_others_answered_or_left() {
        let shared = shared();
        for machine in ["b", "c"] {
            shared.on_liveliness(machine, SampleKind::Put);
        }
        let others = ["b".to_string(), "c".to_string()];
        let late = shared.clone();
        let answers = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            let stopped = PeerStatus::Stopped {
                machine: "b".into(),
                interrupted: false,
            };
            late.on_status("b", stopped);
            std::thread::sleep(Duration::from_millis(100));
            late.on_liveliness("c", SampleKind::Delete);
        });
        let started = Instant::now();
        shared.wait_until_heard(&others, Duration::from_secs(5));
        let waited = started.elapsed();
        answers.join().unwrap();
        // hang bound: it waits for the answers, which come after 200 ms, not for 5 s.
        assert!(waited >= Duration::from_millis(200), "{waited:?}");
        assert!(waited < Duration::from_secs(4), "{waited:?}");
        // A machine that never answers is waited for only the timeout.
        let silent = self::shared();
        silent.on_liveliness("b", SampleKind::Put);
        let started = Instant::now();
        silent.wait_until_heard(&others[..1], Duration::from_millis(200));
        let waited = started.elapsed();
        // hang bound: the silent machine is waited for its 200 ms timeout only.
        assert!(waited >= Duration::from_millis(200), "{waited:?}");
        assert!(waited < Duration::from_secs(2), "{waited:?}");
    }

    #[test]
    fn a_peer_that_never_speaks_is_waited_for_only_the_grace() {
        let shared = shared();
        shared.on_liveliness("b", SampleKind::Put);
        shared.on_liveliness("b", SampleKind::Delete);
        let started = Instant::now();
        shared.settle_lost(Duration::from_millis(200));
        let waited = started.elapsed();
        // hang bound: a silent lost peer is waited for its 200 ms grace only.
        assert!(waited >= Duration::from_millis(200), "{waited:?}");
        assert!(waited < Duration::from_secs(2), "{waited:?}");
        // Nobody lost: no wait at all.
        let calm = self::shared();
        let started = Instant::now();
        calm.settle_lost(Duration::from_secs(5));
        // hang bound: with nobody lost, settling returns at once instead of waiting 5 s.
        assert!(started.elapsed() < Duration::from_millis(100));
    }

    #[test]
    fn a_deadline_beyond_the_clock_is_none_not_an_overflow() {
        assert_eq!(deadline_after(Duration::MAX), None);
        let soon = deadline_after(Duration::from_secs(2)).unwrap();
        let left = soon - Instant::now();
        // hang bound: the deadline lies 2 s ahead (less the time since it was made).
        assert!(left <= Duration::from_secs(2) && left > Duration::from_secs(1));
    }

    #[test]
    fn status_json_is_the_documented_form() {
        let status = PeerStatus::Failed(RemoteFailure {
            machine: "a".into(),
            node: "masks".into(),
            kind: "mask_generator/geometric".into(),
            frame: Some(3),
            message: "bad depth".into(),
        });
        let json = serde_json::to_string(&status).unwrap();
        assert_eq!(
            json,
            r#"{"state":"failed","machine":"a","node":"masks","kind":"mask_generator/geometric","frame":3,"message":"bad depth"}"#
        );
        let stopped = PeerStatus::Stopped {
            machine: "b".into(),
            interrupted: true,
        };
        assert_eq!(
            serde_json::to_string(&stopped).unwrap(),
            r#"{"state":"stopped","machine":"b","interrupted":true}"#
        );
        // A peer that does not say (a Python operator, an older build) passes a stop on.
        let relayed: PeerStatus =
            serde_json::from_str(r#"{"state":"stopped","machine":"b"}"#).unwrap();
        assert_eq!(
            relayed,
            PeerStatus::Stopped {
                machine: "b".into(),
                interrupted: false
            }
        );
        let finished: PeerStatus =
            serde_json::from_str(r#"{"state":"finished","machine":"b"}"#).unwrap();
        assert_eq!(
            finished,
            PeerStatus::Finished {
                machine: "b".into()
            }
        );
    }
}
