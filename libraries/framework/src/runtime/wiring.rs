//! Channels between nodes: one bounded inbound queue per node, and a fan-out per output port
//! that hands the same `Arc` to every consumer.

use super::tap::TapProbe;
use core3d_api::{AnyMessage, Disconnected, OutputSink};
use crossbeam_channel::Sender;
use std::time::{Duration, Instant};

/// A message on its way into a node.
pub(crate) struct Delivery {
    /// Input port index of the receiving node.
    pub(crate) port: usize,
    pub(crate) seq: u64,
    pub(crate) data: AnyMessage,
    /// Emitted at the end of the stream (from `finish`, or while handling such a message):
    /// an interrupted run still delivers these, and drops the rest of what is queued.
    pub(crate) closing: bool,
}

struct Target {
    sender: Sender<Delivery>,
    port: usize,
    open: bool,
}

/// The outputs of one node: for each output port, the inbound queues it feeds.
pub(crate) struct Fanout {
    ports: Vec<Vec<Target>>,
    /// Per output port, what sees its messages besides the consumers (a recorder).
    taps: Vec<Option<TapProbe>>,
    pub(crate) blocked: Duration,
    /// Whether what is sent now is end-of-stream output (see [`Delivery::closing`]).
    pub(crate) closing: bool,
}

impl Fanout {
    pub(crate) fn new(port_count: usize) -> Self {
        Self {
            ports: (0..port_count).map(|_| Vec::new()).collect(),
            taps: (0..port_count).map(|_| None).collect(),
            blocked: Duration::ZERO,
            closing: false,
        }
    }

    pub(crate) fn connect(&mut self, port: usize, sender: Sender<Delivery>, to_port: usize) {
        self.ports[port].push(Target {
            sender,
            port: to_port,
            open: true,
        });
    }

    pub(crate) fn set_tap(&mut self, port: usize, probe: TapProbe) {
        if let Some(slot) = self.taps.get_mut(port) {
            *slot = Some(probe);
        }
    }

    fn has_consumers(&self) -> bool {
        self.ports.iter().flatten().next().is_some()
    }

    fn any_open(&self) -> bool {
        self.ports.iter().flatten().any(|t| t.open)
    }
}

impl OutputSink for Fanout {
    fn send(&mut self, port: usize, seq: u64, data: AnyMessage) -> Result<(), Disconnected> {
        let started = Instant::now();
        if let Some(Some(probe)) = self.taps.get_mut(port) {
            probe(seq, &data);
        }
        if let Some(targets) = self.ports.get_mut(port) {
            for target in targets.iter_mut().filter(|t| t.open) {
                let delivery = Delivery {
                    port: target.port,
                    seq,
                    data: data.clone(),
                    closing: self.closing,
                };
                if target.sender.send(delivery).is_err() {
                    // That consumer stopped; the others still get the stream.
                    target.open = false;
                }
            }
        }
        self.blocked += started.elapsed();
        if self.has_consumers() && !self.any_open() {
            Err(Disconnected)
        } else {
            Ok(())
        }
    }
}
