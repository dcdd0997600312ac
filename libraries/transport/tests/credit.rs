//! Credit flow control across two processes on 127.0.0.1: a fast producer in this test process
//! and a deliberately slow consumer in a child process (this same test binary, re-run as the
//! ignored test `slow_consumer_process`). The consumer logs, on the shared wall clock, when it
//! has handed each message on; the producer logs when each send returned. With a window `W`,
//! send `n` may only return after the consumer handed on message `n - W`, so the producer
//! never has more than `W` messages ahead of the consumer, and it spends its time waiting.

use core3d_test_support::{free_port, rerun_ignored_test};
use core3d_transport::{NetworkOptions, Peer, PeerStatus};
use std::process::Stdio;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

const GRAPH: &str = "credit";
const PATH: [&str; 3] = ["source", "out", "consumer"];

fn now_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_micros() as u64
}

fn options(listen: Option<&str>, connect: Option<&str>) -> NetworkOptions {
    NetworkOptions {
        listen: listen.into_iter().map(str::to_string).collect(),
        connect: connect.into_iter().map(str::to_string).collect(),
        peer_timeout: Duration::from_secs(20),
        ..NetworkOptions::default()
    }
}

/// What one run of the producer saw.
struct Run {
    window_seen: Option<u64>,
    /// When each send returned (wall clock, µs).
    returned: Vec<u64>,
    /// The sender's total credit wait after each send.
    waited: Vec<Duration>,
    /// When the consumer had handed each message on (wall clock, µs).
    done: Vec<u64>,
}

/// `count` messages to a consumer that announces `consumer_window` and takes `delay` over
/// each message.
fn run(consumer_window: u64, count: u64, delay: Duration) -> Run {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let peer = Peer::open(GRAPH, "producer", &options(Some(&endpoint), None)).unwrap();
    let child = rerun_ignored_test("slow_consumer_process")
        .env("CORE3D_CREDIT_ENDPOINT", &endpoint)
        .env("CORE3D_CREDIT_WINDOW", consumer_window.to_string())
        .env("CORE3D_CREDIT_DELAY_MS", delay.as_millis().to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut sender = peer.sender(&PATH, "consumer").unwrap();
    let mut returned = Vec::new();
    let mut waited = Vec::new();
    for n in 0..count {
        sender.send(n, n.to_le_bytes().to_vec()).unwrap();
        returned.push(now_us());
        waited.push(sender.waited());
    }
    let window_seen = sender.window();
    sender.finish().unwrap();
    let output = child.wait_with_output().unwrap();
    assert!(output.status.success(), "the consumer process failed");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let mut done = Vec::new();
    for line in stdout.lines().filter_map(|l| l.strip_prefix("DONE ")) {
        let (index, at) = line.split_once(' ').unwrap();
        assert_eq!(index.parse::<usize>().unwrap(), done.len(), "{stdout}");
        done.push(at.parse::<u64>().unwrap());
    }
    assert_eq!(done.len() as u64, count, "{stdout}");
    Run {
        window_seen,
        returned,
        waited,
        done,
    }
}

/// Checks the run against window `window` and consumer delay `delay`.
fn assert_held_at_the_window(run: &Run, window: usize, delay: Duration) {
    assert_eq!(run.window_seen, Some(window as u64));
    for (n, &returned) in run.returned.iter().enumerate() {
        // Messages handed on by the consumer when send `n` returned: n + 1 were sent.
        let consumed = run.done.iter().filter(|&&done| done <= returned).count();
        assert!(
            n + 1 - consumed.min(n + 1) <= window,
            "send #{n} returned with {} messages sent and only {consumed} handed on (window {window})",
            n + 1
        );
    }
    // The first `window` sends need no credit beyond the first: they all return before the
    // consumer has finished with its first message.
    let early = run.returned.iter().filter(|&&r| r < run.done[0]).count();
    assert_eq!(
        early, window,
        "sends returned before the first message was handed on"
    );
    // Every later send waits about one consumer delay: the producer's waiting grows.
    let total = *run.waited.last().unwrap();
    let after_window = total - run.waited[window - 1];
    let later = (run.returned.len() - window) as u32;
    assert!(
        after_window >= delay * later / 2,
        "the producer waited only {after_window:?} over {later} sends with a {delay:?} consumer"
    );
    for (n, pair) in run.waited.windows(2).enumerate().skip(window - 1) {
        assert!(
            pair[1] - pair[0] >= delay / 5,
            "send #{} past the window waited only {:?}",
            n + 1,
            pair[1] - pair[0]
        );
    }
}

#[test]
fn a_slow_consumer_in_another_process_holds_the_producer_at_its_window() {
    let delay = Duration::from_millis(100);
    let run = run(2, 8, delay);
    assert_held_at_the_window(&run, 2, delay);
}

/// The window is the receiver's: the sending side has no window of its own, and a consumer
/// that announces 5 lets exactly 5 ahead where one announcing 2 lets 2.
#[test]
fn the_sender_uses_the_window_the_receiver_announces() {
    let delay = Duration::from_millis(100);
    let wide = run(5, 9, delay);
    assert_held_at_the_window(&wide, 5, delay);
}

/// The consumer side of the runs above; does nothing unless started by them.
#[test]
#[ignore = "started as a child process by the credit tests"]
fn slow_consumer_process() {
    let Ok(endpoint) = std::env::var("CORE3D_CREDIT_ENDPOINT") else {
        eprintln!("slow_consumer_process: started by the other tests only");
        return;
    };
    let window: u64 = std::env::var("CORE3D_CREDIT_WINDOW")
        .unwrap()
        .parse()
        .unwrap();
    let delay = Duration::from_millis(
        std::env::var("CORE3D_CREDIT_DELAY_MS")
            .unwrap()
            .parse()
            .unwrap(),
    );
    let peer = Peer::open(GRAPH, "consumer", &options(None, Some(&endpoint))).unwrap();
    peer.wait_for(&["producer".to_string()]).unwrap();
    let mut receiver = peer.receiver(&PATH, "producer", window).unwrap();
    let mut index = 0u64;
    // Each `recv` hands the previous message on (acknowledges it), so "done" is logged just
    // before it.
    while let core3d_transport::Received::Message { seq, payload } = receiver.recv().unwrap() {
        assert_eq!((seq, payload), (index, index.to_le_bytes().to_vec()));
        std::thread::sleep(delay);
        println!("DONE {index} {}", now_us());
        index += 1;
    }
    peer.publish_status(&PeerStatus::Finished {
        machine: "consumer".into(),
    })
    .unwrap();
}
