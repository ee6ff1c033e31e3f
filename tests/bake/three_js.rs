//! Agreement with three.js (GLTFLoader + AnimationMixer, CPU skinning/morphing,
//! tools/three_eval.mjs) on the Khronos and three.js samples of the data set.

use gltf_sac::bake::{self, read::Document, BakedClip};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every .glb / .gltf one folder below `khronos/` and `threejs/` of the data set; panics when
/// either is absent.
fn assets() -> Vec<PathBuf> {
    let mut out = Vec::new();
    for set in ["khronos", "threejs"] {
        let dir = sac_testdata::require(set);
        let dirs = std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        let mut dirs: Vec<_> = dirs.filter_map(|e| e.ok()).map(|e| e.path()).collect();
        dirs.sort();
        for d in dirs {
            let Ok(files) = std::fs::read_dir(&d) else {
                continue;
            };
            let mut files: Vec<_> = files
                .filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| {
                    let e = p
                        .extension()
                        .and_then(|e| e.to_str())
                        .unwrap_or("")
                        .to_lowercase();
                    e == "glb" || e == "gltf"
                })
                .collect();
            files.sort();
            out.extend(files);
        }
    }
    out
}

/// Maximum number of frames per clip compared with three.js (evenly spread, first and last
/// included), to keep the test within its time budget; all frames when the clip has fewer.
const MAX_FRAMES: usize = 100000;

fn pick_frames(n: usize) -> Vec<usize> {
    if n <= MAX_FRAMES {
        return (0..n).collect();
    }
    let mut v: Vec<usize> = (0..MAX_FRAMES)
        .map(|i| i * (n - 1) / (MAX_FRAMES - 1))
        .collect();
    v.dedup();
    v
}

struct Figure {
    asset: String,
    clip: String,
    streams: usize,
    frames: usize,
    rel: f64,
    /// Largest angle (radians) between the baked normals and three.js's, over the streams
    /// whose primitive has normals (None: no such stream).
    normal_angle: Option<f64>,
    note: String,
}

/// Angle in radians between two unit vectors (robust for small angles).
fn angle(a: [f64; 3], b: [f64; 3]) -> f64 {
    let c = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let s = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    s.atan2(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
}

fn compare(path: &Path, clips: &[BakedClip], tmp: &Path) -> Result<Vec<Figure>, String> {
    let picks: Vec<Vec<usize>> = clips.iter().map(|c| pick_frames(c.times.len())).collect();
    let request = json!({"normals": true, "clips": clips.iter().zip(&picks).map(|(c, p)| json!({
        "index": c.animation.map(|a| a as i64).unwrap_or(-1),
        "times": p.iter().map(|&f| c.times[f]).collect::<Vec<_>>(),
        "streams": c.streams.iter().map(|s| json!({"node": s.node, "mesh": s.mesh, "primitive": s.primitive})).collect::<Vec<_>>(),
    })).collect::<Vec<_>>()});
    let req = tmp.join("request.json");
    std::fs::write(&req, serde_json::to_vec(&request).unwrap()).unwrap();
    let out = Command::new("node")
        .arg(repo().join("tools/three_eval.mjs"))
        .arg(path)
        .arg(&req)
        .output()
        .map_err(|e| format!("node: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "three_eval failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let three: Value =
        serde_json::from_slice(&out.stdout).map_err(|e| format!("three_eval JSON: {e}"))?;
    let asset = path.file_name().unwrap().to_string_lossy().into_owned();
    let mut figures = Vec::new();
    for ((clip, picks), tc) in clips
        .iter()
        .zip(&picks)
        .zip(three["clips"].as_array().unwrap())
    {
        let mut rel: f64 = 0.0;
        let mut normal_angle: Option<f64> = None;
        let mut notes = Vec::new();
        for (s, ts) in clip.streams.iter().zip(tc["streams"].as_array().unwrap()) {
            if !ts["found"].as_bool().unwrap_or(false) {
                notes.push(format!(
                    "node {} mesh {} prim {} not in three.js scene",
                    s.node, s.mesh, s.primitive
                ));
                continue;
            }
            let world = s.world_frames();
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            let mut err: f64 = 0.0;
            let mut worst = (0, 0, [0f32; 3], [0f64; 3]);
            for (&f, tf) in picks.iter().zip(ts["frames"].as_array().unwrap()) {
                let tf: Vec<f64> = tf
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap_or(f64::NAN))
                    .collect();
                assert_eq!(
                    tf.len(),
                    3 * world[f].len(),
                    "{asset}: vertex count differs"
                );
                for (v, p) in world[f].iter().enumerate() {
                    for k in 0..3 {
                        let t = tf[3 * v + k];
                        lo[k] = lo[k].min(t);
                        hi[k] = hi[k].max(t);
                        let d = (p[k] as f64 - t).abs();
                        if d.is_nan() {
                            err = f64::INFINITY;
                        } else if d > err {
                            err = d;
                            worst = (f, v, *p, [tf[3 * v], tf[3 * v + 1], tf[3 * v + 2]]);
                        }
                    }
                }
            }
            let diag =
                ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2))
                    .sqrt();
            let r = if diag > 0.0 { err / diag } else { err };
            if r > 1e-5 {
                notes.push(format!(
                    "node {} mesh {} prim {}: worst at t = {:.4} vertex {}: {:?} vs three.js {:?}",
                    s.node, s.mesh, s.primitive, clip.times[worst.0], worst.1, worst.2, worst.3
                ));
            }
            rel = rel.max(r);
            // normals: the baked ones (NORMAL targets, skinning) against three.js's
            let tn = ts["normals"].as_array();
            if s.normals.is_empty() != tn.is_none() {
                notes.push(format!(
                    "node {} mesh {} prim {}: normals baked {} / three.js {}",
                    s.node,
                    s.mesh,
                    s.primitive,
                    !s.normals.is_empty(),
                    tn.is_some()
                ));
            }
            if let (false, Some(tn)) = (s.normals.is_empty(), tn) {
                let wn = s.world_normals();
                let mut worst: f64 = 0.0;
                for (&f, tf) in picks.iter().zip(tn) {
                    let tf: Vec<f64> = tf
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap_or(f64::NAN))
                        .collect();
                    for (v, n) in wn[f].iter().enumerate() {
                        let t = [tf[3 * v], tf[3 * v + 1], tf[3 * v + 2]];
                        if t.iter().any(|x| !x.is_finite()) {
                            continue; // three.js has no direction there (a zero normal)
                        }
                        let a = angle([n[0] as f64, n[1] as f64, n[2] as f64], t);
                        worst = worst.max(a);
                    }
                }
                normal_angle = Some(normal_angle.unwrap_or(0.0).max(worst));
            }
        }
        notes.dedup();
        figures.push(Figure {
            asset: asset.clone(),
            clip: clip.name.clone(),
            streams: clip.streams.len(),
            frames: picks.len(),
            rel,
            normal_angle,
            note: notes.join("; "),
        });
    }
    Ok(figures)
}

/// gltfpack: $GLTFPACK, node_modules/.bin/gltfpack, or on the PATH.
fn gltfpack() -> Option<PathBuf> {
    let candidates = [
        std::env::var_os("GLTFPACK").map(PathBuf::from),
        Some(repo().join("node_modules/.bin/gltfpack")),
        Some(PathBuf::from("gltfpack")),
    ];
    candidates.into_iter().flatten().find(|p| {
        Command::new(p)
            .arg("-v")
            .output()
            .is_ok_and(|o| o.status.success() || !o.stdout.is_empty() || !o.stderr.is_empty())
    })
}

/// Largest angle (radians) allowed between baked and three.js normals: both evaluate the same
/// formulas; what is left is f32 rounding of unit vectors.
const MAX_NORMAL_ANGLE: f64 = 1e-4;

/// Assets and clips where gltf-sac and three.js are known to differ, with the reason.
const KNOWN_MISMATCH: &[(&str, &str)] = &[];

#[test]
#[ignore = "needs SAC_DATA"]
fn agrees_with_three_js() {
    let assets = assets();
    assert!(
        !assets.is_empty(),
        "no .glb / .gltf under khronos/ and threejs/ of the data"
    );
    assert!(
        Command::new("node").arg("--version").output().is_ok(),
        "node not found (the three.js side runs in Node)"
    );
    assert!(
        repo().join("node_modules/three/package.json").exists(),
        "node_modules/three missing (run `npm ci`)"
    );
    let tmp = std::env::temp_dir().join(format!("gltf-sac-bake-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let mut failures = Vec::new();
    let mut inputs = assets.clone();
    // The same assets through gltfpack (KHR_mesh_quantization: integer positions, normalized
    // rotations and weights, resampled animation), also meshopt-compressed (-c: decoded on
    // reading, filters included).
    let gp = gltfpack().expect("gltfpack not found (set GLTFPACK, or `npm ci` installs it)");
    for a in &assets {
        let stem = a.file_stem().unwrap().to_string_lossy().into_owned();
        let q = tmp.join(format!("{stem}.gltfpack.glb"));
        let c = tmp.join(format!("{stem}.gltfpack-c.glb"));
        let run = |out: &Path, extra: &[&str]| {
            Command::new(&gp)
                .arg("-i")
                .arg(a)
                .arg("-o")
                .arg(out)
                .args(extra)
                .output()
                .is_ok_and(|o| o.status.success())
        };
        if run(&q, &[]) {
            inputs.push(q);
        } else {
            failures.push(format!("gltfpack failed on {}", a.display()));
        }
        if run(&c, &["-c"]) {
            inputs.push(c);
        } else {
            failures.push(format!("gltfpack -c failed on {}", a.display()));
        }
    }
    for path in inputs {
        let t0 = std::time::Instant::now();
        let doc = Document::open(&path).unwrap_or_else(|e| panic!("{e}"));
        // Rigidly moving meshes too, so node animation (InterpolationTest: every sampler type
        // on T/R/S) is checked as well.
        // Sparse uniform keys resampled at 30 fps, so in-between poses are checked too.
        let opts = bake::BakeOptions {
            include_rigid: true,
            resample_sparse_keys: true,
            ..Default::default()
        };
        let mut clips =
            bake::bake_with(&doc, &opts).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        // The rest pose too (default morph weights, node weights; assets without animations).
        clips.push(
            bake::bake_rest(&doc, &opts).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
        );
        // What a conversion would bake: the deformed primitives only.
        let mut deformed: Vec<usize> = bake::bake(&doc)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .iter()
            .map(|c| c.streams.len())
            .collect();
        deformed.push(0);
        let bake_s = t0.elapsed().as_secs_f64();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let figures = match compare(&path, &clips, &tmp) {
            Ok(f) => f,
            Err(e) => {
                failures.push(format!("{name}: {e}"));
                continue;
            }
        };
        for (f, deformed) in figures.into_iter().zip(deformed) {
            let known = KNOWN_MISMATCH
                .iter()
                .any(|(a, c)| *a == f.asset && (*c == f.clip || c.is_empty()));
            let ok = f.rel <= 1e-5 && f.normal_angle.is_none_or(|a| a <= MAX_NORMAL_ANGLE);
            let status = match (ok, known) {
                (true, _) => "OK",
                (false, true) => "KNOWN MISMATCH",
                (false, false) => "MISMATCH",
            };
            println!(
                "{:<24} {:<24} streams {:>3} (deformed {:>2}) frames {:>3}  max err/diag {:.2e}  normals {}  {status}{}  (bake {:.2}s)",
                f.asset,
                f.clip,
                f.streams,
                deformed,
                f.frames,
                f.rel,
                f.normal_angle
                    .map_or("—".to_string(), |a| format!("≤ {:.1e} rad", a)),
                if f.note.is_empty() { String::new() } else { format!("  [{}]", f.note) },
                bake_s
            );
            if !ok && !known {
                failures.push(format!(
                    "{} / {}: {:.2e}, normals {:?} rad",
                    f.asset, f.clip, f.rel, f.normal_angle
                ));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    assert!(
        failures.is_empty(),
        "disagreement with three.js:\n{}",
        failures.join("\n")
    );
}
