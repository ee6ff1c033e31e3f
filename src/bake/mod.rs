//! Baking glTF animations (skins, morph targets, node hierarchy) into per-frame meshes.
//!
//! Stages, one file each: [`read`] (document, accessors, primitives, samplers) →
//! [`animation`] (samplers, local and world transforms) → [`skin`] / [`morph`] (vertex
//! deformation) → here: which primitive instances a clip deforms, and the frames.
//!
//! # Output spaces
//! Frames are in the node's local mesh space ([`StreamSpace::Node`]): a viewer renders
//! `node_world[f] · p` ([`BakedStream::world_frames`]), so the node's own (rigid) animation
//! stays separate from the deformation, and a converted file plays the frames as an ordinary
//! mesh under its node.
//! * Morph-only primitives: base + Σ wₖ · targetₖ.
//! * Skinned primitives: the spec's world-space result (Σ w · world(joint) · inverseBind · p;
//!   the skinned mesh node's own transform is ignored), taken into the node's space by the
//!   inverse of the node's world matrix at the same time. Only when that matrix is singular at
//!   some frame do the frames stay in world space ([`StreamSpace::World`], `node_world`
//!   identity).
//!
//! # What is baked
//! For each glTF animation (a clip), every (node, mesh, primitive) instance the clip deforms:
//! a skinned node whose joints (or their ancestors) the clip animates, unless all the joints the
//! primitive uses move together rigidly, or a node whose morph weights the clip animates (on a
//! primitive with POSITION targets). A mesh that only moves rigidly is not baked. Primitives
//! that are points or lines are not baked.
//!
//! # Agreement with engines
//! `tests/bake.rs` compares every frame with three.js (tools/three_eval.mjs) on the Khronos and
//! three.js samples of the data set (`SAC_DATA`), and on their gltfpack (KHR_mesh_quantization) variants
//! when gltfpack is available. Where the spec leaves room, three.js's choice is followed:
//! rotation keys and node rotations that are not exactly unit (rounded or quantized) are used as
//! given (only nearly equal LINEAR keys are renormalized, CUBICSPLINE results always are), and
//! a vertex whose skin weights sum to 0 follows the first joint of its first set. All nodes
//! with a mesh are baked, whether or not a scene lists them.
//!
//! # Frames
//! The clip's key times (union over its channels) when they are uniformly spaced; otherwise
//! about `fps` (default 30) frames per second, spaced so that the last frame is the last key.
//! Frames start at time 0 as a glTF player's clip does (it holds the first pose until a later
//! first key). With `resample_sparse_keys` (on for conversion,
//! [`crate::convert::conversion_bake_options`]) uniform keys sparser than `fps` are resampled
//! too, except in morph-weights clips under LINEAR or STEP samplers, whose positions are linear
//! in the weights: they keep their keys and play with the samplers' interpolation
//! ([`key_playback`]).
//!
//! # Conversion
//! [`weld`] merges the glTF vertices the source moves as one point; [`crate::convert`] bakes,
//! welds, encodes and writes a glTF asset with everything not baked passed through.

pub use sac_decoder::gltf::FrameInterpolation;

pub mod animation;
pub mod morph;
pub mod read;
pub mod repair;
pub mod skin;
pub mod weld;

pub use read::{BakeError, Document};

use animation::{Hierarchy, Pose};
use nalgebra::Matrix4;
use read::{err, Path};
use std::collections::{HashMap, HashSet};
use std::rc::Rc;

/// Options of [`bake_with`].
#[derive(Debug, Clone, Copy)]
pub struct BakeOptions {
    /// Sampling rate for clips whose key times are not uniform.
    pub fps: f64,
    /// Also bake primitives the clip only moves rigidly (a node animation above them, or all
    /// their joints moving as one body). Off for conversion; used to check the evaluator.
    pub include_rigid: bool,
    /// Resample clips whose uniform keys are sparser than `fps` (e.g. RiggedFigure: two keys
    /// 1.25 s apart) at `fps`. Off: the key times are used as the issue specifies.
    pub resample_sparse_keys: bool,
    /// Vertex-frames one clip may bake (capped at [`MAX_CLIP_VERTEX_FRAMES`]); lower it to bound
    /// the work a hostile file can ask for more tightly (a fuzzer, a service).
    pub max_vertex_frames: usize,
}

impl Default for BakeOptions {
    fn default() -> Self {
        BakeOptions {
            fps: 30.0,
            include_rigid: false,
            resample_sparse_keys: false,
            max_vertex_frames: MAX_CLIP_VERTEX_FRAMES,
        }
    }
}

/// Most frames one clip may have (a hostile or mistaken duration cannot exhaust memory).
pub const MAX_FRAMES: usize = 1 << 20;

/// The space a stream's frames are in (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamSpace {
    /// World space (skinned primitives; the node's transform is ignored).
    World,
    /// The node's local mesh space; `node_world[f]` places frame `f` in the world.
    Node,
}

/// One deformed primitive instance over a clip.
#[derive(Debug, Clone)]
pub struct BakedStream {
    pub node: usize,
    pub mesh: usize,
    pub primitive: usize,
    pub space: StreamSpace,
    /// `frames[f][v]`: position of glTF vertex `v` at frame `f`, in `space`.
    pub frames: Vec<Vec<[f32; 3]>>,
    /// The node's world matrix per frame (column-major); identity for `World` streams.
    pub node_world: Vec<[f32; 16]>,
    pub triangles: Vec<[u32; 3]>,
    /// `normals[f][v]`: the source's unit normal of glTF vertex `v` at frame `f`, in `space`
    /// (NORMAL morphed by the NORMAL targets, skinned as three.js skins normals); empty when
    /// the primitive has no NORMAL. A viewer shows `normal_matrix(node_world[f]) · n`
    /// ([`BakedStream::world_normals`]).
    pub normals: Vec<Vec<[f32; 3]>>,
}

impl BakedStream {
    /// Turn the frames baked so far back into world space (a node matrix turned singular).
    fn make_world(&mut self) {
        self.frames = self.world_frames();
        self.normals = self.world_normals();
        for m in &mut self.node_world {
            *m = identity16();
        }
        self.space = StreamSpace::World;
    }

    /// Normals in world space, as a viewer shades them (unit length; the normal matrix of the
    /// node's world matrix, i.e. its inverse transpose).
    pub fn world_normals(&self) -> Vec<Vec<[f32; 3]>> {
        if self.space == StreamSpace::World {
            return self.normals.clone();
        }
        self.normals
            .iter()
            .zip(&self.node_world)
            .map(|(f, m)| {
                let m = Matrix4::<f64>::from_column_slice(&m.map(|x| x as f64));
                let nm = normal_matrix(&m);
                f.iter()
                    .map(|n| {
                        unit(nm * nalgebra::Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64))
                    })
                    .collect()
            })
            .collect()
    }

    /// Frames in world space, where a viewer renders them.
    pub fn world_frames(&self) -> Vec<Vec<[f32; 3]>> {
        if self.space == StreamSpace::World {
            return self.frames.clone();
        }
        self.frames
            .iter()
            .zip(&self.node_world)
            .map(|(f, m)| {
                let m = Matrix4::<f64>::from_column_slice(&m.map(|x| x as f64));
                f.iter()
                    .map(|p| {
                        let v =
                            m * nalgebra::Vector4::new(p[0] as f64, p[1] as f64, p[2] as f64, 1.0);
                        [v.x as f32, v.y as f32, v.z as f32]
                    })
                    .collect()
            })
            .collect()
    }
}

/// One glTF animation baked.
#[derive(Debug, Clone)]
pub struct BakedClip {
    /// The animation's name (`animation_<index>` when it has none).
    pub name: String,
    /// Index in `animations` (`None` for [`bake_rest`]).
    pub animation: Option<usize>,
    /// Frame rate: 1 / key interval for uniform keys, else the requested rate.
    pub fps: f64,
    /// Time of each frame in seconds (glTF time: frame 0 at 0, or at a negative first key).
    pub times: Vec<f64>,
    /// How a player shows the time between frames: the samplers' own where the frames are the
    /// keys of a morph-weights clip (exact), `Step` for a sampled clip whose channels all step,
    /// else `Linear` (see [`sampled_playback`]).
    pub interpolation: FrameInterpolation,
    pub streams: Vec<BakedStream>,
}

/// Bake every animation of `doc` at the default 30 fps for non-uniform clips.
pub fn bake(doc: &Document) -> Result<Vec<BakedClip>, BakeError> {
    bake_with(doc, &BakeOptions::default())
}

/// Frame times of a clip: its key times when uniform, else `fps` from first to last key.
pub fn frame_times(anim: &read::Animation, fps: f64) -> (f64, Vec<f64>) {
    frame_times_with(anim, fps, false)
}

/// [`frame_times`]; with `resample_sparse`, uniform keys further apart than `1 / fps` are
/// resampled at `fps` too (in-between poses of skins are not linear in vertex positions).
///
/// The frames follow the clip's own timeline as glTF players show it: a clip plays from time
/// 0 and holds its first key's pose until that key, so the frames start at 0 (whole key
/// intervals of the first pose before a first key at `t0 > 0`), are uniformly spaced, and the
/// last is the last key. Resampled clips take the rate at or just above `fps` that lands a
/// frame on the last key. Returns (frames per second, frame times in seconds).
pub fn frame_times_with(
    anim: &read::Animation,
    fps: f64,
    resample_sparse: bool,
) -> (f64, Vec<f64>) {
    let keys = clip_keys(anim);
    if keys.len() <= 1 {
        return (
            fps,
            keys.first().map(|&t| vec![t]).unwrap_or_else(|| vec![0.0]),
        );
    }
    let (t0, t1) = (keys[0], *keys.last().unwrap());
    let dt = (t1 - t0) / (keys.len() - 1) as f64;
    let uniform = keys
        .windows(2)
        .all(|w| ((w[1] - w[0]) - dt).abs() <= (1e-3 * dt).max(2e-6));
    // the pose is held from 0 to a positive first key; negative key times start the clip
    let start = t0.min(0.0);
    let lead = (t0 - start) / dt;
    let lead_whole = lead.round();
    let aligned = (lead - lead_whole).abs() <= 1e-3 && lead_whole < MAX_FRAMES as f64;
    if uniform && aligned && !(resample_sparse && dt > 1.0 / fps * (1.0 + 1e-6)) {
        let mut times: Vec<f64> = (0..lead_whole as usize)
            .map(|i| start + i as f64 * dt)
            .collect();
        times.extend(keys);
        return (1.0 / dt, times);
    }
    let intervals = ((t1 - start) * fps - 1e-6)
        .ceil()
        .clamp(1.0, (MAX_FRAMES - 1) as f64);
    let rate = intervals / (t1 - start);
    let n = intervals as usize + 1;
    let times = (0..n)
        .map(|i| {
            if i + 1 == n {
                t1
            } else {
                (start + i as f64 / rate).min(t1)
            }
        })
        .collect();
    (rate, times)
}

/// How a player shows a clip's frames between their times, when the frames are the clip's
/// own keys: `Linear` when every channel animates morph weights with LINEAR samplers (the
/// positions are then linear in time between keys, so blending frames is exact), `Step` when
/// every channel is a STEP weights channel. `None`: the clip must be sampled (skins, node
/// transforms, CUBICSPLINE, mixed interpolations).
pub fn key_playback(anim: &read::Animation) -> Option<FrameInterpolation> {
    let first = anim.channels.first()?.sampler.interpolation;
    let morph_only = anim
        .channels
        .iter()
        .all(|c| c.path == read::Path::Weights && c.sampler.interpolation == first);
    match first {
        _ if !morph_only => None,
        read::Interpolation::Linear => Some(FrameInterpolation::Linear),
        read::Interpolation::Step => Some(FrameInterpolation::Step),
        read::Interpolation::CubicSpline => None,
    }
}

/// How a player shows a sampled clip's frames between their times: `Step` when every channel
/// steps (the source holds its poses), else `Linear`. The frames sample a continuous motion
/// at `fps` or denser, so blending neighbours stays within the motion's curvature over one
/// frame interval, where holding a frame lags the source by up to a whole interval (a
/// 30 fps clip shown at 60 Hz stutters).
pub fn sampled_playback(anim: &read::Animation) -> FrameInterpolation {
    if anim
        .channels
        .iter()
        .all(|c| c.sampler.interpolation == read::Interpolation::Step)
    {
        FrameInterpolation::Step
    } else {
        FrameInterpolation::Linear
    }
}

/// The clip's key times: the union over its channels, sorted, keys within 1 µs merged.
fn clip_keys(anim: &read::Animation) -> Vec<f64> {
    let mut keys: Vec<f64> = anim
        .channels
        .iter()
        .flat_map(|c| c.sampler.times.iter().copied())
        .collect();
    keys.sort_by(f64::total_cmp);
    keys.dedup_by(|a, b| (*a - *b).abs() <= 1e-6);
    keys
}

/// Whether `times` (from [`frame_times_with`]) are the clip's keys, after the frames that
/// hold the first pose before a positive first key.
fn frames_are_keys(anim: &read::Animation, times: &[f64]) -> bool {
    let keys = clip_keys(anim);
    let Some(&t0) = keys.first() else {
        return false;
    };
    let at_keys: Vec<f64> = times.iter().copied().filter(|&t| t >= t0 - 1e-6).collect();
    at_keys.len() == keys.len()
        && at_keys
            .iter()
            .zip(&keys)
            .all(|(a, b)| (a - b).abs() <= 1e-6)
}

/// Bake every animation of `doc`.
pub fn bake_with(doc: &Document, opts: &BakeOptions) -> Result<Vec<BakedClip>, BakeError> {
    bake_impl(doc, opts, false, &[])
}

/// A primitive instance: (node, mesh, primitive).
pub type Instance = (usize, usize, usize);

/// [`bake_with`], and also every instance of `always` in every clip that moves it at all (its
/// joints, its node or the node's ancestors, or its weights), rigidly or not. A converter that
/// removes an instance's skin must give it a stream in every clip that moved it.
pub fn bake_instances(
    doc: &Document,
    opts: &BakeOptions,
    always: &[Instance],
) -> Result<Vec<BakedClip>, BakeError> {
    bake_impl(doc, opts, false, always)
}

/// The rest pose (no animation: node transforms and node / mesh default morph weights) of every
/// skinned or morphed primitive instance (every instance with `include_rigid`), as a one-frame
/// clip named "rest" with `animation: None`.
pub fn bake_rest(doc: &Document, opts: &BakeOptions) -> Result<BakedClip, BakeError> {
    Ok(bake_impl(doc, opts, true, &[])?.remove(0))
}

/// Budgets checked before baking allocates, so that a small hostile file cannot exhaust memory
/// or time: primitive instances a document may bake, vertex-frames (glTF vertices × frames,
/// summed over the streams) one clip and all clips together may produce (2²⁴ vertex-frames are
/// 200 MB of positions and as much of normals), and node-frames (world matrices evaluated).
pub const MAX_INSTANCES: usize = 1 << 14;
pub const MAX_CLIP_VERTEX_FRAMES: usize = 1 << 24;
pub const MAX_TOTAL_VERTEX_FRAMES: usize = 1 << 25;
pub const MAX_NODE_FRAMES: usize = 1 << 26;
/// Largest baked coordinate magnitude accepted: far beyond any real asset, and small enough
/// that squared distances and differences in the codec stay finite in `f32`.
pub const MAX_COORDINATE: f64 = 1e15;

/// A primitive instance and what deforms it. Instances of one mesh share its data.
struct Candidate {
    node: usize,
    mesh: usize,
    primitive: usize,
    data: Rc<read::PrimitiveData>,
    skin: Option<Rc<skin::Skin>>,
    default_weights: Vec<f64>,
}

fn bake_impl(
    doc: &Document,
    opts: &BakeOptions,
    rest: bool,
    always: &[Instance],
) -> Result<Vec<BakedClip>, BakeError> {
    if !(opts.fps.is_finite() && opts.fps > 0.0) {
        return err(format!("fps {} must be positive", opts.fps));
    }
    let h = Hierarchy::new(doc)?;
    let anims: Vec<read::Animation> = if rest {
        vec![read::Animation {
            name: "rest".into(),
            channels: Vec::new(),
        }]
    } else {
        (0..doc.count("animations"))
            .map(|a| doc.animation(a))
            .collect::<Result<_, _>>()?
    };
    let candidates = read_candidates(doc, &h, opts)?;
    let always: HashSet<Instance> = always.iter().copied().collect();
    let mut clips = Vec::with_capacity(anims.len());
    let mut total_vertex_frames = 0usize;
    for (ai, anim) in anims.iter().enumerate() {
        // morph clips at their keys: positions are linear in the weights
        let keyed = key_playback(anim);
        let resample = opts.resample_sparse_keys && keyed.is_none();
        let (fps, times) = frame_times_with(anim, opts.fps, resample);
        let interpolation = match keyed {
            Some(i) if frames_are_keys(anim, &times) => i,
            _ => sampled_playback(anim),
        };
        if times.len() >= MAX_FRAMES {
            return err(format!(
                "animation {ai}: {} frames or more (limit {MAX_FRAMES}); check its key times",
                times.len()
            ));
        }
        let chosen = choose(ai, anim, &candidates, &h, opts, rest, &always)?;
        let vertices: usize = chosen
            .iter()
            .map(|&(ci, _)| candidates[ci].data.positions.len())
            .sum();
        let vertex_frames = vertices.saturating_mul(times.len());
        total_vertex_frames = total_vertex_frames.saturating_add(vertex_frames);
        let clip_limit = opts.max_vertex_frames.min(MAX_CLIP_VERTEX_FRAMES);
        if vertex_frames > clip_limit || total_vertex_frames > MAX_TOTAL_VERTEX_FRAMES {
            return err(format!(
                "animation {ai}: {} frames of {vertices} vertices ({total_vertex_frames} \
                 vertex-frames with the clips before it) exceed the limit of {clip_limit} per \
                 clip and {MAX_TOTAL_VERTEX_FRAMES} in all",
                times.len(),
            ));
        }
        if !chosen.is_empty() && doc.count("nodes").saturating_mul(times.len()) > MAX_NODE_FRAMES {
            return err(format!(
                "animation {ai}: {} frames of {} nodes exceed the limit of {MAX_NODE_FRAMES} node-frames",
                times.len(),
                doc.count("nodes")
            ));
        }
        let streams = bake_clip(&h, anim, &candidates, &chosen, &times, opts, rest)
            .map_err(|(frame, node)| {
                BakeError(format!(
                    "animation {ai} frame {frame}: node {node}'s baked positions are not finite or exceed {MAX_COORDINATE:e} in magnitude (check its weights, transforms and inverse bind matrices)"
                ))
            })?;
        clips.push(BakedClip {
            name: if anim.name.is_empty() {
                format!("animation_{ai}")
            } else {
                anim.name.clone()
            },
            animation: if rest { None } else { Some(ai) },
            fps,
            times,
            interpolation,
            streams,
        });
    }
    Ok(clips)
}

/// Every mesh primitive instance some clip could deform (skinned, morphed, or any with
/// `include_rigid`), each primitive and skin read once however many nodes instance it.
fn read_candidates(
    doc: &Document,
    h: &Hierarchy,
    opts: &BakeOptions,
) -> Result<Vec<Candidate>, BakeError> {
    let mut candidates = Vec::new();
    let mut skins: Vec<Option<Rc<skin::Skin>>> = vec![None; doc.count("skins")];
    let mut prims: HashMap<(usize, usize), Rc<read::PrimitiveData>> = HashMap::new();
    for node in 0..doc.count("nodes") {
        let ndef = doc.get("nodes", node).unwrap();
        let what = || format!("node {node}");
        if !ndef.is_object() {
            return err(format!("node {node} is not an object"));
        }
        let Some(mesh) = read::get_ref(&doc.json, ndef, "mesh", "meshes", &what)? else {
            continue;
        };
        let skin_index = read::get_ref(&doc.json, ndef, "skin", "skins", &what)?;
        let mdef = doc.get("meshes", mesh).unwrap();
        let nprims = mdef
            .get("primitives")
            .and_then(|p| p.as_array())
            .map(|p| p.len())
            .unwrap_or(0);
        for primitive in 0..nprims {
            let data = match prims.get(&(mesh, primitive)) {
                Some(d) => d.clone(),
                None => {
                    let d = Rc::new(doc.primitive(mesh, primitive)?);
                    prims.insert((mesh, primitive), d.clone());
                    d
                }
            };
            if data.triangles.is_empty() {
                continue; // points / lines: not baked
            }
            let skin = match skin_index {
                Some(s) if !data.skin_sets.is_empty() => {
                    if skins[s].is_none() {
                        skins[s] = Some(Rc::new(skin::Skin::read(doc, s)?));
                    }
                    let sk = skins[s].clone().unwrap();
                    sk.check_primitive(&data, mesh, primitive)?;
                    Some(sk)
                }
                _ => None,
            };
            let ntargets = data.targets.len();
            if skin.is_none() && ntargets == 0 && !opts.include_rigid {
                continue; // can only move rigidly
            }
            if candidates.len() == MAX_INSTANCES {
                return err(format!(
                    "node {node}: more than {MAX_INSTANCES} deformable primitive instances (the limit)"
                ));
            }
            let default_weights = default_weights(h, node, mdef, ntargets);
            candidates.push(Candidate {
                node,
                mesh,
                primitive,
                data,
                skin,
                default_weights,
            });
        }
    }
    Ok(candidates)
}

/// The morph weights of `node`'s mesh when no clip drives them: the node's, else the mesh's,
/// else zero; padded or cut to the primitive's target count.
fn default_weights(
    h: &Hierarchy,
    node: usize,
    mdef: &serde_json::Value,
    ntargets: usize,
) -> Vec<f64> {
    let mut default_weights = vec![0.0; ntargets];
    let mw = mdef.get("weights").and_then(|w| w.as_array());
    let nw = h.node_weights[node].as_ref();
    let src: Option<Vec<f64>> = match (nw, mw) {
        (Some(w), _) => Some(w.clone()),
        (None, Some(w)) => Some(w.iter().filter_map(|x| x.as_f64()).collect()),
        _ => None,
    };
    if let Some(w) = src {
        for (k, d) in default_weights.iter_mut().enumerate() {
            *d = w.get(k).copied().unwrap_or(0.0);
        }
    }
    default_weights
}

/// The candidates clip `anim` deforms, with whether each is morphed (or forced by `always`),
/// i.e. cannot be dropped later for moving rigidly.
fn choose(
    ai: usize,
    anim: &read::Animation,
    candidates: &[Candidate],
    h: &Hierarchy,
    opts: &BakeOptions,
    rest: bool,
    always: &HashSet<Instance>,
) -> Result<Vec<(usize, bool)>, BakeError> {
    let n = h.parent.len();
    // first weights channel of each node, and the nodes under a TRS channel
    let mut weights_channel: Vec<Option<usize>> = vec![None; n];
    for (k, ch) in anim.channels.iter().enumerate().rev() {
        if ch.path == Path::Weights && ch.node < n {
            weights_channel[ch.node] = Some(k);
        }
    }
    let moved = h.moved_subtrees(
        anim.channels
            .iter()
            .filter(|ch| ch.path != Path::Weights)
            .map(|ch| ch.node),
    );
    let mut chosen = Vec::new();
    for (ci, c) in candidates.iter().enumerate() {
        let weights = weights_channel[c.node].map(|k| &anim.channels[k]);
        let morphs = !c.data.targets.is_empty() && weights.is_some();
        if let Some(w) = weights {
            if w.sampler.components != c.data.targets.len() && !c.data.targets.is_empty() {
                return err(format!(
                    "animation {ai}: weights channel on node {} has {} weights, mesh {} primitive {} has {} morph targets",
                    c.node,
                    w.sampler.components,
                    c.mesh,
                    c.primitive,
                    c.data.targets.len()
                ));
            }
        }
        let joints_move = c
            .skin
            .as_ref()
            .is_some_and(|s| s.joints.iter().any(|&j| moved[j]));
        let moves = opts.include_rigid && moved[c.node];
        let forced = always.contains(&(c.node, c.mesh, c.primitive))
            && (weights.is_some() || moved[c.node] || joints_move);
        if morphs || joints_move || moves || rest || forced {
            chosen.push((ci, morphs || forced));
        }
    }
    Ok(chosen)
}

/// The frames of the `chosen` candidates at `times`; skinned ones whose joints all moved as one
/// rigid body are dropped (a single-frame clip cannot show deformation either way: kept).
fn bake_clip(
    h: &Hierarchy,
    anim: &read::Animation,
    candidates: &[Candidate],
    chosen: &[(usize, bool)],
    times: &[f64],
    opts: &BakeOptions,
    rest: bool,
) -> Result<Vec<BakedStream>, (usize, usize)> {
    let mut streams: Vec<BakedStream> = chosen
        .iter()
        .map(|&(ci, _)| {
            let c = &candidates[ci];
            BakedStream {
                node: c.node,
                mesh: c.mesh,
                primitive: c.primitive,
                space: StreamSpace::Node,
                frames: Vec::with_capacity(times.len()),
                node_world: Vec::with_capacity(times.len()),
                triangles: c.data.triangles.clone(),
                normals: Vec::new(),
            }
        })
        .collect();
    let mut first_mats: Vec<Vec<Matrix4<f64>>> = vec![Vec::new(); chosen.len()];
    let mut rigid: Vec<bool> = chosen.iter().map(|&(_, morphs)| !morphs).collect();
    for (f, &t) in times.iter().enumerate() {
        let pose = Pose::at(h, anim, t);
        let world = h.world(&pose);
        for (si, &(ci, morphs)) in chosen.iter().enumerate() {
            let c = &candidates[ci];
            let weights = pose.weights[c.node]
                .as_deref()
                .unwrap_or(&c.default_weights);
            let local = morph::apply(&c.data, weights);
            let local_normals = morph::apply_normals(&c.data, weights);
            let s = &mut streams[si];
            let positions = match &c.skin {
                Some(sk) => {
                    let joint_mats = sk.joint_matrices(&world);
                    if first_mats[si].is_empty() {
                        first_mats[si] = joint_mats.clone();
                    } else if rigid[si] && !morphs {
                        rigid[si] = skin::moves_rigidly(
                            &first_mats[si],
                            &joint_mats,
                            &sk.used_joints(&c.data),
                        );
                    }
                    let skinned = skin::apply(&c.data, &local, &joint_mats);
                    let skinned_normals = skin::apply_normals(&c.data, &local_normals, &joint_mats);
                    push_skinned(s, &world[c.node], skinned, skinned_normals)
                }
                None => {
                    rigid[si] = false;
                    s.node_world.push(to16(&world[c.node]));
                    if !local_normals.is_empty() {
                        s.normals
                            .push(local_normals.iter().map(|n| unit(vec3(n))).collect());
                    }
                    local
                }
            };
            if positions
                .iter()
                .flatten()
                .any(|x| !x.is_finite() || x.abs() > MAX_COORDINATE)
            {
                return Err((f, c.node));
            }
            s.frames.push(
                positions
                    .iter()
                    .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
                    .collect(),
            );
        }
    }
    Ok(streams
        .drain(..)
        .zip(rigid)
        .filter(|(_, r)| !*r || times.len() == 1 || opts.include_rigid || rest)
        .map(|(s, _)| s)
        .collect())
}

fn vec3(n: &[f64; 3]) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::new(n[0], n[1], n[2])
}

/// Take one skinned frame (world space, as the spec defines skinning) into the node's space
/// (see the module docs), or keep the stream in world space once the node's matrix is
/// singular; records the frame's node matrix and normals. Returns the positions to store.
fn push_skinned(
    s: &mut BakedStream,
    node_world: &Matrix4<f64>,
    skinned: Vec<[f64; 3]>,
    skinned_normals: Vec<[f64; 3]>,
) -> Vec<[f64; 3]> {
    match node_world.try_inverse() {
        Some(inv) if s.space == StreamSpace::Node => {
            s.node_world.push(to16(node_world));
            // three.js: object normal = inverse(node world) · skinned normal, shaded with the
            // node's normal matrix
            let lin = inv.fixed_view::<3, 3>(0, 0).into_owned();
            if !skinned_normals.is_empty() {
                s.normals.push(
                    skinned_normals
                        .iter()
                        .map(|n| unit(lin * vec3(n)))
                        .collect(),
                );
            }
            skinned
                .iter()
                .map(|p| {
                    let v = inv * nalgebra::Vector4::new(p[0], p[1], p[2], 1.0);
                    [v.x, v.y, v.z]
                })
                .collect()
        }
        _ => {
            if s.space == StreamSpace::Node {
                s.make_world();
            }
            s.node_world.push(identity16());
            if !skinned_normals.is_empty() {
                s.normals
                    .push(skinned_normals.iter().map(|n| unit(vec3(n))).collect());
            }
            skinned
        }
    }
}

/// The normal matrix of `m`: the inverse transpose of its linear part (identity if singular).
fn normal_matrix(m: &Matrix4<f64>) -> nalgebra::Matrix3<f64> {
    let lin = m.fixed_view::<3, 3>(0, 0).into_owned();
    lin.try_inverse()
        .map(|i| i.transpose())
        .unwrap_or_else(nalgebra::Matrix3::identity)
}

/// `v` normalized as f32; `+Z` when it has no direction (as the decoder's vertex normals).
fn unit(v: nalgebra::Vector3<f64>) -> [f32; 3] {
    let n = v.norm();
    if n.is_finite() && n > 1e-300 {
        [(v.x / n) as f32, (v.y / n) as f32, (v.z / n) as f32]
    } else {
        [0.0, 0.0, 1.0]
    }
}

fn to16(m: &Matrix4<f64>) -> [f32; 16] {
    let mut a = [0f32; 16];
    for (k, x) in m.as_slice().iter().enumerate() {
        a[k] = *x as f32;
    }
    a
}

fn identity16() -> [f32; 16] {
    let mut a = [0f32; 16];
    a[0] = 1.0;
    a[5] = 1.0;
    a[10] = 1.0;
    a[15] = 1.0;
    a
}
