//! Rotation vectors (axis · angle, radians) ↔ rotation matrices: the exponential and
//! logarithm maps of SO(3). The log map returns |ω| ≤ π; at exactly π the sign of the axis
//! is chosen deterministically (first non-zero component positive).

// Lane loops index several per-lane arrays by the same lane number.
#![allow(clippy::needless_range_loop)]

use nalgebra::{Matrix3, Vector3};

/// Below this θ² the Rodrigues coefficients come from their series.
pub const SERIES_LIMIT: f64 = 0.25;

/// Rodrigues coefficients (a, b) = (sin θ/θ, (1 − cos θ)/θ²) from θ² (see [`exp_map`]).
#[inline]
pub fn exp_coefficients(t2: f64) -> (f64, f64) {
    if t2 < SERIES_LIMIT {
        exp_series(t2)
    } else {
        let t = t2.sqrt();
        (t.sin() / t, (1.0 - t.cos()) / t2)
    }
}

/// The Taylor series of the Rodrigues coefficients in θ², for θ² < [`SERIES_LIMIT`]: Horner
/// with reciprocal factorials folded at compile time, so no division on the per-triangle path
/// (a divide chain cost more than the rest of the map), and plain multiplies and adds, so the
/// same bits everywhere (and in every SIMD lane of the decoder's batched assembly).
#[inline(always)]
pub fn exp_series(t2: f64) -> (f64, f64) {
    const A: [f64; 7] = [
        1.0,
        1.0 / 6.0,
        1.0 / 120.0,
        1.0 / 5040.0,
        1.0 / 362880.0,
        1.0 / 39916800.0,
        1.0 / 6227020800.0,
    ];
    const B: [f64; 7] = [
        1.0 / 2.0,
        1.0 / 24.0,
        1.0 / 720.0,
        1.0 / 40320.0,
        1.0 / 3628800.0,
        1.0 / 479001600.0,
        1.0 / 87178291200.0,
    ];
    let (mut a, mut b) = (A[6], B[6]);
    for k in (0..6).rev() {
        a = A[k] - t2 * a;
        b = B[k] - t2 * b;
    }
    (a, b)
}

/// Rodrigues' formula R = I + a·[ω]× + b·[ω]×², a = sin θ/θ, b = (1 − cos θ)/θ², written out
/// with [ω]×² = ω ωᵀ − θ² I (this is on the decoder's per-triangle hot path).
/// Below θ = 0.5 rad (most per-frame rotations) a and b come from their Taylor series in θ²,
/// truncated where the next term is below 1e-16 (θ¹⁴/15! < 1e-16): no square root or sincos,
/// so faster and the same bits on every platform whatever its libm.
#[inline]
pub fn exp_map(w: Vector3<f64>) -> Matrix3<f64> {
    let r = exp_map_lanes(&[[w.x], [w.y], [w.z]]);
    Matrix3::from_fn(|i, j| r[3 * i + j][0])
}

/// [`exp_map`] of L rotation vectors at once, `w[d][lane]` → row-major `r[3 * row + col][lane]`:
/// every lane runs exactly the one-vector sequence, so the decoder's batched per-triangle
/// assembly vectorizes it and still gets the same bits. Lanes past the series' range take
/// sin and cos one at a time.
#[inline(always)]
pub fn exp_map_lanes<const L: usize>(w: &[[f64; L]; 3]) -> [[f64; L]; 9] {
    let mut t2 = [0.0; L];
    let mut a = [0.0; L];
    let mut b = [0.0; L];
    let mut near = [true; L];
    let mut far = false;
    for l in 0..L {
        let (x, y, z) = (w[0][l], w[1][l], w[2][l]);
        t2[l] = x * x + y * y + z * z;
        (a[l], b[l]) = exp_series(t2[l]);
        // `<` is false for NaN, which then goes through sin/cos and stays NaN
        near[l] = t2[l] < SERIES_LIMIT;
        far |= !near[l];
    }
    if far {
        for l in 0..L {
            if !near[l] {
                (a[l], b[l]) = exp_coefficients(t2[l]);
            }
        }
    }
    let mut r = [[0.0; L]; 9];
    for l in 0..L {
        let (x, y, z) = (w[0][l], w[1][l], w[2][l]);
        let (a, b) = (a[l], b[l]);
        let d = 1.0 - b * t2[l];
        let (bx, by) = (b * x, b * y);
        let (bxy, bxz, byz) = (bx * y, bx * z, by * z);
        let (ax, ay, az) = (a * x, a * y, a * z);
        let m = [
            d + bx * x,
            bxy - az,
            bxz + ay,
            bxy + az,
            d + by * y,
            byz - ax,
            bxz - ay,
            byz + ax,
            d + b * z * z,
        ];
        for k in 0..9 {
            r[k][l] = m[k];
        }
    }
    r
}

/// Inverse of [`exp_map`] for a proper rotation matrix (det +1, orthonormal).
pub fn log_map(r: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    let c = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let s = 0.5 * v.norm(); // sin θ
    let theta = s.atan2(c);
    if theta < 1e-6 {
        // θ/sinθ ≈ 1 + θ²/6
        return v * (0.5 * (1.0 + theta * theta / 6.0));
    }
    if theta < std::f64::consts::PI - 1e-4 {
        return v * (theta / (2.0 * s));
    }
    // Near π the antisymmetric part vanishes: recover the axis from R + Rᵀ = 2cosθ I + 2(1−cosθ) a aᵀ.
    let b = (r + r.transpose()) * 0.5 - Matrix3::identity() * c;
    let mut col = 0;
    for i in 1..3 {
        if b[(i, i)] > b[(col, col)] {
            col = i;
        }
    }
    let mut a: Vector3<f64> = b.column(col).into_owned();
    let n = a.norm();
    if n == 0.0 {
        return Vector3::zeros();
    }
    a /= n;
    let d = a.dot(&v);
    if d < 0.0 || (d == 0.0 && first_nonzero_negative(&a)) {
        a = -a;
    }
    a * theta
}

fn first_nonzero_negative(a: &Vector3<f64>) -> bool {
    a.iter().find(|x| **x != 0.0).is_some_and(|x| *x < 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn check_roundtrip(w: Vector3<f64>, tol: f64) {
        let r = exp_map(w);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let w2 = log_map(&r);
        assert!((exp_map(w2) - r).norm() < tol, "w={w:?} w2={w2:?}");
        if w.norm() < PI - 1e-3 {
            assert!((w2 - w).norm() < tol, "w={w:?} w2={w2:?}");
        }
    }

    #[test]
    fn exp_log_round_trip_near_zero() {
        for &s in &[0.0, 1e-12, 1e-9, 1e-7, 1e-5, 1e-3, 0.1, 1.0] {
            check_roundtrip(Vector3::new(0.3, -0.5, 0.8).normalize() * s, 1e-12);
        }
    }

    #[test]
    fn exp_log_round_trip_near_pi() {
        let axis = Vector3::new(-0.2, 0.7, 0.4).normalize();
        for &d in &[1e-2, 1e-4, 1e-6, 1e-9, 0.0] {
            let w = axis * (PI - d);
            let r = exp_map(w);
            let w2 = log_map(&r);
            assert!((exp_map(w2) - r).norm() < 1e-9, "d={d}");
            assert!(w2.norm() <= PI + 1e-12);
            if d > 0.0 {
                assert!((w2 - w).norm() < 1e-6, "d={d} w={w:?} w2={w2:?}");
            }
        }
        // exact π about x: R = diag(1,-1,-1)
        let r = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        let w = log_map(&r);
        assert!((w - Vector3::new(PI, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn series_branch_matches_closed_form() {
        for &t in &[1e-8, 1e-3, 0.1, 0.3, 0.4999] {
            let w = Vector3::new(0.6, -0.64, 0.48) * t;
            let th: f64 = w.norm();
            let k = w.cross_matrix();
            let closed =
                Matrix3::identity() + k * (th.sin() / th) + k * k * ((1.0 - th.cos()) / (th * th));
            assert!((exp_map(w) - closed).norm() < 2e-15, "θ = {t}");
        }
    }

    #[test]
    fn known_rotation() {
        let r = exp_map(Vector3::new(0.0, 0.0, PI / 2.0));
        let e = r * Vector3::x();
        assert!((e - Vector3::y()).norm() < 1e-15);
    }
}
