//! Helpers of the distributed tests: free ports, core3d processes with piped stderr, waiting
//! with a limit, the venv's Python.
#![allow(dead_code)]

pub use core3d_test_support::{core3d, finish, free_port, interrupt, root};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// The project venv's Python with `core3d_operator` and `zenoh` importable; the test fails
/// (never skips) when `scripts/setup` has not provisioned them.
pub fn python() -> PathBuf {
    core3d_test_support::python(&["core3d_operator", "zenoh", "numpy", "msgpack", "yaml"])
}

/// Waits for `child`, a machine of `graph` started alone with `--peer-timeout 2`, and checks
/// that it gave up after those 2 s (and within `limit`), naming `machine` and its liveliness
/// key.
pub fn assert_gave_up_waiting_for(child: Child, graph: &str, machine: &str, limit: Duration) {
    let (code, stderr, took) = finish(child, Duration::from_secs(30));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "gave up after 2s (--peer-timeout) waiting for machine `{machine}`"
        )) && stderr.contains(&format!(
            "no liveliness token `core3d/{graph}/alive/{machine}` appeared"
        )),
        "{stderr}"
    );
    // hang bound: it waits out --peer-timeout (2 s), then gives up within `limit`.
    assert!(took >= Duration::from_secs(2) && took < limit, "{took:?}");
}

/// A Python process running `script` with `args`, in the repository root.
pub fn python_process(script: &Path, args: &[&str]) -> Command {
    let mut command = Command::new(python());
    command
        .arg(script)
        .args(args)
        .current_dir(root())
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}
