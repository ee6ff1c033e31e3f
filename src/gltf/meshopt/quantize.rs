//! Smaller integer forms core glTF 2.0 allows, applied before coding (no extension needed):
//!
//! - `TEXCOORD_n` (f32 VEC2, every value in [0, 1]) → normalized UNSIGNED_SHORT: error at most
//!   0.5 / 65535 = 7.6e-6 of the texture (0.008 texels of a 1024² texture).
//! - `COLOR_n` (f32 VEC3 / VEC4 in [0, 1]) → normalized UNSIGNED_BYTE, as gltfpack writes
//!   colours (its default `-vc 8`): at most 0.5 / 255, half a step of an 8-bit display; VEC3
//!   gets a byteStride of 4, as vertex attributes must start on 4-byte boundaries.
//! - morph weight keys (the f32 output of a LINEAR or STEP sampler only `weights` channels
//!   use, in [0, 1]) → normalized UNSIGNED_SHORT: at most 0.5 / 65535 of each target.
//! - `WEIGHTS_n` (f32 VEC4 in [0, 1]) → normalized UNSIGNED_BYTE, as gltfpack writes skin
//!   weights: each weight within half a step of 1 / 255, but the largest, which takes the
//!   rounding's remainder so that the four sum to 255 (normalized, as glTF requires) where
//!   the source's sum to 1 (within 3 steps).
//! - `JOINTS_n` (UNSIGNED_SHORT VEC4, every index below 256) → UNSIGNED_BYTE: exact.
//! - a stream's 16-bit `vertexMap` → UNSIGNED_INT where the vertex codec codes that smaller:
//!   exact.
//! - indices (UNSIGNED_INT below 65536, UNSIGNED_BYTE) → UNSIGNED_SHORT: exact.
//!
//! - `NORMAL` and morph targets' `NORMAL` (f32 VEC3 in [-1, 1]) → normalized BYTE with a
//!   fourth (zero) byte, as gltfpack writes normals (its default `-vn 8`): at most 0.5 / 127
//!   per component, under half a degree; needs `KHR_mesh_quantization`, which
//!   [`super::compress`] adds. A stream computes its own normals from the decoded frames, or
//!   (`normals: "morphTargets"`) deforms these with the targets kept for it.
//!
//! - rotation keys (the f32 VEC4 output of a LINEAR or STEP sampler only `rotation` channels
//!   use) → normalized SHORT through the extension's `QUATERNION` filter at 16 bits, a form
//!   core glTF allows for rotations: three components of the unit quaternion, the largest
//!   implied; the view holds the decoded keys, the codec codes the filter's input. A key may
//!   come back as -q, the same rotation, which glTF's slerp takes by the shorter arc.
//!
//! Positions stay f32 (the base POSITION of a baked primitive is the SAC decoder's input,
//! which it reads as f32; the exponential filter codes it). An accessor is changed only when
//! it is the one accessor of its view, not sparse, at byteOffset 0, tightly packed, and every
//! use of it is the one the form is for.

use super::merge::CodedAs;
use super::Use;
use serde_json::{json, Value};

/// One accessor stored in a smaller form.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantized {
    pub accessor: usize,
    /// `"POSITION"`, `"integer POSITION"`, `"TEXCOORD"`, `"integer TEXCOORD"`, `"COLOR"`, `"NORMAL"`, `"WEIGHTS"`, `"JOINTS"`, `"weights"`,
    /// `"rotation"`, `"indices"` or `"vertexMap"`.
    pub what: &'static str,
    /// Bits per component in the new form.
    pub bits: u32,
    /// Bytes of its data before and after.
    pub bytes_before: usize,
    pub bytes_after: usize,
    /// Largest absolute error of a component, in the attribute's units (0 for indices).
    pub max_error: f64,
}

const FLOAT: u64 = 5126;
const BYTE: u64 = 5120;
const SHORT: u64 = 5122;
const UNSIGNED_BYTE: u64 = 5121;
const UNSIGNED_SHORT: u64 = 5123;
const UNSIGNED_INT: u64 = 5125;

/// Quantize the accessors that qualify: `views[v]` and the accessor / view JSON in `json` are
/// rewritten together. `raw[v]` is `Some(false)` for views something other than an accessor
/// names (left alone), `Some(true)` for a stream's bytes (no accessor names them).
pub(super) fn quantize(
    json: &mut Value,
    views: &mut [Vec<u8>],
    uses: &[Vec<Use>],
    raw: &[Option<bool>],
    filtered: &mut super::merge::Filtered,
) -> Result<Vec<Quantized>, String> {
    let per_view = super::accessors_per_view(json, views.len());
    let mut done = Vec::new();
    for a in 0..uses.len() {
        let acc = &json["accessors"][a];
        let Some(v) = acc
            .get("bufferView")
            .and_then(Value::as_u64)
            .map(|v| v as usize)
        else {
            continue;
        };
        if v >= views.len()
            || per_view[v] != 1
            || raw[v] == Some(false)
            || acc.get("sparse").is_some()
            || acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) != 0
            || !tight(json, acc, v)
        {
            continue;
        }
        let u = &uses[a];
        let only = |want: Use| !u.is_empty() && u.iter().all(|x| *x == want);
        let indices = !u.is_empty()
            && u.iter()
                .all(|x| matches!(x, Use::Indices { .. } | Use::Raw))
            && u.iter().any(|x| matches!(x, Use::Indices { .. }));
        let q = if indices {
            narrow_indices(json, a, &mut views[v])
        } else if raw[v].is_some() {
            None
        } else if only(Use::VertexMap) {
            widen_vertex_map(json, a, v, &mut views[v])
        } else if only(Use::TexCoord) {
            unorm(json, a, v, &mut views[v], "TEXCOORD", &["VEC2"], 16)
        } else if only(Use::Weights) {
            weights8(json, a, v, &mut views[v])
        } else if only(Use::Joints) {
            joints8(json, a, v, &mut views[v])
        } else if let [Use::MorphWeights { targets }] = u[..] {
            morph_weights16(json, a, v, &mut views[v], targets).map(|(q, c)| {
                filtered.insert(v, c);
                q
            })
        } else if only(Use::Color) {
            unorm(json, a, v, &mut views[v], "COLOR", &["VEC3", "VEC4"], 8)
        } else if only(Use::Normal { target: false }) {
            octahedral8(json, a, v, &mut views[v]).map(|(q, c)| {
                filtered.insert(v, c);
                q
            })
        } else if !u.is_empty() && u.iter().all(|x| matches!(x, Use::Normal { .. })) {
            snorm8_normal(json, a, v, &mut views[v])
        } else if only(Use::Rotation) {
            quaternion16(json, a, v, &mut views[v]).map(|(q, input)| {
                let filter = Some("QUATERNION");
                filtered.insert(
                    v,
                    CodedAs {
                        input,
                        filter,
                        stride: 8,
                    },
                );
                q
            })
        } else {
            None
        };
        done.extend(q);
    }
    Ok(done)
}

/// Accessor `a`'s element count and its values, when it is FLOAT of type `ty` (`comps`
/// components) and `bytes` holds them all.
fn float_values(
    json: &Value,
    a: usize,
    bytes: &[u8],
    ty: &str,
    comps: usize,
) -> Option<(usize, Vec<f32>)> {
    let acc = &json["accessors"][a];
    if acc["componentType"].as_u64()? != FLOAT || acc["type"].as_str()? != ty {
        return None;
    }
    let count = acc["count"].as_u64()? as usize;
    Some((count, f32s(bytes, count.checked_mul(comps)?)?))
}

/// The first `n` little-endian f32 values of `bytes`, if it holds that many.
fn f32s(bytes: &[u8], n: usize) -> Option<Vec<f32>> {
    let b = bytes.get(..n.checked_mul(4)?)?;
    Some(
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
    )
}

/// True when view `v` has no byteStride or the element size of `acc` as its stride.
fn tight(json: &Value, acc: &Value, v: usize) -> bool {
    match json["bufferViews"][v]
        .get("byteStride")
        .and_then(Value::as_u64)
    {
        None => true,
        Some(s) => super::element_size(acc) == Some(s as usize),
    }
}

/// Accessor `a` as normalized `ctype` in view `v` of `len` bytes. min / max are optional for
/// these attributes and would have to be restated in the new form: they go.
fn retype(json: &mut Value, a: usize, v: usize, ctype: u64, len: usize) {
    let acc = &mut json["accessors"][a];
    acc["componentType"] = json!(ctype);
    acc["normalized"] = json!(true);
    if let Some(o) = acc.as_object_mut() {
        o.remove("min");
        o.remove("max");
    }
    json["bufferViews"][v]["byteLength"] = json!(len);
}

/// UNSIGNED_INT indices below 65536, or UNSIGNED_BYTE ones, as UNSIGNED_SHORT.
fn narrow_indices(json: &mut Value, a: usize, bytes: &mut Vec<u8>) -> Option<Quantized> {
    let acc = &json["accessors"][a];
    let count = acc["count"].as_u64()? as usize;
    let values: Vec<u32> = match acc["componentType"].as_u64()? {
        UNSIGNED_INT if bytes.len() >= count * 4 => bytes[..count * 4]
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect(),
        UNSIGNED_BYTE if bytes.len() >= count => bytes[..count].iter().map(|&b| b as u32).collect(),
        _ => return None,
    };
    if values.iter().any(|&i| i > u16::MAX as u32) {
        return None;
    }
    let before = bytes.len();
    *bytes = values
        .iter()
        .flat_map(|&i| (i as u16).to_le_bytes())
        .collect();
    let acc = &mut json["accessors"][a];
    acc["componentType"] = json!(UNSIGNED_SHORT);
    Some(Quantized {
        accessor: a,
        what: "indices",
        bits: 16,
        bytes_before: before,
        bytes_after: bytes.len(),
        max_error: 0.0,
    })
}

/// A stream's UNSIGNED_SHORT vertex map as UNSIGNED_INT (a form the extension allows) where
/// the vertex codec codes that smaller than the index codec codes the 16-bit map: a map in
/// first-use order mostly rises by one, which byte deltas code in a few bits (Horse: 889 →
/// 709 bytes). Exact.
fn widen_vertex_map(
    json: &mut Value,
    a: usize,
    v: usize,
    bytes: &mut Vec<u8>,
) -> Option<Quantized> {
    let acc = &json["accessors"][a];
    if acc["componentType"].as_u64()? != UNSIGNED_SHORT || acc["type"].as_str()? != "SCALAR" {
        return None;
    }
    let count = acc["count"].as_u64()? as usize;
    let values: Vec<u32> = bytes
        .get(..count.checked_mul(2)?)?
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]) as u32)
        .collect();
    let wide: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
    let vertices = values.iter().max().map_or(0, |&m| m as usize + 1);
    let narrow_size = super::codec::encode_sequence(&values, vertices).ok()?.len();
    let wide_size = super::codec::encode_vertices(&wide, 4).ok()?.len();
    if wide_size >= narrow_size {
        return None;
    }
    let before = bytes.len();
    *bytes = wide;
    json["accessors"][a]["componentType"] = json!(UNSIGNED_INT);
    json["bufferViews"][v]["byteLength"] = json!(bytes.len());
    Some(Quantized {
        accessor: a,
        what: "vertexMap",
        bits: 32,
        bytes_before: before,
        bytes_after: bytes.len(),
        max_error: 0.0,
    })
}

/// An f32 accessor of one of `types` with every value in [0, 1] as normalized UNSIGNED_SHORT
/// (`bits` 16) or UNSIGNED_BYTE (8), padded with zero components to the 4-byte element
/// alignment vertex attributes need.
fn unorm(
    json: &mut Value,
    a: usize,
    v: usize,
    bytes: &mut Vec<u8>,
    what: &'static str,
    types: &[&str],
    bits: u32,
) -> Option<Quantized> {
    let acc = &json["accessors"][a];
    let ty = acc["type"].as_str()?;
    if acc["componentType"].as_u64()? != FLOAT || !types.contains(&ty) {
        return None;
    }
    let comps = if ty == "VEC2" {
        2
    } else if ty == "VEC3" {
        3
    } else {
        4
    };
    let count = acc["count"].as_u64()? as usize;
    let values = f32s(bytes, count.checked_mul(comps)?)?;
    if !values.iter().all(|x| (0.0..=1.0).contains(x)) {
        return None;
    }
    let (size, ctype) = match bits {
        8 => (1, UNSIGNED_BYTE),
        _ => (2, UNSIGNED_SHORT),
    };
    let top = ((1u32 << (8 * size)) - 1) as f64;
    let padded = (comps * size).next_multiple_of(4) / size;
    let mut out = Vec::with_capacity(count * padded * size);
    let mut max_error = 0f64;
    for e in values.chunks_exact(comps) {
        for k in 0..padded {
            let q = e.get(k).map_or(0, |&x| (x as f64 * top).round() as u16);
            if let Some(&x) = e.get(k) {
                max_error = max_error.max((q as f64 / top - x as f64).abs());
            }
            out.extend_from_slice(&q.to_le_bytes()[..size]);
        }
    }
    let before = bytes.len();
    *bytes = out;
    retype(json, a, v, ctype, bytes.len());
    let view = &mut json["bufferViews"][v];
    match (padded != comps, view.get("byteStride").is_some()) {
        (true, _) | (false, true) => view["byteStride"] = json!(padded * size),
        (false, false) => {}
    }
    Some(Quantized {
        accessor: a,
        what,
        bits,
        bytes_before: before,
        bytes_after: bytes.len(),
        max_error,
    })
}

/// Morph weight keys (f32 SCALAR, `targets` a key) with every value in [0, 1] as normalized
/// UNSIGNED_SHORT, a form core glTF allows for `weights` outputs, tightly packed. They are
/// coded one key an element (a stride of whole keys that is a multiple of 4 bytes, the view
/// padded with zeros to whole elements), so the codec's deltas run along each target's curve.
fn morph_weights16(
    json: &mut Value,
    a: usize,
    v: usize,
    bytes: &mut Vec<u8>,
    targets: usize,
) -> Option<(Quantized, CodedAs)> {
    let (count, values) = float_values(json, a, bytes, "SCALAR", 1)?;
    if targets == 0 || !values.iter().all(|x| (0.0..=1.0).contains(x)) {
        return None;
    }
    // whole keys of 2-byte weights, a multiple of 4 bytes
    let stride = if targets.is_multiple_of(2) {
        2 * targets
    } else {
        4 * targets
    };
    if stride > super::codec::MAX_STRIDE {
        return None;
    }
    let mut out = Vec::with_capacity(count * 2);
    let mut max_error = 0f64;
    for &x in &values {
        let q = (x as f64 * 65535.0).round() as u16;
        max_error = max_error.max((q as f64 / 65535.0 - x as f64).abs());
        out.extend_from_slice(&q.to_le_bytes());
    }
    out.resize(out.len().next_multiple_of(stride), 0);
    let before = bytes.len();
    *bytes = out.clone();
    retype(json, a, v, UNSIGNED_SHORT, bytes.len());
    let q = Quantized {
        accessor: a,
        what: "weights",
        bits: 16,
        bytes_before: before,
        bytes_after: bytes.len(),
        max_error,
    };
    let coded = CodedAs {
        input: out,
        filter: None,
        stride,
    };
    Some((q, coded))
}

/// f32 VEC4 skin weights in [0, 1] as normalized UNSIGNED_BYTE whose four bytes sum to 255
/// where the source's sum to 1 within 1e-3, so the weights stay normalized as glTF requires:
/// each rounded, the rounding's remainder (at most 2 steps) given to the largest.
fn weights8(json: &mut Value, a: usize, v: usize, bytes: &mut Vec<u8>) -> Option<Quantized> {
    let (count, values) = float_values(json, a, bytes, "VEC4", 4)?;
    if !values.iter().all(|x| (0.0..=1.0).contains(x)) {
        return None;
    }
    let mut out = Vec::with_capacity(count * 4);
    let mut max_error = 0f64;
    for w in values.chunks_exact(4) {
        let mut q: [i32; 4] = std::array::from_fn(|k| (w[k] as f64 * 255.0).round() as i32);
        let sum: f64 = w.iter().map(|&x| x as f64).sum();
        if (sum - 1.0).abs() <= 1e-3 {
            let big = (0..4).max_by(|&i, &j| w[i].total_cmp(&w[j])).unwrap_or(0);
            q[big] = (q[big] + 255 - q.iter().sum::<i32>()).clamp(0, 255);
        }
        for k in 0..4 {
            max_error = max_error.max((q[k] as f64 / 255.0 - w[k] as f64).abs());
        }
        out.extend(q.iter().map(|&x| x as u8));
    }
    let before = bytes.len();
    *bytes = out;
    retype(json, a, v, UNSIGNED_BYTE, bytes.len());
    if json["bufferViews"][v].get("byteStride").is_some() {
        json["bufferViews"][v]["byteStride"] = json!(4);
    }
    Some(Quantized {
        accessor: a,
        what: "WEIGHTS",
        bits: 8,
        bytes_before: before,
        bytes_after: bytes.len(),
        max_error,
    })
}

/// UNSIGNED_SHORT VEC4 joint indices all below 256 as UNSIGNED_BYTE: exact.
fn joints8(json: &mut Value, a: usize, v: usize, bytes: &mut Vec<u8>) -> Option<Quantized> {
    let acc = &json["accessors"][a];
    let count = acc["count"].as_u64()? as usize;
    if acc["componentType"].as_u64() != Some(UNSIGNED_SHORT)
        || acc["type"].as_str() != Some("VEC4")
        || acc.get("normalized").and_then(Value::as_bool) == Some(true)
        || bytes.len() < count.checked_mul(8)?
    {
        return None;
    }
    let values: Vec<u16> = bytes[..count * 8]
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect();
    if values.iter().any(|&j| j > 255) {
        return None;
    }
    let before = bytes.len();
    *bytes = values.iter().map(|&j| j as u8).collect();
    let acc = &mut json["accessors"][a];
    acc["componentType"] = json!(UNSIGNED_BYTE);
    json["bufferViews"][v]["byteLength"] = json!(bytes.len());
    if json["bufferViews"][v].get("byteStride").is_some() {
        json["bufferViews"][v]["byteStride"] = json!(4);
    }
    Some(Quantized {
        accessor: a,
        what: "JOINTS",
        bits: 8,
        bytes_before: before,
        bytes_after: bytes.len(),
        max_error: 0.0,
    })
}

/// An f32 VEC3 NORMAL of unit vectors through the `OCTAHEDRAL` filter at 8 bits, as gltfpack
/// writes normals: the filter codes two components a vector and decodes to normalized BYTE
/// xyz (padded to 4 bytes), which the view holds; within 0.02 of the source's direction (about
/// a degree). Not for vectors far from unit length (the filter renormalizes).
fn octahedral8(
    json: &mut Value,
    a: usize,
    v: usize,
    bytes: &mut Vec<u8>,
) -> Option<(Quantized, CodedAs)> {
    let acc = &json["accessors"][a];
    if acc["componentType"].as_u64()? != FLOAT || acc["type"].as_str()? != "VEC3" {
        return None;
    }
    let count = acc["count"].as_u64()? as usize;
    let values: Vec<[f32; 4]> = bytes
        .get(..count.checked_mul(12)?)?
        .chunks_exact(12)
        .map(|c| {
            let f = |k: usize| f32::from_le_bytes([c[k], c[k + 1], c[k + 2], c[k + 3]]);
            [f(0), f(4), f(8), 0.0]
        })
        .collect();
    let unit = |n: &[f32; 4]| ((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-2;
    if count == 0 || !values.iter().all(unit) {
        return None;
    }
    let encoded: Vec<[i8; 4]> = meshopt::encode_filter_oct(&values, 8);
    let mut decoded = encoded.clone();
    meshopt::decode_filter_oct(&mut decoded);
    let mut max_error = 0f64;
    for (d, x) in decoded.iter().zip(&values) {
        for k in 0..3 {
            max_error = max_error.max((d[k] as f64 / 127.0 - x[k] as f64).abs());
        }
    }
    let flat = |q: &[[i8; 4]]| q.iter().flatten().map(|&b| b as u8).collect::<Vec<u8>>();
    let q = store_byte_normals(json, a, v, bytes, flat(&decoded), max_error);
    let filter = Some("OCTAHEDRAL");
    Some((
        q,
        CodedAs {
            input: flat(&encoded),
            filter,
            stride: 4,
        },
    ))
}

/// An f32 VEC3 NORMAL (or NORMAL displacement) with every value in [-1, 1] as normalized
/// BYTE, padded to 4 bytes.
fn snorm8_normal(json: &mut Value, a: usize, v: usize, bytes: &mut Vec<u8>) -> Option<Quantized> {
    let (count, values) = float_values(json, a, bytes, "VEC3", 3)?;
    if !values.iter().all(|x| (-1.0..=1.0).contains(x)) {
        return None;
    }
    let mut out = Vec::with_capacity(count * 4);
    let mut max_error = 0f64;
    for e in values.chunks_exact(3) {
        for &x in e {
            let q = (x as f64 * 127.0).round() as i8;
            max_error = max_error.max((q as f64 / 127.0 - x as f64).abs());
            out.push(q as u8);
        }
        out.push(0);
    }
    Some(store_byte_normals(json, a, v, bytes, out, max_error))
}

/// Accessor `a` (view `v`, its `bytes`) as the normalized BYTE xyz + pad elements `out`.
fn store_byte_normals(
    json: &mut Value,
    a: usize,
    v: usize,
    bytes: &mut Vec<u8>,
    out: Vec<u8>,
    max_error: f64,
) -> Quantized {
    let before = bytes.len();
    *bytes = out;
    retype(json, a, v, BYTE, bytes.len());
    json["bufferViews"][v]["byteStride"] = json!(4);
    Quantized {
        accessor: a,
        what: "NORMAL",
        bits: 8,
        bytes_before: before,
        bytes_after: bytes.len(),
        max_error,
    }
}

/// Unit-quaternion keys (f32 VEC4) as normalized SHORT through the `QUATERNION` filter at 16
/// bits. Returns the record and the filter's input (what the vertex codec codes); `bytes`
/// becomes what the filter decodes to.
fn quaternion16(
    json: &mut Value,
    a: usize,
    v: usize,
    bytes: &mut Vec<u8>,
) -> Option<(Quantized, Vec<u8>)> {
    let acc = &json["accessors"][a];
    if acc["componentType"].as_u64()? != FLOAT || acc["type"].as_str()? != "VEC4" {
        return None;
    }
    let count = acc["count"].as_u64()? as usize;
    if bytes.len() != count * 16 {
        return None;
    }
    let keys: Vec<[f32; 4]> = bytes
        .chunks_exact(16)
        .map(|c| {
            std::array::from_fn(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()))
        })
        .collect();
    // unit quaternions only: the filter renormalizes, which would change anything else
    let unit = |q: &[f32; 4]| (q.iter().map(|x| x * x).sum::<f32>() - 1.0).abs() < 1e-3;
    if !keys
        .iter()
        .all(|q| q.iter().all(|x| x.is_finite()) && unit(q))
    {
        return None;
    }
    let input = meshopt::encode_filter_quat(&keys, 16);
    let mut decoded = input.clone();
    meshopt::decode_filter_quat(&mut decoded);
    let mut max_error = 0f64;
    for (d, q) in decoded.iter().zip(&keys) {
        let d: Vec<f64> = d.iter().map(|&c| (c as f64 / 32767.0).max(-1.0)).collect();
        let dot: f64 = d.iter().zip(q).map(|(x, &y)| x * y as f64).sum();
        let sign = if dot < 0.0 { -1.0 } else { 1.0 };
        for (x, &y) in d.iter().zip(q) {
            max_error = max_error.max((sign * x - y as f64).abs());
        }
    }
    let before = bytes.len();
    *bytes = decoded
        .iter()
        .flatten()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    retype(json, a, v, SHORT, bytes.len());
    let record = Quantized {
        accessor: a,
        what: "rotation",
        bits: 16,
        bytes_before: before,
        bytes_after: bytes.len(),
        max_error,
    };
    Some((
        record,
        input
            .iter()
            .flatten()
            .flat_map(|c| c.to_le_bytes())
            .collect(),
    ))
}
