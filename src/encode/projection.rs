//! Per-triangle functions → spectral coefficients (DESIGN.md §2 steps 3–4), three ways:
//!
//! - `Seed`: the slides' g = (CᵀC)⁻¹Cᵀ f, then r = Hᵀ M g. Kept for comparison: CᵀC is nearly
//!   singular for oscillating vertex patterns, so g gets a high-frequency tail the truncated
//!   basis leaks (DESIGN.md §3).
//! - `Average`: area-weighted face→vertex averaging, then r = Hᵀ M g.
//! - `Lsq`: the direct weighted least-squares fit r = argmin ‖C H r − f‖²_W, W = area × quality of
//!   the base mesh, a fixed l × l system G = (CH)ᵀ W (CH) factored once: a true projection onto
//!   what the decoder can synthesise.

use faer::linalg::matmul::matmul;
use faer::linalg::solvers::Solve;
use faer::sparse::Triplet;
use faer::{Accum, Mat, Par, Side};
use nalgebra::Vector3;
use sac_decoder::cholesky::SparseCholesky;

use super::gradient::quality;
use super::{EncodeError, FUNCTIONS};

/// The basis rounded to f32 in row blocks of [`BLOCK`]: block b holds, for k = 0..l, rows
/// b·BLOCK.. of basis vector k (the last block zero-padded), so [`TransposeProduct`] reads it
/// front to back as one stream, which the hardware prefetcher keeps up with (column by
/// column, every block would jump n · 4 bytes per vector and wait on memory).
fn basis_f32_blocked(h: faer::MatRef<'_, f64>) -> Vec<f32> {
    let (n, l) = (h.nrows(), h.ncols());
    let blocks = n.div_ceil(BLOCK);
    let mut out = vec![0.0f32; blocks * l * BLOCK];
    for b in 0..blocks {
        for k in 0..l {
            let dst = &mut out[(b * l + k) * BLOCK..][..BLOCK];
            for (i, d) in dst.iter_mut().enumerate().take(n.saturating_sub(b * BLOCK)) {
                *d = h[(b * BLOCK + i, k)] as f32;
            }
        }
    }
    out
}

/// How per-triangle functions become per-vertex coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VertexConversion {
    Seed,
    Average,
    Lsq,
}

enum Method {
    Seed(Box<SparseCholesky>),
    Average,
    Lsq(faer::linalg::solvers::Llt<f64>),
}

/// Precomputed projector for one base mesh and basis.
pub struct Projector {
    method: Method,
    /// Triangles in compact (basis row) indices.
    triangles: Vec<[u32; 3]>,
    /// Per triangle weight (lsq: area × quality; average: area).
    weights: Vec<f64>,
    /// weights / 3 (C averages a triangle's three corners).
    third_weights: Vec<f64>,
    mass: Vec<f64>,
    scratch_v: Mat<f64>,
    /// The basis rounded to f32 in row blocks ([`basis_f32_blocked`]): r = Hᵀ v reads all of
    /// it every frame and is bound by those bytes (a relative coefficient error near 1e-7 is
    /// far below any quantization step, and the closed loop absorbs it).
    h32: Vec<f32>,
    /// Basis vectors l.
    l: usize,
}

/// r = Hᵀ v (l × 9, column-major into `out`) for the f32 basis `h` (n × l) and v (n × 9), in row
/// blocks: the block of v, rounded to f32, sits in one contiguous L1-resident array while every
/// basis vector's slice is dotted with its nine columns, so the basis streams from memory once.
/// The nine dot products run together (nine independent add chains hide the add latency) over
/// eight f32 lanes; per block the lanes are summed in a fixed order into f64, so the result does
/// not depend on the machine's SIMD width. The f32 rounding (relative ~1e-6 per block sum) is far
/// below any quantization step, and the closed loop absorbs it.
struct TransposeProduct<'a> {
    /// [`basis_f32_blocked`]'s layout.
    h: &'a [f32],
    l: usize,
    v: [&'a [f64]; FUNCTIONS],
    out: &'a mut [f64],
}

const LANES: usize = 8;
const BLOCK: usize = 512;
const CHUNKS: usize = BLOCK / LANES;

impl pulp::WithSimd for TransposeProduct<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.v[0].len();
        let l = self.l;
        self.out.fill(0.0);
        let mut r0 = 0;
        let mut block = 0;
        while r0 < n {
            let r1 = (r0 + BLOCK).min(n);
            // rows past n stay zero in both factors
            let mut vb = [[[0.0f32; LANES]; CHUNKS]; FUNCTIONS];
            for (t, vt) in self.v.iter().enumerate() {
                for (i, x) in vt[r0..r1].iter().enumerate() {
                    vb[t][i / LANES][i % LANES] = *x as f32;
                }
            }
            let chunks = (r1 - r0).div_ceil(LANES);
            for k in 0..l {
                let (hc, _) = self.h[(block * l + k) * BLOCK..][..BLOCK].as_chunks::<LANES>();
                let mut acc = [[0.0f32; LANES]; FUNCTIONS];
                for (c, h8) in hc[..chunks].iter().enumerate() {
                    for t in 0..FUNCTIONS {
                        let v8 = &vb[t][c];
                        for j in 0..LANES {
                            acc[t][j] = h8[j].mul_add(v8[j], acc[t][j]);
                        }
                    }
                }
                for (t, a) in acc.iter().enumerate() {
                    let s = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
                    self.out[t * l + k] += s as f64;
                }
            }
            r0 = r1;
            block += 1;
        }
    }
}

impl Projector {
    /// `positions` and `triangles` are the compact (referenced-vertex) base mesh; `h` its basis.
    pub fn new(
        conversion: VertexConversion,
        positions: &[[f64; 3]],
        triangles: &[[u32; 3]],
        h: faer::MatRef<'_, f64>,
        mass: &[f64],
    ) -> Result<Projector, EncodeError> {
        let n = positions.len();
        let pts = |t: &[u32; 3]| t.map(|v| Vector3::from(positions[v as usize]));
        let areas: Vec<f64> = triangles
            .iter()
            .map(|t| {
                let p = pts(t);
                0.5 * (p[1] - p[0]).cross(&(p[2] - p[0])).norm()
            })
            .collect();
        let mean_area = areas.iter().sum::<f64>() / areas.len().max(1) as f64;
        let method = match conversion {
            VertexConversion::Average => Method::Average,
            VertexConversion::Seed => {
                let mut trip = Vec::new();
                for t in triangles {
                    for &a in t {
                        for &b in t {
                            if a >= b {
                                trip.push(Triplet::new(a as usize, b as usize, 1.0 / 9.0));
                            }
                        }
                    }
                }
                // a tiny ridge keeps CᵀC factorable where it is singular (more vertices than
                // triangles locally); it does not remove the near-singular modes the seed has
                for v in 0..n {
                    trip.push(Triplet::new(v, v, 1e-12));
                }
                Method::Seed(Box::new(
                    SparseCholesky::from_lower_triplets(n, &trip)
                        .map_err(|e| EncodeError::Projection(format!("CᵀC: {e}")))?,
                ))
            }
            VertexConversion::Lsq => {
                let w: Vec<f64> = triangles
                    .iter()
                    .zip(&areas)
                    .map(|(t, a)| (a * quality(&pts(t))).max(1e-6 * mean_area))
                    .collect();
                let l = h.ncols();
                // B = C H (m × l); G = Bᵀ W B
                let m = triangles.len();
                let mut bw = Mat::<f64>::zeros(m, l);
                let mut b = Mat::<f64>::zeros(m, l);
                for (j, t) in triangles.iter().enumerate() {
                    for k in 0..l {
                        let x =
                            (h[(t[0] as usize, k)] + h[(t[1] as usize, k)] + h[(t[2] as usize, k)])
                                / 3.0;
                        b[(j, k)] = x;
                        bw[(j, k)] = x * w[j];
                    }
                }
                let mut g = Mat::<f64>::zeros(l, l);
                matmul(
                    g.as_mut(),
                    Accum::Replace,
                    b.transpose(),
                    bw.as_ref(),
                    1.0,
                    Par::Seq,
                );
                let tr: f64 = (0..l).map(|k| g[(k, k)]).sum::<f64>() / l.max(1) as f64;
                for k in 0..l {
                    g[(k, k)] += 1e-12 * tr;
                }
                let llt = g.llt(Side::Lower).map_err(|e| {
                    EncodeError::Projection(format!("least-squares normal matrix: {e:?}"))
                })?;
                return Ok(Projector {
                    method: Method::Lsq(llt),
                    triangles: triangles.to_vec(),
                    third_weights: w.iter().map(|x| x / 3.0).collect(),
                    weights: w,
                    mass: mass.to_vec(),
                    scratch_v: Mat::zeros(n, super::FUNCTIONS),
                    h32: basis_f32_blocked(h),
                    l: h.ncols(),
                });
            }
        };
        Ok(Projector {
            method,
            triangles: triangles.to_vec(),
            third_weights: areas.iter().map(|x| x / 3.0).collect(),
            weights: areas,
            mass: mass.to_vec(),
            scratch_v: Mat::zeros(n, super::FUNCTIONS),
            h32: basis_f32_blocked(h),
            l: h.ncols(),
        })
    }

    /// Coefficients (l × 9) of the per-triangle functions `f` (m × 9) in the basis the
    /// projector was made with.
    pub fn project(&mut self, f: faer::MatRef<'_, f64>, out: &mut Mat<f64>) {
        let nf = f.ncols();
        let v = &mut self.scratch_v;
        v.fill(0.0);
        match &self.method {
            Method::Lsq(_) => {
                // y = Cᵀ W f, one function at a time over plain slices
                for x in 0..nf {
                    let fx = f.col(x);
                    let vx = v.col_as_slice_mut(x);
                    for ((t, w), j) in self.triangles.iter().zip(&self.third_weights).zip(0..) {
                        let y = w * fx[j];
                        for &c in t {
                            vx[c as usize] += y;
                        }
                    }
                }
            }
            Method::Average => {
                let mut wsum = vec![0.0; v.nrows()];
                for (j, t) in self.triangles.iter().enumerate() {
                    let w = self.weights[j];
                    for &c in t {
                        wsum[c as usize] += w;
                        for x in 0..nf {
                            v[(c as usize, x)] += w * f[(j, x)];
                        }
                    }
                }
                for (r, ws) in wsum.iter().enumerate() {
                    let s = if *ws > 0.0 { self.mass[r] / ws } else { 0.0 };
                    for x in 0..nf {
                        v[(r, x)] *= s;
                    }
                }
            }
            Method::Seed(llt) => {
                // Cᵀ f
                for (j, t) in self.triangles.iter().enumerate() {
                    for &c in t {
                        for x in 0..nf {
                            v[(c as usize, x)] += f[(j, x)] / 3.0;
                        }
                    }
                }
                llt.solve_in_place(v.as_mut());
                for r in 0..v.nrows() {
                    for x in 0..nf {
                        v[(r, x)] *= self.mass[r];
                    }
                }
            }
        }
        // every method ends in r = Hᵀ v; least squares then applies G⁻¹
        let l = out.nrows();
        let mut r = vec![0.0; l * super::FUNCTIONS];
        pulp::Arch::new().dispatch(TransposeProduct {
            h: &self.h32,
            l: self.l,
            v: std::array::from_fn(|t| v.col_as_slice(t)),
            out: &mut r,
        });
        for t in 0..super::FUNCTIONS {
            out.col_as_slice_mut(t)
                .copy_from_slice(&r[t * l..(t + 1) * l]);
        }
        if let Method::Lsq(llt) = &self.method {
            llt.solve_in_place(out.as_mut());
        }
    }
}
