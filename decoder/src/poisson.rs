//! Positions from per-triangle deformation gradients (Sumner & Popović 2004), edge form:
//!
//!   min_x Σ_j w_j Σ_{edges (a,b) of j} ‖(x_b − x_a) − J_j (p_b − p_a)‖²
//!
//! with p the reference frame's positions and one anchor vertex per connected component held
//! at its reference position. The weights w_j come from the base mesh only, so the matrix (a
//! weighted graph Laplacian with the anchors eliminated) depends on connectivity and the base
//! mesh alone: it is factored once (sparse Cholesky) and every frame is two triangular solves.
//! The caller then translates each component to its transmitted centroid.

use crate::cholesky::SparseCholesky;
use crate::mesh::Topology;
use crate::DecodeError;
use faer::sparse::Triplet;
use nalgebra::{Matrix3, Vector3};

/// A factored Poisson system for one topology.
#[derive(Debug)]
pub struct PoissonSolver {
    /// Per triangle weight (dimensionless; see [`triangle_weights`]).
    weights: Vec<f64>,
    /// Row of each vertex's unknown in the Cholesky factor's order, or u32::MAX for anchors
    /// (and isolated vertices).
    slot: Vec<u32>,
    free_count: usize,
    llt: Option<SparseCholesky>,
}

/// w_j = area_j / Σ_edges |e|² on the base mesh: each triangle's residual becomes a relative
/// error times its area, like the Frobenius energy of Sumner & Popović, and independent of scale
/// in the sense that a uniformly scaled mesh gets the same positions. A floor keeps collapsed
/// base triangles from disconnecting the graph.
pub fn triangle_weights(base: &[[f64; 3]], triangles: &[[u32; 3]]) -> Vec<f64> {
    let mut w: Vec<f64> = triangles
        .iter()
        .map(|t| {
            let p = t.map(|v| Vector3::from(base[v as usize]));
            let (e0, e1, e2) = (p[1] - p[0], p[2] - p[1], p[0] - p[2]);
            let area = 0.5 * e0.cross(&(-e2)).norm();
            let s = e0.norm_squared() + e1.norm_squared() + e2.norm_squared();
            if s > 0.0 && area.is_finite() {
                area / s
            } else {
                0.0
            }
        })
        .collect();
    // the largest possible value is √3/12 (equilateral); floor at 1e-4 of it
    let floor = 3f64.sqrt() / 12.0 * 1e-4;
    for x in &mut w {
        *x = x.max(floor);
    }
    w
}

const EDGES: [(usize, usize); 3] = [(0, 1), (1, 2), (2, 0)];

impl PoissonSolver {
    /// Factor the system for `topology` with weights from the base mesh positions.
    pub fn new(topology: &Topology, base: &[[f64; 3]]) -> Result<PoissonSolver, DecodeError> {
        let n = topology.vertex_count;
        let weights = triangle_weights(base, &topology.triangles);
        let mut unknown = vec![0u32; n];
        for &a in &topology.anchor {
            unknown[a as usize] = u32::MAX;
        }
        let mut free_count = 0usize;
        for u in unknown.iter_mut() {
            if *u == 0 {
                *u = free_count as u32;
                free_count += 1;
            }
        }
        let mut trip = Vec::with_capacity(topology.triangles.len() * 9);
        for (t, &w) in topology.triangles.iter().zip(&weights) {
            for &(i, k) in &EDGES {
                let (a, b) = (unknown[t[i] as usize], unknown[t[k] as usize]);
                if a != u32::MAX {
                    trip.push(Triplet::new(a as usize, a as usize, w));
                }
                if b != u32::MAX {
                    trip.push(Triplet::new(b as usize, b as usize, w));
                }
                if a != u32::MAX && b != u32::MAX {
                    let (r, c) = if a > b { (a, b) } else { (b, a) };
                    trip.push(Triplet::new(r as usize, c as usize, -w));
                }
            }
        }
        let llt = if free_count == 0 {
            None
        } else {
            Some(SparseCholesky::from_lower_triplets(free_count, &trip)?)
        };
        let slot = unknown
            .iter()
            .map(|&u| match (&llt, u) {
                (Some(llt), u) if u != u32::MAX => llt.factor_position(u as usize) as u32,
                _ => u32::MAX,
            })
            .collect();
        Ok(PoissonSolver {
            weights,
            slot,
            free_count,
            llt,
        })
    }

    /// Nonzeros of the Cholesky factor (0 when every vertex is an anchor).
    pub fn factor_nnz(&self) -> usize {
        self.llt.as_ref().map_or(0, SparseCholesky::factor_nnz)
    }

    /// Solve for positions given the reference frame `reference` (n positions) and one gradient
    /// per triangle. Anchors keep their reference positions; the caller re-centres components.
    pub fn solve(
        &self,
        topology: &Topology,
        reference: &[[f64; 3]],
        gradients: &[Matrix3<f64>],
        out: &mut Vec<[f64; 3]>,
    ) {
        // right-hand side in the factor's order, padded rows (see SparseCholesky)
        let mut acc = vec![[0.0f64; 4]; self.free_count];
        let sub = |a: [f64; 3], b: [f64; 3]| Vector3::new(a[0] - b[0], a[1] - b[1], a[2] - b[2]);
        for ((t, &w), j) in topology.triangles.iter().zip(&self.weights).zip(gradients) {
            let p = t.map(|v| reference[v as usize]);
            // edge e_ik = w J (p_k − p_i) adds to row k and subtracts from row i; the three edge
            // vectors sum to zero, so e_20 = −(e_01 + e_12) and two products suffice
            let e01 = j * sub(p[1], p[0]) * w;
            let e12 = j * sub(p[2], p[1]) * w;
            let rows = [-(e01 * 2.0) - e12, e01 - e12, e01 + e12 * 2.0];
            let slots = t.map(|v| self.slot[v as usize]);
            for (r, &s) in rows.iter().zip(&slots) {
                if s != u32::MAX {
                    let a = &mut acc[s as usize];
                    for c in 0..3 {
                        a[c] += r[c];
                    }
                }
            }
            if slots.contains(&u32::MAX) {
                // an anchor's fixed position moves to the right-hand side of its neighbours
                for &(i, k) in &EDGES {
                    match (slots[i], slots[k]) {
                        (u32::MAX, u32::MAX) => {}
                        (u32::MAX, b) => {
                            for c in 0..3 {
                                acc[b as usize][c] += w * p[i][c];
                            }
                        }
                        (a, u32::MAX) => {
                            for c in 0..3 {
                                acc[a as usize][c] += w * p[k][c];
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
        if let Some(llt) = &self.llt {
            llt.solve_permuted_in_place(&mut acc);
        }
        out.clear();
        out.extend(self.slot.iter().enumerate().map(|(v, &s)| {
            if s == u32::MAX {
                reference[v]
            } else {
                let a = acc[s as usize];
                [a[0], a[1], a[2]]
            }
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(k: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut p = Vec::new();
        for y in 0..=k {
            for x in 0..=k {
                p.push([
                    x as f64 / k as f64,
                    y as f64 / k as f64,
                    0.1 * (x as f64).sin(),
                ]);
            }
        }
        let mut t = Vec::new();
        let id = |x: usize, y: usize| (y * (k + 1) + x) as u32;
        for y in 0..k {
            for x in 0..k {
                t.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
                t.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
            }
        }
        (p, t)
    }

    #[test]
    fn affine_gradients_reproduce_an_affine_map_exactly() {
        let (p, t) = grid(6);
        let topo = Topology::new(p.len(), &t).unwrap();
        let solver = PoissonSolver::new(&topo, &p).unwrap();
        let a = Matrix3::new(1.1, 0.2, 0.0, -0.3, 0.9, 0.1, 0.05, 0.0, 1.2);
        let grads = vec![a; t.len()];
        let mut out = Vec::new();
        solver.solve(&topo, &p, &grads, &mut out);
        let p0 = Vector3::from(p[0]);
        for (x, q) in out.iter().zip(&p) {
            let want = p0 + a * (Vector3::from(*q) - p0);
            assert!((Vector3::from(*x) - want).norm() < 1e-10);
        }
    }

    #[test]
    fn two_components_and_isolated_vertex_do_not_make_it_singular() {
        let tris = [[0, 1, 2], [3, 4, 5]];
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [5.0, 0.0, 0.0],
            [6.0, 0.0, 0.0],
            [5.0, 1.0, 0.0],
            [9.0, 9.0, 9.0],
        ];
        let topo = Topology::new(7, &tris).unwrap();
        let solver = PoissonSolver::new(&topo, &p).unwrap();
        let mut out = Vec::new();
        solver.solve(&topo, &p, &[Matrix3::identity() * 2.0; 2], &mut out);
        assert!((out[4][0] - 7.0).abs() < 1e-12 && (out[5][1] - 2.0).abs() < 1e-12);
        assert_eq!(out[6], [9.0, 9.0, 9.0]);
    }

    #[test]
    fn degenerate_triangle_gives_finite_positions() {
        let tris = [[0, 1, 2], [1, 3, 2], [1, 4, 3]];
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [2.0, 2.0, 0.0],
        ];
        let topo = Topology::new(5, &tris).unwrap();
        let solver = PoissonSolver::new(&topo, &p).unwrap();
        let mut out = Vec::new();
        solver.solve(&topo, &p, &[Matrix3::identity(); 3], &mut out);
        for x in &out {
            assert!(x.iter().all(|c| c.is_finite()));
        }
    }
}
