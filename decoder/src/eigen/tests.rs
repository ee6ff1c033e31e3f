use super::*;
use crate::laplacian::tests::{grid, icosphere};
use crate::laplacian::{cotangent_laplacian, lumped_mass};

fn check_pairs(l: &SparseColMat<usize, f64>, m: &[f64], lam: &[f64], h: &Mat<f64>) -> (f64, f64) {
    let n = m.len();
    let k = lam.len();
    let mut lh = Mat::<f64>::zeros(n, k);
    sparse_dense_matmul(
        lh.as_mut(),
        Accum::Replace,
        l.as_ref(),
        h.as_ref(),
        1.0,
        Par::Seq,
    );
    let mut res: f64 = 0.0;
    for j in 0..k {
        let mut r2 = 0.0;
        for i in 0..n {
            let r = lh[(i, j)] - lam[j] * m[i] * h[(i, j)];
            r2 += r * r / m[i];
        }
        res = res.max(r2.sqrt() / lam[j].abs().max(1.0));
    }
    let mut orth: f64 = 0.0;
    for a in 0..k {
        for bb in 0..k {
            let d: f64 = (0..n).map(|i| h[(i, a)] * m[i] * h[(i, bb)]).sum();
            orth = orth.max((d - if a == bb { 1.0 } else { 0.0 }).abs());
        }
    }
    (res, orth)
}

#[test]
fn grid_neumann_eigenvalues() {
    // Unit square, free boundary: λ = π²(i² + j²): 0, π², π², 2π², 4π², 4π², 5π², 5π² ...
    let mut exact: Vec<f64> = Vec::new();
    for i in 0..6 {
        for j in 0..6 {
            exact.push(std::f64::consts::PI.powi(2) * (i * i + j * j) as f64);
        }
    }
    exact.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let mut prev_err = f64::INFINITY;
    for &k in &[16usize, 32, 48] {
        let (p, t) = grid(k);
        let l = cotangent_laplacian(&p, &t);
        let m = lumped_mass(&p, &t);
        let (lam, h) = smallest_eigenpairs(&l, &m, 10).unwrap();
        let (res, orth) = check_pairs(&l, &m, &lam, &h);
        assert!(res < 1e-8 && orth < 1e-10, "k={k} res {res} orth {orth}");
        assert!(lam[0].abs() < 1e-10);
        let err = (1..10)
            .map(|i| ((lam[i] - exact[i]) / exact[i]).abs())
            .fold(0.0, f64::max);
        assert!(err < prev_err, "no convergence: {err} after {prev_err}");
        prev_err = err;
        if k == 48 {
            assert!(err < 0.02, "relative error {err}: {lam:?}");
        }
    }
}

#[test]
fn sphere_eigenvalues_and_multiplicities() {
    let (p, t) = icosphere(4); // 2562 vertices: sparse path
    let l = cotangent_laplacian(&p, &t);
    let m = lumped_mass(&p, &t);
    let (lam, h, stats) = smallest_eigenpairs_with_stats(&l, &m, 16).unwrap();
    assert!(!stats.dense);
    let (res, orth) = check_pairs(&l, &m, &lam, &h);
    assert!(res < 1e-8 && orth < 1e-10, "res {res} orth {orth}");
    let mut idx = 0;
    for deg in 0..4usize {
        let exact = (deg * (deg + 1)) as f64;
        for _ in 0..(2 * deg + 1) {
            assert!(
                (lam[idx] - exact).abs() < 0.01 * exact.max(1.0),
                "λ_{idx} = {} vs {exact}",
                lam[idx]
            );
            idx += 1;
        }
    }
}

#[test]
fn sparse_matches_dense() {
    let (p, t) = icosphere(3); // 642 vertices
    let mut p = p;
    for (i, q) in p.iter_mut().enumerate() {
        // break the symmetry a little so the spectrum is simple
        let s = 1.0 + 0.05 * det_random(7, i as u64);
        *q = [q[0] * s * 1.3, q[1] * s, q[2] * s * 0.8];
    }
    let l = cotangent_laplacian(&p, &t);
    let m = lumped_mass(&p, &t);
    let count = 40;
    let (ls, hs, st) = smallest_eigenpairs_with_stats(&l, &m, count).unwrap();
    assert!(!st.dense);
    let y0 = {
        let n = m.len();
        let a: f64 = m.iter().sum();
        Mat::<f64>::from_fn(n, 1, |i, _| (m[i] / a).sqrt())
    };
    let yd = dense_path(&l, &m, y0.as_ref(), count - 1).unwrap();
    let mut hd = Mat::<f64>::zeros(m.len(), count);
    hd.as_mut().subcols_mut(0, 1).copy_from(&y0);
    hd.as_mut().subcols_mut(1, count - 1).copy_from(&yd);
    for j in 0..count {
        for i in 0..m.len() {
            hd[(i, j)] /= m[i].sqrt();
        }
    }
    for j in 1..count {
        let hj = hd.as_ref().col(j);
        let mut lh = Mat::<f64>::zeros(m.len(), 1);
        sparse_dense_matmul(
            lh.as_mut(),
            Accum::Replace,
            l.as_ref(),
            hj.as_mat(),
            1.0,
            Par::Seq,
        );
        let ld: f64 = (0..m.len()).map(|i| hj[i] * lh[(i, 0)]).sum();
        assert!(
            ((ls[j] - ld) / ld).abs() < 1e-8,
            "λ_{j}: sparse {} dense {}",
            ls[j],
            ld
        );
    }
    let (res, orth) = check_pairs(&l, &m, &ls, &hs);
    assert!(res < 1e-8 && orth < 1e-10, "res {res} orth {orth}");
}

#[test]
fn two_components_two_zero_eigenvalues() {
    let (mut p, mut t) = grid(20);
    let off = p.len() as u32;
    let (p2, t2) = grid(25);
    p.extend(p2.iter().map(|q| [q[0] * 0.5 + 3.0, q[1] * 0.5, q[2]]));
    t.extend(t2.iter().map(|x| [x[0] + off, x[1] + off, x[2] + off]));
    let l = cotangent_laplacian(&p, &t);
    let m = lumped_mass(&p, &t);
    let (lam, h, st) = smallest_eigenpairs_with_stats(&l, &m, 12).unwrap();
    assert_eq!(st.components, 2);
    assert!(!st.dense);
    assert_eq!(lam[0], 0.0);
    assert_eq!(lam[1], 0.0);
    assert!(lam[2] > 1.0);
    let (res, orth) = check_pairs(&l, &m, &lam, &h);
    assert!(res < 1e-8 && orth < 1e-10, "res {res} orth {orth}");
    // the unit square's first nonzero is π², the half square's 4π²
    assert!((lam[2] / std::f64::consts::PI.powi(2) - 1.0).abs() < 0.02);
}

#[test]
fn errors_not_panics() {
    let (p, t) = grid(4);
    let l = cotangent_laplacian(&p, &t);
    let mut m = lumped_mass(&p, &t);
    assert!(matches!(
        smallest_eigenpairs(&l, &m, 26),
        Err(DecodeError::BadCount { .. })
    ));
    m[3] = 0.0;
    assert!(smallest_eigenpairs(&l, &m, 3).is_err());
    m[3] = f64::NAN;
    assert!(smallest_eigenpairs(&l, &m, 3).is_err());
    assert!(smallest_eigenpairs(&l, &m[..5], 3).is_err());
}
