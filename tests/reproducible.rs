//! Reproducible output: the CLI writes the same bytes for the same input and options, run
//! after run and whatever the number of CPUs it may use (rate control runs its trials on
//! `available_parallelism` threads, which `taskset -c 0` limits to one), and the file holds no
//! wall time or other run-dependent value.

use std::path::{Path, PathBuf};
use std::process::Command;

use sac_decoder::gltf::parse_glb;
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Run the CLI with `args` then `out`; with `one_cpu`, pinned to CPU 0 (when `taskset` exists).
fn convert(args: &[&str], out: &Path, one_cpu: bool) -> Vec<u8> {
    let bin = env!("CARGO_BIN_EXE_gltf-sac");
    let pinned = one_cpu
        && Command::new("taskset")
            .arg("-V")
            .output()
            .is_ok_and(|o| o.status.success());
    let mut cmd = if pinned {
        let mut c = Command::new("taskset");
        c.args(["-c", "0", bin]);
        c
    } else {
        Command::new(bin)
    };
    let o = cmd.args(args).arg(out).output().expect("CLI runs");
    assert!(
        o.status.success(),
        "gltf-sac {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::read(out).unwrap()
}

/// Every object key of `v` (recursively) that names a time.
fn time_keys(v: &Value, path: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let l = k.to_ascii_lowercase();
                if l.contains("second") || l.contains("time") || l.contains("date") {
                    out.push(format!("{path}.{k}"));
                }
                time_keys(x, &format!("{path}.{k}"), out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                time_keys(x, &format!("{path}[{i}]"), out);
            }
        }
        _ => {}
    }
}

fn check(name: &str, args: &[&str]) {
    let dir = root().join("target/reproducible-test");
    std::fs::create_dir_all(&dir).unwrap();
    let a = convert(args, &dir.join(format!("{name}-a.glb")), false);
    let b = convert(args, &dir.join(format!("{name}-b.glb")), true);
    assert!(
        a == b,
        "{name}: two conversions differ ({} vs {} bytes)",
        a.len(),
        b.len()
    );
    let (json, bin) = parse_glb(&a).unwrap();
    assert!(bin.is_some_and(|b| !b.is_empty()));
    let streams = json["extensions"]["EXT_spectral_animation"]["streams"]
        .as_array()
        .expect("streams");
    assert!(!streams.is_empty());
    for s in streams {
        // the full rate-control record (settings, achieved figures) is reproducible too
        if args.contains(&"--record-settings") {
            let r = &s["extras"]["rateControl"];
            assert!(r["settings"].is_object(), "{name}: settings written: {r}");
        }
    }
    let mut keys = Vec::new();
    time_keys(&json, "", &mut keys);
    assert!(keys.is_empty(), "{name}: run-dependent keys {keys:?}");
}

#[test]
fn a_point_cache_converts_to_the_same_bytes_on_one_cpu_or_all() {
    let (obj, pc2) = (
        root().join("samples/twist.obj"),
        root().join("samples/twist.pc2"),
    );
    let (obj, pc2) = (obj.to_str().unwrap(), pc2.to_str().unwrap());
    check("twist", &["--bases", "40", "--mesh", obj, pc2]);
}

#[test]
fn a_gltf_asset_converts_to_the_same_bytes_on_one_cpu_or_all() {
    let src = root().join("samples/skinned_tube.glb");
    check("skinned_tube", &[src.to_str().unwrap()]);
}

/// Rate control runs trials on several threads at once; its choice and the file must not
/// depend on how many.
#[test]
fn rate_control_writes_the_same_bytes_on_one_cpu_or_all() {
    let src = root().join("samples/skinned_tube.glb");
    check(
        "skinned_tube-q",
        &[src.to_str().unwrap(), "-q", "medium", "--record-settings"],
    );
}

#[test]
fn an_alembic_cache_converts_to_the_same_bytes_on_one_cpu_or_all() {
    let src = root().join("samples/alembic/hierarchy.abc");
    check("hierarchy", &[src.to_str().unwrap()]);
}
