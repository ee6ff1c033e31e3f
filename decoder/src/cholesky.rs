//! Sparse Cholesky factorization for the decoder's symmetric positive definite systems (the
//! Poisson matrix, the shift-invert operator of the eigen solver, CᵀC): faer's factorization,
//! forced to its simplicial (column-by-column) form with AMD ordering and a sequential solve.
//!
//! Why not the supernodal default: its dense block kernels pick code paths by the address
//! alignment of the factor's storage, so two processes (the encoder and a decoder) could round
//! the same system differently. The simplicial factor and triangular solves are scalar loops in
//! a fixed order: the same bits on every run, which the closed loop's bit-exactness needs.

use crate::DecodeError;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, MatMut, Par, Side};

/// L Lᵀ = A for a sparse SPD matrix A (n × n).
#[derive(Debug)]
pub struct SparseCholesky {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    n: usize,
    /// The factor's column pointers and row indices as u32, and the fill-reducing permutation
    /// (forward, inverse), for [`solve3_in_place`](Self::solve3_in_place): the solve streams
    /// the whole factor twice per frame and is bound by those bytes, which u32 indices cut by a
    /// quarter against faer's usize.
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    perm: Option<(Vec<u32>, Vec<u32>)>,
    /// 1 / L_jj: the substitutions multiply instead of dividing.
    inv_diag: Vec<f64>,
}

/// Forward (L y = b) then backward (Lᵀ x = y) substitution over padded rows `[x, y, z, 0]`.
struct Substitution<'a> {
    col_ptr: &'a [u32],
    row_idx: &'a [u32],
    values: &'a [f64],
    inv_diag: &'a [f64],
    x: &'a mut [[f64; 4]],
}

impl pulp::WithSimd for Substitution<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Substitution {
            col_ptr,
            row_idx,
            values,
            inv_diag,
            x,
        } = self;
        let n = inv_diag.len();
        for j in 0..n {
            let (a, b) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
            let d = inv_diag[j];
            let xj = x[j].map(|c| c * d);
            x[j] = xj;
            for (&i, &lij) in row_idx[a + 1..b].iter().zip(&values[a + 1..b]) {
                let xi = &mut x[i as usize];
                for c in 0..4 {
                    xi[c] -= lij * xj[c];
                }
            }
        }
        for j in (0..n).rev() {
            let (a, b) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
            let mut acc = x[j];
            for (&i, &lij) in row_idx[a + 1..b].iter().zip(&values[a + 1..b]) {
                let xi = x[i as usize];
                for c in 0..4 {
                    acc[c] -= lij * xi[c];
                }
            }
            let d = inv_diag[j];
            x[j] = acc.map(|c| c * d);
        }
    }
}

impl SparseCholesky {
    /// Factor the matrix given by lower-triangle (row ≥ column) triplets; duplicates are summed.
    pub fn from_lower_triplets(
        n: usize,
        triplets: &[Triplet<usize, usize, f64>],
    ) -> Result<SparseCholesky, DecodeError> {
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, triplets)
            .map_err(|e| DecodeError::Numerical(format!("sparse matrix: {e:?}")))?;
        Self::new(&a)
    }

    /// Factor `a` (only its lower triangle is read).
    pub fn new(a: &SparseColMat<usize, f64>) -> Result<SparseCholesky, DecodeError> {
        let n = a.nrows();
        let symbolic = factorize_symbolic_cholesky(
            a.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SIMPLICIAL,
                ..Default::default()
            },
        )
        .map_err(|e| DecodeError::Numerical(format!("symbolic Cholesky: {e:?}")))?;
        let mut values = vec![0.0; symbolic.len_val()];
        let mut buf = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|_| DecodeError::Numerical("out of memory for Cholesky scratch".into()))?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                a.as_ref(),
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut buf),
                Default::default(),
            )
            .map_err(|e| {
                DecodeError::Numerical(format!(
                    "Cholesky factorization (matrix not positive definite?): {e:?}"
                ))
            })?;
        let SymbolicCholeskyRaw::Simplicial(simp) = symbolic.raw() else {
            unreachable!("factorization is forced simplicial");
        };
        let l = simp.factor();
        if values.len() > u32::MAX as usize {
            return Err(DecodeError::Numerical(format!(
                "Cholesky factor has {} nonzeros (limit 2^32)",
                values.len()
            )));
        }
        let col_ptr: Vec<u32> = l.col_ptr().iter().map(|&p| p as u32).collect();
        let row_idx = l.row_idx().iter().map(|&i| i as u32).collect();
        let perm = symbolic.perm().map(|p| {
            let (fwd, inv) = p.arrays();
            (
                fwd.iter().map(|&i| i as u32).collect(),
                inv.iter().map(|&i| i as u32).collect(),
            )
        });
        let inv_diag = (0..n).map(|j| 1.0 / values[col_ptr[j] as usize]).collect();
        Ok(SparseCholesky {
            symbolic,
            inv_diag,
            values,
            n,
            col_ptr,
            row_idx,
            perm,
        })
    }

    pub fn dim(&self) -> usize {
        self.n
    }

    /// Nonzeros of the factor L.
    pub fn factor_nnz(&self) -> usize {
        self.values.len()
    }

    /// rhs ← A⁻¹ rhs for three right-hand sides stored interleaved (one `[x, y, z]` per row):
    /// the same simplicial forward and backward substitution, but each nonzero of L is
    /// visited once for all three coordinates, which sit in one padded 4-lane row so a
    /// nonzero costs one vector multiply and subtract (pulp compiles the loops for the
    /// machine's SIMD width; separate multiplies and subtracts, so the same bits at any width).
    /// `work` is scratch, reused between calls.
    pub fn solve3_in_place(&self, rhs: &mut [[f64; 3]], work: &mut Vec<[f64; 4]>) {
        work.clear();
        let pad = |r: [f64; 3]| [r[0], r[1], r[2], 0.0];
        match &self.perm {
            Some((fwd, _)) => work.extend(fwd.iter().map(|&f| pad(rhs[f as usize]))),
            None => work.extend(rhs.iter().map(|&r| pad(r))),
        }
        self.solve_permuted_in_place(work);
        let x = work.as_slice();
        let unpad = |r: [f64; 4]| [r[0], r[1], r[2]];
        match &self.perm {
            Some((_, inv)) => {
                for (r, &i) in rhs.iter_mut().zip(inv.iter()) {
                    *r = unpad(x[i as usize]);
                }
            }
            None => {
                for (r, &xr) in rhs.iter_mut().zip(x) {
                    *r = unpad(xr);
                }
            }
        }
    }

    /// Where row i of the matrix sits in the factor's (fill-reducing) order: callers that
    /// assemble right-hand sides straight into that order use
    /// [`solve_permuted_in_place`](Self::solve_permuted_in_place) and skip two permutations.
    pub fn factor_position(&self, i: usize) -> usize {
        match &self.perm {
            Some((_, inv)) => inv[i] as usize,
            None => i,
        }
    }

    /// x ← A⁻¹ x for three right-hand sides in padded rows `[x, y, z, 0]` that are already in
    /// the factor's order (row k holds matrix row i with [`factor_position`](Self::factor_position)(i) = k).
    pub fn solve_permuted_in_place(&self, x: &mut [[f64; 4]]) {
        assert_eq!(x.len(), self.n, "right-hand side rows");
        pulp::Arch::new().dispatch(Substitution {
            col_ptr: &self.col_ptr,
            row_idx: &self.row_idx,
            values: &self.values,
            inv_diag: &self.inv_diag,
            x,
        });
    }

    /// rhs ← A⁻¹ rhs (any number of columns).
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        let k = rhs.ncols();
        let mut buf = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(k, Par::Seq));
        LltRef::<'_, usize, f64>::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            rhs,
            Par::Seq,
            MemStack::new(&mut buf),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    #[test]
    fn solves_a_path_laplacian_plus_identity() {
        let n = 50;
        let mut t = Vec::new();
        for i in 0..n {
            t.push(Triplet::new(i, i, 3.0));
            if i > 0 {
                t.push(Triplet::new(i, i - 1, -1.0));
            }
        }
        let c = SparseCholesky::from_lower_triplets(n, &t).unwrap();
        let mut x = Mat::<f64>::from_fn(n, 2, |i, j| (i + j) as f64);
        let b = x.clone();
        c.solve_in_place(x.as_mut());
        for j in 0..2 {
            for i in 0..n {
                let mut ax = 3.0 * x[(i, j)];
                if i > 0 {
                    ax -= x[(i - 1, j)];
                }
                if i + 1 < n {
                    ax -= x[(i + 1, j)];
                }
                assert!((ax - b[(i, j)]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn interleaved_solve_matches_the_column_solve() {
        // a 2-D grid Laplacian plus identity: AMD reorders it, so the permutation is exercised
        let k = 7;
        let id = |x: usize, y: usize| y * k + x;
        let mut t = Vec::new();
        for y in 0..k {
            for x in 0..k {
                t.push(Triplet::new(id(x, y), id(x, y), 4.5));
                if x > 0 {
                    t.push(Triplet::new(id(x, y), id(x - 1, y), -1.0));
                }
                if y > 0 {
                    t.push(Triplet::new(id(x, y), id(x, y - 1), -1.0));
                }
            }
        }
        let n = k * k;
        let c = SparseCholesky::from_lower_triplets(n, &t).unwrap();
        let b = Mat::<f64>::from_fn(n, 3, |i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
        let mut x = b.clone();
        c.solve_in_place(x.as_mut());
        let mut y: Vec<[f64; 3]> = (0..n).map(|i| [b[(i, 0)], b[(i, 1)], b[(i, 2)]]).collect();
        c.solve3_in_place(&mut y, &mut Vec::new());
        for i in 0..n {
            for j in 0..3 {
                assert!((x[(i, j)] - y[i][j]).abs() < 1e-13, "{i} {j}");
            }
        }
    }

    #[test]
    fn indefinite_matrix_is_an_error() {
        let t = [
            Triplet::new(0, 0, 1.0),
            Triplet::new(1, 0, 2.0),
            Triplet::new(1, 1, 1.0),
        ];
        assert!(SparseCholesky::from_lower_triplets(2, &t).is_err());
    }
}
