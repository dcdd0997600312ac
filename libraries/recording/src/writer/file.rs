//! The writing half of a recording's file: each chunk compressed in one call and written with
//! its message indexes, then the summary.

use super::{widen, ChunkCompression, FullChunk, ToFile, ZSTD_LEVEL};
use crate::error::RecordingError;
use crate::mcap_records::{op, record, MAGIC, RECORD_PREFIX};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Bytes per `write` call. One call for a whole compressed chunk (megabytes) cost the kernel
/// four to eight times the CPU of the same bytes in 256 KiB calls, in its copy into the page cache
/// (`copy_folio_from_iter_atomic`: 2.4% against 0.3-0.6% of a recorded run's samples, 64 KiB
/// to 1 MiB calls alike, on the 60-frame run of `core3d bench record`).
const WRITE_BYTES: usize = 256 << 10;

/// Compresses whole chunks (zstd reusing its context from chunk to chunk).
enum Compressor {
    Zstd(zstd::bulk::Compressor<'static>),
    Lz4,
}

impl Compressor {
    fn new(compression: ChunkCompression) -> std::io::Result<Self> {
        Ok(match compression {
            ChunkCompression::Zstd => Self::Zstd(zstd::bulk::Compressor::new(ZSTD_LEVEL)?),
            ChunkCompression::Lz4 => Self::Lz4,
        })
    }

    /// Compresses `input` into `out` and returns the chunk's compression name: "" (stored as
    /// is, `out` unused) where compressing would not make it smaller.
    fn compress(&mut self, input: &[u8], out: &mut Vec<u8>) -> std::io::Result<&'static str> {
        out.clear();
        let name = match self {
            Self::Zstd(zstd) => {
                out.reserve(zstd::compress_bound(input.len()));
                zstd.compress_to_buffer(input, out)?;
                "zstd"
            }
            Self::Lz4 => {
                // No block checksums: the chunk's CRC covers the data, and some MCAP tools
                // miscompute them.
                let mut encoder = lz4::EncoderBuilder::new()
                    .level(1)
                    .block_checksum(lz4::liblz4::BlockChecksum::NoBlockChecksum)
                    .build(&mut *out)?;
                encoder.write_all(input)?;
                encoder.finish().1?;
                "lz4"
            }
        };
        Ok(if out.len() < input.len() { name } else { "" })
    }
}

/// The file and how many bytes it holds; none once finished or after a failed write, whose
/// cause it keeps.
struct FileSink {
    path: PathBuf,
    file: Option<File>,
    position: u64,
    failure: Option<String>,
}

impl FileSink {
    /// The error for a write to a file that is no longer open.
    fn closed(&self) -> RecordingError {
        let message = match &self.failure {
            Some(cause) => format!(
                "an earlier write failed ({cause}); the file ends after its last whole chunk"
            ),
            None => "recording already finished".to_string(),
        };
        RecordingError::content(&self.path, message)
    }

    fn append(&mut self, parts: &[&[u8]]) -> Result<(), RecordingError> {
        let Some(file) = self.file.as_mut() else {
            return Err(self.closed());
        };
        let written = parts
            .iter()
            .flat_map(|part| part.chunks(WRITE_BYTES))
            .try_for_each(|piece| file.write_all(piece));
        match written {
            Ok(()) => {
                self.position += parts.iter().map(|part| part.len() as u64).sum::<u64>();
                Ok(())
            }
            Err(error) => {
                // What is on disk ends with a partial record: nothing more is appended, and
                // readers see the chunks before it.
                self.file = None;
                self.failure = Some(error.to_string());
                Err(RecordingError::io(&self.path, error))
            }
        }
    }
}

/// What the summary section repeats or counts.
#[derive(Default)]
struct SummaryParts {
    schemas: Vec<u8>,
    channels: Vec<u8>,
    schema_count: u16,
    channel_count: u32,
    chunk_indexes: Vec<u8>,
    chunks: u32,
    messages: BTreeMap<u16, u64>,
    bounds: Option<(u64, u64)>,
}

/// The writing half: the file, its chunk compressor and what its summary will hold.
pub struct McapFile {
    sink: FileSink,
    compressor: Compressor,
    compressed: Vec<u8>,
    summary: SummaryParts,
    /// Bytes of message data written.
    data_bytes: u64,
}

impl McapFile {
    /// Creates the file and writes its magic and header.
    pub fn create(path: &Path, compression: ChunkCompression) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|e| RecordingError::io(path, e))?;
        let compressor = Compressor::new(compression).map_err(|e| RecordingError::io(path, e))?;
        let mut mcap = Self {
            sink: FileSink {
                path: path.to_path_buf(),
                file: Some(file),
                position: 0,
                failure: None,
            },
            compressor,
            compressed: Vec::new(),
            summary: SummaryParts::default(),
            data_bytes: 0,
        };
        let mut start = MAGIC.to_vec();
        record(&mut start, op::HEADER, |fields| {
            fields
                .string("")
                .string(concat!("core3d ", env!("CARGO_PKG_VERSION")));
        });
        mcap.sink.append(&[&start])?;
        Ok(mcap)
    }

    pub fn path(&self) -> &Path {
        &self.sink.path
    }

    /// Messages written so far and the bytes of their data.
    pub fn written(&self) -> (u64, u64) {
        (self.summary.messages.values().sum(), self.data_bytes)
    }

    /// An error once the file is finished or a write to it failed.
    pub(super) fn check_open(&self) -> Result<(), RecordingError> {
        match self.sink.file {
            Some(_) => Ok(()),
            None => Err(self.sink.closed()),
        }
    }

    /// Writes a definition or a chunk; a chunk's record buffer comes back for reuse.
    pub fn write(&mut self, item: ToFile) -> Result<Option<Vec<u8>>, RecordingError> {
        self.check_open()?;
        match item {
            ToFile::Schema(record) => {
                self.sink.append(&[&record])?;
                self.summary.schemas.extend_from_slice(&record);
                self.summary.schema_count += 1;
                Ok(None)
            }
            ToFile::Channel(record) => {
                self.sink.append(&[&record])?;
                self.summary.channels.extend_from_slice(&record);
                self.summary.channel_count += 1;
                Ok(None)
            }
            ToFile::Chunk(chunk) => {
                self.write_chunk(&chunk)?;
                Ok(Some(chunk.records))
            }
        }
    }

    /// Compresses a chunk and writes it with its message indexes.
    fn write_chunk(&mut self, chunk: &FullChunk) -> Result<(), RecordingError> {
        let records = &chunk.records;
        let uncompressed_crc = crc32fast::hash(records);
        let compression = self
            .compressor
            .compress(records, &mut self.compressed)
            .map_err(|e| RecordingError::io(&self.sink.path, e))?;
        let stored: &[u8] = if compression.is_empty() {
            records
        } else {
            &self.compressed
        };
        let (start, end) = chunk.bounds;
        let mut header = Vec::with_capacity(64);
        record(&mut header, op::CHUNK, |fields| {
            fields
                .u64(start)
                .u64(end)
                .u64(records.len() as u64)
                .u32(uncompressed_crc)
                .string(compression)
                .u64(stored.len() as u64);
        });
        // The records follow these fields inside the same Chunk record: its length counts them.
        let content = header.len() as u64 - RECORD_PREFIX + stored.len() as u64;
        header[1..9].copy_from_slice(&content.to_le_bytes());

        let chunk_start = self.sink.position;
        let chunk_length = RECORD_PREFIX + content;
        let mut indexes = Vec::new();
        let mut index_offsets = Vec::new();
        for (&channel, entries) in &chunk.index {
            index_offsets.push((channel, chunk_start + chunk_length + indexes.len() as u64));
            record(&mut indexes, op::MESSAGE_INDEX, |fields| {
                fields.u16(channel).prefixed(|array| {
                    for &(time, offset) in entries {
                        array.u64(time).u64(offset);
                    }
                });
            });
        }
        self.sink.append(&[&header, stored, &indexes])?;

        let summary = &mut self.summary;
        record(&mut summary.chunk_indexes, op::CHUNK_INDEX, |fields| {
            fields
                .u64(start)
                .u64(end)
                .u64(chunk_start)
                .u64(chunk_length)
                .prefixed(|map| {
                    for &(channel, offset) in &index_offsets {
                        map.u16(channel).u64(offset);
                    }
                })
                .u64(indexes.len() as u64)
                .string(compression)
                .u64(stored.len() as u64)
                .u64(records.len() as u64);
        });
        summary.chunks += 1;
        for (&channel, entries) in &chunk.index {
            *summary.messages.entry(channel).or_insert(0) += entries.len() as u64;
        }
        summary.bounds = widen(summary.bounds, start);
        summary.bounds = widen(summary.bounds, end);
        self.data_bytes += chunk.data_bytes;
        Ok(())
    }

    fn statistics(&self) -> Vec<u8> {
        let summary = &self.summary;
        let (start, end) = summary.bounds.unwrap_or((0, 0));
        let mut bytes = Vec::new();
        record(&mut bytes, op::STATISTICS, |fields| {
            fields
                .u64(summary.messages.values().sum())
                .u16(summary.schema_count)
                .u32(summary.channel_count)
                // attachments and metadata records
                .u32(0)
                .u32(0)
                .u32(summary.chunks)
                .u64(start)
                .u64(end)
                .prefixed(|map| {
                    for (&channel, &count) in &summary.messages {
                        map.u16(channel).u64(count);
                    }
                });
        });
        bytes
    }

    /// Writes the data section's end and the summary (schemas, channels, chunk indexes,
    /// statistics, their offsets, the footer). Idempotent. After a failed write there is no
    /// summary (the file ends after its last whole chunk, which readers read), and this
    /// repeats that failure.
    pub fn finish(&mut self) -> Result<(), RecordingError> {
        if self.sink.file.is_none() {
            return match self.sink.failure {
                Some(_) => Err(self.sink.closed()),
                None => Ok(()),
            };
        }
        // The data section's CRC is left at 0 ("not computed"): each chunk has its own.
        let mut tail = Vec::new();
        record(&mut tail, op::DATA_END, |fields| {
            fields.u32(0);
        });
        let summary_start = self.sink.position + tail.len() as u64;
        let statistics = self.statistics();
        let mut summary = Vec::new();
        let mut groups = Vec::new();
        for (opcode, group) in [
            (op::SCHEMA, &self.summary.schemas),
            (op::CHANNEL, &self.summary.channels),
            (op::CHUNK_INDEX, &self.summary.chunk_indexes),
            (op::STATISTICS, &statistics),
        ] {
            if !group.is_empty() {
                groups.push((opcode, summary_start + summary.len() as u64, group.len()));
                summary.extend_from_slice(group);
            }
        }
        let offsets_start = summary_start + summary.len() as u64;
        for (opcode, start, length) in groups {
            record(&mut summary, op::SUMMARY_OFFSET, |fields| {
                fields.u8(opcode).u64(start).u64(length as u64);
            });
        }
        // The footer's CRC covers the summary up to and including the footer's offsets.
        let footer_start = summary.len();
        record(&mut summary, op::FOOTER, |fields| {
            fields.u64(summary_start).u64(offsets_start).u32(0);
        });
        let crc = crc32fast::hash(&summary[..summary.len() - 4]);
        summary[footer_start + 9 + 16..].copy_from_slice(&crc.to_le_bytes());
        summary.extend_from_slice(MAGIC);
        // Flushed, not synced: the file is complete for any reader once the process has
        // written it, and an fsync of tens of MB would only guard against power loss, at the
        // end of every run's wall time.
        self.sink.append(&[&tail, &summary])?;
        self.sink.file = None;
        Ok(())
    }
}

impl Drop for McapFile {
    fn drop(&mut self) {
        // A failed write has been reported by the call that met it.
        if self.sink.failure.is_none() {
            if let Err(error) = self.finish() {
                tracing::warn!("{error}");
            }
        }
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    use super::*;
    use crate::writer::ChunkBuilder;

    #[test]
    fn after_a_failed_write_the_file_repeats_its_cause_and_has_no_summary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("full.mcap");
        let mut file = McapFile::create(&path, ChunkCompression::Zstd).unwrap();
        // Every write to /dev/full fails with "no space left on device".
        file.sink.file = Some(File::options().write(true).open("/dev/full").unwrap());
        let mut builder = ChunkBuilder::new();
        builder.core3d_channel("/a/b", "core3d.Frame", 1).unwrap();
        let first = builder.take_output().next().unwrap();
        let error = file.write(first).unwrap_err().to_string();
        assert!(error.contains("full.mcap"), "{error}");
        builder.core3d_channel("/c/d", "core3d.Frame", 1).unwrap();
        let second = builder.take_output().next().unwrap();
        let again = file.write(second).unwrap_err().to_string();
        assert!(again.contains("an earlier write failed"), "{again}");
        assert!(
            again.contains(&error[error.find(": ").unwrap() + 2..]),
            "{again} / {error}"
        );
        let finished = file.finish().unwrap_err().to_string();
        assert_eq!(finished, again);
    }
}
