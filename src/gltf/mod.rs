//! The converter's glTF layer. Reading a document's bytes (GLB framing, buffers under the one
//! URI policy, accessors) is the decoder crate's [`sac_decoder::gltf`], shared with `verify`,
//! `decode` and the engine API; here are the checks that make a whole document safe to bake and
//! copy ([`validate`]).

pub mod compact;
pub mod meshopt;
pub mod refs;
pub mod validate;

pub use validate::InvalidDocument;

use std::io::Read;
use std::path::Path;

/// Largest glTF / GLB file read (1 GiB); external buffers have their own caps
/// ([`sac_decoder::gltf::MAX_TOTAL_BUFFER_BYTES`]).
pub const MAX_ASSET_FILE_BYTES: u64 = 1 << 30;

/// Read the asset file `path` named on the command line or by the API: a regular file (not a
/// FIFO, device or folder, which could block or never end) of at most
/// [`MAX_ASSET_FILE_BYTES`]. The message names the path.
pub fn read_asset_file(path: &Path) -> Result<Vec<u8>, String> {
    let shown = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("{shown}: {e}"))?;
    if !meta.is_file() {
        return Err(format!("{shown}: not a regular file"));
    }
    if meta.len() > MAX_ASSET_FILE_BYTES {
        return Err(format!(
            "{shown}: {} bytes, more than the limit of {MAX_ASSET_FILE_BYTES}",
            meta.len()
        ));
    }
    let file = std::fs::File::open(path).map_err(|e| format!("{shown}: {e}"))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(MAX_ASSET_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("{shown}: {e}"))?;
    if bytes.len() as u64 > MAX_ASSET_FILE_BYTES {
        return Err(format!("{shown}: more than {MAX_ASSET_FILE_BYTES} bytes"));
    }
    Ok(bytes)
}

/// The files a conversion of the asset `path` reads: the asset itself and every external buffer
/// and image its JSON names that the URI policy lets through (the others are refused when they
/// are read). An output must be none of them.
pub fn asset_files(path: &Path) -> Result<Vec<std::path::PathBuf>, String> {
    let bytes = read_asset_file(path)?;
    let json = if bytes.starts_with(b"glTF") {
        sac_decoder::gltf::parse_glb(&bytes)
            .map_err(|e| format!("{}: {e}", path.display()))?
            .0
    } else {
        serde_json::from_slice(&bytes).map_err(|e| format!("{}: glTF JSON: {e}", path.display()))?
    };
    Ok(referenced_files(path, &json))
}

/// [`asset_files`] for a document already read from `path`.
pub fn referenced_files(path: &Path, json: &serde_json::Value) -> Vec<std::path::PathBuf> {
    let mut files = vec![path.to_path_buf()];
    let Ok(folder) = sac_decoder::gltf::AssetFolder::of_file(path) else {
        return files;
    };
    for key in ["buffers", "images"] {
        let entries = json.get(key).and_then(serde_json::Value::as_array);
        for e in entries.into_iter().flatten() {
            let uri = e.get("uri").and_then(serde_json::Value::as_str);
            if let Some(p) = uri.and_then(|u| folder.path_of(u).ok()) {
                files.push(p);
            }
        }
    }
    files
}
