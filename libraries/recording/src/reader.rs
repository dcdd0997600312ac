//! Streaming reads of an MCAP file from disk (no whole-file load), tolerant of a file cut
//! short: every message before the damage is yielded, then the damage as an error.

use crate::error::RecordingError;
use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

pub use mcap::Message;

/// The messages of a recording in file order.
pub struct MessageIter {
    path: PathBuf,
    inner: mcap::io::MessageReader<BufReader<File>>,
    failed: bool,
}

/// The 8 bytes every MCAP file starts with.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Opens `path` for a linear read of its messages; a file that does not start like an MCAP
/// file is an error here, before any message.
pub fn messages(path: &Path) -> Result<MessageIter, RecordingError> {
    use std::io::Read;
    let mut start = [0u8; 8];
    let mut file = File::open(path).map_err(|e| RecordingError::io(path, e))?;
    let read = file
        .read(&mut start)
        .map_err(|e| RecordingError::io(path, e))?;
    if read < start.len() || &start != MAGIC {
        return Err(RecordingError::content(
            path,
            "not an MCAP file (it does not start with the MCAP magic bytes)",
        ));
    }
    let file = File::open(path).map_err(|e| RecordingError::io(path, e))?;
    Ok(MessageIter {
        path: path.to_path_buf(),
        inner: mcap::io::MessageReader::new(BufReader::with_capacity(1 << 20, file)),
        failed: false,
    })
}

/// Why a read stopped early, in words for a user (a truncated file is the common case).
pub fn describe_damage(error: &mcap::McapError) -> String {
    match error {
        mcap::McapError::UnexpectedEof => {
            "file is truncated (it ends inside a record; was the recording interrupted?)".into()
        }
        mcap::McapError::BadMagic => "not an MCAP file (bad magic bytes)".into(),
        other => format!("damaged MCAP file: {other}"),
    }
}

impl Iterator for MessageIter {
    type Item = Result<Message<'static>, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        match self.inner.next()? {
            Ok(message) => Some(Ok(message)),
            Err(error) => {
                self.failed = true;
                Some(Err(RecordingError::content(
                    &self.path,
                    describe_damage(&error),
                )))
            }
        }
    }
}

/// One channel of a recording.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChannelSummary {
    pub topic: String,
    pub schema: String,
    pub schema_encoding: String,
    pub message_encoding: String,
}

/// The channels of a recording, from its summary section when it has one (a seek, no
/// decompression), else from a linear read (a truncated file).
pub fn channels(path: &Path) -> Result<Vec<ChannelSummary>, RecordingError> {
    if let Some(summary) = read_summary(path)? {
        let mut channels: Vec<_> = summary.channels.values().map(|c| summary_of(c)).collect();
        channels.sort_by(|a, b| a.topic.cmp(&b.topic));
        return Ok(channels);
    }
    let info = crate::info::info(path)?;
    Ok(info
        .channels
        .into_iter()
        .map(|c| ChannelSummary {
            topic: c.topic,
            schema: c.schema,
            schema_encoding: c.schema_encoding,
            message_encoding: c.message_encoding,
        })
        .collect())
}

fn summary_of(channel: &mcap::Channel<'_>) -> ChannelSummary {
    let (schema, schema_encoding) = channel
        .schema
        .as_ref()
        .map(|s| (s.name.clone(), s.encoding.clone()))
        .unwrap_or_default();
    ChannelSummary {
        topic: channel.topic.clone(),
        schema,
        schema_encoding,
        message_encoding: channel.message_encoding.clone(),
    }
}

fn read_summary(path: &Path) -> Result<Option<mcap::Summary>, RecordingError> {
    use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::{Read, Seek};
    let mut file = File::open(path).map_err(|e| RecordingError::io(path, e))?;
    let size = file
        .metadata()
        .map_err(|e| RecordingError::io(path, e))?
        .len();
    let mut reader =
        SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(size));
    while let Some(event) = reader.next_event() {
        let Ok(event) = event else {
            // No usable summary (a file cut short): the caller reads linearly.
            return Ok(None);
        };
        match event {
            SummaryReadEvent::ReadRequest(n) => {
                let read = file
                    .read(reader.insert(n))
                    .map_err(|e| RecordingError::io(path, e))?;
                reader.notify_read(read);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let position = file.seek(to).map_err(|e| RecordingError::io(path, e))?;
                reader.notify_seeked(position);
            }
        }
    }
    Ok(reader.finish())
}
