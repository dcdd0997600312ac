//! Numeric arrays that travel as raw little-endian bytes (one MessagePack `bin` each), so that
//! point clouds and depth maps cost a copy, not a per-element encoding.

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

macro_rules! le_array {
    ($name:ident, $elem:ty, $what:literal) => {
        #[doc = concat!("A flat array of `", stringify!($elem), "` encoded as little-endian bytes.")]
        #[derive(Clone, Debug, Default, PartialEq)]
        pub struct $name(pub Vec<$elem>);

        impl $name {
            pub fn len(&self) -> usize {
                self.0.len()
            }
            pub fn is_empty(&self) -> bool {
                self.0.is_empty()
            }
            pub fn as_slice(&self) -> &[$elem] {
                &self.0
            }
        }

        impl From<Vec<$elem>> for $name {
            fn from(values: Vec<$elem>) -> Self {
                Self(values)
            }
        }

        impl Serialize for $name {
            fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                // On a little-endian machine the values already are their wire bytes: hand the
                // serializer a view instead of building a copy element by element.
                #[cfg(target_endian = "little")]
                {
                    serializer.serialize_bytes(bytemuck::cast_slice(&self.0))
                }
                #[cfg(not(target_endian = "little"))]
                {
                    const WIDTH: usize = std::mem::size_of::<$elem>();
                    let mut bytes = Vec::with_capacity(self.0.len() * WIDTH);
                    for value in &self.0 {
                        bytes.extend_from_slice(&value.to_le_bytes());
                    }
                    serializer.serialize_bytes(&bytes)
                }
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                struct LeVisitor;
                impl<'de> Visitor<'de> for LeVisitor {
                    type Value = $name;
                    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                        write!(f, "a byte string of little-endian {}", $what)
                    }
                    fn visit_bytes<E: de::Error>(self, bytes: &[u8]) -> Result<$name, E> {
                        const WIDTH: usize = std::mem::size_of::<$elem>();
                        if bytes.len() % WIDTH != 0 {
                            return Err(E::custom(format!(
                                "{} bytes is not a whole number of {}",
                                bytes.len(),
                                $what
                            )));
                        }
                        #[cfg(target_endian = "little")]
                        let values = {
                            let mut values = vec![<$elem>::default(); bytes.len() / WIDTH];
                            bytemuck::cast_slice_mut::<$elem, u8>(&mut values)
                                .copy_from_slice(bytes);
                            values
                        };
                        #[cfg(not(target_endian = "little"))]
                        let values: Vec<$elem> = bytes
                            .chunks_exact(WIDTH)
                            .map(|chunk| {
                                let mut raw = [0u8; WIDTH];
                                raw.copy_from_slice(chunk);
                                <$elem>::from_le_bytes(raw)
                            })
                            .collect();
                        Ok($name(values))
                    }
                    fn visit_byte_buf<E: de::Error>(self, bytes: Vec<u8>) -> Result<$name, E> {
                        self.visit_bytes(&bytes)
                    }
                }
                deserializer.deserialize_bytes(LeVisitor)
            }
        }
    };
}

le_array!(F32Array, f32, "f32 values");
le_array!(I32Array, i32, "i32 values");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_array_is_raw_little_endian_bytes() {
        let array = F32Array(vec![1.0, -2.5]);
        let bytes = rmp_serde::to_vec(&array).unwrap();
        // bin8 marker, length 8, then 1.0f32 and -2.5f32 little-endian.
        assert_eq!(bytes[0], 0xc4);
        assert_eq!(bytes[1], 8);
        assert_eq!(&bytes[2..6], &1.0f32.to_le_bytes());
        assert_eq!(&bytes[6..10], &(-2.5f32).to_le_bytes());
        let back: F32Array = rmp_serde::from_slice(&bytes).unwrap();
        assert_eq!(back, array);
    }

    #[test]
    fn truncated_array_is_an_error() {
        let bytes = rmp_serde::to_vec(&serde_bytes::Bytes::new(&[0u8; 6])).unwrap();
        let err = rmp_serde::from_slice::<I32Array>(&bytes).unwrap_err();
        assert!(err.to_string().contains("6 bytes"), "{err}");
    }
}
