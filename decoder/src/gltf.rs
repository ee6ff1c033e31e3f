//! Minimal, hostile-input-safe glTF reading for the decoder: the GLB container, the
//! `EXT_spectral_animation` stream descriptors, buffer views, and the base mesh primitive.
//!
//! Welded streams: a stream with a `vertexMap` is coded on fewer vertices than the glTF
//! primitive has (the converter merges vertices split only for UVs / normals, so seams cannot
//! crack). [`read_stream_mesh`] gives the codec base mesh the [`crate::stream::Decoder`] opens
//! on plus the [`VertexMap`]; [`VertexMap::expand`] / [`expand_positions`] put each decoded
//! frame back into glTF-vertex order, and per-frame normals are computed on the glTF triangles
//! ([`crate::normals::vertex_normals`] on the expanded positions), so split vertices keep hard
//! edges.
//!
//! Only `serde_json` is used (no `gltf` crate), so the decoder stays small and builds for
//! WebAssembly. Every index, offset and count read from the file is checked before it is used;
//! declared counts are validated against the byte lengths actually present before anything is
//! allocated. Nothing in here panics on malformed input.
//!
//! External buffers (`.gltf` + `.bin`) are resolved by the caller, who passes one byte slice per
//! entry of `buffers`; [`decode_data_uri`] decodes `data:` URIs and [`resolve_buffers`] does the
//! common cases (GLB BIN chunk, data URIs).

use crate::DecodeError;
use serde_json::Value;

/// Name of the glTF extension this crate decodes.
pub const EXTENSION_NAME: &str = "EXT_spectral_animation";

const GLB_MAGIC: u32 = 0x4654_6C67; // "glTF"
const CHUNK_JSON: u32 = 0x4E4F_534A; // "JSON"
const CHUNK_BIN: u32 = 0x004E_4942; // "BIN\0"

/// Upper bound on decoded data-URI size (256 MiB), so a hostile URI cannot exhaust memory.
pub const MAX_DATA_URI_BYTES: usize = 256 << 20;

fn le_u32(bytes: &[u8], offset: usize, what: &'static str) -> Result<u32, DecodeError> {
    let end = offset
        .checked_add(4)
        .ok_or(DecodeError::Truncated { what, offset })?;
    let b = bytes
        .get(offset..end)
        .ok_or(DecodeError::Truncated { what, offset })?;
    Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Split a GLB file into its parsed JSON chunk and its optional BIN chunk.
///
/// Strict about the header (magic, version 2, declared length equal to the bytes given) and the
/// chunk structure (the first chunk is JSON, chunk lengths inside the file); chunks of unknown
/// type are skipped as the GLB spec requires. Trailing spaces / NULs in the JSON chunk are
/// accepted (padding).
pub fn parse_glb(bytes: &[u8]) -> Result<(Value, Option<&[u8]>), DecodeError> {
    let magic = le_u32(bytes, 0, "GLB magic")?;
    if magic != GLB_MAGIC {
        return Err(DecodeError::BadValue {
            what: "GLB magic",
            detail: format!("0x{magic:08x} is not \"glTF\""),
        });
    }
    let version = le_u32(bytes, 4, "GLB version")?;
    if version != 2 {
        return Err(DecodeError::BadValue {
            what: "GLB version",
            detail: format!("{version} (only 2 is supported)"),
        });
    }
    let total = le_u32(bytes, 8, "GLB length")? as u64;
    if total != bytes.len() as u64 {
        if total > bytes.len() as u64 {
            return Err(DecodeError::Truncated {
                what: "GLB body (header length exceeds file)",
                offset: bytes.len(),
            });
        }
        return Err(DecodeError::BadCount {
            what: "GLB header length (file has trailing bytes)",
            value: total,
            limit: bytes.len() as u64,
        });
    }

    let mut offset = 12usize;
    let mut json: Option<Value> = None;
    let mut bin: Option<&[u8]> = None;
    let mut index = 0usize;
    while offset < bytes.len() {
        let len = le_u32(bytes, offset, "GLB chunk length")? as usize;
        let ty = le_u32(bytes, offset + 4, "GLB chunk type")?;
        let start = offset + 8;
        let end = start.checked_add(len).ok_or(DecodeError::BadCount {
            what: "GLB chunk length",
            value: len as u64,
            limit: (bytes.len() - start) as u64,
        })?;
        if end > bytes.len() {
            return Err(DecodeError::BadCount {
                what: "GLB chunk length",
                value: len as u64,
                limit: bytes.len().saturating_sub(start) as u64,
            });
        }
        let data = &bytes[start..end];
        match (index, ty) {
            (0, CHUNK_JSON) => {
                let mut text = data;
                while let Some((&last, rest)) = text.split_last() {
                    if last == b' ' || last == 0 || last == b'\n' || last == b'\r' || last == b'\t'
                    {
                        text = rest;
                    } else {
                        break;
                    }
                }
                let value: Value = serde_json::from_slice(text)
                    .map_err(|e| DecodeError::Json(format!("GLB JSON chunk: {e}")))?;
                if !value.is_object() {
                    return Err(DecodeError::Json("GLB JSON chunk is not an object".into()));
                }
                json = Some(value);
            }
            (0, other) => {
                return Err(DecodeError::BadValue {
                    what: "GLB first chunk type",
                    detail: format!("0x{other:08x} (must be JSON)"),
                })
            }
            (_, CHUNK_JSON) => {
                return Err(DecodeError::BadValue {
                    what: "GLB chunk",
                    detail: "more than one JSON chunk".into(),
                })
            }
            (1, CHUNK_BIN) => bin = Some(data),
            (_, CHUNK_BIN) => {
                return Err(DecodeError::BadValue {
                    what: "GLB chunk",
                    detail: "BIN chunk must be the second chunk and appear once".into(),
                })
            }
            _ => {} // unknown chunk types are ignored
        }
        // Chunks are 4-byte aligned; tolerate a missing final padding only at the very end.
        let padded = end.checked_add((4 - end % 4) % 4).unwrap_or(end);
        offset = padded.min(bytes.len()).max(end);
        index += 1;
    }
    let json = json.ok_or(DecodeError::Truncated {
        what: "GLB JSON chunk",
        offset: 12,
    })?;
    Ok((json, bin))
}

/// Base-mesh positions and triangles of a primitive.
pub type BaseMesh = (Vec<[f32; 3]>, Vec<[u32; 3]>);

/// One entry of `extensions.EXT_spectral_animation.streams`.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamDesc {
    /// Clip name (empty if the file gives none).
    pub name: String,
    /// Index into `meshes` of the mesh whose primitive is animated.
    pub mesh: usize,
    /// Index into that mesh's `primitives`.
    pub primitive: usize,
    /// Node that instantiates the mesh (optional).
    pub node: Option<usize>,
    /// Index into `bufferViews` of the stream bytes.
    pub buffer_view: usize,
    /// Number of frames, including frame 0 (the base mesh).
    pub frame_count: usize,
    /// Frames per second (finite, > 0).
    pub frame_rate: f32,
    /// Codec vertex count: the primitive's POSITION count, or with a [`vertex_map`]
    /// (`StreamDesc::vertex_map`) the number of codec vertices the map names.
    pub vertex_count: usize,
    /// `"derived"` or `"embedded"` (other strings are rejected).
    pub basis: String,
    /// Accessor index of the optional `vertexMap` (SCALAR UNSIGNED_SHORT / UNSIGNED_INT, count =
    /// the primitive's POSITION count): glTF vertex `v` shows codec vertex `vertexMap[v]`.
    /// The JSON-level facts are checked by [`stream_descriptors`]; the values by
    /// [`read_vertex_map`].
    pub vertex_map: Option<usize>,
    /// The primitive's POSITION count (the number of glTF vertices the stream animates).
    pub gltf_vertex_count: usize,
    /// Optional `firstFrame` (default 0, < `frame_count`): the frame shown when the clip
    /// starts; frame `f >= first_frame` is shown `(f - first_frame) / frame_rate` seconds after
    /// the start. Frames before it are reference poses that playback skips (gltf-sac's glTF
    /// conversion: frame 0 is the rest pose the base primitive shows, `firstFrame` 1).
    pub first_frame: usize,
    /// Optional `normals` (default [`NormalSource::Computed`]): where a client takes the
    /// shading normals of the animated primitive from.
    pub normals: NormalSource,
}

/// A stream's `normals` property (schema/README.md, "Normals").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum NormalSource {
    /// `"computed"` (the default): per-frame normals computed from the decoded positions on the
    /// primitive's glTF triangles ([`crate::normals::vertex_normals`]).
    #[default]
    Computed,
    /// `"morphTargets"`: the primitive's own NORMAL attribute plus its morph targets' NORMAL
    /// displacements, weighted by the morph weights the asset's animations drive, as in plain
    /// glTF; a client keeps them and does not replace them with computed normals. The primitive
    /// has a NORMAL attribute, targets with NORMAL and no POSITION target (the positions are
    /// the stream's).
    MorphTargets,
}

fn array_len(json: &Value, key: &str) -> usize {
    json.get(key)
        .and_then(Value::as_array)
        .map(Vec::len)
        .unwrap_or(0)
}

fn get_index(
    obj: &Value,
    key: &'static str,
    required: bool,
    bound: usize,
) -> Result<Option<usize>, DecodeError> {
    match obj.get(key) {
        None if !required => Ok(None),
        None => Err(DecodeError::Json(format!(
            "missing required property \"{key}\""
        ))),
        Some(v) => {
            let n = v.as_u64().ok_or_else(|| {
                DecodeError::Json(format!("\"{key}\" is not a non-negative integer"))
            })?;
            if n >= bound as u64 {
                return Err(DecodeError::BadCount {
                    what: key,
                    value: n,
                    limit: bound as u64,
                });
            }
            Ok(Some(n as usize))
        }
    }
}

fn get_u64(obj: &Value, key: &'static str) -> Result<Option<u64>, DecodeError> {
    match obj.get(key) {
        None => Ok(None),
        Some(v) => v
            .as_u64()
            .map(Some)
            .ok_or_else(|| DecodeError::Json(format!("\"{key}\" is not a non-negative integer"))),
    }
}

fn to_usize(v: u64, what: &'static str) -> Result<usize, DecodeError> {
    usize::try_from(v).map_err(|_| DecodeError::BadCount {
        what,
        value: v,
        limit: usize::MAX as u64,
    })
}

/// Read and validate the stream descriptors of the root `EXT_spectral_animation` extension.
///
/// Returns an empty list when the asset does not use the extension. Every index is checked
/// against the arrays of the document, `frameCount ≥ 1`, `frameRate` finite and positive,
/// `basis` one of `derived` / `embedded`, and `vertexCount` equal to the POSITION accessor count
/// of the referenced primitive.
pub fn stream_descriptors(json: &Value) -> Result<Vec<StreamDesc>, DecodeError> {
    let ext = match json.get("extensions").and_then(|e| e.get(EXTENSION_NAME)) {
        None => return Ok(Vec::new()),
        Some(e) => e,
    };
    let streams = ext
        .get("streams")
        .and_then(Value::as_array)
        .ok_or_else(|| DecodeError::Json(format!("{EXTENSION_NAME}.streams is not an array")))?;
    let meshes = json.get("meshes").and_then(Value::as_array);
    let n_meshes = meshes.map(Vec::len).unwrap_or(0);
    let n_nodes = array_len(json, "nodes");
    let n_views = array_len(json, "bufferViews");
    let n_accessors = array_len(json, "accessors");

    let mut out = Vec::with_capacity(streams.len());
    for (i, s) in streams.iter().enumerate() {
        let ctx = |e: DecodeError| match e {
            DecodeError::Json(m) => DecodeError::Json(format!("stream {i}: {m}")),
            other => other,
        };
        if !s.is_object() {
            return Err(DecodeError::Json(format!("stream {i} is not an object")));
        }
        let name = match s.get("name") {
            None => String::new(),
            Some(Value::String(n)) => n.clone(),
            Some(_) => {
                return Err(DecodeError::Json(format!(
                    "stream {i}: \"name\" is not a string"
                )))
            }
        };
        let mesh = get_index(s, "mesh", true, n_meshes)
            .map_err(ctx)?
            .unwrap_or(0);
        let prims = meshes
            .and_then(|m| m.get(mesh))
            .and_then(|m| m.get("primitives"))
            .and_then(Value::as_array)
            .ok_or_else(|| {
                DecodeError::Json(format!("stream {i}: mesh {mesh} has no primitives"))
            })?;
        let primitive = get_index(s, "primitive", true, prims.len())
            .map_err(ctx)?
            .unwrap_or(0);
        let node = get_index(s, "node", false, n_nodes).map_err(ctx)?;
        if let Some(nd) = node {
            let node_mesh = json
                .get("nodes")
                .and_then(|n| n.get(nd))
                .and_then(|n| n.get("mesh"))
                .and_then(Value::as_u64);
            if node_mesh != Some(mesh as u64) {
                return Err(DecodeError::BadValue {
                    what: "stream node",
                    detail: format!("stream {i}: node {nd} does not instantiate mesh {mesh}"),
                });
            }
        }
        let buffer_view = get_index(s, "bufferView", true, n_views)
            .map_err(ctx)?
            .unwrap_or(0);
        let frame_count = get_u64(s, "frameCount")
            .map_err(ctx)?
            .ok_or_else(|| DecodeError::Json(format!("stream {i}: missing \"frameCount\"")))?;
        if frame_count == 0 {
            return Err(DecodeError::BadCount {
                what: "frameCount",
                value: 0,
                limit: 1,
            });
        }
        let frame_count = to_usize(frame_count, "frameCount")?;
        let frame_rate = s.get("frameRate").and_then(Value::as_f64).ok_or_else(|| {
            DecodeError::Json(format!("stream {i}: missing numeric \"frameRate\""))
        })?;
        let frame_rate_f32 = frame_rate as f32;
        if !(frame_rate_f32.is_finite() && frame_rate_f32 > 0.0) {
            return Err(DecodeError::BadValue {
                what: "frameRate",
                detail: format!("stream {i}: {frame_rate} (must be finite and > 0)"),
            });
        }
        let vertex_count = get_u64(s, "vertexCount")
            .map_err(ctx)?
            .ok_or_else(|| DecodeError::Json(format!("stream {i}: missing \"vertexCount\"")))?;
        let vertex_count = to_usize(vertex_count, "vertexCount")?;
        let basis = match s.get("basis").and_then(Value::as_str) {
            Some(b @ ("derived" | "embedded")) => b.to_string(),
            Some(other) => {
                return Err(DecodeError::BadValue {
                    what: "basis",
                    detail: format!(
                        "stream {i}: \"{other}\" (expected \"derived\" or \"embedded\")"
                    ),
                })
            }
            None => {
                return Err(DecodeError::Json(format!(
                    "stream {i}: missing string \"basis\""
                )))
            }
        };
        // Cross-check vertexCount with the primitive's POSITION accessor.
        let pos = prims[primitive]
            .get("attributes")
            .and_then(|a| a.get("POSITION"))
            .and_then(Value::as_u64)
            .ok_or_else(|| {
                DecodeError::Json(format!("stream {i}: primitive has no POSITION attribute"))
            })?;
        if pos >= n_accessors as u64 {
            return Err(DecodeError::BadCount {
                what: "POSITION accessor index",
                value: pos,
                limit: n_accessors as u64,
            });
        }
        let pos_count = json["accessors"][pos as usize]
            .get("count")
            .and_then(Value::as_u64);
        let vertex_map = get_index(s, "vertexMap", false, n_accessors).map_err(ctx)?;
        let first_frame = to_usize(
            get_u64(s, "firstFrame").map_err(ctx)?.unwrap_or(0),
            "firstFrame",
        )?;
        if first_frame >= frame_count {
            return Err(DecodeError::BadCount {
                what: "firstFrame (must be below frameCount)",
                value: first_frame as u64,
                limit: frame_count as u64,
            });
        }
        let Some(gltf_vertex_count) = pos_count else {
            return Err(DecodeError::Json(format!(
                "stream {i}: the primitive's POSITION accessor has no count"
            )));
        };
        let gltf_vertex_count = to_usize(gltf_vertex_count, "POSITION count")?;
        match vertex_map {
            None if gltf_vertex_count != vertex_count => {
                return Err(DecodeError::BadValue {
                    what: "vertexCount",
                    detail: format!(
                        "stream {i}: {vertex_count} but the primitive's POSITION count is {gltf_vertex_count}"
                    ),
                });
            }
            None => {}
            Some(a) => {
                let acc = &json["accessors"][a];
                let ty = acc.get("type").and_then(Value::as_str).unwrap_or("");
                let ct = acc
                    .get("componentType")
                    .and_then(Value::as_u64)
                    .unwrap_or(0);
                if ty != "SCALAR" || !(ct == 5123 || ct == 5125) {
                    return Err(DecodeError::BadValue {
                        what: "vertexMap",
                        detail: format!(
                            "stream {i}: accessor {a} is {ty:?} of componentType {ct} (must be SCALAR UNSIGNED_SHORT or UNSIGNED_INT)"
                        ),
                    });
                }
                let count = acc.get("count").and_then(Value::as_u64);
                if count != Some(gltf_vertex_count as u64) {
                    return Err(DecodeError::BadValue {
                        what: "vertexMap",
                        detail: format!(
                            "stream {i}: accessor {a} has count {count:?}, the primitive's POSITION count is {gltf_vertex_count}"
                        ),
                    });
                }
                if vertex_count == 0 || vertex_count > gltf_vertex_count {
                    return Err(DecodeError::BadValue {
                        what: "vertexCount",
                        detail: format!(
                            "stream {i}: {vertex_count} codec vertices for {gltf_vertex_count} glTF vertices (must be 1..={gltf_vertex_count} with a vertexMap)"
                        ),
                    });
                }
            }
        }
        let normals = match s.get("normals") {
            None => NormalSource::Computed,
            Some(Value::String(v)) if v == "computed" => NormalSource::Computed,
            Some(Value::String(v)) if v == "morphTargets" => NormalSource::MorphTargets,
            Some(other) => {
                return Err(DecodeError::BadValue {
                    what: "normals",
                    detail: format!(
                        "stream {i}: {other} (expected \"computed\" or \"morphTargets\")"
                    ),
                })
            }
        };
        if normals == NormalSource::MorphTargets {
            let prim = &prims[primitive];
            let has_normal = prim
                .get("attributes")
                .and_then(|a| a.get("NORMAL"))
                .is_some();
            let targets = prim.get("targets").and_then(Value::as_array);
            let normal_targets =
                targets.is_some_and(|t| t.iter().any(|t| t.get("NORMAL").is_some()));
            let position_targets =
                targets.is_some_and(|t| t.iter().any(|t| t.get("POSITION").is_some()));
            if !has_normal || !normal_targets || position_targets {
                return Err(DecodeError::BadValue {
                    what: "normals",
                    detail: format!(
                        "stream {i}: \"morphTargets\" needs a primitive with a NORMAL attribute, \
                         NORMAL morph targets and no POSITION target (NORMAL {has_normal}, \
                         NORMAL targets {normal_targets}, POSITION targets {position_targets})"
                    ),
                });
            }
        }
        out.push(StreamDesc {
            name,
            mesh,
            primitive,
            node,
            buffer_view,
            frame_count,
            frame_rate: frame_rate_f32,
            vertex_count,
            basis,
            vertex_map,
            gltf_vertex_count,
            first_frame,
            normals,
        });
    }
    Ok(out)
}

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
struct AccessorView<'a> {
    data: &'a [u8],
    count: usize,
    stride: usize,
}

fn accessor_view<'a>(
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

/// The map from glTF vertices to codec vertices of a stream with a `vertexMap`: glTF vertex `v`
/// shows codec vertex `indices()[v]`. Validated on construction: every entry is below
/// `codec_count` and every codec vertex is mapped from at least one glTF vertex.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VertexMap {
    indices: Vec<u32>,
    codec_count: usize,
}

impl VertexMap {
    /// Check and wrap a map (`indices[v]` = codec vertex of glTF vertex `v`).
    pub fn new(indices: Vec<u32>, codec_count: usize) -> Result<VertexMap, DecodeError> {
        if codec_count == 0 || codec_count > indices.len() {
            return Err(DecodeError::BadValue {
                what: "vertexMap",
                detail: format!(
                    "{codec_count} codec vertices for {} glTF vertices",
                    indices.len()
                ),
            });
        }
        let mut seen = vec![false; codec_count];
        for (v, &c) in indices.iter().enumerate() {
            match seen.get_mut(c as usize) {
                Some(s) => *s = true,
                None => {
                    return Err(DecodeError::BadValue {
                        what: "vertexMap",
                        detail: format!(
                            "glTF vertex {v} maps to codec vertex {c}, vertexCount is {codec_count}"
                        ),
                    })
                }
            }
        }
        if let Some(c) = seen.iter().position(|s| !s) {
            return Err(DecodeError::BadValue {
                what: "vertexMap",
                detail: format!("codec vertex {c} is mapped from no glTF vertex"),
            });
        }
        Ok(VertexMap {
            indices,
            codec_count,
        })
    }

    /// `indices()[v]`: the codec vertex glTF vertex `v` shows.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// Number of glTF vertices (the primitive's POSITION count).
    pub fn gltf_count(&self) -> usize {
        self.indices.len()
    }

    /// Number of codec vertices (the stream's `vertexCount`).
    pub fn codec_count(&self) -> usize {
        self.codec_count
    }

    /// The lowest glTF vertex mapped to each codec vertex (whose POSITION is the codec base).
    pub fn representatives(&self) -> Vec<u32> {
        let mut rep = vec![u32::MAX; self.codec_count];
        for (v, &c) in self.indices.iter().enumerate() {
            let r = &mut rep[c as usize];
            if *r == u32::MAX {
                *r = v as u32;
            }
        }
        rep
    }

    /// Triangles of glTF vertices re-indexed to codec vertices. Indices not below the glTF
    /// vertex count are an error.
    pub fn codec_triangles(&self, triangles: &[[u32; 3]]) -> Result<Vec<[u32; 3]>, DecodeError> {
        let n = self.indices.len();
        triangles
            .iter()
            .enumerate()
            .map(|(j, t)| {
                let mut out = [0u32; 3];
                for k in 0..3 {
                    out[k] =
                        *self
                            .indices
                            .get(t[k] as usize)
                            .ok_or_else(|| DecodeError::BadValue {
                                what: "vertex index",
                                detail: format!("triangle {j} uses vertex {} of {n}", t[k]),
                            })?;
                }
                Ok(out)
            })
            .collect()
    }

    /// Codec-vertex positions (one decoded frame) in glTF-vertex order.
    pub fn expand(&self, codec: &[[f32; 3]]) -> Result<Vec<[f32; 3]>, DecodeError> {
        let mut out = vec![[0f32; 3]; self.indices.len()];
        self.expand_into(codec, &mut out)?;
        Ok(out)
    }

    /// [`expand`](Self::expand) into a caller buffer of `gltf_count()` entries (no allocation:
    /// for per-frame playback).
    pub fn expand_into(&self, codec: &[[f32; 3]], out: &mut [[f32; 3]]) -> Result<(), DecodeError> {
        expand_positions(codec, &self.indices, out)
    }
}

/// Expand codec-vertex positions to glTF-vertex order: `out[v] = codec[map[v]]`. `out` must
/// have `map.len()` entries and every `map[v]` must be below `codec.len()` (errors otherwise;
/// a [`VertexMap`] guarantees it). The same works for any per-vertex triple (e.g. normals).
pub fn expand_positions(
    codec: &[[f32; 3]],
    map: &[u32],
    out: &mut [[f32; 3]],
) -> Result<(), DecodeError> {
    if out.len() != map.len() {
        return Err(DecodeError::BadCount {
            what: "expanded vertex buffer length",
            value: out.len() as u64,
            limit: map.len() as u64,
        });
    }
    for (v, (o, &c)) in out.iter_mut().zip(map).enumerate() {
        *o = *codec.get(c as usize).ok_or_else(|| DecodeError::BadValue {
            what: "vertexMap",
            detail: format!(
                "glTF vertex {v} maps to codec vertex {c}, the frame has {}",
                codec.len()
            ),
        })?;
    }
    Ok(())
}

/// Read and validate a stream's `vertexMap` (None when the stream has none). The accessor's
/// values must all be below `vertexCount`, and every codec vertex must be mapped.
pub fn read_vertex_map(
    json: &Value,
    buffers: &[&[u8]],
    stream: &StreamDesc,
) -> Result<Option<VertexMap>, DecodeError> {
    let Some(a) = stream.vertex_map else {
        return Ok(None);
    };
    let (view, ct) = accessor_view(json, buffers, a, "SCALAR", &[5123, 5125])?;
    if view.count != stream.gltf_vertex_count {
        return Err(DecodeError::BadValue {
            what: "vertexMap",
            detail: format!(
                "accessor {a} has {} entries, the primitive has {} vertices",
                view.count, stream.gltf_vertex_count
            ),
        });
    }
    let mut indices = Vec::with_capacity(view.count);
    for k in 0..view.count {
        let o = k * view.stride;
        let value = if ct == 5123 {
            view.data
                .get(o..o + 2)
                .map(|b| u16::from_le_bytes([b[0], b[1]]) as u32)
        } else {
            view.data
                .get(o..o + 4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        }
        .ok_or(DecodeError::Truncated {
            what: "vertexMap element",
            offset: o,
        })?;
        indices.push(value);
    }
    VertexMap::new(indices, stream.vertex_count).map(Some)
}

/// The meshes of one stream: the codec base mesh the stream is coded on, and the glTF
/// primitive's triangles for output (normals, rendering).
#[derive(Debug, Clone, PartialEq)]
pub struct StreamMesh {
    /// Codec base positions (frame 0 of the stream): POSITION, or with a vertex map POSITION of
    /// the lowest glTF vertex mapped to each codec vertex.
    pub positions: Vec<[f32; 3]>,
    /// Codec triangles: the primitive's triangles through the vertex map (all of them, in order).
    pub triangles: Vec<[u32; 3]>,
    /// The primitive's own triangles (glTF vertex indices).
    pub gltf_triangles: Vec<[u32; 3]>,
    /// The stream's vertex map, if it has one.
    pub vertex_map: Option<VertexMap>,
}

impl StreamMesh {
    /// Number of glTF vertices (the primitive's POSITION count).
    pub fn gltf_vertex_count(&self) -> usize {
        self.vertex_map
            .as_ref()
            .map_or(self.positions.len(), VertexMap::gltf_count)
    }

    /// A decoded frame (codec vertices) in glTF-vertex order (a copy when there is no map).
    pub fn expand(&self, codec: &[[f32; 3]]) -> Result<Vec<[f32; 3]>, DecodeError> {
        match &self.vertex_map {
            Some(m) => m.expand(codec),
            None if codec.len() == self.positions.len() => Ok(codec.to_vec()),
            None => Err(DecodeError::BadCount {
                what: "frame vertex count",
                value: codec.len() as u64,
                limit: self.positions.len() as u64,
            }),
        }
    }
}

/// Read the meshes of `stream` (see [`StreamMesh`]): the primitive's base mesh
/// ([`read_base_mesh`]) and, with a `vertexMap`, the derived codec mesh.
pub fn read_stream_mesh(
    json: &Value,
    buffers: &[&[u8]],
    stream: &StreamDesc,
) -> Result<StreamMesh, DecodeError> {
    let (positions, gltf_triangles) = read_base_mesh(json, buffers, stream.mesh, stream.primitive)?;
    match read_vertex_map(json, buffers, stream)? {
        None => Ok(StreamMesh {
            positions,
            triangles: gltf_triangles.clone(),
            gltf_triangles,
            vertex_map: None,
        }),
        Some(map) => {
            if map.gltf_count() != positions.len() {
                return Err(DecodeError::BadValue {
                    what: "vertexMap",
                    detail: format!(
                        "{} entries for {} POSITION elements",
                        map.gltf_count(),
                        positions.len()
                    ),
                });
            }
            let codec_positions = map
                .representatives()
                .iter()
                .map(|&v| positions[v as usize])
                .collect();
            let triangles = map.codec_triangles(&gltf_triangles)?;
            Ok(StreamMesh {
                positions: codec_positions,
                triangles,
                gltf_triangles,
                vertex_map: Some(map),
            })
        }
    }
}

/// Decode a `data:[<mediatype>][;base64],<data>` URI (base64 only).
pub fn decode_data_uri(uri: &str) -> Result<Vec<u8>, DecodeError> {
    let rest = uri
        .strip_prefix("data:")
        .ok_or_else(|| DecodeError::BadValue {
            what: "buffer uri",
            detail: "not a data: URI".into(),
        })?;
    let comma = rest.find(',').ok_or_else(|| DecodeError::BadValue {
        what: "data URI",
        detail: "no ',' separator".into(),
    })?;
    let (header, payload) = (&rest[..comma], &rest[comma + 1..]);
    if !header.ends_with(";base64") {
        return Err(DecodeError::BadValue {
            what: "data URI",
            detail: "only base64 data URIs are supported".into(),
        });
    }
    let payload = payload.trim_end_matches('=');
    let out_len = payload.len() / 4 * 3 + (payload.len() % 4) * 3 / 4;
    if out_len > MAX_DATA_URI_BYTES {
        return Err(DecodeError::BadCount {
            what: "data URI size",
            value: out_len as u64,
            limit: MAX_DATA_URI_BYTES as u64,
        });
    }
    if payload.len() % 4 == 1 {
        return Err(DecodeError::BadValue {
            what: "data URI",
            detail: "invalid base64 length".into(),
        });
    }
    let mut out = Vec::with_capacity(out_len);
    let mut acc: u32 = 0;
    let mut bits = 0u32;
    for (i, c) in payload.bytes().enumerate() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => {
                return Err(DecodeError::BadValue {
                    what: "data URI",
                    detail: format!("invalid base64 character at {i}"),
                })
            }
        };
        acc = (acc << 6) | v as u32;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    Ok(out)
}

/// Owned or borrowed bytes for each entry of `buffers` of a document.
pub enum BufferData<'a> {
    Borrowed(&'a [u8]),
    Owned(Vec<u8>),
}

impl BufferData<'_> {
    pub fn as_slice(&self) -> &[u8] {
        match self {
            BufferData::Borrowed(b) => b,
            BufferData::Owned(v) => v,
        }
    }
}

/// Resolve every buffer of `json` that needs no file access: buffer 0 without a `uri` is the
/// GLB BIN chunk; `data:` URIs are decoded. External URIs are passed to `load` (return an error
/// from it if external files are not allowed). Each buffer's declared `byteLength` must not
/// exceed the bytes obtained.
pub fn resolve_buffers<'a, F>(
    json: &Value,
    bin: Option<&'a [u8]>,
    mut load: F,
) -> Result<Vec<BufferData<'a>>, DecodeError>
where
    F: FnMut(&str) -> Result<Vec<u8>, DecodeError>,
{
    let list = match json.get("buffers") {
        None => return Ok(Vec::new()),
        Some(Value::Array(a)) => a,
        Some(_) => return Err(DecodeError::Json("\"buffers\" is not an array".into())),
    };
    let mut out = Vec::with_capacity(list.len().min(1024));
    for (i, b) in list.iter().enumerate() {
        let declared = get_u64(b, "byteLength")?
            .ok_or_else(|| DecodeError::Json(format!("buffer {i} has no byteLength")))?;
        let data = match b.get("uri") {
            None if i == 0 => BufferData::Borrowed(bin.ok_or(DecodeError::Truncated {
                what: "GLB BIN chunk",
                offset: 0,
            })?),
            None => {
                return Err(DecodeError::Json(format!("buffer {i} has no uri")));
            }
            Some(Value::String(uri)) if uri.starts_with("data:") => {
                BufferData::Owned(decode_data_uri(uri)?)
            }
            Some(Value::String(uri)) => BufferData::Owned(load(uri)?),
            Some(_) => {
                return Err(DecodeError::Json(format!(
                    "buffer {i}: uri is not a string"
                )))
            }
        };
        if declared > data.as_slice().len() as u64 {
            return Err(DecodeError::BadCount {
                what: "buffer byteLength (more than the data present)",
                value: declared,
                limit: data.as_slice().len() as u64,
            });
        }
        out.push(data);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
        let mut j = serde_json::to_vec(json).unwrap();
        while !j.len().is_multiple_of(4) {
            j.push(b' ');
        }
        let mut b = bin.to_vec();
        while !b.len().is_multiple_of(4) {
            b.push(0);
        }
        let total = 12 + 8 + j.len() + if b.is_empty() { 0 } else { 8 + b.len() };
        let mut out = Vec::new();
        out.extend_from_slice(&GLB_MAGIC.to_le_bytes());
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&(total as u32).to_le_bytes());
        out.extend_from_slice(&(j.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
        out.extend_from_slice(&j);
        if !b.is_empty() {
            out.extend_from_slice(&(b.len() as u32).to_le_bytes());
            out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
            out.extend_from_slice(&b);
        }
        out
    }

    /// A quad (4 vertices, 2 triangles, u16 indices) plus a 5-byte stream.
    fn sample() -> (Value, Vec<u8>) {
        let mut bin = Vec::new();
        let pos: [[f32; 3]; 4] = [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]];
        for p in pos {
            for c in p {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
        for i in [0u16, 1, 2, 0, 2, 3] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        bin.extend_from_slice(b"SACxx");
        let json = json!({
            "asset": {"version": "2.0"},
            "extensionsUsed": [EXTENSION_NAME],
            "extensions": {EXTENSION_NAME: {"streams": [{
                "name": "clip", "mesh": 0, "primitive": 0, "node": 0, "bufferView": 2,
                "frameCount": 3, "frameRate": 24.0, "vertexCount": 4, "basis": "derived"
            }]}},
            "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 4},
                {"bufferView": 1, "componentType": 5123, "type": "SCALAR", "count": 6}
            ],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": 48},
                {"buffer": 0, "byteOffset": 48, "byteLength": 12},
                {"buffer": 0, "byteOffset": 60, "byteLength": 5}
            ],
            "buffers": [{"byteLength": 65}]
        });
        (json, bin)
    }

    #[test]
    fn round_trip_sample() {
        let (json, bin) = sample();
        let bytes = glb(&json, &bin);
        let (j, b) = parse_glb(&bytes).unwrap();
        let b = b.unwrap();
        let streams = stream_descriptors(&j).unwrap();
        assert_eq!(streams.len(), 1);
        assert_eq!(streams[0].name, "clip");
        assert_eq!(streams[0].node, Some(0));
        assert_eq!(streams[0].frame_count, 3);
        assert_eq!(buffer_view_bytes(&j, &[b], 2).unwrap(), b"SACxx");
        let (p, t) = read_base_mesh(&j, &[b], 0, 0).unwrap();
        assert_eq!(p.len(), 4);
        assert_eq!(p[2], [1., 1., 0.]);
        assert_eq!(t, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn no_extension_is_empty() {
        let (mut json, _) = sample();
        json.as_object_mut().unwrap().remove("extensions");
        assert!(stream_descriptors(&json).unwrap().is_empty());
    }

    #[test]
    fn truncated_glb_every_prefix() {
        let (json, bin) = sample();
        let bytes = glb(&json, &bin);
        for n in 0..bytes.len() {
            assert!(parse_glb(&bytes[..n]).is_err(), "prefix {n} accepted");
        }
    }

    #[test]
    fn bad_chunk_lengths() {
        let (json, bin) = sample();
        let bytes = glb(&json, &bin);
        // JSON chunk length larger than the file.
        let mut b = bytes.clone();
        b[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(matches!(parse_glb(&b), Err(DecodeError::BadCount { .. })));
        // BIN chunk length past the end.
        let jlen = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
        let bin_hdr = 20 + jlen;
        let mut b = bytes.clone();
        b[bin_hdr..bin_hdr + 4].copy_from_slice(&(1u32 << 30).to_le_bytes());
        assert!(parse_glb(&b).is_err());
        // Header length says more than the file.
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&((bytes.len() + 4) as u32).to_le_bytes());
        assert!(matches!(parse_glb(&b), Err(DecodeError::Truncated { .. })));
        // Bad magic / version.
        let mut b = bytes.clone();
        b[0] = b'x';
        assert!(parse_glb(&b).is_err());
        let mut b = bytes.clone();
        b[4] = 1;
        assert!(parse_glb(&b).is_err());
        // BIN first.
        let mut b = bytes.clone();
        b[16..20].copy_from_slice(&CHUNK_BIN.to_le_bytes());
        assert!(parse_glb(&b).is_err());
        // JSON garbage.
        let mut b = bytes;
        b[20] = b'#';
        assert!(matches!(parse_glb(&b), Err(DecodeError::Json(_))));
    }

    #[test]
    fn random_garbage_never_panics() {
        let (json, bin) = sample();
        let bytes = glb(&json, &bin);
        let mut state = 0x1234_5678_9abc_def0u64;
        for _ in 0..2000 {
            let mut b = bytes.clone();
            for _ in 0..4 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let pos = (state % b.len() as u64) as usize;
                b[pos] = (state >> 32) as u8;
            }
            if let Ok((j, Some(bin))) = parse_glb(&b) {
                let _ = stream_descriptors(&j);
                let _ = read_base_mesh(&j, &[bin], 0, 0);
                let _ = buffer_view_bytes(&j, &[bin], 2);
            }
        }
    }

    #[test]
    fn accessor_past_buffer() {
        let (mut json, bin) = sample();
        json["accessors"][0]["count"] = json!(5);
        assert!(matches!(
            read_base_mesh(&json, &[&bin], 0, 0),
            Err(DecodeError::BadCount { .. })
        ));
        let (mut json, bin) = sample();
        json["accessors"][0]["count"] = json!(u64::MAX);
        assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
        let (mut json, bin) = sample();
        json["accessors"][0]["byteOffset"] = json!(4);
        assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
        let (mut json, bin) = sample();
        json["bufferViews"][2]["byteLength"] = json!(6);
        assert!(buffer_view_bytes(&json, &[&bin], 2).is_err());
        let (mut json, bin) = sample();
        json["bufferViews"][0]["byteOffset"] = json!(u64::MAX);
        assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
        let (mut json, bin) = sample();
        json["bufferViews"][0]["buffer"] = json!(1);
        assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
        let (mut json, bin) = sample();
        json["bufferViews"][0]["byteStride"] = json!(6);
        assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
    }

    #[test]
    fn strided_positions_and_u8_u32_indices() {
        // Interleaved POSITION with a stride of 16 and u8 / u32 index variants.
        let pos: [[f32; 3]; 3] = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]];
        let mut bin = Vec::new();
        for p in pos {
            for c in p {
                bin.extend_from_slice(&c.to_le_bytes());
            }
            bin.extend_from_slice(&7f32.to_le_bytes());
        }
        let idx_off = bin.len();
        bin.extend_from_slice(&[2u8, 1, 0, 0]);
        let idx32_off = bin.len();
        for i in [0u32, 2, 1] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        let mut json = json!({
            "asset": {"version": "2.0"},
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 3},
                {"bufferView": 1, "componentType": 5121, "type": "SCALAR", "count": 3}
            ],
            "bufferViews": [
                {"buffer": 0, "byteLength": 48, "byteStride": 16},
                {"buffer": 0, "byteOffset": idx_off, "byteLength": 3},
                {"buffer": 0, "byteOffset": idx32_off, "byteLength": 12}
            ],
            "buffers": [{"byteLength": bin.len()}]
        });
        let (p, t) = read_base_mesh(&json, &[&bin], 0, 0).unwrap();
        assert_eq!(p.to_vec(), pos.to_vec());
        assert_eq!(t, vec![[2, 1, 0]]);
        json["accessors"][1] =
            json!({"bufferView": 2, "componentType": 5125, "type": "SCALAR", "count": 3});
        let (_, t) = read_base_mesh(&json, &[&bin], 0, 0).unwrap();
        assert_eq!(t, vec![[0, 2, 1]]);
        // No indices: sequential.
        json["meshes"][0]["primitives"][0]
            .as_object_mut()
            .unwrap()
            .remove("indices");
        let (_, t) = read_base_mesh(&json, &[&bin], 0, 0).unwrap();
        assert_eq!(t, vec![[0, 1, 2]]);
    }

    #[test]
    fn index_out_of_range_and_nan() {
        let (json, mut bin) = sample();
        bin[48..50].copy_from_slice(&4u16.to_le_bytes());
        assert!(matches!(
            read_base_mesh(&json, &[&bin], 0, 0),
            Err(DecodeError::BadValue {
                what: "vertex index",
                ..
            })
        ));
        let (json, mut bin) = sample();
        bin[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(matches!(
            read_base_mesh(&json, &[&bin], 0, 0),
            Err(DecodeError::BadValue {
                what: "POSITION",
                ..
            })
        ));
        let (mut json, bin) = sample();
        json["accessors"][1]["count"] = json!(5);
        assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
        let (mut json, bin) = sample();
        json["meshes"][0]["primitives"][0]["mode"] = json!(1);
        assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
        let (json, bin) = sample();
        assert!(read_base_mesh(&json, &[&bin], 1, 0).is_err());
        assert!(read_base_mesh(&json, &[&bin], 0, 1).is_err());
    }

    #[test]
    fn bad_descriptors() {
        let cases: Vec<(&str, Value)> = vec![
            ("mesh", json!(3)),
            ("primitive", json!(1)),
            ("node", json!(9)),
            ("bufferView", json!(3)),
            ("frameCount", json!(0)),
            ("frameCount", json!(-1)),
            ("frameRate", json!(0.0)),
            ("frameRate", json!(1e300)),
            ("frameRate", json!("fast")),
            ("vertexCount", json!(5)),
            ("basis", json!("magic")),
            ("name", json!(7)),
        ];
        for (key, value) in cases {
            let (mut json, _) = sample();
            json["extensions"][EXTENSION_NAME]["streams"][0][key] = value.clone();
            assert!(
                stream_descriptors(&json).is_err(),
                "{key} = {value} accepted"
            );
        }
        let (mut json, _) = sample();
        json["extensions"][EXTENSION_NAME]["streams"] = json!({});
        assert!(stream_descriptors(&json).is_err());
        for key in [
            "mesh",
            "primitive",
            "bufferView",
            "frameCount",
            "frameRate",
            "vertexCount",
            "basis",
        ] {
            let (mut json, _) = sample();
            json["extensions"][EXTENSION_NAME]["streams"][0]
                .as_object_mut()
                .unwrap()
                .remove(key);
            assert!(stream_descriptors(&json).is_err(), "missing {key} accepted");
        }
    }

    #[test]
    fn data_uri() {
        assert_eq!(
            decode_data_uri("data:application/octet-stream;base64,AAEC/w==").unwrap(),
            vec![0, 1, 2, 255]
        );
        assert_eq!(decode_data_uri("data:;base64,TWFu").unwrap(), b"Man");
        assert_eq!(decode_data_uri("data:;base64,TWE").unwrap(), b"Ma");
        assert!(decode_data_uri("data:;base64,T").is_err());
        assert!(decode_data_uri("data:;base64,T$==").is_err());
        assert!(decode_data_uri("data:text/plain,abc").is_err());
        assert!(decode_data_uri("file.bin").is_err());
    }

    #[test]
    fn resolve_buffers_checks_lengths() {
        let (json, bin) = sample();
        let bufs = resolve_buffers(&json, Some(&bin), |_| unreachable!()).unwrap();
        assert_eq!(bufs[0].as_slice().len(), bin.len());
        assert!(resolve_buffers(&json, Some(&bin[..10]), |_| unreachable!()).is_err());
        assert!(resolve_buffers(&json, None, |_| unreachable!()).is_err());
    }

    /// Six glTF vertices (two triangles with their own corners) welded to a four-vertex quad.
    fn welded() -> (Value, Vec<u8>) {
        let mut bin = Vec::new();
        let pos: [[f32; 3]; 6] = [
            [0., 0., 0.],
            [1., 0., 0.],
            [1., 1., 0.],
            [0., 0., 0.],
            [1., 1., 0.],
            [0., 1., 0.],
        ];
        for p in pos {
            for c in p {
                bin.extend_from_slice(&c.to_le_bytes());
            }
        }
        for i in [0u16, 1, 2, 3, 4, 5] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        for i in [0u16, 1, 2, 0, 2, 3] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        bin.extend_from_slice(b"SACx");
        let json = json!({
            "asset": {"version": "2.0"},
            "extensionsUsed": [EXTENSION_NAME],
            "extensions": {EXTENSION_NAME: {"streams": [{
                "mesh": 0, "primitive": 0, "bufferView": 3, "vertexMap": 2, "firstFrame": 1,
                "frameCount": 3, "frameRate": 24.0, "vertexCount": 4, "basis": "derived"
            }]}},
            "nodes": [{"mesh": 0}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 6},
                {"bufferView": 1, "componentType": 5123, "type": "SCALAR", "count": 6},
                {"bufferView": 2, "componentType": 5123, "type": "SCALAR", "count": 6}
            ],
            "bufferViews": [
                {"buffer": 0, "byteOffset": 0, "byteLength": 72},
                {"buffer": 0, "byteOffset": 72, "byteLength": 12},
                {"buffer": 0, "byteOffset": 84, "byteLength": 12},
                {"buffer": 0, "byteOffset": 96, "byteLength": 4}
            ],
            "buffers": [{"byteLength": 100}]
        });
        (json, bin)
    }

    #[test]
    fn vertex_map_welds_and_expands() {
        let (json, bin) = welded();
        let d = stream_descriptors(&json).unwrap().remove(0);
        assert_eq!(d.vertex_map, Some(2));
        assert_eq!(d.vertex_count, 4);
        assert_eq!(d.gltf_vertex_count, 6);
        assert_eq!(d.first_frame, 1);
        let m = read_stream_mesh(&json, &[&bin], &d).unwrap();
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.gltf_triangles, vec![[0, 1, 2], [3, 4, 5]]);
        assert_eq!(m.positions[3], [0., 1., 0.]);
        assert_eq!(m.gltf_vertex_count(), 6);
        let codec = [[0., 0., 1.], [1., 0., 1.], [1., 1., 1.], [0., 1., 1.]];
        let g = m.expand(&codec).unwrap();
        assert_eq!(g[3], codec[0]);
        assert_eq!(g[4], codec[2]);
        assert_eq!(g[5], codec[3]);
        assert!(m.expand(&codec[..3]).is_err());
        let mut out = vec![[0f32; 3]; 5];
        assert!(
            expand_positions(&codec, m.vertex_map.as_ref().unwrap().indices(), &mut out).is_err()
        );
    }

    #[test]
    fn hostile_vertex_maps() {
        // values: out of range, a codec vertex nobody maps
        for (k, bad) in [(0usize, 4u16), (5, 1), (3, 0xffff)] {
            let (json, mut bin) = welded();
            bin[84 + 2 * k..86 + 2 * k].copy_from_slice(&bad.to_le_bytes());
            let d = stream_descriptors(&json).unwrap().remove(0);
            let e = read_stream_mesh(&json, &[&bin], &d).unwrap_err();
            assert!(
                matches!(
                    e,
                    DecodeError::BadValue {
                        what: "vertexMap",
                        ..
                    }
                ),
                "{e}"
            );
        }
        // JSON-level: wrong type, component type, count, vertexCount, index, firstFrame
        let cases: Vec<(&str, &str, Value)> = vec![
            ("acc", "type", json!("VEC2")),
            ("acc", "componentType", json!(5121)),
            ("acc", "componentType", json!(5126)),
            ("acc", "count", json!(5)),
            ("acc", "count", json!(u64::MAX)),
            ("stream", "vertexCount", json!(7)),
            ("stream", "vertexCount", json!(0)),
            ("stream", "vertexMap", json!(3)),
            ("stream", "vertexMap", json!(-1)),
            ("stream", "firstFrame", json!(3)),
            ("stream", "firstFrame", json!("one")),
        ];
        for (what, key, value) in cases {
            let (mut json, _) = welded();
            if what == "acc" {
                json["accessors"][2][key] = value.clone();
            } else {
                json["extensions"][EXTENSION_NAME]["streams"][0][key] = value.clone();
            }
            assert!(
                stream_descriptors(&json).is_err(),
                "{what}.{key} = {value} accepted"
            );
        }
        // the map's accessor past its view, sparse, normalized
        for (key, value) in [
            ("byteOffset", json!(4)),
            ("sparse", json!({"count": 1})),
            ("normalized", json!(true)),
        ] {
            let (mut json, bin) = welded();
            json["accessors"][2][key] = value;
            if let Ok(d) = stream_descriptors(&json) {
                assert!(read_stream_mesh(&json, &[&bin], &d[0]).is_err(), "{key}");
            }
        }
        // a map with fewer codec vertices than 1 or more than glTF vertices: VertexMap::new
        assert!(VertexMap::new(vec![0, 0], 0).is_err());
        assert!(VertexMap::new(vec![0, 1], 3).is_err());
        assert!(VertexMap::new(vec![0, 1, 1], 2).is_ok());
    }

    #[test]
    fn mutated_vertex_map_never_panics() {
        let (json, bin) = welded();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..3000 {
            let mut b = bin.clone();
            for _ in 0..3 {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let pos = 84 + (state % 12) as usize;
                b[pos] = (state >> 40) as u8;
            }
            let d = stream_descriptors(&json).unwrap().remove(0);
            if let Ok(m) = read_stream_mesh(&json, &[&b], &d) {
                let map = m.vertex_map.as_ref().unwrap();
                assert!(map
                    .indices()
                    .iter()
                    .all(|&c| (c as usize) < map.codec_count()));
                m.expand(&m.positions).unwrap();
            }
        }
    }
}
