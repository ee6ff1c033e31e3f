//! Decode every frame of stream 0 of a GLB with EXT_spectral_animation and print a summary:
//!
//!     cargo run --release -p sac-decoder --example decode_file -- out/twist.glb

use sac_decoder::gltf::parse_glb;
use sac_decoder::stream::Decoder;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: decode_file FILE.glb")?;
    let bytes = std::fs::read(&path)?;
    let (json, bin) = parse_glb(&bytes)?;
    let buffers = [bin.unwrap_or(&[])];
    let mut decoder = Decoder::open(&json, &buffers, 0)?;
    println!(
        "{path}: {} frames, seek points {:?}",
        decoder.frame_count(),
        decoder.seek_points()
    );
    let mut last = Vec::new();
    for frame in &mut decoder {
        last = frame?; // frame 0 is the base mesh
    }
    let c = last.iter().fold([0.0f64; 3], |a, p| {
        [a[0] + p[0] as f64, a[1] + p[1] as f64, a[2] + p[2] as f64]
    });
    let n = last.len().max(1) as f64;
    println!(
        "last frame: {} vertices, centroid [{:.4}, {:.4}, {:.4}]",
        last.len(),
        c[0] / n,
        c[1] / n,
        c[2] / n
    );
    Ok(())
}
