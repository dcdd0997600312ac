use std::time::Duration;

/// What went wrong on the link. Every variant names the machine and, where there is one, the
/// key expression concerned.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("zenoh: {0}")]
    Zenoh(String),
    #[error("bad zenoh configuration: {0}")]
    Config(String),
    #[error("`{name}` cannot be part of a key expression: use letters, digits, `_`, `-` or `.`")]
    BadName { name: String },
    #[error(
        "gave up after {timeout:?} (--peer-timeout) waiting for machine `{machine}`: {what} \
         (is `core3d run ... --machine {machine}` running, and do --listen/--connect let the two reach each other?)"
    )]
    PeerTimeout {
        machine: String,
        what: String,
        timeout: Duration,
    },
    #[error("lost machine `{machine}`: its liveliness token `{key}` disappeared (the process was killed or the network is down)")]
    PeerLost { machine: String, key: String },
    #[error("bad sample on `{key}` from machine `{machine}`: {message}")]
    BadSample {
        key: String,
        machine: String,
        message: String,
    },
}

impl TransportError {
    pub(crate) fn zenoh(error: impl std::fmt::Display) -> Self {
        Self::Zenoh(error.to_string())
    }
}
