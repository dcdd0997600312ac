//! The MCAP records a recording writes, laid out as the specification (mcap.dev/spec) has them:
//! each record an opcode and a `u64` content length, then its fields: little-endian integers,
//! strings and byte arrays with a `u32` length prefix, maps and arrays with a `u32` prefix
//! holding their length in bytes.

/// The magic bytes at the start and the end of every MCAP file (version 0).
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Record opcodes.
pub mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// Bytes of a record's opcode and content length.
pub const RECORD_PREFIX: u64 = 9;

/// Appends the fields of one record's content.
pub struct Fields<'a>(&'a mut Vec<u8>);

impl Fields<'_> {
    pub fn u8(&mut self, value: u8) -> &mut Self {
        self.0.push(value);
        self
    }

    pub fn u16(&mut self, value: u16) -> &mut Self {
        self.raw(&value.to_le_bytes())
    }

    pub fn u32(&mut self, value: u32) -> &mut Self {
        self.raw(&value.to_le_bytes())
    }

    pub fn u64(&mut self, value: u64) -> &mut Self {
        self.raw(&value.to_le_bytes())
    }

    /// Bytes as they are, without a length (a message's data, the last field of its record).
    pub fn raw(&mut self, bytes: &[u8]) -> &mut Self {
        self.0.extend_from_slice(bytes);
        self
    }

    /// The record's buffer, for a field whose writer appends to a `Vec` itself (an envelope).
    pub fn buffer(&mut self) -> &mut Vec<u8> {
        self.0
    }

    /// A `u32` length, then the bytes (strings and schema data).
    pub fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        self.u32(bytes.len() as u32).raw(bytes)
    }

    pub fn string(&mut self, text: &str) -> &mut Self {
        self.bytes(text.as_bytes())
    }

    /// A map or an array: the `u32` length in bytes of what `fill` appends, then that.
    pub fn prefixed(&mut self, fill: impl FnOnce(&mut Fields)) -> &mut Self {
        let at = self.0.len();
        self.0.extend_from_slice(&[0; 4]);
        fill(&mut Fields(self.0));
        let length = (self.0.len() - at - 4) as u32;
        self.0[at..at + 4].copy_from_slice(&length.to_le_bytes());
        self
    }
}

/// Appends one record to `out`: `opcode`, the length of what `fill` appends, then that.
pub fn record(out: &mut Vec<u8>, opcode: u8, fill: impl FnOnce(&mut Fields)) {
    let filled: Result<(), std::convert::Infallible> = try_record(out, opcode, |fields| {
        fill(fields);
        Ok(())
    });
    let Ok(()) = filled;
}

/// [`record`] with a `fill` that may fail: then `out` is left as it was.
pub fn try_record<E>(
    out: &mut Vec<u8>,
    opcode: u8,
    fill: impl FnOnce(&mut Fields) -> Result<(), E>,
) -> Result<(), E> {
    let start = out.len();
    out.push(opcode);
    out.extend_from_slice(&[0; 8]);
    if let Err(error) = fill(&mut Fields(out)) {
        out.truncate(start);
        return Err(error);
    }
    let length = (out.len() - start - 9) as u64;
    out[start + 1..start + 9].copy_from_slice(&length.to_le_bytes());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_is_its_opcode_its_content_length_and_its_little_endian_fields() {
        let mut out = Vec::new();
        record(&mut out, op::SCHEMA, |fields| {
            fields
                .u16(0x0102)
                .string("ab")
                .prefixed(|map| {
                    map.u8(7).u32(1);
                })
                .u64(9);
        });
        let expected: Vec<u8> = [
            &[0x03][..],
            // content: 2 + (4 + 2) + (4 + 5) + 8 = 25 bytes
            &[25, 0, 0, 0, 0, 0, 0, 0],
            &[0x02, 0x01],
            &[2, 0, 0, 0, b'a', b'b'],
            &[5, 0, 0, 0, 7, 1, 0, 0, 0],
            &[9, 0, 0, 0, 0, 0, 0, 0],
        ]
        .concat();
        assert_eq!(out, expected);
    }

    #[test]
    fn records_append_after_what_the_buffer_holds() {
        let mut out = MAGIC.to_vec();
        record(&mut out, op::DATA_END, |fields| {
            fields.u32(0);
        });
        assert_eq!(out.len(), 8 + 9 + 4);
        assert_eq!(&out[8..17], &[0x0F, 4, 0, 0, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn a_record_whose_fill_fails_leaves_the_buffer_as_it_was() {
        let mut out = vec![1, 2];
        let failed = try_record(&mut out, op::MESSAGE, |fields| {
            fields.u64(5);
            Err("no")
        });
        assert_eq!(failed, Err("no"));
        assert_eq!(out, vec![1, 2]);
        try_record(&mut out, op::MESSAGE, |fields| {
            fields.buffer().push(9);
            Ok::<(), ()>(())
        })
        .unwrap();
        assert_eq!(out, vec![1, 2, 0x05, 1, 0, 0, 0, 0, 0, 0, 0, 9]);
    }
}
