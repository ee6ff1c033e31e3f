//! The canonical Manifold Harmonics Basis the decoder rebuilds from the base mesh.
//! OWNER: spectral helper.

use crate::DecodeError;
use faer::Mat;

/// First `len()` Manifold Harmonics of a mesh: eigenvalues ascending, vectors n × l,
/// M-orthonormal, in canonical signs/rotations so that two machines derive the same basis.
#[derive(Debug, Clone)]
pub struct Basis {
    pub eigenvalues: Vec<f64>,
    /// Column k is H_k sampled at the vertices.
    pub vectors: Mat<f64>,
    /// Lumped mass per vertex used for the inner product.
    pub mass: Vec<f64>,
}

/// A compact summary of a basis, stored by the encoder and checked by the decoder.
#[derive(Debug, Clone, PartialEq)]
pub struct Fingerprint {
    pub bytes: Vec<u8>,
}

impl Basis {
    /// Derive the basis of a mesh whose every vertex is referenced by a triangle. `requested`
    /// is the wished number of bases; the result may hold fewer (cut at a spectral gap, or n).
    pub fn derive(positions: &[[f64; 3]], triangles: &[[u32; 3]], requested: usize) -> Result<Basis, DecodeError> {
        let _ = (positions, triangles, requested);
        unimplemented!("spectral helper")
    }
    pub fn len(&self) -> usize {
        self.eigenvalues.len()
    }
    pub fn is_empty(&self) -> bool {
        self.eigenvalues.is_empty()
    }
    pub fn fingerprint(&self) -> Fingerprint {
        unimplemented!("spectral helper")
    }
    /// Ok if `stored` matches this basis within the tolerance cross-platform rounding allows.
    pub fn check_fingerprint(&self, stored: &Fingerprint) -> Result<(), DecodeError> {
        let _ = stored;
        unimplemented!("spectral helper")
    }
}

impl Basis {
    /// Serialize this basis for `--basis embedded` (integer, little-endian; spec in schema/README.md).
    pub fn to_embedded_bytes(&self) -> Vec<u8> {
        unimplemented!("spectral helper")
    }
    /// Read an embedded basis for a mesh of `n_vertices`; `mass` is the decoder's own lumped mass.
    pub fn from_embedded_bytes(bytes: &[u8], n_vertices: usize, mass: Vec<f64>) -> Result<Basis, DecodeError> {
        let _ = (bytes, n_vertices, mass);
        unimplemented!("spectral helper")
    }
}
