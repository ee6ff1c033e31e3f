//! Per-stage decode timings of stream 0 of a file, one thread:
//!
//!     cargo run --release -p sac-bench --bin decode_profile -- out/dance.glb
//!
//! Prints CPU ms per frame (thread CPU time, so a busy machine does not inflate them) for entropy decoding, synthesis (coefficients → per-triangle
//! gradients), the Poisson solve and the whole `next_frame`, each over all frames.

use sac_bench::process::thread_cpu_seconds as cpu_seconds;
use sac_decoder::gltf::parse_glb;
use sac_decoder::poisson::PoissonSolver;
use sac_decoder::reconstruct::Reconstructor;
use sac_decoder::stream::Decoder;

struct Instant(f64);
impl Instant {
    fn now() -> Instant {
        Instant(cpu_seconds())
    }
    fn elapsed(&self) -> Elapsed {
        Elapsed(cpu_seconds() - self.0)
    }
}
struct Elapsed(f64);
impl Elapsed {
    fn as_secs_f64(&self) -> f64 {
        self.0
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: decode_profile FILE.glb")?;
    let bytes = std::fs::read(&path)?;
    let (json, bin) = parse_glb(&bytes)?;
    let buffers = [bin.unwrap_or(&[])];
    let t = Instant::now();
    let mut decoder = Decoder::open(&json, &buffers, 0)?;
    let open_s = t.elapsed().as_secs_f64();
    let frames = decoder.frame_count();
    let coded = frames - 1;
    let r = decoder.reconstructor();
    println!(
        "{path}: {frames} frames, {} vertices, {} triangles, l = {}, open {open_s:.3} s",
        r.topology.vertex_count,
        r.topology.triangles.len(),
        r.basis.len()
    );
    let mut recon = Reconstructor::new(
        r.topology.clone(),
        r.base().to_vec(),
        r.basis.clone(),
        r.quant.clone(),
    )?;
    let poisson = PoissonSolver::new(&recon.topology, recon.base())?;
    println!("Poisson factor: {} nonzeros", poisson.factor_nnz());

    let t = Instant::now();
    let data: Vec<_> = (1..frames)
        .map(|i| decoder.read_frame(i))
        .collect::<Result<_, _>>()?;
    let entropy = t.elapsed().as_secs_f64();
    let nonzero: usize = data
        .iter()
        .map(|d| d.coeffs.iter().filter(|&&q| q != 0).count())
        .sum();
    println!(
        "non-zero coefficients per frame: {:.1} of {}",
        nonzero as f64 / coded as f64,
        data.first().map_or(0, |d| d.coeffs.len())
    );

    let t = Instant::now();
    for fd in &data {
        recon.synthesize(fd)?;
    }
    let functions = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut grads = Vec::new();
    for fd in &data {
        grads = recon.synthesize_gradients(fd)?.to_vec();
    }
    let synth = t.elapsed().as_secs_f64();

    let base = recon.base().to_vec();
    let mut out = Vec::new();
    let t = Instant::now();
    for _ in 0..coded {
        poisson.solve(&recon.topology, &base, &grads, &mut out);
    }
    let solve = t.elapsed().as_secs_f64();

    let mut decoder = Decoder::open(&json, &buffers, 0)?;
    decoder.next_frame(); // frame 0
    let t = Instant::now();
    for f in &mut decoder {
        f?;
    }
    let total = t.elapsed().as_secs_f64();
    let ms = |s: f64| s * 1000.0 / coded as f64;
    println!(
        "ms/frame: entropy {:.3}  functions {:.3}  gradients (incl. functions) {:.3}  poisson {:.3}  next_frame total {:.3}",
        ms(entropy),
        ms(functions),
        ms(synth),
        ms(solve),
        ms(total)
    );
    Ok(())
}
