//! Where a document's buffers and images come from: the GLB BIN chunk, `data:` URIs, and files
//! beside the asset under one URI policy ([`AssetFolder`]).
//!
//! The policy, for every URI that is not `data:`: a relative reference that, percent-decoded and
//! resolved (symbolic links included), names a regular file inside the asset's own folder, read
//! with a size cap (a buffer's declared `byteLength`, an image's [`MAX_IMAGE_BYTES`]). Absolute
//! paths, schemes, `..` that climbs out of the folder, links that leave it, devices, FIFOs and
//! directories are refused. A refusal names the URI (cut to [`URI_SHOWN`] characters) and never
//! says whether the target exists or how large it is, so a converter run on uploads cannot be
//! used to probe the machine's files.

use super::get_u64;
use crate::DecodeError;
use serde_json::Value;
#[cfg(not(target_arch = "wasm32"))]
use std::io::Read;
#[cfg(not(target_arch = "wasm32"))]
use std::path::Component;
use std::path::{Path, PathBuf};

/// Upper bound on decoded data-URI size (256 MiB), so a hostile URI cannot exhaust memory.
pub const MAX_DATA_URI_BYTES: usize = 256 << 20;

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
#[derive(Debug)]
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
///
/// `load(uri, byte_length)` reads an external file; [`resolve_buffers_in`] passes it the URI
/// policy. The sum of all declared `byteLength`s is capped at [`MAX_TOTAL_BUFFER_BYTES`] before
/// anything is read.
pub fn resolve_buffers<'a, F>(
    json: &Value,
    bin: Option<&'a [u8]>,
    mut load: F,
) -> Result<Vec<BufferData<'a>>, DecodeError>
where
    F: FnMut(&str, u64) -> Result<Vec<u8>, DecodeError>,
{
    let list = match json.get("buffers") {
        None => return Ok(Vec::new()),
        Some(Value::Array(a)) => a,
        Some(_) => return Err(DecodeError::Json("\"buffers\" is not an array".into())),
    };
    let mut declared_lengths = Vec::with_capacity(list.len().min(1024));
    for (i, b) in list.iter().enumerate() {
        if !b.is_object() {
            return Err(DecodeError::Json(format!("buffer {i} is not an object")));
        }
        let declared = get_u64(b, "byteLength")?
            .ok_or_else(|| DecodeError::Json(format!("buffer {i} has no byteLength")))?;
        declared_lengths.push(declared);
    }
    let total = declared_lengths
        .iter()
        .fold(0u64, |t, &d| t.saturating_add(d));
    if total > MAX_TOTAL_BUFFER_BYTES {
        return Err(DecodeError::BadCount {
            what: "total byteLength of the buffers",
            value: total,
            limit: MAX_TOTAL_BUFFER_BYTES,
        });
    }
    let mut out = Vec::with_capacity(list.len().min(1024));
    for (i, (b, &declared)) in list.iter().zip(&declared_lengths).enumerate() {
        let data = match b.get("uri") {
            None if i == 0 => BufferData::Borrowed(bin.ok_or(DecodeError::Truncated {
                what: "GLB BIN chunk",
                offset: 0,
            })?),
            // EXT_meshopt_compression's fallback buffer has no bytes anywhere: the views in it
            // are decoded from another buffer. Views the decoder reads are never compressed
            // (the converter leaves them raw), so an empty slice stands in for it.
            None if is_meshopt_fallback(b) => {
                out.push(BufferData::Borrowed(&[]));
                continue;
            }
            None => {
                return Err(DecodeError::Json(format!("buffer {i} has no uri")));
            }
            Some(Value::String(uri)) if uri.starts_with("data:") => {
                BufferData::Owned(decode_data_uri(uri)?)
            }
            Some(Value::String(uri)) => BufferData::Owned(load(uri, declared)?),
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

/// True for a buffer marked `extensions.EXT_meshopt_compression.fallback: true`.
pub fn is_meshopt_fallback(buffer: &Value) -> bool {
    // get() chains, not Value::pointer: the JSON pointer parser costs the wasm module 3 KB
    buffer
        .get("extensions")
        .and_then(|e| e.get("EXT_meshopt_compression"))
        .and_then(|e| e.get("fallback"))
        .and_then(Value::as_bool)
        .unwrap_or(false)
}

/// Upper bound on the sum of a document's declared buffer lengths (512 MiB): a small file
/// cannot make the reader allocate more.
pub const MAX_TOTAL_BUFFER_BYTES: u64 = 512 << 20;

/// Upper bound on one external image file (64 MiB).
pub const MAX_IMAGE_BYTES: u64 = 64 << 20;

/// How many characters of a refused URI an error message shows.
pub const URI_SHOWN: usize = 80;

/// [`resolve_buffers`] with external files read under the URI policy from `folder`
/// (`None`: every external reference is refused).
pub fn resolve_buffers_in<'a>(
    json: &Value,
    bin: Option<&'a [u8]>,
    folder: Option<&AssetFolder>,
) -> Result<Vec<BufferData<'a>>, DecodeError> {
    resolve_buffers(json, bin, |uri, len| match folder {
        Some(f) => f.read(uri, len, true),
        None => Err(refused(
            uri,
            "external file references are not allowed here",
        )),
    })
}

fn shown(uri: &str) -> String {
    let mut s: String = uri.chars().take(URI_SHOWN).collect();
    if s.len() < uri.len() {
        s.push('…');
    }
    s
}

fn refused(uri: &str, why: &str) -> DecodeError {
    DecodeError::BadValue {
        what: "uri",
        detail: format!("{:?}: {why}", shown(uri)),
    }
}

/// The one message for every refusal that depends on the file system, so that it reveals
/// nothing about files outside the folder (existence, kind or size).
#[cfg(not(target_arch = "wasm32"))]
const NOT_READABLE: &str = "not a readable regular file inside the asset's folder";

/// Strict percent-decoding of a URI path (RFC 3986): `%` must be followed by two hex digits and
/// the result must be UTF-8 without NUL.
pub fn percent_decode(uri: &str) -> Result<String, DecodeError> {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    let hex = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    while i < b.len() {
        if b[i] == b'%' {
            let pair = b
                .get(i + 1)
                .copied()
                .and_then(hex)
                .zip(b.get(i + 2).copied().and_then(hex));
            let Some((h, l)) = pair else {
                return Err(refused(uri, "malformed percent-encoding"));
            };
            out.push(h << 4 | l);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    let s = String::from_utf8(out).map_err(|_| refused(uri, "not UTF-8 once percent-decoded"))?;
    if s.contains('\0') {
        return Err(refused(uri, "contains NUL"));
    }
    Ok(s)
}

/// True if `uri` starts with a URI scheme (`http:`, `file:`, `C:` …).
#[cfg(not(target_arch = "wasm32"))]
fn has_scheme(uri: &str) -> bool {
    let Some(colon) = uri.find(':') else {
        return false;
    };
    let scheme = &uri[..colon];
    let mut chars = scheme.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '+' | '-' | '.'))
}

/// The folder an asset's external files must lie in (canonical: symbolic links resolved).
#[derive(Debug, Clone)]
pub struct AssetFolder {
    root: PathBuf,
}

// The file system exists only natively: in WebAssembly every external reference is refused,
// and the policy's code stays out of the module.
#[cfg(target_arch = "wasm32")]
impl AssetFolder {
    /// The folder `dir` (not checked: there is no file system).
    pub fn new(dir: &Path) -> Result<AssetFolder, DecodeError> {
        Ok(AssetFolder {
            root: dir.to_path_buf(),
        })
    }

    /// Always an error: there is no file system.
    pub fn path_of(&self, uri: &str) -> Result<PathBuf, DecodeError> {
        Err(refused(uri, "external files cannot be read in WebAssembly"))
    }

    /// Always an error: there is no file system.
    pub fn read(&self, uri: &str, _cap: u64, _exact: bool) -> Result<Vec<u8>, DecodeError> {
        self.path_of(uri).map(|_| Vec::new())
    }
}

impl AssetFolder {
    /// The folder of the asset file `file`.
    pub fn of_file(file: &Path) -> Result<AssetFolder, DecodeError> {
        AssetFolder::new(file.parent().unwrap_or(Path::new(".")))
    }

    /// The canonical folder.
    pub fn root(&self) -> &Path {
        &self.root
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl AssetFolder {
    /// The folder `dir` (an empty path means the current folder).
    pub fn new(dir: &Path) -> Result<AssetFolder, DecodeError> {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        let root = std::fs::canonicalize(dir).map_err(|e| DecodeError::BadValue {
            what: "asset folder",
            detail: format!("{}: {e}", dir.display()),
        })?;
        Ok(AssetFolder { root })
    }

    /// The file `uri` names, after the syntactic checks (no scheme, not absolute, `..` never
    /// above the folder) and the file-system ones (resolved inside the folder, a regular file).
    pub fn path_of(&self, uri: &str) -> Result<PathBuf, DecodeError> {
        if uri.starts_with("data:") {
            return Err(refused(uri, "a data: URI is not a file"));
        }
        if has_scheme(uri) {
            return Err(refused(
                uri,
                "only data: URIs and relative paths are allowed",
            ));
        }
        let decoded = percent_decode(uri)?;
        if decoded.starts_with('/') || decoded.contains('\\') {
            return Err(refused(uri, "not a relative path"));
        }
        let mut rel = PathBuf::new();
        for part in Path::new(&decoded).components() {
            match part {
                Component::Normal(p) => rel.push(p),
                Component::CurDir => {}
                Component::ParentDir => {
                    if !rel.pop() {
                        return Err(refused(uri, "leaves the asset's folder"));
                    }
                }
                Component::RootDir | Component::Prefix(_) => {
                    return Err(refused(uri, "not a relative path"))
                }
            }
        }
        if rel.as_os_str().is_empty() {
            return Err(refused(uri, "names no file"));
        }
        let canonical =
            std::fs::canonicalize(self.root.join(&rel)).map_err(|_| refused(uri, NOT_READABLE))?;
        let inside = canonical.starts_with(&self.root);
        // Checked on the path before opening: opening a FIFO would block.
        let regular = std::fs::metadata(&canonical).is_ok_and(|m| m.is_file());
        if !inside || !regular {
            return Err(refused(uri, NOT_READABLE));
        }
        Ok(canonical)
    }

    /// Read the file `uri` names under the policy: at most `cap` bytes; with `exact` the file
    /// must hold at least `cap` bytes and exactly `cap` are returned (a buffer's `byteLength`),
    /// otherwise a larger file is refused (an image).
    pub fn read(&self, uri: &str, cap: u64, exact: bool) -> Result<Vec<u8>, DecodeError> {
        let path = self.path_of(uri)?;
        let file = std::fs::File::open(&path).map_err(|_| refused(uri, NOT_READABLE))?;
        let mut bytes = Vec::with_capacity(cap.min(1 << 24) as usize);
        file.take(cap.saturating_add(1))
            .read_to_end(&mut bytes)
            .map_err(|_| refused(uri, NOT_READABLE))?;
        let got = bytes.len() as u64;
        if exact {
            if got < cap {
                return Err(refused(
                    uri,
                    &format!("holds fewer bytes than its byteLength {cap}"),
                ));
            }
            bytes.truncate(cap as usize);
        } else if got > cap {
            return Err(refused(
                uri,
                &format!("larger than the limit of {cap} bytes"),
            ));
        }
        Ok(bytes)
    }
}
