//! Container round trip: write_sac → the decoder's GLB reader (exact), the extension JSON
//! against schema/*.schema.json, .gltf variants, and the morph-target export.

use gltf_sac::container::{
    self, read_sac, to_glb_bytes, write_document, write_morph_animation, write_sac, BasisMode,
    OutputFormat, StreamRecord, EXTENSION_NAME,
};
use sac_decoder::gltf::{buffer_view_bytes, parse_glb, read_base_mesh, stream_descriptors};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// A (w × h) grid in the xy plane with a little z relief, 2 triangles per cell.
fn grid(w: usize, h: usize) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for j in 0..h {
        for i in 0..w {
            let (x, y) = (i as f32 * 0.1, j as f32 * 0.1);
            p.push([x, y, 0.05 * (3.0 * x).sin() * (2.0 * y).cos()]);
        }
    }
    let mut t = Vec::new();
    for j in 0..h - 1 {
        for i in 0..w - 1 {
            let a = (j * w + i) as u32;
            let b = a + 1;
            let c = a + w as u32;
            let d = c + 1;
            t.push([a, b, d]);
            t.push([a, d, c]);
        }
    }
    (p, t)
}

fn fake_streams(n: usize) -> Vec<StreamRecord> {
    vec![
        StreamRecord {
            name: "wave".into(),
            bytes: (0..37u32).map(|i| (i * 7 + 1) as u8).collect(),
            frame_count: 25,
            frame_rate: 30.0,
            vertex_count: n,
            basis: BasisMode::Derived,
            extras: None,
        },
        StreamRecord {
            name: "twist ünïcode".into(),
            bytes: vec![0xAB; 1001],
            frame_count: 1,
            frame_rate: 23.976,
            vertex_count: n,
            basis: BasisMode::Embedded,
            extras: None,
        },
    ]
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("container-test");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Everything a reader needs, checked for exactness against what was written.
fn check_sac_json(
    json: &Value,
    bufs: &[&[u8]],
    base: &[[f32; 3]],
    tris: &[[u32; 3]],
    streams: &[StreamRecord],
) {
    assert!(json["extensionsUsed"]
        .as_array()
        .unwrap()
        .contains(&json!(EXTENSION_NAME)));
    assert!(json.get("extensionsRequired").is_none());
    assert_eq!(json["scene"], json!(0));
    assert_eq!(json["scenes"][0]["nodes"], json!([0]));
    assert_eq!(json["nodes"][0]["mesh"], json!(0));

    let descs = stream_descriptors(json).unwrap();
    assert_eq!(descs.len(), streams.len());
    for (d, s) in descs.iter().zip(streams) {
        assert_eq!(d.name, s.name);
        assert_eq!((d.mesh, d.primitive, d.node), (0, 0, Some(0)));
        assert_eq!(d.frame_count, s.frame_count);
        assert_eq!(d.frame_rate, s.frame_rate);
        assert_eq!(d.vertex_count, s.vertex_count);
        assert_eq!(d.basis, s.basis.as_str());
        let view = &json["bufferViews"][d.buffer_view];
        assert_eq!(view["byteOffset"].as_u64().unwrap() % 4, 0);
        assert!(view.get("target").is_none() && view.get("byteStride").is_none());
        assert_eq!(
            buffer_view_bytes(json, bufs, d.buffer_view).unwrap(),
            &s.bytes[..]
        );
    }
    let (p, t) = read_base_mesh(json, bufs, 0, 0).unwrap();
    assert_eq!(p, base);
    assert_eq!(t, tris);

    // NORMAL: unit length, one per vertex.
    let prim = &json["meshes"][0]["primitives"][0];
    assert_eq!(prim["mode"], json!(4));
    let acc = &json["accessors"][prim["attributes"]["NORMAL"].as_u64().unwrap() as usize];
    assert_eq!(acc["count"].as_u64().unwrap() as usize, base.len());
    let view = buffer_view_bytes(json, bufs, acc["bufferView"].as_u64().unwrap() as usize).unwrap();
    for v in view.chunks_exact(12) {
        let c: Vec<f32> = v
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        let l = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        assert!((l - 1.0).abs() < 1e-6, "normal length {l}");
    }
    // POSITION min/max are the exact f32 extremes.
    let pacc = &json["accessors"][prim["attributes"]["POSITION"].as_u64().unwrap() as usize];
    for c in 0..3 {
        let lo = base.iter().map(|p| p[c]).fold(f32::INFINITY, f32::min);
        let hi = base.iter().map(|p| p[c]).fold(f32::NEG_INFINITY, f32::max);
        assert_eq!(pacc["min"][c].as_f64().unwrap() as f32, lo);
        assert_eq!(pacc["max"][c].as_f64().unwrap() as f32, hi);
        assert_eq!(pacc["min"][c].as_f64().unwrap(), lo as f64);
    }
}

#[test]
fn glb_round_trip_is_exact() {
    let (base, tris) = grid(9, 7);
    let streams = fake_streams(base.len());
    let path = tmp("roundtrip.glb");
    write_sac(&path, &base, &tris, &streams).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(
        bytes,
        to_glb_bytes(&base, &tris, &streams).unwrap(),
        "deterministic"
    );
    let (json, bin) = parse_glb(&bytes).unwrap();
    let bin = bin.unwrap();
    assert_eq!(
        json["buffers"][0]["byteLength"].as_u64().unwrap() as usize,
        bin.len()
    );
    check_sac_json(&json, &[bin], &base, &tris, &streams);
    // u16 indices for a small mesh.
    let idx = json["meshes"][0]["primitives"][0]["indices"]
        .as_u64()
        .unwrap() as usize;
    assert_eq!(json["accessors"][idx]["componentType"], json!(5123));
}

#[test]
fn gltf_external_bin_and_data_uri() {
    let (base, tris) = grid(5, 4);
    let streams = fake_streams(base.len());
    let path = tmp("external.gltf");
    write_sac(&path, &base, &tris, &streams).unwrap();
    assert!(tmp("external.bin").exists());
    let f = read_sac(&path).unwrap();
    assert_eq!(f.json["buffers"][0]["uri"], json!("external.bin"));
    let bufs: Vec<&[u8]> = f.buffers.iter().map(Vec::as_slice).collect();
    check_sac_json(&f.json, &bufs, &base, &tris, &streams);

    // Data URI variant, via the lower-level document writer.
    let glb = to_glb_bytes(&base, &tris, &streams).unwrap();
    let (json, bin) = parse_glb(&glb).unwrap();
    let path = tmp("embedded.gltf");
    write_document(&path, &json, bin.unwrap(), OutputFormat::GltfDataUri).unwrap();
    let f = read_sac(&path).unwrap();
    assert!(f.json["buffers"][0]["uri"]
        .as_str()
        .unwrap()
        .starts_with("data:"));
    let bufs: Vec<&[u8]> = f.buffers.iter().map(Vec::as_slice).collect();
    check_sac_json(&f.json, &bufs, &base, &tris, &streams);
}

#[test]
fn large_mesh_uses_u32_indices() {
    // 70 000 vertices, a handful of triangles touching the last ones.
    let n = 70_000usize;
    let base: Vec<[f32; 3]> = (0..n)
        .map(|i| [i as f32, (i % 7) as f32, (i % 3) as f32])
        .collect();
    let tris: Vec<[u32; 3]> = (0..n as u32 - 2)
        .step_by(3)
        .map(|i| [i, i + 1, i + 2])
        .collect();
    let glb = to_glb_bytes(&base, &tris, &fake_streams(n)).unwrap();
    let (json, bin) = parse_glb(&glb).unwrap();
    let idx = json["meshes"][0]["primitives"][0]["indices"]
        .as_u64()
        .unwrap() as usize;
    assert_eq!(json["accessors"][idx]["componentType"], json!(5125));
    let (p, t) = read_base_mesh(&json, &[bin.unwrap()], 0, 0).unwrap();
    assert_eq!((p, t), (base, tris));
}

// ---- JSON schema -------------------------------------------------------------------------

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
            // Stand-ins for the two glTF 2.0 core schemas the Khronos extension schemas use.
            "glTFProperty.schema.json" => Ok(json!({
                "$schema": "https://json-schema.org/draft/2020-12/schema",
                "type": "object",
                "properties": {"extensions": {"type": "object"}, "extras": {}}
            })),
            "glTFid.schema.json" => Ok(json!({
                "$schema": "https://json-schema.org/draft/2020-12/schema",
                "type": "integer", "minimum": 0
            })),
            _ => {
                let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join("schema")
                    .join(&name);
                Ok(serde_json::from_slice(&std::fs::read(&path)?)?)
            }
        }
    }
}

fn extension_validator() -> jsonschema::Validator {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("schema/glTF.EXT_spectral_animation.schema.json");
    let schema: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    jsonschema::options()
        .with_draft(jsonschema::Draft::Draft202012)
        .with_retriever(SchemaDir)
        .build(&schema)
        .expect("extension schema compiles")
}

fn errors(v: &jsonschema::Validator, instance: &Value) -> Vec<String> {
    v.iter_errors(instance)
        .map(|e| format!("{} at {}", e, e.instance_path))
        .collect()
}

#[test]
fn extension_json_matches_schema() {
    let (base, tris) = grid(6, 6);
    let glb = to_glb_bytes(&base, &tris, &fake_streams(base.len())).unwrap();
    let (json, _) = parse_glb(&glb).unwrap();
    let ext = &json["extensions"][EXTENSION_NAME];
    let v = extension_validator();
    assert_eq!(errors(&v, ext), Vec::<String>::new());

    // Negative cases: each must fail the schema.
    type Mutation = Box<dyn Fn(&mut Value)>;
    let bad: Vec<(&str, Mutation)> = vec![
        (
            "unknown basis",
            Box::new(|e| e["streams"][0]["basis"] = json!("precomputed")),
        ),
        (
            "frameCount 0",
            Box::new(|e| e["streams"][0]["frameCount"] = json!(0)),
        ),
        (
            "frameRate 0",
            Box::new(|e| e["streams"][0]["frameRate"] = json!(0.0)),
        ),
        (
            "negative mesh",
            Box::new(|e| e["streams"][0]["mesh"] = json!(-1)),
        ),
        (
            "fractional vertexCount",
            Box::new(|e| e["streams"][0]["vertexCount"] = json!(2.5)),
        ),
        (
            "name not a string",
            Box::new(|e| e["streams"][0]["name"] = json!(3)),
        ),
        (
            "missing bufferView",
            Box::new(|e| {
                e["streams"][0]
                    .as_object_mut()
                    .unwrap()
                    .remove("bufferView");
            }),
        ),
        ("empty streams", Box::new(|e| e["streams"] = json!([]))),
        ("no streams", Box::new(|e| *e = json!({}))),
        (
            "streams not an array",
            Box::new(|e| e["streams"] = json!({"a": 1})),
        ),
    ];
    for (what, f) in bad {
        let mut e = ext.clone();
        f(&mut e);
        assert!(!v.is_valid(&e), "schema accepted: {what}");
    }
}

#[test]
fn stream_schema_is_draft_2020_12() {
    for name in [
        "glTF.EXT_spectral_animation.schema.json",
        "stream.EXT_spectral_animation.schema.json",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("schema")
            .join(name);
        let schema: Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
        assert_eq!(
            schema["$schema"],
            json!("https://json-schema.org/draft/2020-12/schema")
        );
        assert_eq!(schema["$id"], json!(name));
        assert!(
            jsonschema::meta::is_valid(&schema),
            "{name} is not a valid schema"
        );
    }
}

// ---- morph-target export -----------------------------------------------------------------

#[test]
fn morph_animation_layout() {
    let (base, tris) = grid(6, 5);
    let n = base.len();
    let f_count = 12usize;
    let frames: Vec<Vec<[f32; 3]>> = (0..f_count)
        .map(|f| {
            base.iter()
                .map(|p| [p[0], p[1], p[2] + 0.02 * f as f32 * (p[0] * 5.0).sin()])
                .collect()
        })
        .collect();
    let path = tmp("morph.glb");
    write_morph_animation(&path, &base, &tris, &frames, 24.0, "wave").unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let (json, bin) = parse_glb(&bytes).unwrap();
    let bin = bin.unwrap();
    let bufs = [bin];
    assert!(stream_descriptors(&json).unwrap().is_empty());
    assert!(json.get("extensionsUsed").is_none());

    let mesh = &json["meshes"][0];
    let prim = &mesh["primitives"][0];
    let targets = prim["targets"].as_array().unwrap();
    assert_eq!(targets.len(), f_count);
    assert_eq!(mesh["weights"].as_array().unwrap().len(), f_count);
    assert!(mesh["weights"]
        .as_array()
        .unwrap()
        .iter()
        .all(|w| w.as_f64() == Some(0.0)));
    assert_eq!(
        mesh["extras"]["targetNames"].as_array().unwrap().len(),
        f_count
    );
    let acc = |i: &Value| json["accessors"][i.as_u64().unwrap() as usize].clone();
    let read_f32 = |a: &Value| -> Vec<f32> {
        let b =
            buffer_view_bytes(&json, &bufs, a["bufferView"].as_u64().unwrap() as usize).unwrap();
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    };
    for (f, t) in targets.iter().enumerate() {
        let a = acc(&t["POSITION"]);
        assert_eq!(a["count"].as_u64().unwrap() as usize, n);
        assert!(a.get("min").is_some() && a.get("max").is_some());
        assert_eq!(acc(&t["NORMAL"])["count"].as_u64().unwrap() as usize, n);
        let d = read_f32(&a);
        for v in 0..n {
            for c in 0..3 {
                let r = base[v][c] + d[3 * v + c];
                assert!((r - frames[f][v][c]).abs() <= 1e-6, "frame {f} vertex {v}");
            }
        }
    }
    let anim = &json["animations"][0];
    assert_eq!(anim["name"], json!("wave"));
    assert_eq!(
        anim["channels"][0]["target"],
        json!({"node": 0, "path": "weights"})
    );
    let s = &anim["samplers"][0];
    assert_eq!(s["interpolation"], json!("STEP"));
    let input = acc(&s["input"]);
    let output = acc(&s["output"]);
    assert_eq!(input["count"].as_u64().unwrap() as usize, f_count);
    assert!(input.get("min").is_some() && input.get("max").is_some());
    assert_eq!(
        output["count"].as_u64().unwrap() as usize,
        f_count * f_count
    );
    let times = read_f32(&input);
    let w = read_f32(&output);
    for f in 0..f_count {
        assert_eq!(times[f], f as f32 / 24.0);
        for k in 0..f_count {
            assert_eq!(w[f * f_count + k], if k == f { 1.0 } else { 0.0 });
        }
    }
}

#[test]
fn writer_errors_are_clear() {
    let (base, tris) = grid(3, 3);
    let e = write_morph_animation(
        &tmp("bad.glb"),
        &base,
        &tris,
        &[vec![[0.0; 3]; 2]],
        30.0,
        "x",
    )
    .unwrap_err();
    assert!(e.to_string().contains("frame 0 has 2 vertices"), "{e}");
    let e = to_glb_bytes(&base, &[[0, 1, 99]], &[]).unwrap_err();
    assert!(matches!(e, container::ContainerError::InvalidInput(_)));
    assert!(e.to_string().contains("triangle 0"), "{e}");
    let e = write_sac(Path::new("/nonexistent-dir/x.glb"), &base, &tris, &[]).unwrap_err();
    assert!(e.to_string().contains("/nonexistent-dir/x.glb"), "{e}");
}

#[test]
fn mutated_files_never_panic() {
    let (base, tris) = grid(5, 5);
    let glb = to_glb_bytes(&base, &tris, &fake_streams(base.len())).unwrap();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for n in (0..glb.len()).step_by(7) {
        assert!(container::SacFile::from_bytes(&glb[..n], None).is_err());
    }
    for _ in 0..3000 {
        let mut b = glb.clone();
        for _ in 0..1 + next() % 4 {
            let i = (next() % b.len() as u64) as usize;
            b[i] = next() as u8;
        }
        if let Ok(f) = container::SacFile::from_bytes(&b, None) {
            for i in 0..f.streams.len() {
                let _ = f.stream_bytes(i);
            }
            let _ = f.base_mesh(0, 0);
        }
    }
}

/// The CLI's real output (encoder stream, extras and all) matches the schemas too.
#[test]
fn encoder_output_matches_schema() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("samples");
    let seq = gltf_sac::input::load(
        Some(&root.join("wave.obj")),
        root.join("wave.mdd").to_str().unwrap(),
    )
    .unwrap();
    let opts = gltf_sac::encode::EncoderOptions {
        bases: 30,
        ..Default::default()
    };
    let enc = gltf_sac::encode::encode(&seq, &opts, |_, _| {}).unwrap();
    let rec = StreamRecord {
        name: seq.name.clone(),
        bytes: enc.bytes,
        frame_count: seq.frames.len(),
        frame_rate: 24.0,
        vertex_count: seq.frames[0].len(),
        basis: BasisMode::Derived,
        extras: Some(json!({"bases": enc.bases})),
    };
    let glb = to_glb_bytes(&seq.frames[0], &seq.triangles, &[rec]).unwrap();
    let (json, _) = parse_glb(&glb).unwrap();
    let v = extension_validator();
    assert_eq!(
        errors(&v, &json["extensions"][EXTENSION_NAME]),
        Vec::<String>::new()
    );
}
