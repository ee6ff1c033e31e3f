//! The SAC encoder (DESIGN.md §2): for each frame i ≥ 1, against the restored reference frame
//! (M'_{i−1}, or M'_0 on refresh frames): a rigid rotation per component removed →
//! deformation gradients ([`gradient`]) → right polar decomposition ([`polar`]) → log-map
//! rotation and P − I stretch (these three per triangle in SIMD lanes: [`analyse`]) → projection on the first l Manifold Harmonics ([`projection`]) → uniform
//! quantization → the decoder's own reconstruction of the frame (closed loop), and finally
//! entropy coding of the whole clip ([`code`]). [`rate`] picks the settings for a requested
//! quality or size by trial encodes.

pub mod analyse;
pub mod code;
pub mod gradient;
pub mod pca;
pub mod polar;
pub mod projection;
pub mod rate;
pub mod refine;

use std::time::Instant;

use faer::Mat;
use nalgebra::{Matrix3, Vector3};
use sac_decoder::basis::Basis;
use sac_decoder::mesh::Topology;
use sac_decoder::reconstruct::{FrameData, Quantization, Reconstructor};
use sac_decoder::rotation::log_map;
use sac_decoder::stream::{default_band_starts, BasisMode, StreamHeader};
use sac_decoder::trajectory::LowerNeighbours;

pub use code::CodeStats;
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
    /// Dead zone of the coefficient quantizer, in steps, in [0, 0.5): a coefficient x (in
    /// steps) codes as sign(x)·⌊|x| + ½ − dead_zone⌋, so 0 is rounding to the nearest level.
    /// The decoder is unchanged (levels are still k·step); a larger zero bin trades a little
    /// error for fewer bits, and the closed loop sends what was dropped in later frames.
    pub dead_zone: f64,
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
    /// A positive slope quantizes the high frequencies coarser: on plain encodes of dance and
    /// cow, 1 (α = 0.25) costs between 5 % fewer and 0.4 % more bits at equal STED and gives
    /// up to 11 % lower KG at equal rate, but it raises the lowest STED a step reaches and on
    /// the benchmark sweep's trajectory-layer points it loses KG on cow (BENCHMARKS.md
    /// "Improvements beyond the paper"). So the default is 0 (a header without the slope)
    /// and rate control tries 1. Within ±8.
    pub frequency_slope: i8,
    /// Analysis-by-synthesis updates of each frame's coefficients before quantization
    /// ([`refine`]; default: none, the projection as it is). Measured on dance and cow it does
    /// not lower STED at equal rate (BENCHMARKS.md "Improvements beyond the paper"), so
    /// neither the CLI nor rate control uses it.
    pub refinement: refine::Refinement,
    /// Coarseness of the rigid side information (per-component rotations and centroids):
    /// their steps are a quarter of the coefficient steps, capped at 4^c × 2⁻¹⁰ rad and
    /// 4^c × 2⁻¹² of the diagonal. Many rigid parts (chicken-crossing's 41 components) make
    /// the side information half the stream at the default caps; c = 1 takes 10 % off
    /// chicken's stream at step 8e-3 at equal KG and STED (its temporal part STED_t rises,
    /// 0.20 → 0.25, the parts' jitter). Within [0, 3]; rate control tries 1.
    pub side_coarseness: u8,
    /// Code each component's rigid residuals against an earlier component's where that is
    /// cheaper ([`code::choose_rigid_references`]): lossless, the frames do not change. Parts
    /// that move together (chicken-crossing's 41) then cost far fewer side bits; one-component
    /// meshes get no references and the same bytes as without. Off only for comparisons.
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
            dead_zone: 0.0,
            trajectory_components: 0,
            trajectory_step: 1e-3,
            trajectory_fit: TrajectoryFit::Displacement,
            trajectory_shaping: true,
            frequency_slope: 0,
            refinement: refine::Refinement::default(),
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
/// mean edge. Horse-collapse, 16 components at 1e-3: STED 0.0401 rounded to the nearest,
/// 0.0385–0.0386 shaped at μ = 0, 0.1, 0.25 and 0.5; without the sweeps 0.0389–0.0392.
pub const SHAPING_MU: f64 = 0.25;

/// Share of the plain displacement form in [`TrajectoryFit::EdgeLength`]'s: a tenth keeps most
/// of the STED gain and halves the KG it costs (cow, 64 components at 1e-3, equal rate: STED
/// 0.0385 / 0.0309 / 0.0314 and KG 0.55 / 1.17 / 0.80 % for the plain fit, the pure edge form
/// and this blend; horse-collapse 32 components: STED 0.0337 either way, KG 0.80 → 0.64 %).
pub const EDGE_FIT_DISPLACEMENT_SHARE: f64 = 0.1;

/// Wall-clock seconds spent per stage.
#[derive(Debug, Clone, Copy, Default)]
pub struct Timings {
    pub basis: f64,
    pub setup: f64,
    pub gradients: f64,
    pub projection: f64,
    pub reconstruction: f64,
    /// Analysis-by-synthesis refinement ([`refine`]).
    pub refinement: f64,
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
    /// Edge error ([`refine::edge_error`]) of the unquantized coefficients summed over the
    /// frames, as projected and as refined (zeros without refinement).
    pub refinement: [f64; 2],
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
pub fn prepare_basis(seq: &Sequence, requested: usize) -> Result<PreparedBasis, String> {
    seq.validate().map_err(|e| e.to_string())?;
    let n = seq.frames.first().map_or(0, |f| f.len());
    let topology = Topology::new(n, &seq.triangles).map_err(|e| e.to_string())?;
    let ref_pos: Vec<[f64; 3]> = topology
        .referenced
        .iter()
        .map(|&v| seq.frames[0][v as usize].map(|x| x as f64))
        .collect();
    let t = Instant::now();
    let basis = Basis::derive(&ref_pos, &topology.compact_triangles(), requested)
        .map_err(|e| e.to_string())?;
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
) -> Result<Encoded, String> {
    encode_with_basis(seq, opts, None, progress)
}

/// [`encode`] with the derived basis given (from [`prepare_basis`] on the same sequence and
/// `opts.bases`) instead of derived again; `None` derives it.
pub fn encode_with_basis(
    seq: &Sequence,
    opts: &EncoderOptions,
    prepared: Option<&PreparedBasis>,
    mut progress: impl FnMut(usize, usize),
) -> Result<Encoded, String> {
    let t0 = Instant::now();
    // equal vertex counts, finite positions, indices in range: the loop below relies on them
    seq.validate().map_err(|e| e.to_string())?;
    let nframes = seq.frames.len();
    if nframes < 2 {
        return Err(format!(
            "{}: needs at least 2 frames, has {nframes}",
            seq.name
        ));
    }
    if opts.bases == 0 || opts.bases > sac_decoder::stream::MAX_BASES as usize {
        return Err(format!(
            "--bases must be between 1 and {}",
            sac_decoder::stream::MAX_BASES
        ));
    }
    if !(0.0..0.5).contains(&opts.dead_zone) {
        return Err(format!(
            "dead zone {} must be in [0, 0.5) steps",
            opts.dead_zone
        ));
    }
    if opts.trajectory_components > 0
        && !(opts.trajectory_step.is_finite() && opts.trajectory_step > 0.0)
    {
        return Err(format!(
            "trajectory residual step {} must be positive",
            opts.trajectory_step
        ));
    }
    if opts.side_coarseness > MAX_SIDE_COARSENESS {
        return Err(format!(
            "side-information coarseness {} must be at most {MAX_SIDE_COARSENESS}",
            opts.side_coarseness
        ));
    }
    for s in [opts.rotation_step, opts.stretch_step] {
        if !(s.is_finite() && s > 0.0) {
            return Err(format!("quantization step {s} must be positive"));
        }
    }
    let n = seq.frames[0].len();
    let base: Vec<[f64; 3]> = seq.frames[0].iter().map(|p| p.map(|x| x as f64)).collect();
    let topology = Topology::new(n, &seq.triangles).map_err(|e| e.to_string())?;
    if topology.referenced.len() < 3 {
        return Err(format!(
            "{}: the mesh has fewer than 3 referenced vertices",
            seq.name
        ));
    }
    let ref_pos: Vec<[f64; 3]> = topology
        .referenced
        .iter()
        .map(|&v| base[v as usize])
        .collect();
    let ref_tris = topology.compact_triangles();

    let tb = Instant::now();
    let derived = match prepared {
        Some(p) => {
            if p.requested != opts.bases || p.basis.vectors.nrows() != ref_pos.len() {
                return Err(format!(
                    "{}: prepared basis is for l = {} and {} vertices, not l = {} and {}",
                    seq.name,
                    p.requested,
                    p.basis.vectors.nrows(),
                    opts.bases,
                    ref_pos.len()
                ));
            }
            p.basis.clone()
        }
        None => Basis::derive(&ref_pos, &ref_tris, opts.bases).map_err(|e| e.to_string())?,
    };
    let (basis, embedded) = match opts.basis {
        BasisMode::Derived => (derived, None),
        BasisMode::Embedded => {
            let bytes = derived.to_embedded_bytes();
            let b = Basis::from_embedded_bytes(&bytes, ref_pos.len(), derived.mass.clone())
                .map_err(|e| e.to_string())?;
            (b, Some(bytes))
        }
    };
    let basis_time = tb.elapsed().as_secs_f64();
    let l = basis.len();

    let ts = Instant::now();
    let diag = crate::metrics::bbox_diagonal(&seq.frames[0]);
    let side_cap = 4f64.powi(opts.side_coarseness as i32);
    let quant = Quantization {
        steps: [
            opts.rotation_step,
            opts.rotation_step,
            opts.rotation_step,
            opts.stretch_step,
            opts.stretch_step,
            opts.stretch_step,
            opts.stretch_step,
            opts.stretch_step,
            opts.stretch_step,
        ],
        // the rigid side information (centroids, component rotations) costs whole varint bytes
        // per value and component; its error is rigid (free in STED) and the closed loop takes
        // the rotation's up in the next frame, so it needs only a quarter of the coefficients'
        // precision (within 2⁻¹⁶…2⁻¹² of the diagonal, 2⁻¹⁴…2⁻¹⁰ rad): chicken-crossing's 41
        // components cost 1.12 bpvf at the finest steps and 0.81 at these, at equal KG and STED
        // (upper caps ×4 per step of side_coarseness)
        translation_step: (diag
            * (opts.stretch_step as f64 / 4.0).clamp(1.0 / 65536.0, side_cap / 4096.0))
        .max(f32::MIN_POSITIVE as f64) as f32,
        rotation_step: (opts.rotation_step / 4.0).clamp(1.0 / 16384.0, side_cap as f32 / 1024.0),
        // fine enough that a corrected vertex lands well inside the bound
        correction_step: (diag * (1.0f64 / 4096.0).min(opts.max_error.unwrap_or(1.0) / 4.0))
            .max(f32::MIN_POSITIVE as f64) as f32,
        refresh_interval: opts.refresh_interval,
        frequency_slope: opts.frequency_slope,
    };
    let mut header = StreamHeader {
        vertex_count: n as u32,
        triangle_count: seq.triangles.len() as u32,
        frame_count: nframes as u32,
        basis_count: l as u16,
        basis_request: opts.bases as u16,
        quant: quant.clone(),
        band_starts: default_band_starts(l),
        fingerprint: basis.fingerprint().bytes,
        embedded_basis: embedded,
        tables: Vec::new(),
        trajectory_residual: opts.trajectory_components > 0,
        trajectory_predicted: false,
        trajectory_contexts: false,
        rigid_references: Vec::new(),
    };
    let mut projector = projection::Projector::new(
        opts.vertex_conversion,
        &ref_pos,
        &ref_tris,
        basis.vectors.as_ref(),
        &basis.mass,
    )?;
    let neighbours = triangle_neighbours(&seq.triangles, n);
    let mut recon =
        Reconstructor::new(topology, base, basis, quant.clone()).map_err(|e| e.to_string())?;
    let setup_time = ts.elapsed().as_secs_f64();

    let m = seq.triangles.len();
    let mut f = Mat::<f64>::zeros(m, FUNCTIONS);
    let mut r = Mat::<f64>::zeros(l, FUNCTIONS);
    let mut bad = vec![false; m];
    let mut frames = Vec::with_capacity(nframes - 1);
    let mut restored = Vec::with_capacity(nframes);
    restored.push(seq.frames[0].clone());
    let mut timings = Timings {
        basis: basis_time,
        setup: setup_time,
        ..Default::default()
    };
    let mut replaced = 0usize;
    let mut refined = (0.0f64, 0.0f64);
    let edge_weights = if opts.refinement.iterations > 0 {
        sac_decoder::poisson::triangle_weights(recon.base(), &seq.triangles)
    } else {
        Vec::new()
    };
    let mut corrected = 0usize;
    for i in 1..nframes {
        let tg = Instant::now();
        let target: Vec<[f64; 3]> = seq.frames[i].iter().map(|p| p.map(|x| x as f64)).collect();
        let reference = recon.reference();
        let rs = quant.rotation_step as f64;
        let rot_q = if opts.remove_rotation {
            rigid_rotations(&recon.topology, reference, &target, rs)
        } else {
            vec![[0; 3]; recon.topology.component_count]
        };
        let rigid_t: Vec<Matrix3<f64>> = rot_q
            .iter()
            .map(|r| {
                sac_decoder::rotation::exp_map(Vector3::new(
                    r[0] as f64 * rs,
                    r[1] as f64 * rs,
                    r[2] as f64 * rs,
                ))
                .transpose()
            })
            .collect();
        // J from the reference to the target with the component's rotation removed is the
        // gradient to the target rotated back: rotate the vertices once, not every triangle's J
        let rotated: Vec<[f64; 3]> = target
            .iter()
            .enumerate()
            .map(|(v, q)| {
                let gt = &rigid_t[recon.topology.component[v] as usize];
                (gt * Vector3::from(*q)).into()
            })
            .collect();
        analyse::analyse_frame(analyse::FrameAnalysis {
            reference,
            target: &rotated,
            triangles: &seq.triangles,
            functions: f.as_mut(),
            bad: &mut bad,
        });
        replaced += fill_bad(&mut f, &bad, &neighbours);
        let centroids = recon.topology.centroids(&target);
        timings.gradients += tg.elapsed().as_secs_f64();

        let tp = Instant::now();
        projector.project(f.as_ref(), &mut r);
        timings.projection += tp.elapsed().as_secs_f64();
        if opts.refinement.iterations > 0 {
            let tf = Instant::now();
            let reference = recon.reference().to_vec();
            let problem = refine::Problem {
                reference: &reference,
                target: &target,
                unrotate: &rigid_t,
                rotations: &rot_q,
                triangles: &seq.triangles,
                weights: &edge_weights,
                functions: f.as_ref(),
            };
            let o = refine::refine(
                &mut recon,
                &mut projector,
                &problem,
                &mut r,
                opts.refinement,
            )
            .map_err(|e| format!("{}: frame {i}: refinement: {e}", seq.name))?;
            refined.0 += o.error_before;
            refined.1 += o.error_after;
            timings.refinement += tf.elapsed().as_secs_f64();
        }
        let tp = Instant::now();
        let mut coeffs = Vec::with_capacity(l * FUNCTIONS);
        for t in 0..FUNCTIONS {
            for k in 0..l {
                let s = recon.coefficient_step(t, k);
                coeffs.push(quantize_dead_zone(r[(k, t)] / s, opts.dead_zone));
            }
        }
        let ts = quant.translation_step as f64;
        let mut fd = FrameData {
            rotations: rot_q,
            centroids: centroids
                .iter()
                .map(|c| c.map(|x| quantize(x / ts)))
                .collect(),
            coeffs,
            corrections: Vec::new(),
        };
        timings.projection += tp.elapsed().as_secs_f64();

        let tr = Instant::now();
        recon
            .step(&fd)
            .map_err(|e| format!("{}: frame {i}: {e}", seq.name))?;
        if let Some(bound) = opts.max_error {
            fd.corrections = corrections(
                recon.current(),
                &target,
                bound * diag,
                quant.correction_step as f64,
            );
            recon
                .apply_corrections(&fd.corrections)
                .map_err(|e| e.to_string())?;
            corrected += fd.corrections.len();
        }
        let out = recon.current();
        restored.push(out.iter().map(|p| p.map(|x| x as f32)).collect());
        frames.push(fd);
        timings.reconstruction += tr.elapsed().as_secs_f64();
        progress(i, nframes);
    }
    let tc = Instant::now();
    // the layer before the header is written: the header says how its coefficients are coded
    let layer = if opts.trajectory_components > 0 {
        Some(trajectory_residual(seq, &restored, opts, diag)?)
    } else {
        None
    };
    let choice = layer.as_ref().map(|l| l.1);
    header.trajectory_predicted = choice.is_some_and(|c| c != pca::LayerCodingChoice::Plain);
    header.trajectory_contexts = choice == Some(pca::LayerCodingChoice::Contexts);
    let (mut bytes, mut stats) = code::write_stream(&mut header, &frames);
    if opts.rigid_references {
        // the choice estimates the entropy; keep the references only if the stream shrinks
        let mut with = header;
        with.rigid_references = code::choose_rigid_references(&with, &frames);
        if !with.rigid_references.is_empty() {
            let (b, s) = code::write_stream(&mut with, &frames);
            if b.len() < bytes.len() {
                (bytes, stats) = (b, s);
            }
        }
    }
    if let Some((layer, choice, nb)) = layer {
        bytes.extend_from_slice(&(layer.len() as u32).to_le_bytes());
        bytes.extend_from_slice(&layer);
        stats.trajectory_bits = (layer.len() as u64 + 4) * 8;
        stats.stream_bits = bytes.len() as u64 * 8;
        // the decoder's own layer, so the restored frames stay what the decoder outputs
        let t = sac_decoder::trajectory::TrajectoryResidual::parse(
            &layer,
            n,
            nframes,
            choice.with(&nb),
        )
        .map_err(|e| format!("{}: trajectory residual layer: {e}", seq.name))?;
        let mut scratch = Vec::new();
        for (i, f) in restored.iter_mut().enumerate().skip(1) {
            t.apply(i, f, &mut scratch).map_err(|e| e.to_string())?;
        }
    }
    let frames_out = frames;
    timings.coding = tc.elapsed().as_secs_f64();
    timings.total = t0.elapsed().as_secs_f64();
    Ok(Encoded {
        bytes,
        restored,
        bases: l,
        stats,
        timings,
        replaced_triangles: replaced,
        corrected_vertices: corrected,
        frames: frames_out,
        refinement: [refined.0, refined.1],
    })
}

/// The trajectory residual layer's bytes: trajectory PCA of `seq` − `restored` over frames 1..
/// (rows c·(F−1) + f − 1, one column per vertex; [`sac_decoder::trajectory`]), coded the
/// smallest of three lossless ways: plainly; with the coefficients against their mesh
/// neighbours' (bit 4: the residual drifts smoothly over the surface, so neighbours'
/// coefficients are alike; cow, 64 components: coefficient entropy −26 %); and on top of that
/// the basis as temporal differences with the coefficients' contexts by their neighbours'
/// activity (bit 5).
fn trajectory_residual(
    seq: &Sequence,
    restored: &[Vec<[f32; 3]>],
    opts: &EncoderOptions,
    diag: f64,
) -> Result<(Vec<u8>, pca::LayerCodingChoice, LowerNeighbours), String> {
    let n = seq.frames[0].len();
    let cf = seq.frames.len() - 1;
    let data = Mat::from_fn(3 * cf, n, |r, v| {
        let (f, c) = (r % cf + 1, r / cf);
        seq.frames[f][v][c] as f64 - restored[f][v][c] as f64
    });
    let edges = pca::inverse_square_edge_weights(&seq.frames[0], &seq.triangles);
    let model = match opts.trajectory_fit {
        TrajectoryFit::Displacement => pca::PcaModel::fit(data),
        TrajectoryFit::EdgeLength => {
            pca::PcaModel::fit_edge_weighted(data, &edges, EDGE_FIT_DISPLACEMENT_SHARE)
        }
    }
    .map_err(|e| format!("{}: {e}", seq.name))?;
    let k = opts
        .trajectory_components
        .min(model.max_components())
        .min(sac_decoder::trajectory::MAX_COMPONENTS);
    let coded = model
        .encode_with(
            k,
            opts.trajectory_step * diag,
            opts.trajectory_shaping.then_some((&edges[..], SHAPING_MU)),
        )
        .map_err(|e| format!("{}: trajectory residual layer: {e}", seq.name))?;
    let nb = LowerNeighbours::new(n, &seq.triangles);
    let (bytes, choice) = pca::code_layer(&coded, &nb, cf);
    // the neighbour lists come back with the bytes: the encoder's own decode of the layer
    // needs them too
    Ok((bytes, choice, nb))
}

/// Residual-layer corrections for the vertices of `restored` farther than `bound` from `target`.
fn corrections(
    restored: &[[f64; 3]],
    target: &[[f64; 3]],
    bound: f64,
    step: f64,
) -> Vec<(u32, [i32; 3])> {
    let b2 = bound * bound;
    restored
        .iter()
        .zip(target)
        .enumerate()
        .filter_map(|(v, (p, q))| {
            let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > b2)
                .then(|| (v as u32, d.map(|x| quantize(x / step))))
        })
        .collect()
}

/// `quantize` with the zero bin widened by `dz` steps on each side and every other level's bin
/// shifted outwards by the same amount.
fn quantize_dead_zone(x: f64, dz: f64) -> i32 {
    if dz == 0.0 {
        return quantize(x);
    }
    quantize(x.signum() * (x.abs() + 0.5 - dz).floor())
}

/// Round to the nearest integer, saturating well inside i32 so deltas cannot overflow.
fn quantize(x: f64) -> i32 {
    if x.is_finite() {
        x.round().clamp(-(1 << 30) as f64, (1 << 30) as f64) as i32
    } else {
        0
    }
}

/// Per component, the best rigid rotation (Kabsch, vertices equally weighted about their
/// centroids) from `reference` to `target`, as a quantized rotation vector; identity where the
/// component is too small or flat-degenerate for the rotation to be determined.
fn rigid_rotations(
    topo: &Topology,
    reference: &[[f64; 3]],
    target: &[[f64; 3]],
    step: f64,
) -> Vec<[i32; 3]> {
    let cp = topo.centroids(reference);
    let cq = topo.centroids(target);
    let mut h = vec![Matrix3::<f64>::zeros(); topo.component_count];
    for (v, (p, q)) in reference.iter().zip(target).enumerate() {
        let c = topo.component[v] as usize;
        h[c] += (Vector3::from(*q) - Vector3::from(cq[c]))
            * (Vector3::from(*p) - Vector3::from(cp[c])).transpose();
    }
    h.iter()
        .map(|h| {
            // R maximises tr(Rᵀ H): the orthogonal polar factor of H, made proper
            let svd = h.svd(true, true);
            let s = svd.singular_values;
            let big = s.max();
            // fewer than two independent directions (or nothing moved): no defined rotation
            if !big.is_finite() || big <= 0.0 || s.iter().filter(|&&x| x > 1e-9 * big).count() < 2 {
                return [0; 3];
            }
            let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
            let mut d = Matrix3::identity();
            if (u * vt).determinant() < 0.0 {
                let k = (0..3).min_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(2);
                d[(k, k)] = -1.0;
            }
            let w = log_map(&(u * d * vt));
            [
                quantize(w[0] / step),
                quantize(w[1] / step),
                quantize(w[2] / step),
            ]
        })
        .collect()
}

/// Edge-adjacent triangles of each triangle.
fn triangle_neighbours(triangles: &[[u32; 3]], n: usize) -> Vec<Vec<u32>> {
    let mut by_vertex = vec![Vec::new(); n];
    for (j, t) in triangles.iter().enumerate() {
        for &v in t {
            by_vertex[v as usize].push(j as u32);
        }
    }
    triangles
        .iter()
        .enumerate()
        .map(|(j, t)| {
            let mut out = Vec::new();
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                for &k in &by_vertex[a as usize] {
                    if k as usize != j && triangles[k as usize].contains(&b) && !out.contains(&k) {
                        out.push(k);
                    }
                }
            }
            out
        })
        .collect()
}

/// Replace the functions of bad triangles by the mean of their good neighbours, growing
/// inwards a few rings; what is still unreached gets the identity (all zeros). Returns the
/// number of bad triangles.
fn fill_bad(f: &mut Mat<f64>, bad: &[bool], neighbours: &[Vec<u32>]) -> usize {
    let mut todo: Vec<usize> = (0..bad.len()).filter(|&j| bad[j]).collect();
    let count = todo.len();
    let mut known: Vec<bool> = bad.iter().map(|b| !b).collect();
    for _ in 0..8 {
        if todo.is_empty() {
            break;
        }
        let mut filled = Vec::new();
        todo.retain(|&j| {
            let good: Vec<usize> = neighbours[j]
                .iter()
                .map(|&k| k as usize)
                .filter(|&k| known[k])
                .collect();
            if good.is_empty() {
                return true;
            }
            for x in 0..FUNCTIONS {
                f[(j, x)] = good.iter().map(|&k| f[(k, x)]).sum::<f64>() / good.len() as f64;
            }
            filled.push(j);
            false
        });
        for j in filled {
            known[j] = true;
        }
    }
    for j in todo {
        for x in 0..FUNCTIONS {
            f[(j, x)] = 0.0;
        }
    }
    count
}
