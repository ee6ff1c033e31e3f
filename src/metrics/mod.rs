//! Distortion metrics between an original and a decoded sequence. OWNER: input helper.
//! Definitions: ../shared/DESIGN.md §2 (KG error, STED as Váša & Skala's tool computes it).

/// All figures `verify` prints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distortion {
    /// Karni–Gotsman error, percent.
    pub kg: f64,
    pub sted: f64,
    pub sted_s: f64,
    pub sted_t: f64,
    /// Largest vertex error over all frames / bounding-box diagonal of frame 0.
    pub max_error: f64,
    /// RMS vertex error / bounding-box diagonal of frame 0.
    pub rms_error: f64,
}

/// Compare `decoded` with `original` (same frame and vertex counts).
pub fn distortion(original: &[Vec<[f32; 3]>], decoded: &[Vec<[f32; 3]>], triangles: &[[u32; 3]]) -> Distortion {
    let _ = (original, decoded, triangles);
    unimplemented!("input helper")
}
