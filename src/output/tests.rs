use super::*;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gltf-sac-output-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// Names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn writes_and_replaces_without_leftovers() {
    let d = temp_dir("replace");
    let out = d.join("out.glb");
    write_atomic(&out, b"first").unwrap();
    write_atomic(&out, b"second").unwrap();
    assert_eq!(fs::read(&out).unwrap(), b"second");
    assert_eq!(names(&d), ["out.glb"]);
}

#[test]
fn failure_leaves_no_temporary_and_keeps_existing_files() {
    let d = temp_dir("failure");
    let bin = d.join("x.bin");
    fs::write(&bin, b"old").unwrap();
    let folder = d.join("x.gltf");
    fs::create_dir(&folder).unwrap();
    // the second target is a folder: refused before anything is written
    let e = write_files(&[(&bin, b"new"), (&folder, b"{}")]).unwrap_err();
    assert!(matches!(e, OutputError::IsDirectory { .. }), "{e}");
    assert_eq!(fs::read(&bin).unwrap(), b"old");
    assert_eq!(names(&d), ["x.bin", "x.gltf"]);
    // a rename that fails (over a non-empty folder) removes its temporary
    fs::write(folder.join("inside"), b"x").unwrap();
    let e = write_checked(&[(&folder, b"{}")], &mut next_counter).unwrap_err();
    assert!(matches!(e, OutputError::Rename { .. }), "{e}");
    assert!(e.to_string().contains("x.gltf"), "{e}");
    assert_eq!(names(&d), ["x.bin", "x.gltf"]);
    assert_eq!(names(&folder), ["inside"]);
    // a missing folder: nothing can be created
    let e = write_atomic(&d.join("no/such/out.glb"), b"x").unwrap_err();
    assert!(matches!(e, OutputError::CreateTemp { .. }), "{e}");
    assert!(e.to_string().contains("out.glb"), "{e}");
}

#[test]
fn folder_and_special_targets_are_refused() {
    let d = temp_dir("folder");
    let e = write_atomic(&d, b"x").unwrap_err();
    assert!(matches!(e, OutputError::IsDirectory { .. }), "{e}");
    assert!(e.to_string().contains("is a folder"), "{e}");
    let link = d.join("link.glb");
    std::os::unix::fs::symlink(&d, &link).unwrap();
    let e = write_atomic(&link, b"x").unwrap_err();
    assert!(matches!(e, OutputError::IsDirectory { .. }), "{e}");
    assert_eq!(names(&d), ["link.glb"]);
    let e = write_atomic(Path::new("/"), b"x").unwrap_err();
    assert!(matches!(e, OutputError::NoFileName { .. }), "{e}");
    let e = write_atomic(Path::new("/dev/null"), b"x").unwrap_err();
    assert!(matches!(e, OutputError::NotRegularFile { .. }), "{e}");
    let fifo = d.join("fifo.glb");
    let ok = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(ok.success());
    let e = write_atomic(&fifo, b"x").unwrap_err();
    assert!(matches!(e, OutputError::NotRegularFile { .. }), "{e}");
    assert!(e.to_string().contains("fifo.glb"), "{e}");
}

#[test]
fn symlink_at_temporary_name_is_not_followed() {
    let d = temp_dir("templink");
    let victim = d.join("victim");
    fs::write(&victim, b"keep").unwrap();
    let out = d.join("out.glb");
    let start = 1u64 << 40;
    let planted = temp_path(&out, start);
    std::os::unix::fs::symlink(&victim, &planted).unwrap();
    let mut c = start;
    let mut next = || {
        c += 1;
        c - 1
    };
    write_checked(&[(&out, b"new")], &mut next).unwrap();
    assert_eq!(fs::read(&out).unwrap(), b"new");
    assert_eq!(fs::read(&victim).unwrap(), b"keep");
    assert!(fs::symlink_metadata(&planted).unwrap().is_symlink());
    assert_eq!(names(&d).len(), 3, "{:?}", names(&d));
    // every name taken: an error, still nothing written through the link
    let e = write_checked(&[(&out, b"other")], &mut || start).unwrap_err();
    assert!(matches!(e, OutputError::CreateTemp { .. }), "{e}");
    assert!(e.to_string().contains("all taken"), "{e}");
    assert_eq!(fs::read(&victim).unwrap(), b"keep");
    assert_eq!(fs::read(&out).unwrap(), b"new");
}

#[test]
fn symlink_target_is_replaced_not_written_through() {
    let d = temp_dir("outlink");
    let elsewhere = d.join("elsewhere.glb");
    fs::write(&elsewhere, b"keep").unwrap();
    let out = d.join("out.glb");
    std::os::unix::fs::symlink(&elsewhere, &out).unwrap();
    write_atomic(&out, b"new").unwrap();
    assert!(fs::symlink_metadata(&out).unwrap().is_file());
    assert_eq!(fs::read(&out).unwrap(), b"new");
    assert_eq!(fs::read(&elsewhere).unwrap(), b"keep");
}

#[test]
fn same_file_is_found_through_links_and_paths() {
    let d = temp_dir("distinct");
    let input = d.join("in.glb");
    fs::write(&input, b"x").unwrap();
    let other = d.join("other.glb");
    fs::write(&other, b"y").unwrap();
    let same = |out: &Path| match check_distinct(out, &[&other, &input]) {
        Err(OutputError::SameAsInput { path, input: i }) => {
            assert_eq!(path, out);
            assert_eq!(i, input);
            true
        }
        Err(e) => panic!("{e}"),
        Ok(()) => false,
    };
    assert!(same(&input));
    fs::create_dir(d.join("sub")).unwrap();
    assert!(same(&d.join("sub/../in.glb")));
    let link = d.join("link.glb");
    std::os::unix::fs::symlink(&input, &link).unwrap();
    assert!(same(&link));
    let hard = d.join("hard.glb");
    fs::hard_link(&input, &hard).unwrap();
    assert!(same(&hard));
    assert!(!same(&d.join("new.glb")));
    let e = check_distinct(&link, &[&input]).unwrap_err();
    assert!(
        e.to_string().contains("link.glb") && e.to_string().contains("in.glb"),
        "{e}"
    );
    // a missing input and a missing output compare by resolved path
    let ghost = d.join("ghost.glb");
    assert!(check_distinct(&d.join("sub/../ghost.glb"), &[&ghost]).is_err());
    assert!(check_distinct(&d.join("ghost2.glb"), &[&ghost]).is_ok());
}

#[test]
fn gltf_sidecar_that_is_an_input_is_refused() {
    let d = temp_dir("sidecar");
    let bin = d.join("scene.bin");
    fs::write(&bin, b"buffer").unwrap();
    let input = d.join("scene_in.gltf");
    fs::write(&input, b"{}").unwrap();
    let out = d.join("scene.gltf");
    match check_distinct(&out, &[&input, &bin]) {
        Err(OutputError::SameAsInput { path, .. }) => assert_eq!(path, bin),
        r => panic!("{r:?}"),
    }
    // upper-case extension too; a GLB output has no sidecar
    assert!(check_distinct(&d.join("scene.GLTF"), &[&bin]).is_err());
    assert!(check_distinct(&d.join("scene.glb"), &[&bin]).is_ok());
    // a .bin that is not an input (an earlier run's) is simply replaced
    assert!(check_distinct(&out, &[&input]).is_ok());
    assert_eq!(gltf_sidecar(&out), Some(bin));
    assert_eq!(gltf_sidecar(Path::new("a.b.gltf")), Some("a.b.bin".into()));
    assert_eq!(gltf_sidecar(Path::new("a.glb")), None);
}

#[test]
fn gltf_document_writes_both_files_or_neither() {
    use crate::container::{write_document, GltfBuilder, OutputFormat};
    let d = temp_dir("document");
    let mut b = GltfBuilder::new();
    b.push_view(b"abcd", None);
    let (json, bin) = b.finish();
    let out = d.join("scene.gltf");
    write_document(&out, &json, &bin, OutputFormat::GltfExternalBin).unwrap();
    assert_eq!(names(&d), ["scene.bin", "scene.gltf"]);
    assert_eq!(fs::read(d.join("scene.bin")).unwrap(), b"abcd");
    let text = fs::read_to_string(&out).unwrap();
    assert!(text.contains("\"uri\": \"scene.bin\""), "{text}");
    // the .gltf is a folder: refused before the .bin is touched
    let folder = d.join("other.gltf");
    fs::create_dir(&folder).unwrap();
    fs::write(d.join("other.bin"), b"old").unwrap();
    let e = write_document(&folder, &json, &bin, OutputFormat::GltfExternalBin).unwrap_err();
    assert!(
        e.to_string().contains("other.gltf") && e.to_string().contains("is a folder"),
        "{e}"
    );
    assert_eq!(fs::read(d.join("other.bin")).unwrap(), b"old");
    assert_eq!(
        names(&d),
        ["other.bin", "other.gltf", "scene.bin", "scene.gltf"]
    );
    // a sidecar that would be the output itself
    let e =
        write_document(&d.join("x.bin"), &json, &bin, OutputFormat::GltfExternalBin).unwrap_err();
    assert!(e.to_string().contains("distinct"), "{e}");
    // GLB to a FIFO is refused, nothing created
    let fifo = d.join("pipe.glb");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let e = write_document(&fifo, &json, &bin, OutputFormat::Glb).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    assert_eq!(names(&d).len(), 5);
}
