//! Metric checks: hand-computed KG, self-comparison, and DESIGN.md §2's calibration on cow
//! (Gaussian noise σ = 1e-4 × bbox diagonal → STED ≈ 0.0100, KG ≈ 0.0505 %).

use gltf_sac::input;
use gltf_sac::metrics::{self, distortion};
use std::time::Instant;

/// A classic sequence from the third-party data (SAC_DATA).
fn load_sequence(name: &str) -> input::Sequence {
    let dir = sac_testdata::require(format!("sequences/{name}"));
    let mesh = dir.join(format!("{name}.ref.obj"));
    let pc2 = dir.join(format!("{name}.pc2"));
    input::load(Some(&mesh), pc2.to_str().unwrap()).expect("load")
}

/// splitmix64 + Box–Muller: deterministic standard normal samples.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

fn add_noise(frames: &[Vec<[f32; 3]>], sigma: f64, seed: u64) -> Vec<Vec<[f32; 3]>> {
    let mut rng = Rng(seed);
    frames
        .iter()
        .map(|f| {
            f.iter()
                .map(|p| {
                    let mut q = *p;
                    for c in &mut q {
                        *c = (*c as f64 + sigma * rng.normal()) as f32;
                    }
                    q
                })
                .collect()
        })
        .collect()
}

#[test]
fn kg_tiny_hand_computed() {
    // One frame, 4 points: centroid (1,1,0); spread Σ|p−c|² = 4·2 = 8.
    let o = vec![vec![
        [0.0f32, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [2.0, 2.0, 0.0],
        [0.0, 2.0, 0.0],
    ]];
    let mut d = o.clone();
    d[0][0] = [0.0, 0.0, 2.0]; // error² = 4
    let tris = [[0u32, 1, 2], [0, 2, 3]];
    let r = distortion(&o, &d, &tris);
    assert!(
        (r.kg - 100.0 * (4.0f64 / 8.0).sqrt()).abs() < 1e-10,
        "{r:?}"
    );
    let diag = 8.0f64.sqrt();
    assert!((r.max_error - 2.0 / diag).abs() < 1e-12);
    assert!((r.rms_error - (4.0f64 / 4.0).sqrt() / diag).abs() < 1e-12);
}

#[test]
fn identical_sequences_give_zero() {
    let grid: Vec<[f32; 3]> = (0..25)
        .map(|i| [(i % 5) as f32, (i / 5) as f32, 0.0])
        .collect();
    let mut tris = Vec::new();
    for y in 0..4u32 {
        for x in 0..4u32 {
            let a = y * 5 + x;
            tris.push([a, a + 1, a + 6]);
            tris.push([a, a + 6, a + 5]);
        }
    }
    let frames: Vec<Vec<[f32; 3]>> = (0..12)
        .map(|f| {
            grid.iter()
                .map(|p| [p[0], p[1], (p[0] * 0.3 + f as f32 * 0.2).sin()])
                .collect()
        })
        .collect();
    let r = distortion(&frames, &frames, &tris);
    assert_eq!(
        r,
        metrics::Distortion {
            kg: 0.0,
            sted: 0.0,
            sted_s: 0.0,
            sted_t: 0.0,
            max_error: 0.0,
            rms_error: 0.0
        }
    );
}

#[test]
#[ignore = "needs SAC_DATA"]
fn identical_cow_gives_zero() {
    let seq = load_sequence("cow");
    let r = distortion(&seq.frames, &seq.frames, &seq.triangles);
    assert_eq!(
        r,
        metrics::Distortion {
            kg: 0.0,
            sted: 0.0,
            sted_s: 0.0,
            sted_t: 0.0,
            max_error: 0.0,
            rms_error: 0.0
        }
    );
}

#[test]
#[ignore = "needs SAC_DATA"]
fn cow_gaussian_noise_calibration() {
    let seq = load_sequence("cow");
    let diag = metrics::bbox_diagonal(&seq.frames[0]);
    let noisy = add_noise(&seq.frames, 1e-4 * diag, 20240613);
    let t = Instant::now();
    let r = distortion(&seq.frames, &noisy, &seq.triangles);
    println!(
        "cow noise σ=1e-4·diag: STED {:.5} (s {:.5}, t {:.5}), KG {:.5} %, max {:.3e}, rms {:.3e}, {:?}",
        r.sted,
        r.sted_s,
        r.sted_t,
        r.kg,
        r.max_error,
        r.rms_error,
        t.elapsed()
    );
    assert!(
        (r.sted / 0.0100 - 1.0).abs() < 0.03,
        "STED {} not within 3 % of 0.0100",
        r.sted
    );
    assert!(
        (r.kg / 0.0505 - 1.0).abs() < 0.03,
        "KG {} not within 3 % of 0.0505",
        r.kg
    );
    // RMS vertex error of isotropic noise: σ·sqrt(3).
    assert!(
        (r.rms_error / (1e-4 * 3f64.sqrt()) - 1.0).abs() < 0.02,
        "{}",
        r.rms_error
    );
}

#[test]
#[ignore = "needs SAC_DATA"]
fn dance_load_and_sted_timing() {
    let t = Instant::now();
    let seq = load_sequence("dance");
    let load = t.elapsed();
    assert_eq!(
        (seq.frames.len(), seq.frames[0].len(), seq.triangles.len()),
        (201, 7061, 14118)
    );
    let diag = metrics::bbox_diagonal(&seq.frames[0]);
    let noisy = add_noise(&seq.frames, 1e-4 * diag, 7);
    let t = Instant::now();
    let r = distortion(&seq.frames, &noisy, &seq.triangles);
    let metric = t.elapsed();
    let t = Instant::now();
    let d = metrics::diameter(&seq.frames[0]);
    println!(
        "dance: load {load:?}, distortion {metric:?} (diameter {d:.4} in {:?}): STED {:.5}, KG {:.5} %",
        t.elapsed(),
        r.sted,
        r.kg
    );
    assert!(r.sted.is_finite() && r.sted > 0.0);
}
