//! glTF output: GLB writing with the `EXT_spectral_animation` extension, reading it back,
//! and the morph-target export of decoded frames.
//!
//! The container layout is specified in `schema/README.md`:
//! - one buffer (the GLB BIN chunk, or an external `.bin` / data URI for `.gltf` output);
//! - the base mesh (frame 0) as an ordinary TRIANGLES primitive with POSITION (+min/max),
//!   area-weighted NORMAL and u16/u32 indices, under one node in one scene;
//! - each clip's coefficient stream as an opaque, 4-byte aligned bufferView, described by the
//!   root `extensions.EXT_spectral_animation.streams[]`; the extension is in `extensionsUsed`
//!   only, so viewers without it show the static base mesh.
//!
//! Modules: [`document`] (buffer/accessor builder, GLB and .gltf encoding),
//! [`sac`] (the SAC file: [`write_sac`], [`to_glb_bytes`], [`add_streams`], [`read_sac`]),
//! [`morph`] (decoded frames as a standard morph-target animation).

pub mod document;
pub mod morph;
pub mod sac;

use std::fmt;
use std::path::PathBuf;

pub use document::{encode_glb, write_document, GltfBuilder, OutputFormat};
pub use morph::{
    morph_animation_glb_bytes, write_morph_animation, write_morph_animation_with, MorphOptions,
};
pub use sac::{add_streams, read_sac, to_glb_bytes, write_sac, SacFile, StreamTarget};
pub use sac_decoder::normals::vertex_normals;

/// Name of the glTF extension.
pub const EXTENSION_NAME: &str = "EXT_spectral_animation";

/// How the decoder obtains the spectral basis of a stream (the stream format's own enum).
pub use sac_decoder::stream::BasisMode;

/// One compressed clip: the opaque stream bytes plus the facts the JSON descriptor repeats.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamRecord {
    /// Clip name (the source animation's name, or the point-cache file stem).
    pub name: String,
    /// The self-describing stream bytes (layout: schema/README.md, "Bitstream").
    pub bytes: Vec<u8>,
    /// Number of frames including frame 0 (the base mesh).
    pub frame_count: usize,
    /// Frames per second (finite, > 0).
    pub frame_rate: f32,
    /// Vertex count of the animated primitive (its POSITION accessor count).
    pub vertex_count: usize,
    /// How the decoder gets the basis.
    pub basis: BasisMode,
    /// Written as the stream object's `extras` (e.g. the encoder's settings and timings).
    pub extras: Option<serde_json::Value>,
}

/// Everything that can go wrong while writing or reading a container.
#[derive(Debug)]
pub enum ContainerError {
    /// Reading or writing a file failed.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The data handed to the writer is inconsistent (message says what and where).
    InvalidInput(String),
    /// The output would exceed a format limit (GLB is limited to 4 GiB, u32 lengths).
    TooLarge(String),
    /// The file read back is not a valid container.
    Decode(sac_decoder::DecodeError),
    /// JSON serialization failed.
    Json(String),
}

impl fmt::Display for ContainerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ContainerError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            ContainerError::InvalidInput(m) => write!(f, "invalid container input: {m}"),
            ContainerError::TooLarge(m) => write!(f, "output too large: {m}"),
            ContainerError::Decode(e) => write!(f, "cannot read container: {e}"),
            ContainerError::Json(m) => write!(f, "JSON error: {m}"),
        }
    }
}

impl std::error::Error for ContainerError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ContainerError::Io { source, .. } => Some(source),
            ContainerError::Decode(e) => Some(e),
            _ => None,
        }
    }
}

impl From<sac_decoder::DecodeError> for ContainerError {
    fn from(e: sac_decoder::DecodeError) -> Self {
        ContainerError::Decode(e)
    }
}

fn invalid(msg: impl Into<String>) -> ContainerError {
    ContainerError::InvalidInput(msg.into())
}

/// Check a mesh before it is written: at least one vertex and one triangle, finite positions,
/// every index below the vertex count, and a vertex count that fits u32 indices.
pub(crate) fn validate_mesh(
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
) -> Result<(), ContainerError> {
    if base.is_empty() {
        return Err(invalid("base mesh has no vertices"));
    }
    if triangles.is_empty() {
        return Err(invalid("base mesh has no triangles"));
    }
    if base.len() as u64 > u32::MAX as u64 {
        return Err(ContainerError::TooLarge(format!(
            "{} vertices do not fit 32-bit indices",
            base.len()
        )));
    }
    if let Some((v, p)) = base
        .iter()
        .enumerate()
        .find(|(_, p)| !p.iter().all(|c| c.is_finite()))
    {
        return Err(invalid(format!("base vertex {v} is not finite: {p:?}")));
    }
    let n = base.len() as u64;
    if let Some((t, tri)) = triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i as u64 >= n))
    {
        return Err(invalid(format!(
            "triangle {t} {tri:?} references a vertex >= vertex count {n}"
        )));
    }
    Ok(())
}
