//! Generates the project's own small animated glTF samples into `samples/`:
//!
//! - `skinned_tube.glb`: a capped tube (radius 0.2, length 2) skinned to a chain of three
//!   joints that bends left and right over 2 s (48 LINEAR rotation keys at 24 fps). The side
//!   has a UV seam (the first column of vertices is duplicated with u = 1) and the caps have
//!   hard edges (their own vertices with flat normals), so the converter's welding matters.
//! - `morph_wave.glb`: a 21 × 21 grid (2 × 2) with three sine-wave morph targets whose weights
//!   play a travelling wave over 2 s (48 LINEAR keys at 24 fps). The grid is two UV islands
//!   (the middle column is duplicated).
//!
//! Both have a material, a camera node and extras, which conversion must pass through.
//! Run with `cargo run -p sac-bench --bin make_gltf_samples`. Output is deterministic.

use gltf_sac::container::{encode_glb, GltfBuilder};
use serde_json::json;
use std::f64::consts::PI;

const KEYS: usize = 48;
const FPS: f64 = 24.0;
const FLOAT: u32 = 5126;

fn push_f32s(
    b: &mut GltfBuilder,
    data: &[f32],
    ty: &str,
    count: usize,
    target: Option<u32>,
) -> usize {
    let mut bytes = Vec::with_capacity(data.len() * 4);
    for x in data {
        bytes.extend_from_slice(&x.to_le_bytes());
    }
    let v = b.push_view(&bytes, target);
    b.push(
        "accessors",
        json!({"bufferView": v, "componentType": FLOAT, "count": count, "type": ty}),
    )
}

fn times(b: &mut GltfBuilder) -> usize {
    let t: Vec<f32> = (0..KEYS).map(|i| (i as f64 / FPS) as f32).collect();
    b.push_scalars(&t, true)
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

fn common(b: &mut GltfBuilder, name: &str) {
    b.push(
        "materials",
        json!({"name": format!("{name} material"), "pbrMetallicRoughness": {
            "baseColorFactor": [0.8, 0.45, 0.2, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.6}}),
    );
    b.push(
        "cameras",
        json!({"name": "view", "type": "perspective",
               "perspective": {"yfov": 0.8, "znear": 0.05, "zfar": 100.0, "aspectRatio": 1.5}}),
    );
    b.root.insert(
        "extras".into(),
        // the committed samples carry this string: changing it changes their bytes
        json!({"generator": "examples/make_gltf_samples.rs"}),
    );
}

// ---- skinned tube ----

const SEGS: usize = 16;
const RINGS: usize = 13;
const RADIUS: f64 = 0.2;
const LENGTH: f64 = 2.0;
const JOINTS: usize = 3;

/// The tube's mesh: positions, normals, UVs and triangles of the side (with its UV seam) and
/// the two flat caps.
#[allow(clippy::type_complexity)]
fn tube_mesh() -> (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<[f64; 2]>, Vec<[u32; 3]>) {
    let mut pos: Vec<[f64; 3]> = Vec::new();
    let mut nrm: Vec<[f64; 3]> = Vec::new();
    let mut uv: Vec<[f64; 2]> = Vec::new();
    let mut tris: Vec<[u32; 3]> = Vec::new();
    // side: SEGS + 1 columns (the last repeats the first with u = 1: the UV seam)
    for r in 0..RINGS {
        let y = LENGTH * r as f64 / (RINGS - 1) as f64;
        for s in 0..=SEGS {
            let a = 2.0 * PI * s as f64 / SEGS as f64;
            let (c, sn) = if s == SEGS {
                (1.0, 0.0)
            } else {
                (a.cos(), a.sin())
            };
            pos.push([RADIUS * c, y, RADIUS * sn]);
            nrm.push([c, 0.0, sn]);
            uv.push([s as f64 / SEGS as f64, y / LENGTH]);
        }
    }
    let side = |r: usize, s: usize| (r * (SEGS + 1) + s) as u32;
    for r in 0..RINGS - 1 {
        for s in 0..SEGS {
            let (a, b, c, d) = (
                side(r, s),
                side(r, s + 1),
                side(r + 1, s + 1),
                side(r + 1, s),
            );
            // outward: (b - a) × (d - a) points away from the axis
            tris.push([a, d, b]);
            tris.push([b, d, c]);
        }
    }
    // caps: own vertices (hard edge), flat normals
    for (y, ny) in [(0.0, -1.0), (LENGTH, 1.0)] {
        let centre = pos.len() as u32;
        pos.push([0.0, y, 0.0]);
        nrm.push([0.0, ny, 0.0]);
        uv.push([0.5, 0.5]);
        for s in 0..SEGS {
            let a = 2.0 * PI * s as f64 / SEGS as f64;
            pos.push([RADIUS * a.cos(), y, RADIUS * a.sin()]);
            nrm.push([0.0, ny, 0.0]);
            uv.push([0.5 + 0.5 * a.cos(), 0.5 + 0.5 * a.sin()]);
        }
        for s in 0..SEGS as u32 {
            let (p, q) = (centre + 1 + s, centre + 1 + (s + 1) % SEGS as u32);
            tris.push(if ny > 0.0 {
                [centre, q, p]
            } else {
                [centre, p, q]
            });
        }
    }
    (pos, nrm, uv, tris)
}

/// JOINTS_0 and WEIGHTS_0 of each position: linear between the two nearest joints along y
/// (joint k at y = k·L/3).
fn tube_skin_weights(pos: &[[f64; 3]]) -> (Vec<u8>, Vec<f32>) {
    let seg = LENGTH / JOINTS as f64;
    let mut joints: Vec<u8> = Vec::new();
    let mut weights: Vec<f32> = Vec::new();
    for p in pos {
        let x = (p[1] / seg - 0.5).clamp(0.0, (JOINTS - 1) as f64);
        let k = (x.floor() as usize).min(JOINTS - 2);
        let f = (x - k as f64) as f32;
        // a joint with weight 0 is written as joint 0 (the validator wants unused slots 0)
        let (j0, j1) = (
            if f < 1.0 { k as u8 } else { 0 },
            if f > 0.0 { k as u8 + 1 } else { 0 },
        );
        joints.extend_from_slice(&[j0, j1, 0, 0]);
        weights.extend_from_slice(&[1.0 - f, f, 0.0, 0.0]);
    }

    (joints, weights)
}

fn skinned_tube() -> (serde_json::Value, Vec<u8>) {
    let (pos, nrm, uv, tris) = tube_mesh();
    let (joints, weights) = tube_skin_weights(&pos);
    let seg = LENGTH / JOINTS as f64;
    let mut b = GltfBuilder::new();
    common(&mut b, "tube");
    let p32: Vec<[f32; 3]> = pos.iter().map(|p| p.map(|x| x as f32)).collect();
    let pa = b.push_vec3(&p32, Some(34962), true);
    let n32: Vec<[f32; 3]> = nrm
        .iter()
        .map(|p| normalize(*p).map(|x| x as f32))
        .collect();
    let na = b.push_vec3(&n32, Some(34962), false);
    let uvf: Vec<f32> = uv.iter().flat_map(|t| [t[0] as f32, t[1] as f32]).collect();
    let ua = push_f32s(&mut b, &uvf, "VEC2", uv.len(), Some(34962));
    let jv = b.push_view(&joints, Some(34962));
    let ja = b.push(
        "accessors",
        json!({"bufferView": jv, "componentType": 5121, "count": pos.len(), "type": "VEC4"}),
    );
    let wa = push_f32s(&mut b, &weights, "VEC4", pos.len(), Some(34962));
    let ia = b.push_indices(&tris, pos.len());
    // inverse bind matrices: joint k's bind world is a translation to y = k·seg
    let mut ibm = Vec::new();
    for k in 0..JOINTS {
        let mut m = [0f32; 16];
        m[0] = 1.0;
        m[5] = 1.0;
        m[10] = 1.0;
        m[15] = 1.0;
        m[13] = -(k as f64 * seg) as f32;
        ibm.extend_from_slice(&m);
    }
    let ibma = push_f32s(&mut b, &ibm, "MAT4", JOINTS, None);
    b.push(
        "meshes",
        json!({"name": "tube", "primitives": [{
            "attributes": {"POSITION": pa, "NORMAL": na, "TEXCOORD_0": ua, "JOINTS_0": ja, "WEIGHTS_0": wa},
            "indices": ia, "material": 0, "mode": 4}]}),
    );
    // nodes: 0 tube (mesh + skin), 1..=3 joint chain, 4 camera
    b.push("nodes", json!({"name": "tube", "mesh": 0, "skin": 0}));
    for k in 0..JOINTS {
        let mut n = json!({"name": format!("bone{k}"), "translation": [0.0, if k == 0 { 0.0 } else { seg }, 0.0]});
        if k + 1 < JOINTS {
            n["children"] = json!([2 + k]);
        }
        b.push("nodes", n);
    }
    b.push(
        "nodes",
        json!({"name": "camera", "camera": 0, "translation": [0.0, 1.0, 5.0], "extras": {"note": "kept"}}),
    );
    b.push(
        "skins",
        json!({"name": "chain", "joints": [1, 2, 3], "inverseBindMatrices": ibma, "skeleton": 1}),
    );
    b.push("scenes", json!({"nodes": [0, 1, 4]}));
    b.root.insert("scene".into(), json!(0));
    // animation: bone1 and bone2 bend about z, a full left-right swing over 2 s
    let ta = times(&mut b);
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    for (k, amp) in [(1usize, 0.7f64), (2, 0.5)] {
        let mut q = Vec::new();
        for i in 0..KEYS {
            let t = i as f64 / FPS;
            let a = amp * (2.0 * PI * t / 2.0 + 0.4 * k as f64).sin();
            q.extend_from_slice(&[0.0, 0.0, (a / 2.0).sin() as f32, (a / 2.0).cos() as f32]);
        }
        let qa = push_f32s(&mut b, &q, "VEC4", KEYS, None);
        samplers.push(json!({"input": ta, "output": qa, "interpolation": "LINEAR"}));
        channels.push(
            json!({"sampler": samplers.len() - 1, "target": {"node": 1 + k, "path": "rotation"}}),
        );
    }
    b.push(
        "animations",
        json!({"name": "bend", "channels": channels, "samplers": samplers}),
    );
    b.finish()
}

// ---- morph wave ----

const GRID: usize = 21;

fn morph_wave() -> (serde_json::Value, Vec<u8>) {
    let mut pos: Vec<[f32; 3]> = Vec::new();
    let mut uv: Vec<f32> = Vec::new();
    let half = GRID / 2;
    // two islands: columns 0..=half and half..GRID-1 (the middle column twice)
    let mut index = vec![[0u32; GRID]; GRID * 2];
    for island in 0..2 {
        let cols: Vec<usize> = if island == 0 {
            (0..=half).collect()
        } else {
            (half..GRID).collect()
        };
        for r in 0..GRID {
            for &c in &cols {
                let x = -1.0 + 2.0 * c as f64 / (GRID - 1) as f64;
                let z = -1.0 + 2.0 * r as f64 / (GRID - 1) as f64;
                index[island * GRID + r][c] = pos.len() as u32;
                pos.push([x as f32, 0.0, z as f32]);
                uv.extend_from_slice(&[
                    (island as f64 * 0.5 + (c - cols[0]) as f64 / (GRID - 1) as f64) as f32,
                    (r as f64 / (GRID - 1) as f64) as f32,
                ]);
            }
        }
    }
    let mut tris = Vec::new();
    for island in 0..2 {
        let (c0, c1) = if island == 0 {
            (0, half)
        } else {
            (half, GRID - 1)
        };
        for r in 0..GRID - 1 {
            for c in c0..c1 {
                let v = |rr: usize, cc: usize| index[island * GRID + rr][cc];
                // counter-clockwise seen from +y
                tris.push([v(r, c), v(r + 1, c), v(r + 1, c + 1)]);
                tris.push([v(r, c), v(r + 1, c + 1), v(r, c + 1)]);
            }
        }
    }
    let targets: Vec<Vec<[f32; 3]>> = (0..3)
        .map(|k| {
            let ph = k as f64 * 2.0 * PI / 3.0;
            pos.iter()
                .map(|p| {
                    let (x, z) = (p[0] as f64, p[2] as f64);
                    let d = 0.12 * (2.5 * x + 1.2 * z * (k as f64 - 1.0) + ph).sin();
                    [0.0, d as f32, 0.0]
                })
                .collect()
        })
        .collect();
    let mut b = GltfBuilder::new();
    common(&mut b, "wave");
    let pa = b.push_vec3(&pos, Some(34962), true);
    let normals = vec![[0.0f32, 1.0, 0.0]; pos.len()];
    let na = b.push_vec3(&normals, Some(34962), false);
    let ua = push_f32s(&mut b, &uv, "VEC2", pos.len(), Some(34962));
    let ia = b.push_indices(&tris, pos.len());
    let ts: Vec<serde_json::Value> = targets
        .iter()
        .map(|t| json!({"POSITION": b.push_vec3(t, Some(34962), true)}))
        .collect();
    b.push(
        "meshes",
        json!({"name": "wave", "weights": [0.0, 0.0, 0.0],
               "extras": {"targetNames": ["wave0", "wave1", "wave2"]},
               "primitives": [{"attributes": {"POSITION": pa, "NORMAL": na, "TEXCOORD_0": ua},
                               "indices": ia, "material": 0, "targets": ts}]}),
    );
    b.push(
        "nodes",
        json!({"name": "wave", "mesh": 0, "rotation": [0.0, 0.3826834, 0.0, 0.9238795]}),
    );
    b.push(
        "nodes",
        json!({"name": "camera", "camera": 0, "translation": [0.0, 1.5, 4.0]}),
    );
    b.push("scenes", json!({"nodes": [0, 1]}));
    b.root.insert("scene".into(), json!(0));
    let ta = times(&mut b);
    let mut w = Vec::new();
    for i in 0..KEYS {
        let t = i as f64 / FPS;
        for k in 0..3 {
            let x = 0.5 + 0.5 * (2.0 * PI * t / 2.0 - k as f64 * 2.0 * PI / 3.0).sin();
            w.push(x as f32);
        }
    }
    let wa = b.push_scalars(&w, false);
    b.push(
        "animations",
        json!({"name": "ripple", "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
               "samplers": [{"input": ta, "output": wa, "interpolation": "LINEAR"}]}),
    );
    b.finish()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = sac_bench::workspace_root().join("samples");
    std::fs::create_dir_all(&dir)?;
    for (name, (json, bin)) in [
        ("skinned_tube.glb", skinned_tube()),
        ("morph_wave.glb", morph_wave()),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, encode_glb(&json, &bin)?)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
