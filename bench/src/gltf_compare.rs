//! gltf-sac against `gltfpack -cc` on glTF assets at equal visible error: the measuring half of
//! `src/bin/gltf_compare.rs` (docs/gltf-compare.md).
//!
//! Every file is played in three.js (`tools/gltf_compare_play.mjs`) at the source's key times
//! and measured against the source's own three.js poses with the project's metrics
//! ([`gltf_sac::metrics`]) on the source's welded mesh ([`gltf_sac::bake::weld`]: one vertex
//! per class of glTF vertices the source moves as one point). A converted file need not keep
//! the source's vertices, their order or its meshes (gltfpack merges, reorders and dedups), so
//! each welded source vertex is matched to the output vertex whose trajectory (its positions
//! at every played time of every clip, concatenated) is nearest: [`match_trajectories`].

use crate::BenchError;
use gltf_sac::metrics::{Distortion, StedTopology};
use std::ops::Range;

/// Vertex trajectories, vertex-major: `data[(v · frames + f) · 3 + c]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectories {
    pub vertices: usize,
    pub frames: usize,
    pub data: Vec<f32>,
}

impl Trajectories {
    /// From frame-major positions (`frames[f][v]`, all frames of equal length).
    pub fn from_frames(frames: &[Vec<[f32; 3]>]) -> Trajectories {
        let n = frames.first().map_or(0, |f| f.len());
        let mut t = Trajectories::zeros(n, frames.len());
        for (f, fr) in frames.iter().enumerate() {
            for (v, p) in fr.iter().enumerate() {
                t.set(v, f, *p);
            }
        }
        t
    }

    pub fn zeros(vertices: usize, frames: usize) -> Trajectories {
        Trajectories {
            vertices,
            frames,
            data: vec![0.0; vertices * frames * 3],
        }
    }

    /// The whole trajectory of vertex `v` (3 · frames values).
    pub fn of(&self, v: usize) -> &[f32] {
        let l = 3 * self.frames;
        &self.data[v * l..(v + 1) * l]
    }

    pub fn set(&mut self, v: usize, f: usize, p: [f32; 3]) {
        let i = (v * self.frames + f) * 3;
        self.data[i..i + 3].copy_from_slice(&p);
    }

    pub fn get(&self, v: usize, f: usize) -> [f32; 3] {
        let i = (v * self.frames + f) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    /// Frame-major positions of vertices `vertices` over frames `frames`.
    pub fn frames(&self, vertices: &[usize], frames: Range<usize>) -> Vec<Vec<[f32; 3]>> {
        frames
            .map(|f| vertices.iter().map(|&v| self.get(v, f)).collect())
            .collect()
    }
}

/// Squared distance of two trajectories, or `None` once it reaches `bound`.
fn distance2_below(a: &[f32], b: &[f32], bound: f64) -> Option<f64> {
    let mut s = 0.0f64;
    for (x, y) in a.chunks(48).zip(b.chunks(48)) {
        s += x
            .iter()
            .zip(y)
            .map(|(p, q)| (*p as f64 - *q as f64).powi(2))
            .sum::<f64>();
        if s >= bound {
            return None;
        }
    }
    Some(s)
}

/// For each reference vertex, the candidate vertex whose trajectory is nearest (Euclidean over
/// all frames' positions concatenated; ties: the lowest index). Exact: candidates are visited
/// outwards from the reference vertex along the first frame's widest axis, and a direction stops
/// once that one coordinate's squared gap alone reaches the best distance found.
pub fn match_trajectories(reference: &Trajectories, candidates: &Trajectories) -> Vec<usize> {
    assert_eq!(
        reference.frames, candidates.frames,
        "match_trajectories: frame counts differ"
    );
    if candidates.vertices == 0 || reference.frames == 0 {
        return vec![0; reference.vertices];
    }
    let axis = widest_axis(candidates);
    let key = |t: &Trajectories, v: usize| t.get(v, 0)[axis] as f64;
    let mut order: Vec<usize> = (0..candidates.vertices).collect();
    order.sort_by(|&a, &b| {
        key(candidates, a)
            .total_cmp(&key(candidates, b))
            .then(a.cmp(&b))
    });
    let keys: Vec<f64> = order.iter().map(|&j| key(candidates, j)).collect();
    let nearest = |v: usize| -> usize {
        let (x, r) = (key(reference, v), reference.of(v));
        let start = keys.partition_point(|&k| k < x);
        let mut best = (f64::INFINITY, usize::MAX);
        let visit = |i: usize, best: &mut (f64, usize)| -> bool {
            if (keys[i] - x).powi(2) > best.0 {
                return false;
            }
            let j = order[i];
            // `<=` admits an equal distance so that the lower index can win the tie
            if let Some(d) = distance2_below(r, candidates.of(j), best.0 + f64::MIN_POSITIVE) {
                if d < best.0 || (d == best.0 && j < best.1) {
                    *best = (d, j);
                }
            }
            true
        };
        let (mut lo, mut hi) = (start, start);
        let (mut go_lo, mut go_hi) = (true, true);
        while go_lo || go_hi {
            if go_hi {
                go_hi = hi < keys.len() && visit(hi, &mut best);
                hi += 1;
            }
            if go_lo {
                go_lo = lo > 0 && visit(lo - 1, &mut best);
                lo = lo.saturating_sub(1);
            }
        }
        best.1
    };
    let threads = std::thread::available_parallelism().map_or(1, |p| p.get());
    let chunk = reference.vertices.div_ceil(threads.max(1)).max(1);
    let mut out = vec![0usize; reference.vertices];
    std::thread::scope(|s| {
        for (c, slot) in out.chunks_mut(chunk).enumerate() {
            let nearest = &nearest;
            s.spawn(move || {
                for (i, o) in slot.iter_mut().enumerate() {
                    *o = nearest(c * chunk + i);
                }
            });
        }
    });
    out
}

/// The axis along which the first frame's positions spread most.
fn widest_axis(t: &Trajectories) -> usize {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for v in 0..t.vertices {
        let p = t.get(v, 0);
        for c in 0..3 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0)
}

/// One clip of the welded source: which reference vertices it deforms, its triangles on them
/// (indices into `vertices`), and where its frames sit in the concatenated trajectories.
#[derive(Debug, Clone)]
pub struct ClipReference {
    pub name: String,
    pub vertices: Vec<usize>,
    pub triangles: Vec<[u32; 3]>,
    pub frames: Range<usize>,
}

/// The figures of one clip of one output, and which clip.
#[derive(Debug, Clone)]
pub struct ClipFigures {
    pub clip: String,
    pub distortion: Distortion,
}

/// Measure every clip of an output whose (all-clip) trajectories are `output` against the
/// source's welded `reference`: match, then [`gltf_sac::metrics::distortion_with`] per clip.
pub fn measure(
    reference: &Trajectories,
    clips: &[ClipReference],
    output: &Trajectories,
) -> Result<Vec<ClipFigures>, BenchError> {
    if output.frames != reference.frames {
        return Err(BenchError::Frames(format!(
            "output played {} frames, the source {}",
            output.frames, reference.frames
        )));
    }
    let map = match_trajectories(reference, output);
    Ok(clips
        .iter()
        .map(|c| {
            let matched: Vec<usize> = c.vertices.iter().map(|&v| map[v]).collect();
            let orig = reference.frames(&c.vertices, c.frames.clone());
            let dec = output.frames(&matched, c.frames.clone());
            let topo = StedTopology::new(c.vertices.len(), &c.triangles);
            ClipFigures {
                clip: c.name.clone(),
                distortion: gltf_sac::metrics::distortion_with(&topo, &orig, &dec),
            }
        })
        .collect())
}

/// An asset's figure from its clips': the worst clip of each figure (STED, KG and max error
/// each its own worst; they may come from different clips).
pub fn worst(clips: &[ClipFigures]) -> Distortion {
    let mut w = Distortion {
        kg: 0.0,
        sted: 0.0,
        sted_s: 0.0,
        sted_t: 0.0,
        max_error: 0.0,
        rms_error: 0.0,
    };
    for c in clips {
        let d = &c.distortion;
        if d.sted >= w.sted {
            (w.sted, w.sted_s, w.sted_t) = (d.sted, d.sted_s, d.sted_t);
        }
        w.kg = w.kg.max(d.kg);
        w.max_error = w.max_error.max(d.max_error);
        w.rms_error = w.rms_error.max(d.rms_error);
    }
    w
}

/// Poses as `tools/gltf_compare_play.mjs` writes them: per clip the objects' vertex counts
/// (from its stdout header) and `times[clip]` frames of f32 positions in `bin`. Returns each
/// clip's frame-major positions (objects concatenated) and its objects.
pub fn read_poses(
    header: &serde_json::Value,
    bin: &[u8],
    times: &[usize],
) -> Result<Vec<PlayedClip>, BenchError> {
    let bad = |m: String| BenchError::Codec(format!("poses: {m}"));
    let clips = header["clips"]
        .as_array()
        .ok_or_else(|| bad("no clips in the header".into()))?;
    if clips.len() != times.len() {
        return Err(bad(format!(
            "{} clips, asked for {}",
            clips.len(),
            times.len()
        )));
    }
    let mut at = 0usize;
    let mut out = Vec::new();
    for (c, &nt) in clips.iter().zip(times) {
        let objects: Vec<Object> = serde_json::from_value(c["objects"].clone())
            .map_err(|e| bad(format!("objects: {e}")))?;
        let n: usize = objects.iter().map(|o| o.count).sum();
        let need = nt * n * 12;
        let bytes = bin
            .get(at..at + need)
            .ok_or_else(|| bad(format!("{} bytes, need {}", bin.len(), at + need)))?;
        at += need;
        let frames = bytes
            .chunks_exact(n * 12)
            .map(|fr| {
                fr.chunks_exact(12)
                    .map(|p| std::array::from_fn(|k| f32_at(p, 4 * k)))
                    .collect()
            })
            .collect();
        out.push((objects, frames));
    }
    if at != bin.len() {
        return Err(bad(format!("{} bytes, read {at}", bin.len())));
    }
    Ok(out)
}

fn f32_at(b: &[u8], i: usize) -> f32 {
    f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

/// One played clip: the objects (in the order their vertices follow) and frame-major positions.
pub type PlayedClip = (Vec<Object>, Vec<Vec<[f32; 3]>>);

/// One mesh instance the player wrote: (node, mesh, primitive) and its vertex count.
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
pub struct Object {
    pub node: i64,
    pub mesh: i64,
    pub primitive: i64,
    pub count: usize,
}

/// Concatenate clips' frame-major positions (equal vertex counts) into one set of
/// trajectories; `None` when the clips' vertex counts differ.
pub fn concat_clips(clips: &[Vec<Vec<[f32; 3]>>]) -> Option<Trajectories> {
    let n = clips.first()?.first().map_or(0, |f| f.len());
    let total: usize = clips.iter().map(|c| c.len()).sum();
    let mut t = Trajectories::zeros(n, total);
    let mut f0 = 0;
    for c in clips {
        for fr in c {
            if fr.len() != n {
                return None;
            }
            for (v, p) in fr.iter().enumerate() {
                t.set(v, f0, *p);
            }
            f0 += 1;
        }
    }
    Some(t)
}
