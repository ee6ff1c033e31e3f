//! A small glTF document builder on `serde_json` (one buffer, bufferViews and accessors appended
//! in order) and the encoders for GLB and `.gltf` (external `.bin` or data URI).
//!
//! Accessor `min`/`max` are written from the f32 values widened to f64, so the JSON numbers are
//! exactly the stored floats (the validator compares them bit for bit).

use super::{ContainerError, EXTENSION_NAME};
use crate::output::{self, OutputError};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// glTF enums used here.
pub const ARRAY_BUFFER: u32 = 34962;
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;
pub const FLOAT: u32 = 5126;
pub const UNSIGNED_SHORT: u32 = 5123;
pub const UNSIGNED_INT: u32 = 5125;

/// Which file layout to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputFormat {
    /// Binary glTF: JSON chunk + BIN chunk.
    Glb,
    /// `.gltf` JSON plus a `.bin` file next to it (same stem).
    GltfExternalBin,
    /// `.gltf` JSON with the buffer embedded as a base64 data URI.
    GltfDataUri,
}

impl OutputFormat {
    /// `.gltf` (any case) → [`OutputFormat::GltfExternalBin`]; anything else → GLB.
    pub fn from_path(path: &Path) -> OutputFormat {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("gltf") => OutputFormat::GltfExternalBin,
            _ => OutputFormat::Glb,
        }
    }
}

/// Accumulates one binary buffer and the JSON arrays that point into it.
#[derive(Debug, Clone)]
pub struct GltfBuilder {
    /// The root JSON object (without `buffers`, which [`GltfBuilder::finish`] adds).
    pub root: Map<String, Value>,
    /// The bytes of buffer 0.
    pub bin: Vec<u8>,
}

impl Default for GltfBuilder {
    fn default() -> Self {
        Self::new()
    }
}

fn f64s(v: &[f32]) -> Value {
    Value::Array(v.iter().map(|&x| json!(x as f64)).collect())
}

impl GltfBuilder {
    /// An empty document with `asset` filled in.
    pub fn new() -> GltfBuilder {
        let mut root = Map::new();
        root.insert(
            "asset".into(),
            json!({"version": "2.0", "generator": concat!("gltf-sac ", env!("CARGO_PKG_VERSION"))}),
        );
        GltfBuilder {
            root,
            bin: Vec::new(),
        }
    }

    fn array(&mut self, key: &str) -> &mut Vec<Value> {
        let v = self
            .root
            .entry(key.to_string())
            .or_insert_with(|| Value::Array(Vec::new()));
        if !v.is_array() {
            *v = Value::Array(Vec::new());
        }
        v.as_array_mut().expect("just made an array")
    }

    /// Append an object to a top-level array (`meshes`, `nodes`, ...) and return its index.
    pub fn push(&mut self, key: &str, value: Value) -> usize {
        let a = self.array(key);
        a.push(value);
        a.len() - 1
    }

    /// Append `bytes` as a new bufferView, 4-byte aligned, with an optional `target`.
    pub fn push_view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        let mut view = json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()});
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.push("bufferViews", view)
    }

    /// Append a tightly packed f32 VEC3 accessor (own bufferView) with exact min/max.
    pub fn push_vec3(&mut self, data: &[[f32; 3]], target: Option<u32>, min_max: bool) -> usize {
        let (bytes, lo, hi) = vec3_bytes(data);
        let view = self.push_view(&bytes, target);
        let mut acc = json!({"bufferView": view, "componentType": FLOAT, "count": data.len(), "type": "VEC3"});
        if min_max && !data.is_empty() {
            acc["min"] = f64s(&lo);
            acc["max"] = f64s(&hi);
        }
        self.push("accessors", acc)
    }

    /// Append an f32 SCALAR accessor (own bufferView, no target) with optional min/max.
    pub fn push_scalars(&mut self, data: &[f32], min_max: bool) -> usize {
        let mut bytes = Vec::with_capacity(data.len() * 4);
        for x in data {
            bytes.extend_from_slice(&x.to_le_bytes());
        }
        let view = self.push_view(&bytes, None);
        let mut acc = json!({"bufferView": view, "componentType": FLOAT, "count": data.len(), "type": "SCALAR"});
        if min_max && !data.is_empty() {
            let lo = data.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = data.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            acc["min"] = f64s(&[lo]);
            acc["max"] = f64s(&[hi]);
        }
        self.push("accessors", acc)
    }

    /// Append a triangle index accessor: u16 when `vertex_count <= 65535` (so the restart
    /// value 65535 never occurs), u32 otherwise.
    pub fn push_indices(&mut self, triangles: &[[u32; 3]], vertex_count: usize) -> usize {
        let small = vertex_count <= 65535;
        let mut bytes = Vec::with_capacity(triangles.len() * if small { 6 } else { 12 });
        for t in triangles {
            for &i in t {
                if small {
                    bytes.extend_from_slice(&(i as u16).to_le_bytes());
                } else {
                    bytes.extend_from_slice(&i.to_le_bytes());
                }
            }
        }
        let view = self.push_view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        let ct = if small { UNSIGNED_SHORT } else { UNSIGNED_INT };
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": ct, "count": triangles.len() * 3, "type": "SCALAR"}),
        )
    }

    /// Close the document: pad the buffer to 4 bytes and add `buffers[0]` (if any bytes).
    pub fn finish(mut self) -> (Value, Vec<u8>) {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        if !self.bin.is_empty() {
            let len = self.bin.len();
            self.root
                .insert("buffers".into(), json!([{"byteLength": len}]));
        }
        (Value::Object(self.root), self.bin)
    }
}

/// Little-endian f32 bytes of `data` (tightly packed VEC3) and its per-component min and max
/// (±∞ when empty), as glTF's POSITION accessor needs them.
pub fn vec3_bytes(data: &[[f32; 3]]) -> (Vec<u8>, [f32; 3], [f32; 3]) {
    let mut bytes = Vec::with_capacity(data.len() * 12);
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in data {
        for c in 0..3 {
            bytes.extend_from_slice(&p[c].to_le_bytes());
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    (bytes, lo, hi)
}

/// Add `EXT_spectral_animation` to `extensionsUsed` of a document (once).
pub fn mark_extension_used(root: &mut Value) -> Result<(), ContainerError> {
    let obj = root
        .as_object_mut()
        .ok_or_else(|| ContainerError::InvalidInput("glTF root is not an object".into()))?;
    let used = obj
        .entry("extensionsUsed")
        .or_insert_with(|| Value::Array(Vec::new()));
    let arr = used
        .as_array_mut()
        .ok_or_else(|| ContainerError::InvalidInput("extensionsUsed is not an array".into()))?;
    if !arr.iter().any(|v| v.as_str() == Some(EXTENSION_NAME)) {
        arr.push(json!(EXTENSION_NAME));
    }
    Ok(())
}

const GLB_MAGIC: u32 = 0x4654_6C67;
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// Encode a document as GLB. `bin` is buffer 0 (it must have no `uri`); empty `bin` writes no
/// BIN chunk.
pub fn encode_glb(json: &Value, bin: &[u8]) -> Result<Vec<u8>, ContainerError> {
    let mut j = serde_json::to_vec(json).map_err(|e| ContainerError::Json(e.to_string()))?;
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let bin_padded = bin.len().div_ceil(4) * 4;
    let total = 12u64
        + 8
        + j.len() as u64
        + if bin.is_empty() {
            0
        } else {
            8 + bin_padded as u64
        };
    if total > u32::MAX as u64 {
        return Err(ContainerError::TooLarge(format!(
            "GLB would be {total} bytes (limit 4 GiB); write .gltf instead"
        )));
    }
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(&GLB_MAGIC.to_le_bytes());
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&j);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin_padded as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(bin);
        out.resize(total as usize, 0);
    }
    Ok(out)
}

/// `bytes` as a glTF buffer `data:` URI (`application/octet-stream`, base64).
pub fn data_uri(bytes: &[u8]) -> String {
    format!("data:application/octet-stream;base64,{}", base64(bytes))
}

fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        s.push(T[(n >> 18) as usize & 63] as char);
        s.push(T[(n >> 12) as usize & 63] as char);
        s.push(if c.len() > 1 {
            T[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        s.push(if c.len() > 2 {
            T[n as usize & 63] as char
        } else {
            '='
        });
    }
    s
}

/// An output error as the container layer reports it: I/O on the output path.
fn output_err(e: OutputError) -> ContainerError {
    ContainerError::Io {
        path: e.path().to_path_buf(),
        source: std::io::Error::new(e.io_kind(), e.detail()),
    }
}

/// Write a document (JSON root + buffer 0 bytes) to `path` in `format`. For
/// [`OutputFormat::GltfExternalBin`] the buffer goes to `<stem>.bin` beside `path`. Files are
/// written by [`crate::output`]: each to an exclusively created temporary, then renamed, the
/// `.bin` before the `.gltf`; a failed run leaves existing files as they were and no partial
/// output. Whether a target is one of the inputs is the caller's check
/// ([`crate::output::check_distinct`]).
pub fn write_document(
    path: &Path,
    json: &Value,
    bin: &[u8],
    format: OutputFormat,
) -> Result<(), ContainerError> {
    if format == OutputFormat::Glb {
        return output::write_atomic(path, &encode_glb(json, bin)?).map_err(output_err);
    }
    let mut json = json.clone();
    let mut sidecar: Option<PathBuf> = None;
    if !bin.is_empty() {
        let uri = if format == OutputFormat::GltfDataUri {
            data_uri(bin)
        } else {
            let bin_path = output::bin_sidecar(path)
                .filter(|b| b != path)
                .ok_or_else(|| {
                    ContainerError::InvalidInput(format!(
                        "cannot derive a .bin name distinct from {}",
                        path.display()
                    ))
                })?;
            let name = bin_path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or_default()
                .to_string();
            sidecar = Some(bin_path);
            name
        };
        let b0 = json
            .get_mut("buffers")
            .and_then(|b| b.get_mut(0))
            .ok_or_else(|| {
                ContainerError::InvalidInput("document has bytes but no buffers[0]".into())
            })?;
        b0["uri"] = json!(uri);
    }
    let text = serde_json::to_vec_pretty(&json).map_err(|e| ContainerError::Json(e.to_string()))?;
    match &sidecar {
        Some(b) => output::write_files(&[(b, bin), (path, &text)]),
        None => output::write_atomic(path, &text),
    }
    .map_err(output_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_decoder() {
        for n in 0..10 {
            let bytes: Vec<u8> = (0..n).map(|i| (i * 37 + 5) as u8).collect();
            let uri = format!("data:;base64,{}", base64(&bytes));
            assert_eq!(sac_decoder::gltf::decode_data_uri(&uri).unwrap(), bytes);
        }
        assert_eq!(base64(b"Man"), "TWFu");
        assert_eq!(base64(b"Ma"), "TWE=");
    }

    #[test]
    fn glb_round_trip() {
        let mut b = GltfBuilder::new();
        b.push_view(b"abcde", None);
        let (json, bin) = b.finish();
        let glb = encode_glb(&json, &bin).unwrap();
        assert_eq!(glb.len() % 4, 0);
        let (j, bin2) = sac_decoder::gltf::parse_glb(&glb).unwrap();
        assert_eq!(j, json);
        assert_eq!(&bin2.unwrap()[..5], b"abcde");
    }
}
