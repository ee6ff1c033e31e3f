//! Deformation gradients, DESIGN.md §2 step 1: per triangle J = Ṽ V⁻¹ with the fourth point
//! v3 = v0 + n̂ (unit normal) on both frames, so J maps the reference triangle's edges and its
//! normal onto the target's.

use nalgebra::{Matrix3, Vector3};

/// Triangle quality 4√3·A / Σ|e|² ∈ [0, 1] (1: equilateral, 0: collapsed).
pub fn quality(p: &[Vector3<f64>; 3]) -> f64 {
    let (e0, e1, e2) = (p[1] - p[0], p[2] - p[1], p[0] - p[2]);
    let s = e0.norm_squared() + e1.norm_squared() + e2.norm_squared();
    if s <= 0.0 {
        return 0.0;
    }
    let a = 0.5 * e0.cross(&(p[2] - p[0])).norm();
    (4.0 * 3f64.sqrt() * a / s).clamp(0.0, 1.0)
}

/// Below this quality a triangle's frame cannot be inverted reliably.
pub const MIN_QUALITY: f64 = 1e-4;

/// Edge vectors a = p1 − p0, b = p2 − p0, their cross product and its length (twice the area).
type Edges = (Vector3<f64>, Vector3<f64>, Vector3<f64>, f64);

/// The [`Edges`] of a triangle, or `None` when its quality is below [`MIN_QUALITY`] or anything
/// is not finite.
fn edges(p: &[Vector3<f64>; 3]) -> Option<Edges> {
    let (a, b) = (p[1] - p[0], p[2] - p[0]);
    let s = a.norm_squared() + b.norm_squared() + (b - a).norm_squared();
    let n = a.cross(&b);
    let len = n.norm();
    // quality = 4√3 · (len / 2) / s
    let good =
        len.is_finite() && s.is_finite() && len > 0.0 && 2.0 * 3f64.sqrt() * len >= MIN_QUALITY * s;
    good.then_some((a, b, n, len))
}

/// J = Ṽ V⁻¹ from `reference` to `target`, or None where either triangle is degenerate
/// (quality below [`MIN_QUALITY`]) and V⁻¹ does not exist or is meaningless.
/// V = [a, b, n̂] has det V = |a × b| and V⁻¹ = [b × n̂, n̂ × a, a × b]ᵀ / |a × b|, so no general
/// 3 × 3 inverse is needed.
pub fn deformation_gradient(
    reference: &[Vector3<f64>; 3],
    target: &[Vector3<f64>; 3],
) -> Option<Matrix3<f64>> {
    let (a, b, n, len) = edges(reference)?;
    let (ta, tb, tn, tlen) = edges(target)?;
    let nh = n / len;
    let inv = Matrix3::from_rows(&[
        b.cross(&nh).transpose(),
        nh.cross(&a).transpose(),
        n.transpose(),
    ]) / len;
    let vt = Matrix3::from_columns(&[ta, tb, tn / tlen]);
    let j = vt * inv;
    j.iter().all(|x| x.is_finite()).then_some(j)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_of_a_rotation_and_scale() {
        let p = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
        ];
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3).into_inner();
        let a = r * Matrix3::from_diagonal(&Vector3::new(2.0, 2.0, 1.0));
        let q = p.map(|x| a * x + Vector3::new(5.0, 1.0, 0.0));
        let j = deformation_gradient(&p, &q).unwrap();
        // in-plane part equals a; the normal maps to the unit normal
        assert!((j * Vector3::x() - a * Vector3::x()).norm() < 1e-12);
        assert!((j * Vector3::y() - a * Vector3::y()).norm() < 1e-12);
        assert!((j * Vector3::z() - Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn degenerate_triangles_give_none() {
        let p = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(2.0, 0.0, 0.0),
        ];
        let q = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
        ];
        assert!(deformation_gradient(&p, &q).is_none());
        assert!(deformation_gradient(&q, &p).is_none());
        assert!((quality(&q) - 4.0 * 3f64.sqrt() * 0.5 / 4.0).abs() < 1e-12);
    }
}
