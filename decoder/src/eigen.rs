//! Smallest eigenpairs of the generalized problem L h = λ M h (M diagonal, positive).
//! OWNER: spectral helper.

use crate::DecodeError;
use faer::sparse::SparseColMat;
use faer::Mat;

/// The `count` smallest eigenpairs, ascending; vectors M-orthonormal (Hᵀ M H = I), n × count.
pub fn smallest_eigenpairs(
    stiffness: &SparseColMat<usize, f64>,
    mass: &[f64],
    count: usize,
) -> Result<(Vec<f64>, Mat<f64>), DecodeError> {
    let _ = (stiffness, mass, count);
    unimplemented!("spectral helper")
}
