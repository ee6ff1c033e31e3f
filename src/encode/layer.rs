//! The trajectory residual layer: trajectory PCA of what the closed loop left, coded after the
//! segments, and applied to the restored frames as the decoder applies it.

use faer::Mat;
use sac_decoder::trajectory::{LowerNeighbours, TrajectoryResidual};

use super::code::CodeStats;
use super::{
    pca, EncodeError, EncoderOptions, TrajectoryFit, EDGE_FIT_DISPLACEMENT_SHARE, SHAPING_MU,
};
use crate::input::Sequence;

/// A coded trajectory residual layer.
pub(super) struct Layer {
    pub bytes: Vec<u8>,
    /// How its coefficients are coded (the header's flags say so).
    pub choice: pca::LayerCodingChoice,
    /// The mesh's lower neighbours, which the layer's decode needs too.
    pub neighbours: LowerNeighbours,
}

/// The principal trajectories of `seq` − `restored` over frames 1.. (rows c·(F−1) + f − 1,
/// one column per vertex; [`sac_decoder::trajectory`]) for one [`TrajectoryFit`], with the
/// mesh's inverse-square edge weights the fit and the shaped rounding use.
pub(super) struct Model {
    pub fit: TrajectoryFit,
    pca: pca::PcaModel,
    edges: Vec<pca::WeightedEdge>,
}

impl Model {
    pub fn fit(
        seq: &Sequence,
        restored: &[Vec<[f32; 3]>],
        fit: TrajectoryFit,
    ) -> Result<Model, EncodeError> {
        let n = seq.frames[0].len();
        let cf = seq.frames.len() - 1;
        let data = Mat::from_fn(3 * cf, n, |r, v| {
            let (f, c) = (r % cf + 1, r / cf);
            seq.frames[f][v][c] as f64 - restored[f][v][c] as f64
        });
        let edges = pca::inverse_square_edge_weights(&seq.frames[0], &seq.triangles);
        let pca = match fit {
            TrajectoryFit::Displacement => pca::PcaModel::fit(data),
            TrajectoryFit::EdgeLength => pca::PcaModel::fit_edge_weighted(
                data,
                &edges,
                EDGE_FIT_DISPLACEMENT_SHARE,
                sac_decoder::trajectory::MAX_COMPONENTS,
            ),
        }
        .map_err(|source| EncodeError::Layer {
            context: seq.name.clone(),
            source,
        })?;
        Ok(Model { fit, pca, edges })
    }
}

/// The trajectory residual layer's bytes from `model`: `opts.trajectory_components` of its
/// principal trajectories at `opts.trajectory_step` × `diag`, coded the
/// smallest of three lossless ways: plainly; with the coefficients against their mesh
/// neighbours' (bit 4: the residual drifts smoothly over the surface, so neighbours'
/// coefficients are alike); and on top of that
/// the basis as temporal differences with the coefficients' contexts by their neighbours'
/// activity (bit 5).
pub(super) fn trajectory_residual(
    seq: &Sequence,
    model: &Model,
    opts: &EncoderOptions,
    diag: f64,
) -> Result<Layer, EncodeError> {
    let n = seq.frames[0].len();
    let cf = seq.frames.len() - 1;
    let k = opts
        .trajectory_components
        .min(model.pca.max_components())
        .min(sac_decoder::trajectory::MAX_COMPONENTS);
    let coded = model
        .pca
        .encode_with(
            k,
            opts.trajectory_step * diag,
            opts.trajectory_shaping
                .then_some((&model.edges[..], SHAPING_MU)),
        )
        .map_err(|source| EncodeError::Layer {
            context: format!("{}: trajectory residual layer", seq.name),
            source,
        })?;
    let nb = LowerNeighbours::new(n, &seq.triangles);
    let (bytes, choice) = pca::code_layer(&coded, &nb, cf);
    // the neighbour lists come back with the bytes: the encoder's own decode of the layer
    // needs them too
    Ok(Layer {
        bytes,
        choice,
        neighbours: nb,
    })
}

/// Append `layer` to the stream `bytes` (a length field, then the layer), account for it in
/// `stats`, and apply the decoder's own reading of it to `restored` (frames 1..), so that the
/// restored frames stay what the decoder outputs.
pub(super) fn append(
    seq: &Sequence,
    layer: Layer,
    bytes: &mut Vec<u8>,
    stats: &mut CodeStats,
    restored: &mut [Vec<[f32; 3]>],
) -> Result<(), EncodeError> {
    let Layer {
        bytes: layer,
        choice,
        neighbours,
    } = layer;
    bytes.extend_from_slice(&(layer.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&layer);
    stats.trajectory_bits = (layer.len() as u64 + 4) * 8;
    stats.stream_bits = bytes.len() as u64 * 8;
    let (n, nframes) = (seq.frames[0].len(), seq.frames.len());
    let t = TrajectoryResidual::parse(&layer, n, nframes, choice.with(&neighbours)).map_err(
        |source| EncodeError::Decoder {
            context: format!("{}: trajectory residual layer", seq.name),
            source,
        },
    )?;
    t.apply_frames(restored).map_err(EncodeError::decoder)
}
