//! Reading `EXT_meshopt_compression` (native targets; the wasm module leaves it to its host,
//! which has a meshopt decoder already: three.js's `MeshoptDecoder`). [`decompress`] decodes
//! every coded view into buffer 0, removes the fallback buffers (no view names them any more)
//! and takes the extension out of `extensionsUsed` / `extensionsRequired`, so the readers that
//! need the whole document (baking, `verify`, `decode`) see an ordinary one. The engine API
//! needs only what the streams read: [`decode_stream_views`] decodes those views into one new
//! buffer and leaves the rest as it is.

mod codec;

pub use codec::{decode_indices, decode_vertices, Filter, MAX_STRIDE};

use super::{is_meshopt_fallback, MAX_TOTAL_BUFFER_BYTES};
use serde_json::{json, Value};

/// The extension's name.
pub const EXTENSION: &str = "EXT_meshopt_compression";

/// The most bytes one coded byte may decode to. The vertex codec's densest form spends 2 bits
/// per 16 bytes of a byte channel (64 : 1) and the index codecs at least one byte per
/// triangle; twice the densest bounds every valid view, so a few hostile bytes cannot ask for
/// a large allocation.
const MAX_EXPANSION: u64 = 128;

fn arr<'a>(v: &'a Value, key: &str) -> &'a [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

/// The coded bufferViews the SAC decoder reads: each stream's `vertexMap` and its primitive's
/// POSITION and indices (indices that do not resolve are left to the stream checks).
pub fn stream_views(json: &Value) -> Vec<usize> {
    let index = |v: Option<&Value>| v.and_then(Value::as_u64).map(|i| i as usize);
    let streams = json.pointer("/extensions/EXT_spectral_animation/streams");
    let mut accessors = Vec::new();
    for s in streams.and_then(Value::as_array).into_iter().flatten() {
        accessors.push(index(s.get("vertexMap")));
        let prim = index(s.get("mesh"))
            .zip(index(s.get("primitive")))
            .and_then(|(m, p)| {
                arr(json, "meshes")
                    .get(m)
                    .and_then(|m| arr(m, "primitives").get(p))
            });
        if let Some(p) = prim {
            accessors.push(index(p.pointer("/attributes/POSITION")));
            accessors.push(index(p.get("indices")));
        }
    }
    let mut views: Vec<usize> = accessors
        .into_iter()
        .flatten()
        .filter_map(|a| index(arr(json, "accessors").get(a)?.get("bufferView")))
        .filter(|&v| {
            arr(json, "bufferViews")
                .get(v)
                .is_some_and(|v| v.pointer(&format!("/extensions/{EXTENSION}")).is_some())
        })
        .collect();
    views.sort_unstable();
    views.dedup();
    views
}

/// Decode the coded views the streams read ([`stream_views`]) into one new buffer, appended
/// to `json`'s `buffers` (so `buffers` must hold exactly one entry per declared buffer; a
/// fallback buffer's is empty) and returned; those views become plain views of it. `None`
/// when no such view is coded. Errors name the bufferView.
pub fn decode_stream_views(json: &mut Value, buffers: &[&[u8]]) -> Result<Option<Vec<u8>>, String> {
    let views = stream_views(json);
    if views.is_empty() {
        return Ok(None);
    }
    let decoded = decode_views(json, buffers, &views)?;
    let target = arr(json, "buffers").len();
    let mut out = Vec::new();
    place(json, &views, decoded, target, &mut out);
    match json.get_mut("buffers").and_then(Value::as_array_mut) {
        Some(list) => list.push(json!({"byteLength": out.len()})),
        None => json["buffers"] = json!([{"byteLength": out.len()}]),
    }
    Ok(Some(out))
}

/// Decode the coded views of `json` in place (`buffers[k]` are the bytes of `buffers[k]`; a
/// fallback buffer without data is an empty vector). Returns whether anything was decoded.
/// Errors name the bufferView; the decoded total is capped at
/// [`MAX_TOTAL_BUFFER_BYTES`] before anything is allocated beyond it.
pub fn decompress(json: &mut Value, buffers: &mut Vec<Vec<u8>>) -> Result<bool, String> {
    let coded: Vec<usize> = arr(json, "bufferViews")
        .iter()
        .enumerate()
        .filter(|(_, v)| v.pointer(&format!("/extensions/{EXTENSION}")).is_some())
        .map(|(i, _)| i)
        .collect();
    let fallback: Vec<bool> = arr(json, "buffers")
        .iter()
        .map(is_meshopt_fallback)
        .collect();
    let listed = ["extensionsUsed", "extensionsRequired"]
        .iter()
        .any(|k| arr(json, k).iter().any(|e| e.as_str() == Some(EXTENSION)));
    if coded.is_empty() && !fallback.contains(&true) && !listed {
        return Ok(false);
    }
    if buffers.is_empty() || fallback.first() == Some(&true) || buffers.len() != fallback.len() {
        return Err(format!("{EXTENSION}: buffer 0 must hold data"));
    }
    let slices: Vec<&[u8]> = buffers.iter().map(Vec::as_slice).collect();
    let decoded = decode_views(json, &slices, &coded)?;
    place(json, &coded, decoded, 0, &mut buffers[0]);
    json["buffers"][0]["byteLength"] = json!(buffers[0].len());
    drop_fallback_buffers(json, buffers, &fallback)?;
    for key in ["extensionsUsed", "extensionsRequired"] {
        if let Some(list) = json.get_mut(key).and_then(Value::as_array_mut) {
            list.retain(|e| e.as_str() != Some(EXTENSION));
            if list.is_empty() {
                json.as_object_mut().map(|o| o.remove(key));
            }
        }
    }
    Ok(!coded.is_empty())
}

/// The decoded bytes of each of `views`, their total capped at [`MAX_TOTAL_BUFFER_BYTES`].
fn decode_views(json: &Value, buffers: &[&[u8]], views: &[usize]) -> Result<Vec<Vec<u8>>, String> {
    let mut total = 0u64;
    views
        .iter()
        .map(|&v| {
            let decoded =
                decode_view(json, buffers, v).map_err(|e| format!("bufferView {v}: {e}"))?;
            total += decoded.len() as u64;
            if total > MAX_TOTAL_BUFFER_BYTES {
                return Err(format!(
                    "{EXTENSION}: more than {MAX_TOTAL_BUFFER_BYTES} bytes decoded"
                ));
            }
            Ok(decoded)
        })
        .collect()
}

/// Append each of `decoded` (the bytes of `views`, in order) to `out`, the bytes of buffer
/// `target`, 4-byte aligned, and make each view a plain view of it.
fn place(
    json: &mut Value,
    views: &[usize],
    decoded: Vec<Vec<u8>>,
    target: usize,
    out: &mut Vec<u8>,
) {
    for (&v, bytes) in views.iter().zip(decoded) {
        out.resize(out.len().next_multiple_of(4), 0);
        let view = &mut json["bufferViews"][v];
        view["buffer"] = json!(target);
        view["byteOffset"] = json!(out.len());
        view["byteLength"] = json!(bytes.len());
        out.extend_from_slice(&bytes);
        if let Some(ext) = view.get_mut("extensions").and_then(Value::as_object_mut) {
            ext.remove(EXTENSION);
            if ext.is_empty() {
                view.as_object_mut().map(|o| o.remove("extensions"));
            }
        }
    }
}

/// The decoded bytes of coded view `v`: `count × byteStride` bytes, filtered, zero-padded to
/// the view's `byteLength` when that is larger.
fn decode_view(json: &Value, buffers: &[&[u8]], v: usize) -> Result<Vec<u8>, String> {
    let view = &json["bufferViews"][v];
    let ext = &view["extensions"][EXTENSION];
    let field = |k: &str| ext.get(k).and_then(Value::as_u64);
    let b = field("buffer").ok_or("extension has no buffer")? as usize;
    let data = buffers
        .get(b)
        .ok_or_else(|| format!("extension buffer {b} does not exist"))?;
    let off = field("byteOffset").unwrap_or(0) as usize;
    let len = field("byteLength").ok_or("extension has no byteLength")? as usize;
    let src = data
        .get(off..off.saturating_add(len))
        .ok_or_else(|| format!("extension bytes {off}+{len} are past the end of buffer {b}"))?;
    let stride = field("byteStride").ok_or("extension has no byteStride")? as usize;
    let count = field("count").ok_or("extension has no count")? as usize;
    let view_len = view.get("byteLength").and_then(Value::as_u64).unwrap_or(0);
    let need = (count as u64).saturating_mul(stride as u64);
    if need > view_len || view_len > MAX_TOTAL_BUFFER_BYTES {
        return Err(format!(
            "count {count} × byteStride {stride} does not fit the view's byteLength {view_len}"
        ));
    }
    if need > (len as u64 + 256).saturating_mul(MAX_EXPANSION) {
        return Err(format!(
            "count {count} × byteStride {stride} cannot come from {len} coded bytes"
        ));
    }
    let mode = ext.get("mode").and_then(Value::as_str).unwrap_or("");
    let filter = ext.get("filter").and_then(Value::as_str).unwrap_or("NONE");
    let filter = Filter::parse(filter).ok_or_else(|| format!("unknown filter {filter:?}"))?;
    let mut out = match mode {
        "ATTRIBUTES" => {
            let mut d = decode_vertices(src, count, stride)?;
            filter.apply(&mut d, stride)?;
            d
        }
        "TRIANGLES" | "INDICES" if filter == Filter::None => {
            decode_indices(src, count, stride, mode == "TRIANGLES")?
        }
        _ => {
            return Err(format!(
                "mode {mode:?} with filter {filter:?} is not allowed"
            ))
        }
    };
    out.resize(view_len as usize, 0);
    Ok(out)
}

/// Remove the fallback buffers once no view names them, renumbering the views' `buffer`.
fn drop_fallback_buffers(
    json: &mut Value,
    buffers: &mut Vec<Vec<u8>>,
    fallback: &[bool],
) -> Result<(), String> {
    let mut new_index = Vec::with_capacity(fallback.len());
    let mut n = 0u64;
    for &f in fallback {
        new_index.push((!f).then_some(n));
        n += u64::from(!f);
    }
    if let Some(views) = json.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for (i, view) in views.iter_mut().enumerate() {
            let b = view.get("buffer").and_then(Value::as_u64).unwrap_or(0) as usize;
            match new_index.get(b) {
                Some(Some(k)) => view["buffer"] = json!(k),
                _ => {
                    return Err(format!(
                        "bufferView {i}: names fallback buffer {b} but is not {EXTENSION} data"
                    ))
                }
            }
        }
    }
    let mut k = 0;
    buffers.retain(|_| {
        k += 1;
        !fallback[k - 1]
    });
    if let Some(list) = json.get_mut("buffers").and_then(Value::as_array_mut) {
        let mut k = 0;
        list.retain(|_| {
            k += 1;
            !fallback[k - 1]
        });
    }
    Ok(())
}
