//! Right polar decomposition J = U P with U a proper rotation (det U = +1) and P symmetric.
//! nalgebra's `polar()` is the left form and may return a reflection, so this is written here:
//! scaled Newton iteration (Higham) for the well-conditioned, orientation-preserving case, which
//! is almost every triangle, and an SVD otherwise, where for det J < 0 the smallest singular
//! direction is flipped so U stays proper and P takes the negative eigenvalue.

// Lane loops index several per-lane arrays by the same lane number.
#![allow(clippy::needless_range_loop)]

use nalgebra::Matrix3;

pub use super::gradient::Mat3Lanes;

/// Returns (U, P) with J = U P, Uᵀ U = I, det U = +1, P = Pᵀ.
pub fn polar_right(j: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    if newton_schulz_applies(j) {
        let mut x: Mat3Lanes<1> = std::array::from_fn(|k| [j[(k / 3, k % 3)]]);
        if newton_schulz(&mut x, [true])[0] {
            return from_factor(Matrix3::from_fn(|r, c| x[3 * r + c][0]), j);
        }
    }
    polar_fallback(j)
}

/// Whether J is orientation-preserving and far enough from singular for the iterations:
/// det J > 10⁻⁶ ‖J‖³.
#[inline(always)]
pub fn newton_schulz_applies(j: &Matrix3<f64>) -> bool {
    let det = j.determinant();
    let scale = j.norm();
    det > 1e-6 * scale * scale * scale
}

/// (U, sym(Uᵀ J)) for the rotation U of J's polar decomposition.
#[inline(always)]
pub fn from_factor(u: Matrix3<f64>, j: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let p = u.transpose() * j;
    (u, (p + p.transpose()) * 0.5)
}

/// [`polar_right`] where Newton–Schulz does not apply or failed: scaled Newton for
/// orientation-preserving J, the SVD otherwise.
pub fn polar_fallback(j: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    if newton_schulz_applies(j) {
        if let Some(u) = newton(j) {
            return from_factor(u, j);
        }
    }
    polar_svd(j)
}

/// Newton–Schulz iteration X ← X + X (I − XᵀX) / 2 in every lane where `active`: multiplications
/// only, no inverse, square root or division. It converges quadratically to the orthogonal
/// polar factor while ‖I − XᵀX‖ < 1; a lane is given up (false in the result) once
/// ‖I − XᵀX‖_F ≥ 1/2 (or NaN), which is rare: the encoder takes gradients between consecutive
/// frames with the rigid motion removed. Callers pass only orientation-preserving J (see
/// [`newton_schulz_applies`]), so the factor reached is a proper rotation. Lanes that
/// converge early keep stepping until all have (a step at an orthogonal X changes it by
/// rounding only), so a lane's result depends on its batch only in the last bits.
#[inline(always)]
pub fn newton_schulz<const L: usize>(x: &mut Mat3Lanes<L>, active: [bool; L]) -> [bool; L] {
    let mut live = active;
    let mut done = [false; L];
    for _ in 0..12 {
        let mut e2 = [0.0; L];
        let mut e = [[0.0; L]; 6];
        for l in 0..L {
            // E = I − XᵀX is symmetric: six dot products of X's columns (xx yy zz xy xz yz)
            let col = |c: usize| [x[c][l], x[3 + c][l], x[6 + c][l]];
            let (c0, c1, c2) = (col(0), col(1), col(2));
            let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
            let s = [
                1.0 - dot(c0, c0),
                1.0 - dot(c1, c1),
                1.0 - dot(c2, c2),
                -dot(c0, c1),
                -dot(c0, c2),
                -dot(c1, c2),
            ];
            e2[l] = s[0] * s[0]
                + s[1] * s[1]
                + s[2] * s[2]
                + 2.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5]);
            for k in 0..6 {
                e[k][l] = s[k];
            }
        }
        let mut all = true;
        for l in 0..L {
            // `<` is false for NaN
            live[l] &= e2[l] < 0.25;
            if !live[l] {
                // keep the arithmetic of the other lanes away from overflow
                for (k, v) in x.iter_mut().enumerate() {
                    v[l] = if k % 4 == 0 { 1.0 } else { 0.0 };
                }
                for v in e.iter_mut() {
                    v[l] = 0.0;
                }
            }
        }
        for l in 0..L {
            let em = [
                [e[0][l], e[3][l], e[4][l]],
                [e[3][l], e[1][l], e[5][l]],
                [e[4][l], e[5][l], e[2][l]],
            ];
            for r in 0..3 {
                let xr = [x[3 * r][l], x[3 * r + 1][l], x[3 * r + 2][l]];
                for c in 0..3 {
                    x[3 * r + c][l] +=
                        (xr[0] * em[0][c] + xr[1] * em[1][c] + xr[2] * em[2][c]) * 0.5;
                }
            }
            // the step just taken leaves an error near ¾‖E‖² ≤ 1e-16
            done[l] |= live[l] && e2[l] < 1e-16;
            all &= done[l] || !live[l];
        }
        if all {
            break;
        }
    }
    std::array::from_fn(|l| live[l] && done[l])
}

/// X⁻ᵀ = cof(X) / det X, the cofactor columns being cross products of X's columns; `None`
/// unless det X is finite and positive (it stays positive along the Newton iteration when
/// det J > 0, so anything else means J was too close to singular).
#[inline]
fn inverse_transpose(x: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let (c0, c1, c2) = (x.column(0), x.column(1), x.column(2));
    let (k0, k1, k2) = (c1.cross(&c2), c2.cross(&c0), c0.cross(&c1));
    let det = c0.dot(&k0);
    if !(det.is_finite() && det > 0.0) {
        return None;
    }
    Some(Matrix3::from_columns(&[k0, k1, k2]) * (1.0 / det))
}

/// Scaled Newton iteration X ← (g X + X⁻ᵀ / g) / 2 (Higham), g = (‖X⁻ᵀ‖/‖X‖)^½ (Frobenius)
/// in the first steps. Convergence is quadratic, so once a step changes X by less than 1e-6
/// one more unscaled step leaves an error near 1e-12 and the loop ends there.
fn newton(j: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let mut x = *j;
    for it in 0..30 {
        let inv_t = inverse_transpose(&x)?;
        let g = if it < 4 {
            (inv_t.norm_squared() / x.norm_squared()).sqrt().sqrt()
        } else {
            1.0
        };
        let next = (x * g + inv_t * (1.0 / g)) * 0.5;
        let d2 = (next - x).norm_squared();
        x = next;
        if d2 < 1e-12 {
            return Some((x + inverse_transpose(&x)?) * 0.5);
        }
    }
    Some(x)
}

/// SVD-based fallback; handles singular and orientation-reversing J.
pub fn polar_svd(j: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let svd = j.svd(true, true);
    let (w, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let mut s = svd.singular_values;
    let mut d = Matrix3::identity();
    if (w * vt).determinant() < 0.0 {
        // flip the direction of the smallest singular value
        let mut k = 0;
        for i in 1..3 {
            if s[i] < s[k] {
                k = i;
            }
        }
        d[(k, k)] = -1.0;
        s[k] = -s[k];
    }
    let u = w * d * vt;
    let v = vt.transpose();
    let p = v * Matrix3::from_diagonal(&s) * vt;
    (u, (p + p.transpose()) * 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    fn check(j: Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
        let (u, p) = polar_right(&j);
        assert!(
            (u * p - j).norm() < 1e-10 * (1.0 + j.norm()),
            "J = UP fails for {j}"
        );
        assert!((u.transpose() * u - Matrix3::identity()).norm() < 1e-10);
        assert!((u.determinant() - 1.0).abs() < 1e-10);
        assert!((p - p.transpose()).norm() < 1e-12);
        (u, p)
    }

    #[test]
    fn rotation_times_stretch() {
        let r = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, -0.5)),
            1.1,
        )
        .into_inner();
        let s = Matrix3::new(1.5, 0.2, 0.0, 0.2, 0.8, 0.1, 0.0, 0.1, 1.0);
        let (u, p) = check(r * s);
        assert!((u - r).norm() < 1e-10);
        assert!((p - s).norm() < 1e-10);
    }

    #[test]
    fn identity_and_pure_rotation() {
        let (u, p) = check(Matrix3::identity());
        assert!(
            (u - Matrix3::identity()).norm() < 1e-14 && (p - Matrix3::identity()).norm() < 1e-14
        );
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 3.1).into_inner();
        let (u, _) = check(r);
        assert!((u - r).norm() < 1e-10);
    }

    #[test]
    fn reflection_gives_proper_rotation_and_negative_stretch() {
        let j = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
        let (_, p) = check(j);
        assert!(p.symmetric_eigenvalues().iter().any(|&e| e < 0.0));
        let j = Rotation3::from_axis_angle(&Vector3::x_axis(), 0.4).into_inner()
            * Matrix3::from_diagonal(&Vector3::new(-2.0, 1.0, 0.5));
        check(j);
    }

    #[test]
    fn newton_schulz_and_newton_agree_with_the_svd() {
        let r = Rotation3::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8)),
            1.2,
        );
        for stretch in [0.02f64, 0.1, 0.6, 3.0] {
            let s = Matrix3::new(
                1.0 + stretch,
                0.3 * stretch,
                0.0,
                0.3 * stretch,
                1.0,
                -0.2 * stretch,
                0.0,
                -0.2 * stretch,
                1.0 - 0.5 * stretch.min(1.5),
            );
            let j = r.into_inner() * s;
            // small stretches take the Newton–Schulz path, large ones the scaled Newton path
            assert_eq!(
                newton_schulz(&mut std::array::from_fn(|k| [j[(k / 3, k % 3)]]), [true])[0],
                stretch <= 0.2,
                "stretch {stretch}"
            );
            let (u, p) = check(j);
            let (us, ps) = polar_svd(&j);
            assert!(
                (u - us).norm() < 1e-9 && (p - ps).norm() < 1e-9,
                "stretch {stretch}"
            );
        }
    }

    #[test]
    fn near_singular_and_singular() {
        check(Matrix3::from_diagonal(&Vector3::new(1.0, 1e-9, 1.0)));
        check(Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0));
        check(Matrix3::zeros());
    }
}
