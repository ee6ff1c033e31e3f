//! The output document: the source with what was baked edited, pruned, re-packed, and the
//! streams added (see the module docs of [`super`]).

use super::edit::*;
use super::{ConvertOptions, Plan};
use crate::bake::read::Document;
use crate::bake::repair;
use crate::container::{add_streams, StreamRecord, StreamTarget};
use crate::gltf::refs::{accessor_refs, collect, remove_entries, view_refs};
use sac_decoder::normals::vertex_normals;
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

/// (mesh, primitive) of the output → its base POSITION, the index of its weld in
/// [`Plan::welds`], whether NORMAL is recomputed and whether new indices are written.
type Fill = BTreeMap<(usize, usize), Filled>;

struct Filled {
    base: Vec<[f32; 3]>,
    weld: Option<usize>,
    normals: bool,
    indices: bool,
    /// Attributes (`None`) and morph-target attributes (`Some(target)`) written in the weld's
    /// vertex order ([`Plan::vertex_orders`]): name and index into [`Baked::permuted`].
    permuted: Vec<(Option<usize>, String, usize)>,
}

/// A source accessor with its elements in a weld's vertex order
/// ([`super::reorder::permuted_accessor`]).
type Permuted = (Value, Vec<u8>, Option<usize>);

/// What editing the baked primitives decided, for the later phases.
struct Baked {
    /// The output mesh each baked instance's node shows.
    node_mesh: HashMap<usize, usize>,
    /// POSITION (and NORMAL) to fill in once the accessors are pruned.
    fill: Fill,
    /// Nodes whose skin and weights the conversion removes.
    stripped_nodes: BTreeSet<usize>,
    /// (mesh, primitive) of the output whose streams take normals from NORMAL targets.
    morph_normals: BTreeSet<(usize, usize)>,
    /// The reordered attributes, one per (weld, source accessor).
    permuted: Vec<Permuted>,
}

pub(super) fn write_output(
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
    let node_mesh = assign_meshes(doc, &mut json, plan, keep_source);
    let baked = edit_baked_primitives(doc, &mut json, plan, opts, node_mesh)?;
    if !keep_source {
        let no_targets = drop_morph_weights(&mut json, &baked);
        let (joints_removed, remaining_joints) = drop_unused_skins(doc, &mut json);
        drop_baked_channels(
            &mut json,
            &baked,
            &no_targets,
            &joints_removed,
            &remaining_joints,
        );
    }
    // Repairs of passed-through source data the validator rejects (crate::bake::repair).
    let streamed: BTreeSet<usize> = plan
        .streams
        .iter()
        .map(|s| s.instance.0)
        .filter(|n| !plan.world_nodes.contains(n))
        .collect();
    let mut notices = repair::place_skinned_nodes(&mut json, &streamed);
    let (new_weights, weight_notices) = repair::normalize_weights(doc, &mut json)?;
    notices.extend(weight_notices);
    // Prune accessors and bufferViews only baked data used (if every extension is known).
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
    let mut bin = repack_buffers(doc, &mut json, source_dir)?;
    add_baked_data(&mut json, &mut bin, plan, &baked, &new_weights);
    let placed = place_streams(&mut json, &mut bin, plan, records, &baked);
    json["buffers"][0]["byteLength"] = json!(bin.len());
    add_streams(&mut json, &mut bin, &placed).map_err(|e| e.to_string())?;
    Ok((json, bin, notices))
}

/// Which output mesh each baked instance's node shows: the source mesh, or a copy for every
/// baked instance but the first (each shows its own rest pose).
fn assign_meshes(
    doc: &Document,
    json: &mut Value,
    plan: &Plan,
    keep_source: bool,
) -> HashMap<usize, usize> {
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
    node_mesh
}

/// Edit the baked primitives: POSITION to be filled in, skin and targets removed (NORMAL-only
/// targets kept where the source's morphed normals shade the frames), stale NORMAL / TANGENT.
fn edit_baked_primitives(
    doc: &Document,
    json: &mut Value,
    plan: &Plan,
    opts: &ConvertOptions,
    node_mesh: HashMap<usize, usize>,
) -> Result<Baked, String> {
    let keep_source = opts.keep_source;
    let mut fill: Fill = BTreeMap::new();
    let mut stripped_nodes: BTreeSet<usize> = BTreeSet::new();
    let mut morph_normals: BTreeSet<(usize, usize)> = BTreeSet::new();
    let mut permuted_of: HashMap<(usize, usize), usize> = HashMap::new();
    let mut permuted_data: Vec<Permuted> = Vec::new();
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
        let order = w.and_then(|w| plan.vertex_orders.get(&w));
        let indices = w.is_some_and(|w| plan.reordered.contains(&w)) || order.is_some();
        let prim = &mut json["meshes"][tm]["primitives"][*p];
        if indices {
            prim["indices"] = Value::Null;
        }
        let mut permuted = Vec::new();
        if let (Some(w), Some(order)) = (w, order) {
            for (target, name, src) in take_accessors(prim) {
                let k = match permuted_of.get(&(w, src)) {
                    Some(&k) => k,
                    None => {
                        let acc = super::reorder::permuted_accessor(doc, src, order)
                            .map_err(|e| e.to_string())?;
                        permuted_data.push(acc);
                        permuted_of.insert((w, src), permuted_data.len() - 1);
                        permuted_data.len() - 1
                    }
                };
                permuted.push((target, name, k));
            }
        }
        let filled = Filled {
            base: base.clone(),
            weld: w,
            normals: normals && w.is_some(),
            indices,
            permuted,
        };
        fill.insert((tm, *p), filled);
    }
    Ok(Baked {
        node_mesh,
        fill,
        stripped_nodes,
        morph_normals,
        permuted: permuted_data,
    })
}

/// The accessors a primitive's attributes and morph targets name, each slot set to null (to be
/// filled in): (target, attribute name, source accessor).
fn take_accessors(prim: &mut Value) -> Vec<(Option<usize>, String, usize)> {
    let mut out = Vec::new();
    let mut take = |slots: &mut Value, target: Option<usize>| {
        for (name, a) in slots.as_object_mut().into_iter().flatten() {
            if let Some(src) = a.as_u64() {
                out.push((target, name.clone(), src as usize));
                *a = Value::Null;
            }
        }
    };
    take(&mut prim["attributes"], None);
    let targets = prim.get_mut("targets").and_then(Value::as_array_mut);
    for (t, target) in targets.into_iter().flatten().enumerate() {
        take(target, Some(t));
    }
    out
}

/// Meshes (and their nodes) left without morph targets lose their weights; stripped nodes lose
/// their skin. Returns the output meshes left without targets.
fn drop_morph_weights(json: &mut Value, baked: &Baked) -> BTreeSet<usize> {
    let Baked {
        node_mesh,
        stripped_nodes,
        ..
    } = baked;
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
    for &node in stripped_nodes.iter() {
        let n = json["nodes"][node].as_object_mut().unwrap();
        if no_targets.contains(&node_mesh[&node]) {
            n.remove("weights");
        }
        n.remove("skin");
    }
    no_targets
}

/// Remove the skins no node uses any more. Returns the joints of removed skins and the joints
/// of the skins that remain.
fn drop_unused_skins(doc: &Document, json: &mut Value) -> (BTreeSet<usize>, BTreeSet<usize>) {
    let source_skins: BTreeSet<u64> = doc.json["nodes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|n| n.get("skin").and_then(Value::as_u64))
        .collect();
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
    remove_entries(json, "skins", &removed_skins, |j, f| {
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
    (joints_removed, remaining_joints)
}

/// Remove the channels that only drove baked primitives (weights of baked nodes left without
/// targets; transforms of joint subtrees with nothing else to show), then unused samplers and
/// animations left without channels.
fn drop_baked_channels(
    json: &mut Value,
    baked: &Baked,
    no_targets: &BTreeSet<usize>,
    joints_removed: &BTreeSet<usize>,
    remaining_joints: &BTreeSet<usize>,
) {
    let Baked {
        node_mesh,
        stripped_nodes,
        ..
    } = baked;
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

/// Re-pack every bufferView into one buffer (each keeps its bytes and its `byteOffset` modulo
/// 4) and embed external images under the URI policy. Returns the new buffer's bytes.
fn repack_buffers(
    doc: &Document,
    json: &mut Value,
    source_dir: Option<&Path>,
) -> Result<Vec<u8>, String> {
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
            let bytes = sac_decoder::gltf::AssetFolder::new(dir)
                .and_then(|f| f.read(&uri, sac_decoder::gltf::MAX_IMAGE_BYTES, false))
                .map_err(|e| format!("image {i}: {e}"))?;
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
    Ok(bin)
}

/// The baked primitives' new POSITION (and recomputed NORMAL) accessors, and the repaired
/// WEIGHTS of passed-through skins.
fn add_baked_data(
    json: &mut Value,
    bin: &mut Vec<u8>,
    plan: &Plan,
    baked: &Baked,
    new_weights: &[repair::NewWeights],
) {
    // one indices accessor per weld: the instances' mesh copies share it, as they share the
    // source's
    let mut indices_of: HashMap<usize, usize> = HashMap::new();
    let mut permuted_at: HashMap<usize, usize> = HashMap::new();
    for (&(tm, p), f) in &baked.fill {
        for (target, name, k) in &f.permuted {
            let a = *permuted_at.entry(*k).or_insert_with(|| {
                let (acc, bytes, stride) = &baked.permuted[*k];
                push_attribute(json, bin, acc.clone(), bytes, *stride)
            });
            let prim = &mut json["meshes"][tm]["primitives"][p];
            match target {
                None => prim["attributes"][name] = json!(a),
                Some(t) => prim["targets"][*t][name] = json!(a),
            }
        }
        let pos = push_vec3(json, bin, &f.base, true);
        json["meshes"][tm]["primitives"][p]["attributes"]["POSITION"] = json!(pos);
        let Some(w) = f.weld else { continue };
        if f.normals {
            let n = push_vec3(json, bin, &vertex_normals(&f.base, &plan.welds[w].2), false);
            json["meshes"][tm]["primitives"][p]["attributes"]["NORMAL"] = json!(n);
        }
        if f.indices {
            let i = *indices_of
                .entry(w)
                .or_insert_with(|| push_indices(json, bin, &plan.welds[w].2, f.base.len()));
            json["meshes"][tm]["primitives"][p]["indices"] = json!(i);
        }
    }
    repair::add_weights(json, new_weights, |json, bytes| {
        let views = json["bufferViews"]
            .as_array_mut()
            .expect("bufferViews array");
        push_view(bin, views, bytes, 0)
    });
}

/// Where each stream goes: its output mesh and primitive, node, vertex map (one accessor per
/// weld, shared by the clips of an instance) and normal source.
fn place_streams(
    json: &mut Value,
    bin: &mut Vec<u8>,
    plan: &Plan,
    records: Vec<StreamRecord>,
    baked: &Baked,
) -> Vec<(StreamRecord, StreamTarget)> {
    let mut map_accessor: HashMap<usize, usize> = HashMap::new();
    let mut placed = Vec::with_capacity(records.len());
    for (s, r) in plan.streams.iter().zip(records) {
        let (_, w, _) = &plan.welds[s.weld];
        let map = match map_accessor.get(&s.weld) {
            Some(&a) => a,
            None => {
                let a = push_map(json, bin, &w.map, w.codec_count());
                map_accessor.insert(s.weld, a);
                a
            }
        };
        let mesh = baked.node_mesh[&s.instance.0];
        let target = StreamTarget {
            mesh,
            primitive: s.instance.2,
            node: Some(s.instance.0),
            vertex_map: Some(map),
            first_frame: 1,
            normals: if baked.morph_normals.contains(&(mesh, s.instance.2)) {
                sac_decoder::gltf::NormalSource::MorphTargets
            } else {
                sac_decoder::gltf::NormalSource::Computed
            },
            interpolation: s.interpolation,
        };
        placed.push((r, target));
    }
    placed
}
