//! MDD point cache (big-endian): i32 frames, i32 points, frames × f32 times (seconds), then
//! frames × points × 3 f32.
//!
//! Blender's exporter writes one extra "rest" frame before the animated ones; a file exactly
//! one frame longer than declared is read that way (the leading rest frame is skipped).
//! The frame rate is derived from the times when they increase strictly.

use super::{
    check_budget, check_writable, open_regular, read_frames, write_file, InputError,
    InputErrorKind, Limits, PointCache, Sequence,
};
use std::io::Read;
use std::path::Path;

/// Read an MDD file: a regular file whose length matches its header, at most
/// [`MAX_COORDINATES`](super::MAX_COORDINATES) coordinates, read as a stream.
pub fn read_mdd(path: &Path) -> Result<PointCache, InputError> {
    read_mdd_with(path, &Limits::default())
}

/// [`read_mdd`] under the given limits.
pub fn read_mdd_with(path: &Path, limits: &Limits) -> Result<PointCache, InputError> {
    let (mut r, len) = open_regular(path, u64::MAX, "an MDD file")?;
    parse_mdd_from(path, &mut r, len, limits)
}

/// Parse MDD bytes; `path` only names the source in error messages.
pub fn parse_mdd(path: &Path, bytes: &[u8]) -> Result<PointCache, InputError> {
    parse_mdd_from(
        path,
        &mut &bytes[..],
        bytes.len() as u64,
        &Limits::default(),
    )
}

/// Parse an MDD stream of `len` bytes: the counts are checked against `len` and the budget
/// before the time table or any frame is allocated.
fn parse_mdd_from(
    path: &Path,
    r: &mut impl Read,
    len: u64,
    limits: &Limits,
) -> Result<PointCache, InputError> {
    if len < 8 {
        return Err(InputError::at(
            path,
            format!("truncated MDD header: expected 8 bytes, file has {len}"),
        ));
    }
    let io = |what: &str, e: std::io::Error| {
        InputError::new(InputErrorKind::Io, path, format!("cannot read {what}: {e}"))
    };
    let mut head = [0u8; 8];
    r.read_exact(&mut head)
        .map_err(|e| io("the MDD header", e))?;
    let num_frames = i32::from_be_bytes([head[0], head[1], head[2], head[3]]);
    let num_points = i32::from_be_bytes([head[4], head[5], head[6], head[7]]);
    let (n, frames, skip) = check_counts(path, num_frames, num_points, len)?;
    check_budget(path, frames as u64, n as u64, "MDD file declares", limits)?;
    let mut table = vec![0u8; 4 * frames];
    r.read_exact(&mut table)
        .map_err(|e| io("the MDD frame times", e))?;
    let times: Vec<f32> = table
        .chunks_exact(4)
        .map(|t| f32::from_be_bytes([t[0], t[1], t[2], t[3]]))
        .collect();
    if skip {
        let rest = n as u64 * 12;
        let skipped = std::io::copy(&mut r.by_ref().take(rest), &mut std::io::sink())
            .map_err(|e| io("the MDD rest frame", e))?;
        if skipped != rest {
            return Err(InputError::new(
                InputErrorKind::Io,
                path,
                "cannot read the MDD rest frame: the file shrank while being read",
            ));
        }
    }
    let frames = read_frames(path, r, frames, n, f32::from_be_bytes)?;
    let fps = fps_from_times(&times);
    Ok(PointCache { frames, fps })
}

/// Checks the declared counts against the file length; returns (points, frames, whether a
/// leading rest frame is to be skipped).
fn check_counts(
    path: &Path,
    num_frames: i32,
    num_points: i32,
    len: u64,
) -> Result<(usize, usize, bool), InputError> {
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
    let actual = len as u128;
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
    if actual == expected {
        Ok((n, frames, false))
    } else if actual == expected + frame_bytes {
        Ok((n, frames, true)) // Blender's rest frame
    } else {
        Err(InputError::at(
            path,
            format!(
                "MDD file has {} bytes after the {frames} declared frames × {n} points (expected {expected} bytes, found {actual})",
                actual - expected
            ),
        ))
    }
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
