//! A recording session: edges hand their messages (as `Arc`s) to a recorder thread, which
//! encodes them with the codec, adds the Foxglove channels and writes the MCAP file, so the
//! pipeline's own threads pay only for a queue push.

use crate::error::RecordingError;
use crate::foxglove;
use crate::writer::McapRecorder;
use core3d_api::{AnyMessage, Frame, MaskSet, MessageType};
use std::collections::HashMap;
use std::path::Path;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// Messages waiting for the recorder thread; beyond this the producing edge waits.
const QUEUE: usize = 64;

/// Receives what the recorder writes besides the file (the live view).
pub trait Observer: Send {
    /// A Foxglove channel the run will publish (called for each before the first message).
    fn plan(&mut self, topic: &str, schema: foxglove::FoxgloveSchema);
    /// A message on a Foxglove channel, as written to the file.
    fn foxglove(
        &mut self,
        topic: &str,
        schema: foxglove::FoxgloveSchema,
        time_ns: u64,
        data: &[u8],
    );
}

/// A tapped edge: the topic `/NODE/PORT` and its message type.
#[derive(Clone, Debug)]
pub struct Edge {
    pub topic: String,
    pub message_type: MessageType,
}

enum Job {
    /// A new edge: its Foxglove channels are announced to the observer.
    Edge(usize),
    Message {
        edge: usize,
        seq: u64,
        data: AnyMessage,
    },
}

/// The producer side of a recording: one `Edge` id per tapped port, `record` per message.
#[derive(Clone)]
pub struct RecordingSession {
    sender: SyncSender<Job>,
    edges: Arc<Mutex<Vec<Edge>>>,
    /// Whether to add the Foxglove visualisation channels.
    pub foxglove: bool,
}

/// The recorder thread; `finish` closes the file and returns what it wrote.
pub struct RecordingHandle {
    thread: JoinHandle<Result<RecordingSummary, RecordingError>>,
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default)]
pub struct RecordingSummary {
    pub messages: u64,
    pub bytes: u64,
}

impl RecordingSession {
    /// Creates the file (none for a live view alone) and starts the recorder thread.
    pub fn start(
        path: Option<&Path>,
        foxglove: bool,
        observer: Option<Box<dyn Observer>>,
    ) -> Result<(Self, RecordingHandle), RecordingError> {
        let recorder = path.map(McapRecorder::create).transpose()?;
        let (sender, receiver) = sync_channel(QUEUE);
        let edges = Arc::new(Mutex::new(Vec::new()));
        let thread_edges = edges.clone();
        let thread = std::thread::Builder::new()
            .name("core3d-recorder".into())
            .spawn(move || record_loop(recorder, receiver, thread_edges, foxglove, observer))
            .map_err(|e| RecordingError::io(path.unwrap_or(Path::new("recording")), e))?;
        Ok((
            Self {
                sender,
                edges,
                foxglove,
            },
            RecordingHandle { thread },
        ))
    }

    /// Registers an edge; the returned id goes with each of its messages.
    pub fn edge(&self, topic: String, message_type: MessageType) -> usize {
        let mut edges = self.edges.lock().unwrap_or_else(|p| p.into_inner());
        edges.push(Edge {
            topic,
            message_type,
        });
        let id = edges.len() - 1;
        let _ = self.sender.send(Job::Edge(id));
        id
    }

    /// Queues one message of `edge`. A recorder that has stopped (its error is reported by
    /// `finish`) no longer holds the pipeline up.
    pub fn record(&self, edge: usize, seq: u64, data: &AnyMessage) {
        let _ = self.sender.send(Job::Message {
            edge,
            seq,
            data: data.clone(),
        });
    }
}

impl RecordingHandle {
    /// Waits for every queued message to be written (all sessions must be dropped first) and
    /// closes the file.
    pub fn finish(self) -> Result<RecordingSummary, RecordingError> {
        match self.thread.join() {
            Ok(result) => result,
            Err(_) => Err(RecordingError::Content {
                path: "recording".into(),
                message: "the recorder thread panicked".into(),
            }),
        }
    }
}

/// The time of a message: its frame's timestamp. Messages that carry no frame take the time of
/// the frame with the same `seq`, or the latest time seen.
struct Clock {
    by_seq: HashMap<u64, u64>,
    latest: u64,
}

impl Clock {
    fn time_of(&mut self, seq: u64, data: &AnyMessage) -> u64 {
        let frame = data
            .downcast_ref::<Frame>()
            .or_else(|| data.downcast_ref::<MaskSet>().map(|m| m.frame.as_ref()));
        if let Some(frame) = frame {
            let time = seconds_to_ns(frame.timestamp_s);
            self.by_seq.insert(seq, time);
            self.latest = self.latest.max(time);
            return time;
        }
        self.by_seq.get(&seq).copied().unwrap_or(self.latest)
    }
}

pub fn seconds_to_ns(seconds: f64) -> u64 {
    if seconds.is_finite() && seconds > 0.0 {
        (seconds * 1e9).round() as u64
    } else {
        0
    }
}

fn record_loop(
    mut recorder: Option<McapRecorder>,
    receiver: Receiver<Job>,
    edges: Arc<Mutex<Vec<Edge>>>,
    foxglove: bool,
    mut observer: Option<Box<dyn Observer>>,
) -> Result<RecordingSummary, RecordingError> {
    let mut clock = Clock {
        by_seq: HashMap::new(),
        latest: 0,
    };
    let mut summary = RecordingSummary::default();
    let mut channel_of_edge: HashMap<usize, u16> = HashMap::new();
    for job in receiver {
        let (edge, seq, data) = match job {
            Job::Edge(edge) => {
                let spec = edges
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .get(edge)
                    .cloned();
                if let (Some(observer), Some(spec)) = (observer.as_mut(), spec) {
                    for (suffix, schema) in foxglove::viz_channels(spec.message_type.name) {
                        observer.plan(&format!("{}/{suffix}", spec.topic), *schema);
                    }
                }
                continue;
            }
            Job::Message { edge, seq, data } => (edge, seq, data),
        };
        let Some(edge_spec) = edges
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get(edge)
            .cloned()
        else {
            continue;
        };
        let time = clock.time_of(seq, &data);
        if let Some(recorder) = recorder.as_mut() {
            let channel = match channel_of_edge.get(&edge) {
                Some(&channel) => channel,
                None => {
                    let channel = recorder.core3d_channel(
                        &edge_spec.topic,
                        edge_spec.message_type.name,
                        edge_spec.message_type.version,
                    )?;
                    channel_of_edge.insert(edge, channel);
                    channel
                }
            };
            let bytes = edge_spec.message_type.encode(&data).map_err(|e| {
                RecordingError::content(recorder.path(), format!("{}: {e}", edge_spec.topic))
            })?;
            recorder.write(channel, time, &bytes)?;
            summary.messages += 1;
            summary.bytes += bytes.len() as u64;
        }
        let file_viz = foxglove && recorder.is_some();
        if file_viz || observer.is_some() {
            for viz in foxglove::viz_messages(&data, time) {
                let topic = format!("{}/{}", edge_spec.topic, viz.suffix);
                if let (true, Some(recorder)) = (file_viz, recorder.as_mut()) {
                    let channel = recorder.foxglove_channel(&topic, viz.schema)?;
                    recorder.write(channel, time, &viz.data)?;
                    summary.messages += 1;
                    summary.bytes += viz.data.len() as u64;
                }
                if let Some(observer) = observer.as_mut() {
                    observer.foxglove(&topic, viz.schema, time, &viz.data);
                }
            }
        }
    }
    if let Some(recorder) = recorder.as_mut() {
        recorder.finish()?;
    }
    Ok(summary)
}
