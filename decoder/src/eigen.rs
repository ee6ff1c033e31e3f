//! Smallest eigenpairs of the generalized problem L h = λ M h (M diagonal, positive).
//!
//! Everything works in the symmetric form y = M^{1/2} h, A = M^{-1/2} L M^{-1/2}, so the
//! eigenvectors come out M-orthonormal (Hᵀ M H = YᵀY = I).
//!
//! - **Kernel.** L is singular: constants on each connected component (of the structural
//!   pattern of L, see [`crate::laplacian::components`]) are exact eigenvectors with λ = 0. They
//!   are written down exactly (`1_c / sqrt(mass of c)`, components ordered by their smallest
//!   vertex index) and deflated: every other vector is kept M-orthogonal to them.
//! - **Dense path** (n ≤ [`DENSE_LIMIT`], or when the Krylov space would not fit): a dense
//!   symmetric eigensolve of A.
//! - **Sparse path**: shift-invert. K = L − σM with a small negative σ is positive definite;
//!   it is factored once by faer's sparse Cholesky (AMD fill-reducing ordering), and the
//!   operator T = M^{1/2} K^{-1} M^{1/2} (eigenvalues θ = 1/(λ − σ), largest wanted) is fed to a
//!   **block Krylov–Schur (thick-restart block Lanczos) with full reorthogonalization**
//!   written here. Why not faer's `partial_self_adjoint_eigen`: its Lanczos reorthogonalizes
//!   one vector at a time with level-1 dot products (memory bound for 200+ vectors), uses an
//!   absolute tolerance only, and cannot deflate the known kernel; the block form does
//!   every reorthogonalization as matrix–matrix products and solves with a block of
//!   right-hand sides at once: l = 200 on the 7061-vertex dance mesh takes ≈ 1.2 s on one
//!   core (SciPy ARPACK: 13–17 s). Each new block is orthogonalized locally (previous block,
//!   or all kept Ritz vectors after a restart), then once against the whole basis, and a
//!   third time only if that pass removed more than half of its norm.
//! - The start block and any replacement vector are deterministic (splitmix64 of the index),
//!   and every faer call uses `Par::Seq`: the result does not depend on the thread count.
//! - Finally a Rayleigh–Ritz step in the original space (HᵀLH, dense, count × count) gives
//!   the eigenvalues from Rayleigh quotients, accurate also for the smallest ones.
#![allow(clippy::needless_range_loop)] // index loops are the clearest form for these kernels

use crate::cholesky::SparseCholesky;
use crate::laplacian::components;
use crate::DecodeError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::SparseColMat;
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// Meshes up to this many vertices use the dense solver.
pub const DENSE_LIMIT: usize = 600;
/// Largest n for which a dense solve (n² memory, n³ time) is ever attempted.
pub const DENSE_MAX: usize = 4096;
/// Block size of the block Krylov–Schur iteration.
pub const BLOCK: usize = 8;
/// Convergence: Ritz residual ‖T y − θ y‖ ≤ TOLERANCE · θ_wanted (the smallest wanted θ).
pub const TOLERANCE: f64 = 1e-12;
/// Rows per chunk when the Ritz vectors are formed at a restart.
const RESTART_CHUNK: usize = 2048;
/// Restart limit before [`DecodeError::Numerical`].
pub const MAX_RESTARTS: usize = 200;

/// Counters of one solve (no clock: `Instant` does not exist on wasm32-unknown-unknown).
#[derive(Debug, Clone, Default)]
pub struct EigenStats {
    pub dense: bool,
    pub components: usize,
    pub sigma: f64,
    pub restarts: usize,
    /// Number of vectors the shift-invert operator was applied to.
    pub operator_columns: usize,
    /// Nonzeros of the Cholesky factor.
    pub factor_nnz: usize,
}

/// The factored shifted matrix K = L − σM and the operator y ↦ M^{1/2} K^{-1} M^{1/2} y.
pub struct ShiftInvert {
    chol: SparseCholesky,
    sqrt_mass: Vec<f64>,
    block: usize,
}

impl ShiftInvert {
    /// Factor L − σM (σ may be any value that makes it positive definite).
    pub fn new(
        stiffness: &SparseColMat<usize, f64>,
        mass: &[f64],
        sigma: f64,
        block: usize,
    ) -> Result<ShiftInvert, DecodeError> {
        let n = stiffness.nrows();
        // K = L − σM: L stores every diagonal entry, so the pattern is L's.
        let sym = stiffness.symbolic();
        let mut kval = stiffness.val().to_vec();
        for c in 0..n {
            for idx in sym.col_ptr()[c]..sym.col_ptr()[c + 1] {
                if sym.row_idx()[idx] == c {
                    kval[idx] -= sigma * mass[c];
                }
            }
        }
        let k = SparseColMat::new(
            sym.to_owned()
                .map_err(|e| DecodeError::Numerical(format!("{e:?}")))?,
            kval,
        );
        let chol = SparseCholesky::new(&k)?;
        Ok(ShiftInvert {
            chol,
            sqrt_mass: mass.iter().map(|m| m.sqrt()).collect(),
            block,
        })
    }

    pub fn factor_nnz(&self) -> usize {
        self.chol.factor_nnz()
    }

    /// out = M^{1/2} K^{-1} M^{1/2} rhs (at most `block` columns).
    pub fn apply(&mut self, mut out: MatMut<'_, f64>, rhs: MatRef<'_, f64>) {
        assert!(rhs.ncols() <= self.block);
        let n = rhs.nrows();
        for j in 0..rhs.ncols() {
            for i in 0..n {
                out[(i, j)] = rhs[(i, j)] * self.sqrt_mass[i];
            }
        }
        self.chol.solve_in_place(out.rb_mut());
        for j in 0..rhs.ncols() {
            for i in 0..n {
                out[(i, j)] *= self.sqrt_mass[i];
            }
        }
    }
}

/// Deterministic pseudo-random number in [−1, 1) (splitmix64; exact on every platform).
pub fn det_random(seed: u64, index: u64) -> f64 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(index)
        .wrapping_add(0x6A09_E667_F3BC_C909);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    ((z >> 11) as f64) * (2.0 / (1u64 << 53) as f64) - 1.0
}

fn validate(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    count: usize,
) -> Result<(), DecodeError> {
    let n = stiffness.nrows();
    if stiffness.ncols() != n || mass.len() != n {
        return Err(DecodeError::BadMesh(format!(
            "stiffness is {}×{}, mass has {} entries",
            n,
            stiffness.ncols(),
            mass.len()
        )));
    }
    if count > n {
        return Err(DecodeError::BadCount {
            what: "eigenpair count",
            value: count as u64,
            limit: n as u64,
        });
    }
    if let Some(i) = mass.iter().position(|m| !(m.is_finite() && *m > 0.0)) {
        return Err(DecodeError::BadMesh(format!(
            "vertex {i} has mass {} (must be finite and > 0)",
            mass[i]
        )));
    }
    if stiffness.val().iter().any(|v| !v.is_finite()) {
        return Err(DecodeError::BadMesh(
            "stiffness matrix has a non-finite entry".into(),
        ));
    }
    Ok(())
}

/// The `count` smallest eigenpairs, ascending; vectors M-orthonormal (Hᵀ M H = I), n × count.
pub fn smallest_eigenpairs(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    count: usize,
) -> Result<(Vec<f64>, Mat<f64>), DecodeError> {
    smallest_eigenpairs_with_stats(stiffness, mass, count).map(|(l, h, _)| (l, h))
}

/// [`smallest_eigenpairs`] plus solver counters.
pub fn smallest_eigenpairs_with_stats(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    count: usize,
) -> Result<(Vec<f64>, Mat<f64>, EigenStats), DecodeError> {
    solve(stiffness, mass, count, false)
}

/// [`smallest_eigenpairs_with_stats`] forced onto the dense path (O(n³); for verification).
pub fn smallest_eigenpairs_dense(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    count: usize,
) -> Result<(Vec<f64>, Mat<f64>, EigenStats), DecodeError> {
    solve(stiffness, mass, count, true)
}

fn solve(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    count: usize,
    force_dense: bool,
) -> Result<(Vec<f64>, Mat<f64>, EigenStats), DecodeError> {
    validate(stiffness, mass, count)?;
    let n = stiffness.nrows();
    let mut stats = EigenStats::default();
    let (ncomp, label) = components(stiffness);
    stats.components = ncomp;
    // Exact kernel in y-space: y_c = M^{1/2} 1_c / sqrt(mass(c)).
    let mut comp_mass = vec![0.0f64; ncomp];
    for v in 0..n {
        comp_mass[label[v]] += mass[v];
    }
    let mut y0 = Mat::<f64>::zeros(n, ncomp);
    for v in 0..n {
        y0[(v, label[v])] = (mass[v] / comp_mass[label[v]]).sqrt();
    }
    let want = count.saturating_sub(ncomp);
    let mut y = Mat::<f64>::zeros(n, count);
    let nk = count.min(ncomp);
    y.as_mut()
        .subcols_mut(0, nk)
        .copy_from(y0.as_ref().subcols(0, nk));
    if want > 0 {
        let mut m_max = krylov_dim(want);
        let dense = force_dense || n <= DENSE_LIMIT || m_max + BLOCK + ncomp > n;
        if dense && n > DENSE_MAX {
            // Too big for a dense solve: shrink the Krylov space to what fits, or refuse.
            m_max = ((n - ncomp).saturating_sub(BLOCK) / BLOCK) * BLOCK;
            if force_dense || m_max < want + 2 * BLOCK {
                return Err(DecodeError::BadCount {
                    what: "eigenpairs for this mesh size",
                    value: count as u64,
                    limit: (n - ncomp).saturating_sub(3 * BLOCK) as u64,
                });
            }
        }
        if dense && n <= DENSE_MAX {
            stats.dense = true;
            let ydense = dense_path(stiffness, mass, y0.as_ref(), want)?;
            y.as_mut().subcols_mut(ncomp, want).copy_from(&ydense);
        } else {
            let area: f64 = mass.iter().sum();
            // Weyl: λ_k ≈ 4πk / area on a closed surface; shift a little below zero.
            let sigma = -1e-2 * 4.0 * std::f64::consts::PI * (want as f64) / area;
            stats.sigma = sigma;
            let mut op = ShiftInvert::new(stiffness, mass, sigma, BLOCK)?;
            stats.factor_nnz = op.factor_nnz();
            let ykr = krylov_schur(&mut op, y0.as_ref(), want, m_max, &mut stats)?;
            y.as_mut().subcols_mut(ncomp, want).copy_from(&ykr);
        }
    }
    // H = M^{-1/2} Y.
    let mut h = y;
    for j in 0..count {
        for i in 0..n {
            h[(i, j)] /= mass[i].sqrt();
        }
    }
    // Rayleigh–Ritz in the original space on the non-kernel part.
    let mut lambda = vec![0.0f64; count];
    if want > 0 {
        let hw = h.as_ref().subcols(ncomp, want);
        let mut lh = Mat::<f64>::zeros(n, want);
        sparse_dense_matmul(
            lh.as_mut(),
            Accum::Replace,
            stiffness.as_ref(),
            hw,
            1.0,
            Par::Seq,
        );
        let mut g = Mat::<f64>::zeros(want, want);
        matmul(
            g.as_mut(),
            Accum::Replace,
            hw.transpose(),
            lh.as_ref(),
            1.0,
            Par::Seq,
        );
        let (s, q) = sym_evd(&g)?;
        let mut hq = Mat::<f64>::zeros(n, want);
        matmul(hq.as_mut(), Accum::Replace, hw, q.as_ref(), 1.0, Par::Seq);
        h.as_mut().subcols_mut(ncomp, want).copy_from(&hq);
        lambda[ncomp..].copy_from_slice(&s);
    }
    if lambda.iter().any(|v| !v.is_finite())
        || (0..count).any(|j| (0..n).any(|i| !h[(i, j)].is_finite()))
    {
        return Err(DecodeError::Numerical(
            "eigen solve produced a non-finite value".into(),
        ));
    }
    Ok((lambda, h, stats))
}

/// Krylov space size for `want` eigenpairs (a multiple of the block size).
fn krylov_dim(want: usize) -> usize {
    // 2.5 × want: measured on dance (l = 200) as the fastest of 1.5–4 × (one restart).
    let m = (want * 5 / 2 + BLOCK).max(want + 4 * BLOCK);
    m.div_ceil(BLOCK) * BLOCK
}

/// Symmetric eigendecomposition (ascending) of a small dense matrix (lower triangle read).
fn sym_evd(a: &Mat<f64>) -> Result<(Vec<f64>, Mat<f64>), DecodeError> {
    let k = a.nrows();
    let mut s = Mat::<f64>::zeros(k, 1);
    let mut u = Mat::<f64>::zeros(k, k);
    let req = faer::linalg::evd::self_adjoint_evd_scratch::<f64>(
        k,
        faer::linalg::evd::ComputeEigenvectors::Yes,
        Par::Seq,
        Default::default(),
    );
    let mut buf = MemBuffer::try_new(req).map_err(|e| DecodeError::Numerical(format!("{e:?}")))?;
    faer::linalg::evd::self_adjoint_evd(
        a.as_ref(),
        s.as_mut().col_mut(0).as_diagonal_mut(),
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut buf),
        Default::default(),
    )
    .map_err(|e| DecodeError::Numerical(format!("dense eigensolver: {e:?}")))?;
    Ok(((0..k).map(|i| s[(i, 0)]).collect(), u))
}

/// Dense: eigenvectors (y-space) of A = M^{-1/2} L M^{-1/2} for the `want` smallest
/// eigenvalues outside the kernel span y0.
fn dense_path(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    y0: MatRef<'_, f64>,
    want: usize,
) -> Result<Mat<f64>, DecodeError> {
    let n = stiffness.nrows();
    let ncomp = y0.ncols();
    let mut a = Mat::<f64>::zeros(n, n);
    let sym = stiffness.symbolic();
    let isq: Vec<f64> = mass.iter().map(|m| 1.0 / m.sqrt()).collect();
    for c in 0..n {
        for idx in sym.col_ptr()[c]..sym.col_ptr()[c + 1] {
            let r = sym.row_idx()[idx];
            a[(r, c)] += stiffness.val()[idx] * isq[r] * isq[c];
        }
    }
    // Symmetrize exactly, then move the kernel above the spectrum: A + g·Y0 Y0ᵀ with g
    // beyond a Gershgorin bound, so the `want` smallest eigenvectors are the wanted ones.
    let mut gersh = 0.0f64;
    for c in 0..n {
        for r in c + 1..n {
            let v = 0.5 * (a[(r, c)] + a[(c, r)]);
            a[(r, c)] = v;
            a[(c, r)] = v;
        }
    }
    for r in 0..n {
        gersh = gersh.max((0..n).map(|c| a[(r, c)].abs()).sum::<f64>());
    }
    if ncomp > 0 {
        matmul(
            a.as_mut(),
            Accum::Add,
            y0,
            y0.transpose(),
            2.0 * gersh + 1.0,
            Par::Seq,
        );
    }
    let (_s, u) = sym_evd(&a)?;
    let mut y = u.as_ref().subcols(0, want).to_owned();
    // Remove the kernel component (rounding level) and re-orthonormalize.
    project_out(y.as_mut(), y0, 0);
    let mut r = Mat::<f64>::zeros(want, want);
    mgs_block(y.as_mut(), 0, want, &mut r, y0, 1)?;
    Ok(y)
}

/// w ← w − Y0 (Y0ᵀ w), twice (columns `from..`).
fn project_out(mut w: MatMut<'_, f64>, basis: MatRef<'_, f64>, from: usize) {
    if basis.ncols() == 0 {
        return;
    }
    let nc = w.ncols() - from;
    let mut c = Mat::<f64>::zeros(basis.ncols(), nc);
    for _ in 0..2 {
        matmul(
            c.as_mut(),
            Accum::Replace,
            basis.transpose(),
            w.rb().subcols(from, nc),
            1.0,
            Par::Seq,
        );
        matmul(
            w.rb_mut().subcols_mut(from, nc),
            Accum::Add,
            basis,
            c.as_ref(),
            -1.0,
            Par::Seq,
        );
    }
}

/// Modified Gram–Schmidt (two passes) of columns `start..start+b` of `v`, which must already
/// be orthogonal to columns `0..start` and to `kernel`. Writes the triangular factor into
/// `r` (b × b). A column that (nearly) vanishes is replaced by a deterministic pseudo-random
/// vector orthogonalized against everything before it (its R column stays zero).
fn mgs_block(
    mut v: MatMut<'_, f64>,
    start: usize,
    b: usize,
    r: &mut Mat<f64>,
    kernel: MatRef<'_, f64>,
    seed: u64,
) -> Result<(), DecodeError> {
    let n = v.nrows();
    r.fill(0.0);
    for j in 0..b {
        let col = start + j;
        let norm0 = v.rb().col(col).norm_l2();
        for _pass in 0..2 {
            for i in 0..j {
                let (qi, mut wj) = v.rb_mut().two_cols_mut(start + i, col);
                let d = qi.rb().transpose() * wj.rb();
                wj -= faer::Scale(d) * qi.rb();
                r[(i, j)] += d;
            }
        }
        let norm = v.rb().col(col).norm_l2();
        if norm > 1e-8 * norm0 && norm > 0.0 && norm.is_finite() {
            r[(j, j)] = norm;
            let mut wj = v.rb_mut().col_mut(col);
            wj *= faer::Scale(1.0 / norm);
            continue;
        }
        // Replacement: random vector orthogonal to kernel and columns 0..col.
        for i in 0..j {
            r[(i, j)] = 0.0;
        }
        let mut ok = false;
        for attempt in 0..4u64 {
            for i in 0..n {
                v[(i, col)] = det_random(
                    seed.wrapping_mul(31)
                        .wrapping_add(attempt * 1_000_003 + col as u64),
                    i as u64,
                );
            }
            project_out(v.rb_mut().subcols_mut(0, col + 1), kernel, col);
            for _ in 0..2 {
                if col > 0 {
                    let mut c = Mat::<f64>::zeros(col, 1);
                    let (prev, mut w) = v.rb_mut().split_at_col_mut(col);
                    let w0 = w.rb_mut().subcols_mut(0, 1);
                    matmul(
                        c.as_mut(),
                        Accum::Replace,
                        prev.rb().transpose(),
                        w0.rb(),
                        1.0,
                        Par::Seq,
                    );
                    matmul(
                        w.rb_mut().subcols_mut(0, 1),
                        Accum::Add,
                        prev.rb(),
                        c.as_ref(),
                        -1.0,
                        Par::Seq,
                    );
                }
            }
            let nn = v.rb().col(col).norm_l2();
            if nn > 1e-3 && nn.is_finite() {
                let mut wj = v.rb_mut().col_mut(col);
                wj *= faer::Scale(1.0 / nn);
                ok = true;
                break;
            }
        }
        if !ok {
            return Err(DecodeError::Numerical(
                "Krylov basis could not be extended".into(),
            ));
        }
    }
    Ok(())
}

/// Block Krylov–Schur for the `want` largest eigenvalues of the shift-invert operator in the
/// complement of `kernel`. Returns the Ritz vectors (y-space), largest θ first.
///
/// Invariant: A V[:, 0..k] = V[:, 0..k+b] T[0..k+b, 0..k] with V orthonormal and ⟂ kernel.
/// The Rayleigh quotient S = V[:, 0..k]ᵀ A V[:, 0..k] is taken from the upper triangle of T
/// (the coefficients of the full reorthogonalization), mirrored.
fn krylov_schur(
    op: &mut ShiftInvert,
    kernel: MatRef<'_, f64>,
    want: usize,
    m_max: usize,
    stats: &mut EigenStats,
) -> Result<Mat<f64>, DecodeError> {
    let n = kernel.nrows();
    let b = BLOCK;
    let cap = m_max + b;
    let mut v = Mat::<f64>::zeros(n, cap);
    let mut t = Mat::<f64>::zeros(cap, cap);
    let mut w = Mat::<f64>::zeros(n, b);
    let mut c = Mat::<f64>::zeros(cap, b);
    let mut c2 = Mat::<f64>::zeros(cap, b);
    let mut rblk = Mat::<f64>::zeros(b, b);
    let mut tmp = Mat::<f64>::zeros(RESTART_CHUNK.min(n), m_max);
    let mut seed = 1u64;

    for j in 0..b {
        for i in 0..n {
            v[(i, j)] = det_random(0, (j * n + i) as u64);
        }
    }
    project_out(v.as_mut().subcols_mut(0, b), kernel, 0);
    mgs_block(v.as_mut(), 0, b, &mut rblk, kernel, seed)?;
    let mut k = 0usize;
    let mut restart_k = 0usize;
    for restart in 0..=MAX_RESTARTS {
        stats.restarts = restart;
        while k + b <= m_max {
            op.apply(w.as_mut(), v.as_ref().subcols(k, b));
            stats.operator_columns += b;
            project_out(w.as_mut(), kernel, 0);
            // Local pass against the columns the recurrence couples to (the previous and the
            // current block; after a restart all kept Ritz vectors), then one full pass; a
            // further full pass only if that one still removed more than half of the norm
            // ("twice is enough"). Coefficients of all passes add up in `c`.
            let lo = if k == restart_k { 0 } else { k - b };
            orthogonalize(
                w.as_mut(),
                v.as_ref().subcols(0, k + b),
                lo,
                c.as_mut().subrows_mut(0, k + b),
                c2.as_mut(),
            );
            let cc = c.as_ref().subrows(0, k + b);
            t.as_mut().submatrix_mut(0, k, k + b, b).copy_from(cc);
            v.as_mut().subcols_mut(k + b, b).copy_from(&w);
            seed += 1;
            mgs_block(v.as_mut(), k + b, b, &mut rblk, kernel, seed)?;
            t.as_mut().submatrix_mut(k + b, k, b, b).copy_from(&rblk);
            k += b;
        }
        let (theta, z, ez) = rayleigh_ritz(t.as_ref(), k, b)?;
        let theta_want = theta[want - 1];
        if !(theta_want > 0.0 && theta_want.is_finite()) {
            return Err(DecodeError::Numerical(format!(
                "shift-invert operator not positive (θ = {theta_want})"
            )));
        }
        let tol = (TOLERANCE * theta_want).max(1e-14 * theta[0]);
        let converged = (0..want).all(|jj| ez.as_ref().col(jj).norm_l2() <= tol);
        if converged {
            let mut y = Mat::<f64>::zeros(n, want);
            matmul(
                y.as_mut(),
                Accum::Replace,
                v.as_ref().subcols(0, k),
                z.as_ref().subcols(0, want),
                1.0,
                Par::Seq,
            );
            return Ok(y);
        }
        if restart == MAX_RESTARTS {
            break;
        }
        // Thick restart: keep p Ritz vectors plus the residual block.
        let p = (want + (m_max - want) / 2).min(m_max - b).max(want);
        rotate_basis(v.as_mut(), tmp.as_mut(), z.as_ref(), k, p);
        let resid = v.as_ref().subcols(k, b).to_owned();
        v.as_mut().subcols_mut(p, b).copy_from(&resid);
        t.fill(0.0);
        for jj in 0..p {
            t[(jj, jj)] = theta[jj];
        }
        t.as_mut()
            .submatrix_mut(p, 0, b, p)
            .copy_from(ez.as_ref().subcols(0, p));
        k = p;
        restart_k = p;
    }
    Err(DecodeError::Numerical(format!(
        "eigen solver did not converge in {MAX_RESTARTS} restarts"
    )))
}

/// Orthogonalize the block `w` against `basis` (the columns 0..k + b), accumulating the
/// coefficients of all passes in `c` (k + b rows; `c2` is scratch of at least as many):
/// a local pass against the columns from `lo` on (those the recurrence couples to: the
/// previous and the current block; after a restart all kept Ritz vectors), then one full
/// pass; a further full pass only if that one still removed more than half of the norm
/// ("twice is enough").
fn orthogonalize(
    mut w: MatMut<'_, f64>,
    basis: MatRef<'_, f64>,
    lo: usize,
    mut c: MatMut<'_, f64>,
    mut c2: MatMut<'_, f64>,
) {
    let kb = basis.ncols();
    c.fill(0.0);
    let mut before = 0.0;
    for pass in 0..3 {
        if pass == 1 {
            before = w.as_ref().norm_l2();
        }
        if pass == 2 && w.as_ref().norm_l2() > 0.5 * before {
            break;
        }
        let from = if pass == 0 { lo } else { 0 };
        let part = basis.subcols(from, kb - from);
        let mut cc2 = c2.rb_mut().subrows_mut(0, kb - from);
        matmul(
            cc2.rb_mut(),
            Accum::Replace,
            part.transpose(),
            w.as_ref(),
            1.0,
            Par::Seq,
        );
        matmul(w.rb_mut(), Accum::Add, part, cc2.rb(), -1.0, Par::Seq);
        let mut dst = c.rb_mut().subrows_mut(from, kb - from);
        dst += cc2.rb();
    }
}

/// Rayleigh–Ritz on S = sym(upper(T[0..k, 0..k])): the Ritz values in descending order, their
/// vectors Z (k × k, same order) and the residual block E Z, E = T[k..k+b, 0..k].
#[allow(clippy::type_complexity)]
fn rayleigh_ritz(
    t: MatRef<'_, f64>,
    k: usize,
    b: usize,
) -> Result<(Vec<f64>, Mat<f64>, Mat<f64>), DecodeError> {
    let mut s = Mat::<f64>::zeros(k, k);
    for jj in 0..k {
        for ii in 0..=jj {
            s[(ii, jj)] = t[(ii, jj)];
            s[(jj, ii)] = t[(ii, jj)];
        }
    }
    let (theta_asc, u) = sym_evd(&s)?;
    let theta: Vec<f64> = theta_asc.iter().rev().copied().collect();
    let mut z = Mat::<f64>::zeros(k, k);
    for jj in 0..k {
        z.as_mut().col_mut(jj).copy_from(u.as_ref().col(k - 1 - jj));
    }
    let mut ez = Mat::<f64>::zeros(b, k);
    matmul(
        ez.as_mut(),
        Accum::Replace,
        t.submatrix(k, 0, b, k),
        z.as_ref(),
        1.0,
        Par::Seq,
    );
    Ok((theta, z, ez))
}

/// V[:, 0..p] ← V[:, 0..k] Z[:, 0..p], in row chunks of [`RESTART_CHUNK`] through `tmp`
/// (bounded temporary memory).
fn rotate_basis(
    mut v: MatMut<'_, f64>,
    mut tmp: MatMut<'_, f64>,
    z: MatRef<'_, f64>,
    k: usize,
    p: usize,
) {
    let n = v.nrows();
    let mut r0 = 0;
    while r0 < n {
        let rows = RESTART_CHUNK.min(n - r0);
        let mut tp = tmp.rb_mut().submatrix_mut(0, 0, rows, p);
        matmul(
            tp.rb_mut(),
            Accum::Replace,
            v.rb().submatrix(r0, 0, rows, k),
            z.subcols(0, p),
            1.0,
            Par::Seq,
        );
        v.rb_mut().submatrix_mut(r0, 0, rows, p).copy_from(tp.rb());
        r0 += rows;
    }
}

#[cfg(test)]
mod tests;
