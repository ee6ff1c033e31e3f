//! Little-endian byte reading and writing with bounds checks: every read names the field it
//! wanted, so a truncated or lying stream gives [`DecodeError::Truncated`], never a panic.

use crate::DecodeError;

/// Cursor over untrusted bytes.
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Reader<'a> {
        Reader { bytes, pos: 0 }
    }
    pub fn position(&self) -> usize {
        self.pos
    }
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.pos
    }
    pub fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], DecodeError> {
        if n > self.remaining() {
            return Err(DecodeError::Truncated {
                what,
                offset: self.pos,
            });
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    pub fn u8(&mut self, what: &'static str) -> Result<u8, DecodeError> {
        Ok(self.take(1, what)?[0])
    }
    pub fn u16(&mut self, what: &'static str) -> Result<u16, DecodeError> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    pub fn u32(&mut self, what: &'static str) -> Result<u32, DecodeError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// An IEEE-754 binary32 that must be finite.
    pub fn f32(&mut self, what: &'static str) -> Result<f32, DecodeError> {
        let x = f32::from_bits(self.u32(what)?);
        if !x.is_finite() {
            return Err(DecodeError::BadValue {
                what,
                detail: format!("{x} is not finite"),
            });
        }
        Ok(x)
    }
    /// Unsigned LEB128, at most 5 bytes (fits u32).
    pub fn varint(&mut self, what: &'static str) -> Result<u32, DecodeError> {
        let mut v: u64 = 0;
        for i in 0..5 {
            let b = self.u8(what)?;
            v |= ((b & 0x7f) as u64) << (7 * i);
            if b & 0x80 == 0 {
                return u32::try_from(v).map_err(|_| DecodeError::BadValue {
                    what,
                    detail: "varint exceeds 32 bits".into(),
                });
            }
        }
        Err(DecodeError::BadValue {
            what,
            detail: "varint longer than 5 bytes".into(),
        })
    }
    /// Zigzag-mapped signed LEB128.
    pub fn svarint(&mut self, what: &'static str) -> Result<i32, DecodeError> {
        Ok(crate::entropy::unzigzag(self.varint(what)?))
    }
}

/// Growable little-endian writer (encoder side).
#[derive(Default)]
pub struct Writer {
    pub bytes: Vec<u8>,
}

impl Writer {
    pub fn u8(&mut self, v: u8) {
        self.bytes.push(v);
    }
    pub fn u16(&mut self, v: u16) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    pub fn varint(&mut self, mut v: u32) {
        loop {
            let b = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                self.bytes.push(b);
                return;
            }
            self.bytes.push(b | 0x80);
        }
    }
    pub fn svarint(&mut self, v: i32) {
        self.varint(crate::entropy::zigzag(v));
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.bytes.extend_from_slice(b);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_round_trip_and_truncation_is_reported() {
        let mut w = Writer::default();
        for v in [0u32, 1, 127, 128, 300, u32::MAX] {
            w.varint(v);
        }
        w.svarint(-5);
        w.f32(1.5);
        let mut r = Reader::new(&w.bytes);
        for v in [0u32, 1, 127, 128, 300, u32::MAX] {
            assert_eq!(r.varint("v").unwrap(), v);
        }
        assert_eq!(r.svarint("s").unwrap(), -5);
        assert_eq!(r.f32("f").unwrap(), 1.5);
        assert!(matches!(
            r.u8("end"),
            Err(DecodeError::Truncated { what: "end", .. })
        ));
        let mut r = Reader::new(&[0xff, 0xff, 0xff, 0xff, 0xff, 0x01]);
        assert!(r.varint("long").is_err());
        let nan = f32::NAN.to_bits().to_le_bytes();
        assert!(Reader::new(&nan).f32("x").is_err());
    }
}
