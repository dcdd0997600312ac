//! Ctrl-C stops a run at the next frame boundary: the sources stop, queued frames are dropped
//! unprocessed, and what the merger had is still written as a readable map.

use crate::common::{root, run_core3d};
use core3d_test_support::{finish, free_port, interrupt};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn ctrl_c_writes_the_map_within_a_second_or_so() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("synth");
    let (code, _, stderr) = run_core3d(&[
        "synth",
        "--frames",
        "300",
        "--width",
        "160",
        "--height",
        "120",
        "--out",
        recording.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let out = dir.path().join("out");
    let stats = dir.path().join("stats.json");
    let child = Command::new(env!("CARGO_BIN_EXE_core3d"))
        .args(["run", "graphs/synthetic-oracle.yaml", "-q", "--input"])
        .arg(&recording)
        .arg("--out")
        .arg(&out)
        .arg("--stats-json")
        .arg(&stats)
        .current_dir(root())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(3000));
    let interrupted = Instant::now();
    interrupt(&child);
    let output = child.wait_with_output().unwrap();
    let took = interrupted.elapsed();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupt: stopping at the next frame boundary"),
        "{stderr}"
    );
    // Draining the ~30 frames queued in the pipeline took several seconds; stopping at the
    // frame boundary takes one frame of the slowest stage plus writing the map.
    // hang bound: Ctrl-C stops at the frame boundary rather than draining the queues.
    assert!(took < Duration::from_millis(1500), "exit took {took:?}");

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let node = |id: &str| {
        json["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["node"] == id)
            .unwrap_or_else(|| panic!("no node {id} in {json}"))
            .clone()
    };
    let frames = node("frames")["messages"].as_u64().unwrap();
    assert!(frames > 0 && frames < 300, "interrupted mid-run: {frames}");
    // The merger took fewer segment messages than the sources produced frames: the rest was
    // dropped in the queues, not processed.
    let merged = node("merge")["messages"].as_u64().unwrap();
    let dropped: u64 = json["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n["dropped"].as_u64().unwrap())
        .sum();
    assert!(merged < frames, "merged {merged} of {frames}");
    assert!(dropped > 0, "{json}");
    assert!(
        stderr.contains(&format!(
            "interrupted after {frames} frames ({dropped} queued"
        )),
        "{stderr}"
    );
    // The merger's map of what it had merged, written and readable.
    let map = core3d_operators::map_writer::read_map(&out).unwrap();
    assert!(!map.objects.is_empty());
    assert_eq!(node("write")["messages"].as_u64(), Some(1));
    assert!(out.join("scene.ply").exists());
}

/// Ctrl-C on the producing machine of a distributed run: it stops at the frame boundary and
/// ends its stream, and the consuming machine finishes normally with what it received.
#[test]
fn ctrl_c_on_the_producer_ends_a_distributed_run_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let graph = dir.path().join("endless.yaml");
    std::fs::write(
        &graph,
        "name: endless-interrupt\nmachines: [a, b]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n    params: {count: 100000000, width: 64, height: 48}\n  - id: drop\n    operator: util/discard_frames\n    machine: b\n    inputs: {frames: frames/frames}\n",
    )
    .unwrap();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let start = |machine: &str, flag: &str| {
        Command::new(env!("CARGO_BIN_EXE_core3d"))
            .args(["run", graph.to_str().unwrap(), "-q", "--machine", machine])
            .args([flag, &endpoint, "--out"])
            .arg(dir.path().join(machine))
            .current_dir(root())
            .env_remove("RUST_LOG")
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let producer = start("a", "--listen");
    let consumer = start("b", "--connect");
    std::thread::sleep(Duration::from_secs(3));
    interrupt(&producer);
    let (producer_code, producer_err, _) = finish(producer, Duration::from_secs(10));
    let (consumer_code, consumer_err, _) = finish(consumer, Duration::from_secs(10));
    assert_eq!(producer_code, Some(130), "{producer_err}");
    assert!(producer_err.contains("interrupted after"), "{producer_err}");
    assert_eq!(consumer_code, Some(0), "{consumer_err}");
    assert!(consumer_err.contains("done: "), "{consumer_err}");
}
