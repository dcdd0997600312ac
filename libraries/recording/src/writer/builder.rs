//! The encoding half of a recording's file: schema and channel ids, message records appended
//! to the open chunk, full chunks queued for [`super::McapFile`].

use super::{widen, ToFile, CORE3D_MESSAGE_ENCODING, CORE3D_SCHEMA_ENCODING, VERSION_KEY};
use crate::foxglove::FoxgloveSchema;
use crate::mcap_records::{op, record, try_record};
use std::collections::{BTreeMap, HashMap};

/// Chunk size: large enough to compress well, small enough that little is lost on a crash.
pub(super) const CHUNK_BYTES: usize = 4 << 20;

/// A chunk's uncompressed records and its index.
pub struct FullChunk {
    pub(super) records: Vec<u8>,
    pub(super) bounds: (u64, u64),
    /// Per channel, each message's log time and offset in `records`.
    pub(super) index: BTreeMap<u16, Vec<(u64, u64)>>,
    /// Bytes of message data (envelopes, Foxglove messages) in `records`.
    pub(super) data_bytes: u64,
}

/// The chunk being filled.
#[derive(Default)]
struct OpenChunk {
    records: Vec<u8>,
    /// The length of `records` after its last whole message.
    committed: usize,
    bounds: Option<(u64, u64)>,
    index: BTreeMap<u16, Vec<(u64, u64)>>,
    data_bytes: u64,
}

/// The encoding half: assigns schema and channel ids, appends message records to the open
/// chunk, and queues what the file must write next.
pub struct ChunkBuilder {
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    sequences: HashMap<u16, u32>,
    chunk: OpenChunk,
    output: Vec<ToFile>,
    /// Record buffers of written chunks, for the next chunks (fresh memory costs a page fault
    /// and a cleared page every 4 KB of a chunk).
    spare: Vec<Vec<u8>>,
}

/// Fails where an id space of the MCAP format (u16 ids) is used up.
#[derive(Debug, thiserror::Error)]
#[error("more than {limit} {what} in one recording")]
pub struct TooMany {
    what: &'static str,
    limit: u32,
}

impl Default for ChunkBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl ChunkBuilder {
    /// Spare record buffers kept at most: the chunks in flight to the file are few.
    const SPARE: usize = 2;

    pub fn new() -> Self {
        Self {
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequences: HashMap::new(),
            chunk: OpenChunk {
                records: Self::fresh_records(),
                ..OpenChunk::default()
            },
            output: Vec::new(),
            spare: Vec::new(),
        }
    }

    /// A new chunk buffer with room for a chunk and its last message: growing one by doubling
    /// copied each chunk again (3% of the recorder's samples on the bundled frames), and room
    /// not written to costs no memory.
    fn fresh_records() -> Vec<u8> {
        Vec::with_capacity(2 * CHUNK_BYTES)
    }

    /// Hands back the records of a chunk the file has written.
    pub fn reuse(&mut self, mut records: Vec<u8>) {
        if self.spare.len() < Self::SPARE {
            records.clear();
            self.spare.push(records);
        }
    }

    /// What the file must write next (definitions and full chunks), in order.
    pub fn take_output(&mut self) -> std::vec::Drain<'_, ToFile> {
        self.output.drain(..)
    }

    fn schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16, TooMany> {
        if let Some(&id) = self.schemas.get(name) {
            return Ok(id);
        }
        // Schema id 0 means "no schema": 65535 ids.
        let id = u16::try_from(self.schemas.len() + 1).map_err(|_| TooMany {
            what: "schemas",
            limit: u16::MAX.into(),
        })?;
        let mut bytes = Vec::new();
        record(&mut bytes, op::SCHEMA, |fields| {
            fields.u16(id).string(name).string(encoding).bytes(data);
        });
        self.output.push(ToFile::Schema(bytes));
        self.schemas.insert(name.to_string(), id);
        Ok(id)
    }

    fn channel(
        &mut self,
        topic: &str,
        schema: u16,
        encoding: &str,
        metadata: &[(&str, &str)],
    ) -> Result<u16, TooMany> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let id = u16::try_from(self.channels.len()).map_err(|_| TooMany {
            what: "channels",
            limit: u32::from(u16::MAX) + 1,
        })?;
        let mut bytes = Vec::new();
        record(&mut bytes, op::CHANNEL, |fields| {
            fields
                .u16(id)
                .u16(schema)
                .string(topic)
                .string(encoding)
                .prefixed(|map| {
                    for (key, value) in metadata {
                        map.string(key).string(value);
                    }
                });
        });
        self.output.push(ToFile::Channel(bytes));
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// The channel of a core3d edge carrying `type_name` at `version`.
    pub fn core3d_channel(
        &mut self,
        topic: &str,
        type_name: &str,
        version: u16,
    ) -> Result<u16, TooMany> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let description = format!(
            "{type_name} version {version}: core3d codec envelope (MessagePack), see docs/messages.md"
        );
        let schema = self.schema(type_name, CORE3D_SCHEMA_ENCODING, description.as_bytes())?;
        let version = version.to_string();
        self.channel(
            topic,
            schema,
            CORE3D_MESSAGE_ENCODING,
            &[(VERSION_KEY, &version)],
        )
    }

    /// The channel of a Foxglove well-known schema (protobuf).
    pub fn foxglove_channel(
        &mut self,
        topic: &str,
        schema: FoxgloveSchema,
    ) -> Result<u16, TooMany> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema = self.schema(schema.name, "protobuf", &schema.descriptor_set())?;
        self.channel(topic, schema, "protobuf", &[])
    }

    /// A channel exactly as another recording declared it: `schema` is (name, encoding, data).
    /// The writer benchmark copies recordings with it.
    pub fn copied_channel(
        &mut self,
        topic: &str,
        schema: (&str, &str, &[u8]),
        message_encoding: &str,
        metadata: &[(&str, &str)],
    ) -> Result<u16, TooMany> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let (name, encoding, data) = schema;
        let schema = self.schema(name, encoding, data)?;
        self.channel(topic, schema, message_encoding, metadata)
    }

    /// Appends a message whose data `write_data` appends to the chunk's records (an envelope
    /// encoded in place); where it fails, the chunk is left as it was.
    pub fn message<E>(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        write_data: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> Result<(), E> {
        let sequence = self.sequences.get(&channel).map_or(1, |last| last + 1);
        let chunk = &mut self.chunk;
        let offset = chunk.records.len();
        let mut data_start = offset;
        try_record(&mut chunk.records, op::MESSAGE, |fields| {
            fields
                .u16(channel)
                .u32(sequence)
                .u64(log_time_ns)
                .u64(log_time_ns);
            data_start = fields.buffer().len();
            write_data(fields.buffer())
        })?;
        chunk.data_bytes += (chunk.records.len() - data_start) as u64;
        chunk
            .index
            .entry(channel)
            .or_default()
            .push((log_time_ns, offset as u64));
        chunk.bounds = widen(chunk.bounds, log_time_ns);
        chunk.committed = chunk.records.len();
        self.sequences.insert(channel, sequence);
        if chunk.records.len() >= CHUNK_BYTES {
            self.close_chunk();
        }
        Ok(())
    }

    /// [`ChunkBuilder::message`] with data that is already bytes (a Foxglove message).
    pub fn message_bytes(&mut self, channel: u16, log_time_ns: u64, data: &[u8]) {
        let appended: Result<(), std::convert::Infallible> =
            self.message(channel, log_time_ns, |out| {
                out.extend_from_slice(data);
                Ok(())
            });
        let Ok(()) = appended;
    }

    /// Queues the open chunk for the file (nothing when it is empty). Bytes after the last
    /// whole message (a message whose encoder panicked half way) are left out.
    pub fn close_chunk(&mut self) {
        self.chunk.records.truncate(self.chunk.committed);
        if self.chunk.records.is_empty() {
            return;
        }
        let records = self.spare.pop().unwrap_or_else(Self::fresh_records);
        let next = OpenChunk {
            records,
            ..OpenChunk::default()
        };
        let full = std::mem::replace(&mut self.chunk, next);
        self.output.push(ToFile::Chunk(FullChunk {
            records: full.records,
            bounds: full.bounds.unwrap_or((0, 0)),
            index: full.index,
            data_bytes: full.data_bytes,
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closes the open chunk and takes it from the builder's output.
    fn closed_chunk(builder: &mut ChunkBuilder) -> FullChunk {
        builder.close_chunk();
        builder
            .take_output()
            .find_map(|item| match item {
                ToFile::Chunk(chunk) => Some(chunk),
                ToFile::Schema(_) | ToFile::Channel(_) => None,
            })
            .unwrap()
    }

    #[test]
    fn a_message_whose_data_fails_leaves_the_chunk_as_it_was() {
        let mut builder = ChunkBuilder::new();
        let channel = builder.core3d_channel("/a/b", "core3d.Frame", 1).unwrap();
        builder
            .message(channel, 5, |out| {
                out.extend_from_slice(b"kept");
                Ok::<(), &str>(())
            })
            .unwrap();
        let failed = builder.message(channel, 6, |out| {
            out.extend_from_slice(b"half an envelope");
            Err("cannot encode")
        });
        assert_eq!(failed, Err("cannot encode"));
        let chunk = closed_chunk(&mut builder);
        // One message record: prefix 9, fixed fields 22, data 4.
        assert_eq!(chunk.records.len(), 9 + 22 + 4);
        assert_eq!((chunk.bounds, chunk.data_bytes), ((5, 5), 4));
        assert_eq!(chunk.index[&channel], vec![(5, 0)]);
        // The failed message took no sequence number.
        builder.message(channel, 7, |_| Ok::<(), ()>(())).unwrap();
        assert_eq!(builder.sequences[&channel], 2);
    }

    #[test]
    fn a_message_whose_encoder_panics_half_way_is_left_out_of_the_chunk() {
        let mut builder = ChunkBuilder::new();
        let channel = builder.core3d_channel("/a/b", "core3d.Frame", 1).unwrap();
        builder.message_bytes(channel, 5, b"kept");
        let panicked = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let _ = builder.message(channel, 6, |out| -> Result<(), ()> {
                out.extend_from_slice(b"half an envelope");
                panic!("encoder bug");
            });
        }));
        assert!(panicked.is_err());
        let chunk = closed_chunk(&mut builder);
        // The first message only: prefix 9, fixed fields 22, data 4.
        assert_eq!(chunk.records.len(), 9 + 22 + 4);
        assert_eq!(chunk.index[&channel], vec![(5, 0)]);
    }

    #[test]
    fn channel_ids_run_out_after_65536_channels_with_an_error() {
        let mut builder = ChunkBuilder::new();
        for n in 0..=u16::MAX as u32 {
            builder
                .foxglove_channel(&format!("/t/{n}"), crate::foxglove::RAW_IMAGE)
                .unwrap();
        }
        let error = builder
            .foxglove_channel("/t/one-more", crate::foxglove::RAW_IMAGE)
            .unwrap_err();
        assert_eq!(
            error.to_string(),
            "more than 65536 channels in one recording"
        );
    }
}
