//! Distortion metrics between an original and a decoded sequence. Definitions: README.md
//! "Metrics" and docs/DESIGN.md (KG error; STED as Váša & Skala's tool computes it).
//!
//! - [`distortion`]: every figure `verify` prints, in one call.
//! - [`kg::kg_error`], [`kg::vertex_errors`], [`kg::bbox_diagonal`].
//! - [`sted::sted`], [`sted::diameter`]; [`sted::StedTopology`] precomputes edges and 2-ring
//!   neighbourhoods once for repeated comparisons on the same connectivity.
//!
//! All sums are in f64.

pub mod kg;
pub mod sted;

pub use kg::{bbox_diagonal, frame_max_errors, kg_error, vertex_errors};
pub use sted::{diameter, sted, Sted, StedTopology, STED_C, STED_DT, STED_WINDOW};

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

/// Compare `decoded` with `original` (same frame and vertex counts; panics with a clear
/// message otherwise, which is a caller bug, not an input problem).
pub fn distortion(
    original: &[Vec<[f32; 3]>],
    decoded: &[Vec<[f32; 3]>],
    triangles: &[[u32; 3]],
) -> Distortion {
    let n = original.first().map_or(0, |f| f.len());
    distortion_with(&StedTopology::new(n, triangles), original, decoded)
}

/// [`distortion`] with a precomputed topology (for repeated comparisons).
pub fn distortion_with(
    topo: &StedTopology,
    original: &[Vec<[f32; 3]>],
    decoded: &[Vec<[f32; 3]>],
) -> Distortion {
    assert_eq!(
        original.len(),
        decoded.len(),
        "distortion: original has {} frames, decoded {}",
        original.len(),
        decoded.len()
    );
    for (f, (o, d)) in original.iter().zip(decoded).enumerate() {
        assert!(
            o.len() == topo.n && d.len() == topo.n,
            "distortion: frame {f} has {} original and {} decoded vertices, expected {}",
            o.len(),
            d.len(),
            topo.n
        );
    }
    let kg = kg_error(original, decoded);
    let s = topo.sted(original, decoded);
    let diag = original.first().map_or(0.0, |f| bbox_diagonal(f));
    let (max_abs, rms_abs) = vertex_errors(original, decoded);
    let rel = |x: f64| {
        if x == 0.0 {
            0.0
        } else if diag > 0.0 {
            x / diag
        } else {
            f64::INFINITY
        }
    };
    Distortion {
        kg,
        sted: s.sted,
        sted_s: s.spatial,
        sted_t: s.temporal,
        max_error: rel(max_abs),
        rms_error: rel(rms_abs),
    }
}
