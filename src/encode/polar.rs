//! Right polar decomposition J = U P with U a proper rotation (det U = +1) and P symmetric.
//! nalgebra's `polar()` is the left form and may return a reflection, so this is written here:
//! scaled Newton iteration (Higham) for the well-conditioned, orientation-preserving case, which
//! is almost every triangle, and an SVD otherwise, where for det J < 0 the smallest singular
//! direction is flipped so U stays proper and P takes the negative eigenvalue.

use nalgebra::Matrix3;

/// Returns (U, P) with J = U P, Uᵀ U = I, det U = +1, P = Pᵀ.
pub fn polar_right(j: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let det = j.determinant();
    let scale = j.norm();
    if det > 1e-6 * scale * scale * scale {
        if let Some(u) = newton_schulz(j).or_else(|| newton(j)) {
            let p = u.transpose() * j;
            return (u, (p + p.transpose()) * 0.5);
        }
    }
    polar_svd(j)
}

/// Newton–Schulz iteration X ← X + X (I − XᵀX) / 2: multiplications only, no inverse, square
/// root or division. It converges quadratically to the orthogonal polar factor while
/// ‖I − XᵀX‖ < 1; it is used when ‖I − JᵀJ‖_F < 1/2, which is the common case (the encoder
/// takes gradients between consecutive frames with the rigid motion removed), and returns
/// `None` otherwise (then the scaled Newton iteration runs).
fn newton_schulz(j: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let mut x = *j;
    for _ in 0..12 {
        let e = Matrix3::identity() - x.transpose() * x;
        let e2 = e.norm_squared();
        // also catches NaN
        if e2.partial_cmp(&0.25) != Some(std::cmp::Ordering::Less) {
            return None;
        }
        x += x * e * 0.5;
        // the step just taken leaves an error near ¾‖E‖² ≤ 1e-16
        if e2 < 1e-16 {
            return Some(x);
        }
    }
    None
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
                newton_schulz(&j).is_some(),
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
