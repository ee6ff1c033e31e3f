//! Numbered OBJ sequence from a printf-style pattern such as `frames/mesh_%04d.obj`.
//!
//! The pattern holds one `%d`, `%Nd` or `%0Nd` directive (`%%` is a literal percent sign) in
//! its file-name part. Frames are the consecutive numbers from the smallest number that
//! exists on disk up to the first missing one. Every frame must have the vertex count and
//! faces of the first; with a reference mesh, connectivity comes from the mesh (and frames
//! may then have no `f` lines at all).

use super::{clip_name, read_obj, InputError, Sequence};
use std::path::{Path, PathBuf};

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
        let bad = |msg: &str| InputError(format!("OBJ pattern {pattern:?}: {msg}"));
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

    /// Smallest frame number whose file exists.
    pub fn first_existing(&self) -> Result<Option<u64>, InputError> {
        let dir = if self.dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            self.dir.as_path()
        };
        let entries = std::fs::read_dir(dir)
            .map_err(|e| InputError(format!("{}: cannot list folder: {e}", dir.display())))?;
        let mut best: Option<u64> = None;
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let Some(mid) = name
                .strip_prefix(&self.prefix)
                .and_then(|r| r.strip_suffix(&self.suffix))
            else {
                continue;
            };
            let digits = mid.trim_start_matches(' ');
            if digits.is_empty() || digits.len() > 19 || !digits.bytes().all(|b| b.is_ascii_digit())
            {
                continue;
            }
            let Ok(n) = digits.parse::<u64>() else {
                continue;
            };
            if self.file_name(n) == name && best.is_none_or(|b| n < b) {
                best = Some(n);
            }
        }
        Ok(best)
    }
}

/// Read a numbered OBJ sequence. `mesh`, when given, supplies the connectivity.
pub fn read_obj_sequence(pattern: &str, mesh: Option<&Path>) -> Result<Sequence, InputError> {
    let pat = FramePattern::parse(pattern)?;
    let first = pat.first_existing()?.ok_or_else(|| {
        InputError(format!(
            "OBJ pattern {pattern:?}: no file matches (zero frames)"
        ))
    })?;
    let reference = match mesh {
        Some(m) => Some(read_obj(m)?),
        None => None,
    };
    let mut frames = Vec::new();
    let mut first_tris: Option<Vec<[u32; 3]>> = None;
    let first_path = pat.path(first);
    let mut n = first;
    loop {
        let path = pat.path(n);
        if !path.is_file() {
            break;
        }
        let obj = read_obj(&path)?;
        match &first_tris {
            None => {
                if obj.positions.is_empty() {
                    return Err(InputError::at(&path, "frame has no vertices"));
                }
                if let (Some(r), Some(m)) = (&reference, mesh) {
                    if r.positions.len() != obj.positions.len() {
                        return Err(InputError(format!(
                            "vertex count mismatch: mesh {} has {} vertices but frame {} has {}",
                            m.display(),
                            r.positions.len(),
                            path.display(),
                            obj.positions.len()
                        )));
                    }
                }
                first_tris = Some(obj.triangles);
            }
            Some(tris) => {
                let nv = frames.first().map_or(0, |f: &Vec<[f32; 3]>| f.len());
                if obj.positions.len() != nv {
                    return Err(InputError::at(
                        &path,
                        format!(
                            "frame has {} vertices but the first frame {} has {nv}",
                            obj.positions.len(),
                            first_path.display()
                        ),
                    ));
                }
                if &obj.triangles != tris {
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
                    return Err(InputError::at(&path, msg));
                }
            }
        }
        frames.push(obj.positions);
        n += 1;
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
            (first_tris.unwrap_or_default(), name)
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
