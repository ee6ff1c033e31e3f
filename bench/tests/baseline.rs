//! PCA baselines and the rate–distortion sweep (bench/src).

use gltf_sac::input::{self, Sequence};
use sac_bench::bench::{self, Codec, Grid};
use sac_bench::pca::{self, PcaModel};
use sac_bench::shape_pca::ShapePca;
use sac_bench::trajectory_pca::TrajectoryPca;

/// Frames whose displacements from frame 0 have exact rank `k` (plus the mean).
fn rank_k_frames(n: usize, frames: usize, k: usize) -> Vec<Vec<[f32; 3]>> {
    let base: Vec<[f32; 3]> = (0..n)
        .map(|v| {
            let t = v as f32 * 0.37;
            [t.cos(), t.sin(), v as f32 / n as f32]
        })
        .collect();
    (0..frames)
        .map(|f| {
            base.iter()
                .enumerate()
                .map(|(v, p)| {
                    let mut q = *p;
                    if f > 0 {
                        for j in 0..k {
                            let shape = ((v * (j + 3)) as f32 * 0.71).sin();
                            let w = ((f * (j + 1)) as f32 * 0.13).cos() * 0.1;
                            q[j % 3] += w * shape;
                        }
                    }
                    q
                })
                .collect()
        })
        .collect()
}

fn max_abs_error(a: &[Vec<[f32; 3]>], b: &[Vec<[f32; 3]>]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y))
        .flat_map(|(p, q)| (0..3).map(move |c| (p[c] as f64 - q[c] as f64).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn exact_rank_k_is_reconstructed_with_k_components() {
    let (n, nf, k) = (60, 25, 4);
    let frames = rank_k_frames(n, nf, k);
    let shape = ShapePca::fit(&frames).unwrap();
    let traj = TrajectoryPca::fit(&frames).unwrap();
    // one component short leaves a visible error, k components float precision
    let (c, _) = shape.code(k, 1e-7).unwrap();
    assert!(max_abs_error(&frames, &c.frames) < 2e-6, "shape PCA");
    let (c, _) = shape.code(k - 1, 1e-7).unwrap();
    assert!(max_abs_error(&frames, &c.frames) > 1e-3);
    let (c, _) = traj.code(k, 1e-7).unwrap();
    assert!(max_abs_error(&frames, &c.frames) < 2e-6, "trajectory PCA");
    let (c, _) = traj.code(k - 1, 1e-7).unwrap();
    assert!(max_abs_error(&frames, &c.frames) > 1e-3);
    // frame 0 is the base mesh, exactly
    assert_eq!(c.frames[0], frames[0]);
}

#[test]
fn bits_are_the_stream_and_it_decodes_to_the_encoders_frames() {
    let frames = rank_k_frames(80, 30, 6);
    let data = faer::Mat::from_fn(3 * 80, 29, |r, f| {
        frames[f + 1][r / 3][r % 3] as f64 - frames[0][r / 3][r % 3] as f64
    });
    let model = PcaModel::fit(data).unwrap();
    for (k, q) in [(3, 1e-2), (6, 1e-4), (10, 1e-3)] {
        let c = model.encode(k, q).unwrap();
        assert_eq!(c.bits.total(), c.bytes.len() as u64 * 8);
        assert!(c.bits.basis > 0 && c.bits.coefficients > 0 && c.bits.mean > 0);
        let d = pca::decode(&c.bytes).unwrap();
        assert_eq!(d, c.decoded(), "k {k} q {q}");
    }
    // coarser steps cost fewer bits
    let fine = model.encode(6, 1e-4).unwrap().bits.total();
    let coarse = model.encode(6, 1e-2).unwrap().bits.total();
    assert!(coarse < fine, "{coarse} vs {fine}");
    // bad requests and streams are errors, not panics
    assert!(model.encode(0, 1e-3).is_err());
    assert!(model.encode(1000, 1e-3).is_err());
    assert!(model.encode(3, 0.0).is_err());
    assert!(model.encode(3, 1e-30).is_err());
    let c = model.encode(3, 1e-3).unwrap();
    for cut in [0, 7, 16, c.bytes.len() / 2, c.bytes.len() - 1] {
        assert!(pca::decode(&c.bytes[..cut]).is_err());
    }
}

fn sample(name: &str) -> Sequence {
    let dir = sac_bench::workspace_root().join("samples");
    input::load(
        Some(&dir.join(format!("{name}.obj"))),
        &dir.join(format!("{name}.mdd")).to_string_lossy(),
    )
    .unwrap()
}

#[test]
fn sweep_on_the_wave_sample() {
    let mut seq = sample("wave");
    seq.frames.truncate(20);
    let grid = Grid {
        sac: vec![(30, 8e-3, 0, 0.0), (30, 1e-3, 0, 0.0)],
        gltfpack_vp: vec![10, 14],
        ..Grid::quick()
    };
    let gp = sac_bench::gltfpack::find(&sac_bench::workspace_root());
    if gp.is_none() {
        println!("SKIPPED: the gltfpack part (set GLTFPACK or npm ci)");
    }
    let tmp = std::env::temp_dir().join(format!("gltf-sac-baseline-{}", std::process::id()));
    let r = bench::sweep(&seq, &grid, gp.as_deref(), &tmp, |_| {}).unwrap();
    let count = |c| r.points.iter().filter(|p| p.codec == c).count();
    assert_eq!(count(Codec::Sac), 2);
    assert_eq!(count(Codec::ShapePca), 4);
    assert_eq!(count(Codec::TrajectoryPca), 4);
    assert_eq!(count(Codec::TrajectoryPcaPredicted), 4);
    // the same frames as trajectory PCA's, in at most as many bits
    let of = |c| r.points.iter().filter(move |p| p.codec == c);
    for (a, b) in of(Codec::TrajectoryPca).zip(of(Codec::TrajectoryPcaPredicted)) {
        assert_eq!((a.kg, a.sted, &a.setting), (b.kg, b.sted, &b.setting));
        assert!(b.bpvf <= a.bpvf, "{b:?} against {a:?}");
    }
    assert_eq!(count(Codec::Gltfpack), if gp.is_some() { 2 } else { 0 });
    for p in &r.points {
        assert!(
            p.bpvf > 0.0 && p.kg.is_finite() && p.sted.is_finite(),
            "{p:?}"
        );
    }
    // finer settings of one codec cost more and distort less
    for c in [Codec::Sac, Codec::Gltfpack] {
        let v: Vec<_> = r.points.iter().filter(|p| p.codec == c).collect();
        if v.len() == 2 {
            assert!(v[1].bpvf > v[0].bpvf && v[1].kg < v[0].kg, "{c:?}: {v:?}");
        }
    }
    let md = bench::markdown(std::slice::from_ref(&r), true);
    assert!(md.contains("| wave | STED 0.04") && md.contains("trajectory PCA"));
    let charts = bench::write_charts(&r, &tmp).unwrap();
    assert_eq!(charts.len(), 2);
    let svg = std::fs::read_to_string(&charts[1]).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("shape PCA"));
    std::fs::remove_dir_all(&tmp).ok();
}
