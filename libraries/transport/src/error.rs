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
        Self::Zenoh(without_source_locations(&error.to_string()))
    }
}

/// A Zenoh error's text without the ` at FILE.rs:LINE.` that Zenoh appends to each message:
/// those are paths inside the cargo registry of whoever built core3d, not the user's to fix.
pub(crate) fn without_source_locations(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(at) = rest.find(" at ") {
        let after = &rest[at + 4..];
        let token_end = after.find(char::is_whitespace).unwrap_or(after.len());
        let token = after[..token_end].trim_end_matches('.');
        let is_location = token.rsplit_once(':').is_some_and(|(file, line)| {
            file.ends_with(".rs") && line.chars().all(|c| c.is_ascii_digit()) && !line.is_empty()
        });
        if is_location {
            out.push_str(&rest[..at]);
            rest = &after[token_end..];
        } else {
            out.push_str(&rest[..at + 4]);
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_source_locations_are_cut_and_the_rest_kept() {
        let text = "Invalid endpoint `x` at /root/.cargo/registry/src/index/zenoh-config-1.10.2/src/lib.rs:312. - Caused by bad scheme at /r/zenoh-link/src/lib.rs:7.";
        assert_eq!(
            without_source_locations(text),
            "Invalid endpoint `x` - Caused by bad scheme"
        );
        assert_eq!(without_source_locations("look at me: ok"), "look at me: ok");
        assert_eq!(without_source_locations("ends at"), "ends at");
    }
}
