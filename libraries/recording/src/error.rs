use std::path::PathBuf;

/// What can go wrong writing or reading a recording. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {message}", path.display())]
    Mcap { path: PathBuf, message: String },
    #[error("{}: {message}", path.display())]
    Content { path: PathBuf, message: String },
}

impl RecordingError {
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    /// An error of the mcap crate with its causes: its I/O error says only "I/O error from
    /// writing, or reading a compression stream", and the cause ("No space left on device")
    /// is its source.
    pub fn mcap(path: impl Into<PathBuf>, error: impl std::error::Error) -> Self {
        Self::Mcap {
            path: path.into(),
            message: with_causes(&error),
        }
    }

    pub fn content(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Content {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// `error` and each of its sources, each once.
pub(crate) fn with_causes(error: &dyn std::error::Error) -> String {
    let mut message = error.to_string();
    let mut cause = error.source();
    while let Some(inner) = cause {
        let text = inner.to_string();
        if !message.ends_with(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        cause = inner.source();
    }
    message
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_mcap_error_says_its_cause_once() {
        let io = std::io::Error::from(std::io::ErrorKind::StorageFull);
        let cause = io.to_string();
        let error = RecordingError::mcap("/r/run.mcap", mcap::McapError::Io(io));
        assert_eq!(
            error.to_string(),
            format!(
                "/r/run.mcap: I/O error from writing, or reading a compression stream: {cause}"
            )
        );
        let plain = RecordingError::mcap("/r/run.mcap", mcap::McapError::TooManyChannels);
        assert_eq!(
            plain.to_string(),
            "/r/run.mcap: cannot write more than 65536 channels to one MCAP"
        );
    }
}
