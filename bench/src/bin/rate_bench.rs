//! Rate control over the classic sequences: for every sequence and request, what the search
//! chose, the figures it achieved and how long it took (BENCHMARKS.md, "Rate control").
//!
//!     cargo run --release -p sac-bench --bin rate_bench -- [--data DIR] [--only dance]
//!         [--requests sted=0.04,kg=1,bpvf=0.5] [--verbose]
//!
//! Every chosen stream is decoded again with the decoder and measured: the figures must equal
//! the trial's (the encoder's restored frames are the decoder's output), else it panics.

use sac_bench::process;
use sac_bench::requests::parse_requests;

use gltf_sac::encode::EncoderOptions;
use gltf_sac::input;
use gltf_sac::metrics;
use gltf_sac::rate::{search, Outcome, SearchOptions};
use sac_decoder::stream::Decoder;

fn main() {
    let mut data = sac_testdata::root().join("sequences");
    let mut only: Option<String> = None;
    let mut requests = parse_requests("sted=0.04,sted=0.02,kg=2,kg=1,bpvf=0.5,bpvf=1,bpvf=2");
    let mut verbose = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--data" => data = args.next().expect("--data DIR").into(),
            "--only" => only = args.next(),
            "--requests" => requests = parse_requests(&args.next().expect("--requests LIST")),
            "--verbose" => verbose = true,
            _ => panic!("unknown argument {a}"),
        }
    }
    if !data.is_dir() {
        eprintln!("{}: not found, nothing to measure", data.display());
        return;
    }
    let names = ["chicken-crossing", "dance", "cow", "horse-collapse"];
    println!("| sequence | request | outcome | chosen | bpvf | KG % | STED | max err | corrected | trials | wall s | CPU s |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for name in names {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let dir = data.join(name);
        let mesh = dir.join(format!("{name}.ref.obj"));
        let pc2 = dir.join(format!("{name}.pc2"));
        let seq = input::load(Some(&mesh), pc2.to_str().expect("utf-8 path")).expect("load");
        let topo = metrics::StedTopology::new(seq.frames[0].len(), &seq.triangles);
        for &req in &requests {
            let cpu0 = process::process_cpu_seconds();
            let rc = search(
                &seq,
                req,
                &EncoderOptions::default(),
                &SearchOptions::for_request(&req),
                |t| {
                    if verbose {
                        eprintln!(
                            "  {name} {req:?}: {}: {:.3} bpvf KG {:.3} STED {:.4} ({:.1} s)",
                            t.settings(),
                            t.bpvf,
                            t.distortion.kg,
                            t.distortion.sted,
                            t.seconds
                        );
                    }
                },
            )
            .expect("search");
            let cpu = process::process_cpu_seconds() - cpu0;
            let t = rc.trial();
            // the claim the search rests on: decoding the chosen stream gives the same figures
            let mut dec = Decoder::from_parts(&rc.encoded.bytes, &seq.frames[0], &seq.triangles)
                .expect("open");
            let frames = dec.decode_all().expect("decode");
            let d = metrics::distortion_with(&topo, &seq.frames, &frames);
            assert_eq!(
                d, t.distortion,
                "{name}: decoded figures differ from the trial's"
            );
            let outcome = match rc.outcome {
                Outcome::Met => "met",
                Outcome::BetterThanRequested => "better than requested",
                Outcome::Unreachable => "**unreachable**",
                Outcome::RateTooLow => "**rate too low**",
                Outcome::QualitySaturated => "**quality saturated**",
            };
            println!(
                "| {name} | {} {} | {outcome} | {} | {:.3} | {:.3} | {:.4} | {:.4} | {:.1} % | {} | {:.1} | {:.1} |",
                req.name(),
                req.value(),
                t.settings(),
                t.bpvf,
                t.distortion.kg,
                t.distortion.sted,
                t.distortion.max_error,
                100.0 * t.corrected as f64
                    / (seq.frames[0].len() * (seq.frames.len() - 1)) as f64,
                rc.trials.len(),
                rc.seconds,
                cpu
            );
        }
    }
}
