//! glTF output: GLB writing with the `EXT_spectral_animation` extension, reading it back,
//! and the morph-target export of decoded frames. OWNER: container helper.
