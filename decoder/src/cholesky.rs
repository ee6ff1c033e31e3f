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
        let col_ptr = l.col_ptr().iter().map(|&p| p as u32).collect();
        let row_idx = l.row_idx().iter().map(|&i| i as u32).collect();
        let perm = symbolic.perm().map(|p| {
            let (fwd, inv) = p.arrays();
            (
                fwd.iter().map(|&i| i as u32).collect(),
                inv.iter().map(|&i| i as u32).collect(),
            )
        });
        Ok(SparseCholesky {
            symbolic,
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
    /// visited once for all three coordinates.
    pub fn solve3_in_place(&self, rhs: &mut [[f64; 3]], work: &mut Vec<[f64; 3]>) {
        let (col_ptr, row_idx) = (&self.col_ptr, &self.row_idx);
        let n = self.n;
        work.clear();
        match &self.perm {
            Some((fwd, _)) => work.extend(fwd.iter().map(|&f| rhs[f as usize])),
            None => work.extend_from_slice(rhs),
        }
        let x = work.as_mut_slice();
        let v = &self.values;
        for j in 0..n {
            let (a, b) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
            let d = v[a];
            let xj = [x[j][0] / d, x[j][1] / d, x[j][2] / d];
            x[j] = xj;
            for (&i, &lij) in row_idx[a + 1..b].iter().zip(&v[a + 1..b]) {
                let xi = &mut x[i as usize];
                xi[0] -= lij * xj[0];
                xi[1] -= lij * xj[1];
                xi[2] -= lij * xj[2];
            }
        }
        for j in (0..n).rev() {
            let (a, b) = (col_ptr[j] as usize, col_ptr[j + 1] as usize);
            let mut acc = x[j];
            for (&i, &lij) in row_idx[a + 1..b].iter().zip(&v[a + 1..b]) {
                let xi = x[i as usize];
                acc[0] -= lij * xi[0];
                acc[1] -= lij * xi[1];
                acc[2] -= lij * xi[2];
            }
            let d = v[a];
            x[j] = [acc[0] / d, acc[1] / d, acc[2] / d];
        }
        match &self.perm {
            Some((_, inv)) => {
                for (r, &i) in rhs.iter_mut().zip(inv.iter()) {
                    *r = x[i as usize];
                }
            }
            None => rhs.copy_from_slice(x),
        }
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
