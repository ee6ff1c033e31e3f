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
    SymmetricOrdering,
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
        Ok(SparseCholesky {
            symbolic,
            values,
            n,
        })
    }

    pub fn dim(&self) -> usize {
        self.n
    }

    /// Nonzeros of the factor L.
    pub fn factor_nnz(&self) -> usize {
        self.values.len()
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
    fn indefinite_matrix_is_an_error() {
        let t = [
            Triplet::new(0, 0, 1.0),
            Triplet::new(1, 0, 2.0),
            Triplet::new(1, 1, 1.0),
        ];
        assert!(SparseCholesky::from_lower_triplets(2, &t).is_err());
    }
}
