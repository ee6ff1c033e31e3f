//! `gltf-sac decode`: a compressed file as a standard glTF asset that plays like its source.
//!
//! The output is the compressed file's own document (the source's scenes, node hierarchy,
//! materials, skins and the channels the conversion kept) without `EXT_spectral_animation`;
//! every stream becomes morph targets of its primitive and a `weights` channel of its node:
//!
//! - **Targets.** The frames a stream plays (from `firstFrame` on) are targets of its
//!   primitive, POSITION deltas against the primitive's POSITION (f32 VEC3 with exact
//!   `min` / `max`) and, when the primitive has NORMAL, NORMAL deltas to the frame's
//!   area-weighted normals on the glTF triangles. The streams of one node (its clips, and the
//!   primitives a clip drives together) share the mesh's target list, one range per clip; a
//!   primitive a clip does not drive gets zero targets there (accessors without bufferView).
//!   The mesh's earlier targets (NORMAL-only ones kept for shading) are replaced, and so are
//!   the `weights` channels that drove them. A node whose mesh other nodes share gets a copy of
//!   the mesh (the first one keeps it), so every instance plays its own frames.
//! - **Clips.** A stream's channel goes into the animation its clip came from (the one of the
//!   same name, which holds the channels the conversion kept; a new animation of that name
//!   otherwise), so each source clip is one animation again. Frame f is keyed at the glTF time
//!   the converter sampled it (`extras.source.clipStart` / `clipEnd`; without them
//!   (f − firstFrame) / frameRate), with a one-hot weight vector on its target and the
//!   stream's interpolation: LINEAR blends neighbouring frames' positions linearly (sampled
//!   skins, LINEAR morphs), STEP holds each frame until the next (STEP morphs, point caches).
//! - **Skins.** A node whose skin the conversion kept (`--keep-source`) loses it and its
//!   primitives JOINTS / WEIGHTS: the targets already hold the skinned result.
//!
//! The streams' bufferViews and `vertexMap` accessors are dropped when they are the last ones
//! of their arrays (as gltf-sac writes them), their bytes with them when they end the buffer.

use std::collections::BTreeMap;

use serde_json::{json, Map, Value};

use crate::container::{GltfBuilder, EXTENSION_NAME};
use crate::verify::DecodedFile;
use sac_decoder::gltf::FrameInterpolation;

const ARRAY_BUFFER: u32 = 34962;

/// What [`decoded_document`] wrote, for the CLI's summary.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeSummary {
    /// Streams written as morph targets.
    pub streams: usize,
    /// Animations that received a channel.
    pub animations: usize,
    /// Morph targets written over all primitives.
    pub targets: usize,
}

/// One node's share of the target list: the streams of one clip and its frame count.
struct Slot {
    key: String,
    name: String,
    /// Indices into `file.clips`.
    streams: Vec<usize>,
    frames: usize,
    /// glTF time of each played frame, seconds.
    times: Vec<f32>,
    offset: usize,
    /// The streams' interpolation, which the weights channel keeps.
    interpolation: FrameInterpolation,
}

fn err<T>(m: impl Into<String>) -> Result<T, String> {
    Err(m.into())
}

/// The played frames' times of `clip`, seconds: min(clipStart + i / frameRate, clipEnd) with
/// the converter's record, i / frameRate without it.
fn frame_times(file: &DecodedFile, k: usize) -> Result<Vec<f32>, String> {
    let c = &file.clips[k];
    let n = c.frames.len().saturating_sub(c.first_frame);
    let src = &c.extras["source"];
    let start = src["clipStart"].as_f64().unwrap_or(0.0);
    let end = src["clipEnd"].as_f64().unwrap_or(f64::INFINITY);
    let fps = c.frame_rate as f64;
    let mut times: Vec<f32> = (0..n)
        .map(|i| (start + i as f64 / fps).min(end) as f32)
        .collect();
    // the converter's last frame can be clamped to within an f32 step of the one before
    // (a duration a hair over a whole number of frames): key it a microsecond later
    for i in 1..times.len() {
        let t = times[i - 1];
        if times[i] <= t {
            times[i] = t + (2.0 * t.abs() * f32::EPSILON).max(1e-6);
        }
    }
    if times.iter().any(|t| !t.is_finite()) || times.windows(2).any(|w| w[1] <= w[0]) {
        return err(format!(
            "stream {} ({:?}): frame times from {start} s at {fps} frames/s are not increasing \
             f32 values",
            c.stream, c.name
        ));
    }
    Ok(times)
}

fn array_mut<'a>(root: &'a mut Map<String, Value>, key: &str) -> &'a mut Vec<Value> {
    let v = root
        .entry(key.to_string())
        .or_insert_with(|| Value::Array(Vec::new()));
    if !v.is_array() {
        *v = Value::Array(Vec::new());
    }
    v.as_array_mut().expect("just made an array")
}

/// Remove the extension and, where they end their arrays, the stream bufferViews and
/// `vertexMap` accessors (and their bytes at the end of the buffer).
fn drop_extension(root: &mut Map<String, Value>, bin: &mut Vec<u8>) {
    let streams = root
        .get("extensions")
        .and_then(|e| e.get(EXTENSION_NAME))
        .and_then(|e| e.get("streams"))
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    let maps: Vec<u64> = streams
        .iter()
        .filter_map(|s| s.get("vertexMap").and_then(Value::as_u64))
        .collect();
    let mut views: Vec<u64> = streams
        .iter()
        .filter_map(|s| s.get("bufferView").and_then(Value::as_u64))
        .collect();
    if let Some(exts) = root.get_mut("extensions").and_then(Value::as_object_mut) {
        exts.remove(EXTENSION_NAME);
        if exts.is_empty() {
            root.remove("extensions");
        }
    }
    for key in ["extensionsUsed", "extensionsRequired"] {
        if let Some(a) = root.get_mut(key).and_then(Value::as_array_mut) {
            a.retain(|e| e.as_str() != Some(EXTENSION_NAME));
            if a.is_empty() {
                root.remove(key);
            }
        }
    }
    // the vertex maps: popped while they are the last accessors
    let accessors = array_mut(root, "accessors");
    while let Some(last) = accessors.len().checked_sub(1) {
        if !maps.contains(&(last as u64)) {
            break;
        }
        if let Some(v) = accessors[last].get("bufferView").and_then(Value::as_u64) {
            views.push(v);
        }
        accessors.pop();
    }
    // a bufferView still referenced by an accessor, image or extension stays
    let used: Vec<u64> = {
        let mut u = Vec::new();
        for a in root
            .get("accessors")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            if let Some(v) = a.get("bufferView").and_then(Value::as_u64) {
                u.push(v);
            }
            for s in ["indices", "values"] {
                if let Some(v) = a.pointer(&format!("/sparse/{s}/bufferView")) {
                    u.extend(v.as_u64());
                }
            }
        }
        for i in root
            .get("images")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            u.extend(i.get("bufferView").and_then(Value::as_u64));
        }
        u
    };
    let buffer_views = array_mut(root, "bufferViews");
    while let Some(last) = buffer_views.len().checked_sub(1) {
        if !views.contains(&(last as u64)) || used.contains(&(last as u64)) {
            break;
        }
        buffer_views.pop();
    }
    let end = buffer_views
        .iter()
        .filter(|v| v.get("buffer").and_then(Value::as_u64).unwrap_or(0) == 0)
        .map(|v| {
            v.get("byteOffset").and_then(Value::as_u64).unwrap_or(0)
                + v.get("byteLength").and_then(Value::as_u64).unwrap_or(0)
        })
        .max()
        .unwrap_or(0) as usize;
    if end < bin.len() {
        bin.truncate(end.next_multiple_of(4).min(bin.len()));
    }
}

/// Drop every `weights` channel on `node` from every animation (their samplers with them).
fn drop_weight_channels(root: &mut Map<String, Value>, node: usize) {
    for a in array_mut(root, "animations").iter_mut() {
        let Some(channels) = a.get_mut("channels").and_then(Value::as_array_mut) else {
            continue;
        };
        channels.retain(|c| {
            !(c.pointer("/target/node").and_then(Value::as_u64) == Some(node as u64)
                && c.pointer("/target/path").and_then(Value::as_str) == Some("weights"))
        });
        compact_samplers(a);
    }
}

/// Keep only the samplers an animation's channels use, renumbering the channels.
fn compact_samplers(a: &mut Value) {
    let channels = a["channels"].as_array().cloned().unwrap_or_default();
    let samplers = a["samplers"].as_array().cloned().unwrap_or_default();
    let mut map: BTreeMap<u64, usize> = BTreeMap::new();
    let mut kept = Vec::new();
    let mut out = Vec::new();
    for mut c in channels {
        let Some(s) = c.get("sampler").and_then(Value::as_u64) else {
            continue;
        };
        let Some(def) = samplers.get(s as usize) else {
            continue;
        };
        let k = *map.entry(s).or_insert_with(|| {
            kept.push(def.clone());
            kept.len() - 1
        });
        c["sampler"] = json!(k);
        out.push(c);
    }
    a["channels"] = Value::Array(out);
    a["samplers"] = Value::Array(kept);
}

/// Build the decoded document of `file` (see the module docs); `only`: write that stream only.
pub fn decoded_document(
    file: &DecodedFile,
    only: Option<usize>,
) -> Result<(Value, Vec<u8>, DecodeSummary), String> {
    let Value::Object(mut root) = file.json.clone() else {
        return err("the document is not a JSON object");
    };
    if file.buffers.len() > 1 {
        return err(format!(
            "{} buffers: decode writes one-buffer documents (gltf-sac's own output has one)",
            file.buffers.len()
        ));
    }
    let mut bin = file.buffers.first().cloned().unwrap_or_default();
    drop_extension(&mut root, &mut bin);
    let by_node = streams_by_node(file, &root, only)?;
    let mut d = Decoder {
        b: GltfBuilder { root, bin },
        doc: crate::bake::Document {
            json: file.json.clone(),
            buffers: file.buffers.clone(),
        },
        file,
        anim_of: BTreeMap::new(),
        meshes_taken: Vec::new(),
        summary: DecodeSummary {
            streams: 0,
            animations: 0,
            targets: 0,
        },
    };
    for (&node, streams) in &by_node {
        d.node(node, streams)?;
    }
    let mut b = d.b;
    let mut summary = d.summary;
    if let Some(n) = drop_empty_animations(&mut b.root) {
        summary.animations = n;
    }
    if summary.streams == 0 {
        return err("no stream to decode (a file `--bake auto` wrote in its source form is a plain glTF already)");
    }
    let (json, bin) = b.finish();
    Ok((json, bin, summary))
}

/// The streams (indices into `file.clips`; `only`: that stream alone) of each node that plays
/// them: the node a stream names, else the first that instantiates its mesh.
fn streams_by_node(
    file: &DecodedFile,
    root: &Map<String, Value>,
    only: Option<usize>,
) -> Result<BTreeMap<usize, Vec<usize>>, String> {
    let nodes_len = root
        .get("nodes")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    let mut by_node: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for (k, c) in file.clips.iter().enumerate() {
        if only.is_some_and(|s| s != c.stream) {
            continue;
        }
        let node = match c.node {
            Some(n) => n,
            None => (0..nodes_len)
                .find(|&n| root["nodes"][n]["mesh"].as_u64() == Some(c.mesh as u64))
                .ok_or_else(|| {
                    format!(
                        "stream {} ({:?}): no node instantiates mesh {}",
                        c.stream, c.name, c.mesh
                    )
                })?,
        };
        if root["nodes"][node]["mesh"].as_u64() != Some(c.mesh as u64) {
            return err(format!(
                "stream {} ({:?}): node {node} does not instantiate mesh {}",
                c.stream, c.name, c.mesh
            ));
        }
        by_node.entry(node).or_default().push(k);
    }
    Ok(by_node)
}

/// One slot per clip (source animation) of a node's `streams`, in order, each `offset` targets
/// after the previous one; the streams of one clip with the same frame times and different
/// primitives share a slot.
fn clip_slots(file: &DecodedFile, streams: &[usize]) -> Result<Vec<Slot>, String> {
    let mut slots: Vec<Slot> = Vec::new();
    for &k in streams {
        let c = &file.clips[k];
        let key = match c.extras["source"]["animation"].as_u64() {
            Some(a) => format!("animation {a}"),
            None => format!("clip {:?}", c.name),
        };
        let times = frame_times(file, k)?;
        let same = slots.iter_mut().find(|s| {
            s.key == key
                && s.times == times
                && s.interpolation == c.interpolation
                && s.streams
                    .iter()
                    .all(|&j| file.clips[j].primitive != c.primitive)
        });
        match same {
            Some(s) => s.streams.push(k),
            None => {
                let offset = slots.last().map_or(0, |s| s.offset + s.frames);
                slots.push(Slot {
                    key,
                    name: c.name.clone(),
                    streams: vec![k],
                    frames: times.len(),
                    times,
                    offset,
                    interpolation: c.interpolation,
                })
            }
        }
    }
    Ok(slots)
}

/// Remove the animations left without a channel (they only drove replaced weights, and are
/// invalid); `Some(animations left)` when the document has an `animations` array.
fn drop_empty_animations(root: &mut Map<String, Value>) -> Option<usize> {
    let a = root.get_mut("animations").and_then(Value::as_array_mut)?;
    a.retain(|x| x["channels"].as_array().is_some_and(|c| !c.is_empty()));
    let n = a.len();
    if a.is_empty() {
        root.remove("animations");
    }
    Some(n)
}

/// The document being decoded, node by node.
struct Decoder<'a> {
    /// The output: the compressed file's document without the extension, growing.
    b: GltfBuilder,
    /// The compressed file's document as read, for the primitives' base POSITION / NORMAL.
    doc: crate::bake::Document,
    file: &'a DecodedFile,
    /// The animation (index in `animations`) of each slot key written so far.
    anim_of: BTreeMap<String, usize>,
    /// Meshes an animated node already plays; other nodes get a copy.
    meshes_taken: Vec<usize>,
    summary: DecodeSummary,
}

impl Decoder<'_> {
    /// Write `node`'s streams as morph targets of its mesh and `weights` channels: drop its
    /// skin, weights and earlier weights channels, one target range per clip slot.
    fn node(&mut self, node: usize, streams: &[usize]) -> Result<(), String> {
        let file = self.file;
        let mesh0 = file.clips[streams[0]].mesh;
        let mesh = self.own_mesh(node, mesh0);
        let slots = clip_slots(file, streams)?;
        let total: usize = slots.iter().map(|s| s.frames).sum();
        if total == 0 {
            return Ok(());
        }
        // the weights output of all clips: Σ frames × total floats
        if total.checked_mul(total).is_none_or(|t| t > 1 << 28) {
            return err(format!(
                "node {node}: {total} frames in all are too many morph targets"
            ));
        }
        if let Some(obj) = self.b.root["nodes"][node].as_object_mut() {
            obj.remove("skin");
            obj.remove("weights");
        }
        drop_weight_channels(&mut self.b.root, node);
        let primitives = self.b.root["meshes"][mesh]["primitives"]
            .as_array()
            .map_or(0, Vec::len);
        for p in 0..primitives {
            self.primitive_targets(mesh, mesh0, p, &slots, total)?;
        }
        self.name_targets(mesh, &slots, total);
        self.weight_channels(node, &slots, total)
    }

    /// The mesh `node` plays: `mesh0`, or a copy of it (appended to `meshes` and set on the
    /// node) when another animated node already took it.
    fn own_mesh(&mut self, node: usize, mesh0: usize) -> usize {
        if self.meshes_taken.contains(&mesh0) {
            let copy = self.b.root["meshes"][mesh0].clone();
            let m = self.b.push("meshes", copy);
            self.b.root["nodes"][node]["mesh"] = json!(m);
            m
        } else {
            self.meshes_taken.push(mesh0);
            mesh0
        }
    }

    /// Set the `total` targets of primitive `p` of `mesh` (the copy of `mesh0`, whose streams
    /// drive it): each slot's frames, zero targets where no stream of the slot drives it; its
    /// JOINTS / WEIGHTS go (the targets hold the skinned result).
    fn primitive_targets(
        &mut self,
        mesh: usize,
        mesh0: usize,
        p: usize,
        slots: &[Slot],
        total: usize,
    ) -> Result<(), String> {
        let file = self.file;
        let prim = self.b.root["meshes"][mesh]["primitives"][p].clone();
        let attr = |name: &str| prim["attributes"][name].as_u64().map(|a| a as usize);
        let position = attr("POSITION")
            .ok_or_else(|| format!("mesh {mesh} primitive {p}: no POSITION attribute"))?;
        let normal = attr("NORMAL");
        let count = prim_count(&self.b.root, position)?;
        // zero targets: one accessor without bufferView, shared
        let mut zero: Option<usize> = None;
        let mut targets = Vec::with_capacity(total);
        for s in slots {
            let driven = s
                .streams
                .iter()
                .copied()
                .find(|&k| file.clips[k].mesh == mesh0 && file.clips[k].primitive == p);
            let Some(k) = driven else {
                let z = *zero.get_or_insert_with(|| {
                    self.b.push(
                        "accessors",
                        json!({"componentType": 5126, "count": count, "type": "VEC3",
                               "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 0.0]}),
                    )
                });
                let mut t = json!({"POSITION": z});
                if normal.is_some() {
                    t["NORMAL"] = json!(z);
                }
                targets.extend(std::iter::repeat_n(t, s.frames));
                continue;
            };
            targets.extend(self.stream_targets(k, position, normal)?);
            self.summary.streams += 1;
        }
        self.summary.targets += targets.len();
        let pm = &mut self.b.root["meshes"][mesh]["primitives"][p];
        pm["targets"] = Value::Array(targets);
        if let Some(a) = pm["attributes"].as_object_mut() {
            a.retain(|k, _| !(k.starts_with("JOINTS_") || k.starts_with("WEIGHTS_")));
        }
        Ok(())
    }

    /// The targets of stream `k`'s played frames: POSITION deltas against accessor `position`
    /// (with min / max) and, with a `normal` accessor, NORMAL deltas to each frame's
    /// area-weighted normals. Every frame must match the base's vertex count and be finite.
    fn stream_targets(
        &mut self,
        k: usize,
        position: usize,
        normal: Option<usize>,
    ) -> Result<Vec<Value>, String> {
        let c = &self.file.clips[k];
        let what = |e: String| format!("stream {} ({:?}): {e}", c.stream, c.name);
        let base = vec3s(&self.doc, position).map_err(what)?;
        if base.len() != c.frames[0].len() {
            return Err(what(format!(
                "POSITION has {} vertices, the stream {}",
                base.len(),
                c.frames[0].len()
            )));
        }
        let base_normals = normal
            .map(|a| vec3s(&self.doc, a))
            .transpose()
            .map_err(what)?;
        let mut targets = Vec::new();
        for (f, frame) in c.frames[c.first_frame..].iter().enumerate() {
            if let Some(v) = frame.iter().position(|q| !q.iter().all(|x| x.is_finite())) {
                return Err(what(format!(
                    "frame {} vertex {v} is not finite",
                    f + c.first_frame
                )));
            }
            let delta = sub(frame, &base);
            let mut t = json!({"POSITION": self.b.push_vec3(&delta, Some(ARRAY_BUFFER), true)});
            if let Some(bn) = &base_normals {
                let n = crate::container::vertex_normals(frame, &c.triangles);
                t["NORMAL"] = json!(self.b.push_vec3(&sub(&n, bn), Some(ARRAY_BUFFER), false));
            }
            targets.push(t);
        }
        Ok(targets)
    }

    /// Set `mesh`'s default weights (`total` zeros) and `extras.targetNames`: `<clip>_<frame>`
    /// of every slot's frames.
    fn name_targets(&mut self, mesh: usize, slots: &[Slot], total: usize) {
        let names: Vec<String> = slots
            .iter()
            .flat_map(|s| (0..s.frames).map(move |f| format!("{}_{f:04}", s.name)))
            .collect();
        let m = &mut self.b.root["meshes"][mesh];
        m["weights"] = Value::Array(vec![json!(0.0); total]);
        if !m["extras"].is_object() {
            m["extras"] = json!({});
        }
        m["extras"]["targetNames"] = json!(names);
    }

    /// Add one `weights` channel on `node` per slot, to the slot's clip's animation: keyed at
    /// the slot's frame times (seconds), frame f one-hot on target offset + f, LINEAR or STEP
    /// as the streams play.
    fn weight_channels(&mut self, node: usize, slots: &[Slot], total: usize) -> Result<(), String> {
        for s in slots {
            let mut weights = vec![0f32; s.frames * total];
            for f in 0..s.frames {
                weights[f * total + s.offset + f] = 1.0;
            }
            let input = self.b.push_scalars(&s.times, true);
            let output = self.b.push_scalars(&weights, false);
            let a = self.slot_animation(s);
            let anim = &mut self.b.root["animations"][a];
            let samplers = anim["samplers"]
                .as_array_mut()
                .ok_or("animation without samplers")?;
            let interpolation = match s.interpolation {
                FrameInterpolation::Linear => "LINEAR",
                FrameInterpolation::Step => "STEP",
            };
            samplers
                .push(json!({"input": input, "output": output, "interpolation": interpolation}));
            let si = samplers.len() - 1;
            anim["channels"]
                .as_array_mut()
                .ok_or("animation without channels")?
                .push(json!({"sampler": si, "target": {"node": node, "path": "weights"}}));
        }
        Ok(())
    }

    /// The animation of slot `s`'s clip: the one already chosen for its key, else the source
    /// animation of its name that no other key took, else a new empty one of that name.
    fn slot_animation(&mut self, s: &Slot) -> usize {
        if let Some(&a) = self.anim_of.get(&s.key) {
            return a;
        }
        let existing = self
            .b
            .root
            .get("animations")
            .and_then(Value::as_array)
            .and_then(|v| {
                v.iter()
                    .position(|a| a["name"].as_str() == Some(s.name.as_str()))
            });
        let a = match existing {
            Some(a) if !self.anim_of.values().any(|&x| x == a) => a,
            _ => self.b.push(
                "animations",
                json!({"name": s.name, "channels": [], "samplers": []}),
            ),
        };
        self.anim_of.insert(s.key.clone(), a);
        a
    }
}

fn prim_count(root: &Map<String, Value>, accessor: usize) -> Result<u64, String> {
    root.get("accessors")
        .and_then(|a| a.get(accessor))
        .and_then(|a| a.get("count"))
        .and_then(Value::as_u64)
        .ok_or_else(|| format!("accessor {accessor}: no count"))
}

fn vec3s(doc: &crate::bake::Document, accessor: usize) -> Result<Vec<[f32; 3]>, String> {
    let a = doc.accessor(accessor).map_err(|e| e.to_string())?;
    if a.components != 3 {
        return err(format!("accessor {accessor} is not VEC3"));
    }
    Ok((0..a.count)
        .map(|i| {
            let e = a.element(i);
            [e[0] as f32, e[1] as f32, e[2] as f32]
        })
        .collect())
}

fn sub(a: &[[f32; 3]], b: &[[f32; 3]]) -> Vec<[f32; 3]> {
    a.iter()
        .zip(b)
        .map(|(p, q)| [p[0] - q[0], p[1] - q[1], p[2] - q[2]])
        .collect()
}
