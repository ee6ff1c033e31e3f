//! What a conversion bakes and welds, before anything is encoded.

use super::conversion_bake_options;
use super::reorder::{order_for_compression, VertexOrders};
use crate::bake::read::{BakeError, Document, PrimitiveData};
use crate::bake::repair;
use crate::bake::weld::{weld, Weld};
use crate::bake::{bake_instances, bake_rest, bake_with, BakeOptions, Instance, StreamSpace};
use crate::input::Sequence;
use std::collections::{BTreeSet, HashMap};

/// One stream to write: a clip's frames of one primitive instance.
#[derive(Debug, Clone)]
pub struct PlannedStream {
    pub clip: String,
    /// Index in the source's `animations`.
    pub animation: usize,
    pub fps: f64,
    /// How players show the time between frames (the clip's, [`crate::bake::BakedClip`]).
    pub interpolation: crate::bake::FrameInterpolation,
    pub instance: Instance,
    /// Frame 0 the base (rest pose, or bind pose with `keep_source`), then the clip's samples;
    /// glTF vertex order, node space.
    pub frames: Vec<Vec<[f32; 3]>>,
    /// Index into [`Plan::welds`].
    pub weld: usize,
}

/// A baked primitive's weld: its (mesh, primitive), the weld, and its glTF triangles.
pub type PrimitiveWeld = ((usize, usize), Weld, Vec<[u32; 3]>);

/// Everything baked for a conversion, before encoding.
#[derive(Debug, Clone, Default)]
pub struct Plan {
    pub streams: Vec<PlannedStream>,
    /// Baked instances, with their base POSITION (node space).
    pub instances: Vec<(Instance, Vec<[f32; 3]>)>,
    /// One weld per baked (mesh, primitive), with that primitive's triangles.
    pub welds: Vec<PrimitiveWeld>,
    /// Nodes whose streams are in world space: with `keep_source`, skinned nodes the output
    /// moves to the scene root without a transform ([`repair::movable_skinned_nodes`]).
    pub world_nodes: BTreeSet<usize>,
    /// Indices into [`Plan::welds`] whose triangles' corners were rotated to the order the
    /// meshopt index codec keeps ([`Plan::order_triangles_for_meshopt`]): the output writes
    /// their primitives new indices.
    pub reordered: BTreeSet<usize>,
    /// The welds whose triangles and vertices were put in the order meshopt codes best
    /// ([`super::reorder`]), with each one's `order[new] = old` (source glTF vertex of each
    /// output vertex): the output writes their primitives' attributes in that order.
    pub vertex_orders: VertexOrders,
}

impl Plan {
    /// Rotate the corners of each baked triangle list (mode TRIANGLES in `doc`) to an order
    /// the meshopt index codec gives back unchanged, so that compression codes the decoder's
    /// triangles with `TRIANGLES` (smaller than `INDICES`); the streams are encoded on them.
    pub fn order_triangles_for_meshopt(&mut self, doc: &Document) {
        for (w, ((m, p), weld, tris)) in self.welds.iter_mut().enumerate() {
            let prim = &doc.json["meshes"][*m]["primitives"][*p];
            if prim.get("mode").and_then(|v| v.as_u64()).unwrap_or(4) != 4 {
                continue;
            }
            let vertices = weld.map.len();
            match crate::gltf::meshopt::triangles_kept_by_codec(tris, vertices) {
                Some(t) if t != *tris => {
                    *tris = t;
                    self.reordered.insert(w);
                }
                _ => {}
            }
        }
    }

    /// Snap every baked instance's base POSITION to the exponential-filter grid whose step is
    /// at most 2^-`bits` of the base's bounding-box diagonal
    /// ([`ConvertOptions::position_bits`]), and its streams' frames to the same grid, so a
    /// vertex that stands still in the source stands still on the grid too (snapping the base
    /// alone would give every frame a constant offset to code).
    ///
    /// [`ConvertOptions::position_bits`]: super::ConvertOptions::position_bits
    pub fn snap_bases(&mut self, bits: u32) {
        use crate::gltf::meshopt::snap_to_grid;
        for (inst, base) in &mut self.instances {
            let grid = grid_for(base, bits);
            *base = base.iter().map(|&p| snap_to_grid(p, grid)).collect();
            for s in self.streams.iter_mut().filter(|s| s.instance == *inst) {
                s.frames[0] = base.clone();
                for f in s.frames.iter_mut().skip(1) {
                    for p in f.iter_mut() {
                        *p = snap_to_grid(*p, grid);
                    }
                }
            }
        }
    }
}

/// The exponential-filter grid of `positions` whose step is at most 2^-`bits` of their
/// bounding-box diagonal on every axis.
fn grid_for(positions: &[[f32; 3]], bits: u32) -> [i32; 3] {
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let diag = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f32>().sqrt();
    crate::gltf::meshopt::exponential_grid_within(positions, diag, bits)
}

/// Bake and weld what a conversion writes (deterministic: `verify` re-plans the source to
/// compare).
pub fn plan(doc: &Document, bake: &BakeOptions, keep_source: bool) -> Result<Plan, BakeError> {
    let first = bake_with(doc, bake)?;
    let mut set: BTreeSet<Instance> = BTreeSet::new();
    for c in &first {
        for s in &c.streams {
            set.insert((s.node, s.mesh, s.primitive));
        }
    }
    if set.is_empty() {
        return Ok(Plan::default());
    }
    // A skinned node loses its skin only whole: bake all its skinned primitives.
    let nodes: BTreeSet<usize> = set.iter().map(|i| i.0).collect();
    for &node in &nodes {
        let ndef = &doc.json["nodes"][node];
        if ndef.get("skin").is_none() {
            continue;
        }
        let mesh = ndef["mesh"].as_u64().unwrap_or(0) as usize;
        let np = doc.json["meshes"][mesh]["primitives"]
            .as_array()
            .map_or(0, Vec::len);
        for p in 0..np {
            let d = doc.primitive(mesh, p)?;
            if !d.skin_sets.is_empty() && !d.triangles.is_empty() {
                set.insert((node, mesh, p));
            }
        }
    }
    let always: Vec<Instance> = set.iter().copied().collect();
    let clips = bake_instances(doc, bake, &always)?;
    let rest = bake_rest(doc, bake)?;

    let mut welds: Vec<PrimitiveWeld> = Vec::new();
    let mut data: HashMap<(usize, usize), PrimitiveData> = HashMap::new();
    for &(_, m, p) in &always {
        if let std::collections::hash_map::Entry::Vacant(e) = data.entry((m, p)) {
            let d = doc.primitive(m, p)?;
            welds.push(((m, p), weld(&d), d.triangles.clone()));
            e.insert(d);
        }
    }
    let weld_of = |m: usize, p: usize| welds.iter().position(|w| w.0 == (m, p)).unwrap();

    let mut instances = Vec::new();
    let mut base_of: HashMap<Instance, Vec<[f32; 3]>> = HashMap::new();
    for &inst in &always {
        let base: Vec<[f32; 3]> = if keep_source {
            data[&(inst.1, inst.2)]
                .positions
                .iter()
                .map(|p| p.map(|x| x as f32))
                .collect()
        } else {
            let s = rest
                .streams
                .iter()
                .find(|s| (s.node, s.mesh, s.primitive) == inst)
                .ok_or_else(|| BakeError(format!("node {}: no rest pose baked", inst.0)))?;
            if s.space != StreamSpace::Node {
                return Err(singular(inst));
            }
            s.frames[0].clone()
        };
        base_of.insert(inst, base.clone());
        instances.push((inst, base));
    }
    let world_nodes: BTreeSet<usize> = if keep_source {
        repair::movable_skinned_nodes(&doc.json)
    } else {
        BTreeSet::new()
    };
    let mut streams = Vec::new();
    for c in clips {
        let Some(animation) = c.animation else {
            continue;
        };
        for s in c.streams {
            let inst = (s.node, s.mesh, s.primitive);
            let Some(base) = base_of.get(&inst) else {
                continue;
            };
            if s.space != StreamSpace::Node {
                return Err(singular(inst));
            }
            let mut frames = Vec::with_capacity(s.frames.len() + 1);
            frames.push(base.clone());
            if world_nodes.contains(&inst.0) {
                frames.extend(s.world_frames());
            } else {
                frames.extend(s.frames);
            }
            streams.push(PlannedStream {
                clip: c.name.clone(),
                animation,
                fps: c.fps,
                interpolation: c.interpolation,
                instance: inst,
                frames,
                weld: weld_of(inst.1, inst.2),
            });
        }
    }
    let vertex_orders = match keep_source {
        true => VertexOrders::new(),
        false => order_for_compression(doc, &mut welds, &mut instances, &mut streams),
    };
    Ok(Plan {
        streams,
        instances,
        welds,
        world_nodes,
        reordered: BTreeSet::new(),
        vertex_orders,
    })
}

/// What stream `k` of `plan` encodes: its frames and triangles on the codec (welded)
/// vertices, named after its clip.
pub fn stream_sequence(plan: &Plan, k: usize) -> Sequence {
    let s = &plan.streams[k];
    let (_, w, tris) = &plan.welds[s.weld];
    Sequence {
        name: s.clip.clone(),
        triangles: w.codec_triangles(tris),
        frames: s.frames.iter().map(|f| w.codec_frame(f)).collect(),
        fps: Some(s.fps as f32),
    }
}

pub(super) fn singular(inst: Instance) -> BakeError {
    BakeError(format!(
        "node {}: its world matrix is singular at some frame (a zero scale), so its skinned \
         frames cannot be expressed in its space; remove the zero scale or keep this mesh skinned",
        inst.0
    ))
}

/// The baked frames a conversion of `doc` wrote as its streams, in stream order (frame 0 the
/// base), for `verify` against a glTF original. `fps` is the rate the conversion used for
/// non-uniform clips.
pub fn source_frames(
    doc: &Document,
    fps: f64,
    keep_source: bool,
) -> Result<Vec<PlannedStream>, BakeError> {
    Ok(plan(doc, &conversion_bake_options(fps), keep_source)?.streams)
}

#[cfg(test)]
mod tests {
    use super::grid_for;

    /// The largest step of `grid` (a power of two per axis).
    fn step(grid: [i32; 3]) -> f64 {
        grid.iter().map(|&e| 2f64.powi(e)).fold(0.0, f64::max)
    }

    #[test]
    fn the_grid_step_follows_the_diagonal_and_the_offset_from_the_origin() {
        // a unit cube at the origin: the coarsest power of two at most √3 / 2^16 (2^-16)
        let cube = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]];
        let s = step(grid_for(&cube, 16));
        assert!(
            s <= 3f64.sqrt() / 65536.0 && s * 2.0 > 3f64.sqrt() / 65536.0,
            "{s}"
        );
        // a cube of side 1.2: 2^-15 would be a step above √3 · 1.2 / 2^16
        let big = [[0.0, 0.0, 0.0], [1.2, 1.2, 1.2]];
        let s = step(grid_for(&big, 16));
        assert!(s <= 3f64.sqrt() * 1.2 / 65536.0, "{s}");
        // the same cube 1000 units away: the same step bound at 12 bits, while at 16 bits
        // f32's 24 bits of mantissa are the finest the filter has
        let far = [[1000.0, 0.0, 0.0], [1001.0, 1.0, 1.0]];
        assert!(step(grid_for(&far, 12)) <= 3f64.sqrt() / 4096.0);
        assert_eq!(step(grid_for(&far, 16)), 2f64.powi(10 - 23));
        // a point (no extent) keeps every bit
        assert_eq!(step(grid_for(&[[2.0, 2.0, 2.0]], 16)), 2f64.powi(2 - 23));
    }
}
