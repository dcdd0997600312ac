//! A reader of ROS 2 CDR (XCDR1, as rosbag2 stores it): a 4-byte encapsulation header (byte 1
//! is 0x01 for little-endian, 0x00 for big-endian), then fields each aligned to its own size,
//! counted from the end of the header. Strings are a u32 length including the NUL, then bytes;
//! sequences a u32 count, then elements.
//!
//! Written here rather than with the `cdr` crate: it checks every declared length against the
//! message before allocating (the crate allocates first), borrows from the message, and needs
//! no serde struct per message type; `tools/handwritten-bench` measures both.

pub struct CdrReader<'a> {
    body: &'a [u8],
    offset: usize,
    little_endian: bool,
}

/// Where a message ran out or was malformed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CdrError(pub String);

type Result<T> = std::result::Result<T, CdrError>;

impl<'a> CdrReader<'a> {
    pub fn new(bytes: &'a [u8]) -> Result<Self> {
        if bytes.len() < 4 {
            return Err(CdrError("message shorter than the CDR header".into()));
        }
        let little_endian = match bytes[1] {
            0x00 => false,
            0x01 => true,
            other => return Err(CdrError(format!("unknown CDR encapsulation kind {other}"))),
        };
        Ok(Self {
            body: &bytes[4..],
            offset: 0,
            little_endian,
        })
    }

    fn take(&mut self, len: usize, align: usize) -> Result<&'a [u8]> {
        let start = self.offset.div_ceil(align) * align;
        let end = start
            .checked_add(len)
            .filter(|&end| end <= self.body.len())
            .ok_or_else(|| {
                CdrError(format!("message ends early (needs {len} bytes at {start})"))
            })?;
        self.offset = end;
        Ok(&self.body[start..end])
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N]> {
        let mut bytes: [u8; N] = self
            .take(N, N)?
            .try_into()
            .map_err(|_| CdrError("size".into()))?;
        if !self.little_endian {
            bytes.reverse();
        }
        Ok(bytes)
    }

    pub fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1, 1)?[0])
    }

    pub fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    pub fn i32(&mut self) -> Result<i32> {
        Ok(i32::from_le_bytes(self.array()?))
    }

    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.array()?))
    }

    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N]> {
        let mut values = [0.0; N];
        for value in &mut values {
            *value = self.f64()?;
        }
        Ok(values)
    }

    pub fn string(&mut self) -> Result<String> {
        let len = self.u32()? as usize;
        let bytes = self.take(len, 1)?;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        String::from_utf8(text.to_vec()).map_err(|_| CdrError("string is not UTF-8".into()))
    }

    pub fn bytes(&mut self) -> Result<&'a [u8]> {
        let len = self.u32()? as usize;
        self.take(len, 1)
    }

    pub fn f64_sequence(&mut self) -> Result<Vec<f64>> {
        let count = self.u32()? as usize;
        if count > self.body.len() / 8 {
            return Err(CdrError(format!(
                "sequence of {count} doubles is longer than the message"
            )));
        }
        (0..count).map(|_| self.f64()).collect()
    }

    pub fn sequence_len(&mut self) -> Result<usize> {
        let count = self.u32()? as usize;
        if count > self.body.len() {
            return Err(CdrError(format!(
                "sequence of {count} elements is longer than the message"
            )));
        }
        Ok(count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_aligned_fields_by_hand() {
        // header LE; u8 7; pad 3; u32 5; string "ab" (len 3 incl. NUL); pad to 8; f64 1.5.
        let mut bytes = vec![
            0, 1, 0, 0, 7, 0, 0, 0, 5, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0,
        ];
        bytes.push(0); // body offset 15 -> 16 (8-aligned)
        bytes.extend_from_slice(&1.5f64.to_le_bytes());
        let mut reader = CdrReader::new(&bytes).unwrap();
        assert_eq!(reader.u8().unwrap(), 7);
        assert_eq!(reader.u32().unwrap(), 5);
        assert_eq!(reader.string().unwrap(), "ab");
        assert_eq!(reader.f64().unwrap(), 1.5);
        assert!(reader.u8().is_err(), "past the end");
    }

    #[test]
    fn reads_big_endian() {
        let bytes = [0, 0, 0, 0, 0, 0, 1, 2];
        assert_eq!(CdrReader::new(&bytes).unwrap().u32().unwrap(), 258);
    }
}
