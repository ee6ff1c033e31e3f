//! The trajectory residual layer: a principal-component code of what the closed loop left,
//! added to every decoded frame.
//!
//! The spectral closed loop keeps the high-frequency part of the accumulated deformation
//! (DESIGN.md §3). That error drifts slowly, so over a clip the vertices' error trajectories
//! are close to a low-rank set: the encoder codes the residual matrix X (3(F−1) × n: row
//! c·(F−1) + f − 1 holds coordinate c of frame f, column v is vertex v) of the true frames
//! minus the restored ones as mean + k principal trajectories + k coefficients per vertex
//! (trajectory PCA, as in CoDDyaC, on the residual instead of the motion), and the decoder
//! adds row f of the decoded X to frame f. The layer is open loop: the spectral loop's
//! reference frames stay the restored frames without it.
//!
//! The same matrix code serves the benchmark's PCA baselines (`gltf_sac::baseline::pca`).
//! Its quantized parts and their layout (schema/README.md, "Trajectory residual"):
//! - mean m (dim integers, step q/√samples),
//! - basis b_j (dim integers each, column j scaled by its singular value / q),
//! - coefficients a_{j,s} (k per sample, step q/‖b_j‖, so no per-column scale is sent);
//!
//! decoded: X[r, s] = Σ_j b_j[r] · a_{j,s} · q/‖b_j‖ + m[r] · q/√samples, summed in that order
//! (j ascending, then the mean) in f64 so every platform gets the same bits.

use crate::bitstream::Reader;
use crate::entropy::{ContextModel, SymbolDecoder, MAX_ALPHABET};
use crate::DecodeError;

/// Largest number of components a stream may use.
pub const MAX_COMPONENTS: usize = 1024;
/// Largest dim·k and samples·k (8 bytes each once decoded: 256 MiB): the decoded matrices'
/// memory cannot be bounded by the section's size (a range coder codes likely symbols in far
/// less than a bit), so this cap bounds it.
pub const MAX_ENTRIES: usize = 1 << 25;

/// Activity classes of the coefficient contexts with flags bit 5
/// ([`LowerNeighbours::activity_class`]).
pub const ACTIVITY_CLASSES: usize = 4;

/// Band of component j: 0, 1, 2–3, 4–7, … (one entropy context per band for basis and
/// coefficients: their magnitudes fall with the component index).
pub fn band(j: usize) -> usize {
    (usize::BITS - j.leading_zeros()) as usize
}

/// The quantized values of one coded `dim × samples` matrix (what the stream holds).
#[derive(Debug, Clone, PartialEq)]
pub struct PcaParts {
    pub dim: usize,
    pub samples: usize,
    /// Components, 1 ≤ k ≤ min(dim, samples).
    pub k: usize,
    /// Step in the data's units (> 0, finite).
    pub q: f32,
    /// dim values.
    pub mean: Vec<i32>,
    /// Column-major `dim × k`.
    pub basis: Vec<i32>,
    /// Per sample its k coefficients.
    pub coefficients: Vec<i32>,
}

impl PcaParts {
    /// Number of bands of components.
    pub fn bands(&self) -> usize {
        band(self.k - 1) + 1
    }

    /// Number of entropy contexts: one for the mean, one per band for the basis, and for the
    /// coefficients one per band, or [`ACTIVITY_CLASSES`] per band with activity contexts.
    pub fn context_count(&self, activity: bool) -> usize {
        let per_band = if activity { ACTIVITY_CLASSES } else { 1 };
        1 + self.bands() * (1 + per_band)
    }

    /// Context of coefficient j of sample v; `coded` holds the coded coefficients in coding
    /// order, at least those of the samples below v (all an activity context looks at).
    fn coefficient_context(
        &self,
        activity: Option<&LowerNeighbours>,
        coded: &[i32],
        v: usize,
        j: usize,
    ) -> usize {
        let first = 1 + self.bands();
        match activity {
            None => first + band(j),
            Some(nb) => first + ACTIVITY_CLASSES * band(j) + nb.activity_class(coded, self.k, v, j),
        }
    }

    /// Context of every symbol, in coding order, per segment (mean, basis, coefficients);
    /// with `activity`, the coefficients' by their lower neighbours' coded values (flags bit 5).
    pub fn contexts(&self, activity: Option<&LowerNeighbours>) -> [Vec<usize>; 3] {
        let mean = vec![0; self.dim];
        let basis = (0..self.k)
            .flat_map(|j| std::iter::repeat_n(1 + band(j), self.dim))
            .collect();
        let coefficients = (0..self.samples)
            .flat_map(|v| {
                (0..self.k)
                    .map(move |j| self.coefficient_context(activity, &self.coefficients, v, j))
            })
            .collect();
        [mean, basis, coefficients]
    }

    /// Parse a matrix stream: u32 dim, u32 samples, u32 k, f32 q; per context a table (varint
    /// alphabet size, varint counts); three u32 segment lengths; the three range-coded
    /// segments. Sizes beyond [`MAX_COMPONENTS`] / [`MAX_ENTRIES`] are refused before anything
    /// is allocated by them.
    pub fn read(bytes: &[u8]) -> Result<PcaParts, DecodeError> {
        PcaParts::read_coded(bytes, None)
    }

    /// [`Self::read`] a matrix whose coefficients are coded with activity contexts over these
    /// lower neighbours (one list per sample; flags bit 5), or, with None, plainly.
    pub fn read_coded(
        bytes: &[u8],
        activity: Option<&LowerNeighbours>,
    ) -> Result<PcaParts, DecodeError> {
        let mut r = Reader::new(bytes);
        let dim = r.u32("PCA dim")? as usize;
        let samples = r.u32("PCA samples")? as usize;
        let k = r.u32("PCA components")? as usize;
        let q = r.f32("PCA step")?;
        if dim == 0 || samples == 0 {
            return Err(DecodeError::BadValue {
                what: "PCA sizes",
                detail: format!("{dim} × {samples} matrix"),
            });
        }
        let kmax = dim.min(samples).min(MAX_COMPONENTS);
        if k == 0 || k > kmax {
            return Err(DecodeError::BadCount {
                what: "PCA components",
                value: k as u64,
                limit: kmax as u64,
            });
        }
        for (what, n) in [("PCA basis entries", dim), ("PCA coefficients", samples)] {
            if n.saturating_mul(k + 1) > MAX_ENTRIES {
                return Err(DecodeError::BadCount {
                    what,
                    value: n.saturating_mul(k + 1) as u64,
                    limit: MAX_ENTRIES as u64,
                });
            }
        }
        if !(q.is_finite() && q > 0.0) {
            return Err(DecodeError::BadValue {
                what: "PCA step",
                detail: format!("{q}"),
            });
        }
        let mut parts = PcaParts {
            dim,
            samples,
            k,
            q,
            mean: Vec::new(),
            basis: Vec::new(),
            coefficients: Vec::new(),
        };
        if let Some(nb) = activity {
            if nb.vertex_count() != samples {
                return Err(DecodeError::BadValue {
                    what: "PCA samples",
                    detail: format!(
                        "{samples} samples, the activity contexts' mesh has {} vertices",
                        nb.vertex_count()
                    ),
                });
            }
        }
        let count = parts.context_count(activity.is_some());
        let mut models = Vec::with_capacity(count);
        for _ in 0..count {
            let a = r.varint("PCA alphabet size")? as usize;
            if a == 0 || a > MAX_ALPHABET {
                return Err(DecodeError::BadCount {
                    what: "PCA alphabet size",
                    value: a as u64,
                    limit: MAX_ALPHABET as u64,
                });
            }
            let t: Vec<u32> = (0..a)
                .map(|_| r.varint("PCA table count"))
                .collect::<Result<_, _>>()?;
            models.push(ContextModel::from_counts(&t)?);
        }
        let mut lens = [0usize; 3];
        for l in &mut lens {
            *l = r.u32("PCA segment length")? as usize;
        }
        let mut mean_dec = SymbolDecoder::new(r.take(lens[0], "PCA segment")?)?;
        let mut basis_dec = SymbolDecoder::new(r.take(lens[1], "PCA segment")?)?;
        let mut coefficient_dec = SymbolDecoder::new(r.take(lens[2], "PCA segment")?)?;
        let mean = (0..dim)
            .map(|_| mean_dec.decode(&models[0]))
            .collect::<Result<Vec<_>, _>>()?;
        let basis = (0..k)
            .flat_map(|j| std::iter::repeat_n(1 + band(j), dim))
            .map(|c| basis_dec.decode(&models[c]))
            .collect::<Result<Vec<_>, _>>()?;
        // in coding order: an activity context reads the values decoded before it
        let mut coefficients = Vec::with_capacity(samples * k);
        for v in 0..samples {
            for j in 0..k {
                let c = parts.coefficient_context(activity, &coefficients, v, j);
                coefficients.push(coefficient_dec.decode(&models[c])?);
            }
        }
        parts.mean = mean;
        parts.basis = basis;
        parts.coefficients = coefficients;
        Ok(parts)
    }
}

/// A decoded matrix code, ready to synthesise rows.
///
/// Every element is `(Σ_j b_j[r] · a_{j,s}) + m[r]`, summed in increasing j from 0.0, in f64:
/// the encoder's closed loop and every decoder get the same bits whatever the row order or
/// blocking they ask for.
#[derive(Debug, Clone)]
pub struct PcaSynthesis {
    dim: usize,
    samples: usize,
    k: usize,
    /// Row-major `dim × k`: b_j[r] at r·k + j.
    basis: Vec<f64>,
    /// Column j of the coefficients contiguous (`k × samples`): a_{j,s} · q/‖b_j‖ at
    /// j·samples + s (0 for a zero column), so that a row is k vectorisable scaled additions.
    coefficients: Vec<f64>,
    /// m[r] · q/√samples.
    mean: Vec<f64>,
}

/// Samples per block of [`PcaSynthesis::rows_into`]: a block of up to [`MAX_ROWS`] output rows
/// stays in L1 while the coefficients stream past it.
const BLOCK: usize = 256;
/// Rows [`PcaSynthesis::rows_into`] synthesises in one sweep of the coefficients.
const MAX_ROWS: usize = 12;

impl PcaSynthesis {
    pub fn new(p: &PcaParts) -> PcaSynthesis {
        let (dim, k, samples) = (p.dim, p.k, p.samples);
        let q = p.q as f64;
        let norms: Vec<f64> = (0..k)
            .map(|j| {
                p.basis[j * dim..(j + 1) * dim]
                    .iter()
                    .map(|&b| (b as f64) * (b as f64))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let mut basis = vec![0.0; dim * k];
        for j in 0..k {
            for r in 0..dim {
                basis[r * k + j] = p.basis[j * dim + r] as f64;
            }
        }
        let mut coefficients = vec![0.0; samples * k];
        for (j, &norm) in norms.iter().enumerate() {
            if norm == 0.0 {
                continue;
            }
            for s in 0..samples {
                coefficients[j * samples + s] = p.coefficients[s * k + j] as f64 * q / norm;
            }
        }
        let ms = mean_step(q, p.samples);
        PcaSynthesis {
            dim,
            samples,
            k,
            basis,
            coefficients,
            mean: p.mean.iter().map(|&m| m as f64 * ms).collect(),
        }
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Row `r` of the decoded matrix into `out` (length samples).
    pub fn row_into(&self, r: usize, out: &mut [f64]) {
        self.rows_into(&[r], out);
    }

    /// Rows `rows` (each < dim) of the decoded matrix into `out`, row after row (length
    /// rows.len() · samples): one sweep of the coefficients per [`MAX_ROWS`] rows.
    pub fn rows_into(&self, rows: &[usize], out: &mut [f64]) {
        assert_eq!(
            out.len(),
            rows.len() * self.samples,
            "rows_into: output length"
        );
        // compiled for the widest vector unit the CPU has (AVX2: 4 lanes where the baseline
        // has 2); the same multiplications and additions in the same order (Rust never fuses
        // them), so the same bits on every machine
        pulp::Arch::new().dispatch(|| self.sweep(rows, out));
    }

    #[inline(always)]
    fn sweep(&self, rows: &[usize], out: &mut [f64]) {
        let n = self.samples;
        for (group, out) in rows.chunks(MAX_ROWS).zip(out.chunks_mut(MAX_ROWS * n)) {
            out.fill(0.0);
            for start in (0..n).step_by(BLOCK) {
                let end = (start + BLOCK).min(n);
                for j in 0..self.k {
                    let a = &self.coefficients[j * n + start..j * n + end];
                    for (i, &r) in group.iter().enumerate() {
                        let b = self.basis[r * self.k + j];
                        let o = &mut out[i * n + start..i * n + end];
                        for (o, &a) in o.iter_mut().zip(a) {
                            *o += b * a;
                        }
                    }
                }
            }
            for (i, &r) in group.iter().enumerate() {
                let m = self.mean[r];
                out[i * n..(i + 1) * n].iter_mut().for_each(|o| *o += m);
            }
        }
    }
}

/// Each vertex's lower neighbours on a mesh, for the layer's coefficient prediction: for every
/// corner of a triangle that is v, each of the triangle's corners u < v (a vertex sharing two
/// triangles with v is listed twice; schema/README.md "Trajectory residual layer").
#[derive(Debug, Clone)]
pub struct LowerNeighbours {
    start: Vec<usize>,
    list: Vec<u32>,
}

impl LowerNeighbours {
    /// `triangles` must index below `vertex_count` (a [`crate::mesh::Topology`]'s do).
    pub fn new(vertex_count: usize, triangles: &[[u32; 3]]) -> LowerNeighbours {
        let mut start = vec![0usize; vertex_count + 1];
        let mut list = Vec::new();
        // two passes over the (v, u < v) pairs: count per v, then place
        for pass in 0..2 {
            for t in triangles {
                for &v in t {
                    for &u in t {
                        if u < v {
                            let v = v as usize;
                            if pass == 0 {
                                start[v + 1] += 1;
                            } else {
                                list[start[v]] = u;
                                start[v] += 1;
                            }
                        }
                    }
                }
            }
            if pass == 0 {
                for v in 0..vertex_count {
                    start[v + 1] += start[v];
                }
                list = vec![0u32; start[vertex_count]];
            }
        }
        // placing advanced each start[v] to where v + 1 starts
        start.rotate_right(1);
        start[0] = 0;
        LowerNeighbours { start, list }
    }

    /// Vertices the lists are for.
    pub fn vertex_count(&self) -> usize {
        self.start.len() - 1
    }

    /// Activity class of coefficient j of vertex v (flags bit 5): with c lower neighbours and
    /// s = Σ |d_{u,j}| over them of the coded values `d` (k per vertex), 0 when c = 0 or
    /// s = 0, 1 when s ≤ c, 2 when s ≤ 2c, else 3. Where the residual is large the
    /// neighbours' is too, so one table per class fits the magnitudes better.
    pub fn activity_class(&self, d: &[i32], k: usize, v: usize, j: usize) -> usize {
        let us = &self.list[self.start[v]..self.start[v + 1]];
        let c = us.len() as u64;
        let s: u64 = us
            .iter()
            .map(|&u| d[u as usize * k + j].unsigned_abs() as u64)
            .sum();
        match s {
            0 => 0,
            s if s <= c => 1,
            s if s <= 2 * c => 2,
            _ => 3,
        }
    }

    /// The prediction of coefficient j of vertex v from `a` (per vertex its k values): the
    /// mean of the lower neighbours' coefficient j rounded half up, ⌊(2Σ + c) / 2c⌋ for c
    /// neighbours (0 without any).
    fn predict(&self, a: &[i32], k: usize, v: usize, j: usize) -> i32 {
        let us = &self.list[self.start[v]..self.start[v + 1]];
        if us.is_empty() {
            return 0;
        }
        let c = us.len() as i64;
        let s: i64 = us.iter().map(|&u| a[u as usize * k + j] as i64).sum();
        (2 * s + c).div_euclid(2 * c) as i32
    }

    /// Replace per-vertex coefficients `a` (k per vertex) by their residuals against
    /// [`Self::predict`]ion from the lower neighbours (`undo` false: the encoder, vertices in
    /// descending order so each prediction still sees the values), or back (`undo` true: the
    /// decoder, ascending, so the neighbours are restored first). Wrapping i32 arithmetic.
    pub fn apply(&self, a: &mut [i32], k: usize, undo: bool) {
        let n = self.start.len() - 1;
        for i in 0..n {
            let v = if undo { i } else { n - 1 - i };
            for j in 0..k {
                let p = self.predict(a, k, v, j);
                let x = &mut a[v * k + j];
                *x = if undo {
                    x.wrapping_add(p)
                } else {
                    x.wrapping_sub(p)
                };
            }
        }
    }
}

/// Basis columns coded as temporal differences (flags bit 5): each column of a layer holds
/// three blocks (x, y, z) of `block` = F − 1 frames, and within a block every value after the
/// first is coded as its difference to the one before (the error trajectories drift, so
/// neighbouring frames' values are alike). `undo` false: the encoder's forward transform
/// (descending, so each difference still sees the original); true: the decoder's running sum.
/// Wrapping i32 arithmetic; a trailing partial block is transformed the same way.
pub fn temporal_differences(basis: &mut [i32], block: usize, undo: bool) {
    if block == 0 {
        return;
    }
    for b in basis.chunks_mut(block) {
        if undo {
            for f in 1..b.len() {
                b[f] = b[f].wrapping_add(b[f - 1]);
            }
        } else {
            for f in (1..b.len()).rev() {
                b[f] = b[f].wrapping_sub(b[f - 1]);
            }
        }
    }
}

/// How a stream's trajectory layer is coded beyond the plain matrix stream (flags bits 4, 5).
#[derive(Debug, Clone, Copy)]
pub enum LayerCoding<'a> {
    /// Neither bit.
    Plain,
    /// Bit 4: the coefficients are residuals against these lower neighbours.
    Predicted(&'a LowerNeighbours),
    /// Bits 4 and 5: as [`Self::Predicted`], and the basis columns as
    /// [`temporal_differences`] and the coefficients' contexts by their lower neighbours'
    /// activity ([`LowerNeighbours::activity_class`]).
    Contexts(&'a LowerNeighbours),
}

impl<'a> LayerCoding<'a> {
    /// The lists of bit 4, if set.
    pub fn neighbours(self) -> Option<&'a LowerNeighbours> {
        match self {
            LayerCoding::Plain => None,
            LayerCoding::Predicted(nb) | LayerCoding::Contexts(nb) => Some(nb),
        }
    }
}

/// Step of the mean entries: each is added to every sample, so its error weighs `samples`
/// times; q/√samples gives it the same error share as one coefficient.
pub fn mean_step(q: f64, samples: usize) -> f64 {
    q / (samples as f64).sqrt()
}

/// The trajectory residual layer of one stream.
#[derive(Debug, Clone)]
pub struct TrajectoryResidual {
    synthesis: PcaSynthesis,
    /// Frames after frame 0 (F − 1).
    coded_frames: usize,
}

impl TrajectoryResidual {
    /// Parse the layer of a stream with `vertex_count` vertices and `frame_count` frames
    /// (frame 0 included); the matrix must be 3(F − 1) × n.
    /// `coding`: what the stream's flags say beyond the plain matrix code (bits 4 and 5),
    /// with the [`LowerNeighbours`] of its base mesh.
    pub fn parse(
        bytes: &[u8],
        vertex_count: usize,
        frame_count: usize,
        coding: LayerCoding<'_>,
    ) -> Result<TrajectoryResidual, DecodeError> {
        let cf = frame_count.saturating_sub(1);
        // the sizes first: a layer for another clip is refused before its symbols are decoded
        let mut r = Reader::new(bytes);
        let (dim, samples) = (r.u32("PCA dim")? as usize, r.u32("PCA samples")? as usize);
        if dim != 3 * cf || samples != vertex_count {
            return Err(DecodeError::BadValue {
                what: "trajectory residual size",
                detail: format!(
                    "{dim} × {samples} matrix for {cf} coded frames of {vertex_count} vertices (needs {} × {vertex_count})",
                    3 * cf
                ),
            });
        }
        let activity = match coding {
            LayerCoding::Contexts(nb) => Some(nb),
            _ => None,
        };
        let mut parts = PcaParts::read_coded(bytes, activity)?;
        if activity.is_some() {
            temporal_differences(&mut parts.basis, cf, true);
        }
        if let Some(nb) = coding.neighbours() {
            nb.apply(&mut parts.coefficients, parts.k, true);
        }
        if parts.dim != 3 * cf || parts.samples != vertex_count {
            return Err(DecodeError::BadValue {
                what: "trajectory residual size",
                detail: format!(
                    "{} × {} matrix for {cf} coded frames of {vertex_count} vertices (needs {} × {vertex_count})",
                    parts.dim,
                    parts.samples,
                    3 * cf
                ),
            });
        }
        Ok(TrajectoryResidual {
            synthesis: PcaSynthesis::new(&parts),
            coded_frames: cf,
        })
    }

    /// Add the layer to frame `frame` (1 ≤ frame < F) in place: each coordinate becomes
    /// f32(f64(coordinate) + residual). `scratch` is reused between calls.
    pub fn apply(
        &self,
        frame: usize,
        positions: &mut [[f32; 3]],
        scratch: &mut Vec<f64>,
    ) -> Result<(), DecodeError> {
        if frame == 0 || frame > self.coded_frames || positions.len() != self.synthesis.samples {
            return Err(DecodeError::BadValue {
                what: "trajectory residual frame",
                detail: format!("frame {frame} of {} positions", positions.len()),
            });
        }
        let n = positions.len();
        scratch.resize(3 * n, 0.0);
        let rows: [usize; 3] = std::array::from_fn(|c| c * self.coded_frames + frame - 1);
        self.synthesis.rows_into(&rows, scratch);
        for c in 0..3 {
            for (p, &d) in positions.iter_mut().zip(&scratch[c * n..(c + 1) * n]) {
                p[c] = (p[c] as f64 + d) as f32;
            }
        }
        Ok(())
    }

    /// [`Self::apply`] to frames 1.. of `frames` (frame 0 untouched), four frames per sweep
    /// of the coefficients: the same bits as frame by frame.
    pub fn apply_frames(&self, frames: &mut [Vec<[f32; 3]>]) -> Result<(), DecodeError> {
        const FRAMES: usize = MAX_ROWS / 3;
        let n = self.synthesis.samples;
        let mut scratch = vec![0.0; FRAMES * 3 * n];
        // checked before any frame changes: an error leaves the frames as they were
        if frames.len() > self.coded_frames + 1 || frames.iter().any(|p| p.len() != n) {
            return Err(DecodeError::BadValue {
                what: "trajectory residual frames",
                detail: format!(
                    "{} frames for a layer of {} coded frames of {n} vertices",
                    frames.len(),
                    self.coded_frames
                ),
            });
        }
        let coded = frames.get_mut(1..).unwrap_or_default();
        for (ci, chunk) in coded.chunks_mut(FRAMES).enumerate() {
            let first = 1 + ci * FRAMES;
            let rows: Vec<usize> = (0..chunk.len())
                .flat_map(|f| (0..3).map(move |c| c * self.coded_frames + first + f - 1))
                .collect();
            let out = &mut scratch[..rows.len() * n];
            self.synthesis.rows_into(&rows, out);
            for (f, positions) in chunk.iter_mut().enumerate() {
                for c in 0..3 {
                    let d = &out[(3 * f + c) * n..(3 * f + c + 1) * n];
                    for (p, &d) in positions.iter_mut().zip(d) {
                        p[c] = (p[c] as f64 + d) as f32;
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
