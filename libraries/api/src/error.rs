use std::path::{Path, PathBuf};

/// Why an operator could not process its input. The runtime adds the node, the operator kind
/// and the frame index when it reports one.
#[derive(Debug, thiserror::Error)]
pub enum OperatorError {
    /// A file the operator reads is missing, unreadable or malformed.
    #[error("{}: {message}", path.display())]
    File { path: PathBuf, message: String },
    /// The input message does not satisfy the operator's contract (sizes, types, values).
    #[error("{0}")]
    InvalidInput(String),
    /// A message arrived on a port with another type than the port declares.
    #[error("port `{port}` expects `{expected}` but got another message type")]
    WrongMessageType {
        port: String,
        expected: &'static str,
    },
    /// The operator tried to send on a port it does not declare.
    #[error("operator has no output port `{0}`")]
    NoSuchPort(String),
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// Writing an output failed.
    #[error("{}: {message}", path.display())]
    Write { path: PathBuf, message: String },
    /// Every consumer of the outputs is gone (the run is stopping).
    #[error("all consumers of this node's outputs have stopped")]
    OutputsClosed,
}

impl OperatorError {
    pub fn file(path: impl AsRef<Path>, message: impl std::fmt::Display) -> Self {
        Self::File {
            path: path.as_ref().to_path_buf(),
            message: message.to_string(),
        }
    }

    pub fn write(path: impl AsRef<Path>, message: impl std::fmt::Display) -> Self {
        Self::Write {
            path: path.as_ref().to_path_buf(),
            message: message.to_string(),
        }
    }

    pub fn invalid(message: impl std::fmt::Display) -> Self {
        Self::InvalidInput(message.to_string())
    }
}

/// Why bytes could not be turned into a message, or a message into bytes.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    #[error("not a core3d message (missing `core3d` magic)")]
    NotAMessage,
    #[error("expected a `{expected}` message, found `{found}`")]
    WrongType {
        expected: &'static str,
        found: String,
    },
    #[error(
        "`{name}` message version {found} is not supported (this build reads version {supported})"
    )]
    UnsupportedVersion {
        name: String,
        found: u16,
        supported: u16,
    },
    #[error("malformed message: {0}")]
    Malformed(String),
    /// The message decoded, but its contents contradict each other (sizes, counts).
    #[error("inconsistent `{name}` message: {message}")]
    Inconsistent { name: &'static str, message: String },
    #[error("cannot encode message: {0}")]
    Encode(String),
}
