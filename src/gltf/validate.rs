//! Whole-document checks run when a glTF asset is opened, before anything is baked or copied:
//! the shapes of the top-level arrays, every index between objects, the extensions the file
//! requires, the accessor types the spec allows per attribute, and a budget on the values all
//! accessors together may decode to. A file that fails gets one error naming the object, so
//! nothing later (baking, pruning, copying to the output) meets a dangling or mistyped index.

use serde_json::Value;
use std::fmt;

/// Why a document was refused. The message names the glTF object at fault.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidDocument(pub String);

impl fmt::Display for InvalidDocument {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InvalidDocument {}

fn invalid<T>(msg: String) -> Result<T, InvalidDocument> {
    Err(InvalidDocument(msg))
}

/// The top-level arrays of glTF 2.0, each an array of objects when present.
const TOP_LEVEL: [&str; 13] = [
    "accessors",
    "animations",
    "buffers",
    "bufferViews",
    "cameras",
    "images",
    "materials",
    "meshes",
    "nodes",
    "samplers",
    "scenes",
    "skins",
    "textures",
];

/// Required extensions a file may name and still be converted: what the reader decodes
/// (KHR_mesh_quantization) and what only concerns data passed through unchanged (materials,
/// textures, lights), which a viewer of the output needs, not the converter. The compression
/// extensions get their own error (the reader cannot decode them), from the reader.
fn required_is_supported(name: &str) -> bool {
    const EXACT: [&str; 7] = [
        "KHR_mesh_quantization",
        "KHR_lights_punctual",
        "KHR_materials_variants",
        "EXT_texture_webp",
        "EXT_texture_avif",
        "EXT_meshopt_compression",
        "KHR_draco_mesh_compression",
    ];
    EXACT.contains(&name) || name.starts_with("KHR_materials_") || name.starts_with("KHR_texture_")
}

/// Decoded values (elements × components, as `f64`) all accessors of a document may describe:
/// at least 2²⁴, else four per byte of buffer data. A float accessor describes one value per four
/// bytes, so real files stay far below; accessors without a buffer view (zeros plus sparse
/// entries) or many accessors over the same bytes cannot make a small file decode to gigabytes.
pub fn value_budget(buffer_bytes: u64) -> u64 {
    (1u64 << 24).max(buffer_bytes.saturating_mul(4))
}

/// Check `json` (see the module docs). `buffer_bytes` is the sum of the buffers' byte lengths.
pub fn check(json: &Value, buffer_bytes: u64) -> Result<(), InvalidDocument> {
    let Some(root) = json.as_object() else {
        return invalid("the glTF JSON is not an object".into());
    };
    for key in TOP_LEVEL {
        match root.get(key) {
            None => {}
            Some(Value::Array(a)) => {
                if let Some(i) = a.iter().position(|e| !e.is_object()) {
                    return invalid(format!("{key} {i} is not an object"));
                }
            }
            Some(_) => return invalid(format!("\"{key}\" is not an array")),
        }
    }
    check_required_extensions(json)?;
    check_references(json)?;
    check_accessor_types(json)?;
    check_value_budget(json, buffer_bytes)
}

fn strings<'a>(json: &'a Value, key: &str) -> Result<Vec<&'a str>, InvalidDocument> {
    match json.get(key) {
        None => Ok(Vec::new()),
        Some(Value::Array(a)) => a
            .iter()
            .map(|e| {
                e.as_str()
                    .ok_or_else(|| InvalidDocument(format!("\"{key}\" holds a non-string")))
            })
            .collect(),
        Some(_) => invalid(format!("\"{key}\" is not an array")),
    }
}

fn check_required_extensions(json: &Value) -> Result<(), InvalidDocument> {
    strings(json, "extensionsUsed")?;
    for name in strings(json, "extensionsRequired")? {
        if !required_is_supported(name) {
            return invalid(format!(
                "the file requires the extension {name}, which gltf-sac does not support (glTF: \
                 a loader must not load a file whose required extensions it does not know)"
            ));
        }
    }
    Ok(())
}

fn len(json: &Value, key: &str) -> usize {
    json.get(key).and_then(Value::as_array).map_or(0, Vec::len)
}

fn items<'a>(v: &'a Value, key: &str) -> &'a [Value] {
    v.get(key)
        .and_then(Value::as_array)
        .map_or(&[], Vec::as_slice)
}

/// `obj[key]`, if present, must be an index below `bound` (into `target`).
fn index(
    obj: &Value,
    key: &str,
    bound: usize,
    target: &str,
    what: &dyn Fn() -> String,
) -> Result<(), InvalidDocument> {
    match obj.get(key) {
        None => Ok(()),
        Some(v) => index_value(v, bound, target, &|| format!("{} {key}", what())),
    }
}

fn index_value(
    v: &Value,
    bound: usize,
    target: &str,
    what: &dyn Fn() -> String,
) -> Result<(), InvalidDocument> {
    match v.as_u64() {
        Some(i) if (i as usize as u64 == i) && (i as usize) < bound => Ok(()),
        Some(i) => invalid(format!(
            "{}: {target} {i} does not exist (the document has {bound})",
            what()
        )),
        None => invalid(format!("{}: {v} is not an index into {target}", what())),
    }
}

/// Every index between objects points at an existing object (textures inside extensions are
/// the extensions' business and are not followed).
fn check_references(json: &Value) -> Result<(), InvalidDocument> {
    let n = |k: &str| len(json, k);
    let (nodes, accessors, views) = (n("nodes"), n("accessors"), n("bufferViews"));
    index(json, "scene", n("scenes"), "scene", &|| {
        "the document".into()
    })?;
    for (i, s) in items(json, "scenes").iter().enumerate() {
        for v in items(s, "nodes") {
            index_value(v, nodes, "node", &|| format!("scene {i} nodes"))?;
        }
    }
    for (i, node) in items(json, "nodes").iter().enumerate() {
        let what = || format!("node {i}");
        index(node, "mesh", n("meshes"), "mesh", &what)?;
        index(node, "skin", n("skins"), "skin", &what)?;
        index(node, "camera", n("cameras"), "camera", &what)?;
        for c in items(node, "children") {
            index_value(c, nodes, "node", &|| format!("node {i} children"))?;
        }
    }
    for (m, mesh) in items(json, "meshes").iter().enumerate() {
        for (p, prim) in items(mesh, "primitives").iter().enumerate() {
            let what = || format!("mesh {m} primitive {p}");
            if !prim.is_object() {
                return invalid(format!("{} is not an object", what()));
            }
            index(prim, "indices", accessors, "accessor", &what)?;
            index(prim, "material", n("materials"), "material", &what)?;
            let attribute_sets = std::iter::once(prim.get("attributes"))
                .chain(items(prim, "targets").iter().map(Some));
            for attrs in attribute_sets.flatten() {
                let Some(attrs) = attrs.as_object() else {
                    return invalid(format!("{}: attributes are not an object", what()));
                };
                for (name, a) in attrs {
                    index_value(a, accessors, "accessor", &|| format!("{} {name}", what()))?;
                }
            }
        }
    }
    for (i, mat) in items(json, "materials").iter().enumerate() {
        let what = || format!("material {i}");
        let textures = n("textures");
        for ptr in [
            "/pbrMetallicRoughness/baseColorTexture",
            "/pbrMetallicRoughness/metallicRoughnessTexture",
            "/normalTexture",
            "/occlusionTexture",
            "/emissiveTexture",
        ] {
            if let Some(t) = mat.pointer(ptr) {
                index(t, "index", textures, "texture", &|| {
                    format!("{}{ptr}", what())
                })?;
            }
        }
    }
    for (i, t) in items(json, "textures").iter().enumerate() {
        let what = || format!("texture {i}");
        index(t, "source", n("images"), "image", &what)?;
        index(t, "sampler", n("samplers"), "sampler", &what)?;
    }
    for (i, img) in items(json, "images").iter().enumerate() {
        index(img, "bufferView", views, "bufferView", &|| {
            format!("image {i}")
        })?;
    }
    for (i, skin) in items(json, "skins").iter().enumerate() {
        let what = || format!("skin {i}");
        index(skin, "skeleton", nodes, "node", &what)?;
        index(skin, "inverseBindMatrices", accessors, "accessor", &what)?;
        for j in items(skin, "joints") {
            index_value(j, nodes, "node", &|| format!("skin {i} joints"))?;
        }
    }
    for (i, anim) in items(json, "animations").iter().enumerate() {
        let samplers = items(anim, "samplers");
        for (s, smp) in samplers.iter().enumerate() {
            let what = || format!("animation {i} sampler {s}");
            index(smp, "input", accessors, "accessor", &what)?;
            index(smp, "output", accessors, "accessor", &what)?;
        }
        for (c, ch) in items(anim, "channels").iter().enumerate() {
            let what = || format!("animation {i} channel {c}");
            index(ch, "sampler", samplers.len(), "sampler", &what)?;
            if let Some(t) = ch.get("target") {
                index(t, "node", nodes, "node", &what)?;
            }
        }
    }
    for (i, acc) in items(json, "accessors").iter().enumerate() {
        let what = || format!("accessor {i}");
        index(acc, "bufferView", views, "bufferView", &what)?;
        if let Some(sparse) = acc.get("sparse") {
            for part in ["indices", "values"] {
                if let Some(p) = sparse.get(part) {
                    index(p, "bufferView", views, "bufferView", &|| {
                        format!("accessor {i} sparse {part}")
                    })?;
                }
            }
        }
    }
    for (i, view) in items(json, "bufferViews").iter().enumerate() {
        index(view, "buffer", n("buffers"), "buffer", &|| {
            format!("bufferView {i}")
        })?;
    }
    Ok(())
}

const BYTE: u64 = 5120;
const UNSIGNED_BYTE: u64 = 5121;
const SHORT: u64 = 5122;
const UNSIGNED_SHORT: u64 = 5123;
const UNSIGNED_INT: u64 = 5125;
const FLOAT: u64 = 5126;

/// Component types the spec allows for an attribute (`normalized` or not), core glTF and with
/// KHR_mesh_quantization. `None`: an attribute the converter does not read (passed through).
fn allowed(name: &str, quantized: bool, target: bool) -> Option<Vec<(u64, bool)>> {
    let mut out = vec![(FLOAT, false)];
    let base = name.split('_').next().unwrap_or(name);
    let any_int = [BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT];
    match (base, target) {
        ("POSITION", _) | ("NORMAL", true) | ("TANGENT", true) => {
            if quantized {
                for t in any_int {
                    out.push((t, false));
                    out.push((t, true));
                }
            }
        }
        ("NORMAL", false) | ("TANGENT", false) => {
            if quantized {
                out.extend([(BYTE, true), (SHORT, true)]);
            }
        }
        ("JOINTS", false) => return Some(vec![(UNSIGNED_BYTE, false), (UNSIGNED_SHORT, false)]),
        ("WEIGHTS", false) => {
            out.extend([(UNSIGNED_BYTE, true), (UNSIGNED_SHORT, true)]);
        }
        _ => return None,
    }
    Some(out)
}

fn ctype_of(acc: &Value) -> (u64, bool) {
    (
        acc.get("componentType")
            .and_then(Value::as_u64)
            .unwrap_or(0),
        acc.get("normalized")
            .and_then(Value::as_bool)
            .unwrap_or(false),
    )
}

/// The attributes the converter reads, and the indices, have the component types the spec
/// allows them (KHR_mesh_quantization widens POSITION, NORMAL, TANGENT and the targets).
fn check_accessor_types(json: &Value) -> Result<(), InvalidDocument> {
    let quantized = ["extensionsUsed", "extensionsRequired"].iter().any(|k| {
        items(json, k)
            .iter()
            .any(|e| e.as_str() == Some("KHR_mesh_quantization"))
    });
    let accessors = items(json, "accessors");
    for (m, mesh) in items(json, "meshes").iter().enumerate() {
        for (p, prim) in items(mesh, "primitives").iter().enumerate() {
            if let Some(i) = prim.get("indices").and_then(Value::as_u64) {
                let (ct, norm) = ctype_of(&accessors[i as usize]);
                if norm || ![UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT].contains(&ct) {
                    return invalid(format!(
                        "mesh {m} primitive {p}: indices accessor {i} has component type {ct}{}, \
                         which glTF does not allow for indices",
                        if norm { " normalized" } else { "" }
                    ));
                }
            }
            let sets = std::iter::once((prim.get("attributes"), false))
                .chain(items(prim, "targets").iter().map(|t| (Some(t), true)));
            for (attrs, target) in sets {
                let Some(attrs) = attrs.and_then(Value::as_object) else {
                    continue;
                };
                for (name, a) in attrs {
                    let Some(ok) = allowed(name, quantized, target) else {
                        continue;
                    };
                    let i = a.as_u64().unwrap_or(0) as usize;
                    let (ct, norm) = ctype_of(&accessors[i]);
                    if !ok.contains(&(ct, norm)) {
                        return invalid(format!(
                            "mesh {m} primitive {p}{}: {name} accessor {i} has component type \
                             {ct}{}, which glTF does not allow for {name}{}",
                            if target { " target" } else { "" },
                            if norm { " normalized" } else { "" },
                            if quantized {
                                ""
                            } else {
                                " without KHR_mesh_quantization"
                            }
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

fn components(ty: &str) -> u64 {
    match ty {
        "SCALAR" => 1,
        "VEC2" => 2,
        "VEC3" => 3,
        "VEC4" | "MAT2" => 4,
        "MAT3" => 9,
        "MAT4" => 16,
        _ => 0,
    }
}

fn check_value_budget(json: &Value, buffer_bytes: u64) -> Result<(), InvalidDocument> {
    let budget = value_budget(buffer_bytes);
    let mut total = 0u64;
    for (i, acc) in items(json, "accessors").iter().enumerate() {
        let count = acc.get("count").and_then(Value::as_u64).unwrap_or(0);
        let ty = acc.get("type").and_then(Value::as_str).unwrap_or("");
        total = total.saturating_add(count.saturating_mul(components(ty)));
        if total > budget {
            return invalid(format!(
                "accessor {i}: the accessors up to it describe {total} values, more than the \
                 limit of {budget} for {buffer_bytes} bytes of buffer data"
            ));
        }
    }
    Ok(())
}
