//! Frame reconstruction, DESIGN.md §2 step 6: dequantized coefficients → per-vertex functions
//! g̃ = H r̃ → per-triangle functions f̃ = C g̃ → gradients J̃ = R̂ · exp(ω̃) · (I + S̃) → positions by
//! the Poisson solve, then each component moved to its transmitted centroid. The encoder's
//! closed loop calls [`Reconstructor::step`], so its restored frames are the decoder's.

use crate::basis::Basis;
use crate::mesh::Topology;
use crate::poisson::PoissonSolver;
use crate::rotation::{exp_map, exp_map_lanes};
use crate::DecodeError;
use nalgebra::{Matrix3, Vector3};

/// Number of per-triangle functions: 3 rotation-vector components, 6 stretch entries.
pub const FUNCTIONS: usize = 9;

/// Dequantization constants of a stream (all finite, steps > 0).
#[derive(Debug, Clone, PartialEq)]
pub struct Quantization {
    /// Step of each function's coefficients, in function units (radians for rotation, strain
    /// for stretch) per unit-area-normalised coefficient: r = q · step · √(total area).
    pub steps: [f32; FUNCTIONS],
    /// Quantum of component centroids, model units.
    pub translation_step: f32,
    /// Quantum of the per-frame global rotation vector, radians.
    pub rotation_step: f32,
    /// Quantum of the residual-layer vertex corrections, model units.
    pub correction_step: f32,
    /// Frames i with i % refresh_interval == 0 are coded against the base mesh M'_0 instead of
    /// the previous restored frame (0: never).
    pub refresh_interval: u32,
    /// Frequency slope of the coefficient steps in quarters: coefficient k of function t has
    /// step `steps[t] · w_k`, w_k = (1 + k/16)^(e/4) ([`frequency_weights`]); 0: every k
    /// alike. Within ±[`MAX_FREQUENCY_SLOPE`].
    pub frequency_slope: i8,
}

/// Largest |[`Quantization::frequency_slope`]|, in quarters (w_k up to (1 + k/16)²).
pub const MAX_FREQUENCY_SLOPE: i8 = 8;

/// The step factors w_k = (1 + k/16)^(e/4), k < l, of frequency slope `e` (quarters).
///
/// Square roots and products only, in a fixed order: IEEE 754 rounds both exactly, so every
/// platform (native, wasm) gets the same bits, which the closed loop relies on (a `powf` would
/// differ between libms).
pub fn frequency_weights(l: usize, e: i8) -> Vec<f64> {
    (0..l)
        .map(|k| {
            let quarter = (1.0 + k as f64 / 16.0).sqrt().sqrt();
            let mut w = 1.0;
            for _ in 0..e.unsigned_abs() {
                w *= quarter;
            }
            if e < 0 {
                1.0 / w
            } else {
                w
            }
        })
        .collect()
}

/// (steps[t] · scale) · w_k: what one quantum of coefficient k of function t is worth, in the
/// one evaluation order the decoder and the encoder's closed loop share.
fn coefficient_step(quant: &Quantization, scale: f64, weights: &[f64], t: usize, k: usize) -> f64 {
    quant.steps[t] as f64 * scale * weights[k]
}

/// The synthesis terms (k, value) of each function from `value(t, k)` (stream units), k < l:
/// only the non-zero values coarse quantization leaves become terms, rounded to f32.
fn fill_terms(
    terms: &mut [Vec<(u32, f32)>; FUNCTIONS],
    l: usize,
    value: impl Fn(usize, usize) -> f64,
) {
    for (t, terms) in terms.iter_mut().enumerate() {
        terms.clear();
        for k in 0..l {
            let v = value(t, k);
            if v != 0.0 {
                terms.push((k as u32, v as f32));
            }
        }
    }
}

/// Everything one frame transmits, as integers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FrameData {
    /// Per component rigid rotation vector (reference → frame), in units of `rotation_step`.
    pub rotations: Vec<[i32; 3]>,
    /// Per component centroid, in units of `translation_step`.
    pub centroids: Vec<[i32; 3]>,
    /// Coefficients, function-major: `coeffs[t * l + k]` is r_{k,t}.
    pub coeffs: Vec<i32>,
    /// Residual layer: (vertex, displacement in units of `correction_step`), vertices strictly
    /// ascending; added to the solved positions so no vertex strays past the encoder's bound.
    pub corrections: Vec<(u32, [i32; 3])>,
}

/// g_t = Σ_k r_{k,t} H_k in f32, in row blocks. Per block (its slice of the basis, ≤ l × 1 KiB,
/// stays in L2 while the nine functions use it) each output element is loaded once per group
/// of eight terms and kept in a register while they are added, so loads and stores do not
/// bound the loop. Every g_t[r] sums its terms in ascending k with separate f32 multiplies
/// and adds (no FMA, no reassociation): each SIMD lane runs the same scalar sequence, so the
/// result is the same bits whatever width pulp dispatches to (AVX2, SSE, wasm SIMD128 or
/// scalar). f32 is ample: a rotation-vector error of 1e-6 rad is far below the quantization
/// step, and the encoder's closed loop sees these very values.
struct Synthesis<'a> {
    /// Output, column-major n × 9.
    g: &'a mut [f32],
    n: usize,
    /// The basis rounded to f32 in row blocks ([`basis_f32_blocked`]).
    h: &'a [f32],
    l: usize,
    /// Non-zero terms (k, r_{k,t}) of each function t, k ascending.
    terms: &'a [Vec<(u32, f32)>; FUNCTIONS],
}

/// The basis rounded to f32 in row blocks of [`SYNTHESIS_BLOCK`]: block b holds, for
/// k = 0..l, rows b·BLOCK.. of basis vector k (the last block zero-padded), so a block's
/// slices are one contiguous run that the prefetcher streams (column-major, each slice would
/// be n · 4 bytes from the last).
fn basis_f32_blocked(h: faer::MatRef<'_, f64>, n: usize) -> Vec<f32> {
    let l = h.ncols();
    let blocks = n.div_ceil(SYNTHESIS_BLOCK);
    let mut out = vec![0.0f32; blocks * l * SYNTHESIS_BLOCK];
    for b in 0..blocks {
        for k in 0..l {
            let rows = n.saturating_sub(b * SYNTHESIS_BLOCK).min(SYNTHESIS_BLOCK);
            let dst = &mut out[(b * l + k) * SYNTHESIS_BLOCK..][..rows];
            for (i, d) in dst.iter_mut().enumerate() {
                *d = h[(b * SYNTHESIS_BLOCK + i, k)] as f32;
            }
        }
    }
    out
}

/// Rows per synthesis block.
const SYNTHESIS_BLOCK: usize = 256;
/// Terms added per pass over a block.
const SYNTHESIS_GROUP: usize = 8;

impl pulp::WithSimd for Synthesis<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.n;
        self.g.fill(0.0);
        let mut r0 = 0;
        while r0 < n {
            let r1 = (r0 + SYNTHESIS_BLOCK).min(n);
            let (block, len) = (r0 / SYNTHESIS_BLOCK, r1 - r0);
            let slice = |k: u32| &self.h[(block * self.l + k as usize) * SYNTHESIS_BLOCK..][..len];
            for (t, terms) in self.terms.iter().enumerate() {
                let g = &mut self.g[t * n + r0..t * n + r1];
                let mut groups = terms.chunks_exact(SYNTHESIS_GROUP);
                for grp in &mut groups {
                    let h: [&[f32]; SYNTHESIS_GROUP] = std::array::from_fn(|j| slice(grp[j].0));
                    let c: [f32; SYNTHESIS_GROUP] = std::array::from_fn(|j| grp[j].1);
                    for i in 0..len {
                        let mut a = g[i];
                        for j in 0..SYNTHESIS_GROUP {
                            a += h[j][i] * c[j];
                        }
                        g[i] = a;
                    }
                }
                for &(k, c) in groups.remainder() {
                    for (gr, hr) in g.iter_mut().zip(slice(k)) {
                        *gr += *hr * c;
                    }
                }
            }
            r0 = r1;
        }
    }
}

/// Per triangle J = R_c · U (I + S): U = exp of the mean of its corners' rotation vectors, S the
/// mean of their stretches, R_c its component's rigid rotation. Triangles go in batches of
/// [`TRIANGLE_LANES`] written over lanes (pulp compiles them for the machine's SIMD width);
/// each lane runs the one-triangle sequence of plain multiplies and adds, so the bits do not
/// depend on the width, the batch or the platform.
struct TriangleGradients<'a> {
    /// Per compact vertex its nine functions (row-major copy of g).
    rows: &'a [[f64; FUNCTIONS]],
    corners: &'a [[u32; 3]],
    component: &'a [u32],
    rigid: &'a [Matrix3<f64>],
    out: &'a mut [Matrix3<f64>],
}

/// Triangles per batch of [`TriangleGradients`].
const TRIANGLE_LANES: usize = 4;

impl pulp::WithSimd for TriangleGradients<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        const L: usize = TRIANGLE_LANES;
        let m = self.corners.len();
        let mut start = 0;
        while start < m {
            // a short last batch repeats its last triangle in the spare lanes
            let tri = |l: usize| (start + l).min(m - 1);
            let mut f = [[0.0; L]; FUNCTIONS];
            for l in 0..L {
                let c = self.corners[tri(l)];
                let (a, b, d) = (
                    &self.rows[c[0] as usize],
                    &self.rows[c[1] as usize],
                    &self.rows[c[2] as usize],
                );
                for x in 0..FUNCTIONS {
                    f[x][l] = (a[x] + b[x] + d[x]) * (1.0 / 3.0);
                }
            }
            let u = exp_map_lanes(&[f[0], f[1], f[2]]);
            // U (I + S) = U + U S, S = [[xx xy xz] [xy yy yz] [xz yz zz]]
            let s = [[3, 6, 7], [6, 4, 8], [7, 8, 5]];
            let mut up = [[0.0; L]; 9];
            for l in 0..L {
                for i in 0..3 {
                    for j in 0..3 {
                        up[3 * i + j][l] = u[3 * i + j][l]
                            + (u[3 * i][l] * f[s[0][j]][l]
                                + u[3 * i + 1][l] * f[s[1][j]][l]
                                + u[3 * i + 2][l] * f[s[2][j]][l]);
                    }
                }
            }
            for l in 0..L.min(m - start) {
                let r = &self.rigid[self.component[start + l] as usize];
                self.out[start + l] = Matrix3::from_fn(|i, j| {
                    r[(i, 0)] * up[j][l] + r[(i, 1)] * up[3 + j][l] + r[(i, 2)] * up[6 + j][l]
                });
            }
            start += L;
        }
    }
}

/// The decoder state: base mesh, basis, factored Poisson system and the last restored frame.
pub struct Reconstructor {
    pub topology: Topology,
    pub basis: Basis,
    pub quant: Quantization,
    poisson: PoissonSolver,
    base: Vec<[f64; 3]>,
    prev: Vec<[f64; 3]>,
    scale: f64,
    /// [`frequency_weights`] of the stream's slope.
    weights: Vec<f64>,
    next_frame: usize,
    // scratch
    /// g, column-major n_ref × 9 (f32, see [`Synthesis`]).
    vertex_functions: Vec<f32>,
    vertex_rows: Vec<[f64; FUNCTIONS]>,
    terms: [Vec<(u32, f32)>; FUNCTIONS],
    /// The basis in f32, row-block-major ([`basis_f32_blocked`]).
    basis_f32: Vec<f32>,
    gradients: Vec<Matrix3<f64>>,
    /// Per triangle: its corners' rows in the compact (referenced-vertex) numbering, and its
    /// component.
    corner_rows: Vec<[u32; 3]>,
    triangle_component: Vec<u32>,
    solved: Vec<[f64; 3]>,
}

impl Reconstructor {
    /// `base` is M'_0 exactly as the file stores it (f32 widened to f64).
    pub fn new(
        topology: Topology,
        base: Vec<[f64; 3]>,
        basis: Basis,
        quant: Quantization,
    ) -> Result<Reconstructor, DecodeError> {
        if basis.vectors.nrows() != topology.referenced.len() {
            return Err(DecodeError::BadCount {
                what: "basis rows",
                value: basis.vectors.nrows() as u64,
                limit: topology.referenced.len() as u64,
            });
        }
        let poisson = PoissonSolver::new(&topology, &base)?;
        let area: f64 = basis.mass.iter().sum();
        let scale = area.sqrt();
        if !(scale.is_finite() && scale > 0.0) {
            return Err(DecodeError::BadMesh("base mesh has no area".into()));
        }
        if quant.frequency_slope.unsigned_abs() > MAX_FREQUENCY_SLOPE as u8 {
            return Err(DecodeError::BadValue {
                what: "frequency slope",
                detail: format!(
                    "{} quarters (at most ±{MAX_FREQUENCY_SLOPE})",
                    quant.frequency_slope
                ),
            });
        }
        let nref = topology.referenced.len();
        let m = topology.triangles.len();
        Ok(Reconstructor {
            poisson,
            prev: base.clone(),
            base,
            scale,
            weights: frequency_weights(basis.len(), quant.frequency_slope),
            next_frame: 1,
            vertex_functions: vec![0.0; nref * FUNCTIONS],
            vertex_rows: Vec::new(),
            terms: Default::default(),
            basis_f32: basis_f32_blocked(basis.vectors.as_ref(), nref),
            gradients: vec![Matrix3::identity(); m],
            corner_rows: topology.compact_triangles(),
            triangle_component: topology
                .triangles
                .iter()
                .map(|t| topology.component[t[0] as usize])
                .collect(),
            solved: Vec::new(),
            topology,
            basis,
            quant,
        })
    }

    /// Index of the frame the next [`step`](Self::step) restores.
    pub fn next_frame(&self) -> usize {
        self.next_frame
    }

    /// Whether frame `i` is coded against the base mesh.
    pub fn is_refresh(&self, i: usize) -> bool {
        let k = self.quant.refresh_interval as usize;
        k > 0 && i.is_multiple_of(k)
    }

    /// The frame that frame `next_frame()` is coded against: M'_0 or M'_{i−1}.
    pub fn reference(&self) -> &[[f64; 3]] {
        if self.is_refresh(self.next_frame) {
            &self.base
        } else {
            &self.prev
        }
    }

    pub fn base(&self) -> &[[f64; 3]] {
        &self.base
    }

    /// Last restored frame (M'_0 before the first step).
    pub fn current(&self) -> &[[f64; 3]] {
        &self.prev
    }

    /// Unit-area normalisation of coefficients: r = q · step · scale.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// What one quantum of coefficient k of function t is worth: r = q · this
    /// (`steps[t] · scale · w_k`); the encoder quantizes with the same value.
    pub fn coefficient_step(&self, t: usize, k: usize) -> f64 {
        coefficient_step(&self.quant, self.scale, &self.weights, t, k)
    }

    /// Back to frame 1 (restart, looping).
    pub fn rewind(&mut self) {
        self.prev.clone_from(&self.base);
        self.next_frame = 1;
    }

    /// Jump to refresh frame `i` (its reference is M'_0): the next step restores frame i.
    pub fn seek_refresh(&mut self, i: usize) -> Result<(), DecodeError> {
        if !self.is_refresh(i) {
            return Err(DecodeError::BadValue {
                what: "seek target",
                detail: format!("frame {i} is not a refresh frame"),
            });
        }
        self.next_frame = i;
        Ok(())
    }

    /// Per-vertex functions g_t = Σ_k r_{k,t} H_k of `frame`: column-major n_ref × 9, column t
    /// is function t in stream units (radians for t < 3, strain for the stretch entries).
    pub fn synthesize(&mut self, frame: &FrameData) -> Result<&[f32], DecodeError> {
        let l = self.basis.len();
        if frame.coeffs.len() != l * FUNCTIONS {
            return Err(DecodeError::BadCount {
                what: "coefficients in frame",
                value: frame.coeffs.len() as u64,
                limit: (l * FUNCTIONS) as u64,
            });
        }
        let (quant, scale, weights) = (&self.quant, self.scale, &self.weights);
        let coeffs = &frame.coeffs;
        fill_terms(&mut self.terms, l, |t, k| match coeffs[t * l + k] {
            0 => 0.0,
            q => q as f64 * coefficient_step(quant, scale, weights, t, k),
        });
        self.run_synthesis();
        Ok(&self.vertex_functions)
    }

    fn run_synthesis(&mut self) {
        pulp::Arch::new().dispatch(Synthesis {
            g: &mut self.vertex_functions,
            n: self.topology.referenced.len(),
            h: &self.basis_f32,
            l: self.basis.len(),
            terms: &self.terms,
        });
    }

    /// Per-triangle gradients of `frame` (synthesis only, no solve).
    pub fn synthesize_gradients(
        &mut self,
        frame: &FrameData,
    ) -> Result<&[Matrix3<f64>], DecodeError> {
        self.synthesize(frame)?;
        self.triangle_gradients(&frame.rotations);
        Ok(&self.gradients)
    }

    /// J̃ of every triangle from the synthesized vertex functions and the components' rigid
    /// rotations (in quanta of `rotation_step`).
    fn triangle_gradients(&mut self, rotations: &[[i32; 3]]) {
        let rs = self.quant.rotation_step as f64;
        let rigid: Vec<Matrix3<f64>> = rotations
            .iter()
            .map(|r| {
                exp_map(Vector3::new(
                    r[0] as f64 * rs,
                    r[1] as f64 * rs,
                    r[2] as f64 * rs,
                ))
            })
            .collect();
        // row-major copy so each corner's nine values are one cache line apart at most
        let n = self.topology.referenced.len();
        self.vertex_rows.resize(n, [0.0; FUNCTIONS]);
        for x in 0..FUNCTIONS {
            for (row, v) in self
                .vertex_rows
                .iter_mut()
                .zip(&self.vertex_functions[x * n..(x + 1) * n])
            {
                row[x] = *v as f64;
            }
        }
        pulp::Arch::new().dispatch(TriangleGradients {
            rows: &self.vertex_rows,
            corners: &self.corner_rows,
            component: &self.triangle_component,
            rigid: &rigid,
            out: &mut self.gradients,
        });
    }

    /// Poisson solve of the current gradients against the next frame's reference, into
    /// `solved` (anchors at their reference positions, no centroid shift).
    fn solve_gradients(&mut self) {
        let reference: &[[f64; 3]] = if self.is_refresh(self.next_frame) {
            &self.base
        } else {
            &self.prev
        };
        self.poisson
            .solve(&self.topology, reference, &self.gradients, &mut self.solved);
    }

    /// Restore the next frame from its transmitted data; returns its positions.
    pub fn step(&mut self, frame: &FrameData) -> Result<&[[f64; 3]], DecodeError> {
        if frame.centroids.len() != self.topology.component_count
            || frame.rotations.len() != self.topology.component_count
        {
            return Err(DecodeError::BadCount {
                what: "centroids or rotations in frame",
                value: frame.centroids.len().min(frame.rotations.len()) as u64,
                limit: self.topology.component_count as u64,
            });
        }
        self.synthesize_gradients(frame)?;
        self.solve_gradients();
        let have = self.topology.centroids(&self.solved);
        let ts = self.quant.translation_step as f64;
        let shift: Vec<[f64; 3]> = have
            .iter()
            .zip(&frame.centroids)
            .map(|(h, q)| {
                [
                    q[0] as f64 * ts - h[0],
                    q[1] as f64 * ts - h[1],
                    q[2] as f64 * ts - h[2],
                ]
            })
            .collect();
        for (v, p) in self.solved.iter_mut().enumerate() {
            let s = shift[self.topology.component[v] as usize];
            for d in 0..3 {
                p[d] += s[d];
            }
        }
        if self.solved.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(DecodeError::Numerical(format!(
                "frame {} reconstructed to a non-finite position",
                self.next_frame
            )));
        }
        std::mem::swap(&mut self.prev, &mut self.solved);
        self.next_frame += 1;
        self.apply_corrections(&frame.corrections)?;
        Ok(&self.prev)
    }

    /// Add residual-layer corrections to the last restored frame. [`step`](Self::step) calls
    /// this with the frame's own corrections; the encoder calls it after choosing them.
    pub fn apply_corrections(
        &mut self,
        corrections: &[(u32, [i32; 3])],
    ) -> Result<(), DecodeError> {
        let cs = self.quant.correction_step as f64;
        let mut last: Option<u32> = None;
        for &(v, d) in corrections {
            if v as usize >= self.prev.len() || last.is_some_and(|l| v <= l) {
                return Err(DecodeError::BadValue {
                    what: "correction vertex",
                    detail: format!(
                        "vertex {v} out of order or range in frame {}",
                        self.next_frame - 1
                    ),
                });
            }
            last = Some(v);
            for c in 0..3 {
                self.prev[v as usize][c] += d[c] as f64 * cs;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frequency_weights_are_quarter_powers_of_one_plus_k_over_16() {
        assert!(frequency_weights(50, 0).iter().all(|&w| w == 1.0));
        for e in [-8i8, -4, -1, 1, 3, 4, 8] {
            let w = frequency_weights(200, e);
            assert_eq!(w[0], 1.0, "k = 0 keeps the group's step");
            for (k, &wk) in w.iter().enumerate() {
                let want = (1.0 + k as f64 / 16.0).powf(e as f64 / 4.0);
                assert!(
                    (wk - want).abs() <= 1e-14 * want,
                    "e {e} k {k}: {wk} vs {want}"
                );
            }
        }
        // a negative slope is the reciprocal of the positive one, bit for bit
        let (up, down) = (frequency_weights(64, 5), frequency_weights(64, -5));
        assert!(up.iter().zip(&down).all(|(u, d)| *d == 1.0 / *u));
    }
}
