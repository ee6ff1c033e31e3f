//! How far the normals a viewer of a converted file shades with are from the source's: per
//! stream of `gltf-sac in.glb out.glb`, the angle between the source's normals (NORMAL morphed
//! by its NORMAL targets and skinned, as three.js shades them: `BakedStream::normals`, checked
//! against three.js in tests/bake.rs) and
//! * `exact`: area-weighted vertex normals of the *source* frames on the glTF triangles (what
//!   the format's per-frame normals would be without any coding error: the method's share),
//! * `decoded`: what a client shades the decoded file with: for a stream with
//!   `normals: "computed"` the same normals of the *decoded* frames; for `"morphTargets"` the
//!   output file's own NORMAL + NORMAL targets under its kept weights animation (evaluated by
//!   baking the output file),
//!
//! all in world space, over every vertex of every frame of the clip. Streams whose primitive has
//! no NORMAL are skipped (there is no source normal to compare with).
//!
//!   cargo run --release --example normal_error -- in.glb out.glb [in2.glb out2.glb ...]

use gltf_sac::bake::{bake_instances, Document};
use gltf_sac::convert::conversion_bake_options;
use gltf_sac::verify::decode_file;
use nalgebra::{Matrix3, Matrix4, Vector3};
use sac_decoder::gltf::NormalSource;
use sac_decoder::normals::vertex_normals;
use std::path::Path;

fn angle_deg(a: [f32; 3], b: [f32; 3]) -> f64 {
    let a = Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64);
    let b = Vector3::new(b[0] as f64, b[1] as f64, b[2] as f64);
    a.cross(&b).norm().atan2(a.dot(&b)).to_degrees()
}

fn normal_matrix(m: &[f32; 16]) -> Matrix3<f64> {
    let m = Matrix4::<f64>::from_column_slice(&m.map(|x| x as f64));
    let lin = m.fixed_view::<3, 3>(0, 0).into_owned();
    lin.try_inverse()
        .map(|i| i.transpose())
        .unwrap_or_else(Matrix3::identity)
}

fn world(n: &[[f32; 3]], m: &Matrix3<f64>) -> Vec<[f32; 3]> {
    n.iter()
        .map(|v| {
            let w = m * Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64);
            let l = w.norm().max(1e-300);
            [(w.x / l) as f32, (w.y / l) as f32, (w.z / l) as f32]
        })
        .collect()
}

/// (mean, 99th percentile, max) in degrees.
fn stats(mut a: Vec<f64>) -> (f64, f64, f64) {
    if a.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    a.sort_by(f64::total_cmp);
    let mean = a.iter().sum::<f64>() / a.len() as f64;
    let p99 = a[((a.len() - 1) as f64 * 0.99).round() as usize];
    (mean, p99, *a.last().unwrap())
}

fn run(source: &Path, converted: &Path) -> Result<(), String> {
    let doc = Document::open(source).map_err(|e| e.to_string())?;
    let file = decode_file(converted)?;
    let asset = source.file_stem().unwrap().to_string_lossy().into_owned();
    let mut always = Vec::new();
    let mut fps = 30.0;
    for c in &file.clips {
        let s = &c.extras["source"];
        let get = |k: &str| s[k].as_u64().map(|x| x as usize);
        if let (Some(n), Some(m), Some(p)) = (get("node"), get("mesh"), get("primitive")) {
            always.push((n, m, p));
        }
        fps = s["fps"].as_f64().unwrap_or(fps);
    }
    let clips =
        bake_instances(&doc, &conversion_bake_options(fps), &always).map_err(|e| e.to_string())?;
    // the output's own morphed normals, for "morphTargets" streams
    let out_doc = Document::open(converted).map_err(|e| e.to_string())?;
    let descs = sac_decoder::gltf::stream_descriptors(&out_doc.json).map_err(|e| e.to_string())?;
    let out_instances: Vec<_> = descs
        .iter()
        .filter(|d| d.normals == NormalSource::MorphTargets)
        .filter_map(|d| Some((d.node?, d.mesh, d.primitive)))
        .collect();
    let out_clips = if out_instances.is_empty() {
        Vec::new()
    } else {
        bake_instances(&out_doc, &conversion_bake_options(fps), &out_instances)
            .map_err(|e| e.to_string())?
    };
    for (i, c) in file.clips.iter().enumerate() {
        let s = &c.extras["source"];
        let (Some(a), Some(n), Some(p)) = (
            s["animation"].as_u64(),
            s["node"].as_u64(),
            s["primitive"].as_u64(),
        ) else {
            return Err(format!("stream {}: no extras.source", c.name));
        };
        let Some(b) = clips
            .iter()
            .filter(|k| k.animation == Some(a as usize))
            .flat_map(|k| &k.streams)
            .find(|b| b.node as u64 == n && b.primitive as u64 == p)
        else {
            return Err(format!("stream {}: not baked from the source", c.name));
        };
        if b.normals.is_empty() {
            continue;
        }
        let truth = b.world_normals();
        let d = &descs[i];
        let shaded = match d.normals {
            NormalSource::Computed => None,
            NormalSource::MorphTargets => {
                let o = out_clips
                    .iter()
                    .filter(|k| k.name == c.name)
                    .flat_map(|k| &k.streams)
                    .find(|o| Some(o.node) == d.node && o.primitive == d.primitive)
                    .ok_or_else(|| format!("stream {i}: output not baked"))?;
                if o.normals.len() != truth.len() {
                    return Err(format!(
                        "stream {i}: output clip has {} frames, source {}",
                        o.normals.len(),
                        truth.len()
                    ));
                }
                Some(o.world_normals())
            }
        };
        let (mut exact, mut decoded) = (Vec::new(), Vec::new());
        for (f, t) in truth.iter().enumerate() {
            let nm = normal_matrix(&b.node_world[f]);
            let e = world(&vertex_normals(&b.frames[f], &b.triangles), &nm);
            let d = match &shaded {
                Some(o) => o[f].clone(),
                None => world(
                    &vertex_normals(&c.frames[f + c.first_frame], &c.triangles),
                    &nm,
                ),
            };
            for v in 0..t.len() {
                exact.push(angle_deg(t[v], e[v]));
                decoded.push(angle_deg(t[v], d[v]));
            }
        }
        let (em, e99, emax) = stats(exact);
        let (dm, d99, dmax) = stats(decoded);
        println!(
            "{asset:<20} {:<14} node {n:>3} prim {p}: {} frames × {} vertices; exact positions \
             mean {em:.2}° p99 {e99:.2}° max {emax:.2}°; decoded ({}) mean {dm:.2}° p99 {d99:.2}° \
             max {dmax:.2}°",
            c.name,
            truth.len(),
            truth[0].len(),
            if shaded.is_some() {
                "morphTargets"
            } else {
                "computed"
            }
        );
    }
    Ok(())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() || !args.len().is_multiple_of(2) {
        eprintln!("usage: normal_error in.glb out.glb [in2.glb out2.glb ...]");
        std::process::exit(2);
    }
    for pair in args.chunks(2) {
        if let Err(e) = run(Path::new(&pair[0]), Path::new(&pair[1])) {
            eprintln!("{}: {e}", pair[0]);
            std::process::exit(1);
        }
    }
}
