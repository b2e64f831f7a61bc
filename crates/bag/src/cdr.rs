//! Plain CDR (XCDR1), the serialisation ROS 2 writes into bags: a 4-byte encapsulation header
//! (`00 00` big endian, `00 01` little endian, then two option bytes), then the fields in
//! declaration order, each primitive aligned to its own size (8 for 64-bit values) counted from
//! the end of the header. Strings are a `u32` length that includes the terminating NUL, the
//! bytes and the NUL; sequences a `u32` element count and the elements; fixed arrays just the
//! elements.
//!
//! [`CdrReader`] never panics on any input: every read checks the remaining length and says
//! which field ran past the end.

use std::fmt;

/// Why a CDR payload could not be decoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CdrError {
    /// Byte offset in the payload (header included) where decoding stopped.
    pub offset: usize,
    /// What was being read and what was wrong.
    pub message: String,
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (at byte {})", self.message, self.offset)
    }
}

impl std::error::Error for CdrError {}

/// Encapsulation header length.
const HEADER: usize = 4;

/// Largest sequence length accepted before reading its elements (a hostile length must not
/// make the reader allocate for elements the payload cannot hold).
fn check_count(
    r: &CdrReader<'_>,
    count: usize,
    element: usize,
    field: &str,
) -> Result<(), CdrError> {
    let need = count.checked_mul(element.max(1));
    match need {
        Some(n) if n <= r.remaining() => Ok(()),
        _ => Err(r.error(format!(
            "{field}: sequence of {count} elements does not fit in the {} bytes left (payload cut short?)",
            r.remaining()
        ))),
    }
}

/// Reads a CDR payload.
pub struct CdrReader<'a> {
    data: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header (plain CDR, either byte order).
    pub fn new(data: &'a [u8]) -> Result<CdrReader<'a>, CdrError> {
        if data.len() < HEADER {
            return Err(CdrError {
                offset: 0,
                message: format!(
                    "payload of {} bytes is shorter than the 4-byte CDR header",
                    data.len()
                ),
            });
        }
        let little = match (data[0], data[1]) {
            (0, 0) => false,
            (0, 1) => true,
            (a, b) => {
                return Err(CdrError {
                    offset: 0,
                    message: format!(
                        "encapsulation {a:02x} {b:02x} is not plain CDR (00 00 big endian or 00 01 little endian); XCDR2 and parameter lists are not supported"
                    ),
                });
            }
        };
        Ok(CdrReader {
            data,
            pos: HEADER,
            little,
        })
    }

    /// Whether the payload is little endian.
    pub fn little_endian(&self) -> bool {
        self.little
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn error(&self, message: String) -> CdrError {
        CdrError {
            offset: self.pos,
            message,
        }
    }

    fn align(&mut self, n: usize, field: &str) -> Result<(), CdrError> {
        let rel = self.pos - HEADER;
        let pad = (n - rel % n) % n;
        if pad > self.remaining() {
            return Err(self.error(format!("{field}: payload cut short")));
        }
        self.pos += pad;
        Ok(())
    }

    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8], CdrError> {
        if n > self.remaining() {
            return Err(self.error(format!(
                "{field}: needs {n} bytes, {} left (payload cut short)",
                self.remaining()
            )));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn fixed<const N: usize>(&mut self, field: &str) -> Result<[u8; N], CdrError> {
        self.align(N, field)?;
        let s = self.take(N, field)?;
        let mut b = [0; N];
        b.copy_from_slice(s);
        Ok(b)
    }

    /// A `uint8` (or `bool`, `byte`, `char`).
    pub fn u8(&mut self, field: &str) -> Result<u8, CdrError> {
        Ok(self.take(1, field)?[0])
    }

    /// A `bool` (any non-zero byte is true).
    pub fn bool(&mut self, field: &str) -> Result<bool, CdrError> {
        Ok(self.u8(field)? != 0)
    }

    /// A `uint32`.
    pub fn u32(&mut self, field: &str) -> Result<u32, CdrError> {
        let b = self.fixed::<4>(field)?;
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    /// An `int32`.
    pub fn i32(&mut self, field: &str) -> Result<i32, CdrError> {
        Ok(self.u32(field)? as i32)
    }

    /// A `float64`.
    pub fn f64(&mut self, field: &str) -> Result<f64, CdrError> {
        let b = self.fixed::<8>(field)?;
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    /// A `string` (UTF-8, NUL-terminated on the wire).
    pub fn string(&mut self, field: &str) -> Result<String, CdrError> {
        let len = self.u32(field)? as usize;
        if len == 0 {
            // Some writers put an empty string as a bare zero length.
            return Ok(String::new());
        }
        let bytes = self.take(len, field)?;
        let text = match bytes.split_last() {
            Some((0, text)) => text,
            _ => bytes,
        };
        String::from_utf8(text.to_vec())
            .map_err(|_| self.error(format!("{field}: string is not UTF-8")))
    }

    /// A `uint8[]` sequence, borrowed from the payload.
    pub fn bytes(&mut self, field: &str) -> Result<&'a [u8], CdrError> {
        let n = self.u32(field)? as usize;
        self.take(n, field)
    }

    /// A `float64[]` sequence.
    pub fn f64_seq(&mut self, field: &str) -> Result<Vec<f64>, CdrError> {
        let n = self.u32(field)? as usize;
        if n == 0 {
            return Ok(Vec::new());
        }
        self.align(8, field)?;
        check_count(self, n, 8, field)?;
        (0..n).map(|_| self.f64(field)).collect()
    }

    /// A `float64[N]` fixed array.
    pub fn f64_array<const N: usize>(&mut self, field: &str) -> Result<[f64; N], CdrError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(field)?;
        }
        Ok(out)
    }

    /// A `string[]` sequence.
    pub fn string_seq(&mut self, field: &str) -> Result<Vec<String>, CdrError> {
        let n = self.u32(field)? as usize;
        // Each string takes at least its 4-byte length.
        check_count(self, n, 4, field)?;
        (0..n).map(|_| self.string(field)).collect()
    }

    /// The element count of a sequence of structures, checked against the bytes left with
    /// `min_size` bytes per element.
    pub fn seq_len(&mut self, min_size: usize, field: &str) -> Result<usize, CdrError> {
        let n = self.u32(field)? as usize;
        check_count(self, n, min_size, field)?;
        Ok(n)
    }
}

/// Writes a CDR payload (little endian, as ROS 2 on x86 and ARM writes it, unless
/// [`CdrWriter::big_endian`]).
pub struct CdrWriter {
    buf: Vec<u8>,
    little: bool,
}

impl Default for CdrWriter {
    fn default() -> Self {
        CdrWriter::new()
    }
}

impl CdrWriter {
    /// A little-endian payload.
    pub fn new() -> CdrWriter {
        CdrWriter::with_capacity(64, true)
    }

    /// A big-endian payload (what a big-endian DDS writes; for tests of the reader).
    pub fn big_endian() -> CdrWriter {
        CdrWriter::with_capacity(64, false)
    }

    /// A payload of the given byte order with room for `capacity` bytes.
    pub fn with_capacity(capacity: usize, little: bool) -> CdrWriter {
        let mut buf = Vec::with_capacity(capacity + HEADER);
        buf.extend_from_slice(&[0, u8::from(little), 0, 0]);
        CdrWriter { buf, little }
    }

    fn align(&mut self, n: usize) {
        let rel = self.buf.len() - HEADER;
        let pad = (n - rel % n) % n;
        self.buf.extend(std::iter::repeat_n(0, pad));
    }

    /// A `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    /// A `bool`.
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        let b = if self.little {
            v.to_le_bytes()
        } else {
            v.to_be_bytes()
        };
        self.buf.extend_from_slice(&b);
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        let b = if self.little {
            v.to_le_bytes()
        } else {
            v.to_be_bytes()
        };
        self.buf.extend_from_slice(&b);
    }

    /// A `string`.
    pub fn string(&mut self, v: &str) {
        self.u32(v.len() as u32 + 1);
        self.buf.extend_from_slice(v.as_bytes());
        self.buf.push(0);
    }

    /// A `uint8[]` sequence.
    pub fn bytes(&mut self, v: &[u8]) {
        self.u32(v.len() as u32);
        self.buf.extend_from_slice(v);
    }

    /// A `uint8[]` sequence of `len` bytes filled by `fill` (no intermediate copy).
    pub fn bytes_with(&mut self, len: usize, fill: impl FnOnce(&mut [u8])) {
        self.u32(len as u32);
        let start = self.buf.len();
        self.buf.resize(start + len, 0);
        fill(&mut self.buf[start..]);
    }

    /// A `float64[]` sequence.
    pub fn f64_seq(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for &x in v {
            self.f64(x);
        }
    }

    /// A `float64[N]` fixed array.
    pub fn f64_array(&mut self, v: &[f64]) {
        for &x in v {
            self.f64(x);
        }
    }

    /// A `string[]` sequence.
    pub fn string_seq<S: AsRef<str>>(&mut self, v: &[S]) {
        self.u32(v.len() as u32);
        for s in v {
            self.string(s.as_ref());
        }
    }

    /// The length of a sequence of structures (the elements follow).
    pub fn seq_len(&mut self, n: usize) {
        self.u32(n as u32);
    }

    /// The payload.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_round_trip_in_both_byte_orders() {
        for little in [true, false] {
            let mut w = CdrWriter::with_capacity(0, little);
            w.u8(7);
            w.f64(-1.25);
            w.string("base");
            w.u32(0xdead_beef);
            w.f64_seq(&[1.0, 2.0]);
            w.string_seq(&["a", "bc"]);
            w.bytes(&[1, 2, 3]);
            w.i32(-5);
            let bytes = w.finish();
            // f64 after one byte is aligned to 8 from the end of the header.
            assert_eq!(bytes.len() % 4, 0);
            let mut r = CdrReader::new(&bytes).unwrap();
            assert_eq!(r.little_endian(), little);
            assert_eq!(r.u8("a").unwrap(), 7);
            assert_eq!(r.f64("b").unwrap(), -1.25);
            assert_eq!(r.string("c").unwrap(), "base");
            assert_eq!(r.u32("d").unwrap(), 0xdead_beef);
            assert_eq!(r.f64_seq("e").unwrap(), vec![1.0, 2.0]);
            assert_eq!(r.string_seq("f").unwrap(), vec!["a", "bc"]);
            assert_eq!(r.bytes("g").unwrap(), &[1, 2, 3]);
            assert_eq!(r.i32("h").unwrap(), -5);
            assert_eq!(r.remaining(), 0);
        }
    }

    #[test]
    fn known_bytes_of_a_little_endian_payload() {
        let mut w = CdrWriter::new();
        w.u8(1);
        w.u32(2);
        w.f64(0.0);
        assert_eq!(
            w.finish(),
            vec![0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
        );
    }

    #[test]
    fn cut_short_and_bad_headers_are_errors_not_panics() {
        assert!(CdrReader::new(&[0, 1]).is_err());
        let e = CdrReader::new(&[0, 7, 0, 0]).err().unwrap();
        assert!(e.message.contains("not plain CDR"), "{e}");
        let mut r = CdrReader::new(&[0, 1, 0, 0, 9, 0]).unwrap();
        let e = r.u32("height").unwrap_err();
        assert!(
            e.message.contains("height") && e.message.contains("cut short"),
            "{e}"
        );
        // A sequence claiming more elements than bytes left.
        let mut r = CdrReader::new(&[0, 1, 0, 0, 255, 255, 255, 255]).unwrap();
        assert!(r.f64_seq("d").is_err());
        let mut r = CdrReader::new(&[0, 1, 0, 0, 255, 255, 255, 127]).unwrap();
        assert!(r.string_seq("name").is_err());
    }
}
