//! The PCA matrix codec: columns of a `dim × samples` matrix X are samples, coded as mean +
//! k principal components + per-sample coefficients, everything uniformly quantized and
//! range-coded with the project's entropy coder ([`sac_decoder::entropy`]). The encoder's
//! trajectory residual layer codes the closed loop's residual with it (the decoder side:
//! [`sac_decoder::trajectory`]); the benchmark's shape-space and trajectory PCA baselines
//! code the frames with it, laid out differently (the `sac-bench` crate's `shape_pca` and
//! `trajectory_pca`).
//!
//! One step q (in the data's units) sets every quantizer, chosen so that each quantized value's
//! contribution to the squared reconstruction error is q²/12 times its weight:
//! - mean entry: added to every sample, weight S (samples) → step q/√S;
//! - basis column j: transmitted as the integer vector b_j = round(u_j σ_j / q) (u_j the unit
//!   principal direction, σ_j its singular value = ‖coefficients of j‖), so one unit of b_j
//!   weighs as much in the error as one unit of a coefficient;
//! - coefficients: the encoder fits a = (BᵀB)⁻¹Bᵀ(X − m̂) against the *decoded* integer basis
//!   B = [b_j] (closed loop: basis quantization error is partly absorbed) and sends
//!   round(a_j,s ‖b_j‖ / q); the decoder gets ‖b_j‖ from b_j itself, so no per-column side
//!   information is needed.
//!
//! Stream (little-endian; the reader is [`PcaParts::read`]): u32 dim, u32 samples, u32 k, f32 q; per context a table
//! (varint alphabet size, varint counts, as the SAC stream writes them); u32 byte lengths of
//! three range-coded segments (mean, basis, coefficients), then the segments. Contexts: one for
//! the mean, and for basis and coefficients one per band of components (0, 1, 2–3, 4–7, …),
//! since magnitudes fall with the component index.

use faer::linalg::solvers::Solve;
use faer::Mat;
use sac_decoder::bitstream::Writer;
use sac_decoder::entropy::{ContextModel, SymbolEncoder};

use super::code::{count_symbol, table_for, write_tables};
pub use sac_decoder::trajectory::{
    mean_step, LayerCoding, LowerNeighbours, PcaParts, PcaSynthesis,
};

/// Why a PCA fit, code or decode failed.
#[derive(Debug)]
pub enum PcaError {
    /// A matrix without rows or columns.
    Empty { dim: usize, samples: usize },
    /// A decomposition failed (its message says which).
    Numerical(String),
    /// More (or no) components than the fit has.
    Components { requested: usize, possible: usize },
    /// A quantization step that is not a positive number.
    Step(f64),
    /// A step so small that a quantized value leaves i32.
    StepTooSmall {
        step: f64,
        what: &'static str,
        steps: f64,
    },
    /// A shaping edge beyond the samples.
    Edge { a: usize, b: usize, samples: usize },
    /// The stream to decode is malformed.
    Stream(sac_decoder::DecodeError),
}

impl std::fmt::Display for PcaError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PcaError::Empty { dim, samples } => {
                write!(f, "PCA of an empty {dim} × {samples} matrix")
            }
            PcaError::Numerical(m) => write!(f, "PCA: {m}"),
            PcaError::Components {
                requested,
                possible,
            } => write!(
                f,
                "PCA: {requested} components requested, 1..={possible} possible"
            ),
            PcaError::Step(q) => write!(f, "PCA: quantization step {q} must be positive"),
            PcaError::StepTooSmall { step, what, steps } => write!(
                f,
                "PCA: step {step} too small for the {what} ({steps:.3e} steps)"
            ),
            PcaError::Edge { a, b, samples } => {
                write!(f, "PCA: edge ({a}, {b}) beyond {samples} samples")
            }
            PcaError::Stream(e) => write!(f, "PCA stream: {e}"),
        }
    }
}

impl std::error::Error for PcaError {}

/// Callers that report errors as text (the baselines) keep using `?`.
impl From<PcaError> for String {
    fn from(e: PcaError) -> Self {
        e.to_string()
    }
}

/// Principal components of one data matrix, computed once and reused for every (k, q).
pub struct PcaModel {
    /// The data, `dim × samples`.
    data: Mat<f64>,
    /// Mean over samples (length dim).
    mean: Vec<f64>,
    /// Unit principal directions, `dim × kmax`, largest first.
    u: Mat<f64>,
    /// Singular values of the centred data, largest first.
    sigma: Vec<f64>,
}

/// Bits of one coded matrix, by part. Their sum is the stream length × 8.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PcaBits {
    /// Header, frequency tables and segment lengths.
    pub side: u64,
    pub mean: u64,
    pub basis: u64,
    pub coefficients: u64,
}

impl PcaBits {
    pub fn total(&self) -> u64 {
        self.side + self.mean + self.basis + self.coefficients
    }
}

/// One coded matrix: the stream and what a decoder reconstructs from it.
pub struct PcaCoded {
    pub bytes: Vec<u8>,
    pub bits: PcaBits,
    /// The quantized values `bytes` codes.
    pub parts: PcaParts,
}

impl PcaCoded {
    /// The decoded matrix, `dim × samples` (identical to [`decode`] of `bytes`), synthesised
    /// on each call: the trajectory layer decodes its own bytes and never needs it.
    pub fn decoded(&self) -> Mat<f64> {
        reconstruct(&self.parts)
    }
}

impl PcaModel {
    /// Fit the principal components of `data` (`dim × samples`). Errors on an empty matrix or
    /// a failed SVD.
    pub fn fit(data: Mat<f64>) -> Result<PcaModel, PcaError> {
        let (dim, samples) = (data.nrows(), data.ncols());
        let (mean, centred) = centre(&data)?;
        let svd = centred
            .thin_svd()
            .map_err(|e| PcaError::Numerical(format!("SVD failed ({e:?})")))?;
        let kmax = dim.min(samples);
        let u = svd.U().subcols(0, kmax).to_owned();
        let sigma = (0..kmax).map(|j| svd.S()[j]).collect();
        Ok(PcaModel {
            data,
            mean,
            u,
            sigma,
        })
    }

    /// Like [`Self::fit`], but the principal directions maximise the centred data's energy
    /// under the sample-space quadratic form `Σ_{(s,t,w) ∈ edges} w·|x_s − x_t|²` (plus
    /// `displacement_share` × the plain form `Σ_s |x_s|²`, scaled to the same trace) instead
    /// of the plain form alone: with samples = mesh vertices and w = 1/|e|², the directions that
    /// carry the most *edge-length* error (what STED measures) rather than the most
    /// displacement (a rigid or smooth drift weighs nothing in the edge form). The coefficients
    /// stay the per-sample least-squares fit, so the stream format is the same; σ_j is the L2
    /// norm of direction j's coefficients.
    ///
    /// Only the first `max_components` directions are kept (the layer uses at most
    /// [`sac_decoder::trajectory::MAX_COMPONENTS`]): their coefficients are the costly part
    /// of the fit on long clips.
    pub fn fit_edge_weighted(
        data: Mat<f64>,
        edges: &[(u32, u32, f64)],
        displacement_share: f64,
        max_components: usize,
    ) -> Result<PcaModel, PcaError> {
        let (dim, samples) = (data.nrows(), data.ncols());
        let (mean, centred) = centre(&data)?;
        // X W with W the weighted graph Laplacian; the form is X (W + s·I) Xᵀ (dim × dim), s
        // scaling the plain form to `displacement_share` of the edge form's trace (the pure
        // edge form leaves drift that KG sees): one product, traces from X W and X
        let mut xw = Mat::<f64>::zeros(dim, samples);
        for &(s, t, w) in edges {
            let (s, t) = (s as usize, t as usize);
            for r in 0..dim {
                let d = w * (centred[(r, s)] - centred[(r, t)]);
                xw[(r, s)] += d;
                xw[(r, t)] -= d;
            }
        }
        let (mut tg, mut tx) = (0.0, 0.0);
        for s in 0..samples {
            for r in 0..dim {
                let x = centred[(r, s)];
                tg += xw[(r, s)] * x;
                tx += x * x;
            }
        }
        let share = if tx > 0.0 {
            displacement_share * tg / tx
        } else {
            0.0
        };
        for s in 0..samples {
            for r in 0..dim {
                xw[(r, s)] += share * centred[(r, s)];
            }
        }
        let g = &xw * centred.transpose();
        let evd = g
            .self_adjoint_eigen(faer::Side::Lower)
            .map_err(|e| PcaError::Numerical(format!("eigen decomposition failed ({e:?})")))?;
        let kmax = dim.min(samples).min(max_components.max(1));
        // ascending eigenvalues: take them from the top
        let u = Mat::from_fn(dim, kmax, |r, j| evd.U()[(r, dim - 1 - j)]);
        let proj = u.transpose() * &centred;
        let sigma = (0..kmax)
            .map(|j| {
                (0..samples)
                    .map(|s| proj[(j, s)].powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        Ok(PcaModel {
            data,
            mean,
            u,
            sigma,
        })
    }

    /// Largest usable number of components.
    pub fn max_components(&self) -> usize {
        self.sigma.len()
    }

    /// Singular values of the centred data, largest first.
    pub fn singular_values(&self) -> &[f64] {
        &self.sigma
    }

    /// Code with `k` components and quantization step `q` (data units). Errors when k is out of
    /// range, q is not positive, or q is so small that a quantized value leaves i32.
    pub fn encode(&self, k: usize, q: f64) -> Result<PcaCoded, PcaError> {
        self.encode_with(k, q, None)
    }

    /// [`Self::encode`] with each coefficient rounded up or down by [`shaped_rounding`] over
    /// `shaping` = (weighted edges between samples, μ) instead of to its nearest level: the
    /// same format, errors that differ less across the edges.
    pub fn encode_with(
        &self,
        k: usize,
        q: f64,
        shaping: Option<(&[WeightedEdge], f64)>,
    ) -> Result<PcaCoded, PcaError> {
        let (dim, samples) = (self.data.nrows(), self.data.ncols());
        if k == 0 || k > self.max_components() {
            return Err(PcaError::Components {
                requested: k,
                possible: self.max_components(),
            });
        }
        if !(q.is_finite() && q > 0.0) {
            return Err(PcaError::Step(q));
        }
        let q = q as f32 as f64; // the decoder sees the f32
        let qi = |x: f64, what: &'static str| -> Result<i32, PcaError> {
            let r = x.round();
            if r.abs() < i32::MAX as f64 {
                Ok(r as i32)
            } else {
                Err(PcaError::StepTooSmall {
                    step: q,
                    what,
                    steps: x,
                })
            }
        };
        let mean_q: Vec<i32> = self
            .mean
            .iter()
            .map(|&m| qi(m / mean_step(q, samples), "mean"))
            .collect::<Result<_, _>>()?;
        let mut basis_q = Vec::with_capacity(dim * k);
        for j in 0..k {
            for r in 0..dim {
                basis_q.push(qi(self.u[(r, j)] * self.sigma[j] / q, "basis")?);
            }
        }
        let basis = Mat::from_fn(dim, k, |r, j| basis_q[j * dim + r] as f64);
        let norms = column_norms(&basis);
        let mean_hat: Vec<f64> = mean_q
            .iter()
            .map(|&m| m as f64 * mean_step(q, samples))
            .collect();
        // least squares against the decoded basis; a column quantized to zero gets no
        // coefficients (its normal-equation row is replaced by the identity)
        let centred = Mat::from_fn(dim, samples, |r, s| self.data[(r, s)] - mean_hat[r]);
        let mut gram = basis.transpose() * &basis;
        for j in 0..k {
            if norms[j] == 0.0 {
                for i in 0..k {
                    gram[(i, j)] = 0.0;
                    gram[(j, i)] = 0.0;
                }
                gram[(j, j)] = 1.0;
            }
        }
        // a relative ridge of 1e-10: coarse steps can quantize small components to nearly
        // dependent columns; only the encoder solves this, so the bias costs nothing else
        let ridge = 1e-10 * (0..k).map(|j| gram[(j, j)]).fold(0.0, f64::max);
        for j in 0..k {
            gram[(j, j)] += ridge;
        }
        let mut rhs = basis.transpose() * &centred;
        let llt = gram
            .llt(faer::Side::Lower)
            .map_err(|e| PcaError::Numerical(format!("decoded basis is singular ({e:?})")))?;
        llt.solve_in_place(rhs.as_mut());
        let mut coeff_x = Vec::with_capacity(k * samples);
        for s in 0..samples {
            for j in 0..k {
                let c = if norms[j] == 0.0 {
                    0.0
                } else {
                    rhs[(j, s)] * norms[j] / q
                };
                // both levels the rounding may pick must fit i32
                qi(c.floor(), "coefficients")?;
                qi(c.ceil(), "coefficients")?;
                coeff_x.push(c);
            }
        }
        let coeff_q = match shaping {
            Some((edges, mu)) => shaped_rounding(&coeff_x, k, edges, mu)?,
            None => coeff_x.iter().map(|c| c.round() as i32).collect(),
        };
        let parts = PcaParts {
            dim,
            samples,
            k,
            q: q as f32,
            mean: mean_q,
            basis: basis_q,
            coefficients: coeff_q,
        };
        let (bytes, bits) = write_parts(&parts);
        Ok(PcaCoded { bytes, bits, parts })
    }
}

/// An edge between two samples (vertices) and its weight: (a, b, w).
pub type WeightedEdge = (u32, u32, f64);

/// Sweeps of [`shaped_rounding`] over all neighbours after its first, over the lower ones.
pub const SHAPING_SWEEPS: usize = 3;

/// Coefficients `x` (k per sample, in steps) rounded so that their errors e = level − x differ
/// little across `edges` (a, b, w): sample by sample in ascending order, each coefficient takes
/// ⌊x⌋ or ⌈x⌉, whichever makes Σ_u w_u (e − e_u)² + μ w̄ e² smaller over its already rounded
/// neighbours u (w̄ the mean edge weight); then [`SHAPING_SWEEPS`] sweeps make the same choice
/// over all its neighbours (iterated conditional modes; each sweep can only lower the sum).
/// With the edge weights 1/|e|² the edge-length error STED measures falls (a chain of such
/// choices keeps |e_v − e_u| ≤ ½ where rounding to the nearest gives differences up to 1),
/// for a larger displacement error (|e| < 1, not ½); μ bounds that, and μ → ∞ is rounding to
/// the nearest level. The neighbours' prediction residuals (flags bit 4) are smoother too, so
/// the layer also gets a little cheaper. Errors when an edge names a sample beyond x.
pub fn shaped_rounding(
    x: &[f64],
    k: usize,
    edges: &[WeightedEdge],
    mu: f64,
) -> Result<Vec<i32>, PcaError> {
    let n = x.len() / k.max(1);
    let mut lower: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for &(a, b, w) in edges {
        let (a, b) = (a.min(b) as usize, a.max(b) as usize);
        if b >= n {
            return Err(PcaError::Edge { a, b, samples: n });
        }
        lower[b].push((a, w));
    }
    let wbar = edges.iter().map(|e| e.2).sum::<f64>() / edges.len().max(1) as f64;
    let mut all: Vec<Vec<(usize, f64)>> = lower.clone();
    for &(a, b, w) in edges {
        let (a, b) = (a.min(b) as usize, a.max(b) as usize);
        all[a].push((b, w));
    }
    let mut err = vec![0f64; x.len()];
    for pass in 0..=SHAPING_SWEEPS {
        let nb = if pass == 0 { &lower } else { &all };
        for (v, around) in nb.iter().enumerate() {
            let wsum: f64 = around.iter().map(|u| u.1).sum();
            for j in 0..k {
                let i = v * k + j;
                let f = x[i].floor();
                // Σ w_u (e − e_u)² + μ w̄ e² is a parabola in e with its minimum at t
                let t = around.iter().map(|&(u, w)| w * err[u * k + j]).sum::<f64>()
                    / (wsum + mu * wbar).max(f64::MIN_POSITIVE);
                let (lo, hi) = (f - x[i], f + 1.0 - x[i]);
                err[i] = if (lo - t).abs() <= (hi - t).abs() {
                    lo
                } else {
                    hi
                };
            }
        }
    }
    Ok(x.iter()
        .zip(&err)
        .map(|(x, e)| (x + e).round() as i32)
        .collect())
}

/// Each edge of `triangles` once, as (lower vertex, higher vertex, 1/|e|²) with |e| its length
/// in `positions`: the weights of [`PcaModel::fit_edge_weighted`] that make it measure edge
/// errors relative to the edges' lengths. Degenerate (zero-length) edges are left out.
pub fn inverse_square_edge_weights(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
) -> Vec<(u32, u32, f64)> {
    let mut edges: Vec<(u32, u32)> = triangles
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .map(|(a, b)| (a.min(b), a.max(b)))
        .filter(|(a, b)| a != b)
        .collect();
    edges.sort_unstable();
    edges.dedup();
    edges
        .into_iter()
        .filter_map(|(a, b)| {
            let (p, q) = (positions[a as usize], positions[b as usize]);
            let l2: f64 = (0..3).map(|c| (p[c] as f64 - q[c] as f64).powi(2)).sum();
            (l2 > 0.0).then(|| (a, b, 1.0 / l2))
        })
        .collect()
}

/// The mean over samples (columns) of `data` and `data` less it; an error for an empty matrix.
fn centre(data: &Mat<f64>) -> Result<(Vec<f64>, Mat<f64>), PcaError> {
    let (dim, samples) = (data.nrows(), data.ncols());
    if dim == 0 || samples == 0 {
        return Err(PcaError::Empty { dim, samples });
    }
    let mean: Vec<f64> = (0..dim)
        .map(|r| (0..samples).map(|s| data[(r, s)]).sum::<f64>() / samples as f64)
        .collect();
    let centred = Mat::from_fn(dim, samples, |r, s| data[(r, s)] - mean[r]);
    Ok((mean, centred))
}

fn column_norms(m: &Mat<f64>) -> Vec<f64> {
    (0..m.ncols())
        .map(|j| {
            (0..m.nrows())
                .map(|r| m[(r, j)].powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect()
}

/// Which lossless coding [`code_layer`] chose for a trajectory layer (stream flags bits 4, 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LayerCodingChoice {
    /// Neither bit.
    Plain,
    /// Bit 4: coefficients against their lower mesh neighbours'.
    Predicted,
    /// Bits 4 and 5: also the basis as temporal differences and activity contexts.
    Contexts,
}

impl LayerCodingChoice {
    /// The decoder's description of this coding over the lists `neighbours` it used.
    pub fn with(self, neighbours: &LowerNeighbours) -> LayerCoding<'_> {
        match self {
            LayerCodingChoice::Plain => LayerCoding::Plain,
            LayerCodingChoice::Predicted => LayerCoding::Predicted(neighbours),
            LayerCodingChoice::Contexts => LayerCoding::Contexts(neighbours),
        }
    }
}

/// The smallest of the ways a trajectory layer's matrix code may be written: `coded` as
/// [`PcaModel::encode`] wrote it (plainly), with the coefficients against their lower mesh
/// `neighbours`' (bit 4), and on top of that the basis columns as temporal differences in
/// blocks of `block` = F − 1 frames with activity contexts (bit 5). The frames are the same
/// whichever wins; SAC's layer and the benchmark's stronger trajectory PCA both use it.
pub fn code_layer(
    coded: &PcaCoded,
    neighbours: &LowerNeighbours,
    block: usize,
) -> (Vec<u8>, LayerCodingChoice) {
    let mut parts = coded.parts.clone();
    neighbours.apply(&mut parts.coefficients, parts.k, false);
    let (predicted, _) = write_parts(&parts);
    sac_decoder::trajectory::temporal_differences(&mut parts.basis, block, false);
    let (contexts, _) = write_parts_coded(&parts, Some(neighbours));
    if contexts.len() < predicted.len().min(coded.bytes.len()) {
        (contexts, LayerCodingChoice::Contexts)
    } else if predicted.len() < coded.bytes.len() {
        (predicted, LayerCodingChoice::Predicted)
    } else {
        (coded.bytes.clone(), LayerCodingChoice::Plain)
    }
}

/// Write the stream of `p` (layout: [`PcaParts::read`]).
pub fn write_parts(p: &PcaParts) -> (Vec<u8>, PcaBits) {
    write_parts_coded(p, None)
}

/// Write the stream of `p`, its coefficients with activity contexts over these lower
/// neighbours (flags bit 5; [`PcaParts::read_coded`]) or, with None, plainly.
pub fn write_parts_coded(p: &PcaParts, activity: Option<&LowerNeighbours>) -> (Vec<u8>, PcaBits) {
    let ctx = p.contexts(activity);
    let values = [&p.mean, &p.basis, &p.coefficients];
    let nctx = p.context_count(activity.is_some());
    let mut hist = vec![Vec::<u64>::new(); nctx];
    for (vals, cs) in values.iter().zip(&ctx) {
        for (&v, &c) in vals.iter().zip(cs) {
            count_symbol(&mut hist[c], v, 1 << 16);
        }
    }
    let tables: Vec<Vec<u32>> = hist.iter().map(|h| table_for(h).1).collect();
    let models: Vec<ContextModel> = tables
        .iter()
        .map(|t| ContextModel::from_counts(t).expect("tables from histograms are valid"))
        .collect();
    let segments: Vec<Vec<u8>> = values
        .iter()
        .zip(&ctx)
        .map(|(vals, cs)| {
            let mut enc = SymbolEncoder::new();
            for (&v, &c) in vals.iter().zip(cs) {
                enc.encode(v, &models[c]);
            }
            enc.finish()
        })
        .collect();
    let mut w = Writer::default();
    w.u32(p.dim as u32);
    w.u32(p.samples as u32);
    w.u32(p.k as u32);
    w.f32(p.q);
    write_tables(&mut w, &tables);
    for s in &segments {
        w.u32(s.len() as u32);
    }
    let side = w.bytes.len() as u64 * 8;
    for s in &segments {
        w.bytes(s);
    }
    let bits = PcaBits {
        side,
        mean: segments[0].len() as u64 * 8,
        basis: segments[1].len() as u64 * 8,
        coefficients: segments[2].len() as u64 * 8,
    };
    debug_assert_eq!(bits.total(), w.bytes.len() as u64 * 8);
    (w.bytes, bits)
}

/// The decoder's reconstruction of the whole matrix (the encoder calls this same function).
pub fn reconstruct(p: &PcaParts) -> Mat<f64> {
    let synth = PcaSynthesis::new(p);
    let mut x = Mat::zeros(p.dim, p.samples);
    let rows: Vec<usize> = (0..p.dim).collect();
    let mut out = vec![0.0; p.samples * p.dim];
    synth.rows_into(&rows, &mut out);
    for (r, row) in out.chunks(p.samples.max(1)).enumerate() {
        for (s, &v) in row.iter().enumerate() {
            x[(r, s)] = v;
        }
    }
    x
}

/// Decode a stream written by [`PcaModel::encode`] to the `dim × samples` matrix.
pub fn decode(bytes: &[u8]) -> Result<Mat<f64>, PcaError> {
    let p = PcaParts::read(bytes).map_err(PcaError::Stream)?;
    Ok(reconstruct(&p))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A chain 0 – 1 – 2 at x = 0.4, 0.6, 0.4 (unit weights): the nearest levels 0, 1, 0 leave
    /// errors −0.4, 0.4, −0.4 that differ by 0.8 across both edges. Shaped, sample 1 follows
    /// sample 0's error (t = −0.4 / 1.25 picks ⌊0.6⌋, error −0.6) and sample 2 follows it: levels
    /// 0, 0, 0, differences 0.2, and the sweeps keep them (sample 1's t = −0.8 / 2.25).
    #[test]
    fn shaped_rounding_by_hand() {
        let x = [0.4, 0.6, 0.4];
        let edges = [(0, 1, 1.0), (1, 2, 1.0)];
        assert_eq!(shaped_rounding(&x, 1, &edges, 0.25).unwrap(), vec![0, 0, 0]);
        // no edges, or a huge μ: the nearest levels
        assert_eq!(shaped_rounding(&x, 1, &[], 0.25).unwrap(), vec![0, 1, 0]);
        assert_eq!(shaped_rounding(&x, 1, &edges, 1e9).unwrap(), vec![0, 1, 0]);
        // two coefficients per sample are shaped independently
        let x2 = [0.4, -0.4, 0.6, -0.6, 0.4, -0.4];
        assert_eq!(shaped_rounding(&x2, 2, &edges, 0.25).unwrap(), vec![0; 6]);
        assert!(shaped_rounding(&x, 1, &[(0, 3, 1.0)], 0.25).is_err());
    }

    /// On a 30 × 30 grid with pseudo-random coefficients: every level is ⌊x⌋ or ⌈x⌉, and the
    /// errors' squared differences across the edges fall below the nearest levels' (by about a fifth).
    #[test]
    fn shaped_rounding_lowers_edge_differences() {
        let side = 30u32;
        let mut edges = Vec::new();
        for r in 0..side {
            for c in 0..side {
                let v = r * side + c;
                if c + 1 < side {
                    edges.push((v, v + 1, 1.0));
                }
                if r + 1 < side {
                    edges.push((v, v + side, 1.0));
                }
                if c + 1 < side && r + 1 < side {
                    edges.push((v, v + side + 1, 1.0));
                }
            }
        }
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let x: Vec<f64> = (0..side * side * 3)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 40.0
            })
            .collect();
        let shaped = shaped_rounding(&x, 3, &edges, 0.25).unwrap();
        let energy = |levels: &[i32]| -> f64 {
            edges
                .iter()
                .flat_map(|&(a, b, _)| {
                    let (a, b) = (a as usize * 3, b as usize * 3);
                    (0..3).map(move |j| (a + j, b + j))
                })
                .map(|(i, l)| ((levels[i] as f64 - x[i]) - (levels[l] as f64 - x[l])).powi(2))
                .sum()
        };
        let nearest: Vec<i32> = x.iter().map(|v| v.round() as i32).collect();
        for (l, v) in shaped.iter().zip(&x) {
            assert!((*l as f64 - v).abs() < 1.0, "{l} for {v}");
        }
        let (e_shaped, e_nearest) = (energy(&shaped), energy(&nearest));
        assert!(
            e_shaped < 0.85 * e_nearest,
            "{e_shaped} against {e_nearest}"
        );
    }

    /// Two rows over a 4-vertex strip: row 0 a smooth ramp (energy 20, edge energy 20), row 1
    /// a zigzag orthogonal to it (16 and 40; no cross terms either way). One component: plain PCA keeps the ramp, the edge-weighted
    /// fit the alternation.
    #[test]
    fn edge_weighting_prefers_what_changes_along_edges() {
        let ramp = [-3.0, -1.0, 1.0, 3.0];
        let alt = [2.0, -2.0, -2.0, 2.0];
        let data = Mat::from_fn(2, 4, |r, s| if r == 0 { ramp[s] } else { alt[s] });
        let positions = [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
        ];
        // two slivers along the path: edges 0-1, 1-2, 2-3 of length 1 (and 0-2, 1-3 of 2)
        let edges = inverse_square_edge_weights(&positions, &[[0, 1, 2], [1, 2, 3]]);
        assert_eq!(
            edges,
            [
                (0, 1, 1.0),
                (0, 2, 0.25),
                (1, 2, 1.0),
                (1, 3, 0.25),
                (2, 3, 1.0)
            ]
        );
        let row_error = |m: &PcaModel, r: usize| {
            let d = m.encode(1, 1e-6).unwrap().decoded();
            (0..4)
                .map(|s| (d[(r, s)] - data[(r, s)]).abs())
                .fold(0.0, f64::max)
        };
        let plain = PcaModel::fit(data.clone()).unwrap();
        let edge = PcaModel::fit_edge_weighted(data.clone(), &edges, 0.0, usize::MAX).unwrap();
        // a plain share that outweighs the edge form's preference turns it back (edge form
        // diag(20, 40), plain diag(20, 16) × 5 · 60/36: ramp 187 against zigzag 173)
        let blend = PcaModel::fit_edge_weighted(data.clone(), &edges, 5.0, usize::MAX).unwrap();
        assert!(row_error(&blend, 0) < 1e-4 && row_error(&blend, 1) > 1.0);
        assert!(row_error(&plain, 0) < 1e-4 && row_error(&plain, 1) > 1.0);
        assert!(row_error(&edge, 1) < 1e-4 && row_error(&edge, 0) > 1.0);
        // σ_j is the L2 norm of the data along direction j
        let s = edge.singular_values();
        assert!(
            (s[0] - 4.0).abs() < 1e-9 && (s[1] - 20f64.sqrt()).abs() < 1e-9,
            "{s:?}"
        );
        // the edge-weighted code decodes through the same reader
        let c = edge.encode(2, 1e-4).unwrap();
        assert_eq!(decode(&c.bytes).unwrap(), c.decoded());
    }

    /// Flags bit 5's coding is lossless: a layer's parts through the neighbour prediction,
    /// the temporal differences and the activity contexts come back as they were.
    #[test]
    fn activity_contexts_and_temporal_differences_round_trip() {
        // a 6 × 5 grid of vertices, 2·5·4 triangles; a smooth residual with a sharp patch
        let (w, h) = (6u32, 5u32);
        let tris: Vec<[u32; 3]> = (0..h - 1)
            .flat_map(|y| (0..w - 1).map(move |x| (x, y)))
            .flat_map(|(x, y)| {
                let v = y * w + x;
                [[v, v + 1, v + w], [v + 1, v + w + 1, v + w]]
            })
            .collect();
        let n = (w * h) as usize;
        let frames = 7;
        let data = Mat::from_fn(3 * frames, n, |r, v| {
            let (f, c) = ((r % frames) as f64, (r / frames) as f64);
            let sharp = if v % 7 == 3 { 0.5 } else { 0.0 };
            (0.3 * f + c).sin() * (v as f64 * 0.2).cos() + sharp * f
        });
        let model = PcaModel::fit(data).unwrap();
        let coded = model.encode(4, 1e-3).unwrap();
        let nb = LowerNeighbours::new(n, &tris);
        let mut parts = coded.parts.clone();
        nb.apply(&mut parts.coefficients, parts.k, false);
        sac_decoder::trajectory::temporal_differences(&mut parts.basis, frames, false);
        let (bytes, bits) = write_parts_coded(&parts, Some(&nb));
        assert_eq!(bits.total(), bytes.len() as u64 * 8);
        let mut back = PcaParts::read_coded(&bytes, Some(&nb)).unwrap();
        assert_eq!(back, parts);
        sac_decoder::trajectory::temporal_differences(&mut back.basis, frames, true);
        nb.apply(&mut back.coefficients, back.k, true);
        assert_eq!(back, coded.parts);
        // read plainly, or with another mesh's lists, it is not the same matrix (or an error)
        assert_ne!(PcaParts::read(&bytes).ok(), Some(parts.clone()));
        let other = LowerNeighbours::new(n - 1, &tris[..4]);
        assert!(PcaParts::read_coded(&bytes, Some(&other)).is_err());
    }
}
