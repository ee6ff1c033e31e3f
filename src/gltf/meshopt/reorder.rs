//! Vertex and triangle order of the primitives the file keeps as they are (meshes no stream
//! animates, and every primitive of an asset written in its source form), chosen for
//! compression as gltfpack does: triangles in meshoptimizer's vertex-cache order, vertices in
//! the order of their first use. What a viewer shows is unchanged: every attribute and morph
//! target is permuted alike and the indices renumbered. A primitive is reordered only where
//! the codecs code it smaller, and only when its data is its own: indices and every attribute
//! and target accessor used by it alone, dense, each alone in a tightly packed view.
//!
//! The baked primitives' order is the converter's ([`crate::convert`]'s reorder, in the plan,
//! since the streams are coded on it); this module leaves them alone.

use super::codec::{encode_triangles, encode_vertices};
use super::merge::Filtered;
use super::{arr, element_size, index, Use};
use serde_json::Value;
use std::collections::{BTreeSet, HashMap};

/// Vertices in the order of their first use by `indices`, unused ones after them in their own
/// order: (`remap[old] = new`, `order[new] = old`). By hand: `meshopt`'s
/// `optimize_vertex_fetch_remap` truncates its remap at the used vertices, and every vertex is
/// kept.
pub fn first_use_order(indices: &[u32], n: usize) -> (Vec<u32>, Vec<u32>) {
    let mut remap = vec![u32::MAX; n];
    let mut order = Vec::with_capacity(n);
    for v in indices.iter().map(|&i| i as usize).chain(0..n) {
        if remap[v] == u32::MAX {
            remap[v] = order.len() as u32;
            order.push(v as u32);
        }
    }
    (remap, order)
}

/// Reorder every primitive that qualifies (see the module docs); `views[v]` are rewritten in
/// place, with the filter input `filtered` holds for a view. Run once on the source's values
/// and once more after quantization, where vertices that differed only below the grids'
/// steps (normals of one flat face, say) have become copies to merge. Returns how many
/// primitives were reordered.
pub(super) fn reorder_kept_primitives(
    json: &mut Value,
    views: &mut [Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    filtered: &mut Filtered,
) -> usize {
    let per_view = super::accessors_per_view(json, views.len());
    let animated = super::streamed_primitives(json);
    let mut candidates = Vec::new();
    for (m, mesh) in arr(json, "meshes").iter().enumerate() {
        for (p, prim) in arr(mesh, "primitives").iter().enumerate() {
            if animated.contains(&(m, p)) || index(prim.get("mode")).unwrap_or(4) != 4 {
                continue;
            }
            let Some(idx) = index(prim.get("indices")) else {
                continue;
            };
            let named: Vec<usize> = super::vertex_accessors(prim).collect();
            // used by this primitive alone (an accessor it names twice, a copy, counts twice)
            let own = |a: usize| {
                let acc = &json["accessors"][a];
                let v = index(acc.get("bufferView"));
                let here = named.iter().filter(|&&x| x == a).count().max(1);
                uses.get(a).map(Vec::len) == Some(here)
                    && acc.get("sparse").is_none()
                    && acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) == 0
                    && v.is_some_and(|v| per_view.get(v) == Some(&1) && raw.get(v) == Some(&None))
            };
            let vertex_accessors: Vec<usize> = named
                .iter()
                .copied()
                .collect::<BTreeSet<_>>()
                .into_iter()
                .collect();
            if vertex_accessors.is_empty()
                || named.contains(&idx)
                || !own(idx)
                || !vertex_accessors.iter().all(|&a| own(a))
            {
                continue;
            }
            candidates.push((idx, vertex_accessors));
        }
    }
    let mut done = 0;
    for (idx, vertex) in candidates {
        if let Some((max, count)) = reorder(json, views, filtered, idx, &vertex) {
            // the renumbered indices' range: unused vertices went last
            let acc = &mut json["accessors"][idx];
            if acc.get("max").is_some() {
                acc["max"] = serde_json::json!([max]);
                acc["min"] = serde_json::json!([0]);
            }
            // copies merged: the same values (min / max hold), fewer of them
            for &a in &vertex {
                json["accessors"][a]["count"] = serde_json::json!(count);
            }
            done += 1;
        }
    }
    done
}

/// Vertices whose every attribute and target is byte for byte another's, merged into the first
/// of them: (`first[old]` = the index among the distinct vertices, the distinct vertices). By
/// hand: `meshopt`'s `generate_vertex_remap_multi` also drops unused vertices, which are kept.
fn merge_copies(vertex_bytes: impl Fn(usize) -> Vec<u8>, n: usize) -> (Vec<u32>, Vec<u32>) {
    let mut seen: HashMap<Vec<u8>, u32> = HashMap::with_capacity(n);
    let mut first = Vec::with_capacity(n);
    let mut distinct = Vec::new();
    for v in 0..n {
        let id = *seen.entry(vertex_bytes(v)).or_insert_with(|| {
            distinct.push(v as u32);
            distinct.len() as u32 - 1
        });
        first.push(id);
    }
    (first, distinct)
}

/// Reorder one primitive: `idx` its index accessor, `vertex` its attribute and target
/// accessors (with the filter inputs `filtered` holds for their views); vertices that repeat
/// another are merged. Returns the largest new index and the new vertex count, or `None` when
/// it does not qualify or would not code smaller.
fn reorder(
    json: &Value,
    views: &mut [Vec<u8>],
    filtered: &mut Filtered,
    idx: usize,
    vertex: &[usize],
) -> Option<(u32, usize)> {
    let accs = arr(json, "accessors");
    let n = accs[vertex[0]]["count"].as_u64()? as usize;
    // (view, bytes a vertex): every vertex accessor dense, n elements at its view's stride
    let mut layout = Vec::with_capacity(vertex.len());
    for &a in vertex {
        let acc = &accs[a];
        let v = index(acc.get("bufferView"))?;
        let size = element_size(acc)?;
        let stride = json["bufferViews"][v]
            .get("byteStride")
            .and_then(Value::as_u64)
            .map_or(size, |s| s as usize);
        let coded_whole = filtered
            .get(&v)
            .is_none_or(|c| c.input.len() == n * c.stride);
        if acc["count"].as_u64()? as usize != n
            || stride < size
            || views.get(v)?.len() != n.checked_mul(stride)?
            || !coded_whole
        {
            return None;
        }
        layout.push((v, stride));
    }
    let iv = index(accs[idx].get("bufferView"))?;
    let count = accs[idx]["count"].as_u64()? as usize;
    let width = match accs[idx]["componentType"].as_u64()? {
        5121 => 1,
        5123 => 2,
        5125 => 4,
        _ => return None,
    };
    let bytes = views.get(iv)?.get(..count.checked_mul(width)?)?;
    let indices: Vec<u32> = bytes
        .chunks_exact(width)
        .map(|c| c.iter().rev().fold(0u32, |x, &b| (x << 8) | b as u32))
        .collect();
    if !count.is_multiple_of(3) || count == 0 || indices.iter().any(|&i| i as usize >= n) {
        return None;
    }
    let (first, distinct) = merge_copies(
        |v| {
            layout
                .iter()
                .flat_map(|&(view, size)| &views[view][v * size..(v + 1) * size])
                .copied()
                .collect()
        },
        n,
    );
    let merged: Vec<u32> = indices.iter().map(|&i| first[i as usize]).collect();
    let m = distinct.len();
    let cached = meshopt::optimize_vertex_cache(&merged, m);
    let (remap, order) = first_use_order(&cached, m);
    let new_indices: Vec<u32> = cached.iter().map(|&i| remap[i as usize]).collect();
    if new_indices == indices && m == n {
        return None;
    }
    // new vertex j is source vertex distinct[order[j]]
    let order: Vec<u32> = order.iter().map(|&o| distinct[o as usize]).collect();
    // every attribute coded 4-byte aligned as the pass codes it: close enough to choose by
    let permuted: Vec<Vec<u8>> = layout
        .iter()
        .map(|&(v, size)| {
            let src = &views[v];
            order
                .iter()
                .flat_map(|&o| &src[o as usize * size..(o as usize + 1) * size])
                .copied()
                .collect()
        })
        .collect();
    let coded = |n: usize, idx: &[u32], data: &mut dyn Iterator<Item = (&[u8], usize)>| {
        let mut total = encode_triangles(idx, n).map_or(usize::MAX / 4, |b| b.len());
        for (bytes, size) in data {
            if size % 4 == 0 {
                total += encode_vertices(bytes, size).map_or(bytes.len(), |b| b.len());
            } else {
                total += bytes.len();
            }
        }
        total
    };
    let before = coded(
        n,
        &indices,
        &mut layout
            .iter()
            .map(|&(v, size)| (&views[v][..n * size], size)),
    );
    let after = coded(
        m,
        &new_indices,
        &mut permuted
            .iter()
            .zip(&layout)
            .map(|(b, &(_, size))| (&b[..], size)),
    );
    if after >= before {
        return None;
    }
    for (bytes, &(v, _)) in permuted.into_iter().zip(&layout) {
        views[v] = bytes;
        if let Some(c) = filtered.get_mut(&v) {
            let s = c.stride;
            c.input = order
                .iter()
                .flat_map(|&o| &c.input[o as usize * s..(o as usize + 1) * s])
                .copied()
                .collect();
        }
    }
    let out: Vec<u8> = new_indices
        .iter()
        .flat_map(|&i| i.to_le_bytes().into_iter().take(width))
        .collect();
    views[iv][..out.len()].copy_from_slice(&out);
    Some((new_indices.iter().copied().max()?, m))
}
