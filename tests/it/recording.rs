//! MCAP recording and replay: `--record` then replay gives the same map bytes; the file reads
//! with the official Python `mcap` reader and its Foxglove channels decode with the published
//! schemas; recordings written by independent writers (ROS 2 CDR through `mcap-ros2-support`,
//! the Foxglove SDK) give `frame_source/replica`'s map; bad recordings give clear errors.

use crate::common::{copy_tree, replica_sample, root, run_core3d};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The project venv's Python (from `scripts/setup`), or a failure saying how to get it.
fn python() -> PathBuf {
    core3d_test_support::python(&["mcap", "mcap_ros2", "foxglove", "foxglove_schemas_protobuf"])
}

fn run_python(args: &[&str]) -> String {
    let output = Command::new(python())
        .args(args)
        .current_dir(root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "python {args:?}: {stderr}");
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// Writes a camera recording of the bundled Replica frames with an independent writer.
fn write_recording(kind: &str, out: &Path, options: &[&str]) {
    let script = root().join("tests/recording/write_recordings.py");
    let replica = replica_sample();
    let mut args = vec![
        script.to_str().unwrap(),
        kind,
        replica.to_str().unwrap(),
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(options);
    run_python(&args);
}

/// A quiet run of `graph` (a path from the repository root) into `out`, reading `input` if
/// given, with `extra` arguments: `core3d run GRAPH -q [--input INPUT] --out OUT EXTRA...`.
fn quiet_run(graph: &Path, input: Option<&Path>, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args = vec!["run".to_string(), graph.display().to_string(), "-q".into()];
    if let Some(input) = input {
        args.extend(["--input".to_string(), input.display().to_string()]);
    }
    args.extend(["--out".to_string(), out.display().to_string()]);
    args.extend(extra.iter().map(|arg| arg.to_string()));
    args
}

fn strings(options: &[String]) -> Vec<&str> {
    options.iter().map(String::as_str).collect()
}

fn run_ok(args: &[&str]) -> String {
    let (code, _, stderr) = run_core3d(args);
    assert_eq!(code, 0, "core3d {args:?}: {stderr}");
    stderr
}

/// One recorded run of the geometric graph, shared by the tests (it costs seconds).
struct Recorded {
    dir: tempfile::TempDir,
}

impl Recorded {
    fn mcap(&self) -> PathBuf {
        self.dir.path().join("run.mcap")
    }
    fn out(&self) -> PathBuf {
        self.dir.path().join("out")
    }
}

fn recorded() -> &'static Recorded {
    static RECORDED: OnceLock<Recorded> = OnceLock::new();
    RECORDED.get_or_init(|| {
        let recorded = Recorded {
            dir: tempfile::tempdir().unwrap(),
        };
        let mcap = recorded.mcap();
        let args = quiet_run(
            Path::new("graphs/geometric.yaml"),
            None,
            &recorded.out(),
            &["--record", mcap.to_str().unwrap(), "--snapshot-every", "2"],
        );
        run_ok(&strings(&args));
        recorded
    })
}

const MAP_FILES: [&str; 3] = ["map.c3d", "map.ply", "objects.json"];

fn assert_same_files(a: &Path, b: &Path, names: &[&str]) {
    for name in names {
        let left = std::fs::read(a.join(name)).unwrap();
        let right = std::fs::read(b.join(name)).unwrap();
        assert!(
            left == right,
            "{name} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

/// A graph whose first node is `source` (YAML lines) feeding `input_port` of the rest of the
/// geometric pipeline from `first_consumer` on.
fn write_graph(dir: &Path, name: &str, source: &str, consumer_input: &str) -> PathBuf {
    let mut text = format!("name: {name}\nnodes:\n{source}");
    let stages = [
        (
            "masks",
            "mask_generator/geometric",
            "frames",
            "frames/frames",
        ),
        ("segments", "back_projector/dbscan", "masks", "masks/masks"),
        ("merge", "merger/iov", "segments", "segments/segments"),
        ("write", "map_writer/files", "map", "merge/map"),
    ];
    let start = stages
        .iter()
        .position(|(_, _, port, _)| *port == consumer_input)
        .unwrap();
    for (index, (id, kind, port, from)) in stages.iter().enumerate().skip(start) {
        let from = if index == start {
            "replay/messages"
        } else {
            from
        };
        text.push_str(&format!(
            "  - id: {id}\n    operator: {kind}\n    inputs:\n      {port}: {from}\n"
        ));
    }
    let path = dir.join(format!("{name}.yaml"));
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn record_then_replay_gives_a_byte_identical_map() {
    let recorded = recorded();
    let dir = tempfile::tempdir().unwrap();
    let mcap = recorded.mcap();
    // The recorded frames stand in for the Replica source.
    let frames = dir.path().join("frames.yaml");
    let text = std::fs::read_to_string(root().join("graphs/geometric.yaml"))
        .unwrap()
        .replace("frame_source/replica", "frame_source/mcap")
        .replace("examples/data/replica-office0-4f", mcap.to_str().unwrap());
    std::fs::write(&frames, text).unwrap();
    let out_frames = dir.path().join("from-frames");
    run_ok(&strings(&quiet_run(&frames, None, &out_frames, &[])));
    assert_same_files(&recorded.out(), &out_frames, &MAP_FILES);

    // The recorded masks stand in for the mask generator: the later stages alone re-run.
    let source = format!(
        "  - id: replay\n    operator: replay/masks\n    params:\n      path: {}\n      topic: /masks/masks\n",
        mcap.display()
    );
    let graph = write_graph(dir.path(), "from-masks", &source, "masks");
    let out_masks = dir.path().join("from-masks");
    run_ok(&strings(&quiet_run(&graph, None, &out_masks, &[])));
    assert_same_files(&recorded.out(), &out_masks, &MAP_FILES);
}

#[test]
fn mcap_info_lists_channels_schemas_and_counts() {
    let mcap = recorded().mcap();
    let (code, stdout, stderr) = run_core3d(&["mcap", "info", mcap.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let info: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(info["complete"], true);
    let count = |topic: &str| {
        info["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == topic)
            .map(|c| {
                (
                    c["schema"].as_str().unwrap().to_string(),
                    c["messages"].as_u64().unwrap(),
                )
            })
    };
    assert_eq!(count("/frames/frames"), Some(("core3d.Frame".into(), 4)));
    assert_eq!(count("/masks/masks"), Some(("core3d.MaskSet".into(), 4)));
    assert_eq!(
        count("/segments/segments"),
        Some(("core3d.Segments3D".into(), 4))
    );
    assert_eq!(count("/merge/map"), Some(("core3d.ObjectMap".into(), 1)));
    // Log time is the frame's timestamp: 4 frames at 30 fps.
    assert_eq!(info["start_ns"], 0);
    assert_eq!(info["end_ns"], 100_000_000);
}

#[test]
fn the_python_mcap_reader_reads_a_recording_and_its_foxglove_channels_decode() {
    let mcap = recorded().mcap();
    let script = root().join("tests/recording/read_recording.py");
    let report: Value = serde_json::from_str(&run_python(&[
        script.to_str().unwrap(),
        mcap.to_str().unwrap(),
    ]))
    .unwrap();
    let topics = &report["topics"];
    let expect = [
        ("/frames/frames", "core3d.Frame", "msgpack", 4),
        ("/masks/masks", "core3d.MaskSet", "msgpack", 4),
        ("/segments/segments", "core3d.Segments3D", "msgpack", 4),
        ("/merge/map", "core3d.ObjectMap", "msgpack", 1),
        // The merger's snapshots after frames 2 and 4.
        ("/merge/snapshots", "core3d.ObjectMap", "msgpack", 2),
        ("/frames/frames/image", "foxglove.RawImage", "protobuf", 4),
        ("/frames/frames/depth", "foxglove.RawImage", "protobuf", 4),
        (
            "/frames/frames/pose",
            "foxglove.FrameTransform",
            "protobuf",
            4,
        ),
        (
            "/frames/frames/calibration",
            "foxglove.CameraCalibration",
            "protobuf",
            4,
        ),
        ("/masks/masks/overlay", "foxglove.RawImage", "protobuf", 4),
        // The snapshots and the final map draw into the same channels: the map grows.
        ("/merge/map/points", "foxglove.PointCloud", "protobuf", 3),
        ("/merge/map/objects", "foxglove.SceneUpdate", "protobuf", 3),
    ];
    for (topic, schema, encoding, count) in expect {
        let entry = &topics[topic];
        assert_eq!(entry["schema"], schema, "{topic}: {entry}");
        assert_eq!(entry["message_encoding"], encoding, "{topic}");
        assert_eq!(entry["count"], count, "{topic}");
    }
    assert_eq!(topics.as_object().unwrap().len(), expect.len());
    // Chunked, every chunk compressed.
    assert!(
        report["chunks"].as_u64().unwrap() > 1,
        "{}",
        report["chunks"]
    );
    assert_eq!(report["chunk_compressions"], serde_json::json!(["zstd"]));
    // Each core3d message is the full codec envelope.
    let prefix = topics["/frames/frames"]["first"]["envelope_prefix"]
        .as_str()
        .unwrap();
    assert!(prefix.contains(&hex("core3d.Frame")), "{prefix}");
    // The Foxglove messages hold what the frames and the map hold, the images at half the
    // camera's resolution.
    for (topic, encoding, bytes_per_pixel) in [
        ("/frames/frames/image", "rgb8", 3),
        ("/frames/frames/depth", "16UC1", 2),
        ("/masks/masks/overlay", "rgb8", 3),
    ] {
        let image = &topics[topic]["first"];
        let size = (image["width"].as_u64(), image["height"].as_u64());
        assert_eq!(size, (Some(600), Some(340)), "{topic}");
        assert_eq!(image["encoding"], encoding, "{topic}");
        assert_eq!(image["bytes"], 600 * 340 * bytes_per_pixel, "{topic}");
    }
    let k = &topics["/frames/frames/calibration"]["first"]["K"];
    // The bundled camera's fx 600 and cx 599.5, halved with the image.
    assert_eq!(k[0], 300.0);
    assert_eq!(k[2], 299.75);
    let pose = &topics["/frames/frames/pose"]["first"];
    assert_eq!(
        (pose["parent"].as_str(), pose["child"].as_str()),
        (Some("world"), Some("camera"))
    );
    // traj.txt line 1, translation column.
    let translation = pose["translation"].as_array().unwrap();
    assert!((translation[0].as_f64().unwrap() + 0.356_915_921_456_454_2).abs() < 1e-12);
    let map = core3d_operators::map_writer::read_map(&recorded().out()).unwrap();
    let points: usize = map.objects.iter().map(|o| o.point_count()).sum();
    let cloud = &topics["/merge/map/points"]["last"];
    assert_eq!(cloud["points"].as_u64(), Some(points as u64));
    assert_eq!(cloud["frame_id"], "world");
    let scene = &topics["/merge/map/objects"]["last"];
    assert_eq!(scene["entities"].as_u64(), Some(map.objects.len() as u64));
    // The snapshot after frame 2 holds fewer points than the final map.
    let first = topics["/merge/map/points"]["first"]["points"]
        .as_u64()
        .unwrap();
    assert!(first < points as u64, "{first} vs {points}");
    // Log times are the frames' timestamps: the snapshots at frames 2 and 4 (index / 30 fps).
    let times = &topics["/merge/snapshots"]["log_times"];
    let expected: Vec<u64> = [1u64, 3].iter().map(|i| i * 1_000_000_000 / 30).collect();
    let found: Vec<u64> = times
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_u64().unwrap())
        .collect();
    for (f, e) in found.iter().zip(&expected) {
        assert!(f.abs_diff(*e) <= 1, "{found:?} vs {expected:?}");
    }
}

fn hex(text: &str) -> String {
    text.bytes().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn a_truncated_recording_reports_what_is_readable_and_replays_it() {
    let dir = tempfile::tempdir().unwrap();
    let whole = std::fs::read(recorded().mcap()).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() * 2 / 3]).unwrap();
    let (code, stdout, stderr) = run_core3d(&["mcap", "info", cut.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let info: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(info["complete"], false);
    assert!(
        info["problem"].as_str().unwrap().contains("truncated"),
        "{info}"
    );
    let messages = info["messages"].as_u64().unwrap();
    assert!(
        messages > 0 && messages < 35,
        "{messages} readable messages"
    );
    let (_, text, _) = run_core3d(&["mcap", "info", cut.to_str().unwrap()]);
    assert!(
        text.contains("warning:") && text.contains("/frames/frames"),
        "{text}"
    );

    // The frame replay takes what was recorded before the cut, with a warning.
    let frames = info["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == "/frames/frames")
        .map_or(0, |c| c["messages"].as_u64().unwrap());
    assert!(frames >= 1);
    let graph = dir.path().join("g.yaml");
    std::fs::write(
        &graph,
        format!(
            "nodes:\n  - id: frames\n    operator: frame_source/mcap\n    params:\n      path: {}\n  - id: sink\n    operator: util/discard_frames\n    inputs:\n      frames: frames/frames\n",
            cut.display()
        ),
    )
    .unwrap();
    let stderr = run_ok(&strings(&quiet_run(
        &graph,
        None,
        &dir.path().join("o"),
        &[],
    )));
    assert!(stderr.contains("truncated"), "{stderr}");
    assert!(
        stderr.contains(&format!("done: {frames} frames")),
        "{stderr}"
    );
}

#[test]
fn a_failing_run_leaves_a_complete_recording_of_what_came_before() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("replica");
    copy_tree(&replica_sample(), &data);
    std::fs::write(data.join("results/depth000002.png"), b"not a png").unwrap();
    let mcap = dir.path().join("failed.mcap");
    let (code, _, stderr) = run_core3d(&strings(&quiet_run(
        Path::new("graphs/geometric.yaml"),
        Some(&data),
        &dir.path().join("out"),
        &[
            "--record",
            mcap.to_str().unwrap(),
            "--record-edges",
            "frames/frames,merge/map",
        ],
    )));
    assert_eq!(code, 1, "{stderr}");
    let (_, stdout, _) = run_core3d(&["mcap", "info", mcap.to_str().unwrap(), "--json"]);
    let info: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(info["complete"], true, "{info}");
    let topics: Vec<(&str, u64)> = info["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["topic"].as_str().unwrap(),
                c["messages"].as_u64().unwrap(),
            )
        })
        .filter(|(topic, _)| topic.matches('/').count() == 2)
        .collect();
    // Frames 0 and 1, and the map the merger emitted from them when the run stopped.
    assert_eq!(topics, [("/frames/frames", 2), ("/merge/map", 1)], "{info}");
}

#[test]
fn ctrl_c_leaves_a_readable_recording() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("interrupted.mcap");
    let child = Command::new(env!("CARGO_BIN_EXE_core3d"))
        .args(["run", "tests/graphs/endless.yaml", "-q", "--record"])
        .arg(&mcap)
        .arg("--out")
        .arg(dir.path().join("out"))
        .arg("--stats-json")
        .arg(dir.path().join("stats.json"))
        .current_dir(root())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    core3d_test_support::interrupt(&child);
    let output = child.wait_with_output().unwrap();
    assert_eq!(output.status.code(), Some(130));
    let (_, stdout, _) = run_core3d(&["mcap", "info", mcap.to_str().unwrap(), "--json"]);
    let info: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(info["complete"], true, "{info}");
    let sent = |topic: &str| {
        info["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == topic)
            .map_or(0, |c| c["messages"].as_u64().unwrap())
    };
    assert!(sent("/source/frames") > 0, "{info}");
    // Every frame each node sent was recorded. (Ctrl-C drops the frames still queued before
    // the relay, so the relay may pass on fewer than the source sent.)
    let stats: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("stats.json")).unwrap())
            .unwrap();
    let processed = |node: &str| {
        stats["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|n| n["node"] == node)
            .map_or(0, |n| n["messages"].as_u64().unwrap())
    };
    assert_eq!(sent("/source/frames"), processed("source"), "{info}");
    assert_eq!(sent("/relay/frames"), processed("relay"), "{info}");
    assert!(sent("/relay/frames") <= sent("/source/frames"), "{info}");
}

#[test]
fn record_edges_names_an_unknown_edge() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, stderr) = run_core3d(&strings(&quiet_run(
        Path::new("graphs/geometric.yaml"),
        None,
        dir.path(),
        &[
            "--record",
            dir.path().join("x.mcap").to_str().unwrap(),
            "--record-edges",
            "masks/frames",
        ],
    )));
    assert_ne!(code, 0);
    assert!(
        stderr.contains("masks/frames") && stderr.contains("masks/masks"),
        "{stderr}"
    );
}

/// The map of a foreign recording (ROS 2 or Foxglove) against the Replica source's.
fn assert_map_matches_replica(kind: &str, graph: &str, options: &[&str], sets: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join(format!("{kind}.mcap"));
    write_recording(kind, &mcap, options);
    let out = dir.path().join("out");
    let sets: Vec<&str> = sets.iter().flat_map(|set| ["--set", set]).collect();
    run_ok(&strings(&quiet_run(
        Path::new(graph),
        Some(&mcap),
        &out,
        &sets,
    )));
    let expected = core3d_operators::map_writer::read_map(&recorded().out()).unwrap();
    let found = core3d_operators::map_writer::read_map(&out).unwrap();
    assert_eq!(found.objects.len(), expected.objects.len(), "{kind}");
    for (a, b) in found.objects.iter().zip(&expected.objects) {
        assert_eq!(a.point_count(), b.point_count(), "{kind} object {}", a.id);
        // Poses went through a quaternion and a two-link TF chain: equal to ~1e-12 m.
        for (p, q) in a.points.0.iter().zip(&b.points.0) {
            assert!((p - q).abs() < 1e-5, "{kind} object {}: {p} vs {q}", a.id);
        }
        assert_eq!(
            a.colors, b.colors,
            "{kind} {options:?}: the same JPEG bytes (or decoded pixels) give the same colours"
        );
    }
    assert_eq!(found.cameras.len(), 4);
    // The recorded stamps: depth at 1 s + i * 100 ms.
    let frames = found
        .cameras
        .iter()
        .map(|c| c.frame_index)
        .collect::<Vec<_>>();
    assert_eq!(frames, [0, 1, 2, 3]);
}

#[test]
fn a_ros2_recording_gives_the_replica_map() {
    assert_map_matches_replica("ros2", "tests/graphs/ros2-replica.yaml", &[], &[]);
}

#[test]
fn a_foxglove_sdk_recording_gives_the_replica_map() {
    assert_map_matches_replica("foxglove", "tests/graphs/foxglove-replica.yaml", &[], &[]);
}

/// Writer options for raw or re-encoded colour: the pixels frame_source/replica decoded from the
/// JPEG files (held by the shared recording), so the maps compare the recording's encoding and
/// not two JPEG decoders (PIL's and the image crate's differ by a few levels).
fn decoded_colour(encoding: &str) -> [String; 4] {
    [
        "--color".into(),
        encoding.into(),
        "--pixels-from".into(),
        recorded().mcap().to_str().unwrap().into(),
    ]
}

#[test]
fn a_ros2_rgb8_recording_gives_the_replica_map() {
    assert_map_matches_replica(
        "ros2",
        "tests/graphs/ros2-replica.yaml",
        &strings(&decoded_colour("rgb8")),
        &["frames.color_topic=/camera/color/image_raw"],
    );
}

#[test]
fn a_ros2_bgr8_recording_with_float_depth_and_pose_stamped_gives_the_replica_map() {
    let mut options = decoded_colour("bgr8").to_vec();
    options.extend(["--depth-encoding", "32FC1", "--pose", "pose-stamped"].map(String::from));
    assert_map_matches_replica(
        "ros2",
        "tests/graphs/ros2-replica.yaml",
        &strings(&options),
        &[
            "frames.color_topic=/camera/color/image_raw",
            "frames.pose_topic=/camera/pose",
        ],
    );
}

#[test]
fn a_ros2_png_recording_gives_the_replica_map() {
    assert_map_matches_replica(
        "ros2",
        "tests/graphs/ros2-replica.yaml",
        &strings(&decoded_colour("png")),
        &[],
    );
}

#[test]
fn a_foxglove_raw_rgb8_recording_with_float_depth_gives_the_replica_map() {
    let mut options = decoded_colour("rgb8").to_vec();
    options.extend(["--depth-encoding", "32FC1"].map(String::from));
    assert_map_matches_replica(
        "foxglove",
        "tests/graphs/foxglove-replica.yaml",
        &strings(&options),
        &[],
    );
}

#[test]
fn a_ros2_recording_with_a_body_axes_camera_frame_gives_the_replica_map() {
    assert_map_matches_replica(
        "ros2",
        "tests/graphs/ros2-replica.yaml",
        &["--body-axes"],
        &["frames.camera_axes=body"],
    );
}

#[test]
fn frames_without_a_pose_within_the_tolerance_are_skipped_with_a_count() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("gap.mcap");
    write_recording("ros2", &mcap, &["--no-pose-for", "2"]);
    let out = dir.path().join("out");
    let stderr = run_ok(&strings(&quiet_run(
        Path::new("tests/graphs/ros2-replica.yaml"),
        Some(&mcap),
        &out,
        &[],
    )));
    assert!(
        stderr.contains("skipped 0 depth images with no colour image within 20 ms and 1 with no pose within 20 ms"),
        "{stderr}"
    );
    let map = core3d_operators::map_writer::read_map(&out).unwrap();
    let frames: Vec<u64> = map.cameras.iter().map(|c| c.frame_index).collect();
    assert_eq!(frames.len(), 3, "{frames:?}");
}

fn build_error(mcap: &Path, graph: &str, sets: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let sets: Vec<&str> = sets.iter().flat_map(|set| ["--set", set]).collect();
    let (code, _, stderr) = run_core3d(&strings(&quiet_run(
        Path::new(graph),
        Some(mcap),
        dir.path(),
        &sets,
    )));
    assert_ne!(code, 0, "{stderr}");
    assert!(
        stderr.contains(mcap.to_str().unwrap()),
        "names the file: {stderr}"
    );
    stderr
}

#[test]
fn a_recording_of_a_tum_run_carries_the_tum_timestamps() {
    let dir = tempfile::tempdir().unwrap();
    let tum = dir.path().join("rgbd_dataset_freiburg1_replica");
    let script = root().join("tests/recording/write_recordings.py");
    let replica = replica_sample();
    let stamps: Vec<String> = serde_json::from_str(&run_python(&[
        script.to_str().unwrap(),
        "tum",
        replica.to_str().unwrap(),
        tum.to_str().unwrap(),
    ]))
    .unwrap();
    assert_eq!(stamps.len(), 4);
    let graph = dir.path().join("tum.yaml");
    let yaml = std::fs::read_to_string(root().join("graphs/geometric.yaml"))
        .unwrap()
        .replace("frame_source/replica", "frame_source/tum");
    std::fs::write(&graph, yaml).unwrap();
    let mcap = dir.path().join("tum.mcap");
    run_ok(&strings(&quiet_run(
        &graph,
        Some(&tum),
        &dir.path().join("out"),
        &["--record", mcap.to_str().unwrap()],
    )));
    let script = root().join("tests/recording/read_recording.py");
    let report: Value = serde_json::from_str(&run_python(&[
        script.to_str().unwrap(),
        mcap.to_str().unwrap(),
    ]))
    .unwrap();
    // The stamps as written, to the microsecond, in integer nanoseconds (f64 seconds near
    // 1.3e9 hold them to about 0.2 us).
    let expected: Vec<u64> = stamps
        .iter()
        .map(|stamp| {
            let (seconds, micros) = stamp.split_once('.').unwrap();
            seconds.parse::<u64>().unwrap() * 1_000_000_000 + micros.parse::<u64>().unwrap() * 1000
        })
        .collect();
    for topic in ["/frames/frames", "/masks/masks", "/frames/frames/image"] {
        let times: Vec<u64> = report["topics"][topic]["log_times"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_u64().unwrap())
            .collect();
        assert_eq!(times.len(), 4, "{topic}");
        for (found, stamp) in times.iter().zip(&expected) {
            assert!(
                found.abs_diff(*stamp) < 1000,
                "{topic}: {times:?} vs {expected:?}"
            );
        }
    }
}

#[test]
fn bad_recordings_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let graph = "tests/graphs/ros2-replica.yaml";
    let good = dir.path().join("good.mcap");
    write_recording("ros2", &good, &[]);

    // A missing topic: the error lists the topics that exist.
    let error = build_error(&good, graph, &["frames.depth_topic=/camera/depth"]);
    assert!(error.contains("no topic `/camera/depth`"), "{error}");
    assert!(
        error.contains("/camera/depth/image_raw (sensor_msgs/msg/Image)"),
        "{error}"
    );

    // A topic of a schema the source does not read.
    let error = build_error(&good, graph, &["frames.pose_topic=/camera/camera_info"]);
    assert!(
        error.contains(
            "pose_topic: topic `/camera/camera_info` carries `sensor_msgs/msg/CameraInfo`"
        ),
        "{error}"
    );

    // An unsupported pixel encoding.
    let yuv = dir.path().join("yuv.mcap");
    write_recording("ros2", &yuv, &["--color", "yuv422"]);
    let error = build_error(&yuv, graph, &["frames.color_topic=/camera/color/image_raw"]);
    assert!(
        error.contains("unsupported colour encoding `yuv422`"),
        "{error}"
    );

    // Colour without depth: no depth image has a colour image within the tolerance.
    let late = dir.path().join("late.mcap");
    write_recording("ros2", &late, &["--depth-offset-ms", "500"]);
    let error = build_error(&late, graph, &[]);
    assert!(error.contains("4 have no colour image"), "{error}");
    assert!(error.contains("time_tolerance_ms"), "{error}");

    // No transform chain between the two frames.
    let other = dir.path().join("other.mcap");
    write_recording("ros2", &other, &["--camera-frame", "other_frame"]);
    let error = build_error(&other, graph, &[]);
    assert!(
        error.contains("no transform chain from `world` to `camera_optical`"),
        "{error}"
    );
    assert!(error.contains("base_link, other_frame, world"), "{error}");

    // A truncated file: the frames before the cut are used, with a warning.
    let whole = std::fs::read(&good).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
    let (code, _, stderr) = run_core3d(&["mcap", "info", cut.to_str().unwrap()]);
    assert_eq!(code, 0);
    let _ = stderr;
    let dir_out = dir.path().join("cut-out");
    let (code, _, stderr) = run_core3d(&strings(&quiet_run(
        Path::new(graph),
        Some(&cut),
        &dir_out,
        &[],
    )));
    assert!(stderr.contains("truncated"), "{stderr}");
    assert!(code == 0 && stderr.contains("done: "), "{stderr}");

    // Not an MCAP file at all.
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"hello").unwrap();
    let (code, _, stderr) = run_core3d(&["mcap", "info", junk.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(stderr.contains("junk.mcap: not an MCAP file"), "{stderr}");
}

#[test]
fn the_live_view_serves_the_growing_map_over_foxglove_websocket() {
    let port = core3d_test_support::free_port();
    let address = format!("127.0.0.1:{port}");
    let dir = tempfile::tempdir().unwrap();
    // The run waits for the client, and the merger sends the map after every frame.
    let run = Command::new(env!("CARGO_BIN_EXE_core3d"))
        .args([
            "run",
            "graphs/geometric.yaml",
            "-q",
            "--live",
            "--live-addr",
            &address,
            "--live-wait",
            "60",
            "--snapshot-every",
            "1",
            "--out",
        ])
        .arg(dir.path())
        .current_dir(root())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let script = root().join("tests/recording/live_client.py");
    let client = Command::new(python())
        .args([script.to_str().unwrap(), &address, "/merge/map/points"])
        .output()
        .unwrap();
    let run = run.wait_with_output().unwrap();
    let run_stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{run_stderr}");
    assert!(
        run_stderr.contains(&format!("live view: ws://{address}")),
        "{run_stderr}"
    );
    let client_stdout = String::from_utf8_lossy(&client.stdout);
    assert!(
        client.status.success(),
        "{client_stdout}{}",
        String::from_utf8_lossy(&client.stderr)
    );
    let clouds: Vec<Value> = client_stdout
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    for cloud in &clouds {
        assert_eq!(cloud["server"], "core3d");
        assert_eq!(cloud["schema"], "foxglove.PointCloud");
        assert_eq!(cloud["frame_id"], "world");
    }
    // The map grew while the graph ran: clouds of different content, in time order...
    let digests: std::collections::BTreeSet<&str> = clouds
        .iter()
        .map(|c| c["digest"].as_str().unwrap())
        .collect();
    assert!(digests.len() >= 2, "{client_stdout}");
    let times: Vec<u64> = clouds
        .iter()
        .map(|c| c["log_time"].as_u64().unwrap())
        .collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
    // ...and the last is the final map.
    let map = core3d_operators::map_writer::read_map(dir.path()).unwrap();
    let points: usize = map.objects.iter().map(|o| o.point_count()).sum();
    let last = clouds.last().unwrap();
    assert_eq!(last["points"].as_u64(), Some(points as u64));
}

#[test]
fn render_draws_both_views_of_a_map_into_a_png() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("map.png");
    let (code, _, stderr) = run_core3d(&[
        "render",
        recorded().out().to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
        "--labels",
        "--width",
        "320",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let image = image::open(&png).unwrap().to_rgb8();
    assert_eq!((image.width(), image.height()), (640, 240));
    // Both panels hold map points (not just the background).
    let background = image::Rgb([24, 24, 28]);
    for (from, to) in [(0, 320), (320, 640)] {
        let drawn = (from..to)
            .flat_map(|x| (0..240).map(move |y| (x, y)))
            .filter(|&(x, y)| *image.get_pixel(x, y) != background)
            .count();
        assert!(
            drawn > 320 * 240 / 10,
            "{drawn} pixels drawn in {from}..{to}"
        );
    }
    let (code, _, stderr) =
        run_core3d(&["render", "/nonexistent-map", "--out", png.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(stderr.contains("/nonexistent-map"), "{stderr}");
}

#[test]
fn the_sensor_guide_graph_is_valid() {
    let guide = std::fs::read_to_string(root().join("docs/sensors.md")).unwrap();
    let yaml = guide
        .split("```yaml\n")
        .nth(1)
        .and_then(|rest| rest.split("```").next())
        .expect("docs/sensors.md has a YAML example");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("realsense.yaml");
    std::fs::write(&path, yaml).unwrap();
    let (code, stdout, stderr) = run_core3d(&["validate", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("ok (5 nodes"), "{stdout}");
}
