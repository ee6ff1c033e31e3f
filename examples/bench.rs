//! Rate–distortion and speed benchmark of the SAC codec on the classic sequences.
//!
//!     cargo run --release --example bench -- [--data ../shared/data/sequences] [--only dance] [--quick]
//!
//! Prints Markdown tables (BENCHMARKS.md records them): per sequence a sweep over quantization
//! steps at the default settings, the seed conversion beside the default on dance at
//! l = 100, 200, 500, timings per frame, and the coded bits against their empirical entropy.

#[path = "common/process.rs"]
mod process;
use process::peak_rss_mib;
use std::path::PathBuf;
use std::time::Instant;

use gltf_sac::encode::{encode, EncoderOptions, VertexConversion};
use gltf_sac::input::{self, Sequence};
use gltf_sac::metrics::{self, StedTopology};
use sac_decoder::stream::Decoder;

struct Row {
    label: String,
    bpvf: f64,
    d: metrics::Distortion,
    enc_ms: f64,
    dec_ms: f64,
    open_s: f64,
    basis_s: f64,
    coded_over_entropy: f64,
    coded_over_entropy_with_tables: f64,
    worst_frame_max: f64,
}

fn run(seq: &Sequence, topo: &StedTopology, label: &str, o: &EncoderOptions) -> Row {
    let enc = encode(seq, o, |_, _| {}).expect("encode");
    let t0 = Instant::now();
    let mut dec = Decoder::from_parts(&enc.bytes, &seq.frames[0], &seq.triangles).expect("open");
    let open_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let frames = dec.decode_all().expect("decode");
    let dec_s = t1.elapsed().as_secs_f64();
    assert_eq!(
        frames.last(),
        enc.restored.last(),
        "decoder and encoder disagree"
    );
    let d = metrics::distortion_with(topo, &seq.frames, &frames);
    let f = (seq.frames.len() - 1) as f64;
    let n = seq.frames[0].len() as f64;
    let diag = metrics::bbox_diagonal(&seq.frames[0]);
    let worst_frame_max = metrics::frame_max_errors(&seq.frames, &frames)
        .into_iter()
        .fold(0.0, f64::max)
        / diag;
    let s = enc.stats;
    Row {
        label: label.to_string(),
        bpvf: enc.bytes.len() as f64 * 8.0 / (n * f),
        d,
        enc_ms: (enc.timings.total - enc.timings.basis) * 1000.0 / f,
        dec_ms: dec_s * 1000.0 / f,
        open_s,
        basis_s: enc.timings.basis,
        coded_over_entropy: s.coefficient_bits as f64 / s.entropy_bits.max(1.0),
        coded_over_entropy_with_tables: (s.coefficient_bits + s.table_bits) as f64
            / s.entropy_bits.max(1.0),
        worst_frame_max,
    }
}

fn print_header() {
    println!("| setting | bpvf | KG % | STED | STED_s | STED_t | max err | enc ms/f | dec ms/f | basis s | open s | coded/H | (+tables)/H |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
}

fn print_row(r: &Row) {
    println!(
        "| {} | {:.3} | {:.3} | {:.4} | {:.4} | {:.4} | {:.4} | {:.2} | {:.2} | {:.2} | {:.2} | {:.4} | {:.4} |",
        r.label, r.bpvf, r.d.kg, r.d.sted, r.d.sted_s, r.d.sted_t, r.worst_frame_max, r.enc_ms, r.dec_ms, r.basis_s, r.open_s, r.coded_over_entropy, r.coded_over_entropy_with_tables
    );
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/sequences");
    let mut only: Option<String> = None;
    let mut quick = false;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--data" => data = PathBuf::from(args.next().expect("--data DIR")),
            "--only" => only = args.next(),
            "--quick" => quick = true,
            _ => panic!("unknown argument {a}"),
        }
    }
    if !data.exists() {
        println!("bench: {} not found; nothing to measure", data.display());
        return;
    }
    let names = ["chicken-crossing", "dance", "cow", "horse-collapse"];
    let steps: &[f32] = if quick {
        &[2e-3]
    } else {
        &[8e-3, 4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4]
    };
    for name in names {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let dir = data.join(name);
        let seq = input::load(
            Some(&dir.join(format!("{name}.ref.obj"))),
            dir.join(format!("{name}.pc2")).to_str().unwrap(),
        )
        .expect("load");
        let topo = StedTopology::new(seq.frames[0].len(), &seq.triangles);
        println!(
            "\n### {name}: {} frames, {} vertices, {} triangles\n",
            seq.frames.len(),
            seq.frames[0].len(),
            seq.triangles.len()
        );
        print_header();
        let d = EncoderOptions::default();
        for &s in steps {
            let o = EncoderOptions {
                rotation_step: s,
                stretch_step: s,
                ..d.clone()
            };
            print_row(&run(&seq, &topo, &format!("l={} step={s:e}", d.bases), &o));
        }
        if name == "dance" && !quick {
            println!(
                "\nVertex conversion on dance (step {:e}, refresh {}):\n",
                d.rotation_step, d.refresh_interval
            );
            print_header();
            for l in [100, 200, 500] {
                for vc in [
                    VertexConversion::Seed,
                    VertexConversion::Average,
                    VertexConversion::Lsq,
                ] {
                    let o = EncoderOptions {
                        bases: l,
                        vertex_conversion: vc,
                        ..d.clone()
                    };
                    print_row(&run(&seq, &topo, &format!("l={l} {vc:?}"), &o));
                }
            }
            println!("\nPaper configuration on dance (seed conversion, no rotation removal, no refresh):\n");
            print_header();
            let o = EncoderOptions {
                vertex_conversion: VertexConversion::Seed,
                refresh_interval: 0,
                remove_rotation: false,
                ..d.clone()
            };
            print_row(&run(&seq, &topo, "paper l=200", &o));
        }
    }
    println!("\npeak resident memory: {:.0} MiB", peak_rss_mib());
}
