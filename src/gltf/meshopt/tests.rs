use super::*;

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A mesh of `n` × `n` vertices with POSITION, TEXCOORD_0, COLOR_0 (VEC3), u32 indices and one
/// animation sampler, plus (when `stream`) an EXT_spectral_animation stream on a second
/// primitive whose POSITION / indices / stream bytes the SAC decoder reads.
fn document(n: usize, stream: bool) -> (Value, Vec<u8>) {
    let mut bin = Vec::new();
    let mut views = Vec::new();
    let mut accessors = Vec::new();
    let mut push = |bytes: Vec<u8>, acc: Option<Value>| {
        let offset = bin.len();
        bin.extend_from_slice(&bytes);
        bin.resize(bin.len().next_multiple_of(4), 0);
        views.push(json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()}));
        if let Some(mut a) = acc {
            a["bufferView"] = json!(views.len() - 1);
            accessors.push(a);
        }
    };
    let count = n * n;
    let pos: Vec<f32> = (0..count)
        .flat_map(|i| {
            [
                (i % n) as f32 * 0.1,
                (i / n) as f32 * 0.1,
                ((i * 7) % 5) as f32 * 0.01,
            ]
        })
        .collect();
    let uv: Vec<f32> = (0..count)
        .flat_map(|i| {
            [
                (i % n) as f32 / (n - 1) as f32,
                (i / n) as f32 / (n - 1) as f32,
            ]
        })
        .collect();
    let col: Vec<f32> = (0..count * 3).map(|i| (i % 11) as f32 / 10.0).collect();
    let mut idx = Vec::new();
    for y in 0..n as u32 - 1 {
        for x in 0..n as u32 - 1 {
            let v = y * n as u32 + x;
            idx.extend([
                v,
                v + 1,
                v + n as u32,
                v + 1,
                v + n as u32 + 1,
                v + n as u32,
            ]);
        }
    }
    let vec3 = |c: usize| json!({"componentType": 5126, "type": "VEC3", "count": c});
    push(f32_bytes(&pos), Some(vec3(count))); // 0 POSITION
    push(
        f32_bytes(&uv),
        Some(json!({"componentType": 5126, "type": "VEC2", "count": count})),
    );
    push(f32_bytes(&col), Some(vec3(count))); // 2 COLOR_0
    let idx_bytes: Vec<u8> = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
    let idx_acc = json!({"componentType": 5125, "type": "SCALAR", "count": idx.len()});
    push(idx_bytes.clone(), Some(idx_acc.clone())); // 3 indices
    let times: Vec<f32> = (0..300).map(|i| i as f32 / 30.0).collect();
    let scalar = |c: usize| json!({"componentType": 5126, "type": "SCALAR", "count": c});
    push(f32_bytes(&times), Some(scalar(300))); // 4
    let trans: Vec<f32> = (0..900).map(|i| (i as f32 * 0.037).sin()).collect();
    push(f32_bytes(&trans), Some(vec3(300))); // 5
    let mut meshes = vec![json!({"primitives": [{"attributes":
        {"POSITION": 0, "TEXCOORD_0": 1, "COLOR_0": 2}, "indices": 3}]})];
    let mut json = json!({"asset": {"version": "2.0"}, "nodes": [{"mesh": 0}],
        "animations": [{"samplers": [{"input": 4, "output": 5}],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]}]});
    if stream {
        push(f32_bytes(&pos), Some(vec3(count))); // 6 stream POSITION
        push(idx_bytes, Some(idx_acc)); // 7 stream indices
        push((0..=255u8).cycle().take(1000).collect(), None); // view 8: stream bytes
        meshes.push(json!({"primitives": [{"attributes": {"POSITION": 6}, "indices": 7}]}));
        json["extensionsUsed"] = json!(["EXT_spectral_animation"]);
        json["extensions"] = json!({"EXT_spectral_animation": {"streams":
            [{"mesh": 1, "primitive": 0, "bufferView": 8}]}});
    }
    json["meshes"] = json!(meshes);
    json["bufferViews"] = json!(views);
    json["accessors"] = json!(accessors);
    json["buffers"] = json!([{"byteLength": bin.len()}]);
    (json, bin)
}

/// The bytes of accessor `a`'s elements, each padded to its view's byteStride if it has one.
fn accessor_data(json: &Value, bufs: &[Vec<u8>], a: usize) -> Vec<u8> {
    let acc = &json["accessors"][a];
    let v = acc["bufferView"].as_u64().unwrap() as usize;
    let off = acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    let stride = json["bufferViews"][v]["byteStride"].as_u64();
    let stride = stride.map_or_else(|| element_size(acc).unwrap(), |s| s as usize);
    let len = stride * acc["count"].as_u64().unwrap() as usize;
    view_of(json, bufs, v)[off..off + len].to_vec()
}

fn view_of(json: &Value, bufs: &[Vec<u8>], v: usize) -> Vec<u8> {
    let view = &json["bufferViews"][v];
    let b = view["buffer"].as_u64().unwrap() as usize;
    let o = view["byteOffset"].as_u64().unwrap_or(0) as usize;
    let l = view["byteLength"].as_u64().unwrap() as usize;
    bufs[b][o..o + l].to_vec()
}

#[test]
fn compress_then_decompress_gives_the_data_back() {
    let (json, bin) = document(12, true);
    let (packed, packed_bin, report) = compress(&json, &bin).unwrap();
    assert_eq!(report.skipped, None);
    assert!(
        packed_bin.len() < bin.len(),
        "{} vs {}",
        packed_bin.len(),
        bin.len()
    );
    assert_eq!(
        packed["extensionsRequired"],
        json!(["EXT_meshopt_compression"])
    );
    let fallback = &packed["buffers"][1];
    assert_eq!(fallback["extensions"][EXTENSION]["fallback"], json!(true));
    assert!(fallback.get("uri").is_none());
    // views are numbered anew (views coded alike merge): find them through their users
    let view = |j: &Value, a: usize| j["accessors"][a]["bufferView"].as_u64().unwrap() as usize;
    let stream_view = |j: &Value| {
        j["extensions"]["EXT_spectral_animation"]["streams"][0]["bufferView"]
            .as_u64()
            .unwrap() as usize
    };
    // the stream's bytes stay raw in buffer 0, byte for byte
    let sv = stream_view(&packed);
    assert!(packed["bufferViews"][sv].get("extensions").is_none());
    assert_eq!(
        view_of(&packed, std::slice::from_ref(&packed_bin), sv),
        view_of(&json, std::slice::from_ref(&bin), 8)
    );
    assert_eq!(report.decoder_views, 1);
    // the stream's POSITION and indices (as UNSIGNED_SHORT) are coded too
    assert_eq!(packed["accessors"][7]["componentType"], json!(5123));
    for a in [6, 7] {
        assert!(packed["bufferViews"][view(&packed, a)]
            .pointer("/extensions/EXT_meshopt_compression")
            .is_some());
    }
    for (a, mode) in [
        (0, "ATTRIBUTES"),
        (3, "TRIANGLES"),
        (4, "ATTRIBUTES"),
        (5, "ATTRIBUTES"),
    ] {
        let got = &packed["bufferViews"][view(&packed, a)]["extensions"][EXTENSION]["mode"];
        assert_eq!(got, &json!(mode), "accessor {a}");
    }
    let mut json2 = packed.clone();
    let mut bufs = vec![packed_bin, Vec::new()];
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    assert_eq!(bufs.len(), 1);
    assert!(json2.get("extensionsRequired").is_none());
    // lossless data: equal bytes
    for a in [0, 4, 5, 6] {
        assert_eq!(
            accessor_data(&json2, &bufs, a),
            accessor_data(&json, std::slice::from_ref(&bin), a),
            "accessor {a}"
        );
    }
    assert_eq!(
        view_of(&json2, &bufs, stream_view(&json2)),
        view_of(&json, std::slice::from_ref(&bin), 8)
    );
    // the stream's indices: exactly the same values in the same corners (narrowed to 16 bits)
    let stream_idx: Vec<u32> = accessor_data(&json2, &bufs, 7)
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]) as u32)
        .collect();
    let stream_orig: Vec<u32> = accessor_data(&json, std::slice::from_ref(&bin), 7)
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(stream_idx, stream_orig);
    // other indices: the same values (narrowed to 16 bits), triangles possibly rotated
    let idx: Vec<u16> = accessor_data(&json2, &bufs, 3)
        .chunks_exact(2)
        .map(|c| u16::from_le_bytes([c[0], c[1]]))
        .collect();
    let orig: Vec<u16> = accessor_data(&json, std::slice::from_ref(&bin), 3)
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as u16)
        .collect();
    for (a, b) in orig.chunks_exact(3).zip(idx.chunks_exact(3)) {
        let rot = [[a[0], a[1], a[2]], [a[1], a[2], a[0]], [a[2], a[0], a[1]]];
        assert!(rot.contains(&[b[0], b[1], b[2]]));
    }
    // TEXCOORD_0 within half a 16-bit step
    let uv = accessor_data(&json2, &bufs, 1);
    let uv0 = accessor_data(&json, std::slice::from_ref(&bin), 1);
    for (q, x) in uv.chunks_exact(2).zip(uv0.chunks_exact(4)) {
        let q = u16::from_le_bytes([q[0], q[1]]) as f32 / 65535.0;
        let x = f32::from_le_bytes([x[0], x[1], x[2], x[3]]);
        assert!((q - x).abs() <= 0.5 / 65535.0 + 1e-7);
    }
    // COLOR_0 as normalized bytes, padded to 4, within half an 8-bit step
    let col = accessor_data(&json2, &bufs, 2);
    let col0 = accessor_data(&json, std::slice::from_ref(&bin), 2);
    assert_eq!(col.len(), col0.len() / 3);
    for (q, x) in col.chunks_exact(4).zip(col0.chunks_exact(12)) {
        for k in 0..3 {
            let x = f32::from_le_bytes([x[4 * k], x[4 * k + 1], x[4 * k + 2], x[4 * k + 3]]);
            assert!((q[k] as f32 / 255.0 - x).abs() <= 0.5 / 255.0 + 1e-7);
        }
        assert_eq!(q[3], 0);
    }
    assert_eq!(json2["accessors"][2]["componentType"], json!(5121));
    assert_eq!(
        json2["bufferViews"][view(&json2, 2)]["byteStride"],
        json!(4)
    );
    for q in &report.quantized {
        let step = if q.what == "COLOR" { 255.0 } else { 65535.0 };
        assert!(q.max_error <= 0.5 / step + 1e-9, "{q:?}");
    }
}

#[test]
fn unknown_extensions_and_several_buffers_are_left_alone() {
    let (mut json, bin) = document(4, false);
    json["extensionsUsed"] = json!(["VENDOR_names_views"]);
    let (out, out_bin, r) = compress(&json, &bin).unwrap();
    assert!(r.skipped.is_some());
    assert_eq!((out, out_bin), (json, bin));
}

#[test]
fn malformed_coded_views_are_errors_naming_the_view() {
    let (json, bin) = document(6, false);
    let (mut packed, packed_bin, _) = compress(&json, &bin).unwrap();
    packed["bufferViews"][0]["extensions"][EXTENSION]["byteLength"] = json!(1 << 30);
    let e = decompress(
        &mut packed.clone(),
        &mut vec![packed_bin.clone(), Vec::new()],
    );
    assert!(e.unwrap_err().starts_with("bufferView 0:"));
    packed["bufferViews"][0]["extensions"][EXTENSION]["byteLength"] = json!(8);
    let e = decompress(&mut packed, &mut vec![packed_bin, Vec::new()]);
    assert!(e.unwrap_err().starts_with("bufferView 0:"));
}

#[test]
fn normals_and_normal_targets_take_8_bits_with_mesh_quantization() {
    let (mut json, mut bin) = document(6, false);
    let count = 36;
    let normals: Vec<f32> = (0..count)
        .flat_map(|i| {
            let a = i as f32 * 0.3;
            [a.cos() * 0.6, a.sin() * 0.6, 0.8]
        })
        .collect();
    let deltas: Vec<f32> = (0..count * 3)
        .map(|i| ((i % 7) as f32 - 3.0) * 0.1)
        .collect();
    for (data, slot) in [(&normals, "attribute"), (&deltas, "target")] {
        bin.resize(bin.len().next_multiple_of(4), 0);
        let views = json["bufferViews"].as_array_mut().unwrap();
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": count * 12}));
        let v = views.len() - 1;
        bin.extend_from_slice(&f32_bytes(data));
        let accessors = json["accessors"].as_array_mut().unwrap();
        accessors.push(
            json!({"bufferView": v, "componentType": 5126, "type": "VEC3",
            "count": count}),
        );
        let a = accessors.len() - 1;
        let prim = &mut json["meshes"][0]["primitives"][0];
        match slot {
            "attribute" => prim["attributes"]["NORMAL"] = json!(a),
            _ => prim["targets"] = json!([{"NORMAL": a}]),
        }
    }
    json["buffers"][0]["byteLength"] = json!(bin.len());
    let (packed, packed_bin, report) = compress(&json, &bin).unwrap();
    let packed_json = packed.clone();
    let packed_view = |a: &Value| {
        let acc = &packed_json["accessors"][a.as_u64().unwrap() as usize];
        packed_json["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize].clone()
    };
    for key in ["extensionsUsed", "extensionsRequired"] {
        assert!(packed[key]
            .as_array()
            .unwrap()
            .contains(&json!(QUANTIZATION)));
    }
    let (mut json2, mut bufs) = (packed, vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    let prim = &json2["meshes"][0]["primitives"][0];
    // the base through the octahedral filter (within 0.02), the target within half a step
    for (a, original, bound) in [
        (
            prim["attributes"]["NORMAL"].as_u64().unwrap(),
            &normals,
            0.02,
        ),
        (
            prim["targets"][0]["NORMAL"].as_u64().unwrap(),
            &deltas,
            0.5 / 127.0 + 1e-6,
        ),
    ] {
        let acc = &json2["accessors"][a as usize];
        assert_eq!(acc["componentType"], json!(5120));
        assert_eq!(acc["normalized"], json!(true));
        let v = acc["bufferView"].as_u64().unwrap() as usize;
        assert_eq!(json2["bufferViews"][v]["byteStride"], json!(4));
        let off = acc["byteOffset"].as_u64().unwrap_or(0) as usize;
        let bytes = view_of(&json2, &bufs, v)[off..off + 4 * count].to_vec();
        for (q, x) in bytes.chunks_exact(4).zip(original.chunks_exact(3)) {
            for k in 0..3 {
                let q = q[k] as i8 as f32 / 127.0;
                assert!((q - x[k]).abs() <= bound, "{q} vs {}", x[k]);
            }
        }
    }
    let normal: Vec<_> = report
        .quantized
        .iter()
        .filter(|q| q.what == "NORMAL")
        .collect();
    assert_eq!(normal.len(), 2);
    assert!(normal.iter().all(|q| q.bits == 8 && q.max_error <= 0.02));
    let v = packed_view(&prim["attributes"]["NORMAL"]);
    assert_eq!(v["extensions"][EXTENSION]["filter"], json!("OCTAHEDRAL"));
}

#[test]
fn views_coded_alike_share_one_view_and_keep_their_data() {
    let (mut json, mut bin) = document(5, false);
    // a second animation sampler: its input and output views are coded like the first's
    let times: Vec<f32> = (0..40).map(|i| i as f32 / 24.0).collect();
    let values: Vec<f32> = (0..160).map(|i| (i as f32 * 0.1).cos()).collect();
    for (data, ty) in [(&times, "SCALAR"), (&values, "VEC4")] {
        bin.resize(bin.len().next_multiple_of(4), 0);
        let views = json["bufferViews"].as_array_mut().unwrap();
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": data.len() * 4}));
        let v = views.len() - 1;
        bin.extend_from_slice(&f32_bytes(data));
        json["accessors"]
            .as_array_mut()
            .unwrap()
            .push(json!({"bufferView": v, "componentType": 5126, "type": ty, "count": 40}));
    }
    json["animations"][0]["samplers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"input": 6, "output": 7}));
    json["buffers"][0]["byteLength"] = json!(bin.len());
    let (packed, packed_bin, _) = compress(&json, &bin).unwrap();
    let views = |j: &Value| j["bufferViews"].as_array().unwrap().len();
    // the two key-time views (4-byte elements) are one, so are the UVs and the colours
    // (16-bit pairs, 8-bit quadruples); the outputs differ in stride
    assert_eq!(views(&packed), views(&json) - 2);
    let view_of_acc = |j: &Value, a: usize| j["accessors"][a]["bufferView"].clone();
    assert_eq!(view_of_acc(&packed, 4), view_of_acc(&packed, 6));
    assert_eq!(view_of_acc(&packed, 1), view_of_acc(&packed, 2));
    assert_eq!(packed["accessors"][6]["byteOffset"], json!(300 * 4));
    let (mut json2, mut bufs) = (packed, vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    let (src, bin) = (json.clone(), vec![bin]);
    for a in 0..8 {
        let bytes = |j: &Value, b: &[Vec<u8>]| accessor_data(j, b, a);
        if ![1, 2, 3].contains(&a) {
            // (TEXCOORD_0, COLOR_0 and the indices take other forms; the rest comes back
            // exactly)
            assert_eq!(bytes(&json2, &bufs), bytes(&src, &bin), "accessor {a}");
        }
    }
}

#[test]
fn rotation_keys_take_the_quaternion_filter_and_come_back_within_its_step() {
    let (mut json, mut bin) = document(4, false);
    let keys: Vec<f32> = (0..300)
        .flat_map(|i| {
            let (h, axis) = (i as f32 * 0.02, [0.6f32, 0.0, 0.8]);
            [
                axis[0] * h.sin(),
                axis[1] * h.sin(),
                axis[2] * h.sin(),
                h.cos(),
            ]
        })
        .collect();
    bin.resize(bin.len().next_multiple_of(4), 0);
    let views = json["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": keys.len() * 4}));
    let v = views.len() - 1;
    bin.extend_from_slice(&f32_bytes(&keys));
    json["accessors"]
        .as_array_mut()
        .unwrap()
        .push(json!({"bufferView": v, "componentType": 5126, "type": "VEC4", "count": 300}));
    let anim = &mut json["animations"][0];
    anim["samplers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"input": 4, "output": 6}));
    anim["channels"]
        .as_array_mut()
        .unwrap()
        .push(json!({"sampler": 1, "target": {"node": 0, "path": "rotation"}}));
    json["buffers"][0]["byteLength"] = json!(bin.len());
    let (packed, packed_bin, report) = compress(&json, &bin).unwrap();
    let acc = &packed["accessors"][6];
    assert_eq!(
        (acc["componentType"].clone(), acc["normalized"].clone()),
        (json!(5122), json!(true))
    );
    let view = &packed["bufferViews"][acc["bufferView"].as_u64().unwrap() as usize];
    assert_eq!(view["extensions"][EXTENSION]["filter"], json!("QUATERNION"));
    // the translation keys (f32 VEC3) are not rotations: left as they were
    assert_eq!(packed["accessors"][5]["componentType"], json!(5126));
    let (mut json2, mut bufs) = (packed, vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    let acc = &json2["accessors"][6];
    let v = acc["bufferView"].as_u64().unwrap() as usize;
    let off = acc["byteOffset"].as_u64().unwrap_or(0) as usize;
    let bytes = view_of(&json2, &bufs, v)[off..off + 300 * 8].to_vec();
    for (d, q) in bytes.chunks_exact(8).zip(keys.chunks_exact(4)) {
        let d: Vec<f32> = d
            .chunks_exact(2)
            .map(|c| (i16::from_le_bytes([c[0], c[1]]) as f32 / 32767.0).max(-1.0))
            .collect();
        // the same rotation, perhaps as -q, within the filter's 16-bit step
        let dot: f32 = d.iter().zip(q).map(|(a, b)| a * b).sum();
        for (a, b) in d.iter().zip(q) {
            assert!((a * dot.signum() - b).abs() < 1e-4, "{d:?} vs {q:?}");
        }
    }
    let r = report
        .quantized
        .iter()
        .find(|q| q.what == "rotation")
        .unwrap();
    assert!(r.max_error < 1e-4 && r.bits == 16, "{r:?}");
}

#[test]
fn kept_positions_snap_to_the_exponential_grid_within_half_a_step() {
    let (mut json, bin) = document(9, true);
    // skinned without inverse bind matrices: no place for an integer grid's transform
    json["nodes"][0]["skin"] = json!(0);
    json["skins"] = json!([{"joints": [0]}]);
    let opts = PackOptions {
        position_bits: Some(10),
    };
    let (packed, packed_bin, report) = compress_with(&json, &bin, &opts).unwrap();
    let (mut json2, mut bufs) = (packed.clone(), vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    let floats = |b: &[u8]| -> Vec<f32> {
        b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    };
    // the first mesh's POSITION: on a grid of step ≤ diag / 1024, within half a step, coded
    // through the filter, its min / max restated
    let (src, out) = (
        floats(&accessor_data(&json, std::slice::from_ref(&bin), 0)),
        floats(&accessor_data(&json2, &bufs, 0)),
    );
    let diag = (0.8f32.powi(2) * 2.0 + 0.04f32.powi(2)).sqrt();
    let err = src
        .iter()
        .zip(&out)
        .map(|(a, b)| (a - b).abs())
        .fold(0f32, f32::max);
    assert!(err > 0.0 && err <= 0.5 * diag / 1024.0, "{err}");
    let q = report
        .quantized
        .iter()
        .find(|q| q.what == "POSITION")
        .unwrap();
    assert_eq!((q.accessor, q.bits), (0, 10));
    assert!((q.max_error - err as f64).abs() < 1e-9);
    let v = packed["accessors"][0]["bufferView"].as_u64().unwrap() as usize;
    let ext = &packed["bufferViews"][v]["extensions"][EXTENSION];
    assert_eq!(ext["filter"], json!("EXPONENTIAL"));
    for (k, key) in [(0, "min"), (1, "max")] {
        let want: Vec<f32> = (0..3)
            .map(|c| {
                let it = out.iter().skip(c).step_by(3).copied();
                if k == 0 {
                    it.fold(f32::MAX, f32::min)
                } else {
                    it.fold(f32::MIN, f32::max)
                }
            })
            .collect();
        assert_eq!(packed["accessors"][0][key], json!(want), "{key}");
    }
    // the stream's base POSITION (the SAC decoder's input) is not touched
    assert_eq!(
        accessor_data(&json2, &bufs, 6),
        accessor_data(&json, std::slice::from_ref(&bin), 6)
    );
    assert!(report.quantized.iter().all(|q| q.accessor != 6));
}

#[test]
fn skin_weights_take_8_bits_and_stay_normalized() {
    let (mut json, mut bin) = document(6, false);
    let count = 36;
    // four weights a vertex summing to 1, in thirds and sevenths (no exact byte form)
    let w: Vec<f32> = (0..count)
        .flat_map(|i| match i % 3 {
            0 => [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0],
            1 => [4.0 / 7.0, 2.0 / 7.0, 1.0 / 7.0, 0.0],
            _ => [1.0, 0.0, 0.0, 0.0],
        })
        .collect();
    bin.resize(bin.len().next_multiple_of(4), 0);
    let views = json["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": count * 16}));
    let v = views.len() - 1;
    bin.extend_from_slice(&f32_bytes(&w));
    let accessors = json["accessors"].as_array_mut().unwrap();
    accessors.push(json!({"bufferView": v, "componentType": 5126, "type": "VEC4", "count": count}));
    let a = accessors.len() - 1;
    json["meshes"][0]["primitives"][0]["attributes"]["WEIGHTS_0"] = json!(a);
    json["buffers"][0]["byteLength"] = json!(bin.len());
    let (packed, packed_bin, report) = compress(&json, &bin).unwrap();
    assert_eq!(packed["accessors"][a]["componentType"], json!(5121));
    assert_eq!(packed["accessors"][a]["normalized"], json!(true));
    let q = report
        .quantized
        .iter()
        .find(|q| q.what == "WEIGHTS")
        .unwrap();
    assert_eq!((q.accessor, q.bits, q.bytes_after), (a, 8, count * 4));
    let (mut json2, mut bufs) = (packed, vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    let bytes = accessor_data(&json2, &bufs, a);
    for (q, w) in bytes.chunks_exact(4).zip(w.chunks_exact(4)) {
        assert_eq!(q.iter().map(|&b| b as u32).sum::<u32>(), 255, "{q:?}");
        for k in 0..4 {
            assert!(
                (q[k] as f32 / 255.0 - w[k]).abs() <= 2.5 / 255.0,
                "{q:?} {w:?}"
            );
        }
    }
}

/// `p` through a node's translation, rotation (unit quaternion) and scale.
fn trs(n: &Value, p: [f64; 3]) -> [f64; 3] {
    let v = |k: &str, d: &[f64]| -> Vec<f64> {
        n.get(k).and_then(Value::as_array).map_or(d.to_vec(), |a| {
            a.iter().map(|x| x.as_f64().unwrap()).collect()
        })
    };
    let (t, r, s) = (
        v("translation", &[0.0; 3]),
        v("rotation", &[0.0, 0.0, 0.0, 1.0]),
        v("scale", &[1.0; 3]),
    );
    let p = [p[0] * s[0], p[1] * s[1], p[2] * s[2]];
    let (x, y, z, w) = (r[0], r[1], r[2], r[3]);
    let c1 = [
        y * p[2] - z * p[1],
        z * p[0] - x * p[2],
        x * p[1] - y * p[0],
    ];
    let c2 = [
        y * c1[2] - z * c1[1],
        z * c1[0] - x * c1[2],
        x * c1[1] - y * c1[0],
    ];
    std::array::from_fn(|k| p[k] + 2.0 * (w * c1[k] + c2[k]) + t[k])
}

#[test]
fn a_still_node_s_mesh_takes_integer_positions_and_stands_where_it_stood() {
    let (mut json, bin) = document(8, false);
    // node 0 still (its animation moves nothing), turned, scaled and moved
    json.as_object_mut().unwrap().remove("animations");
    let c = std::f64::consts::FRAC_1_SQRT_2;
    json["nodes"][0] = json!({"mesh": 0, "translation": [1.0, 2.0, 3.0],
        "rotation": [0.0, c, 0.0, c], "scale": [2.0, 2.0, 0.5]});
    let opts = PackOptions {
        position_bits: Some(12),
    };
    let (packed, packed_bin, report) = compress_with(&json, &bin, &opts).unwrap();
    let required = packed["extensionsRequired"].as_array().unwrap();
    assert!(required.contains(&json!(QUANTIZATION)));
    let q = report
        .quantized
        .iter()
        .find(|q| q.what == "integer POSITION")
        .unwrap();
    assert_eq!(q.accessor, 0);
    let (mut json2, mut bufs) = (packed, vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    assert_eq!(json2["accessors"][0]["componentType"], json!(5123));
    let ints = accessor_data(&json2, &bufs, 0);
    let src = accessor_data(&json, std::slice::from_ref(&bin), 0);
    // a step of 2^-12 of the asset's diagonal, in the mesh's units: the world box (the mesh
    // scaled by 2, 2, 0.5 and turned about y) is 0.02 × 1.4 × 1.4, the largest stretch 2
    let step = (0.02f64.powi(2) + 2.0 * 1.4f64.powi(2)).sqrt() / 2.0 / 4096.0;
    for (i, x) in ints.chunks_exact(8).zip(src.chunks_exact(12)) {
        let u: [f64; 3] =
            std::array::from_fn(|k| u16::from_le_bytes([i[2 * k], i[2 * k + 1]]) as f64);
        let p: [f64; 3] = std::array::from_fn(|k| {
            f32::from_le_bytes(x[4 * k..4 * k + 4].try_into().unwrap()) as f64
        });
        let (a, b) = (trs(&json2["nodes"][0], u), trs(&json["nodes"][0], p));
        for k in 0..3 {
            assert!(
                (a[k] - b[k]).abs() <= 2.0 * 0.5 * step + 1e-9,
                "{a:?} vs {b:?}"
            );
        }
    }
    // a node that is a skin's joint places other meshes: it keeps its transform, and its
    // mesh moves to a new child that the grid places
    let mut joint = json.clone();
    joint["skins"] = json!([{"joints": [0]}]);
    let (packed_joint, _, _) = compress_with(&joint, &bin, &opts).unwrap();
    assert_eq!(packed_joint["accessors"][0]["componentType"], json!(5123));
    let kept = &packed_joint["nodes"][0];
    for key in ["translation", "rotation", "scale"] {
        assert_eq!(kept[key], joint["nodes"][0][key], "{key}");
    }
    assert_eq!(kept.get("mesh"), None);
    assert_eq!(
        packed_joint["nodes"][kept["children"][0].as_u64().unwrap() as usize]["mesh"],
        json!(0)
    );
    // a node that moves keeps its transform and its animation; its mesh moves to a new
    // child that the grid places, and stands where it stood
    let (json3, bin3) = document(8, false);
    let (packed3, packed_bin3, _) = compress_with(&json3, &bin3, &opts).unwrap();
    assert_eq!(packed3["nodes"][0].get("mesh"), None);
    assert_eq!(packed3["nodes"][0]["children"], json!([1]));
    assert_eq!(packed3["nodes"][1]["mesh"], json!(0));
    assert_eq!(packed3["animations"], json3["animations"]);
    let (mut json4, mut bufs4) = (packed3, vec![packed_bin3, Vec::new()]);
    assert!(decompress(&mut json4, &mut bufs4).unwrap());
    let ints = accessor_data(&json4, &bufs4, 0);
    let diag = (0.7f64 * 0.7 + 0.7 * 0.7 + 0.04 * 0.04).sqrt();
    for (i, x) in ints.chunks_exact(8).zip(src.chunks_exact(12)) {
        let u: [f64; 3] =
            std::array::from_fn(|k| u16::from_le_bytes([i[2 * k], i[2 * k + 1]]) as f64);
        let a = trs(&json4["nodes"][1], u);
        for k in 0..3 {
            let p = f32::from_le_bytes(x[4 * k..4 * k + 4].try_into().unwrap()) as f64;
            assert!(
                (a[k] - p).abs() <= 0.5 * diag / 4096.0 + 1e-7,
                "{a:?} vs {p}"
            );
        }
    }
}

/// Column-major 4×4 `m` times the point `p`.
fn mat4_point(m: &[f64], p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| (0..3).map(|k| m[4 * k + r] * p[k]).sum::<f64>() + m[12 + r])
}

#[test]
fn a_skinned_mesh_takes_integer_positions_through_its_inverse_bind_matrices() {
    let (mut json, mut bin) = document(8, false);
    json.as_object_mut().unwrap().remove("animations");
    let count = 64;
    let push = |json: &mut Value, bin: &mut Vec<u8>, bytes: Vec<u8>, acc: Value| -> usize {
        bin.resize(bin.len().next_multiple_of(4), 0);
        let views = json["bufferViews"].as_array_mut().unwrap();
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()}));
        let mut acc = acc;
        acc["bufferView"] = json!(views.len() - 1);
        bin.extend_from_slice(&bytes);
        json["accessors"].as_array_mut().unwrap().push(acc);
        json["buffers"][0]["byteLength"] = json!(bin.len());
        json["accessors"].as_array().unwrap().len() - 1
    };
    let joints: Vec<u8> = (0..count)
        .flat_map(|i| [(i % 2) as u16, 1 - (i % 2) as u16, 0, 0])
        .flat_map(|j| j.to_le_bytes())
        .collect();
    let j = push(
        &mut json,
        &mut bin,
        joints,
        json!({"componentType": 5123, "type": "VEC4", "count": count}),
    );
    let w: Vec<f32> = (0..count).flat_map(|_| [0.75, 0.25, 0.0, 0.0]).collect();
    let wa = push(
        &mut json,
        &mut bin,
        f32_bytes(&w),
        json!({"componentType": 5126, "type": "VEC4", "count": count}),
    );
    // two inverse bind matrices: a turn, a scale and a shift; a shift alone
    let ibm: [[f64; 16]; 2] = [
        [
            0.0, 2.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.5, -1.0, 0.25, 1.0,
        ],
        [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -3.0, 0.0, 1.0, 1.0,
        ],
    ];
    let ibm_f32: Vec<f32> = ibm.iter().flatten().map(|&x| x as f32).collect();
    let ib = push(
        &mut json,
        &mut bin,
        f32_bytes(&ibm_f32),
        json!({"componentType": 5126, "type": "MAT4", "count": 2}),
    );
    let attrs = &mut json["meshes"][0]["primitives"][0]["attributes"];
    attrs["JOINTS_0"] = json!(j);
    attrs["WEIGHTS_0"] = json!(wa);
    json["nodes"] = json!([{"mesh": 0, "skin": 0},
        {"translation": [1.0, 0.0, 0.0], "children": [2]}, {"rotation": [0.0, 0.0, 1.0, 0.0]}]);
    json["skins"] = json!([{"joints": [1, 2], "inverseBindMatrices": ib}]);
    let opts = PackOptions {
        position_bits: Some(12),
    };
    let (packed, packed_bin, report) = compress_with(&json, &bin, &opts).unwrap();
    assert!(report.quantized.iter().any(|q| q.what == "JOINTS"));
    let (mut json2, mut bufs) = (packed, vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    assert_eq!(json2["accessors"][0]["componentType"], json!(5123));
    assert_eq!(json2["accessors"][j]["componentType"], json!(5121));
    assert_eq!(json2["nodes"], json["nodes"]);
    let folded: Vec<f64> = accessor_data(&json2, &bufs, ib)
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
        .collect();
    let ints = accessor_data(&json2, &bufs, 0);
    let src = accessor_data(&json, std::slice::from_ref(&bin), 0);
    // the world box at bind: each joint's world matrix times its inverse bind matrix (the
    // first joint's: a turn and a scale of 2, so the box is 2 × the mesh's)
    let diag = 2.0 * (0.7f64 * 0.7 + 0.7 * 0.7 + 0.04 * 0.04).sqrt();
    let step = diag / 4096.0 / 2.0; // in the mesh's units: the largest stretch is 2
    for (i, x) in ints.chunks_exact(8).zip(src.chunks_exact(12)) {
        let u: [f64; 3] =
            std::array::from_fn(|k| u16::from_le_bytes([i[2 * k], i[2 * k + 1]]) as f64);
        let p: [f64; 3] = std::array::from_fn(|k| {
            f32::from_le_bytes(x[4 * k..4 * k + 4].try_into().unwrap()) as f64
        });
        for (jj, m) in ibm.iter().enumerate() {
            let (a, b) = (
                mat4_point(&folded[16 * jj..16 * jj + 16], u),
                mat4_point(m, p),
            );
            for k in 0..3 {
                // half a step a component, stretched at most 2 × and summed over 3 axes
                assert!((a[k] - b[k]).abs() <= 3.0 * step + 1e-5, "{a:?} vs {b:?}");
            }
        }
    }
    // a skinned node with its own transform keeps its f32 positions: three.js applies that
    // transform before the inverse bind matrices, the spec ignores it
    let mut moved = json.clone();
    moved["nodes"][0]["translation"] = json!([0.0, 1.0, 0.0]);
    let (packed_moved, _, _) = compress_with(&moved, &bin, &opts).unwrap();
    assert_eq!(packed_moved["accessors"][0]["componentType"], json!(5126));
}

#[test]
fn a_moving_node_s_morph_weights_and_their_channels_move_with_its_mesh() {
    let (mut json, mut bin) = document(8, false);
    // a POSITION target (a lift of every vertex) under the node's own weights, animated
    bin.resize(bin.len().next_multiple_of(4), 0);
    let lift: Vec<f32> = (0..64).flat_map(|_| [0.0, 0.05, 0.0]).collect();
    let views = json["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": 64 * 12}));
    let v = views.len() - 1;
    bin.extend_from_slice(&f32_bytes(&lift));
    let keys: Vec<f32> = (0..300).map(|i| (i % 2) as f32).collect();
    bin.resize(bin.len().next_multiple_of(4), 0);
    json["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": 300 * 4}));
    bin.extend_from_slice(&f32_bytes(&keys));
    json["buffers"][0]["byteLength"] = json!(bin.len());
    let accessors = json["accessors"].as_array_mut().unwrap();
    accessors.push(
        json!({"bufferView": v, "componentType": 5126, "type": "VEC3", "count": 64,
        "min": [0.0, 0.05, 0.0], "max": [0.0, 0.05, 0.0]}),
    );
    let t = accessors.len() - 1;
    accessors.push(
        json!({"bufferView": v + 1, "componentType": 5126, "type": "SCALAR",
        "count": 300}),
    );
    let w = accessors.len() - 1;
    json["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": t}]);
    json["nodes"][0]["weights"] = json!([0.5]);
    let anim = &mut json["animations"][0];
    anim["samplers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"input": 4, "output": w}));
    anim["channels"]
        .as_array_mut()
        .unwrap()
        .push(json!({"sampler": 1, "target": {"node": 0, "path": "weights"}}));
    let opts = PackOptions {
        position_bits: Some(12),
    };
    let (packed, _, _) = compress_with(&json, &bin, &opts).unwrap();
    let (host, child) = (&packed["nodes"][0], &packed["nodes"][1]);
    assert_eq!(host.get("mesh"), None);
    assert_eq!(host.get("weights"), None);
    assert_eq!(host["children"], json!([1]));
    assert_eq!(
        (child["mesh"].clone(), child["weights"].clone()),
        (json!(0), json!([0.5]))
    );
    let channels = packed["animations"][0]["channels"].as_array().unwrap();
    // translation stays on the node, weights follow the mesh
    assert_eq!(
        channels[0]["target"],
        json!({"node": 0, "path": "translation"})
    );
    assert_eq!(channels[1]["target"], json!({"node": 1, "path": "weights"}));
    // positions on the grid; the lift is 0.05 / (0.7 / 4095) = 293 steps: SHORT, not BYTE
    assert_eq!(packed["accessors"][0]["componentType"], json!(5123));
    assert_eq!(packed["accessors"][t]["componentType"], json!(5122));
    // a lift of 0.005 (29 steps) fits a byte
    let at = json["bufferViews"][v]["byteOffset"].as_u64().unwrap() as usize;
    let small: Vec<f32> = lift.iter().map(|x| x / 10.0).collect();
    bin[at..at + 64 * 12].copy_from_slice(&f32_bytes(&small));
    let (packed, packed_bin, _) = compress_with(&json, &bin, &opts).unwrap();
    assert_eq!(packed["accessors"][t]["componentType"], json!(5120));
    let (mut json2, mut bufs) = (packed, vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    for e in accessor_data(&json2, &bufs, t).chunks_exact(4) {
        assert_eq!([e[0], e[1], e[2], e[3]], [0, 29, 0, 0]);
    }
}

/// `uv` through a texture reference's `KHR_texture_transform` (offset, rotation, scale).
fn texture_transform(info: &Value, uv: [f64; 2]) -> [f64; 2] {
    let t = &info["extensions"]["KHR_texture_transform"];
    let pair = |k: &str, d: [f64; 2]| {
        t.get(k)
            .map_or(d, |v| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()])
    };
    let (o, s) = (pair("offset", [0.0, 0.0]), pair("scale", [1.0, 1.0]));
    let r = t.get("rotation").and_then(Value::as_f64).unwrap_or(0.0);
    let (x, y) = (s[0] * uv[0], s[1] * uv[1]);
    [
        o[0] + r.cos() * x + r.sin() * y,
        o[1] - r.sin() * x + r.cos() * y,
    ]
}

#[test]
fn textured_uvs_take_an_integer_grid_that_the_texture_transform_places() {
    let (mut json, mut bin) = document(8, false);
    // a 64 × 64 PNG (its header is all the grid needs) under a turned, scaled transform
    let mut png = b"\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR".to_vec();
    png.extend_from_slice(&64u32.to_be_bytes());
    png.extend_from_slice(&64u32.to_be_bytes());
    png.extend_from_slice(&[8, 6, 0, 0, 0, 0, 0, 0, 0]);
    bin.resize(bin.len().next_multiple_of(4), 0);
    let views = json["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": png.len()}));
    let image_view = views.len() - 1;
    bin.extend_from_slice(&png);
    json["buffers"][0]["byteLength"] = json!(bin.len());
    json["images"] = json!([{"bufferView": image_view, "mimeType": "image/png"}]);
    json["textures"] = json!([{"source": 0}]);
    let own = json!({"offset": [0.25, -0.5], "rotation": 0.3, "scale": [2.0, 0.5]});
    json["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0,
        "extensions": {"KHR_texture_transform": own}}}}]);
    json["meshes"][0]["primitives"][0]["material"] = json!(0);
    let (packed, packed_bin, report) = compress(&json, &bin).unwrap();
    let q = report
        .quantized
        .iter()
        .find(|q| q.what == "integer TEXCOORD")
        .unwrap();
    assert_eq!((q.accessor, q.bits), (1, 12));
    assert!(packed["extensionsRequired"]
        .as_array()
        .unwrap()
        .contains(&json!("KHR_texture_transform")));
    let (mut json2, mut bufs) = (packed, vec![packed_bin, Vec::new()]);
    assert!(decompress(&mut json2, &mut bufs).unwrap());
    assert_eq!(json2["accessors"][1]["componentType"], json!(5123));
    let old = &json["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"];
    let new = &json2["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"];
    let ints = accessor_data(&json2, &bufs, 1);
    let src = accessor_data(&json, std::slice::from_ref(&bin), 1);
    for (i, x) in ints.chunks_exact(4).zip(src.chunks_exact(8)) {
        let q: [f64; 2] =
            std::array::from_fn(|k| u16::from_le_bytes([i[2 * k], i[2 * k + 1]]) as f64 / 65535.0);
        let uv: [f64; 2] = std::array::from_fn(|k| {
            f32::from_le_bytes(x[4 * k..4 * k + 4].try_into().unwrap()) as f64
        });
        let (a, b) = (texture_transform(new, q), texture_transform(old, uv));
        // half a step of 1 / 4095 on each axis, through the scale of 2 and the turn
        for k in 0..2 {
            assert!(
                (a[k] - b[k]).abs() <= 2.0 * 0.5 / 4095.0 * 1.5,
                "{a:?} vs {b:?}"
            );
        }
    }
}
