//! Hostile inputs: declared sizes against budgets, special files, absurd coordinates, gaps.

use super::*;

/// Error of a load that must fail with `kind`, naming `file` and every `needle`.
fn load_kind(
    mesh: Option<&Path>,
    input: &Path,
    limits: &Limits,
    kind: InputErrorKind,
    file: &str,
    needles: &[&str],
) -> String {
    let e = match load_with(mesh, input.to_str().unwrap(), limits) {
        Ok(_) => panic!("loading {} should fail", input.display()),
        Err(e) => e,
    };
    let text = e.to_string();
    println!("{text}");
    assert_eq!(e.kind(), kind, "{text}");
    assert!(text.contains(file), "error does not name {file}: {text}");
    for n in needles {
        assert!(text.contains(n), "error lacks {n:?}: {text}");
    }
    text
}

/// A sparse file: `head`, then zeros up to `len` bytes (no disk or time spent on the zeros).
fn sparse(dir: &Path, file: &str, head: &[u8], len: u64) -> PathBuf {
    let p = write(dir, file, head);
    std::fs::OpenOptions::new()
        .write(true)
        .open(&p)
        .unwrap()
        .set_len(len)
        .unwrap();
    p
}

#[test]
fn obj_sequence_absurd_width_and_gaps() {
    let d = temp_dir("seqwidth");
    let e = load(None, &format!("{}/m_%070000d.obj", d.display())).unwrap_err();
    assert_eq!(e.kind(), InputErrorKind::Sequence);
    assert!(
        e.to_string().contains("field width 70000 is too large"),
        "{e}"
    );
    let e = load(
        None,
        &format!("{}/m_%99999999999999999999999d.obj", d.display()),
    )
    .unwrap_err();
    assert!(e.to_string().contains("bad field width"), "{e}");
    // frames 1, 2, 4: the missing 3 is named, the later frame is not silently dropped
    let seq = quad_sequence(4);
    write_obj_frames(&d, &seq, 1);
    std::fs::remove_file(d.join("mesh_0003.obj")).unwrap();
    let pattern = format!("{}/mesh_%04d.obj", d.display());
    let e = load(None, &pattern).unwrap_err();
    assert_eq!(e.kind(), InputErrorKind::Sequence);
    assert!(
        e.to_string().contains("mesh_0003.obj")
            && e.to_string().contains("frames 1 to 4")
            && e.to_string().contains("no gaps"),
        "{e}"
    );
    // a folder with a frame's name is refused, not skipped
    std::fs::create_dir(d.join("mesh_0003.obj")).unwrap();
    let e = load(None, &pattern).unwrap_err();
    assert_eq!(e.kind(), InputErrorKind::NotAFile);
    assert!(e.to_string().contains("mesh_0003.obj"), "{e}");
    // wide zero padding (more digits than a u64 has) still finds its frames
    let wide = d.join("wide");
    std::fs::create_dir(&wide).unwrap();
    for (k, f) in seq.frames.iter().enumerate() {
        write_obj(&wide.join(format!("w{:025}.obj", k)), f, &seq.triangles).unwrap();
    }
    let back = load(None, &format!("{}/w%025d.obj", wide.display())).unwrap();
    assert_eq!(back.frames, seq.frames);
}

#[test]
fn obj_sequence_budget() {
    let d = temp_dir("seqbudget");
    write_obj_frames(&d, &quad_sequence(3), 1);
    let pattern = d.join("mesh_%04d.obj");
    let tight = Limits {
        max_coordinates: 35,
        ..Limits::default()
    };
    // 3 frames × 4 vertices × 3 = 36 coordinates
    load_kind(
        None,
        &pattern,
        &tight,
        InputErrorKind::Limit,
        "mesh_%04d.obj",
        &["3 frames × 4 points = 36 coordinates", "limit of 35"],
    );
    let fits = Limits {
        max_coordinates: 36,
        ..Limits::default()
    };
    assert_eq!(
        load_with(None, pattern.to_str().unwrap(), &fits)
            .unwrap()
            .frames
            .len(),
        3
    );
}

#[test]
fn point_cache_budget_is_checked_before_reading() {
    let d = temp_dir("cachebudget");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    // 2^20 points × 257 frames: 3.2 GB declared and present (sparse), over 2^28 coordinates
    let (points, frames) = (1u64 << 20, 257u64);
    let pc2 = sparse(
        &d,
        "big.pc2",
        &pc2_header(points as i32, frames as i32),
        32 + frames * points * 12,
    );
    let t = std::time::Instant::now();
    load_kind(
        Some(&obj),
        &pc2,
        &Limits::default(),
        InputErrorKind::Limit,
        "big.pc2",
        &["808452096 coordinates", "limit of 268435456", "1024 MiB"],
    );
    let mut head = (frames as i32).to_be_bytes().to_vec();
    head.extend_from_slice(&(points as i32).to_be_bytes());
    let mdd = sparse(&d, "big.mdd", &head, 8 + 4 * frames + frames * points * 12);
    load_kind(
        Some(&obj),
        &mdd,
        &Limits::default(),
        InputErrorKind::Limit,
        "big.mdd",
        &["257 frames × 1048576 points", "limit of 268435456"],
    );
    assert!(t.elapsed().as_secs() < 5, "took {:?}", t.elapsed());
    // a small budget on a small file
    let cache = write(&d, "c.pc2", pc2_file(4, 3, |_| 0.0));
    let tight = Limits {
        max_coordinates: 35,
        ..Limits::default()
    };
    load_kind(
        Some(&obj),
        &cache,
        &tight,
        InputErrorKind::Limit,
        "c.pc2",
        &["36 coordinates", "limit of 35"],
    );
}

#[test]
fn absurd_coordinates() {
    let d = temp_dir("absurd");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let lim = Limits::default();
    // frame 2, vertex 1, z → flat index (2·4 + 1)·3 + 2 = 29
    let cache = write(
        &d,
        "far.pc2",
        pc2_file(4, 3, |i| if i == 29 { -2e15 } else { 0.5 }),
    );
    load_kind(
        Some(&obj),
        &cache,
        &lim,
        InputErrorKind::Coordinate,
        "far.pc2",
        &["beyond ±1e15", "frame 2, vertex 1"],
    );
    let cache = write(
        &d,
        "far.mdd",
        mdd_file(2, 4, 24, |i| if i == 5 { 1e18 } else { 1.0 }),
    );
    load_kind(
        Some(&obj),
        &cache,
        &lim,
        InputErrorKind::Coordinate,
        "far.mdd",
        &["beyond ±1e15", "frame 0, vertex 1"],
    );
    let cache = write(
        &d,
        "nan.pc2",
        pc2_file(4, 1, |i| if i == 0 { f32::NAN } else { 0.0 }),
    );
    load_kind(
        Some(&obj),
        &cache,
        &lim,
        InputErrorKind::Coordinate,
        "nan.pc2",
        &["non-finite", "frame 0, vertex 0"],
    );
    let far = write(&d, "far.obj", "v 0 0 0\nv 1 2e15 0\nv 1 1 0\nf 1 2 3\n");
    load_kind(
        None,
        &far,
        &lim,
        InputErrorKind::Coordinate,
        "far.obj",
        &["line 2", "beyond ±1e15", "vertex 2"],
    );
    // the limit itself is accepted
    let edge = write(
        &d,
        "edge.obj",
        "v 0 0 0\nv 1e15 0 0\nv 1 -1e15 0\nf 1 2 3\n",
    );
    assert!(load(None, edge.to_str().unwrap()).is_ok());
    // sequences built elsewhere are held to the same rule
    let mut s = quad_sequence(2);
    s.frames[1][3][1] = 3e16;
    let e = s.validate().unwrap_err();
    assert_eq!(e.kind(), InputErrorKind::Coordinate);
    assert!(e.to_string().contains("frame 1, vertex 3"), "{e}");
}

#[test]
fn obj_limits() {
    let d = temp_dir("objlimits");
    let lim = |f: fn(&mut Limits)| {
        let mut l = Limits::default();
        f(&mut l);
        l
    };
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    load_kind(
        None,
        &obj,
        &lim(|l| l.max_coordinates = 11),
        InputErrorKind::Limit,
        "quad.obj",
        &["line 4", "vertex 4", "limit of 11 coordinates"],
    );
    load_kind(
        None,
        &obj,
        &lim(|l| l.max_triangles = 1),
        InputErrorKind::Limit,
        "quad.obj",
        &["line 6", "limit of 1 triangles"],
    );
    load_kind(
        None,
        &obj,
        &lim(|l| l.max_obj_bytes = 20),
        InputErrorKind::Limit,
        "quad.obj",
        &["file is 48 bytes", "limit of 20 bytes"],
    );
    let long = write(
        &d,
        "long.obj",
        format!("v 0 0 0\n# {}\n", "x".repeat(3 << 20)),
    );
    load_kind(
        None,
        &long,
        &Limits::default(),
        InputErrorKind::Limit,
        "long.obj",
        &["line 2", "longer than the limit of 1048576 bytes"],
    );
    // a 1 GiB + 1 OBJ (sparse) is refused by its size before any line is read
    let huge = sparse(&d, "huge.obj", b"v 0 0 0\n", (1 << 30) + 1);
    load_kind(
        None,
        &huge,
        &Limits::default(),
        InputErrorKind::Limit,
        "huge.obj",
        &["file is 1073741825 bytes", "limit of 1073741824 bytes"],
    );
    // faces referencing missing vertices, forward and backward
    let bad = write(&d, "bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
    load_kind(
        None,
        &bad,
        &Limits::default(),
        InputErrorKind::Format,
        "bad.obj",
        &["line 3", "index 3 out of range", "2 vertices"],
    );
}

fn mkfifo(path: &Path) {
    let ok = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(ok.success(), "mkfifo {}", path.display());
}

#[test]
fn special_files_are_refused_without_reading() {
    let d = temp_dir("special");
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let lim = Limits::default();
    // a FIFO with no writer: opening it would block forever
    let fifo = d.join("pipe.pc2");
    mkfifo(&fifo);
    load_kind(
        Some(&obj),
        &fifo,
        &lim,
        InputErrorKind::NotAFile,
        "pipe.pc2",
        &["FIFO", "not a regular file"],
    );
    let fifo_obj = d.join("pipe.obj");
    mkfifo(&fifo_obj);
    let cache = write(&d, "c.pc2", pc2_file(4, 1, |_| 0.0));
    load_kind(
        Some(&fifo_obj),
        &cache,
        &lim,
        InputErrorKind::NotAFile,
        "pipe.obj",
        &["FIFO"],
    );
    load_kind(
        None,
        &fifo_obj,
        &lim,
        InputErrorKind::NotAFile,
        "pipe.obj",
        &["FIFO"],
    );
    // endless devices, directly and through a symlink
    let zero = d.join("zero.mdd");
    std::os::unix::fs::symlink("/dev/zero", &zero).unwrap();
    load_kind(
        Some(&obj),
        &zero,
        &lim,
        InputErrorKind::NotAFile,
        "zero.mdd",
        &["character device"],
    );
    let zero_obj = d.join("zero.obj");
    std::os::unix::fs::symlink("/dev/zero", &zero_obj).unwrap();
    load_kind(
        None,
        &zero_obj,
        &lim,
        InputErrorKind::NotAFile,
        "zero.obj",
        &["character device"],
    );
    // a folder
    let folder = d.join("folder.mdd");
    std::fs::create_dir(&folder).unwrap();
    load_kind(
        Some(&obj),
        &folder,
        &lim,
        InputErrorKind::NotAFile,
        "folder.mdd",
        &["a folder"],
    );
    // a FIFO frame inside an OBJ sequence
    let seq = d.join("seq");
    std::fs::create_dir(&seq).unwrap();
    write_obj_frames(&seq, &quad_sequence(3), 1);
    std::fs::remove_file(seq.join("mesh_0002.obj")).unwrap();
    mkfifo(&seq.join("mesh_0002.obj"));
    load_kind(
        None,
        &seq.join("mesh_%04d.obj"),
        &lim,
        InputErrorKind::NotAFile,
        "mesh_0002.obj",
        &["FIFO"],
    );
    // missing files stay I/O errors
    load_kind(
        Some(&obj),
        &d.join("nothere.pc2"),
        &lim,
        InputErrorKind::Io,
        "nothere.pc2",
        &["cannot read file"],
    );
}

#[test]
fn input_files_and_output_checks() {
    use gltf_sac::output::{check_output, OutputError};
    let d = temp_dir("inputfiles");
    let seq = quad_sequence(3);
    write_obj_frames(&d, &seq, 1);
    let obj = write(&d, "quad.obj", QUAD_OBJ);
    let pattern = format!("{}/mesh_%04d.obj", d.display());
    let files = input::input_files(Some(&obj), &pattern).unwrap();
    let want: Vec<PathBuf> = [
        "quad.obj",
        "mesh_0001.obj",
        "mesh_0002.obj",
        "mesh_0003.obj",
    ]
    .iter()
    .map(|f| d.join(f))
    .collect();
    assert_eq!(files, want);
    let inputs: Vec<&Path> = files.iter().map(PathBuf::as_path).collect();
    // an output over a frame file, through a symlink, is refused
    let link = d.join("out.glb");
    std::os::unix::fs::symlink(d.join("mesh_0002.obj"), &link).unwrap();
    match check_output(&link, &inputs) {
        Err(OutputError::SameAsInput { input, .. }) => assert_eq!(input, d.join("mesh_0002.obj")),
        r => panic!("{r:?}"),
    }
    // a .gltf whose .bin is a folder is refused before any work
    std::fs::create_dir(d.join("scene.bin")).unwrap();
    let e = check_output(&d.join("scene.gltf"), &inputs).unwrap_err();
    assert!(matches!(e, OutputError::IsDirectory { .. }), "{e}");
    assert!(e.to_string().contains("scene.bin"), "{e}");
    assert!(check_output(&d.join("fresh.glb"), &inputs).is_ok());
    let cache = d.join("c.pc2");
    assert_eq!(
        input::input_files(None, cache.to_str().unwrap()).unwrap(),
        vec![cache]
    );
}
