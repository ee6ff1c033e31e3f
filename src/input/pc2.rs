//! PC2 point cache (little-endian): 12-byte signature `POINTCACHE2\0`, i32 version = 1,
//! i32 numPoints, f32 startFrame, f32 sampleRate, i32 numSamples, then
//! numSamples × numPoints × 3 f32 (x, y, z).
//!
//! `sampleRate` is the step in frames between samples (3ds Max / Blender meaning), so a PC2
//! file states no frame rate: [`PointCache::fps`] is None.

use super::{
    check_finite, check_writable, read_file, write_file, InputError, PointCache, Sequence,
};
use std::path::Path;

pub const PC2_MAGIC: &[u8; 12] = b"POINTCACHE2\0";
pub const PC2_HEADER_BYTES: usize = 32;

/// Read a PC2 file.
pub fn read_pc2(path: &Path) -> Result<PointCache, InputError> {
    let bytes = read_file(path)?;
    parse_pc2(path, &bytes)
}

fn le_i32(b: &[u8], at: usize) -> i32 {
    i32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Parse PC2 bytes; `path` only names the source in error messages.
pub fn parse_pc2(path: &Path, bytes: &[u8]) -> Result<PointCache, InputError> {
    if bytes.len() < PC2_HEADER_BYTES {
        return Err(InputError::at(
            path,
            format!(
                "truncated PC2 header: expected {PC2_HEADER_BYTES} bytes, file has {}",
                bytes.len()
            ),
        ));
    }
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
    let actual = bytes.len() as u128;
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
    let data = &bytes[PC2_HEADER_BYTES..];
    let frames: Vec<Vec<[f32; 3]>> = data
        .chunks_exact(n * 12)
        .map(|fr| {
            fr.chunks_exact(12)
                .map(|p| {
                    [
                        f32::from_le_bytes([p[0], p[1], p[2], p[3]]),
                        f32::from_le_bytes([p[4], p[5], p[6], p[7]]),
                        f32::from_le_bytes([p[8], p[9], p[10], p[11]]),
                    ]
                })
                .collect()
        })
        .collect();
    check_finite(path, &frames)?;
    Ok(PointCache { frames, fps: None })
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
