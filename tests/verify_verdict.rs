//! `gltf-sac verify` gives a verdict without flags: default thresholds (stated in `--help`),
//! one verdict line per stream naming the failed figure and by how much, exit status 1 on a
//! failure (a stream above a threshold, or a file verified against the wrong source).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn dir() -> PathBuf {
    let d = root().join("target/verify-verdict-test");
    std::fs::create_dir_all(&d).unwrap();
    d
}

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn cli(args: &[&str]) -> Run {
    let o = Command::new(env!("CARGO_BIN_EXE_gltf-sac"))
        .args(args)
        .output()
        .expect("CLI runs");
    Run {
        code: o.status.code(),
        stdout: String::from_utf8_lossy(&o.stdout).into(),
        stderr: String::from_utf8_lossy(&o.stderr).into(),
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn convert(src: &Path, out: &Path, opts: &[&str]) {
    let mut args = vec![s(src), s(out)];
    args.extend_from_slice(opts);
    let r = cli(&args);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
}

#[test]
fn help_states_the_default_thresholds() {
    let r = cli(&["verify", "--help"]);
    assert_eq!(r.code, Some(0));
    assert!(r.stdout.contains("KG 5 % and STED 0.06"), "{}", r.stdout);
}

#[test]
fn a_good_conversion_passes_without_flags() {
    let src = root().join("samples/skinned_tube.glb");
    let out = dir().join("good.glb");
    convert(&src, &out, &[]);
    let r = cli(&["verify", s(&src), s(&out)]);
    assert_eq!(r.code, Some(0), "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout.contains("verdict: ok (KG <= 5 %, STED <= 0.06)"),
        "{}",
        r.stdout
    );
    // the JSON form carries the same verdict
    let r = cli(&["verify", "--json", s(&src), s(&out)]);
    assert_eq!(r.code, Some(0));
    let v: serde_json::Value = serde_json::from_str(r.stdout.trim()).unwrap();
    assert_eq!(v["verdict"], "ok");
    assert_eq!(v["failures"], serde_json::json!([]));
    assert!(v["kg"].as_f64().unwrap() < 5.0 && v["sted"].as_f64().unwrap() < 0.06);
    assert!(v.get("encode_seconds").is_none());
}

#[test]
fn a_coarse_conversion_fails_naming_the_figure() {
    let src = root().join("samples/skinned_tube.glb");
    let out = dir().join("coarse.glb");
    // four bases, a huge step and no residual layer: KG well above 5 %
    convert(
        &src,
        &out,
        &["--bases", "4", "--step", "0.5", "--max-error", "0"],
    );
    let r = cli(&["verify", s(&src), s(&out)]);
    assert_eq!(r.code, Some(1), "{}{}", r.stdout, r.stderr);
    let line = r
        .stdout
        .lines()
        .find(|l| l.contains("verdict:"))
        .expect("a verdict line");
    assert!(line.contains("verdict: FAIL: KG "), "{line}");
    assert!(line.contains("> 5 % (+"), "{line}");
    assert!(
        r.stderr
            .contains("gltf-sac verify: 1 of 1 stream(s) fail: stream 0 (\"bend\"): KG"),
        "{}",
        r.stderr
    );
    let r = cli(&["verify", "--json", s(&src), s(&out)]);
    let v: serde_json::Value = serde_json::from_str(r.stdout.trim()).unwrap();
    assert_eq!(v["verdict"], "fail");
    assert_eq!(v["failures"][0]["figure"], "kg");
    assert_eq!(v["failures"][0]["limit"], 5.0);
    assert!(v["failures"][0]["value"].as_f64().unwrap() > 5.0);
    // an explicit, looser threshold passes the same file
    let r = cli(&["verify", s(&src), s(&out), "--max-kg", "50"]);
    assert_eq!(r.code, Some(0), "{}{}", r.stdout, r.stderr);
}

#[test]
fn a_stricter_threshold_fails_the_good_file_on_sted() {
    let src = root().join("samples/skinned_tube.glb");
    let out = dir().join("strict.glb");
    convert(&src, &out, &[]);
    let r = cli(&["verify", s(&src), s(&out), "--max-sted", "1e-4"]);
    assert_eq!(r.code, Some(1));
    assert!(r.stdout.contains("verdict: FAIL: STED "), "{}", r.stdout);
    assert!(r.stdout.contains("> 0.0001 (+"), "{}", r.stdout);
}

#[test]
fn the_wrong_source_fails_with_the_reason() {
    let out = dir().join("tube.glb");
    convert(&root().join("samples/skinned_tube.glb"), &out, &[]);
    let wrong = root().join("samples/morph_wave.glb");
    let r = cli(&["verify", s(&wrong), s(&out)]);
    assert_eq!(r.code, Some(1), "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout.contains("does not match")
            && (r.stdout.contains("vertex count differs")
                || r.stdout.contains("frame count differs")),
        "{}",
        r.stdout
    );
    assert!(
        r.stdout.contains("verdict: FAIL (no match)"),
        "{}",
        r.stdout
    );
    // a point cache against another sequence
    let twist = dir().join("twist.glb");
    let (obj, pc2) = (
        root().join("samples/twist.obj"),
        root().join("samples/twist.pc2"),
    );
    let r = cli(&["--bases", "40", "--mesh", s(&obj), s(&pc2), s(&twist)]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let (wobj, mdd) = (
        root().join("samples/wave.obj"),
        root().join("samples/wave.mdd"),
    );
    let r = cli(&["verify", "--mesh", s(&wobj), s(&mdd), s(&twist)]);
    assert_eq!(r.code, Some(1), "{}{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("does not match"), "{}", r.stdout);
    // and against its own source it passes
    let r = cli(&["verify", "--mesh", s(&obj), s(&pc2), s(&twist)]);
    assert_eq!(r.code, Some(0), "{}{}", r.stdout, r.stderr);
}

/// A rate-controlled stream is held to its own request by default, as the encoder promised.
#[test]
fn a_rate_controlled_stream_is_held_to_its_request() {
    let src = root().join("samples/skinned_tube.glb");
    let out = dir().join("medium.glb");
    convert(&src, &out, &["-q", "medium"]);
    let r = cli(&["verify", s(&src), s(&out)]);
    assert_eq!(r.code, Some(0), "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout
            .contains("verdict: ok (STED <= 0.04, max error <= 0.02)"),
        "{}",
        r.stdout
    );
    // the point-cache path records its request too
    let twist = dir().join("twist-sted.glb");
    let (obj, pc2) = (
        root().join("samples/twist.obj"),
        root().join("samples/twist.pc2"),
    );
    let r = cli(&["--mesh", s(&obj), s(&pc2), s(&twist), "--max-sted", "0.02"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let r = cli(&["verify", "--mesh", s(&obj), s(&pc2), s(&twist)]);
    assert_eq!(r.code, Some(0), "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout
            .contains("verdict: ok (STED <= 0.02, max error <= 0.03)"),
        "{}",
        r.stdout
    );
}
