//! The root `EXT_spectral_animation` extension's stream descriptors, validated against the
//! document they index into.

use super::{array_len, get_index, get_u64, to_usize};
use crate::DecodeError;
use serde_json::Value;

/// Name of the glTF extension this crate decodes.
pub const EXTENSION_NAME: &str = "EXT_spectral_animation";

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
    /// Optional `interpolation` (default [`FrameInterpolation::Step`]): how a client shows the
    /// time between two frames.
    pub interpolation: FrameInterpolation,
}

/// A stream's `interpolation` property (schema/README.md, "Playback").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameInterpolation {
    /// `"STEP"` (the default): frame `f` is shown from its time until the next frame's.
    #[default]
    Step,
    /// `"LINEAR"`: between two frames' times the positions are blended linearly (the frames
    /// are the keys of a source whose positions move linearly between them).
    Linear,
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
    let doc = Arrays {
        meshes: json.get("meshes").and_then(Value::as_array),
        nodes: array_len(json, "nodes"),
        views: array_len(json, "bufferViews"),
        accessors: array_len(json, "accessors"),
    };
    streams
        .iter()
        .enumerate()
        .map(|(i, s)| stream_descriptor(json, &doc, i, s))
        .collect()
}

/// The document arrays a descriptor indexes into.
struct Arrays<'a> {
    meshes: Option<&'a Vec<Value>>,
    nodes: usize,
    views: usize,
    accessors: usize,
}

/// Prefix a JSON error with the stream it is about.
// This and the descriptor's field readers below have one caller each: inlined into it, the
// wasm module is 3.7 KB smaller than with calls (web/build-wasm.sh).
#[inline(always)]
fn in_stream(i: usize) -> impl Fn(DecodeError) -> DecodeError {
    move |e| match e {
        DecodeError::Json(m) => DecodeError::Json(format!("stream {i}: {m}")),
        other => other,
    }
}

/// Descriptor `i`, validated against the document.
#[inline(always)]
fn stream_descriptor(
    json: &Value,
    doc: &Arrays,
    i: usize,
    s: &Value,
) -> Result<StreamDesc, DecodeError> {
    let ctx = in_stream(i);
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
    let n_meshes = doc.meshes.map(Vec::len).unwrap_or(0);
    let mesh = get_index(s, "mesh", true, n_meshes)
        .map_err(&ctx)?
        .unwrap_or(0);
    let prims = doc
        .meshes
        .and_then(|m| m.get(mesh))
        .and_then(|m| m.get("primitives"))
        .and_then(Value::as_array)
        .ok_or_else(|| DecodeError::Json(format!("stream {i}: mesh {mesh} has no primitives")))?;
    let primitive = get_index(s, "primitive", true, prims.len())
        .map_err(&ctx)?
        .unwrap_or(0);
    let node = get_index(s, "node", false, doc.nodes).map_err(&ctx)?;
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
    let buffer_view = get_index(s, "bufferView", true, doc.views)
        .map_err(&ctx)?
        .unwrap_or(0);
    let (frame_count, frame_rate) = frame_fields(s, i)?;
    let vertex_count = get_u64(s, "vertexCount")
        .map_err(&ctx)?
        .ok_or_else(|| DecodeError::Json(format!("stream {i}: missing \"vertexCount\"")))?;
    let vertex_count = to_usize(vertex_count, "vertexCount")?;
    let basis = basis_field(s, i)?;
    let prim = &prims[primitive];
    let gltf_vertex_count = position_count(json, doc, prim, i)?;
    let vertex_map = get_index(s, "vertexMap", false, doc.accessors).map_err(&ctx)?;
    let first_frame = to_usize(
        get_u64(s, "firstFrame").map_err(&ctx)?.unwrap_or(0),
        "firstFrame",
    )?;
    if first_frame >= frame_count {
        return Err(DecodeError::BadCount {
            what: "firstFrame (must be below frameCount)",
            value: first_frame as u64,
            limit: frame_count as u64,
        });
    }
    let gltf_vertex_count = gltf_vertex_count.ok_or_else(|| {
        DecodeError::Json(format!(
            "stream {i}: the primitive's POSITION accessor has no count"
        ))
    })?;
    let gltf_vertex_count = check_vertex_map(json, i, vertex_map, vertex_count, gltf_vertex_count)?;
    let normals = normals_field(s, prim, i)?;
    let interpolation = match s.get("interpolation") {
        None => FrameInterpolation::Step,
        Some(Value::String(v)) if v == "STEP" => FrameInterpolation::Step,
        Some(Value::String(v)) if v == "LINEAR" => FrameInterpolation::Linear,
        Some(other) => {
            return Err(DecodeError::BadValue {
                what: "interpolation",
                detail: format!("stream {i}: {other} (expected \"STEP\" or \"LINEAR\")"),
            })
        }
    };
    Ok(StreamDesc {
        name,
        mesh,
        primitive,
        node,
        buffer_view,
        frame_count,
        frame_rate,
        vertex_count,
        basis,
        vertex_map,
        gltf_vertex_count,
        first_frame,
        normals,
        interpolation,
    })
}

/// `frameCount` (≥ 1) and `frameRate` (finite, > 0 as an f32).
#[inline(always)]
fn frame_fields(s: &Value, i: usize) -> Result<(usize, f32), DecodeError> {
    let frame_count = get_u64(s, "frameCount")
        .map_err(in_stream(i))?
        .ok_or_else(|| DecodeError::Json(format!("stream {i}: missing \"frameCount\"")))?;
    if frame_count == 0 {
        return Err(DecodeError::BadCount {
            what: "frameCount",
            value: 0,
            limit: 1,
        });
    }
    let frame_count = to_usize(frame_count, "frameCount")?;
    let frame_rate = s
        .get("frameRate")
        .and_then(Value::as_f64)
        .ok_or_else(|| DecodeError::Json(format!("stream {i}: missing numeric \"frameRate\"")))?;
    let frame_rate_f32 = frame_rate as f32;
    if !(frame_rate_f32.is_finite() && frame_rate_f32 > 0.0) {
        return Err(DecodeError::BadValue {
            what: "frameRate",
            detail: format!("stream {i}: {frame_rate} (must be finite and > 0)"),
        });
    }
    Ok((frame_count, frame_rate_f32))
}

/// `basis`: `"derived"` or `"embedded"`.
#[inline(always)]
fn basis_field(s: &Value, i: usize) -> Result<String, DecodeError> {
    match s.get("basis").and_then(Value::as_str) {
        Some(b @ ("derived" | "embedded")) => Ok(b.to_string()),
        Some(other) => Err(DecodeError::BadValue {
            what: "basis",
            detail: format!("stream {i}: \"{other}\" (expected \"derived\" or \"embedded\")"),
        }),
        None => Err(DecodeError::Json(format!(
            "stream {i}: missing string \"basis\""
        ))),
    }
}

/// The `count` of the primitive's POSITION accessor (`None` when the accessor has none).
#[inline(always)]
fn position_count(
    json: &Value,
    doc: &Arrays,
    prim: &Value,
    i: usize,
) -> Result<Option<u64>, DecodeError> {
    let pos = prim
        .get("attributes")
        .and_then(|a| a.get("POSITION"))
        .and_then(Value::as_u64)
        .ok_or_else(|| {
            DecodeError::Json(format!("stream {i}: primitive has no POSITION attribute"))
        })?;
    if pos >= doc.accessors as u64 {
        return Err(DecodeError::BadCount {
            what: "POSITION accessor index",
            value: pos,
            limit: doc.accessors as u64,
        });
    }
    Ok(json["accessors"][pos as usize]
        .get("count")
        .and_then(Value::as_u64))
}

/// Without a `vertexMap`, `vertexCount` is the POSITION count; with one, the map is a SCALAR
/// UNSIGNED_SHORT / UNSIGNED_INT accessor of POSITION's count naming 1..=count codec vertices.
#[inline(always)]
fn check_vertex_map(
    json: &Value,
    i: usize,
    vertex_map: Option<usize>,
    vertex_count: usize,
    gltf_vertex_count: u64,
) -> Result<usize, DecodeError> {
    let gltf_vertex_count = to_usize(gltf_vertex_count, "POSITION count")?;
    let Some(a) = vertex_map else {
        if gltf_vertex_count != vertex_count {
            return Err(DecodeError::BadValue {
                what: "vertexCount",
                detail: format!(
                    "stream {i}: {vertex_count} but the primitive's POSITION count is {gltf_vertex_count}"
                ),
            });
        }
        return Ok(gltf_vertex_count);
    };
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
    Ok(gltf_vertex_count)
}

/// `normals`: `"computed"` (default) or `"morphTargets"`, which needs a primitive with a NORMAL
/// attribute, NORMAL morph targets and no POSITION target.
#[inline(always)]
fn normals_field(s: &Value, prim: &Value, i: usize) -> Result<NormalSource, DecodeError> {
    let normals = match s.get("normals") {
        None => NormalSource::Computed,
        Some(Value::String(v)) if v == "computed" => NormalSource::Computed,
        Some(Value::String(v)) if v == "morphTargets" => NormalSource::MorphTargets,
        Some(other) => {
            return Err(DecodeError::BadValue {
                what: "normals",
                detail: format!("stream {i}: {other} (expected \"computed\" or \"morphTargets\")"),
            })
        }
    };
    if normals == NormalSource::MorphTargets {
        let has_normal = prim
            .get("attributes")
            .and_then(|a| a.get("NORMAL"))
            .is_some();
        let targets = prim.get("targets").and_then(Value::as_array);
        let normal_targets = targets.is_some_and(|t| t.iter().any(|t| t.get("NORMAL").is_some()));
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
    Ok(normals)
}
