//! Generates the project's own small point-cache samples into `samples/`:
//!
//! - `twist.obj` + `twist.pc2`: a capped tube that bends and twists smoothly over 48 frames
//!   (24 fps, loops), with a separate torus ring floating beside it that spins and bobs
//!   (two connected components).
//! - `wave.obj` + `wave.mdd`: a cloth grid pinned along one side, waving like a flag over
//!   48 frames; the MDD frame times state 24 fps.
//!
//! Run with `cargo run -p sac-bench --bin make_samples`. Output is deterministic.

use gltf_sac::input::{write_mdd, write_obj, write_pc2, Sequence};
use std::f64::consts::PI;

const FRAMES: usize = 48;
const FPS: f32 = 24.0;

// ---- twist: tube + ring ----

const TUBE_SEGS: usize = 20; // around
const TUBE_RINGS: usize = 14; // along
const TUBE_RADIUS: f64 = 0.2;
const TUBE_LENGTH: f64 = 2.0;
const TORUS_U: usize = 12;
const TORUS_V: usize = 6;

/// Rest positions and triangles of the tube (with cap centres) followed by the torus.
fn twist_rest() -> (Vec<[f64; 3]>, Vec<[u32; 3]>, usize) {
    let mut p = Vec::new();
    let mut t: Vec<[u32; 3]> = Vec::new();
    for r in 0..TUBE_RINGS {
        let y = TUBE_LENGTH * r as f64 / (TUBE_RINGS - 1) as f64;
        for s in 0..TUBE_SEGS {
            let a = 2.0 * PI * s as f64 / TUBE_SEGS as f64;
            p.push([TUBE_RADIUS * a.cos(), y, TUBE_RADIUS * a.sin()]);
        }
    }
    let idx = |r: usize, s: usize| (r * TUBE_SEGS + s % TUBE_SEGS) as u32;
    for r in 0..TUBE_RINGS - 1 {
        for s in 0..TUBE_SEGS {
            let (a, b, c, d) = (idx(r, s), idx(r + 1, s), idx(r + 1, s + 1), idx(r, s + 1));
            t.push([a, b, c]);
            t.push([a, c, d]);
        }
    }
    let bottom = p.len() as u32;
    p.push([0.0, 0.0, 0.0]);
    let top = p.len() as u32;
    p.push([0.0, TUBE_LENGTH, 0.0]);
    for s in 0..TUBE_SEGS {
        t.push([bottom, idx(0, s), idx(0, s + 1)]);
        t.push([top, idx(TUBE_RINGS - 1, s + 1), idx(TUBE_RINGS - 1, s)]);
    }
    let tube_vertices = p.len();
    // Torus in its local frame (axis y), placed by the animation.
    let base = p.len();
    let (major, minor) = (0.18, 0.05);
    for u in 0..TORUS_U {
        let a = 2.0 * PI * u as f64 / TORUS_U as f64;
        for v in 0..TORUS_V {
            let b = 2.0 * PI * v as f64 / TORUS_V as f64;
            let rr = major + minor * b.cos();
            p.push([rr * a.cos(), minor * b.sin(), rr * a.sin()]);
        }
    }
    let tidx = |u: usize, v: usize| (base + (u % TORUS_U) * TORUS_V + v % TORUS_V) as u32;
    let first_torus_tri = t.len();
    for u in 0..TORUS_U {
        for v in 0..TORUS_V {
            let (a, b, c, d) = (
                tidx(u, v),
                tidx(u + 1, v),
                tidx(u + 1, v + 1),
                tidx(u, v + 1),
            );
            t.push([a, c, b]);
            t.push([a, d, c]);
        }
    }
    orient_outward(&p, &mut t[..first_torus_tri]);
    orient_outward(&p, &mut t[first_torus_tri..]);
    (p, t, tube_vertices)
}

/// Flip a closed component's triangles if its signed volume is negative.
fn orient_outward(p: &[[f64; 3]], tris: &mut [[u32; 3]]) {
    let vol: f64 = tris
        .iter()
        .map(|t| {
            let (a, b, c) = (p[t[0] as usize], p[t[1] as usize], p[t[2] as usize]);
            a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0])
        })
        .sum();
    if vol < 0.0 {
        for t in tris.iter_mut() {
            t.swap(1, 2);
        }
    }
}

fn rot_y(p: [f64; 3], a: f64) -> [f64; 3] {
    let (s, c) = a.sin_cos();
    [c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2]]
}

/// Bend in the x–y plane with curvature `k` (centre line y ↦ arc), then offset.
fn bend(p: [f64; 3], k: f64) -> [f64; 3] {
    if k.abs() < 1e-9 {
        return p;
    }
    let r0 = 1.0 / k;
    let phi = p[1] * k;
    let rr = r0 - p[0];
    [r0 - rr * phi.cos(), rr * phi.sin(), p[2]]
}

fn twist_frames(rest: &[[f64; 3]], tube_vertices: usize) -> Vec<Vec<[f32; 3]>> {
    (0..FRAMES)
        .map(|f| {
            let t = f as f64 / FRAMES as f64;
            let w = 2.0 * PI * t;
            let curvature = 0.75 * w.sin();
            let twist = 1.2 * (w + 0.6).sin(); // radians per unit length
            let squash = 1.0 + 0.08 * (2.0 * w).sin();
            rest.iter()
                .enumerate()
                .map(|(i, &p)| {
                    let q = if i < tube_vertices {
                        let y = p[1];
                        let bulge = 1.0 + 0.15 * (PI * y / TUBE_LENGTH).sin() * (2.0 * w).cos();
                        let q = [
                            p[0] * bulge / squash.sqrt(),
                            y * squash,
                            p[2] * bulge / squash.sqrt(),
                        ];
                        bend(rot_y(q, twist * y), curvature)
                    } else {
                        // Ring: spins about its own axis, tilts, and bobs beside the tube (on the +z
                        // side; the tube bends in the x–y plane and stays within |z| < 0.24).
                        let q = rot_y(p, 2.0 * w);
                        let (s, c) = (0.35 * w.sin()).sin_cos();
                        let q = [q[0], c * q[1] - s * q[2], s * q[1] + c * q[2]];
                        [
                            q[0] + 0.05 * w.cos(),
                            q[1] + 1.2 + 0.25 * w.sin(),
                            q[2] + 0.75,
                        ]
                    };
                    [q[0] as f32, q[1] as f32, q[2] as f32]
                })
                .collect()
        })
        .collect()
}

// ---- wave: flag-like cloth grid ----

const GRID: usize = 17;

fn wave_sequence() -> Sequence {
    let mut triangles = Vec::new();
    let id = |x: usize, y: usize| (y * GRID + x) as u32;
    for y in 0..GRID - 1 {
        for x in 0..GRID - 1 {
            triangles.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
            triangles.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
        }
    }
    let frames = (0..FRAMES)
        .map(|f| {
            let w = 2.0 * PI * f as f64 / FRAMES as f64;
            let mut pts = Vec::with_capacity(GRID * GRID);
            for y in 0..GRID {
                for x in 0..GRID {
                    let u = x as f64 / (GRID - 1) as f64; // 0 at the pole
                    let v = y as f64 / (GRID - 1) as f64;
                    let phase = 2.0 * PI * (1.2 * u - 0.3 * v) - w;
                    let amp = 0.18 * u;
                    let z = amp * phase.sin();
                    // Waving shortens the cloth along x a little and lets it sag.
                    let px = u * (1.0 - 0.06 * u * (phase.cos().powi(2)));
                    let py = 0.7 * v - 0.05 * u * u * (1.0 + 0.5 * (w + u).sin());
                    pts.push([px as f32, py as f32, z as f32]);
                }
            }
            pts
        })
        .collect();
    Sequence {
        name: "wave".into(),
        triangles,
        frames,
        fps: Some(FPS),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = sac_bench::workspace_root().join("samples");
    std::fs::create_dir_all(&dir)?;

    let (rest, triangles, tube_vertices) = twist_rest();
    let frames = twist_frames(&rest, tube_vertices);
    let twist = Sequence {
        name: "twist".into(),
        triangles,
        frames,
        fps: Some(FPS),
    };
    write_obj(&dir.join("twist.obj"), &twist.frames[0], &twist.triangles)?;
    write_pc2(&dir.join("twist.pc2"), &twist)?;
    println!(
        "twist: {} vertices ({} tube + {} ring), {} triangles, {} frames",
        twist.frames[0].len(),
        tube_vertices,
        twist.frames[0].len() - tube_vertices,
        twist.triangles.len(),
        twist.frames.len()
    );

    let wave = wave_sequence();
    write_obj(&dir.join("wave.obj"), &wave.frames[0], &wave.triangles)?;
    write_mdd(&dir.join("wave.mdd"), &wave)?;
    println!(
        "wave: {} vertices, {} triangles, {} frames",
        wave.frames[0].len(),
        wave.triangles.len(),
        wave.frames.len()
    );
    Ok(())
}
