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

#[derive(Deserialize)]
struct EnvelopeIn<T> {
    body: T,
}

/// Encodes a message with its envelope.
pub fn encode<T: Message>(message: &T) -> Result<Vec<u8>, CodecError> {
    let envelope = EnvelopeOut {
        magic: MAGIC,
        kind: T::NAME,
        version: T::VERSION,
        body: message,
    };
    rmp_serde::to_vec_named(&envelope).map_err(|e| CodecError::Encode(e.to_string()))
}

/// Reads the type name and version of an encoded message without decoding its body.
pub fn peek(bytes: &[u8]) -> Result<(String, u16), CodecError> {
    let header: EnvelopeHeader =
        rmp_serde::from_slice(bytes).map_err(|_| CodecError::NotAMessage)?;
    if header.magic != MAGIC {
        return Err(CodecError::NotAMessage);
    }
    Ok((header.kind, header.version))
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
    let envelope: EnvelopeIn<T> =
        rmp_serde::from_slice(bytes).map_err(|e| CodecError::Malformed(e.to_string()))?;
    Ok(envelope.body)
}
