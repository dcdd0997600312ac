//! The one binary codec for every message: MessagePack (readable from any language), with an
//! envelope that names the message type and its version. Numeric arrays and images are single
//! `bin` fields of raw little-endian bytes. The layout is written down in `docs/messages.md`.
//!
//! Envelope: a MessagePack map `{"magic": "core3d", "type": NAME, "version": VERSION, "body": BODY}`
//! where BODY is the message struct as a map from field name to value.

use crate::error::CodecError;
use crate::message::Message;
use serde::de::IgnoredAny;
use serde::{Deserialize, Serialize};

pub const MAGIC: &str = "core3d";

#[derive(Serialize)]
struct EnvelopeOut<'a, T> {
    magic: &'a str,
    #[serde(rename = "type")]
    kind: &'a str,
    version: u16,
    body: &'a T,
}

#[derive(Deserialize)]
struct EnvelopeHeader {
    magic: String,
    #[serde(rename = "type")]
    kind: String,
    version: u16,
    #[allow(dead_code)]
    body: IgnoredAny,
}

/// Reads `magic`, `type` and `version` when they come first, as core3d writes them, without
/// touching the body (so a damaged body is reported as malformed, not as "not a message").
fn leading_header(mut bytes: &[u8]) -> Option<(String, String, u16)> {
    let entries = rmp::decode::read_map_len(&mut bytes).ok()?;
    let (mut magic, mut kind, mut version) = (None, None, None);
    for _ in 0..entries.min(3) {
        let mut key = [0u8; 8];
        let key = rmp::decode::read_str(&mut bytes, &mut key).ok()?;
        match key {
            "magic" | "type" => {
                let len = rmp::decode::read_str_len(&mut bytes).ok()? as usize;
                let text = std::str::from_utf8(bytes.get(..len)?).ok()?.to_string();
                bytes = &bytes[len..];
                if key == "magic" {
                    magic = Some(text);
                } else {
                    kind = Some(text);
                }
            }
            "version" => version = Some(rmp::decode::read_int::<u16, _>(&mut bytes).ok()?),
            _ => return None,
        }
    }
    Some((magic?, kind?, version?))
}
#[derive(Deserialize)]
struct EnvelopeIn<T> {
    body: T,
}

/// Encodes a message with its envelope.
pub fn encode<T: Message>(message: &T) -> Result<Vec<u8>, CodecError> {
    let mut bytes = Vec::new();
    encode_into(message, &mut bytes)?;
    Ok(bytes)
}

/// Appends a message with its envelope to `out` and returns the envelope's length: a caller
/// that gathers many large messages in one buffer (a recording's chunk) encodes each in place
/// instead of copying it there.
pub fn encode_into<T: Message>(message: &T, out: &mut Vec<u8>) -> Result<usize, CodecError> {
    let envelope = EnvelopeOut {
        magic: MAGIC,
        kind: T::NAME,
        version: T::VERSION,
        body: message,
    };
    // Two passes: the first only counts bytes (arrays are single slices, so it copies nothing),
    // the second writes into room reserved for that, so a frame of several MB is not copied
    // again each time a growing Vec doubles. (`reserve`, not `reserve_exact`: a chunk that
    // gathers many envelopes still grows by doubling; an empty Vec gets exactly the envelope.)
    let mut counter = ByteCounter(0);
    write_named(&envelope, &mut counter)?;
    out.reserve(counter.0);
    let start = out.len();
    if let Err(error) = write_named(&envelope, &mut *out) {
        out.truncate(start);
        return Err(error);
    }
    Ok(out.len() - start)
}

fn write_named<T: Serialize, W: std::io::Write>(value: &T, out: W) -> Result<(), CodecError> {
    value
        .serialize(&mut rmp_serde::Serializer::new(out).with_struct_map())
        .map_err(|e| CodecError::Encode(e.to_string()))
}

/// An `io::Write` that keeps only the number of bytes written to it.
struct ByteCounter(usize);

impl std::io::Write for ByteCounter {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.0 += bytes.len();
        Ok(bytes.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Reads the type name and version of an encoded message without decoding its body.
pub fn peek(bytes: &[u8]) -> Result<(String, u16), CodecError> {
    let (magic, kind, version) = match leading_header(bytes) {
        Some(header) => header,
        None => {
            let header: EnvelopeHeader =
                rmp_serde::from_slice(bytes).map_err(|_| CodecError::NotAMessage)?;
            (header.magic, header.kind, header.version)
        }
    };
    if magic != MAGIC {
        return Err(CodecError::NotAMessage);
    }
    Ok((kind, version))
}

/// Decodes a message, checking that the envelope names `T` at a version this build reads.
pub fn decode<T: Message>(bytes: &[u8]) -> Result<T, CodecError> {
    let (kind, version) = peek(bytes)?;
    if kind != T::NAME {
        return Err(CodecError::WrongType {
            expected: T::NAME,
            found: kind,
        });
    }
    if version != T::VERSION {
        return Err(CodecError::UnsupportedVersion {
            name: kind,
            found: version,
            supported: T::VERSION,
        });
    }
    // rmp-serde reads byte strings and arrays out of `bytes` and preallocates at most a
    // bounded amount for a declared length, so a header that claims more than is there is an
    // error, not an allocation.
    let envelope: EnvelopeIn<T> =
        rmp_serde::from_slice(bytes).map_err(|e| CodecError::Malformed(e.to_string()))?;
    envelope
        .body
        .check()
        .map_err(|message| CodecError::Inconsistent {
            name: T::NAME,
            message,
        })?;
    Ok(envelope.body)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{Frame, Intrinsics, Mask, MaskSet};
    use crate::F32Array;
    use std::sync::Arc;

    #[test]
    fn encoding_is_rmp_serdes_named_encoding_in_a_buffer_of_exact_size() {
        let message = frame(7, 5);
        let bytes = encode(&message).unwrap();
        let reference = rmp_serde::to_vec_named(&EnvelopeOut {
            magic: MAGIC,
            kind: Frame::NAME,
            version: Frame::VERSION,
            body: &message,
        })
        .unwrap();
        assert_eq!(bytes, reference);
        assert_eq!(bytes.capacity(), bytes.len());
    }

    #[test]
    fn encoding_into_a_buffer_appends_the_same_bytes_after_what_it_holds() {
        let message = frame(7, 5);
        let expected = encode(&message).unwrap();
        let mut out = vec![0xAB; 3];
        let length = encode_into(&message, &mut out).unwrap();
        assert_eq!(length, expected.len());
        assert_eq!(&out[..3], &[0xAB; 3]);
        assert_eq!(&out[3..], &expected[..]);
        assert_eq!(out.capacity(), out.len(), "room for exactly the envelope");
    }

    fn frame(width: u32, height: u32) -> Frame {
        let pixels = (width * height) as usize;
        Frame {
            index: 3,
            timestamp_s: 0.5,
            width,
            height,
            rgb: vec![7; pixels * 3],
            depth_m: F32Array(vec![1.5; pixels]),
            camera_to_world: [0.0; 16],
            intrinsics: Intrinsics {
                fx: 1.0,
                fy: 1.0,
                cx: 0.5,
                cy: 0.5,
            },
            source: "f.jpg".into(),
        }
    }

    fn mask_set() -> MaskSet {
        MaskSet {
            frame: Arc::new(frame(4, 3)),
            masks: vec![Mask::from_pixels(&[(0, 0), (2, 1)], 0.5, 1).unwrap()],
        }
    }

    #[test]
    fn every_truncation_is_an_error_never_a_panic() {
        let bytes = encode(&mask_set()).unwrap();
        for len in 0..bytes.len() {
            assert!(decode::<MaskSet>(&bytes[..len]).is_err(), "{len}");
        }
        assert!(decode::<MaskSet>(&bytes).is_ok());
    }

    #[test]
    fn corrupted_bytes_never_panic() {
        let bytes = encode(&mask_set()).unwrap();
        for at in 0..bytes.len() {
            for value in [0x00, 0x7f, 0xc4, 0xc6, 0xdc, 0xdd, 0xff] {
                let mut damaged = bytes.clone();
                damaged[at] = value;
                let _ = decode::<MaskSet>(&damaged);
                let _ = peek(&damaged);
            }
        }
    }

    /// Replaces the `bin 32` header of the depth array with one that claims 4 GiB.
    #[test]
    fn a_length_claim_beyond_the_bytes_is_rejected_without_allocating_it() {
        let small = frame(2, 2);
        let mut bytes = encode(&small).unwrap();
        let depth = small
            .depth_m
            .0
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<_>>();
        let at = bytes
            .windows(depth.len())
            .position(|w| w == depth.as_slice())
            .unwrap();
        // bin8 header (0xc4, 16) before the payload: make it bin32 claiming u32::MAX bytes.
        assert_eq!(&bytes[at - 2..at], &[0xc4, 16]);
        bytes.splice(at - 2..at, [0xc6, 0xff, 0xff, 0xff, 0xff]);
        let error = decode::<Frame>(&bytes).unwrap_err();
        assert!(matches!(error, CodecError::Malformed(_)), "{error}");
    }

    #[test]
    fn sizes_that_contradict_the_buffers_are_rejected() {
        let mut lying = frame(2, 2);
        lying.width = 100_000;
        lying.height = 100_000;
        let error = decode::<Frame>(&encode(&lying).unwrap()).unwrap_err();
        assert_eq!(
            error.to_string(),
            "inconsistent `core3d.Frame` message: rgb has 12 bytes, expected 30000000000 for 100000x100000"
        );
        let mut masks = mask_set();
        masks.masks[0].bits.push(0);
        let error = decode::<MaskSet>(&encode(&masks).unwrap()).unwrap_err();
        assert!(error.to_string().contains("mask 0: mask has"), "{error}");
    }

    #[test]
    fn unknown_types_and_versions_are_named() {
        let bytes = encode(&frame(1, 1)).unwrap();
        let error = decode::<MaskSet>(&bytes).unwrap_err();
        assert_eq!(
            error.to_string(),
            "expected a `core3d.MaskSet` message, found `core3d.Frame`"
        );
        let future = rmp_serde::to_vec_named(&EnvelopeOut {
            magic: MAGIC,
            kind: "core3d.Frame",
            version: 9,
            body: &frame(1, 1),
        })
        .unwrap();
        assert_eq!(
            decode::<Frame>(&future).unwrap_err().to_string(),
            "`core3d.Frame` message version 9 is not supported (this build reads version 1)"
        );
        assert!(matches!(
            peek(b"\x93\x01\x02\x03"),
            Err(CodecError::NotAMessage)
        ));
    }
}
