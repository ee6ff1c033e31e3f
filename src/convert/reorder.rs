//! Vertex and triangle order of the baked primitives, chosen for compression: triangles in the
//! order meshoptimizer's vertex-cache optimizer gives, vertices in the order of their first
//! use by those triangles, codec vertices in the order of their first glTF vertex. Neighbours
//! in the buffers are then neighbours on the surface, which is what the meshopt vertex codec
//! (byte deltas between consecutive vertices) and its triangle codec (new vertices coded as
//! "the next one") are built for: on the three.js flipbooks the baked primitive's indices,
//! colours, UVs and positions code 20 % smaller. The order is part of the [`Plan`], so the
//! streams are encoded on it and `verify`, which re-plans the source, compares in it.
//!
//! [`Plan`]: super::Plan

use super::plan::{PlannedStream, PrimitiveWeld};
use crate::bake::read::{AccessorData, Document};
use crate::bake::{BakeError, Instance};
use crate::gltf::meshopt::first_use_order;
use std::collections::BTreeMap;

/// For each weld (index into [`super::Plan::welds`]) whose vertices were reordered:
/// `order[new] = old`, the source glTF vertex each output vertex is.
pub type VertexOrders = BTreeMap<usize, Vec<u32>>;

/// Reorder the triangle lists (mode TRIANGLES) of `welds` and their vertices (see the module
/// docs), and the bases of `instances` and the frames of `streams` with them.
pub fn order_for_compression(
    doc: &Document,
    welds: &mut [PrimitiveWeld],
    instances: &mut [(Instance, Vec<[f32; 3]>)],
    streams: &mut [PlannedStream],
) -> VertexOrders {
    let mut orders = VertexOrders::new();
    for (w, ((m, p), weld, tris)) in welds.iter_mut().enumerate() {
        let mode = doc.json["meshes"][*m]["primitives"][*p]["mode"].as_u64();
        if mode.unwrap_or(4) != 4 || tris.is_empty() {
            continue;
        }
        let n = weld.map.len();
        let flat: Vec<u32> = tris.iter().flatten().copied().collect();
        let cached = meshopt::optimize_vertex_cache(&flat, n);
        let (remap, order) = first_use_order(&cached, n);
        let reordered: Vec<[u32; 3]> = cached
            .chunks_exact(3)
            .map(|t| {
                [
                    remap[t[0] as usize],
                    remap[t[1] as usize],
                    remap[t[2] as usize],
                ]
            })
            .collect();
        // a mesh laid out in rows (a generated grid) can code smaller as it is
        let identity: Vec<u32> = (0..n as u32).collect();
        if reordered == *tris {
            continue;
        }
        let [new, kept] = coded_sizes(doc, (*m, *p), [(&reordered, &order), (tris, &identity)]);
        if new >= kept {
            continue;
        }
        *tris = reordered;
        // codec vertices renumbered by their first glTF vertex, so the vertex map rises
        let mut codec = vec![u32::MAX; weld.codec_count()];
        let mut next = 0u32;
        let map: Vec<u32> = order
            .iter()
            .map(|&old| {
                let c = &mut codec[weld.map[old as usize] as usize];
                if *c == u32::MAX {
                    *c = next;
                    next += 1;
                }
                *c
            })
            .collect();
        let mut representative = vec![0u32; weld.codec_count()];
        for (v, &c) in map.iter().enumerate().rev() {
            representative[c as usize] = v as u32;
        }
        weld.map = map;
        weld.representative = representative;
        let permute = |f: &mut Vec<[f32; 3]>| *f = order.iter().map(|&o| f[o as usize]).collect();
        for (inst, base) in instances.iter_mut() {
            if (inst.1, inst.2) == (*m, *p) {
                permute(base);
            }
        }
        for s in streams.iter_mut().filter(|s| s.weld == w) {
            s.frames.iter_mut().for_each(permute);
        }
        orders.insert(w, order);
    }
    orders
}

/// Bytes the meshopt codecs give primitive `(mesh, primitive)`'s triangles and the attributes
/// the output keeps (not skin nor tangents) in each of two layouts (triangles, `order[new] =
/// old`): the source's values, not yet quantized, which is close enough to choose a layout by.
/// Unreadable data counts as nothing (the conversion reports it where it reads it).
fn coded_sizes(
    doc: &Document,
    (m, p): (usize, usize),
    layouts: [(&[[u32; 3]], &[u32]); 2],
) -> [usize; 2] {
    use crate::gltf::meshopt::{encode_triangles, encode_vertices};
    let mut sizes = layouts.map(|(tris, order)| {
        let flat: Vec<u32> = tris.iter().flatten().copied().collect();
        encode_triangles(&flat, order.len()).map_or(0, |b| b.len())
    });
    let attributes = doc.json["meshes"][m]["primitives"][p]["attributes"].as_object();
    for (name, a) in attributes.into_iter().flatten() {
        let skin_or_tangent = ["JOINTS_", "WEIGHTS_", "TANGENT"];
        let Some(a) = a
            .as_u64()
            .filter(|_| !skin_or_tangent.iter().any(|k| name.starts_with(k)))
        else {
            continue;
        };
        let Ok(data) = doc.accessor(a as usize) else {
            continue;
        };
        if data.count != layouts[0].1.len() {
            continue;
        }
        let src = &doc.json["accessors"][a as usize];
        for (size, (_, order)) in sizes.iter_mut().zip(layouts) {
            if let Some((_, bytes, stride)) = permute(src, &data, order) {
                let stride = stride.unwrap_or(bytes.len() / order.len().max(1));
                *size += encode_vertices(&bytes, stride).map_or(0, |b| b.len());
            }
        }
    }
    sizes
}

/// Accessor `index` of `doc` with its elements in `order` (`order[new] = old`): the same
/// component type, normalization, type, min and max, dense and tightly packed (each element
/// padded to 4 bytes, as vertex attributes must be). Returns (accessor JSON without its
/// `bufferView`, bytes, byteStride if padded).
pub fn permuted_accessor(
    doc: &Document,
    index: usize,
    order: &[u32],
) -> Result<(serde_json::Value, Vec<u8>, Option<usize>), BakeError> {
    let data = doc.accessor(index)?;
    if data.count != order.len() {
        return Err(BakeError(format!(
            "accessor {index}: {} elements, the primitive has {} vertices",
            data.count,
            order.len()
        )));
    }
    permute(&doc.json["accessors"][index], &data, order)
        .ok_or_else(|| BakeError(format!("accessor {index}: not a vertex attribute's type")))
}

/// [`permuted_accessor`] of read data: `src` its JSON, `data` its elements (as many as
/// `order`). None for a type vertex attributes do not have.
fn permute(
    src: &serde_json::Value,
    data: &AccessorData,
    order: &[u32],
) -> Option<(serde_json::Value, Vec<u8>, Option<usize>)> {
    let ctype = src["componentType"].as_u64().unwrap_or(5126);
    let normalized = src["normalized"].as_bool().unwrap_or(false);
    let element = crate::gltf::meshopt::element_size(src)?;
    let stride = element.next_multiple_of(4);
    let mut bytes = Vec::with_capacity(stride * order.len());
    for &o in order {
        for &x in data.element(o as usize) {
            push_component(&mut bytes, x, ctype, normalized);
        }
        bytes.resize(bytes.len() + stride - element, 0);
    }
    let mut acc = serde_json::json!({
        "componentType": ctype,
        "count": order.len(),
        "type": src["type"].clone(),
    });
    for key in ["normalized", "min", "max", "name"] {
        if let Some(v) = src.get(key) {
            acc[key] = v.clone();
        }
    }
    Some((acc, bytes, (stride != element).then_some(stride)))
}

/// One component in its glTF form: the inverse of the reader's mapping (integers and
/// normalized integers exactly; a normalized -128 / -32768 comes back as -127 / -32767, which
/// glTF defines as the same -1.0).
fn push_component(out: &mut Vec<u8>, x: f64, ctype: u64, normalized: bool) {
    let scale = |max: f64| if normalized { (x * max).round() } else { x };
    match ctype {
        5120 => out.push(scale(127.0) as i8 as u8),
        5121 => out.push(scale(255.0) as u8),
        5122 => out.extend_from_slice(&(scale(32767.0) as i16).to_le_bytes()),
        5123 => out.extend_from_slice(&(scale(65535.0) as u16).to_le_bytes()),
        5125 => out.extend_from_slice(&(x as u32).to_le_bytes()),
        _ => out.extend_from_slice(&(x as f32).to_le_bytes()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_use_keeps_unused_vertices_after_the_used_ones() {
        let (remap, order) = first_use_order(&[2, 0, 2, 3], 5);
        assert_eq!(order, vec![2, 0, 3, 1, 4]);
        assert_eq!(remap, vec![1, 3, 0, 2, 4]);
    }

    #[test]
    fn components_round_trip_through_the_readers_mapping() {
        let mut b = Vec::new();
        push_component(&mut b, 200.0 / 255.0, 5121, true);
        push_component(&mut b, 40000.0 / 65535.0, 5123, true);
        push_component(&mut b, -1.0, 5120, true);
        push_component(&mut b, 7.0, 5125, false);
        push_component(&mut b, 0.1f32 as f64, 5126, false);
        assert_eq!(b[0], 200);
        assert_eq!(u16::from_le_bytes([b[1], b[2]]), 40000);
        assert_eq!(b[3] as i8, -127);
        assert_eq!(u32::from_le_bytes(b[4..8].try_into().unwrap()), 7);
        assert_eq!(f32::from_le_bytes(b[8..12].try_into().unwrap()), 0.1);
    }
}
