//! The plain paper configuration against this encoder at equal STED (issue #5: "≥ 30 % fewer
//! bits than the plain paper configuration at equal STED") and the coded coefficient bits
//! against their empirical entropy (BENCHMARKS.md, "Against the paper's configuration").
//!
//!     cargo run --release --example paper_compare -- [--data ../shared/data/sequences]
//!         [--only dance] [--steps 4e-3,1e-3]
//!
//! Paper configuration: the seed's vertex conversion (CᵀC)⁻¹Cᵀ, l = 200, one step for all nine
//! functions, every frame coded against the previous restored frame (no refresh), no rigid
//! rotation removed, no residual layers, no frequency slope. For each of its points, rate control (the CLI's
//! `--max-sted` and `--max-kg`, defaults otherwise) asks this encoder for the same STED, and
//! separately for the same KG; every stream is decoded by the decoder and measured with the
//! same metrics.

use std::path::PathBuf;

use gltf_sac::encode::{encode, EncoderOptions, VertexConversion};
use gltf_sac::input;
use gltf_sac::metrics;
use gltf_sac::rate::{search, Request, SearchOptions};
use sac_decoder::stream::Decoder;

fn main() {
    let mut data = PathBuf::from("../shared/data/sequences");
    let mut only: Vec<String> = Vec::new();
    let mut steps: Vec<f32> = vec![4e-3, 1e-3];
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--data" => data = PathBuf::from(args.next().expect("--data DIR")),
            "--only" => only.push(args.next().expect("--only NAME")),
            "--steps" => {
                steps = args
                    .next()
                    .expect("--steps LIST")
                    .split(',')
                    .map(|s| s.parse().expect("step"))
                    .collect()
            }
            _ => panic!("unknown argument {a}"),
        }
    }
    if !data.is_dir() {
        eprintln!("{}: not found, nothing to measure", data.display());
        return;
    }
    println!("| sequence | paper step | paper bpvf | paper KG % | paper STED | ours at | chosen | ours bpvf | ours KG % | ours STED | bits saved | coded/H | (+tables)/H |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for name in ["chicken-crossing", "dance", "cow", "horse-collapse"] {
        if !only.is_empty() && !only.iter().any(|o| o == name) {
            continue;
        }
        let dir = data.join(name);
        let seq = input::load(
            Some(&dir.join(format!("{name}.ref.obj"))),
            dir.join(format!("{name}.pc2"))
                .to_str()
                .expect("utf-8 path"),
        )
        .expect("load");
        let topo = metrics::StedTopology::new(seq.frames[0].len(), &seq.triangles);
        let vf = (seq.frames[0].len() * (seq.frames.len() - 1)) as f64;
        let measure = |bytes: &[u8]| {
            let frames = Decoder::from_parts(bytes, &seq.frames[0], &seq.triangles)
                .expect("open")
                .decode_all()
                .expect("decode");
            metrics::distortion_with(&topo, &seq.frames, &frames)
        };
        for &s in &steps {
            let paper = EncoderOptions {
                bases: 200,
                rotation_step: s,
                stretch_step: s,
                vertex_conversion: VertexConversion::Seed,
                refresh_interval: 0,
                remove_rotation: false,
                max_error: None,
                frequency_slope: 0,
                ..Default::default()
            };
            let p = encode(&seq, &paper, |_, _| {}).expect("paper encode");
            let pd = measure(&p.bytes);
            for req in [Request::MaxSted(pd.sted), Request::MaxKg(pd.kg)] {
                let rc = search(
                    &seq,
                    req,
                    &EncoderOptions::default(),
                    &SearchOptions::for_request(&req),
                    |_| {},
                )
                .expect("search");
                let od = measure(&rc.encoded.bytes);
                let t = rc.trial();
                let st = rc.encoded.stats;
                let (pb, ob) = (
                    p.bytes.len() as f64 * 8.0 / vf,
                    rc.encoded.bytes.len() as f64 * 8.0 / vf,
                );
                println!(
                "| {name} | {s:e} | {pb:.3} | {:.3} | {:.4} | {} | {} | {ob:.3} | {:.3} | {:.4} | {:.0} % | {:.4} | {:.4} |",
                pd.kg,
                pd.sted,
                req.name(),
                t.settings(),
                od.kg,
                od.sted,
                100.0 * (1.0 - ob / pb),
                st.coefficient_bits as f64 / st.entropy_bits.max(1.0),
                (st.coefficient_bits + st.table_bits) as f64 / st.entropy_bits.max(1.0),
            );
                assert!(
                    req.figure(t) <= req.value() * 1.0001,
                    "ours is worse than the request"
                );
            }
        }
    }
}
