//! Runtime behaviour with test operators registered from outside the operators crate:
//! order restoration, backpressure, failure handling, stopping, fan-out by reference.

use core3d::graph::{validate, GraphSpec, NodeSpec};
use core3d::runtime::{RunError, StopHandle};
use core3d::{run, Registry, RunOptions};
use core3d_api::{
    Input, Message, NodeInstance, Operator, OperatorDescriptor, OperatorError, Outputs, ParamDocs,
    Params, PortSpec, Source, SourceStatus,
};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Tokens alive right now, and the most ever alive at once (per test, via `Tracker`).
#[derive(Default)]
struct Tracker {
    alive: AtomicUsize,
    peak: AtomicUsize,
}

#[derive(Serialize, Deserialize)]
struct Token {
    index: u64,
    #[serde(with = "serde_bytes")]
    payload: Vec<u8>,
    #[serde(skip)]
    tracker: Option<Arc<Tracker>>,
}

impl Drop for Token {
    fn drop(&mut self) {
        if let Some(tracker) = &self.tracker {
            tracker.alive.fetch_sub(1, Ordering::SeqCst);
        }
    }
}

impl Message for Token {
    const NAME: &'static str = "test.Token";
    const VERSION: u16 = 1;
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
struct TestParams {
    /// tokens the counter emits
    count: u64,
    /// payload bytes carried by each token
    payload_bytes: usize,
    /// index of the token the jitter fails on with an error (null: none)
    fail_at: Option<u64>,
    /// index of the token the jitter panics on (null: none)
    panic_at: Option<u64>,
    /// milliseconds the recorders sleep per token
    sleep_ms: u64,
}

impl Params for TestParams {}

struct Counter {
    params: TestParams,
    next: u64,
    tracker: Arc<Tracker>,
}

impl Source for Counter {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        if self.next >= self.params.count {
            return Ok(SourceStatus::Exhausted);
        }
        let alive = self.tracker.alive.fetch_add(1, Ordering::SeqCst) + 1;
        self.tracker.peak.fetch_max(alive, Ordering::SeqCst);
        let token = Token {
            index: self.next,
            payload: vec![7; self.params.payload_bytes],
            tracker: Some(self.tracker.clone()),
        };
        outputs.send::<Token>("out", self.next, token)?;
        self.next += 1;
        Ok(SourceStatus::Continue)
    }
}

/// Passes tokens on; multiples of 4 are slow, so replicas finish out of order.
struct Jitter {
    completed: Arc<Mutex<Vec<u64>>>,
    params: TestParams,
}

impl Operator for Jitter {
    fn process(&mut self, input: &Input, outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let token = input.get::<Token>()?;
        if Some(token.index) == self.params.fail_at {
            return Err(OperatorError::invalid(format!(
                "token {} is cursed",
                token.index
            )));
        }
        if Some(token.index) == self.params.panic_at {
            panic!("token {} broke the operator", token.index);
        }
        if token.index % 4 == 0 {
            std::thread::sleep(Duration::from_millis(15));
        }
        self.completed.lock().unwrap().push(token.index);
        outputs.send::<Token>("out", input.seq, token)
    }
}

/// Records what it receives (indices and the Arc address), sleeping per message.
struct Recorder {
    seen: Arc<Mutex<Vec<(u64, usize)>>>,
    finished: Arc<AtomicBool>,
    sleep: Duration,
}

impl Operator for Recorder {
    fn process(&mut self, input: &Input, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        let token = input.get::<Token>()?;
        std::thread::sleep(self.sleep);
        let address = Arc::as_ptr(&token) as usize;
        self.seen.lock().unwrap().push((token.index, address));
        Ok(())
    }

    fn finish(&mut self, _outputs: &mut Outputs<'_>) -> Result<(), OperatorError> {
        self.finished.store(true, Ordering::SeqCst);
        Ok(())
    }
}

#[derive(Default, Clone)]
struct Probes {
    tracker: Arc<Tracker>,
    completed: Arc<Mutex<Vec<u64>>>,
    seen_a: Arc<Mutex<Vec<(u64, usize)>>>,
    seen_b: Arc<Mutex<Vec<(u64, usize)>>>,
    finished_a: Arc<AtomicBool>,
    finished_b: Arc<AtomicBool>,
}

fn registry(probes: &Probes) -> Registry {
    let mut registry = Registry::new();
    let tracker = probes.tracker.clone();
    registry
        .register(
            OperatorDescriptor::new::<TestParams, _>("test/counter", "counts", move |params, _| {
                Ok(NodeInstance::Source(Box::new(Counter {
                    params,
                    next: 0,
                    tracker: tracker.clone(),
                })))
            })
            .output(PortSpec::of::<Token>("out", "tokens")),
        )
        .unwrap();
    let completed = probes.completed.clone();
    registry
        .register(
            OperatorDescriptor::new::<TestParams, _>("test/jitter", "jitters", move |params, _| {
                Ok(NodeInstance::Operator(Box::new(Jitter {
                    completed: completed.clone(),
                    params,
                })))
            })
            .input(PortSpec::of::<Token>("in", "tokens"))
            .output(PortSpec::of::<Token>("out", "tokens"))
            .replicable(),
        )
        .unwrap();
    for (kind, seen, finished) in [
        (
            "test/record_a",
            probes.seen_a.clone(),
            probes.finished_a.clone(),
        ),
        (
            "test/record_b",
            probes.seen_b.clone(),
            probes.finished_b.clone(),
        ),
    ] {
        registry
            .register(
                OperatorDescriptor::new::<TestParams, _>(kind, "records", move |params, _| {
                    Ok(NodeInstance::Operator(Box::new(Recorder {
                        seen: seen.clone(),
                        finished: finished.clone(),
                        sleep: Duration::from_millis(params.sleep_ms),
                    })))
                })
                .input(PortSpec::of::<Token>("in", "tokens")),
            )
            .unwrap();
    }
    registry
}

fn indices(seen: &Mutex<Vec<(u64, usize)>>) -> Vec<u64> {
    seen.lock().unwrap().iter().map(|(i, _)| *i).collect()
}

#[test]
fn replicas_keep_frame_order() {
    let probes = Probes::default();
    let spec = GraphSpec::new("order")
        .node(NodeSpec::new("source", "test/counter").param("count", 40))
        .node(
            NodeSpec::new("jitter", "test/jitter")
                .input("in", "source/out")
                .replicas(4),
        )
        .node(NodeSpec::new("sink", "test/record_a").input("in", "jitter/out"));
    let graph = validate(&spec, &registry(&probes)).unwrap();
    let report = run(&graph, &RunOptions::default()).unwrap();
    assert_eq!(report.frames, 40);
    let completed = probes.completed.lock().unwrap().clone();
    assert_eq!(completed.len(), 40);
    // The replicas really finished out of order...
    assert!(completed.windows(2).any(|w| w[0] > w[1]), "{completed:?}");
    // ...and the sink still saw 0, 1, 2, ...
    assert_eq!(indices(&probes.seen_a), (0..40).collect::<Vec<_>>());
    let jitter = report.nodes.iter().find(|n| n.node == "jitter").unwrap();
    assert_eq!((jitter.replicas, jitter.messages), (4, 40));
}

#[test]
fn a_slow_sink_keeps_memory_bounded() {
    let probes = Probes::default();
    let spec = GraphSpec::new("backpressure")
        .node(
            NodeSpec::new("source", "test/counter")
                .param("count", 120)
                .param("payload_bytes", 1 << 20),
        )
        .node(NodeSpec::new("jitter", "test/jitter").input("in", "source/out"))
        .node(
            NodeSpec::new("sink", "test/record_a")
                .input("in", "jitter/out")
                .param("sleep_ms", 2),
        );
    let graph = validate(&spec, &registry(&probes)).unwrap();
    let report = run(
        &graph,
        &RunOptions {
            channel_capacity: Some(2),
            ..RunOptions::default()
        },
    )
    .unwrap();
    assert_eq!(indices(&probes.seen_a).len(), 120);
    // Two queues of 2 plus one message in hand per node: at most about 7 of the 120 1-MiB
    // tokens exist at once.
    let peak = probes.tracker.peak.load(Ordering::SeqCst);
    assert!(peak <= 8, "peak {peak} tokens alive");
    assert_eq!(probes.tracker.alive.load(Ordering::SeqCst), 0);
    let source = report.nodes.iter().find(|n| n.node == "source").unwrap();
    assert!(
        source.blocked_on_output > Duration::from_millis(50),
        "{source:?}"
    );
}

fn failing_graph(param: &str) -> GraphSpec {
    GraphSpec::new("failure")
        .node(NodeSpec::new("source", "test/counter").param("count", 1000))
        .node(
            NodeSpec::new("breaker", "test/jitter")
                .input("in", "source/out")
                .param(param, 10),
        )
        .node(NodeSpec::new("after", "test/record_a").input("in", "breaker/out"))
        .node(NodeSpec::new("beside", "test/record_b").input("in", "source/out"))
}

#[test]
fn an_operator_error_stops_the_run_and_flushes_the_rest() {
    let probes = Probes::default();
    let graph = validate(&failing_graph("fail_at"), &registry(&probes)).unwrap();
    let error = run(&graph, &RunOptions::default()).unwrap_err();
    let RunError::NodeFailed { failure, report } = &error else {
        panic!("expected a node failure, got {error}");
    };
    assert_eq!(failure.node, "breaker");
    assert_eq!(failure.kind, "test/jitter");
    assert_eq!(failure.seq, Some(10));
    assert!(failure.message.contains("token 10 is cursed"));
    assert_eq!(
        error.to_string(),
        "node `breaker` (test/jitter) failed at frame 10: token 10 is cursed"
    );
    // Everything before the failure reached the sink, and both sinks finished (flushed).
    assert_eq!(indices(&probes.seen_a), (0..10).collect::<Vec<_>>());
    assert!(probes.finished_a.load(Ordering::SeqCst));
    assert!(probes.finished_b.load(Ordering::SeqCst));
    // The source stopped early instead of producing all 1000 tokens.
    assert!(report.frames < 1000, "{} frames", report.frames);
    assert_eq!(probes.tracker.alive.load(Ordering::SeqCst), 0);
}

#[test]
fn an_operator_panic_is_reported_like_an_error() {
    let probes = Probes::default();
    let graph = validate(&failing_graph("panic_at"), &registry(&probes)).unwrap();
    let error = run(&graph, &RunOptions::default()).unwrap_err();
    let message = error.to_string();
    assert!(
        message.contains("operator panicked: token 10 broke the operator"),
        "{message}"
    );
    assert!(probes.finished_a.load(Ordering::SeqCst));
}

#[test]
fn a_stop_request_ends_the_run_gracefully() {
    let probes = Probes::default();
    let spec = GraphSpec::new("stop")
        .node(NodeSpec::new("source", "test/counter").param("count", 1_000_000))
        .node(
            NodeSpec::new("sink", "test/record_a")
                .input("in", "source/out")
                .param("sleep_ms", 1),
        );
    let graph = validate(&spec, &registry(&probes)).unwrap();
    let stop = StopHandle::new();
    let stopper = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            stop.request_stop();
        })
    };
    let report = run(
        &graph,
        &RunOptions {
            stop,
            ..RunOptions::default()
        },
    )
    .unwrap();
    stopper.join().unwrap();
    assert!(report.stopped_early);
    assert!(report.frames < 1_000_000);
    assert!(probes.finished_a.load(Ordering::SeqCst));
    // Whatever the source produced was delivered before the end.
    assert_eq!(indices(&probes.seen_a).len() as u64, report.frames);
}

#[test]
fn one_output_feeds_several_inputs_by_reference() {
    let probes = Probes::default();
    let spec = GraphSpec::new("fanout")
        .node(
            NodeSpec::new("source", "test/counter")
                .param("count", 20)
                .param("payload_bytes", 1000),
        )
        .node(NodeSpec::new("a", "test/record_a").input("in", "source/out"))
        .node(NodeSpec::new("b", "test/record_b").input("in", "source/out"));
    let graph = validate(&spec, &registry(&probes)).unwrap();
    run(&graph, &RunOptions::default()).unwrap();
    let a = probes.seen_a.lock().unwrap().clone();
    let b = probes.seen_b.lock().unwrap().clone();
    assert_eq!(a.len(), 20);
    // Same messages, at the same addresses: shared, not copied.
    assert_eq!(a, b);
}
