//! `EXT_meshopt_compression` of a finished document: one pass over its bufferViews codes the
//! static data (vertex attributes and morph targets with mode `ATTRIBUTES`, triangle lists with
//! `TRIANGLES`, other index lists with `INDICES`, animation key times and values and inverse
//! bind matrices with `ATTRIBUTES`), after a lossless-to-the-eye quantization of UVs, colours
//! and indices (integer forms core glTF allows) and of normals (8 bits, as gltfpack writes
//! them, with `KHR_mesh_quantization`) ([`quantize`]).
//!
//! Layout (as `gltfpack -cc` writes it): buffer 0 (the GLB BIN chunk) holds the coded bytes and
//! the raw views; buffer 1 is the fallback buffer, `extensions.EXT_meshopt_compression.fallback:
//! true` with a `byteLength` and no data, and every coded view lives in it at its decoded size.
//! The extension is in `extensionsUsed` and `extensionsRequired`: a real fallback would carry
//! the static data twice, and every loader the output targets (three.js, Babylon.js,
//! glTF-Transform, the Khronos validator) decodes it. `gltf-sac --no-compress` writes the
//! uncompressed document for the others.
//!
//! The views the SAC decoder reads are coded too: its primitive's POSITION (f32, unchanged
//! values), its indices (exactly as the encoder saw them: `INDICES` where the triangle codec
//! would rotate a corner) and its `vertexMap` (`INDICES`). The decoder crate decodes them on
//! native targets (`sac_decoder::gltf::meshopt`); on the web the host's meshopt decoder does
//! (`web/sac-decoder.js`). Views stay raw when they are a stream's bytes (entropy-coded
//! already), when something other than an accessor names them (images, sparse accessors),
//! when their accessors' uses are not all known, and when coding would not make them smaller. Documents with an extension this pass does not know (one that could name
//! accessors or views) are left as they are.
//!
//! [`decompress`] is the inverse for the readers (`verify`, `decode`, glTF input such as
//! `gltfpack -cc` output): it decodes every coded view into buffer 0.

mod codec;
mod dedup;
mod merge;
mod placement;
mod positions;
mod quantize;
mod reorder;
mod texcoords;

pub use codec::{
    decode_indices, decode_vertices, encode_triangles, encode_vertices, exponential_grid,
    exponential_grid_within, snap_to_exponential_grid, snap_to_grid, triangles_kept_by_codec,
    Filter,
};
pub use quantize::Quantized;
pub use reorder::first_use_order;
pub use sac_decoder::gltf::meshopt::{decompress, EXTENSION};

use serde_json::{json, Value};

/// What [`compress`] did, for the CLI's report and the tests. Byte counts are of buffer data.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PackReport {
    /// Views coded by the extension.
    pub coded_views: usize,
    /// Their bytes before coding (after quantization).
    pub coded_source_bytes: usize,
    /// Their coded bytes in buffer 0.
    pub coded_bytes: usize,
    /// The streams' views (entropy-coded already, left raw), and their bytes.
    pub decoder_views: usize,
    pub decoder_bytes: usize,
    /// Other views left raw (images, sparse data, data coding would not shrink), bytes.
    pub other_raw_bytes: usize,
    /// Accessors stored in a smaller integer form, with their largest error.
    pub quantized: Vec<Quantized>,
    /// Accessors that repeated another's data, now stored once ([`dedup`]).
    pub deduplicated: usize,
    /// Primitives kept as they are whose vertices and triangles were put in the order the
    /// codecs code best ([`reorder`]).
    pub reordered: usize,
    /// Why the document was left as it is, when it was.
    pub skipped: Option<String>,
}

/// How an accessor is used, as far as packing cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Use {
    /// A primitive's `COLOR_n` attribute.
    Color,
    /// A primitive's `TEXCOORD_n` attribute.
    TexCoord,
    /// A primitive's `NORMAL` attribute, or a morph target's (`target`).
    Normal { target: bool },
    /// A primitive's `WEIGHTS_n` attribute (skin weights).
    Weights,
    /// A primitive's `JOINTS_n` attribute (skin joint indices).
    Joints,
    /// Any other vertex attribute, or a morph target's.
    Attribute,
    /// A primitive's indices; `triangles` for mode TRIANGLES.
    Indices { triangles: bool },
    /// Animation sampler input / output, inverse bind matrices: tightly packed data.
    Data,
    /// The output of a LINEAR or STEP sampler that only `rotation` channels use: unit
    /// quaternions.
    Rotation,
    /// The output of a LINEAR or STEP sampler that only `weights` channels use: `targets`
    /// morph weights a key.
    MorphWeights { targets: usize },
    /// A stream's `vertexMap` (glTF vertex → codec vertex), which the SAC decoder reads.
    VertexMap,
    /// Named by an extension (`EXT_mesh_gpu_instancing`): its view stays raw.
    Raw,
}

/// Extensions whose documents [`compress`] handles: those known not to name accessors or
/// bufferViews, plus the two whose references are known here.
fn known_extension(name: &str) -> bool {
    name.starts_with("KHR_materials_")
        || matches!(
            name,
            "KHR_texture_transform"
                | "KHR_lights_punctual"
                | "KHR_mesh_quantization"
                | "KHR_texture_basisu"
                | "EXT_texture_webp"
                | "EXT_texture_avif"
                | "KHR_xmp_json_ld"
                | "KHR_animation_pointer"
                | "KHR_node_visibility"
                | "EXT_mesh_gpu_instancing"
                | "EXT_spectral_animation"
        )
}

/// Needed by normals in 8-bit form ([`quantize`]); core glTF allows only f32 there.
const QUANTIZATION: &str = "KHR_mesh_quantization";

fn arr<'a>(v: &'a Value, key: &str) -> &'a [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

fn index(v: Option<&Value>) -> Option<usize> {
    v.and_then(Value::as_u64).map(|i| i as usize)
}

/// Every use of every accessor (indexed by accessor).
fn accessor_uses(json: &Value) -> Vec<Vec<Use>> {
    let mut uses = vec![Vec::new(); arr(json, "accessors").len()];
    let mut mark = |a: Option<usize>, u: Use| {
        if let Some(list) = a.and_then(|a| uses.get_mut(a)) {
            list.push(u);
        }
    };
    for m in arr(json, "meshes") {
        for p in arr(m, "primitives") {
            if let Some(attrs) = p.get("attributes").and_then(Value::as_object) {
                for (name, a) in attrs {
                    let u = if name.starts_with("COLOR_") {
                        Use::Color
                    } else if name.starts_with("TEXCOORD_") {
                        Use::TexCoord
                    } else if name == "NORMAL" {
                        Use::Normal { target: false }
                    } else if name.starts_with("WEIGHTS_") {
                        Use::Weights
                    } else if name.starts_with("JOINTS_") {
                        Use::Joints
                    } else {
                        Use::Attribute
                    };
                    mark(index(Some(a)), u);
                }
            }
            for t in arr(p, "targets") {
                for (name, a) in t.as_object().into_iter().flatten() {
                    let u = match name.as_str() {
                        "NORMAL" => Use::Normal { target: true },
                        _ => Use::Attribute,
                    };
                    mark(index(Some(a)), u);
                }
            }
            let triangles = p.get("mode").and_then(Value::as_u64).unwrap_or(4) == 4;
            mark(index(p.get("indices")), Use::Indices { triangles });
        }
    }
    for anim in arr(json, "animations") {
        // the paths each sampler's channels target, in one pass over the channels
        let samplers = arr(anim, "samplers");
        let mut paths: Vec<Vec<Option<&str>>> = vec![Vec::new(); samplers.len()];
        for c in arr(anim, "channels") {
            if let Some(list) = index(c.get("sampler")).and_then(|k| paths.get_mut(k)) {
                list.push(c.pointer("/target/path").and_then(Value::as_str));
            }
        }
        for (s, paths) in samplers.iter().zip(&paths) {
            let linear = s.get("interpolation").and_then(Value::as_str) != Some("CUBICSPLINE");
            let only = |p: &str| linear && !paths.is_empty() && paths.iter().all(|x| *x == Some(p));
            mark(index(s.get("input")), Use::Data);
            let output = if only("rotation") {
                Use::Rotation
            } else if only("weights") {
                // with the key count, the targets per key: the coded element is one key
                let keys = index(s.get("input"))
                    .and_then(|i| json["accessors"].get(i)?.get("count")?.as_u64());
                let values = index(s.get("output"))
                    .and_then(|o| json["accessors"].get(o)?.get("count")?.as_u64());
                match (keys, values) {
                    (Some(k), Some(v)) if k > 0 && v % k == 0 => Use::MorphWeights {
                        targets: (v / k) as usize,
                    },
                    _ => Use::Data,
                }
            } else {
                Use::Data
            };
            mark(index(s.get("output")), output);
        }
    }
    for s in arr(json, "skins") {
        mark(index(s.get("inverseBindMatrices")), Use::Data);
    }
    for n in arr(json, "nodes") {
        let inst = n.pointer("/extensions/EXT_mesh_gpu_instancing/attributes");
        for a in inst
            .and_then(Value::as_object)
            .into_iter()
            .flat_map(|o| o.values())
        {
            mark(index(Some(a)), Use::Raw);
        }
    }
    // A stream's vertexMap is an index list into its primitive's vertices.
    for s in streams(json) {
        mark(index(s.get("vertexMap")), Use::VertexMap);
    }
    uses
}

/// How many accessors name each of `views` views.
fn accessors_per_view(json: &Value, views: usize) -> Vec<usize> {
    let mut per_view = vec![0usize; views];
    for acc in arr(json, "accessors") {
        if let Some(n) = index(acc.get("bufferView")).and_then(|v| per_view.get_mut(v)) {
            *n += 1;
        }
    }
    per_view
}

/// The accessors of the streams' data: each stream's primitive's attributes, targets and
/// indices (what the SAC decoder and its host read), and its vertex map.
fn decoder_accessors(json: &Value) -> std::collections::BTreeSet<usize> {
    let mut out = std::collections::BTreeSet::new();
    for s in streams(json) {
        out.extend(index(s.get("vertexMap")));
        let (Some(m), Some(p)) = (index(s.get("mesh")), index(s.get("primitive"))) else {
            continue;
        };
        let prim = &json["meshes"][m]["primitives"][p];
        out.extend(index(prim.get("indices")));
        out.extend(vertex_accessors(prim));
    }
    out
}

/// The accessors of primitive `prim`'s attributes, then of its morph targets, in order.
fn vertex_accessors(prim: &Value) -> impl Iterator<Item = usize> + '_ {
    let attrs = prim.get("attributes").and_then(Value::as_object);
    let targets = arr(prim, "targets").iter().filter_map(Value::as_object);
    attrs
        .into_iter()
        .chain(targets)
        .flatten()
        .filter_map(|(_, a)| index(Some(a)))
}

/// The (mesh, primitive) of every stream: what the SAC decoder reads and the streams animate.
fn streamed_primitives(json: &Value) -> std::collections::BTreeSet<(usize, usize)> {
    streams(json)
        .filter_map(|s| Some((index(s.get("mesh"))?, index(s.get("primitive"))?)))
        .collect()
}

fn streams(json: &Value) -> impl Iterator<Item = &Value> {
    json.pointer("/extensions/EXT_spectral_animation/streams")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
}

/// The accessors whose triangles the SAC decoder reads (each stream's primitive's indices):
/// the index codec may rotate a triangle's corners, which these must not see (the codec mesh
/// is the one the encoder used), so they are coded exactly.
fn decoder_triangles(json: &Value) -> Vec<usize> {
    streams(json)
        .filter_map(|s| {
            let m = index(s.get("mesh"))?;
            let p = index(s.get("primitive"))?;
            let prim = arr(json, "meshes")
                .get(m)
                .map(|m| arr(m, "primitives"))?
                .get(p)?;
            index(prim.get("indices"))
        })
        .collect()
}

/// Why each view must stay raw, if it must: `Some(true)` for a stream's bytes.
fn forced_raw(json: &Value, uses: &[Vec<Use>]) -> Vec<Option<bool>> {
    let views = arr(json, "bufferViews");
    let mut raw = vec![None; views.len()];
    let mut set = |v: Option<usize>, decoder: bool| {
        if let Some(r) = v.and_then(|v| raw.get_mut(v)) {
            *r = Some(decoder || r.unwrap_or(false));
        }
    };
    for img in arr(json, "images") {
        set(index(img.get("bufferView")), false);
    }
    for s in streams(json) {
        set(index(s.get("bufferView")), true);
    }
    for (a, acc) in arr(json, "accessors").iter().enumerate() {
        let sparse = acc.get("sparse");
        set(
            index(sparse.and_then(|s| s.pointer("/indices/bufferView"))),
            false,
        );
        set(
            index(sparse.and_then(|s| s.pointer("/values/bufferView"))),
            false,
        );
        let u = &uses[a];
        if sparse.is_some() || u.is_empty() || u.contains(&Use::Raw) {
            set(index(acc.get("bufferView")), false);
        }
    }
    raw
}

/// Compress `json` + `bin` (the document's buffer 0 and only buffer). Returns the new document
/// and buffer 0, or the input unchanged (with [`PackReport::skipped`] saying why) when it has
/// other buffers, already uses the extension, or uses an extension this pass does not know.
pub fn compress(json: &Value, bin: &[u8]) -> Result<(Value, Vec<u8>, PackReport), String> {
    compress_with(json, bin, &PackOptions::default())
}

/// Options of [`compress_with`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PackOptions {
    /// Snap the positions no stream animates (meshes and morph targets kept as they are) to
    /// the exponential filter's grid with a step of at most 2^-this of their primitive's
    /// bounding-box diagonal ([`positions`]); `None`: their f32 as they are.
    pub position_bits: Option<u32>,
}

/// [`compress`] with `opts`.
pub fn compress_with(
    json: &Value,
    bin: &[u8],
    opts: &PackOptions,
) -> Result<(Value, Vec<u8>, PackReport), String> {
    let mut report = PackReport::default();
    let unchanged = |mut r: PackReport, why: String| {
        r.skipped = Some(why);
        Ok((json.clone(), bin.to_vec(), r))
    };
    if let Some(e) = arr(json, "extensionsUsed")
        .iter()
        .filter_map(Value::as_str)
        .find(|e| !known_extension(e))
    {
        return unchanged(report, format!("the document uses {e}"));
    }
    if arr(json, "buffers").len() != 1 || arr(json, "bufferViews").is_empty() {
        return unchanged(
            report,
            "the document has not exactly one buffer and a view".into(),
        );
    }
    let mut out = json.clone();
    let mut views = view_bytes(json, bin)?;
    // reordered first: a primitive whose accessors are its own, before copies are shared
    let uses = accessor_uses(&out);
    let raw = forced_raw(&out, &uses);
    let mut filtered = merge::Filtered::new();
    report.reordered =
        reorder::reorder_kept_primitives(&mut out, &mut views, &uses, &raw, &mut filtered);
    report.deduplicated = dedup::dedup_accessors(&mut out, &mut views);
    let uses = accessor_uses(&out);
    let raw = forced_raw(&out, &uses);
    if let Some(bits) = opts.position_bits {
        // where the meshes stand before either pass moves a mesh to a child node
        let place = placement::placement(&out, &views);
        let integers =
            positions::integer_positions(&mut out, &mut views, &uses, &raw, &place, bits);
        report.quantized.extend(integers);
        let snapped = positions::snap_positions(&mut out, &mut views, &uses, &raw, &place, bits);
        report.quantized.extend(snapped);
    }
    let uvs = texcoords::integer_texcoords(&mut out, &mut views, &uses, &raw);
    if !uvs.is_empty() {
        for key in ["extensionsUsed", "extensionsRequired"] {
            add_name(&mut out, key, texcoords::TRANSFORM);
        }
    }
    report.quantized.extend(uvs);
    let quantized = quantize::quantize(&mut out, &mut views, &uses, &raw, &mut filtered)?;
    positions::filter_exact_positions(&out, &views, &uses, &raw, &mut filtered);
    report.quantized.extend(quantized);
    let merged = reorder::reorder_kept_primitives(&mut out, &mut views, &uses, &raw, &mut filtered);
    report.reordered = report.reordered.max(merged);
    let (views, raw) = merge::merge_views(&mut out, views, raw, &uses, &mut filtered);
    if report
        .quantized
        .iter()
        .any(|q| matches!(q.what, "NORMAL" | "integer POSITION"))
    {
        for key in ["extensionsUsed", "extensionsRequired"] {
            add_name(&mut out, key, QUANTIZATION);
        }
    }
    let mut new_bin = Vec::with_capacity(bin.len());
    let mut fallback_len = 0usize;
    let accessors_of = accessors_by_view(&out);
    let exact = decoder_triangles(&out);
    for (v, bytes) in views.iter().enumerate() {
        let source_len = view_len(&out, v);
        let coded = match raw[v] {
            Some(_) => None,
            None => code_view(&out, v, bytes, &accessors_of[v], &uses, &exact, &filtered)
                .map_err(|e| format!("bufferView {v}: {e}"))?
                .filter(|(enc, _)| enc.len() < bytes.len()),
        };
        pad4(&mut new_bin);
        let offset = new_bin.len();
        let view = &mut out["bufferViews"][v];
        match coded {
            None => {
                new_bin.extend_from_slice(bytes);
                view["buffer"] = json!(0);
                view["byteOffset"] = json!(offset);
                view["byteLength"] = json!(bytes.len());
                match raw[v] {
                    Some(true) => {
                        report.decoder_views += 1;
                        report.decoder_bytes += bytes.len();
                    }
                    _ => report.other_raw_bytes += bytes.len(),
                }
            }
            Some((enc, mut ext)) => {
                new_bin.extend_from_slice(&enc);
                ext["buffer"] = json!(0);
                ext["byteOffset"] = json!(offset);
                ext["byteLength"] = json!(enc.len());
                fallback_len = fallback_len.next_multiple_of(4);
                view["buffer"] = json!(1);
                view["byteOffset"] = json!(fallback_len);
                view["byteLength"] = json!(bytes.len());
                view["extensions"][EXTENSION] = ext;
                fallback_len += bytes.len();
                report.coded_views += 1;
                report.coded_source_bytes += source_len;
                report.coded_bytes += enc.len();
            }
        }
    }
    if report.coded_views == 0 && report.quantized.is_empty() {
        return unchanged(report, "no view is smaller coded".into());
    }
    pad4(&mut new_bin);
    out["buffers"][0]["byteLength"] = json!(new_bin.len());
    if report.coded_views > 0 {
        let fallback = json!({"byteLength": fallback_len,
            "extensions": {EXTENSION: {"fallback": true}}});
        out["buffers"]
            .as_array_mut()
            .ok_or("buffers")?
            .push(fallback);
        for key in ["extensionsUsed", "extensionsRequired"] {
            add_name(&mut out, key, EXTENSION);
        }
    }
    Ok((out, new_bin, report))
}

fn pad4(bin: &mut Vec<u8>) {
    bin.resize(bin.len().next_multiple_of(4), 0);
}

fn add_name(json: &mut Value, key: &str, name: &str) {
    let list = json[key].as_array().cloned().unwrap_or_default();
    if !list.iter().any(|e| e.as_str() == Some(name)) {
        let mut list = list;
        list.push(json!(name));
        json[key] = Value::Array(list);
    }
}

fn view_len(json: &Value, v: usize) -> usize {
    json["bufferViews"][v]["byteLength"].as_u64().unwrap_or(0) as usize
}

/// Each view's bytes, checked against buffer 0.
fn view_bytes(json: &Value, bin: &[u8]) -> Result<Vec<Vec<u8>>, String> {
    arr(json, "bufferViews")
        .iter()
        .enumerate()
        .map(|(v, view)| {
            let buffer = view.get("buffer").and_then(Value::as_u64);
            let off = view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
            let len = view.get("byteLength").and_then(Value::as_u64);
            match (buffer, len) {
                (Some(0), Some(len)) => bin
                    .get(off..off.saturating_add(len as usize))
                    .map(<[u8]>::to_vec)
                    .ok_or_else(|| format!("bufferView {v}: past the end of buffer 0")),
                _ => Err(format!(
                    "bufferView {v}: not a view of buffer 0 with a byteLength"
                )),
            }
        })
        .collect()
}

/// The accessors of each view (not counting sparse parts).
fn accessors_by_view(json: &Value) -> Vec<Vec<usize>> {
    let mut by = vec![Vec::new(); arr(json, "bufferViews").len()];
    for (a, acc) in arr(json, "accessors").iter().enumerate() {
        if let Some(list) = index(acc.get("bufferView")).and_then(|v| by.get_mut(v)) {
            list.push(a);
        }
    }
    by
}

/// Bytes of one element of `acc` (tightly packed: no column padding for the matrix types
/// this pass codes, which are 4-byte components).
pub(crate) fn element_size(acc: &Value) -> Option<usize> {
    let c = match acc.get("componentType")?.as_u64()? {
        5120 | 5121 => 1,
        5122 | 5123 => 2,
        5125 | 5126 => 4,
        _ => return None,
    };
    let n = match acc.get("type")?.as_str()? {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" | "MAT2" => 4,
        "MAT3" => 9,
        "MAT4" => 16,
        _ => return None,
    };
    // MAT2 / MAT3 of 1- or 2-byte components have padded columns: not handled here.
    if c < 4 && acc["type"].as_str().is_some_and(|t| t.starts_with("MAT")) {
        return None;
    }
    Some(c * n)
}

/// The element stride of view `v`: its byteStride, or the element size all its `accessors`
/// share (None when they differ).
pub(super) fn view_stride(json: &Value, v: usize, accessors: &[usize]) -> Option<usize> {
    if let Some(s) = json["bufferViews"][v]
        .get("byteStride")
        .and_then(Value::as_u64)
    {
        return Some(s as usize);
    }
    let accs = arr(json, "accessors");
    let sizes: Vec<Option<usize>> = accessors.iter().map(|&a| element_size(&accs[a])).collect();
    (*sizes.first()?).filter(|s| sizes.iter().all(|x| *x == Some(*s)))
}

/// The coded bytes of view `v` and its extension object (without `buffer`, `byteOffset`,
/// `byteLength`), or `None` when the view is not one the codecs take.
fn code_view(
    json: &Value,
    v: usize,
    bytes: &[u8],
    accessors: &[usize],
    uses: &[Vec<Use>],
    exact: &[usize],
    filtered: &merge::Filtered,
) -> Result<Option<(Vec<u8>, Value)>, String> {
    if accessors.is_empty() || bytes.is_empty() {
        return Ok(None);
    }
    // quantized through a filter ([`quantize`]): its encoded form is what the codec codes
    if let Some(c) = filtered.get(&v) {
        let enc = encode_vertices(&c.input, c.stride)?;
        let mut ext = json!({"byteStride": c.stride, "count": c.input.len() / c.stride,
            "mode": "ATTRIBUTES"});
        if let Some(f) = c.filter {
            ext["filter"] = json!(f);
        }
        return Ok(Some((enc, ext)));
    }
    let accs = arr(json, "accessors");
    // a vertex map is coded as indices unless it was widened for the vertex codec
    let all_indices = accessors.iter().all(|&a| {
        uses[a].iter().all(|u| match u {
            Use::Indices { .. } => true,
            Use::VertexMap => accs[a]["componentType"].as_u64() == Some(5123),
            _ => false,
        })
    });
    if all_indices {
        // one list, or triangle lists merged into one view ([`merge`]), one after another
        let ctype = accs[accessors[0]]["componentType"].as_u64();
        let stride = match ctype {
            Some(5123) => 2,
            Some(5125) => 4,
            _ => return Ok(None),
        };
        let count: usize = accessors
            .iter()
            .map(|&a| accs[a]["count"].as_u64().unwrap_or(0) as usize)
            .sum();
        let start = accs[accessors[0]].get("byteOffset").and_then(Value::as_u64);
        if accessors
            .iter()
            .any(|&a| accs[a]["componentType"].as_u64() != ctype)
            || start.unwrap_or(0) != 0
            || count * stride != bytes.len()
        {
            return Ok(None);
        }
        let indices: Vec<u32> = match stride {
            2 => bytes
                .chunks_exact(2)
                .map(|c| u16::from_le_bytes([c[0], c[1]]) as u32)
                .collect(),
            _ => bytes
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        };
        let vertices = indices.iter().max().map_or(0, |&m| m as usize + 1);
        let triangles = accessors.iter().all(|&a| {
            (accs[a]["count"].as_u64().unwrap_or(0) as usize).is_multiple_of(3)
                && uses[a]
                    .iter()
                    .all(|u| *u == Use::Indices { triangles: true })
        });
        let mut coded = None;
        if triangles {
            let enc = encode_triangles(&indices, vertices)?;
            let same = || decode_indices(&enc, count, stride, true).is_ok_and(|d| d == bytes);
            if !accessors.iter().any(|a| exact.contains(a)) || same() {
                coded = Some((enc, "TRIANGLES"));
            }
        }
        let (enc, mode) = match coded {
            Some(c) => c,
            None => (codec::encode_sequence(&indices, vertices)?, "INDICES"),
        };
        let ext = json!({"byteStride": stride, "count": count, "mode": mode});
        return Ok(Some((enc, ext)));
    }
    if accessors
        .iter()
        .any(|&a| uses[a].iter().any(|u| matches!(u, Use::Indices { .. })))
    {
        return Ok(None);
    }
    let Some(stride) = view_stride(json, v, accessors) else {
        return Ok(None);
    };
    if stride == 0
        || stride % 4 != 0
        || stride > codec::MAX_STRIDE
        || !bytes.len().is_multiple_of(stride)
    {
        return Ok(None);
    }
    let count = bytes.len() / stride;
    // f32 VEC3 on an exponential grid (a baked base POSITION the converter snapped): the
    // filter's integer form codes far smaller than the floats and decodes to the same bits.
    let f32_vec3 = stride == 12
        && accessors.iter().all(|&a| {
            accs[a]["componentType"].as_u64() == Some(5126)
                && accs[a]["type"].as_str() == Some("VEC3")
                && uses[a].iter().all(|u| *u == Use::Attribute)
        });
    if let Some(filtered) = f32_vec3
        .then(|| codec::exponential_filter_exact(bytes))
        .flatten()
    {
        let enc = encode_vertices(&filtered, stride)?;
        let ext = json!({"byteStride": stride, "count": count, "mode": "ATTRIBUTES",
            "filter": "EXPONENTIAL"});
        return Ok(Some((enc, ext)));
    }
    let enc = encode_vertices(bytes, stride)?;
    let ext = json!({"byteStride": stride, "count": count, "mode": "ATTRIBUTES"});
    Ok(Some((enc, ext)))
}

#[cfg(test)]
mod tests;
