//! Mesh topology shared by encoder and decoder: connected components, the vertices the
//! triangles reference, and the anchors that pin each component in the Poisson solve.

use crate::DecodeError;

/// Connectivity of the codec mesh. Invariants: every triangle index < `vertex_count`;
/// `component[v]` < `component_count`; components are numbered by their smallest vertex.
#[derive(Debug, Clone)]
pub struct Topology {
    pub vertex_count: usize,
    pub triangles: Vec<[u32; 3]>,
    /// Connected component of each vertex (an unreferenced vertex is a component of its own).
    pub component: Vec<u32>,
    pub component_count: usize,
    /// Per component, its vertex count.
    pub component_size: Vec<u32>,
    /// Per component, the smallest vertex index: fixed during the Poisson solve.
    pub anchor: Vec<u32>,
    /// Referenced vertices in index order; `compact[v]` is v's row in the basis, or u32::MAX.
    pub referenced: Vec<u32>,
    pub compact: Vec<u32>,
}

impl Topology {
    /// Build from triangles; fails on an index ≥ `vertex_count`.
    pub fn new(vertex_count: usize, triangles: &[[u32; 3]]) -> Result<Topology, DecodeError> {
        let mut parent: Vec<u32> = (0..vertex_count as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                let g = p[p[x as usize] as usize];
                p[x as usize] = g;
                x = g;
            }
            x
        }
        let mut used = vec![false; vertex_count];
        for (j, t) in triangles.iter().enumerate() {
            for &v in t {
                if v as usize >= vertex_count {
                    return Err(DecodeError::BadValue {
                        what: "triangle index",
                        detail: format!("triangle {j} uses vertex {v} of {vertex_count}"),
                    });
                }
                used[v as usize] = true;
            }
            for k in 0..2 {
                let a = find(&mut parent, t[k]);
                let b = find(&mut parent, t[k + 1]);
                // union by smaller root, so roots are the smallest vertex index
                if a < b {
                    parent[b as usize] = a;
                } else if b < a {
                    parent[a as usize] = b;
                }
            }
        }
        let mut component = vec![0u32; vertex_count];
        let mut id_of_root = vec![u32::MAX; vertex_count];
        let mut anchor = Vec::new();
        let mut component_size = Vec::new();
        for v in 0..vertex_count {
            let r = find(&mut parent, v as u32) as usize;
            if id_of_root[r] == u32::MAX {
                id_of_root[r] = anchor.len() as u32;
                anchor.push(v as u32);
                component_size.push(0);
            }
            component[v] = id_of_root[r];
            component_size[id_of_root[r] as usize] += 1;
        }
        let mut compact = vec![u32::MAX; vertex_count];
        let mut referenced = Vec::new();
        for v in 0..vertex_count {
            if used[v] {
                compact[v] = referenced.len() as u32;
                referenced.push(v as u32);
            }
        }
        Ok(Topology {
            vertex_count,
            triangles: triangles.to_vec(),
            component_count: anchor.len(),
            component,
            component_size,
            anchor,
            referenced,
            compact,
        })
    }

    /// Triangles re-indexed to the referenced (compact) vertices.
    pub fn compact_triangles(&self) -> Vec<[u32; 3]> {
        self.triangles
            .iter()
            .map(|t| t.map(|v| self.compact[v as usize]))
            .collect()
    }

    /// Per-component centroid (plain vertex mean) of `positions`.
    pub fn centroids(&self, positions: &[[f64; 3]]) -> Vec<[f64; 3]> {
        let mut c = vec![[0.0; 3]; self.component_count];
        for (v, p) in positions.iter().enumerate() {
            let k = self.component[v] as usize;
            for d in 0..3 {
                c[k][d] += p[d];
            }
        }
        for (k, ck) in c.iter_mut().enumerate() {
            let s = self.component_size[k] as f64;
            for x in ck.iter_mut() {
                *x /= s;
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components_and_isolated_vertices() {
        // two triangles sharing an edge, a separate triangle, and isolated vertex 3
        let tris = [[0, 1, 2], [2, 1, 4], [5, 6, 7]];
        let t = Topology::new(8, &tris).unwrap();
        assert_eq!(t.component_count, 3);
        assert_eq!(t.anchor, vec![0, 3, 5]);
        assert_eq!(t.component, vec![0, 0, 0, 1, 0, 2, 2, 2]);
        assert_eq!(t.component_size, vec![4, 1, 3]);
        assert_eq!(t.referenced, vec![0, 1, 2, 4, 5, 6, 7]);
        assert_eq!(t.compact_triangles()[1], [2, 1, 3]);
    }

    #[test]
    fn index_out_of_range_is_an_error() {
        assert!(Topology::new(3, &[[0, 1, 3]]).is_err());
    }
}
