//! Helpers of the distributed tests: free ports, core3d processes with piped stderr, waiting
//! with a limit, the venv's Python.
#![allow(dead_code)]

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A port that was free a moment ago (Zenoh cannot report a `:0` port without `unstable`).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn core3d(args: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_core3d"));
    command
        .args(args)
        .current_dir(root())
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

/// Waits for `child` at most `limit`; kills it on overrun. Exit code (None: killed), stderr
/// and how long it took.
pub fn finish(mut child: Child, limit: Duration) -> (Option<i32>, String, Duration) {
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut stderr = String::new();
    if let Some(mut pipe) = child.stderr.take() {
        let _ = pipe.read_to_string(&mut stderr);
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
    (status.and_then(|s| s.code()), stderr, started.elapsed())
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

/// The project venv's Python with `core3d_operator` and `zenoh` importable; the test fails
/// (never skips) when `scripts/setup` has not provisioned them.
/// Sends SIGINT (what Ctrl-C sends) to `child`.
pub fn interrupt(child: &Child) {
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
}

pub fn python() -> PathBuf {
    let python = std::env::var_os("CORE3D_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let ok = Command::new(&python)
        .args(["-c", "import core3d_operator, zenoh, numpy, msgpack, yaml"])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "{} cannot import core3d_operator, zenoh, numpy, msgpack and yaml: run scripts/setup",
        python.display()
    );
    python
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
