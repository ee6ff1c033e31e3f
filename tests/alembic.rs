//! Alembic input: the hand-written writer against the reader, the conversion through the CLI
//! (streams, vertex maps, node animation, topology changes), hostile bytes, the Alembic
//! library's own crash inputs, and the benchmark sequences against the point-cache path.

use gltf_sac::input::alembic::write::{self, WriteKind, WriteObject, OP_TRANSLATE};
use gltf_sac::input::alembic::{parse_alembic, read_alembic, Scene};
use gltf_sac::input::{self, InputErrorKind, Limits};
use gltf_sac::verify;
use std::path::{Path, PathBuf};
use std::process::Command;

fn samples() -> Vec<(&'static str, Vec<u8>)> {
    write::samples()
}

fn sample(name: &str) -> Vec<u8> {
    samples()
        .into_iter()
        .find(|s| s.0 == name)
        .expect("a generated sample")
        .1
}

fn scene(bytes: &[u8]) -> Scene {
    parse_alembic(Path::new("test.abc"), bytes, &Limits::default()).expect("parses")
}

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("alembic")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gltf-sac"))
        .args(args)
        .output()
        .expect("runs")
}

fn glb_json(path: &Path) -> serde_json::Value {
    let b = std::fs::read(path).unwrap();
    let n = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
    serde_json::from_slice(&b[20..20 + n]).unwrap()
}

#[test]
fn committed_samples_are_what_the_writer_makes() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/alembic");
    for (name, bytes) in samples() {
        let committed = std::fs::read(dir.join(name)).expect("committed sample");
        assert!(
            committed == bytes,
            "samples/alembic/{name} differs from the writer's output: cargo run -p sac-bench --bin make_abc_samples"
        );
    }
}

#[test]
fn writer_and_reader_agree_on_hierarchy_and_frames() {
    let s = scene(&sample("hierarchy.abc"));
    let paths: Vec<&str> = s.nodes.iter().map(|n| n.path.as_str()).collect();
    assert_eq!(
        paths,
        [
            "/rig",
            "/rig/arm",
            "/rig/arm/armShape",
            "/rig/base",
            "/rig/base/baseShape"
        ]
    );
    assert_eq!(s.nodes[2].parent, Some(1));
    assert_eq!(s.nodes[1].parent, Some(0));
    // the rig: translate (1.5 t, 0, 0), rotate 90 t degrees about y, t = i / 16
    let rig = &s.nodes[0];
    assert_eq!(rig.xform.len(), write::SAMPLE_FRAMES);
    let m = rig.xform[8];
    assert!((m[12] - 0.75).abs() < 1e-12 && m[13] == 0.0);
    let a = 45f64.to_radians();
    assert!((m[0] - a.cos()).abs() < 1e-12 && (m[8] - a.sin()).abs() < 1e-12);
    assert!((rig.xform_times[3] - 3.0 / write::SAMPLE_FPS).abs() < 1e-12);
    // the arm: translate (0, 0.5, 0), scale 0.5
    let arm = &s.nodes[1].xform;
    assert_eq!(arm.len(), 1);
    assert_eq!((arm[0][0], arm[0][13]), (0.5, 0.5));
    let mesh = s.nodes[2].mesh.as_ref().unwrap();
    assert!(mesh.deforms());
    assert_eq!(mesh.frames.len(), write::SAMPLE_FRAMES);
    assert_eq!((mesh.points.len(), mesh.triangles.len()), (108, 192));
    let base = s.nodes[4].mesh.as_ref().unwrap();
    assert!(!base.deforms() && base.frames.len() == 1);
}

#[test]
fn polygons_are_fanned_counter_clockwise() {
    // a quad clockwise seen from +z (Alembic's front) and a pentagon
    let quad = [
        [0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
    ];
    let mut pts: Vec<[f32; 3]> = quad.to_vec();
    pts.extend([
        [3.0, 0.0, 0.0],
        [3.0, 1.0, 0.0],
        [4.0, 2.0, 0.0],
        [5.0, 1.0, 0.0],
        [5.0, 0.0, 0.0],
    ]);
    let obj = WriteObject {
        name: "m".into(),
        kind: WriteKind::PolyMesh {
            points: vec![pts],
            counts: vec![vec![4, 5, 2]],
            indices: vec![vec![0, 1, 2, 3, 4, 5, 6, 7, 8, 0, 1]],
            uv: None,
        },
        children: vec![],
    };
    let s = scene(&write::write_archive(&[obj], 24.0, 0.0));
    let m = s.nodes[0].mesh.as_ref().unwrap();
    assert_eq!(
        m.triangles,
        vec![[0, 2, 1], [0, 3, 2], [4, 6, 5], [4, 7, 6], [4, 8, 7]]
    );
    assert_eq!(m.skipped_faces, 1);
    let p = &m.frames[0];
    for t in &m.triangles {
        let [a, b, c] = t.map(|i| p[i as usize]);
        let z = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        assert!(z > 0.0, "{t:?} faces away from +z");
    }
}

#[test]
fn face_varying_uvs_split_vertices_and_weld_back() {
    let s = scene(&sample("uvs.abc"));
    let m = s.nodes[1].mesh.as_ref().unwrap();
    // 108 points, the seam column (9 points) doubled
    assert_eq!(m.points.len(), 117);
    let w = m.weld();
    assert_eq!(w.codec_count(), 108);
    let uv = m.uvs.as_ref().unwrap();
    // a seam point: glTF vertices with u 0 and u 1, one codec vertex
    let seam: Vec<usize> = (0..117).filter(|&v| m.points[v] == 0).collect();
    assert_eq!(seam.len(), 2);
    assert_eq!(w.map[seam[0]], w.map[seam[1]]);
    let mut us: Vec<f32> = seam.iter().map(|&v| uv[v][0]).collect();
    us.sort_by(f32::total_cmp);
    assert_eq!(us, [0.0, 1.0]);
    // V is flipped to glTF's origin: ring 0 has v = 0 in Alembic, 1 in glTF
    assert_eq!(uv[seam[0]][1], 1.0);
}

#[test]
fn samples_convert_and_verify_through_the_cli() {
    let dir = out_dir("cli");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/alembic");
    for name in ["deform", "hierarchy", "uvs", "quads", "topology"] {
        let abc = src.join(format!("{name}.abc"));
        let glb = dir.join(format!("{name}.glb"));
        let (a, g) = (abc.to_str().unwrap(), glb.to_str().unwrap());
        let o = cli(&[a, g]);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let o = cli(&[
            "verify",
            a,
            g,
            "--max-kg",
            "2",
            "--max-sted",
            "0.05",
            "--json",
        ]);
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let r: serde_json::Value =
            serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().next().unwrap())
                .unwrap();
        assert_eq!(r["frames"], 16, "{name}");
        assert!(r["max_error"].as_f64().unwrap() < 0.03, "{name}: {r}");
    }
    // the UV sample's stream is welded through a vertex map
    let j = glb_json(&dir.join("uvs.glb"));
    let s = &j["extensions"]["EXT_spectral_animation"]["streams"][0];
    assert_eq!(s["vertexCount"], 108);
    assert!(s["vertexMap"].is_u64());
    assert_eq!(s["extras"]["source"]["alembic"], "/uv/uvShape");
    assert!(j["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"].is_u64());
    // the hierarchy: the rig's transform is node animation, the arm's a static TRS
    let j = glb_json(&dir.join("hierarchy.glb"));
    let ch = j["animations"][0]["channels"].as_array().unwrap();
    let paths: Vec<&str> = ch
        .iter()
        .map(|c| c["target"]["path"].as_str().unwrap())
        .collect();
    assert_eq!(paths, ["translation", "rotation"]);
    assert!(ch.iter().all(|c| c["target"]["node"] == 0));
    assert_eq!(
        j["nodes"][1]["translation"],
        serde_json::json!([0.0, 0.5, 0.0])
    );
    assert_eq!(j["nodes"][1]["scale"], serde_json::json!([0.5, 0.5, 0.5]));
    assert_eq!(j["nodes"][4]["mesh"], 1);
    assert_eq!(
        j["extensions"]["EXT_spectral_animation"]["streams"][0]["node"],
        2
    );
}

#[test]
fn topology_changes_are_named_or_refused_with_strict() {
    let dir = out_dir("topology");
    let abc = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/alembic/topology.abc");
    let a = abc.to_str().unwrap();
    let g = dir.join("t.glb");
    let o = cli(&[a, g.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("notice") && err.contains("/fluid/fluidShape changes topology at sample 8"),
        "{err}"
    );
    let o = cli(&[a, dir.join("s.glb").to_str().unwrap(), "--strict"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("/fluid/fluidShape") && err.contains("--strict"),
        "{err}"
    );
    assert!(!dir.join("s.glb").exists());
}

#[test]
fn rate_control_presets_work_on_alembic() {
    let dir = out_dir("rate");
    let abc = Path::new(env!("CARGO_MANIFEST_DIR")).join("samples/alembic/uvs.abc");
    let (a, g) = (abc.to_str().unwrap(), dir.join("q.glb"));
    let o = cli(&[a, g.to_str().unwrap(), "-q", "low"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("rate control"), "{err}");
    let j = glb_json(&g);
    assert!(
        j["extensions"]["EXT_spectral_animation"]["streams"][0]["extras"]["rateControl"]
            .is_object()
    );
    let o = cli(&["verify", a, g.to_str().unwrap(), "--max-sted", "0.06"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn hostile_bytes_are_errors_not_panics() {
    for (name, bytes) in samples() {
        // every truncation on a coarse grid, then single-byte corruptions
        for cut in (0..bytes.len()).step_by(37) {
            let _ = parse_alembic(Path::new(name), &bytes[..cut], &Limits::default());
        }
        let mut x: u64 = 0x9e3779b97f4a7c15;
        for _ in 0..400 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let mut b = bytes.clone();
            let at = (x as usize) % b.len();
            b[at] ^= (x >> 32) as u8 | 1;
            let _ = parse_alembic(Path::new(name), &b, &Limits::default());
        }
    }
    // a budget below the sample's coordinates is a limit error naming the object
    let small = Limits {
        max_coordinates: 1000,
        ..Limits::default()
    };
    let e = parse_alembic(Path::new("d.abc"), &sample("deform.abc"), &small).unwrap_err();
    assert_eq!(e.kind(), InputErrorKind::Limit);
    assert!(e.to_string().contains("/tube/tubeShape"), "{e}");
    // a data chunk whose size points past the end
    let mut b = sample("deform.abc");
    let root = u64::from_le_bytes(b[8..16].try_into().unwrap()) as usize;
    let meta = u64::from_le_bytes(b[root + 8 + 24..root + 8 + 32].try_into().unwrap());
    let at = (meta & !(1 << 63)) as usize;
    b[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes());
    let e = parse_alembic(Path::new("d.abc"), &b, &Limits::default()).unwrap_err();
    assert!(e.to_string().contains("beyond the file"), "{e}");
}

#[test]
fn an_xform_that_does_not_inherit_becomes_a_root() {
    let child = WriteObject {
        name: "free".into(),
        kind: WriteKind::Xform {
            ops: vec![OP_TRANSLATE],
            vals: vec![vec![1.0, 2.0, 3.0]],
            inherits: false,
        },
        children: vec![],
    };
    let root = WriteObject {
        name: "top".into(),
        kind: WriteKind::Xform {
            ops: vec![OP_TRANSLATE],
            vals: vec![vec![5.0, 0.0, 0.0]],
            inherits: true,
        },
        children: vec![child],
    };
    let s = scene(&write::write_archive(&[root], 24.0, 0.0));
    assert!(!s.nodes[1].inherits && s.nodes[1].parent == Some(0));
}

/// The Alembic library's regression inputs (crashes and hangs of the Alembic library itself):
/// each is a clear error or a scene, never a panic or a hang.
#[test]
#[ignore = "needs SAC_DATA"]
fn crash_inputs_of_the_alembic_library_are_clear_errors() {
    let dir = sac_testdata::require("alembic/fuzz");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "abc"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 44);
    for f in &files {
        let t = std::time::Instant::now();
        match read_alembic(f) {
            Ok(s) => eprintln!("{}: {} objects", f.display(), s.nodes.len()),
            Err(e) => {
                let m = e.to_string();
                assert!(m.starts_with(&f.display().to_string()), "{m}");
                eprintln!("{m}");
            }
        }
        assert!(
            t.elapsed().as_secs() < 5,
            "{} took {:?}",
            f.display(),
            t.elapsed()
        );
    }
    // the HDF5 archives of the data set are named as such
    let e = read_alembic(&sac_testdata::require("alembic/cube.abc")).unwrap_err();
    assert!(e.to_string().contains("HDF5"), "{e}");
    let s = read_alembic(&sac_testdata::require("alembic/cube-ea89a5a.abc")).unwrap();
    let m = s.nodes[1].mesh.as_ref().unwrap();
    assert_eq!((m.points.len(), m.triangles.len()), (8, 12));
}

/// Bytes of the `EXT_spectral_animation` streams of a converted file.
fn stream_bytes(json: &serde_json::Value) -> u64 {
    let streams = json["extensions"]["EXT_spectral_animation"]["streams"]
        .as_array()
        .expect("the file has streams");
    streams
        .iter()
        .map(|s| {
            let view = s["bufferView"].as_u64().expect("a stream names its view") as usize;
            json["bufferViews"][view]["byteLength"]
                .as_u64()
                .expect("the view has a length")
        })
        .sum()
}

/// The benchmark sequences written to Alembic convert to the same frames as the point-cache
/// path (to 1e-6 of the diagonal) with streams of the same size.
#[test]
#[ignore = "needs SAC_DATA"]
fn benchmark_sequences_match_the_point_cache_path() {
    let dir = out_dir("sequences");
    for name in ["chicken-crossing", "cow", "dance", "horse-collapse"] {
        let d = sac_testdata::require(format!("sequences/{name}"));
        let obj = d.join(format!("{name}.ref.obj"));
        let pc2 = d.join(format!("{name}.pc2"));
        let seq = input::load(Some(&obj), pc2.to_str().unwrap()).unwrap();
        let abc = dir.join(format!("{name}.abc"));
        std::fs::write(&abc, write::sequence_archive(&seq, 30.0)).unwrap();
        let (a, b) = (
            dir.join(format!("{name}-pc2.glb")),
            dir.join(format!("{name}-abc.glb")),
        );
        let o = cli(&[
            "--mesh",
            obj.to_str().unwrap(),
            pc2.to_str().unwrap(),
            a.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = cli(&[abc.to_str().unwrap(), b.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (fa, fb) = (
            verify::decode_file(&a).unwrap(),
            verify::decode_file(&b).unwrap(),
        );
        let (ca, cb) = (&fa.clips[0], &fb.clips[0]);
        assert_eq!(ca.frames.len(), cb.frames.len());
        let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
        for p in &seq.frames[0] {
            for c in 0..3 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
        let diag = (0..3).map(|c| (hi[c] - lo[c]).powi(2)).sum::<f32>().sqrt() as f64;
        let mut worst = 0f64;
        for (x, y) in ca.frames.iter().zip(&cb.frames) {
            for (p, q) in x.iter().zip(y) {
                let d = (0..3)
                    .map(|c| (p[c] - q[c]) as f64)
                    .map(|d| d * d)
                    .sum::<f64>();
                worst = worst.max(d.sqrt() / diag);
            }
        }
        // the streams, not the files: the static data around them is meshopt-coded, whose
        // size depends on the index order each container gives the triangles
        let (sa, sb) = (stream_bytes(&fa.json), stream_bytes(&fb.json));
        let ratio = sb as f64 / sa as f64;
        eprintln!(
            "{name}: PC2 path {} bytes (stream {sa}), Alembic path {} bytes (stream {sb}, {:+.3} %), frames differ by at most {worst:.2e} of the diagonal",
            fa.file_bytes,
            fb.file_bytes,
            (ratio - 1.0) * 100.0
        );
        assert!(worst <= 1e-6, "{name}: {worst}");
        assert_eq!(sa, sb, "{name}: stream bytes");
        // verify compares the Alembic file's stream with the cache
        let o = cli(&[
            "verify",
            abc.to_str().unwrap(),
            b.to_str().unwrap(),
            "--max-kg",
            "5",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
}
