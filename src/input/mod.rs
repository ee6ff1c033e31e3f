//! Readers for point-cache inputs: OBJ reference mesh + PC2 / MDD cache, or a numbered OBJ
//! sequence.
//!
//! Every reader returns an [`InputError`] naming the file and the position (line, frame,
//! vertex, byte count) of the problem; nothing here panics on bad input. Inputs are meant to be
//! safe to take from untrusted uploads:
//! - only regular files are opened (a folder, FIFO or device is refused before opening), and
//!   reading stops at the length the file had when opened;
//! - declared counts are checked against the file length, then against [`Limits`] (by default
//!   [`MAX_COORDINATES`], [`MAX_TRIANGLES`], [`MAX_OBJ_BYTES`], [`MAX_LINE_BYTES`]), before
//!   anything is allocated; files are read as streams, not whole;
//! - coordinates must be finite and within ±[`MAX_ABS_COORDINATE`];
//! - a numbered OBJ sequence with a gap is an error naming the missing file.
//!
//! - [`obj`]: `read_obj` / `write_obj` (positions + triangles, 1-based, negative relative
//!   indices, `a/b/c` and `a//c` forms; non-triangle faces are an error).
//! - [`pc2`]: `read_pc2` / [`write_pc2`] (little-endian `POINTCACHE2`).
//! - [`mdd`]: `read_mdd` / [`write_mdd`] (big-endian, frame times in seconds).
//! - [`objseq`]: `read_obj_sequence` (printf pattern such as `frames/mesh_%04d.obj`).
//! - [`alembic`]: Alembic (`.abc`, Ogawa) archives: meshes, transforms, UVs, normals.

use std::path::{Path, PathBuf};

pub mod alembic;
pub mod mdd;
pub mod obj;
pub mod objseq;
pub mod pc2;
mod source;

pub use mdd::{read_mdd, read_mdd_with, write_mdd};
pub use obj::{read_obj, read_obj_with, write_obj, ObjMesh};
pub use objseq::{read_obj_sequence, read_obj_sequence_with};
pub use pc2::{read_pc2, read_pc2_with, write_pc2};
pub(crate) use source::{
    check_budget, check_coordinates, coordinate_problem, open_regular, read_frames,
};
pub use source::{
    Limits, MAX_ABS_COORDINATE, MAX_COORDINATES, MAX_LINE_BYTES, MAX_OBJ_BYTES, MAX_TRIANGLES,
};

/// A deforming triangle mesh with fixed connectivity, positions in the source's units.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// Short name (file stem), used to name the clip.
    pub name: String,
    /// 0-based vertex indices, counter-clockwise as in the source.
    pub triangles: Vec<[u32; 3]>,
    /// frames[f][v]: position of vertex v in frame f. Every frame has the same vertex count.
    pub frames: Vec<Vec<[f32; 3]>>,
    /// Frames per second when the source states it, else None. MDD files state it (frame
    /// times in seconds); PC2's `sampleRate` is the step in frames between samples, not a
    /// rate in time, so PC2 input gives None.
    pub fps: Option<f32>,
}

impl Sequence {
    /// Vertices per frame (0 without frames).
    pub fn vertex_count(&self) -> usize {
        self.frames.first().map_or(0, |f| f.len())
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    /// Checks what every reader guarantees, for sequences built elsewhere (baking): at least
    /// one frame, equal vertex counts, finite coordinates within ±[`MAX_ABS_COORDINATE`],
    /// triangle indices in range.
    pub fn validate(&self) -> Result<(), InputError> {
        let name = Path::new(&self.name);
        check_writable(name, self)?;
        check_coordinates(name, &self.frames)?;
        let n = self.vertex_count();
        if let Some((j, t)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i as usize >= n))
        {
            return Err(InputError::at(
                name,
                format!("triangle {j} {t:?} has an index out of range (0-based, {n} vertices)"),
            ));
        }
        Ok(())
    }
}

/// What an [`InputError`] is about, for callers and tests that branch on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputErrorKind {
    /// The file could not be opened, listed or read (missing, permissions, I/O failure).
    Io,
    /// The path exists but is not a regular file (a folder, FIFO, device or socket).
    NotAFile,
    /// The content breaks the format: syntax, signature, declared counts against the length.
    Format,
    /// A coordinate is NaN, infinite, or beyond ±[`MAX_ABS_COORDINATE`].
    Coordinate,
    /// The input exceeds a resource limit ([`MAX_COORDINATES`], [`MAX_TRIANGLES`],
    /// [`MAX_OBJ_BYTES`], [`MAX_LINE_BYTES`]).
    Limit,
    /// Two files of one input disagree (vertex counts, faces, mesh against cache).
    Mismatch,
    /// An OBJ sequence pattern is malformed, matches nothing, or its numbers have a gap.
    Sequence,
}

/// Any input problem. The message names the file and the position (line, frame, vertex,
/// byte count) it concerns.
#[derive(Debug)]
pub struct InputError {
    kind: InputErrorKind,
    message: String,
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}
impl std::error::Error for InputError {}

impl InputError {
    /// What the problem is about.
    pub fn kind(&self) -> InputErrorKind {
        self.kind
    }

    /// A [`InputErrorKind::Format`] error `"<path>: <msg>"`.
    pub(crate) fn at(path: &Path, msg: impl std::fmt::Display) -> Self {
        Self::new(InputErrorKind::Format, path, msg)
    }

    /// `"<path>: <msg>"` of the given kind.
    pub(crate) fn new(kind: InputErrorKind, path: &Path, msg: impl std::fmt::Display) -> Self {
        Self::plain(kind, format!("{}: {}", path.display(), msg))
    }

    /// A message that names its files itself.
    pub(crate) fn plain(kind: InputErrorKind, message: String) -> Self {
        InputError { kind, message }
    }
}

/// A point cache: positions only (PC2 / MDD).
#[derive(Debug, Clone)]
pub struct PointCache {
    pub frames: Vec<Vec<[f32; 3]>>,
    pub fps: Option<f32>,
}

pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), InputError> {
    crate::output::write_atomic(path, bytes)
        .map_err(|e| InputError::plain(InputErrorKind::Io, format!("cannot write file: {e}")))
}

/// Checks the sequence a writer is given: at least one frame, equal vertex counts.
pub(crate) fn check_writable(path: &Path, seq: &Sequence) -> Result<usize, InputError> {
    let n = seq.frames.first().map_or(0, |f| f.len());
    if seq.frames.is_empty() {
        return Err(InputError::at(
            path,
            "cannot write a sequence with zero frames",
        ));
    }
    if let Some((f, fr)) = seq.frames.iter().enumerate().find(|(_, fr)| fr.len() != n) {
        return Err(InputError::at(
            path,
            format!("frame {f} has {} vertices but frame 0 has {n}", fr.len()),
        ));
    }
    if n > i32::MAX as usize / 3 || seq.frames.len() > i32::MAX as usize {
        return Err(InputError::at(
            path,
            "sequence too large for a 32-bit point cache",
        ));
    }
    Ok(n)
}

/// Name of a clip from a file path: the stem up to the first dot (`cow.ref.obj` → `cow`).
pub(crate) fn clip_name(path: &Path) -> String {
    let file = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let stem = file.split('.').next().unwrap_or("").to_string();
    if stem.is_empty() {
        "animation".to_string()
    } else {
        stem
    }
}

fn extension_lower(s: &str) -> String {
    Path::new(s)
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// The files [`load`] reads for `mesh` and `input`: the mesh, then the point cache, the single
/// OBJ, or every frame file an OBJ pattern matches (ascending). For
/// [`crate::output::check_distinct`], so that no output replaces one of them.
pub fn input_files(mesh: Option<&Path>, input: &str) -> Result<Vec<PathBuf>, InputError> {
    let mut files: Vec<PathBuf> = mesh.map(Path::to_path_buf).into_iter().collect();
    if input.contains('%') {
        let pat = objseq::FramePattern::parse(input)?;
        files.extend(pat.existing_numbers()?.into_iter().map(|n| pat.path(n)));
    } else {
        files.push(PathBuf::from(input));
    }
    Ok(files)
}

/// Load a sequence: `input` is a .pc2 or .mdd file (then `mesh` is required) or an OBJ pattern
/// with a printf-style `%04d` (then `mesh` is optional: the first frame gives connectivity).
/// A single `.obj` without a pattern loads as a one-frame sequence.
pub fn load(mesh: Option<&Path>, input: &str) -> Result<Sequence, InputError> {
    load_with(mesh, input, &Limits::default())
}

/// [`load`] under the given limits.
pub fn load_with(
    mesh: Option<&Path>,
    input: &str,
    limits: &Limits,
) -> Result<Sequence, InputError> {
    let input_path = Path::new(input);
    let ext = extension_lower(input);
    if input.contains('%') {
        return read_obj_sequence_with(input, mesh, limits);
    }
    let read_obj = |p: &Path| read_obj_with(p, limits);
    match ext.as_str() {
        "pc2" | "mdd" => {
            let mesh = mesh.ok_or_else(|| {
                InputError::at(
                    input_path,
                    "a point cache needs a reference mesh (OBJ) for its connectivity",
                )
            })?;
            let obj = read_obj(mesh)?;
            let cache = if ext == "pc2" {
                read_pc2_with(input_path, limits)?
            } else {
                read_mdd_with(input_path, limits)?
            };
            let n_cache = cache.frames[0].len();
            if n_cache != obj.positions.len() {
                return Err(InputError::plain(InputErrorKind::Mismatch, format!(
                    "vertex count mismatch: mesh {} has {} vertices but cache {} has {} points per frame",
                    mesh.display(),
                    obj.positions.len(),
                    input_path.display(),
                    n_cache
                )));
            }
            if obj.triangles.is_empty() {
                return Err(InputError::at(mesh, "mesh has no triangles (no `f` lines)"));
            }
            Ok(Sequence {
                name: clip_name(input_path),
                triangles: obj.triangles,
                frames: cache.frames,
                fps: cache.fps,
            })
        }
        "obj" => {
            let obj = read_obj(input_path)?;
            let (triangles, name) = match mesh {
                Some(m) => {
                    let ref_mesh = read_obj(m)?;
                    if ref_mesh.positions.len() != obj.positions.len() {
                        return Err(InputError::plain(InputErrorKind::Mismatch, format!(
                            "vertex count mismatch: mesh {} has {} vertices but {} has {}",
                            m.display(),
                            ref_mesh.positions.len(),
                            input_path.display(),
                            obj.positions.len()
                        )));
                    }
                    (ref_mesh.triangles, clip_name(input_path))
                }
                None => (obj.triangles, clip_name(input_path)),
            };
            if obj.positions.is_empty() {
                return Err(InputError::at(input_path, "no vertices (zero frames of data)"));
            }
            if triangles.is_empty() {
                return Err(InputError::at(input_path, "mesh has no triangles (no `f` lines)"));
            }
            Ok(Sequence { name, triangles, frames: vec![obj.positions], fps: None })
        }
        _ => Err(InputError::at(
            input_path,
            "unknown input kind: expected a .pc2 or .mdd point cache or an OBJ pattern such as frames/mesh_%04d.obj",
        )),
    }
}
