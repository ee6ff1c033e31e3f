//! The errors of the encoder.

use std::fmt;

use sac_decoder::DecodeError;

use super::pca::PcaError;
use crate::input::InputError;

/// Why a clip could not be encoded. The messages name the sequence where one is involved.
#[derive(Debug)]
pub enum EncodeError {
    /// The sequence itself is malformed (vertex counts, non-finite positions, indices).
    Input(InputError),
    /// Fewer than two frames: nothing to code against the base mesh.
    TooFewFrames { name: String, frames: usize },
    /// [`super::EncoderOptions::bases`] outside 1..=[`sac_decoder::stream::MAX_BASES`].
    Bases,
    /// [`super::EncoderOptions::trajectory_step`] not a positive number (with a layer).
    TrajectoryStep(f64),
    /// [`super::EncoderOptions::side_coarseness`] above [`super::MAX_SIDE_COARSENESS`].
    SideCoarseness(u8),
    /// A coefficient quantization step that is not a positive number.
    QuantizationStep(f32),
    /// Fewer than 3 vertices referenced by the triangles: no basis.
    TooFewVertices { name: String },
    /// A [`super::PreparedBasis`] derived for other settings than the encode's.
    PreparedBasis {
        name: String,
        requested: usize,
        rows: usize,
        bases: usize,
        vertices: usize,
    },
    /// The decoder's own machinery (topology, basis, reconstruction) refused; `context` says
    /// where ("" for none, else e.g. "dance: frame 3").
    Decoder {
        context: String,
        source: DecodeError,
    },
    /// The vertex-conversion projector could not be set up (a singular system).
    Projection(String),
    /// The trajectory residual layer's PCA failed; `context` names the sequence.
    Layer { context: String, source: PcaError },
    /// [`super::finish`] was asked for a trajectory layer without a layer model fitted for
    /// the options' [`super::TrajectoryFit`].
    LayerModelMismatch,
}

impl EncodeError {
    /// A decoder error without context.
    pub(crate) fn decoder(source: DecodeError) -> Self {
        EncodeError::Decoder {
            context: String::new(),
            source,
        }
    }
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EncodeError::Input(e) => write!(f, "{e}"),
            EncodeError::TooFewFrames { name, frames } => {
                write!(f, "{name}: needs at least 2 frames, has {frames}")
            }
            EncodeError::Bases => write!(
                f,
                "--bases must be between 1 and {}",
                sac_decoder::stream::MAX_BASES
            ),
            EncodeError::TrajectoryStep(s) => {
                write!(f, "trajectory residual step {s} must be positive")
            }
            EncodeError::SideCoarseness(c) => write!(
                f,
                "side-information coarseness {c} must be at most {}",
                super::MAX_SIDE_COARSENESS
            ),
            EncodeError::QuantizationStep(s) => {
                write!(f, "quantization step {s} must be positive")
            }
            EncodeError::TooFewVertices { name } => {
                write!(f, "{name}: the mesh has fewer than 3 referenced vertices")
            }
            EncodeError::PreparedBasis {
                name,
                requested,
                rows,
                bases,
                vertices,
            } => write!(
                f,
                "{name}: prepared basis is for l = {requested} and {rows} vertices, not l = {bases} and {vertices}"
            ),
            EncodeError::Decoder { context, source } if context.is_empty() => write!(f, "{source}"),
            EncodeError::Decoder { context, source } => write!(f, "{context}: {source}"),
            EncodeError::Projection(m) => write!(f, "{m}"),
            EncodeError::Layer { context, source } => write!(f, "{context}: {source}"),
            EncodeError::LayerModelMismatch => write!(
                f,
                "trajectory layer requested without a layer model fitted for its fit"
            ),
        }
    }
}

impl std::error::Error for EncodeError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            EncodeError::Input(e) => Some(e),
            EncodeError::Decoder { source, .. } => Some(source),
            EncodeError::Layer { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl From<InputError> for EncodeError {
    fn from(e: InputError) -> Self {
        EncodeError::Input(e)
    }
}

/// Callers that report errors as text (the CLI, the benchmarks) keep using `?`.
impl From<EncodeError> for String {
    fn from(e: EncodeError) -> Self {
        e.to_string()
    }
}
