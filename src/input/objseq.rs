//! Numbered OBJ sequence from a printf-style pattern such as `frames/mesh_%04d.obj`.
//!
//! The pattern holds one `%d`, `%Nd` or `%0Nd` directive (`%%` is a literal percent sign) in
//! its file-name part, with a field width of at most [`MAX_WIDTH`]. Frames are every number
//! whose file exists, from the smallest to the largest; a missing number in between is an
//! error naming the missing file. Every frame must have the vertex count and faces of the
//! first; with a reference mesh, connectivity comes from the mesh (and frames may then have no
//! `f` lines at all). All frames together are held to
//! [`MAX_COORDINATES`](super::MAX_COORDINATES), checked once the
//! first frame gives the vertex count.

use super::{
    check_budget, clip_name, read_obj_with, InputError, InputErrorKind, Limits, ObjMesh, Sequence,
};
use std::path::{Path, PathBuf};

/// Widest `%0Nd` field accepted (u64 numbers have at most 20 digits).
pub const MAX_WIDTH: usize = 32;

/// A parsed printf pattern: `prefix`, number with `width` (zero-padded or not), `suffix`.
#[derive(Debug, Clone, PartialEq)]
pub struct FramePattern {
    pub dir: PathBuf,
    pub prefix: String,
    pub suffix: String,
    pub width: usize,
    pub zero_pad: bool,
}

impl FramePattern {
    pub fn parse(pattern: &str) -> Result<Self, InputError> {
        let bad = |msg: &str| {
            InputError::plain(
                InputErrorKind::Sequence,
                format!("OBJ pattern {pattern:?}: {msg}"),
            )
        };
        let path = Path::new(pattern);
        let file = path
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .ok_or_else(|| bad("has no file name"))?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        if dir.to_string_lossy().contains('%') {
            return Err(bad(
                "the %d directive must be in the file name, not in a folder name",
            ));
        }
        let chars: Vec<char> = file.chars().collect();
        let (mut prefix, mut suffix) = (String::new(), String::new());
        let mut directive: Option<(usize, bool)> = None;
        let mut i = 0;
        while i < chars.len() {
            let c = chars[i];
            let out = if directive.is_some() {
                &mut suffix
            } else {
                &mut prefix
            };
            if c != '%' {
                out.push(c);
                i += 1;
                continue;
            }
            if chars.get(i + 1) == Some(&'%') {
                out.push('%');
                i += 2;
                continue;
            }
            let mut j = i + 1;
            let zero_pad = chars.get(j) == Some(&'0');
            let start = j;
            while j < chars.len() && chars[j].is_ascii_digit() {
                j += 1;
            }
            if chars.get(j) != Some(&'d')
                && chars.get(j) != Some(&'i')
                && chars.get(j) != Some(&'u')
            {
                return Err(bad("only %d, %Nd and %0Nd directives are supported"));
            }
            if directive.is_some() {
                return Err(bad("has more than one %d directive"));
            }
            let digits: String = chars[start..j].iter().collect();
            let width = if digits.is_empty() {
                0
            } else {
                digits.parse().map_err(|_| bad("bad field width"))?
            };
            if width > MAX_WIDTH {
                return Err(bad(&format!(
                    "field width {width} is too large (at most {MAX_WIDTH})"
                )));
            }
            directive = Some((width, zero_pad));
            i = j + 1;
        }
        let (width, zero_pad) = directive.ok_or_else(|| bad("has no %d directive"))?;
        Ok(FramePattern {
            dir,
            prefix,
            suffix,
            width,
            zero_pad,
        })
    }

    pub fn file_name(&self, n: u64) -> String {
        if self.zero_pad {
            format!("{}{:0w$}{}", self.prefix, n, self.suffix, w = self.width)
        } else {
            format!("{}{:w$}{}", self.prefix, n, self.suffix, w = self.width)
        }
    }

    pub fn path(&self, n: u64) -> PathBuf {
        self.dir.join(self.file_name(n))
    }

    /// Every frame number whose file name exists in the folder, ascending.
    pub fn existing_numbers(&self) -> Result<Vec<u64>, InputError> {
        let dir = if self.dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            self.dir.as_path()
        };
        let entries = std::fs::read_dir(dir).map_err(|e| {
            InputError::new(InputErrorKind::Io, dir, format!("cannot list folder: {e}"))
        })?;
        let mut found = Vec::new();
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some(mid) = name
                .strip_prefix(&self.prefix)
                .and_then(|r| r.strip_suffix(&self.suffix))
            else {
                continue;
            };
            let digits = mid.trim_start_matches(' ');
            if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
                continue;
            }
            // Zero padding may give more than 20 digits; the round trip below rejects any
            // spelling the pattern would not produce.
            let significant = digits.trim_start_matches('0');
            let n = if significant.is_empty() {
                0
            } else if let Ok(n) = significant.parse::<u64>() {
                n
            } else {
                continue;
            };
            if self.file_name(n) == name {
                found.push(n);
            }
        }
        found.sort_unstable();
        found.dedup();
        Ok(found)
    }
}

/// The first frame number and the frame count: every number from the smallest to the largest
/// existing one must exist.
fn frame_range(pat: &FramePattern, pattern: &str) -> Result<(u64, usize), InputError> {
    let numbers = pat.existing_numbers()?;
    let (Some(&first), Some(&last)) = (numbers.first(), numbers.last()) else {
        return Err(InputError::plain(
            InputErrorKind::Sequence,
            format!("OBJ pattern {pattern:?}: no file matches (zero frames)"),
        ));
    };
    if let Some(k) = (0..numbers.len()).find(|&k| numbers[k] != first + k as u64) {
        let missing = first + k as u64;
        return Err(InputError::new(
            InputErrorKind::Sequence,
            &pat.path(missing),
            format!(
                "missing frame {missing} of OBJ pattern {pattern:?}: files exist for frames {first} to {last} but not this one (a numbered sequence must have no gaps)"
            ),
        ));
    }
    Ok((first, numbers.len()))
}

/// Checks a later frame against the first: same vertex count and the same faces.
fn check_frame(
    path: &Path,
    obj: &ObjMesh,
    first_path: &Path,
    nv: usize,
    tris: &[[u32; 3]],
) -> Result<(), InputError> {
    let mismatch = |msg: String| InputError::new(InputErrorKind::Mismatch, path, msg);
    if obj.positions.len() != nv {
        return Err(mismatch(format!(
            "frame has {} vertices but the first frame {} has {nv}",
            obj.positions.len(),
            first_path.display()
        )));
    }
    if obj.triangles != tris {
        let msg = if obj.triangles.len() != tris.len() {
            format!(
                "frame has {} faces but the first frame {} has {}; every frame must have the same faces",
                obj.triangles.len(),
                first_path.display(),
                tris.len()
            )
        } else {
            let k = obj
                .triangles
                .iter()
                .zip(tris)
                .position(|(a, b)| a != b)
                .unwrap_or(0);
            format!(
                "face {} (the {}-th `f` line) differs from the first frame {}; every frame must have the same faces",
                k + 1,
                k + 1,
                first_path.display()
            )
        };
        return Err(mismatch(msg));
    }
    Ok(())
}

/// Read a numbered OBJ sequence. `mesh`, when given, supplies the connectivity.
pub fn read_obj_sequence(pattern: &str, mesh: Option<&Path>) -> Result<Sequence, InputError> {
    read_obj_sequence_with(pattern, mesh, &Limits::default())
}

/// [`read_obj_sequence`] under the given limits (which also bound all frames together).
pub fn read_obj_sequence_with(
    pattern: &str,
    mesh: Option<&Path>,
    limits: &Limits,
) -> Result<Sequence, InputError> {
    let read_obj = |p: &Path| read_obj_with(p, limits);
    let pat = FramePattern::parse(pattern)?;
    let (first, count) = frame_range(&pat, pattern)?;
    let reference = match mesh {
        Some(m) => Some(read_obj(m)?),
        None => None,
    };
    let first_path = pat.path(first);
    let obj = read_obj(&first_path)?;
    let nv = obj.positions.len();
    if nv == 0 {
        return Err(InputError::at(&first_path, "frame has no vertices"));
    }
    if let (Some(r), Some(m)) = (&reference, mesh) {
        if r.positions.len() != nv {
            return Err(InputError::plain(
                InputErrorKind::Mismatch,
                format!(
                    "vertex count mismatch: mesh {} has {} vertices but frame {} has {nv}",
                    m.display(),
                    r.positions.len(),
                    first_path.display(),
                ),
            ));
        }
    }
    check_budget(
        Path::new(pattern),
        count as u64,
        nv as u64,
        "OBJ sequence has",
        limits,
    )?;
    let first_tris = obj.triangles;
    let mut frames = Vec::with_capacity(count);
    frames.push(obj.positions);
    for n in first + 1..first + count as u64 {
        let path = pat.path(n);
        let obj = read_obj(&path)?;
        check_frame(&path, &obj, &first_path, nv, &first_tris)?;
        frames.push(obj.positions);
    }
    let (triangles, name) = match (reference, mesh) {
        (Some(r), Some(m)) => (r.triangles, clip_name(m)),
        _ => {
            let stem = pat.prefix.trim_end_matches(['_', '-', '.', ' ']);
            let name = if stem.is_empty() {
                clip_name(&first_path)
            } else {
                stem.to_string()
            };
            (first_tris, name)
        }
    };
    if triangles.is_empty() {
        let src = mesh.map(Path::to_path_buf).unwrap_or(first_path);
        return Err(InputError::at(&src, "mesh has no triangles (no `f` lines)"));
    }
    Ok(Sequence {
        name,
        triangles,
        frames,
        fps: None,
    })
}
