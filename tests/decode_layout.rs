//! `gltf-sac decode` writes every stream into the source's own document: the node hierarchy
//! and the clips' names kept, each stream as morph targets of its primitive and a weights
//! channel of its node (LINEAR or STEP as the stream plays), whose frames are the decoder's
//! frames exactly.

use std::path::{Path, PathBuf};
use std::process::Command;

use gltf_sac::bake::Document;
use gltf_sac::verify;
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&Path]) {
    let o = Command::new(env!("CARGO_BIN_EXE_gltf-sac"))
        .args(args)
        .output()
        .expect("CLI runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Convert `src` and decode the result; returns (converted, decoded) paths.
fn convert_and_decode(src: &Path, name: &str) -> (PathBuf, PathBuf) {
    let d = root().join("target/decode-layout-test");
    std::fs::create_dir_all(&d).unwrap();
    let (conv, dec) = (
        d.join(format!("{name}.glb")),
        d.join(format!("{name}-decoded.glb")),
    );
    run(&[src, &conv]);
    run(&[Path::new("decode"), &conv, &dec]);
    (conv, dec)
}

/// The parent of every node, by index.
fn parents(json: &Value) -> Vec<Option<usize>> {
    let nodes = json["nodes"].as_array().unwrap();
    let mut p = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        for c in n["children"].as_array().into_iter().flatten() {
            p[c.as_u64().unwrap() as usize] = Some(i);
        }
    }
    p
}

/// Position of `vertex` in morph target `t` of `mesh`/`prim` applied with weight 1.
fn morphed(doc: &Document, mesh: usize, prim: usize, t: usize) -> Vec<[f32; 3]> {
    let p = &doc.json["meshes"][mesh]["primitives"][prim];
    let base = doc
        .accessor(p["attributes"]["POSITION"].as_u64().unwrap() as usize)
        .unwrap();
    let delta = doc
        .accessor(p["targets"][t]["POSITION"].as_u64().unwrap() as usize)
        .unwrap();
    (0..base.count)
        .map(|i| {
            let (b, d) = (base.element(i), delta.element(i));
            [
                (b[0] + d[0]) as f32,
                (b[1] + d[1]) as f32,
                (b[2] + d[2]) as f32,
            ]
        })
        .collect()
}

/// Check the decoded file against the converted one: same nodes and parents, no extension,
/// one animation per clip name with a weights channel per stream node (the stream's
/// interpolation), and every
/// target equal (to f32 rounding of base + delta) to the decoder's frame.
fn check(conv: &Path, dec: &Path) -> Vec<String> {
    let c = Document::open(conv).unwrap();
    let d = Document::open(dec).unwrap();
    assert_eq!(parents(&c.json), parents(&d.json), "node hierarchy kept");
    for (a, b) in c.json["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .zip(d.json["nodes"].as_array().unwrap())
    {
        assert_eq!(a["name"], b["name"]);
        for k in ["translation", "rotation", "scale", "matrix"] {
            assert_eq!(a[k], b[k], "node {} {k}", a["name"]);
        }
    }
    assert!(d.json["extensions"]["EXT_spectral_animation"].is_null());
    let used = d.json["extensionsUsed"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert!(!used.iter().any(|e| e == "EXT_spectral_animation"));
    let file = verify::decode_file(conv).unwrap();
    let names: Vec<String> = d.json["animations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["name"].as_str().unwrap_or("").to_string())
        .collect();
    let mut offsets: std::collections::BTreeMap<usize, usize> = Default::default();
    for clip in &file.clips {
        let node = clip.node.unwrap();
        let mesh = d.json["nodes"][node]["mesh"].as_u64().unwrap() as usize;
        let a = names
            .iter()
            .position(|n| *n == clip.name)
            .expect("clip kept by name");
        let anim = &d.json["animations"][a];
        let ch = anim["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|ch| ch["target"]["node"] == node && ch["target"]["path"] == "weights")
            .expect("a weights channel on the stream's node");
        let sampler = &anim["samplers"][ch["sampler"].as_u64().unwrap() as usize];
        let expected = match clip.interpolation {
            sac_decoder::gltf::FrameInterpolation::Linear => "LINEAR",
            sac_decoder::gltf::FrameInterpolation::Step => "STEP",
        };
        assert_eq!(sampler["interpolation"], expected, "{}", clip.name);
        let times = d
            .accessor(sampler["input"].as_u64().unwrap() as usize)
            .unwrap();
        let played = clip.frames.len() - clip.first_frame;
        assert_eq!(
            times.count, played,
            "{}: one key per played frame",
            clip.name
        );
        assert!((times.values[1] - times.values[0] - 1.0 / clip.frame_rate as f64).abs() < 1e-5);
        // this clip's targets: the first range of this node not yet seen for the primitive
        let off = *offsets.entry(node * 1000 + clip.primitive).or_insert(0);
        for f in 0..played {
            let got = morphed(&d, mesh, clip.primitive, off + f);
            let want = &clip.frames[clip.first_frame + f];
            for (g, w) in got.iter().zip(want) {
                for k in 0..3 {
                    assert!(
                        (g[k] - w[k]).abs() <= 1e-5 * (1.0 + w[k].abs()),
                        "{}: frame {f}",
                        clip.name
                    );
                }
            }
        }
        offsets.insert(node * 1000 + clip.primitive, off + played);
        assert!(d.json["nodes"][node]["skin"].is_null());
    }
    names
}

#[test]
fn the_skinned_sample_decodes_under_its_nodes() {
    let (conv, dec) = convert_and_decode(&root().join("samples/skinned_tube.glb"), "tube");
    let names = check(&conv, &dec);
    assert_eq!(names, ["bend"]);
}

#[test]
fn the_morph_sample_decodes_under_its_nodes() {
    let (conv, dec) = convert_and_decode(&root().join("samples/morph_wave.glb"), "wave");
    check(&conv, &dec);
}

/// A point cache's stream plays STEP (each sample held until the next): its decoded weights
/// channel steps too, where a LINEAR one would blend neighbouring samples.
#[test]
fn a_step_stream_decodes_to_a_step_channel() {
    let d = root().join("target/decode-layout-test");
    std::fs::create_dir_all(&d).unwrap();
    let (conv, dec) = (d.join("twist.glb"), d.join("twist-decoded.glb"));
    let samples = root().join("samples");
    run(&[
        Path::new("--mesh"),
        &samples.join("twist.obj"),
        &samples.join("twist.pc2"),
        &conv,
    ]);
    run(&[Path::new("decode"), &conv, &dec]);
    let file = verify::decode_file(&conv).unwrap();
    assert_eq!(
        file.clips[0].interpolation,
        sac_decoder::gltf::FrameInterpolation::Step
    );
    let d = Document::open(&dec).unwrap();
    let samplers = d.json["animations"][0]["samplers"].as_array().unwrap();
    assert!(!samplers.is_empty());
    assert!(
        samplers.iter().all(|s| s["interpolation"] == "STEP"),
        "{samplers:?}"
    );
}

#[test]
#[ignore = "needs SAC_DATA"]
fn fox_keeps_its_three_clips_and_cesium_man_its_parents() {
    let (conv, dec) = convert_and_decode(&sac_testdata::require("khronos/fox/Fox.glb"), "fox");
    let mut names = check(&conv, &dec);
    names.sort();
    assert_eq!(names, ["Run", "Survey", "Walk"]);
    let src = sac_testdata::require("khronos/cesium-man/CesiumMan.glb");
    let (conv, dec) = convert_and_decode(&src, "cesium");
    check(&conv, &dec);
    // the mesh node's ancestors are the source's: Z_UP, then Armature
    let d = Document::open(&dec).unwrap();
    let p = parents(&d.json);
    let mesh_node = (0..p.len())
        .find(|&n| d.json["nodes"][n]["mesh"].is_u64())
        .unwrap();
    let mut chain = Vec::new();
    let mut n = p[mesh_node];
    while let Some(x) = n {
        chain.push(
            d.json["nodes"][x]["name"]
                .as_str()
                .unwrap_or("")
                .to_string(),
        );
        n = p[x];
    }
    assert!(chain.iter().any(|c| c == "Z_UP"), "{chain:?}");
    assert!(chain.iter().any(|c| c == "Armature"), "{chain:?}");
}

/// Every animated asset of the data set, decoded, plays in three.js like its source, clip by
/// clip, within 3.5 % of the diagonal (tools/decode_data_check.sh; needs Node and `npm ci`).
#[test]
#[ignore = "needs SAC_DATA"]
fn decoded_data_set_plays_like_its_source_in_three_js() {
    let data = sac_testdata::require("khronos");
    if !root().join("node_modules/three").exists() {
        panic!("node_modules/three missing: run npm ci");
    }
    let o = Command::new("bash")
        .arg(root().join("tools/decode_data_check.sh"))
        .arg(root().join("target/decode-data-test"))
        .env("SAC_DATA", data.parent().unwrap())
        .env("GLTF_SAC", env!("CARGO_BIN_EXE_gltf-sac"))
        .output()
        .expect("bash runs");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        out.contains("14 of 14 decoded files play like their source"),
        "{out}"
    );
}
