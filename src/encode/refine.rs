//! Analysis-by-synthesis refinement of one frame's coefficients (issue #5, item 4).
//!
//! The projection fits the coefficients to the target's per-triangle functions f*, but the
//! decoder does not show those functions: it shows the Poisson solve of the synthesized
//! gradients, which are smooth (f̃ = C H r) and need not be integrable. Here the coefficients
//! are corrected by what the decoder's own reconstruction misses: with x(r) the positions the
//! decoder would restore ([`Reconstructor::trial_positions`]) and f(x) the functions of the
//! reference → x gradients,
//!
//!   r ← r + α · P(f* − f(x(r)))
//!
//! (P the projector), accepted only while the edge error of the solved positions,
//! E = Σ_j w_j Σ_{edges (a,b) of j} ‖(x_b − x_a) − (y_b − y_a)‖² (w_j the Poisson solve's
//! triangle weights, y the target), falls; α halves on a rise. A fixed point makes the
//! projection of the reconstruction's own gradient error zero. The coefficients stay
//! unquantized; the caller quantizes the result as before, so the stream format is unchanged.

use faer::{Mat, MatRef};
use nalgebra::{Matrix3, Vector3};
use sac_decoder::reconstruct::Reconstructor;

use super::analyse::{analyse_frame, FrameAnalysis};
use super::projection::Projector;
use super::FUNCTIONS;

/// One frame's refinement problem.
pub struct Problem<'a> {
    /// The frame the gradients start from (M'_{i−1} or M'_0), all n vertices.
    pub reference: &'a [[f64; 3]],
    /// The original frame M_i, model units.
    pub target: &'a [[f64; 3]],
    /// Per component, the inverse of the transmitted rigid rotation (the analysis frame).
    pub unrotate: &'a [Matrix3<f64>],
    /// The transmitted rigid rotations, in quanta ([`sac_decoder::reconstruct::FrameData`]).
    pub rotations: &'a [[i32; 3]],
    pub triangles: &'a [[u32; 3]],
    /// The Poisson solve's triangle weights ([`sac_decoder::poisson::triangle_weights`]).
    pub weights: &'a [f64],
    /// f*: the target's functions (m × 9, bad triangles already filled).
    pub functions: MatRef<'a, f64>,
}

/// What a refinement did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Outcome {
    /// Accepted updates.
    pub accepted: usize,
    /// Edge error E of the projection's and of the refined coefficients (model units²).
    pub error_before: f64,
    pub error_after: f64,
}

/// How many updates, and of which functions.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Refinement {
    /// Updates per frame at most (0: the projection as it is).
    pub iterations: usize,
    /// Correct the six stretch functions only, leaving the rotation vector as projected.
    pub stretch_only: bool,
}

/// Halvings of α tried before an iteration gives up.
const HALVINGS: usize = 2;

/// Refine `r` (l × 9, stream units) as `how` says.
pub fn refine(
    recon: &mut Reconstructor,
    projector: &mut Projector,
    problem: &Problem<'_>,
    r: &mut Mat<f64>,
    how: Refinement,
) -> Result<Outcome, String> {
    let (l, m) = (r.nrows(), problem.triangles.len());
    let component = recon.topology.component.clone();
    let mut values = vec![0.0; l * FUNCTIONS];
    let mut trial =
        |recon: &mut Reconstructor, r: &Mat<f64>| -> Result<(Vec<[f64; 3]>, f64), String> {
            for t in 0..FUNCTIONS {
                for k in 0..l {
                    values[t * l + k] = r[(k, t)];
                }
            }
            let x = recon
                .trial_positions(problem.rotations, &values)
                .map_err(|e| e.to_string())?
                .to_vec();
            let e = edge_error(&x, problem.target, problem.triangles, problem.weights);
            Ok((x, e))
        };
    let (mut x, mut e) = trial(recon, r)?;
    let mut out = Outcome {
        error_before: e,
        error_after: e,
        ..Default::default()
    };
    let mut fx = Mat::<f64>::zeros(m, FUNCTIONS);
    let mut bad = vec![false; m];
    let mut dr = Mat::<f64>::zeros(l, FUNCTIONS);
    for _ in 0..how.iterations {
        let unrotated: Vec<[f64; 3]> = x
            .iter()
            .zip(&component)
            .map(|(p, &c)| (problem.unrotate[c as usize] * Vector3::from(*p)).into())
            .collect();
        analyse_frame(FrameAnalysis {
            reference: problem.reference,
            target: &unrotated,
            triangles: problem.triangles,
            functions: fx.as_mut(),
            bad: &mut bad,
        });
        // where the reconstruction is degenerate its functions say nothing: no correction there
        // (nor on the rotation vector when only the stretch is refined)
        for j in 0..m {
            for t in 0..FUNCTIONS {
                fx[(j, t)] = if bad[j] || (t < 3 && how.stretch_only) {
                    0.0
                } else {
                    problem.functions[(j, t)] - fx[(j, t)]
                };
            }
        }
        projector.project(fx.as_ref(), &mut dr);
        let mut alpha = 1.0;
        let mut accepted = false;
        for _ in 0..=HALVINGS {
            let cand = Mat::<f64>::from_fn(l, FUNCTIONS, |k, t| r[(k, t)] + alpha * dr[(k, t)]);
            let (xc, ec) = trial(recon, &cand)?;
            if ec < e {
                (*r, x, e) = (cand, xc, ec);
                accepted = true;
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            break;
        }
        out.accepted += 1;
    }
    out.error_after = e;
    Ok(out)
}

/// E = Σ_j w_j Σ_{edges (a,b) of j} ‖(x_b − x_a) − (y_b − y_a)‖²: zero iff x is y up to a
/// translation per component.
pub fn edge_error(x: &[[f64; 3]], y: &[[f64; 3]], triangles: &[[u32; 3]], weights: &[f64]) -> f64 {
    let d = |v: u32| {
        let (p, q) = (x[v as usize], y[v as usize]);
        Vector3::new(p[0] - q[0], p[1] - q[1], p[2] - q[2])
    };
    triangles
        .iter()
        .zip(weights)
        .map(|(t, w)| {
            let e = t.map(d);
            w * ((e[1] - e[0]).norm_squared()
                + (e[2] - e[1]).norm_squared()
                + (e[0] - e[2]).norm_squared())
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_error_ignores_translation_and_counts_each_edge() {
        let y = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let tri = [[0u32, 1, 2]];
        let shifted: Vec<[f64; 3]> = y.iter().map(|p| [p[0] + 3.0, p[1] - 2.0, p[2]]).collect();
        assert_eq!(edge_error(&shifted, &y, &tri, &[1.0]), 0.0);
        // move vertex 1 by 0.5 in z: edges 0–1 and 1–2 each err by 0.5, edge 2–0 not
        let mut x = y.clone();
        x[1][2] = 0.5;
        let e = edge_error(&x, &y, &tri, &[2.0]);
        assert!((e - 2.0 * (0.25 + 0.25)).abs() < 1e-15, "{e}");
    }
}
