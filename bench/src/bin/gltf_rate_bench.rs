//! Rate control on glTF assets: for every asset, request and stream, what the search chose,
//! the figures it achieved and how long it took (BENCHMARKS.md, "Rate control for glTF input").
//!
//!     cargo run --release -p sac-bench --bin gltf_rate_bench -- [--data DIR]
//!         [--assets khronos/fox/Fox.glb,...] [--requests sted=0.06,sted=0.04,sted=0.025,sted=0.01]
//!
//! Each conversion is written, decoded again and measured the way `gltf-sac verify` does (the
//! source baked again, every stream compared on its glTF vertices): the figures must equal the
//! chosen trial's, else it panics. Streams coded nearly exactly (STED below 1/1000 of the
//! request: every part moves rigidly) are counted per asset, not listed.

use sac_bench::process;
use sac_bench::requests::parse_requests;
use std::path::PathBuf;

use gltf_sac::bake::Document;
use gltf_sac::convert::{self, ConvertOptions, RateOptions};
use gltf_sac::rate::{Outcome, Request};
use gltf_sac::verify;

/// The preset whose STED a request is, if any: the search here holds every request to the
/// library's default bound (3 %), not the preset's own.
fn preset(r: Request) -> &'static str {
    let Request::MaxSted(x) = r else { return "" };
    [
        (0.06, " (-q low's STED)"),
        (0.04, " (-q medium's STED)"),
        (0.025, " (-q high's STED)"),
    ]
    .iter()
    .find(|p| p.0 == x)
    .map_or("", |p| p.1)
}

/// The command line: data root, assets under it, requests.
fn args() -> (PathBuf, Vec<String>, Vec<Request>) {
    let mut data = sac_testdata::root();
    let mut assets: Vec<String> = [
        "khronos/cesium-man/CesiumMan.glb",
        "khronos/fox/Fox.glb",
        "khronos/rigged-figure/RiggedFigure.glb",
        "khronos/rigged-simple/RiggedSimple.glb",
        "khronos/simple-skin/SimpleSkin.gltf",
        "khronos/animated-morph-sphere/AnimatedMorphSphere.glb",
        "threejs/horse/Horse.glb",
        "threejs/robot-expressive/RobotExpressive.glb",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut requests = parse_requests("sted=0.06,sted=0.04,sted=0.025,sted=0.01");
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--data" => data = args.next().expect("--data DIR").into(),
            "--assets" => {
                assets = args
                    .next()
                    .expect("--assets LIST")
                    .split(',')
                    .map(str::to_string)
                    .collect()
            }
            "--requests" => requests = parse_requests(&args.next().expect("--requests LIST")),
            _ => panic!("unknown argument {a}"),
        }
    }
    (data, assets, requests)
}

fn main() {
    let (data, assets, requests) = args();
    let out_dir = std::env::temp_dir().join(format!("gltf-rate-bench-{}", std::process::id()));
    std::fs::create_dir_all(&out_dir).expect("temp dir");
    let mut totals = Vec::new();
    println!("| asset | clip | node | vertices (codec / glTF) | frames | request | outcome | STED | KG % | bpvf | chosen | trials | s |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for asset in &assets {
        let path = data.join(asset);
        if !path.is_file() {
            eprintln!("SKIPPED: {} not found", path.display());
            continue;
        }
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let doc = Document::open(&path).expect("open");
        for &req in &requests {
            let opts = ConvertOptions {
                rate: Some(RateOptions::new(req)),
                ..Default::default()
            };
            let (cpu0, t0) = (process::process_cpu_seconds(), std::time::Instant::now());
            let c = convert::convert(&doc, path.parent(), &opts, |_, _, _, _| {}).expect("convert");
            let (cpu, wall) = (
                process::process_cpu_seconds() - cpu0,
                t0.elapsed().as_secs_f64(),
            );
            let out = out_dir.join(format!("{name}.glb"));
            std::fs::write(
                &out,
                gltf_sac::container::encode_glb(&c.json, &c.bin).unwrap(),
            )
            .expect("write");
            // what `verify` measures: the source baked again, each stream on its glTF vertices
            let file = verify::decode_file(&out).expect("decode");
            let originals = verify::gltf_originals(&path, &file).expect("originals");
            let (mut exact, mut unmet) = (0, 0);
            for ((e, clip), orig) in c.encoded.iter().zip(&file.clips).zip(&originals) {
                let r = e.rate.as_ref().expect("rate summary");
                let t = r.trial();
                let v = verify::report(orig, clip, file.file_bytes).expect("report");
                assert!(
                    v.sted == t.distortion.sted && v.kg == t.distortion.kg && v.bpvf == t.bpvf,
                    "{name} {:?} node {}: verify {v:?} vs trial {t:?}",
                    e.clip,
                    e.node
                );
                if !matches!(r.outcome, Outcome::Met | Outcome::BetterThanRequested) {
                    unmet += 1;
                }
                if r.achieved() < 1e-3 * req.value() && r.outcome != Outcome::Met {
                    exact += 1;
                    continue;
                }
                let outcome = match r.outcome {
                    Outcome::Met => "met",
                    Outcome::BetterThanRequested => "better",
                    Outcome::Unreachable => "**unreachable**",
                    Outcome::RateTooLow => "**rate too low**",
                    Outcome::QualitySaturated => "**quality saturated**",
                    Outcome::BoundMissed => "**bound missed**",
                };
                println!(
                    "| {name} | {} | {} | {} / {} | {} | {} {}{} | {outcome} | {:.4} | {:.2} | {:.3} | {} | {} | {:.2} |",
                    e.clip,
                    e.node,
                    e.codec_vertices,
                    e.gltf_vertices,
                    e.frames,
                    req.name(),
                    req.value(),
                    preset(req),
                    t.distortion.sted,
                    t.distortion.kg,
                    t.bpvf,
                    t.settings(),
                    r.trials.len(),
                    r.seconds,
                );
            }
            totals.push(format!(
                "| {name} | {} {}{} | {} | {exact} | {unmet} | {} | {:.1} | {:.1} |",
                req.name(),
                req.value(),
                preset(req),
                c.encoded.len(),
                file.file_bytes,
                wall,
                cpu
            ));
        }
    }
    println!();
    println!("| asset | request | streams | coded nearly exactly (not listed) | unmet | file bytes | wall s | CPU s |");
    println!("|---|---|---|---|---|---|---|---|");
    for t in totals {
        println!("{t}");
    }
    let _ = std::fs::remove_dir_all(&out_dir);
}
