//! gltf-sac: bake glTF / point-cache animations and compress them with Spectral Animation
//! Compression into the `EXT_spectral_animation` glTF extension.
//!
//! Pipeline stages, one module each: [`input`] (read) → [`encode`] (gradient, polar, project,
//! quantize, code) → [`container`] (write). [`metrics`] compares decoded frames with the source.

pub mod bake;
pub mod container;
pub mod convert;
pub mod decode;
pub mod encode;
pub mod gltf;
pub mod input;
pub mod metrics;
pub mod output;
pub mod rate;
pub mod verify;
