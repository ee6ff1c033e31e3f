//! CPU time of the encoder's per-triangle analysis on real frames (dance by default), over
//! every triangle of every consecutive frame pair: one triangle at a time by stage
//! (deformation gradient, polar decomposition, log map), then the batched SIMD-lane path the
//! encoder uses (`encode::analyse`).
//!
//!     cargo run --release --example gradient_profile -- [MESH.obj CACHE.pc2]

#[path = "common/process.rs"]
mod process;
use gltf_sac::encode::{analyse, gradient, polar, projection};
use gltf_sac::input;
use nalgebra::{Matrix3, Vector3};
use process::thread_cpu_seconds as cpu;
use sac_decoder::rotation::log_map;
use std::hint::black_box;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mesh, cache) = match args.as_slice() {
        [m, c] => (PathBuf::from(m), PathBuf::from(c)),
        _ => {
            let d = PathBuf::from("../shared/data/sequences/dance");
            (d.join("dance.ref.obj"), d.join("dance.pc2"))
        }
    };
    if !cache.exists() {
        println!("SKIPPED: {} not found", cache.display());
        return Ok(());
    }
    let seq = input::load(Some(&mesh), &cache.to_string_lossy())?;
    let frames: Vec<Vec<Vector3<f64>>> = seq
        .frames
        .iter()
        .map(|f| {
            f.iter()
                .map(|p| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                .collect()
        })
        .collect();
    let f = frames.len() - 1;
    let tris = &seq.triangles;
    let t0 = cpu();
    let mut js: Vec<Matrix3<f64>> = Vec::with_capacity(f * tris.len());
    for i in 1..frames.len() {
        for t in tris {
            let p = t.map(|v| frames[i - 1][v as usize]);
            let q = t.map(|v| frames[i][v as usize]);
            js.push(gradient::deformation_gradient(&p, &q).unwrap_or_else(Matrix3::identity));
        }
    }
    let t1 = cpu();
    let mut us = Vec::with_capacity(js.len());
    for j in &js {
        us.push(black_box(polar::polar_right(black_box(j))).0);
    }
    let t2 = cpu();
    let mut acc = 0.0;
    for u in &us {
        acc += black_box(log_map(black_box(u)))[0];
    }
    let t3 = cpu();
    black_box(acc);
    let pos: Vec<Vec<[f64; 3]>> = frames
        .iter()
        .map(|f| f.iter().map(|p| [p.x, p.y, p.z]).collect())
        .collect();
    let mut fm = faer::Mat::<f64>::zeros(tris.len(), 9);
    let mut bad = vec![false; tris.len()];
    let t4 = cpu();
    for i in 1..pos.len() {
        analyse::analyse_frame(analyse::FrameAnalysis {
            reference: &pos[i - 1],
            target: &pos[i],
            triangles: tris,
            functions: fm.as_mut(),
            bad: &mut bad,
        });
    }
    let t5 = cpu();
    // projection of one frame's functions, as the encoder does it (l = 200, least squares)
    let topo = sac_decoder::mesh::Topology::new(pos[0].len(), tris)?;
    let ref_pos: Vec<[f64; 3]> = topo
        .referenced
        .iter()
        .map(|&v| pos[0][v as usize])
        .collect();
    let ref_tris = topo.compact_triangles();
    let basis = sac_decoder::basis::Basis::derive(&ref_pos, &ref_tris, 200)?;
    let mut projector = projection::Projector::new(
        projection::VertexConversion::Lsq,
        &ref_pos,
        &ref_tris,
        basis.vectors.as_ref(),
        &basis.mass,
    )?;
    let mut r = faer::Mat::<f64>::zeros(basis.len(), 9);
    let t6 = cpu();
    for _ in 1..pos.len() {
        projector.project(fm.as_ref(), &mut r);
    }
    let t7 = cpu();
    println!(
        "projection (lsq, l = {}): {:.3} ms/frame",
        basis.len(),
        (t7 - t6) * 1000.0 / f as f64
    );
    println!(
        "batched analysis (gradient + polar + log): {:.3} ms/frame",
        (t5 - t4) * 1000.0 / f as f64
    );
    let per = |s: f64| s * 1000.0 / f as f64;
    println!(
        "{}: {} triangles, {} frame pairs; ms/frame: gradient {:.3}, polar {:.3}, log {:.3}",
        seq.name,
        tris.len(),
        f,
        per(t1 - t0),
        per(t2 - t1),
        per(t3 - t2)
    );
    Ok(())
}
