//! The same messages written by core3d's writer and by the mcap crate's `Writer`, for `core3d
//! bench record`: the measurement behind writing MCAP by hand (ARCHITECTURE.md, "Written
//! here rather than taken from a crate"). Both sides write one file each from messages held in memory, on the calling thread
//! (the mcap crate's zstd adds its own worker threads), with chunks of the same size.

use super::builder::CHUNK_BYTES;
use super::{ChunkBuilder, ChunkCompression, McapFile, ZSTD_LEVEL};
use crate::error::RecordingError;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A channel as a recording declared it.
struct CopiedChannel {
    topic: String,
    schema_name: String,
    schema_encoding: String,
    schema_data: Vec<u8>,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
}

/// A recording's messages in memory: (index into `channels`, log time, data).
pub struct HeldMessages {
    channels: Vec<CopiedChannel>,
    messages: Vec<(usize, u64, Vec<u8>)>,
    pub data_bytes: u64,
}

/// Which writer, and how it compresses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WriterUnderTest {
    Core3d(ChunkCompression),
    /// The mcap crate's zstd at `level` with `threads` workers (0: on the calling thread).
    /// Its level is a `u32` that it hands zstd as an `i32`, so a negative level travels as its
    /// two's-complement bits.
    McapCrateZstd {
        level: i32,
        threads: u32,
    },
    McapCrateLz4,
}

impl WriterUnderTest {
    pub fn label(self) -> String {
        match self {
            WriterUnderTest::Core3d(ChunkCompression::Zstd) => {
                format!("core3d writer, zstd {ZSTD_LEVEL}")
            }
            WriterUnderTest::Core3d(ChunkCompression::Lz4) => "core3d writer, LZ4".into(),
            WriterUnderTest::McapCrateZstd { level, threads } => {
                format!("mcap crate Writer, zstd {level}, {threads} threads")
            }
            WriterUnderTest::McapCrateLz4 => "mcap crate Writer, LZ4".into(),
        }
    }
}

/// One write of all held messages: wall time, the process's CPU time over it, the file size.
#[derive(Clone, Copy, Debug)]
pub struct WriteTiming {
    pub wall: Duration,
    pub cpu: Duration,
    pub file_bytes: u64,
}

impl HeldMessages {
    /// Every message of the recording at `path`, in file order.
    pub fn read(path: &Path) -> Result<Self, RecordingError> {
        let bytes = std::fs::read(path).map_err(|e| RecordingError::io(path, e))?;
        let stream = mcap::MessageStream::new(&bytes).map_err(|e| RecordingError::mcap(path, e))?;
        let mut channels = Vec::new();
        let mut ids: HashMap<u16, usize> = HashMap::new();
        let mut messages = Vec::new();
        let mut data_bytes = 0;
        for message in stream {
            let message = message.map_err(|e| RecordingError::mcap(path, e))?;
            let channel = &message.channel;
            let index = *ids.entry(channel.id).or_insert_with(|| {
                let schema = channel.schema.as_deref();
                channels.push(CopiedChannel {
                    topic: channel.topic.clone(),
                    schema_name: schema.map_or(String::new(), |s| s.name.clone()),
                    schema_encoding: schema.map_or(String::new(), |s| s.encoding.clone()),
                    schema_data: schema.map_or(Vec::new(), |s| s.data.to_vec()),
                    message_encoding: channel.message_encoding.clone(),
                    metadata: channel.metadata.clone(),
                });
                channels.len() - 1
            });
            data_bytes += message.data.len() as u64;
            messages.push((index, message.log_time, message.data.into_owned()));
        }
        Ok(Self {
            channels,
            messages,
            data_bytes,
        })
    }

    pub fn len(&self) -> usize {
        self.messages.len()
    }

    pub fn is_empty(&self) -> bool {
        self.messages.is_empty()
    }

    /// Writes every message to `out` with `writer`; `cpu_clock` reads the process's CPU time.
    pub fn write(
        &self,
        writer: WriterUnderTest,
        out: &Path,
        cpu_clock: fn() -> Duration,
    ) -> Result<WriteTiming, RecordingError> {
        let cpu = cpu_clock();
        let started = Instant::now();
        match writer {
            WriterUnderTest::Core3d(compression) => self.write_core3d(out, compression)?,
            WriterUnderTest::McapCrateZstd { level, threads } => {
                let options = mcap::WriteOptions::new()
                    .compression(Some(mcap::Compression::Zstd))
                    .compression_level(level as u32)
                    .compression_threads(threads);
                self.write_mcap_crate(out, options)?
            }
            WriterUnderTest::McapCrateLz4 => {
                let options = mcap::WriteOptions::new().compression(Some(mcap::Compression::Lz4));
                self.write_mcap_crate(out, options)?
            }
        }
        let wall = started.elapsed();
        let cpu = cpu_clock().saturating_sub(cpu);
        let file_bytes = std::fs::metadata(out).map_or(0, |m| m.len());
        Ok(WriteTiming {
            wall,
            cpu,
            file_bytes,
        })
    }

    fn write_core3d(
        &self,
        out: &Path,
        compression: ChunkCompression,
    ) -> Result<(), RecordingError> {
        let too_many = |e: super::TooMany| RecordingError::content(out, e.to_string());
        let mut builder = ChunkBuilder::new();
        let mut file = McapFile::create(out, compression)?;
        let mut ids = Vec::with_capacity(self.channels.len());
        for channel in &self.channels {
            let metadata: Vec<(&str, &str)> = channel
                .metadata
                .iter()
                .map(|(key, value)| (key.as_str(), value.as_str()))
                .collect();
            ids.push(
                builder
                    .copied_channel(
                        &channel.topic,
                        (
                            &channel.schema_name,
                            &channel.schema_encoding,
                            &channel.schema_data,
                        ),
                        &channel.message_encoding,
                        &metadata,
                    )
                    .map_err(too_many)?,
            );
        }
        let drain = |builder: &mut ChunkBuilder, file: &mut McapFile| {
            let items: Vec<_> = builder.take_output().collect();
            for item in items {
                if let Some(records) = file.write(item)? {
                    builder.reuse(records);
                }
            }
            Ok::<(), RecordingError>(())
        };
        for (channel, time, data) in &self.messages {
            builder.message_bytes(ids[*channel], *time, data);
            drain(&mut builder, &mut file)?;
        }
        builder.close_chunk();
        drain(&mut builder, &mut file)?;
        file.finish()
    }

    fn write_mcap_crate(
        &self,
        out: &Path,
        options: mcap::WriteOptions,
    ) -> Result<(), RecordingError> {
        let failed = |e: mcap::McapError| RecordingError::mcap(out, e);
        let sink = BufWriter::new(File::create(out).map_err(|e| RecordingError::io(out, e))?);
        let mut writer = options
            .chunk_size(Some(CHUNK_BYTES as u64))
            .create(sink)
            .map_err(failed)?;
        let mut ids = Vec::with_capacity(self.channels.len());
        for channel in &self.channels {
            let schema = writer
                .add_schema(
                    &channel.schema_name,
                    &channel.schema_encoding,
                    &channel.schema_data,
                )
                .map_err(failed)?;
            ids.push(
                writer
                    .add_channel(
                        schema,
                        &channel.topic,
                        &channel.message_encoding,
                        &channel.metadata,
                    )
                    .map_err(failed)?,
            );
        }
        let mut sequences = vec![0u32; ids.len()];
        for (channel, time, data) in &self.messages {
            sequences[*channel] += 1;
            let header = mcap::records::MessageHeader {
                channel_id: ids[*channel],
                sequence: sequences[*channel],
                log_time: *time,
                publish_time: *time,
            };
            writer
                .write_to_known_channel(&header, data)
                .map_err(failed)?;
        }
        writer.finish().map_err(failed)?;
        Ok(())
    }
}

/// Each writer's median over `repeats` alternating writes of `messages` into `scratch` (each
/// file removed after it is measured).
pub fn compare_writers(
    messages: &HeldMessages,
    writers: &[WriterUnderTest],
    scratch: &Path,
    repeats: usize,
    cpu_clock: fn() -> Duration,
) -> Result<Vec<WriteTiming>, RecordingError> {
    std::fs::create_dir_all(scratch).map_err(|e| RecordingError::io(scratch, e))?;
    let mut runs: Vec<Vec<WriteTiming>> = writers.iter().map(|_| Vec::new()).collect();
    for repeat in 0..repeats.max(1) {
        for (index, writer) in writers.iter().enumerate() {
            let out: PathBuf = scratch.join(format!("writer-{index}-{repeat}.mcap"));
            runs[index].push(messages.write(*writer, &out, cpu_clock)?);
            let _ = std::fs::remove_file(&out);
        }
    }
    Ok(runs
        .into_iter()
        .map(|mut timings| {
            timings.sort_by_key(|t| t.wall);
            timings[timings.len() / 2]
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zero_clock() -> Duration {
        Duration::ZERO
    }

    #[test]
    fn both_writers_write_files_the_mcap_reader_reads_back_whole() {
        let dir = tempfile::tempdir().unwrap();
        let held = HeldMessages {
            channels: vec![CopiedChannel {
                topic: "/a/b".into(),
                schema_name: "core3d.Test".into(),
                schema_encoding: "core3d".into(),
                schema_data: b"test".to_vec(),
                message_encoding: "msgpack".into(),
                metadata: BTreeMap::from([("core3d.version".into(), "1".into())]),
            }],
            messages: (0..50u64).map(|t| (0, t, vec![t as u8; 1000])).collect(),
            data_bytes: 50_000,
        };
        for writer in [
            WriterUnderTest::Core3d(ChunkCompression::Zstd),
            WriterUnderTest::Core3d(ChunkCompression::Lz4),
            WriterUnderTest::McapCrateZstd {
                level: ZSTD_LEVEL,
                threads: 0,
            },
            WriterUnderTest::McapCrateLz4,
        ] {
            let out = dir.path().join("w.mcap");
            held.write(writer, &out, zero_clock).unwrap();
            let back = HeldMessages::read(&out).unwrap();
            assert_eq!(back.len(), 50, "{writer:?}");
            assert_eq!(back.data_bytes, 50_000, "{writer:?}");
            assert_eq!(back.messages[7], (0, 7, vec![7u8; 1000]), "{writer:?}");
            assert_eq!(back.channels[0].topic, "/a/b");
            assert_eq!(back.channels[0].metadata["core3d.version"], "1");
        }
    }
}
