//! The SAC encoder: closed loop through the decoder's reconstruction.
