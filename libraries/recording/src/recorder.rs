//! A recording session: edges hand their messages (as `Arc`s) to an encoder thread, which encodes
//! each with the codec (into a buffer the writer thread handed back) and builds the Foxglove
//! channels, and that hands the encoded messages to a writer thread, which compresses and writes
//! the MCAP file. The pipeline's own threads pay only for a queue push; the two recorder threads
//! share the rest, in the order the messages came, [`RECORDER_NICENESS`] steps below the graph's
//! priority (so they use the graph's idle time).

use crate::error::RecordingError;
use crate::foxglove;
use crate::writer::{ChannelSpec, ChunkCompression, McapFile};
use core3d_api::{AnyMessage, Frame, MaskSet, MessageType};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Messages waiting for the recorder thread; beyond this the producing edge waits.
const QUEUE: usize = 64;
/// Encoded messages (and channel declarations) waiting for the writer thread: a frame's
/// envelope is megabytes, so few; beyond this the encoder waits.
const FILE_QUEUE: usize = 8;
/// Written envelope buffers kept for the next envelopes: reused memory saves a page fault and
/// a cleared page every 4 KB of a frame's envelope, and each kept buffer holds the capacity of
/// the largest envelope it carried, so few.
const SPARE_BUFFERS: usize = 2;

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

/// A tapped edge: the topic `/NODE/PORT`, the prefix of its Foxglove channels (the topic
/// itself, or the channel group it draws into) and its message type.
#[derive(Clone, Debug)]
pub struct Edge {
    pub topic: String,
    pub viz_topic: String,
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
    /// The file, for errors ("recording" for a live view alone).
    path: PathBuf,
    encoder: JoinHandle<Result<EncoderTimes, RecordingError>>,
    /// None for a live view without a file.
    writer: Option<JoinHandle<Result<RecordingSummary, RecordingError>>>,
}

/// What a finished recording holds, and where the recorder's time went.
#[derive(Clone, Debug, Default)]
pub struct RecordingSummary {
    pub messages: u64,
    pub bytes: u64,
    pub times: RecorderTimes,
}

/// The recorder threads' time per step (wall time inside the step, which includes waiting
/// for a core when the machine is busy) and each thread's CPU time (from
/// `/proc/thread-self/schedstat`; zero where the system has none).
#[derive(Clone, Debug, Default)]
pub struct RecorderTimes {
    /// Encoding the codec envelopes.
    pub encode: Duration,
    /// Building the Foxglove messages (the file's and the live view's).
    pub foxglove: Duration,
    /// Writing the messages: compression, CRCs, the file writes.
    pub write: Duration,
    /// The last chunk and the summary section.
    pub finish: Duration,
    pub encoder_cpu: Duration,
    pub writer_cpu: Duration,
}

#[derive(Default)]
struct EncoderTimes {
    encode: Duration,
    foxglove: Duration,
    cpu: Duration,
}

/// The scheduling priority of the recorder threads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RecorderPriority {
    /// [`RECORDER_NICENESS`] steps below the thread that starts the recording (the default:
    /// in `core3d bench record` it cost less wall time than `Graph` whenever the machine had
    /// idle time, and the same, within the noise, when other processes kept it busy).
    #[default]
    Lowered,
    /// The same as the graph's threads (`core3d bench record` compares the two).
    Graph,
}

impl RecorderPriority {
    /// Sets the calling (recorder) thread's priority.
    fn apply(self) {
        if self == RecorderPriority::Lowered {
            lower_thread_priority();
        }
    }
}

/// How many nice steps below the calling thread the recorder runs (by default): where a recorder
/// thread and a graph thread want the same core, the graph's gets about 90% of it (Linux CFS
/// weights 1024 and 110), so the recorder fills the graph's idle time and catches up at the
/// end of the run (its queues hold `Arc`s, not copies).
pub const RECORDER_NICENESS: i32 = 10;

/// Lowers the calling thread's priority by [`RECORDER_NICENESS`] (Linux, where the nice value
/// is per thread; elsewhere the recorder runs at the graph's priority).
fn lower_thread_priority() {
    #[cfg(target_os = "linux")]
    {
        use rustix::process::{getpriority_process, setpriority_process};
        let thread = Some(rustix::thread::gettid());
        let lowered = getpriority_process(thread)
            .and_then(|nice| setpriority_process(thread, (nice + RECORDER_NICENESS).min(19)));
        if let Err(error) = lowered {
            tracing::debug!("recorder thread keeps its priority: {error}");
        }
    }
}

/// CPU time of the calling thread so far (Linux; zero where unavailable).
fn thread_cpu_time() -> Duration {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|text| text.split_whitespace().next()?.parse().ok())
        .map_or(Duration::ZERO, Duration::from_nanos)
}

impl RecordingSession {
    /// Creates the file (none for a live view alone) and starts the recorder thread.
    pub fn start(
        path: Option<&Path>,
        compression: ChunkCompression,
        priority: RecorderPriority,
        foxglove: bool,
        observer: Option<Box<dyn Observer>>,
    ) -> Result<(Self, RecordingHandle), RecordingError> {
        let recorder = path
            .map(|path| McapFile::create(path, compression))
            .transpose()?;
        let spawn_error = |e| RecordingError::io(path.unwrap_or(Path::new("recording")), e);
        let (sender, receiver) = sync_channel(QUEUE);
        let (encoded_sender, encoded_receiver) = sync_channel(FILE_QUEUE);
        let (recycle, recycled) = sync_channel(SPARE_BUFFERS);
        let writer = recorder
            .map(|recorder| {
                std::thread::Builder::new()
                    .name("core3d-recorder-write".into())
                    .spawn(move || {
                        priority.apply();
                        write_loop(recorder, encoded_receiver, recycle)
                    })
            })
            .transpose()
            .map_err(spawn_error)?;
        let edges = Arc::new(Mutex::new(Vec::new()));
        let thread_edges = edges.clone();
        let file = path.map(Path::to_path_buf);
        let encoder = std::thread::Builder::new()
            .name("core3d-recorder".into())
            .spawn(move || {
                priority.apply();
                encode_loop(
                    receiver,
                    encoded_sender,
                    recycled,
                    thread_edges,
                    file,
                    foxglove,
                    observer,
                )
            })
            .map_err(spawn_error)?;
        Ok((
            Self {
                sender,
                edges,
                foxglove,
            },
            RecordingHandle {
                path: path.unwrap_or(Path::new("recording")).to_path_buf(),
                encoder,
                writer,
            },
        ))
    }

    /// Registers an edge whose core3d channel is `topic` and whose Foxglove channels are
    /// `viz_topic/...`; the returned id goes with each of its messages.
    pub fn edge(&self, topic: String, viz_topic: String, message_type: MessageType) -> usize {
        let mut edges = self.edges.lock().unwrap_or_else(|p| p.into_inner());
        edges.push(Edge {
            topic,
            viz_topic,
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
        let panicked = |thread: &str| {
            RecordingError::content(
                &self.path,
                format!("the recorder's {thread} thread panicked"),
            )
        };
        let encoded = self.encoder.join().map_err(|_| panicked("encoder"));
        // The writer ends once the encoder has dropped its sender; its error comes first (an
        // encoder that stopped because the writer did has nothing more to say).
        let mut summary = match self.writer {
            Some(writer) => writer.join().map_err(|_| panicked("writer"))??,
            None => RecordingSummary::default(),
        };
        let encoder = encoded??;
        summary.times.encode = encoder.encode;
        summary.times.foxglove = encoder.foxglove;
        summary.times.encoder_cpu = encoder.cpu;
        Ok(summary)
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

/// What the encoder thread hands the writer thread, in the order the file must hold it.
enum ToFile {
    /// A new channel: the next number, from 0.
    Channel(ChannelSpec),
    Message {
        channel: usize,
        time: u64,
        data: Vec<u8>,
        /// Whether `data` may go back to the encoder as a spare: the envelopes' buffers (the
        /// Foxglove messages are built in their own).
        reuse: bool,
    },
}

/// The encoder's side of the file: the channels it has declared, the queue to the writer and
/// the buffers coming back from it.
struct FileSide {
    path: PathBuf,
    channels: HashMap<String, usize>,
    sender: SyncSender<ToFile>,
    spare: Receiver<Vec<u8>>,
    /// The writer has stopped (on an error that `finish` reports).
    stopped: bool,
}

impl FileSide {
    fn send(&mut self, item: ToFile) {
        if self.sender.send(item).is_err() {
            self.stopped = true;
        }
    }

    /// The number of the channel `topic`, declared with `spec` the first time.
    fn channel(&mut self, topic: &str, spec: impl FnOnce() -> ChannelSpec) -> usize {
        if let Some(&channel) = self.channels.get(topic) {
            return channel;
        }
        let channel = self.channels.len();
        self.send(ToFile::Channel(spec()));
        self.channels.insert(topic.to_string(), channel);
        channel
    }

    /// An empty buffer: one the writer has written from, where it kept one.
    fn buffer(&mut self) -> Vec<u8> {
        let mut buffer = self.spare.try_recv().unwrap_or_default();
        buffer.clear();
        buffer
    }
}

/// What the encoder thread keeps from message to message.
struct Encoder {
    edges: Arc<Mutex<Vec<Edge>>>,
    clock: Clock,
    /// With a file: the queue to its writer.
    file: Option<FileSide>,
    foxglove: bool,
    observer: Option<Box<dyn Observer>>,
    times: EncoderTimes,
}

impl Encoder {
    fn edge_spec(&self, edge: usize) -> Option<Edge> {
        self.edges
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get(edge)
            .cloned()
    }

    /// Encodes one job for the file (and the live view).
    fn encode(&mut self, job: Job) -> Result<(), RecordingError> {
        let (edge, seq, data) = match job {
            Job::Edge(edge) => {
                if let (Some(spec), Some(observer)) = (self.edge_spec(edge), self.observer.as_mut())
                {
                    for (suffix, schema) in foxglove::viz_channels(spec.message_type.name) {
                        observer.plan(&format!("{}/{suffix}", spec.viz_topic), *schema);
                    }
                }
                return Ok(());
            }
            Job::Message { edge, seq, data } => (edge, seq, data),
        };
        let Some(spec) = self.edge_spec(edge) else {
            return Ok(());
        };
        let time = self.clock.time_of(seq, &data);
        let started = Instant::now();
        if let Some(file) = self.file.as_mut() {
            let message_type = spec.message_type;
            let channel = file.channel(&spec.topic, || {
                ChannelSpec::core3d(&spec.topic, message_type.name, message_type.version)
            });
            let mut envelope = file.buffer();
            message_type
                .encode_into(&data, &mut envelope)
                .map_err(|e| RecordingError::content(&file.path, format!("{}: {e}", spec.topic)))?;
            file.send(ToFile::Message {
                channel,
                time,
                data: envelope,
                reuse: true,
            });
        }
        self.times.encode += started.elapsed();
        let started = Instant::now();
        let file_viz = self.foxglove && self.file.is_some();
        if file_viz || self.observer.is_some() {
            for message in foxglove::viz_messages(&data, time) {
                let topic = format!("{}/{}", spec.viz_topic, message.suffix);
                if let Some(observer) = self.observer.as_mut() {
                    observer.foxglove(&topic, message.schema, time, &message.data);
                }
                if let (true, Some(file)) = (file_viz, self.file.as_mut()) {
                    let channel =
                        file.channel(&topic, || ChannelSpec::foxglove(&topic, message.schema));
                    file.send(ToFile::Message {
                        channel,
                        time,
                        data: message.data,
                        reuse: false,
                    });
                }
            }
        }
        self.times.foxglove += started.elapsed();
        Ok(())
    }
}

/// Encodes on its own thread (the envelopes, the Foxglove messages, the live view) and hands
/// the encoded messages to the writer thread, which only compresses and writes: two cores share
/// the recorder's work, in order. Where a message fails to encode (or its encoding panics),
/// what was recorded before it still reaches the file.
fn encode_loop(
    receiver: Receiver<Job>,
    sender: SyncSender<ToFile>,
    recycled: Receiver<Vec<u8>>,
    edges: Arc<Mutex<Vec<Edge>>>,
    file: Option<PathBuf>,
    foxglove: bool,
    observer: Option<Box<dyn Observer>>,
) -> Result<EncoderTimes, RecordingError> {
    let mut encoder = Encoder {
        edges,
        clock: Clock {
            by_seq: HashMap::new(),
            latest: 0,
        },
        file: file.map(|path| FileSide {
            path,
            channels: HashMap::new(),
            sender,
            spare: recycled,
            stopped: false,
        }),
        foxglove,
        observer,
        times: EncoderTimes::default(),
    };
    for job in receiver {
        let encoded =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| encoder.encode(job)))
                .unwrap_or_else(|payload| {
                    let path = encoder
                        .file
                        .as_ref()
                        .map_or(Path::new("recording"), |file| &file.path);
                    let what = payload
                        .downcast_ref::<&str>()
                        .map(|text| text.to_string())
                        .or_else(|| payload.downcast_ref::<String>().cloned())
                        .unwrap_or_default();
                    Err(RecordingError::content(
                        path,
                        format!("the recorder's encoder panicked: {what}"),
                    ))
                });
        // Dropping the queue to the writer (with the encoder) lets it finish the file with
        // what it has.
        encoded?;
        if encoder.file.as_ref().is_some_and(|file| file.stopped) {
            // The writer stopped on an error, which `finish` reports.
            break;
        }
    }
    encoder.times.cpu = thread_cpu_time();
    Ok(encoder.times)
}

fn write_loop(
    mut file: McapFile,
    receiver: Receiver<ToFile>,
    recycle: SyncSender<Vec<u8>>,
) -> Result<RecordingSummary, RecordingError> {
    let mut summary = RecordingSummary::default();
    for item in receiver {
        let started = Instant::now();
        match item {
            ToFile::Channel(spec) => {
                file.declare(&spec)?;
            }
            ToFile::Message {
                channel,
                time,
                data,
                reuse,
            } => {
                file.write(channel, time, &data)?;
                if reuse {
                    // Where the spares are full, or the encoder has stopped, it is freed.
                    let _ = recycle.try_send(data);
                }
            }
        }
        summary.times.write += started.elapsed();
    }
    let started = Instant::now();
    file.finish()?;
    summary.times.finish = started.elapsed();
    summary.times.writer_cpu = thread_cpu_time();
    (summary.messages, summary.bytes) = file.written();
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core3d_api::{F32Array, Intrinsics};

    #[cfg(target_os = "linux")]
    #[test]
    fn a_lowered_recorder_thread_runs_ten_nice_steps_below_its_starter() {
        use rustix::process::getpriority_process;
        let (before, after) = std::thread::spawn(|| {
            let thread = Some(rustix::thread::gettid());
            let before = getpriority_process(thread).unwrap();
            lower_thread_priority();
            (before, getpriority_process(thread).unwrap())
        })
        .join()
        .unwrap();
        assert_eq!(after, (before + RECORDER_NICENESS).min(19));
        // Only that thread: the test's own thread keeps its nice value.
        let own = getpriority_process(Some(rustix::thread::gettid())).unwrap();
        assert_eq!(own, before);
    }

    /// A 64 x 48 frame at 1.5 s.
    fn test_frame() -> AnyMessage {
        Arc::new(Frame {
            index: 0,
            timestamp_s: 1.5,
            width: 64,
            height: 48,
            rgb: vec![90; 64 * 48 * 3],
            depth_m: F32Array(vec![2.0; 64 * 48]),
            camera_to_world: [
                1.0, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.,
            ],
            intrinsics: Intrinsics {
                fx: 50.0,
                fy: 50.0,
                cx: 31.5,
                cy: 23.5,
            },
            source: "test".into(),
        })
    }

    /// A recording into `run.mcap` of a new folder, with the Foxglove channels or not.
    fn frames_session(foxglove: bool) -> (tempfile::TempDir, RecordingSession, RecordingHandle) {
        let dir = tempfile::tempdir().unwrap();
        let (session, handle) = RecordingSession::start(
            Some(&dir.path().join("run.mcap")),
            ChunkCompression::Zstd,
            RecorderPriority::Lowered,
            foxglove,
            None,
        )
        .unwrap();
        (dir, session, handle)
    }

    fn frames_edge(session: &RecordingSession) -> usize {
        session.edge(
            "/frames/frames".into(),
            "/frames/frames".into(),
            MessageType::of::<Frame>(),
        )
    }

    #[test]
    fn a_message_that_fails_to_encode_ends_the_recording_with_what_came_before_it() {
        let (dir, session, handle) = frames_session(false);
        let path = dir.path().join("run.mcap");
        let edge = frames_edge(&session);
        session.record(edge, 0, &test_frame());
        // Not a Frame: the codec refuses it.
        let wrong: AnyMessage = Arc::new(7u32);
        session.record(edge, 1, &wrong);
        session.record(edge, 2, &test_frame());
        drop(session);
        let error = handle.finish().unwrap_err().to_string();
        assert!(
            error.contains("run.mcap") && error.contains("/frames/frames"),
            "{error}"
        );
        let bytes = std::fs::read(&path).unwrap();
        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap())
            .collect();
        assert_eq!(
            messages.len(),
            1,
            "the frame before the failure, none after"
        );
        assert_eq!(messages[0].log_time, 1_500_000_000);
        assert_eq!(
            core3d_api::codec::decode::<Frame>(&messages[0].data)
                .unwrap()
                .width,
            64
        );
    }

    #[test]
    fn a_finished_recording_reports_its_messages_and_where_its_time_went() {
        let (_dir, session, handle) = frames_session(true);
        let edge = frames_edge(&session);
        session.record(edge, 0, &test_frame());
        drop(session);
        let summary = handle.finish().unwrap();
        // The envelope and the four Foxglove messages of a frame (image, depth, pose,
        // calibration): the envelope's rgb and f32 depth, the half-size image's rgb and 16-bit
        // depth, and under a kilobyte of fields and headers.
        assert_eq!(summary.messages, 5);
        let pixels = (64 * 48 * (3 + 4) + 32 * 24 * (3 + 2)) as u64;
        assert!(
            (pixels..pixels + 1024).contains(&summary.bytes),
            "{} bytes",
            summary.bytes
        );
        let times = &summary.times;
        for (step, time) in [
            ("encode", times.encode),
            ("foxglove", times.foxglove),
            ("write", times.write),
            ("finish", times.finish),
        ] {
            assert!(time > Duration::ZERO, "{step}: {times:?}");
        }
        if cfg!(target_os = "linux") {
            assert!(times.encoder_cpu > Duration::ZERO, "{times:?}");
            assert!(times.writer_cpu > Duration::ZERO, "{times:?}");
        }
    }
}
