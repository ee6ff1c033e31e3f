//! Time the Manifold Harmonics Basis of an OBJ mesh on one thread.
//!
//! `cargo run --release -p sac-bench --bin basis_timing -- mesh.obj 200`
//!
//! Reads `v x y z` and `f a b c ...` lines (1-based; `a/b/c` forms and polygons fanned).

use faer::sparse::linalg::matmul::sparse_dense_matmul;
use faer::sparse::SparseColMat;
use faer::{Accum, Mat, Par};
use sac_decoder::basis::Basis;
use sac_decoder::eigen::{smallest_eigenpairs_with_stats, ShiftInvert};
use sac_decoder::laplacian::{cotangent_laplacian, lumped_mass};
use std::time::Instant;

fn read_obj(path: &str) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let text = std::fs::read_to_string(path).expect("read OBJ");
    let mut v = Vec::new();
    let mut f = Vec::new();
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f64> = it.take(3).map(|s| s.parse().unwrap()).collect();
                v.push([c[0], c[1], c[2]]);
            }
            Some("f") => {
                let idx: Vec<u32> = it
                    .map(|s| s.split('/').next().unwrap().parse::<u32>().unwrap() - 1)
                    .collect();
                for k in 1..idx.len() - 1 {
                    f.push([idx[0], idx[k], idx[k + 1]]);
                }
            }
            _ => {}
        }
    }
    (v, f)
}

/// Largest residual ‖Lh − λMh‖ of the raw eigenpairs, the largest relative one (among
/// λ > 0) and its index.
fn residuals(
    lap: &SparseColMat<usize, f64>,
    mass: &[f64],
    lam: &[f64],
    h: &Mat<f64>,
) -> (f64, f64, usize) {
    let (n, k) = (h.nrows(), lam.len());
    let mut lh = Mat::<f64>::zeros(n, k);
    sparse_dense_matmul(
        lh.as_mut(),
        Accum::Replace,
        lap.as_ref(),
        h.as_ref(),
        1.0,
        Par::Seq,
    );
    let (mut res_abs, mut res_rel) = (0.0f64, 0.0f64);
    let mut worst_k = 0;
    for j in 0..k {
        let mut r2 = 0.0;
        let mut n2 = 0.0;
        for i in 0..n {
            let r = lh[(i, j)] - lam[j] * mass[i] * h[(i, j)];
            r2 += r * r;
            n2 += (lam[j] * mass[i] * h[(i, j)]).powi(2);
        }
        res_abs = res_abs.max(r2.sqrt());
        if lam[j] > 0.0 && (r2 / n2).sqrt() > res_rel {
            res_rel = (r2 / n2).sqrt();
            worst_k = j;
        }
    }
    (res_abs, res_rel, worst_k)
}

/// ‖HᵀMH − I‖_max: how far the eigenvectors are from M-orthonormal.
fn orthonormality(mass: &[f64], h: &Mat<f64>) -> f64 {
    let (n, k) = (h.nrows(), h.ncols());
    let mut mh = h.clone();
    for j in 0..k {
        for i in 0..n {
            mh[(i, j)] *= mass[i];
        }
    }
    let mut g = Mat::<f64>::zeros(k, k);
    faer::linalg::matmul::matmul(
        g.as_mut(),
        Accum::Replace,
        h.transpose(),
        mh.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut orth = 0.0f64;
    for a in 0..k {
        for b in 0..k {
            orth = orth.max((g[(a, b)] - if a == b { 1.0 } else { 0.0 }).abs());
        }
    }
    orth
}

/// The largest M-norm ‖a_k − b_k‖_M over the first `count` columns, and its column.
fn largest_difference(mass: &[f64], a: &Mat<f64>, b: &Mat<f64>, count: usize) -> (f64, usize) {
    let mut worst = (0.0f64, 0);
    for k in 0..count {
        let d: f64 = (0..mass.len())
            .map(|v| mass[v] * (a[(v, k)] - b[(v, k)]).powi(2))
            .sum::<f64>()
            .sqrt();
        if d > worst.0 {
            worst = (d, k);
        }
    }
    worst
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: basis_timing MESH.obj [l]");
    let l: usize = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(200);
    let (p, t) = read_obj(path);
    let n = p.len();
    println!("n = {n}, m = {}, l = {l}", t.len());

    let t0 = Instant::now();
    let lap = cotangent_laplacian(&p, &t);
    let mass = lumped_mass(&p, &t);
    let t_lap = t0.elapsed().as_secs_f64();

    let t0 = Instant::now();
    let (lam, h, stats) = smallest_eigenpairs_with_stats(&lap, &mass, l + 1).expect("eigen");
    let t_eig_total = t0.elapsed().as_secs_f64();

    // Factorization alone (same σ), to split the eigen time.
    let t0 = Instant::now();
    let t_fact = if stats.dense {
        0.0
    } else {
        let _f = ShiftInvert::new(&lap, &mass, stats.sigma, sac_decoder::eigen::BLOCK).unwrap();
        t0.elapsed().as_secs_f64()
    };

    let k = lam.len();
    let (res_abs, res_rel, worst_k) = residuals(&lap, &mass, &lam, &h);
    let orth = orthonormality(&mass, &h);
    println!("laplacian+mass      {t_lap:.3} s");
    println!(
        "factorization       {t_fact:.3} s (factor nnz {})",
        stats.factor_nnz
    );
    println!("eigen (incl. fact.) {t_eig_total:.3} s  [{} pairs, dense={}, restarts={}, operator columns={}, σ={:.3e}]",
        k, stats.dense, stats.restarts, stats.operator_columns, stats.sigma);
    let t0 = Instant::now();
    let (ncomp, _) = sac_decoder::laplacian::components(&lap);
    let canon =
        Basis::from_eigenpairs(&lam, h.clone(), mass.clone(), ncomp, l).expect("canonicalize");
    let t_canon = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let basis = Basis::derive(&p, &t, l).expect("basis");
    let t_basis = t0.elapsed().as_secs_f64();
    assert_eq!(canon.len(), basis.len());
    println!("canonicalization    {t_canon:.3} s");
    println!("Basis::derive total {t_basis:.3} s");
    println!("largest residual ‖Lh − λMh‖ = {res_abs:.3e} (relative {res_rel:.3e} at k = {worst_k}, λ = {:.4e}); ‖HᵀMH − I‖_max = {orth:.3e}", lam[worst_k]);
    println!(
        "basis l = {} (requested {l}); λ_1 = {:.6e}, λ_l = {:.6e}",
        basis.len(),
        lam[1.min(k - 1)],
        basis.eigenvalues.last().unwrap()
    );
    println!(
        "fingerprint {} bytes, embedded basis {} bytes",
        basis.fingerprint().bytes.len(),
        basis.to_embedded_bytes().len()
    );

    let bytes = basis.to_embedded_bytes();
    let t0 = Instant::now();
    let eb = Basis::from_embedded_bytes(&bytes, n, mass.clone()).expect("embedded");
    let t_emb = t0.elapsed().as_secs_f64();
    let (qerr, _) = largest_difference(&mass, &basis.vectors, &eb.vectors, eb.len());
    println!(
        "embedded: {} bytes ({:.1} bits per vertex per basis vector), parse {t_emb:.4} s, max ‖ΔH_k‖_M = {qerr:.2e}",
        bytes.len(),
        bytes.len() as f64 * 8.0 / (n * basis.len()) as f64
    );
    // Rounding stability: derive again from positions perturbed by 1e-12 relative noise
    // (a stand-in for another platform's rounding) and compare.
    let eps: f64 = std::env::var("SAC_PERTURB")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1e-12);
    let pp: Vec<[f64; 3]> = p
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let r = |c: u64| 1.0 + eps * sac_decoder::eigen::det_random(99 + c, i as u64);
            [q[0] * r(0), q[1] * r(1), q[2] * r(2)]
        })
        .collect();
    let b2 = Basis::derive(&pp, &t, l).expect("basis");
    let (maxd, worst) = if b2.len() == basis.len() {
        largest_difference(&basis.mass, &basis.vectors, &b2.vectors, basis.len())
    } else {
        (0.0, 0)
    };
    println!(
        "perturbed by {eps:e}: l = {}, max ‖ΔH_k‖_M = {maxd:.3e} (k = {worst}), fingerprint check: {:?}",
        b2.len(),
        basis.check_fingerprint(&b2.fingerprint()).map_err(|e| e.to_string())
    );

    if std::env::var("SAC_DENSE_CHECK").is_ok() {
        let t0 = Instant::now();
        let (ld, hd, _) =
            sac_decoder::eigen::smallest_eigenpairs_dense(&lap, &mass, l + 1).expect("dense");
        let t_dense = t0.elapsed().as_secs_f64();
        let bd = Basis::from_eigenpairs(&ld, hd, mass.clone(), ncomp, l).expect("canonicalize");
        let k = basis.len().min(bd.len());
        let (maxd, _) = largest_difference(&mass, &basis.vectors, &bd.vectors, k);
        println!(
            "dense solver ({t_dense:.1} s): l = {}, max ‖ΔH_k‖_M vs sparse = {maxd:.3e}, fingerprint check: {:?}",
            bd.len(),
            basis.check_fingerprint(&bd.fingerprint()).map_err(|e| e.to_string())
        );
    }
}
