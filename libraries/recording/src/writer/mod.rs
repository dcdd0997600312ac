//! The MCAP file of a run: one channel per recorded edge (`/NODE/PORT`, schema named by the
//! message type, each message the codec's full envelope) plus the Foxglove channels.
//!
//! Two halves, for two threads: a [`ChunkBuilder`] encodes each message straight into the
//! records of the open chunk and hands over full chunks and the schema and channel
//! definitions ([`ToFile`]); an [`McapFile`] compresses each chunk in one call (zstd at a
//! fast level by default, [`ZSTD_LEVEL`]), writes it with its message indexes, and at the end
//! writes the summary (schemas, channels, chunk indexes, statistics). A file cut short by a
//! crash holds every chunk written before (`core3d mcap info` and the replay read those).
//!
//! The records are laid out by [`crate::mcap_records`]. [`compare`] writes the same messages
//! with this writer and with the mcap crate's `Writer` for `core3d bench writers`; what that
//! measurement says about keeping this writer is in ARCHITECTURE.md ("Written here rather than
//! taken from a crate").

mod builder;
pub mod compare;
mod file;

pub use builder::{ChunkBuilder, FullChunk, TooMany};
pub use file::McapFile;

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

/// What the builder hands the file, in the order the file must hold it. Schema and Channel
/// records are written outside the chunks and repeated in the summary.
pub enum ToFile {
    Schema(Vec<u8>),
    Channel(Vec<u8>),
    Chunk(FullChunk),
}

/// The earliest and latest of `bounds` and `time`.
pub(super) fn widen(bounds: Option<(u64, u64)>, time: u64) -> Option<(u64, u64)> {
    Some(match bounds {
        None => (time, time),
        Some((start, end)) => (start.min(time), end.max(time)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::RecordingError;
    use crate::foxglove::FoxgloveSchema;
    use crate::mcap_records::{op, MAGIC};
    use builder::CHUNK_BYTES;
    use std::collections::BTreeMap;
    use std::path::Path;

    /// A builder and its file on one thread, as the session's two threads use them.
    struct OneThread {
        builder: ChunkBuilder,
        file: McapFile,
    }

    impl OneThread {
        fn create(path: &Path, compression: ChunkCompression) -> Self {
            Self {
                builder: ChunkBuilder::new(),
                file: McapFile::create(path, compression).unwrap(),
            }
        }

        /// Writes what the builder has queued.
        fn flush(&mut self) -> Result<(), RecordingError> {
            let output: Vec<ToFile> = self.builder.take_output().collect();
            for item in output {
                if let Some(records) = self.file.write(item)? {
                    self.builder.reuse(records);
                }
            }
            Ok(())
        }

        fn core3d_channel(&mut self, topic: &str, type_name: &str, version: u16) -> u16 {
            let channel = self.builder.core3d_channel(topic, type_name, version);
            self.flush().unwrap();
            channel.unwrap()
        }

        fn foxglove_channel(&mut self, topic: &str, schema: FoxgloveSchema) -> u16 {
            let channel = self.builder.foxglove_channel(topic, schema);
            self.flush().unwrap();
            channel.unwrap()
        }

        fn write(&mut self, channel: u16, time: u64, data: &[u8]) -> Result<(), RecordingError> {
            self.file.check_open()?;
            self.builder.message_bytes(channel, time, data);
            self.flush()
        }

        fn finish(&mut self) -> Result<(), RecordingError> {
            self.builder.close_chunk();
            self.flush()?;
            self.file.finish()
        }
    }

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
        assert!(data.len() < CHUNK_BYTES, "one chunk");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("level.mcap");
        let mut recorder = OneThread::create(&path, ChunkCompression::Zstd);
        let channel = recorder.core3d_channel("/a/b", "core3d.Frame", 1);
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

    /// Every record of `bytes` by opcode, read with the mcap crate's reader checking the
    /// chunk, data-section and summary CRCs.
    fn checked_records(bytes: &[u8]) -> Vec<u8> {
        use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
        let options = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true);
        let mut reader = LinearReader::new_with_options(options);
        let mut opcodes = Vec::new();
        let mut fed = 0;
        while let Some(event) = reader.next_event() {
            match event.expect("a well-formed file") {
                LinearReadEvent::ReadRequest(want) => {
                    let piece = &bytes[fed..(fed + want).min(bytes.len())];
                    reader.insert(piece.len()).copy_from_slice(piece);
                    reader.notify_read(piece.len());
                    fed += piece.len();
                }
                LinearReadEvent::Record { opcode, .. } => opcodes.push(opcode),
            }
        }
        opcodes
    }

    fn two_channel_file(compression: ChunkCompression) -> (tempfile::TempDir, Vec<u8>) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("two.mcap");
        let mut recorder = OneThread::create(&path, compression);
        let frames = recorder.core3d_channel("/a/frames", "core3d.Frame", 2);
        let image = recorder.foxglove_channel("/a/frames/image", crate::foxglove::RAW_IMAGE);
        // Three chunks: each 5 MB image closes one, with the frame before it.
        for (time, size) in [
            (10u64, 100usize),
            (20, 5 << 20),
            (30, 7),
            (40, 5 << 20),
            (50, 9),
        ] {
            let data: Vec<u8> = (0..size).map(|i| (i % 251) as u8).collect();
            let channel = if size > 1000 { image } else { frames };
            recorder.write(channel, time, &data).unwrap();
        }
        recorder.finish().unwrap();
        // Finishing twice changes nothing; writing after it is an error naming the file.
        recorder.finish().unwrap();
        let late = recorder.write(frames, 60, b"x").unwrap_err().to_string();
        assert!(
            late.contains("two.mcap") && late.contains("finished"),
            "{late}"
        );
        let bytes = std::fs::read(&path).unwrap();
        (dir, bytes)
    }

    #[test]
    fn a_recording_is_a_valid_indexed_mcap_file_for_the_mcap_crate() {
        for compression in [ChunkCompression::Zstd, ChunkCompression::Lz4] {
            let (_dir, bytes) = two_channel_file(compression);
            assert_eq!(&bytes[..8], MAGIC);
            assert_eq!(&bytes[bytes.len() - 8..], MAGIC);
            let opcodes = checked_records(&bytes);
            let count = |opcode| opcodes.iter().filter(|&&o| o == opcode).count();
            assert_eq!(count(op::MESSAGE), 5, "{compression:?}");
            assert_eq!(count(op::CHUNK), 0, "chunks are read into");
            assert_eq!(
                (count(op::SCHEMA), count(op::CHANNEL)),
                (4, 4),
                "data + summary"
            );
            assert_eq!(count(op::CHUNK_INDEX), 3);
            assert_eq!((count(op::STATISTICS), count(op::FOOTER)), (1, 1));

            let messages: Vec<_> = mcap::MessageStream::new(&bytes)
                .unwrap()
                .map(|m| m.unwrap())
                .collect();
            let times: Vec<u64> = messages.iter().map(|m| m.log_time).collect();
            assert_eq!(times, [10, 20, 30, 40, 50]);
            assert_eq!(messages[1].data.len(), 5 << 20);
            assert_eq!(&messages[2].data[..], &[0, 1, 2, 3, 4, 5, 6]);
            assert_eq!(messages[0].channel.topic, "/a/frames");
            assert_eq!(messages[0].channel.message_encoding, "msgpack");
            assert_eq!(messages[0].channel.metadata[VERSION_KEY], "2");
            let schema = messages[1].channel.schema.as_ref().unwrap();
            assert_eq!(
                (schema.name.as_str(), schema.encoding.as_str()),
                ("foxglove.RawImage", "protobuf")
            );
            // Sequence numbers count per channel.
            let sequences: Vec<u32> = messages.iter().map(|m| m.sequence).collect();
            assert_eq!(sequences, [1, 1, 2, 2, 3]);

            let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
            let stats = summary.stats.as_ref().unwrap();
            assert_eq!((stats.message_count, stats.chunk_count), (5, 3));
            assert_eq!((stats.schema_count, stats.channel_count), (2, 2));
            assert_eq!((stats.message_start_time, stats.message_end_time), (10, 50));
            assert_eq!(
                stats.channel_message_counts,
                BTreeMap::from([(0, 3), (1, 2)])
            );
            let first = &summary.chunk_indexes[0];
            assert_eq!((first.message_start_time, first.message_end_time), (10, 20));
            // Every message index points at its message inside the chunk.
            let mut seen = Vec::new();
            for index in &summary.chunk_indexes {
                for (channel, entries) in summary.read_message_indexes(&bytes, index).unwrap() {
                    for entry in entries {
                        let message = summary.seek_message(&bytes, index, &entry).unwrap();
                        assert_eq!(message.channel.id, channel.id);
                        assert_eq!(message.log_time, entry.log_time);
                        seen.push(entry.log_time);
                    }
                }
            }
            seen.sort();
            assert_eq!(seen, [10, 20, 30, 40, 50]);
        }
    }

    #[test]
    fn a_chunk_that_compression_cannot_shrink_is_stored_as_it_is() {
        let mut state: u64 = 7;
        let noise: Vec<u8> = (0..200_000)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1);
                (state >> 56) as u8
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("noise.mcap");
        let mut recorder = OneThread::create(&path, ChunkCompression::Zstd);
        let channel = recorder.core3d_channel("/n/n", "core3d.Frame", 1);
        recorder.write(channel, 1, &noise).unwrap();
        recorder.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        checked_records(&bytes);
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.chunk_indexes[0].compression, "");
        let message = mcap::MessageStream::new(&bytes)
            .unwrap()
            .next()
            .unwrap()
            .unwrap();
        assert_eq!(&message.data[..], &noise[..]);
    }
}
