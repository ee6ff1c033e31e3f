//! Unit tests of the glTF layer (GLB framing, descriptors, accessors, vertex maps, URIs).

use super::glb::{CHUNK_BIN, CHUNK_JSON, GLB_MAGIC};
use super::*;
use serde_json::json;

fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + if b.is_empty() { 0 } else { 8 + b.len() };
    let mut out = Vec::new();
    out.extend_from_slice(&GLB_MAGIC.to_le_bytes());
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(&CHUNK_JSON.to_le_bytes());
    out.extend_from_slice(&j);
    if !b.is_empty() {
        out.extend_from_slice(&(b.len() as u32).to_le_bytes());
        out.extend_from_slice(&CHUNK_BIN.to_le_bytes());
        out.extend_from_slice(&b);
    }
    out
}

/// A quad (4 vertices, 2 triangles, u16 indices) plus a 5-byte stream.
fn sample() -> (Value, Vec<u8>) {
    let mut bin = Vec::new();
    let pos: [[f32; 3]; 4] = [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]];
    for p in pos {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin.extend_from_slice(b"SACxx");
    let json = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": [EXTENSION_NAME],
        "extensions": {EXTENSION_NAME: {"streams": [{
            "name": "clip", "mesh": 0, "primitive": 0, "node": 0, "bufferView": 2,
            "frameCount": 3, "frameRate": 24.0, "vertexCount": 4, "basis": "derived"
        }]}},
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 4},
            {"bufferView": 1, "componentType": 5123, "type": "SCALAR", "count": 6}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 12},
            {"buffer": 0, "byteOffset": 60, "byteLength": 5}
        ],
        "buffers": [{"byteLength": 65}]
    });
    (json, bin)
}

#[test]
fn round_trip_sample() {
    let (json, bin) = sample();
    let bytes = glb(&json, &bin);
    let (j, b) = parse_glb(&bytes).unwrap();
    let b = b.unwrap();
    let streams = stream_descriptors(&j).unwrap();
    assert_eq!(streams.len(), 1);
    assert_eq!(streams[0].name, "clip");
    assert_eq!(streams[0].node, Some(0));
    assert_eq!(streams[0].frame_count, 3);
    assert_eq!(buffer_view_bytes(&j, &[b], 2).unwrap(), b"SACxx");
    let (p, t) = read_base_mesh(&j, &[b], 0, 0).unwrap();
    assert_eq!(p.len(), 4);
    assert_eq!(p[2], [1., 1., 0.]);
    assert_eq!(t, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn no_extension_is_empty() {
    let (mut json, _) = sample();
    json.as_object_mut().unwrap().remove("extensions");
    assert!(stream_descriptors(&json).unwrap().is_empty());
}

#[test]
fn truncated_glb_every_prefix() {
    let (json, bin) = sample();
    let bytes = glb(&json, &bin);
    for n in 0..bytes.len() {
        assert!(parse_glb(&bytes[..n]).is_err(), "prefix {n} accepted");
    }
}

#[test]
fn bad_chunk_lengths() {
    let (json, bin) = sample();
    let bytes = glb(&json, &bin);
    // JSON chunk length larger than the file.
    let mut b = bytes.clone();
    b[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(parse_glb(&b), Err(DecodeError::BadCount { .. })));
    // BIN chunk length past the end.
    let jlen = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
    let bin_hdr = 20 + jlen;
    let mut b = bytes.clone();
    b[bin_hdr..bin_hdr + 4].copy_from_slice(&(1u32 << 30).to_le_bytes());
    assert!(parse_glb(&b).is_err());
    // Header length says more than the file.
    let mut b = bytes.clone();
    b[8..12].copy_from_slice(&((bytes.len() + 4) as u32).to_le_bytes());
    assert!(matches!(parse_glb(&b), Err(DecodeError::Truncated { .. })));
    // Bad magic / version.
    let mut b = bytes.clone();
    b[0] = b'x';
    assert!(parse_glb(&b).is_err());
    let mut b = bytes.clone();
    b[4] = 1;
    assert!(parse_glb(&b).is_err());
    // BIN first.
    let mut b = bytes.clone();
    b[16..20].copy_from_slice(&CHUNK_BIN.to_le_bytes());
    assert!(parse_glb(&b).is_err());
    // JSON garbage.
    let mut b = bytes;
    b[20] = b'#';
    assert!(matches!(parse_glb(&b), Err(DecodeError::Json(_))));
}

#[test]
fn random_garbage_never_panics() {
    let (json, bin) = sample();
    let bytes = glb(&json, &bin);
    let mut state = 0x1234_5678_9abc_def0u64;
    for _ in 0..2000 {
        let mut b = bytes.clone();
        for _ in 0..4 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let pos = (state % b.len() as u64) as usize;
            b[pos] = (state >> 32) as u8;
        }
        if let Ok((j, Some(bin))) = parse_glb(&b) {
            let _ = stream_descriptors(&j);
            let _ = read_base_mesh(&j, &[bin], 0, 0);
            let _ = buffer_view_bytes(&j, &[bin], 2);
        }
    }
}

#[test]
fn accessor_past_buffer() {
    let (mut json, bin) = sample();
    json["accessors"][0]["count"] = json!(5);
    assert!(matches!(
        read_base_mesh(&json, &[&bin], 0, 0),
        Err(DecodeError::BadCount { .. })
    ));
    let (mut json, bin) = sample();
    json["accessors"][0]["count"] = json!(u64::MAX);
    assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
    let (mut json, bin) = sample();
    json["accessors"][0]["byteOffset"] = json!(4);
    assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
    let (mut json, bin) = sample();
    json["bufferViews"][2]["byteLength"] = json!(6);
    assert!(buffer_view_bytes(&json, &[&bin], 2).is_err());
    let (mut json, bin) = sample();
    json["bufferViews"][0]["byteOffset"] = json!(u64::MAX);
    assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
    let (mut json, bin) = sample();
    json["bufferViews"][0]["buffer"] = json!(1);
    assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
    let (mut json, bin) = sample();
    json["bufferViews"][0]["byteStride"] = json!(6);
    assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
}

#[test]
fn strided_positions_and_u8_u32_indices() {
    // Interleaved POSITION with a stride of 16 and u8 / u32 index variants.
    let pos: [[f32; 3]; 3] = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]];
    let mut bin = Vec::new();
    for p in pos {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
        bin.extend_from_slice(&7f32.to_le_bytes());
    }
    let idx_off = bin.len();
    bin.extend_from_slice(&[2u8, 1, 0, 0]);
    let idx32_off = bin.len();
    for i in [0u32, 2, 1] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    let mut json = json!({
        "asset": {"version": "2.0"},
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 3},
            {"bufferView": 1, "componentType": 5121, "type": "SCALAR", "count": 3}
        ],
        "bufferViews": [
            {"buffer": 0, "byteLength": 48, "byteStride": 16},
            {"buffer": 0, "byteOffset": idx_off, "byteLength": 3},
            {"buffer": 0, "byteOffset": idx32_off, "byteLength": 12}
        ],
        "buffers": [{"byteLength": bin.len()}]
    });
    let (p, t) = read_base_mesh(&json, &[&bin], 0, 0).unwrap();
    assert_eq!(p.to_vec(), pos.to_vec());
    assert_eq!(t, vec![[2, 1, 0]]);
    json["accessors"][1] =
        json!({"bufferView": 2, "componentType": 5125, "type": "SCALAR", "count": 3});
    let (_, t) = read_base_mesh(&json, &[&bin], 0, 0).unwrap();
    assert_eq!(t, vec![[0, 2, 1]]);
    // No indices: sequential.
    json["meshes"][0]["primitives"][0]
        .as_object_mut()
        .unwrap()
        .remove("indices");
    let (_, t) = read_base_mesh(&json, &[&bin], 0, 0).unwrap();
    assert_eq!(t, vec![[0, 1, 2]]);
}

#[test]
fn index_out_of_range_and_nan() {
    let (json, mut bin) = sample();
    bin[48..50].copy_from_slice(&4u16.to_le_bytes());
    assert!(matches!(
        read_base_mesh(&json, &[&bin], 0, 0),
        Err(DecodeError::BadValue {
            what: "vertex index",
            ..
        })
    ));
    let (json, mut bin) = sample();
    bin[0..4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(matches!(
        read_base_mesh(&json, &[&bin], 0, 0),
        Err(DecodeError::BadValue {
            what: "POSITION",
            ..
        })
    ));
    let (mut json, bin) = sample();
    json["accessors"][1]["count"] = json!(5);
    assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
    let (mut json, bin) = sample();
    json["meshes"][0]["primitives"][0]["mode"] = json!(1);
    assert!(read_base_mesh(&json, &[&bin], 0, 0).is_err());
    let (json, bin) = sample();
    assert!(read_base_mesh(&json, &[&bin], 1, 0).is_err());
    assert!(read_base_mesh(&json, &[&bin], 0, 1).is_err());
}

#[test]
fn bad_descriptors() {
    let cases: Vec<(&str, Value)> = vec![
        ("mesh", json!(3)),
        ("primitive", json!(1)),
        ("node", json!(9)),
        ("bufferView", json!(3)),
        ("frameCount", json!(0)),
        ("frameCount", json!(-1)),
        ("frameRate", json!(0.0)),
        ("frameRate", json!(1e300)),
        ("frameRate", json!("fast")),
        ("vertexCount", json!(5)),
        ("basis", json!("magic")),
        ("name", json!(7)),
    ];
    for (key, value) in cases {
        let (mut json, _) = sample();
        json["extensions"][EXTENSION_NAME]["streams"][0][key] = value.clone();
        assert!(
            stream_descriptors(&json).is_err(),
            "{key} = {value} accepted"
        );
    }
    let (mut json, _) = sample();
    json["extensions"][EXTENSION_NAME]["streams"] = json!({});
    assert!(stream_descriptors(&json).is_err());
    for key in [
        "mesh",
        "primitive",
        "bufferView",
        "frameCount",
        "frameRate",
        "vertexCount",
        "basis",
    ] {
        let (mut json, _) = sample();
        json["extensions"][EXTENSION_NAME]["streams"][0]
            .as_object_mut()
            .unwrap()
            .remove(key);
        assert!(stream_descriptors(&json).is_err(), "missing {key} accepted");
    }
}

#[test]
fn data_uri() {
    assert_eq!(
        decode_data_uri("data:application/octet-stream;base64,AAEC/w==").unwrap(),
        vec![0, 1, 2, 255]
    );
    assert_eq!(decode_data_uri("data:;base64,TWFu").unwrap(), b"Man");
    assert_eq!(decode_data_uri("data:;base64,TWE").unwrap(), b"Ma");
    assert!(decode_data_uri("data:;base64,T").is_err());
    assert!(decode_data_uri("data:;base64,T$==").is_err());
    assert!(decode_data_uri("data:text/plain,abc").is_err());
    assert!(decode_data_uri("file.bin").is_err());
}

#[test]
fn resolve_buffers_checks_lengths() {
    let (json, bin) = sample();
    let bufs = resolve_buffers(&json, Some(&bin), |_, _| unreachable!()).unwrap();
    assert_eq!(bufs[0].as_slice().len(), bin.len());
    assert!(resolve_buffers(&json, Some(&bin[..10]), |_, _| unreachable!()).is_err());
    assert!(resolve_buffers(&json, None, |_, _| unreachable!()).is_err());
}

/// Six glTF vertices (two triangles with their own corners) welded to a four-vertex quad.
fn welded() -> (Value, Vec<u8>) {
    let mut bin = Vec::new();
    let pos: [[f32; 3]; 6] = [
        [0., 0., 0.],
        [1., 0., 0.],
        [1., 1., 0.],
        [0., 0., 0.],
        [1., 1., 0.],
        [0., 1., 0.],
    ];
    for p in pos {
        for c in p {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 2, 3, 4, 5] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    for i in [0u16, 1, 2, 0, 2, 3] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin.extend_from_slice(b"SACx");
    let json = json!({
        "asset": {"version": "2.0"},
        "extensionsUsed": [EXTENSION_NAME],
        "extensions": {EXTENSION_NAME: {"streams": [{
            "mesh": 0, "primitive": 0, "bufferView": 3, "vertexMap": 2, "firstFrame": 1,
            "frameCount": 3, "frameRate": 24.0, "vertexCount": 4, "basis": "derived"
        }]}},
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 6},
            {"bufferView": 1, "componentType": 5123, "type": "SCALAR", "count": 6},
            {"bufferView": 2, "componentType": 5123, "type": "SCALAR", "count": 6}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 72},
            {"buffer": 0, "byteOffset": 72, "byteLength": 12},
            {"buffer": 0, "byteOffset": 84, "byteLength": 12},
            {"buffer": 0, "byteOffset": 96, "byteLength": 4}
        ],
        "buffers": [{"byteLength": 100}]
    });
    (json, bin)
}

#[test]
fn vertex_map_welds_and_expands() {
    let (json, bin) = welded();
    let d = stream_descriptors(&json).unwrap().remove(0);
    assert_eq!(d.vertex_map, Some(2));
    assert_eq!(d.vertex_count, 4);
    assert_eq!(d.gltf_vertex_count, 6);
    assert_eq!(d.first_frame, 1);
    let m = read_stream_mesh(&json, &[&bin], &d).unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(m.gltf_triangles, vec![[0, 1, 2], [3, 4, 5]]);
    assert_eq!(m.positions[3], [0., 1., 0.]);
    assert_eq!(m.gltf_vertex_count(), 6);
    let codec = [[0., 0., 1.], [1., 0., 1.], [1., 1., 1.], [0., 1., 1.]];
    let g = m.expand(&codec).unwrap();
    assert_eq!(g[3], codec[0]);
    assert_eq!(g[4], codec[2]);
    assert_eq!(g[5], codec[3]);
    assert!(m.expand(&codec[..3]).is_err());
    let mut out = vec![[0f32; 3]; 5];
    assert!(expand_positions(&codec, m.vertex_map.as_ref().unwrap().indices(), &mut out).is_err());
}

#[test]
fn hostile_vertex_maps() {
    // values: out of range, a codec vertex nobody maps
    for (k, bad) in [(0usize, 4u16), (5, 1), (3, 0xffff)] {
        let (json, mut bin) = welded();
        bin[84 + 2 * k..86 + 2 * k].copy_from_slice(&bad.to_le_bytes());
        let d = stream_descriptors(&json).unwrap().remove(0);
        let e = read_stream_mesh(&json, &[&bin], &d).unwrap_err();
        assert!(
            matches!(
                e,
                DecodeError::BadValue {
                    what: "vertexMap",
                    ..
                }
            ),
            "{e}"
        );
    }
    // JSON-level: wrong type, component type, count, vertexCount, index, firstFrame
    let cases: Vec<(&str, &str, Value)> = vec![
        ("acc", "type", json!("VEC2")),
        ("acc", "componentType", json!(5121)),
        ("acc", "componentType", json!(5126)),
        ("acc", "count", json!(5)),
        ("acc", "count", json!(u64::MAX)),
        ("stream", "vertexCount", json!(7)),
        ("stream", "vertexCount", json!(0)),
        ("stream", "vertexMap", json!(3)),
        ("stream", "vertexMap", json!(-1)),
        ("stream", "firstFrame", json!(3)),
        ("stream", "firstFrame", json!("one")),
    ];
    for (what, key, value) in cases {
        let (mut json, _) = welded();
        if what == "acc" {
            json["accessors"][2][key] = value.clone();
        } else {
            json["extensions"][EXTENSION_NAME]["streams"][0][key] = value.clone();
        }
        assert!(
            stream_descriptors(&json).is_err(),
            "{what}.{key} = {value} accepted"
        );
    }
    // the map's accessor past its view, sparse, normalized
    for (key, value) in [
        ("byteOffset", json!(4)),
        ("sparse", json!({"count": 1})),
        ("normalized", json!(true)),
    ] {
        let (mut json, bin) = welded();
        json["accessors"][2][key] = value;
        if let Ok(d) = stream_descriptors(&json) {
            assert!(read_stream_mesh(&json, &[&bin], &d[0]).is_err(), "{key}");
        }
    }
    // a map with fewer codec vertices than 1 or more than glTF vertices: VertexMap::new
    assert!(VertexMap::new(vec![0, 0], 0).is_err());
    assert!(VertexMap::new(vec![0, 1], 3).is_err());
    assert!(VertexMap::new(vec![0, 1, 1], 2).is_ok());
}

#[test]
fn mutated_vertex_map_never_panics() {
    let (json, bin) = welded();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..3000 {
        let mut b = bin.clone();
        for _ in 0..3 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let pos = 84 + (state % 12) as usize;
            b[pos] = (state >> 40) as u8;
        }
        let d = stream_descriptors(&json).unwrap().remove(0);
        if let Ok(m) = read_stream_mesh(&json, &[&b], &d) {
            let map = m.vertex_map.as_ref().unwrap();
            assert!(map
                .indices()
                .iter()
                .all(|&c| (c as usize) < map.codec_count()));
            m.expand(&m.positions).unwrap();
        }
    }
}

#[test]
fn percent_decoding_is_strict() {
    assert_eq!(percent_decode("a%20b.bin").unwrap(), "a b.bin");
    assert_eq!(percent_decode("%2e%2E/x").unwrap(), "../x");
    for bad in ["a%2", "%zz", "a%", "%00x", "%ff%fe"] {
        let e = percent_decode(bad).unwrap_err().to_string();
        assert!(e.contains("uri"), "{bad}: {e}");
    }
}

/// A fresh folder under the system's temporary folder: `inside/` is the asset's folder, with
/// `a.bin` (8 bytes), `sub/b.bin`, links to them and out of the folder, and `outside.bin`
/// beside it.
fn policy_fixture(tag: &str) -> (std::path::PathBuf, AssetFolder) {
    use std::os::unix::fs::symlink;
    let base = std::env::temp_dir().join(format!("sac-uri-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let inside = base.join("inside");
    std::fs::create_dir_all(inside.join("sub")).unwrap();
    std::fs::write(inside.join("a.bin"), [1u8, 2, 3, 4, 5, 6, 7, 8]).unwrap();
    std::fs::write(inside.join("sub/b.bin"), [9u8; 4]).unwrap();
    std::fs::write(inside.join("a b.bin"), [7u8; 4]).unwrap();
    std::fs::write(base.join("outside.bin"), [0xEEu8; 16]).unwrap();
    symlink(inside.join("a.bin"), inside.join("link-in.bin")).unwrap();
    symlink(base.join("outside.bin"), inside.join("link-out.bin")).unwrap();
    symlink("/etc", inside.join("etc")).unwrap();
    let folder = AssetFolder::new(&inside).unwrap();
    (base, folder)
}

#[test]
fn uri_policy_reads_inside_the_folder() {
    let (base, f) = policy_fixture("in");
    assert_eq!(f.read("a.bin", 8, true).unwrap(), [1, 2, 3, 4, 5, 6, 7, 8]);
    // a buffer reads its byteLength, not the whole file
    assert_eq!(f.read("a.bin", 3, true).unwrap(), [1, 2, 3]);
    assert_eq!(f.read("./sub/../a.bin", 2, true).unwrap(), [1, 2]);
    assert_eq!(f.read("sub/b.bin", 4, true).unwrap(), [9; 4]);
    assert_eq!(f.read("a%20b.bin", 4, true).unwrap(), [7; 4]);
    assert_eq!(f.read("link-in.bin", 8, true).unwrap().len(), 8);
    // fewer bytes than byteLength; an image above its cap
    assert!(f
        .read("a.bin", 9, true)
        .unwrap_err()
        .to_string()
        .contains("fewer bytes"));
    assert!(f
        .read("a.bin", 4, false)
        .unwrap_err()
        .to_string()
        .contains("limit"));
    std::fs::remove_dir_all(base).unwrap();
}

#[test]
fn uri_policy_refuses_everything_else_without_revealing_it() {
    let (base, f) = policy_fixture("out");
    let outside = base.join("outside.bin");
    let abs = outside.to_str().unwrap().to_string();
    let cases = [
        abs.as_str(),
        "/etc/passwd",
        "../outside.bin",
        "../../../../../../etc/passwd",
        "sub/../../outside.bin",
        "%2Fetc%2Fpasswd",
        "%2e%2e%2foutside.bin",
        "..%2F..%2Fetc%2Fpasswd",
        "link-out.bin",
        "etc/passwd",
        "file:///etc/passwd",
        "https://example.com/a.bin",
        "C:/Windows/win.ini",
        "..\\outside.bin",
        "missing.bin",
        "sub",
        "",
        "/proc/self/environ",
        "/dev/zero",
    ];
    for uri in cases {
        let e = f.read(uri, 8, true).unwrap_err().to_string();
        assert!(e.starts_with("uri:") || e.contains("uri"), "{uri}: {e}");
        assert!(
            !e.contains("No such file") && !e.contains("os error"),
            "{uri} leaks: {e}"
        );
    }
    // missing, outside and a directory read the same: nothing says which
    let msg = |u: &str| f.read(u, 8, true).unwrap_err().to_string().replace(u, "");
    assert_eq!(msg("missing.bin"), msg("link-out.bin"));
    assert_eq!(msg("missing.bin"), msg("sub"));
    assert_eq!(msg("missing.bin"), msg("etc/passwd"));
    // a long URI is cut in the message
    let long = "x".repeat(5000);
    assert!(f.read(&long, 8, true).unwrap_err().to_string().len() < 300);
    std::fs::remove_dir_all(base).unwrap();
}

#[test]
fn uri_policy_does_not_block_on_a_fifo() {
    let (base, f) = policy_fixture("fifo");
    let fifo = f.root().join("pipe.bin");
    let ok = std::process::Command::new("mkfifo").arg(&fifo).status();
    if ok.is_ok_and(|s| s.success()) {
        let e = f.read("pipe.bin", 8, true).unwrap_err().to_string();
        assert!(e.contains("not a readable regular file"), "{e}");
    }
    std::fs::remove_dir_all(base).unwrap();
}

#[test]
fn resolve_buffers_in_applies_the_policy_and_the_total_cap() {
    let (base, f) = policy_fixture("buf");
    let json = json!({"buffers": [{"uri": "a.bin", "byteLength": 8}, {"uri": "sub/b.bin", "byteLength": 4}]});
    let bufs = resolve_buffers_in(&json, None, Some(&f)).unwrap();
    assert_eq!(bufs[1].as_slice(), [9; 4]);
    let bad = json!({"buffers": [{"uri": "../outside.bin", "byteLength": 8}]});
    assert!(resolve_buffers_in(&bad, None, Some(&f)).is_err());
    assert!(resolve_buffers_in(&json, None, None).is_err());
    let big = json!({"buffers": [{"uri": "a.bin", "byteLength": MAX_TOTAL_BUFFER_BYTES}, {"uri": "a.bin", "byteLength": 1}]});
    let e = resolve_buffers_in(&big, None, Some(&f))
        .unwrap_err()
        .to_string();
    assert!(e.contains("total byteLength"), "{e}");
    let notobj = json!({"buffers": [5]});
    assert!(resolve_buffers_in(&notobj, None, Some(&f)).is_err());
    std::fs::remove_dir_all(base).unwrap();
}
