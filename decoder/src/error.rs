//! Typed decoder errors. Every malformed input maps to one of these; the decoder never panics.

use std::fmt;

/// What went wrong while opening or decoding a stream.
#[derive(Debug, Clone, PartialEq)]
pub enum DecodeError {
    /// The byte stream ends before a field that must be there.
    Truncated { what: &'static str, offset: usize },
    /// The magic bytes are wrong: not an SAC stream.
    BadMagic,
    /// A version this decoder does not implement.
    UnsupportedVersion(u16),
    /// A declared count or size is impossible for the bytes present or beyond a limit.
    BadCount {
        what: &'static str,
        value: u64,
        limit: u64,
    },
    /// A field holds a value outside its defined range (NaN, Inf, unknown enum, bad index).
    BadValue { what: &'static str, detail: String },
    /// The basis derived here does not match the fingerprint the encoder stored.
    BasisMismatch { detail: String },
    /// The mesh cannot carry a basis (too few vertices, degenerate everywhere, ...).
    BadMesh(String),
    /// The numerical solver failed (factorization of a singular system, no convergence).
    Numerical(String),
    /// The glTF JSON of the extension is malformed.
    Json(String),
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Truncated { what, offset } => {
                write!(f, "stream truncated: {what} missing at byte {offset}")
            }
            DecodeError::BadMagic => write!(f, "not an EXT_spectral_animation stream (bad magic)"),
            DecodeError::UnsupportedVersion(v) => write!(f, "unsupported stream version {v}"),
            DecodeError::BadCount { what, value, limit } => {
                write!(f, "invalid {what}: {value} (limit {limit})")
            }
            DecodeError::BadValue { what, detail } => write!(f, "invalid {what}: {detail}"),
            DecodeError::BasisMismatch { detail } => write!(
                f,
                "derived basis does not match the stored fingerprint ({detail}); \
                 re-encode with --basis embedded"
            ),
            DecodeError::BadMesh(s) => write!(f, "bad base mesh: {s}"),
            DecodeError::Numerical(s) => write!(f, "numerical failure: {s}"),
            DecodeError::Json(s) => write!(f, "bad extension JSON: {s}"),
        }
    }
}

impl std::error::Error for DecodeError {}
