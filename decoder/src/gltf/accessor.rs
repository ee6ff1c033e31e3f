//! Buffer views and accessors of the base-mesh primitive, checked against the bytes present.

use super::{array_len, get_index, get_u64, to_usize, BaseMesh};
use crate::DecodeError;
use serde_json::Value;

/// The bytes of buffer view `index`, checked against the buffer they live in.
///
/// `buffers[k]` are the bytes of `buffers[k]` of the document (the GLB BIN chunk for buffer 0
/// of a GLB). A declared `byteLength` of the buffer larger than the bytes given is an error.
pub fn buffer_view_bytes<'a>(
    json: &Value,
    buffers: &[&'a [u8]],
    index: usize,
) -> Result<&'a [u8], DecodeError> {
    let view = json
        .get("bufferViews")
        .and_then(Value::as_array)
        .and_then(|v| v.get(index))
        .ok_or(DecodeError::BadCount {
            what: "bufferView index",
            value: index as u64,
            limit: array_len(json, "bufferViews") as u64,
        })?;
    // A coded view lives in the data-less fallback buffer: say what it is. Its bytes are
    // decoded first (`gltf::meshopt::decompress`, which `engine::Asset` runs on native
    // targets; in wasm the host decodes the views the streams read).
    let coded = view
        .get("extensions")
        .and_then(|e| e.get("EXT_meshopt_compression"));
    if coded.is_some() {
        return Err(DecodeError::BadCount {
            what: "bufferView coded with EXT_meshopt_compression (decode it before reading)",
            value: index as u64,
            limit: 0,
        });
    }
    let buffer = get_index(view, "buffer", true, buffers.len())?.unwrap_or(0);
    let data = buffers[buffer];
    let offset = to_usize(
        get_u64(view, "byteOffset")?.unwrap_or(0),
        "bufferView.byteOffset",
    )?;
    let length = get_u64(view, "byteLength")?
        .ok_or_else(|| DecodeError::Json(format!("bufferView {index} has no byteLength")))?;
    let length = to_usize(length, "bufferView.byteLength")?;
    let end = offset.checked_add(length).ok_or(DecodeError::BadCount {
        what: "bufferView end",
        value: u64::MAX,
        limit: data.len() as u64,
    })?;
    if end > data.len() {
        return Err(DecodeError::BadCount {
            what: "bufferView end (past its buffer)",
            value: end as u64,
            limit: data.len() as u64,
        });
    }
    Ok(&data[offset..end])
}

/// Element layout of an accessor, validated against its buffer view.
pub(super) struct AccessorView<'a> {
    pub(super) data: &'a [u8],
    pub(super) count: usize,
    pub(super) stride: usize,
}

pub(super) fn accessor_view<'a>(
    json: &Value,
    buffers: &[&'a [u8]],
    index: usize,
    expect_type: &str,
    allowed_components: &[u64],
) -> Result<(AccessorView<'a>, u64), DecodeError> {
    let acc = json
        .get("accessors")
        .and_then(Value::as_array)
        .and_then(|a| a.get(index))
        .ok_or(DecodeError::BadCount {
            what: "accessor index",
            value: index as u64,
            limit: array_len(json, "accessors") as u64,
        })?;
    let ty = acc.get("type").and_then(Value::as_str).unwrap_or("");
    if ty != expect_type {
        return Err(DecodeError::BadValue {
            what: "accessor type",
            detail: format!("accessor {index} is \"{ty}\", expected {expect_type}"),
        });
    }
    let ct = get_u64(acc, "componentType")?.unwrap_or(0);
    if !allowed_components.contains(&ct) {
        return Err(DecodeError::BadValue {
            what: "accessor componentType",
            detail: format!(
                "accessor {index} has componentType {ct}, expected one of {allowed_components:?}"
            ),
        });
    }
    if acc.get("normalized").and_then(Value::as_bool) == Some(true) {
        return Err(DecodeError::BadValue {
            what: "accessor normalized",
            detail: format!("accessor {index} is normalized (not supported here)"),
        });
    }
    if acc.get("sparse").is_some() {
        return Err(DecodeError::BadValue {
            what: "accessor sparse",
            detail: format!("accessor {index} is sparse (not supported here)"),
        });
    }
    let comp_size: usize = match ct {
        5120 | 5121 => 1,
        5122 | 5123 => 2,
        _ => 4,
    };
    let n_comp: usize = match expect_type {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        _ => 4,
    };
    let elem = comp_size * n_comp;
    let count = to_usize(
        get_u64(acc, "count")?
            .ok_or_else(|| DecodeError::Json(format!("accessor {index} has no count")))?,
        "accessor.count",
    )?;
    let view_index =
        get_index(acc, "bufferView", true, array_len(json, "bufferViews"))?.unwrap_or(0);
    let view_bytes = buffer_view_bytes(json, buffers, view_index)?;
    let stride = match get_u64(&json["bufferViews"][view_index], "byteStride")? {
        None => elem,
        Some(s) => {
            let s = to_usize(s, "bufferView.byteStride")?;
            if s < elem || s > 252 || s % 4 != 0 {
                return Err(DecodeError::BadValue {
                    what: "bufferView.byteStride",
                    detail: format!(
                        "{s} for {elem}-byte elements (must be >= {elem}, <= 252, multiple of 4)"
                    ),
                });
            }
            s
        }
    };
    let offset = to_usize(
        get_u64(acc, "byteOffset")?.unwrap_or(0),
        "accessor.byteOffset",
    )?;
    if offset % comp_size != 0 {
        return Err(DecodeError::BadValue {
            what: "accessor.byteOffset",
            detail: format!("{offset} not aligned to component size {comp_size}"),
        });
    }
    if count > 0 {
        // offset + stride*(count-1) + elem <= view length, in checked arithmetic.
        let need = stride
            .checked_mul(count - 1)
            .and_then(|x| x.checked_add(elem))
            .and_then(|x| x.checked_add(offset))
            .ok_or(DecodeError::BadCount {
                what: "accessor extent",
                value: count as u64,
                limit: view_bytes.len() as u64,
            })?;
        if need > view_bytes.len() {
            return Err(DecodeError::BadCount {
                what: "accessor extent (past its bufferView)",
                value: need as u64,
                limit: view_bytes.len() as u64,
            });
        }
    }
    let data = view_bytes.get(offset..).unwrap_or(&[]);
    Ok((
        AccessorView {
            data,
            count,
            stride,
        },
        ct,
    ))
}

/// Read the base mesh of `meshes[mesh].primitives[primitive]`: POSITION (f32 VEC3, any valid
/// byteStride) and the triangle list (u8/u16/u32 indices, or sequential when absent).
///
/// Errors on a mode other than TRIANGLES, non-finite positions, an index count not divisible
/// by 3, and indices that are not below the vertex count.
pub fn read_base_mesh(
    json: &Value,
    buffers: &[&[u8]],
    mesh: usize,
    primitive: usize,
) -> Result<BaseMesh, DecodeError> {
    let prim = json
        .get("meshes")
        .and_then(Value::as_array)
        .and_then(|m| m.get(mesh))
        .ok_or(DecodeError::BadCount {
            what: "mesh index",
            value: mesh as u64,
            limit: array_len(json, "meshes") as u64,
        })?
        .get("primitives")
        .and_then(Value::as_array)
        .and_then(|p| p.get(primitive))
        .ok_or(DecodeError::BadCount {
            what: "primitive index",
            value: primitive as u64,
            limit: u64::MAX,
        })?;
    let mode = get_u64(prim, "mode")?.unwrap_or(4);
    if mode != 4 {
        return Err(DecodeError::BadValue {
            what: "primitive mode",
            detail: format!("{mode} (only TRIANGLES = 4 is supported)"),
        });
    }
    let pos_index = prim
        .get("attributes")
        .and_then(|a| a.get("POSITION"))
        .and_then(Value::as_u64)
        .ok_or_else(|| DecodeError::Json("primitive has no POSITION attribute".into()))?;
    let pos_index = to_usize(pos_index, "POSITION accessor")?;
    let (pv, _) = accessor_view(json, buffers, pos_index, "VEC3", &[5126])?;
    // Extent was validated above, so this allocation is bounded by the buffer size.
    let mut positions = Vec::with_capacity(pv.count);
    for v in 0..pv.count {
        let base = v * pv.stride;
        let mut p = [0f32; 3];
        for (c, out) in p.iter_mut().enumerate() {
            let o = base + 4 * c;
            let b = pv.data.get(o..o + 4).ok_or(DecodeError::Truncated {
                what: "POSITION element",
                offset: o,
            })?;
            let x = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            if !x.is_finite() {
                return Err(DecodeError::BadValue {
                    what: "POSITION",
                    detail: format!("vertex {v} component {c} is {x}"),
                });
            }
            *out = x;
        }
        positions.push(p);
    }
    let n = positions.len();

    let indices: Vec<u32> = match prim.get("indices") {
        None => {
            if n % 3 != 0 {
                return Err(DecodeError::BadCount {
                    what: "non-indexed vertex count (not a multiple of 3)",
                    value: n as u64,
                    limit: u64::MAX,
                });
            }
            (0..n as u32).collect()
        }
        Some(v) => {
            let idx = v
                .as_u64()
                .ok_or_else(|| DecodeError::Json("primitive.indices is not an integer".into()))?;
            let idx = to_usize(idx, "indices accessor")?;
            let (iv, ct) = accessor_view(json, buffers, idx, "SCALAR", &[5121, 5123, 5125])?;
            let mut out = Vec::with_capacity(iv.count);
            for k in 0..iv.count {
                let o = k * iv.stride;
                let value = match ct {
                    5121 => iv.data.get(o).map(|&b| b as u32),
                    5123 => iv
                        .data
                        .get(o..o + 2)
                        .map(|b| u16::from_le_bytes([b[0], b[1]]) as u32),
                    _ => iv
                        .data
                        .get(o..o + 4)
                        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
                }
                .ok_or(DecodeError::Truncated {
                    what: "index element",
                    offset: o,
                })?;
                if value as u64 >= n as u64 {
                    return Err(DecodeError::BadValue {
                        what: "vertex index",
                        detail: format!("index {k} is {value}, vertex count is {n}"),
                    });
                }
                out.push(value);
            }
            out
        }
    };
    if !indices.len().is_multiple_of(3) {
        return Err(DecodeError::BadCount {
            what: "index count (not a multiple of 3)",
            value: indices.len() as u64,
            limit: u64::MAX,
        });
    }
    let triangles = indices
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();
    Ok((positions, triangles))
}
