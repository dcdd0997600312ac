//! Distributed runs over Zenoh on 127.0.0.1 (multicast scouting off, explicit endpoints): the
//! same map as one process, failures and deaths that cross processes, the peer timeout.

use crate::common;

use crate::distributed_support;

use crate::distributed_support::{assert_gave_up_waiting_for, core3d, finish, free_port};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Runs `graph` as two processes: `listener` listens, `connector` connects.
fn run_pair(
    graph: &str,
    listener: (&str, &Path),
    connector: (&str, &Path),
    extra: &[&str],
) -> ((Option<i32>, String), (Option<i32>, String)) {
    run_pair_each(
        graph,
        (listener.0, listener.1, extra),
        (connector.0, connector.1, extra),
    )
}

/// [`run_pair`] with each side's own extra arguments.
fn run_pair_each(
    graph: &str,
    listener: (&str, &Path, &[&str]),
    connector: (&str, &Path, &[&str]),
) -> ((Option<i32>, String), (Option<i32>, String)) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let start = |machine: &str, out: &Path, flag: &str, extra: &[&str]| {
        let mut args = vec![
            "run",
            graph,
            "-q",
            "--machine",
            machine,
            flag,
            &endpoint,
            "--out",
        ];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(&["--peer-timeout", "20"]);
        args.extend_from_slice(extra);
        core3d(&args).spawn().unwrap()
    };
    let first = start(listener.0, listener.1, "--listen", listener.2);
    let second = start(connector.0, connector.1, "--connect", connector.2);
    let limit = Duration::from_secs(240);
    let (a, a_err, _) = finish(first, limit);
    let (b, b_err, _) = finish(second, limit);
    ((a, a_err), (b, b_err))
}

fn single_process(graph: &str, out: &Path, extra: &[&str]) {
    let mut args = vec!["run", graph, "-q", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let (code, stderr, _) = finish(core3d(&args).spawn().unwrap(), Duration::from_secs(240));
    assert_eq!(code, Some(0), "{stderr}");
}

fn assert_same_map(single: &Path, split: &Path) {
    let expected = std::fs::read(single.join("map.c3d")).unwrap();
    let found = std::fs::read(split.join("map.c3d")).expect("the split run wrote no map.c3d");
    assert!(expected.len() > 1000, "suspiciously small map");
    assert!(
        expected == found,
        "map.c3d differs from the single-process run"
    );
}

const FAST: &[&str] = &["--set", "masks.stride=8"];

/// Runs `graph` in one process and split over a `mapper` and a `sensor` process (each with
/// `FAST` and its own extra arguments) and asserts both succeed and the mapper wrote the
/// single-process map; the folder holds `single`, `mapper` and `sensor`.
fn assert_split_writes_single_map(
    graph: &str,
    mapper_extra: &[&str],
    sensor_extra: &[&str],
) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let (single, mapper, sensor) = (
        dir.path().join("single"),
        dir.path().join("mapper"),
        dir.path().join("sensor"),
    );
    single_process(graph, &single, FAST);
    let mapper_args = [FAST, mapper_extra].concat();
    let sensor_args = [FAST, sensor_extra].concat();
    let ((m, m_err), (s, s_err)) = run_pair_each(
        graph,
        ("mapper", &mapper, &mapper_args),
        ("sensor", &sensor, &sensor_args),
    );
    assert_eq!(m, Some(0), "mapper: {m_err}");
    assert_eq!(s, Some(0), "sensor: {s_err}");
    assert_same_map(&single, &mapper);
    dir
}

#[test]
fn two_processes_write_the_single_process_map() {
    let dir = assert_split_writes_single_map("graphs/distributed-2.yaml", &[], &[]);
    assert!(
        !dir.path().join("sensor/map.c3d").exists(),
        "only the map writer's machine writes the map"
    );
}

/// Each receiver announces its own window (its `--capacity`) and each sender obeys the one it
/// is told: a sensor whose own queues hold 8 feeding a mapper that announces 1 (so the masks
/// stream runs one message in flight, whatever the sender's capacity) neither stalls nor
/// loses or reorders a message: the map is the single-process one.
#[test]
fn sides_with_different_capacities_write_the_single_process_map() {
    assert_split_writes_single_map(
        "graphs/distributed-2.yaml",
        &["--capacity", "1"],
        &["--capacity", "8"],
    );
}

#[test]
fn workers_on_two_machines_write_the_single_process_map() {
    assert_split_writes_single_map("graphs/distributed-replicas.yaml", &[], &[]);
}

/// `replicas: {a: 2, b: 1}` with the spread node's producer and consumer on `a`: `b` hosts
/// one worker and listens too, so that a spy peer connected to both sees every data key
/// either of them puts on Zenoh.
const SPREAD_GRAPH: &str = "name: spread\nmachines: [a, b]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n    params: {count: 150, width: 64, height: 48}\n  - id: masks\n    operator: mask_generator/geometric\n    machine: a\n    inputs: {frames: frames/frames}\n  - id: segments\n    operator: back_projector/dbscan\n    inputs: {masks: masks/masks}\n    replicas: {a: 2, b: 1}\n  - id: merge\n    operator: merger/iov\n    machine: a\n    inputs: {segments: segments/segments}\n  - id: write\n    operator: map_writer/files\n    machine: a\n    inputs: {map: merge/map}\n";

/// Only the lanes to and from `b`'s worker cross Zenoh: the deal to `a`'s two workers and
/// their outputs to `a`'s merger are in-process channels (no key carries them), and the map
/// is still the single-process one.
#[test]
fn same_machine_lanes_of_a_spread_node_stay_in_process() {
    use std::io::{BufRead, BufReader, Read};
    let dir = tempfile::tempdir().unwrap();
    let graph = dir.path().join("spread.yaml");
    std::fs::write(&graph, SPREAD_GRAPH).unwrap();
    let graph = graph.to_str().unwrap();
    let (single, split) = (dir.path().join("single"), dir.path().join("a"));
    single_process(graph, &single, &[]);
    let (port_a, port_b) = (free_port(), free_port());
    let (at_a, at_b) = (
        format!("tcp/127.0.0.1:{port_a}"),
        format!("tcp/127.0.0.1:{port_b}"),
    );
    let script = distributed_support::root().join("tests/scripts/spy.py");
    let mut spy = distributed_support::python_process(&script, &["spread", &at_a, &at_b])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut spy_out = BufReader::new(spy.stdout.take().unwrap());
    let mut ready = String::new();
    spy_out.read_line(&mut ready).unwrap();
    assert_eq!(ready.trim(), "READY");
    let start = |machine: &str, network: &[&str], out: &Path| {
        let mut args = vec!["run", graph, "-q", "--machine", machine];
        args.extend_from_slice(network);
        args.extend_from_slice(&["--peer-timeout", "20", "--out", out.to_str().unwrap()]);
        core3d(&args).spawn().unwrap()
    };
    let a = start("a", &["--listen", &at_a], &split);
    let b = start(
        "b",
        &["--listen", &at_b, "--connect", &at_a],
        &dir.path().join("b"),
    );
    let (a_code, a_err, _) = finish(a, Duration::from_secs(120));
    let (b_code, b_err, _) = finish(b, Duration::from_secs(120));
    drop(spy.stdin.take());
    let mut counts = String::new();
    spy_out.read_to_string(&mut counts).unwrap();
    let _ = spy.wait();
    assert_eq!(a_code, Some(0), "a: {a_err}");
    assert_eq!(b_code, Some(0), "b: {b_err}");
    assert_same_map(&single, &split);
    let counts: std::collections::BTreeMap<String, u64> =
        serde_json::from_str(counts.trim()).unwrap_or_else(|e| panic!("{e}: {counts}"));
    let keys: Vec<&str> = counts.keys().map(String::as_str).collect();
    // Worker 0 of `b` is slot 2 of 3: frames 2, 5, ... 149, i.e. 50 inputs, then the end (51
    // samples); its outputs add an input-done mark per input (101). The spy may join a moment
    // after the first samples, hence the margins.
    assert_eq!(
        keys,
        [
            "core3d/spread/data/segments/masks/b/0",
            "core3d/spread/data/segments/segments/a/b/0",
        ],
        "{counts:?}"
    );
    let deal = counts["core3d/spread/data/segments/masks/b/0"];
    let outputs = counts["core3d/spread/data/segments/segments/a/b/0"];
    assert!((40..=51).contains(&deal), "{counts:?}");
    assert!((80..=101).contains(&outputs), "{counts:?}");
}

/// A graph that runs until killed: blank frames on `a`, dropped on `b`.
fn endless_graph(dir: &Path) -> PathBuf {
    let path = dir.join("endless.yaml");
    std::fs::write(
        &path,
        "name: endless\nmachines: [a, b]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n    params: {count: 100000000, width: 64, height: 48}\n  - id: drop\n    operator: util/discard_frames\n    machine: b\n    inputs: {frames: frames/frames}\n",
    )
    .unwrap();
    path
}

/// Starts `machine` of `graph` with `flag` (`--listen` or `--connect`) at `endpoint`, its
/// output in `dir/machine`.
fn start_machine(
    graph: &Path,
    dir: &Path,
    machine: &str,
    flag: &str,
    endpoint: &str,
) -> std::process::Child {
    core3d(&[
        "run",
        graph.to_str().unwrap(),
        "-q",
        "--machine",
        machine,
        flag,
        endpoint,
        "--out",
        dir.join(machine).to_str().unwrap(),
    ])
    .spawn()
    .unwrap()
}

fn kill_one_side(victim: &str, survivor: &str) {
    let dir = tempfile::tempdir().unwrap();
    let graph = endless_graph(dir.path());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let start =
        |machine: &str, flag: &str| start_machine(&graph, dir.path(), machine, flag, &endpoint);
    let mut victim_process = start(victim, "--listen");
    let survivor_process = start(survivor, "--connect");
    // Let the stream flow, then kill the victim outright (no chance to say goodbye).
    std::thread::sleep(Duration::from_secs(3));
    victim_process.kill().unwrap();
    let _ = victim_process.wait();
    let (code, stderr, took) = finish(survivor_process, Duration::from_secs(10));
    assert!(
        code.is_some(),
        "`{survivor}` was still running 10 s after `{victim}` died"
    );
    assert_ne!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains(&format!("lost machine `{victim}`"))
            && stderr.contains(&format!("core3d/endless/alive/{victim}")),
        "{stderr}"
    );
    // hang bound: a dead peer is noticed within the lease, not waited for forever.
    assert!(took < Duration::from_secs(10), "{took:?}");
}

#[test]
fn the_consumer_notices_a_killed_producer() {
    kill_one_side("a", "b");
}

#[test]
fn the_producer_notices_a_killed_consumer() {
    kill_one_side("b", "a");
}

/// Ctrl-C on the consuming machine: it exits 130, and the producer, which would otherwise wait
/// for credit that never comes, exits 130 within a few seconds naming the interrupted machine.
#[test]
fn ctrl_c_on_the_consumer_stops_the_producer_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let graph = endless_graph(dir.path());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let start =
        |machine: &str, flag: &str| start_machine(&graph, dir.path(), machine, flag, &endpoint);
    let producer = start("a", "--listen");
    let consumer = start("b", "--connect");
    std::thread::sleep(Duration::from_secs(3));
    distributed_support::interrupt(&consumer);
    let (b, b_err, _) = finish(consumer, Duration::from_secs(10));
    let (a, a_err, took) = finish(producer, Duration::from_secs(5));
    assert_eq!(b, Some(130), "consumer: {b_err}");
    assert!(b_err.contains("interrupted after"), "consumer: {b_err}");
    assert_eq!(a, Some(130), "producer (after {took:?}): {a_err}");
    assert!(
        a_err.contains("machine `b` was interrupted (Ctrl-C) before this machine's streams were taken to the end"),
        "producer: {a_err}"
    );
}

/// Frames on `a`, relayed on `b`, dropped on `c`, until killed.
const CHAIN_GRAPH: &str = "name: chain\nmachines: [a, b, c]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n    params: {count: 100000000, width: 64, height: 48}\n  - id: relay\n    operator: util/relay_frames\n    machine: b\n    inputs: {frames: frames/frames}\n  - id: drop\n    operator: util/discard_frames\n    machine: c\n    inputs: {frames: relay/frames}\n";

/// Runs the chain as three processes (`a` and `b` listen, `b` connects to `a`, `c` to `b` and,
/// with `mesh`, to `a` as well), kills `victim` after 3 s, and gives each survivor's exit code
/// and stderr.
fn kill_in_chain(victim: &str, mesh: bool) -> Vec<(String, Option<i32>, String)> {
    let dir = tempfile::tempdir().unwrap();
    let graph = dir.path().join("chain.yaml");
    std::fs::write(&graph, CHAIN_GRAPH).unwrap();
    let (at_a, at_b) = (
        format!("tcp/127.0.0.1:{}", free_port()),
        format!("tcp/127.0.0.1:{}", free_port()),
    );
    let mut c_network = vec!["--connect", at_b.as_str()];
    if mesh {
        c_network.extend_from_slice(&["--connect", &at_a]);
    }
    let networks: [(&str, Vec<&str>); 3] = [
        ("a", vec!["--listen", &at_a]),
        ("b", vec!["--listen", &at_b, "--connect", &at_a]),
        ("c", c_network),
    ];
    let mut processes = Vec::new();
    for (machine, network) in &networks {
        let out = dir.path().join(machine);
        let mut args = vec!["run", graph.to_str().unwrap(), "-q", "--machine", machine];
        args.extend_from_slice(network);
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        processes.push((machine.to_string(), core3d(&args).spawn().unwrap()));
    }
    std::thread::sleep(Duration::from_secs(3));
    let mut survivors = Vec::new();
    for (machine, mut process) in processes {
        if machine == victim {
            process.kill().unwrap();
            let _ = process.wait();
        } else {
            survivors.push((machine, process));
        }
    }
    survivors
        .into_iter()
        .map(|(machine, process)| {
            let (code, stderr, took) = finish(process, Duration::from_secs(10));
            assert!(
                code.is_some(),
                "`{machine}` still ran 10 s after `{victim}` died"
            );
            // hang bound: every machine leaves after a peer dies.
            assert!(took < Duration::from_secs(10), "{took:?}");
            (machine, code, stderr)
        })
        .collect()
}

fn error_line(stderr: &str) -> &str {
    stderr
        .lines()
        .find(|l| l.starts_with("error: "))
        .unwrap_or_else(|| panic!("no error line: {stderr}"))
}

/// Every survivor of an intermediate machine's death names that machine itself, not a
/// stand-in node of another survivor that saw the same death.
#[test]
fn each_survivor_of_a_dead_middle_machine_names_it() {
    for (machine, code, stderr) in kill_in_chain("b", true) {
        assert_eq!(code, Some(1), "{machine}: {stderr}");
        assert!(
            error_line(&stderr).starts_with(
                "error: lost machine `b`: its liveliness token `core3d/chain/alive/b` disappeared"
            ),
            "{machine}: {stderr}"
        );
    }
}

/// A survivor that is not connected to the dead machine names it through the machine that
/// saw it die.
#[test]
fn a_survivor_out_of_reach_of_the_dead_machine_names_it_through_its_reporter() {
    let survivors = kill_in_chain("a", false);
    for (machine, code, stderr) in &survivors {
        assert_eq!(*code, Some(1), "{machine}: {stderr}");
        let line = error_line(stderr);
        match machine.as_str() {
            "b" => assert!(line.starts_with("error: lost machine `a`"), "b: {stderr}"),
            _ => assert!(
                line.starts_with("error: machine `b` reports, on its stream `a>frames.frames`")
                    && line.contains("lost machine `a`"),
                "c: {stderr}"
            ),
        }
    }
    assert_eq!(survivors.len(), 2);
}

#[test]
fn one_side_alone_gives_up_after_the_peer_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let graph = endless_graph(dir.path());
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let child = core3d(&[
        "run",
        graph.to_str().unwrap(),
        "-q",
        "--machine",
        "b",
        "--listen",
        &endpoint,
        "--peer-timeout",
        "2",
    ])
    .spawn()
    .unwrap();
    assert_gave_up_waiting_for(child, "endless", "a", Duration::from_secs(15));
}

#[test]
fn a_remote_failure_names_machine_node_kind_and_frame() {
    let dir = tempfile::tempdir().unwrap();
    let recording = dir.path().join("office0");
    common::copy_tree(&common::replica_sample(), &recording);
    std::fs::remove_file(recording.join("results/depth000002.png")).unwrap();
    let (mapper, sensor) = (dir.path().join("mapper"), dir.path().join("sensor"));
    let input = format!("frames.path={}", recording.display());
    let ((m, m_err), (s, s_err)) = run_pair(
        "graphs/distributed-2.yaml",
        ("mapper", &mapper),
        ("sensor", &sensor),
        &["--set", "masks.stride=8", "--set", &input],
    );
    assert_eq!(s, Some(1), "sensor: {s_err}");
    assert_eq!(m, Some(1), "mapper: {m_err}");
    assert!(
        m_err
            .contains("node `frames` (frame_source/replica) on machine `sensor` failed at frame 2")
            && m_err.contains("depth000002.png"),
        "mapper: {m_err}\nSENSOR: {s_err}"
    );
    // Nothing lost: the mapper still wrote the map of the frames before the failure.
    assert!(mapper.join("map.c3d").exists());
}

#[test]
fn running_a_machine_the_graph_does_not_name_is_an_error() {
    let (code, _, stderr) = common::run_core3d(&[
        "run",
        "graphs/distributed-2.yaml",
        "--machine",
        "gpu9",
        "--peer-timeout",
        "1",
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr
            .contains("no node is placed on machine `gpu9`; the graph's machines: mapper, sensor"),
        "{stderr}"
    );
}

fn problems(yaml: &str) -> String {
    let spec = core3d::graph::parse_graph(yaml, Path::new("placed.yaml")).unwrap();
    match core3d::graph::validate(&spec, &core3d::builtin::registry()) {
        Ok(_) => String::new(),
        Err(error) => error.to_string(),
    }
}

const HEAD: &str = "name: placed\nmachines: [a, b]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n";

#[test]
fn the_bundled_distributed_graphs_validate() {
    for file in [
        "graphs/distributed-2.yaml",
        "graphs/distributed-replicas.yaml",
    ] {
        let (code, stdout, stderr) = common::run_core3d(&["validate", file]);
        assert_eq!(code, 0, "{file}: {stderr}");
        assert!(stdout.contains("ok"), "{stdout}");
    }
}

#[test]
fn placements_are_validated() {
    let unknown = problems(&format!(
        "{HEAD}  - id: drop\n    operator: util/discard_frames\n    machine: c\n    inputs: {{frames: frames/frames}}\n"
    ));
    assert!(
        unknown.contains("placed.yaml:9")
            && unknown.contains("unknown machine `c`; the graph's machines: a, b"),
        "{unknown}"
    );

    let partial = problems(&format!(
        "{HEAD}  - id: drop\n    operator: util/discard_frames\n    inputs: {{frames: frames/frames}}\n"
    ));
    assert!(
        partial.contains("node has no `machine:`, but other nodes are placed"),
        "{partial}"
    );

    let bad_name =
        problems("nodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: 'gpu*'\n");
    assert!(
        bad_name.contains("machine name `gpu*` is not allowed"),
        "{bad_name}"
    );
}

#[test]
fn spread_replicas_are_validated() {
    let base = "name: placed\nmachines: [a, b]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n  - id: masks\n    operator: mask_generator/geometric\n    machine: a\n    inputs: {frames: frames/frames}\n  - id: segments\n    operator: back_projector/dbscan\n    inputs: {masks: masks/masks}\n";
    let stateful = problems(&format!(
        "{base}    machine: a\n  - id: merge\n    operator: merger/iov\n    inputs: {{segments: segments/segments}}\n    replicas: {{a: 1, b: 1}}\n"
    ));
    assert!(
        stateful.contains(
            "`merger/iov` is stateful and cannot be spread over machines (replicas: {a: 1, b: 1})"
        ),
        "{stateful}"
    );
    assert_eq!(stateful.matches("is stateful").count(), 1, "{stateful}");

    let unknown = problems(&format!("{base}    replicas: {{a: 1, z: 2}}\n"));
    assert!(unknown.contains("unknown machine `z`"), "{unknown}");

    let zero = problems(&format!("{base}    replicas: {{a: 1, b: 0}}\n"));
    assert!(
        zero.contains("replicas on machine `b` must be at least 1"),
        "{zero}"
    );

    let both = problems(&format!(
        "{base}    machine: a\n    replicas: {{a: 1, b: 1}}\n"
    ));
    assert!(both.contains("takes no `machine:`"), "{both}");

    let chained = base.replace(
        "    machine: a\n    inputs: {frames: frames/frames}\n",
        "    inputs: {frames: frames/frames}\n    replicas: {a: 1, b: 1}\n",
    ) + "    replicas: {a: 1, b: 1}\n";
    let chained = problems(&chained);
    assert!(
        chained.contains("its input comes from `masks`, which is spread over machines too"),
        "{chained}"
    );
}

#[test]
fn a_spread_map_of_any_total_is_rejected_on_sources_and_stateful_nodes() {
    // `{a: 1}` totals one worker, which the plain replica check lets through.
    let source = problems(
        "name: placed\nmachines: [a]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    replicas: {a: 1}\n  - id: masks\n    operator: mask_generator/geometric\n    machine: a\n    inputs: {frames: frames/frames}\n",
    );
    assert!(
        source.contains(
            "`frame_source/blank` is a source and cannot be spread over machines (replicas: {a: 1})"
        ),
        "{source}"
    );

    let base = "name: placed\nmachines: [a, b]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n  - id: masks\n    operator: mask_generator/geometric\n    machine: a\n    inputs: {frames: frames/frames}\n  - id: segments\n    operator: back_projector/dbscan\n    machine: a\n    inputs: {masks: masks/masks}\n";
    let stateful = problems(&format!(
        "{base}  - id: merge\n    operator: merger/iov\n    inputs: {{segments: segments/segments}}\n    replicas: {{b: 1}}\n"
    ));
    assert!(
        stateful.contains(
            "`merger/iov` is stateful and cannot be spread over machines (replicas: {b: 1})"
        ),
        "{stateful}"
    );
}

#[test]
fn a_spread_node_with_several_inputs_is_rejected_whatever_its_kind() {
    // `pair/frame_segments` reads two inputs; a spread worker would be fed only the first.
    let yaml = "name: placed\nmachines: [a, b]\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: a\n  - id: masks\n    operator: mask_generator/geometric\n    machine: a\n    inputs: {frames: frames/frames}\n  - id: segments\n    operator: back_projector/dbscan\n    machine: a\n    inputs: {masks: masks/masks}\n  - id: pair\n    operator: pair/frame_segments\n    inputs: {frames: frames/frames, segments: segments/segments}\n    replicas: {b: 1}\n";
    let several = problems(yaml);
    assert!(
        several.contains("a node spread over machines takes exactly one wired input (2 are wired)"),
        "{several}"
    );
}

#[test]
fn without_a_machines_list_a_misspelt_machine_fails_fast_with_the_graph_s_machines() {
    // No `machines:` list, so validation cannot catch `mappr`; `--machine mapper` must not
    // wait for peers (default peer timeout 30 s) but name the machines the nodes use.
    let dir = std::env::temp_dir().join(format!("core3d-typo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let graph = dir.join("typo.yaml");
    std::fs::write(
        &graph,
        "name: typo\nnodes:\n  - id: frames\n    operator: frame_source/blank\n    machine: sensor\n  - id: masks\n    operator: mask_generator/geometric\n    machine: mappr\n    inputs: {frames: frames/frames}\n",
    )
    .unwrap();
    let started = std::time::Instant::now();
    let (code, _, stderr) =
        common::run_core3d(&["run", graph.to_str().unwrap(), "--machine", "mapper"]);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr
            .contains("no node is placed on machine `mapper`; the graph's machines: mappr, sensor"),
        "{stderr}"
    );
    // hang bound: a bad placement fails before any waiting for peers.
    assert!(started.elapsed() < Duration::from_secs(10), "{stderr}");
}

#[test]
fn an_infinite_or_huge_peer_timeout_is_a_clear_error_not_a_panic() {
    for bad in ["inf", "1e20", "-1", "NaN"] {
        let (code, _, stderr) = common::run_core3d(&[
            "run",
            "graphs/distributed-2.yaml",
            "--machine",
            "sensor",
            &format!("--peer-timeout={bad}"),
        ]);
        assert_eq!(code, 2, "{bad}: {stderr}");
        assert!(
            stderr.contains("--peer-timeout") && stderr.contains("out of range"),
            "{bad}: {stderr}"
        );
    }
}
