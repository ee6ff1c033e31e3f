//! MDD point cache (big-endian): i32 frames, i32 points, frames × f32 times (seconds), then
//! frames × points × 3 f32.
//!
//! Blender's exporter writes one extra "rest" frame before the animated ones; a file exactly
//! one frame longer than declared is read that way (the leading rest frame is skipped).
//! The frame rate is derived from the times when they increase strictly.

use super::{
    check_finite, check_writable, read_file, write_file, InputError, PointCache, Sequence,
};
use std::path::Path;

/// Read an MDD file.
pub fn read_mdd(path: &Path) -> Result<PointCache, InputError> {
    let bytes = read_file(path)?;
    parse_mdd(path, &bytes)
}

fn be_f32(p: &[u8]) -> f32 {
    f32::from_be_bytes([p[0], p[1], p[2], p[3]])
}

/// Parse MDD bytes; `path` only names the source in error messages.
pub fn parse_mdd(path: &Path, bytes: &[u8]) -> Result<PointCache, InputError> {
    if bytes.len() < 8 {
        return Err(InputError::at(
            path,
            format!(
                "truncated MDD header: expected 8 bytes, file has {}",
                bytes.len()
            ),
        ));
    }
    let num_frames = i32::from_be_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]);
    let num_points = i32::from_be_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    if num_frames == 0 {
        return Err(InputError::at(
            path,
            "MDD file declares zero frames (byte 0)",
        ));
    }
    if num_frames < 0 {
        return Err(InputError::at(
            path,
            format!("MDD file declares a negative frame count {num_frames} (byte 0; is it really big-endian MDD?)"),
        ));
    }
    if num_points <= 0 {
        return Err(InputError::at(
            path,
            format!("MDD file declares {num_points} points per frame (byte 4)"),
        ));
    }
    let (n, frames) = (num_points as usize, num_frames as usize);
    let frame_bytes = n as u128 * 12;
    let header = 8 + 4 * frames as u128;
    let expected = header + frames as u128 * frame_bytes;
    let actual = bytes.len() as u128;
    if actual < expected {
        let msg = if actual < header {
            format!(
                "truncated MDD file: expected {expected} bytes (8 header + {frames} times × 4 + {frames} frames × {n} points × 12), found {actual}; the frame-time table is incomplete"
            )
        } else {
            let complete = (actual - header) / frame_bytes;
            format!(
                "truncated MDD file: expected {expected} bytes (8 header + {frames} times × 4 + {frames} frames × {n} points × 12), found {actual}; frame {complete} (0-based) is incomplete"
            )
        };
        return Err(InputError::at(path, msg));
    }
    let skip = if actual == expected {
        0
    } else if actual == expected + frame_bytes {
        1 // Blender's rest frame
    } else {
        return Err(InputError::at(
            path,
            format!(
                "MDD file has {} bytes after the {frames} declared frames × {n} points (expected {expected} bytes, found {actual})",
                actual - expected
            ),
        ));
    };
    let times: Vec<f32> = bytes[8..header as usize]
        .chunks_exact(4)
        .map(be_f32)
        .collect();
    let data = &bytes[header as usize + skip * n * 12..];
    let frames: Vec<Vec<[f32; 3]>> = data
        .chunks_exact(n * 12)
        .map(|fr| {
            fr.chunks_exact(12)
                .map(|p| [be_f32(&p[0..4]), be_f32(&p[4..8]), be_f32(&p[8..12])])
                .collect()
        })
        .collect();
    check_finite(path, &frames)?;
    let fps = fps_from_times(&times);
    Ok(PointCache { frames, fps })
}

fn fps_from_times(times: &[f32]) -> Option<f32> {
    if times.len() < 2 || times.iter().any(|t| !t.is_finite()) {
        return None;
    }
    if times.windows(2).any(|w| w[1] <= w[0]) {
        return None;
    }
    let span = (*times.last()? as f64) - (times[0] as f64);
    let fps = (times.len() - 1) as f64 / span;
    // Snap to a nearby value with few digits (24, 29.97, ...): float times carry rounding.
    let snapped = (fps * 1000.0).round() / 1000.0;
    Some(snapped as f32)
}

/// MDD bytes of a sequence; frame times are f / fps seconds (fps = 1 when unknown).
pub fn mdd_bytes(path: &Path, seq: &Sequence) -> Result<Vec<u8>, InputError> {
    let n = check_writable(path, seq)?;
    let fps = seq.fps.filter(|f| f.is_finite() && *f > 0.0).unwrap_or(1.0) as f64;
    let nf = seq.frames.len();
    let mut out = Vec::with_capacity(8 + nf * 4 + nf * n * 12);
    out.extend_from_slice(&(nf as i32).to_be_bytes());
    out.extend_from_slice(&(n as i32).to_be_bytes());
    for f in 0..nf {
        out.extend_from_slice(&((f as f64 / fps) as f32).to_be_bytes());
    }
    for frame in &seq.frames {
        for p in frame {
            for c in p {
                out.extend_from_slice(&c.to_be_bytes());
            }
        }
    }
    Ok(out)
}

/// Write the sequence's frames as an MDD file (connectivity is not stored).
pub fn write_mdd(path: &Path, seq: &Sequence) -> Result<(), InputError> {
    let bytes = mdd_bytes(path, seq)?;
    write_file(path, &bytes)
}
