//! Versioned, self-contained binary form of a simulation's evolving state.
//!
//! Layout (little-endian): the 8-byte magic `ACDEPSIM`, the format version (u32), the case
//! fingerprint (u64, FNV-1a over the crate version and the case's canonical TOML), then the
//! sections written by `Simulation::save_state`, every `f64` as its exact bit pattern so that a
//! restored run continues bit-identically.

use crate::error::{Error, Result};
use nalgebra::{Complex, Vector2, Vector3};

/// Magic bytes at the start of every saved state.
pub const MAGIC: &[u8; 8] = b"ACDEPSIM";
/// Format version; bump it whenever the layout changes.
pub const FORMAT_VERSION: u32 = 6;

/// FNV-1a 64-bit hash (deterministic across processes and platforms).
pub fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in parts {
        for &b in *p {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
        // Separator so that ("ab", "c") and ("a", "bc") differ.
        h ^= 0xff;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Appends values to a byte buffer.
#[derive(Debug, Default)]
pub struct Writer {
    /// The bytes written so far.
    pub bytes: Vec<u8>,
}

impl Writer {
    /// A writer that starts with the header.
    pub fn with_header(fingerprint: u64) -> Self {
        let mut w = Writer::default();
        w.bytes.extend_from_slice(MAGIC);
        w.u32(FORMAT_VERSION);
        w.u64(fingerprint);
        w
    }
    /// A `u32`.
    pub fn u32(&mut self, v: u32) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// A `bool`.
    pub fn bool(&mut self, v: bool) {
        self.bytes.push(v as u8);
    }
    /// An `f64`, bit-exact.
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    /// A length-prefixed slice of `f64`.
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.f64(x);
        }
    }
    /// A length-prefixed slice of 2-vectors.
    pub fn vec2s(&mut self, v: &[Vector2<f64>]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(x.x);
            self.f64(x.y);
        }
    }
    /// A length-prefixed slice of 3-vectors.
    pub fn vec3s(&mut self, v: &[Vector3<f64>]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(x[0]);
            self.f64(x[1]);
            self.f64(x[2]);
        }
    }
    /// A length-prefixed slice of complex numbers.
    #[allow(dead_code)]
    pub fn complexes(&mut self, v: &[Complex<f64>]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(x.re);
            self.f64(x.im);
        }
    }
}

/// Reads values back, with a clear error on truncation or mismatch.
#[derive(Debug)]
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

fn truncated() -> Error {
    Error::State("saved state is truncated or corrupt".into())
}

impl<'a> Reader<'a> {
    /// Checks the header: magic, version and the case fingerprint.
    pub fn new(bytes: &'a [u8], fingerprint: u64) -> Result<Self> {
        if bytes.len() < 20 || &bytes[..8] != MAGIC {
            return Err(Error::State(
                "not an acdep saved state (bad magic bytes)".into(),
            ));
        }
        let mut r = Reader { bytes, at: 8 };
        let version = r.u32()?;
        if version != FORMAT_VERSION {
            return Err(Error::State(format!(
                "saved state has format version {version}; this build of acdep {} reads version {FORMAT_VERSION}",
                crate::VERSION
            )));
        }
        let fp = r.u64()?;
        if fp != fingerprint {
            return Err(Error::State(format!(
                "saved state belongs to another case or acdep version (fingerprint {fp:016x}, \
                 this simulation {fingerprint:016x})"
            )));
        }
        Ok(r)
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).ok_or_else(truncated)?;
        let s = self.bytes.get(self.at..end).ok_or_else(truncated)?;
        self.at = end;
        Ok(s)
    }
    /// A `u32`.
    pub fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    /// A `u64`.
    pub fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    /// A `bool`.
    pub fn bool(&mut self) -> Result<bool> {
        match self.take(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(truncated()),
        }
    }
    /// An `f64`.
    pub fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn len(&mut self, expected: usize) -> Result<()> {
        let n = self.u64()?;
        if n != expected as u64 {
            return Err(Error::State(format!(
                "saved state has an array of {n} entries where {expected} were expected"
            )));
        }
        Ok(())
    }
    /// A slice of `f64` of exactly `out.len()` entries.
    pub fn f64s(&mut self, out: &mut [f64]) -> Result<()> {
        self.len(out.len())?;
        for x in out {
            *x = self.f64()?;
        }
        Ok(())
    }
    /// 2-vectors into `out`.
    pub fn vec2s(&mut self, out: &mut [Vector2<f64>]) -> Result<()> {
        self.len(out.len())?;
        for x in out {
            *x = Vector2::new(self.f64()?, self.f64()?);
        }
        Ok(())
    }
    /// 3-vectors into `out`.
    pub fn vec3s(&mut self, out: &mut [Vector3<f64>]) -> Result<()> {
        self.len(out.len())?;
        for x in out {
            *x = Vector3::new(self.f64()?, self.f64()?, self.f64()?);
        }
        Ok(())
    }
    /// Complex numbers into `out`.
    #[allow(dead_code)]
    pub fn complexes(&mut self, out: &mut [Complex<f64>]) -> Result<()> {
        self.len(out.len())?;
        for x in out {
            *x = Complex::new(self.f64()?, self.f64()?);
        }
        Ok(())
    }
    /// Fails unless every byte was read.
    pub fn finish(self) -> Result<()> {
        if self.at == self.bytes.len() {
            Ok(())
        } else {
            Err(Error::State(format!(
                "saved state has {} unexpected trailing bytes",
                self.bytes.len() - self.at
            )))
        }
    }
}
