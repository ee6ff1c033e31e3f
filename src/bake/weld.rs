//! Welding: the codec vertices of a primitive are the classes of glTF
//! vertices the source moves as one point — equal bind-pose POSITION, equal skin influences and
//! equal morph-target POSITION deltas. glTF splits vertices along UV seams and hard edges; coding
//! the copies as separate vertices would let lossy reconstruction pull them apart (cracks).
//!
//! The result is the stream's `vertexMap` (schema/README.md, "Welding"): codec vertices are
//! numbered in order of their lowest glTF vertex, which is also the vertex whose POSITION the
//! decoder takes for the codec base mesh.

use super::read::PrimitiveData;
use std::collections::HashMap;

/// A primitive's weld: `map[v]` is the codec vertex of glTF vertex `v`; `representative[i]` is
/// the lowest glTF vertex of codec vertex `i` (so `representative` is increasing).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Weld {
    pub map: Vec<u32>,
    pub representative: Vec<u32>,
}

impl Weld {
    pub fn codec_count(&self) -> usize {
        self.representative.len()
    }

    /// Whether no two glTF vertices were merged.
    pub fn is_identity(&self) -> bool {
        self.representative.len() == self.map.len()
    }

    /// Triangles through the map (all of them, in order: what the decoder derives).
    pub fn codec_triangles(&self, triangles: &[[u32; 3]]) -> Vec<[u32; 3]> {
        triangles
            .iter()
            .map(|t| t.map(|v| self.map[v as usize]))
            .collect()
    }

    /// One frame of glTF-vertex positions reduced to codec vertices.
    pub fn codec_frame(&self, frame: &[[f32; 3]]) -> Vec<[f32; 3]> {
        self.representative
            .iter()
            .map(|&v| frame[v as usize])
            .collect()
    }
}

/// Canonical skin influences of a vertex: (joint, weight bits) with nonzero weight, weights of
/// a joint named twice summed, sorted by joint. Equal lists give equal skinned positions.
fn influences(data: &PrimitiveData, v: usize) -> Vec<(u32, u64)> {
    let mut acc: Vec<(u32, f64)> = Vec::new();
    for (joints, weights) in &data.skin_sets {
        for k in 0..4 {
            let w = weights[v][k];
            if w != 0.0 {
                let j = joints[v][k];
                match acc.iter_mut().find(|(a, _)| *a == j) {
                    Some(e) => e.1 += w,
                    None => acc.push((j, w)),
                }
            }
        }
    }
    acc.sort_by_key(|e| e.0);
    let mut out: Vec<(u32, u64)> = acc.into_iter().map(|(j, w)| (j, w.to_bits())).collect();
    if out.is_empty() {
        // all weights 0: the vertex follows the first joint of its first set (skin::apply)
        if let Some((joints, _)) = data.skin_sets.first() {
            out.push((joints[v][0], u64::MAX));
        }
    }
    out
}

/// Weld a primitive (see the module documentation).
pub fn weld(data: &PrimitiveData) -> Weld {
    let n = data.positions.len();
    let mut classes: HashMap<Vec<u64>, u32> = HashMap::with_capacity(n);
    let mut map = Vec::with_capacity(n);
    let mut representative = Vec::new();
    let bits = |x: f64| if x == 0.0 { 0 } else { x.to_bits() }; // -0 == +0
    for v in 0..n {
        let mut key: Vec<u64> = data.positions[v].iter().map(|&x| bits(x)).collect();
        for t in &data.targets {
            if let Some(d) = t.get(v) {
                key.extend(d.iter().map(|&x| bits(x)));
            }
        }
        for (j, w) in influences(data, v) {
            key.push(j as u64);
            key.push(w);
        }
        let next = representative.len() as u32;
        let c = *classes.entry(key).or_insert(next);
        if c == next {
            representative.push(v as u32);
        }
        map.push(c);
    }
    Weld {
        map,
        representative,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prim(positions: Vec<[f64; 3]>) -> PrimitiveData {
        PrimitiveData {
            positions,
            triangles: vec![[0, 1, 2], [3, 4, 5]],
            mode: 4,
            ..Default::default()
        }
    }

    #[test]
    fn welds_equal_positions_only() {
        let p = vec![
            [0., 0., 0.],
            [1., 0., 0.],
            [1., 1., 0.],
            [-0., 0., 0.],
            [1., 1., 0.],
            [0., 1., 0.],
        ];
        let w = weld(&prim(p));
        assert_eq!(w.map, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(w.representative, vec![0, 1, 2, 5]);
        assert_eq!(
            w.codec_triangles(&[[0, 1, 2], [3, 4, 5]]),
            vec![[0, 1, 2], [0, 2, 3]]
        );
    }

    #[test]
    fn different_influences_or_deltas_stay_apart() {
        let p = vec![[0., 0., 0.]; 4];
        let mut d = prim(p);
        d.skin_sets = vec![(
            vec![[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0], [0, 1, 0, 0]],
            vec![
                [0.5, 0.5, 0., 0.],
                [0.5, 0.5, 0., 0.],
                [1., 0., 0., 0.],
                [0.9, 0.1, 0., 0.],
            ],
        )];
        let w = weld(&d);
        // 0 and 1 name the same joints in another order: one class; 3 differs from 2
        assert_eq!(w.map, vec![0, 0, 1, 2]);
        // a joint named twice counts with its summed weight
        d.skin_sets[0].0[3] = [0, 0, 0, 0];
        assert_eq!(weld(&d).map, vec![0, 0, 1, 1]);
        d.targets = vec![vec![[0., 0., 0.], [0., 0., 1.], [0., 0., 0.], [0., 0., 0.]]];
        assert_eq!(weld(&d).map, vec![0, 1, 2, 2]);
    }
}
