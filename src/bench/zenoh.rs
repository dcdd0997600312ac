//! `core3d bench zenoh`: 1200x680 RGB-D frames from a blank source on machine `a` to a
//! discarding sink on machine `b`, as two `core3d run --machine` processes over 127.0.0.1,
//! against the same graph in one process and against raw Zenoh put/subscribe of the same bytes
//! (codec + transport header) measured in the same run. Then the peak memory (VmHWM) of both
//! processes, with the consumer running freely, with a slow consumer (the sink sleeps
//! `SLOW_MS` per frame) and with it stopped (SIGSTOP) for 3 s mid-stream: the credit window
//! must keep both bounded, and the bench fails when it does not.

use super::{blank_frame, machine, HEIGHT, WIDTH};
use crate::graph::{validate, GraphSpec, NodeSpec};
use crate::runtime::{run, RunOptions};
use anyhow::{bail, Context, Result};
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const WINDOW: u64 = 4;
const MB: f64 = 1024.0 * 1024.0;
/// The slow consumer's sleep per frame.
const SLOW_MS: u64 = 10;

fn free_endpoint() -> Result<String> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    Ok(format!("tcp/127.0.0.1:{port}"))
}

/// The two-machine bench graph; the sink sleeps `delay_ms` per frame.
fn graph_yaml(frames: u64, delay_ms: u64) -> String {
    format!(
        "name: bench-zenoh\nchannel_capacity: {WINDOW}\nmachines: [a, b]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n    params: {{count: {frames}, width: {WIDTH}, height: {HEIGHT}}}\n  - id: drop\n    operator: util/discard_frames\n    machine: b\n    inputs: {{frames: frames/frames}}\n    params: {{delay_ms: {delay_ms}}}\n"
    )
}

/// Peak resident memory of a running process, from /proc (0 where unavailable).
fn peak_rss(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|line| line.strip_prefix("VmHWM:"))
        .and_then(|rest| {
            rest.trim()
                .trim_end_matches("kB")
                .trim()
                .parse::<u64>()
                .ok()
        })
        .map_or(0, |kb| kb * 1024)
}

fn signal(pid: u32, name: &str) -> Result<()> {
    let status = Command::new("kill")
        .args([name, &pid.to_string()])
        .status()
        .context("running kill")?;
    if !status.success() {
        bail!("kill {name} {pid} failed");
    }
    Ok(())
}

struct PairRun {
    frames_per_s: f64,
    peak_sender: u64,
    peak_receiver: u64,
}

fn spawn_side(
    exe: &Path,
    graph: &Path,
    machine: &str,
    flag: &str,
    endpoint: &str,
    out: &Path,
) -> Result<Child> {
    Command::new(exe)
        .arg("run")
        .arg(graph)
        .args([
            "-q",
            "--machine",
            machine,
            flag,
            endpoint,
            "--peer-timeout",
            "30",
            "--out",
        ])
        .arg(out)
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", exe.display()))
}

fn stderr_of(child: &mut Child) -> String {
    use std::io::Read;
    let mut text = String::new();
    if let Some(mut pipe) = child.stderr.take() {
        let _ = pipe.read_to_string(&mut text);
    }
    text
}

/// "done: N frames in X s" of a finished run, as frames per second.
fn reported_rate(stderr: &str) -> Option<f64> {
    let line = stderr.lines().find(|l| l.starts_with("done: "))?;
    let mut words = line.split_whitespace();
    let frames: f64 = words.nth(1)?.parse().ok()?;
    let seconds: f64 = words.nth(2)?.parse().ok()?;
    (seconds > 0.0).then(|| frames / seconds)
}

/// Runs the two-process graph; with `stall`, the consumer is stopped for that long after 1 s.
fn two_processes(exe: &Path, dir: &Path, graph: &Path, stall: Option<Duration>) -> Result<PairRun> {
    let endpoint = free_endpoint()?;
    let mut receiver = spawn_side(exe, graph, "b", "--listen", &endpoint, &dir.join("b"))?;
    let mut sender = spawn_side(exe, graph, "a", "--connect", &endpoint, &dir.join("a"))?;
    let (receiver_pid, sender_pid) = (receiver.id(), sender.id());
    let started = Instant::now();
    let (mut peak_sender, mut peak_receiver) = (0, 0);
    let mut stopped_at: Option<Instant> = None;
    let mut resumed = stall.is_none();
    let (mut sender_done, mut receiver_done) = (None, None);
    while sender_done.is_none() || receiver_done.is_none() {
        if sender_done.is_none() {
            peak_sender = peak_sender.max(peak_rss(sender_pid));
            sender_done = sender.try_wait()?;
        }
        if receiver_done.is_none() {
            peak_receiver = peak_receiver.max(peak_rss(receiver_pid));
            receiver_done = receiver.try_wait()?;
        }
        if let Some(stall) = stall {
            // Only a receiver still running is stopped (its pid may be reused once it exited).
            if stopped_at.is_none()
                && receiver_done.is_none()
                && started.elapsed() > Duration::from_secs(1)
            {
                signal(receiver_pid, "-STOP")?;
                stopped_at = Some(Instant::now());
            }
            if !resumed && stopped_at.is_some_and(|at| at.elapsed() > stall) {
                signal(receiver_pid, "-CONT")?;
                resumed = true;
            }
        }
        if started.elapsed() > Duration::from_secs(300) {
            let _ = sender.kill();
            let _ = receiver.kill();
            bail!("the two-process run took over 300 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let (sender_err, receiver_err) = (stderr_of(&mut sender), stderr_of(&mut receiver));
    if stall.is_some() && stopped_at.is_none() {
        bail!("the receiver finished within 1 s, before it could be stopped: run more --frames");
    }
    if !sender_done.is_some_and(|s| s.success()) || !receiver_done.is_some_and(|s| s.success()) {
        bail!("the two-process run failed:\nsender: {sender_err}\nreceiver: {receiver_err}");
    }
    let frames_per_s = reported_rate(&receiver_err)
        .with_context(|| format!("no `done:` line from the receiver: {receiver_err}"))?;
    Ok(PairRun {
        frames_per_s,
        peak_sender,
        peak_receiver,
    })
}

fn one_process(frames: u64) -> Result<f64> {
    let spec = GraphSpec::new("bench-zenoh-local")
        .node(
            NodeSpec::new("frames", "frame_source/blank")
                .param("count", frames)
                .param("width", WIDTH)
                .param("height", HEIGHT),
        )
        .node(NodeSpec::new("drop", "util/discard_frames").input("frames", "frames/frames"));
    let graph = validate(&spec, &crate::builtin::registry())?;
    let options = RunOptions {
        channel_capacity: Some(WINDOW as usize),
        ..RunOptions::default()
    };
    let report = run(&graph, &options)?;
    Ok(report.frames as f64 / report.elapsed.as_secs_f64())
}

fn scratch_dir() -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("core3d-bench-zenoh-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

pub fn run_bench(frames: u64) -> Result<String> {
    let frames = frames.clamp(20, 1000);
    let exe = std::env::current_exe().context("finding the core3d binary")?;
    let dir = scratch_dir()?;
    let graph = dir.join("bench-zenoh.yaml");
    std::fs::write(&graph, graph_yaml(frames, 0))?;
    let slow_graph = dir.join("bench-zenoh-slow.yaml");
    std::fs::write(&slow_graph, graph_yaml(frames, SLOW_MS))?;
    let payload =
        core3d_transport::wire::encode_data(0, 0, &core3d_api::codec::encode(&blank_frame())?);
    let result = (|| -> Result<String> {
        let pair = two_processes(&exe, &dir, &graph, None)?;
        let local = one_process(frames)?;
        let raw_time = core3d_transport::raw::put_subscribe(&free_endpoint()?, &payload, frames)?;
        let raw = frames as f64 / raw_time.as_secs_f64();
        let slow = two_processes(&exe, &dir, &slow_graph, None)?;
        let stalled = two_processes(&exe, &dir, &graph, Some(Duration::from_secs(3)))?;

        let size = payload.len() as f64 / MB;
        let mut text = String::new();
        let _ = writeln!(
            text,
            "zenoh: {WIDTH}x{HEIGHT} RGB-D frames, {frames} frames of {size:.1} MiB encoded, 127.0.0.1 ({})",
            machine()
        );
        let _ = writeln!(
            text,
            "  two core3d processes over Zenoh    {:>8.1} frames/s  {:>7.0} MiB/s",
            pair.frames_per_s,
            pair.frames_per_s * size
        );
        let _ = writeln!(
            text,
            "  the same graph in one process      {local:>8.1} frames/s  (Arc hand-off, no encoding)"
        );
        let _ = writeln!(
            text,
            "  baseline: raw Zenoh put/subscribe  {raw:>8.1} frames/s  {:>7.0} MiB/s (same bytes, two sessions)",
            raw * size
        );
        let ratio = pair.frames_per_s / raw;
        let _ = writeln!(
            text,
            "  two processes / raw Zenoh = {ratio:.2} (target >= 0.50: {})",
            super::met(ratio >= 0.5)
        );
        let _ = writeln!(
            text,
            "  peak memory (VmHWM), free consumer:       sender {:>6.0} MiB, receiver {:>6.0} MiB",
            pair.peak_sender as f64 / MB,
            pair.peak_receiver as f64 / MB
        );
        let _ = writeln!(
            text,
            "  peak memory, slow consumer ({SLOW_MS} ms/frame, {:.1} frames/s): sender {:>6.0} MiB, receiver {:>6.0} MiB",
            slow.frames_per_s,
            slow.peak_sender as f64 / MB,
            slow.peak_receiver as f64 / MB
        );
        let _ = writeln!(
            text,
            "  peak memory, consumer stopped 3 s (STOP): sender {:>6.0} MiB, receiver {:>6.0} MiB",
            stalled.peak_sender as f64 / MB,
            stalled.peak_receiver as f64 / MB
        );
        let allowance = allowance_bytes(size);
        let bounded = within(&slow, &pair, allowance) && within(&stalled, &pair, allowance);
        let _ = writeln!(
            text,
            "  bounded (a slow or stopped consumer adds <= window {WINDOW} + 2 messages + 32 MiB): {}; buffering the whole stream would take {:.0} MiB",
            if bounded { "yes" } else { "NO" },
            frames as f64 * size
        );
        if !bounded {
            bail!("{text}memory was not bounded by the credit window");
        }
        Ok(text)
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// What a slow or stopped consumer may add to either side's peak: the credit window plus
/// the queue slack (2 messages) of `size_mib` messages, and 32 MiB.
fn allowance_bytes(size_mib: f64) -> f64 {
    ((WINDOW + 2) as f64 * size_mib + 32.0) * MB
}

/// Whether both sides of `run` peaked within `allowance` bytes of the free-running `base`.
fn within(run: &PairRun, base: &PairRun, allowance: f64) -> bool {
    run.peak_sender as f64 <= base.peak_sender as f64 + allowance
        && run.peak_receiver as f64 <= base.peak_receiver as f64 + allowance
}

#[cfg(test)]
mod tests {
    use super::*;

    fn peaks(sender_mib: f64, receiver_mib: f64) -> PairRun {
        PairRun {
            frames_per_s: 1.0,
            peak_sender: (sender_mib * MB) as u64,
            peak_receiver: (receiver_mib * MB) as u64,
        }
    }

    #[test]
    fn the_memory_allowance_is_the_window_plus_slack() {
        // A 4 MiB message: (4 + 2) * 4 + 32 = 56 MiB.
        assert_eq!(allowance_bytes(4.0), 56.0 * MB);
        let base = peaks(100.0, 80.0);
        assert!(within(&peaks(156.0, 136.0), &base, allowance_bytes(4.0)));
        assert!(!within(&peaks(157.0, 80.0), &base, allowance_bytes(4.0)));
        assert!(!within(&peaks(100.0, 137.0), &base, allowance_bytes(4.0)));
    }

    #[test]
    fn the_done_line_gives_frames_per_second() {
        let stderr = "warning\ndone: 300 frames in 2.50 s; outputs in out\n";
        assert_eq!(reported_rate(stderr), Some(120.0));
        assert_eq!(reported_rate("done: 3 frames in 0.00 s; x"), None);
        assert_eq!(reported_rate("nothing"), None);
    }

    #[test]
    fn the_bench_graph_is_a_valid_placed_graph() {
        for delay_ms in [0, SLOW_MS] {
            let yaml = graph_yaml(10, delay_ms);
            let spec = crate::graph::parse_graph(&yaml, Path::new("bench.yaml")).unwrap();
            let graph = validate(&spec, &crate::builtin::registry()).unwrap();
            assert_eq!(crate::distributed::machines(&graph), ["a", "b"]);
        }
    }
}
