//! Cotangent Laplacian and lumped (barycentric) mass matrix of a triangle mesh.
//!
//! Conventions (Vallet & Lévy 2008, linear finite elements):
//! - stiffness `L` is symmetric positive semi-definite: for an interior edge ij with opposite
//!   angles α, β, `L_ij = −(cot α + cot β)/2`; a boundary edge has one angle only; the diagonal
//!   is `L_ii = −Σ_j L_ij`, so every row sums to zero (up to rounding) and constants are in
//!   the kernel (one zero eigenvalue per connected component);
//! - mass is lumped: each vertex gets one third of the area of each incident triangle.
//!
//! Degenerate triangles: a triangle whose doubled area |e1 × e2| is at most
//! [`DEGENERATE_RELATIVE_AREA`] × (longest edge)² — including exactly zero-area triangles,
//! repeated corners and triangles with non-finite coordinates — contributes nothing to `L`
//! (its cotangents are undefined or ±huge). No cotangent clamping is done otherwise: the
//! linear-FEM stiffness is positive semi-definite for every triangle shape, so obtuse angles
//! (negative cotangents) need no fix for the eigen solver, and clamping would change the
//! operator the encoder and decoder must agree on. The threshold bounds |cot| by about
//! 1/DEGENERATE_RELATIVE_AREA.
//!
//! Assembly is deterministic: triangle order, fixed corner order, a stable sort of the
//! entries by (column, row), and summation in that order.
#![allow(clippy::needless_range_loop)] // index loops are the clearest form for these kernels

use faer::sparse::{SparseColMat, SymbolicSparseColMat};

/// A triangle with doubled area ≤ this × (longest edge)² is treated as degenerate.
pub const DEGENERATE_RELATIVE_AREA: f64 = 1e-12;

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// The three cotangents (at corners 0, 1, 2) of a triangle, or None if it is degenerate.
pub fn triangle_cotangents(p: [[f64; 3]; 3]) -> Option<[f64; 3]> {
    let e0 = sub(p[2], p[1]); // opposite corner 0
    let e1 = sub(p[0], p[2]); // opposite corner 1
    let e2 = sub(p[1], p[0]); // opposite corner 2
    let twice_area = norm(cross(e2, sub(p[2], p[0])));
    let longest = dot(e0, e0).max(dot(e1, e1)).max(dot(e2, e2));
    if !(twice_area.is_finite() && longest.is_finite())
        || twice_area <= DEGENERATE_RELATIVE_AREA * longest
        || longest <= 0.0
    {
        return None;
    }
    // cot at corner k = (u·v)/|u×v| with u, v the two edges leaving corner k; |u×v| = 2·area.
    let c0 = -dot(e1, e2) / twice_area;
    let c1 = -dot(e2, e0) / twice_area;
    let c2 = -dot(e0, e1) / twice_area;
    Some([c0, c1, c2])
}

/// Area of a triangle (0 for non-finite input).
pub fn triangle_area(p: [[f64; 3]; 3]) -> f64 {
    let a = 0.5 * norm(cross(sub(p[1], p[0]), sub(p[2], p[0])));
    if a.is_finite() {
        a
    } else {
        0.0
    }
}

fn corners(positions: &[[f64; 3]], t: &[u32; 3]) -> Option<[[f64; 3]; 3]> {
    let n = positions.len();
    let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
    if a >= n || b >= n || c >= n {
        return None;
    }
    Some([positions[a], positions[b], positions[c]])
}

/// Edge weight given to the edges of a collapsed triangle (cotangent weights are O(1)).
pub const DEGENERATE_WEIGHT: f64 = 1e-8;

/// Cotangent stiffness matrix L (n × n, symmetric positive semi-definite):
/// L_ij = −(cot α_ij + cot β_ij)/2 for an edge ij, L_ii = −Σ_j L_ij.
/// Degenerate triangles contribute only [`DEGENERATE_WEIGHT`] per edge (no NaN). Positions in
/// model units.
/// Triangles with an out-of-range index are ignored. The matrix stores both triangles and
/// the full diagonal (every vertex has a diagonal entry, possibly zero); row indices are
/// sorted within each column.
pub fn cotangent_laplacian(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
) -> SparseColMat<usize, f64> {
    let n = positions.len();
    // (col, row, value) off-diagonal entries, both triangles.
    let mut entries: Vec<(usize, usize, f64)> = Vec::with_capacity(triangles.len() * 6);
    for t in triangles {
        let Some(p) = corners(positions, t) else {
            continue;
        };
        let Some(cot) = triangle_cotangents(p) else {
            // A collapsed triangle has no cotangents; a tiny graph-Laplacian weight keeps its
            // vertices connected, so a vertex that only collapsed triangles touch does not
            // become a spurious component of its own.
            for k in 0..3 {
                let (i, j) = (t[(k + 1) % 3] as usize, t[(k + 2) % 3] as usize);
                if i != j {
                    entries.push((j, i, -DEGENERATE_WEIGHT));
                    entries.push((i, j, -DEGENERATE_WEIGHT));
                }
            }
            continue;
        };
        for k in 0..3 {
            // the edge opposite corner k
            let i = t[(k + 1) % 3] as usize;
            let j = t[(k + 2) % 3] as usize;
            if i == j {
                continue;
            }
            let w = -0.5 * cot[k];
            entries.push((j, i, w));
            entries.push((i, j, w));
        }
    }
    entries.sort_by_key(|e| (e.0, e.1)); // stable: keeps triangle order

    // Off-diagonal sums per vertex (diagonal = −row sum), accumulated in sorted order.
    let mut diag = vec![0.0f64; n];
    let mut col_ptr = Vec::with_capacity(n + 1);
    let mut row_idx = Vec::with_capacity(entries.len() / 2 + n);
    let mut values = Vec::with_capacity(entries.len() / 2 + n);
    // First merge duplicates.
    let mut merged: Vec<(usize, usize, f64)> = Vec::with_capacity(entries.len() / 2 + 1);
    for &(c, r, v) in &entries {
        match merged.last_mut() {
            Some(last) if last.0 == c && last.1 == r => last.2 += v,
            _ => merged.push((c, r, v)),
        }
    }
    for &(c, _r, v) in &merged {
        diag[c] -= v;
    }
    let mut e = 0usize;
    col_ptr.push(0usize);
    for c in 0..n {
        let mut diag_done = false;
        while e < merged.len() && merged[e].0 == c {
            let (_, r, v) = merged[e];
            if !diag_done && r > c {
                row_idx.push(c);
                values.push(diag[c]);
                diag_done = true;
            }
            row_idx.push(r);
            values.push(v);
            e += 1;
        }
        if !diag_done {
            row_idx.push(c);
            values.push(diag[c]);
        }
        col_ptr.push(row_idx.len());
    }
    let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
    SparseColMat::new(symbolic, values)
}

/// Lumped mass: one third of the area of every incident triangle, per vertex (units²).
/// Triangles with an out-of-range index or non-finite corners add nothing.
pub fn lumped_mass(positions: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<f64> {
    let mut mass = vec![0.0f64; positions.len()];
    for t in triangles {
        let Some(p) = corners(positions, t) else {
            continue;
        };
        let a3 = triangle_area(p) / 3.0;
        for &v in t {
            mass[v as usize] += a3;
        }
    }
    // A vertex that only collapsed triangles touch gets a tiny positive mass (1e-8 of the
    // mean) so that M stays positive definite; vertices no triangle references keep 0.
    let total: f64 = mass.iter().sum();
    let floor = 1e-8 * total / positions.len().max(1) as f64;
    let mut used = vec![false; positions.len()];
    for t in triangles {
        if corners(positions, t).is_some() {
            for &v in t {
                used[v as usize] = true;
            }
        }
    }
    for (m, u) in mass.iter_mut().zip(used) {
        if u && *m < floor {
            *m = floor;
        }
    }
    mass
}

/// Connected components of the graph of `L`'s structural off-diagonal entries (every edge of a
/// non-degenerate triangle is stored by [`cotangent_laplacian`], even when its weight sums to
/// exactly zero): `(count, label per vertex)`. Constants on these components span the kernel
/// of `L`. Labels are numbered by the smallest vertex index of each component (vertex 0's
/// component is 0, ...), so they are canonical for a given vertex order.
pub fn components(stiffness: &SparseColMat<usize, f64>) -> (usize, Vec<usize>) {
    let n = stiffness.nrows();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], mut x: usize) -> usize {
        while parent[x] != x {
            parent[x] = parent[parent[x]];
            x = parent[x];
        }
        x
    }
    let sym = stiffness.symbolic();
    for c in 0..n {
        for idx in sym.col_ptr()[c]..sym.col_ptr()[c + 1] {
            let r = sym.row_idx()[idx];
            if r != c {
                let (a, b) = (find(&mut parent, r), find(&mut parent, c));
                if a != b {
                    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                    parent[hi] = lo;
                }
            }
        }
    }
    let mut label = vec![usize::MAX; n];
    let mut root_label = vec![usize::MAX; n];
    let mut count = 0;
    for v in 0..n {
        let r = find(&mut parent, v);
        if root_label[r] == usize::MAX {
            root_label[r] = count;
            count += 1;
        }
        label[v] = root_label[r];
    }
    (count, label)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Regular grid of the unit square, (k+1)² vertices, alternating diagonals.
    pub fn grid(k: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for j in 0..=k {
            for i in 0..=k {
                p.push([i as f64 / k as f64, j as f64 / k as f64, 0.0]);
            }
        }
        let id = |i: usize, j: usize| (j * (k + 1) + i) as u32;
        let mut t = Vec::new();
        for j in 0..k {
            for i in 0..k {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                if (i + j) % 2 == 0 {
                    t.push([a, b, c]);
                    t.push([a, c, d]);
                } else {
                    t.push([a, b, d]);
                    t.push([b, c, d]);
                }
            }
        }
        (p, t)
    }

    /// Icosphere: icosahedron subdivided `levels` times, projected to the unit sphere.
    pub fn icosphere(levels: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let g = (1.0 + 5f64.sqrt()) / 2.0;
        let mut p: Vec<[f64; 3]> = vec![
            [-1.0, g, 0.0],
            [1.0, g, 0.0],
            [-1.0, -g, 0.0],
            [1.0, -g, 0.0],
            [0.0, -1.0, g],
            [0.0, 1.0, g],
            [0.0, -1.0, -g],
            [0.0, 1.0, -g],
            [g, 0.0, -1.0],
            [g, 0.0, 1.0],
            [-g, 0.0, -1.0],
            [-g, 0.0, 1.0],
        ];
        let mut t: Vec<[u32; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..levels {
            let mut mid = std::collections::HashMap::new();
            let mut nt = Vec::new();
            let mut midpoint = |a: u32, b: u32, p: &mut Vec<[f64; 3]>| -> u32 {
                let key = (a.min(b), a.max(b));
                *mid.entry(key).or_insert_with(|| {
                    let (x, y) = (p[a as usize], p[b as usize]);
                    p.push([
                        (x[0] + y[0]) / 2.0,
                        (x[1] + y[1]) / 2.0,
                        (x[2] + y[2]) / 2.0,
                    ]);
                    (p.len() - 1) as u32
                })
            };
            for tri in &t {
                let ab = midpoint(tri[0], tri[1], &mut p);
                let bc = midpoint(tri[1], tri[2], &mut p);
                let ca = midpoint(tri[2], tri[0], &mut p);
                nt.push([tri[0], ab, ca]);
                nt.push([tri[1], bc, ab]);
                nt.push([tri[2], ca, bc]);
                nt.push([ab, bc, ca]);
            }
            t = nt;
        }
        for q in &mut p {
            let r = norm(*q);
            *q = [q[0] / r, q[1] / r, q[2] / r];
        }
        (p, t)
    }

    fn dense(l: &SparseColMat<usize, f64>) -> Vec<Vec<f64>> {
        let n = l.nrows();
        let mut d = vec![vec![0.0; n]; n];
        for c in 0..n {
            for idx in l.symbolic().col_ptr()[c]..l.symbolic().col_ptr()[c + 1] {
                d[l.symbolic().row_idx()[idx]][c] += l.val()[idx];
            }
        }
        d
    }

    #[test]
    fn row_sums_zero_and_symmetric() {
        let (p, t) = icosphere(2);
        let l = cotangent_laplacian(&p, &t);
        let d = dense(&l);
        for i in 0..p.len() {
            let s: f64 = d[i].iter().sum();
            assert!(s.abs() < 1e-12, "row {i} sums to {s}");
            for j in 0..p.len() {
                assert!((d[i][j] - d[j][i]).abs() < 1e-15);
            }
            assert!(d[i][i] > 0.0);
        }
    }

    #[test]
    fn mass_sums_to_area() {
        let (p, t) = grid(10);
        let m = lumped_mass(&p, &t);
        assert!((m.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let (p, t) = icosphere(4);
        let m = lumped_mass(&p, &t);
        let a: f64 = m.iter().sum();
        assert!((a - 4.0 * std::f64::consts::PI).abs() < 0.02, "{a}");
    }

    #[test]
    fn grid_weights_are_the_five_point_stencil() {
        // On a right-isoceles grid, interior vertices' cot weights are 1 on the axis edges and
        // 0 on the diagonals; diagonal 4.
        let (p, t) = grid(4);
        let d = dense(&cotangent_laplacian(&p, &t));
        let v = 2 * 5 + 2;
        assert!((d[v][v] - 4.0).abs() < 1e-12);
        assert!((d[v][v + 1] + 1.0).abs() < 1e-12);
        assert!((d[v][v + 5] + 1.0).abs() < 1e-12);
        assert!(d[v][v + 6].abs() < 1e-12);
    }

    #[test]
    fn degenerate_triangles_give_no_nan() {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [2.0, 0.0, 0.0], // collinear with 0, 1
            [f64::NAN, 0.0, 0.0],
        ];
        let t = vec![[0, 1, 2], [0, 1, 3], [1, 1, 2], [0, 2, 4], [0, 1, 9]];
        let l = cotangent_laplacian(&p, &t);
        assert!(l.val().iter().all(|v| v.is_finite()));
        let m = lumped_mass(&p, &t);
        assert!(m.iter().all(|v| v.is_finite()));
        // vertex 3 only touches a collinear triangle: a tiny mass floor, tiny edge weights
        assert!((m.iter().sum::<f64>() - 0.5).abs() < 1e-8);
        assert!(m[3] > 0.0 && m[3] < 1e-8);
        let d = dense(&l);
        assert!((d[3][3] - 2.0 * DEGENERATE_WEIGHT).abs() < 1e-20);
        assert!((d[0][0] - 1.0).abs() < 1e-7);
    }

    #[test]
    fn components_are_canonical() {
        let (mut p, mut t) = grid(2);
        let off = p.len() as u32;
        let (p2, t2) = grid(3);
        p.extend(p2.iter().map(|q| [q[0] + 5.0, q[1], q[2]]));
        t.extend(t2.iter().map(|x| [x[0] + off, x[1] + off, x[2] + off]));
        let (c, label) = components(&cotangent_laplacian(&p, &t));
        assert_eq!(c, 2);
        assert!(label[..off as usize].iter().all(|&x| x == 0));
        assert!(label[off as usize..].iter().all(|&x| x == 1));
    }
}
