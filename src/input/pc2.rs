//! PC2 point cache (little-endian): 12-byte signature `POINTCACHE2\0`, i32 version = 1,
//! i32 numPoints, f32 startFrame, f32 sampleRate, i32 numSamples, then
//! numSamples × numPoints × 3 f32 (x, y, z).
//!
//! `sampleRate` is the step in frames between samples (3ds Max / Blender meaning), so a PC2
//! file states no frame rate: [`PointCache::fps`] is None.

use super::{
    check_budget, check_writable, open_regular, read_frames, write_file, InputError,
    InputErrorKind, Limits, PointCache, Sequence,
};
use std::io::Read;
use std::path::Path;

pub const PC2_MAGIC: &[u8; 12] = b"POINTCACHE2\0";
pub const PC2_HEADER_BYTES: usize = 32;

/// Read a PC2 file: a regular file whose length matches its header, at most
/// [`MAX_COORDINATES`](super::MAX_COORDINATES) coordinates, read as a stream.
pub fn read_pc2(path: &Path) -> Result<PointCache, InputError> {
    read_pc2_with(path, &Limits::default())
}

/// [`read_pc2`] under the given limits.
pub fn read_pc2_with(path: &Path, limits: &Limits) -> Result<PointCache, InputError> {
    let (mut r, len) = open_regular(path, u64::MAX, "a PC2 file")?;
    parse_pc2_from(path, &mut r, len, limits)
}

/// Parse PC2 bytes; `path` only names the source in error messages.
pub fn parse_pc2(path: &Path, bytes: &[u8]) -> Result<PointCache, InputError> {
    parse_pc2_from(
        path,
        &mut &bytes[..],
        bytes.len() as u64,
        &Limits::default(),
    )
}

fn le_i32(b: &[u8], at: usize) -> i32 {
    i32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Parse a PC2 stream of `len` bytes: the header is checked against `len` and the budget
/// before any frame is allocated.
fn parse_pc2_from(
    path: &Path,
    r: &mut impl Read,
    len: u64,
    limits: &Limits,
) -> Result<PointCache, InputError> {
    if len < PC2_HEADER_BYTES as u64 {
        return Err(InputError::at(
            path,
            format!("truncated PC2 header: expected {PC2_HEADER_BYTES} bytes, file has {len}"),
        ));
    }
    let mut head = [0u8; PC2_HEADER_BYTES];
    r.read_exact(&mut head).map_err(|e| {
        InputError::new(
            InputErrorKind::Io,
            path,
            format!("cannot read the PC2 header: {e}"),
        )
    })?;
    let (n, frames) = parse_header(path, &head, len)?;
    check_budget(path, frames as u64, n as u64, "PC2 file declares", limits)?;
    let frames = read_frames(path, r, frames, n, f32::from_le_bytes)?;
    Ok(PointCache { frames, fps: None })
}

/// Checks the 32-byte header against the file length; returns (points, frames).
fn parse_header(path: &Path, bytes: &[u8], len: u64) -> Result<(usize, usize), InputError> {
    if &bytes[..12] != PC2_MAGIC {
        return Err(InputError::at(
            path,
            format!(
                "bad PC2 signature {:?} at byte 0: expected \"POINTCACHE2\\0\"",
                String::from_utf8_lossy(&bytes[..12])
            ),
        ));
    }
    let version = le_i32(bytes, 12);
    if version != 1 {
        return Err(InputError::at(
            path,
            format!("unsupported PC2 version {version} at byte 12: expected 1"),
        ));
    }
    let num_points = le_i32(bytes, 16);
    let num_samples = le_i32(bytes, 28);
    if num_samples == 0 {
        return Err(InputError::at(
            path,
            "PC2 file declares zero frames (numSamples = 0 at byte 28)",
        ));
    }
    if num_samples < 0 {
        return Err(InputError::at(
            path,
            format!("PC2 file declares a negative frame count {num_samples} (byte 28)"),
        ));
    }
    if num_points <= 0 {
        return Err(InputError::at(
            path,
            format!("PC2 file declares {num_points} points per frame (byte 16)"),
        ));
    }
    let (n, frames) = (num_points as usize, num_samples as usize);
    let frame_bytes = n as u128 * 12;
    let expected = PC2_HEADER_BYTES as u128 + frames as u128 * frame_bytes;
    let actual = len as u128;
    if actual < expected {
        let complete = (actual - PC2_HEADER_BYTES as u128) / frame_bytes;
        return Err(InputError::at(
            path,
            format!(
                "truncated PC2 file: expected {expected} bytes ({frames} frames × {n} points × 12 + {PC2_HEADER_BYTES} header), found {actual}; frame {complete} (0-based) is incomplete"
            ),
        ));
    }
    if actual > expected {
        return Err(InputError::at(
            path,
            format!(
                "PC2 file has {} bytes after the {frames} declared frames × {n} points (expected {expected} bytes, found {actual})",
                actual - expected
            ),
        ));
    }
    Ok((n, frames))
}

/// PC2 bytes of a sequence (startFrame 0, sampleRate 1).
pub fn pc2_bytes(path: &Path, seq: &Sequence) -> Result<Vec<u8>, InputError> {
    let n = check_writable(path, seq)?;
    let mut out = Vec::with_capacity(PC2_HEADER_BYTES + seq.frames.len() * n * 12);
    out.extend_from_slice(PC2_MAGIC);
    out.extend_from_slice(&1i32.to_le_bytes());
    out.extend_from_slice(&(n as i32).to_le_bytes());
    out.extend_from_slice(&0f32.to_le_bytes());
    out.extend_from_slice(&1f32.to_le_bytes());
    out.extend_from_slice(&(seq.frames.len() as i32).to_le_bytes());
    for frame in &seq.frames {
        for p in frame {
            for c in p {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    Ok(out)
}

/// Write the sequence's frames as a PC2 file (connectivity and fps are not stored).
pub fn write_pc2(path: &Path, seq: &Sequence) -> Result<(), InputError> {
    let bytes = pc2_bytes(path, seq)?;
    write_file(path, &bytes)
}
