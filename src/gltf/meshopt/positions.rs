//! Positions the file keeps as they are (meshes no stream animates, morph targets kept) snapped
//! to the `EXPONENTIAL` filter's grid with a step of at most 2^-bits of their primitive's
//! bounding-box diagonal (one exponent per axis), as gltfpack quantizes positions (`-vp N`),
//! but in f32: the nodes, skins and targets that place them stay as they are, and no extension
//! beyond meshopt's is needed. A morph target's displacements get the step of its primitive's
//! POSITION. The error is at most half a step per component; min / max are restated.
//!
//! Left alone: the primitives a stream animates (their POSITION is the SAC decoder's base, on
//! the grid already when the converter snapped it), accessors shared with another use, sparse
//! ones, and those not alone in a tightly packed view.

use super::codec::{exponential_filter_exact, exponential_grid_within, snap_to_grid};
use super::merge::{CodedAs, Filtered};
use super::{arr, index, streams, Quantized, Use};
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet};

/// Snap every eligible POSITION and morph-target POSITION accessor to its grid at `bits`
/// (1..=24); `views[v]` and the accessors' min / max are rewritten together.
pub(super) fn snap_positions(
    json: &mut Value,
    views: &mut [Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    bits: u32,
) -> Vec<Quantized> {
    let per_view = super::accessors_per_view(json, views.len());
    let animated = super::streamed_primitives(json);
    // (base POSITION, its targets' POSITION) of each primitive no stream animates
    let mut groups = Vec::new();
    for (m, mesh) in arr(json, "meshes").iter().enumerate() {
        for (p, prim) in arr(mesh, "primitives").iter().enumerate() {
            let Some(base) = index(prim.pointer("/attributes/POSITION")) else {
                continue;
            };
            if animated.contains(&(m, p)) {
                continue;
            }
            let targets: Vec<usize> = arr(prim, "targets")
                .iter()
                .filter_map(|t| index(t.get("POSITION")))
                .collect();
            groups.push((base, targets));
        }
    }
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for (base, targets) in groups {
        let Some(diag) = read(json, views, base).map(|v| diagonal(&v)) else {
            continue;
        };
        if !(diag > 0.0 && diag.is_finite()) {
            continue;
        }
        for a in std::iter::once(base).chain(targets) {
            if !done.insert(a) || !eligible(json, uses, raw, &per_view, a) {
                continue;
            }
            if let Some(q) = snap(json, views, a, diag, bits) {
                out.push(q);
            }
        }
    }
    out
}

/// Accessor `a` alone in its view at offset 0, tightly packed f32 VEC3, not sparse, a vertex
/// attribute or morph target only, in a view nothing else names.
fn eligible(
    json: &Value,
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    per_view: &[usize],
    a: usize,
) -> bool {
    let acc = &json["accessors"][a];
    let Some(v) = index(acc.get("bufferView")) else {
        return false;
    };
    let stride = json["bufferViews"][v]
        .get("byteStride")
        .and_then(Value::as_u64);
    per_view.get(v) == Some(&1)
        && raw.get(v) == Some(&None)
        && acc.get("sparse").is_none()
        && acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) == 0
        && stride.is_none_or(|s| s == 12)
        && acc["componentType"].as_u64() == Some(5126)
        && acc["type"].as_str() == Some("VEC3")
        && uses
            .get(a)
            .is_some_and(|u| !u.is_empty() && u.iter().all(|x| *x == Use::Attribute))
}

/// The f32 VEC3 elements of accessor `a` (alone at the start of its view), if it is one.
fn read(json: &Value, views: &[Vec<u8>], a: usize) -> Option<Vec<[f32; 3]>> {
    let acc = &json["accessors"][a];
    if acc["componentType"].as_u64() != Some(5126)
        || acc["type"].as_str() != Some("VEC3")
        || acc.get("sparse").is_some()
        || acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) != 0
    {
        return None;
    }
    let v = index(acc.get("bufferView"))?;
    let stride = json["bufferViews"][v]
        .get("byteStride")
        .and_then(Value::as_u64);
    if stride.is_some_and(|s| s != 12) {
        return None;
    }
    let count = acc["count"].as_u64()? as usize;
    let bytes = views.get(v)?.get(..count.checked_mul(12)?)?;
    Some(
        bytes
            .chunks_exact(12)
            .map(|c| {
                std::array::from_fn(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()))
            })
            .collect(),
    )
}

fn diagonal(p: &[[f32; 3]]) -> f32 {
    let (lo, hi) = bounds(p);
    (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f32>().sqrt()
}

fn bounds(p: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    p.iter()
        .fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), x| {
            (
                std::array::from_fn(|k| lo[k].min(x[k])),
                std::array::from_fn(|k| hi[k].max(x[k])),
            )
        })
}

/// Accessor `a` snapped to the grid of step ≤ `diag` · 2^-`bits`.
fn snap(
    json: &mut Value,
    views: &mut [Vec<u8>],
    a: usize,
    diag: f32,
    bits: u32,
) -> Option<Quantized> {
    let values = read(json, views, a)?;
    if values.is_empty() || values.iter().flatten().any(|x| !x.is_finite()) {
        return None;
    }
    let grid = exponential_grid_within(&values, diag, bits);
    let snapped: Vec<[f32; 3]> = values.iter().map(|&p| snap_to_grid(p, grid)).collect();
    let max_error = values
        .iter()
        .zip(&snapped)
        .flat_map(|(x, y)| (0..3).map(|k| (x[k] as f64 - y[k] as f64).abs()))
        .fold(0f64, f64::max);
    let v = index(json["accessors"][a].get("bufferView"))?;
    let before = views[v].len();
    let bytes: Vec<u8> = snapped
        .iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    views[v][..bytes.len()].copy_from_slice(&bytes);
    let (lo, hi) = bounds(&snapped);
    let acc = &mut json["accessors"][a];
    acc["min"] = json!(lo);
    acc["max"] = json!(hi);
    Some(Quantized {
        accessor: a,
        what: "POSITION",
        bits,
        bytes_before: before,
        bytes_after: before,
        max_error,
    })
}

/// Every view of f32 VEC3 vertex data on an exponential grid, outside the primitives a stream
/// animates, coded through the `EXPONENTIAL` filter: its input goes into `filtered`, so that
/// such views merge like other filtered ones (the filter's input keeps one exponent a value,
/// so views on different grids share a view). A stream's base POSITION is left to be coded
/// on its own: the SAC decoder reads it.
pub(super) fn filter_exact_positions(
    json: &Value,
    views: &[Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    filtered: &mut Filtered,
) {
    let decoder_read = super::decoder_accessors(json);
    let mut by_view: Vec<Vec<usize>> = vec![Vec::new(); views.len()];
    for (a, acc) in arr(json, "accessors").iter().enumerate() {
        if let Some(list) = index(acc.get("bufferView")).and_then(|v| by_view.get_mut(v)) {
            list.push(a);
        }
    }
    for (v, accs) in by_view.iter().enumerate() {
        let stride = json["bufferViews"][v]
            .get("byteStride")
            .and_then(Value::as_u64);
        let f32_vec3 = !accs.is_empty()
            && accs.iter().all(|&a| {
                let acc = &json["accessors"][a];
                acc["componentType"].as_u64() == Some(5126)
                    && acc["type"].as_str() == Some("VEC3")
                    && acc.get("sparse").is_none()
                    && !decoder_read.contains(&a)
                    && uses[a].iter().all(|u| *u == Use::Attribute)
            });
        if !f32_vec3
            || raw[v].is_some()
            || stride.is_some_and(|s| s != 12)
            || filtered.contains_key(&v)
        {
            continue;
        }
        if let Some(input) = exponential_filter_exact(&views[v]) {
            let filter = Some("EXPONENTIAL");
            filtered.insert(
                v,
                CodedAs {
                    input,
                    filter,
                    stride: 12,
                },
            );
        }
    }
}

/// The meshes whose every node can carry a dequantization transform, with their positions and
/// morph-target positions as integers (`KHR_mesh_quantization`), as gltfpack writes them: the
/// mesh's bounding box on a grid of `bits` (at most 16) over its longest side, POSITION as
/// UNSIGNED_SHORT from the box's corner and target displacements as SHORT on the same grid,
/// and each node's translation and scale composed with the grid's offset and step. Integers
/// code about half the size of the exponential filter's floats (whose sign bytes flip where a
/// coordinate crosses zero). A mesh qualifies when every node showing it has a translation /
/// rotation / scale (no matrix), no children, skin, camera or extension, is no skin's joint or
/// skeleton, and has no animation of those three; no stream animates it; and each of its POSITION and target POSITION accessors is its
/// own f32 VEC3, alone in a tightly packed view. Returns what changed, per accessor.
pub(super) fn integer_positions(
    json: &mut Value,
    views: &mut [Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    bits: u32,
) -> Vec<Quantized> {
    let bits = bits.clamp(2, 16);
    let per_view = super::accessors_per_view(json, views.len());
    let animated: BTreeSet<usize> = streams(json).filter_map(|s| index(s.get("mesh"))).collect();
    let mut moved: BTreeSet<usize> = arr(json, "animations")
        .iter()
        .flat_map(|a| arr(a, "channels"))
        .filter(|c| c.pointer("/target/path").and_then(Value::as_str) != Some("weights"))
        .filter_map(|c| index(c.pointer("/target/node")))
        .collect();
    // a skin's joints and skeleton root place other meshes: their transforms stay
    for skin in arr(json, "skins") {
        moved.extend(arr(skin, "joints").iter().filter_map(|j| index(Some(j))));
        moved.extend(index(skin.get("skeleton")));
    }
    // each mesh's nodes, and the meshes each accessor serves, in one pass each
    let mut nodes_of: Vec<Vec<usize>> = vec![Vec::new(); arr(json, "meshes").len()];
    for (i, n) in arr(json, "nodes").iter().enumerate() {
        if let Some(list) = index(n.get("mesh")).and_then(|m| nodes_of.get_mut(m)) {
            list.push(i);
        }
    }
    let mut meshes_of: BTreeMap<usize, BTreeSet<usize>> = BTreeMap::new();
    for (m, mesh) in arr(json, "meshes").iter().enumerate() {
        for a in arr(mesh, "primitives")
            .iter()
            .flat_map(super::vertex_accessors)
        {
            meshes_of.entry(a).or_default().insert(m);
        }
    }
    let shared = |a: usize| meshes_of.get(&a).is_some_and(|s| s.len() > 1);
    let mut out = Vec::new();
    for (m, nodes) in nodes_of.into_iter().enumerate() {
        let placeable = |i: &usize| {
            let n = &json["nodes"][*i];
            ["matrix", "children", "skin", "camera", "extensions"]
                .iter()
                .all(|k| n.get(*k).is_none())
                && !moved.contains(i)
        };
        if nodes.is_empty() || animated.contains(&m) || !nodes.iter().all(placeable) {
            continue;
        }
        let prims = arr(&json["meshes"][m], "primitives");
        // (a target accessor may serve several targets: copies are stored once)
        let mut bases = BTreeSet::new();
        let mut targets = BTreeSet::new();
        for p in prims {
            bases.extend(index(p.pointer("/attributes/POSITION")));
            targets.extend(
                arr(p, "targets")
                    .iter()
                    .filter_map(|t| index(t.get("POSITION"))),
            );
        }
        let (bases, targets): (Vec<usize>, Vec<usize>) =
            (bases.into_iter().collect(), targets.into_iter().collect());
        let ok = |a: &usize| eligible(json, uses, raw, &per_view, *a) && !shared(*a);
        if bases.is_empty()
            || bases.iter().any(|a| targets.contains(a))
            || !bases.iter().chain(&targets).all(ok)
        {
            continue;
        }
        let Some(base_values) = bases
            .iter()
            .map(|&a| read(json, views, a))
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        let (lo, hi) = bounds(&base_values.concat());
        let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0f32, f32::max) as f64;
        if !(extent > 0.0 && extent.is_finite()) {
            continue;
        }
        let step = extent / ((1u32 << bits) - 1) as f64;
        let Some(target_values) = targets
            .iter()
            .map(|&a| read(json, views, a))
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        let fits = target_values
            .iter()
            .flatten()
            .flatten()
            .all(|&d| (d as f64 / step).abs() <= 32767.0);
        if !fits {
            continue;
        }
        for (&a, values) in bases.iter().zip(&base_values) {
            let q = values
                .iter()
                .map(|p| std::array::from_fn(|k| ((p[k] - lo[k]) as f64 / step).round() as i32));
            out.push(write_integers(
                json,
                views,
                a,
                q.collect(),
                step,
                |p, k| lo[k] as f64 + p,
                values,
                5123,
            ));
        }
        for (&a, values) in targets.iter().zip(&target_values) {
            let q = values
                .iter()
                .map(|d| std::array::from_fn(|k| (d[k] as f64 / step).round() as i32));
            out.push(write_integers(
                json,
                views,
                a,
                q.collect(),
                step,
                |d, _| d,
                values,
                5122,
            ));
        }
        // node · T(lo) · S(step): translation += R (s ∘ lo), scale ∘= step
        for &i in &nodes {
            let n = &mut json["nodes"][i];
            let get = |n: &Value, k: &str, d: &[f64]| -> Vec<f64> {
                n.get(k)
                    .and_then(Value::as_array)
                    .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(0.0)).collect())
                    .filter(|v: &Vec<f64>| v.len() == d.len())
                    .unwrap_or_else(|| d.to_vec())
            };
            let t = get(n, "translation", &[0.0; 3]);
            let r = get(n, "rotation", &[0.0, 0.0, 0.0, 1.0]);
            let s = get(n, "scale", &[1.0; 3]);
            let o = rotate(
                &r,
                [
                    s[0] * lo[0] as f64,
                    s[1] * lo[1] as f64,
                    s[2] * lo[2] as f64,
                ],
            );
            n["translation"] = json!([t[0] + o[0], t[1] + o[1], t[2] + o[2]]);
            n["scale"] = json!([s[0] * step, s[1] * step, s[2] * step]);
        }
    }
    out
}

/// Accessor `a` rewritten as `ctype` (UNSIGNED_SHORT or SHORT) VEC3 integers `q`, padded to
/// 8 bytes an element; min / max restated. `value(q, axis)` is what an integer stands for
/// (before the node's scale), to report the largest error against `source`.
#[allow(clippy::too_many_arguments)]
fn write_integers(
    json: &mut Value,
    views: &mut [Vec<u8>],
    a: usize,
    q: Vec<[i32; 3]>,
    step: f64,
    value: impl Fn(f64, usize) -> f64,
    source: &[[f32; 3]],
    ctype: u64,
) -> Quantized {
    let v = index(json["accessors"][a].get("bufferView")).unwrap_or(0);
    let before = views[v].len();
    let mut bytes = Vec::with_capacity(q.len() * 8);
    let mut max_error = 0f64;
    for (p, x) in q.iter().zip(source) {
        for k in 0..3 {
            let c = p[k].clamp(if ctype == 5122 { -32767 } else { 0 }, 65535);
            bytes.extend_from_slice(&(c as u16).to_le_bytes());
            max_error = max_error.max((value(c as f64 * step, k) - x[k] as f64).abs());
        }
        bytes.extend_from_slice(&[0, 0]);
    }
    let lo: Vec<i32> = (0..3)
        .map(|k| q.iter().map(|p| p[k]).min().unwrap_or(0))
        .collect();
    let hi: Vec<i32> = (0..3)
        .map(|k| q.iter().map(|p| p[k]).max().unwrap_or(0))
        .collect();
    views[v] = bytes;
    let acc = &mut json["accessors"][a];
    acc["componentType"] = json!(ctype);
    acc["min"] = json!(lo);
    acc["max"] = json!(hi);
    if let Some(o) = acc.as_object_mut() {
        o.remove("normalized");
    }
    json["bufferViews"][v]["byteLength"] = json!(views[v].len());
    json["bufferViews"][v]["byteStride"] = json!(8);
    Quantized {
        accessor: a,
        what: "integer POSITION",
        bits: 16,
        bytes_before: before,
        bytes_after: views[v].len(),
        max_error,
    }
}

/// `v` rotated by the unit quaternion `q` (x, y, z, w).
fn rotate(q: &[f64], v: [f64; 3]) -> [f64; 3] {
    let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
    // v + 2w (u × v) + 2 u × (u × v), u = (x, y, z)
    let c1 = [
        y * v[2] - z * v[1],
        z * v[0] - x * v[2],
        x * v[1] - y * v[0],
    ];
    let c2 = [
        y * c1[2] - z * c1[1],
        z * c1[0] - x * c1[2],
        x * c1[1] - y * c1[0],
    ];
    std::array::from_fn(|k| v[k] + 2.0 * (w * c1[k] + c2[k]))
}
