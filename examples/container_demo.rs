//! Writes container files for the Khronos validator (used by `.ci/run`):
//! a SAC GLB, the same as `.gltf` + `.bin` and as `.gltf` with a data URI, and a morph-target
//! animation GLB of a twisting tube. The stream bytes are a placeholder (the validator treats
//! them as opaque); real streams come from the CLI.
//!
//!     cargo run --release --example container_demo -- [out_dir]   (default target/ci-out/container)

use gltf_sac::container::{
    encode_glb, to_glb_bytes, write_document, write_morph_animation, write_sac, BasisMode,
    OutputFormat, StreamRecord,
};
use std::path::PathBuf;

/// A closed tube around the z axis: `seg` vertices per ring, `rings` rings, capped.
fn tube(seg: usize, rings: usize) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let mut p = Vec::new();
    for r in 0..rings {
        let z = r as f32 / (rings - 1) as f32 * 2.0 - 1.0;
        for s in 0..seg {
            let a = s as f32 / seg as f32 * std::f32::consts::TAU;
            p.push([0.3 * a.cos(), 0.3 * a.sin(), z]);
        }
    }
    let mut t = Vec::new();
    for r in 0..rings - 1 {
        for s in 0..seg {
            let a = (r * seg + s) as u32;
            let b = (r * seg + (s + 1) % seg) as u32;
            let c = a + seg as u32;
            let d = b + seg as u32;
            t.push([a, b, d]);
            t.push([a, d, c]);
        }
    }
    // Caps: a centre vertex at each end.
    let bottom = p.len() as u32;
    p.push([0.0, 0.0, -1.0]);
    let top = p.len() as u32;
    p.push([0.0, 0.0, 1.0]);
    let last = ((rings - 1) * seg) as u32;
    for s in 0..seg as u32 {
        let n = (s + 1) % seg as u32;
        t.push([bottom, n, s]);
        t.push([top, last + s, last + n]);
    }
    (p, t)
}

fn twist(base: &[[f32; 3]], angle: f32) -> Vec<[f32; 3]> {
    base.iter()
        .map(|p| {
            let a = angle * (p[2] + 1.0) * 0.5;
            let (s, c) = a.sin_cos();
            [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]]
        })
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/ci-out/container"));
    std::fs::create_dir_all(&out)?;
    let (base, tris) = tube(24, 16);
    let frames: Vec<Vec<[f32; 3]>> = (0..30)
        .map(|f| twist(&base, f as f32 / 29.0 * 1.5))
        .collect();
    let streams = vec![StreamRecord {
        name: "twist".into(),
        bytes: b"placeholder: the real stream comes from the encoder".to_vec(),
        frame_count: frames.len(),
        frame_rate: 30.0,
        vertex_count: base.len(),
        basis: BasisMode::Derived,
        extras: None,
    }];
    write_sac(&out.join("sac.glb"), &base, &tris, &streams)?;
    write_sac(&out.join("sac.gltf"), &base, &tris, &streams)?;
    let glb = to_glb_bytes(&base, &tris, &streams)?;
    let (json, bin) = sac_decoder::gltf::parse_glb(&glb)?;
    write_document(
        &out.join("sac-datauri.gltf"),
        &json,
        bin.unwrap_or(&[]),
        OutputFormat::GltfDataUri,
    )?;
    assert_eq!(encode_glb(&json, bin.unwrap_or(&[]))?, glb);
    write_morph_animation(&out.join("morph.glb"), &base, &tris, &frames, 30.0, "twist")?;
    println!(
        "wrote sac.glb, sac.gltf(+sac.bin), sac-datauri.gltf, morph.glb to {}",
        out.display()
    );
    Ok(())
}
