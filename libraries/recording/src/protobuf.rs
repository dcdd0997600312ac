//! The few pieces of the protobuf wire format that Foxglove's well-known schemas need:
//! a writer for the visualisation channels and a field reader for recordings made by others.
//! (Wire types: 0 varint, 1 fixed64, 2 length-delimited, 5 fixed32.)

/// Appends protobuf fields to a buffer. Nested messages are written into their own buffer and
/// added with [`ProtoWriter::message`].
#[derive(Default)]
pub struct ProtoWriter {
    pub bytes: Vec<u8>,
}

impl ProtoWriter {
    pub fn new() -> Self {
        Self::default()
    }

    fn varint(&mut self, mut value: u64) {
        while value >= 0x80 {
            self.bytes.push((value as u8) | 0x80);
            value >>= 7;
        }
        self.bytes.push(value as u8);
    }

    fn key(&mut self, field: u32, wire_type: u8) {
        self.varint(((field as u64) << 3) | wire_type as u64);
    }

    pub fn uint(&mut self, field: u32, value: u64) {
        if value != 0 {
            self.key(field, 0);
            self.varint(value);
        }
    }

    pub fn bool(&mut self, field: u32, value: bool) {
        self.uint(field, value as u64);
    }

    pub fn fixed32(&mut self, field: u32, value: u32) {
        if value != 0 {
            self.key(field, 5);
            self.bytes.extend_from_slice(&value.to_le_bytes());
        }
    }

    pub fn double(&mut self, field: u32, value: f64) {
        if value != 0.0 {
            self.key(field, 1);
            self.bytes.extend_from_slice(&value.to_le_bytes());
        }
    }

    /// A packed `repeated double`.
    pub fn doubles(&mut self, field: u32, values: &[f64]) {
        if !values.is_empty() {
            self.key(field, 2);
            self.varint(8 * values.len() as u64);
            for value in values {
                self.bytes.extend_from_slice(&value.to_le_bytes());
            }
        }
    }

    pub fn bytes(&mut self, field: u32, value: &[u8]) {
        if !value.is_empty() {
            self.key(field, 2);
            self.varint(value.len() as u64);
            self.bytes.extend_from_slice(value);
        }
    }

    pub fn string(&mut self, field: u32, value: &str) {
        self.bytes(field, value.as_bytes());
    }

    /// A nested message (always written, even when empty, so presence is kept).
    pub fn message(&mut self, field: u32, nested: ProtoWriter) {
        self.key(field, 2);
        self.varint(nested.bytes.len() as u64);
        self.bytes.extend_from_slice(&nested.bytes);
    }

    /// A nested message built by `build`.
    pub fn with(&mut self, field: u32, build: impl FnOnce(&mut ProtoWriter)) {
        let mut nested = ProtoWriter::new();
        build(&mut nested);
        self.message(field, nested);
    }
}

/// One field read from a protobuf message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ProtoValue<'a> {
    Varint(u64),
    Fixed64(u64),
    Bytes(&'a [u8]),
    Fixed32(u32),
}

impl<'a> ProtoValue<'a> {
    pub fn as_u64(&self) -> u64 {
        match *self {
            ProtoValue::Varint(v) | ProtoValue::Fixed64(v) => v,
            ProtoValue::Fixed32(v) => v as u64,
            ProtoValue::Bytes(_) => 0,
        }
    }

    pub fn as_f64(&self) -> f64 {
        match *self {
            ProtoValue::Fixed64(v) => f64::from_bits(v),
            ProtoValue::Fixed32(v) => f32::from_bits(v) as f64,
            ProtoValue::Varint(v) => v as f64,
            ProtoValue::Bytes(_) => 0.0,
        }
    }

    pub fn as_bytes(&self) -> &'a [u8] {
        match *self {
            ProtoValue::Bytes(b) => b,
            _ => &[],
        }
    }

    /// A packed `repeated double` (or a single unpacked element).
    pub fn as_doubles(&self) -> Vec<f64> {
        match *self {
            ProtoValue::Bytes(b) => b
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
                .collect(),
            other => vec![other.as_f64()],
        }
    }
}

/// Splits a protobuf message into (field number, value) pairs; `None` when malformed.
pub fn read_fields(mut bytes: &[u8]) -> Option<Vec<(u32, ProtoValue<'_>)>> {
    fn varint(bytes: &mut &[u8]) -> Option<u64> {
        let mut value = 0u64;
        for shift in (0..64).step_by(7) {
            let (&byte, rest) = bytes.split_first()?;
            *bytes = rest;
            value |= ((byte & 0x7f) as u64) << shift;
            if byte < 0x80 {
                return Some(value);
            }
        }
        None
    }
    let mut fields = Vec::new();
    while !bytes.is_empty() {
        let key = varint(&mut bytes)?;
        let field = (key >> 3) as u32;
        let value = match key & 7 {
            0 => ProtoValue::Varint(varint(&mut bytes)?),
            1 => {
                let (head, rest) = bytes.split_at_checked(8)?;
                bytes = rest;
                ProtoValue::Fixed64(u64::from_le_bytes(head.try_into().ok()?))
            }
            2 => {
                let len = usize::try_from(varint(&mut bytes)?).ok()?;
                let (head, rest) = bytes.split_at_checked(len)?;
                bytes = rest;
                ProtoValue::Bytes(head)
            }
            5 => {
                let (head, rest) = bytes.split_at_checked(4)?;
                bytes = rest;
                ProtoValue::Fixed32(u32::from_le_bytes(head.try_into().ok()?))
            }
            _ => return None,
        };
        fields.push((field, value));
    }
    Some(fields)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_the_wire_format_by_hand() {
        // Field 1 varint 150 is the protobuf documentation's example: 08 96 01.
        let mut writer = ProtoWriter::new();
        writer.uint(1, 150);
        assert_eq!(writer.bytes, [0x08, 0x96, 0x01]);
        // Field 2 string "hi": key 0x12, length 2.
        let mut writer = ProtoWriter::new();
        writer.string(2, "hi");
        assert_eq!(writer.bytes, [0x12, 0x02, b'h', b'i']);
        // Field 3 fixed32 1: key (3<<3)|5 = 0x1d.
        let mut writer = ProtoWriter::new();
        writer.fixed32(3, 1);
        assert_eq!(writer.bytes, [0x1d, 1, 0, 0, 0]);
    }

    #[test]
    fn reads_back_what_it_writes() {
        let mut writer = ProtoWriter::new();
        writer.uint(1, 300);
        writer.double(2, 1.5);
        writer.doubles(3, &[1.0, 2.0]);
        writer.with(4, |nested| nested.string(1, "x"));
        writer.fixed32(5, 7);
        let fields = read_fields(&writer.bytes).unwrap();
        assert_eq!(fields[0], (1, ProtoValue::Varint(300)));
        assert_eq!(fields[1].1.as_f64(), 1.5);
        assert_eq!(fields[2].1.as_doubles(), vec![1.0, 2.0]);
        assert_eq!(
            read_fields(fields[3].1.as_bytes()).unwrap()[0].1.as_bytes(),
            b"x"
        );
        assert_eq!(fields[4].1.as_u64(), 7);
        assert!(read_fields(&[0x12, 0x05, 1]).is_none(), "truncated length");
    }
}
