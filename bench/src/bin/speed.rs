//! Speed of the SAC codec at the default settings, one thread (the speed targets):
//!
//!     cargo run --release -p sac-bench --bin speed -- [MESH.obj CACHE.pc2] [--repeat N]
//!
//! Default input: sequences/dance of the data set (`SAC_DATA`). Prints, per run, the basis derivation
//! (l = 200), encode ms per frame without the basis, open (basis + factorization) and decode ms
//! per frame, both as this thread's CPU time (what the targets mean: a busy machine inflates
//! wall time, not CPU time) and as wall time; and the peak resident memory of the process.

use gltf_sac::encode::{encode, EncoderOptions};
use gltf_sac::input;
use sac_bench::process::{peak_rss_mib, thread_cpu_seconds as cpu};
use sac_decoder::basis::Basis;
use sac_decoder::mesh::Topology;
use sac_decoder::stream::Decoder;
use std::path::PathBuf;
use std::time::Instant;

/// (CPU seconds, wall seconds, result) of `f`.
fn timed<T>(f: impl FnOnce() -> T) -> (f64, f64, T) {
    let (c, w) = (cpu(), Instant::now());
    let r = f();
    (cpu() - c, w.elapsed().as_secs_f64(), r)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut repeat = 1;
    if let Some(i) = args.iter().position(|a| a == "--repeat") {
        repeat = args.get(i + 1).ok_or("--repeat N")?.parse()?;
        args.drain(i..i + 2);
    }
    let (mesh, cache) = match args.as_slice() {
        [m, c] => (PathBuf::from(m), PathBuf::from(c)),
        [] => {
            let d = sac_testdata::root().join("sequences/dance");
            (d.join("dance.ref.obj"), d.join("dance.pc2"))
        }
        _ => return Err("usage: speed [MESH.obj CACHE.pc2] [--repeat N]".into()),
    };
    if !cache.exists() {
        println!("SKIPPED: {} not found", cache.display());
        return Ok(());
    }
    let seq = input::load(Some(&mesh), &cache.to_string_lossy())?;
    let opts = EncoderOptions::default();
    let (n, f) = (seq.frames[0].len(), seq.frames.len() - 1);
    println!(
        "{}: {} vertices, {} coded frames, l = {}",
        seq.name, n, f, opts.bases
    );
    println!("| run | basis s (cpu) | encode ms/frame cpu (wall) | open s cpu | decode ms/frame cpu (wall) |");
    println!("|---|---|---|---|---|");
    for run in 1..=repeat {
        let topo = Topology::new(n, &seq.triangles)?;
        let pos: Vec<[f64; 3]> = topo
            .referenced
            .iter()
            .map(|&v| seq.frames[0][v as usize].map(|x| x as f64))
            .collect();
        let (basis_cpu, _, basis) =
            timed(|| Basis::derive(&pos, &topo.compact_triangles(), opts.bases));
        basis?;
        let (enc_cpu, enc_wall, enc) = timed(|| encode(&seq, &opts, |_, _| {}));
        let enc = enc?;
        let (open_cpu, _, dec) =
            timed(|| Decoder::from_parts(&enc.bytes, &seq.frames[0], &seq.triangles));
        let mut dec = dec?;
        let (dec_cpu, dec_wall, frames) = timed(|| dec.decode_all());
        let frames = frames?;
        if frames.last() != enc.restored.last() {
            return Err("decoder and encoder disagree".into());
        }
        let per = |s: f64| s * 1000.0 / f as f64;
        println!(
            "| {run} | {basis_cpu:.3} | {:.2} ({:.2}) | {open_cpu:.3} | {:.3} ({:.3}) |",
            per(enc_cpu - basis_cpu),
            per(enc_wall - enc.timings.basis),
            per(dec_cpu),
            per(dec_wall)
        );
    }
    println!("peak resident memory: {:.0} MiB", peak_rss_mib());
    Ok(())
}
