//! STED (Váša & Skala, TVCG 2011) as DESIGN.md §2 describes the authors' tool.
//!
//! - normaliser: diameter of the original frame 0 (largest distance between two points);
//! - spatial part: per frame and vertex, the original-edge-length-weighted standard
//!   deviation of the relative edge length change r_e = (l_orig − l_dist)/l_orig over the
//!   2-ring edge neighbourhood (edges incident to v or to a neighbour of v, each once);
//!   STED_s = Σ / (n·F);
//! - temporal part: temporal edge of vertex v between frames f−1 and f has length
//!   sqrt(|Δp/diameter|² + dt²), dt = 0.0003; error |l_dist − l_orig| / mean original
//!   temporal-edge length of v over frames f−5 … f+5; STED_t = Σ / (n·(F−1));
//! - STED = sqrt(STED_s² + c²·STED_t²), c = 9.144e-5.

/// Time step of the temporal edges.
pub const STED_DT: f64 = 0.0003;
/// Half width (frames) of the window that normalises temporal edges.
pub const STED_WINDOW: usize = 5;
/// Weight of the temporal part.
pub const STED_C: f64 = 9.144e-5;

/// STED and its two parts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sted {
    pub sted: f64,
    pub spatial: f64,
    pub temporal: f64,
}

/// Largest distance between two of the points, exact. Candidates are visited by decreasing
/// distance from the bounding-box centre; a pair is skipped once r_i + r_j cannot beat the
/// best distance found, so only points near the hull are paired in practice.
pub fn diameter(points: &[[f32; 3]]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    let (lo, hi) = super::kg::bounding_box(points);
    let c = [
        (lo[0] + hi[0]) * 0.5,
        (lo[1] + hi[1]) * 0.5,
        (lo[2] + hi[2]) * 0.5,
    ];
    // (radius, x, y, z), sorted by decreasing radius (ties by coordinates: deterministic).
    let mut pts: Vec<[f64; 4]> = points
        .iter()
        .map(|p| {
            let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
            let r = ((x - c[0]).powi(2) + (y - c[1]).powi(2) + (z - c[2]).powi(2)).sqrt();
            [r, x, y, z]
        })
        .collect();
    pts.sort_by(|a, b| b.partial_cmp(a).unwrap_or(std::cmp::Ordering::Equal));
    // Radii carry rounding; a tiny slack keeps the pruning safe.
    let slack = 1.0 + 1e-12;
    let mut best2 = 0.0f64;
    for i in 0..pts.len() {
        let a = pts[i];
        if i + 1 < pts.len() {
            let bound = (a[0] + pts[i + 1][0]) * slack;
            if bound * bound < best2 {
                break;
            }
        }
        for b in &pts[i + 1..] {
            let bound = (a[0] + b[0]) * slack;
            if bound * bound < best2 {
                break;
            }
            let d2 = (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2) + (a[3] - b[3]).powi(2);
            if d2 > best2 {
                best2 = d2;
            }
        }
    }
    best2.sqrt()
}

/// Edges and per-vertex 2-ring edge neighbourhoods of a triangle mesh, computed once and
/// reusable for any number of comparisons on the same connectivity.
#[derive(Debug, Clone)]
pub struct StedTopology {
    pub n: usize,
    /// Unique undirected edges (a < b), sorted.
    pub edges: Vec<[u32; 2]>,
    /// CSR: edges of vertex v's neighbourhood are nbr_edges[nbr_start[v]..nbr_start[v+1]].
    pub nbr_start: Vec<u32>,
    pub nbr_edges: Vec<u32>,
}

impl StedTopology {
    /// `n` vertices; triangle indices ≥ n are ignored (they would be an input error earlier).
    pub fn new(n: usize, triangles: &[[u32; 3]]) -> Self {
        let mut edges: Vec<[u32; 2]> = Vec::with_capacity(triangles.len() * 3);
        for t in triangles {
            if t.iter().any(|&i| i as usize >= n) {
                continue;
            }
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if a != b {
                    edges.push([a.min(b), a.max(b)]);
                }
            }
        }
        edges.sort_unstable();
        edges.dedup();
        // Vertex → incident edges (CSR).
        let mut deg = vec![0u32; n + 1];
        for e in &edges {
            deg[e[0] as usize + 1] += 1;
            deg[e[1] as usize + 1] += 1;
        }
        for v in 0..n {
            deg[v + 1] += deg[v];
        }
        let inc_start = deg;
        let mut fill = inc_start.clone();
        let mut inc = vec![0u32; edges.len() * 2];
        for (ei, e) in edges.iter().enumerate() {
            for &v in e {
                inc[fill[v as usize] as usize] = ei as u32;
                fill[v as usize] += 1;
            }
        }
        // Neighbourhood of v: edges incident to v or to any neighbour of v.
        let mut nbr_start = Vec::with_capacity(n + 1);
        let mut nbr_edges: Vec<u32> = Vec::with_capacity(edges.len() * 12);
        let mut mark = vec![u32::MAX; edges.len()];
        nbr_start.push(0u32);
        for v in 0..n {
            let own = &inc[inc_start[v] as usize..inc_start[v + 1] as usize];
            let begin = nbr_edges.len();
            for &e in own {
                let ed = edges[e as usize];
                let u = if ed[0] as usize == v { ed[1] } else { ed[0] } as usize;
                for &e2 in std::iter::once(&e)
                    .chain(&inc[inc_start[u] as usize..inc_start[u + 1] as usize])
                {
                    if mark[e2 as usize] != v as u32 {
                        mark[e2 as usize] = v as u32;
                        nbr_edges.push(e2);
                    }
                }
            }
            nbr_edges[begin..].sort_unstable();
            nbr_start.push(nbr_edges.len() as u32);
        }
        StedTopology {
            n,
            edges,
            nbr_start,
            nbr_edges,
        }
    }

    /// Σ over vertices of the weighted std dev of r_e, for one frame pair.
    pub fn spatial_frame_sum(
        &self,
        orig: &[[f32; 3]],
        dist: &[[f32; 3]],
        w: &mut Vec<f64>,
        r: &mut Vec<f64>,
    ) -> f64 {
        w.clear();
        r.clear();
        for e in &self.edges {
            let (a, b) = (e[0] as usize, e[1] as usize);
            let lo = len(orig[a], orig[b]);
            let ld = len(dist[a], dist[b]);
            if lo > 0.0 {
                w.push(lo);
                r.push((lo - ld) / lo);
            } else {
                w.push(0.0);
                r.push(0.0);
            }
        }
        let mut total = 0.0;
        for v in 0..self.n {
            let ids = &self.nbr_edges[self.nbr_start[v] as usize..self.nbr_start[v + 1] as usize];
            let (mut sw, mut swr) = (0.0f64, 0.0f64);
            for &e in ids {
                let (we, re) = (w[e as usize], r[e as usize]);
                sw += we;
                swr += we * re;
            }
            if sw <= 0.0 {
                continue;
            }
            let mean = swr / sw;
            let mut var = 0.0f64;
            for &e in ids {
                let d = r[e as usize] - mean;
                var += w[e as usize] * d * d;
            }
            total += (var / sw).sqrt();
        }
        total
    }

    /// STED_s, STED_t and STED of `decoded` against `original`.
    pub fn sted(&self, original: &[Vec<[f32; 3]>], decoded: &[Vec<[f32; 3]>]) -> Sted {
        let nf = original.len().min(decoded.len());
        let n = self.n;
        if nf == 0 || n == 0 {
            return Sted {
                sted: 0.0,
                spatial: 0.0,
                temporal: 0.0,
            };
        }
        // Spatial part: frames split over the available cores; per-frame sums are added
        // in frame order, so the result does not depend on the thread count.
        let threads = std::thread::available_parallelism()
            .map_or(1, |p| p.get())
            .clamp(1, 8)
            .min(nf);
        let mut per_frame = vec![0.0f64; nf];
        let chunk = nf.div_ceil(threads);
        std::thread::scope(|s| {
            for (ci, out) in per_frame.chunks_mut(chunk).enumerate() {
                s.spawn(move || {
                    let (mut w, mut r) = (Vec::new(), Vec::new());
                    for (k, o) in out.iter_mut().enumerate() {
                        let f = ci * chunk + k;
                        *o = self.spatial_frame_sum(&original[f], &decoded[f], &mut w, &mut r);
                    }
                });
            }
        });
        let spatial = per_frame.iter().sum::<f64>() / (n as f64 * nf as f64);
        let temporal = temporal_part(original, decoded, nf, n);
        let sted = (spatial * spatial + STED_C * STED_C * temporal * temporal).sqrt();
        Sted {
            sted,
            spatial,
            temporal,
        }
    }
}

#[inline]
fn len(a: [f32; 3], b: [f32; 3]) -> f64 {
    let dx = a[0] as f64 - b[0] as f64;
    let dy = a[1] as f64 - b[1] as f64;
    let dz = a[2] as f64 - b[2] as f64;
    (dx * dx + dy * dy + dz * dz).sqrt()
}

fn temporal_part(
    original: &[Vec<[f32; 3]>],
    decoded: &[Vec<[f32; 3]>],
    nf: usize,
    n: usize,
) -> f64 {
    if nf < 2 {
        return 0.0;
    }
    let diam = diameter(&original[0]);
    let inv = if diam > 0.0 { 1.0 / diam } else { 1.0 };
    let dt2 = STED_DT * STED_DT;
    let ne = nf - 1; // temporal edges e = 0..ne, between frames e and e+1
    let tlen = |frames: &[Vec<[f32; 3]>], e: usize, v: usize| {
        let d = len(frames[e][v], frames[e + 1][v]) * inv;
        (d * d + dt2).sqrt()
    };
    let mut lo = vec![0.0f64; ne * n];
    for e in 0..ne {
        for v in 0..n {
            lo[e * n + v] = tlen(original, e, v);
        }
    }
    // Sliding window sum of original lengths over edges e−W … e+W.
    let mut wsum = vec![0.0f64; n];
    let hi0 = STED_WINDOW.min(ne - 1);
    for e in 0..=hi0 {
        for v in 0..n {
            wsum[v] += lo[e * n + v];
        }
    }
    let mut total = 0.0;
    for e in 0..ne {
        if e > 0 {
            let add = e + STED_WINDOW;
            if add < ne {
                for v in 0..n {
                    wsum[v] += lo[add * n + v];
                }
            }
            if e > STED_WINDOW {
                let rem = e - STED_WINDOW - 1;
                for v in 0..n {
                    wsum[v] -= lo[rem * n + v];
                }
            }
        }
        let count = ((e + STED_WINDOW).min(ne - 1) - e.saturating_sub(STED_WINDOW) + 1) as f64;
        for v in 0..n {
            let ld = tlen(decoded, e, v);
            let mean = wsum[v] / count;
            total += (ld - lo[e * n + v]).abs() / mean;
        }
    }
    total / (n as f64 * ne as f64)
}

/// STED of `decoded` against `original` on the given triangles.
pub fn sted(original: &[Vec<[f32; 3]>], decoded: &[Vec<[f32; 3]>], triangles: &[[u32; 3]]) -> Sted {
    let n = original.first().map_or(0, |f| f.len());
    StedTopology::new(n, triangles).sted(original, decoded)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_diameter(p: &[[f32; 3]]) -> f64 {
        let mut best = 0.0f64;
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                best = best.max(len(p[i], p[j]));
            }
        }
        best
    }

    #[test]
    fn diameter_matches_brute_force() {
        let mut s = 0x9E3779B97F4A7C15u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f32 / (1u64 << 53) as f32 - 0.5
        };
        for n in [2usize, 3, 10, 200, 1000] {
            let pts: Vec<[f32; 3]> = (0..n).map(|_| [rnd(), rnd() * 0.3, rnd() * 2.0]).collect();
            assert_eq!(diameter(&pts), brute_diameter(&pts), "n = {n}");
        }
        assert_eq!(diameter(&[[1.0, 1.0, 1.0]; 5]), 0.0);
    }

    #[test]
    fn neighbourhood_of_a_fan() {
        // Square split into 4 triangles around centre 4: corners 0..3.
        let tris = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]];
        let t = StedTopology::new(5, &tris);
        assert_eq!(t.edges.len(), 8);
        // Centre: all 8 edges; a corner: its 3 edges plus the edges of its neighbours → all 8.
        for v in 0..5 {
            assert_eq!(t.nbr_start[v + 1] - t.nbr_start[v], 8);
        }
        // Strip 0-1-2-3 of two triangles: vertex 0's 2-ring.
        let t = StedTopology::new(5, &[[0, 1, 2], [1, 3, 2], [3, 4, 2]]);
        let ids: Vec<[u32; 2]> = t.nbr_edges[t.nbr_start[0] as usize..t.nbr_start[1] as usize]
            .iter()
            .map(|&e| t.edges[e as usize])
            .collect();
        // incident to 0: 01 02; to 1: 12 13; to 2: 23 24.
        assert_eq!(ids, vec![[0, 1], [0, 2], [1, 2], [1, 3], [2, 3], [2, 4]]);
    }

    #[test]
    fn self_comparison_is_zero_and_scaling_is_spatially_free() {
        let f0 = vec![
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.3],
        ];
        let f1: Vec<[f32; 3]> = f0.iter().map(|p| [p[0] + 0.1, p[1], p[2]]).collect();
        let tris = [[0u32, 1, 2], [1, 3, 2]];
        let o = vec![f0.clone(), f1.clone()];
        let s = sted(&o, &o, &tris);
        assert_eq!(
            s,
            Sted {
                sted: 0.0,
                spatial: 0.0,
                temporal: 0.0
            }
        );
        // Uniform scaling about the origin changes every edge by the same ratio: no spatial error.
        let d: Vec<Vec<[f32; 3]>> = o
            .iter()
            .map(|f| {
                f.iter()
                    .map(|p| [p[0] * 2.0, p[1] * 2.0, p[2] * 2.0])
                    .collect()
            })
            .collect();
        let s = sted(&o, &d, &tris);
        assert!(s.spatial.abs() < 1e-12, "{s:?}");
        assert!(s.temporal > 0.0);
    }
}
