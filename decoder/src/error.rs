//! Typed decoder errors. Every malformed input maps to one of these; the decoder never panics.
//! Each variant names what it is about (`what`: the field, chunk or object; `frame`: the frame),
//! so a message alone tells which part of which file is wrong. The hostile-file corpus in
//! tests/hostile.rs asserts the variant each kind of damage gives.

use std::fmt;

/// What went wrong while opening or decoding a stream.
#[derive(Debug, Clone, PartialEq)]
pub enum DecodeError {
    /// The byte stream ends before a field that must be there.
    Truncated { what: &'static str, offset: usize },
    /// The magic bytes of `what` are wrong (`"stream"`: not an SAC stream; `"embedded basis"`).
    BadMagic { what: &'static str },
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
    /// Decoding frame `frame` failed: `error` is what went wrong in its data. Only
    /// [`crate::stream::Decoder::next_frame`] (and so `decode_all` and the iterator) wraps
    /// errors this way; `error` is never itself a `Frame`.
    Frame {
        frame: usize,
        error: Box<DecodeError>,
    },
}

impl DecodeError {
    /// The error itself, without the [`DecodeError::Frame`] context around it.
    pub fn root(&self) -> &DecodeError {
        match self {
            DecodeError::Frame { error, .. } => error.root(),
            other => other,
        }
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Truncated { what, offset } => {
                write!(f, "stream truncated: {what} missing at byte {offset}")
            }
            DecodeError::BadMagic { what } => write!(f, "bad magic bytes: not an SAC {what}"),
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
            DecodeError::Frame { frame, error } => write!(f, "frame {frame}: {error}"),
        }
    }
}

impl std::error::Error for DecodeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            DecodeError::Frame { error, .. } => Some(error.as_ref()),
            _ => None,
        }
    }
}
