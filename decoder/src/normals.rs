//! Area-weighted vertex normals: the NORMAL attribute of written meshes and the per-frame
//! normals engines ask the decoder for (computed on the glTF triangles, so split vertices keep
//! hard edges).

/// Unit vertex normals: the sum of the incident triangles' cross products (each proportional to
/// twice the triangle's area times its unit normal), normalized. Accumulated in f64. Vertices
/// with no non-degenerate incident triangle get `+Z`, so the result is always unit length
/// (the glTF validator checks that). Triangles with an out-of-range index are skipped.
pub fn vertex_normals(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let n = positions.len();
    let mut acc = vec![[0f64; 3]; n];
    let p = |i: u32| {
        let v = positions[i as usize];
        [v[0] as f64, v[1] as f64, v[2] as f64]
    };
    for t in triangles {
        if t.iter().any(|&i| i as usize >= n) {
            continue;
        }
        let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
        let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let cr = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        if !cr.iter().all(|x| x.is_finite()) {
            continue;
        }
        for &i in t {
            let s = &mut acc[i as usize];
            s[0] += cr[0];
            s[1] += cr[1];
            s[2] += cr[2];
        }
    }
    acc.iter()
        .map(|s| {
            let len = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
            if len.is_finite() && len > 1e-300 {
                let u = [
                    (s[0] / len) as f32,
                    (s[1] / len) as f32,
                    (s[2] / len) as f32,
                ];
                if u.iter().all(|x| x.is_finite()) {
                    return u;
                }
            }
            [0.0, 0.0, 1.0]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_quad_and_isolated_vertex() {
        let p = [
            [0., 0., 0.],
            [1., 0., 0.],
            [1., 1., 0.],
            [0., 1., 0.],
            [5., 5., 5.],
        ];
        let n = vertex_normals(&p, &[[0, 1, 2], [0, 2, 3], [0, 0, 1]]);
        for v in &n {
            assert_eq!(*v, [0.0, 0.0, 1.0]);
        }
    }

    #[test]
    fn unit_length() {
        let p = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]];
        let n = vertex_normals(&p, &[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]);
        for v in &n {
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-6);
        }
    }
}
