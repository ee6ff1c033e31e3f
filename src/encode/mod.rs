//! The SAC encoder (DESIGN.md §2): for each frame i ≥ 1, against the restored reference frame
//! (M'_{i−1}, or M'_0 on refresh frames): a rigid rotation per component removed →
//! deformation gradients ([`gradient`]) → right polar decomposition ([`polar`]) → log-map
//! rotation and P − I stretch (these three per triangle in SIMD lanes: [`analyse`]) → projection on the first l Manifold Harmonics ([`projection`]) → uniform
//! quantization → the decoder's own reconstruction of the frame (closed loop), and finally
//! entropy coding of the whole clip ([`code`]). [`crate::rate`] picks the settings for a
//! requested quality or size by trial encodes.

pub mod analyse;
pub mod code;
pub mod gradient;
pub mod pca;
pub mod polar;
pub mod projection;

mod error;
mod frame_loop;
mod layer;
mod setup;

use std::time::Instant;

use sac_decoder::basis::Basis;
use sac_decoder::mesh::Topology;
use sac_decoder::reconstruct::{FrameData, Reconstructor};
use sac_decoder::stream::BasisMode;

pub use code::CodeStats;
pub use error::EncodeError;
pub use projection::VertexConversion;
pub use sac_decoder::reconstruct::FUNCTIONS;

use crate::input::Sequence;

/// Encoder settings. Steps are in function units per unit-area-normalised coefficient
/// (radians for the rotation group, strain for the stretch group).
#[derive(Debug, Clone)]
pub struct EncoderOptions {
    /// Requested number of bases l (cut down to a spectral gap, or n).
    pub bases: usize,
    pub rotation_step: f32,
    pub stretch_step: f32,
    pub vertex_conversion: VertexConversion,
    pub basis: BasisMode,
    /// Every k-th frame is coded against the base mesh (0: never).
    pub refresh_interval: u32,
    /// Remove a per-frame rigid rotation of each component before the log map.
    pub remove_rotation: bool,
    /// Residual layer: vertices farther than this fraction of the bounding-box diagonal from
    /// their true position get an explicit correction (None: no residual layer).
    pub max_error: Option<f64>,
    /// Trajectory residual layer ([`sac_decoder::trajectory`]): principal components of the
    /// closed loop's residual trajectories (0: no layer). Cut to min(3(F−1), n).
    pub trajectory_components: usize,
    /// Quantization step of that layer, as a fraction of the bounding-box diagonal of frame 0.
    pub trajectory_step: f64,
    /// Which error the layer's principal trajectories are chosen to remove
    /// ([`TrajectoryFit`]); the stream format is the same either way.
    pub trajectory_fit: TrajectoryFit,
    /// Round the layer's coefficients so that their errors differ little across the mesh's
    /// edges ([`pca::shaped_rounding`], μ = [`SHAPING_MU`]) instead of each to its nearest
    /// level: the same format, a lower STED and a slightly smaller layer at the same KG
    /// (BENCHMARKS.md "Improvements beyond the paper"). Off only for comparisons.
    pub trajectory_shaping: bool,
    /// Frequency slope of the coefficient steps, in quarters: coefficient k's step is the
    /// function group's step × (1 + k/16)^(slope/4) ([`sac_decoder::reconstruct::frequency_weights`]).
    /// A positive slope quantizes the high frequencies coarser: fewer bits and a lower KG at
    /// equal rate, but a higher floor of the STED a step reaches, so the default is 0 (a
    /// header without the slope) and rate control tries 1. Within ±8.
    pub frequency_slope: i8,
    /// Coarseness of the rigid side information (per-component rotations and centroids):
    /// their steps are a quarter of the coefficient steps, capped at 4^c × 2⁻¹⁰ rad and
    /// 4^c × 2⁻¹² of the diagonal. With many rigid parts the side information can be half the
    /// stream at the default caps; a coarser c saves it at nearly equal KG and STED (the
    /// parts' jitter raises the temporal part STED_t). Within [0, 3]; rate control tries 1.
    pub side_coarseness: u8,
    /// Code each component's rigid residuals against an earlier component's where that is
    /// cheaper ([`code::choose_rigid_references`]): lossless, the frames do not change. Parts
    /// that move together then cost far fewer side bits; one-component meshes get no
    /// references and the same bytes as without. Off only for comparisons.
    pub rigid_references: bool,
}

impl Default for EncoderOptions {
    fn default() -> Self {
        EncoderOptions {
            bases: 200,
            rotation_step: 2e-3,
            stretch_step: 2e-3,
            vertex_conversion: VertexConversion::Lsq,
            basis: BasisMode::Derived,
            refresh_interval: 10,
            remove_rotation: true,
            max_error: Some(0.03),
            trajectory_components: 0,
            trajectory_step: 1e-3,
            trajectory_fit: TrajectoryFit::Displacement,
            trajectory_shaping: true,
            frequency_slope: 0,
            side_coarseness: 0,
            rigid_references: true,
        }
    }
}

/// What the trajectory residual layer's k principal trajectories are fitted to remove. Either
/// way each vertex's coefficients are its least-squares fit, so only the choice of the k
/// temporal directions differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrajectoryFit {
    /// The most squared displacement (plain trajectory PCA): lowest KG and position error.
    #[default]
    Displacement,
    /// The most squared edge-vector error relative to the edges' lengths, Σ_e |d_s − d_t|² / |e|²
    /// (base-mesh edges; [`pca::PcaModel::fit_edge_weighted`]), plus
    /// [`EDGE_FIT_DISPLACEMENT_SHARE`] of the displacement form: what STED measures. A rigid
    /// or smooth drift of the residual weighs little, so the components go to the local
    /// distortion instead. At equal rate STED is lower than with [`Self::Displacement`] and KG
    /// higher (BENCHMARKS.md "Improvements beyond the paper"); rate control uses it for STED
    /// and size requests.
    EdgeLength,
}

/// μ of the layer's edge-shaped rounding ([`EncoderOptions::trajectory_shaping`]): how much a
/// coefficient's own error weighs against its differences to its neighbours', relative to a
/// mean edge. The STED gain is flat over μ in [0, 0.5]; 0.25 sits in the middle.
pub const SHAPING_MU: f64 = 0.25;

/// Share of the plain displacement form in [`TrajectoryFit::EdgeLength`]'s: a tenth keeps most
/// of the STED gain of the pure edge form and about halves the KG it costs.
pub const EDGE_FIT_DISPLACEMENT_SHARE: f64 = 0.1;

/// Wall-clock seconds spent per stage.
#[derive(Debug, Clone, Copy, Default)]
pub struct Timings {
    pub basis: f64,
    pub setup: f64,
    pub gradients: f64,
    pub projection: f64,
    pub reconstruction: f64,
    pub coding: f64,
    pub total: f64,
}

/// A coded clip with the encoder's own restored frames (identical to the decoder's).
pub struct Encoded {
    pub bytes: Vec<u8>,
    /// Restored frames M'_i as the decoder outputs them (frame 0 = base mesh).
    pub restored: Vec<Vec<[f32; 3]>>,
    pub bases: usize,
    pub stats: CodeStats,
    pub timings: Timings,
    /// Triangle-frames whose gradient was replaced by its neighbours' (degenerate or rotating
    /// past the log map's safe range).
    pub replaced_triangles: usize,
    /// Vertex-frames the residual layer corrected.
    pub corrected_vertices: usize,
    /// What each frame 1.. transmits (for inspection and tests).
    pub frames: Vec<FrameData>,
}

/// Largest [`EncoderOptions::side_coarseness`]: caps up to 2⁻⁴ rad and 2⁻⁶ of the diagonal.
pub const MAX_SIDE_COARSENESS: u8 = 3;

/// Largest rotation angle (radians) the log map is trusted with; beyond it the triangle's
/// value is replaced by its neighbours', since near π the log map wraps.
pub const MAX_ROTATION: f64 = 3.0;
/// Stretch entries (P − I) are clamped to this magnitude.
pub const MAX_STRETCH: f64 = 3.0;

/// The derived basis of a sequence's base mesh for one requested l, computed once and reused
/// by several encodes of the same sequence ([`encode_with_basis`]; rate control runs many
/// trials per l). It is exactly what [`encode`] derives itself, so the stream is the same.
#[derive(Clone)]
pub struct PreparedBasis {
    /// The l it was derived for ([`EncoderOptions::bases`] must equal it).
    pub requested: usize,
    pub basis: Basis,
    /// Wall-clock seconds the eigen-solve took.
    pub seconds: f64,
}

/// Derive the basis [`encode`] would derive for `seq` at `requested` bases.
pub fn prepare_basis(seq: &Sequence, requested: usize) -> Result<PreparedBasis, EncodeError> {
    seq.validate()?;
    let n = seq.frames.first().map_or(0, |f| f.len());
    let topology = Topology::new(n, &seq.triangles).map_err(EncodeError::decoder)?;
    let ref_pos: Vec<[f64; 3]> = topology
        .referenced
        .iter()
        .map(|&v| seq.frames[0][v as usize].map(|x| x as f64))
        .collect();
    let t = Instant::now();
    let basis = Basis::derive(&ref_pos, &topology.compact_triangles(), requested)
        .map_err(EncodeError::decoder)?;
    Ok(PreparedBasis {
        requested,
        basis,
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// Compress one clip. `progress` is called with (frames done, frame count).
pub fn encode(
    seq: &Sequence,
    opts: &EncoderOptions,
    progress: impl FnMut(usize, usize),
) -> Result<Encoded, EncodeError> {
    encode_with_basis(seq, opts, None, progress)
}

/// [`encode`] with the derived basis given (from [`prepare_basis`] on the same sequence and
/// `opts.bases`) instead of derived again; `None` derives it.
pub fn encode_with_basis(
    seq: &Sequence,
    opts: &EncoderOptions,
    prepared: Option<&PreparedBasis>,
    progress: impl FnMut(usize, usize),
) -> Result<Encoded, EncodeError> {
    let t0 = Instant::now();
    let pass = spectral_pass(seq, opts, prepared, progress)?;
    let tf = Instant::now();
    let model = if opts.trajectory_components > 0 {
        Some(LayerModel::fit(seq, &pass, opts.trajectory_fit)?)
    } else {
        None
    };
    let fit = tf.elapsed().as_secs_f64();
    let mut enc = finish(seq, opts, &pass, model.as_ref())?;
    // the layer's fit is part of its coding
    enc.timings.coding += fit;
    enc.timings.total = t0.elapsed().as_secs_f64();
    Ok(enc)
}

/// The spectral part of an encode: the closed loop over the frames, before any trajectory
/// layer. Encodes whose options differ only in the layer ([`EncoderOptions::trajectory_components`],
/// [`EncoderOptions::trajectory_step`]) share it: rate control runs the loop once for them.
pub struct SpectralPass {
    header: sac_decoder::stream::StreamHeader,
    coded: frame_loop::Coded,
    bases: usize,
    /// Bounding-box diagonal of frame 0 (the layer's step is a fraction of it).
    diag: f64,
    timings: Timings,
}

impl SpectralPass {
    /// Restored frames as the decoder outputs them before any trajectory layer (frame 0 = base).
    pub fn restored(&self) -> &[Vec<[f32; 3]>] {
        &self.coded.restored
    }
}

/// Run the spectral part of [`encode_with_basis`] (everything but the trajectory layer's
/// options is used from `opts`).
pub fn spectral_pass(
    seq: &Sequence,
    opts: &EncoderOptions,
    prepared: Option<&PreparedBasis>,
    progress: impl FnMut(usize, usize),
) -> Result<SpectralPass, EncodeError> {
    setup::validate(seq, opts)?;
    let mesh = setup::base_mesh(seq)?;
    let tb = Instant::now();
    let (basis, embedded) = setup::basis(seq, opts, prepared, &mesh)?;
    let basis_time = tb.elapsed().as_secs_f64();
    let l = basis.len();

    let ts = Instant::now();
    let diag = crate::metrics::bbox_diagonal(&seq.frames[0]);
    let quant = setup::quantization(opts, diag);
    let header = setup::header(seq, opts, &basis, embedded, &quant);
    let projector = projection::Projector::new(
        opts.vertex_conversion,
        &mesh.ref_pos,
        &mesh.ref_tris,
        basis.vectors.as_ref(),
        &basis.mass,
    )?;
    let neighbours = frame_loop::triangle_neighbours(&seq.triangles, seq.frames[0].len());
    let recon =
        Reconstructor::new(mesh.topology, mesh.base, basis, quant).map_err(EncodeError::decoder)?;
    let mut timings = Timings {
        basis: basis_time,
        setup: ts.elapsed().as_secs_f64(),
        ..Default::default()
    };
    let looped = frame_loop::FrameLoop {
        seq,
        opts,
        projector,
        neighbours,
        recon,
        diag,
    };
    let coded = looped.run(&mut timings, progress)?;
    Ok(SpectralPass {
        header,
        coded,
        bases: l,
        diag,
        timings,
    })
}

/// The principal trajectories of what a [`SpectralPass`] leaves, fitted once and shared by
/// every trajectory layer (component count, step) coded on top of that pass.
pub struct LayerModel(layer::Model);

impl LayerModel {
    /// Fit the principal trajectories of `seq` − `pass`'s restored frames for `fit`.
    pub fn fit(
        seq: &Sequence,
        pass: &SpectralPass,
        fit: TrajectoryFit,
    ) -> Result<LayerModel, EncodeError> {
        layer::Model::fit(seq, &pass.coded.restored, fit).map(LayerModel)
    }

    /// What the fit is for.
    pub fn fit_kind(&self) -> TrajectoryFit {
        self.0.fit
    }
}

/// Complete an encode from its spectral pass: the trajectory layer when
/// `opts.trajectory_components` > 0 (from `model`, which must be [`LayerModel::fit`] on `pass`
/// for `opts.trajectory_fit`), then the entropy coding of the clip. The options other than
/// the layer's must be those `pass` ran with. The bytes equal [`encode_with_basis`]'s.
pub fn finish(
    seq: &Sequence,
    opts: &EncoderOptions,
    pass: &SpectralPass,
    model: Option<&LayerModel>,
) -> Result<Encoded, EncodeError> {
    let tc = Instant::now();
    let mut header = pass.header.clone();
    header.trajectory_residual = opts.trajectory_components > 0;
    // the layer before the header is written: the header says how its coefficients are coded
    let layer = match (opts.trajectory_components, model) {
        (0, _) => None,
        (_, Some(m)) if m.0.fit == opts.trajectory_fit => {
            Some(layer::trajectory_residual(seq, &m.0, opts, pass.diag)?)
        }
        _ => return Err(EncodeError::LayerModelMismatch),
    };
    let choice = layer.as_ref().map(|l| l.choice);
    header.trajectory_predicted = choice.is_some_and(|c| c != pca::LayerCodingChoice::Plain);
    header.trajectory_contexts = choice == Some(pca::LayerCodingChoice::Contexts);
    let (mut bytes, mut stats) =
        code::write_clip(header, &pass.coded.frames, opts.rigid_references);
    let mut restored = pass.coded.restored.clone();
    if let Some(layer) = layer {
        layer::append(seq, layer, &mut bytes, &mut stats, &mut restored)?;
    }
    let mut timings = pass.timings;
    timings.coding = tc.elapsed().as_secs_f64();
    timings.total = timings.basis
        + timings.setup
        + timings.gradients
        + timings.projection
        + timings.reconstruction
        + timings.coding;
    Ok(Encoded {
        bytes,
        restored,
        bases: pass.bases,
        stats,
        timings,
        replaced_triangles: pass.coded.replaced,
        corrected_vertices: pass.coded.corrected,
        frames: pass.coded.frames.clone(),
    })
}
