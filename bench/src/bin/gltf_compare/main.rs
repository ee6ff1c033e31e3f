//! gltf-sac against `gltfpack -cc` on glTF assets at equal visible error: bytes against STED
//! (docs/gltf-compare.md, the charts docs/gltf-compare-<asset>.svg, and BENCHMARKS.md, "glTF
//! assets against gltfpack at equal STED").
//!
//!     cargo build --release --bin gltf-sac && cargo run --release -p sac-bench --bin gltf_compare -- \
//!         [--data DIR] [--only NAME,...] [--quick] [--out DIR] [--docs DIR]
//!
//! Every asset of samples/*.glb and `$SAC_DATA`/{khronos,threejs}/*/ whose animation deforms a
//! mesh (what gltf-sac bakes) is converted with `gltfpack -cc -vp N` (N = 8, 10, 11, 12, 14)
//! and with gltf-sac (`-q low|medium|high`, `-q low|medium --bake auto`, `--max-sted S
//! --max-error 0.01` for S = 0.02 … 0.05). The source and every output are played in three.js (`tools/gltf_compare_play.mjs`;
//! gltf-sac's through the SpectralAnimationPlugin) at each clip's key times, and measured
//! against the source's poses on its welded mesh ([`sac_bench::gltf_compare`]): STED, KG and
//! max error per clip, the asset's figure the worst clip of each. `-cc -af 0 -vp 10 / 11`
//! (gltfpack keeping the source's keys instead of resampling at 30 Hz) are measured too.
//!
//! Options: `--only NAME,...` (file stems), `--quick` (gltfpack -vp 10 and 11, gltf-sac STED
//! 0.02 and 0.04 only), `--docs DIR` (write DIR/gltf-compare.md and the charts; otherwise
//! stdout only), `--out DIR` (the converted files, default target/gltf-compare),
//! `--frame-times` (play at the times gltf-sac samples instead of the source's), `--interpolation
//! auto|step|linear` (the plugin's option, default auto), `--gltfpack-args "..."`. The
//! converter is `$GLTF_SAC`, else `$CARGO_TARGET_DIR` or target/ + release/gltf-sac.

use gltf_sac::bake::{self, weld, Document};
use gltf_sac::metrics::Distortion;
use sac_bench::gltf_compare::{self as gc, ClipFigures, ClipReference, Trajectories};
use serde_json::{json, Value};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

mod report;

/// Played times sit this far after each key, so that a STEP track's float32 key time cannot
/// round to just before the key and show the previous frame (the same in every file).
const TIME_NUDGE: f64 = 2e-5;

struct Args {
    data: PathBuf,
    only: Vec<String>,
    quick: bool,
    out: PathBuf,
    docs: Option<PathBuf>,
    sac: PathBuf,
    pack: PathBuf,
    /// Extra gltfpack arguments (`--gltfpack-args "-af 0"`).
    pack_args: Vec<String>,
    /// The plugin's `interpolation` option (`auto`, the default, `step`, `linear`).
    interpolation: String,
    /// Play at the times the converter samples (its frames) instead of the source's keys.
    frame_times: bool,
}

fn args() -> Args {
    let root = sac_bench::workspace_root();
    let target = std::env::var_os("CARGO_TARGET_DIR").map_or(root.join("target"), PathBuf::from);
    let mut a = Args {
        data: sac_testdata::root(),
        only: Vec::new(),
        quick: false,
        out: root.join("target/gltf-compare"),
        docs: None,
        sac: std::env::var_os("GLTF_SAC").map_or(target.join("release/gltf-sac"), PathBuf::from),
        pack: sac_bench::gltfpack::find(&root).unwrap_or_else(|| "gltfpack".into()),
        pack_args: Vec::new(),
        interpolation: "auto".into(),
        frame_times: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(x) = it.next() {
        let mut val = || it.next().unwrap_or_else(|| panic!("{x} needs a value"));
        match x.as_str() {
            "--data" => a.data = val().into(),
            "--only" => a.only = val().split(',').map(str::to_string).collect(),
            "--quick" => a.quick = true,
            "--frame-times" => a.frame_times = true,
            "--interpolation" => a.interpolation = val(),
            "--out" => a.out = val().into(),
            "--docs" => a.docs = Some(val().into()),
            "--gltfpack-args" => a.pack_args = val().split_whitespace().map(String::from).collect(),
            _ => panic!("unknown argument {x}"),
        }
    }
    a
}

/// One conversion of the sweep.
#[derive(Debug, Clone)]
pub enum Setting {
    /// `-vp N`, and whether `-af 0` keeps the source's keys (gltfpack resamples at 30 Hz by default).
    Gltfpack(u32, bool),
    Sac(String, Vec<String>),
}

impl Setting {
    pub fn tool(&self) -> &'static str {
        match self {
            Setting::Gltfpack(..) => "gltfpack",
            Setting::Sac(..) => "gltf-sac",
        }
    }

    pub fn label(&self) -> String {
        match self {
            Setting::Gltfpack(vp, false) => format!("-cc -vp {vp}"),
            Setting::Gltfpack(vp, true) => format!("-cc -af 0 -vp {vp}"),
            Setting::Sac(l, _) => l.clone(),
        }
    }

    fn file(&self) -> String {
        match self {
            Setting::Gltfpack(vp, keys) => {
                format!("gltfpack-vp{vp}{}.glb", if *keys { "-af0" } else { "" })
            }
            Setting::Sac(l, _) => format!(
                "sac{}.glb",
                l.replace(|c: char| !c.is_ascii_alphanumeric() && c != '.', "_")
            ),
        }
    }
}

fn settings(quick: bool) -> Vec<Setting> {
    let vps: &[u32] = if quick {
        &[10, 11]
    } else {
        &[8, 10, 11, 12, 14]
    };
    let steds: &[&str] = if quick {
        &["0.02", "0.04"]
    } else {
        &["0.02", "0.03", "0.04", "0.05"]
    };
    let mut s: Vec<Setting> = vps.iter().map(|&v| Setting::Gltfpack(v, false)).collect();
    s.extend([10, 11].map(|v| Setting::Gltfpack(v, true)));
    if !quick {
        for q in ["low", "medium", "high"] {
            s.push(Setting::Sac(format!("-q {q}"), vec!["-q".into(), q.into()]));
        }
        // the asset in its source form where that is smaller (the others: the same files)
        for q in ["low", "medium"] {
            let args = ["-q", q, "--bake", "auto"].map(String::from).to_vec();
            s.push(Setting::Sac(format!("-q {q} --bake auto"), args));
        }
    }
    for x in steds {
        s.push(Setting::Sac(
            format!("--max-sted {x} --max-error 0.01"),
            ["--max-sted", x, "--max-error", "0.01"]
                .map(String::from)
                .to_vec(),
        ));
    }
    s
}

/// The assets: samples/*.glb, then every .glb / .gltf one level under data/khronos, data/threejs.
fn assets(data: &Path) -> Vec<PathBuf> {
    let files = |dir: &Path| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
            .map(|r| r.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        v.sort();
        v
    };
    let is_gltf = |p: &PathBuf| {
        p.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"))
    };
    let mut out: Vec<PathBuf> = files(&sac_bench::workspace_root().join("samples"))
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "glb"))
        .collect();
    for d in ["khronos", "threejs"] {
        if !data.join(d).is_dir() {
            eprintln!("SKIPPED: {} not found", data.join(d).display());
        }
        for sub in files(&data.join(d)).into_iter().filter(|p| p.is_dir()) {
            out.extend(files(&sub).into_iter().filter(is_gltf));
        }
    }
    out
}

/// A source asset ready to compare against: its welded poses and the request to play outputs.
pub struct Source {
    pub name: String,
    pub path: PathBuf,
    pub bytes: u64,
    pub reference: Trajectories,
    pub clips: Vec<ClipReference>,
    /// The player's request for an output (clips by name, every mesh).
    pub request: Value,
    pub frames: Vec<usize>,
}

/// The source's key or frame times of a clip: its key times when they are uniform, else about
/// 30 per second from 0 to the last key ([`bake::frame_times`]: no resampling of sparse keys).
fn key_times(doc: &Document, index: usize) -> Result<Vec<f64>, String> {
    let anim = doc.animation(index).map_err(|e| e.to_string())?;
    Ok(bake::frame_times(&anim, 30.0).1)
}

/// Bake the source to find the clips and instances gltf-sac codes, play it, and weld.
/// `Ok(None)`: no animation deforms a mesh.
fn prepare(a: &Args, path: &Path, work: &Path) -> Result<Option<Source>, String> {
    let name = path.file_stem().unwrap().to_string_lossy().to_string();
    let doc = Document::open(path).map_err(|e| e.to_string())?;
    let opts = gltf_sac::convert::conversion_bake_options(30.0);
    let baked: Vec<_> = bake::bake_with(&doc, &opts)
        .map_err(|e| e.to_string())?
        .into_iter()
        .filter(|c| c.animation.is_some() && !c.streams.is_empty())
        .collect();
    if baked.is_empty() {
        return Ok(None);
    }
    let instances: Vec<(usize, usize, usize)> = baked
        .iter()
        .flat_map(|c| c.streams.iter().map(|s| (s.node, s.mesh, s.primitive)))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut clips_req = Vec::new();
    for c in &baked {
        let times = if a.frame_times {
            c.times.clone()
        } else {
            key_times(&doc, c.animation.unwrap())?
        };
        let times: Vec<f64> = times.into_iter().map(|t| t + TIME_NUDGE).collect();
        clips_req.push(json!({"index": c.animation, "name": c.name, "times": times}));
    }
    let frames: Vec<usize> = clips_req
        .iter()
        .map(|c| c["times"].as_array().map_or(0, |t| t.len()))
        .collect();
    let streams: Vec<Value> = instances
        .iter()
        .map(|&(node, mesh, primitive)| json!({"node": node, "mesh": mesh, "primitive": primitive}))
        .collect();
    let src_req = json!({"clips": clips_req, "byName": false, "streams": streams});
    let played = play(path, &src_req, &frames, &work.join("source"))?;
    let (reference, clips) = weld_reference(&doc, &instances, &baked, &played)?;
    let request = json!({"clips": clips_req, "byName": true, "interpolation": a.interpolation});
    Ok(Some(Source {
        name,
        path: path.to_path_buf(),
        bytes: std::fs::metadata(path).map_or(0, |m| m.len()),
        reference,
        clips,
        request,
        frames,
    }))
}

type Played = Vec<gc::PlayedClip>;

/// The source's welded trajectories over all clips, and each clip's vertices and triangles.
fn weld_reference(
    doc: &Document,
    instances: &[(usize, usize, usize)],
    baked: &[bake::BakedClip],
    played: &Played,
) -> Result<(Trajectories, Vec<ClipReference>), String> {
    let mut reps = Vec::new(); // per instance: (offset in the played frame, representatives)
    let mut tris = Vec::new();
    let mut at = 0usize;
    for &(_, mesh, prim) in instances {
        let data = doc.primitive(mesh, prim).map_err(|e| e.to_string())?;
        let w = weld::weld(&data);
        tris.push(w.codec_triangles(&data.triangles));
        reps.push((at, w.representative.clone()));
        at += data.positions.len();
    }
    let total_frames: usize = played.iter().map(|p| p.1.len()).sum();
    let n: usize = reps.iter().map(|r| r.1.len()).sum();
    let mut reference = Trajectories::zeros(n, total_frames);
    let mut f0 = 0;
    for (objects, frames) in played {
        let counts: usize = objects.iter().map(|o| o.count).sum();
        if counts != at {
            return Err(format!(
                "source played {counts} vertices, its primitives have {at}"
            ));
        }
        for (f, fr) in frames.iter().enumerate() {
            let mut v = 0;
            for (off, rep) in &reps {
                for &r in rep {
                    reference.set(v, f0 + f, fr[off + r as usize]);
                    v += 1;
                }
            }
        }
        f0 += frames.len();
    }
    let mut clips = Vec::new();
    let mut f0 = 0;
    for (c, (_, frames)) in baked.iter().zip(played) {
        let mut vertices = Vec::new();
        let mut triangles = Vec::new();
        let mut base = 0usize;
        for (k, inst) in instances.iter().enumerate() {
            let deformed = c
                .streams
                .iter()
                .any(|s| (s.node, s.mesh, s.primitive) == *inst);
            if deformed {
                let local = vertices.len() as u32;
                vertices.extend(base..base + reps[k].1.len());
                triangles.extend(tris[k].iter().map(|t| t.map(|i| i + local)));
            }
            base += reps[k].1.len();
        }
        clips.push(ClipReference {
            name: c.name.clone(),
            vertices,
            triangles,
            frames: f0..f0 + frames.len(),
        });
        f0 += frames.len();
    }
    Ok((reference, clips))
}

/// Play `file` with tools/gltf_compare_play.mjs; `frames[c]`: times asked for in clip c.
fn play(file: &Path, request: &Value, frames: &[usize], stem: &Path) -> Result<Played, String> {
    let req = stem.with_extension("request.json");
    let bin = stem.with_extension("f32");
    std::fs::write(&req, request.to_string()).map_err(|e| e.to_string())?;
    let script = sac_bench::workspace_root().join("tools/gltf_compare_play.mjs");
    let o = Command::new("node")
        .arg(script)
        .arg(file)
        .arg(&req)
        .arg(&bin)
        .output()
        .map_err(|e| format!("node: {e}"))?;
    if !o.status.success() {
        return Err(format!(
            "three.js could not play {}: {}",
            file.display(),
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    let header: Value = serde_json::from_slice(&o.stdout).map_err(|e| e.to_string())?;
    for (c, h) in header["clips"].as_array().into_iter().flatten().enumerate() {
        if h["animations"].as_u64() == Some(0) {
            return Err(format!("{}: no animation for clip {c}", file.display()));
        }
    }
    let data = std::fs::read(&bin).map_err(|e| e.to_string())?;
    let _ = std::fs::remove_file(&bin);
    gc::read_poses(&header, &data, frames).map_err(|e| e.to_string())
}

/// One measured output.
pub struct Point {
    pub setting: Setting,
    pub bytes: u64,
    pub worst: Distortion,
    pub clips: Vec<ClipFigures>,
    /// gltf-sac's complaint when a request was not met (it still writes the closest file).
    pub note: String,
}

/// Play `file` as an output of `src` and measure every clip (the player's files at `stem`.*).
fn measure_file(src: &Source, file: &Path, stem: &Path) -> Result<Vec<ClipFigures>, String> {
    let played = play(file, &src.request, &src.frames, stem)?;
    let traj = gc::concat_clips(&played.into_iter().map(|p| p.1).collect::<Vec<_>>())
        .ok_or("the output's clips show different vertex counts")?;
    gc::measure(&src.reference, &src.clips, &traj).map_err(|e| e.to_string())
}

/// Convert the source with one setting, play the output and measure it.
fn run(a: &Args, src: &Source, s: &Setting, work: &Path) -> Result<Point, String> {
    let out = work.join(s.file());
    let mut cmd = match s {
        Setting::Gltfpack(vp, keys) => {
            let mut c = Command::new(&a.pack);
            c.arg("-i").arg(&src.path).arg("-o").arg(&out);
            c.args(["-cc", "-vp", &vp.to_string()]).args(&a.pack_args);
            if *keys {
                c.args(["-af", "0"]);
            }
            c
        }
        Setting::Sac(_, extra) => {
            let mut c = Command::new(&a.sac);
            c.arg(&src.path).arg(&out).args(extra);
            c
        }
    };
    let _ = std::fs::remove_file(&out);
    let o = cmd.output().map_err(|e| format!("{}: {e}", s.tool()))?;
    let stderr = String::from_utf8_lossy(&o.stderr).to_string();
    // gltf-sac writes the closest file and exits 1 when a request is out of reach
    let kept = matches!(s, Setting::Sac(..)) && out.is_file();
    if !(o.status.success() || kept) {
        return Err(format!(
            "{} {} failed: {}",
            s.tool(),
            s.label(),
            stderr.trim()
        ));
    }
    let note = if o.status.success() {
        String::new()
    } else {
        let line = stderr.lines().rfind(|l| !l.trim().is_empty()).unwrap_or("");
        format!("exit {}: {}", o.status.code().unwrap_or(-1), line.trim())
    };
    let clips = measure_file(src, &out, &out.with_extension(""))?;
    Ok(Point {
        setting: s.clone(),
        bytes: std::fs::metadata(&out).map_err(|e| e.to_string())?.len(),
        worst: gc::worst(&clips),
        clips,
        note,
    })
}

/// One asset's results.
pub struct AssetResult {
    pub name: String,
    pub source_bytes: u64,
    pub vertices: usize,
    pub frames: usize,
    pub clips: usize,
    pub points: Vec<Point>,
    pub failures: Vec<String>,
    pub seconds: f64,
    /// The source played as an output of itself (all figures 0 when the matching finds every
    /// vertex): the pipeline's own check.
    pub self_check: Result<Distortion, String>,
}

fn main() {
    let a = args();
    let mut results = Vec::new();
    let mut skipped = Vec::new();
    for path in assets(&a.data) {
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        if !a.only.is_empty() && !a.only.iter().any(|o| o.eq_ignore_ascii_case(&name)) {
            continue;
        }
        let t0 = std::time::Instant::now();
        let work = a.out.join(&name);
        std::fs::create_dir_all(&work).expect("work dir");
        let src = match prepare(&a, &path, &work) {
            Ok(Some(s)) => s,
            Ok(None) => {
                eprintln!("{name}: no animation deforms a mesh, skipped");
                skipped.push(name);
                continue;
            }
            Err(e) => panic!("{name}: {e}"),
        };
        let mut r = AssetResult {
            name: name.clone(),
            source_bytes: src.bytes,
            vertices: src.reference.vertices,
            frames: src.reference.frames,
            clips: src.clips.len(),
            points: Vec::new(),
            failures: Vec::new(),
            seconds: 0.0,
            self_check: measure_file(&src, &src.path, &work.join("self")).map(|c| gc::worst(&c)),
        };
        for s in settings(a.quick) {
            match run(&a, &src, &s, &work) {
                Ok(p) => {
                    eprintln!(
                        "{name} {} {}: {} bytes, STED {:.4}, KG {:.3} %, max err {:.4}{}",
                        s.tool(),
                        s.label(),
                        p.bytes,
                        p.worst.sted,
                        p.worst.kg,
                        p.worst.max_error,
                        if p.note.is_empty() {
                            String::new()
                        } else {
                            format!(" ({})", p.note)
                        }
                    );
                    r.points.push(p);
                }
                Err(e) => {
                    eprintln!("{name}: {e}");
                    r.failures.push(e);
                }
            }
        }
        r.seconds = t0.elapsed().as_secs_f64();
        eprintln!("{name}: {:.0} s", r.seconds);
        results.push(r);
    }
    let summary = report::summary(&results, false);
    let keys = report::summary(&results, true);
    let full = report::full(&results, &skipped);
    println!("{summary}\n{keys}\n{full}");
    if let Some(docs) = &a.docs {
        std::fs::create_dir_all(docs).expect("docs dir");
        let md = report::document(&summary, &keys, &full);
        std::fs::write(docs.join("gltf-compare.md"), md).expect("write gltf-compare.md");
        for r in &results {
            let p = docs.join(format!("gltf-compare-{}.svg", r.name));
            if let Err(e) = report::chart(r, &p) {
                eprintln!("{}: {e}", r.name);
            }
        }
    }
}
