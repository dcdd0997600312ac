//! Plain Zenoh put/subscribe with no core3d protocol on top: the baseline of
//! `core3d bench zenoh`. Two peer sessions in this process joined over `endpoint` (a
//! `tcp/127.0.0.1:PORT`), a `Block` publisher and a subscriber with a small FIFO, so the
//! link's own backpressure is all that bounds it.

use crate::config::NetworkOptions;
use crate::error::TransportError;
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;
use zenoh::qos::CongestionControl;
use zenoh::Wait;

/// How long `count` puts of `payload` take from the first put until the subscriber has
/// received the last one.
pub fn put_subscribe(
    endpoint: &str,
    payload: &[u8],
    count: u64,
) -> Result<Duration, TransportError> {
    let listener = NetworkOptions {
        listen: vec![endpoint.to_string()],
        ..NetworkOptions::default()
    };
    let connector = NetworkOptions {
        connect: vec![endpoint.to_string()],
        ..NetworkOptions::default()
    };
    let receiving = zenoh::open(listener.zenoh_config()?)
        .wait()
        .map_err(TransportError::zenoh)?;
    let sending = zenoh::open(connector.zenoh_config()?)
        .wait()
        .map_err(TransportError::zenoh)?;
    let key = "core3d/bench/raw";
    let subscriber = receiving
        .declare_subscriber(key)
        .with(zenoh::handlers::FifoChannel::new(4))
        .wait()
        .map_err(TransportError::zenoh)?;
    let publisher = sending
        .declare_publisher(key)
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(TransportError::zenoh)?;
    // Samples put before the subscriber is matched are lost: warm up until one arrives.
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        publisher
            .put(b"warm-up".to_vec())
            .wait()
            .map_err(TransportError::zenoh)?;
        let sample = subscriber
            .recv_timeout(Duration::from_millis(20))
            .map_err(TransportError::zenoh)?;
        if sample.is_some() {
            break;
        }
        if Instant::now() > deadline {
            return Err(TransportError::Zenoh(
                "the raw Zenoh subscriber never matched".into(),
            ));
        }
    }
    while subscriber
        .try_recv()
        .map_err(TransportError::zenoh)?
        .is_some()
    {}
    let started = Instant::now();
    let expected = payload.len();
    let received = std::thread::scope(|scope| {
        let receiver = scope.spawn(|| -> Result<u64, TransportError> {
            let mut received = 0;
            while received < count {
                let sample = subscriber
                    .recv_timeout(Duration::from_secs(10))
                    .map_err(TransportError::zenoh)?
                    .ok_or_else(|| TransportError::Zenoh("raw Zenoh stalled".into()))?;
                if sample.payload().len() == expected {
                    received += 1;
                }
            }
            Ok(received)
        });
        // One buffer shared by every put (a clone is a reference count), as core3d's sender
        // puts the encoded message it already holds: no copy per put in either.
        let shared = ZBytes::from(payload.to_vec());
        for _ in 0..count {
            publisher
                .put(shared.clone())
                .wait()
                .map_err(TransportError::zenoh)?;
        }
        receiver
            .join()
            .unwrap_or_else(|_| Err(TransportError::Zenoh("receiver panicked".into())))
    })?;
    let elapsed = started.elapsed();
    debug_assert_eq!(received, count);
    let _ = sending.close().wait();
    let _ = receiving.close().wait();
    Ok(elapsed)
}
