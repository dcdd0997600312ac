//! A remote edge: a bounded, ordered, lossless channel across the link.
//!
//! Flow control is by credit. The consumer publishes on the stream's credit key how many
//! samples it has taken and handed on (`consumed`, a running count, so a repeated or late
//! credit is harmless) and its `window`; it repeats the credit every [`CREDIT_REFRESH`] while
//! it waits. The producer may send sample number `n` (data or end, counted from 0) only once
//! `n < consumed + window`. The window is the receiver's: it sized its queue for it, so the
//! sender obeys what the receiver announces, whatever capacity the sending process runs with.
//! So at most `window` samples are ever in flight or queued at the consumer, whatever Zenoh's
//! own queues do, and a slow consumer makes the producer wait. The first credit also tells
//! the producer that the consumer is subscribed, so nothing is put before it can be received.
//! At the end the producer sends an end sample and waits until it is consumed.

use crate::error::TransportError;
use crate::keys::StreamKeys;
use crate::peer::{Peer, Shared};
use crate::wire::{self, Frame};
use std::io::Write;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};
use zenoh::bytes::ZBytes;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::Wait;

/// How often a waiting consumer repeats its credit.
pub const CREDIT_REFRESH: Duration = Duration::from_millis(200);
/// How often a waiting side looks at the peer's liveliness and status.
const POLL: Duration = Duration::from_millis(50);

/// What a send achieved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sent {
    Delivered,
    /// The consuming machine failed or stopped: it will take nothing more.
    ConsumerStopped,
}

#[derive(Default)]
struct Credit {
    /// Whether any credit arrived (the consumer is subscribed).
    seen: bool,
    consumed: u64,
    /// The window the consumer announced last.
    window: u64,
    /// A credit sample that could not be read.
    bad: Option<String>,
}

/// The producing end of a remote edge.
pub struct RemoteSender {
    shared: Arc<Shared>,
    consumer: String,
    keys: StreamKeys,
    publisher: Publisher<'static>,
    credit: Arc<(Mutex<Credit>, Condvar)>,
    _credit_subscriber: Subscriber<()>,
    /// Samples sent so far (data and end).
    sent: u64,
    created: Instant,
    /// Time spent waiting for credit so far.
    waited: Duration,
}

impl RemoteSender {
    pub(crate) fn declare(
        peer: &Peer,
        keys: StreamKeys,
        consumer: &str,
    ) -> Result<RemoteSender, TransportError> {
        let publisher = peer
            .session
            .declare_publisher(keys.data.clone())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(TransportError::zenoh)?;
        let credit: Arc<(Mutex<Credit>, Condvar)> = Arc::default();
        let on_credit = credit.clone();
        let credit_key = keys.credit.clone();
        let credit_subscriber = peer
            .session
            .declare_subscriber(keys.credit.clone())
            .callback(move |sample| {
                let (lock, changed) = &*on_credit;
                let mut credit = lock.lock().unwrap_or_else(|poison| poison.into_inner());
                match wire::decode_credit(&sample.payload().to_bytes()) {
                    Ok(announced) => {
                        credit.seen = true;
                        credit.consumed = credit.consumed.max(announced.consumed);
                        credit.window = announced.window;
                    }
                    Err(error) => {
                        credit.bad.get_or_insert(format!("{credit_key}: {error}"));
                    }
                }
                changed.notify_all();
            })
            .wait()
            .map_err(TransportError::zenoh)?;
        Ok(RemoteSender {
            shared: peer.shared.clone(),
            consumer: consumer.to_string(),
            keys,
            publisher,
            credit,
            _credit_subscriber: credit_subscriber,
            sent: 0,
            created: Instant::now(),
            waited: Duration::ZERO,
        })
    }

    pub fn key(&self) -> &str {
        &self.keys.data
    }

    /// The window the consumer announced (`None` before its first credit).
    pub fn window(&self) -> Option<u64> {
        let credit = self.credit.0.lock().unwrap_or_else(|p| p.into_inner());
        credit.seen.then_some(credit.window)
    }

    /// How long the sends so far waited for credit, in total.
    pub fn waited(&self) -> Duration {
        self.waited
    }

    /// Waits until the consumer has taken enough samples for sample number `self.sent` to fit
    /// its window (`ahead = 1`), or until it has taken them all (`ahead = 0`, after the end).
    fn wait_credit(&mut self, ahead: u64) -> Result<Sent, TransportError> {
        let started = Instant::now();
        let outcome = self.wait_consumed(|credit| {
            if ahead == 0 {
                credit.consumed >= self.sent
            } else {
                self.sent < credit.consumed.saturating_add(credit.window)
            }
        });
        self.waited += started.elapsed();
        outcome
    }

    /// Waits until `ready` holds for the consumer's latest credit.
    fn wait_consumed(&self, ready: impl Fn(&Credit) -> bool) -> Result<Sent, TransportError> {
        let (lock, changed) = &*self.credit;
        let mut credit = lock.lock().unwrap_or_else(|poison| poison.into_inner());
        loop {
            if let Some(message) = &credit.bad {
                return Err(TransportError::BadSample {
                    key: self.keys.credit.clone(),
                    machine: self.consumer.clone(),
                    message: message.clone(),
                });
            }
            if credit.seen && ready(&credit) {
                return Ok(Sent::Delivered);
            }
            // Before liveliness: a consumer that stopped and then exited left on purpose.
            if self.shared.is_stopping(&self.consumer) {
                self.shared.cut_short(&self.consumer);
                return Ok(Sent::ConsumerStopped);
            }
            self.shared.check_alive(&self.consumer)?;
            if !credit.seen && self.created.elapsed() > self.shared.peer_timeout {
                return Err(TransportError::PeerTimeout {
                    machine: self.consumer.clone(),
                    what: format!("nothing subscribed to `{}`", self.keys.data),
                    timeout: self.shared.peer_timeout,
                });
            }
            credit = changed
                .wait_timeout(credit, POLL)
                .unwrap_or_else(|poison| poison.into_inner())
                .0;
        }
    }

    fn put(&mut self, bytes: impl Into<ZBytes>) -> Result<Sent, TransportError> {
        if self.wait_credit(1)? == Sent::ConsumerStopped {
            return Ok(Sent::ConsumerStopped);
        }
        self.publisher
            .put(bytes)
            .wait()
            .map_err(TransportError::zenoh)?;
        self.sent += 1;
        Ok(Sent::Delivered)
    }

    /// Sends one message (codec bytes) of frame `seq`, waiting for credit first. The header
    /// and the payload travel as two slices of one sample: the payload is not copied here.
    pub fn send(&mut self, seq: u64, payload: Vec<u8>) -> Result<Sent, TransportError> {
        let mut sample = ZBytes::writer();
        sample
            .write_all(&wire::encode_data(self.sent, seq, &[]))
            .map_err(TransportError::zenoh)?;
        sample.append(ZBytes::from(payload));
        self.put(sample.finish())
    }

    /// Sends the end of the stream and waits until the consumer has taken it.
    pub fn finish(&mut self) -> Result<Sent, TransportError> {
        let count = self.sent;
        if self.put(wire::encode_end(count))? == Sent::ConsumerStopped {
            return Ok(Sent::ConsumerStopped);
        }
        self.wait_credit(0)
    }
}

/// What [`RemoteReceiver::recv`] got.
#[derive(Debug, PartialEq, Eq)]
pub enum Received {
    Message { seq: u64, payload: Vec<u8> },
    End,
}

/// The first `DATA_HEADER_LEN` bytes of a sample (fewer when it is shorter) and the rest.
fn split_header(bytes: &ZBytes) -> (Vec<u8>, Vec<u8>) {
    let mut head = Vec::with_capacity(wire::DATA_HEADER_LEN);
    let mut body = Vec::with_capacity(bytes.len().saturating_sub(wire::DATA_HEADER_LEN));
    for slice in bytes.slices() {
        let take = (wire::DATA_HEADER_LEN - head.len()).min(slice.len());
        head.extend_from_slice(&slice[..take]);
        body.extend_from_slice(&slice[take..]);
    }
    (head, body)
}

/// The consuming end of a remote edge.
pub struct RemoteReceiver {
    shared: Arc<Shared>,
    producer: String,
    keys: StreamKeys,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    credit_publisher: Publisher<'static>,
    /// The window this receiver announces (its queue is sized for it).
    window: u64,
    /// Samples taken and handed on.
    consumed: u64,
    /// Whether the last sample returned is still to be acknowledged.
    unacknowledged: bool,
    last_credit: Option<Instant>,
}

impl RemoteReceiver {
    pub(crate) fn declare(
        peer: &Peer,
        keys: StreamKeys,
        producer: &str,
        window: u64,
    ) -> Result<RemoteReceiver, TransportError> {
        // Credit bounds what can arrive to `window` samples, so this queue never fills up
        // and never stalls the session's other traffic.
        let capacity = usize::try_from(window.max(1))
            .unwrap_or(usize::MAX)
            .saturating_add(2);
        let subscriber = peer
            .session
            .declare_subscriber(keys.data.clone())
            .with(zenoh::handlers::FifoChannel::new(capacity))
            .wait()
            .map_err(TransportError::zenoh)?;
        let credit_publisher = peer
            .session
            .declare_publisher(keys.credit.clone())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(TransportError::zenoh)?;
        Ok(RemoteReceiver {
            shared: peer.shared.clone(),
            producer: producer.to_string(),
            keys,
            subscriber,
            credit_publisher,
            window: window.max(1),
            consumed: 0,
            unacknowledged: false,
            last_credit: None,
        })
    }

    pub fn key(&self) -> &str {
        &self.keys.data
    }

    fn publish_credit(&mut self) -> Result<(), TransportError> {
        self.credit_publisher
            .put(wire::encode_credit(wire::Credit {
                consumed: self.consumed,
                window: self.window,
            }))
            .wait()
            .map_err(TransportError::zenoh)?;
        self.last_credit = Some(Instant::now());
        Ok(())
    }

    fn bad(&self, message: impl std::fmt::Display) -> TransportError {
        TransportError::BadSample {
            key: self.keys.data.clone(),
            machine: self.producer.clone(),
            message: message.to_string(),
        }
    }

    /// The next message, in order, or the end of the stream. Taking a message acknowledges the
    /// one before it (it has been handed on), which gives the producer credit.
    pub fn recv(&mut self) -> Result<Received, TransportError> {
        if self.unacknowledged {
            self.unacknowledged = false;
            self.consumed += 1;
            self.publish_credit()?;
        }
        loop {
            if self
                .last_credit
                .is_none_or(|at| at.elapsed() >= CREDIT_REFRESH)
            {
                self.publish_credit()?;
            }
            let sample = self
                .subscriber
                .recv_timeout(POLL)
                .map_err(TransportError::zenoh)?;
            let Some(sample) = sample else {
                self.shared.check_alive(&self.producer)?;
                continue;
            };
            // One copy out of Zenoh's buffers: the header apart, the payload into its own Vec.
            let (head, body) = split_header(sample.payload());
            let frame = wire::decode_frame(&head).map_err(|e| self.bad(e))?;
            return match frame {
                Frame::End { .. } if !body.is_empty() => {
                    Err(self.bad(wire::WireError::TrailingBytes(body.len())))
                }
                Frame::Data { index, seq, .. } => {
                    if index != self.consumed {
                        return Err(self.bad(format!(
                            "message #{index} arrived where #{} was due (lost or reordered)",
                            self.consumed
                        )));
                    }
                    self.unacknowledged = true;
                    Ok(Received::Message { seq, payload: body })
                }
                Frame::End { count } => {
                    if count != self.consumed {
                        return Err(self.bad(format!(
                            "the stream ended after {count} messages, but {} arrived",
                            self.consumed
                        )));
                    }
                    self.consumed += 1;
                    self.publish_credit()?;
                    Ok(Received::End)
                }
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_is_split_off_across_slices() {
        // A 22-byte header split 3 + 19 + the first payload byte, then the rest of the payload.
        let sample = wire::encode_data(5, 9, b"abc");
        let mut bytes = ZBytes::writer();
        bytes.append(ZBytes::from(sample[..3].to_vec()));
        bytes.append(ZBytes::from(sample[3..23].to_vec()));
        bytes.append(ZBytes::from(sample[23..].to_vec()));
        let (head, body) = split_header(&bytes.finish());
        assert_eq!(head, sample[..wire::DATA_HEADER_LEN]);
        assert_eq!(body, b"abc");
        let (head, body) = split_header(&ZBytes::from(b"C3DT".to_vec()));
        assert_eq!((head.as_slice(), body.len()), (&b"C3DT"[..], 0));
    }
}
