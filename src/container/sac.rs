//! The SAC container: base mesh primitive + one opaque bufferView per compressed clip,
//! described by the root `extensions.EXT_spectral_animation.streams[]` (schema/README.md).

use super::document::{
    mark_extension_used, write_document, GltfBuilder, OutputFormat, ARRAY_BUFFER,
};
use super::{invalid, validate_mesh, ContainerError, StreamRecord, EXTENSION_NAME};
use sac_decoder::gltf::{self as dgltf, StreamDesc};
use sac_decoder::normals::vertex_normals;
use serde_json::{json, Value};
use std::path::Path;

/// Where a stream's animation applies inside the document.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamTarget {
    /// Index into `meshes`.
    pub mesh: usize,
    /// Index into that mesh's `primitives`.
    pub primitive: usize,
    /// The node instantiating the mesh, if any (recommended).
    pub node: Option<usize>,
    /// Accessor of the stream's `vertexMap` (welded streams; the record's `vertex_count` is
    /// then the codec vertex count), or None.
    pub vertex_map: Option<usize>,
    /// The stream's `firstFrame` (written when > 0).
    pub first_frame: usize,
    /// The stream's `normals` (written when not the default, computed).
    pub normals: dgltf::NormalSource,
    /// The stream's `interpolation` (written when not the default, STEP).
    pub interpolation: dgltf::FrameInterpolation,
}

impl Default for StreamTarget {
    /// Mesh 0, primitive 0, node 0: the layout [`write_sac`] produces.
    fn default() -> Self {
        StreamTarget {
            mesh: 0,
            primitive: 0,
            node: Some(0),
            vertex_map: None,
            first_frame: 0,
            normals: dgltf::NormalSource::Computed,
            interpolation: dgltf::FrameInterpolation::Step,
        }
    }
}

/// A document holding just the base mesh: POSITION (+min/max), NORMAL (area-weighted, unit),
/// indices, mode TRIANGLES, mesh 0 / node 0 / scene 0. Used by [`write_sac`] and the morph
/// export.
pub(crate) fn base_mesh_builder(
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    mesh_name: &str,
) -> Result<GltfBuilder, ContainerError> {
    validate_mesh(base, triangles)?;
    let normals = vertex_normals(base, triangles);
    let mut b = GltfBuilder::new();
    let pos = b.push_vec3(base, Some(ARRAY_BUFFER), true);
    let nrm = b.push_vec3(&normals, Some(ARRAY_BUFFER), false);
    let idx = b.push_indices(triangles, base.len());
    b.push(
        "meshes",
        json!({
            "name": mesh_name,
            "primitives": [{
                "attributes": {"POSITION": pos, "NORMAL": nrm},
                "indices": idx,
                "mode": 4
            }]
        }),
    );
    b.push("nodes", json!({"name": mesh_name, "mesh": 0}));
    b.push("scenes", json!({"nodes": [0]}));
    b.root.insert("scene".into(), json!(0));
    Ok(b)
}

fn check_record(i: usize, s: &StreamRecord) -> Result<(), ContainerError> {
    if s.bytes.is_empty() {
        return Err(invalid(format!("stream {i} ({:?}) has no bytes", s.name)));
    }
    if s.frame_count == 0 {
        return Err(invalid(format!(
            "stream {i} ({:?}) has frameCount 0",
            s.name
        )));
    }
    if !(s.frame_rate.is_finite() && s.frame_rate > 0.0) {
        return Err(invalid(format!(
            "stream {i} ({:?}) has frame rate {} (must be finite and > 0)",
            s.name, s.frame_rate
        )));
    }
    if s.vertex_count == 0 {
        return Err(invalid(format!(
            "stream {i} ({:?}) has vertexCount 0",
            s.name
        )));
    }
    Ok(())
}

/// Append compressed streams to an existing document whose buffer 0 is `bin` (the GLB BIN
/// chunk; `buffers[0]` must have no `uri`, or no buffers may exist yet). Each stream gets its
/// own 4-byte aligned bufferView (no target, no byteStride); descriptors are appended to
/// `extensions.EXT_spectral_animation.streams` and the extension is added to `extensionsUsed`
/// (never `extensionsRequired`). Targets are checked against the document: the mesh and
/// primitive exist, the node instantiates the mesh, and `vertex_count` equals the primitive's
/// POSITION count.
pub fn add_streams(
    json: &mut Value,
    bin: &mut Vec<u8>,
    streams: &[(StreamRecord, StreamTarget)],
) -> Result<(), ContainerError> {
    if !json.is_object() {
        return Err(invalid("glTF root is not an object"));
    }
    if streams.is_empty() {
        return Ok(()); // no extension object: the schema requires at least one stream
    }
    // Validate first, so a failure leaves the document untouched.
    for (i, (s, t)) in streams.iter().enumerate() {
        check_record(i, s)?;
        check_target(json, i, s, t)?;
    }
    match json.get("buffers").and_then(|b| b.get(0)) {
        None => {}
        Some(b0) if b0.get("uri").is_none() => {}
        Some(_) => {
            return Err(invalid(
                "buffers[0] has a uri; streams go into the GLB buffer",
            ))
        }
    }

    let root = json.as_object_mut().expect("checked above");
    let mut descs = Vec::with_capacity(streams.len());
    for (s, t) in streams {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let offset = bin.len();
        bin.extend_from_slice(&s.bytes);
        let views = root
            .entry("bufferViews")
            .or_insert_with(|| Value::Array(Vec::new()))
            .as_array_mut()
            .ok_or_else(|| invalid("bufferViews is not an array"))?;
        views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": s.bytes.len()}));
        let view = views.len() - 1;
        descs.push(descriptor(s, t, view));
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    match root.get_mut("buffers").and_then(|b| b.get_mut(0)) {
        Some(b0) => b0["byteLength"] = json!(bin.len()),
        None => {
            root.insert("buffers".into(), json!([{"byteLength": bin.len()}]));
        }
    }
    let exts = root
        .entry("extensions")
        .or_insert_with(|| json!({}))
        .as_object_mut()
        .ok_or_else(|| invalid("extensions is not an object"))?;
    let ext = exts
        .entry(EXTENSION_NAME)
        .or_insert_with(|| json!({"streams": []}));
    let list = ext
        .get_mut("streams")
        .and_then(Value::as_array_mut)
        .ok_or_else(|| invalid("existing EXT_spectral_animation has no streams array"))?;
    list.extend(descs);
    mark_extension_used(json)
}

/// Stream `i`'s target exists in `json` and agrees with the record: the node instantiates the
/// mesh, `vertex_count` is the primitive's POSITION count (or fits the vertex map), and
/// `first_frame` is below the frame count.
fn check_target(
    json: &Value,
    i: usize,
    s: &StreamRecord,
    t: &StreamTarget,
) -> Result<(), ContainerError> {
    let prim = json
        .get("meshes")
        .and_then(|m| m.get(t.mesh))
        .and_then(|m| m.get("primitives"))
        .and_then(|p| p.get(t.primitive))
        .ok_or_else(|| {
            invalid(format!(
                "stream {i}: mesh {} primitive {} does not exist",
                t.mesh, t.primitive
            ))
        })?;
    if let Some(node) = t.node {
        let m = json
            .get("nodes")
            .and_then(|n| n.get(node))
            .and_then(|n| n.get("mesh"))
            .and_then(Value::as_u64);
        if m != Some(t.mesh as u64) {
            return Err(invalid(format!(
                "stream {i}: node {node} does not instantiate mesh {}",
                t.mesh
            )));
        }
    }
    let count = prim
        .get("attributes")
        .and_then(|a| a.get("POSITION"))
        .and_then(Value::as_u64)
        .and_then(|a| {
            json.get("accessors")?
                .get(a as usize)?
                .get("count")?
                .as_u64()
        });
    match t.vertex_map {
        None if count != Some(s.vertex_count as u64) => {
            return Err(invalid(format!(
                "stream {i}: vertexCount {} but the primitive's POSITION count is {:?}",
                s.vertex_count, count
            )));
        }
        None => {}
        Some(a) => {
            let acc = json.get("accessors").and_then(|x| x.get(a));
            let map_count = acc.and_then(|x| x.get("count")).and_then(Value::as_u64);
            if map_count.is_none() || map_count != count {
                return Err(invalid(format!(
                    "stream {i}: vertexMap accessor {a} has count {map_count:?}, the primitive's POSITION count is {count:?}"
                )));
            }
            if s.vertex_count as u64 > map_count.unwrap_or(0) {
                return Err(invalid(format!(
                    "stream {i}: vertexCount {} codec vertices for {map_count:?} glTF vertices",
                    s.vertex_count
                )));
            }
        }
    }
    if t.first_frame >= s.frame_count {
        return Err(invalid(format!(
            "stream {i}: firstFrame {} not below frameCount {}",
            t.first_frame, s.frame_count
        )));
    }
    Ok(())
}
/// The extension's descriptor of record `s` at `t`, its bytes in buffer view `view`.
fn descriptor(s: &StreamRecord, t: &StreamTarget, view: usize) -> Value {
    let mut d = json!({
        "name": s.name,
        "mesh": t.mesh,
        "primitive": t.primitive,
        "bufferView": view,
        "frameCount": s.frame_count,
        "frameRate": s.frame_rate as f64,
        "vertexCount": s.vertex_count,
        "basis": s.basis.as_str(),
    });
    if let Some(n) = t.node {
        d["node"] = json!(n);
    }
    if let Some(a) = t.vertex_map {
        d["vertexMap"] = json!(a);
    }
    if t.first_frame > 0 {
        d["firstFrame"] = json!(t.first_frame);
    }
    if t.normals == dgltf::NormalSource::MorphTargets {
        d["normals"] = json!("morphTargets");
    }
    if t.interpolation == dgltf::FrameInterpolation::Linear {
        d["interpolation"] = json!("LINEAR");
    }
    if let Some(x) = &s.extras {
        d["extras"] = x.clone();
    }
    d
}

fn sac_document(
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    streams: &[StreamRecord],
) -> Result<(Value, Vec<u8>), ContainerError> {
    let (mut json, mut bin) = base_mesh_builder(base, triangles, "base")?.finish();
    let placed: Vec<(StreamRecord, StreamTarget)> = streams
        .iter()
        .map(|s| (s.clone(), StreamTarget::default()))
        .collect();
    add_streams(&mut json, &mut bin, &placed)?;
    Ok((json, bin))
}

/// The SAC file for one base mesh and its clips, as GLB bytes.
pub fn to_glb_bytes(
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    streams: &[StreamRecord],
) -> Result<Vec<u8>, ContainerError> {
    let (json, bin) = sac_document(base, triangles, streams)?;
    super::document::encode_glb(&json, &bin)
}

/// Write the SAC file: GLB, or `.gltf` + `<stem>.bin` when `path` ends in `.gltf`.
/// Every stream applies to mesh 0 / primitive 0 / node 0.
pub fn write_sac(
    path: &Path,
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    streams: &[StreamRecord],
) -> Result<(), ContainerError> {
    let (json, bin) = sac_document(base, triangles, streams)?;
    write_document(path, &json, &bin, OutputFormat::from_path(path))
}

/// A container read back from disk (GLB or .gltf with external / data-URI buffers).
#[derive(Debug, Clone)]
pub struct SacFile {
    pub json: Value,
    pub buffers: Vec<Vec<u8>>,
    pub streams: Vec<StreamDesc>,
}

impl SacFile {
    /// Parse GLB or .gltf bytes; `dir` resolves external buffer URIs (None: reject them).
    pub fn from_bytes(bytes: &[u8], dir: Option<&Path>) -> Result<SacFile, ContainerError> {
        let (json, bin) = if bytes.starts_with(b"glTF") {
            dgltf::parse_glb(bytes)?
        } else {
            let v: Value = serde_json::from_slice(bytes).map_err(|e| {
                ContainerError::Decode(sac_decoder::DecodeError::Json(e.to_string()))
            })?;
            (v, None)
        };
        let folder = dir.map(dgltf::AssetFolder::new).transpose()?;
        let mut buffers = dgltf::resolve_buffers_in(&json, bin, folder.as_ref())?
            .into_iter()
            .map(|b| b.as_slice().to_vec())
            .collect();
        // EXT_meshopt_compression views (the converter's static data) decoded into buffer 0
        let mut json = json;
        crate::gltf::meshopt::decompress(&mut json, &mut buffers)
            .map_err(ContainerError::InvalidInput)?;
        let streams = dgltf::stream_descriptors(&json)?;
        Ok(SacFile {
            json,
            buffers,
            streams,
        })
    }

    fn slices(&self) -> Vec<&[u8]> {
        self.buffers.iter().map(Vec::as_slice).collect()
    }

    /// The bytes of stream `i`.
    pub fn stream_bytes(&self, i: usize) -> Result<&[u8], ContainerError> {
        let d = self
            .streams
            .get(i)
            .ok_or_else(|| invalid(format!("no stream {i}")))?;
        let slices = self.slices();
        Ok(dgltf::buffer_view_bytes(
            &self.json,
            &slices,
            d.buffer_view,
        )?)
    }

    /// The base mesh (positions, triangles) of mesh / primitive.
    pub fn base_mesh(
        &self,
        mesh: usize,
        primitive: usize,
    ) -> Result<sac_decoder::gltf::BaseMesh, ContainerError> {
        Ok(dgltf::read_base_mesh(
            &self.json,
            &self.slices(),
            mesh,
            primitive,
        )?)
    }
}

/// Read a SAC container (GLB or .gltf) from disk.
pub fn read_sac(path: &Path) -> Result<SacFile, ContainerError> {
    let bytes = crate::gltf::read_asset_file(path).map_err(ContainerError::InvalidInput)?;
    SacFile::from_bytes(&bytes, Some(path.parent().unwrap_or(Path::new("."))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::container::BasisMode;

    fn quad() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        (
            vec![[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    fn rec(bytes: &[u8]) -> StreamRecord {
        StreamRecord {
            name: "c".into(),
            bytes: bytes.to_vec(),
            frame_count: 2,
            frame_rate: 30.0,
            vertex_count: 4,
            basis: BasisMode::Derived,
            extras: None,
        }
    }

    #[test]
    fn rejects_bad_input() {
        let (p, t) = quad();
        assert!(to_glb_bytes(&p, &[[0, 1, 4]], &[]).is_err());
        assert!(to_glb_bytes(&[], &t, &[]).is_err());
        assert!(to_glb_bytes(&[[f32::NAN, 0., 0.]; 4], &t, &[]).is_err());
        assert!(to_glb_bytes(&p, &t, &[rec(b"")]).is_err());
        let mut r = rec(b"x");
        r.vertex_count = 5;
        let e = to_glb_bytes(&p, &t, &[r]).unwrap_err();
        assert!(e.to_string().contains("vertexCount 5"), "{e}");
        let mut r = rec(b"x");
        r.frame_rate = 0.0;
        assert!(to_glb_bytes(&p, &t, &[r]).is_err());
    }

    #[test]
    fn streams_are_aligned_and_readable() {
        let (p, t) = quad();
        let glb = to_glb_bytes(&p, &t, &[rec(b"abc"), rec(b"defgh")]).unwrap();
        let f = SacFile::from_bytes(&glb, None).unwrap();
        assert_eq!(f.streams.len(), 2);
        assert_eq!(f.stream_bytes(0).unwrap(), b"abc");
        assert_eq!(f.stream_bytes(1).unwrap(), b"defgh");
        for s in &f.streams {
            let off = f.json["bufferViews"][s.buffer_view]["byteOffset"]
                .as_u64()
                .unwrap();
            assert_eq!(off % 4, 0);
        }
        assert_eq!(f.base_mesh(0, 0).unwrap(), (p, t));
    }
}
