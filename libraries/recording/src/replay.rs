//! Replay of core3d's own recordings: any recorded edge can stand in for its producer. A
//! `replay/*` source emits the messages of one recorded channel, decoded by the codec, in
//! recording order with `seq` counting from 0 (the order the runtime restored when recording).
//! `frame_source/mcap` (in [`crate::frame_source`]) is the frame-typed one, which also reads
//! other tools' recordings.

use crate::reader::{self, ChannelSummary, MessageIter};
use core3d_api::ParamDocs;
use core3d_api::{
    EmbeddedMasks, MaskSet, Message, NodeInstance, ObjectMap, OperatorDescriptor, OperatorError,
    Outputs, ParamProblem, Params, Segments3D, Source, SourceStatus,
};
use core3d_api::{OutPort, Output};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Output port of every replay source.
pub const MESSAGES: &str = "messages";
/// Output port of `frame_source/mcap`, as of every frame source.
pub const FRAMES: &str = "frames";

/// Params of a `replay/*` source.
#[derive(Clone, Debug, Default, Serialize, Deserialize, ParamDocs)]
#[serde(default, deny_unknown_fields)]
pub struct ReplayParams {
    /// the MCAP file written by `core3d run --record` (required)
    pub path: String,
    /// the recorded edge, `/NODE/PORT` (null: the only channel of this message type)
    pub topic: Option<String>,
    /// stop after this many messages (null: all)
    pub max_messages: Option<u64>,
}

impl Params for ReplayParams {
    fn check(&self) -> Vec<ParamProblem> {
        if self.path.trim().is_empty() {
            vec![ParamProblem::new(
                "path",
                "missing param `path`: the MCAP file to replay",
            )]
        } else {
            Vec::new()
        }
    }
}

fn list_topics(channels: &[ChannelSummary]) -> String {
    if channels.is_empty() {
        return "the file has no channels".into();
    }
    let topics: Vec<String> = channels
        .iter()
        .map(|c| format!("{} ({})", c.topic, c.schema))
        .collect();
    format!("topics in the file: {}", topics.join(", "))
}

/// The topic to read: the one named, checked to carry `schema`, or the only channel of it.
pub fn resolve_topic(
    path: &Path,
    channels: &[ChannelSummary],
    topic: Option<&str>,
    schema: &str,
) -> Result<String, OperatorError> {
    match topic {
        Some(topic) => {
            let Some(channel) = channels.iter().find(|c| c.topic == topic) else {
                return Err(OperatorError::file(
                    path,
                    format!("no topic `{topic}`; {}", list_topics(channels)),
                ));
            };
            if channel.schema != schema {
                return Err(OperatorError::file(
                    path,
                    format!(
                        "topic `{topic}` carries `{}`, not `{schema}`",
                        channel.schema
                    ),
                ));
            }
            Ok(topic.to_string())
        }
        None => {
            let matching: Vec<&ChannelSummary> =
                channels.iter().filter(|c| c.schema == schema).collect();
            match matching.as_slice() {
                [one] => Ok(one.topic.clone()),
                [] => Err(OperatorError::file(
                    path,
                    format!("no channel carries `{schema}`; {}", list_topics(channels)),
                )),
                several => Err(OperatorError::file(
                    path,
                    format!(
                        "several channels carry `{schema}` ({}): set param `topic`",
                        several
                            .iter()
                            .map(|c| c.topic.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )),
            }
        }
    }
}

/// The messages of one channel of a recording, decoded as `T`.
pub struct RecordedStream<T> {
    path: PathBuf,
    topic: String,
    messages: MessageIter,
    remaining: u64,
    _type: std::marker::PhantomData<fn() -> T>,
}

impl<T: Message> RecordedStream<T> {
    pub fn open(path: &Path, topic: Option<&str>, max: Option<u64>) -> Result<Self, OperatorError> {
        let channels = reader::channels(path).map_err(|e| OperatorError::invalid(e.to_string()))?;
        let topic = resolve_topic(path, &channels, topic, T::NAME)?;
        Ok(Self {
            path: path.to_path_buf(),
            topic,
            messages: reader::messages(path).map_err(|e| OperatorError::invalid(e.to_string()))?,
            remaining: max.unwrap_or(u64::MAX),
            _type: std::marker::PhantomData,
        })
    }

    /// The next message of the topic; `None` at the end. A damaged tail (a run cut short) ends
    /// the stream with a warning: everything before it is replayed.
    pub fn next_message(&mut self) -> Result<Option<T>, OperatorError> {
        if self.remaining == 0 {
            return Ok(None);
        }
        for message in self.messages.by_ref() {
            let message = match message {
                Ok(message) => message,
                Err(error) => {
                    tracing::warn!("{error}; replaying what was recorded before");
                    return Ok(None);
                }
            };
            if message.channel.topic != self.topic {
                continue;
            }
            self.remaining -= 1;
            let decoded = core3d_api::codec::decode::<T>(&message.data).map_err(|e| {
                OperatorError::file(
                    &self.path,
                    format!("{} message {}: {e}", self.topic, message.sequence),
                )
            })?;
            return Ok(Some(decoded));
        }
        Ok(None)
    }
}

struct ReplaySource<T: Message> {
    stream: RecordedStream<T>,
    seq: u64,
    output: Output<T>,
}

impl<T: Message> Source for ReplaySource<T> {
    fn next(&mut self, outputs: &mut Outputs<'_>) -> Result<SourceStatus, OperatorError> {
        match self.stream.next_message()? {
            Some(message) => {
                self.output.send(outputs, self.seq, message)?;
                self.seq += 1;
                Ok(SourceStatus::Continue)
            }
            None => Ok(SourceStatus::Exhausted),
        }
    }
}

fn replay_descriptor<T: Message>(kind: &str, what: &'static str) -> OperatorDescriptor {
    OperatorDescriptor::new::<ReplayParams, _>(
        kind,
        &format!(
            "Replays recorded {} messages (`{}`) from an MCAP file written by --record",
            what,
            T::NAME
        ),
        |params, context| {
            let output = context.output(OutPort::<T>::new(MESSAGES))?;
            let stream = RecordedStream::<T>::open(
                Path::new(&params.path),
                params.topic.as_deref(),
                params.max_messages,
            )?;
            Ok(NodeInstance::Source(Box::new(ReplaySource {
                stream,
                seq: 0,
                output,
            })))
        },
    )
    .output(OutPort::<T>::new(MESSAGES).spec(what))
}

pub fn descriptors() -> Vec<OperatorDescriptor> {
    vec![
        crate::frame_source::descriptor(),
        replay_descriptor::<MaskSet>("replay/masks", "mask sets"),
        replay_descriptor::<EmbeddedMasks>("replay/embedded_masks", "embedded mask sets"),
        replay_descriptor::<Segments3D>("replay/segments", "3D segments"),
        replay_descriptor::<ObjectMap>("replay/map", "object maps"),
    ]
}
