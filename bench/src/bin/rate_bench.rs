//! Rate control over the classic sequences: for every sequence and request, what the search
//! chose, the figures it achieved, how long it took, and its CPU time over that of one
//! default encode of the sequence in the same run (BENCHMARKS.md, "Rate control").
//!
//!     cargo run --release -p sac-bench --bin rate_bench -- [--data DIR] [--only dance]
//!         [--requests sted=0.04,kg=1,bpvf=0.5,q=medium] [--search fast|exhaustive|both]
//!         [--verbose]
//!
//! Each request is held to its worst-error bound (a preset's, else 0.03 of the diagonal, as
//! the CLI does). With `--search both` each row gives the fast search's bpvf over the
//! exhaustive search's. Every chosen stream is decoded again with the decoder and measured:
//! the figures must equal the trial's (the encoder's restored frames are the decoder's
//! output), else it panics.

use sac_bench::process;
use sac_bench::requests::{parse_asks, Ask};

use gltf_sac::encode::{encode, EncoderOptions};
use gltf_sac::input::{self, Sequence};
use gltf_sac::metrics;
use gltf_sac::rate::{search, Outcome, RateControlled, SearchMethod, SearchOptions};
use sac_decoder::stream::Decoder;

/// One search of `ask` on `seq`, its CPU seconds (all threads).
fn run(seq: &Sequence, ask: &Ask, method: SearchMethod, verbose: bool) -> (RateControlled, f64) {
    let cpu0 = process::process_cpu_seconds();
    let opts = SearchOptions {
        method,
        max_error_bound: Some(ask.bound),
        ..SearchOptions::for_request(&ask.request)
    };
    let rc = search(seq, ask.request, &EncoderOptions::default(), &opts, |t| {
        if verbose {
            eprintln!(
                "  {} {}: {}: {:.3} bpvf KG {:.3} STED {:.4} max {:.4} ({:.2} s)",
                seq.name,
                ask.label(),
                t.settings(),
                t.bpvf,
                t.distortion.kg,
                t.distortion.sted,
                t.distortion.max_error,
                t.seconds
            );
        }
    })
    .expect("search");
    (rc, process::process_cpu_seconds() - cpu0)
}

fn outcome_text(o: Outcome) -> &'static str {
    match o {
        Outcome::Met => "met",
        Outcome::BetterThanRequested => "better than requested",
        Outcome::Unreachable => "**unreachable**",
        Outcome::RateTooLow => "**rate too low**",
        Outcome::QualitySaturated => "**quality saturated**",
        Outcome::BoundMissed => "**bound missed**",
    }
}

fn main() {
    let mut data = sac_testdata::root().join("sequences");
    let mut only: Option<String> = None;
    let mut asks =
        parse_asks("q=low,q=medium,q=high,sted=0.04,sted=0.02,kg=2,kg=1,bpvf=0.5,bpvf=1,bpvf=2");
    let mut methods = vec![SearchMethod::Fast];
    let mut verbose = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--data" => data = args.next().expect("--data DIR").into(),
            "--only" => only = args.next(),
            "--requests" => asks = parse_asks(&args.next().expect("--requests LIST")),
            "--search" => {
                methods = match args.next().as_deref() {
                    Some("fast") => vec![SearchMethod::Fast],
                    Some("exhaustive") => vec![SearchMethod::Exhaustive],
                    Some("both") => vec![SearchMethod::Fast, SearchMethod::Exhaustive],
                    _ => panic!("--search fast|exhaustive|both"),
                }
            }
            "--verbose" => verbose = true,
            _ => panic!("unknown argument {a}"),
        }
    }
    if !data.is_dir() {
        eprintln!("{}: not found, nothing to measure", data.display());
        return;
    }
    let names = ["chicken-crossing", "dance", "cow", "horse-collapse"];
    println!("| sequence | request | bound | search | outcome | chosen | bpvf | KG % | STED | max err | trials | CPU s | × default encode | bpvf / exhaustive |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for name in names {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let dir = data.join(name);
        let mesh = dir.join(format!("{name}.ref.obj"));
        let pc2 = dir.join(format!("{name}.pc2"));
        let seq = input::load(Some(&mesh), pc2.to_str().expect("utf-8 path")).expect("load");
        let topo = metrics::StedTopology::new(seq.frames[0].len(), &seq.triangles);
        let cpu0 = process::process_cpu_seconds();
        encode(&seq, &EncoderOptions::default(), |_, _| {}).expect("default encode");
        let default_cpu = process::process_cpu_seconds() - cpu0;
        eprintln!("{name}: one default encode {default_cpu:.2} s CPU");
        for ask in &asks {
            let runs: Vec<(SearchMethod, RateControlled, f64)> = methods
                .iter()
                .map(|&m| {
                    let (rc, cpu) = run(&seq, ask, m, verbose);
                    (m, rc, cpu)
                })
                .collect();
            let exhaustive = runs
                .iter()
                .find(|r| r.0 == SearchMethod::Exhaustive)
                .map(|r| r.1.trial().bpvf);
            for (m, rc, cpu) in &runs {
                let t = rc.trial();
                // the claim the search rests on: decoding the chosen stream gives the same figures
                let mut dec =
                    Decoder::from_parts(&rc.encoded.bytes, &seq.frames[0], &seq.triangles)
                        .expect("open");
                let frames = dec.decode_all().expect("decode");
                let d = metrics::distortion_with(&topo, &seq.frames, &frames);
                assert_eq!(
                    d, t.distortion,
                    "{name}: decoded figures differ from the trial's"
                );
                println!(
                    "| {name} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.4} | {:.4} | {} | {:.1} | {:.2} | {} |",
                    ask.label(),
                    ask.bound,
                    match m {
                        SearchMethod::Fast => "fast",
                        SearchMethod::Exhaustive => "exhaustive",
                    },
                    outcome_text(rc.outcome),
                    t.settings(),
                    t.bpvf,
                    t.distortion.kg,
                    t.distortion.sted,
                    t.distortion.max_error,
                    rc.trials.len(),
                    cpu,
                    cpu / default_cpu,
                    exhaustive.map_or("—".to_string(), |e| format!("{:.3}", t.bpvf / e)),
                );
            }
        }
    }
}
