//! The MCAP file of a run: one channel per recorded edge (`/NODE/PORT`, schema named by the
//! message type, each message the codec's full envelope) plus the Foxglove channels.
//!
//! Chunks are compressed (zstd at a fast level by default, [`ZSTD_LEVEL`]) and written as they
//! fill, so a file cut short by a crash still holds every chunk written before (`core3d mcap
//! info` and the replay read those).

use crate::error::RecordingError;
use crate::foxglove::FoxgloveSchema;
use std::collections::{BTreeMap, HashMap};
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

/// Chunk size: large enough to compress well, small enough that little is lost on a crash.
const CHUNK_BYTES: u64 = 4 << 20;

/// zstd's level for the chunks: one of its fast (negative) levels. On the core3d channels of
/// the bundled Replica frames (61 MB of envelopes for 4 frames, 4 MB chunks, measured on one
/// thread; the writer hands each chunk to zstd's worker threads, one per core):
/// level 1 takes 47 ms a frame for a 31 MB file, level -3 28 ms for 38 MB, level -7 23 ms for
/// 43 MB (LZ4: 27 ms for 42 MB). Images and depth leave little for the slower levels to find,
/// and on a machine whose cores the graph keeps busy every millisecond counts. The mcap crate
/// takes the level as a `u32` and hands it to zstd as an `i32`, so a negative level travels as
/// its two's-complement bits (the test `the_fast_zstd_level_reaches_the_compressor` checks that
/// it arrives).
pub const ZSTD_LEVEL: i32 = -7;

/// How the chunks of a recording are compressed. Both are standard MCAP compressions that
/// Foxglove and the official readers open.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ChunkCompression {
    /// LZ4 frames.
    Lz4,
    /// zstd at [`ZSTD_LEVEL`], the default: faster than LZ4 here, for about the same size.
    #[default]
    Zstd,
}

pub struct McapRecorder {
    path: PathBuf,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    sequences: HashMap<u16, u32>,
}

impl McapRecorder {
    pub fn create(path: &Path, compression: ChunkCompression) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|e| RecordingError::io(path, e))?;
        let (compression, level) = match compression {
            ChunkCompression::Lz4 => (mcap::Compression::Lz4, 1),
            ChunkCompression::Zstd => (mcap::Compression::Zstd, ZSTD_LEVEL as u32),
        };
        let writer = mcap::WriteOptions::new()
            .compression(Some(compression))
            .compression_level(level)
            .chunk_size(Some(CHUNK_BYTES))
            // Each chunk keeps its own CRC; one more over the whole data section would only
            // repeat that check (a zero CRC means "not computed" in the spec).
            .calculate_data_section_crc(false)
            .profile("")
            .library(concat!("core3d ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| RecordingError::mcap(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequences: HashMap::new(),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RecordingError> {
        let path = &self.path;
        self.writer
            .as_mut()
            .ok_or_else(|| RecordingError::content(path, "recording already finished"))
    }

    fn schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16, RecordingError> {
        if let Some(&id) = self.schemas.get(name) {
            return Ok(id);
        }
        let path = self.path.clone();
        let id = self
            .writer()?
            .add_schema(name, encoding, data)
            .map_err(|e| RecordingError::mcap(&path, e))?;
        self.schemas.insert(name.to_string(), id);
        Ok(id)
    }

    fn channel(
        &mut self,
        topic: &str,
        schema: u16,
        encoding: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<u16, RecordingError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let path = self.path.clone();
        let id = self
            .writer()?
            .add_channel(schema, topic, encoding, &metadata)
            .map_err(|e| RecordingError::mcap(&path, e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// The channel of a core3d edge carrying `type_name` at `version`.
    pub fn core3d_channel(
        &mut self,
        topic: &str,
        type_name: &str,
        version: u16,
    ) -> Result<u16, RecordingError> {
        let description = format!(
            "{type_name} version {version}: core3d codec envelope (MessagePack), see docs/messages.md"
        );
        let schema = self.schema(type_name, CORE3D_SCHEMA_ENCODING, description.as_bytes())?;
        let metadata = BTreeMap::from([(VERSION_KEY.to_string(), version.to_string())]);
        self.channel(topic, schema, CORE3D_MESSAGE_ENCODING, metadata)
    }

    /// The channel of a Foxglove well-known schema (protobuf).
    pub fn foxglove_channel(
        &mut self,
        topic: &str,
        schema: FoxgloveSchema,
    ) -> Result<u16, RecordingError> {
        let schema = self.schema(schema.name, "protobuf", schema.descriptor_set)?;
        self.channel(topic, schema, "protobuf", BTreeMap::new())
    }

    pub fn write(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordingError> {
        let sequence = self.sequences.entry(channel).or_insert(0);
        *sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        let path = self.path.clone();
        self.writer()?
            .write_to_known_channel(&header, data)
            .map_err(|e| RecordingError::mcap(&path, e))
    }

    /// Writes the last chunk and the summary (index, statistics). Idempotent.
    pub fn finish(&mut self) -> Result<(), RecordingError> {
        if let Some(mut writer) = self.writer.take() {
            writer
                .finish()
                .map_err(|e| RecordingError::mcap(&self.path, e))?;
            // Flushed, not synced: the file is complete for any reader once the process has
            // written it, and an fsync of tens of MB would only guard against power loss, at
            // the end of every run's wall time.
            writer
                .into_inner()
                .into_inner()
                .map_err(|e| RecordingError::io(&self.path, e.into_error()))?;
        }
        Ok(())
    }
}

impl Drop for McapRecorder {
    fn drop(&mut self) {
        if let Err(error) = self.finish() {
            tracing::warn!("{error}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Words of a small random vocabulary in random order: zstd's level 1 finds far more of
    /// their repeats than its fast levels, so the compressed size tells the levels apart.
    fn words() -> Vec<u8> {
        let mut state: u64 = 12345;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as usize
        };
        let vocabulary: Vec<Vec<u8>> = (0..4096)
            .map(|_| {
                let length = 3 + next() % 8;
                (0..length).map(|_| b'a' + (next() % 26) as u8).collect()
            })
            .collect();
        let mut text = Vec::new();
        for _ in 0..150_000 {
            text.extend_from_slice(&vocabulary[next() % vocabulary.len()]);
            text.push(b' ');
        }
        text
    }

    #[test]
    fn the_fast_zstd_level_reaches_the_compressor() {
        let data = words();
        assert!((data.len() as u64) < CHUNK_BYTES, "one chunk");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("level.mcap");
        let mut recorder = McapRecorder::create(&path, ChunkCompression::Zstd).unwrap();
        let channel = recorder.core3d_channel("/a/b", "core3d.Frame", 1).unwrap();
        recorder.write(channel, 0, &data).unwrap();
        recorder.finish().unwrap();
        let file = std::fs::metadata(&path).unwrap().len() as i64;
        let fast = zstd::bulk::compress(&data, ZSTD_LEVEL).unwrap().len() as i64;
        let level_one = zstd::bulk::compress(&data, 1).unwrap().len() as i64;
        assert!(fast > level_one + level_one / 4, "{fast} vs {level_one}");
        // The file is the one compressed chunk and about a kilobyte of records and index.
        assert!(
            (file - fast).abs() < 8192,
            "file {file} B, level {ZSTD_LEVEL} {fast} B, level 1 {level_one} B"
        );
    }
}
