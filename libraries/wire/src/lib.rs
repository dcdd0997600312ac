//! The framing of samples on a remote edge. Little-endian, fixed headers:
//!
//! ```text
//! data:   "C3DT" u8 version=2  u8 kind=1  u64 index  u64 seq  payload (core3d codec bytes)
//! end:    "C3DT" u8 version=2  u8 kind=2  u64 count  u64 0
//! credit: "C3DT" u8 version=2  u8 kind=3  u64 consumed  u64 window
//! ```
//!
//! `index` counts the stream's data samples from 0; `count` is how many there were; `consumed`
//! is how many samples (data and end) the consumer has taken so far; `window` is how many
//! samples the consumer lets be in flight (its own channel capacity: the receiver sets the
//! window, the sender obeys it). Decoding checks every length and never panics.

pub const MAGIC: [u8; 4] = *b"C3DT";
/// Version 2 added the credit's window (version 1 credits had only `consumed`).
pub const VERSION: u8 = 2;
const KIND_DATA: u8 = 1;
const KIND_END: u8 = 2;
const KIND_CREDIT: u8 = 3;
/// Bytes before the payload of a data sample.
pub const DATA_HEADER_LEN: usize = 4 + 1 + 1 + 8 + 8;
const CREDIT_LEN: usize = 4 + 1 + 1 + 8 + 8;

/// A decoded sample of a data key.
#[derive(Debug, PartialEq, Eq)]
pub enum Frame<'a> {
    Data {
        index: u64,
        seq: u64,
        payload: &'a [u8],
    },
    End {
        count: u64,
    },
}

#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("{0} bytes is too short for a core3d transport header")]
    TooShort(usize),
    #[error("not a core3d transport sample (bad magic)")]
    BadMagic,
    #[error("transport version {0} is not supported (this build speaks version {VERSION})")]
    UnsupportedVersion(u8),
    #[error("unknown sample kind {0}")]
    UnknownKind(u8),
    #[error("an end-of-stream sample carries {0} trailing bytes")]
    TrailingBytes(usize),
    #[error("a credit sample announces a window of 0 (it must be at least 1)")]
    ZeroWindow,
}

/// A decoded credit sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Credit {
    pub consumed: u64,
    pub window: u64,
}

fn header(kind: u8, capacity: usize) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(capacity);
    bytes.extend_from_slice(&MAGIC);
    bytes.push(VERSION);
    bytes.push(kind);
    bytes
}

pub fn encode_data(index: u64, seq: u64, payload: &[u8]) -> Vec<u8> {
    let mut bytes = header(KIND_DATA, DATA_HEADER_LEN + payload.len());
    bytes.extend_from_slice(&index.to_le_bytes());
    bytes.extend_from_slice(&seq.to_le_bytes());
    bytes.extend_from_slice(payload);
    bytes
}

pub fn encode_end(count: u64) -> Vec<u8> {
    let mut bytes = header(KIND_END, DATA_HEADER_LEN);
    bytes.extend_from_slice(&count.to_le_bytes());
    bytes.extend_from_slice(&0u64.to_le_bytes());
    bytes
}

pub fn encode_credit(credit: Credit) -> Vec<u8> {
    let mut bytes = header(KIND_CREDIT, CREDIT_LEN);
    bytes.extend_from_slice(&credit.consumed.to_le_bytes());
    bytes.extend_from_slice(&credit.window.to_le_bytes());
    bytes
}

fn check_header(bytes: &[u8], min_len: usize) -> Result<u8, WireError> {
    if bytes.len() < min_len {
        return Err(WireError::TooShort(bytes.len()));
    }
    if bytes[..4] != MAGIC {
        return Err(WireError::BadMagic);
    }
    if bytes[4] != VERSION {
        return Err(WireError::UnsupportedVersion(bytes[4]));
    }
    Ok(bytes[5])
}

fn u64_at(bytes: &[u8], at: usize) -> u64 {
    let mut raw = [0u8; 8];
    raw.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(raw)
}

pub fn decode_frame(bytes: &[u8]) -> Result<Frame<'_>, WireError> {
    match check_header(bytes, DATA_HEADER_LEN)? {
        KIND_DATA => Ok(Frame::Data {
            index: u64_at(bytes, 6),
            seq: u64_at(bytes, 14),
            payload: &bytes[DATA_HEADER_LEN..],
        }),
        KIND_END if bytes.len() == DATA_HEADER_LEN => Ok(Frame::End {
            count: u64_at(bytes, 6),
        }),
        KIND_END => Err(WireError::TrailingBytes(bytes.len() - DATA_HEADER_LEN)),
        other => Err(WireError::UnknownKind(other)),
    }
}

pub fn decode_credit(bytes: &[u8]) -> Result<Credit, WireError> {
    match check_header(bytes, CREDIT_LEN)? {
        KIND_CREDIT if bytes.len() == CREDIT_LEN => match u64_at(bytes, 14) {
            0 => Err(WireError::ZeroWindow),
            window => Ok(Credit {
                consumed: u64_at(bytes, 6),
                window,
            }),
        },
        KIND_CREDIT => Err(WireError::TrailingBytes(bytes.len() - CREDIT_LEN)),
        other => Err(WireError::UnknownKind(other)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_header_is_the_documented_layout() {
        let bytes = encode_data(2, 7, b"xy");
        assert_eq!(
            bytes,
            [
                b'C', b'3', b'D', b'T', 2, 1, 2, 0, 0, 0, 0, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0, b'x',
                b'y'
            ]
        );
        assert_eq!(
            decode_frame(&bytes).unwrap(),
            Frame::Data {
                index: 2,
                seq: 7,
                payload: b"xy"
            }
        );
    }

    #[test]
    fn end_and_credit_round_trip() {
        assert_eq!(
            decode_frame(&encode_end(5)).unwrap(),
            Frame::End { count: 5 }
        );
        let credit = Credit {
            consumed: 9,
            window: 4,
        };
        assert_eq!(decode_credit(&encode_credit(credit)).unwrap(), credit);
    }

    #[test]
    fn credit_header_is_the_documented_layout() {
        let bytes = encode_credit(Credit {
            consumed: 3,
            window: 258,
        });
        assert_eq!(
            bytes,
            [b'C', b'3', b'D', b'T', 2, 3, 3, 0, 0, 0, 0, 0, 0, 0, 2, 1, 0, 0, 0, 0, 0, 0]
        );
        let zero = encode_credit(Credit {
            consumed: 3,
            window: 0,
        });
        assert_eq!(decode_credit(&zero), Err(WireError::ZeroWindow));
        // A version-1 credit (14 bytes, no window) is refused, never misread.
        let mut old = bytes[..14].to_vec();
        old[4] = 1;
        assert_eq!(decode_credit(&old), Err(WireError::TooShort(14)));
        let mut old = bytes.clone();
        old[4] = 1;
        assert_eq!(decode_credit(&old), Err(WireError::UnsupportedVersion(1)));
    }

    #[test]
    fn bad_samples_are_errors() {
        assert_eq!(decode_frame(b"C3DT"), Err(WireError::TooShort(4)));
        let mut bytes = encode_data(0, 0, b"");
        bytes[0] = b'X';
        assert_eq!(decode_frame(&bytes), Err(WireError::BadMagic));
        let mut bytes = encode_data(0, 0, b"");
        bytes[4] = 9;
        assert_eq!(decode_frame(&bytes), Err(WireError::UnsupportedVersion(9)));
        let mut bytes = encode_data(0, 0, b"");
        bytes[5] = 42;
        assert_eq!(decode_frame(&bytes), Err(WireError::UnknownKind(42)));
        let mut bytes = encode_end(1);
        bytes.push(0);
        assert_eq!(decode_frame(&bytes), Err(WireError::TrailingBytes(1)));
        assert_eq!(
            decode_credit(&encode_end(1)),
            Err(WireError::UnknownKind(2))
        );
        let mut credit = encode_credit(Credit {
            consumed: 1,
            window: 1,
        });
        credit.push(0);
        assert_eq!(decode_credit(&credit), Err(WireError::TrailingBytes(1)));
        assert!(decode_credit(&encode_data(0, 0, b"")).is_err());
    }

    #[test]
    fn every_prefix_of_a_sample_decodes_without_panic() {
        let bytes = encode_data(3, 4, b"payload");
        for len in 0..bytes.len() {
            let _ = decode_frame(&bytes[..len]);
            let _ = decode_credit(&bytes[..len]);
        }
    }
}
