//! What the commands write to the terminal: one updating progress line on a TTY and nothing
//! when piped, and a quiet end when stdout's reader goes away (`| head -1`).

use crate::common::root;
use std::process::{Command, Stdio};

/// Runs core3d with `args` under a pseudo-terminal (util-linux `script`), returning what the
/// terminal showed (stdout and stderr together).
fn on_a_terminal(args: &[&str]) -> String {
    let mut line = String::from(env!("CARGO_BIN_EXE_core3d"));
    for arg in args {
        line.push_str(" '");
        line.push_str(arg);
        line.push('\'');
    }
    let output = Command::new("script")
        .args(["-qec", &line, "/dev/null"])
        .current_dir(root())
        .stdin(Stdio::null())
        .output()
        .expect("`script` (util-linux, Debian package bsdutils) runs the pseudo-terminal tests");
    assert!(output.status.success(), "{output:?}");
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// Runs core3d with stdout and stderr piped: (exit code, stderr).
fn piped(args: &[&str]) -> (Option<i32>, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_core3d"))
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// The part of `shown` before the first line that starts with `summary`.
fn before<'a>(shown: &'a str, summary: &str) -> &'a str {
    let end = shown
        .find(summary)
        .unwrap_or_else(|| panic!("no `{summary}` in {shown:?}"));
    &shown[..end]
}

#[test]
fn synth_shows_one_updating_line_on_a_terminal_and_nothing_when_piped() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tty");
    let args = ["synth", "--frames", "4", "--width", "32", "--height", "24"];
    let shown = on_a_terminal(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    let progress = before(&shown, "synth0000_00:");
    // Every update redraws the same line (carriage return, no newline); the line ends once.
    for done in 1..=4 {
        assert!(
            progress.contains(&format!("\rrendered {done}/4 frames")),
            "{progress:?}"
        );
    }
    assert_eq!(progress.matches('\n').count(), 1, "{progress:?}");
    assert!(
        progress.trim_end().ends_with("rendered 4/4 frames"),
        "{progress:?}"
    );

    let out = dir.path().join("pipe");
    let (code, stderr) = piped(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    assert_eq!(code, Some(0), "{stderr}");
    assert!(!stderr.contains("rendered"), "{stderr}");
    assert!(
        !stderr.contains('\r') && !stderr.contains('\u{1b}'),
        "{stderr:?}"
    );
    assert_eq!(stderr.lines().count(), 1, "only the summary: {stderr}");
}

#[test]
fn run_shows_one_updating_line_on_a_terminal_and_nothing_when_piped() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("synth");
    let (code, stderr) = piped(&[
        "synth",
        "--frames",
        "6",
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        recording.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let run = |out: &str| {
        vec![
            "run".to_string(),
            "graphs/synthetic-oracle.yaml".to_string(),
            "--input".to_string(),
            recording.to_str().unwrap().to_string(),
            "--out".to_string(),
            dir.path().join(out).to_str().unwrap().to_string(),
        ]
    };
    let tty_args = run("tty");
    let shown = on_a_terminal(&tty_args.iter().map(String::as_str).collect::<Vec<_>>());
    let progress = before(&shown, "done: 6 frames");
    // The bar redraws in place and ends on the total, on one line.
    assert!(progress.contains("\rframes ["), "{progress:?}");
    assert!(progress.contains("] 6/6 "), "{progress:?}");
    assert_eq!(progress.matches('\n').count(), 1, "{progress:?}");

    let pipe_args = run("pipe");
    let (code, stderr) = piped(&pipe_args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(code, Some(0), "{stderr}");
    assert!(!stderr.contains("frames ["), "{stderr}");
    assert!(
        !stderr.contains('\r') && !stderr.contains('\u{1b}'),
        "{stderr:?}"
    );
    assert!(stderr.starts_with("done: 6 frames"), "{stderr}");
}

#[test]
fn a_reader_that_goes_away_ends_the_command_quietly() {
    // `core3d eval sr3d ... | head -1`: the reader closes before the report is printed.
    let mut child = Command::new(env!("CARGO_BIN_EXE_core3d"))
        .args([
            "eval",
            "sr3d",
            "--queries",
            "tests/data/sr3d-plus/queries",
            "--scenes",
            "tests/data/sr3d-plus/scenes",
            "--oracle",
        ])
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "{stderr}");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("internal error"),
        "{stderr}"
    );
    assert!(!stderr.contains("Broken pipe"), "{stderr}");

    // The same through a real pipe into `head -1`, as a user types it.
    let binary = env!("CARGO_BIN_EXE_core3d");
    let output = Command::new("bash")
        .args([
            "-c",
            &format!("set -o pipefail; '{binary}' operators | head -1"),
        ])
        .current_dir(root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert_eq!(String::from_utf8_lossy(&output.stdout).lines().count(), 1);
    assert!(stderr.is_empty(), "{stderr}");
}
