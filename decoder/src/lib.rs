//! Decoder for `EXT_spectral_animation` streams (Spectral Animation Compression).
//!
//! Data flows one way: bytes → quantized coefficients → per-frame deformation gradients →
//! vertex positions. The encoder in the `gltf-sac` crate runs this very reconstruction in its
//! closed loop ([`reconstruct::Reconstructor`]), so encoder and decoder frames agree bit for bit.

// xyz and small fixed-size loops read clearest with an index
#![allow(clippy::needless_range_loop)]
// `unsafe` lives only in the FFI module, which allows it explicitly.
#![deny(unsafe_code)]

pub mod basis;
pub mod bitstream;
pub mod cholesky;
pub mod eigen;
pub mod engine;
pub mod entropy;
pub mod error;
#[cfg(any(feature = "ffi", target_arch = "wasm32"))]
pub mod ffi;
pub mod gltf;
mod header;
pub mod laplacian;
pub mod mesh;
pub mod normals;
pub mod poisson;
pub mod reconstruct;
pub mod rotation;
pub mod stream;
pub mod trajectory;

pub use error::DecodeError;
