//! CDR, the serialisation of ROS 2 messages (OMG XCDR version 1, as rmw implementations and rosbag2 write it):
//! a four-byte encapsulation header (`00 01` little-endian, `00 00` big-endian), then the fields in order, each
//! primitive aligned to its size from the start of the data after the header; strings as a u32 length that
//! counts a trailing NUL, then the bytes and the NUL; sequences as a u32 count, then the elements.
//!
//! The reader trusts nothing: every length is checked against the bytes left before anything is allocated, so
//! random bytes are an error, never a panic or a huge allocation (a test feeds it 10,000 random messages).

use crate::RosError;

/// Reads the fields of one message.
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    little: bool,
    message: &'static str,
}

impl<'a> CdrReader<'a> {
    /// A reader of `bytes` (header included) holding a message of type `message` (named in errors).
    pub fn new(bytes: &'a [u8], message: &'static str) -> Result<Self, RosError> {
        let little = match bytes.get(..4) {
            Some([0, 1, _, _]) => true,
            Some([0, 0, _, _]) => false,
            Some(h) => {
                return Err(RosError::Cdr {
                    message,
                    why: format!("encapsulation {:02x} {:02x} is not plain CDR", h[0], h[1]),
                })
            }
            None => {
                return Err(RosError::Cdr {
                    message,
                    why: format!("{} bytes, shorter than the 4-byte header", bytes.len()),
                })
            }
        };
        Ok(Self::from_body(&bytes[4..], little, message))
    }

    /// A reader of a message's fields without the header (as DDS delivers them, the encapsulation apart).
    pub fn from_body(body: &'a [u8], little_endian: bool, message: &'static str) -> Self {
        Self {
            data: body,
            pos: 0,
            little: little_endian,
            message,
        }
    }

    fn error(&self, why: impl Into<String>) -> RosError {
        RosError::Cdr {
            message: self.message,
            why: format!("{} at byte {}", why.into(), self.pos + 4),
        }
    }

    fn take(&mut self, n: usize, align: usize) -> Result<&'a [u8], RosError> {
        let start = self.pos.div_ceil(align) * align;
        let end = start
            .checked_add(n)
            .filter(|e| *e <= self.data.len())
            .ok_or_else(|| self.error(format!("{n} more bytes needed, the message ends")))?;
        self.pos = end;
        Ok(&self.data[start..end])
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N], RosError> {
        let bytes = self.take(N, N)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        if !self.little {
            out.reverse();
        }
        Ok(out)
    }

    /// A `uint8` (or `char`, `byte`).
    pub fn u8(&mut self) -> Result<u8, RosError> {
        Ok(self.take(1, 1)?[0])
    }

    /// An `int8`.
    pub fn i8(&mut self) -> Result<i8, RosError> {
        Ok(i8::from_le_bytes([self.u8()?]))
    }

    /// A `bool`.
    pub fn bool(&mut self) -> Result<bool, RosError> {
        Ok(self.u8()? != 0)
    }

    /// A `uint16`.
    pub fn u16(&mut self) -> Result<u16, RosError> {
        Ok(u16::from_le_bytes(self.array()?))
    }

    /// A `uint32`.
    pub fn u32(&mut self) -> Result<u32, RosError> {
        Ok(u32::from_le_bytes(self.array()?))
    }

    /// An `int32`.
    pub fn i32(&mut self) -> Result<i32, RosError> {
        Ok(i32::from_le_bytes(self.array()?))
    }

    /// A `float32`.
    pub fn f32(&mut self) -> Result<f32, RosError> {
        Ok(f32::from_le_bytes(self.array()?))
    }

    /// A `float64`.
    pub fn f64(&mut self) -> Result<f64, RosError> {
        Ok(f64::from_le_bytes(self.array()?))
    }

    /// A `string`: UTF-8, NUL-terminated.
    pub fn string(&mut self) -> Result<String, RosError> {
        let n = self.u32()? as usize;
        if n == 0 {
            return Ok(String::new());
        }
        let bytes = self.take(n, 1)?;
        let (text, nul) = bytes.split_at(n - 1);
        if nul != [0] {
            return Err(self.error("a string without its trailing NUL"));
        }
        String::from_utf8(text.to_vec()).map_err(|_| self.error("a string that is not UTF-8"))
    }

    /// The count of a sequence whose elements take at least `min_element_bytes` each, checked against the bytes
    /// left.
    pub fn sequence_len(&mut self, min_element_bytes: usize) -> Result<usize, RosError> {
        let n = self.u32()? as usize;
        let left = self.data.len().saturating_sub(self.pos);
        if n.saturating_mul(min_element_bytes.max(1)) > left {
            return Err(self.error(format!("a sequence of {n} elements in {left} bytes")));
        }
        Ok(n)
    }

    /// A `uint8[]` (image data).
    pub fn bytes(&mut self) -> Result<Vec<u8>, RosError> {
        let n = self.sequence_len(1)?;
        Ok(self.take(n, 1)?.to_vec())
    }

    /// A `float64[N]`.
    pub fn f64_array<const N: usize>(&mut self) -> Result<[f64; N], RosError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64()?;
        }
        Ok(out)
    }

    /// A `float64[]`.
    pub fn f64_sequence(&mut self) -> Result<Vec<f64>, RosError> {
        let n = self.sequence_len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }

    /// A `float32[]`.
    pub fn f32_sequence(&mut self) -> Result<Vec<f32>, RosError> {
        let n = self.sequence_len(4)?;
        (0..n).map(|_| self.f32()).collect()
    }

    /// A `string[]`.
    pub fn string_sequence(&mut self) -> Result<Vec<String>, RosError> {
        let n = self.sequence_len(4)?;
        (0..n).map(|_| self.string()).collect()
    }
}

/// Writes one message, little-endian.
pub struct CdrWriter {
    out: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// An empty little-endian message.
    pub fn new() -> Self {
        Self {
            out: vec![0, 1, 0, 0],
        }
    }

    fn align(&mut self, n: usize) {
        let pos = self.out.len() - 4;
        let pad = pos.div_ceil(n) * n - pos;
        self.out.extend(std::iter::repeat_n(0, pad));
    }

    /// A `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.out.push(v);
    }

    /// An `int8`.
    pub fn i8(&mut self, v: i8) {
        self.out.extend(v.to_le_bytes());
    }

    /// A `bool`.
    pub fn bool(&mut self, v: bool) {
        self.out.push(u8::from(v));
    }

    /// A `uint16`.
    pub fn u16(&mut self, v: u16) {
        self.align(2);
        self.out.extend(v.to_le_bytes());
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend(v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.out.extend(v.to_le_bytes());
    }

    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.out.extend(v.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.out.extend(v.to_le_bytes());
    }

    /// A `string`.
    pub fn string(&mut self, v: &str) {
        self.u32(len_u32(v.len() + 1));
        self.out.extend(v.as_bytes());
        self.out.push(0);
    }

    /// The count of a sequence.
    pub fn sequence_len(&mut self, n: usize) {
        self.u32(len_u32(n));
    }

    /// A `uint8[]`.
    pub fn bytes(&mut self, v: &[u8]) {
        self.sequence_len(v.len());
        self.out.extend(v);
    }

    /// A `float64[]`.
    pub fn f64_sequence(&mut self, v: &[f64]) {
        self.sequence_len(v.len());
        v.iter().for_each(|x| self.f64(*x));
    }

    /// A `float32[]`.
    pub fn f32_sequence(&mut self, v: &[f32]) {
        self.sequence_len(v.len());
        v.iter().for_each(|x| self.f32(*x));
    }

    /// A `string[]`.
    pub fn string_sequence(&mut self, v: &[String]) {
        self.sequence_len(v.len());
        v.iter().for_each(|s| self.string(s));
    }

    /// The message's bytes.
    pub fn finish(self) -> Vec<u8> {
        self.out
    }
}

/// A length as CDR's u32; messages here are far below 4 GiB (an image is a few MB), so a longer one saturates
/// and the reader will reject it rather than this writer panicking.
fn len_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}
