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
use super::placement::Placement;
use super::{arr, index, streams, Quantized, Use};
use nalgebra::Matrix4;
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet};

/// Snap every eligible POSITION and morph-target POSITION accessor to its grid at `bits`
/// (1..=24); `views[v]` and the accessors' min / max are rewritten together.
pub(super) fn snap_positions(
    json: &mut Value,
    views: &mut [Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    place: &Placement,
    bits: u32,
) -> Vec<Quantized> {
    let per_view = super::accessors_per_view(json, views.len());
    let animated = super::streamed_primitives(json);
    // (mesh, base POSITION, its targets' POSITION) of each primitive no stream animates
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
            groups.push((m, base, targets));
        }
    }
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for (m, base, targets) in groups {
        // the asset's diagonal in the mesh's units, else the primitive's own
        let own = || read(json, views, base).map(|v| diagonal(&v));
        let Some(diag) = place.local_diagonal(m).map(|d| d as f32).or_else(own) else {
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

/// Meshes whose positions can be stored as integers (`KHR_mesh_quantization`), as gltfpack
/// writes them: on a grid of `bits` (at most 16) over the longest side of a bounding box,
/// POSITION as UNSIGNED_SHORT from the box's corner and target displacements as SHORT (BYTE
/// where they fit) on the same grid. Integers code about half the size of the exponential filter's floats (whose
/// sign bytes flip where a coordinate crosses zero). The grid's offset and step, the
/// dequantization D = T(corner) · S(step), go where the positions are placed:
/// - **still meshes**: into each node's translation and scale. Every node showing the mesh
///   has a translation / rotation / scale (no matrix), no children, skin, camera or
///   extension, is no skin's joint or skeleton, and has no animation of those three;
/// - **skinned meshes**: into the inverse bind matrices (IBM · D), as the skinned node's own
///   transform does not place its mesh. Meshes and skins that nodes pair are one group with
///   one box; every node showing a group's mesh has a skin, no extension and stands
///   untransformed at the root, and each skin's inverse bind matrices are f32 MAT4 data that
///   only the group's skins name.
///
/// In both, no stream animates the mesh, and each of its POSITION and target POSITION
/// accessors is its own f32 VEC3, alone in a tightly packed view. Returns what changed, per
/// accessor.
pub(super) fn integer_positions(
    json: &mut Value,
    views: &mut [Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    place: &Placement,
    bits: u32,
) -> Vec<Quantized> {
    let bits = bits.clamp(2, 16);
    let per_view = super::accessors_per_view(json, views.len());
    let local_diagonal = |meshes: &[usize]| -> Option<f64> {
        let d: Option<Vec<f64>> = meshes.iter().map(|&m| place.local_diagonal(m)).collect();
        d?.into_iter().reduce(f64::min)
    };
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
    let ok = |a: usize| {
        eligible(json, uses, raw, &per_view, a) && meshes_of.get(&a).is_none_or(|s| s.len() == 1)
    };
    let positions: Vec<Option<MeshPositions>> = (0..nodes_of.len())
        .map(|m| {
            if nodes_of[m].is_empty() || animated.contains(&m) {
                return None;
            }
            mesh_positions(json, views, m, &ok)
        })
        .collect();
    let mut out = Vec::new();
    // node → the child its mesh moved to
    let mut hosted: BTreeMap<usize, usize> = BTreeMap::new();
    for (m, nodes) in nodes_of.iter().enumerate() {
        let placeable = |i: usize| {
            let n = &json["nodes"][i];
            ["matrix", "children", "skin", "camera", "extensions"]
                .iter()
                .all(|k| n.get(*k).is_none())
                && !moved.contains(&i)
        };
        let hostable = |i: &usize| {
            let n = &json["nodes"][*i];
            n.get("skin").is_none() && n.get("extensions").is_none()
        };
        let Some(mp) = positions[m].as_ref().filter(|_| nodes.iter().all(hostable)) else {
            continue;
        };
        let Some(grid) = Grid::over(std::slice::from_ref(mp), bits, local_diagonal(&[m])) else {
            continue;
        };
        let direct: Vec<bool> = nodes.iter().map(|&i| placeable(i)).collect();
        out.extend(write_mesh(json, views, mp, &grid));
        for (&i, direct) in nodes.iter().zip(direct) {
            if direct {
                place_node(&mut json["nodes"][i], &grid);
            } else if let Some(child) = host_in_child(json, i, &grid) {
                hosted.insert(i, child);
            }
        }
    }
    retarget_weights(json, &hosted);
    for (meshes, skins) in skin_groups(json, &nodes_of) {
        let Some(group) = meshes
            .iter()
            .map(|&m| positions[m].as_ref())
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        // each skinned node stands untransformed at the root: three.js applies the node's
        // world matrix at bind time before the inverse bind matrices, so only there do
        // IBM · D and the spec's reading agree
        let skinned = meshes.iter().flat_map(|&m| &nodes_of[m]).all(|&i| {
            let n = &json["nodes"][i];
            let untransformed =
                place.world[i].is_some_and(|w| (w - Matrix4::identity()).amax() < 1e-12);
            n.get("skin").is_some() && n.get("extensions").is_none() && untransformed
        });
        let Some(ibms) = skinned
            .then(|| inverse_bind_matrices(json, views, uses, raw, &skins))
            .flatten()
        else {
            continue;
        };
        let group: Vec<MeshPositions> = group.into_iter().cloned().collect();
        let Some(grid) = Grid::over(&group, bits, local_diagonal(&meshes)) else {
            continue;
        };
        for mp in &group {
            out.extend(write_mesh(json, views, mp, &grid));
        }
        for (v, range) in ibms {
            fold_into_matrices(&mut views[v][range], &grid);
        }
    }
    out
}

/// A mesh's POSITION and target POSITION accessors with their values.
#[derive(Clone)]
struct MeshPositions {
    bases: Vec<usize>,
    targets: Vec<usize>,
    base_values: Vec<Vec<[f32; 3]>>,
    target_values: Vec<Vec<[f32; 3]>>,
}

/// Mesh `m`'s positions, when each of its accessors passes `ok` and none is both a base and
/// a target (a target accessor may serve several targets: copies are stored once).
fn mesh_positions(
    json: &Value,
    views: &[Vec<u8>],
    m: usize,
    ok: &impl Fn(usize) -> bool,
) -> Option<MeshPositions> {
    let prims = arr(&json["meshes"][m], "primitives");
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
    if bases.is_empty()
        || bases.iter().any(|a| targets.contains(a))
        || !bases.iter().chain(&targets).all(|&a| ok(a))
    {
        return None;
    }
    let read_all = |list: &[usize]| -> Option<Vec<Vec<[f32; 3]>>> {
        list.iter().map(|&a| read(json, views, a)).collect()
    };
    Some(MeshPositions {
        base_values: read_all(&bases)?,
        target_values: read_all(&targets)?,
        bases,
        targets,
    })
}

/// The integer grid of a set of meshes: the corner of their positions' box and a step of
/// 2^-bits of the asset's diagonal (in the meshes' units: `diagonal`), else of 1 / (2^bits − 1)
/// of the box's longest side; never finer than 16 bits over that side.
struct Grid {
    lo: [f32; 3],
    step: f64,
}

impl Grid {
    /// The grid over `meshes`, if it has an extent and every target displacement fits SHORT.
    fn over(meshes: &[MeshPositions], bits: u32, diagonal: Option<f64>) -> Option<Grid> {
        let all: Vec<[f32; 3]> = meshes
            .iter()
            .flat_map(|m| m.base_values.iter().flatten().copied())
            .collect();
        let (lo, hi) = bounds(&all);
        let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0f32, f32::max) as f64;
        if !(extent > 0.0 && extent.is_finite()) {
            return None;
        }
        // whole bits over the box's longest side (its corners on the grid, a source's own
        // lattice kept where it has one), the fewest whose step is within the bound
        let bound = diagonal.map_or(extent / ((1u32 << bits) - 1) as f64, |d| {
            d / (1u32 << bits) as f64
        });
        let whole = ((extent / bound + 1.0).log2().ceil() as u32).clamp(1, 16);
        let step = extent / ((1u32 << whole) - 1) as f64;
        let fits = meshes
            .iter()
            .flat_map(|m| m.target_values.iter().flatten().flatten())
            .all(|&d| (d as f64 / step).abs() <= 32767.0);
        fits.then_some(Grid { lo, step })
    }
}

/// The mesh's accessors rewritten as integers on `grid`.
fn write_mesh(
    json: &mut Value,
    views: &mut [Vec<u8>],
    mp: &MeshPositions,
    grid: &Grid,
) -> Vec<Quantized> {
    let (lo, step) = (grid.lo, grid.step);
    let mut out = Vec::new();
    for (&a, values) in mp.bases.iter().zip(&mp.base_values) {
        let q = values
            .iter()
            .map(|p| std::array::from_fn(|k| ((p[k] - lo[k]) as f64 / step).round() as i32));
        let at = |p, k: usize| lo[k] as f64 + p;
        out.push(write_integers(
            json,
            views,
            a,
            q.collect(),
            step,
            at,
            values,
            5123,
        ));
    }
    for (&a, values) in mp.targets.iter().zip(&mp.target_values) {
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
    out
}

/// node · T(lo) · S(step): translation += R (s ∘ lo), scale ∘= step.
fn place_node(n: &mut Value, grid: &Grid) {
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
    let lo = grid.lo.map(f64::from);
    let o = rotate(&r, [s[0] * lo[0], s[1] * lo[1], s[2] * lo[2]]);
    let step = grid.step;
    n["translation"] = json!([t[0] + o[0], t[1] + o[1], t[2] + o[2]]);
    n["scale"] = json!([s[0] * step, s[1] * step, s[2] * step]);
}

/// Node `i`'s mesh (and its morph weights) moved to a new child placed by `grid`; returns the
/// child. The node keeps its transform, its animation and its other children.
fn host_in_child(json: &mut Value, i: usize, grid: &Grid) -> Option<usize> {
    let nodes = json.get_mut("nodes").and_then(Value::as_array_mut)?;
    let child = nodes.len();
    let n = nodes.get_mut(i)?.as_object_mut()?;
    let mut host = json!({});
    for key in ["mesh", "weights"] {
        if let Some(v) = n.remove(key) {
            host[key] = v;
        }
    }
    let children = n.entry("children").or_insert_with(|| json!([]));
    if let Some(list) = children.as_array_mut() {
        list.push(json!(child));
    }
    place_node(&mut host, grid);
    nodes.push(host);
    Some(child)
}

/// The `weights` channels of each hosted node, in one pass over the channels, retargeted to
/// the child that now holds its mesh.
fn retarget_weights(json: &mut Value, hosted: &BTreeMap<usize, usize>) {
    if hosted.is_empty() {
        return;
    }
    let channels = json
        .get_mut("animations")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
        .filter_map(|a| a.get_mut("channels").and_then(Value::as_array_mut))
        .flatten();
    for c in channels {
        let t = &mut c["target"];
        if t["path"].as_str() == Some("weights") {
            if let Some(&child) = index(t.get("node")).and_then(|n| hosted.get(&n)) {
                t["node"] = json!(child);
            }
        }
    }
}

/// The meshes and skins that nodes pair (a node with both a mesh and a skin links them),
/// as connected groups: (meshes, skins), each sorted.
fn skin_groups(json: &Value, nodes_of: &[Vec<usize>]) -> Vec<(Vec<usize>, Vec<usize>)> {
    let nodes = arr(json, "nodes");
    let meshes = nodes_of.len();
    // union–find over meshes 0..M and skins M..M+S
    let mut parent: Vec<usize> = (0..meshes + arr(json, "skins").len()).collect();
    fn root(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let union = |p: &mut [usize], a: usize, b: usize| {
        let (a, b) = (root(p, a), root(p, b));
        p[a] = b;
    };
    // skins whose inverse bind matrices share a view (copies stored once) fold them together
    let mut first_of_view: BTreeMap<usize, usize> = BTreeMap::new();
    for (s, skin) in arr(json, "skins").iter().enumerate() {
        let view = index(skin.get("inverseBindMatrices"))
            .and_then(|a| index(json["accessors"].get(a)?.get("bufferView")));
        if let Some(v) = view {
            let first = *first_of_view.entry(v).or_insert(s);
            union(&mut parent, meshes + first, meshes + s);
        }
    }
    let mut skinned = BTreeSet::new();
    for n in nodes {
        if let (Some(m), Some(s)) = (index(n.get("mesh")), index(n.get("skin"))) {
            if m < meshes && meshes + s < parent.len() {
                union(&mut parent, m, meshes + s);
                skinned.insert(m);
            }
        }
    }
    let mut groups: BTreeMap<usize, (Vec<usize>, Vec<usize>)> = BTreeMap::new();
    for x in 0..parent.len() {
        let r = root(&mut parent, x);
        if x < meshes {
            if skinned.contains(&x) {
                groups.entry(r).or_default().0.push(x);
            }
        } else if let Some(g) = groups.get_mut(&r) {
            // (meshes come first: every group with a mesh exists by now)
            g.1.push(x - meshes);
        }
    }
    groups.into_values().collect()
}

/// The byte ranges (view, range) of the inverse bind matrices of `skins`, once each, when
/// every skin has them as f32 MAT4 in a view of no other accessor, named by no one else.
fn inverse_bind_matrices(
    json: &Value,
    views: &[Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    skins: &[usize],
) -> Option<Vec<(usize, std::ops::Range<usize>)>> {
    let mut named: BTreeMap<usize, usize> = BTreeMap::new();
    for &s in skins {
        *named
            .entry(index(json["skins"][s].get("inverseBindMatrices"))?)
            .or_default() += 1;
    }
    let by_view = super::accessors_by_view(json);
    let mut out = Vec::new();
    for (&a, &count) in &named {
        let acc = &json["accessors"][a];
        let v = index(acc.get("bufferView"))?;
        let stride = json["bufferViews"][v]
            .get("byteStride")
            .and_then(Value::as_u64);
        let start = acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
        let len = (acc["count"].as_u64()? as usize).checked_mul(64)?;
        let only_these = by_view[v].iter().all(|b| named.contains_key(b));
        if acc["componentType"].as_u64() != Some(5126)
            || acc["type"].as_str() != Some("MAT4")
            || acc.get("sparse").is_some()
            || stride.is_some_and(|s| s != 64)
            || raw.get(v) != Some(&None)
            || uses[a].len() != count
            || !only_these
            || views[v].len() < start.checked_add(len)?
        {
            return None;
        }
        out.push((v, start..start + len));
    }
    // accessors that alias the same bytes are folded once; partial overlaps are refused
    out.sort_by_key(|(v, r)| (*v, r.start, r.end));
    out.dedup();
    let overlap = out
        .windows(2)
        .any(|w| w[0].0 == w[1].0 && w[1].1.start < w[0].1.end);
    (!overlap).then_some(out)
}

/// Column-major f32 4×4 matrices M ← M · T(lo) · S(step), so that integer positions on the
/// grid skin as the floats did.
fn fold_into_matrices(bytes: &mut [u8], grid: &Grid) {
    for m in bytes.chunks_exact_mut(64) {
        let e: Vec<f64> = m
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
            .collect();
        let mut r = e.clone();
        for row in 0..4 {
            for col in 0..3 {
                r[col * 4 + row] = e[col * 4 + row] * grid.step;
            }
            r[12 + row] = (0..3)
                .map(|k| e[k * 4 + row] * grid.lo[k] as f64)
                .sum::<f64>()
                + e[12 + row];
        }
        for (c, x) in m.chunks_exact_mut(4).zip(r) {
            c.copy_from_slice(&(x as f32).to_le_bytes());
        }
    }
}

/// Accessor `a` rewritten as `ctype` (UNSIGNED_SHORT or SHORT) VEC3 integers `q`, padded to
/// 8 bytes an element, or as BYTE padded to 4 where SHORT values all fit one; min / max
/// restated. `value(q, axis)` is what an integer stands for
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
    // displacements that all fit a byte are stored as BYTE (4 bytes an element, padded)
    let ctype = if ctype == 5122 && q.iter().flatten().all(|c| c.abs() <= 127) {
        5120
    } else {
        ctype
    };
    let width = if ctype == 5120 { 1 } else { 2 };
    let mut bytes = Vec::with_capacity(q.len() * 4 * width);
    let mut max_error = 0f64;
    for (p, x) in q.iter().zip(source) {
        for k in 0..3 {
            let c = p[k].clamp(if ctype == 5123 { 0 } else { -32767 }, 65535);
            bytes.extend_from_slice(&(c as u16).to_le_bytes()[..width]);
            max_error = max_error.max((value(c as f64 * step, k) - x[k] as f64).abs());
        }
        bytes.extend(std::iter::repeat_n(0, width));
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
    json["bufferViews"][v]["byteStride"] = json!(4 * width);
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
