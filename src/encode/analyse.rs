//! Per-triangle analysis of one frame (DESIGN.md §2 steps 1–2): the deformation gradient from
//! the restored reference frame to the target, its right polar decomposition J = U P, and the
//! nine functions of the triangle: the log-map rotation vector of U and the stretch P − I.
//!
//! Triangles go through in batches of [`LANES`]: gathering the corners, the gradient and the
//! Newton–Schulz iteration are written over lanes and compiled for the machine's SIMD width
//! (pulp dispatch), which is where the encoder spent most of its per-frame time. Lanes that
//! need the scaled Newton iteration or the SVD, and the log map (an atan2), run one at a time.

// Lane loops index several per-lane arrays by the same lane number.
#![allow(clippy::needless_range_loop)]

use faer::MatMut;
use nalgebra::Matrix3;
use sac_decoder::rotation::log_map;

use super::gradient::{deformation_gradients, Corners, Mat3Lanes};
use super::polar::{from_factor, newton_schulz, polar_fallback};
use super::{MAX_ROTATION, MAX_STRETCH};

/// Triangles per batch (four f64 lanes fill an AVX2 register).
pub const LANES: usize = 4;

/// The functions of every triangle for one frame pair.
pub struct FrameAnalysis<'a> {
    /// Positions the gradients start from (the restored reference frame).
    pub reference: &'a [[f64; 3]],
    /// Positions they map to: the target frame with each component's rigid rotation removed.
    pub target: &'a [[f64; 3]],
    pub triangles: &'a [[u32; 3]],
    /// Output, triangles × 9: ω (radians, 3), then P − I as xx yy zz xy xz yz, clamped to
    /// ±[`MAX_STRETCH`]. Rows of `bad` triangles are left as they were.
    pub functions: MatMut<'a, f64>,
    /// Output: true where the triangle is degenerate in either frame, turns past
    /// [`MAX_ROTATION`], or inverts (det P ≤ 0): its functions must come from elsewhere.
    pub bad: &'a mut [bool],
}

impl pulp::WithSimd for FrameAnalysis<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let FrameAnalysis {
            reference,
            target,
            triangles,
            mut functions,
            bad,
        } = self;
        let m = triangles.len();
        let mut start = 0;
        while start < m {
            // a short last batch repeats its last triangle in the spare lanes
            // (plain loops: closures here would not inherit the SIMD target features)
            let mut p: Corners<LANES> = [[[0.0; LANES]; 3]; 3];
            let mut q: Corners<LANES> = [[[0.0; LANES]; 3]; 3];
            for l in 0..LANES {
                let t = triangles[(start + l).min(m - 1)];
                for c in 0..3 {
                    let (a, b) = (reference[t[c] as usize], target[t[c] as usize]);
                    for d in 0..3 {
                        p[c][d][l] = a[d];
                        q[c][d][l] = b[d];
                    }
                }
            }
            let (j, ok) = deformation_gradients(&p, &q);
            let mut u: Mat3Lanes<LANES> = j;
            let converged = newton_schulz(&mut u, applies(&j, ok));
            // the common case in lanes: Newton–Schulz converged, the rotation is small enough
            // for the series of [`small_log`], and P is positive definite
            let mut fast = [false; LANES];
            let mut out = [[0.0; LANES]; 9];
            for l in 0..LANES {
                let e = |x: &Mat3Lanes<LANES>, r: usize, c: usize| x[3 * r + c][l];
                // P = sym(Uᵀ J), entries xx yy zz xy xz yz
                let pe = |r: usize, c: usize| {
                    let a = e(&u, 0, r) * e(&j, 0, c)
                        + e(&u, 1, r) * e(&j, 1, c)
                        + e(&u, 2, r) * e(&j, 2, c);
                    let b = e(&u, 0, c) * e(&j, 0, r)
                        + e(&u, 1, c) * e(&j, 1, r)
                        + e(&u, 2, c) * e(&j, 2, r);
                    (a + b) * 0.5
                };
                let p = [pe(0, 0), pe(1, 1), pe(2, 2), pe(0, 1), pe(0, 2), pe(1, 2)];
                let det = p[0] * (p[1] * p[2] - p[5] * p[5]) - p[3] * (p[3] * p[2] - p[5] * p[4])
                    + p[4] * (p[3] * p[5] - p[1] * p[4]);
                let v = [
                    e(&u, 2, 1) - e(&u, 1, 2),
                    e(&u, 0, 2) - e(&u, 2, 0),
                    e(&u, 1, 0) - e(&u, 0, 1),
                ];
                let cos = (e(&u, 0, 0) + e(&u, 1, 1) + e(&u, 2, 2) - 1.0) * 0.5;
                let sin2 = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) * 0.25;
                fast[l] = converged[l] && det > 0.0 && cos > 0.0 && sin2 < SMALL_SIN2;
                let k = small_log(sin2);
                for d in 0..3 {
                    out[d][l] = v[d] * k;
                }
                let one = [1.0, 1.0, 1.0, 0.0, 0.0, 0.0];
                for x in 0..6 {
                    out[3 + x][l] = (p[x] - one[x]).clamp(-MAX_STRETCH, MAX_STRETCH);
                }
            }
            for l in 0..LANES.min(m - start) {
                let t = start + l;
                if fast[l] {
                    bad[t] = false;
                    for (x, o) in out.iter().enumerate() {
                        functions[(t, x)] = o[l];
                    }
                    continue;
                }
                bad[t] = true;
                if !ok[l] {
                    continue;
                }
                let lane = |x: &Mat3Lanes<LANES>| Matrix3::from_fn(|r, c| x[3 * r + c][l]);
                let jm = lane(&j);
                let (rot, pm) = if converged[l] {
                    from_factor(lane(&u), &jm)
                } else {
                    polar_fallback(&jm)
                };
                if let Some(vals) = triangle_functions(&rot, &pm) {
                    bad[t] = false;
                    for (x, v) in vals.iter().enumerate() {
                        functions[(t, x)] = *v;
                    }
                }
            }
            start += LANES;
        }
    }
}

/// The nine functions of one triangle from its polar factors J = U P (one at a time, with the
/// log map's atan2): ω = log U, then P − I clamped to ±[`MAX_STRETCH`]; None where the
/// rotation is past [`MAX_ROTATION`] or P is not positive definite.
pub fn triangle_functions(u: &Matrix3<f64>, p: &Matrix3<f64>) -> Option<[f64; 9]> {
    let w = log_map(u);
    if !(w.norm() <= MAX_ROTATION && p.determinant() > 0.0) {
        return None;
    }
    let s = p - Matrix3::identity();
    let stretch = [
        s[(0, 0)],
        s[(1, 1)],
        s[(2, 2)],
        s[(0, 1)],
        s[(0, 2)],
        s[(1, 2)],
    ];
    let mut out = [0.0; 9];
    out[..3].copy_from_slice(w.as_slice());
    for (o, v) in out[3..].iter_mut().zip(stretch) {
        *o = v.clamp(-MAX_STRETCH, MAX_STRETCH);
    }
    Some(out)
}

/// sin²θ below which [`small_log`] applies (θ < 14.4°).
const SMALL_SIN2: f64 = 1.0 / 16.0;

/// Terms of the series asin(x)/x = Σ a_k x^{2k}, a_k = C(2k, k) / (4^k (2k + 1)): at
/// x² < 1/16 the 14th term is below 10⁻¹⁸.
const ASIN_TERMS: usize = 14;
const ASIN_SERIES: [f64; ASIN_TERMS] = {
    let mut a = [0.0; ASIN_TERMS];
    a[0] = 1.0;
    let mut k = 1;
    while k < ASIN_TERMS {
        let kf = k as f64;
        a[k] = a[k - 1] * (2.0 * kf - 1.0) * (2.0 * kf - 1.0) / ((2.0 * kf) * (2.0 * kf + 1.0));
        k += 1;
    }
    a
};

/// θ / (2 sin θ) for a rotation with cos θ > 0 and sin²θ < [`SMALL_SIN2`], so that
/// ω = v · θ / (2 sin θ) with v the antisymmetric part (R₂₁ − R₁₂, …) is the log map
/// ([`log_map`] computes the same through atan2). Here θ = asin(sin θ): a Horner series in
/// sin²θ with plain multiplies and adds, so it runs in SIMD lanes.
#[inline(always)]
fn small_log(sin2: f64) -> f64 {
    let mut a = ASIN_SERIES[ASIN_TERMS - 1];
    for k in (0..ASIN_TERMS - 1).rev() {
        a = ASIN_SERIES[k] + sin2 * a;
    }
    0.5 * a
}

/// Lanes where Newton–Schulz may start: J usable and det J > 10⁻⁶ ‖J‖³ (orientation-preserving,
/// far from singular), as [`super::polar::newton_schulz_applies`] decides for one matrix.
#[inline(always)]
fn applies(j: &Mat3Lanes<LANES>, ok: [bool; LANES]) -> [bool; LANES] {
    std::array::from_fn(|l| {
        let e = |k: usize| j[k][l];
        let det = e(0) * (e(4) * e(8) - e(5) * e(7)) - e(1) * (e(3) * e(8) - e(5) * e(6))
            + e(2) * (e(3) * e(7) - e(4) * e(6));
        let scale = (0..9).map(|k| e(k) * e(k)).sum::<f64>().sqrt();
        ok[l] && det > 1e-6 * scale * scale * scale
    })
}

/// Fills `functions` and `bad` for one frame pair (see [`FrameAnalysis`]).
pub fn analyse_frame(analysis: FrameAnalysis<'_>) {
    pulp::Arch::new().dispatch(analysis);
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use sac_decoder::rotation::exp_map;

    #[test]
    fn the_small_angle_series_is_the_log_map() {
        for &t in &[0.0, 1e-9, 1e-5, 0.01, 0.1, 0.2, 0.25] {
            let w = Vector3::new(0.6, -0.48, 0.64) * t;
            let r = exp_map(w);
            let v = Vector3::new(
                r[(2, 1)] - r[(1, 2)],
                r[(0, 2)] - r[(2, 0)],
                r[(1, 0)] - r[(0, 1)],
            );
            let sin2 = v.norm_squared() * 0.25;
            assert!(sin2 < SMALL_SIN2);
            let fast = v * small_log(sin2);
            assert!(
                (fast - log_map(&r)).norm() <= 1e-15,
                "θ = {t}: {fast} vs {}",
                log_map(&r)
            );
            assert!((fast - w).norm() <= 1e-14, "θ = {t}");
        }
    }

    /// The batched path (lanes, series log) against the one-triangle path (polar_right,
    /// log_map) on triangles that take every branch: small and large rotations, small and
    /// large stretch, collapsed triangles, and a short last batch.
    #[test]
    fn batched_analysis_matches_the_scalar_path() {
        let reference: Vec<[f64; 3]> = (0..40)
            .map(|i| {
                let x = i as f64;
                [x.sin() * 2.0 + 0.1 * x, (0.7 * x).cos() * 1.5, 0.3 * x]
            })
            .collect();
        let triangles: Vec<[u32; 3]> = (0..38u32).map(|i| [i, i + 1, i + 2]).collect();
        // per-vertex motions: a rotation growing along the strip, a stretch, a strong scale
        let target: Vec<[f64; 3]> = reference
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let r = exp_map(Vector3::new(0.1, 0.2, 0.3) * (i as f64 / 40.0));
                let q = r * Vector3::from(*p);
                // vertices 25–29 double their distance: Newton–Schulz gives up there
                let k = if (25..30).contains(&i) { 2.0 } else { 1.0 };
                [q.x * k, q.y * k, q.z * 1.1 * k]
            })
            .collect();
        let mut target = target;
        target[20] = target[19]; // collapses triangles 18–20
        let m = triangles.len();
        let mut f = faer::Mat::<f64>::zeros(m, 9);
        let mut bad = vec![false; m];
        analyse_frame(FrameAnalysis {
            reference: &reference,
            target: &target,
            triangles: &triangles,
            functions: f.as_mut(),
            bad: &mut bad,
        });
        let (mut fast, mut slow) = (0, 0);
        for (t, tri) in triangles.iter().enumerate() {
            let p = tri.map(|v| Vector3::from(reference[v as usize]));
            let q = tri.map(|v| Vector3::from(target[v as usize]));
            let expect = crate::encode::gradient::deformation_gradient(&p, &q).and_then(|j| {
                let (u, pm) = crate::encode::polar::polar_right(&j);
                triangle_functions(&u, &pm)
            });
            match expect {
                None => assert!(bad[t], "triangle {t} should be bad"),
                Some(e) => {
                    assert!(!bad[t], "triangle {t} should be good");
                    let angle = Vector3::new(e[0], e[1], e[2]).norm();
                    if angle < 0.2 {
                        fast += 1;
                    } else {
                        slow += 1;
                    }
                    for (x, ex) in e.iter().enumerate() {
                        let ex = if x < 3 {
                            *ex
                        } else {
                            ex.clamp(-MAX_STRETCH, MAX_STRETCH)
                        };
                        assert!(
                            (f[(t, x)] - ex).abs() < 1e-12,
                            "triangle {t} function {x}: {} vs {ex}",
                            f[(t, x)]
                        );
                    }
                }
            }
        }
        assert!(bad[18] && bad[19], "collapsed triangles: {bad:?}");
        assert!(
            fast > 5 && slow > 5,
            "both paths taken: {fast} fast, {slow} slow"
        );
    }
}
