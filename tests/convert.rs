//! `gltf-sac in.glb out.glb` end to end: welding keeps seams closed and
//! maps back exactly, untouched objects pass through byte for byte, `--keep-source` is
//! additive, instanced meshes get one stream per instance, frames agree with the bake, and
//! hostile `vertexMap` values in a converted file get clean decoder errors; rate control
//! (`--max-sted`, `-q`, …) searches each stream's settings, records them, and reports unmet
//! requests.

use gltf_sac::bake::{bake_with, BakeOptions, Document};
use gltf_sac::convert::{convert, ConvertOptions, Converted};

use gltf_sac::container::{encode_glb, SacFile};
use gltf_sac::verify;
use sac_decoder::gltf::{buffer_view_bytes, read_stream_mesh, stream_descriptors};
use sac_decoder::stream::Decoder;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sample(name: &str) -> Document {
    Document::open(&repo().join("samples").join(name)).unwrap()
}

fn run(doc: &Document, keep_source: bool) -> Converted {
    let opts = ConvertOptions {
        keep_source,
        ..Default::default()
    };
    convert(doc, None, &opts, |_, _, _, _| {}).unwrap()
}

/// The source glTF vertex of each output vertex of the first baked primitive
/// ([`gltf_sac::convert::Plan::vertex_orders`]; the identity where its order was kept).
fn vertex_order(c: &Converted, n: usize) -> Vec<u32> {
    let order = c.plan.vertex_orders.get(&0).cloned();
    let order = order.unwrap_or_else(|| (0..n as u32).collect());
    assert_eq!(order.len(), n);
    order
}

/// Run the CLI on `src` writing `out` with `args`: (exit code, stderr).
fn convert_cli(src: &Path, out: &Path, args: &[&str]) -> (Option<i32>, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_gltf-sac"))
        .arg(src)
        .arg(out)
        .args(args)
        .output()
        .expect("CLI runs");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// Write a conversion to a temporary GLB and return its path.
fn write(c: &Converted, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gltf-sac-convert-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, encode_glb(&c.json, &c.bin).unwrap()).unwrap();
    p
}

/// The Khronos validator (tools/validate.mjs) reports no errors or warnings on `c`, when it
/// is installed; otherwise says the check was skipped.
fn validates(c: &Converted, name: &str) {
    validates_file(&write(c, name));
}

/// [`validates`] for a file on disk.
fn validates_file(p: &Path) {
    if !repo()
        .join("node_modules/gltf-validator/package.json")
        .exists()
    {
        println!("SKIPPED: validator check (node_modules/gltf-validator missing; run `npm ci`)");
        return;
    }
    let o = std::process::Command::new("node")
        .arg(repo().join("tools/validate.mjs"))
        .arg(p)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
}

fn accessor_bytes(json: &Value, bufs: &[&[u8]], a: usize) -> Vec<u8> {
    let acc = &json["accessors"][a];
    let v = acc["bufferView"].as_u64().unwrap() as usize;
    let bytes = buffer_view_bytes(json, bufs, v).unwrap();
    let off = acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    bytes[off..].to_vec()
}

#[test]
fn weld_keeps_seams_closed_and_maps_back_exactly() {
    for name in ["skinned_tube.glb", "morph_wave.glb"] {
        let doc = sample(name);
        let c = run(&doc, false);
        let path = write(&c, name);
        let file = verify::decode_file(&path).unwrap();
        assert_eq!(file.clips.len(), 1, "{name}");
        let clip = &file.clips[0];
        assert_eq!(clip.first_frame, 1);
        let d = stream_descriptors(&c.json).unwrap().remove(0);
        let n = d.gltf_vertex_count;
        assert!(
            d.vertex_count < n,
            "{name}: nothing welded ({} of {n})",
            d.vertex_count
        );
        // the source's split vertices: equal bind positions (output vertex i is source
        // vertex order[i])
        let src = doc.primitive(0, 0).unwrap();
        let order = vertex_order(&c, n);
        let mut pairs = Vec::new();
        for a in 0..n {
            for b in a + 1..n {
                if src.positions[order[a] as usize] == src.positions[order[b] as usize] {
                    pairs.push((a, b));
                }
            }
        }
        assert!(pairs.len() >= 10, "{name}: {} seam pairs", pairs.len());
        for (f, frame) in clip.frames.iter().enumerate() {
            for &(a, b) in &pairs {
                assert_eq!(frame[a], frame[b], "{name}: frame {f}: seam {a}/{b} opened");
            }
        }
        // frame 0 expands to the base POSITION exactly, bit for bit
        let sac = SacFile::from_bytes(&encode_glb(&c.json, &c.bin).unwrap(), None).unwrap();
        let bufs: Vec<&[u8]> = sac.buffers.iter().map(|b| b.as_slice()).collect();
        let mesh = read_stream_mesh(&sac.json, &bufs, &d).unwrap();
        let (base, _) = sac.base_mesh(d.mesh, d.primitive).unwrap();
        assert_eq!(clip.frames[0], base);
        assert_eq!(mesh.expand(&mesh.positions).unwrap(), base);
        // and every decoded frame is close to the bake (the verify figures)
        let originals = verify::gltf_originals(&repo().join("samples").join(name), &file).unwrap();
        let r = verify::report(&originals[0], clip, file.file_bytes).unwrap();
        assert!(r.max_error < 0.03 && r.kg < 1.0, "{name}: {r:?}");
        assert_eq!(r.gltf_vertices, n);
    }
}

/// A LINEAR morph-weights clip keeps its keys (morph_wave: 48 keys at 24 fps) and says
/// LINEAR; a skinned clip is sampled and plays LINEAR too (its samplers do not step). Both cover the source's whole timeline.
#[test]
fn morph_clips_play_at_their_keys_and_timelines_match_the_source() {
    use sac_decoder::gltf::FrameInterpolation;
    for (name, interpolation, at_keys) in [
        ("morph_wave.glb", FrameInterpolation::Linear, true),
        ("skinned_tube.glb", FrameInterpolation::Linear, false),
    ] {
        let doc = sample(name);
        let anim = doc.animation(0).unwrap();
        let keys: Vec<f64> = anim
            .channels
            .iter()
            .flat_map(|c| c.sampler.times.iter().copied())
            .collect();
        let last = keys.iter().copied().fold(f64::MIN, f64::max);
        let c = run(&doc, false);
        let d = stream_descriptors(&c.json).unwrap().remove(0);
        assert_eq!(d.interpolation, interpolation, "{name}");
        // frame firstFrame plays at 0, the last frame at the source's last key
        let duration = (d.frame_count - 1 - d.first_frame) as f64 / d.frame_rate as f64;
        assert!(
            (duration - last).abs() < 1e-4,
            "{name}: {duration} s, source {last} s"
        );
        if at_keys {
            let mut k = keys.clone();
            k.sort_by(f64::total_cmp);
            k.dedup();
            assert_eq!(
                d.frame_count - d.first_frame,
                k.len(),
                "{name}: one frame per key"
            );
        }
    }
}

#[test]
fn frames_are_in_node_space_and_agree_with_the_bake() {
    // wave: node rotated 45° about y; frames are in the node's space
    let doc = sample("morph_wave.glb");
    let c = run(&doc, false);
    let baked = bake_with(&doc, &gltf_sac::convert::conversion_bake_options(30.0)).unwrap();
    let s = &c.plan.streams[0];
    assert_eq!(s.frames.len(), baked[0].streams[0].frames.len() + 1);
    // tube: skinned; base = rest pose in the node's space (the node has no transform here)
    let doc = sample("skinned_tube.glb");
    let c = run(&doc, false);
    let rest = gltf_sac::bake::bake_rest(&doc, &BakeOptions::default()).unwrap();
    let base = &c.plan.streams[0].frames[0];
    let rest = &rest.streams[0].world_frames()[0];
    let order = vertex_order(&c, base.len());
    for (a, &o) in base.iter().zip(&order) {
        let b = rest[o as usize];
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-5, "{a:?} vs {b:?}");
        }
    }
}

#[test]
fn pass_through_keeps_untouched_objects() {
    // the tube plus: a static extra mesh instance, an unknown extension, names and extras
    let src = std::fs::read(repo().join("samples/skinned_tube.glb")).unwrap();
    let (mut json, bin) = sac_decoder::gltf::parse_glb(&src).unwrap();
    let bin = bin.unwrap().to_vec();
    // a second, unskinned mesh sharing the tube's NORMAL/TEXCOORD_0/indices accessors
    let attrs = json["meshes"][0]["primitives"][0]["attributes"].clone();
    let indices = json["meshes"][0]["primitives"][0]["indices"].clone();
    json["meshes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "static", "extras": {"x": 1},
        "primitives": [{"attributes": {"POSITION": attrs["POSITION"], "NORMAL": attrs["NORMAL"]},
                        "indices": indices, "material": 0}]}));
    json["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "statue", "mesh": 1,
        "translation": [2.0, 0.0, 0.0], "extensions": {"EXT_unknown_test": {"keep": [1, 2]}}}));
    json["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(5));
    json["extensionsUsed"] = json!(["EXT_unknown_test"]);
    let doc = Document {
        json: json.clone(),
        buffers: vec![bin.clone()],
    };
    let c = run(&doc, false);
    let out = &c.json;
    for key in ["materials", "cameras", "scenes", "scene", "extras", "asset"] {
        assert_eq!(out[key], json[key], "{key} changed");
    }
    for n in [4, 5] {
        assert_eq!(out["nodes"][n], json["nodes"][n], "node {n} changed");
    }
    // joints keep names and rest transforms; their channels are gone with the skin
    for n in 1..4 {
        assert_eq!(out["nodes"][n]["name"], json["nodes"][n]["name"]);
        assert_eq!(
            out["nodes"][n]["translation"],
            json["nodes"][n]["translation"]
        );
    }
    assert!(out.get("skins").is_none());
    assert!(
        out.get("animations").is_none(),
        "the bend channels only drove the skin"
    );
    assert!(out["nodes"][0].get("skin").is_none());
    let prim = &out["meshes"][0]["primitives"][0];
    assert!(prim["attributes"].get("JOINTS_0").is_none());
    assert!(prim["attributes"].get("WEIGHTS_0").is_none());
    assert_eq!(prim["material"], json!(0));
    // the static mesh: same JSON (the unknown extension turns pruning off, so indices hold),
    // and its accessors' bytes are identical
    assert_eq!(out["meshes"][1], json["meshes"][1]);
    assert_eq!(out["extensionsUsed"][0], json!("EXT_unknown_test"));
    let glb = encode_glb(&c.json, &c.bin).unwrap();
    let sac = SacFile::from_bytes(&glb, None).unwrap();
    let obufs: Vec<&[u8]> = sac.buffers.iter().map(|b| b.as_slice()).collect();
    let sbufs: Vec<&[u8]> = vec![&bin];
    for key in ["POSITION", "NORMAL"] {
        let a = json["meshes"][1]["primitives"][0]["attributes"][key]
            .as_u64()
            .unwrap() as usize;
        assert_eq!(
            accessor_bytes(&sac.json, &obufs, a),
            accessor_bytes(&json, &sbufs, a),
            "{key}"
        );
    }
    // TEXCOORD_0 of the baked primitive holds the source's values, in the output's vertex
    // order (output vertex i is source vertex order[i]; the identity here)
    let a = prim["attributes"]["TEXCOORD_0"].as_u64().unwrap() as usize;
    let sa = json["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"]
        .as_u64()
        .unwrap() as usize;
    assert_eq!(sac.json["accessors"][a]["componentType"], json!(5126));
    let (out_uv, src_uv) = (
        accessor_bytes(&sac.json, &obufs, a),
        accessor_bytes(&json, &sbufs, sa),
    );
    for (i, &o) in vertex_order(&c, out_uv.len() / 8).iter().enumerate() {
        let o = o as usize;
        assert_eq!(
            out_uv[8 * i..8 * i + 8],
            src_uv[8 * o..8 * o + 8],
            "vertex {i}"
        );
    }

    // without the unknown extension, accessors only the skin used are pruned and the rest
    // renumbered consistently
    let mut json2 = json.clone();
    json2.as_object_mut().unwrap().remove("extensionsUsed");
    json2["nodes"][5]
        .as_object_mut()
        .unwrap()
        .remove("extensions");
    let doc2 = Document {
        json: json2.clone(),
        buffers: vec![bin.clone()],
    };
    let c2 = run(&doc2, false);
    let n_src = json2["accessors"].as_array().unwrap().len();
    let n_out = c2.json["accessors"].as_array().unwrap().len();
    // removed: JOINTS, WEIGHTS, IBM, 2 rotation outputs, times; added: POSITION, vertexMap
    // (the tube's rows code smaller in their own order: reorder.rs keeps it)
    assert!(c2.plan.vertex_orders.is_empty());
    assert_eq!(n_out, n_src - 6 + 2, "accessors {n_src} -> {n_out}");
    let glb2 = encode_glb(&c2.json, &c2.bin).unwrap();
    let sac2 = SacFile::from_bytes(&glb2, None).unwrap();
    let b2: Vec<&[u8]> = sac2.buffers.iter().map(|b| b.as_slice()).collect();
    let a_out = c2.json["meshes"][1]["primitives"][0]["attributes"]["NORMAL"]
        .as_u64()
        .unwrap() as usize;
    let a_src = json2["meshes"][1]["primitives"][0]["attributes"]["NORMAL"]
        .as_u64()
        .unwrap() as usize;
    assert_eq!(
        accessor_bytes(&sac2.json, &b2, a_out),
        accessor_bytes(&json2, &sbufs, a_src)
    );
    assert!(c2.bin.len() < c.bin.len(), "pruning saved nothing");
}

#[test]
fn keep_source_is_additive() {
    let doc = sample("skinned_tube.glb");
    let c = run(&doc, true);
    let out = &c.json;
    assert_eq!(out["skins"][0]["joints"], doc.json["skins"][0]["joints"]);
    assert!(out["skins"][0]["inverseBindMatrices"].is_u64());
    assert_eq!(out["nodes"][0]["skin"], json!(0));
    assert_eq!(
        out["animations"][0]["channels"],
        doc.json["animations"][0]["channels"]
    );
    let prim = &out["meshes"][0]["primitives"][0];
    assert!(prim["attributes"].get("JOINTS_0").is_some());
    assert!(prim["attributes"].get("WEIGHTS_0").is_some());
    // the base is the bind pose the source skin still deforms
    let glb = encode_glb(&c.json, &c.bin).unwrap();
    let sac = SacFile::from_bytes(&glb, None).unwrap();
    let (base, _) = sac.base_mesh(0, 0).unwrap();
    let src = doc.primitive(0, 0).unwrap();
    for (a, b) in base.iter().zip(&src.positions) {
        assert_eq!(*a, b.map(|x| x as f32));
    }
    let path = write(&c, "keep.glb");
    let file = verify::decode_file(&path).unwrap();
    let originals =
        verify::gltf_originals(&repo().join("samples/skinned_tube.glb"), &file).unwrap();
    let r = verify::report(&originals[0], &file.clips[0], file.file_bytes).unwrap();
    assert!(r.max_error < 0.03, "{r:?}");
    // morph wave: targets and weights stay
    let doc = sample("morph_wave.glb");
    let c = run(&doc, true);
    assert!(c.json["meshes"][0]["primitives"][0]
        .get("targets")
        .is_some());
    assert_eq!(
        c.json["meshes"][0]["weights"],
        doc.json["meshes"][0]["weights"]
    );
    assert_eq!(
        c.json["animations"][0]["channels"],
        doc.json["animations"][0]["channels"]
    );
}

#[test]
fn instances_get_one_stream_and_mesh_each() {
    // a second node instancing the tube with the same skin, placed elsewhere (skinned meshes
    // ignore their node's transform, so the source shows both in one place)
    let src = std::fs::read(repo().join("samples/skinned_tube.glb")).unwrap();
    let (mut json, bin) = sac_decoder::gltf::parse_glb(&src).unwrap();
    let bin = bin.unwrap().to_vec();
    json["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "tube2", "mesh": 0, "skin": 0, "translation": [1.0, 0.0, 0.0]}));
    json["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(5));
    let doc = Document {
        json,
        buffers: vec![bin],
    };
    let c = run(&doc, false);
    let streams = stream_descriptors(&c.json).unwrap();
    assert_eq!(streams.len(), 2);
    assert_eq!(streams[0].node, Some(0));
    assert_eq!(streams[1].node, Some(5));
    assert_eq!(streams[0].mesh, 0);
    assert_eq!(
        streams[1].mesh, 1,
        "the second instance needs its own base POSITION"
    );
    assert_eq!(c.json["nodes"][5]["mesh"], json!(1));
    let glb = encode_glb(&c.json, &c.bin).unwrap();
    let sac = SacFile::from_bytes(&glb, None).unwrap();
    let (b0, _) = sac.base_mesh(0, 0).unwrap();
    let (b1, _) = sac.base_mesh(1, 0).unwrap();
    // same place in the world: node 5's base is shifted by its translation's inverse
    for (p, q) in b0.iter().zip(&b1) {
        assert!((p[0] - (q[0] + 1.0)).abs() < 1e-5 && (p[1] - q[1]).abs() < 1e-6);
    }
    // the copy shares every other accessor
    let a0 = &c.json["meshes"][0]["primitives"][0];
    let a1 = &c.json["meshes"][1]["primitives"][0];
    assert_eq!(a0["indices"], a1["indices"]);
    assert_eq!(
        a0["attributes"]["TEXCOORD_0"],
        a1["attributes"]["TEXCOORD_0"]
    );
    assert_ne!(a0["attributes"]["POSITION"], a1["attributes"]["POSITION"]);
}

#[test]
#[ignore = "needs SAC_DATA"]
fn recursive_skeletons_one_stream_per_instance() {
    let path = sac_testdata::require("khronos/recursive-skeletons/RecursiveSkeletons.glb");
    let doc = Document::open(&path).unwrap();
    let t = std::time::Instant::now();
    let c = run(&doc, false);
    let streams = stream_descriptors(&c.json).unwrap();
    let nodes: std::collections::BTreeSet<_> = streams.iter().map(|s| s.node).collect();
    let meshes: std::collections::BTreeSet<_> = streams.iter().map(|s| s.mesh).collect();
    println!(
        "RecursiveSkeletons: {} streams, {} nodes, {} meshes, {} bytes, {:.1} s",
        streams.len(),
        nodes.len(),
        meshes.len(),
        c.bin.len(),
        t.elapsed().as_secs_f64()
    );
    assert_eq!(streams.len(), 84);
    assert_eq!(nodes.len(), 84);
    assert_eq!(meshes.len(), 84);
}

#[test]
fn hostile_vertex_map_in_a_converted_file() {
    let doc = sample("skinned_tube.glb");
    let c = run(&doc, false);
    let d = stream_descriptors(&c.json).unwrap().remove(0);
    let map = d.vertex_map.unwrap();
    let view = c.json["accessors"][map]["bufferView"].as_u64().unwrap() as usize;
    let off = c.json["bufferViews"][view]["byteOffset"].as_u64().unwrap() as usize;
    let codec = d.vertex_count as u16;
    // a glTF vertex alone in its class: mapping it elsewhere leaves its codec vertex unmapped
    let m = read_stream_mesh(&c.json, &[&c.bin], &d).unwrap();
    let idx = m.vertex_map.as_ref().unwrap().indices().to_vec();
    let lone = (1..idx.len())
        .find(|&v| idx.iter().filter(|&&x| x == idx[v]).count() == 1 && idx[v] != 0)
        .unwrap();
    let cases: Vec<(usize, u16)> = vec![(0, codec), (7, u16::MAX), (lone, 0)];
    for (v, value) in cases {
        let mut bin = c.bin.clone();
        // entry v of the u16 map; entry 3 -> 0 leaves codec vertex 3 unmapped
        bin[off + 2 * v..off + 2 * v + 2].copy_from_slice(&value.to_le_bytes());
        let e = match Decoder::open(&c.json, &[&bin], 0) {
            Err(e) => e,
            Ok(_) => panic!("map entry {v} = {value} accepted"),
        };
        assert!(e.to_string().contains("vertexMap"), "{e}");
    }
    // the JSON claims more codec vertices than the stream codes
    let mut json = c.json.clone();
    json["extensions"]["EXT_spectral_animation"]["streams"][0]["vertexCount"] =
        json!(d.vertex_count + 1);
    assert!(Decoder::open(&json, &[&c.bin], 0).is_err());
    // a map accessor that is not a map
    let mut json = c.json.clone();
    json["accessors"][map]["componentType"] = json!(5126);
    assert!(stream_descriptors(&json).is_err());
    let _ = Path::new(".");
}

// ---- the extension JSON of a conversion against schema/ -----------------------------------

struct SchemaDir;

impl jsonschema::Retrieve for SchemaDir {
    fn retrieve(
        &self,
        uri: &jsonschema::Uri<String>,
    ) -> Result<Value, Box<dyn std::error::Error + Send + Sync>> {
        let name = uri
            .path()
            .as_str()
            .rsplit('/')
            .next()
            .unwrap_or("")
            .to_string();
        match name.as_str() {
            // stand-ins for the glTF 2.0 core schemas the extension schemas reference
            "glTFProperty.schema.json" => Ok(json!({
                "$schema": "https://json-schema.org/draft/2020-12/schema",
                "type": "object",
                "properties": {"extensions": {"type": "object"}, "extras": {}}
            })),
            "glTFid.schema.json" => Ok(json!({
                "$schema": "https://json-schema.org/draft/2020-12/schema",
                "type": "integer", "minimum": 0
            })),
            _ => Ok(serde_json::from_slice(&std::fs::read(
                repo().join("schema").join(&name),
            )?)?),
        }
    }
}

#[test]
fn converted_extension_json_matches_schema() {
    let schema: Value = serde_json::from_slice(
        &std::fs::read(repo().join("schema/glTF.EXT_spectral_animation.schema.json")).unwrap(),
    )
    .unwrap();
    let v = jsonschema::options()
        .with_draft(jsonschema::Draft::Draft202012)
        .with_retriever(SchemaDir)
        .build(&schema)
        .unwrap();
    let c = run(&sample("skinned_tube.glb"), false);
    let ext = &c.json["extensions"]["EXT_spectral_animation"];
    assert!(ext["streams"][0]["vertexMap"].is_u64());
    assert_eq!(ext["streams"][0]["firstFrame"], json!(1));
    let errors: Vec<String> = v.iter_errors(ext).map(|e| e.to_string()).collect();
    assert!(errors.is_empty(), "{errors:?}");
    // the schema rejects what the decoder rejects
    for (key, bad) in [("vertexMap", json!(-1)), ("firstFrame", json!("1"))] {
        let mut e = ext.clone();
        e["streams"][0][key] = bad;
        assert!(!v.is_valid(&e), "{key}");
    }
}

#[test]
fn gltf_with_external_bin_and_image() {
    // .gltf + external .bin + external PNG: the image is embedded with its bytes unchanged
    let src = std::fs::read(repo().join("samples/skinned_tube.glb")).unwrap();
    let (mut json, bin) = sac_decoder::gltf::parse_glb(&src).unwrap();
    let bin = bin.unwrap().to_vec();
    let dir = std::env::temp_dir().join(format!("gltf-sac-extimg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("tube data.bin"), &bin).unwrap();
    let png: Vec<u8> = b"\x89PNG\r\n\x1a\n-not-decoded-by-the-converter-".to_vec();
    std::fs::write(dir.join("tex.png"), &png).unwrap();
    json["buffers"][0]["uri"] = json!("tube%20data.bin");
    json["images"] = json!([{"uri": "tex.png", "name": "albedo"}]);
    json["textures"] = json!([{"source": 0}]);
    json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    let path = dir.join("tube.gltf");
    std::fs::write(&path, serde_json::to_vec(&json).unwrap()).unwrap();
    let doc = Document::open(&path).unwrap();
    let c = convert(
        &doc,
        Some(&dir),
        &ConvertOptions::default(),
        |_, _, _, _| {},
    )
    .unwrap();
    let img = &c.json["images"][0];
    assert_eq!(img["name"], json!("albedo"));
    assert_eq!(img["mimeType"], json!("image/png"));
    assert!(img.get("uri").is_none());
    assert_eq!(c.json["textures"], json["textures"]);
    assert_eq!(c.json["materials"], json["materials"]);
    let v = img["bufferView"].as_u64().unwrap() as usize;
    assert_eq!(
        buffer_view_bytes(&c.json, &[&c.bin], v).unwrap(),
        png.as_slice()
    );
    // and it writes as .gltf + .bin and reads back
    let out = dir.join("out.gltf");
    gltf_sac::container::write_document(
        &out,
        &c.json,
        &c.bin,
        gltf_sac::container::OutputFormat::GltfExternalBin,
    )
    .unwrap();
    let file = verify::decode_file(&out).unwrap();
    assert_eq!(file.clips.len(), 1);
    assert!(dir.join("out.bin").exists());
}

/// The validator's weights rule (gltf-validator 2.0): per vertex, the nonzero weights of all
/// sets summed in f32 are within 2·10⁻⁷ per weight of 1.
fn validator_normalized(w: &[f32]) -> bool {
    let (mut s, mut tol) = (0f32, 0f64);
    for &x in w {
        if x != 0.0 {
            s += x;
            tol += 2e-7;
        }
    }
    (s as f64 - 1.0).abs() <= tol
}

/// The tube plus a second skinned mesh that no clip deforms (its joints never move), under a
/// parent with a translation, with WEIGHTS that do not sum to 1 (RobotExpressive's Hand.L):
/// the output carries a normalized copy, the node moves to the scene root without transform,
/// a notice names each repair, the rest stays byte-identical and the mesh shows the same.
#[test]
fn passed_through_skin_is_repaired_for_the_validator() {
    let src = std::fs::read(repo().join("samples/skinned_tube.glb")).unwrap();
    let (mut json, bin) = sac_decoder::gltf::parse_glb(&src).unwrap();
    let mut bin = bin.unwrap().to_vec();
    let n = json["accessors"][0]["count"].as_u64().unwrap() as usize;
    let add_view = |json: &mut Value, bin: &mut Vec<u8>, bytes: &[u8]| {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let v = json["bufferViews"].as_array().unwrap().len();
        json["bufferViews"]
            .as_array_mut()
            .unwrap()
            .push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()}));
        bin.extend_from_slice(bytes);
        v
    };
    // joints of a new skin on static nodes (0 where the weight is 0); weights: sum 1.1, 1, 0
    let joints: Vec<u8> = (0..n)
        .flat_map(|v| match v % 3 {
            0 => [0u8, 1, 2, 0],
            1 => [0, 1, 0, 0],
            _ => [0; 4],
        })
        .collect();
    let src_weights: Vec<[f32; 4]> = (0..n)
        .map(|v| match v % 3 {
            0 => [0.6, 0.3, 0.2, 0.0],
            1 => [0.75, 0.25, 0.0, 0.0],
            _ => [0.0; 4],
        })
        .collect();
    let wbytes: Vec<u8> = src_weights
        .iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let jv = add_view(&mut json, &mut bin, &joints);
    let wv = add_view(&mut json, &mut bin, &wbytes);
    json["buffers"][0]["byteLength"] = json!(bin.len());
    let acc = json["accessors"].as_array_mut().unwrap();
    acc.push(json!({"bufferView": jv, "componentType": 5121, "count": n, "type": "VEC4"}));
    acc.push(json!({"bufferView": wv, "componentType": 5126, "count": n, "type": "VEC4"}));
    let (ja, wa) = (acc.len() - 2, acc.len() - 1);
    let mut attrs = json["meshes"][0]["primitives"][0]["attributes"].clone();
    attrs["JOINTS_0"] = json!(ja);
    attrs["WEIGHTS_0"] = json!(wa);
    let indices = json["meshes"][0]["primitives"][0]["indices"].clone();
    json["meshes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"name": "still",
        "primitives": [{"attributes": attrs, "indices": indices, "material": 0}]}));
    let nodes = json["nodes"].as_array_mut().unwrap();
    nodes.push(json!({"name": "j1", "translation": [0.0, 1.0, 0.0]}));
    nodes.push(json!({"name": "j2", "translation": [1.0, 0.0, 0.0]}));
    nodes.push(json!({"name": "still", "mesh": 1, "skin": 1, "translation": [3.0, 0.0, 0.0]}));
    json["nodes"][4]["children"] = json!([5, 6, 7]);
    json["skins"]
        .as_array_mut()
        .unwrap()
        .push(json!({"joints": [1, 5, 6]}));
    let doc = Document {
        json: json.clone(),
        buffers: vec![bin.clone()],
    };
    let c = run(&doc, false);
    let notices = c.notices.join("\n");
    assert!(
        notices.contains("node 7 (\"still\")") && notices.contains("scene root"),
        "{notices}"
    );
    assert!(
        notices.contains(&format!(
            "mesh 1 (\"still\") primitive 0: WEIGHTS_0 (accessor {wa})"
        )) && notices.contains(&format!("on {} of {n} vertices", n - n / 3)),
        "{notices}"
    );
    assert_eq!(c.notices.len(), 2, "{notices}");
    let out = &c.json;
    // the node: at the root of the scene, no transform; its parent keeps the other children
    assert!(out["nodes"][7].get("translation").is_none());
    assert_eq!(out["nodes"][4]["children"], json!([5, 6]));
    assert!(out["scenes"][0]["nodes"]
        .as_array()
        .unwrap()
        .contains(&json!(7)));
    assert_eq!(
        out["nodes"][7]["skin"],
        json!(0),
        "skin 1 renumbered after skin 0 went"
    );
    // the weights: a new FLOAT accessor, normalized as the validator checks, proportional
    let glb = encode_glb(&c.json, &c.bin).unwrap();
    let outdoc = Document::from_bytes(&glb, None).unwrap();
    let prim = &out["meshes"][1]["primitives"][0]["attributes"];
    let na = prim["WEIGHTS_0"].as_u64().unwrap() as usize;
    assert_eq!(out["accessors"][na]["componentType"], json!(5126));
    let nw = outdoc.accessor(na).unwrap();
    for (v, s) in src_weights.iter().enumerate() {
        let w: Vec<f32> = nw.element(v).iter().map(|&x| x as f32).collect();
        assert!(validator_normalized(&w), "vertex {v}: {w:?}");
        let total: f32 = s.iter().sum();
        let expect: Vec<f32> = if total == 0.0 {
            vec![1.0, 0.0, 0.0, 0.0]
        } else {
            s.iter().map(|x| x / total).collect()
        };
        for k in 0..4 {
            assert!(
                (w[k] - expect[k]).abs() <= 1e-7,
                "vertex {v}: {w:?} vs {expect:?}"
            );
        }
        if total == 1.0 {
            assert_eq!(
                &w[..],
                &s[..],
                "vertex {v}: a normalized vertex must not change"
            );
        }
    }
    // everything else of that primitive is the source's, byte for byte
    let obufs: Vec<&[u8]> = outdoc.buffers.iter().map(|b| b.as_slice()).collect();
    let sbufs: Vec<&[u8]> = vec![&bin];
    for key in ["JOINTS_0", "NORMAL", "TEXCOORD_0", "POSITION"] {
        let a = prim[key].as_u64().unwrap() as usize;
        let sa = json["meshes"][1]["primitives"][0]["attributes"][key]
            .as_u64()
            .unwrap() as usize;
        let len = match key {
            "JOINTS_0" => 4 * n,
            "TEXCOORD_0" => 8 * n,
            _ => 12 * n,
        };
        assert_eq!(
            accessor_bytes(out, &obufs, a)[..len],
            accessor_bytes(&json, &sbufs, sa)[..len],
            "{key}"
        );
    }
    // shown the same: the skinned result of the still mesh, source against output
    let opts = BakeOptions {
        include_rigid: true,
        ..Default::default()
    };
    let a = gltf_sac::bake::bake_rest(&doc, &opts).unwrap();
    let b = gltf_sac::bake::bake_rest(&outdoc, &opts).unwrap();
    let sa = a.streams.iter().find(|s| s.node == 7).unwrap();
    let sb = b.streams.iter().find(|s| s.node == 7).unwrap();
    for (p, q) in sa.world_frames()[0].iter().zip(&sb.world_frames()[0]) {
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() <= 1e-6, "{p:?} vs {q:?}");
        }
    }
    // and the Khronos validator agrees, when it is installed
    validates(&c, "repaired.glb");
}

/// RobotExpressive's hand Hand.L keeps its skin (its joints move rigidly): the repaired output
/// (normalized weights, node at the root) plays in three.js exactly as the source does.
#[test]
#[ignore = "needs SAC_DATA"]
fn robot_expressive_hand_plays_the_same_in_three_js() {
    let src = sac_testdata::require("threejs/robot-expressive/RobotExpressive.glb");
    if !repo().join("node_modules/three/package.json").exists() {
        println!("SKIPPED: node_modules/three missing (run `npm ci`)");
        return;
    }
    let doc = Document::open(&src).unwrap();
    let c = run(&doc, false);
    assert!(
        c.notices
            .iter()
            .any(|n| n.contains("Hand.L") && n.contains("WEIGHTS_0")),
        "{:?}",
        c.notices
    );
    let out = write(&c, "robot.glb");
    let node = (0..doc.count("nodes"))
        .find(|&i| doc.json["nodes"][i]["name"] == json!("Hand.L"))
        .unwrap();
    let mesh = doc.json["nodes"][node]["mesh"].as_u64().unwrap();
    let nclips = doc.count("animations");
    let request = json!({"clips": (0..nclips).map(|a| json!({
        "index": a, "times": [0.0, 0.37, 0.8, 1.5],
        "streams": [{"node": node, "mesh": mesh, "primitive": 0},
                    {"node": node, "mesh": mesh, "primitive": 1}]})).collect::<Vec<_>>()});
    let req = out.with_extension("request.json");
    std::fs::write(&req, serde_json::to_vec(&request).unwrap()).unwrap();
    let eval = |file: &Path| -> Value {
        let o = std::process::Command::new("node")
            .arg(repo().join("tools/three_eval.mjs"))
            .arg(file)
            .arg(&req)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (a, b) = (eval(&src), eval(&out));
    let mut worst: f64 = 0.0;
    let mut extent: f64 = 0.0;
    for (ca, cb) in a["clips"]
        .as_array()
        .unwrap()
        .iter()
        .zip(b["clips"].as_array().unwrap())
    {
        for (sa, sb) in ca["streams"]
            .as_array()
            .unwrap()
            .iter()
            .zip(cb["streams"].as_array().unwrap())
        {
            assert!(sa["found"].as_bool().unwrap() && sb["found"].as_bool().unwrap());
            for (fa, fb) in sa["frames"]
                .as_array()
                .unwrap()
                .iter()
                .zip(sb["frames"].as_array().unwrap())
            {
                for (x, y) in fa.as_array().unwrap().iter().zip(fb.as_array().unwrap()) {
                    let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                    worst = worst.max((x - y).abs());
                    extent = extent.max(x.abs());
                }
            }
        }
    }
    println!("RobotExpressive Hand.L, {nclips} clips: max |source − output| in three.js {worst:.2e} (extent {extent:.2})");
    assert!(worst <= 1e-5 * extent.max(1e-9), "{worst}");
}

/// TANGENT of a baked primitive would not follow the decoded deformation: it is dropped
/// (engines generate tangents when they need them, glTF 2.0 §3.7.2.1), unless the material has
/// a normal texture, where the validator requires them (the rest-pose tangents are kept).
#[test]
fn baked_primitives_lose_stale_tangents() {
    let src = std::fs::read(repo().join("samples/morph_wave.glb")).unwrap();
    let (mut json, bin) = sac_decoder::gltf::parse_glb(&src).unwrap();
    let mut bin = bin.unwrap().to_vec();
    let n = json["accessors"][0]["count"].as_u64().unwrap() as usize;
    let bytes: Vec<u8> = (0..n)
        .flat_map(|_| [1f32, 0.0, 0.0, 1.0])
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let off = bin.len();
    bin.extend_from_slice(&bytes);
    json["buffers"][0]["byteLength"] = json!(bin.len());
    let views = json["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": bytes.len()}));
    let v = views.len() - 1;
    let acc = json["accessors"].as_array_mut().unwrap();
    acc.push(json!({"bufferView": v, "componentType": 5126, "count": n, "type": "VEC4"}));
    let t = acc.len() - 1;
    json["meshes"][0]["primitives"][0]["attributes"]["TANGENT"] = json!(t);
    let doc = Document {
        json: json.clone(),
        buffers: vec![bin.clone()],
    };
    let c = run(&doc, false);
    let attrs = &c.json["meshes"][0]["primitives"][0]["attributes"];
    assert!(attrs.get("TANGENT").is_none(), "{attrs}");
    assert!(attrs.get("NORMAL").is_some() && attrs.get("TEXCOORD_0").is_some());
    // with --keep-source the source still deforms it in viewers without the extension: kept
    let k = run(&doc, true);
    assert!(k.json["meshes"][0]["primitives"][0]["attributes"]
        .get("TANGENT")
        .is_some());
    // a normal-mapped material needs them
    json["materials"][0]["normalTexture"] = json!({"index": 0});
    json["textures"] = json!([{"source": 0}]);
    json["images"] = json!([{"uri": "data:image/png;base64,AA=="}]);
    let doc = Document {
        json,
        buffers: vec![bin],
    };
    let c = run(&doc, false);
    let a = c.json["meshes"][0]["primitives"][0]["attributes"]["TANGENT"]
        .as_u64()
        .expect("TANGENT kept for the normal texture") as usize;
    assert_eq!(c.json["accessors"][a]["type"], json!("VEC4"));
}

/// A morph-only primitive whose targets carry NORMAL (Khronos AnimatedMorphSphere,
/// MorphStressTest): the output keeps NORMAL-only targets with the weights animation and the
/// stream says `normals: "morphTargets"`, so the shaded normals are the source's in every frame;
/// `normal_targets: false` removes them as for any baked primitive.
#[test]
fn normal_targets_shade_the_decoded_frames() {
    let src = std::fs::read(repo().join("samples/morph_wave.glb")).unwrap();
    let (mut json, bin) = sac_decoder::gltf::parse_glb(&src).unwrap();
    let mut bin = bin.unwrap().to_vec();
    // NORMAL displacements: a tilt towards +X (the wave's POSITION displacements are vertical,
    // along the flat sheet's normals)
    let n = json["accessors"][0]["count"].as_u64().unwrap() as usize;
    let tilt: Vec<u8> = (0..n)
        .flat_map(|_| [0.8f32, 0.0, 0.0])
        .flat_map(|x| x.to_le_bytes())
        .collect();
    let off = bin.len();
    bin.extend_from_slice(&tilt);
    json["buffers"][0]["byteLength"] = json!(bin.len());
    let views = json["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": off, "byteLength": tilt.len()}));
    let v = views.len() - 1;
    let acc = json["accessors"].as_array_mut().unwrap();
    acc.push(
        json!({"bufferView": v, "componentType": 5126, "count": n, "type": "VEC3",
        "min": [0.8, 0.0, 0.0], "max": [0.8, 0.0, 0.0]}),
    );
    let a = acc.len() - 1;
    for t in json["meshes"][0]["primitives"][0]["targets"]
        .as_array_mut()
        .unwrap()
    {
        t["NORMAL"] = json!(a);
    }
    let doc = Document {
        json: json.clone(),
        buffers: vec![bin.clone()],
    };
    let c = run(&doc, false);
    let out = &c.json;
    let prim = &out["meshes"][0]["primitives"][0];
    let targets = prim["targets"].as_array().expect("NORMAL targets kept");
    assert_eq!(targets.len(), 3);
    for t in targets {
        assert_eq!(
            t.as_object().unwrap().keys().collect::<Vec<_>>(),
            ["NORMAL"]
        );
    }
    assert_eq!(out["meshes"][0]["weights"], json["meshes"][0]["weights"]);
    let channels = out["animations"][0]["channels"].as_array().unwrap();
    assert!(channels
        .iter()
        .any(|c| c["target"]["path"] == json!("weights")));
    let streams = out["extensions"]["EXT_spectral_animation"]["streams"]
        .as_array()
        .unwrap();
    assert!(streams
        .iter()
        .all(|s| s["normals"] == json!("morphTargets")));
    // the shaded normals: the output's own morphed normals equal the source's in every frame
    let glb = encode_glb(&c.json, &c.bin).unwrap();
    let outdoc = Document::from_bytes(&glb, None).unwrap();
    let descs = stream_descriptors(&outdoc.json).unwrap();
    assert_eq!(
        descs[0].normals,
        sac_decoder::gltf::NormalSource::MorphTargets
    );
    let opts = BakeOptions::default();
    let a = bake_with(&doc, &opts).unwrap();
    let inst = [(0usize, 0usize, 0usize)];
    let b = gltf_sac::bake::bake_instances(&outdoc, &opts, &inst).unwrap();
    let (sa, sb) = (&a[0].streams[0], &b[0].streams[0]);
    assert_eq!(a[0].times, b[0].times);
    assert!(!sa.normals.is_empty());
    let moved = sa
        .normals
        .iter()
        .any(|f| f.iter().zip(&sa.normals[0]).any(|(x, y)| x != y));
    assert!(moved, "the NORMAL targets change the normals over the clip");
    assert_eq!(sa.normals, sb.normals);
    // the output validates
    validates(&c, "normal-targets.glb");
    // opted out: no targets, no weights channel, computed normals
    let opts = ConvertOptions {
        normal_targets: false,
        ..Default::default()
    };
    let c = convert(&doc, None, &opts, |_, _, _, _| {}).unwrap();
    assert!(c.json["meshes"][0]["primitives"][0]
        .get("targets")
        .is_none());
    assert!(c.json.get("animations").is_none());
    assert!(c.json["extensions"]["EXT_spectral_animation"]["streams"][0]
        .get("normals")
        .is_none());
}

/// `--keep-source` on a skinned node with a transform (ignored for skins; the validator warns):
/// the node moves to the scene root without it, and its streams' frames are in world space,
/// which is then the node's space, so they show where the source's skin puts the mesh.
#[test]
fn keep_source_moves_a_transformed_skinned_node_with_world_frames() {
    let doc = sample("skinned_tube.glb");
    let mut json = doc.json.clone();
    json["nodes"][0]["translation"] = json!([1.0, 0.0, 0.5]);
    let doc = Document {
        json,
        buffers: doc.buffers.clone(),
    };
    let c = run(&doc, true);
    assert!(c.json["nodes"][0].get("translation").is_none());
    assert!(c.plan.world_nodes.contains(&0));
    assert!(
        c.notices.iter().any(|n| n.contains("node 0")),
        "{:?}",
        c.notices
    );
    let opts = gltf_sac::convert::conversion_bake_options(30.0);
    let baked = bake_with(&doc, &opts).unwrap();
    let world = baked[0].streams[0].world_frames();
    let s = &c.plan.streams[0];
    assert_eq!(s.frames.len(), world.len() + 1);
    for (a, b) in s.frames[1..].iter().zip(&world) {
        assert_eq!(a, b);
    }
    // and the node-space frames of the plain conversion differ by the translation only where
    // the node keeps it (it loses its skin there, so it is not moved)
    let plain = run(&doc, false);
    assert_eq!(
        plain.json["nodes"][0]["translation"],
        json!([1.0, 0.0, 0.5])
    );
    assert!(plain.plan.world_nodes.is_empty());
}

/// Rate control on glTF input: one search per stream, scored where `verify` measures (the
/// glTF vertices the welded stream expands to). On each sample stream a STED request lands in
/// [0.9, 1] × the request as the decoder's output of the written file measures it against the
/// baked source frames, and the settings recorded in `extras.rateControl` re-encode the
/// stream's bytes exactly.
#[test]
fn rate_control_lands_each_stream_in_its_band() {
    use gltf_sac::convert::{rate_options_from_extras, stream_sequence, RateOptions};
    use gltf_sac::rate::{Outcome, Request};
    for (name, sted) in [("skinned_tube.glb", 0.005), ("morph_wave.glb", 0.005)] {
        let doc = sample(name);
        let req = Request::MaxSted(sted);
        let opts = ConvertOptions {
            rate: Some(RateOptions {
                record: true,
                ..RateOptions::new(req)
            }),
            ..Default::default()
        };
        let c = convert(&doc, None, &opts, |_, _, _, _| {}).unwrap();
        let path = write(&c, &format!("rate-{name}"));
        let file = verify::decode_file(&path).unwrap();
        assert_eq!(file.clips.len(), c.plan.streams.len());
        let sac = SacFile::from_bytes(&std::fs::read(&path).unwrap(), None).unwrap();
        let bufs: Vec<&[u8]> = sac.buffers.iter().map(|b| b.as_slice()).collect();
        for (k, (clip, s)) in file.clips.iter().zip(&c.plan.streams).enumerate() {
            let rate = c.encoded[k].rate.as_ref().expect("a rate summary");
            assert_eq!(rate.outcome, Outcome::Met, "{name}: {:?}", rate.trial());
            // the decoder's output of the file against the baked source frames (glTF vertices)
            let d = gltf_sac::metrics::distortion(&s.frames, &clip.frames, &clip.triangles);
            assert!(
                d.sted <= sted && d.sted >= 0.9 * sted,
                "{name} stream {k}: STED {} for a request of {sted}",
                d.sted
            );
            // exactly what the search measured, so what `verify` prints is what was asked for
            assert_eq!(d, rate.trial().distortion, "{name} stream {k}");
            let r = verify::report(&s.frames, clip, file.file_bytes).unwrap();
            assert_eq!(r.sted, d.sted);
            assert_eq!(r.bpvf, rate.trial().bpvf, "{name} stream {k}");
            // the recorded settings reproduce the stream
            let x = &clip.extras["rateControl"];
            assert_eq!(x["request"]["maxSted"], json!(sted), "{x}");
            assert_eq!(x["outcome"], json!("met"));
            let achieved = x["achieved"]["sted"].as_f64().unwrap();
            assert!(
                (achieved - d.sted).abs() <= 5e-4 * d.sted,
                "{achieved} vs {}",
                d.sted
            );
            assert_eq!(
                x["settings"]["sideCoarseness"],
                json!(rate.trial().config.side),
                "{x}"
            );
            // a STED request fits the trajectory layer to edge lengths; the record says so
            assert_eq!(x["settings"]["trajectoryFit"], json!("edgeLength"), "{x}");
            let o = rate_options_from_extras(&clip.extras, &opts.encoder).expect("settings");
            let again =
                gltf_sac::encode::encode(&stream_sequence(&c.plan, k), &o, |_, _| {}).unwrap();
            let d = &stream_descriptors(&sac.json).unwrap()[k];
            let bytes = buffer_view_bytes(&sac.json, &bufs, d.buffer_view).unwrap();
            assert_eq!(again.bytes, bytes, "{name} stream {k}: {o:?}");
        }
        validates(&c, &format!("rate-{name}"));
    }
}

/// The CLI with a rate request on glTF input: a preset converts and `verify` holds the file to
/// it; an unreachable STED and a too-low bpvf exit 1 naming the clip and node, with a valid
/// file holding the closest setting; `--step` with a request is refused.
#[test]
fn rate_control_cli_on_gltf_input() {
    let dir = std::env::temp_dir().join(format!("gltf-sac-rate-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = repo().join("samples/skinned_tube.glb");
    let cli = |args: &[&str], out: &Path| convert_cli(&src, out, args);
    let verify_sted = |out: &Path, max: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_gltf-sac"))
            .arg("verify")
            .arg(&src)
            .arg(out)
            .args(["--max-sted", max])
            .output()
            .unwrap()
            .status
            .success()
    };
    // a preset: best effort, exit 0, one line per stream naming it
    let out = dir.join("medium.glb");
    let (code, err) = cli(&["-q", "medium"], &out);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains(r#"rate control, clip "bend" node 0: STED 0.04 requested"#),
        "{err}"
    );
    assert!(verify_sted(&out, "0.04"));
    // by default the record is the request alone (verify's threshold), not the settings
    let r = &verify::decode_file(&out).unwrap().clips[0].extras["rateControl"];
    assert_eq!(
        r,
        &json!({"request": {"maxSted": 0.04, "maxError": 0.02}}),
        "{r}"
    );
    // far below what SAC reaches: the best file, exit 1, the stream named
    let out = dir.join("unreachable.glb");
    let (code, err) = cli(&["--max-sted", "1e-5", "--record-settings"], &out);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains(r#"below what SAC reaches on clip "bend" node 0"#),
        "{err}"
    );
    assert!(
        err.contains(r#"1 of 1 stream(s) miss the request (clip "bend" node 0)"#),
        "{err}"
    );
    let file = verify::decode_file(&out).unwrap();
    assert_eq!(
        file.clips[0].extras["rateControl"]["outcome"],
        json!("unreachable")
    );
    validates_file(&out);
    // a rate below the side information's
    let out = dir.join("too-low.glb");
    let (code, err) = cli(&["--bpvf", "0.01"], &out);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("side information"), "{err}");
    assert!(verify::decode_file(&out).is_ok());
    // the steps are the search's to choose
    let (code, err) = cli(
        &["--max-sted", "0.01", "--step", "0.01"],
        &dir.join("x.glb"),
    );
    assert_eq!(code, Some(2));
    assert!(err.contains("drop --step"), "{err}");
}

/// What the CLI does before compressing: a base POSITION snapped to the exponential filter's
/// grid (`position_bits`) is coded with that filter, the triangles in the order the triangle
/// codec keeps (`meshopt_triangles`) are coded with it, both decode to what the streams were
/// encoded on, and the conversion stays within its bounds.
#[test]
fn bases_prepared_for_meshopt_code_with_its_filter_and_triangle_codec() {
    use gltf_sac::gltf::meshopt::{compress, EXTENSION};
    let opts = ConvertOptions {
        position_bits: Some(16),
        meshopt_triangles: true,
        ..Default::default()
    };
    let doc = sample("skinned_tube.glb");
    let c = convert(&doc, None, &opts, |_, _, _, _| {}).unwrap();
    let plain = run(&doc, false);
    let (json, bin, _) = compress(&c.json, &c.bin).unwrap();
    let d = &stream_descriptors(&json).unwrap()[0];
    let pos = json["meshes"][d.mesh]["primitives"][d.primitive]["attributes"]["POSITION"]
        .as_u64()
        .unwrap() as usize;
    let view = json["accessors"][pos]["bufferView"].as_u64().unwrap() as usize;
    let ext = &json["bufferViews"][view]["extensions"][EXTENSION];
    assert_eq!(ext["filter"], json!("EXPONENTIAL"), "{ext}");
    let idx = json["meshes"][d.mesh]["primitives"][d.primitive]["indices"]
        .as_u64()
        .unwrap() as usize;
    let view = json["accessors"][idx]["bufferView"].as_u64().unwrap() as usize;
    let ext = &json["bufferViews"][view]["extensions"][EXTENSION];
    assert_eq!(ext["mode"], json!("TRIANGLES"), "{ext}");
    // within 2^-16 of the diagonal of the unsnapped rest pose, and not all equal to it
    let (mut unpacked, mut buffers) = (json.clone(), vec![bin.clone(), Vec::new()]);
    sac_decoder::gltf::meshopt::decompress(&mut unpacked, &mut buffers).unwrap();
    let snapped = read_stream_mesh(&unpacked, &[&buffers[0]], d)
        .unwrap()
        .positions;
    let exact = read_stream_mesh(
        &plain.json,
        &[&plain.bin],
        &stream_descriptors(&plain.json).unwrap()[0],
    )
    .unwrap()
    .positions;
    let diag = {
        let (lo, hi) = exact
            .iter()
            .fold(([f32::MAX; 3], [f32::MIN; 3]), |(lo, hi), p| {
                (
                    std::array::from_fn(|k| lo[k].min(p[k])),
                    std::array::from_fn(|k| hi[k].max(p[k])),
                )
            });
        (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f32>().sqrt()
    };
    let worst = snapped
        .iter()
        .zip(&exact)
        .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
        .fold(0f32, f32::max);
    assert!(worst > 0.0 && worst <= diag / 65536.0, "{worst} of {diag}");
    // the engine API plays the compressed file exactly as the uncompressed one
    plays_as_uncompressed_and_verifies(c, json, bin, "skinned_tube-snapped");
}

/// EXT_meshopt_compression of a converted sample (what the CLI does by default): the layout the
/// extension and the validator check, the stream raw, the views the SAC decoder reads coded
/// and decoding to exactly what the encoder saw, the engine API playing the same frames, and
/// `verify` reading the compressed file at the same errors.
#[test]
fn compressed_output_codes_the_decoder_views_exactly_and_verifies() {
    use gltf_sac::gltf::meshopt::{compress, EXTENSION};
    let c = run(&sample("skinned_tube.glb"), false);
    let (json, bin, report) = compress(&c.json, &c.bin).unwrap();
    assert!(
        report.skipped.is_none() && report.coded_views > 0,
        "{report:?}"
    );
    assert!(bin.len() < c.bin.len(), "{} vs {}", bin.len(), c.bin.len());
    for key in ["extensionsUsed", "extensionsRequired"] {
        assert!(
            json[key].as_array().unwrap().contains(&json!(EXTENSION)),
            "{key}"
        );
    }
    let buffers = json["buffers"].as_array().unwrap();
    assert_eq!(buffers.len(), 2);
    assert_eq!(buffers[0]["byteLength"], json!(bin.len()));
    assert!(buffers[1].get("uri").is_none());
    assert_eq!(buffers[1]["extensions"][EXTENSION]["fallback"], json!(true));
    let fallback_len = buffers[1]["byteLength"].as_u64().unwrap();
    for (i, v) in json["bufferViews"].as_array().unwrap().iter().enumerate() {
        let off = v["byteOffset"].as_u64().unwrap_or(0);
        assert_eq!(off % 4, 0, "bufferView {i}");
        let Some(ext) = v.get("extensions").map(|e| &e[EXTENSION]) else {
            assert_eq!(v["buffer"], json!(0), "bufferView {i}");
            continue;
        };
        let (stride, count) = (
            ext["byteStride"].as_u64().unwrap(),
            ext["count"].as_u64().unwrap(),
        );
        assert_eq!(v["buffer"], json!(1), "bufferView {i}");
        assert!(off + v["byteLength"].as_u64().unwrap() <= fallback_len);
        assert_eq!(
            stride * count,
            v["byteLength"].as_u64().unwrap(),
            "bufferView {i}"
        );
        match ext["mode"].as_str().unwrap() {
            "ATTRIBUTES" => assert!(stride % 4 == 0 && stride <= 256, "bufferView {i}"),
            "TRIANGLES" => assert!((stride == 2 || stride == 4) && count % 3 == 0),
            "INDICES" => assert!(stride == 2 || stride == 4, "bufferView {i}"),
            m => panic!("bufferView {i}: mode {m}"),
        }
        let (eo, el) = (
            ext["byteOffset"].as_u64().unwrap(),
            ext["byteLength"].as_u64().unwrap(),
        );
        assert!(ext["buffer"] == json!(0) && eo % 4 == 0 && eo + el <= bin.len() as u64);
    }
    // the stream bytes: a raw view, byte for byte the same; base POSITION, indices and
    // vertexMap: coded, and decoded to exactly the uncompressed document's
    let d = &stream_descriptors(&json).unwrap()[0];
    let before = &stream_descriptors(&c.json).unwrap()[0];
    let raw = |j: &Value, b: &[u8], v: usize| buffer_view_bytes(j, &[b, &[]], v).unwrap().to_vec();
    assert_eq!(
        raw(&json, &bin, d.buffer_view),
        raw(&c.json, &c.bin, before.buffer_view)
    );
    let coded = |a: &Value| {
        let v = a.as_u64().unwrap() as usize;
        let v = json["accessors"][v]["bufferView"].as_u64().unwrap() as usize;
        json["bufferViews"][v]
            .pointer(&format!("/extensions/{EXTENSION}"))
            .is_some()
    };
    let prim = &json["meshes"][d.mesh]["primitives"][d.primitive];
    assert!(coded(&prim["attributes"]["POSITION"]) && coded(&prim["indices"]));
    let ext = &json["extensions"]["EXT_spectral_animation"]["streams"][0];
    assert!(coded(&ext["vertexMap"]));
    let e = read_stream_mesh(&json, &[&bin, &[]], d)
        .unwrap_err()
        .to_string();
    assert!(e.contains(EXTENSION), "{e}");
    let (mut plain, mut buffers) = (json.clone(), vec![bin.clone(), Vec::new()]);
    assert!(sac_decoder::gltf::meshopt::decompress(&mut plain, &mut buffers).unwrap());
    let mesh = read_stream_mesh(&plain, &[&buffers[0]], d).unwrap();
    let mesh0 = read_stream_mesh(&c.json, &[&c.bin], before).unwrap();
    assert_eq!(
        (mesh.positions, mesh.gltf_triangles),
        (mesh0.positions, mesh0.gltf_triangles)
    );
    assert_eq!(mesh.vertex_map, mesh0.vertex_map);
    // the engine API opens the compressed GLB itself and plays the uncompressed file's frames
    plays_as_uncompressed_and_verifies(c, json, bin, "skinned_tube-meshopt");
}

/// `json` + `bin`, the compressed form of the skinned_tube conversion `c`, written as a GLB:
/// the engine API opens it and plays `c`'s frames bit for bit, it validates, and `verify`
/// holds it to the sample within the defaults' errors.
fn plays_as_uncompressed_and_verifies(c: Converted, json: Value, bin: Vec<u8>, name: &str) {
    let p0 = write(&c, &format!("{name}-plain.glb"));
    let p = write(&Converted { json, bin, ..c }, &format!("{name}.glb"));
    let frames = |p: &std::path::Path| {
        let bytes = std::fs::read(p).unwrap();
        let asset = sac_decoder::engine::Asset::from_glb(&bytes).unwrap();
        let frames = asset.player(0).unwrap().decode_all().unwrap();
        frames
    };
    assert_eq!(frames(&p), frames(&p0));
    // the engine decodes only the views the stream reads; the others stay coded
    let coded = |j: &Value| {
        j["bufferViews"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|v| v.pointer("/extensions/EXT_meshopt_compression").is_some())
            .count()
    };
    let bytes = std::fs::read(&p).unwrap();
    let asset = sac_decoder::engine::Asset::from_glb(&bytes).unwrap();
    let (source, _) = sac_decoder::gltf::parse_glb(&bytes).unwrap();
    let read = sac_decoder::gltf::meshopt::stream_views(&source).len();
    assert!(read >= 2, "{read} coded views the stream reads");
    assert_eq!(coded(asset.json()), coded(&source) - read);
    validates_file(&p);
    let file = verify::decode_file(&p).unwrap();
    let originals =
        verify::gltf_originals(&repo().join("samples/skinned_tube.glb"), &file).unwrap();
    let r = verify::report(&originals[0], &file.clips[0], file.file_bytes).unwrap();
    assert!(r.max_error < 0.03 && r.kg < 1.0, "{r:?}");
}

/// The skinned tube with its vertices shuffled (every attribute and the indices alike):
/// the same mesh, laid out as badly as a mesh can be.
fn shuffled_tube() -> (Value, Vec<u8>) {
    let src = std::fs::read(repo().join("samples/skinned_tube.glb")).unwrap();
    let (json, bin) = sac_decoder::gltf::parse_glb(&src).unwrap();
    let bin = bin.unwrap().to_vec();
    let prim = json["meshes"][0]["primitives"][0].clone();
    let n = json["accessors"][prim["attributes"]["POSITION"].as_u64().unwrap() as usize]["count"]
        .as_u64()
        .unwrap() as usize;
    // new vertex i is old vertex shuffle[i] (a stride coprime to n)
    let step = (n / 2 + 1..n).find(|k| gcd(*k, n) == 1).unwrap();
    let shuffle: Vec<u32> = (0..n).map(|i| (i * step % n) as u32).collect();
    let mut out = bin.clone();
    let view_of = |a: usize| {
        let acc = &json["accessors"][a];
        let v = &json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let off = v["byteOffset"].as_u64().unwrap_or(0) + acc["byteOffset"].as_u64().unwrap_or(0);
        let comps = match acc["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            _ => 4,
        };
        let csize = match acc["componentType"].as_u64().unwrap() {
            5120 | 5121 => 1,
            5122 | 5123 => 2,
            _ => 4,
        };
        let size = v["byteStride"]
            .as_u64()
            .map_or(comps * csize, |s| s as usize);
        (off as usize, size, acc["count"].as_u64().unwrap() as usize)
    };
    for (_, a) in prim["attributes"].as_object().unwrap() {
        let (off, size, count) = view_of(a.as_u64().unwrap() as usize);
        assert_eq!(count, n);
        for (i, &o) in shuffle.iter().enumerate() {
            let (d, s) = (off + i * size, off + o as usize * size);
            out[d..d + size].copy_from_slice(&bin[s..s + size]);
        }
    }
    let (off, _, count) = view_of(prim["indices"].as_u64().unwrap() as usize);
    let mut inverse = vec![0u16; n];
    for (i, &o) in shuffle.iter().enumerate() {
        inverse[o as usize] = i as u16;
    }
    for k in 0..count {
        let at = off + 2 * k;
        let old = u16::from_le_bytes([bin[at], bin[at + 1]]);
        out[at..at + 2].copy_from_slice(&inverse[old as usize].to_le_bytes());
    }
    (json, out)
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// A primitive whose vertices are out of order is written in the order meshopt codes best
/// (triangles for the vertex cache, vertices by first use): every attribute and the stream
/// follow the one order, the frames play like the source, and the file codes smaller.
#[test]
fn a_shuffled_primitive_is_reordered_and_plays_like_its_source() {
    use gltf_sac::gltf::meshopt::compress;
    let (json, bin) = shuffled_tube();
    let doc = Document {
        json: json.clone(),
        buffers: vec![bin.clone()],
    };
    let c = run(&doc, false);
    let order = c
        .plan
        .vertex_orders
        .get(&0)
        .expect("the shuffled tube is reordered");
    // the output's UVs are the source's, in that order
    let out = Document {
        json: c.json.clone(),
        buffers: vec![c.bin.clone()],
    };
    let uv = |d: &Document| {
        let a = d.json["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"].as_u64();
        d.accessor(a.unwrap() as usize).unwrap()
    };
    let (out_uv, src_uv) = (uv(&out), uv(&doc));
    for (i, &o) in order.iter().enumerate() {
        assert_eq!(out_uv.element(i), src_uv.element(o as usize), "vertex {i}");
    }
    // each output triangle is a source triangle (its corners rotated at most)
    let mut source: Vec<[u32; 3]> = doc.primitive(0, 0).unwrap().triangles;
    let mut output: Vec<[u32; 3]> = out.primitive(0, 0).unwrap().triangles;
    source.iter_mut().for_each(|t| *t = canonical(*t));
    output
        .iter_mut()
        .for_each(|t| *t = canonical(t.map(|v| order[v as usize])));
    source.sort();
    output.sort();
    assert_eq!(source, output);
    // the stream plays like the source: verify re-plans it in the same order
    let p = write(&c, "shuffled_tube.glb");
    let sp = std::env::temp_dir().join(format!("gltf-sac-shuffled-{}.glb", std::process::id()));
    std::fs::write(&sp, encode_glb(&json, &bin).unwrap()).unwrap();
    let file = verify::decode_file(&p).unwrap();
    let originals = verify::gltf_originals(&sp, &file).unwrap();
    let r = verify::report(&originals[0], &file.clips[0], file.file_bytes).unwrap();
    assert!(r.max_error < 0.03 && r.kg < 1.0, "{r:?}");
    std::fs::remove_file(&sp).unwrap();
    // compressed, it is about as small as the sample in its own row order (which reorder.rs
    // keeps): the shuffle is undone
    let plain = run(&sample("skinned_tube.glb"), false);
    assert!(plain.plan.vertex_orders.is_empty());
    let (a, b) = (
        compress(&c.json, &c.bin).unwrap().1.len(),
        compress(&plain.json, &plain.bin).unwrap().1.len(),
    );
    println!("compressed buffer: reordered {a} bytes, in row order {b}");
    assert!(a < b + b / 10, "reordered: {a} bytes, in row order: {b}");
}

/// A triangle with its smallest corner first (the same triangle under rotation).
fn canonical(t: [u32; 3]) -> [u32; 3] {
    let k = (0..3).min_by_key(|&k| t[k]).unwrap();
    [t[k], t[(k + 1) % 3], t[(k + 2) % 3]]
}

/// `--bake auto` writes the asset in its source form (skin and channels as they are, no
/// extension) where that is smaller than the baked file, and says so; `--bake all` (the
/// default) bakes and says the baked file is the larger. skinned_tube at the default settings:
/// its 61-frame stream costs more than its two joints' channels.
#[test]
fn bake_auto_keeps_the_source_form_where_it_is_smaller() {
    let dir = std::env::temp_dir().join(format!("gltf-sac-bake-auto-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let src = repo().join("samples/skinned_tube.glb");
    let cli = |args: &[&str], out: &Path| {
        let (code, err) = convert_cli(&src, out, args);
        assert_eq!(code, Some(0), "{err}");
        err
    };
    let (auto, all) = (dir.join("auto.glb"), dir.join("all.glb"));
    let err = cli(&["--bake", "auto"], &auto);
    assert!(
        err.contains("every clip is kept in its source form"),
        "{err}"
    );
    assert!(err.contains("source form, nothing baked"), "{err}");
    let err_all = cli(&[], &all);
    assert!(
        err_all.contains("--bake auto keeps every clip in its source form"),
        "{err_all}"
    );
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    assert!(
        size(&auto) < size(&all),
        "{} vs {}",
        size(&auto),
        size(&all)
    );
    let (json, _) = sac_decoder::gltf::parse_glb(&std::fs::read(&auto).unwrap()).unwrap();
    let (source, _) = sac_decoder::gltf::parse_glb(&std::fs::read(&src).unwrap()).unwrap();
    assert!(json.pointer("/extensions/EXT_spectral_animation").is_none());
    assert_eq!(json["skins"][0]["joints"], source["skins"][0]["joints"]);
    assert_eq!(json["animations"].as_array().map(Vec::len), Some(1));
    let required = json["extensionsRequired"].as_array().unwrap();
    assert!(required.contains(&json!("EXT_meshopt_compression")));
    validates_file(&auto);
    // its decompressed positions, integers on the asset's 16-bit grid with the grid folded
    // into the inverse bind matrices, skin as the source's do: within half a step a component
    // through each joint's matrix
    let mut j = json.clone();
    let glb = std::fs::read(&auto).unwrap();
    let bin = sac_decoder::gltf::parse_glb(&glb)
        .unwrap()
        .1
        .unwrap()
        .to_vec();
    let mut bufs = vec![bin, Vec::new()];
    assert!(gltf_sac::gltf::meshopt::decompress(&mut j, &mut bufs).unwrap());
    assert!(required.contains(&json!("KHR_mesh_quantization")));
    // (accessor a's elements as f64: f32, or UNSIGNED_SHORT padded to 8 bytes)
    let read = |j: &Value, b: &[u8], a: u64, comps: usize| -> Vec<f64> {
        let acc = &j["accessors"][a as usize];
        let v = &j["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
        let o = (v["byteOffset"].as_u64().unwrap_or(0) + acc["byteOffset"].as_u64().unwrap_or(0))
            as usize;
        let n = acc["count"].as_u64().unwrap() as usize;
        let ushort = acc["componentType"] == json!(5123);
        let stride = v["byteStride"].as_u64().map_or(4 * comps, |s| s as usize);
        (0..n)
            .flat_map(|i| (0..comps).map(move |c| (i, c)))
            .map(|(i, c)| {
                let k = o + i * stride;
                if ushort {
                    u16::from_le_bytes(b[k + 2 * c..k + 2 * c + 2].try_into().unwrap()) as f64
                } else {
                    f32::from_le_bytes(b[k + 4 * c..k + 4 * c + 4].try_into().unwrap()) as f64
                }
            })
            .collect()
    };
    let src_glb = std::fs::read(&src).unwrap();
    let (sj, sb) = sac_decoder::gltf::parse_glb(&src_glb).unwrap();
    let sb = sb.unwrap();
    let position = |j: &Value| {
        j["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
            .as_u64()
            .unwrap()
    };
    let ibm = |j: &Value| j["skins"][0]["inverseBindMatrices"].as_u64().unwrap();
    assert_eq!(
        j["accessors"][position(&j) as usize]["componentType"],
        json!(5123)
    );
    let (p, q) = (
        read(&j, &bufs[0], position(&j), 3),
        read(&sj, sb, position(&sj), 3),
    );
    let (mp, mq) = (read(&j, &bufs[0], ibm(&j), 16), read(&sj, sb, ibm(&sj), 16));
    assert_eq!(p.len(), q.len());
    let point = |m: &[f64], x: &[f64]| -> Vec<f64> {
        (0..3)
            .map(|r| (0..3).map(|k| m[4 * k + r] * x[k]).sum::<f64>() + m[12 + r])
            .collect()
    };
    let diag = (0..3)
        .map(|c| {
            let it = q.iter().skip(c).step_by(3);
            let (lo, hi) = it.fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
            (hi - lo).powi(2)
        })
        .sum::<f64>()
        .sqrt();
    let mut err = 0f64;
    for (x, y) in p.chunks_exact(3).zip(q.chunks_exact(3)) {
        for (a, b) in mp.chunks_exact(16).zip(mq.chunks_exact(16)) {
            let (u, w) = (point(a, x), point(b, y));
            err = (0..3).map(|k| (u[k] - w[k]).abs()).fold(err, f64::max);
        }
    }
    // the tube stands unscaled at bind: half a step of 2^-16 of its diagonal, on 3 axes
    assert!(
        err > 0.0 && err <= 3.0 * 0.5 * diag / 65536.0 + 1e-6,
        "{err} (diagonal {diag})"
    );
}
