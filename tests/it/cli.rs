//! The `core3d` binary: commands, bad input of every kind, exit codes. No panic, no backtrace.

use crate::common;

use std::path::Path;
use std::process::{Command, Output};

use core3d_test_support::core3d_output as core3d;

fn text(output: &Output) -> (String, String) {
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(
        !stderr.contains("panicked") && !stderr.contains("RUST_BACKTRACE"),
        "{stderr}"
    );
    (stdout, stderr)
}

/// Runs the geometric graph on `recording` (quickly: coarse masks), returning exit code and
/// stderr.
fn run_on(recording: &Path, out: &Path, extra: &[&str]) -> (i32, String) {
    let mut args = vec![
        "run",
        "graphs/geometric.yaml",
        "-q",
        "--input",
        recording.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "masks.stride=8",
    ];
    args.extend_from_slice(extra);
    let output = core3d(&args);
    let (_, stderr) = text(&output);
    (output.status.code().unwrap_or(-1), stderr)
}

fn damaged_replica() -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("office0");
    common::copy_tree(&common::replica_sample(), &recording);
    std::fs::remove_file(recording.join("office0_mesh.ply")).unwrap();
    (dir, recording)
}

#[test]
fn help_explains_the_commands() {
    let output = core3d(&["--help"]);
    let (stdout, _) = text(&output);
    assert!(output.status.success());
    for command in ["run", "validate", "operators", "graph", "bench"] {
        assert!(stdout.contains(command), "{stdout}");
    }
    let output = core3d(&["run", "--help"]);
    let (stdout, _) = text(&output);
    assert!(stdout.contains("--input") && stdout.contains("--set") && stdout.contains("--stats"));
}

#[test]
fn operators_lists_every_kind_with_ports_and_params() {
    let output = core3d(&["operators"]);
    let (stdout, _) = text(&output);
    for kind in [
        "frame_source/replica",
        "frame_source/scannet",
        "frame_source/3dmatch",
        "mask_generator/geometric",
        "back_projector/dbscan",
        "merger/iov",
        "map_writer/files",
        "map_writer/scene",
    ] {
        assert!(stdout.contains(kind), "missing {kind}");
    }
    assert!(stdout.contains("input  segments (core3d.Segments3D)"));
    assert!(stdout.contains("gamma"));
    assert!(stdout.contains("stateful (no replicas)"));
    let filtered = core3d(&["operators", "merger"]);
    let (stdout, _) = text(&filtered);
    assert!(stdout.starts_with("merger/iov") && !stdout.contains("frame_source"));
}

#[test]
fn validate_reports_every_problem_and_exits_2() {
    let output = core3d(&["validate", "tests/graphs/broken.yaml"]);
    let (_, stderr) = text(&output);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr.contains("graph has 9 problems"), "{stderr}");
    assert!(
        stderr.contains("tests/graphs/broken.yaml:15:15: node `masks`: unknown operator"),
        "{stderr}"
    );
    let ok = core3d(&["validate", "graphs/geometric.yaml"]);
    let (stdout, _) = text(&ok);
    assert!(ok.status.success());
    assert!(stdout.contains("ok (6 nodes, 5 connections)"), "{stdout}");
}

#[test]
fn graph_prints_text_and_dot() {
    let output = core3d(&["graph", "graphs/geometric.yaml", "--dot"]);
    let (stdout, _) = text(&output);
    assert!(stdout.starts_with("digraph \"geometric\""));
    assert!(
        stdout.contains("\"masks\" -> \"segments\" [label=\"masks -> masks\\ncore3d.MaskSet\"]"),
        "{stdout}"
    );
    let output = core3d(&["graph", "graphs/geometric.yaml"]);
    let (stdout, _) = text(&output);
    assert!(
        stdout.contains("masks [mask_generator/geometric] x2"),
        "{stdout}"
    );
}

#[test]
fn missing_graph_file_is_a_clear_error() {
    let output = core3d(&["run", "graphs/nope.yaml"]);
    let (_, stderr) = text(&output);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr.contains("cannot read graph file graphs/nope.yaml"),
        "{stderr}"
    );
}

#[test]
fn set_overrides_params_and_is_checked() {
    let out = tempfile::tempdir().unwrap();
    let (code, stderr) = run_on(
        &common::replica_sample(),
        out.path(),
        &["--set", "frames.max_frames=2"],
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("done: 2 frames"), "{stderr}");
    assert!(out.path().join("map.ply").exists());
    assert!(out.path().join("objects.json").exists());
    assert!(out.path().join("map.c3d").exists());

    let (code, stderr) = run_on(
        &common::replica_sample(),
        out.path(),
        &["--set", "masks.k=abc"],
    );
    assert_eq!(code, 2);
    assert!(
        stderr.contains("node `masks`: bad value for `k`"),
        "{stderr}"
    );
    let (code, stderr) = run_on(
        &common::replica_sample(),
        out.path(),
        &["--set", "ghost.k=1"],
    );
    assert_eq!(code, 2);
    assert!(
        stderr.contains("there is no node `ghost`; nodes: frames, masks, segments, merge, write"),
        "{stderr}"
    );
    let (code, stderr) = run_on(&common::replica_sample(), out.path(), &["--set", "masks"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("expected node.param=value"), "{stderr}");
}

#[test]
fn input_needs_exactly_one_frame_source() {
    let output = core3d(&["run", "tests/graphs/cycle.yaml", "--input", "x"]);
    let (_, stderr) = text(&output);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr.contains("--input: the graph has no frame source"),
        "{stderr}"
    );
    let output = core3d(&["run", "tests/graphs/two_sources.yaml", "--input", "x"]);
    let (_, stderr) = text(&output);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr.contains("2 frame sources (`left`, `right`)"),
        "{stderr}"
    );
}

#[test]
fn missing_recording_folder() {
    let out = tempfile::tempdir().unwrap();
    let (code, stderr) = run_on(Path::new("/nonexistent/office0"), out.path(), &[]);
    assert_eq!(code, 1);
    assert!(stderr.contains("cannot build node `frames` (frame_source/replica): /nonexistent/office0: recording folder not found"), "{stderr}");
}

#[test]
fn missing_frame_file_stops_with_its_name_and_keeps_earlier_output() {
    let (dir, recording) = damaged_replica();
    std::fs::remove_file(recording.join("results/depth000002.png")).unwrap();
    let out = dir.path().join("out");
    let (code, stderr) = run_on(&recording, &out, &[]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("node `frames` (frame_source/replica) failed at frame 2"),
        "{stderr}"
    );
    // One error line for the failure, not a log line and a summary saying the same.
    assert_eq!(
        stderr.matches("depth000002.png: file not found").count(),
        1,
        "{stderr}"
    );
    // Frames 0 and 1 were merged and written before the run ended.
    let objects: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("objects.json")).unwrap()).unwrap();
    assert_eq!(objects["n_frames"], 2);
    assert!(!objects["objects"].as_array().unwrap().is_empty());

    let (code, stderr) = run_on(&recording, &out, &["--set", "frames.on_bad_frame=skip"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("skipping frame 2"), "{stderr}");
    // stderr is a pipe here: log lines carry no ANSI colour codes.
    assert!(!stderr.contains('\u{1b}'), "{stderr:?}");
    assert!(stderr.contains("done: 3 frames"), "{stderr}");
}

#[test]
fn unreadable_image() {
    let (dir, recording) = damaged_replica();
    std::fs::write(recording.join("results/frame000001.jpg"), b"not a jpeg").unwrap();
    let (code, stderr) = run_on(&recording, &dir.path().join("out"), &[]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("frame000001.jpg: cannot read image"),
        "{stderr}"
    );
}

#[test]
fn colour_and_depth_sizes_must_agree() {
    let (dir, recording) = damaged_replica();
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(10, 10, image::Luma([1000]))
        .save(recording.join("results/depth000001.png"))
        .unwrap();
    let (code, stderr) = run_on(&recording, &dir.path().join("out"), &[]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("depth000001.png: depth is 10x10 but colour"),
        "{stderr}"
    );
    assert!(stderr.contains("frame000001.jpg is 1200x680"), "{stderr}");
}

fn replace_pose(recording: &Path, line: usize, pose: &str) {
    let path = recording.join("traj.txt");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[line] = pose.to_string();
    std::fs::write(&path, lines.join("\n")).unwrap();
}

#[test]
fn non_rigid_and_nan_poses() {
    let (dir, recording) = damaged_replica();
    replace_pose(&recording, 1, "2 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1");
    let (code, stderr) = run_on(&recording, &dir.path().join("out"), &[]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("traj.txt: pose rotation is not a rotation"),
        "{stderr}"
    );
    assert!(stderr.contains("the pose is not rigid"), "{stderr}");

    replace_pose(&recording, 1, "nan 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1");
    let (code, stderr) = run_on(&recording, &dir.path().join("out"), &[]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("traj.txt: pose contains a non-finite value"),
        "{stderr}"
    );

    replace_pose(&recording, 1, "1 0 0");
    let (code, stderr) = run_on(&recording, &dir.path().join("out"), &[]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("traj.txt: line 2: a pose needs 16 numbers, found 3"),
        "{stderr}"
    );
}

#[test]
fn short_trajectory_and_bad_camera_file() {
    let (dir, recording) = damaged_replica();
    let traj = std::fs::read_to_string(recording.join("traj.txt")).unwrap();
    let three: Vec<&str> = traj.lines().take(3).collect();
    std::fs::write(recording.join("traj.txt"), three.join("\n")).unwrap();
    let (code, stderr) = run_on(&recording, &dir.path().join("out"), &[]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("traj.txt: has 3 poses, none for frame 3"),
        "{stderr}"
    );

    std::fs::write(
        recording.join("cam_params.json"),
        "{\"camera\": {\"w\": 1200}}",
    )
    .unwrap();
    let (code, stderr) = run_on(&recording, &dir.path().join("out"), &[]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("cam_params.json: malformed camera params"),
        "{stderr}"
    );
}

#[test]
fn threedmatch_frames_load_and_fuse() {
    let out = tempfile::tempdir().unwrap();
    let output = core3d(&[
        "run",
        "graphs/3dmatch.yaml",
        "-q",
        "--out",
        out.path().to_str().unwrap(),
    ]);
    let (_, stderr) = text(&output);
    assert!(output.status.success(), "{stderr}");
    assert!(stderr.contains("done: 5 frames"), "{stderr}");
    let objects: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("objects.json")).unwrap())
            .unwrap();
    assert_eq!(objects["n_frames"], 5);
    assert!(objects["objects"].as_array().unwrap().len() >= 5);
}

#[test]
fn threedmatch_missing_pose_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("7scenes");
    common::copy_tree(&common::threedmatch_sample(), &recording);
    std::fs::remove_file(recording.join("seq-01/frame-000001.pose.txt")).unwrap();
    let output = core3d(&[
        "run",
        "graphs/3dmatch.yaml",
        "-q",
        "--input",
        recording.to_str().unwrap(),
        "--out",
        dir.path().join("out").to_str().unwrap(),
    ]);
    let (_, stderr) = text(&output);
    assert_eq!(output.status.code(), Some(1));
    assert!(
        stderr.contains("frame-000001.pose.txt: file not found"),
        "{stderr}"
    );
}

/// A two-frame ScanNet export: colour 80x60 (larger than depth 40x30), frame 1 with an
/// invalid (inf) pose, as ScanNet writes for lost tracking.
fn write_scannet(root: &Path) {
    for folder in ["color", "depth", "pose", "intrinsic"] {
        std::fs::create_dir_all(root.join(folder)).unwrap();
    }
    std::fs::write(
        root.join("intrinsic/intrinsic_depth.txt"),
        "30 0 19.5 0\n0 30 14.5 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    for index in 0..2 {
        image::RgbImage::from_pixel(80, 60, image::Rgb([200, 100, 50]))
            .save(root.join(format!("color/{index}.jpg")))
            .unwrap();
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(40, 30, image::Luma([1500]))
            .save(root.join(format!("depth/{index}.png")))
            .unwrap();
    }
    std::fs::write(
        root.join("pose/0.txt"),
        "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
    )
    .unwrap();
    std::fs::write(
        root.join("pose/1.txt"),
        "-inf -inf -inf -inf\n-inf -inf -inf -inf\n-inf -inf -inf -inf\n-inf -inf -inf -inf\n",
    )
    .unwrap();
}

#[test]
fn scannet_skips_invalid_poses_and_resizes_colour() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene0000_00");
    write_scannet(&scene);
    let out = dir.path().join("out");
    let output = core3d(&[
        "run",
        "graphs/scannet.yaml",
        "-q",
        "--input",
        scene.to_str().unwrap(),
        "--set",
        "frames.stride=1",
        "--set",
        "merge.min_points=1",
        "--set",
        "masks.min_area=10",
        "--out",
        out.to_str().unwrap(),
    ]);
    let (_, stderr) = text(&output);
    assert!(output.status.success(), "{stderr}");
    assert!(stderr.contains("skipping frame 1"), "{stderr}");
    assert!(stderr.contains("non-finite"), "{stderr}");
    assert!(stderr.contains("done: 1 frames"), "{stderr}");
    let map = core3d_operators::map_writer::read_map(&out).unwrap();
    assert_eq!(map.cameras.len(), 1);
    assert_eq!((map.cameras[0].width, map.cameras[0].height), (40, 30));
}

#[test]
fn ctrl_c_stops_the_run_gracefully() {
    let child = Command::new(env!("CARGO_BIN_EXE_core3d"))
        .args(["run", "tests/graphs/endless.yaml", "-q", "--stats", "--out"])
        .arg(tempfile::tempdir().unwrap().path())
        .current_dir(common::root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    core3d_test_support::interrupt(&child);
    let output = child.wait_with_output().unwrap();
    let (stdout, stderr) = text(&output);
    assert_eq!(output.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupt: stopping at the next frame boundary"),
        "{stderr}"
    );
    assert!(stderr.contains("interrupted after"), "{stderr}");
    // Every node finished and reported.
    assert!(
        stdout.contains("sink") && stdout.contains("util/discard_frames"),
        "{stdout}"
    );
}

#[test]
fn replicas_and_stats_json_from_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let stats = dir.path().join("stats.json");
    let (code, stderr) = run_on(
        &common::replica_sample(),
        &dir.path().join("out"),
        &[
            "--replicas",
            "segments=3",
            "--set",
            "masks.replicas=2",
            "--stats-json",
            stats.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let node = |id: &str| {
        json["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["node"] == id)
            .cloned()
            .unwrap()
    };
    assert_eq!(node("segments")["replicas"], 3, "{json}");
    assert_eq!(node("masks")["replicas"], 2, "{json}");
    assert_eq!(node("merge")["replicas"], 1, "{json}");
    let frames = node("frames")["messages"].as_u64().unwrap();
    assert!(frames > 0);
    assert_eq!(node("segments")["messages"].as_u64().unwrap(), frames);
    for key in ["busy_ms", "p50_ms", "p95_ms", "in_wait_ms", "out_wait_ms"] {
        assert!(node("segments")[key].is_f64(), "{key}: {json}");
    }
    // Bad counts and stateful nodes are refused before anything runs.
    let (code, stderr) = run_on(
        &common::replica_sample(),
        &dir.path().join("out2"),
        &["--replicas", "segments=0"],
    );
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("segments.replicas"), "{stderr}");
    let (code, stderr) = run_on(
        &common::replica_sample(),
        &dir.path().join("out3"),
        &["--replicas", "merge=2"],
    );
    assert_ne!(code, 0, "{stderr}");
    assert!(stderr.contains("merge"), "{stderr}");
}

#[test]
fn merger_snapshots_leave_the_final_map_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    let (plain, with_snapshots) = (dir.path().join("plain"), dir.path().join("snapshots"));
    let (code, stderr) = run_on(&common::replica_sample(), &plain, &[]);
    assert_eq!(code, 0, "{stderr}");
    let (code, stderr) = run_on(
        &common::replica_sample(),
        &with_snapshots,
        &["--set", "merge.snapshot_every=1"],
    );
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        std::fs::read(plain.join("map.c3d")).unwrap(),
        std::fs::read(with_snapshots.join("map.c3d")).unwrap()
    );
}

#[test]
fn run_makes_the_output_folder_and_the_recording_s_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("new/out");
    let record = dir.path().join("new/rec/run.mcap");
    let (code, _, stderr) = core3d_test_support::run_core3d(&[
        "run",
        "graphs/geometric.yaml",
        "--out",
        out.to_str().unwrap(),
        "--record",
        record.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(out.join("map.ply").exists() && record.exists(), "{stderr}");
}

#[test]
fn newcomer_errors_say_each_cause_once_without_build_paths() {
    use core3d_test_support::{expect_errors, ExpectError};
    let dir = tempfile::tempdir().unwrap();
    let bad_endpoint = dir.path().join("zenoh.json5");
    std::fs::write(&bad_endpoint, r#"{listen: {endpoints: ["nonsense"]}}"#).unwrap();
    let bad_endpoint = bad_endpoint.to_str().unwrap();
    let stderrs = expect_errors(&[
        ExpectError {
            args: &[
                "run",
                "graphs/geometric.yaml",
                "--replicas",
                "masks=100000000",
            ],
            code: 2,
            says: &["100000000 replicas is more than the 256 a node may have"],
        },
        ExpectError {
            args: &["validate", "graphs/"],
            code: 2,
            says: &["graphs/", "Is a directory"],
        },
        ExpectError {
            args: &[
                "run",
                "graphs/distributed-2.yaml",
                "--machine",
                "sensor",
                "--zenoh-config",
                bad_endpoint,
            ],
            code: 1,
            says: &["bad zenoh configuration", "nonsense"],
        },
    ]);
    // Each cause once: the message of a directory given as a graph does not repeat itself.
    assert_eq!(
        stderrs[1].matches("Is a directory").count(),
        1,
        "{}",
        stderrs[1]
    );
    // No source location inside the cargo registry.
    assert!(!stderrs[2].contains(".rs:"), "{}", stderrs[2]);
}

#[test]
fn a_broken_onnxruntime_library_is_named_once() {
    let (_, stdout, stderr) = core3d_test_support::run_to_end(
        core3d_test_support::core3d(&["doctor"]).env("ORT_DYLIB_PATH", "/etc/passwd"),
    );
    let text = format!("{stdout}{stderr}");
    assert!(text.contains("/etc/passwd"), "{text}");
    assert_eq!(
        text.matches("cannot load the onnxruntime library").count(),
        1,
        "{text}"
    );
    assert_eq!(text.matches("run `scripts/setup`").count(), 1, "{text}");
}
