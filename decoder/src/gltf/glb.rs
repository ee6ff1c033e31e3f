//! The GLB container: a 12-byte header, a JSON chunk and an optional BIN chunk.

use crate::DecodeError;
use serde_json::Value;

pub(super) const GLB_MAGIC: u32 = 0x4654_6C67; // "glTF"
pub(super) const CHUNK_JSON: u32 = 0x4E4F_534A; // "JSON"
pub(super) const CHUNK_BIN: u32 = 0x004E_4942; // "BIN\0"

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
