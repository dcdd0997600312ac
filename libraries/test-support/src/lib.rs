//! What core3d's tests share (a dev-dependency only): the repository root, the `core3d` binary
//! run as a process, the project venv's Python, free loopback ports, Ctrl-C, and table-driven
//! checks of failing commands. Every helper fails the test, never skips it, when what it needs
//! is missing.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap_or_else(|_| Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."))
}

/// The `core3d` binary of this build: `$CORE3D_BIN`, else `core3d` in the target folder of
/// the running test (cargo builds a package's binary before its integration tests).
pub fn core3d_binary() -> PathBuf {
    if let Some(path) = std::env::var_os("CORE3D_BIN") {
        return PathBuf::from(path);
    }
    let exe = std::env::current_exe().expect("the test binary's path");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("the test binary lies in target/<profile>/deps");
    let binary = profile_dir.join(format!("core3d{}", std::env::consts::EXE_SUFFIX));
    assert!(
        binary.exists(),
        "{} is missing: build it (`cargo build -p core3d`) or set CORE3D_BIN",
        binary.display()
    );
    binary
}

/// `core3d ARGS` in the repository root, stdout discarded, stderr piped, no `RUST_LOG`.
pub fn core3d(args: &[&str]) -> Command {
    let mut command = Command::new(core3d_binary());
    command
        .args(args)
        .current_dir(root())
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

/// `core3d ARGS` run to its end with stdout and stderr captured.
pub fn core3d_output(args: &[&str]) -> std::process::Output {
    core3d(args)
        .stdout(Stdio::piped())
        .output()
        .expect("core3d starts")
}

/// Runs `core3d ARGS` to its end: exit code (-1 when killed by a signal), stdout, stderr.
/// Fails the test if the binary panicked.
pub fn run_core3d(args: &[&str]) -> (i32, String, String) {
    run_to_end(&mut core3d(args))
}

/// Runs `command` (a [`core3d`] with more settings, say) to its end, capturing its output:
/// exit code (-1 when killed by a signal), stdout, stderr. Fails the test on a panic.
pub fn run_to_end(command: &mut Command) -> (i32, String, String) {
    let output = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
        .expect("the command starts");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (output.status.code().unwrap_or(-1), stdout, stderr)
}

/// One failing command and what it must say: its exit code and texts its stderr must hold.
pub struct ExpectError<'a> {
    pub args: &'a [&'a str],
    pub code: i32,
    pub says: &'a [&'a str],
}

/// Runs every case; fails naming the first whose exit code or stderr is not as expected.
/// No case may print a backtrace or a build path. Returns each case's stderr, in order, for
/// checks of its own.
pub fn expect_errors(cases: &[ExpectError<'_>]) -> Vec<String> {
    let mut stderrs = Vec::with_capacity(cases.len());
    for case in cases {
        let (code, _, stderr) = run_core3d(case.args);
        assert_eq!(code, case.code, "core3d {:?}: {stderr}", case.args);
        for text in case.says {
            assert!(
                stderr.contains(text),
                "core3d {:?} does not say {text:?}: {stderr}",
                case.args
            );
        }
        assert!(
            !stderr.contains("stack backtrace") && !stderr.contains(".cargo/registry"),
            "core3d {:?}: {stderr}",
            case.args
        );
        stderrs.push(stderr);
    }
    stderrs
}

/// Waits for `child` at most `limit`; kills it on overrun. Exit code (None: killed), stderr
/// and how long it took. Fails the test if the process panicked.
pub fn finish(mut child: Child, limit: Duration) -> (Option<i32>, String, Duration) {
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("the child's status") {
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

/// A TCP port on 127.0.0.1 that nothing listened on a moment ago (Zenoh cannot report the
/// port of a `:0` listener without its `unstable` feature).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|listener| listener.local_addr())
        .expect("a free loopback port")
        .port()
}

/// Sends SIGINT (what Ctrl-C sends) to `child`.
pub fn interrupt(child: &Child) {
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(sent.success(), "kill -INT {} failed", child.id());
}

/// The project venv's Python (`$CORE3D_PYTHON`, else `.venv/bin/python`), checked to import
/// `modules`; the test fails, telling the user to run `scripts/setup`, when it cannot.
pub fn python(modules: &[&str]) -> PathBuf {
    let python = std::env::var_os("CORE3D_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".venv/bin/python"));
    let import = format!("import {}", modules.join(", "));
    let ok = Command::new(&python)
        .args(["-c", &import])
        .output()
        .is_ok_and(|o| o.status.success());
    assert!(
        ok,
        "{} cannot `{import}`: run scripts/setup",
        python.display()
    );
    python
}

/// This test binary again, set to run only its ignored test `name`: the other process of a
/// two-process test.
pub fn rerun_ignored_test(name: &str) -> Command {
    let mut command = Command::new(std::env::current_exe().expect("the test binary's path"));
    command.args([name, "--exact", "--ignored", "--nocapture"]);
    command
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_root_holds_the_workspace_manifest() {
        assert!(root().join("Cargo.toml").exists());
        assert!(root().join("graphs").is_dir());
    }

    #[test]
    fn a_free_port_can_be_bound() {
        let port = free_port();
        assert!(std::net::TcpListener::bind(("127.0.0.1", port)).is_ok());
    }
}
