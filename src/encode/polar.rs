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
        if let Some(u) = newton(j) {
            let p = u.transpose() * j;
            return (u, (p + p.transpose()) * 0.5);
        }
    }
    polar_svd(j)
}

fn newton(j: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let mut x = *j;
    for it in 0..30 {
        let inv_t = x.try_inverse()?.transpose();
        // Frobenius scaling for the first iterations; unscaled near convergence
        let g = if it < 6 {
            (inv_t.norm() / x.norm()).sqrt()
        } else {
            1.0
        };
        let next = (x * g + inv_t / g) * 0.5;
        let d = (next - x).norm();
        x = next;
        // quadratic convergence: once a step is below 1e-7 the next error is ~1e-14
        if d < 1e-7 {
            let inv_t = x.try_inverse()?.transpose();
            return Some((x + inv_t) * 0.5);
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
    fn near_singular_and_singular() {
        check(Matrix3::from_diagonal(&Vector3::new(1.0, 1e-9, 1.0)));
        check(Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0));
        check(Matrix3::zeros());
    }
}
