use super::*;
use mcap::records::op;

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Words of a small random vocabulary in random order: zstd's level 1 finds far more of their
/// repeats than its fast levels, so the compressed size tells the levels apart.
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
fn the_fast_negative_zstd_level_reaches_the_compressor() {
    let data = words();
    assert!((data.len() as u64) < CHUNK_BYTES, "one chunk");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("level.mcap");
    let mut file = McapFile::create(&path, ChunkCompression::Zstd).unwrap();
    let channel = file
        .declare(&ChannelSpec::core3d("/a/b", "core3d.Frame", 1))
        .unwrap();
    file.write(channel, 0, &data).unwrap();
    file.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunk = &summary.chunk_indexes[0];
    assert_eq!(chunk.compression, "zstd");
    let stored = chunk.compressed_size as f64;
    let fast = zstd::bulk::compress(&data, ZSTD_LEVEL).unwrap().len() as f64;
    let default = zstd::bulk::compress(&data, 0).unwrap().len() as f64;
    assert!(fast > 1.25 * default, "{fast} vs {default}");
    // The chunk holds the message record (31 bytes around the data) compressed at -30, not at
    // the default level the crate would use for an unsigned 0 or a level it misread.
    assert!(
        (stored / fast - 1.0).abs() < 0.02,
        "chunk {stored} B, level {ZSTD_LEVEL} {fast} B, default level {default} B"
    );
}

/// Every record of `bytes` by opcode, read with the mcap crate's reader checking the chunk,
/// data-section and summary CRCs.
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
    let mut file = McapFile::create(&path, compression).unwrap();
    let frames = file
        .declare(&ChannelSpec::core3d("/a/frames", "core3d.Frame", 2))
        .unwrap();
    let image = file
        .declare(&ChannelSpec::foxglove(
            "/a/frames/image",
            crate::foxglove::RAW_IMAGE,
        ))
        .unwrap();
    assert_eq!((frames, image), (0, 1));
    // Three chunks: the message after each 5 MB image starts a new one.
    for (time, size) in [
        (10u64, 100usize),
        (20, 5 << 20),
        (30, 7),
        (40, 5 << 20),
        (50, 9),
    ] {
        let data: Vec<u8> = (0..size).map(|i| (i % 251) as u8).collect();
        let channel = if size > 1000 { image } else { frames };
        file.write(channel, time, &data).unwrap();
    }
    assert_eq!(file.written(), (5, 100 + 7 + 9 + (10 << 20)));
    file.finish().unwrap();
    // Finishing twice changes nothing; writing after it is an error naming the file.
    file.finish().unwrap();
    let late = file.write(frames, 60, b"x").unwrap_err().to_string();
    assert!(
        late.contains("two.mcap") && late.contains("finished"),
        "{late}"
    );
    let bytes = std::fs::read(&path).unwrap();
    (dir, bytes)
}

#[test]
fn a_recording_is_a_valid_indexed_mcap_file() {
    for compression in [ChunkCompression::Zstd, ChunkCompression::Lz4] {
        let (_dir, bytes) = two_channel_file(compression);
        assert_eq!(&bytes[..8], MAGIC);
        assert_eq!(&bytes[bytes.len() - 8..], MAGIC);
        let opcodes = checked_records(&bytes);
        let count = |opcode| opcodes.iter().filter(|&&o| o == opcode).count();
        assert_eq!(count(op::MESSAGE), 5, "{compression:?}");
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
        let core3d_schema = messages[0].channel.schema.as_ref().unwrap();
        assert_eq!(core3d_schema.encoding, CORE3D_SCHEMA_ENCODING);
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
fn a_message_for_an_undeclared_channel_is_an_error_that_leaves_the_file_open() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ids.mcap");
    let mut file = McapFile::create(&path, ChunkCompression::Zstd).unwrap();
    let spec = ChannelSpec::core3d("/a/b", "core3d.Frame", 1);
    let first = file.declare(&spec).unwrap();
    let error = file.write(first + 1, 0, b"x").unwrap_err().to_string();
    assert!(
        error.contains("ids.mcap") && error.contains("channel 1"),
        "{error}"
    );
    // The file is still open after a caller's mistake.
    file.write(first, 0, b"x").unwrap();
    file.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let stats = mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap();
    assert_eq!(stats.channel_count, 1);
    assert_eq!(
        stats.channel_message_counts.values().collect::<Vec<_>>(),
        [&1]
    );
}

#[test]
fn channel_ids_run_out_with_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("many.mcap");
    let mut file = McapFile::create(&path, ChunkCompression::Zstd).unwrap();
    let mut declared = 0usize;
    let error = loop {
        let spec = ChannelSpec::foxglove(&format!("/t/{declared}"), crate::foxglove::RAW_IMAGE);
        match file.declare(&spec) {
            Ok(_) => declared += 1,
            Err(error) => break error.to_string(),
        }
        assert!(declared <= 1 << 16, "more channels than u16 ids");
    };
    assert_eq!(declared, MAX_CHANNELS);
    assert_eq!(
        error,
        format!(
            "{}: more than 65533 channels in one recording (at `/t/65533`)",
            path.display()
        )
    );
    // The channels before the limit are in the file.
    file.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let stats = mcap::Summary::read(&bytes).unwrap().unwrap().stats.unwrap();
    assert_eq!(stats.channel_count as usize, MAX_CHANNELS);
}

#[cfg(target_os = "linux")]
#[test]
fn after_a_failed_write_the_file_repeats_its_cause() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("full.mcap");
    // Every write to /dev/full fails with "no space left on device".
    let full = File::options().write(true).open("/dev/full").unwrap();
    let mut file = McapFile::over(&path, full, ChunkCompression::Zstd).unwrap();
    // The first call that reaches the disk fails (the header and a schema fill no buffer, so
    // which call that is belongs to the crate): then every later call repeats its cause.
    let spec = ChannelSpec::core3d("/a/b", "core3d.Frame", 1);
    let error = match file.declare(&spec) {
        Err(error) => error,
        Ok(channel) => {
            let noise = vec![7u8; 2 * WRITE_BYTES];
            (0..3 * CHUNK_BYTES / noise.len() as u64)
                .find_map(|time| file.write(channel, time, &noise).err())
                .expect("a write to a full disk fails")
        }
    }
    .to_string();
    // ENOSPC, the cause under the crate's own "I/O error" message.
    assert!(
        error.contains("full.mcap") && error.contains("os error 28"),
        "{error}"
    );
    let again = file.write(0, 99, b"x").unwrap_err().to_string();
    assert!(again.contains("an earlier write failed"), "{again}");
    assert!(
        again.contains(&error[error.find(": ").unwrap() + 2..]),
        "{again} / {error}"
    );
    let finished = file.finish().unwrap_err().to_string();
    assert_eq!(finished, again);
}
