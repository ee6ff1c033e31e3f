//! The converter run on hostile uploads: every case gives a clear error (exit 2, one line naming
//! the file and the problem) or a correct output, within 10 s and 2 GB (the CLI runs under
//! `ulimit -v`), and no output ever holds bytes of a file outside the asset's folder.
//!
//! Each case is a small glTF made here from one valid asset (a morphed triangle pair with an
//! animated weight), damaged in one way.

use gltf_sac::container::document::data_uri;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Bytes that mark the "secret" file outside each case's asset folder.
const SECRET: &[u8] = b"SECRET-OUTSIDE-THE-ASSET-FOLDER-4f1c";

fn f32s(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A valid asset: 4 vertices, 2 triangles, one POSITION morph target, a LINEAR weight clip of
/// 5 keys over 1 s. Buffer 0 (data URI) holds positions (0..48), the target (48..96), indices
/// (96..108), key times (108..128) and weights (128..148).
fn asset() -> Value {
    let mut bin = f32s(&[0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.]);
    bin.extend(f32s(&[0., 0., 0.5, 0., 0., 0., 0., 0., 0.5, 0., 0., 0.]));
    bin.extend([0u16, 1, 2, 0, 2, 3].iter().flat_map(|x| x.to_le_bytes()));
    bin.extend(f32s(&[0., 0.25, 0.5, 0.75, 1.]));
    bin.extend(f32s(&[0., 0.5, 1., 0.5, 0.]));
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 2, "targets": [{"POSITION": 1}]}], "weights": [0.0]}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [0, 0, 0.5]},
            {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"},
            {"bufferView": 3, "componentType": 5126, "count": 5, "type": "SCALAR", "min": [0], "max": [1]},
            {"bufferView": 4, "componentType": 5126, "count": 5, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 48},
            {"buffer": 0, "byteOffset": 96, "byteLength": 12},
            {"buffer": 0, "byteOffset": 108, "byteLength": 20},
            {"buffer": 0, "byteOffset": 128, "byteLength": 20}
        ],
        "buffers": [{"byteLength": bin.len(), "uri": data_uri(&bin)}],
        "animations": [{"channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
                        "samplers": [{"input": 3, "output": 4, "interpolation": "LINEAR"}]}]
    })
}

/// A fresh case folder `target/hostile-convert/<name>/` holding `asset/` (the asset's folder)
/// and `secret.bin` beside it.
fn case_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("hostile-convert")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("asset")).unwrap();
    std::fs::write(d.join("secret.bin"), SECRET.repeat(64)).unwrap();
    d
}

fn glb(json: &Value, bin: &[u8]) -> Vec<u8> {
    gltf_sac::container::encode_glb(json, bin).unwrap()
}

struct Run {
    code: Option<i32>,
    stderr: String,
    seconds: f64,
}

/// Run the CLI under a 2 GiB address-space limit and a 10 s deadline.
fn cli(args: &[&str]) -> Run {
    let t0 = Instant::now();
    let mut child = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 2097152; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_gltf-sac"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Duration::from_secs(10);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
            return Run {
                code: status.code(),
                stderr,
                seconds: t0.elapsed().as_secs_f64(),
            };
        }
        if t0.elapsed() > deadline {
            child.kill().unwrap();
            panic!("gltf-sac {args:?} ran past {deadline:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The CLI refuses `args` with exit 2 and one `gltf-sac: error:` line containing `needle`; no
/// file that starts with `out`'s name is left in its folder.
fn refuses(args: &[&str], out: &Path, needle: &str) -> String {
    let existed = out.exists();
    let r = cli(args);
    assert_eq!(
        r.code,
        Some(2),
        "{args:?}: exit {:?}, stderr {}",
        r.code,
        r.stderr
    );
    let line = r.stderr.trim_end();
    assert!(!line.contains('\n'), "{args:?}: more than one line: {line}");
    assert!(line.starts_with("gltf-sac: error: "), "{line}");
    assert!(
        line.contains(needle),
        "{args:?}: {line:?} does not say {needle:?}"
    );
    assert!(!line.contains("SECRET"), "{line}");
    assert!(r.seconds < 10.0);
    assert!(existed || !out.exists(), "{args:?} wrote {}", out.display());
    let name = out.file_name().unwrap().to_string_lossy().to_string();
    if let Ok(entries) = std::fs::read_dir(out.parent().unwrap()) {
        for e in entries.flatten() {
            let n = e.file_name().to_string_lossy().to_string();
            assert!(
                !(n.contains(&name) && n.ends_with(".tmp")),
                "{args:?} left {n} behind"
            );
        }
    }
    line.to_string()
}

fn no_secret_in(path: &Path) {
    if let Ok(bytes) = std::fs::read(path) {
        assert!(
            !bytes.windows(SECRET.len()).any(|w| w == SECRET),
            "{} holds bytes of a file outside the asset's folder",
            path.display()
        );
    }
}

fn write_json(dir: &Path, name: &str, json: &Value) -> PathBuf {
    let p = dir.join("asset").join(name);
    std::fs::write(&p, serde_json::to_vec(json).unwrap()).unwrap();
    p
}

/// The valid asset as a `.gltf`, and converted, so the cases below can be told from a broken
/// fixture.
#[test]
fn the_fixture_converts() {
    let d = case_dir("fixture");
    let src = write_json(&d, "a.gltf", &asset());
    let out = d.join("out.glb");
    let r = cli(&[src.to_str().unwrap(), out.to_str().unwrap()]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(out.is_file());
}

/// Buffer and image URIs that name files outside the asset's folder, in every spelling: as a
/// used buffer, as an orphan buffer behind an unused bufferView, as an image; for .gltf and
/// .glb inputs; for convert, verify and decode. None is read.
#[test]
fn no_file_outside_the_asset_folder_is_read() {
    let d = case_dir("uri");
    let secret = d.join("secret.bin");
    std::os::unix::fs::symlink(&secret, d.join("asset/link.bin")).unwrap();
    std::os::unix::fs::symlink(d.as_path(), d.join("asset/up")).unwrap();
    let uris = [
        secret.to_str().unwrap().to_string(),
        "../secret.bin".into(),
        "../../../../../../../../etc/passwd".into(),
        "/etc/passwd".into(),
        "%2Fetc%2Fpasswd".into(),
        "%2e%2e%2fsecret.bin".into(),
        "..%2Fsecret.bin".into(),
        "link.bin".into(),
        "up/secret.bin".into(),
        "/proc/self/environ".into(),
        "file:///etc/passwd".into(),
        format!("file://{}", secret.display()),
        "/dev/zero".into(),
    ];
    let out = d.join("out.glb");
    for uri in &uris {
        // an orphan buffer: nothing uses it but a bufferView
        let mut j = asset();
        j["buffers"]
            .as_array_mut()
            .unwrap()
            .push(json!({"uri": uri, "byteLength": 64}));
        j["bufferViews"]
            .as_array_mut()
            .unwrap()
            .push(json!({"buffer": 1, "byteLength": 64}));
        let src = write_json(&d, "orphan.gltf", &j);
        let line = refuses(&[src.to_str().unwrap(), out.to_str().unwrap()], &out, "uri");
        assert!(line.contains("orphan.gltf"), "{line}");
        // the same in a GLB
        let g = d.join("asset/orphan.glb");
        std::fs::write(&g, glb(&j, &[])).unwrap();
        refuses(&[g.to_str().unwrap(), out.to_str().unwrap()], &out, "uri");
        // an image
        let mut j = asset();
        j["images"] = json!([{"uri": uri, "mimeType": "image/png"}]);
        j["textures"] = json!([{"source": 0}]);
        let src = write_json(&d, "image.gltf", &j);
        refuses(&[src.to_str().unwrap(), out.to_str().unwrap()], &out, "uri");
        no_secret_in(&out);
    }
    // verify and decode apply the same policy to a converted file's buffers
    let good = write_json(&d, "good.gltf", &asset());
    let conv = d.join("asset/conv.gltf");
    let r = cli(&[good.to_str().unwrap(), conv.to_str().unwrap()]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let mut cj: Value = serde_json::from_slice(&std::fs::read(&conv).unwrap()).unwrap();
    cj["buffers"][0]["uri"] = json!("../secret.bin");
    std::fs::write(&conv, serde_json::to_vec(&cj).unwrap()).unwrap();
    let dec = d.join("decoded.glb");
    refuses(
        &["decode", conv.to_str().unwrap(), dec.to_str().unwrap()],
        &dec,
        "uri",
    );
    refuses(
        &["verify", good.to_str().unwrap(), conv.to_str().unwrap()],
        &dec,
        "uri",
    );
    // the messages for a missing file and an outside one are the same
    cj["buffers"][0]["uri"] = json!("missing.bin");
    std::fs::write(&conv, serde_json::to_vec(&cj).unwrap()).unwrap();
    let missing = cli(&["decode", conv.to_str().unwrap(), dec.to_str().unwrap()]).stderr;
    cj["buffers"][0]["uri"] = json!("link.bin");
    std::fs::write(&conv, serde_json::to_vec(&cj).unwrap()).unwrap();
    let outside = cli(&["decode", conv.to_str().unwrap(), dec.to_str().unwrap()]).stderr;
    assert_eq!(
        missing.replace("missing.bin", "X"),
        outside.replace("link.bin", "X")
    );
}

/// A FIFO in the asset's folder, and one given as the input itself, cannot block the converter.
#[test]
fn fifos_do_not_hang() {
    let d = case_dir("fifo");
    let fifo = d.join("asset/pipe.bin");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let mut j = asset();
    j["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"uri": "pipe.bin", "byteLength": 64}));
    let src = write_json(&d, "a.gltf", &j);
    let out = d.join("out.glb");
    refuses(&[src.to_str().unwrap(), out.to_str().unwrap()], &out, "uri");
    let fifo_glb = d.join("asset/pipe.glb");
    assert!(Command::new("mkfifo")
        .arg(&fifo_glb)
        .status()
        .unwrap()
        .success());
    refuses(
        &[fifo_glb.to_str().unwrap(), out.to_str().unwrap()],
        &out,
        "not a regular file",
    );
}

/// Small files that describe huge work: each is refused by a named limit, quickly.
#[test]
fn resource_bombs_are_refused_by_a_named_limit() {
    let d = case_dir("bombs");
    let out = d.join("out.glb");
    let run = |name: &str, j: &Value, needle: &str| {
        let src = write_json(&d, name, j);
        let size = std::fs::metadata(&src).unwrap().len();
        assert!(size < 10 << 20, "{name}: {size} bytes");
        refuses(
            &[src.to_str().unwrap(), out.to_str().unwrap()],
            &out,
            needle,
        )
    };
    // a sparse accessor of 21 M entries without a bufferView, as the morph target
    let mut j = asset();
    j["accessors"][1] = json!({"componentType": 5126, "count": 21_000_000, "type": "VEC3",
        "sparse": {"count": 1, "indices": {"bufferView": 2, "componentType": 5123},
                   "values": {"bufferView": 0}}});
    run("sparse.gltf", &j, "limit");
    // a 34 000 s clip on a 100-vertex mesh (non-uniform keys: sampled at 30 fps)
    let mut j = asset();
    let n = 100;
    let mut bin = Vec::new();
    for i in 0..n {
        bin.extend(f32s(&[i as f32, (i % 2) as f32, 0.]));
    }
    let pos = bin.len();
    for _ in 0..n {
        bin.extend(f32s(&[0., 0., 1.]));
    }
    let idx = bin.len();
    for i in 0..(n as u16 - 2) {
        bin.extend([i, i + 1, i + 2].iter().flat_map(|x| x.to_le_bytes()));
    }
    let times = bin.len();
    // non-uniform keys, so the clip is sampled (a morph clip with uniform keys plays at them)
    bin.extend(f32s(&[0., 1., 34_000.]));
    let weights = bin.len();
    bin.extend(f32s(&[0., 1., 0.]));
    j["buffers"][0] = json!({"byteLength": bin.len(), "uri": data_uri(&bin)});
    j["bufferViews"] = json!([
        {"buffer": 0, "byteOffset": 0, "byteLength": pos},
        {"buffer": 0, "byteOffset": pos, "byteLength": pos},
        {"buffer": 0, "byteOffset": idx, "byteLength": times - idx},
        {"buffer": 0, "byteOffset": times, "byteLength": 12},
        {"buffer": 0, "byteOffset": weights, "byteLength": 12}]);
    j["accessors"][0]["count"] = json!(n);
    j["accessors"][0]["max"] = json!([n - 1, 1, 0]);
    j["accessors"][1]["count"] = json!(n);
    j["accessors"][1]["max"] = json!([0, 0, 1]);
    j["accessors"][2]["count"] = json!(3 * (n - 2));
    j["accessors"][3]["count"] = json!(3);
    j["accessors"][3]["max"] = json!([34_000]);
    j["accessors"][4]["count"] = json!(3);
    run("long.gltf", &j, "limit");
    // 100 000 instances of the morphed mesh
    let mut j = asset();
    let nodes: Vec<Value> = (0..100_000).map(|_| json!({"mesh": 0})).collect();
    j["nodes"] = Value::Array(nodes);
    j["scenes"][0]["nodes"] = json!((0..100_000).collect::<Vec<_>>());
    run("instances.gltf", &j, "limit");
}

/// Inputs whose cost used to grow quadratically: they finish (or are refused) in seconds.
#[test]
fn large_hierarchies_stay_linear() {
    let d = case_dir("linear");
    let out = d.join("out.glb");
    // a 300 000-node chain above the morphed mesh
    let mut j = asset();
    let n = 300_000;
    let mut nodes: Vec<Value> = (0..n - 1).map(|i| json!({"children": [i + 1]})).collect();
    nodes.push(json!({"mesh": 0}));
    j["nodes"] = Value::Array(nodes);
    j["scenes"][0]["nodes"] = json!([0]);
    j["animations"][0]["channels"][0]["target"]["node"] = json!(n - 1);
    let src = write_json(&d, "chain.gltf", &j);
    let r = cli(&[src.to_str().unwrap(), out.to_str().unwrap()]);
    assert!(r.code == Some(0) || r.code == Some(2), "{}", r.stderr);
    assert!(r.seconds < 10.0, "{} s", r.seconds);
    // a node cycle is refused (and found without a quadratic search)
    let mut j = asset();
    let mut nodes: Vec<Value> = (0..n).map(|i| json!({"children": [(i + 1) % n]})).collect();
    nodes[0]["mesh"] = json!(0);
    j["nodes"] = Value::Array(nodes);
    j["scenes"][0]["nodes"] = json!([]);
    let src = write_json(&d, "cycle.gltf", &j);
    refuses(
        &[src.to_str().unwrap(), out.to_str().unwrap()],
        &out,
        "node",
    );
    // a skinned mesh with 20 000 joints, and 100 translation channels on other nodes
    let mut j = asset();
    let joints = 20_000;
    let mut skin_bin = vec![0u8; 16]; // JOINTS_0: every vertex on joint 0
    skin_bin.extend(f32s(&[1., 0., 0., 0.].repeat(4))); // WEIGHTS_0
    skin_bin.extend(f32s(&[0.; 15])); // translation keys
    j["buffers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"byteLength": skin_bin.len(),
        "uri": data_uri(&skin_bin)}));
    let views = j["bufferViews"].as_array_mut().unwrap();
    views.push(json!({"buffer": 1, "byteOffset": 0, "byteLength": 16}));
    views.push(json!({"buffer": 1, "byteOffset": 16, "byteLength": 64}));
    views.push(json!({"buffer": 1, "byteOffset": 80, "byteLength": 60}));
    let accs = j["accessors"].as_array_mut().unwrap();
    accs.push(json!({"bufferView": 5, "componentType": 5121, "count": 4, "type": "VEC4"}));
    accs.push(json!({"bufferView": 6, "componentType": 5126, "count": 4, "type": "VEC4"}));
    accs.push(json!({"bufferView": 7, "componentType": 5126, "count": 5, "type": "VEC3"}));
    j["meshes"][0]["primitives"][0]["attributes"]["JOINTS_0"] = json!(5);
    j["meshes"][0]["primitives"][0]["attributes"]["WEIGHTS_0"] = json!(6);
    let mut nodes: Vec<Value> = vec![json!({"mesh": 0, "skin": 0})];
    nodes.extend((0..joints + 100).map(|_| json!({})));
    j["nodes"] = Value::Array(nodes);
    j["skins"] = json!([{"joints": (1..=joints).collect::<Vec<_>>()}]);
    j["animations"][0]["samplers"]
        .as_array_mut()
        .unwrap()
        .push(json!({"input": 3, "output": 7}));
    let channels = j["animations"][0]["channels"].as_array_mut().unwrap();
    for c in 0..100 {
        channels
            .push(json!({"sampler": 1, "target": {"node": 1 + joints + c, "path": "translation"}}));
    }
    let src = write_json(&d, "joints.gltf", &j);
    let r = cli(&[src.to_str().unwrap(), out.to_str().unwrap()]);
    assert!(r.code == Some(0) || r.code == Some(2), "{}", r.stderr);
    assert!(r.seconds < 10.0, "{} s", r.seconds);
}

/// JSON of the wrong shape, dangling indices, what glTF says a loader must refuse, and values
/// that overflow the baked frames: each a one-line error naming the object.
#[test]
fn malformed_documents_are_refused() {
    let d = case_dir("malformed");
    let out = d.join("out.glb");
    type Edit = fn(&mut Value);
    let cases: [(&str, Edit, &str); 13] = [
        (
            "number bufferView",
            |j| j["bufferViews"].as_array_mut().unwrap().push(json!(5)),
            "bufferViews 5 is not an object",
        ),
        (
            "string bufferView",
            |j| j["bufferViews"].as_array_mut().unwrap().push(json!("x")),
            "is not an object",
        ),
        (
            "nodes not an array",
            |j| j["nodes"] = json!({"a": 1}),
            "\"nodes\" is not an array",
        ),
        (
            "unknown required extension",
            |j| {
                j["extensionsUsed"] = json!(["EXT_unknown_thing"]);
                j["extensionsRequired"] = json!(["EXT_unknown_thing"]);
            },
            "EXT_unknown_thing",
        ),
        (
            "UNSIGNED_BYTE POSITION",
            |j| j["accessors"][0]["componentType"] = json!(5121),
            "without KHR_mesh_quantization",
        ),
        (
            "float indices",
            |j| j["accessors"][2]["componentType"] = json!(5126),
            "indices",
        ),
        (
            "dangling scene",
            |j| j["scene"] = json!(3),
            "scene 3 does not exist",
        ),
        (
            "dangling scene node",
            |j| j["scenes"][0]["nodes"] = json!([7]),
            "scene 0 nodes",
        ),
        (
            "dangling material",
            |j| j["meshes"][0]["primitives"][0]["material"] = json!(2),
            "material 2 does not exist",
        ),
        (
            "dangling image",
            |j| {
                j["textures"] = json!([{"source": 4}]);
            },
            "image 4 does not exist",
        ),
        (
            "dangling texture",
            |j| {
                j["materials"] = json!([{"normalTexture": {"index": 9}}]);
            },
            "texture 9 does not exist",
        ),
        (
            "huge weights",
            |j| {
                let w = f32s(&[0., 3e38, 3e38, 3e38, 0.]);
                let mut bin = Vec::new();
                // rebuild buffer 0 with weights of 3e38
                let old = j["buffers"][0]["uri"].as_str().unwrap().to_string();
                let b = sac_decoder::gltf::decode_data_uri(&old).unwrap();
                bin.extend(&b[..128]);
                bin.extend(w);
                j["buffers"][0]["uri"] = json!(data_uri(&bin));
            },
            "not finite or exceed",
        ),
        (
            "negative index",
            |j| j["nodes"][0]["mesh"] = json!(-1),
            "is not an index",
        ),
    ];
    for (name, edit, needle) in cases {
        let mut j = asset();
        edit(&mut j);
        let src = write_json(&d, "m.gltf", &j);
        let line = refuses(
            &[src.to_str().unwrap(), out.to_str().unwrap()],
            &out,
            needle,
        );
        assert!(line.contains("m.gltf"), "{name}: {line}");
    }
}

/// `decode --stream 0` of a file with 2000 copies of one stream descriptor decodes one stream.
#[test]
fn decode_one_stream_decodes_one() {
    let d = case_dir("streams");
    let src = write_json(&d, "a.gltf", &asset());
    let conv = d.join("conv.glb");
    assert_eq!(
        cli(&[src.to_str().unwrap(), conv.to_str().unwrap()]).code,
        Some(0)
    );
    let bytes = std::fs::read(&conv).unwrap();
    let (mut j, bin) = sac_decoder::gltf::parse_glb(&bytes).unwrap();
    let bin = bin.unwrap().to_vec();
    let s = j["extensions"]["EXT_spectral_animation"]["streams"][0].clone();
    j["extensions"]["EXT_spectral_animation"]["streams"] = Value::Array(vec![s; 2000]);
    let many = d.join("many.glb");
    std::fs::write(&many, glb(&j, &bin)).unwrap();
    let dec = d.join("dec.glb");
    let r = cli(&[
        "decode",
        many.to_str().unwrap(),
        dec.to_str().unwrap(),
        "--stream",
        "0",
    ]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(r.seconds < 5.0, "{} s", r.seconds);
    refuses(
        &[
            "decode",
            many.to_str().unwrap(),
            dec.to_str().unwrap(),
            "--stream",
            "2000",
        ],
        &d.join("nothing"),
        "no stream 2000",
    );
}

/// The output is written atomically and never over what the run reads: the input itself (also
/// through a symbolic or hard link), the `.bin` a `.gltf` output would replace when the input
/// reads it, or a folder; nothing is left behind and an existing output is untouched.
#[test]
fn outputs_never_replace_inputs() {
    let d = case_dir("output");
    let mut j = asset();
    let bin = sac_decoder::gltf::decode_data_uri(j["buffers"][0]["uri"].as_str().unwrap()).unwrap();
    std::fs::write(d.join("asset/x.bin"), &bin).unwrap();
    j["buffers"][0]["uri"] = json!("x.bin");
    let src = write_json(&d, "x.gltf", &j);
    let s = src.to_str().unwrap();
    let before = std::fs::read(&src).unwrap();
    refuses(&[s, s], &src, "same file");
    let link = d.join("asset/link.gltf");
    std::os::unix::fs::symlink(&src, &link).unwrap();
    refuses(&[s, link.to_str().unwrap()], &link, "same file");
    let hard = d.join("hard.gltf");
    std::fs::hard_link(&src, &hard).unwrap();
    refuses(&[s, hard.to_str().unwrap()], &hard, "same file");
    // x.gltf → asset/x2.gltf is fine, but an output whose .bin is the input's buffer is not
    let other = d.join("asset/x.gltf.out");
    let _ = other;
    let clash = d.join("asset/x.gltf");
    refuses(&[s, clash.to_str().unwrap()], &clash, "same file");
    let sidecar_clash = d.join("asset/x.glb");
    let r = cli(&[s, sidecar_clash.to_str().unwrap()]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let via_bin = d.join("x-copy");
    std::fs::create_dir_all(&via_bin).unwrap();
    let g2 = d.join("asset/y.gltf");
    std::fs::copy(&src, &g2).unwrap();
    // y.gltf reads x.bin; writing asset/x.gltf's twin "asset/x.gltf" is refused above, and an
    // output named x.gltf elsewhere whose sidecar x.bin is the read buffer is refused too
    let out_gltf = d.join("asset/x.gltf");
    refuses(
        &[g2.to_str().unwrap(), out_gltf.to_str().unwrap()],
        &out_gltf,
        "x.bin",
    );
    // a folder as the output
    let dir_out = d.join("outdir.glb");
    std::fs::create_dir_all(&dir_out).unwrap();
    refuses(&[s, dir_out.to_str().unwrap()], &dir_out, "folder");
    assert_eq!(std::fs::read(&src).unwrap(), before, "the input changed");
    // a symbolic link planted where a temporary might go is never written through
    let victim = d.join("victim.txt");
    std::fs::write(&victim, b"keep").unwrap();
    let out = d.join("out.glb");
    for k in 0..4 {
        let tmp = d.join(format!(".out.glb.{}.{k}.tmp", std::process::id()));
        let _ = std::os::unix::fs::symlink(&victim, tmp);
    }
    let _ = std::os::unix::fs::symlink(&victim, d.join("out.glb.tmp"));
    assert_eq!(cli(&[s, out.to_str().unwrap()]).code, Some(0));
    assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
    assert!(out.is_file());
}
