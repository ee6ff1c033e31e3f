#![allow(clippy::needless_range_loop)]

use super::*;
use crate::laplacian::tests::{grid, icosphere};
use crate::laplacian::{components, cotangent_laplacian, lumped_mass};

fn bumpy_sphere(levels: usize) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (mut p, t) = icosphere(levels);
    for (i, q) in p.iter_mut().enumerate() {
        let s = 1.0 + 0.05 * det_random(7, i as u64);
        *q = [q[0] * s * 1.3, q[1] * s, q[2] * s * 0.8];
    }
    (p, t)
}

fn perturbed(p: &[[f64; 3]], eps: f64) -> Vec<[f64; 3]> {
    p.iter()
        .enumerate()
        .map(|(i, q)| {
            let r = |c: u64| eps * det_random(99 + c, i as u64);
            [
                q[0] * (1.0 + r(0)),
                q[1] * (1.0 + r(1)),
                q[2] * (1.0 + r(2)),
            ]
        })
        .collect()
}

/// max_k ‖H_k − H'_k‖_M
fn max_diff(a: &Basis, b: &Basis) -> f64 {
    assert_eq!(a.len(), b.len());
    let n = a.mass.len();
    (0..a.len())
        .map(|k| {
            (0..n)
                .map(|v| a.mass[v] * (a.vectors[(v, k)] - b.vectors[(v, k)]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max)
}

#[test]
fn sphere_clusters_are_never_split() {
    let (p, t) = icosphere(3); // 642 vertices, dense path
                               // Eigenvalue multiplicities on this icosphere: 1, 3, 5, then degree 3 splits by the
                               // icosahedral symmetry into 3 + 4 (relative gap 5e-3: two clusters), degree 4 into
                               // 5 + 4 (relative gap 1.2e-4 < 1e-3: one cluster of 9).
    for (requested, expect) in [
        (3, 1),
        (6, 4),
        (11, 9),
        (14, 12),
        (16, 16),
        (24, 16),
        (25, 25),
    ] {
        let b = Basis::derive(&p, &t, requested).unwrap();
        assert_eq!(b.len(), expect, "requested {requested}");
    }
}

#[test]
fn canonical_under_tiny_perturbation_sphere() {
    // Exactly degenerate clusters: the canonical rotation must not depend on rounding.
    let (p, t) = icosphere(4); // 2562 vertices, sparse path
    let a = Basis::derive(&p, &t, 25).unwrap();
    let b = Basis::derive(&perturbed(&p, 1e-12), &t, 25).unwrap();
    assert_eq!(a.len(), 25);
    let d = max_diff(&a, &b);
    eprintln!("1e-12 perturbation: max ‖ΔH‖_M = {d:.2e}");
    assert!(d < 1e-8, "max difference {d}");
    a.check_fingerprint(&b.fingerprint()).unwrap();
}

#[test]
fn canonical_under_tiny_perturbation_irregular() {
    let (p, t) = bumpy_sphere(3);
    let a = Basis::derive(&p, &t, 60).unwrap();
    let b = Basis::derive(&perturbed(&p, 1e-12), &t, 60).unwrap();
    let d = max_diff(&a, &b);
    eprintln!("1e-12 perturbation: max ‖ΔH‖_M = {d:.2e}");
    assert!(d < 1e-8, "max difference {d}");
    // and the probe projection is positive for singletons
    assert!(a.len() >= 55);
}

#[test]
fn basis_is_m_orthonormal() {
    let (p, t) = bumpy_sphere(3);
    let b = Basis::derive(&p, &t, 30).unwrap();
    let n = p.len();
    for i in 0..b.len() {
        for j in 0..b.len() {
            let d: f64 = (0..n)
                .map(|v| b.vectors[(v, i)] * b.mass[v] * b.vectors[(v, j)])
                .sum();
            assert!((d - if i == j { 1.0 } else { 0.0 }).abs() < 1e-10);
        }
    }
}

#[test]
fn two_components_and_small_meshes() {
    let (mut p, mut t) = grid(6);
    let off = p.len() as u32;
    let (p2, t2) = grid(5);
    p.extend(p2.iter().map(|q| [q[0] + 3.0, q[1], q[2]]));
    t.extend(t2.iter().map(|x| [x[0] + off, x[1] + off, x[2] + off]));
    let b = Basis::derive(&p, &t, 10).unwrap();
    assert_eq!(b.eigenvalues[0], 0.0);
    assert_eq!(b.eigenvalues[1], 0.0);
    // the kernel vectors are the component indicators, positive
    assert!(b.vectors[(0, 0)] > 0.0 && b.vectors[(off as usize, 0)] == 0.0);
    assert!(b.vectors[(off as usize, 1)] > 0.0 && b.vectors[(0, 1)] == 0.0);
    let b1 = Basis::derive(&p, &t, 1).unwrap();
    assert_eq!(b1.len(), 1);
    // n < requested
    let (p, t) = grid(2);
    let b = Basis::derive(&p, &t, 100).unwrap();
    assert!(b.len() <= 9 && !b.is_empty());
    let (p, t) = (
        vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        vec![[0u32, 1, 2]],
    );
    let b = Basis::derive(&p, &t, 5).unwrap();
    assert_eq!(b.len(), 3);
}

#[test]
fn fingerprint_detects_differences() {
    let (p, t) = bumpy_sphere(3);
    let a = Basis::derive(&p, &t, 40).unwrap();
    a.check_fingerprint(&a.fingerprint()).unwrap();
    // a different mesh
    let (p2, t2) = bumpy_sphere(3);
    let p2: Vec<[f64; 3]> = p2.iter().map(|q| [q[0] * 1.01, q[1], q[2]]).collect();
    let b = Basis::derive(&p2, &t2, 40).unwrap();
    let e = a.check_fingerprint(&b.fingerprint()).unwrap_err();
    assert!(matches!(e, DecodeError::BasisMismatch { .. }), "{e}");
    // a changed l
    let c = Basis::derive(&p, &t, 20).unwrap();
    let e = a.check_fingerprint(&c.fingerprint()).unwrap_err();
    assert!(format!("{e}").contains("basis size"), "{e}");
    // a vertex permutation (reverse order)
    let n = p.len();
    let pp: Vec<[f64; 3]> = (0..n).map(|v| p[n - 1 - v]).collect();
    let tp: Vec<[u32; 3]> = t
        .iter()
        .map(|x| x.map(|i| (n - 1 - i as usize) as u32))
        .collect();
    let d = Basis::derive(&pp, &tp, 40).unwrap();
    let e = a.check_fingerprint(&d.fingerprint()).unwrap_err();
    assert!(format!("{e}").contains("basis vector"), "{e}");
    // malformed
    assert!(a
        .check_fingerprint(&Fingerprint {
            bytes: vec![1, 2, 3]
        })
        .is_err());
    let mut f = a.fingerprint();
    f.bytes.pop();
    assert!(a.check_fingerprint(&f).is_err());
    // SAF2 is 24 + 2·l bytes; a rounding of the projections' last bit still matches, a
    // change of 0.02 does not
    let mut f = a.fingerprint();
    assert_eq!(f.bytes.len(), 24 + 2 * a.len());
    let last = f.bytes.len() - 2;
    let s = i16::from_le_bytes([f.bytes[last], f.bytes[last + 1]]);
    f.bytes[last..].copy_from_slice(&(s + 1).to_le_bytes());
    a.check_fingerprint(&f).unwrap();
    f.bytes[last..].copy_from_slice(&(s + 21).to_le_bytes());
    let e = a.check_fingerprint(&f).unwrap_err();
    assert!(
        format!("{e}").contains(&format!("H_{}", a.len() - 1)),
        "{e}"
    );
    // the eigenvalue sum off by 1e-4 relative
    let mut f = a.fingerprint();
    let sum: f64 = a.eigenvalues.iter().sum();
    f.bytes[16..24].copy_from_slice(&(sum * (1.0 + 1e-4)).to_le_bytes());
    let e = a.check_fingerprint(&f).unwrap_err();
    assert!(format!("{e}").contains("eigenvalue sum"), "{e}");
}

/// Fingerprints of earlier encoders (SAF1: every eigenvalue and projection as f32) still
/// check, with their per-eigenvalue test.
#[test]
fn saf1_fingerprints_still_check() {
    let (p, t) = bumpy_sphere(3);
    let a = Basis::derive(&p, &t, 40).unwrap();
    let saf1 = |lambda_scale: f64| {
        let mut b = b"SAF1".to_vec();
        b.extend_from_slice(&(a.vectors.nrows() as u32).to_le_bytes());
        b.extend_from_slice(&(a.len() as u32).to_le_bytes());
        b.extend_from_slice(&(a.mass.iter().sum::<f64>() as f32).to_le_bytes());
        for (k, &x) in a.eigenvalues.iter().enumerate() {
            let x = if k == 5 { x * lambda_scale } else { x };
            b.extend_from_slice(&(x as f32).to_le_bytes());
        }
        for x in a.fingerprint_projections() {
            b.extend_from_slice(&(x as f32).to_le_bytes());
        }
        Fingerprint { bytes: b }
    };
    assert_eq!(saf1(1.0).bytes.len(), 16 + 8 * a.len());
    a.check_fingerprint(&saf1(1.0)).unwrap();
    let e = a.check_fingerprint(&saf1(1.001)).unwrap_err();
    assert!(format!("{e}").contains("λ_5"), "{e}");
}

#[test]
fn embedded_round_trip_and_hostile_input() {
    let (p, t) = bumpy_sphere(2);
    let a = Basis::derive(&p, &t, 20).unwrap();
    let n = p.len();
    let bytes = a.to_embedded_bytes();
    assert_eq!(bytes.len(), 12 + 4 * a.len() + a.len() * (4 + 2 * n));
    let b = Basis::from_embedded_bytes(&bytes, n, a.mass.clone()).unwrap();
    assert_eq!(b.len(), a.len());
    for k in 0..a.len() {
        let scale = (0..n).map(|v| a.vectors[(v, k)].abs()).fold(0.0, f64::max);
        for v in 0..n {
            assert!(
                (a.vectors[(v, k)] - b.vectors[(v, k)]).abs() <= scale * (0.5 / 32767.0 + 1e-6)
            );
        }
        assert!(
            (a.eigenvalues[k] - b.eigenvalues[k]).abs() <= 1e-6 * a.eigenvalues[k].abs() + 1e-30
        );
    }
    let m = a.mass.clone();
    assert!(Basis::from_embedded_bytes(&bytes[..bytes.len() - 1], n, m.clone()).is_err());
    assert!(Basis::from_embedded_bytes(&bytes[..7], n, m.clone()).is_err());
    assert!(Basis::from_embedded_bytes(&[], n, m.clone()).is_err());
    assert!(Basis::from_embedded_bytes(&bytes, n + 1, m.clone()).is_err());
    assert!(Basis::from_embedded_bytes(&bytes, n, m[..n - 1].to_vec()).is_err());
    let mut extra = bytes.clone();
    extra.push(0);
    assert!(Basis::from_embedded_bytes(&extra, n, m.clone()).is_err());
    // huge declared counts: error before any allocation
    let mut hostile = bytes[..12].to_vec();
    hostile[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(Basis::from_embedded_bytes(&hostile, n, m.clone()).is_err());
    let mut hostile = bytes.clone();
    hostile[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(Basis::from_embedded_bytes(&hostile, u32::MAX as usize, vec![1.0; 0]).is_err());
    let mut bad_scale = bytes.clone();
    let at = 12 + 4 * a.len();
    bad_scale[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert!(Basis::from_embedded_bytes(&bad_scale, n, m.clone()).is_err());
    let mut bad_magic = bytes.clone();
    bad_magic[0] = b'X';
    assert!(matches!(
        Basis::from_embedded_bytes(&bad_magic, n, m),
        Err(DecodeError::BadMagic { .. })
    ));
}

#[test]
fn sparse_and_dense_solvers_give_the_same_canonical_basis() {
    // Two unrelated algorithms (block Krylov–Schur vs dense tridiagonal QR) round
    // differently: a stand-in for two platforms.
    for (levels, bumpy) in [(3usize, true), (3, false)] {
        let (p, t) = if bumpy {
            bumpy_sphere(levels)
        } else {
            icosphere(levels)
        };
        let lap = cotangent_laplacian(&p, &t);
        let mass = lumped_mass(&p, &t);
        let (ncomp, _) = components(&lap);
        let (ls, hs, st) = crate::eigen::smallest_eigenpairs_with_stats(&lap, &mass, 41).unwrap();
        assert!(!st.dense);
        let (ld, hd, st) = crate::eigen::smallest_eigenpairs_dense(&lap, &mass, 41).unwrap();
        assert!(st.dense);
        let a = Basis::from_eigenpairs(&ls, hs, mass.clone(), ncomp, 40).unwrap();
        let b = Basis::from_eigenpairs(&ld, hd, mass.clone(), ncomp, 40).unwrap();
        let d = max_diff(&a, &b);
        eprintln!("sparse vs dense (bumpy={bumpy}): max ‖ΔH‖_M = {d:.2e}");
        assert!(d < 1e-8, "bumpy={bumpy}: max difference {d}");
        a.check_fingerprint(&b.fingerprint()).unwrap();
    }
}

#[test]
fn deterministic_and_robust_inputs() {
    let (p, t) = bumpy_sphere(2);
    let a = Basis::derive(&p, &t, 30).unwrap();
    let b = Basis::derive(&p, &t, 30).unwrap();
    assert!(a
        .eigenvalues
        .iter()
        .zip(&b.eigenvalues)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(a.to_embedded_bytes(), b.to_embedded_bytes());
    // a zero-area triangle among good ones: finite basis
    let (mut p, mut t) = grid(12);
    p.push([0.5, 0.5, 0.0]); // duplicate of the centre vertex
    let extra = (p.len() - 1) as u32;
    t.push([0, 1, extra]);
    t.push([extra, 1, 14]);
    t.push([extra, extra, 14]); // repeated corner
    p[extra as usize] = [0.5 / 12.0, 0.0, 0.0]; // on the edge 0–1: both triangles are flat
    t.push([extra, 13, 14]);
    let b = Basis::derive(&p, &t, 20).unwrap();
    assert!(b.eigenvalues.iter().all(|x| x.is_finite()));
    assert!((0..b.len()).all(|k| (0..p.len()).all(|v| b.vectors[(v, k)].is_finite())));
    // hostile requests
    assert!(Basis::derive(&p, &t, usize::MAX).is_ok());
    assert!(Basis::derive(&p, &[[0, 1, 999]], 3).is_err());
    assert!(Basis::derive(&[], &[], 3).is_err());
    let mut bad = p.clone();
    bad[0][0] = f64::NAN;
    assert!(Basis::derive(&bad, &t, 3).is_err());
    // a vertex touching only degenerate triangles gets a tiny mass and stays connected
    // through tiny edge weights (laplacian.rs): the basis is finite and M-orthonormal
    let (mut p, mut t) = grid(3);
    p.push([2.0, 0.0, 0.0]);
    let v = (p.len() - 1) as u32;
    t.push([0, 1, v]); // collinear
    let b = Basis::derive(&p, &t, 5).unwrap();
    assert!((0..b.len()).all(|k| (0..p.len()).all(|r| b.vectors[(r, k)].is_finite())));
}
