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
        match source_location_len(after) {
            Some(len) => {
                out.push_str(&rest[..at]);
                rest = &after[len..];
            }
            None => {
                out.push_str(&rest[..at + 4]);
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// The length of the `FILE.rs:LINE` (and the `.` after it) that `text` starts with, if it does.
fn source_location_len(text: &str) -> Option<usize> {
    let word_end = text.find(char::is_whitespace).unwrap_or(text.len());
    let file_end = text[..word_end].find(".rs:")? + ".rs:".len();
    let digits = text[file_end..word_end]
        .bytes()
        .take_while(u8::is_ascii_digit)
        .count();
    if digits == 0 {
        return None;
    }
    let end = file_end + digits;
    Some(if text[end..].starts_with('.') {
        end + 1
    } else {
        end
    })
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
        // Inside a quoted JSON error: what follows the location stays.
        assert_eq!(
            without_source_locations(
                r#"msg: "bad: nonsense at /r/zenoh-protocol/src/core/endpoint.rs:615.", line 1"#
            ),
            r#"msg: "bad: nonsense", line 1"#
        );
        assert_eq!(without_source_locations("ends at"), "ends at");
    }
}
