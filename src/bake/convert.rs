//! `gltf-sac in.glb out.glb`: bake every clip of a glTF asset, weld, encode each deformed
//! primitive instance per clip as one `EXT_spectral_animation` stream, and write the asset with
//! everything not baked passed through.
//!
//! # What the output holds
//! * The source JSON, copied; only what was baked is edited. Buffers are re-packed into one
//!   (the GLB BIN chunk): every bufferView that is still used keeps its bytes (and its
//!   `byteOffset` modulo 4); external images are embedded as bufferViews with their bytes
//!   unchanged. Accessors and bufferViews that only baked data used are removed and the rest
//!   renumbered — unless the asset uses an extension this module does not know (which might
//!   name accessors), then nothing is removed.
//! * A baked primitive gets a new f32 POSITION: the **rest pose in the node's space** (node
//!   transforms and default morph weights, no animation; for skins, the skinned rest pose taken
//!   into the node's space), so a viewer without the extension shows it where the source stood.
//!   Its JOINTS_n / WEIGHTS_n and morph targets are removed (mesh / node `weights` and
//!   `extras.targetNames` when no target is left), the node's `skin` too, and every animation
//!   channel that only drove baked primitives: `weights` of baked nodes, and joint channels
//!   whose node's whole subtree is joints of removed skins with nothing else to show (no mesh,
//!   camera or extension). Animations left without channels are removed. NORMAL is recomputed
//!   from the rest pose when the rest pose is not the bind pose; otherwise kept.
//! * TANGENT of a baked primitive is removed: the stream deforms the primitive and the tangents
//!   would not follow (the decoder computes normals per frame, not tangents); glTF clients
//!   generate tangents when a material needs them (three.js: per-pixel from screen-space
//!   derivatives). Kept only when the material has a normal texture, where the validator
//!   requires a tangent space (MESH_PRIMITIVE_GENERATED_TANGENT_SPACE), as the rest pose's.
//! * NORMAL morph targets (`normal_targets`, default on): a morph-only primitive (no skin) whose
//!   every target has NORMAL keeps its targets as NORMAL-only targets, with the source NORMAL
//!   as their base, the mesh / node weights and the weights channels; its streams say
//!   `normals: "morphTargets"` (schema/README.md, "Normals"), so clients shade the decoded
//!   frames with the source's own morphed normals. Positions come from the stream only.
//! * Source data the validator rejects and that can be repaired without changing what is shown
//!   ([`super::repair`]): non-normalized WEIGHTS of primitives that keep their skin, skinned
//!   nodes with a parent or a transform. Each repair is a line of [`Converted::notices`].
//! * `keep_source`: nothing is removed (the extension is additive); the new POSITION holds the
//!   bind pose (the source's POSITION as f32), which the source skin / targets still deform in
//!   viewers without the extension.
//! * Several nodes instancing one mesh: each baked instance shows its own rest pose, so every
//!   baked instance but the first gets its own copy of the mesh (appended to `meshes`; the
//!   copy shares every accessor except POSITION).
//!
//! # Streams
//! One per clip and deformed primitive instance, named after the clip: frame 0 is the base
//! POSITION (the rest pose), frames 1… the clip's samples in the node's space (`firstFrame`
//! 1), welded ([`super::weld`]) through a `vertexMap`. Once an instance is baked, every clip
//! that moves it at all (even rigidly) gets a stream for it, since its skin is gone.

use super::read::{BakeError, Document, PrimitiveData};
use super::repair;
use super::weld::{weld, Weld};
use super::{bake_instances, bake_rest, bake_with, BakeOptions, Instance, StreamSpace};
use crate::container::document::{vec3_bytes, ARRAY_BUFFER, UNSIGNED_INT, UNSIGNED_SHORT};
use crate::container::{add_streams, StreamRecord, StreamTarget};
use crate::encode::{self, EncoderOptions, TrajectoryFit};
use crate::input::Sequence;
use crate::rate::{self, Expansion, Request, SearchOptions, Trial};
use sac_decoder::normals::vertex_normals;
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

/// Options of [`convert`].
#[derive(Debug, Clone)]
pub struct ConvertOptions {
    pub bake: BakeOptions,
    pub encoder: EncoderOptions,
    /// Keep skins, morph targets and channels of baked primitives (the extension is additive).
    pub keep_source: bool,
    /// Morph-only primitives whose every target has NORMAL keep those NORMAL displacements
    /// (as NORMAL-only targets, with the weights and their channels) and their streams say
    /// `normals: "morphTargets"`, so clients shade with the source's morphed normals rather
    /// than normals computed from the decoded positions. Off: every baked primitive's targets
    /// are removed (smaller; normals computed).
    pub normal_targets: bool,
    /// Rate control: each stream's settings are searched for ([`crate::rate::search`]) on
    /// top of `encoder`, instead of `encoder` as it is.
    pub rate: Option<RateOptions>,
}

/// Rate control of a conversion: one search per stream, each scored where `verify` measures
/// it (the glTF vertices and triangles the welded stream expands to).
#[derive(Debug, Clone)]
pub struct RateOptions {
    pub request: Request,
    /// Limits and candidates of each stream's search (its `scoring` is set per stream).
    pub search: SearchOptions,
}

impl RateOptions {
    /// `request` with the search options the CLI uses for it.
    pub fn new(request: Request) -> Self {
        RateOptions {
            request,
            search: SearchOptions::for_request(&request),
        }
    }
}

/// What [`convert_with`] reports while it works.
#[derive(Debug)]
pub enum Progress<'a> {
    /// Stream `stream` of `streams` (without rate control): `frame` of `frames` encoded.
    Frame {
        stream: usize,
        streams: usize,
        frame: usize,
        frames: usize,
    },
    /// Stream `stream` of `streams` (rate control): the search starts on it.
    Search {
        stream: usize,
        streams: usize,
        clip: &'a str,
        node: usize,
        /// Codec vertices × (frames − 1).
        vertex_frames: usize,
    },
    /// Rate control on stream `stream`: one trial encode finished.
    Trial {
        stream: usize,
        streams: usize,
        trial: &'a Trial,
    },
    /// Rate control on stream `stream`: the search chose this.
    Chosen {
        stream: usize,
        streams: usize,
        clip: &'a str,
        node: usize,
        rate: &'a rate::Summary,
    },
}

impl Default for ConvertOptions {
    fn default() -> Self {
        ConvertOptions {
            bake: conversion_bake_options(30.0),
            encoder: EncoderOptions::default(),
            keep_source: false,
            normal_targets: true,
            rate: None,
        }
    }
}

/// The bake options conversion uses at `fps`.
///
/// `resample_sparse_keys` is on: uniform key times are used as they are only when they are not
/// sparser than `fps`. Skinned in-between poses are not linear in vertex positions (joints
/// rotate), so a clip keyed every 1.25 s (RiggedFigure) played back by linear interpolation of
/// its key frames would cut corners that engines, which interpolate the joint rotations, do
/// not; sampling at `fps` keeps what engines show.
pub fn conversion_bake_options(fps: f64) -> BakeOptions {
    BakeOptions {
        fps,
        include_rigid: false,
        resample_sparse_keys: true,
    }
}

/// One stream to write: a clip's frames of one primitive instance.
#[derive(Debug, Clone)]
pub struct PlannedStream {
    pub clip: String,
    /// Index in the source's `animations`.
    pub animation: usize,
    pub fps: f64,
    pub instance: Instance,
    /// Frame 0 the base (rest pose, or bind pose with `keep_source`), then the clip's samples;
    /// glTF vertex order, node space.
    pub frames: Vec<Vec<[f32; 3]>>,
    /// Index into [`Plan::welds`].
    pub weld: usize,
}

/// A baked primitive's weld: its (mesh, primitive), the weld, and its glTF triangles.
pub type PrimitiveWeld = ((usize, usize), Weld, Vec<[u32; 3]>);

/// Calls `f` on every JSON value of a document that holds an index of one kind.
type RefVisitor = fn(&mut Value, &mut dyn FnMut(&mut Value));

/// Everything baked for a conversion, before encoding.
#[derive(Debug, Clone)]
pub struct Plan {
    pub streams: Vec<PlannedStream>,
    /// Baked instances, with their base POSITION (node space).
    pub instances: Vec<(Instance, Vec<[f32; 3]>)>,
    /// One weld per baked (mesh, primitive), with that primitive's triangles.
    pub welds: Vec<PrimitiveWeld>,
    /// Nodes whose streams are in world space: with `keep_source`, skinned nodes the output
    /// moves to the scene root without a transform ([`repair::movable_skinned_nodes`]).
    pub world_nodes: BTreeSet<usize>,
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
        return Ok(Plan {
            streams: Vec::new(),
            instances: Vec::new(),
            welds: Vec::new(),
            world_nodes: BTreeSet::new(),
        });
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
                instance: inst,
                frames,
                weld: weld_of(inst.1, inst.2),
            });
        }
    }
    Ok(Plan {
        streams,
        instances,
        welds,
        world_nodes,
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

fn singular(inst: Instance) -> BakeError {
    BakeError(format!(
        "node {}: its world matrix is singular at some frame (a zero scale), so its skinned \
         frames cannot be expressed in its space; remove the zero scale or keep this mesh skinned",
        inst.0
    ))
}

/// What [`convert`] produced.
pub struct Converted {
    pub json: Value,
    pub bin: Vec<u8>,
    pub plan: Plan,
    /// Per stream: the encoder's result summary.
    pub encoded: Vec<EncodedSummary>,
    /// Repairs made to passed-through source data ([`super::repair`]), one line each.
    pub notices: Vec<String>,
}

#[derive(Debug, Clone)]
pub struct EncodedSummary {
    pub clip: String,
    pub node: usize,
    pub frames: usize,
    pub gltf_vertices: usize,
    pub codec_vertices: usize,
    pub bytes: usize,
    /// Encode seconds (with rate control: the whole search, every trial and basis).
    pub seconds: f64,
    /// With rate control: what the search chose for this stream and how.
    pub rate: Option<rate::Summary>,
}

/// Convert `doc` (read from a file in `source_dir`, for external images). `progress` gets
/// (stream, stream count, frame, frame count) of streams encoded without rate control.
pub fn convert(
    doc: &Document,
    source_dir: Option<&Path>,
    opts: &ConvertOptions,
    mut progress: impl FnMut(usize, usize, usize, usize),
) -> Result<Converted, String> {
    convert_with(doc, source_dir, opts, |p| {
        if let Progress::Frame {
            stream,
            streams,
            frame,
            frames,
        } = p
        {
            progress(stream, streams, frame, frames)
        }
    })
}

/// [`convert`], reporting every [`Progress`] event (rate-control trials too).
pub fn convert_with(
    doc: &Document,
    source_dir: Option<&Path>,
    opts: &ConvertOptions,
    mut progress: impl FnMut(Progress),
) -> Result<Converted, String> {
    let plan = plan(doc, &opts.bake, opts.keep_source).map_err(|e| e.to_string())?;
    if plan.streams.is_empty() {
        return Err(
            "nothing to bake: no animation deforms a mesh (skins with moving joints, animated \
             morph weights); rigid node animation is kept as it is, so there is nothing to compress"
                .into(),
        );
    }
    let mut records = Vec::with_capacity(plan.streams.len());
    let mut summary = Vec::new();
    let total = plan.streams.len();
    for (k, s) in plan.streams.iter().enumerate() {
        let (_, w, tris) = &plan.welds[s.weld];
        let seq = stream_sequence(&plan, k);
        let in_stream = |e: String| format!("clip {:?} node {}: {e}", s.clip, s.instance.0);
        let (enc, options, rate) = match &opts.rate {
            None => {
                let enc = encode::encode(&seq, &opts.encoder, |i, n| {
                    progress(Progress::Frame {
                        stream: k,
                        streams: total,
                        frame: i,
                        frames: n,
                    })
                })
                .map_err(|e| in_stream(e.to_string()))?;
                (enc, opts.encoder.clone(), None)
            }
            Some(r) => {
                let vf = seq.frames[0].len() * (seq.frames.len() - 1);
                progress(Progress::Search {
                    stream: k,
                    streams: total,
                    clip: &s.clip,
                    node: s.instance.0,
                    vertex_frames: vf,
                });
                // scored on the glTF vertices, as `verify` measures the file
                let search = SearchOptions {
                    scoring: (!w.is_identity()).then(|| Expansion {
                        vertex_map: w.map.clone(),
                        triangles: tris.clone(),
                    }),
                    ..r.search.clone()
                };
                let rc = rate::search(&seq, r.request, &opts.encoder, &search, |t| {
                    progress(Progress::Trial {
                        stream: k,
                        streams: total,
                        trial: t,
                    })
                })
                .map_err(|e| in_stream(e.to_string()))?;
                let summary = rc.summary(r.request, vf);
                progress(Progress::Chosen {
                    stream: k,
                    streams: total,
                    clip: &s.clip,
                    node: s.instance.0,
                    rate: &summary,
                });
                (rc.encoded, rc.options, Some(summary))
            }
        };
        // what the stream cost to make: with rate control, the whole search
        let seconds = rate.as_ref().map_or(enc.timings.total, |r| r.seconds);
        let mut extras = json!({
            "encoder": "gltf-sac",
            "encodeSeconds": seconds,
            "bases": enc.bases,
            "source": {
                "animation": s.animation,
                "node": s.instance.0,
                "mesh": s.instance.1,
                "primitive": s.instance.2,
                "fps": opts.bake.fps,
                "keepSource": opts.keep_source,
            },
        });
        if let Some(r) = &rate {
            extras["rateControl"] = rate_extras(r);
        }
        summary.push(EncodedSummary {
            clip: s.clip.clone(),
            node: s.instance.0,
            frames: seq.frames.len(),
            gltf_vertices: s.frames[0].len(),
            codec_vertices: w.codec_count(),
            bytes: enc.bytes.len(),
            seconds,
            rate,
        });
        records.push(StreamRecord {
            name: s.clip.clone(),
            bytes: enc.bytes,
            frame_count: seq.frames.len(),
            frame_rate: s.fps as f32,
            vertex_count: w.codec_count(),
            basis: options.basis,
            extras: Some(extras),
        });
    }
    let (json, bin, notices) = write_output(doc, source_dir, &plan, records, opts)?;
    Ok(Converted {
        json,
        bin,
        plan,
        encoded: summary,
        notices,
    })
}

/// A stream's `extras.rateControl`: the request, what the chosen setting achieved, and the
/// settings it chose, which [`rate_options_from_extras`] turns back into the encoder options
/// that reproduce the stream's bytes (with the conversion's other options).
pub fn rate_extras(r: &rate::Summary) -> Value {
    let t = r.trial();
    let o = &r.options;
    let key = match r.request {
        Request::MaxSted(_) => "maxSted",
        Request::MaxKg(_) => "maxKg",
        Request::Bpvf(_) => "bpvf",
    };
    json!({
        "request": { key: r.request.value() },
        "outcome": match r.outcome {
            rate::Outcome::Met => "met",
            rate::Outcome::BetterThanRequested => "betterThanRequested",
            rate::Outcome::Unreachable => "unreachable",
            rate::Outcome::RateTooLow => "rateTooLow",
            rate::Outcome::QualitySaturated => "qualitySaturated",
        },
        "achieved": {
            "bpvf": t.bpvf,
            "kg": t.distortion.kg,
            "sted": t.distortion.sted,
            "maxError": t.distortion.max_error,
        },
        "settings": {
            "bases": o.bases,
            "basesUsed": t.bases_used,
            "rotationStep": o.rotation_step,
            "stretchStep": o.stretch_step,
            "refresh": o.refresh_interval,
            "maxError": o.max_error,
            "trajectoryComponents": o.trajectory_components,
            "trajectoryStep": o.trajectory_step,
            "trajectoryFit": match o.trajectory_fit {
                TrajectoryFit::Displacement => "displacement",
                TrajectoryFit::EdgeLength => "edgeLength",
            },
            "frequencySlope": o.frequency_slope as f64 / 4.0,
            "sideCoarseness": o.side_coarseness,
        },
        "trials": r.trials.len(),
    })
}

/// The encoder options recorded in a stream's `extras.rateControl.settings` on top of `base`
/// (the conversion's options the search did not vary), or None without them.
pub fn rate_options_from_extras(extras: &Value, base: &EncoderOptions) -> Option<EncoderOptions> {
    let s = extras.get("rateControl")?.get("settings")?;
    Some(EncoderOptions {
        bases: s.get("bases")?.as_u64()? as usize,
        rotation_step: s.get("rotationStep")?.as_f64()? as f32,
        stretch_step: s.get("stretchStep")?.as_f64()? as f32,
        refresh_interval: s.get("refresh")?.as_u64()? as u32,
        max_error: match s.get("maxError")? {
            Value::Null => None,
            v => Some(v.as_f64()?),
        },
        trajectory_components: s.get("trajectoryComponents")?.as_u64()? as usize,
        trajectory_step: s.get("trajectoryStep")?.as_f64()?,
        // absent before session 8: the displacement fit
        trajectory_fit: match s.get("trajectoryFit").map(|v| v.as_str()) {
            None => TrajectoryFit::Displacement,
            Some(Some("displacement")) => TrajectoryFit::Displacement,
            Some(Some("edgeLength")) => TrajectoryFit::EdgeLength,
            Some(_) => return None,
        },
        // absent in files written before the slope existed: their streams have none
        frequency_slope: match s.get("frequencySlope") {
            None => 0,
            Some(v) => (v.as_f64()? * 4.0).round() as i8,
        },
        // absent before session 6: the default caps
        side_coarseness: match s.get("sideCoarseness") {
            None => 0,
            Some(v) => u8::try_from(v.as_u64()?).ok()?,
        },
        ..base.clone()
    })
}

/// Extensions known not to name accessors or bufferViews (or, EXT_mesh_gpu_instancing, whose
/// references are renumbered here): with only these, unused accessors / bufferViews are pruned.
fn prune_safe(ext: &str) -> bool {
    ext.starts_with("KHR_materials_")
        || matches!(
            ext,
            "KHR_texture_transform"
                | "KHR_lights_punctual"
                | "KHR_mesh_quantization"
                | "KHR_texture_basisu"
                | "EXT_texture_webp"
                | "EXT_texture_avif"
                | "KHR_xmp_json_ld"
                | "KHR_animation_pointer"
                | "KHR_node_visibility"
                | "EXT_mesh_gpu_instancing"
                | "EXT_spectral_animation"
        )
}

/// Call `f` on every JSON value that holds an accessor index.
fn accessor_refs(json: &mut Value, f: &mut dyn FnMut(&mut Value)) {
    if let Some(meshes) = json.get_mut("meshes").and_then(Value::as_array_mut) {
        for m in meshes {
            for p in m
                .get_mut("primitives")
                .and_then(Value::as_array_mut)
                .into_iter()
                .flatten()
            {
                if let Some(a) = p.get_mut("attributes").and_then(Value::as_object_mut) {
                    a.values_mut().for_each(&mut *f);
                }
                if let Some(i) = p.get_mut("indices") {
                    f(i);
                }
                for t in p
                    .get_mut("targets")
                    .and_then(Value::as_array_mut)
                    .into_iter()
                    .flatten()
                {
                    if let Some(t) = t.as_object_mut() {
                        t.values_mut().for_each(&mut *f);
                    }
                }
            }
        }
    }
    for s in json
        .get_mut("skins")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if let Some(i) = s.get_mut("inverseBindMatrices") {
            f(i);
        }
    }
    for a in json
        .get_mut("animations")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        for s in a
            .get_mut("samplers")
            .and_then(Value::as_array_mut)
            .into_iter()
            .flatten()
        {
            for k in ["input", "output"] {
                if let Some(i) = s.get_mut(k) {
                    f(i);
                }
            }
        }
    }
    for n in json
        .get_mut("nodes")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if let Some(a) = n
            .pointer_mut("/extensions/EXT_mesh_gpu_instancing/attributes")
            .and_then(Value::as_object_mut)
        {
            a.values_mut().for_each(&mut *f);
        }
    }
}

/// Call `f` on every JSON value that holds a bufferView index.
fn view_refs(json: &mut Value, f: &mut dyn FnMut(&mut Value)) {
    for a in json
        .get_mut("accessors")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if let Some(v) = a.get_mut("bufferView") {
            f(v);
        }
        for k in ["/sparse/indices/bufferView", "/sparse/values/bufferView"] {
            if let Some(v) = a.pointer_mut(k) {
                f(v);
            }
        }
    }
    for i in json
        .get_mut("images")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if let Some(v) = i.get_mut("bufferView") {
            f(v);
        }
    }
}

fn collect(json: &mut Value, refs: RefVisitor) -> BTreeSet<u64> {
    let mut set = BTreeSet::new();
    refs(json, &mut |v| {
        if let Some(i) = v.as_u64() {
            set.insert(i);
        }
    });
    set
}

/// Remove entries `remove` of the top-level array `key` and renumber the references.
fn remove_entries(json: &mut Value, key: &str, remove: &BTreeSet<u64>, refs: RefVisitor) {
    if remove.is_empty() {
        return;
    }
    let Some(arr) = json.get_mut(key).and_then(Value::as_array_mut) else {
        return;
    };
    let n = arr.len();
    let mut new_index = vec![u64::MAX; n];
    let mut next = 0u64;
    for (i, ni) in new_index.iter_mut().enumerate() {
        if !remove.contains(&(i as u64)) {
            *ni = next;
            next += 1;
        }
    }
    let old = std::mem::take(arr);
    *arr = old
        .into_iter()
        .enumerate()
        .filter(|(i, _)| !remove.contains(&(*i as u64)))
        .map(|(_, v)| v)
        .collect();
    refs(json, &mut |v| {
        if let Some(i) = v.as_u64() {
            if let Some(&ni) = new_index.get(i as usize) {
                if ni != u64::MAX {
                    *v = json!(ni);
                }
            }
        }
    });
}

fn mime_of(uri: &str, bytes: &[u8]) -> Option<&'static str> {
    let lower = uri.to_ascii_lowercase();
    if bytes.starts_with(b"\x89PNG") || lower.ends_with(".png") {
        Some("image/png")
    } else if bytes.starts_with(&[0xff, 0xd8])
        || lower.ends_with(".jpg")
        || lower.ends_with(".jpeg")
    {
        Some("image/jpeg")
    } else if bytes.get(8..12) == Some(b"WEBP") || lower.ends_with(".webp") {
        Some("image/webp")
    } else if bytes.starts_with(b"\xabKTX 20") || lower.ends_with(".ktx2") {
        Some("image/ktx2")
    } else {
        None
    }
}

fn push_view(bin: &mut Vec<u8>, views: &mut Vec<Value>, bytes: &[u8], align_mod: usize) -> usize {
    while bin.len() % 4 != align_mod % 4 {
        bin.push(0);
    }
    let off = bin.len();
    bin.extend_from_slice(bytes);
    views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": bytes.len()}));
    views.len() - 1
}

fn f64s(v: &[f32]) -> Value {
    Value::Array(v.iter().map(|&x| json!(x as f64)).collect())
}

fn push_accessor(json: &mut Value, acc: Value) -> usize {
    let arr = json["accessors"].as_array_mut().expect("accessors array");
    arr.push(acc);
    arr.len() - 1
}

fn push_vec3(json: &mut Value, bin: &mut Vec<u8>, data: &[[f32; 3]], min_max: bool) -> usize {
    let (bytes, lo, hi) = vec3_bytes(data);
    let views = json["bufferViews"]
        .as_array_mut()
        .expect("bufferViews array");
    let v = push_view(bin, views, &bytes, 0);
    views[v]["target"] = json!(ARRAY_BUFFER);
    let mut acc =
        json!({"bufferView": v, "componentType": 5126, "count": data.len(), "type": "VEC3"});
    if min_max {
        acc["min"] = f64s(&lo);
        acc["max"] = f64s(&hi);
    }
    push_accessor(json, acc)
}

fn push_map(json: &mut Value, bin: &mut Vec<u8>, map: &[u32], codec: usize) -> usize {
    let small = codec <= 65536;
    let mut bytes = Vec::with_capacity(map.len() * 4);
    for &c in map {
        if small {
            bytes.extend_from_slice(&(c as u16).to_le_bytes());
        } else {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    let views = json["bufferViews"]
        .as_array_mut()
        .expect("bufferViews array");
    let v = push_view(bin, views, &bytes, 0);
    let ct = if small { UNSIGNED_SHORT } else { UNSIGNED_INT };
    push_accessor(
        json,
        json!({"bufferView": v, "componentType": ct, "count": map.len(), "type": "SCALAR"}),
    )
}

fn strip_skin_and_targets(prim: &mut Value) {
    if let Some(a) = prim.get_mut("attributes").and_then(Value::as_object_mut) {
        a.retain(|k, _| !(k.starts_with("JOINTS_") || k.starts_with("WEIGHTS_")));
    }
    if let Some(p) = prim.as_object_mut() {
        p.remove("targets");
    }
}

fn write_output(
    doc: &Document,
    source_dir: Option<&Path>,
    plan: &Plan,
    records: Vec<StreamRecord>,
    opts: &ConvertOptions,
) -> Result<(Value, Vec<u8>, Vec<String>), String> {
    let keep_source = opts.keep_source;
    let mut json = doc.json.clone();
    let obj = json.as_object_mut().ok_or("glTF root is not an object")?;
    for key in ["accessors", "bufferViews", "meshes"] {
        obj.entry(key).or_insert_with(|| json!([]));
    }
    let source_accessors = collect(&mut doc.json.clone(), accessor_refs);
    let source_views = collect(&mut doc.json.clone(), view_refs);
    let source_skins: BTreeSet<u64> = doc.json["nodes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|n| n.get("skin").and_then(Value::as_u64))
        .collect();

    // 1. Which mesh each baked instance's node shows (copies for the 2nd… baked instance).
    let mut by_mesh: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    for &((node, mesh, _), _) in &plan.instances {
        by_mesh.entry(mesh).or_default().insert(node);
    }
    let mut node_mesh: HashMap<usize, usize> = HashMap::new();
    let nodes_json = doc.json["nodes"].as_array().cloned().unwrap_or_default();
    for (&mesh, baked) in &by_mesh {
        let others = nodes_json.iter().enumerate().any(|(i, n)| {
            n.get("mesh").and_then(Value::as_u64) == Some(mesh as u64) && !baked.contains(&i)
        });
        for (k, &node) in baked.iter().enumerate() {
            let target = if keep_source || (k == 0 && !others) {
                mesh
            } else {
                let copy = json["meshes"][mesh].clone();
                let arr = json["meshes"].as_array_mut().unwrap();
                arr.push(copy);
                arr.len() - 1
            };
            json["nodes"][node]["mesh"] = json!(target);
            node_mesh.insert(node, target);
        }
    }
    // 2. Edit baked primitives; POSITION (and NORMAL) get filled in after pruning.
    // (mesh, primitive) → (base, weld index when NORMAL is recomputed)
    type Fill = (Vec<[f32; 3]>, Option<usize>);
    let mut fill: BTreeMap<(usize, usize), Fill> = BTreeMap::new();
    let mut stripped_nodes: BTreeSet<usize> = BTreeSet::new();
    // (mesh, primitive) of the output whose streams take normals from NORMAL targets
    let mut morph_normals: BTreeSet<(usize, usize)> = BTreeSet::new();
    for ((node, mesh, p), base) in &plan.instances {
        let tm = node_mesh[node];
        let data = doc.primitive(*mesh, *p).map_err(|e| e.to_string())?;
        let skinned = !data.skin_sets.is_empty() && doc.json["nodes"][*node].get("skin").is_some();
        let keep_normal_targets = opts.normal_targets
            && !keep_source
            && !skinned
            && !data.normals.is_empty()
            && !data.normal_targets.is_empty()
            && data.normal_targets.iter().all(|t| !t.is_empty());
        let prim = &mut json["meshes"][tm]["primitives"][*p];
        prim["attributes"]["POSITION"] = Value::Null;
        let mut normals = false;
        if keep_normal_targets {
            // NORMAL-only targets: the source's morphed normals, with the kept weights (see
            // the module docs); the source NORMAL is their base, so it stays as it is
            let targets: Vec<Value> = prim["targets"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|t| json!({"NORMAL": t["NORMAL"].clone()}))
                .collect();
            strip_skin_and_targets(prim);
            prim["targets"] = Value::Array(targets);
            if let Some(a) = prim["attributes"].as_object_mut() {
                a.remove("TANGENT");
            }
            morph_normals.insert((tm, *p));
            stripped_nodes.insert(*node);
        } else if !keep_source {
            strip_skin_and_targets(prim);
            let diag = crate::metrics::bbox_diagonal(base).max(1e-30);
            let moved =
                data.positions.iter().zip(base).any(|(a, b)| {
                    (0..3).any(|c| ((a[c] as f32 - b[c]).abs() as f64) > 1e-6 * diag)
                });
            if moved && prim["attributes"].get("NORMAL").is_some() {
                prim["attributes"]["NORMAL"] = Value::Null;
                normals = true;
            }
            // TANGENT: the stream deforms the primitive, the tangents would not follow
            // (see the module docs); kept only where a normal texture needs them.
            let normal_mapped = prim
                .get("material")
                .and_then(Value::as_u64)
                .and_then(|m| doc.json["materials"].get(m as usize))
                .is_some_and(|m| m.get("normalTexture").is_some());
            if !normal_mapped {
                if let Some(a) = prim["attributes"].as_object_mut() {
                    a.remove("TANGENT");
                }
            }
            stripped_nodes.insert(*node);
        }
        let w = plan.welds.iter().position(|w| w.0 == (*mesh, *p));
        fill.insert((tm, *p), (base.clone(), w.filter(|_| normals)));
    }
    if !keep_source {
        // meshes (and their nodes) left without morph targets lose their weights
        let mut no_targets: BTreeSet<usize> = BTreeSet::new();
        for &tm in node_mesh.values() {
            let has = json["meshes"][tm]["primitives"]
                .as_array()
                .into_iter()
                .flatten()
                .any(|p| p.get("targets").is_some());
            if !has {
                no_targets.insert(tm);
                if let Some(m) = json["meshes"][tm].as_object_mut() {
                    m.remove("weights");
                }
                if let Some(x) = json["meshes"][tm]
                    .get_mut("extras")
                    .and_then(Value::as_object_mut)
                {
                    x.remove("targetNames");
                }
            }
        }
        for &node in &stripped_nodes {
            let n = json["nodes"][node].as_object_mut().unwrap();
            if no_targets.contains(&node_mesh[&node]) {
                n.remove("weights");
            }
            n.remove("skin");
        }
        // 3. Skins no node uses any more.
        let used: BTreeSet<u64> = json["nodes"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|n| n.get("skin").and_then(Value::as_u64))
            .collect();
        let removed_skins: BTreeSet<u64> = source_skins.difference(&used).copied().collect();
        let mut joints_removed: BTreeSet<usize> = BTreeSet::new();
        for &s in &removed_skins {
            for j in json["skins"][s as usize]["joints"]
                .as_array()
                .into_iter()
                .flatten()
            {
                if let Some(j) = j.as_u64() {
                    joints_removed.insert(j as usize);
                }
            }
        }
        let mut remaining_joints: BTreeSet<usize> = BTreeSet::new();
        for s in &used {
            for j in json["skins"][*s as usize]["joints"]
                .as_array()
                .into_iter()
                .flatten()
            {
                if let Some(j) = j.as_u64() {
                    remaining_joints.insert(j as usize);
                }
            }
        }
        remove_entries(&mut json, "skins", &removed_skins, |j, f| {
            for n in j
                .get_mut("nodes")
                .and_then(Value::as_array_mut)
                .into_iter()
                .flatten()
            {
                if let Some(s) = n.get_mut("skin") {
                    f(s);
                }
            }
        });
        if json["skins"].as_array().is_some_and(Vec::is_empty) {
            json.as_object_mut().unwrap().remove("skins");
        }
        // 4. Channels that only drove baked primitives.
        let nodes = json["nodes"].as_array().cloned().unwrap_or_default();
        let skeleton_only = |t: usize| -> bool {
            let mut stack = vec![t];
            let mut seen = BTreeSet::new();
            while let Some(u) = stack.pop() {
                if !seen.insert(u) {
                    continue;
                }
                let n = &nodes[u];
                if !joints_removed.contains(&u)
                    || remaining_joints.contains(&u)
                    || n.get("mesh").is_some()
                    || n.get("camera").is_some()
                    || n.get("extensions").is_some()
                {
                    return false;
                }
                for c in n
                    .get("children")
                    .and_then(Value::as_array)
                    .into_iter()
                    .flatten()
                {
                    if let Some(c) = c.as_u64() {
                        if (c as usize) < nodes.len() {
                            stack.push(c as usize);
                        }
                    }
                }
            }
            true
        };
        let mut anim_remove = BTreeSet::new();
        if let Some(anims) = json.get_mut("animations").and_then(Value::as_array_mut) {
            for (ai, a) in anims.iter_mut().enumerate() {
                let Some(channels) = a.get_mut("channels").and_then(Value::as_array_mut) else {
                    continue;
                };
                let before = channels.len();
                channels.retain(|c| {
                    let Some(t) = c.pointer("/target/node").and_then(Value::as_u64) else {
                        return true;
                    };
                    let t = t as usize;
                    if t >= nodes.len() {
                        return true;
                    }
                    match c.pointer("/target/path").and_then(Value::as_str) {
                        Some("weights") => {
                            !(stripped_nodes.contains(&t) && no_targets.contains(&node_mesh[&t]))
                        }
                        Some("translation" | "rotation" | "scale") => !skeleton_only(t),
                        _ => true,
                    }
                });
                if channels.len() == before {
                    continue;
                }
                if channels.is_empty() {
                    anim_remove.insert(ai as u64);
                    continue;
                }
                // samplers no channel uses any more
                let used: BTreeSet<u64> = channels
                    .iter()
                    .filter_map(|c| c.get("sampler").and_then(Value::as_u64))
                    .collect();
                let ns = a["samplers"].as_array().map_or(0, Vec::len) as u64;
                let unused: BTreeSet<u64> = (0..ns).filter(|i| !used.contains(i)).collect();
                remove_entries(a, "samplers", &unused, |a, f| {
                    for c in a
                        .get_mut("channels")
                        .and_then(Value::as_array_mut)
                        .into_iter()
                        .flatten()
                    {
                        if let Some(s) = c.get_mut("sampler") {
                            f(s);
                        }
                    }
                });
            }
        }
        if let Some(anims) = json.get_mut("animations").and_then(Value::as_array_mut) {
            let old = std::mem::take(anims);
            *anims = old
                .into_iter()
                .enumerate()
                .filter(|(i, _)| !anim_remove.contains(&(*i as u64)))
                .map(|(_, a)| a)
                .collect();
            if anims.is_empty() {
                json.as_object_mut().unwrap().remove("animations");
            }
        }
    }
    // Repairs of passed-through source data the validator rejects (super::repair).
    let streamed: BTreeSet<usize> = plan
        .streams
        .iter()
        .map(|s| s.instance.0)
        .filter(|n| !plan.world_nodes.contains(n))
        .collect();
    let mut notices = repair::place_skinned_nodes(&mut json, &streamed);
    let (new_weights, weight_notices) = repair::normalize_weights(doc, &mut json)?;
    notices.extend(weight_notices);
    // 5. Prune accessors and bufferViews only baked data used (if every extension is known).
    let safe = doc.json["extensionsUsed"]
        .as_array()
        .into_iter()
        .flatten()
        .all(|e| e.as_str().is_some_and(prune_safe));
    if safe {
        let now = collect(&mut json, accessor_refs);
        let gone: BTreeSet<u64> = source_accessors.difference(&now).copied().collect();
        remove_entries(&mut json, "accessors", &gone, accessor_refs);
        let now = collect(&mut json, view_refs);
        let gone: BTreeSet<u64> = source_views.difference(&now).copied().collect();
        remove_entries(&mut json, "bufferViews", &gone, view_refs);
    }
    // 6. Re-pack every bufferView into one buffer; embed external images.
    let mut bin = Vec::new();
    let mut views = Vec::new();
    for (i, v) in json["bufferViews"]
        .as_array()
        .cloned()
        .unwrap_or_default()
        .iter()
        .enumerate()
    {
        let b = v.get("buffer").and_then(Value::as_u64).unwrap_or(0) as usize;
        let off = v.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
        let len = v.get("byteLength").and_then(Value::as_u64).unwrap_or(0) as usize;
        let bytes = doc
            .buffers
            .get(b)
            .and_then(|d| d.get(off..off.checked_add(len)?))
            .ok_or_else(|| format!("bufferView {i}: past the end of buffer {b}"))?;
        let mut nv = v.clone();
        push_view(&mut bin, &mut views, bytes, off);
        nv["buffer"] = json!(0);
        nv["byteOffset"] = views.last().unwrap()["byteOffset"].clone();
        if nv["byteOffset"] == json!(0) {
            nv.as_object_mut().unwrap().remove("byteOffset");
        }
        *views.last_mut().unwrap() = nv;
    }
    if let Some(images) = json.get_mut("images").and_then(Value::as_array_mut) {
        for (i, img) in images.iter_mut().enumerate() {
            let Some(uri) = img.get("uri").and_then(Value::as_str).map(str::to_string) else {
                continue;
            };
            if uri.starts_with("data:") {
                continue;
            }
            let Some(dir) = source_dir else { continue };
            let path = dir.join(crate::container::sac::percent_decode(&uri));
            let bytes =
                std::fs::read(&path).map_err(|e| format!("image {i}: {}: {e}", path.display()))?;
            let Some(mime) = img
                .get("mimeType")
                .and_then(Value::as_str)
                .map(str::to_string)
                .or_else(|| mime_of(&uri, &bytes).map(str::to_string))
            else {
                return Err(format!(
                    "image {i}: {uri}: unknown image type, cannot embed it"
                ));
            };
            let v = push_view(&mut bin, &mut views, &bytes, 0);
            let o = img.as_object_mut().unwrap();
            o.remove("uri");
            o.insert("bufferView".into(), json!(v));
            o.insert("mimeType".into(), json!(mime));
        }
    }
    json["bufferViews"] = Value::Array(views);
    let mut b0 = doc.json["buffers"][0].clone();
    if !b0.is_object() {
        b0 = json!({});
    }
    let b0o = b0.as_object_mut().unwrap();
    b0o.remove("uri");
    json["buffers"] = json!([b0]);
    // 7. New POSITION / NORMAL accessors, vertex maps, streams.
    for (&(tm, p), (base, normals)) in &fill {
        let pos = push_vec3(&mut json, &mut bin, base, true);
        json["meshes"][tm]["primitives"][p]["attributes"]["POSITION"] = json!(pos);
        if let Some(w) = normals {
            let n = push_vec3(
                &mut json,
                &mut bin,
                &vertex_normals(base, &plan.welds[*w].2),
                false,
            );
            json["meshes"][tm]["primitives"][p]["attributes"]["NORMAL"] = json!(n);
        }
    }
    repair::add_weights(&mut json, &new_weights, |json, bytes| {
        let views = json["bufferViews"]
            .as_array_mut()
            .expect("bufferViews array");
        push_view(&mut bin, views, bytes, 0)
    });
    let mut map_accessor: HashMap<usize, usize> = HashMap::new();
    let mut placed = Vec::with_capacity(records.len());
    for (s, r) in plan.streams.iter().zip(records) {
        let (_, w, _) = &plan.welds[s.weld];
        let map = match map_accessor.get(&s.weld) {
            Some(&a) => a,
            None => {
                let a = push_map(&mut json, &mut bin, &w.map, w.codec_count());
                map_accessor.insert(s.weld, a);
                a
            }
        };
        let target = StreamTarget {
            mesh: node_mesh[&s.instance.0],
            primitive: s.instance.2,
            node: Some(s.instance.0),
            vertex_map: Some(map),
            first_frame: 1,
            normals: if morph_normals.contains(&(node_mesh[&s.instance.0], s.instance.2)) {
                sac_decoder::gltf::NormalSource::MorphTargets
            } else {
                sac_decoder::gltf::NormalSource::Computed
            },
        };
        placed.push((r, target));
    }
    json["buffers"][0]["byteLength"] = json!(bin.len());
    add_streams(&mut json, &mut bin, &placed).map_err(|e| e.to_string())?;
    Ok((json, bin, notices))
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

/// Rest-pose vertex normals of a baked primitive, for callers that need them.
pub fn normals_of(base: &[[f32; 3]], triangles: &[[u32; 3]]) -> Vec<[f32; 3]> {
    vertex_normals(base, triangles)
}
