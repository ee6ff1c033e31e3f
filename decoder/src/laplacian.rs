//! Cotangent Laplacian and lumped (barycentric) mass matrix of a triangle mesh.
//! OWNER: spectral helper. Stub signatures below are the contract.

use faer::sparse::SparseColMat;

/// Cotangent stiffness matrix L (n × n, symmetric positive semi-definite):
/// L_ij = −(cot α_ij + cot β_ij)/2 for an edge ij, L_ii = −Σ_j L_ij.
/// Degenerate triangles contribute nothing (no NaN). Positions in model units.
pub fn cotangent_laplacian(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> SparseColMat<usize, f64> {
    let _ = (positions, triangles);
    unimplemented!("spectral helper")
}

/// Lumped mass: one third of the area of every incident triangle, per vertex (units²).
pub fn lumped_mass(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<f64> {
    let _ = (positions, triangles);
    unimplemented!("spectral helper")
}
