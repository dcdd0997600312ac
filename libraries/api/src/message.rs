//! Message types: named, versioned plain data that flows between operators.

use crate::codec;
use crate::error::CodecError;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::any::{Any, TypeId};
use std::fmt;
use std::sync::Arc;

/// A message that flows on a channel. `NAME` and `VERSION` go into every encoded message, so a
/// recording or a peer in another language knows what it holds (see `docs/messages.md`).
pub trait Message: Serialize + DeserializeOwned + Send + Sync + 'static {
    const NAME: &'static str;
    const VERSION: u16;

    /// Consistency checks a decoded message must pass (buffer sizes against the sizes it
    /// declares), so that bytes from the network cannot make an operator index out of range
    /// or allocate what a header claims.
    fn check(&self) -> Result<(), String> {
        Ok(())
    }
}

/// A message in flight inside one process: shared by reference, never deep-copied.
pub type AnyMessage = Arc<dyn Any + Send + Sync>;

/// Appends a type-erased message's envelope to a buffer and returns the envelope's length.
type EncodeFn = fn(&AnyMessage, &mut Vec<u8>) -> Result<usize, CodecError>;

/// The run-time description of a [`Message`] type, used to type-check graph wiring and to
/// encode or decode type-erased messages (for transports and recordings).
#[derive(Clone, Copy)]
pub struct MessageType {
    pub name: &'static str,
    pub version: u16,
    type_id: fn() -> TypeId,
    encode: EncodeFn,
    decode: fn(&[u8]) -> Result<AnyMessage, CodecError>,
}

impl MessageType {
    pub fn of<T: Message>() -> Self {
        Self {
            name: T::NAME,
            version: T::VERSION,
            type_id: TypeId::of::<T>,
            encode: encode_erased::<T>,
            decode: decode_erased::<T>,
        }
    }

    /// Whether a message of this type can feed a port of `other` type.
    pub fn same_as(&self, other: &MessageType) -> bool {
        (self.type_id)() == (other.type_id)()
    }

    pub fn holds(&self, message: &AnyMessage) -> bool {
        (**message).type_id() == (self.type_id)()
    }

    pub fn encode(&self, message: &AnyMessage) -> Result<Vec<u8>, CodecError> {
        let mut bytes = Vec::new();
        (self.encode)(message, &mut bytes)?;
        Ok(bytes)
    }

    /// [`MessageType::encode`], appended to a buffer of the caller's: see
    /// [`codec::encode_into`].
    pub fn encode_into(
        &self,
        message: &AnyMessage,
        out: &mut Vec<u8>,
    ) -> Result<usize, CodecError> {
        (self.encode)(message, out)
    }

    pub fn decode(&self, bytes: &[u8]) -> Result<AnyMessage, CodecError> {
        (self.decode)(bytes)
    }
}

impl fmt::Debug for MessageType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}@v{}", self.name, self.version)
    }
}

impl fmt::Display for MessageType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

fn encode_erased<T: Message>(message: &AnyMessage, out: &mut Vec<u8>) -> Result<usize, CodecError> {
    let typed = message.downcast_ref::<T>().ok_or(CodecError::WrongType {
        expected: T::NAME,
        found: "another Rust type".to_string(),
    })?;
    codec::encode_into(typed, out)
}

fn decode_erased<T: Message>(bytes: &[u8]) -> Result<AnyMessage, CodecError> {
    let typed: T = codec::decode(bytes)?;
    Ok(Arc::new(typed))
}
