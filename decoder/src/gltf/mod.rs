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

mod accessor;
mod extension;
mod glb;
#[cfg(not(target_arch = "wasm32"))]
pub mod meshopt;
#[cfg(test)]
mod tests;
mod uri;
mod vertex_map;

pub use accessor::{buffer_view_bytes, read_base_mesh};
pub use extension::{
    stream_descriptors, FrameInterpolation, NormalSource, StreamDesc, EXTENSION_NAME,
};
pub use glb::parse_glb;
pub use uri::{
    decode_data_uri, is_meshopt_fallback, percent_decode, resolve_buffers, resolve_buffers_in,
    AssetFolder, BufferData, MAX_DATA_URI_BYTES, MAX_IMAGE_BYTES, MAX_TOTAL_BUFFER_BYTES,
    URI_SHOWN,
};
pub use vertex_map::{expand_positions, read_stream_mesh, read_vertex_map, StreamMesh, VertexMap};

/// Base-mesh positions and triangles of a primitive.
pub type BaseMesh = (Vec<[f32; 3]>, Vec<[u32; 3]>);

pub(crate) fn array_len(json: &Value, key: &str) -> usize {
    json.get(key)
        .and_then(Value::as_array)
        .map(Vec::len)
        .unwrap_or(0)
}

pub(crate) fn get_index(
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

pub(crate) fn get_u64(obj: &Value, key: &'static str) -> Result<Option<u64>, DecodeError> {
    match obj.get(key) {
        None => Ok(None),
        Some(v) => v
            .as_u64()
            .map(Some)
            .ok_or_else(|| DecodeError::Json(format!("\"{key}\" is not a non-negative integer"))),
    }
}

pub(crate) fn to_usize(v: u64, what: &'static str) -> Result<usize, DecodeError> {
    usize::try_from(v).map_err(|_| DecodeError::BadCount {
        what,
        value: v,
        limit: usize::MAX as u64,
    })
}
