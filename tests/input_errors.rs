//! Bad inputs give clear errors naming the file and the position; writers round-trip.

use gltf_sac::input::{
    self, load, load_with, write_mdd, write_obj, write_pc2, InputErrorKind, Limits, Sequence,
};
use std::path::{Path, PathBuf};

/// A fresh, empty temp folder unique to this test process and `name`.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gltf-sac-input-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, file: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(file);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Error text of a load that must fail; checks that it names `file` and every `needle`.
fn load_err(mesh: Option<&Path>, input: &Path, file: &str, needles: &[&str]) -> String {
    let e = match load(mesh, input.to_str().unwrap()) {
        Ok(_) => panic!("loading {} should fail", input.display()),
        Err(e) => e.to_string(),
    };
    println!("{e}");
    assert!(e.contains(file), "error does not name {file}: {e}");
    for n in needles {
        assert!(e.contains(n), "error lacks {n:?}: {e}");
    }
    e
}

const QUAD_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n";

fn quad_sequence(frames: usize) -> Sequence {
    Sequence {
        name: "quad".into(),
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        frames: (0..frames)
            .map(|f| {
                let z = f as f32 * 0.125 - 1.0 / 3.0;
                vec![
                    [0.0, 0.0, z],
                    [1.0, 0.0, -z],
                    [1.0, 1.0, z * 0.1],
                    [0.0, 1.0, 1e-7 * f as f32],
                ]
            })
            .collect(),
        fps: Some(24.0),
    }
}

fn pc2_header(points: i32, samples: i32) -> Vec<u8> {
    let mut b = b"POINTCACHE2\0".to_vec();
    b.extend_from_slice(&1i32.to_le_bytes());
    b.extend_from_slice(&points.to_le_bytes());
    b.extend_from_slice(&0f32.to_le_bytes());
    b.extend_from_slice(&1f32.to_le_bytes());
    b.extend_from_slice(&samples.to_le_bytes());
    b
}

fn pc2_file(points: usize, samples: usize, value: impl Fn(usize) -> f32) -> Vec<u8> {
    let mut b = pc2_header(points as i32, samples as i32);
    for i in 0..points * samples * 3 {
        b.extend_from_slice(&value(i).to_le_bytes());
    }
    b
}

// ---- OBJ ----

#[test]
fn obj_non_triangle_face() {
    let d = temp_dir("quadface");
    let obj = write(
        &d,
        "quadface.obj",
        "# a quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n",
    );
    let cache = write(&d, "c.pc2", pc2_file(4, 1, |_| 0.0));
    load_err(
        Some(&obj),
        &cache,
        "quadface.obj",
        &["line 6", "4 vertices", "triangle"],
    );
    let obj = write(&d, "line.obj", "v 0 0 0\nv 1 0 0\nf 1 2\n");
    load_err(Some(&obj), &cache, "line.obj", &["line 3", "2 vertices"]);
}

#[test]
fn obj_zero_index() {
    let d = temp_dir("zeroidx");
    let obj = write(&d, "zero.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 0 1 2\n");
    load_err(None, &obj, "zero.obj", &["line 4", "index 0"]);
}

#[test]
fn obj_index_out_of_range() {
    let d = temp_dir("oor");
    let obj = write(
        &d,
        "big.obj",
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 1/1/1 2/1/1 7/1/1\n",
    );
    load_err(
        None,
        &obj,
        "big.obj",
        &["line 5", "index 7", "out of range", "3 vertices"],
    );
    let obj = write(&d, "neg.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 1 1 0\n");
    load_err(
        None,
        &obj,
        "neg.obj",
        &["line 3", "index -3", "out of range"],
    );
    // Negative relative indices that are in range work.
    let obj = write(
        &d,
        "negok.obj",
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\nvn 0 0 1\nf 1//1 3//1 2//1\n",
    );
    let s = load(None, obj.to_str().unwrap()).unwrap();
    assert_eq!(s.triangles, vec![[0, 1, 2], [0, 2, 1]]);
}

#[test]
fn obj_non_finite_and_bad_numbers() {
    let d = temp_dir("objnan");
    let obj = write(&d, "nan.obj", "v 0 0 0\nv 1 nan 0\nv 1 1 0\nf 1 2 3\n");
    load_err(None, &obj, "nan.obj", &["line 2", "non-finite"]);
    let obj = write(&d, "inf.obj", "v 0 0 0\nv 1 0 0\nv 1 1 -inf\nf 1 2 3\n");
    load_err(None, &obj, "inf.obj", &["line 3", "non-finite"]);
    let obj = write(&d, "bad.obj", "v 0 0 0\nv 1 0x1 0\nv 1 1 0\nf 1 2 3\n");
    load_err(None, &obj, "bad.obj", &["line 2", "0x1"]);
    let obj = write(&d, "short.obj", "v 0 0 0\nv 1 0\nv 1 1 0\nf 1 2 3\n");
    load_err(None, &obj, "short.obj", &["line 2", "2 coordinates"]);
    let obj = write(&d, "badf.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 x 3\n");
    load_err(None, &obj, "badf.obj", &["line 4", "\"x\""]);
}

#[test]
fn obj_without_faces() {
    let d = temp_dir("nofaces");
    let obj = write(&d, "points.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\n");
    let cache = write(&d, "c.pc2", pc2_file(3, 2, |i| i as f32));
    load_err(Some(&obj), &cache, "points.obj", &["no triangles"]);
}

#[test]
fn unreadable_files() {
    let d = temp_dir("missing");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    load_err(
        Some(&obj),
        &d.join("nothere.pc2"),
        "nothere.pc2",
        &["cannot read"],
    );
    load_err(
        Some(&obj),
        &d.join("nothere.mdd"),
        "nothere.mdd",
        &["cannot read"],
    );
    let cache = write(&d, "c.pc2", pc2_file(4, 1, |_| 0.0));
    load_err(
        Some(&d.join("nomesh.obj")),
        &cache,
        "nomesh.obj",
        &["cannot read"],
    );
    // A folder is not a readable file either.
    let dir_as_file = d.join("folder.pc2");
    std::fs::create_dir_all(&dir_as_file).unwrap();
    load_err(Some(&obj), &dir_as_file, "folder.pc2", &["cannot read"]);
}

#[test]
fn cache_needs_mesh_and_known_kind() {
    let d = temp_dir("kind");
    let cache = write(&d, "c.pc2", pc2_file(4, 1, |_| 0.0));
    load_err(None, &cache, "c.pc2", &["reference mesh"]);
    let other = write(&d, "c.abc", "x");
    load_err(None, &other, "c.abc", &["unknown input"]);
}

// ---- PC2 ----

#[test]
fn pc2_bad_magic_and_version() {
    let d = temp_dir("pc2magic");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let mut b = pc2_file(4, 1, |_| 0.0);
    b[0] = b'X';
    let cache = write(&d, "magic.pc2", &b);
    load_err(Some(&obj), &cache, "magic.pc2", &["signature", "byte 0"]);
    let mut b = pc2_file(4, 1, |_| 0.0);
    b[12..16].copy_from_slice(&2i32.to_le_bytes());
    let cache = write(&d, "version.pc2", &b);
    load_err(
        Some(&obj),
        &cache,
        "version.pc2",
        &["version 2", "expected 1"],
    );
    let cache = write(&d, "tiny.pc2", b"POINTCACHE2\0\x01\0");
    load_err(
        Some(&obj),
        &cache,
        "tiny.pc2",
        &["truncated", "32 bytes", "has 14"],
    );
}

#[test]
fn pc2_zero_frames_and_bad_counts() {
    let d = temp_dir("pc2zero");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let cache = write(&d, "zero.pc2", pc2_header(4, 0));
    load_err(Some(&obj), &cache, "zero.pc2", &["zero frames"]);
    let cache = write(&d, "negative.pc2", pc2_header(4, -3));
    load_err(
        Some(&obj),
        &cache,
        "negative.pc2",
        &["negative frame count -3"],
    );
    let cache = write(&d, "nopoints.pc2", pc2_header(0, 5));
    load_err(Some(&obj), &cache, "nopoints.pc2", &["0 points"]);
    // Huge declared counts must be rejected by the size check, not by an allocation.
    let cache = write(&d, "huge.pc2", pc2_header(i32::MAX, i32::MAX));
    load_err(
        Some(&obj),
        &cache,
        "huge.pc2",
        &["truncated", "found 32", "frame 0"],
    );
}

#[test]
fn pc2_truncated() {
    let d = temp_dir("pc2trunc");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let mut b = pc2_file(4, 3, |i| i as f32);
    b.truncate(32 + 4 * 12 * 2 + 20); // frames 0 and 1 complete, frame 2 partial
    let cache = write(&d, "cut.pc2", &b);
    load_err(
        Some(&obj),
        &cache,
        "cut.pc2",
        &["truncated", "expected 176 bytes", "found 148", "frame 2"],
    );
    let mut b = pc2_file(4, 3, |i| i as f32);
    b.extend_from_slice(&[0; 7]);
    let cache = write(&d, "long.pc2", &b);
    load_err(
        Some(&obj),
        &cache,
        "long.pc2",
        &["7 bytes after", "expected 176", "found 183"],
    );
}

#[test]
fn pc2_non_finite() {
    let d = temp_dir("pc2nan");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    // frame 1, vertex 2, coordinate y → flat index (1·4 + 2)·3 + 1 = 19
    let cache = write(
        &d,
        "nan.pc2",
        pc2_file(4, 3, |i| if i == 19 { f32::NAN } else { 0.5 }),
    );
    load_err(
        Some(&obj),
        &cache,
        "nan.pc2",
        &["non-finite", "frame 1", "vertex 2"],
    );
    let cache = write(
        &d,
        "inf.pc2",
        pc2_file(4, 3, |i| if i == 35 { f32::INFINITY } else { 0.5 }),
    );
    load_err(
        Some(&obj),
        &cache,
        "inf.pc2",
        &["non-finite", "frame 2", "vertex 3"],
    );
}

#[test]
fn pc2_vertex_count_mismatch() {
    let d = temp_dir("pc2count");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let cache = write(&d, "five.pc2", pc2_file(5, 2, |_| 0.0));
    load_err(
        Some(&obj),
        &cache,
        "five.pc2",
        &["quad.obj", "4 vertices", "5 points", "mismatch"],
    );
}

#[test]
fn pc2_round_trip() {
    let d = temp_dir("pc2rt");
    let obj = d.join("quad.obj");
    let seq = quad_sequence(5);
    write_obj(&obj, &seq.frames[0], &seq.triangles).unwrap();
    let cache = d.join("quad.pc2");
    write_pc2(&cache, &seq).unwrap();
    let back = load(Some(&obj), cache.to_str().unwrap()).unwrap();
    assert_eq!(back.frames, seq.frames);
    assert_eq!(back.triangles, seq.triangles);
    assert_eq!(back.name, "quad");
    assert_eq!(back.fps, None);
    assert_eq!(std::fs::metadata(&cache).unwrap().len(), 32 + 5 * 4 * 12);
}

// ---- MDD ----

fn mdd_file(frames: i32, points: i32, data_floats: usize, value: impl Fn(usize) -> f32) -> Vec<u8> {
    let mut b = frames.to_be_bytes().to_vec();
    b.extend_from_slice(&points.to_be_bytes());
    for f in 0..frames.max(0) {
        b.extend_from_slice(&(f as f32 / 24.0).to_be_bytes());
    }
    for i in 0..data_floats {
        b.extend_from_slice(&value(i).to_be_bytes());
    }
    b
}

#[test]
fn mdd_zero_frames_and_bad_counts() {
    let d = temp_dir("mddzero");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let cache = write(&d, "zero.mdd", mdd_file(0, 4, 0, |_| 0.0));
    load_err(Some(&obj), &cache, "zero.mdd", &["zero frames"]);
    let cache = write(&d, "neg.mdd", mdd_file(-1, 4, 0, |_| 0.0));
    load_err(Some(&obj), &cache, "neg.mdd", &["negative frame count -1"]);
    let cache = write(&d, "header.mdd", [0u8, 0, 0]);
    load_err(
        Some(&obj),
        &cache,
        "header.mdd",
        &["truncated", "8 bytes", "has 3"],
    );
    // Little-endian counts read as big-endian: huge, rejected by the size check.
    let mut b = 3i32.to_le_bytes().to_vec();
    b.extend_from_slice(&4i32.to_le_bytes());
    let cache = write(&d, "le.mdd", &b);
    load_err(Some(&obj), &cache, "le.mdd", &["truncated", "found 8"]);
}

#[test]
fn mdd_truncated() {
    let d = temp_dir("mddtrunc");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    // 3 frames: 8 + 12 + 3·48 = 164 bytes expected; give frames 0 complete + part of 1.
    let cache = write(&d, "cut.mdd", mdd_file(3, 4, 12 + 5, |i| i as f32));
    load_err(
        Some(&obj),
        &cache,
        "cut.mdd",
        &["truncated", "expected 164 bytes", "found 88", "frame 1"],
    );
    let mut b = mdd_file(3, 4, 0, |_| 0.0);
    b.truncate(14);
    let cache = write(&d, "times.mdd", &b);
    load_err(
        Some(&obj),
        &cache,
        "times.mdd",
        &["truncated", "frame-time table"],
    );
    let cache = write(&d, "long.mdd", mdd_file(3, 4, 36 + 1, |_| 0.0));
    load_err(
        Some(&obj),
        &cache,
        "long.mdd",
        &["4 bytes after", "expected 164", "found 168"],
    );
}

#[test]
fn mdd_non_finite_and_mismatch() {
    let d = temp_dir("mddnan");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let cache = write(
        &d,
        "nan.mdd",
        mdd_file(2, 4, 24, |i| if i == 13 { f32::NAN } else { 1.0 }),
    );
    load_err(
        Some(&obj),
        &cache,
        "nan.mdd",
        &["non-finite", "frame 1", "vertex 0"],
    );
    let cache = write(&d, "three.mdd", mdd_file(2, 3, 18, |_| 1.0));
    load_err(
        Some(&obj),
        &cache,
        "three.mdd",
        &["quad.obj", "4 vertices", "3 points", "mismatch"],
    );
}

#[test]
fn mdd_round_trip_and_rest_frame() {
    let d = temp_dir("mddrt");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let seq = quad_sequence(6);
    let cache = d.join("quad.mdd");
    write_mdd(&cache, &seq).unwrap();
    let back = load(Some(&obj), cache.to_str().unwrap()).unwrap();
    assert_eq!(back.frames, seq.frames);
    assert_eq!(back.fps, Some(24.0));
    // Blender's layout: one extra leading rest frame beyond the declared count.
    let mut b = mdd_file(2, 4, 0, |_| 0.0);
    for i in 0..36 {
        b.extend_from_slice(&(if i < 12 { -1.0f32 } else { i as f32 }).to_be_bytes());
    }
    let cache = write(&d, "rest.mdd", &b);
    let back = load(Some(&obj), cache.to_str().unwrap()).unwrap();
    assert_eq!(back.frames.len(), 2);
    assert_eq!(back.frames[0][0], [12.0, 13.0, 14.0]);
}

// ---- OBJ sequences ----

fn write_obj_frames(dir: &Path, seq: &Sequence, first: usize) {
    for (k, f) in seq.frames.iter().enumerate() {
        write_obj(
            &dir.join(format!("mesh_{:04}.obj", first + k)),
            f,
            &seq.triangles,
        )
        .unwrap();
    }
}

#[test]
fn obj_sequence_round_trip() {
    let d = temp_dir("objseq");
    let frames = d.join("frames");
    std::fs::create_dir_all(&frames).unwrap();
    let seq = quad_sequence(4);
    write_obj_frames(&frames, &seq, 7);
    // An unrelated file does not count; a file after a gap is an error naming the gap.
    write(&frames, "notes.txt", "x");
    write(&frames, "mesh_0012.obj", QUAD_OBJ);
    let pattern = format!("{}/mesh_%04d.obj", frames.display());
    let e = load(None, &pattern).unwrap_err();
    assert_eq!(e.kind(), InputErrorKind::Sequence);
    assert!(
        e.to_string().contains("mesh_0011.obj") && e.to_string().contains("missing frame 11"),
        "{e}"
    );
    std::fs::remove_file(frames.join("mesh_0012.obj")).unwrap();
    let back = load(None, &pattern).unwrap();
    assert_eq!(back.frames, seq.frames);
    assert_eq!(back.triangles, seq.triangles);
    assert_eq!(back.name, "mesh");
    // With a reference mesh: connectivity from the mesh.
    let obj = write(&d, "ref.obj", QUAD_OBJ);
    let back = load(Some(&obj), &pattern).unwrap();
    assert_eq!(back.frames.len(), 4);
    assert_eq!(back.name, "ref");
    // Non-padded pattern.
    let plain = d.join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    for (k, f) in seq.frames.iter().enumerate() {
        write_obj(&plain.join(format!("f{}.obj", k + 1)), f, &seq.triangles).unwrap();
    }
    let back = load(None, &format!("{}/f%d.obj", plain.display())).unwrap();
    assert_eq!(back.frames, seq.frames);
}

#[test]
fn obj_sequence_errors() {
    let d = temp_dir("objseqbad");
    let seq = quad_sequence(3);
    write_obj_frames(&d, &seq, 1);
    let pattern = format!("{}/mesh_%04d.obj", d.display());
    // Different faces in a later frame.
    write(
        &d,
        "mesh_0002.obj",
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 4 3\n",
    );
    let e = load(None, &pattern).unwrap_err().to_string();
    assert!(
        e.contains("mesh_0002.obj") && e.contains("face 2") && e.contains("mesh_0001.obj"),
        "{e}"
    );
    // Different vertex count.
    write(&d, "mesh_0002.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n");
    let e = load(None, &pattern).unwrap_err().to_string();
    assert!(
        e.contains("mesh_0002.obj") && e.contains("3 vertices") && e.contains("has 4"),
        "{e}"
    );
    // A bad line inside a frame names that frame's file and line.
    write(
        &d,
        "mesh_0003.obj",
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 inf\nf 1 2 3\nf 1 3 4\n",
    );
    write_obj_frames(&d, &quad_sequence(2), 1);
    let e = load(None, &pattern).unwrap_err().to_string();
    assert!(
        e.contains("mesh_0003.obj") && e.contains("line 4") && e.contains("non-finite"),
        "{e}"
    );
    // Mesh vertex count differs from the frames.
    let obj = write(&d, "tri.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n");
    let e = load(Some(&obj), &pattern).unwrap_err().to_string();
    assert!(
        e.contains("tri.obj")
            && e.contains("3 vertices")
            && e.contains("mesh_0001.obj")
            && e.contains("has 4"),
        "{e}"
    );
    // Nothing matches → zero frames.
    let e = load(None, &format!("{}/other_%04d.obj", d.display()))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("other_%04d.obj") && e.contains("zero frames"),
        "{e}"
    );
    // Bad patterns.
    let e = load(None, &format!("{}/m_%04d_%d.obj", d.display()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than one"), "{e}");
    let e = load(None, &format!("{}/m_%s.obj", d.display()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("%d"), "{e}");
    assert!(
        input::objseq::FramePattern::parse("a%%b_%03d.obj")
            .unwrap()
            .file_name(5)
            == "a%b_005.obj"
    );
}

#[test]
fn single_obj_is_one_frame() {
    let d = temp_dir("single");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let s = load(None, obj.to_str().unwrap()).unwrap();
    assert_eq!(
        (s.frames.len(), s.frames[0].len(), s.triangles.len()),
        (1, 4, 2)
    );
}

// ---- the project's generated samples ----

fn components(n: usize, tris: &[[u32; 3]]) -> usize {
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for t in tris {
        for k in 0..2 {
            let (a, b) = (
                find(&mut parent, t[k] as usize),
                find(&mut parent, t[k + 1] as usize),
            );
            parent[a] = b;
        }
    }
    (0..n).filter(|&v| find(&mut parent, v) == v).count()
}

fn check_sample(seq: &Sequence, frames: usize, closed: bool) {
    assert_eq!(seq.frames.len(), frames);
    let n = seq.frames[0].len();
    let mut edges = std::collections::HashMap::new();
    for t in &seq.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    if closed {
        assert!(edges.values().all(|&c| c == 2), "not closed and manifold");
    }
    let size = gltf_sac::metrics::bbox_diagonal(&seq.frames[0]);
    for (f, fr) in seq.frames.iter().enumerate() {
        for t in &seq.triangles {
            let p = |i: u32| fr[i as usize].map(|c| c as f64);
            let (a, b, c) = (p(t[0]), p(t[1]), p(t[2]));
            let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let cr = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let area2 = (cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]).sqrt();
            assert!(
                area2 > 1e-6 * size * size,
                "degenerate triangle {t:?} in frame {f}"
            );
        }
        // Smooth and looping: no vertex moves more than 15 % of the size per frame.
        let next = &seq.frames[(f + 1) % frames];
        for v in 0..n {
            let d = (0..3)
                .map(|k| (fr[v][k] - next[v][k]).powi(2) as f64)
                .sum::<f64>()
                .sqrt();
            assert!(d < 0.15 * size, "vertex {v} jumps {d} after frame {f}");
        }
    }
}

#[test]
fn samples_load_and_are_well_formed() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("samples");
    let twist = load(
        Some(&dir.join("twist.obj")),
        dir.join("twist.pc2").to_str().unwrap(),
    )
    .unwrap();
    assert_eq!(twist.name, "twist");
    check_sample(&twist, 48, true);
    assert_eq!(components(twist.frames[0].len(), &twist.triangles), 2);
    let wave = load(
        Some(&dir.join("wave.obj")),
        dir.join("wave.mdd").to_str().unwrap(),
    )
    .unwrap();
    assert_eq!(wave.fps, Some(24.0));
    check_sample(&wave, 48, false);
    assert_eq!(components(wave.frames[0].len(), &wave.triangles), 1);
    for f in ["twist.obj", "twist.pc2", "wave.obj", "wave.mdd"] {
        assert!(
            std::fs::metadata(dir.join(f)).unwrap().len() < 300_000,
            "{f} too large"
        );
    }
}

#[test]
fn sequence_validate() {
    let mut s = quad_sequence(3);
    assert!(s.validate().is_ok());
    assert_eq!((s.vertex_count(), s.frame_count()), (4, 3));
    s.triangles.push([0, 1, 4]);
    let e = s.validate().unwrap_err().to_string();
    assert!(
        e.contains("quad") && e.contains("triangle 2") && e.contains("out of range"),
        "{e}"
    );
    s.triangles.pop();
    s.frames[2][1][0] = f32::NAN;
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("frame 2, vertex 1"), "{e}");
    s.frames[2].pop();
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("frame 2 has 3 vertices"), "{e}");
    s.frames.clear();
    assert!(s
        .validate()
        .unwrap_err()
        .to_string()
        .contains("zero frames"));
}

// Sizes, limits, special files and coordinates out of range.
#[path = "input_errors/hostile.rs"]
mod hostile;
