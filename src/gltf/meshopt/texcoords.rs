//! Texture coordinates on an integer grid, as gltfpack writes them (its `-vt 12`): each UV an
//! UNSIGNED_SHORT normalized to one grid over the document's UV box, placed by a
//! `KHR_texture_transform` (offset: the box's corner, scale: the grid step × 65535) that
//! every texture of the materials concerned composes with its own transform. 16-bit normalized
//! UVs keep 4 bits below the grid that the vertex codec pays for; integers up to 4095 code
//! about 40 % smaller.
//!
//! The grid has the bits that keep a UV within 1/8 texel of the largest image (at least 12,
//! gltfpack's default, at most 16). It applies when every primitive of a textured material
//! has its TEXCOORD accessors to itself (f32 VEC2, alone in a tightly packed view, used by
//! such primitives only) and every image's size reads from its bytes; primitives of other
//! materials keep their UVs (then 16-bit normalized where they lie in [0, 1]).

use super::quantize::Quantized;
use super::{arr, index, Use};
use serde_json::{json, Value};
use std::collections::BTreeSet;

/// The extension that places the integer UVs.
pub(super) const TRANSFORM: &str = "KHR_texture_transform";

/// Put the qualifying TEXCOORD accessors on the grid (see the module docs) and compose every
/// texture of their materials with its transform; `views[v]` and the JSON change together.
pub(super) fn integer_texcoords(
    json: &mut Value,
    views: &mut [Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
) -> Vec<Quantized> {
    // a texture transform an animation could drive is left alone
    let used = arr(json, "extensionsUsed");
    if used
        .iter()
        .any(|e| e.as_str() == Some("KHR_animation_pointer"))
    {
        return Vec::new();
    }
    let textured: BTreeSet<usize> = arr(json, "materials")
        .iter()
        .enumerate()
        .filter(|(_, m)| has_texture(m))
        .map(|(i, _)| i)
        .collect();
    if textured.is_empty() {
        return Vec::new();
    }
    // the TEXCOORD accessors of textured primitives, and those of every other primitive
    let (mut mine, mut others) = (BTreeSet::new(), BTreeSet::new());
    for mesh in arr(json, "meshes") {
        for p in arr(mesh, "primitives") {
            let set = match index(p.get("material")) {
                Some(m) if textured.contains(&m) => &mut mine,
                _ => &mut others,
            };
            let attrs = p.get("attributes").and_then(Value::as_object);
            for (name, a) in attrs.into_iter().flatten() {
                if let (true, Some(a)) = (name.starts_with("TEXCOORD_"), index(Some(a))) {
                    set.insert(a);
                }
            }
        }
    }
    let per_view = super::accessors_per_view(json, views.len());
    let eligible = |a: usize| {
        let acc = &json["accessors"][a];
        let v = index(acc.get("bufferView"));
        let stride = v.and_then(|v| json["bufferViews"][v].get("byteStride")?.as_u64());
        !others.contains(&a)
            && acc["componentType"].as_u64() == Some(5126)
            && acc["type"].as_str() == Some("VEC2")
            && acc.get("sparse").is_none()
            && acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) == 0
            && stride.is_none_or(|s| s == 8)
            && uses[a].iter().all(|u| *u == Use::TexCoord)
            && v.is_some_and(|v| per_view.get(v) == Some(&1) && raw.get(v) == Some(&None))
    };
    if mine.is_empty() || !mine.iter().all(|&a| eligible(a)) {
        return Vec::new();
    }
    let Some(texels) = largest_image(json, views) else {
        return Vec::new();
    };
    let mut values = Vec::new();
    for &a in &mine {
        let v = index(json["accessors"][a].get("bufferView")).unwrap_or(0);
        let n = json["accessors"][a]["count"].as_u64().unwrap_or(0) as usize;
        let Some(bytes) = views[v].get(..n * 8) else {
            return Vec::new();
        };
        let uv: Vec<[f32; 2]> = bytes
            .chunks_exact(8)
            .map(|c| {
                std::array::from_fn(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()))
            })
            .collect();
        if uv.iter().flatten().any(|x| !x.is_finite()) {
            return Vec::new();
        }
        values.push((a, v, uv));
    }
    let all = values.iter().flat_map(|(_, _, uv)| uv.iter());
    let (lo, hi) = all.fold(([f64::MAX; 2], [f64::MIN; 2]), |(lo, hi), p| {
        (
            std::array::from_fn(|k| lo[k].min(p[k] as f64)),
            std::array::from_fn(|k| hi[k].max(p[k] as f64)),
        )
    });
    let range: [f64; 2] = std::array::from_fn(|k| (hi[k] - lo[k]).max(f64::MIN_POSITIVE));
    // within 1/8 texel: (2^bits − 1) ≥ 4 · range · texels
    let need = 4.0 * range[0].max(range[1]) * texels as f64 + 1.0;
    let bits = (need.log2().ceil() as u32).clamp(12, 16);
    let top = ((1u32 << bits) - 1) as f64;
    let step: [f64; 2] = std::array::from_fn(|k| range[k] / top);
    let mut out = Vec::new();
    for (a, v, uv) in values {
        let before = views[v].len();
        let mut bytes = Vec::with_capacity(uv.len() * 4);
        let mut max_error = 0f64;
        for p in &uv {
            for k in 0..2 {
                let q = ((p[k] as f64 - lo[k]) / step[k]).round().clamp(0.0, top);
                max_error = max_error.max((lo[k] + q * step[k] - p[k] as f64).abs());
                bytes.extend_from_slice(&(q as u16).to_le_bytes());
            }
        }
        views[v] = bytes;
        let acc = &mut json["accessors"][a];
        acc["componentType"] = json!(5123);
        acc["normalized"] = json!(true);
        if let Some(o) = acc.as_object_mut() {
            o.remove("min");
            o.remove("max");
        }
        let view = &mut json["bufferViews"][v];
        view["byteLength"] = json!(views[v].len());
        if view.get("byteStride").is_some() {
            view["byteStride"] = json!(4);
        }
        out.push(Quantized {
            accessor: a,
            what: "integer TEXCOORD",
            bits,
            bytes_before: before,
            bytes_after: views[v].len(),
            max_error,
        });
    }
    // a stored q reads as q / 65535: uv = lo + (q / 65535) · (65535 · step)
    let scale: [f64; 2] = std::array::from_fn(|k| step[k] * 65535.0);
    for m in &textured {
        for info in texture_infos_mut(&mut json["materials"][*m]) {
            compose(info, lo, scale);
        }
    }
    out
}

/// The largest side, in pixels, of the document's images; `None` when one has no readable
/// size in its bytes (an external or unknown image).
fn largest_image(json: &Value, views: &[Vec<u8>]) -> Option<usize> {
    let mut largest = 1usize;
    for image in arr(json, "images") {
        let bytes = index(image.get("bufferView")).and_then(|v| views.get(v))?;
        let size = imagesize::blob_size(bytes).ok()?;
        largest = largest.max(size.width).max(size.height);
    }
    Some(largest)
}

/// Whether a material (or one of its extensions) references a texture.
fn has_texture(v: &Value) -> bool {
    v.as_object().is_some_and(|o| {
        o.iter().any(|(key, child)| {
            (key.ends_with("Texture") && child.get("index").is_some())
                || (child.is_object() && has_texture(child))
        })
    })
}

/// The texture references of a material: every object under a key ending in `Texture` with
/// an `index`, the core ones and those of its extensions.
fn texture_infos_mut(material: &mut Value) -> Vec<&mut Value> {
    let mut out = Vec::new();
    let mut stack = vec![material];
    while let Some(v) = stack.pop() {
        for (key, child) in v.as_object_mut().into_iter().flatten() {
            if key.ends_with("Texture") && child.get("index").is_some() {
                out.push(child);
            } else if child.is_object() {
                stack.push(child);
            }
        }
    }
    out
}

/// A texture reference's transform T(o) · R(r) · S(s) composed with the grid's T(lo) · S(g):
/// offset o + R (s ∘ lo), scale s ∘ g, the same rotation (R = [cos r, sin r; −sin r, cos r]).
fn compose(info: &mut Value, lo: [f64; 2], g: [f64; 2]) {
    let ext = &mut info["extensions"][TRANSFORM];
    let pair = |v: &Value, d: [f64; 2]| -> [f64; 2] {
        match v
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_f64).collect::<Vec<_>>())
        {
            Some(x) if x.len() == 2 => [x[0], x[1]],
            _ => d,
        }
    };
    let o = pair(&ext["offset"], [0.0, 0.0]);
    let s = pair(&ext["scale"], [1.0, 1.0]);
    let r = ext["rotation"].as_f64().unwrap_or(0.0);
    let (x, y) = (s[0] * lo[0], s[1] * lo[1]);
    let (c, si) = (r.cos(), r.sin());
    ext["offset"] = json!([o[0] + c * x + si * y, o[1] - si * x + c * y]);
    ext["scale"] = json!([s[0] * g[0], s[1] * g[1]]);
}
