//! Baking glTF animations: reader edge cases on small generated documents, and agreement with
//! three.js (GLTFLoader + AnimationMixer, CPU skinning/morphing, tools/three_eval.mjs) on the
//! Khronos and three.js samples of the data set (`SAC_DATA`, see the sac-testdata crate).

use gltf_sac::bake::{self, read::Document, StreamSpace};
use gltf_sac::container::document::data_uri;
use serde_json::{json, Value};

// ---------------------------------------------------------------------------------------------
// Small generated documents.

fn doc(mut json: Value, bin: &[u8]) -> Result<Document, bake::BakeError> {
    json["asset"] = json!({"version": "2.0"});
    json["buffers"] = json!([{"byteLength": bin.len(),
        "uri": data_uri(bin)}]);
    Document::from_bytes(serde_json::to_string(&json).unwrap().as_bytes(), None)
}

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[test]
fn accessors_all_component_types_normalized_strided() {
    // bufferView 0: 2 elements of VEC2 i8 normalized with stride 4
    let mut bin = vec![127u8, 0x81, 0, 0, 0x80, 64, 0, 0];
    // bufferView 1: u16 normalized SCALAR x2; i16 x2; u32 x1; f32 x1
    bin.extend(65535u16.to_le_bytes());
    bin.extend(0u16.to_le_bytes());
    bin.extend((-32768i16).to_le_bytes());
    bin.extend(16384i16.to_le_bytes());
    bin.extend(123456789u32.to_le_bytes());
    bin.extend(f32s(&[1.5]));
    let d = doc(
        json!({
            "bufferViews": [{"buffer": 0, "byteLength": 8, "byteStride": 4},
                            {"buffer": 0, "byteOffset": 8, "byteLength": 16}],
            "accessors": [
                {"bufferView": 0, "componentType": 5120, "normalized": true, "count": 2, "type": "VEC2"},
                {"bufferView": 1, "componentType": 5123, "normalized": true, "count": 2, "type": "SCALAR"},
                {"bufferView": 1, "byteOffset": 4, "componentType": 5122, "normalized": true, "count": 2, "type": "SCALAR"},
                {"bufferView": 1, "byteOffset": 8, "componentType": 5125, "count": 1, "type": "SCALAR"},
                {"bufferView": 1, "byteOffset": 12, "componentType": 5126, "count": 1, "type": "SCALAR"},
                {"bufferView": 0, "componentType": 5121, "count": 2, "type": "VEC2"}
            ]
        }),
        &bin,
    )
    .unwrap();
    assert_eq!(
        d.accessor(0).unwrap().values,
        vec![1.0, -1.0, -1.0, 64.0 / 127.0]
    );
    assert_eq!(d.accessor(1).unwrap().values, vec![1.0, 0.0]);
    assert_eq!(d.accessor(2).unwrap().values, vec![-1.0, 16384.0 / 32767.0]);
    assert_eq!(d.accessor(3).unwrap().values, vec![123456789.0]);
    assert_eq!(d.accessor(4).unwrap().values, vec![1.5]);
    assert_eq!(
        d.accessor(5).unwrap().values,
        vec![127.0, 129.0, 128.0, 64.0]
    );
}

#[test]
fn sparse_accessors_with_and_without_base() {
    let mut bin = f32s(&[1.0, 2.0, 3.0, 4.0]); // base, view 0
    bin.extend([3u8, 1, 0, 0]); // indices u8, view 1 (2 used)
    bin.extend(f32s(&[40.0, 20.0])); // values, view 2
    let d = doc(
        json!({
            "bufferViews": [{"buffer": 0, "byteLength": 16}, {"buffer": 0, "byteOffset": 16, "byteLength": 4},
                            {"buffer": 0, "byteOffset": 20, "byteLength": 8}],
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "count": 4, "type": "SCALAR",
                 "sparse": {"count": 2, "indices": {"bufferView": 1, "componentType": 5121},
                            "values": {"bufferView": 2}}},
                {"componentType": 5126, "count": 4, "type": "SCALAR",
                 "sparse": {"count": 2, "indices": {"bufferView": 1, "componentType": 5121},
                            "values": {"bufferView": 2}}},
                {"componentType": 5126, "count": 2, "type": "SCALAR",
                 "sparse": {"count": 2, "indices": {"bufferView": 1, "componentType": 5121},
                            "values": {"bufferView": 2}}}
            ]
        }),
        &bin,
    )
    .unwrap();
    assert_eq!(d.accessor(0).unwrap().values, vec![1.0, 20.0, 3.0, 40.0]);
    assert_eq!(d.accessor(1).unwrap().values, vec![0.0, 20.0, 0.0, 40.0]);
    let e = d.accessor(2).unwrap_err().to_string();
    assert!(
        e.contains("accessor 2 sparse indices") && e.contains("out of range"),
        "{e}"
    );
}

#[test]
fn broken_files_name_the_object() {
    let bin = f32s(&[0.0; 9]);
    let base = json!({
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
                      {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3"},
                      {"bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC3"},
                      {"bufferView": 0, "componentType": 5121, "count": 6, "type": "SCALAR"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 3}]}],
        "nodes": [{"mesh": 0}]
    });
    let d = doc(base.clone(), &bin).unwrap();
    let e = d.accessor(1).unwrap_err().to_string();
    assert!(
        e.starts_with("accessor 1:") && e.contains("past the end"),
        "{e}"
    );
    // a dangling index is refused when the document is opened, naming the object
    let mut j = base.clone();
    j["accessors"][2]["bufferView"] = json!(7);
    let e = doc(j, &bin).unwrap_err().to_string();
    assert!(
        e.contains("accessor 2") && e.contains("bufferView 7"),
        "{e}"
    );
    let e = d.accessor(9).unwrap_err().to_string();
    assert!(e.contains("accessor 9 does not exist"), "{e}");
    // indices are bytes of zeros except we make one out of range
    let mut bin2 = bin.clone();
    bin2[2] = 5;
    let d = doc(base.clone(), &bin2).unwrap();
    let e = d.primitive(0, 0).unwrap_err().to_string();
    assert!(
        e.contains("accessor 3") && e.contains("out of range"),
        "{e}"
    );
    // buffer shorter than declared, bufferView past its buffer
    let mut j = base.clone();
    j["bufferViews"][0]["byteLength"] = json!(40);
    let d = doc(j, &bin).unwrap();
    let e = d.accessor(0).unwrap_err().to_string();
    assert!(
        e.contains("accessor 0") && e.contains("bufferView 0"),
        "{e}"
    );
    // Draco is refused, naming the way out
    let mut j = base.clone();
    j["extensionsRequired"] = json!(["KHR_draco_mesh_compression"]);
    j["extensionsUsed"] = json!(["KHR_draco_mesh_compression"]);
    let e = doc(j, &bin).unwrap_err().to_string();
    assert!(
        e.contains("KHR_draco_mesh_compression") && e.contains("uncompressed"),
        "{e}"
    );
    // EXT_meshopt_compression is decoded; a plain view in its data-less fallback buffer is an
    // error naming the view
    let mut j = base.clone();
    j["extensionsRequired"] = json!(["EXT_meshopt_compression"]);
    j["extensionsUsed"] = json!(["EXT_meshopt_compression"]);
    assert!(doc(j, &bin).is_ok());
    let mut j = base.clone();
    j["extensionsUsed"] = json!(["EXT_meshopt_compression"]);
    j["buffers"] = json!([{"byteLength": bin.len(), "uri": data_uri(&bin)}, {"byteLength": 36,
        "extensions": {"EXT_meshopt_compression": {"fallback": true}}}]);
    j["bufferViews"][0]["buffer"] = json!(1);
    j["asset"] = json!({"version": "2.0"});
    let e = Document::from_bytes(&serde_json::to_vec(&j).unwrap(), None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bufferView 0") && e.contains("fallback buffer 1"),
        "{e}"
    );
    // KHR_mesh_quantization is accepted; an unknown required extension is refused (glTF: a
    // loader must not load the file)
    let mut j = base.clone();
    j["extensionsRequired"] = json!(["KHR_mesh_quantization"]);
    assert!(doc(j.clone(), &bin).is_ok());
    j["extensionsRequired"] = json!(["KHR_mesh_quantization", "EXT_unknown_thing"]);
    let e = doc(j, &bin).unwrap_err().to_string();
    assert!(e.contains("EXT_unknown_thing"), "{e}");
    // garbage never panics
    for bytes in [&b"glTF\x02\0\0\0\x0c\0\0\0"[..], b"{", b"[]", b"glTF"] {
        assert!(Document::from_bytes(bytes, None).is_err());
    }
}

/// Two-bone skin (quantized i16 positions with KHR_mesh_quantization) and a morph target,
/// animated with LINEAR rotation / STEP weights; checked against hand-computed positions.
#[test]
fn skin_and_morph_evaluation() {
    // positions: i16 normalized VEC3 (padded to 8 bytes stride) : (0,0,0) (0,1,0)
    let mut bin = Vec::new();
    for p in [[0i16, 0, 0], [0, 32767, 0]] {
        for c in p {
            bin.extend(c.to_le_bytes());
        }
        bin.extend([0u8, 0]);
    } // 16 bytes
    bin.extend([0u8, 0, 0, 0, 1, 0, 0, 0]); // joints u8 VEC4 (16..24)
    bin.extend(f32s(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])); // weights (24..56)
    bin.extend(f32s(&[0.0, 1.0])); // times (56..64)
    let h = std::f32::consts::FRAC_1_SQRT_2;
    bin.extend(f32s(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, h, h])); // rotations (64..96)
    bin.extend(f32s(&[1.0, 0.0, 0.0, 1.0, 0.0, 0.0])); // morph target (96..120)
    bin.extend(f32s(&[0.0, 1.0])); // weights output (120..128)
    bin.extend([0u8, 1, 0, 0]); // indices (128..132): triangle 0 1 1 (degenerate is fine)
    let d = doc(
        json!({
            "extensionsRequired": ["KHR_mesh_quantization"],
            "bufferViews": [
                {"buffer": 0, "byteLength": 16, "byteStride": 8},
                {"buffer": 0, "byteOffset": 16, "byteLength": 8},
                {"buffer": 0, "byteOffset": 24, "byteLength": 32},
                {"buffer": 0, "byteOffset": 56, "byteLength": 8},
                {"buffer": 0, "byteOffset": 64, "byteLength": 32},
                {"buffer": 0, "byteOffset": 96, "byteLength": 24},
                {"buffer": 0, "byteOffset": 120, "byteLength": 8},
                {"buffer": 0, "byteOffset": 128, "byteLength": 3}],
            "accessors": [
                {"bufferView": 0, "componentType": 5122, "normalized": true, "count": 2, "type": "VEC3"},
                {"bufferView": 1, "componentType": 5121, "count": 2, "type": "VEC4"},
                {"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC4"},
                {"bufferView": 3, "componentType": 5126, "count": 2, "type": "SCALAR"},
                {"bufferView": 4, "componentType": 5126, "count": 2, "type": "VEC4"},
                {"bufferView": 5, "componentType": 5126, "count": 2, "type": "VEC3"},
                {"bufferView": 6, "componentType": 5126, "count": 2, "type": "SCALAR"},
                {"bufferView": 7, "componentType": 5121, "count": 3, "type": "SCALAR"}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2},
                                         "indices": 7, "targets": [{"POSITION": 5}]}]},
                       {"primitives": [{"attributes": {"POSITION": 0}, "indices": 7,
                                         "targets": [{"POSITION": 5}]}], "weights": [0.5]}],
            "skins": [{"joints": [1, 2]}],
            "nodes": [{"mesh": 0, "skin": 0, "translation": [100.0, 0.0, 0.0]},
                      {"children": [2]},
                      {"translation": [0.0, 1.0, 0.0]},
                      {"mesh": 1, "translation": [0.0, 0.0, 5.0]},
                      {"mesh": 1}],
            "animations": [
                {"name": "bend", "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}}],
                 "samplers": [{"input": 3, "output": 4}]},
                {"name": "rigid", "channels": [{"sampler": 0, "target": {"node": 1, "path": "rotation"}}],
                 "samplers": [{"input": 3, "output": 4}]},
                {"channels": [{"sampler": 0, "target": {"node": 3, "path": "weights"}}],
                 "samplers": [{"input": 3, "output": 6, "interpolation": "STEP"}]}]
        }),
        &bin,
    )
    .unwrap();
    let clips = bake::bake(&d).unwrap();
    assert_eq!(clips.len(), 3);
    let c = &clips[0];
    assert_eq!(
        (c.name.as_str(), c.times.as_slice(), c.fps),
        ("bend", &[0.0, 1.0][..], 1.0)
    );
    assert_eq!(c.streams.len(), 1, "only the skinned mesh deforms");
    let s = &c.streams[0];
    // skinned frames are taken into the node's space: node 0's translation (100, 0, 0) is
    // ignored by skinning, so in its space the mesh sits at x - 100
    assert_eq!(
        (s.node, s.mesh, s.primitive, s.space),
        (0, 0, 0, StreamSpace::Node)
    );
    assert!(
        (s.frames[0][1][0] - -100.0).abs() < 1e-4,
        "{:?}",
        s.frames[0]
    );
    let local = s.frames.clone();
    let s = &BakedWorld {
        frames: s.world_frames(),
    };
    assert!((s.frames[0][1][0] - local[0][1][0] - 100.0).abs() < 1e-4);
    // Frame 0: joint 1 at identity (inverse bind identity): vertex 1 = (0,1,0) + (0,1,0) of
    // node 2 ... with identity inverse binds joint matrices are the joints' world matrices.
    let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-5);
    assert!(close(s.frames[0][0], [0.0, 0.0, 0.0]), "{:?}", s.frames[0]);
    assert!(close(s.frames[0][1], [0.0, 2.0, 0.0]), "{:?}", s.frames[0]);
    // Frame 1: node 2 rotated 90° about z at (0,1,0); vertex 1 (weight on joint 2) ->
    // (0,1,0) + R·(0,1,0).
    assert!(close(s.frames[1][0], [0.0, 0.0, 0.0]), "{:?}", s.frames[1]);
    assert!(close(s.frames[1][1], [-1.0, 1.0, 0.0]), "{:?}", s.frames[1]);
    // Rotating node 1 moves both joints as one rigid body: nothing to bake.
    assert_eq!(clips[1].name, "rigid");
    assert!(clips[1].streams.is_empty());
    // Clip 3 morphs node 3 only (node 4 shares the mesh but is not animated).
    let c = &clips[2];
    assert_eq!(c.name, "animation_2");
    assert_eq!(c.streams.len(), 1);
    let s = &c.streams[0];
    assert_eq!((s.node, s.space), (3, StreamSpace::Node));
    assert!(close(s.frames[0][1], [0.0, 1.0, 0.0]));
    assert!(close(s.frames[1][1], [1.0, 1.0, 0.0]));
    let w = s.world_frames();
    assert!(close(w[1][1], [1.0, 1.0, 5.0]));
}

/// World-space frames of a stream, for assertions written against the spec's skinning result.
struct BakedWorld {
    frames: Vec<Vec<[f32; 3]>>,
}

#[test]
fn non_uniform_keys_sample_at_fps() {
    let mut bin = f32s(&[0.0, 0.1, 1.0]);
    bin.extend(f32s(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0]));
    let d = doc(
        json!({
            "bufferViews": [{"buffer": 0, "byteLength": 12}, {"buffer": 0, "byteOffset": 12, "byteLength": 24}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "SCALAR"},
                          {"bufferView": 1, "componentType": 5126, "count": 3, "type": "SCALAR"}],
            "animations": [{"channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
                            "samplers": [{"input": 0, "output": 1}]}],
            "nodes": [{}]
        }),
        &bin,
    )
    .unwrap();
    let a = d.animation(0).unwrap();
    // Uniform but sparse keys: kept as they are, or resampled on request.
    let mut sparse = a.clone();
    sparse.channels[0].sampler.times = vec![0.0, 1.25];
    sparse.channels[0].sampler.values = vec![0.0, 1.0];
    let (fps, times) = bake::frame_times(&sparse, 30.0);
    assert_eq!((fps, times), (0.8, vec![0.0, 1.25]));
    // resampled: 38 intervals (the rate at or just above 30 that lands on the last key)
    let (fps, times) = bake::frame_times_with(&sparse, 30.0, true);
    assert_eq!((fps, times.len(), *times.last().unwrap()), (30.4, 39, 1.25));
    assert!(times
        .windows(2)
        .all(|w| (w[1] - w[0] - 1.0 / 30.4).abs() < 1e-9));
    // a later first key: the first pose is held from 0, in whole key intervals
    let mut late = sparse.clone();
    late.channels[0].sampler.times = vec![0.5, 1.0, 1.5];
    late.channels[0].sampler.values = vec![0.0, 1.0, 0.0];
    assert_eq!(
        bake::frame_times(&late, 30.0),
        (2.0, vec![0.0, 0.5, 1.0, 1.5])
    );
    // ... or from 0 at about fps when the first key is not on the keys' grid
    late.channels[0].sampler.times = vec![0.3, 1.0, 1.7];
    let (fps, times) = bake::frame_times(&late, 30.0);
    assert_eq!(
        (fps, times.len(), times[0], *times.last().unwrap()),
        (30.0, 52, 0.0, 1.7)
    );
    // a weights-only clip plays at its keys with its samplers' interpolation
    use bake::FrameInterpolation::{Linear, Step};
    assert_eq!(bake::key_playback(&a), Some(Linear));
    let mut step = a.clone();
    step.channels[0].sampler.interpolation = bake::read::Interpolation::Step;
    assert_eq!(bake::key_playback(&step), Some(Step));
    let mut moved = a.clone();
    moved.channels[0].path = bake::read::Path::Translation;
    assert_eq!(bake::key_playback(&moved), None);
    // a sampled clip blends its frames unless every channel steps
    assert_eq!(bake::sampled_playback(&moved), Linear);
    let mut cubic = a.clone();
    cubic.channels[0].sampler.interpolation = bake::read::Interpolation::CubicSpline;
    assert_eq!(bake::sampled_playback(&cubic), Linear);
    moved.channels[0].sampler.interpolation = bake::read::Interpolation::Step;
    assert_eq!(bake::sampled_playback(&moved), Step);
    let (fps, times) = bake::frame_times(&a, 30.0);
    assert_eq!(fps, 30.0);
    assert_eq!(times.len(), 31);
    assert!((times[30] - 1.0).abs() < 1e-9);
    // weights channel with 2 values per key on a node without a mesh: no stream, no error
    assert!(bake::bake(&d).unwrap()[0].streams.is_empty());
}

/// A skinned triangle with two JOINTS/WEIGHTS sets and a translation clip.
fn skin_fixture() -> (Value, Vec<u8>) {
    let mut bin = f32s(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]); // 0..36
    for j in [[0u16, 0, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]] {
        j.iter().for_each(|x| bin.extend(x.to_le_bytes()));
    } // 36..60
    bin.extend(f32s(&[
        1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ])); // 60..108
    bin.extend([1u8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]); // 108..120
    bin.extend([255u8, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]); // 120..132
    bin.extend(f32s(&[0.0, 1.0])); // 132..140
    bin.extend(f32s(&[0.0, 0.0, 0.0, 0.0, 2.0, 0.0])); // 140..164
    let view = |o: usize, l: usize| json!({"buffer": 0, "byteOffset": o, "byteLength": l});
    let j = json!({
        "bufferViews": [view(0, 36), view(36, 24), view(60, 48), view(108, 12), view(120, 12),
                        view(132, 8), view(140, 24)],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "VEC4"},
            {"bufferView": 2, "componentType": 5126, "count": 3, "type": "VEC4"},
            {"bufferView": 3, "componentType": 5121, "count": 3, "type": "VEC4"},
            {"bufferView": 4, "componentType": 5121, "normalized": true, "count": 3, "type": "VEC4"},
            {"bufferView": 5, "componentType": 5126, "count": 2, "type": "SCALAR"},
            {"bufferView": 6, "componentType": 5126, "count": 2, "type": "VEC3"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 1, "WEIGHTS_0": 2,
                                                    "JOINTS_1": 3, "WEIGHTS_1": 4}}]}],
        "skins": [{"joints": [1, 2]}],
        "nodes": [{"mesh": 0, "skin": 0}, {}, {}],
        "animations": [{"channels": [{"sampler": 0, "target": {"node": 2, "path": "translation"}}],
                        "samplers": [{"input": 5, "output": 6}]}]
    });
    (j, bin)
}

/// Every JOINTS_n / WEIGHTS_n set counts, weights are normalized over all sets, and a vertex
/// with zero weights follows the first joint of its first set (as three.js does).
#[test]
fn two_skin_sets_normalized() {
    let (j, bin) = skin_fixture();
    let d = doc(j, &bin).unwrap();
    let clips = bake::bake(&d).unwrap();
    let f = &clips[0].streams[0].frames[1];
    let close = |a: [f32; 3], b: [f32; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-6);
    assert!(close(f[0], [1.0, 1.0, 0.0]), "{f:?}");
    assert!(close(f[1], [0.0, 2.0, 0.0]), "{f:?}");
    assert!(close(f[2], [0.0, 0.0, 1.0]), "{f:?}");
    assert_eq!(clips[0].streams[0].triangles, vec![[0, 1, 2]]);
}

#[test]
fn glb_and_external_bin() {
    let bin = f32s(&[1.0, 2.0, 3.0]);
    let j = json!({"asset": {"version": "2.0"}, "buffers": [{"byteLength": 12}],
        "bufferViews": [{"buffer": 0, "byteLength": 12}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 1, "type": "VEC3"}]});
    let mut text = serde_json::to_vec(&j).unwrap();
    while !text.len().is_multiple_of(4) {
        text.push(b' ');
    }
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend(((12 + 8 + text.len() + 8 + bin.len()) as u32).to_le_bytes());
    glb.extend((text.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&text);
    glb.extend((bin.len() as u32).to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend(&bin);
    let d = Document::from_bytes(&glb, None).unwrap();
    assert_eq!(d.accessor(0).unwrap().values, vec![1.0, 2.0, 3.0]);
    // Truncated GLB: an error, not a panic.
    for cut in [glb.len() - 1, 30, 13] {
        assert!(Document::from_bytes(&glb[..cut], None).is_err());
    }
    // .gltf with a .bin beside it (percent-encoded name).
    let dir = std::env::temp_dir().join(format!("gltf-sac-bake-bin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("my data.bin"), &bin).unwrap();
    let mut j2 = j.clone();
    j2["buffers"][0]["uri"] = json!("my%20data.bin");
    std::fs::write(dir.join("a.gltf"), serde_json::to_vec(&j2).unwrap()).unwrap();
    let d = Document::open(&dir.join("a.gltf")).unwrap();
    assert_eq!(d.accessor(0).unwrap().values, vec![1.0, 2.0, 3.0]);
    j2["buffers"][0]["uri"] = json!("missing.bin");
    std::fs::write(dir.join("b.gltf"), serde_json::to_vec(&j2).unwrap()).unwrap();
    let e = Document::open(&dir.join("b.gltf")).unwrap_err().to_string();
    assert!(e.contains("missing.bin"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn broken_animations_name_the_object() {
    let bin = f32s(&[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
    let base = json!({
        "bufferViews": [{"buffer": 0, "byteLength": 8}, {"buffer": 0, "byteOffset": 8, "byteLength": 24}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR"},
                      {"bufferView": 1, "componentType": 5126, "count": 2, "type": "VEC3"},
                      {"bufferView": 1, "componentType": 5126, "count": 1, "type": "VEC3"}],
        "nodes": [{}],
        "animations": [{"channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
                        "samplers": [{"input": 0, "output": 1}]}]
    });
    assert!(bake::bake(&doc(base.clone(), &bin).unwrap()).is_ok());
    let cases: Vec<(Value, &str)> = vec![
        (json!({"input": 0, "output": 2}), "animation 0 sampler 0"),
        (
            json!({"input": 0, "output": 1, "interpolation": "CUBICSPLINE"}),
            "animation 0 sampler 0",
        ),
        (
            json!({"input": 0, "output": 1, "interpolation": "SMOOTH"}),
            "unknown interpolation",
        ),
        (
            json!({"input": 9, "output": 1}),
            "animation 0 sampler 0 input",
        ),
        (
            json!({"input": 1, "output": 1}),
            "accessor 1 (sampler input)",
        ),
    ];
    for (sampler, expect) in cases {
        let mut j = base.clone();
        j["animations"][0]["samplers"][0] = sampler;
        // dangling indices fail when the document opens, the rest when it is baked
        let e = match doc(j, &bin) {
            Err(e) => e.to_string(),
            Ok(d) => bake::bake(&d).unwrap_err().to_string(),
        };
        assert!(e.contains(expect), "{e} / {expect}");
    }
    let mut j = base.clone();
    j["animations"][0]["channels"][0]["sampler"] = json!(3);
    let e = doc(j, &bin).unwrap_err().to_string();
    assert!(
        e.contains("animation 0 channel 0") && e.contains("sampler 3"),
        "{e}"
    );
    let mut j = base.clone();
    j["animations"][0]["channels"][0]["target"]["node"] = json!(4);
    let e = doc(j, &bin).unwrap_err().to_string();
    assert!(
        e.contains("animation 0 channel 0") && e.contains("node 4"),
        "{e}"
    );
    let mut j = base.clone();
    j["nodes"] = json!([{"children": [1]}, {"children": [0]}]);
    let e = bake::bake(&doc(j, &bin).unwrap()).unwrap_err().to_string();
    assert!(e.contains("node"), "{e}");
}

/// Random corruption of indices, counts and offsets in the JSON gives errors, never panics.
/// The paths (object keys and array indices) of every number in `v`.
fn numbers(v: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        Value::Number(_) => out.push(path.clone()),
        Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| {
            path.push(i.to_string());
            numbers(x, path, out);
            path.pop();
        }),
        Value::Object(o) => o.iter().for_each(|(k, x)| {
            path.push(k.clone());
            numbers(x, path, out);
            path.pop();
        }),
        _ => {}
    }
}

/// The value at `path` (from [`numbers`]) in `v`.
fn at<'a>(v: &'a mut Value, path: &[String]) -> &'a mut Value {
    path.iter().fold(v, |x, k| {
        if x.is_array() {
            &mut x[k.parse::<usize>().unwrap()]
        } else {
            &mut x[k.as_str()]
        }
    })
}

/// xorshift64: a fixed sequence, so a failing mutation is found again.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// Numbers a mutation writes: boundaries of the component types, counts and indices, and the
/// accessor component-type codes themselves.
fn mutation_values() -> [Value; 12] {
    [
        json!(0),
        json!(1),
        json!(3),
        json!(7),
        json!(255),
        json!(65535),
        json!(4294967295u64),
        json!(-1),
        json!(1e30),
        json!(0.5),
        json!(5126),
        json!(5120),
    ]
}

#[test]
fn mutated_documents_never_panic() {
    let (j, bin) = skin_fixture();
    let mut paths = Vec::new();
    numbers(&j, &mut Vec::new(), &mut paths);
    let mut rng = Rng(0x2545_f491_4f6c_dd1d);
    let values = mutation_values();
    let (mut ok, mut errs) = (0, 0);
    for _ in 0..1500 {
        let mut m = j.clone();
        for _ in 0..1 + rng.next() % 3 {
            let p = &paths[(rng.next() % paths.len() as u64) as usize];
            *at(&mut m, p) = values[(rng.next() % values.len() as u64) as usize].clone();
        }
        let r = std::panic::catch_unwind(|| doc(m.clone(), &bin).and_then(|d| bake::bake(&d)));
        match r {
            Ok(Ok(_)) => ok += 1,
            Ok(Err(e)) => {
                assert!(!e.to_string().is_empty());
                errs += 1
            }
            Err(_) => panic!("panic on {}", serde_json::to_string(&m).unwrap()),
        }
    }
    println!("mutated documents: {ok} baked, {errs} rejected with an error");
    assert!(errs > 100);
}

/// The same on real assets: numbers in the JSON and bytes of the buffers.
#[test]
#[ignore = "needs SAC_DATA"]
fn mutated_assets_never_panic() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let values = mutation_values();
    for rel in [
        "khronos/rigged-simple/RiggedSimple.glb",
        "khronos/animated-morph-cube/AnimatedMorphCube.glb",
        "khronos/simple-skin/SimpleSkin.gltf",
    ] {
        let path = sac_testdata::require(rel);
        let d0 = Document::open(&path).unwrap_or_else(|e| panic!("{rel}: {e}"));
        let mut paths = Vec::new();
        numbers(&d0.json, &mut Vec::new(), &mut paths);
        let (mut ok, mut errs) = (0, 0);
        for i in 0..400 {
            let mut d = d0.clone();
            if i % 2 == 0 {
                let p = &paths[(rng.next() % paths.len() as u64) as usize];
                *at(&mut d.json, p) = values[(rng.next() % values.len() as u64) as usize].clone();
            } else if let Some(b) = d.buffers.first_mut().filter(|b| !b.is_empty()) {
                for _ in 0..8 {
                    let at = (rng.next() % b.len() as u64) as usize;
                    b[at] = rng.next() as u8;
                }
            }
            match std::panic::catch_unwind(|| bake::bake(&d)) {
                Ok(Ok(_)) => ok += 1,
                Ok(Err(_)) => errs += 1,
                Err(_) => panic!("{rel}: panic on mutation {i}"),
            }
        }
        println!("mutated {rel}: {ok} baked, {errs} rejected with an error");
        assert!(ok + errs == 400);
    }
}

// The three.js comparison on the data set (a module, not a test binary of its own).
#[path = "bake/three_js.rs"]
mod three_js;
