//! Bounded file access and the size and coordinate limits every reader applies.

use super::{InputError, InputErrorKind};
use std::fs::File;
use std::io::{BufReader, Read, Take};
use std::path::Path;

/// Most coordinates (vertices × frames × 3) one input may hold: 2^28 f32, 1 GiB. Readers
/// check declared counts against it before allocating, so their own memory stays near 1 GiB.
pub const MAX_COORDINATES: u64 = 1 << 28;

/// Most triangles one OBJ file may define: 2^26 (768 MiB of u32 indices).
pub const MAX_TRIANGLES: u64 = 1 << 26;

/// Largest |coordinate| accepted. Within ±1e15 the squared distance of two points is at most
/// 1.2·10^31, 10^7 times below `f32::MAX` (3.4·10^38), so squared extents and their sums over
/// millions of vertices stay finite in f32 arithmetic; f32 spacing there is 2^26 ≈ 6.7·10^7,
/// so larger values carry no usable geometry anyway.
pub const MAX_ABS_COORDINATE: f32 = 1e15;

/// Largest OBJ file read: 1 GiB of text.
pub const MAX_OBJ_BYTES: u64 = 1 << 30;

/// Longest OBJ line: 1 MiB (vertex and triangle lines are well under 100 bytes).
pub const MAX_LINE_BYTES: u64 = 1 << 20;

/// Resource limits the readers apply. [`Limits::default`] holds the constants above;
/// smaller values suit tests and constrained services.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Most coordinates (vertices × frames × 3) of one input.
    pub max_coordinates: u64,
    /// Most triangles of one OBJ file.
    pub max_triangles: u64,
    /// Largest OBJ file, in bytes.
    pub max_obj_bytes: u64,
    /// Longest OBJ line, in bytes (its line break included).
    pub max_line_bytes: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_coordinates: MAX_COORDINATES,
            max_triangles: MAX_TRIANGLES,
            max_obj_bytes: MAX_OBJ_BYTES,
            max_line_bytes: MAX_LINE_BYTES,
        }
    }
}

/// A reader bounded to the length a file had when it was opened.
pub(crate) type Bounded = BufReader<Take<File>>;

/// Opens `path` for reading. Anything but a regular file is refused before opening (so a FIFO
/// cannot block the open) and again on the open handle; a file over `max_bytes` (limit named
/// `what` in the message) is refused. The reader stops at the length seen when opening, so a
/// growing file cannot make it read more. Returns the reader and that length in bytes.
pub(crate) fn open_regular(
    path: &Path,
    max_bytes: u64,
    what: &str,
) -> Result<(Bounded, u64), InputError> {
    let io = |e: std::io::Error| {
        InputError::new(InputErrorKind::Io, path, format!("cannot read file: {e}"))
    };
    check_type(path, &std::fs::metadata(path).map_err(io)?)?;
    let file = File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    check_type(path, &meta)?;
    let len = meta.len();
    if len > max_bytes {
        return Err(InputError::new(
            InputErrorKind::Limit,
            path,
            format!("file is {len} bytes, more than the limit of {max_bytes} bytes for {what}"),
        ));
    }
    Ok((BufReader::with_capacity(1 << 16, file.take(len)), len))
}

fn check_type(path: &Path, meta: &std::fs::Metadata) -> Result<(), InputError> {
    if meta.is_file() {
        return Ok(());
    }
    let ft = meta.file_type();
    let what = if ft.is_dir() {
        "a folder"
    } else {
        special_kind(&ft)
    };
    Err(InputError::new(
        InputErrorKind::NotAFile,
        path,
        format!("cannot read file: it is {what}, not a regular file"),
    ))
}

#[cfg(unix)]
fn special_kind(ft: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if ft.is_fifo() {
        "a FIFO (named pipe)"
    } else if ft.is_char_device() {
        "a character device"
    } else if ft.is_block_device() {
        "a block device"
    } else if ft.is_socket() {
        "a socket"
    } else {
        "a special file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: &std::fs::FileType) -> &'static str {
    "a special file"
}

/// Refuses `frames × points × 3` coordinates above `limits.max_coordinates`; `what` names the
/// counts' source.
pub(crate) fn check_budget(
    path: &Path,
    frames: u64,
    points: u64,
    what: &str,
    limits: &Limits,
) -> Result<(), InputError> {
    let coords = frames as u128 * points as u128 * 3;
    let max = limits.max_coordinates;
    if coords > max as u128 {
        return Err(InputError::new(
            InputErrorKind::Limit,
            path,
            format!(
                "{what} {frames} frames × {points} points = {coords} coordinates, more than the limit of {max} coordinates{}",
                if max >= 1 << 18 {
                    format!(" ({} MiB of f32)", max >> 18)
                } else {
                    String::new()
                }
            ),
        ));
    }
    Ok(())
}

/// Why a coordinate is refused, if it is: NaN / infinite, or beyond ±[`MAX_ABS_COORDINATE`].
pub(crate) fn coordinate_problem(x: f32) -> Option<&'static str> {
    if !x.is_finite() {
        Some("non-finite coordinate (NaN or Inf)")
    } else if x.abs() > MAX_ABS_COORDINATE {
        Some("coordinate beyond ±1e15 (squared extents would overflow f32)")
    } else {
        None
    }
}

/// Checks one point of frame `f`, vertex `v` (both 0-based).
pub(crate) fn check_point(path: &Path, f: usize, v: usize, p: [f32; 3]) -> Result<(), InputError> {
    match p.iter().find_map(|&x| coordinate_problem(x)) {
        None => Ok(()),
        Some(why) => Err(InputError::new(
            InputErrorKind::Coordinate,
            path,
            format!(
                "{why} at frame {f}, vertex {v} (0-based): ({}, {}, {})",
                p[0], p[1], p[2]
            ),
        )),
    }
}

/// First refused coordinate of `frames`, by frame then vertex.
pub(crate) fn check_coordinates(path: &Path, frames: &[Vec<[f32; 3]>]) -> Result<(), InputError> {
    for (f, frame) in frames.iter().enumerate() {
        for (v, &p) in frame.iter().enumerate() {
            check_point(path, f, v, p)?;
        }
    }
    Ok(())
}

/// Reads `frames` frames of `n` points (three f32 each, decoded by `decode`) from `r`,
/// checking every point as it arrives. The caller has checked the counts against the file
/// length and [`check_budget`], so the allocations are bounded.
pub(crate) fn read_frames(
    path: &Path,
    r: &mut impl Read,
    frames: usize,
    n: usize,
    decode: fn([u8; 4]) -> f32,
) -> Result<Vec<Vec<[f32; 3]>>, InputError> {
    let mut out = Vec::with_capacity(frames);
    let mut b = [0u8; 12];
    for f in 0..frames {
        let mut frame = Vec::with_capacity(n);
        for v in 0..n {
            r.read_exact(&mut b).map_err(|e| {
                InputError::new(
                    InputErrorKind::Io,
                    path,
                    format!("cannot read frame {f}, vertex {v} (0-based): {e}"),
                )
            })?;
            let p = [
                decode([b[0], b[1], b[2], b[3]]),
                decode([b[4], b[5], b[6], b[7]]),
                decode([b[8], b[9], b[10], b[11]]),
            ];
            check_point(path, f, v, p)?;
            frame.push(p);
        }
        out.push(frame);
    }
    Ok(out)
}
