//! Key expressions. Every name is one chunk, so a name may not contain `/` or Zenoh's
//! wildcard characters; [`check_name`] enforces a conservative alphabet.
//!
//! - `core3d/<graph>/data/<node>/<port>/<machine>`: the messages of output `port` of `node`
//!   that machine `machine` consumes.
//! - `core3d/<graph>/credit/<node>/<port>/<machine>`: the consumer's credit for that stream.
//! - `core3d/<graph>/alive/<machine>`: liveliness token of each running process.
//! - `core3d/<graph>/status/<machine>`: JSON status (failed, stopped, finished).

use crate::error::TransportError;

/// Accepts names made of ASCII letters, digits, `_`, `-` and `.`.
pub fn check_name(name: &str) -> Result<(), TransportError> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
    if ok {
        Ok(())
    } else {
        Err(TransportError::BadName {
            name: name.to_string(),
        })
    }
}

/// The data and credit keys of one remote stream.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct StreamKeys {
    pub data: String,
    pub credit: String,
}

/// The stream named by `path` (its chunks after `data/` or `credit/`): `[node, port, consumer]`
/// for an edge, longer paths for the streams of a node spread over machines.
pub fn stream(graph: &str, path: &[&str]) -> StreamKeys {
    let path = path.join("/");
    StreamKeys {
        data: format!("core3d/{graph}/data/{path}"),
        credit: format!("core3d/{graph}/credit/{path}"),
    }
}

pub fn alive(graph: &str, machine: &str) -> String {
    format!("core3d/{graph}/alive/{machine}")
}

pub fn status(graph: &str, machine: &str) -> String {
    format!("core3d/{graph}/status/{machine}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_documented_layout() {
        let keys = stream("geometric", &["masks", "masks", "gpu1"]);
        assert_eq!(keys.data, "core3d/geometric/data/masks/masks/gpu1");
        assert_eq!(keys.credit, "core3d/geometric/credit/masks/masks/gpu1");
        assert_eq!(alive("g", "a"), "core3d/g/alive/a");
        assert_eq!(status("g", "a"), "core3d/g/status/a");
    }

    #[test]
    fn names_with_wildcards_or_slashes_are_rejected() {
        for bad in ["", "a/b", "a*", "$x", "a b", "a#", "é"] {
            assert!(check_name(bad).is_err(), "{bad}");
        }
        for good in ["gpu1", "edge-box", "a_b.c"] {
            check_name(good).unwrap();
        }
    }
}
