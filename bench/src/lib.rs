//! The lab beside the gltf-sac product: the rate–distortion sweep, the baseline codecs it
//! compares SAC with, and the shared helpers of the timing and rate-control programs
//! (`src/bin/`). Nothing here is part of the file format or the converter.
//!
//! Baseline codecs, measured on the same frames with the same metrics as SAC: what a user
//! would pick instead of it.
//!
//! - [`shape_pca`]: shape-space PCA (Alexa & Müller 2000): frames as 3n-vectors.
//! - [`trajectory_pca`]: trajectory PCA, the core of CoDDyaC (Váša & Skala 2007): vertex
//!   trajectories as 3(F−1)-vectors.
//! - [`gltfpack`]: frames as one morph target per frame through `gltfpack -vp N`.
//!
//! Both PCA baselines share [`pca`] (quantization and the project's range coder). Like SAC,
//! every baseline gets frame 0 (the base mesh, which the glTF stores anyway) for free and
//! codes frames 1..F−1, so bpvf = payload bits / (n·(F−1)) for all codecs.

pub mod bench;
pub mod gltf_compare;
pub mod gltfpack;
pub use gltf_sac::encode::pca;
pub mod process;
pub mod requests;
pub mod shape_pca;
pub mod trajectory_pca;

pub use pca::PcaBits;

use std::path::PathBuf;

/// What can go wrong in the sweep and the baselines.
#[derive(Debug)]
pub enum BenchError {
    /// Frames a baseline cannot code: fewer than 2, no vertices, or unequal vertex counts.
    Frames(String),
    /// Reading or writing a file.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// gltfpack did not run, failed, or wrote something unusable.
    Gltfpack(String),
    /// A gltf-sac stage (input, encoder, rate control, PCA coding, baking, container) failed.
    Codec(String),
    /// Drawing a chart failed.
    Chart(String),
}

impl BenchError {
    /// `Io` for `path`.
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> BenchError {
        let path = path.into();
        move |source| BenchError::Io { path, source }
    }
}

impl std::fmt::Display for BenchError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BenchError::Frames(m) | BenchError::Gltfpack(m) | BenchError::Codec(m) => {
                f.write_str(m)
            }
            BenchError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            BenchError::Chart(m) => write!(f, "chart: {m}"),
        }
    }
}

impl std::error::Error for BenchError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            BenchError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// The workspace root (the gltf-sac checkout): `samples/`, `fuzz/` and `node_modules/` live there.
pub fn workspace_root() -> std::path::PathBuf {
    let bench = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    bench.parent().unwrap_or(bench).to_path_buf()
}

/// A baseline's coded clip.
#[derive(Debug, Clone)]
pub struct Coded {
    /// Payload bits (everything a decoder needs besides the base mesh).
    pub bits: u64,
    /// All frames as decoded, frame 0 (the base mesh) included.
    pub frames: Vec<Vec<[f32; 3]>>,
}

/// Displacements of frames 1.. from frame 0 as `d[f-1][v][c]`.
pub(crate) fn displacements(frames: &[Vec<[f32; 3]>]) -> impl Fn(usize, usize, usize) -> f64 + '_ {
    move |f, v, c| frames[f + 1][v][c] as f64 - frames[0][v][c] as f64
}

/// Frames from the base mesh and decoded displacements `d(f-1, v, c)`.
pub(crate) fn frames_from(
    base: &[[f32; 3]],
    coded_frames: usize,
    d: impl Fn(usize, usize, usize) -> f64,
) -> Vec<Vec<[f32; 3]>> {
    let mut out = Vec::with_capacity(coded_frames + 1);
    out.push(base.to_vec());
    for f in 0..coded_frames {
        out.push(
            base.iter()
                .enumerate()
                .map(|(v, p)| std::array::from_fn(|c| (p[c] as f64 + d(f, v, c)) as f32))
                .collect(),
        );
    }
    out
}

/// The checks every baseline needs: ≥ 2 frames of equal, non-zero vertex counts.
pub(crate) fn check(frames: &[Vec<[f32; 3]>]) -> Result<(usize, usize), BenchError> {
    let n = frames.first().map_or(0, |f| f.len());
    if frames.len() < 2 || n == 0 {
        return Err(BenchError::Frames(format!(
            "baseline needs ≥ 2 frames of ≥ 1 vertex, got {} frames of {n}",
            frames.len()
        )));
    }
    if let Some(f) = frames.iter().position(|f| f.len() != n) {
        return Err(BenchError::Frames(format!(
            "frame {f} has {} vertices, frame 0 {n}",
            frames[f].len()
        )));
    }
    Ok((n, frames.len() - 1))
}
