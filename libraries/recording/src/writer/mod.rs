//! The MCAP file of a run: one channel per recorded edge (`/NODE/PORT`, schema named by the
//! message type, each message the codec's full envelope) plus the Foxglove channels, written by
//! the mcap crate's `Writer` in zstd chunks at a fast level ([`ZSTD_LEVEL`]) or LZ4 chunks,
//! indexed, with its summary. A file cut short by a crash holds every chunk written before
//! (`core3d mcap info` and the replay read those).
//!
//! Until this release the writer was core3d's own; measured beside it in `core3d bench
//! record`, the crate's cost the same (docs/benchmarks.md, "Writers").

use crate::error::RecordingError;
use crate::foxglove::FoxgloveSchema;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Schema encoding of core3d's own channels: the schema data is a text naming the message type
/// and its version; the layout is in `docs/messages.md`.
pub const CORE3D_SCHEMA_ENCODING: &str = "core3d";
/// Message encoding of core3d's own channels: the codec's MessagePack envelope.
pub const CORE3D_MESSAGE_ENCODING: &str = "msgpack";
/// Channel metadata key holding the message type's version.
pub const VERSION_KEY: &str = "core3d.version";

/// zstd's level for the chunks: one of its fastest (negative) levels. Camera images and depth
/// in metres leave little for zstd to find: a recording of the bundled Replica frames holds
/// 17.7 MB of messages a frame, and zstd (one thread, Python's `zstandard`) compresses a
/// frame's chunks at level 1 in 45 ms to 9.2 MB, at -7 in 26 ms to 12.5 MB, at -15 in 20 ms
/// to 13.9 MB and at -30 in 15 ms to 15.1 MB (LZ4: 32 ms, 12.2 MB). The graph keeps both
/// cores busy, so these milliseconds are the recording's cost: in `core3d bench record`
/// (bundled frames, all edges with Foxglove) level -7 made the run 1.13 times as long, -15
/// 1.09 times and -30 1.00 times (1.07 in a later run of 15 repeats).
pub const ZSTD_LEVEL: i32 = -30;

/// Uncompressed bytes per chunk: large enough to compress well, small enough that little is
/// lost on a crash.
pub const CHUNK_BYTES: u64 = 4 << 20;

/// Bytes per `write` call. One call for a whole compressed chunk (megabytes) cost the kernel
/// four to eight times the CPU of the same bytes in 256 KiB calls, in its copy into the page
/// cache (`copy_folio_from_iter_atomic`), and 8 KiB calls (`BufWriter`'s default) cost one
/// system call per 8 KiB.
const WRITE_BYTES: usize = 256 << 10;

/// How the chunks of a recording are compressed. Both are standard MCAP compressions that
/// Foxglove and the official readers open.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ChunkCompression {
    /// LZ4 frames.
    Lz4,
    /// zstd at [`ZSTD_LEVEL`], the default: faster than LZ4 here (whose files are about a
    /// fifth smaller).
    #[default]
    Zstd,
}

impl ChunkCompression {
    /// The crate's options for this compression, on the writing thread alone.
    fn options(self) -> mcap::WriteOptions {
        let options = mcap::WriteOptions::new()
            .chunk_size(Some(CHUNK_BYTES))
            .library(concat!("core3d ", env!("CARGO_PKG_VERSION")))
            .compression_threads(0);
        match self {
            // The crate takes the level as a `u32` and hands it to zstd as an `i32`: a negative
            // level travels as its two's-complement bits (a test reads the level back from the
            // compressed size).
            ChunkCompression::Zstd => options
                .compression(Some(mcap::Compression::Zstd))
                .compression_level(ZSTD_LEVEL as u32),
            ChunkCompression::Lz4 => options
                .compression(Some(mcap::Compression::Lz4))
                .compression_level(1),
        }
    }
}

/// A channel as the recorder declares it: its topic, schema and encodings.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelSpec {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub schema_data: Vec<u8>,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

impl ChannelSpec {
    /// The channel of a core3d edge carrying `type_name` at `version`.
    pub fn core3d(topic: &str, type_name: &str, version: u16) -> Self {
        let description = format!(
            "{type_name} version {version}: core3d codec envelope (MessagePack), see docs/messages.md"
        );
        Self {
            topic: topic.to_string(),
            schema_name: type_name.to_string(),
            schema_encoding: CORE3D_SCHEMA_ENCODING.into(),
            schema_data: description.into_bytes(),
            message_encoding: CORE3D_MESSAGE_ENCODING.into(),
            metadata: BTreeMap::from([(VERSION_KEY.to_string(), version.to_string())]),
        }
    }

    /// The channel of a Foxglove well-known schema (protobuf).
    pub fn foxglove(topic: &str, schema: FoxgloveSchema) -> Self {
        Self {
            topic: topic.to_string(),
            schema_name: schema.name.to_string(),
            schema_encoding: "protobuf".into(),
            schema_data: schema.descriptor_set().into_owned(),
            message_encoding: "protobuf".into(),
            metadata: BTreeMap::new(),
        }
    }
}

type CrateWriter = mcap::Writer<BufWriter<File>>;

/// Channels one recording may hold. The crate numbers channels and schemas from 1, and its
/// counter overflows after id 65535 (a panic in a debug build, a wrapped id in a release one),
/// so core3d refuses the channel that would reach it; each channel adds at most one schema.
pub const MAX_CHANNELS: usize = u16::MAX as usize - 2;

/// A recording's file: channels numbered in the order they are declared, messages with their
/// per-channel sequence numbers, and what was written.
pub struct McapFile {
    path: PathBuf,
    /// None once finished or after a failed write.
    writer: Option<CrateWriter>,
    /// The cause of a failed write, repeated by every later call.
    failure: Option<String>,
    /// Per declared channel: the file's channel id and the last sequence number.
    channels: Vec<(u16, u32)>,
    messages: u64,
    data_bytes: u64,
}

impl McapFile {
    /// Creates the file and writes its magic and header.
    pub fn create(path: &Path, compression: ChunkCompression) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|e| RecordingError::io(path, e))?;
        Self::over(path, file, compression)
    }

    /// A recording into `file`, whose errors name `path`.
    fn over(
        path: &Path,
        file: File,
        compression: ChunkCompression,
    ) -> Result<Self, RecordingError> {
        let sink = BufWriter::with_capacity(WRITE_BYTES, file);
        let writer = compression
            .options()
            .create(sink)
            .map_err(|e| RecordingError::mcap(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            failure: None,
            channels: Vec::new(),
            messages: 0,
            data_bytes: 0,
        })
    }

    /// Messages written so far and the bytes of their data.
    pub fn written(&self) -> (u64, u64) {
        (self.messages, self.data_bytes)
    }

    /// The error for a call on a file that is no longer open.
    fn closed(&self) -> RecordingError {
        let message = match &self.failure {
            Some(cause) => format!(
                "an earlier write failed ({cause}); readers see the chunks written before it"
            ),
            None => "recording already finished".to_string(),
        };
        RecordingError::content(&self.path, message)
    }

    /// Runs `step` on the open writer; a failure closes the file (what is on disk ends with
    /// a partial record, which readers skip) and is kept for the calls after it.
    fn with_writer<T>(
        &mut self,
        step: impl FnOnce(&mut CrateWriter) -> mcap::McapResult<T>,
    ) -> Result<T, RecordingError> {
        let Some(writer) = self.writer.as_mut() else {
            return Err(self.closed());
        };
        step(writer).map_err(|error| {
            if let Some(failed) = self.writer.take() {
                // Without `finish`, which would try again to write to what just failed.
                drop(failed.into_inner());
            }
            self.failure = Some(crate::error::with_causes(&error));
            RecordingError::mcap(&self.path, error)
        })
    }

    /// Declares a channel; its number (0, 1, ... in declaration order) goes with its messages.
    pub fn declare(&mut self, channel: &ChannelSpec) -> Result<usize, RecordingError> {
        if self.channels.len() >= MAX_CHANNELS {
            return Err(RecordingError::content(
                &self.path,
                format!(
                    "more than {MAX_CHANNELS} channels in one recording (at `{}`)",
                    channel.topic
                ),
            ));
        }
        let id = self.with_writer(|writer| {
            let schema = writer.add_schema(
                &channel.schema_name,
                &channel.schema_encoding,
                &channel.schema_data,
            )?;
            writer.add_channel(
                schema,
                &channel.topic,
                &channel.message_encoding,
                &channel.metadata,
            )
        })?;
        self.channels.push((id, 0));
        Ok(self.channels.len() - 1)
    }

    /// Writes one message of declared channel `channel` (its sequence number counts from 1).
    pub fn write(
        &mut self,
        channel: usize,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        if self.writer.is_none() {
            return Err(self.closed());
        }
        let Some(&(channel_id, last)) = self.channels.get(channel) else {
            return Err(RecordingError::content(
                &self.path,
                format!("message for channel {channel}, which was never declared"),
            ));
        };
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: last + 1,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.with_writer(|writer| writer.write_to_known_channel(&header, data))?;
        self.channels[channel].1 = last + 1;
        self.messages += 1;
        self.data_bytes += data.len() as u64;
        Ok(())
    }

    /// Writes the last chunk and the summary and flushes the file. Idempotent; after a failed
    /// write it repeats that failure.
    pub fn finish(&mut self) -> Result<(), RecordingError> {
        if self.writer.is_none() {
            return match self.failure {
                Some(_) => Err(self.closed()),
                None => Ok(()),
            };
        }
        self.with_writer(|writer| writer.finish().map(drop))?;
        if let Some(writer) = self.writer.take() {
            // Flushed, not synced: the file is complete for any reader once the process has
            // written it, and an fsync of tens of MB would only guard against power loss, at
            // the end of every run's wall time.
            writer.into_inner().into_inner().map_err(|e| {
                let error = e.into_error();
                self.failure = Some(error.to_string());
                RecordingError::io(&self.path, error)
            })?;
        }
        Ok(())
    }
}

impl Drop for McapFile {
    fn drop(&mut self) {
        // A failed write has been reported by the call that met it; while a panic unwinds,
        // a second one in the crate's `finish` would abort the process.
        if self.failure.is_none() && !std::thread::panicking() {
            if let Err(error) = self.finish() {
                tracing::warn!("{error}");
            }
        }
    }
}

#[cfg(test)]
mod tests;
