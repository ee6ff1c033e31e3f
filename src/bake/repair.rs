//! Repairs of source data a conversion passes through, where the source breaks a glTF rule the
//! Khronos validator checks and the repair does not change what engines show (every output
//! validates with 0 errors and 0 warnings). Each repair is reported as a notice (one
//! line for the user, on stderr from the CLI); everything else stays byte-identical.
//!
//! * [`normalize_weights`]: WEIGHTS_n of a primitive that keeps them (not baked, or
//!   `--keep-source`) whose per-vertex sum is not 1 as glTF 2.0 §3.7.3.3 requires
//!   (`ACCESSOR_WEIGHTS_NON_NORMALIZED` errors; RobotExpressive's rigid hand). A normalized copy
//!   replaces each affected accessor: same component type, values divided by their sum (over
//!   every set, as the spec and this crate's skinning do), rounded so the sum is exact — FLOAT:
//!   the f32 sum the validator computes is within its tolerance; normalized UNSIGNED_BYTE /
//!   SHORT: the integers sum to 255 / 65535 (largest remainder). Engines normalize on load too
//!   (three.js `SkinnedMesh.normalizeSkinWeights`, divide by the sum), so playback is unchanged
//!   up to the f32 (or the source's integer) rounding of the weights. A vertex whose weights sum
//!   to 0 gets weight 1 on the first joint of its first set, which is where three.js and this
//!   crate's skinning put it. Vertices with a negative weight are left as they are (no
//!   normalization keeps both the spec and the playback; the notice counts them).
//! * [`place_skinned_nodes`]: a node that keeps its skin but has a parent or a local transform
//!   (`NODE_SKINNED_MESH_NON_ROOT` / `_LOCAL_TRANSFORMS` warnings): the spec ignores both for
//!   a skinned mesh (three.js too: it binds with the identity and cancels the node's world
//!   matrix), so the node is moved to the root of the scenes that showed it, without a
//!   transform. Only nodes with nothing else the transform would move (no children, camera,
//!   extension or transform animation). With `--keep-source` such a node keeps its skin and
//!   has streams: the conversion then writes those streams' frames in world space, which is
//!   the moved node's space ([`movable_skinned_nodes`], used by the plan).

use super::read::Document;
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet};

/// A WEIGHTS_n accessor to add: its element data and the attributes that use it.
#[derive(Debug, Clone)]
pub struct NewWeights {
    /// (mesh, primitive, attribute name) in the output JSON.
    pub users: Vec<(usize, usize, String)>,
    pub component_type: u64,
    pub normalized: bool,
    pub count: usize,
    /// Tightly packed VEC4 elements, little-endian.
    pub bytes: Vec<u8>,
}

const FLOAT: u64 = 5126;
const UNSIGNED_BYTE: u64 = 5121;
const UNSIGNED_SHORT: u64 = 5123;

/// Largest integer of a normalized unsigned component type.
fn int_max(ctype: u64) -> Option<f64> {
    match ctype {
        UNSIGNED_BYTE => Some(255.0),
        UNSIGNED_SHORT => Some(65535.0),
        _ => None,
    }
}

/// The validator's test (gltf-validator 2.0: the nonzero weights of all sets of a vertex, in
/// component-major order, summed in f32, within 2·10⁻⁷ per nonzero weight of 1); for
/// normalized integers the spec's exact rule, integers summing to the type's maximum.
fn is_normalized(w: &[[f64; 4]], ctype: u64) -> bool {
    if let Some(max) = int_max(ctype) {
        let s: f64 = w.iter().flatten().map(|x| (x * max).round()).sum();
        return s == max;
    }
    let (mut sum, mut tol) = (0f32, 0f64);
    for k in 0..4 {
        for set in w {
            if set[k] != 0.0 {
                sum += set[k] as f32;
                tol += 2e-7;
            }
        }
    }
    (sum as f64 - 1.0).abs() <= tol
}

/// Normalized weights of one vertex (all sets), rounded for `ctype` so [`is_normalized`] holds.
fn normalize(w: &[[f64; 4]], ctype: u64) -> Vec<[f64; 4]> {
    let total: f64 = w.iter().flatten().sum();
    let mut out: Vec<[f64; 4]> = vec![[0.0; 4]; w.len()];
    if total == 0.0 {
        // three.js: (1, 0, 0, 0); the skinning here: the first joint of the first set
        out[0][0] = 1.0;
        return out;
    }
    let exact: Vec<[f64; 4]> = w.iter().map(|s| s.map(|x| x / total)).collect();
    // index of the largest weight: the one that absorbs the rounding
    let (mut bs, mut bk) = (0, 0);
    for (s, set) in exact.iter().enumerate() {
        for (k, &x) in set.iter().enumerate() {
            if x > exact[bs][bk] {
                (bs, bk) = (s, k);
            }
        }
    }
    if let Some(max) = int_max(ctype) {
        // largest remainder: floor everything, hand the missing units to the largest fractions
        let mut q: Vec<[f64; 4]> = exact.iter().map(|s| s.map(|x| (x * max).floor())).collect();
        let missing = (max - q.iter().flatten().sum::<f64>()).round() as i64;
        let mut order: Vec<(usize, usize)> = (0..w.len())
            .flat_map(|s| (0..4).map(move |k| (s, k)))
            .filter(|&(s, k)| exact[s][k] > 0.0)
            .collect();
        order.sort_by(|a, b| {
            let fa = exact[a.0][a.1] * max - q[a.0][a.1];
            let fb = exact[b.0][b.1] * max - q[b.0][b.1];
            fb.total_cmp(&fa).then(a.cmp(b))
        });
        for i in 0..missing.max(0) as usize {
            let (s, k) = order[i % order.len()];
            q[s][k] += 1.0;
        }
        return q.iter().map(|s| s.map(|x| x / max)).collect();
    }
    for (o, e) in out.iter_mut().zip(&exact) {
        *o = e.map(|x| x as f32 as f64);
    }
    // the largest weight takes the f32 rounding of the others
    let others: f64 = out.iter().flatten().sum::<f64>() - out[bs][bk];
    let mut big = (1.0 - others) as f32;
    for _ in 0..16 {
        out[bs][bk] = big as f64;
        if is_normalized(&out, ctype) {
            break;
        }
        let s: f32 = out.iter().flatten().map(|&x| x as f32).sum();
        big = if s > 1.0 {
            f32::from_bits(big.to_bits() - 1)
        } else {
            f32::from_bits(big.to_bits() + 1)
        };
    }
    out
}

fn element_bytes(out: &mut Vec<u8>, w: &[f64; 4], ctype: u64) {
    for &x in w {
        match ctype {
            UNSIGNED_BYTE => out.push((x * 255.0).round() as u8),
            UNSIGNED_SHORT => out.extend_from_slice(&((x * 65535.0).round() as u16).to_le_bytes()),
            _ => out.extend_from_slice(&(x as f32).to_le_bytes()),
        }
    }
}

fn singular(key: &str) -> &str {
    match key {
        "meshes" => "mesh",
        k => k.strip_suffix('s').unwrap_or(k),
    }
}

fn label(json: &Value, key: &str, i: usize) -> String {
    match json[key][i].get("name").and_then(Value::as_str) {
        Some(n) => format!("{} {i} ({n:?})", singular(key)),
        None => format!("{} {i}", singular(key)),
    }
}

/// Find primitives of the output `json` (accessor indices still the source's) whose WEIGHTS_n
/// are not normalized, set those attributes to `null` and return the accessors to add in their
/// place (the caller appends them and fills the attributes in), with one notice per affected
/// set of accessors.
pub fn normalize_weights(
    doc: &Document,
    json: &mut Value,
) -> Result<(Vec<NewWeights>, Vec<String>), String> {
    let mut added: Vec<NewWeights> = Vec::new();
    let mut notices = Vec::new();
    // the same WEIGHTS accessors in several primitives (mesh copies) are repaired once
    let mut done: BTreeMap<Vec<usize>, Vec<Option<usize>>> = BTreeMap::new();
    let nmeshes = json["meshes"].as_array().map_or(0, Vec::len);
    for m in 0..nmeshes {
        let nprims = json["meshes"][m]["primitives"]
            .as_array()
            .map_or(0, Vec::len);
        for p in 0..nprims {
            let attrs = &json["meshes"][m]["primitives"][p]["attributes"];
            let mut sets = Vec::new();
            while let Some(a) = attrs
                .get(format!("WEIGHTS_{}", sets.len()))
                .and_then(Value::as_u64)
            {
                sets.push(a as usize);
            }
            if sets.is_empty() {
                continue;
            }
            if !done.contains_key(&sets) {
                let fix = repair_sets(doc, json, m, p, &sets, &mut added, &mut notices)?;
                done.insert(sets.clone(), fix);
            }
            for (s, new) in done[&sets].iter().enumerate() {
                if let Some(i) = new {
                    let name = format!("WEIGHTS_{s}");
                    json["meshes"][m]["primitives"][p]["attributes"][&name] = Value::Null;
                    added[*i].users.push((m, p, name));
                }
            }
        }
    }
    Ok((added, notices))
}

/// Check one primitive's WEIGHTS accessors `sets`; per set, the index in `added` of its
/// normalized copy (None: left as it is).
fn repair_sets(
    doc: &Document,
    json: &Value,
    m: usize,
    p: usize,
    sets: &[usize],
    added: &mut Vec<NewWeights>,
    notices: &mut Vec<String>,
) -> Result<Vec<Option<usize>>, String> {
    let mut data = Vec::with_capacity(sets.len());
    let mut ctypes = Vec::with_capacity(sets.len());
    for &a in sets {
        let acc = &doc.json["accessors"][a];
        let ct = acc
            .get("componentType")
            .and_then(Value::as_u64)
            .unwrap_or(0);
        let normalized = acc.get("normalized").and_then(Value::as_bool) == Some(true);
        // an accessor this reader rejects passes through as it is (it is not baked)
        let Ok(d) = doc.accessor(a) else {
            return Ok(vec![None; sets.len()]);
        };
        // other component types are not valid WEIGHTS: nothing this repair can keep
        if d.components != 4 || !(ct == FLOAT || (normalized && int_max(ct).is_some())) {
            return Ok(vec![None; sets.len()]);
        }
        if data
            .first()
            .is_some_and(|f: &super::read::AccessorData| f.count != d.count)
        {
            return Ok(vec![None; sets.len()]);
        }
        ctypes.push(ct);
        data.push(d);
    }
    // sets of mixed component types have no one rounding rule: left as they are
    let ctype = ctypes[0];
    if ctypes.iter().any(|&c| c != ctype) {
        return Ok(vec![None; sets.len()]);
    }
    let n = data[0].count;
    let mut fixed: Vec<Vec<[f64; 4]>> = (0..sets.len())
        .map(|s| {
            (0..n)
                .map(|v| {
                    let e = data[s].element(v);
                    [e[0], e[1], e[2], e[3]]
                })
                .collect()
        })
        .collect();
    let (mut repaired, mut negative) = (0usize, 0usize);
    for v in 0..n {
        let w: Vec<[f64; 4]> = fixed.iter().map(|s| s[v]).collect();
        if w.iter().flatten().any(|&x| x < 0.0) {
            negative += 1;
            continue;
        }
        if is_normalized(&w, ctype) {
            continue;
        }
        let nw = normalize(&w, ctype);
        for (s, x) in nw.into_iter().enumerate() {
            fixed[s][v] = x;
        }
        repaired += 1;
    }
    let mut result = vec![None; sets.len()];
    if repaired == 0 && negative == 0 {
        return Ok(result);
    }
    let mut names = Vec::new();
    for (s, &a) in sets.iter().enumerate() {
        let changed = (0..n).any(|v| {
            let e = data[s].element(v);
            fixed[s][v].iter().zip(e).any(|(x, y)| x != y)
        });
        names.push(format!("WEIGHTS_{s} (accessor {a})"));
        if !changed {
            continue;
        }
        let mut bytes = Vec::with_capacity(n * 16);
        for w in &fixed[s] {
            element_bytes(&mut bytes, w, ctype);
        }
        added.push(NewWeights {
            users: Vec::new(),
            component_type: ctype,
            normalized: ctype != FLOAT,
            count: n,
            bytes,
        });
        result[s] = Some(added.len() - 1);
    }
    let mut msg = format!(
        "{} primitive {p}: {} not normalized (the glTF spec requires skin weights summing to 1)",
        label(json, "meshes", m),
        names.join(" + ")
    );
    if repaired > 0 {
        msg += &format!(
            " on {repaired} of {n} vertices; wrote a normalized copy (engines normalize on load \
             too, so playback is unchanged)"
        );
    }
    if negative > 0 {
        msg += &format!("; {negative} vertices with negative weights left as they are");
    }
    notices.push(msg);
    Ok(result)
}

/// Append the accessors of [`normalize_weights`] (data in `bin`, one bufferView each via
/// `push_view`) and point their users at them.
pub fn add_weights(
    json: &mut Value,
    added: &[NewWeights],
    mut push_view: impl FnMut(&mut Value, &[u8]) -> usize,
) {
    for w in added {
        let view = push_view(json, &w.bytes);
        json["bufferViews"][view]["target"] = json!(34962);
        let mut acc = json!({"bufferView": view, "componentType": w.component_type,
            "count": w.count, "type": "VEC4"});
        if w.normalized {
            acc["normalized"] = json!(true);
        }
        let arr = json["accessors"].as_array_mut().expect("accessors array");
        arr.push(acc);
        let a = arr.len() - 1;
        for (m, p, name) in &w.users {
            json["meshes"][*m]["primitives"][*p]["attributes"][name] = json!(a);
        }
    }
}

/// Parent of every node (the last one listing it; a valid asset has at most one).
fn parents(nodes: &[Value]) -> Vec<Option<usize>> {
    let mut parent: Vec<Option<usize>> = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        for c in n
            .get("children")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            if let Some(c) = c.as_u64().map(|c| c as usize).filter(|&c| c < nodes.len()) {
                parent[c] = Some(i);
            }
        }
    }
    parent
}

const TRANSFORM_KEYS: [&str; 4] = ["matrix", "translation", "rotation", "scale"];

/// Skinned nodes of `json` that [`place_skinned_nodes`] moves to the scene root (see the module
/// documentation), streams aside.
pub fn movable_skinned_nodes(json: &Value) -> BTreeSet<usize> {
    let Some(nodes) = json.get("nodes").and_then(Value::as_array) else {
        return BTreeSet::new();
    };
    let parent = parents(nodes);
    let animated: BTreeSet<usize> = json
        .get("animations")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
        .flat_map(|a| {
            a.get("channels")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
        })
        .filter(|c| {
            c.pointer("/target/path")
                .and_then(Value::as_str)
                .is_some_and(|p| p != "weights")
        })
        .filter_map(|c| c.pointer("/target/node").and_then(Value::as_u64))
        .map(|n| n as usize)
        .collect();
    (0..nodes.len())
        .filter(|&i| {
            let n = &nodes[i];
            let local = TRANSFORM_KEYS.iter().any(|k| n.get(*k).is_some());
            let has_children = n
                .get("children")
                .and_then(Value::as_array)
                .is_some_and(|c| !c.is_empty());
            n.get("skin").is_some()
                && n.get("mesh").is_some()
                && (parent[i].is_some() || local)
                && !has_children
                && n.get("camera").is_none()
                && n.get("extensions").is_none()
                && !animated.contains(&i)
        })
        .collect()
}

/// Move skinned nodes with a parent or a local transform to the scene root, untransformed (see
/// the module documentation); `skip`: nodes a stream names in their own space (left alone).
/// Returns one notice per node moved.
pub fn place_skinned_nodes(json: &mut Value, skip: &BTreeSet<usize>) -> Vec<String> {
    let movable = movable_skinned_nodes(json);
    let Some(nodes) = json.get("nodes").and_then(Value::as_array).cloned() else {
        return Vec::new();
    };
    let mut parent = parents(&nodes);
    let mut notices = Vec::new();
    for &i in movable.difference(skip) {
        // the root above i (a cycle, which the reader rejects elsewhere, stops the walk)
        let mut root = i;
        let mut steps = 0;
        while let Some(p) = parent[root] {
            root = p;
            steps += 1;
            if steps > nodes.len() {
                break;
            }
        }
        if let Some(p) = parent[i] {
            let pn = &mut json["nodes"][p];
            if let Some(c) = pn.get_mut("children").and_then(Value::as_array_mut) {
                c.retain(|x| x.as_u64() != Some(i as u64));
                if c.is_empty() {
                    pn.as_object_mut().unwrap().remove("children");
                }
            }
            for s in json
                .get_mut("scenes")
                .and_then(Value::as_array_mut)
                .into_iter()
                .flatten()
            {
                if let Some(list) = s.get_mut("nodes").and_then(Value::as_array_mut) {
                    if list.iter().any(|x| x.as_u64() == Some(root as u64)) {
                        list.push(json!(i));
                    }
                }
            }
        }
        let o = json["nodes"][i].as_object_mut().unwrap();
        for k in TRANSFORM_KEYS {
            o.remove(k);
        }
        notices.push(format!(
            "{}: skinned, so its parent's and its own transform are ignored (glTF 2.0 skins); \
             moved it to the scene root without a transform, which shows the same and avoids \
             the validator's NODE_SKINNED_MESH warnings",
            label(json, "nodes", i)
        ));
        parent[i] = None;
    }
    notices
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_weights_sum_to_one_for_the_validator() {
        let w = vec![[0.6, 0.3, 0.2, 0.0]];
        assert!(!is_normalized(&w, FLOAT));
        let n = normalize(&w, FLOAT);
        assert!(is_normalized(&n, FLOAT));
        assert!((n[0][0] - 0.6 / 1.1).abs() < 1e-7 && (n[0][2] - 0.2 / 1.1).abs() < 1e-7);
        assert_eq!(n[0][3], 0.0);
        // across two sets, with awkward thirds
        let w = vec![[0.1, 0.1, 0.1, 0.0], [0.1, 0.0, 0.0, 0.0]];
        let n = normalize(&w, FLOAT);
        assert!(is_normalized(&n, FLOAT));
        assert!(n
            .iter()
            .flatten()
            .all(|&x| x == 0.0 || (x - 0.25).abs() < 1e-7));
        assert_eq!(normalize(&[[0.0; 4]], FLOAT), vec![[1.0, 0.0, 0.0, 0.0]]);
    }

    #[test]
    fn integer_weights_sum_to_the_maximum() {
        let w = vec![[100.0 / 255.0, 100.0 / 255.0, 1.0 / 255.0, 0.0]];
        assert!(!is_normalized(&w, UNSIGNED_BYTE));
        let n = normalize(&w, UNSIGNED_BYTE);
        let ints: Vec<f64> = n[0].iter().map(|x| (x * 255.0).round()).collect();
        assert_eq!(ints.iter().sum::<f64>(), 255.0);
        assert_eq!(ints[3], 0.0);
        assert!(ints[0] >= 126.0 && ints[1] >= 126.0 && ints[2] >= 1.0);
        let w = vec![[0.2, 0.2, 0.2, 0.2]];
        let n = normalize(&w, UNSIGNED_SHORT);
        let s: f64 = n[0].iter().map(|x| (x * 65535.0).round()).sum();
        assert_eq!(s, 65535.0);
        assert!(is_normalized(&n, UNSIGNED_SHORT));
    }
}
