//! Rate–distortion benchmark: SAC against shape-space PCA, trajectory PCA and gltfpack on the
//! same frames, with the same metrics (bench/src/bench.rs).
//!
//!     sac-bench [--data DIR] [--only NAME]... [--out DIR] [--quick] [--frames N]
//!               [--no-gltfpack] [--from-json] [--sac-only | --layer-coding-only]
//!
//! Sequences: `DIR/<name>/<name>.ref.obj` + `<name>.pc2` for the names given with --only
//! (default: chicken-crossing, dance, cow, horse-collapse), or the bundled `samples/` when
//! --data is `samples`. Writes `OUT/rd.md` (targets and each codec's bpvf–STED front), `OUT/rd-all.md` (every point), `OUT/<name>-kg.svg`,
//! `OUT/<name>-sted.svg` and `OUT/<name>.json` (the measured points; --from-json redraws the
//! report from them without measuring again; --sac-only measures SAC again and keeps the other
//! codecs' points from the JSON, --layer-coding-only the same for trajectory PCA coded like
//! SAC's layer). With `SAC_BENCH_KEEP` set, gltfpack's files stay
//! in `OUT/gltfpack-<name>/` (`all-N.glb` plain, `all-N-cc.glb` with -cc, for
//! tools/gltfpack_cc_check.mjs).

use gltf_sac::input::{self, Sequence};
use sac_bench::bench::{self, Codec, Grid, SequenceResult};
use sac_bench::{gltfpack, workspace_root, BenchError};
use std::error::Error;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const DEFAULT: [&str; 4] = ["chicken-crossing", "dance", "cow", "horse-collapse"];

struct Args {
    data: PathBuf,
    only: Vec<String>,
    out: PathBuf,
    quick: bool,
    frames: Option<usize>,
    gltfpack: bool,
    from_json: bool,
    /// Measure only this codec and keep every other codec's points from the JSON
    /// (--sac-only, --layer-coding-only).
    only_codec: Option<Codec>,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        data: sac_testdata::root().join("sequences"),
        only: Vec::new(),
        out: PathBuf::from("rd-out"),
        quick: false,
        frames: None,
        gltfpack: true,
        from_json: false,
        only_codec: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(x) = it.next() {
        let mut val = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match x.as_str() {
            "--data" => a.data = PathBuf::from(val("--data")?),
            "--only" => a.only.push(val("--only")?),
            "--out" => a.out = PathBuf::from(val("--out")?),
            "--frames" => {
                let v = val("--frames")?;
                a.frames = Some(
                    v.parse()
                        .map_err(|_| format!("--frames {v}: not a count"))?,
                )
            }
            "--quick" => a.quick = true,
            "--no-gltfpack" => a.gltfpack = false,
            "--from-json" => a.from_json = true,
            "--sac-only" => a.only_codec = Some(Codec::Sac),
            "--layer-coding-only" => a.only_codec = Some(Codec::TrajectoryPcaPredicted),
            "-h" | "--help" => {
                println!("sac-bench [--data DIR|samples] [--only NAME]... [--out DIR] [--quick] [--frames N] [--no-gltfpack] [--from-json] [--sac-only | --layer-coding-only]");
                std::process::exit(0);
            }
            _ => return Err(format!("unknown argument {x} (see --help)")),
        }
    }
    Ok(a)
}

/// Loads one sequence when called (so only one is in memory at a time).
type Loader = Box<dyn Fn() -> Result<Sequence, Box<dyn Error>>>;

/// The sequences to measure: (name, loader).
fn sequences(a: &Args) -> Result<Vec<(String, Loader)>, Box<dyn Error>> {
    let repo = workspace_root();
    if a.data.as_os_str() == "samples" {
        let names: Vec<String> = if a.only.is_empty() {
            vec!["twist".into(), "wave".into()]
        } else {
            a.only.clone()
        };
        return Ok(names
            .into_iter()
            .map(|n| {
                let dir = repo.join("samples");
                let (mesh, cache) = match n.as_str() {
                    "twist" => (dir.join("twist.obj"), dir.join("twist.pc2")),
                    _ => (dir.join(format!("{n}.obj")), dir.join(format!("{n}.mdd"))),
                };
                let f: Loader =
                    Box::new(move || Ok(input::load(Some(&mesh), &cache.to_string_lossy())?));
                (n, f)
            })
            .collect());
    }
    if !a.data.exists() {
        return Err(format!(
            "{} not found (give --data DIR, or --data samples for the bundled samples)",
            a.data.display()
        )
        .into());
    }
    let names: Vec<String> = if a.only.is_empty() {
        DEFAULT.iter().map(|s| s.to_string()).collect()
    } else {
        a.only.clone()
    };
    Ok(names
        .into_iter()
        .map(|n| {
            let dir = a.data.join(&n);
            let nn = n.clone();
            let f: Loader = Box::new(move || {
                let mut s = input::load(
                    Some(&dir.join(format!("{nn}.ref.obj"))),
                    &dir.join(format!("{nn}.pc2")).to_string_lossy(),
                )?;
                s.name = nn.clone();
                Ok(s)
            });
            (n, f)
        })
        .collect())
}

fn run(a: &Args) -> Result<(), Box<dyn Error>> {
    std::fs::create_dir_all(&a.out).map_err(BenchError::io(&a.out))?;
    let repo = workspace_root();
    let gp = if a.gltfpack && !a.from_json {
        let g = gltfpack::find(&repo);
        if g.is_none() {
            eprintln!("sac-bench: gltfpack not found (npm ci, or set GLTFPACK); leaving it out");
        }
        g
    } else {
        None
    };
    let mut grid = if a.quick { Grid::quick() } else { Grid::full() };
    if let Some(only) = a.only_codec {
        if only != Codec::Sac {
            grid.sac.clear();
            grid.sac_requests.clear();
        }
        grid.shape_k.clear();
        grid.trajectory_k.clear();
        grid.gltfpack_vp.clear();
        if only != Codec::TrajectoryPcaPredicted {
            grid.trajectory_predicted_k.clear();
        }
    }
    let mut results = Vec::new();
    for (name, load) in sequences(a)? {
        let json = a.out.join(format!("{name}.json"));
        let r: SequenceResult = if a.from_json {
            let t = std::fs::read_to_string(&json).map_err(BenchError::io(&json))?;
            serde_json::from_str(&t).map_err(|e| format!("{}: {e}", json.display()))?
        } else {
            let mut seq = load()?;
            let keep = a.frames.or(a.quick.then_some(30));
            if let Some(k) = keep {
                seq.frames.truncate(k.max(2));
            }
            eprintln!(
                "{name}: {} frames, {} vertices",
                seq.frames.len(),
                seq.vertex_count()
            );
            let mut r = bench::sweep(&seq, &grid, gp.as_deref(), &a.out, |p| {
                eprintln!(
                    "  {:<15} {:<40} {:>7.3} bpvf  KG {:>7.3} %  STED {:.4}  ({:.1} s)",
                    p.codec.name(),
                    p.setting,
                    p.bpvf,
                    p.kg,
                    p.sted,
                    p.seconds
                )
            })?;
            if let Some(only) = a.only_codec {
                // the other codecs' points from the last full run
                let t = std::fs::read_to_string(&json).map_err(|e| {
                    format!(
                        "{} (--sac-only and --layer-coding-only need a full run's points): {e}",
                        json.display()
                    )
                })?;
                let old: SequenceResult =
                    serde_json::from_str(&t).map_err(|e| format!("{}: {e}", json.display()))?;
                r.points
                    .extend(old.points.into_iter().filter(|p| p.codec != only));
            }
            let t = serde_json::to_string_pretty(&r)?;
            std::fs::write(&json, t).map_err(BenchError::io(&json))?;
            r
        };
        for p in bench::write_charts(&r, &a.out)? {
            eprintln!("wrote {}", p.display());
        }
        results.push(r);
    }
    for (file, all) in [("rd.md", false), ("rd-all.md", true)] {
        let md = a.out.join(file);
        write(&md, &bench::markdown(&results, all))?;
        eprintln!("wrote {}", md.display());
    }
    Ok(())
}

fn write(p: &Path, s: &str) -> Result<(), BenchError> {
    std::fs::write(p, s).map_err(BenchError::io(p))
}

fn main() -> ExitCode {
    match parse().map_err(Into::into).and_then(|a| run(&a)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sac-bench: {e}");
            ExitCode::FAILURE
        }
    }
}
