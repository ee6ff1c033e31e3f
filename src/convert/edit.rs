//! Edits of a glTF document's JSON: which extensions allow pruning, and appending views and
//! accessors (the places an index lives, and removing entries: [`crate::gltf::refs`]).

use crate::container::document::{
    vec3_bytes, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, UNSIGNED_INT, UNSIGNED_SHORT,
};
use serde_json::{json, Value};

/// Extensions known not to name accessors or bufferViews (or, EXT_mesh_gpu_instancing, whose
/// references are renumbered here): with only these, unused accessors / bufferViews are pruned.
pub(super) fn prune_safe(ext: &str) -> bool {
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

pub(super) fn mime_of(uri: &str, bytes: &[u8]) -> Option<&'static str> {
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

pub(super) fn push_view(
    bin: &mut Vec<u8>,
    views: &mut Vec<Value>,
    bytes: &[u8],
    align_mod: usize,
) -> usize {
    while bin.len() % 4 != align_mod % 4 {
        bin.push(0);
    }
    let off = bin.len();
    bin.extend_from_slice(bytes);
    views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": bytes.len()}));
    views.len() - 1
}

pub(super) fn f64s(v: &[f32]) -> Value {
    Value::Array(v.iter().map(|&x| json!(x as f64)).collect())
}

pub(super) fn push_accessor(json: &mut Value, acc: Value) -> usize {
    let arr = json["accessors"].as_array_mut().expect("accessors array");
    arr.push(acc);
    arr.len() - 1
}

pub(super) fn push_vec3(
    json: &mut Value,
    bin: &mut Vec<u8>,
    data: &[[f32; 3]],
    min_max: bool,
) -> usize {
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

/// A vertex attribute's bytes as a new accessor (`acc` without its bufferView), `stride` when
/// its elements are padded.
pub(super) fn push_attribute(
    json: &mut Value,
    bin: &mut Vec<u8>,
    mut acc: Value,
    bytes: &[u8],
    stride: Option<usize>,
) -> usize {
    let views = json["bufferViews"]
        .as_array_mut()
        .expect("bufferViews array");
    let v = push_view(bin, views, bytes, 0);
    views[v]["target"] = json!(ARRAY_BUFFER);
    if let Some(s) = stride {
        views[v]["byteStride"] = json!(s);
    }
    acc["bufferView"] = json!(v);
    push_accessor(json, acc)
}

pub(super) fn push_map(json: &mut Value, bin: &mut Vec<u8>, map: &[u32], codec: usize) -> usize {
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

/// A triangle list as a new indices accessor (16 bits when `vertices` ≤ 65536).
pub(super) fn push_indices(
    json: &mut Value,
    bin: &mut Vec<u8>,
    triangles: &[[u32; 3]],
    vertices: usize,
) -> usize {
    let small = vertices <= 65536;
    let mut bytes = Vec::with_capacity(triangles.len() * 12);
    for &i in triangles.iter().flatten() {
        match small {
            true => bytes.extend_from_slice(&(i as u16).to_le_bytes()),
            false => bytes.extend_from_slice(&i.to_le_bytes()),
        }
    }
    let views = json["bufferViews"]
        .as_array_mut()
        .expect("bufferViews array");
    let v = push_view(bin, views, &bytes, 0);
    views[v]["target"] = json!(ELEMENT_ARRAY_BUFFER);
    let ct = if small { UNSIGNED_SHORT } else { UNSIGNED_INT };
    let (lo, hi) = triangles
        .iter()
        .flatten()
        .fold((u32::MAX, 0), |(lo, hi), &i| (lo.min(i), hi.max(i)));
    push_accessor(
        json,
        json!({"bufferView": v, "componentType": ct, "count": triangles.len() * 3,
            "type": "SCALAR", "min": [lo], "max": [hi]}),
    )
}

pub(super) fn strip_skin_and_targets(prim: &mut Value) {
    if let Some(a) = prim.get_mut("attributes").and_then(Value::as_object_mut) {
        a.retain(|k, _| !(k.starts_with("JOINTS_") || k.starts_with("WEIGHTS_")));
    }
    if let Some(p) = prim.as_object_mut() {
        p.remove("targets");
    }
}
