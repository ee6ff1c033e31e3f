//! Deformation gradients, DESIGN.md §2 step 1: per triangle J = Ṽ V⁻¹ with the fourth point
//! v3 = v0 + n̂ (unit normal) on both frames, so J maps the reference triangle's edges and its
//! normal onto the target's.

// Lane loops index several per-lane arrays by the same lane number.
#![allow(clippy::needless_range_loop)]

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

/// Triangles batched in SIMD lanes: `corners[c][d][lane]` is coordinate d of corner c.
pub type Corners<const L: usize> = [[[f64; L]; 3]; 3];
/// One 3 × 3 matrix per lane, row-major: `m[3 * row + col][lane]`.
pub type Mat3Lanes<const L: usize> = [[f64; L]; 9];

/// Per lane: edge vectors a = p1 − p0, b = p2 − p0, their cross product n, its length |n|
/// (twice the area), and whether the triangle is usable (finite, quality ≥ [`MIN_QUALITY`]).
struct Edges<const L: usize> {
    a: [[f64; L]; 3],
    b: [[f64; L]; 3],
    n: [[f64; L]; 3],
    len: [f64; L],
    good: [bool; L],
}

#[inline(always)]
fn edges<const L: usize>(p: &Corners<L>) -> Edges<L> {
    let mut e = Edges {
        a: [[0.0; L]; 3],
        b: [[0.0; L]; 3],
        n: [[0.0; L]; 3],
        len: [0.0; L],
        good: [false; L],
    };
    for l in 0..L {
        let a = [0, 1, 2].map(|d| p[1][d][l] - p[0][d][l]);
        let b = [0, 1, 2].map(|d| p[2][d][l] - p[0][d][l]);
        let ba = [0, 1, 2].map(|d| b[d] - a[d]);
        let s = a[0] * a[0]
            + a[1] * a[1]
            + a[2] * a[2]
            + b[0] * b[0]
            + b[1] * b[1]
            + b[2] * b[2]
            + ba[0] * ba[0]
            + ba[1] * ba[1]
            + ba[2] * ba[2];
        let n = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        // quality = 4√3 · (len / 2) / s
        e.good[l] = len.is_finite()
            && s.is_finite()
            && len > 0.0
            && 2.0 * 3f64.sqrt() * len >= MIN_QUALITY * s;
        for d in 0..3 {
            e.a[d][l] = a[d];
            e.b[d][l] = b[d];
            e.n[d][l] = n[d];
        }
        e.len[l] = len;
    }
    e
}

/// J = Ṽ V⁻¹ from `reference` to `target` in every lane, with a flag per lane that is false
/// where either triangle is degenerate (quality below [`MIN_QUALITY`]; V⁻¹ does not exist or
/// is meaningless) or J is not finite; those lanes hold the identity.
/// V = [a, b, n̂] has det V = |a × b| and V⁻¹ = [b × n̂, n̂ × a, a × b]ᵀ / |a × b|, so J is the
/// sum of three outer products and no general 3 × 3 inverse is needed. Written over lanes so
/// the encoder's batched analysis vectorizes it; each lane computes exactly what L = 1 does.
#[inline(always)]
pub fn deformation_gradients<const L: usize>(
    reference: &Corners<L>,
    target: &Corners<L>,
) -> (Mat3Lanes<L>, [bool; L]) {
    let p = edges(reference);
    let q = edges(target);
    let mut j = [[0.0; L]; 9];
    let mut ok = [false; L];
    for l in 0..L {
        let il = 1.0 / p.len[l];
        let nh = [0, 1, 2].map(|d| p.n[d][l] * il);
        let (a, b) = ([0, 1, 2].map(|d| p.a[d][l]), [0, 1, 2].map(|d| p.b[d][l]));
        // rows of V⁻¹
        let r1 = [
            (b[1] * nh[2] - b[2] * nh[1]) * il,
            (b[2] * nh[0] - b[0] * nh[2]) * il,
            (b[0] * nh[1] - b[1] * nh[0]) * il,
        ];
        let r2 = [
            (nh[1] * a[2] - nh[2] * a[1]) * il,
            (nh[2] * a[0] - nh[0] * a[2]) * il,
            (nh[0] * a[1] - nh[1] * a[0]) * il,
        ];
        let itl = 1.0 / q.len[l];
        let mut finite = true;
        for row in 0..3 {
            let (ta, tb, tn) = (q.a[row][l], q.b[row][l], q.n[row][l] * itl);
            for col in 0..3 {
                let x = ta * r1[col] + tb * r2[col] + tn * nh[col];
                finite &= x.is_finite();
                j[3 * row + col][l] = x;
            }
        }
        ok[l] = p.good[l] && q.good[l] && finite;
        if !ok[l] {
            for (k, x) in j.iter_mut().enumerate() {
                x[l] = if k % 4 == 0 { 1.0 } else { 0.0 };
            }
        }
    }
    (j, ok)
}

/// J = Ṽ V⁻¹ of one triangle (see [`deformation_gradients`]), or None where either triangle
/// is degenerate.
pub fn deformation_gradient(
    reference: &[Vector3<f64>; 3],
    target: &[Vector3<f64>; 3],
) -> Option<Matrix3<f64>> {
    let lanes = |p: &[Vector3<f64>; 3]| -> Corners<1> { p.map(|c| [[c.x], [c.y], [c.z]]) };
    let (j, ok) = deformation_gradients(&lanes(reference), &lanes(target));
    ok[0].then(|| Matrix3::from_fn(|r, c| j[3 * r + c][0]))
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
