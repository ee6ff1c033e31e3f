//! Reading a glTF 2.0 document for baking: the container (`.glb`, `.gltf` with `data:` URIs or
//! external `.bin` files beside it), accessors of every component type (normalized or not, with
//! `byteStride`, sparse with and without a base buffer view, KHR_mesh_quantization), mesh
//! primitives and animation samplers.
//!
//! Built on `serde_json` and the decoder crate's hostile-input-safe helpers
//! ([`sac_decoder::gltf::parse_glb`], [`sac_decoder::gltf::resolve_buffers`]); the `gltf` crate
//! is not used because it rejects KHR_mesh_quantization data and unknown required extensions.
//! Every index, offset and count is checked; a broken file gives a [`BakeError`] naming the
//! object ("accessor 7: ..."), never a panic.

mod accessor;

pub use accessor::AccessorData;
use sac_decoder::gltf::AssetFolder;
use serde_json::Value;
use std::fmt;

/// Why a document could not be read or baked. The message names the glTF object at fault.
#[derive(Debug, Clone, PartialEq)]
pub struct BakeError(pub String);

impl fmt::Display for BakeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BakeError {}

impl From<sac_decoder::DecodeError> for BakeError {
    fn from(e: sac_decoder::DecodeError) -> Self {
        BakeError(e.to_string())
    }
}

pub(crate) fn err<T>(msg: impl Into<String>) -> Result<T, BakeError> {
    Err(BakeError(msg.into()))
}

/// Compression extensions whose data this reader cannot decode (EXT_meshopt_compression is
/// decoded on reading, [`crate::gltf::meshopt::decompress`]).
const COMPRESSION_EXTENSIONS: [&str; 1] = ["KHR_draco_mesh_compression"];

/// Upper bound on elements of one accessor, so a hostile count cannot exhaust memory before
/// the byte-length checks (which bound it anyway for non-sparse accessors).
const MAX_ELEMENTS: usize = 1 << 28;
/// Upper bound on values (elements × components) of one accessor (512 MiB as `f64`).
const MAX_VALUES: usize = 1 << 26;

/// A glTF document: its JSON and the bytes of every entry of `buffers`.
#[derive(Debug, Clone)]
pub struct Document {
    pub json: Value,
    pub buffers: Vec<Vec<u8>>,
}

/// One JOINTS_n / WEIGHTS_n set: per-vertex joint indices and weights.
pub type SkinSet = (Vec<[u32; 4]>, Vec<[f64; 4]>);

/// What the baker needs of one mesh primitive.
#[derive(Debug, Clone, Default)]
pub struct PrimitiveData {
    pub positions: Vec<[f64; 3]>,
    /// Triangles (mode 4, or strips / fans converted); empty for points and lines.
    pub triangles: Vec<[u32; 3]>,
    /// glTF `mode` (4 = triangles).
    pub mode: u64,
    /// One entry per JOINTS_n / WEIGHTS_n set: per-vertex joint indices and weights.
    pub skin_sets: Vec<SkinSet>,
    /// POSITION displacement of every morph target (empty vectors for targets without one).
    pub targets: Vec<Vec<[f64; 3]>>,
    /// The NORMAL attribute (empty when the primitive has none).
    pub normals: Vec<[f64; 3]>,
    /// NORMAL displacement of every morph target (empty vectors for targets without one, and
    /// for every target when the primitive has no NORMAL).
    pub normal_targets: Vec<Vec<[f64; 3]>>,
}

/// Interpolation of an animation sampler.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolation {
    Step,
    Linear,
    CubicSpline,
}

/// One animation sampler: key times and the output values (`components` per element; for
/// CUBICSPLINE three elements per key: in-tangent, value, out-tangent).
#[derive(Debug, Clone)]
pub struct Sampler {
    pub times: Vec<f64>,
    pub values: Vec<f64>,
    pub components: usize,
    pub interpolation: Interpolation,
}

/// Which property an animation channel drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Path {
    Translation,
    Rotation,
    Scale,
    Weights,
}

#[derive(Debug, Clone)]
pub struct Channel {
    pub node: usize,
    pub path: Path,
    pub sampler: Sampler,
}

/// One glTF animation, read and validated.
#[derive(Debug, Clone)]
pub struct Animation {
    pub name: String,
    pub channels: Vec<Channel>,
}

fn array<'a>(v: &'a Value, key: &str) -> &'a [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map(|a| a.as_slice())
        .unwrap_or(&[])
}

/// A non-negative integer property; `Ok(None)` when absent.
pub(crate) fn get_uint(
    v: &Value,
    key: &str,
    what: &dyn Fn() -> String,
) -> Result<Option<u64>, BakeError> {
    match v.get(key) {
        None => Ok(None),
        Some(x) => match x.as_u64() {
            Some(n) => Ok(Some(n)),
            None => err(format!(
                "{}: \"{key}\" is not a non-negative integer",
                what()
            )),
        },
    }
}

fn to_usize(n: u64, what: &dyn Fn() -> String) -> Result<usize, BakeError> {
    usize::try_from(n).or_else(|_| err(format!("{}: value {n} too large", what())))
}

/// An index property that must refer to an entry of the top-level array `target`.
pub(crate) fn get_ref(
    json: &Value,
    v: &Value,
    key: &str,
    target: &str,
    what: &dyn Fn() -> String,
) -> Result<Option<usize>, BakeError> {
    let Some(n) = get_uint(v, key, what)? else {
        return Ok(None);
    };
    let len = array(json, target).len();
    if n >= len as u64 {
        return err(format!(
            "{}: {key} {n} out of range (the document has {len} {target})",
            what()
        ));
    }
    Ok(Some(n as usize))
}

/// The triangles of a primitive of `mode` (TRIANGLES, TRIANGLE_STRIP with alternating
/// winding, TRIANGLE_FAN) over `indices`; points and lines have none.
fn triangles_of(
    mode: u64,
    indices: &[u32],
    what: &dyn Fn() -> String,
) -> Result<Vec<[u32; 3]>, BakeError> {
    Ok(match mode {
        4 => {
            if !indices.len().is_multiple_of(3) {
                return err(format!(
                    "{}: {} indices is not a multiple of 3",
                    what(),
                    indices.len()
                ));
            }
            indices
                .chunks_exact(3)
                .map(|t| [t[0], t[1], t[2]])
                .collect()
        }
        5 => (2..indices.len())
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i - 2], indices[i - 1], indices[i]]
                } else {
                    [indices[i - 1], indices[i - 2], indices[i]]
                }
            })
            .collect(),
        6 => (2..indices.len())
            .map(|i| [indices[0], indices[i - 1], indices[i]])
            .collect(),
        0..=3 => Vec::new(),
        m => return err(format!("{}: invalid mode {m}", what())),
    })
}

impl Document {
    /// Read a `.glb` or `.gltf` file; external buffers are looked up beside it.
    pub fn open(path: &std::path::Path) -> Result<Document, BakeError> {
        let bytes = crate::gltf::read_asset_file(path).map_err(BakeError)?;
        Document::from_bytes(&bytes, path.parent())
            .map_err(|e| BakeError(format!("{}: {e}", path.display())))
    }

    /// Parse GLB or glTF JSON bytes. External buffer URIs are resolved against `base_dir`; with
    /// `None` they are an error.
    pub fn from_bytes(
        bytes: &[u8],
        base_dir: Option<&std::path::Path>,
    ) -> Result<Document, BakeError> {
        let (json, bin) = if bytes.starts_with(b"glTF") {
            sac_decoder::gltf::parse_glb(bytes)?
        } else {
            let json: Value =
                serde_json::from_slice(bytes).map_err(|e| BakeError(format!("glTF JSON: {e}")))?;
            if !json.is_object() {
                return err("glTF JSON is not an object");
            }
            (json, None)
        };
        check_extensions(&json)?;
        let folder = base_dir.map(AssetFolder::new).transpose()?;
        let buffers = sac_decoder::gltf::resolve_buffers_in(&json, bin, folder.as_ref())
            .map_err(|e| BakeError(format!("buffers: {e}")))?;
        let mut buffers: Vec<Vec<u8>> =
            buffers.into_iter().map(|b| b.as_slice().to_vec()).collect();
        let mut json = json;
        crate::gltf::meshopt::decompress(&mut json, &mut buffers).map_err(BakeError)?;
        let bytes = buffers.iter().map(|b| b.len() as u64).sum();
        crate::gltf::validate::check(&json, bytes).map_err(|e| BakeError(e.0))?;
        Ok(Document { json, buffers })
    }

    pub fn count(&self, key: &str) -> usize {
        array(&self.json, key).len()
    }

    pub fn get(&self, key: &str, index: usize) -> Option<&Value> {
        array(&self.json, key).get(index)
    }

    /// Read primitive `prim` of mesh `mesh`: positions, triangles, skin sets, morph targets.
    pub fn primitive(&self, mesh: usize, prim: usize) -> Result<PrimitiveData, BakeError> {
        let what = || format!("mesh {mesh} primitive {prim}");
        let mdef = self
            .get("meshes", mesh)
            .ok_or_else(|| BakeError(format!("mesh {mesh} does not exist")))?;
        let pdef = array(mdef, "primitives")
            .get(prim)
            .ok_or_else(|| BakeError(format!("{}: does not exist", what())))?;
        let attrs = pdef
            .get("attributes")
            .ok_or_else(|| BakeError(format!("{}: no attributes", what())))?;
        let pos_acc = get_ref(&self.json, attrs, "POSITION", "accessors", &what)?
            .ok_or_else(|| BakeError(format!("{}: no POSITION attribute", what())))?;
        let pos = self.accessor_checked(pos_acc, 3, None, "POSITION")?;
        let n = pos.count;
        let positions: Vec<[f64; 3]> = pos
            .values
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let mode = get_uint(pdef, "mode", &what)?.unwrap_or(4);
        let indices: Vec<u32> = match get_ref(&self.json, pdef, "indices", "accessors", &what)? {
            Some(ia) => {
                let a = self.accessor_checked(ia, 1, None, "indices")?;
                let mut out = Vec::with_capacity(a.count);
                for (k, &v) in a.values.iter().enumerate() {
                    if v < 0.0 || v >= n as f64 || v.fract() != 0.0 {
                        return err(format!(
                            "accessor {ia} (indices of {}): index {v} at {k} out of range ({n} vertices)",
                            what()
                        ));
                    }
                    out.push(v as u32);
                }
                out
            }
            None => (0..n as u32).collect(),
        };
        let triangles = triangles_of(mode, &indices, &what)?;
        let skin_sets = self.skin_sets(attrs, n, &what)?;
        let vec3s = |a: usize, role: String| -> Result<Vec<[f64; 3]>, BakeError> {
            let d = self.accessor_checked(a, 3, Some(n), &role)?;
            Ok(d.values
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect())
        };
        let normals = match get_ref(&self.json, attrs, "NORMAL", "accessors", &what)? {
            Some(a) => vec3s(a, format!("{} NORMAL", what()))?,
            None => Vec::new(),
        };
        let mut targets = Vec::new();
        let mut normal_targets = Vec::new();
        for (t, tdef) in array(pdef, "targets").iter().enumerate() {
            let twhat = || format!("mesh {mesh} primitive {prim} target {t}");
            targets.push(
                match get_ref(&self.json, tdef, "POSITION", "accessors", &twhat)? {
                    Some(a) => vec3s(a, format!("{} POSITION", twhat()))?,
                    None => Vec::new(),
                },
            );
            normal_targets.push(
                match get_ref(&self.json, tdef, "NORMAL", "accessors", &twhat)? {
                    Some(a) if !normals.is_empty() => vec3s(a, format!("{} NORMAL", twhat()))?,
                    _ => Vec::new(),
                },
            );
        }
        Ok(PrimitiveData {
            positions,
            triangles,
            mode,
            skin_sets,
            targets,
            normals,
            normal_targets,
        })
    }

    /// The primitive's JOINTS_n / WEIGHTS_n pairs, each of `n` elements, until the first
    /// missing pair.
    fn skin_sets(
        &self,
        attrs: &Value,
        n: usize,
        what: &dyn Fn() -> String,
    ) -> Result<Vec<SkinSet>, BakeError> {
        let mut skin_sets = Vec::new();
        for set in 0.. {
            let jk = format!("JOINTS_{set}");
            let wk = format!("WEIGHTS_{set}");
            let j = get_ref(&self.json, attrs, &jk, "accessors", what)?;
            let w = get_ref(&self.json, attrs, &wk, "accessors", what)?;
            match (j, w) {
                (None, None) => break,
                (Some(j), Some(w)) => {
                    let ja = self.accessor_checked(j, 4, Some(n), &jk)?;
                    let wa = self.accessor_checked(w, 4, Some(n), &wk)?;
                    let joints = ja
                        .values
                        .chunks_exact(4)
                        .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32, c[3] as u32])
                        .collect();
                    let weights = wa
                        .values
                        .chunks_exact(4)
                        .map(|c| [c[0], c[1], c[2], c[3]])
                        .collect();
                    skin_sets.push((joints, weights));
                }
                _ => return err(format!("{}: {jk} and {wk} must come together", what())),
            }
        }
        Ok(skin_sets)
    }

    /// Read and validate animation `index`.
    pub fn animation(&self, index: usize) -> Result<Animation, BakeError> {
        let what = || format!("animation {index}");
        let adef = self
            .get("animations", index)
            .ok_or_else(|| BakeError(format!("{} does not exist", what())))?;
        let name = adef
            .get("name")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string();
        let samplers = array(adef, "samplers");
        let mut channels = Vec::new();
        for (c, cdef) in array(adef, "channels").iter().enumerate() {
            let cwhat = || format!("animation {index} channel {c}");
            let target = cdef
                .get("target")
                .ok_or_else(|| BakeError(format!("{}: no target", cwhat())))?;
            let Some(node) = get_ref(&self.json, target, "node", "nodes", &cwhat)? else {
                continue; // no node: driven by an extension (e.g. KHR_animation_pointer)
            };
            let path = match target.get("path").and_then(Value::as_str) {
                Some("translation") => Path::Translation,
                Some("rotation") => Path::Rotation,
                Some("scale") => Path::Scale,
                Some("weights") => Path::Weights,
                Some(_) => continue, // pointer / extension paths do not move geometry here
                None => return err(format!("{}: target has no path", cwhat())),
            };
            let s = get_uint(cdef, "sampler", &cwhat)?
                .ok_or_else(|| BakeError(format!("{}: no sampler", cwhat())))?;
            let sdef = samplers.get(s as usize).ok_or_else(|| {
                BakeError(format!(
                    "{}: sampler {s} out of range ({} samplers)",
                    cwhat(),
                    samplers.len()
                ))
            })?;
            let swhat = || format!("animation {index} sampler {s}");
            let interpolation = match sdef.get("interpolation").and_then(Value::as_str) {
                None | Some("LINEAR") => Interpolation::Linear,
                Some("STEP") => Interpolation::Step,
                Some("CUBICSPLINE") => Interpolation::CubicSpline,
                Some(o) => return err(format!("{}: unknown interpolation {o:?}", swhat())),
            };
            let input = get_ref(&self.json, sdef, "input", "accessors", &swhat)?
                .ok_or_else(|| BakeError(format!("{}: no input", swhat())))?;
            let output = get_ref(&self.json, sdef, "output", "accessors", &swhat)?
                .ok_or_else(|| BakeError(format!("{}: no output", swhat())))?;
            let times = self
                .accessor_checked(input, 1, None, "sampler input")?
                .values;
            if times.is_empty() {
                return err(format!("{}: input accessor {input} has no keys", swhat()));
            }
            if times.windows(2).any(|w| w[1] < w[0]) {
                return err(format!(
                    "{}: input accessor {input} key times are not increasing",
                    swhat()
                ));
            }
            let out = self.accessor(output)?;
            let per_key = if interpolation == Interpolation::CubicSpline {
                3
            } else {
                1
            };
            let components = match path {
                Path::Translation | Path::Scale => 3,
                Path::Rotation => 4,
                Path::Weights => {
                    let total = out.count * out.components;
                    let keys = times.len() * per_key;
                    if out.components != 1 || total % keys != 0 {
                        return err(format!(
                            "{}: output accessor {output} has {} values, not a multiple of {keys} keys",
                            swhat(),
                            total
                        ));
                    }
                    total / keys
                }
            };
            if out.components != components && path != Path::Weights {
                return err(format!(
                    "{}: output accessor {output} has {} components, expected {components}",
                    swhat(),
                    out.components
                ));
            }
            if out.values.len() != times.len() * per_key * components {
                return err(format!(
                    "{}: output accessor {output} has {} elements, expected {} for {} keys",
                    swhat(),
                    out.count,
                    times.len() * per_key * components / out.components.max(1),
                    times.len()
                ));
            }
            channels.push(Channel {
                node,
                path,
                sampler: Sampler {
                    times,
                    values: out.values,
                    components,
                    interpolation,
                },
            });
        }
        Ok(Animation { name, channels })
    }
}

/// Reject the compression extensions this reader cannot decode, naming them and the way out.
fn check_extensions(json: &Value) -> Result<(), BakeError> {
    for ext in array(json, "extensionsRequired") {
        if let Some(name) = ext.as_str() {
            if COMPRESSION_EXTENSIONS.contains(&name) {
                return err(format!(
                    "the file requires {name}, which gltf-sac cannot decode: produce an uncompressed \
                     file first (re-export without Draco, e.g. with glTF-Transform's meshopt step \
                     instead, which gltf-sac reads)"
                ));
            }
        }
    }
    Ok(())
}
