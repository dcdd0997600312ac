//! Python operators (`python/`, `operator: external/process`) on 127.0.0.1: a numpy mask generator
//! gives the same map as core3d's built-in twin, and failures, deaths and timeouts cross the
//! language boundary as they cross machines. Needs `scripts/setup` (the venv's eclipse-zenoh).

use crate::distributed_support::{
    assert_gave_up_waiting_for, core3d, finish, free_port, interrupt, python, python_process, root,
};
use std::path::Path;
use std::process::Child;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(240);

fn depth_bands_script() -> std::path::PathBuf {
    root().join("python/examples/depth_bands.py")
}

/// Starts the core3d side (listening) of `graph` as machine `machine`.
fn start_core3d(graph: &str, machine: &str, endpoint: &str, out: &Path, extra: &[&str]) -> Child {
    let mut args = vec![
        "run",
        graph,
        "-q",
        "--machine",
        machine,
        "--listen",
        endpoint,
        "--out",
        out.to_str().unwrap(),
        "--peer-timeout",
        "20",
    ];
    args.extend_from_slice(extra);
    core3d(&args).spawn().unwrap()
}

fn start_python(script: &Path, graph: &str, node: &str, endpoint: &str) -> Child {
    python_process(
        script,
        &[
            "--graph",
            graph,
            "--node",
            node,
            "--connect",
            endpoint,
            "--peer-timeout",
            "20",
        ],
    )
    .spawn()
    .unwrap()
}

#[test]
fn a_numpy_mask_generator_writes_the_map_of_the_builtin_one() {
    let dir = tempfile::tempdir().unwrap();
    let (single, host) = (dir.path().join("single"), dir.path().join("host"));
    let builtin = core3d(&[
        "run",
        "tests/graphs/builtin-masks.yaml",
        "-q",
        "--out",
        single.to_str().unwrap(),
    ])
    .spawn()
    .unwrap();
    let (code, stderr, _) = finish(builtin, LIMIT);
    assert_eq!(code, Some(0), "{stderr}");

    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let graph = "tests/graphs/python-masks.yaml";
    let core = start_core3d(graph, "host", &endpoint, &host, &[]);
    let py = start_python(&depth_bands_script(), graph, "masks", &endpoint);
    let (py_code, py_err, _) = finish(py, LIMIT);
    let (code, stderr, _) = finish(core, LIMIT);
    assert_eq!(py_code, Some(0), "python: {py_err}");
    assert_eq!(code, Some(0), "host: {stderr}");

    let expected = std::fs::read(single.join("map.c3d")).unwrap();
    let found = std::fs::read(host.join("map.c3d")).expect("the host wrote no map.c3d");
    let objects = std::fs::read_to_string(single.join("objects.json")).unwrap();
    assert!(
        objects.matches("\"id\"").count() >= 3,
        "the depth-band graph found too few objects to be a meaningful check: {objects}"
    );
    assert!(
        expected == found,
        "map.c3d of the Python operator differs from the built-in one"
    );
}

/// A Python operator script written by the test (tempdir), importing `core3d_operator`.
fn script(dir: &Path, name: &str, body: &str) -> std::path::PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, body).unwrap();
    path
}

const FAILS_AT_FRAME_2: &str = r#"
from core3d_operator import MaskSet, main, operator

@operator(inputs={"frames": "core3d.Frame"}, outputs={"masks": "core3d.MaskSet"})
def masks(frame, context):
    if context.seq == 2:
        raise ValueError("no depth bands in this frame")
    return MaskSet(frame, [])

main(masks)
"#;

#[test]
fn a_python_failure_names_machine_node_kind_and_frame_on_the_core3d_side() {
    let dir = tempfile::tempdir().unwrap();
    let failing = script(dir.path(), "failing.py", FAILS_AT_FRAME_2);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let graph = "tests/graphs/python-masks.yaml";
    let host = dir.path().join("host");
    let core = start_core3d(graph, "host", &endpoint, &host, &[]);
    let py = start_python(&failing, graph, "masks", &endpoint);
    let (py_code, py_err, _) = finish(py, LIMIT);
    let (code, stderr, _) = finish(core, LIMIT);
    assert_eq!(py_code, Some(1), "python: {py_err}");
    assert!(
        py_err.contains("node `masks` (external/process) on machine `python` failed at frame 2: ValueError: no depth bands in this frame"),
        "python: {py_err}"
    );
    assert_eq!(code, Some(1), "host: {stderr}");
    assert!(
        stderr.contains("node `masks` (external/process) on machine `python` failed at frame 2: ValueError: no depth bands in this frame"),
        "host: {stderr}"
    );
    // Nothing lost: the host wrote the map of what it received.
    assert!(host.join("map.c3d").exists());
}

const RELAY: &str = r#"
from core3d_operator import main, operator

@operator(inputs={"frames": "core3d.Frame"}, outputs={"frames": "core3d.Frame"})
def relay(frame, context):
    return frame

main(relay)
"#;

/// Blank frames on `a` relayed by a Python node on `py` to a sink on `a`, until killed.
fn endless_graph(dir: &Path) -> String {
    let path = dir.join("endless-py.yaml");
    std::fs::write(
        &path,
        "name: endless-py\nmachines: [a, py]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n    params: {count: 100000000, width: 64, height: 48}\n  - id: relay\n    operator: external/process\n    machine: py\n    inputs: {frames: frames/frames}\n    params: {inputs: {frames: core3d.Frame}, outputs: {frames: core3d.Frame}}\n  - id: drop\n    operator: util/discard_frames\n    machine: a\n    inputs: {frames: relay/frames}\n",
    )
    .unwrap();
    path.to_str().unwrap().to_string()
}

/// The endless graph with core3d as machine `a` (started first) and the Python script `body`
/// (written to `dir/name`) as the relay on `py`: (core3d, python).
fn start_relay_run(dir: &Path, name: &str, body: &str) -> (Child, Child) {
    let relay = script(dir, name, body);
    let graph = endless_graph(dir);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let core = start_core3d(&graph, "a", &endpoint, &dir.join("a"), &[]);
    let py = start_python(&relay, &graph, "relay", &endpoint);
    (core, py)
}

/// Four seconds into the run, the relay still runs.
fn assert_relay_runs_after_4s(py: &mut Child) {
    std::thread::sleep(Duration::from_secs(4));
    assert!(
        py.try_wait().unwrap().is_none(),
        "the relay ended on its own"
    );
}

#[test]
fn killing_the_python_process_stops_core3d_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let (core, mut py) = start_relay_run(dir.path(), "relay.py", RELAY);
    assert_relay_runs_after_4s(&mut py);
    py.kill().unwrap();
    let _ = py.wait();
    let (code, stderr, took) = finish(core, Duration::from_secs(10));
    assert!(
        code.is_some(),
        "core3d still ran 10 s after the Python node died"
    );
    assert_ne!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains("lost machine `py`") && stderr.contains("core3d/endless-py/alive/py"),
        "{stderr}"
    );
    // hang bound: a dead Python peer is noticed within the lease.
    assert!(took < Duration::from_secs(10), "{took:?}");
}

#[test]
fn ctrl_c_on_the_python_process_stops_core3d_with_130_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let (core, mut py) = start_relay_run(dir.path(), "relay.py", RELAY);
    assert_relay_runs_after_4s(&mut py);
    interrupt(&py);
    let (py_code, py_err, _) = finish(py, Duration::from_secs(10));
    let (code, stderr, _) = finish(core, Duration::from_secs(10));
    assert_eq!(py_code, Some(130), "python: {py_err}");
    assert!(
        py_err.contains("interrupted (Ctrl-C): machine `py`"),
        "{py_err}"
    );
    assert!(!py_err.contains("Traceback"), "{py_err}");
    assert_eq!(code, Some(130), "core3d: {stderr}");
    assert!(
        stderr.contains("machine `py` was interrupted (Ctrl-C)"),
        "core3d: {stderr}"
    );
}

#[test]
fn ctrl_c_while_the_python_process_waits_for_its_peers_exits_130_without_a_traceback() {
    let dir = tempfile::tempdir().unwrap();
    let relay = script(dir.path(), "relay.py", RELAY);
    let graph = endless_graph(dir.path());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    // No core3d side: the relay waits for machine `a` (up to its 20 s peer timeout).
    let py = start_python(&relay, &graph, "relay", &endpoint);
    std::thread::sleep(Duration::from_secs(3));
    interrupt(&py);
    let (code, stderr, took) = finish(py, Duration::from_secs(10));
    assert_eq!(code, Some(130), "{stderr}");
    assert!(stderr.contains("interrupted (Ctrl-C)"), "{stderr}");
    assert!(!stderr.contains("Traceback"), "{stderr}");
    // hang bound: Ctrl-C ends the waiting Python node at once.
    assert!(took < Duration::from_secs(10), "{took:?}");
}

/// A hostile relay: for its first input it sends a `core3d.Frame` whose header claims a
/// 200000 x 125000 frame (100 GB of depth, 75 GB of colour) with empty buffers.
const CLAIMS_100_GB: &str = r#"
from core3d_operator import RawMessage, main, operator

@operator(inputs={"frames": "core3d.Frame"}, outputs={"frames": "core3d.Frame"})
def relay(frame, context):
    return RawMessage("core3d.Frame", 1, {
        "index": 0, "timestamp_s": 0.0, "width": 200000, "height": 125000,
        "rgb": b"", "depth_m": b"",
        "camera_to_world": [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        "intrinsics": {"fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0}, "source": "hostile",
    })

main(relay)
"#;

/// A peer's message whose header claims a 100 GB array is rejected with an error naming the
/// key and the machine it came from. Allocating what it claims (175 GB on a 24 GiB machine)
/// would abort the process ("memory allocation failed", a signal, no such message).
#[test]
fn a_message_claiming_100_gb_is_rejected_naming_the_key_and_the_machine() {
    let dir = tempfile::tempdir().unwrap();
    let (core, py) = start_relay_run(dir.path(), "hostile.py", CLAIMS_100_GB);
    let (code, stderr, _) = finish(core, Duration::from_secs(30));
    let _ = finish(py, Duration::from_secs(10));
    assert!(code.is_some(), "core3d ran on for 30 s: {stderr}");
    assert_ne!(code, Some(0), "{stderr}");
    assert_eq!(
        code,
        Some(1),
        "an exit by signal would mean a crash: {stderr}"
    );
    assert!(
        stderr.contains("`core3d/endless-py/data/relay/frames/a`")
            && stderr.contains("from machine `py`"),
        "{stderr}"
    );
    assert!(stderr.contains("200000"), "{stderr}");
}

#[test]
fn killing_core3d_stops_the_python_process_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let (mut core, py) = start_relay_run(dir.path(), "relay.py", RELAY);
    std::thread::sleep(Duration::from_secs(4));
    core.kill().unwrap();
    let _ = core.wait();
    let (code, stderr, took) = finish(py, Duration::from_secs(10));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("lost machine `a`") && stderr.contains("core3d/endless-py/alive/a"),
        "{stderr}"
    );
    // hang bound: the Python node notices its dead peer within the lease.
    assert!(took < Duration::from_secs(10), "{took:?}");
}

#[test]
fn the_python_side_alone_gives_up_after_the_peer_timeout() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let child = python_process(
        &depth_bands_script(),
        &[
            "--graph",
            "tests/graphs/python-masks.yaml",
            "--node",
            "masks",
            "--listen",
            &endpoint,
            "--peer-timeout",
            "2",
        ],
    )
    .spawn()
    .unwrap();
    assert_gave_up_waiting_for(child, "python-masks", "host", Duration::from_secs(20));
}

#[test]
fn a_python_operator_whose_ports_differ_from_the_graph_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let wrong = script(
        dir.path(),
        "wrong.py",
        "from core3d_operator import main, operator\n@operator(inputs={'frames': 'core3d.Frame'}, outputs={'masks': 'core3d.Segments3D'})\ndef f(frame, context):\n    return None\nmain(f)\n",
    );
    let child = python_process(
        &wrong,
        &[
            "--graph",
            "tests/graphs/python-masks.yaml",
            "--node",
            "masks",
        ],
    )
    .spawn()
    .unwrap();
    let (code, stderr, _) = finish(child, Duration::from_secs(30));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("node `masks` declares inputs") && stderr.contains("core3d.Segments3D"),
        "{stderr}"
    );
}

#[test]
fn the_python_package_unit_tests_pass() {
    let output = std::process::Command::new(python())
        .args(["-m", "unittest", "discover", "-s", "python/tests", "-v"])
        .current_dir(root())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(stderr.contains("OK"), "{stderr}");
}

#[test]
fn core3d_does_not_run_an_external_machine_or_an_external_node_in_one_process() {
    let (code, _, stderr) = run(&[
        "run",
        "tests/graphs/python-masks.yaml",
        "--machine",
        "python",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains(
            "machine `python` holds the external node `masks`, which core3d does not run"
        ),
        "{stderr}"
    );
    let dir = tempfile::tempdir().unwrap();
    let (code, _, stderr) = run(&[
        "run",
        "tests/graphs/python-masks.yaml",
        "-q",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_ne!(code, 0, "{stderr}");
    assert!(
        stderr.contains("node `masks` is external: core3d does not run it"),
        "{stderr}"
    );
}

fn run(args: &[&str]) -> (i32, String, String) {
    let output = core3d(args)
        .stdout(std::process::Stdio::piped())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (
        output.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&output.stdout).into_owned(),
        stderr,
    )
}

fn problems(yaml: &str) -> String {
    let spec = core3d::graph::parse_graph(yaml, Path::new("ext.yaml")).unwrap();
    match core3d::graph::validate(&spec, &core3d::builtin::registry()) {
        Ok(_) => String::new(),
        Err(error) => error.to_string(),
    }
}

const FRAMES: &str = "name: ext\nmachines: [a, py]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n";

#[test]
fn external_wiring_is_validated_like_builtin_kinds() {
    let ok = problems(&format!(
        "{FRAMES}  - id: masks\n    operator: external/process\n    machine: py\n    inputs: {{frames: frames/frames}}\n    params: {{inputs: {{frames: core3d.Frame}}, outputs: {{masks: core3d.MaskSet}}}}\n  - id: seg\n    operator: back_projector/dbscan\n    machine: a\n    inputs: {{masks: masks/masks}}\n"
    ));
    assert_eq!(ok, "");

    // A declared MaskSet input cannot take frames; the typed-port check names both types.
    let mismatch = problems(&format!(
        "{FRAMES}  - id: masks\n    operator: external/process\n    machine: py\n    inputs: {{frames: frames/frames}}\n    params: {{inputs: {{frames: core3d.MaskSet}}}}\n"
    ));
    assert!(
        mismatch.contains("ext.yaml:10")
            && mismatch.contains("type mismatch: input `frames` takes `core3d.MaskSet`, but `frames/frames` produces `core3d.Frame`"),
        "{mismatch}"
    );

    // Its outputs are typed too: a back-projector cannot read a Frame output.
    let downstream = problems(&format!(
        "{FRAMES}  - id: relay\n    operator: external/process\n    machine: py\n    inputs: {{frames: frames/frames}}\n    params: {{inputs: {{frames: core3d.Frame}}, outputs: {{frames: core3d.Frame}}}}\n  - id: seg\n    operator: back_projector/dbscan\n    machine: a\n    inputs: {{masks: relay/frames}}\n"
    ));
    assert!(
        downstream.contains("takes `core3d.MaskSet`, but `relay/frames` produces `core3d.Frame`"),
        "{downstream}"
    );

    let undeclared = problems(&format!(
        "{FRAMES}  - id: masks\n    operator: external/process\n    machine: py\n    inputs: {{frames: frames/frames}}\n    params: {{inputs: {{depth: core3d.Frame}}}}\n"
    ));
    assert!(
        undeclared.contains("`external/process` has no input port `frames`; its inputs: depth"),
        "{undeclared}"
    );

    let unknown_type = problems(&format!(
        "{FRAMES}  - id: masks\n    operator: external/process\n    machine: py\n    inputs: {{frames: frames/frames}}\n    params: {{inputs: {{frames: core3d.Image}}}}\n"
    ));
    assert!(
        unknown_type.contains("unknown message type `core3d.Image`"),
        "{unknown_type}"
    );

    let shared = problems(&format!(
        "{FRAMES}  - id: masks\n    operator: external/process\n    machine: a\n    inputs: {{frames: frames/frames}}\n    params: {{inputs: {{frames: core3d.Frame}}}}\n"
    ));
    assert!(
        shared.contains("an external node needs a machine of its own, but `a` also holds `frames`"),
        "{shared}"
    );

    let unplaced = problems(
        "nodes:\n  - id: frames\n    operator: frame_source/blank\n  - id: masks\n    operator: external/process\n    inputs: {frames: frames/frames}\n    params: {inputs: {frames: core3d.Frame}}\n",
    );
    assert!(
        unplaced
            .contains("an external node runs in a process of its own: place it with `machine:`"),
        "{unplaced}"
    );

    let replicated = problems(&format!(
        "{FRAMES}  - id: masks\n    operator: external/process\n    machine: py\n    replicas: 2\n    inputs: {{frames: frames/frames}}\n    params: {{inputs: {{frames: core3d.Frame}}}}\n"
    ));
    assert!(
        replicated.contains("an external node runs as one process: it takes no `replicas:`"),
        "{replicated}"
    );
}
