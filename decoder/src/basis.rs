//! The canonical Manifold Harmonics Basis the decoder rebuilds from the base mesh.
//!
//! # Derivation
//! [`Basis::derive`] assembles the cotangent Laplacian L and lumped mass M
//! ([`crate::laplacian`]), computes the `requested + 1` smallest eigenpairs of L h = λ M h
//! ([`crate::eigen`]), cuts the basis at a spectral gap and makes it canonical.
//!
//! # Clusters and the cut-off (gap rule)
//! Consecutive eigenvalues λ_{k−1} ≤ λ_k belong to the same cluster when
//! `λ_k − λ_{k−1} ≤ CLUSTER_RELATIVE_GAP · λ_k` (1e-3). The basis size l is the largest
//! cluster boundary ≤ `requested`, so a cluster is never split (its vectors are only defined
//! together). The kernel (one exact constant per connected component, λ = 0) is exact and
//! canonical by construction, so l may fall inside it. Outside clusters the eigen solver's
//! relative residual (≤ 1e-12) moves an eigenvector by at most ≈ 1e-12 / 1e-3 = 1e-9 — well
//! below the 1e-6 cross-platform target; a pair within the threshold is treated as one
//! cluster and canonicalized together.
//!
//! # Canonical signs and rotations
//! For a cluster of c vectors H_c (n × c, M-orthonormal) we project fixed "white noise"
//! probe functions r_j(v) = splitmix64(PROBE_SEED, j·n + v) ∈ [−1, 1) (integer-exact on
//! every platform, see [`crate::eigen::det_random`]): P = H_cᵀ M [r_0 … r_{q−1}]. Probe
//! columns are taken in order and Gram–Schmidt-orthogonalized; a probe is accepted when at
//! least `PROBE_ACCEPT` (10 %) of its norm is new, until c are accepted. The accepted
//! orthonormal directions Q (c × c) define the canonical rotation H_c ← H_c Q, after which
//! the probe projection matrix is upper triangular with a positive diagonal. For c = 1 this
//! is simply "⟨h, r_0⟩_M > 0". White noise has content at every frequency, so no cluster is
//! orthogonal to it; the result depends only on the mesh (positions, triangles, vertex order),
//! not on the rounding of the solver, up to (residual / gap) × (conditioning of P).
//! The eigenvalues stored for a cluster are its Ritz values in ascending order; inside a
//! cluster the vectors are a canonical orthonormal basis of the span, not paired with
//! individual eigenvalues.

use crate::eigen::{det_random, smallest_eigenpairs};
use crate::laplacian::{components, cotangent_laplacian, lumped_mass};
use crate::DecodeError;
use faer::Mat;

/// Relative eigenvalue gap below which consecutive eigenpairs form one cluster.
pub const CLUSTER_RELATIVE_GAP: f64 = 1e-3;
/// Seed of the canonicalization probes.
pub const PROBE_SEED: u64 = 0x5AC0_0001;
/// Units of the stored probe projections in a `SAF2` fingerprint: 1/1024.
const PROJECTION_UNITS: f64 = 1024.0;

/// Seed of the fingerprint probe (independent of the canonicalization probes).
pub const FINGERPRINT_SEED: u64 = 0x5AC0_F1F1;
/// A probe is accepted for a cluster when this fraction of its projection is new.
pub const PROBE_ACCEPT: f64 = 0.1;

/// First `len()` Manifold Harmonics of a mesh: eigenvalues ascending, vectors n × l,
/// M-orthonormal, in canonical signs/rotations so that two machines derive the same basis.
#[derive(Debug, Clone)]
pub struct Basis {
    pub eigenvalues: Vec<f64>,
    /// Column k is H_k sampled at the vertices.
    pub vectors: Mat<f64>,
    /// Lumped mass per vertex used for the inner product.
    pub mass: Vec<f64>,
}

/// A compact summary of a basis, stored by the encoder and checked by the decoder.
///
/// Layout (little-endian), `SAF2` (what the encoder writes), 24 + 2·l bytes:
/// - `b"SAF2"`;
/// - u32 n (vertices), u32 l (basis size), f32 total surface area (Σ mass);
/// - f64 Σ_k λ_k (the eigenvalues' sum);
/// - l × i16 round(1024 · s_k), clamped to ±32767, with s_k = √n · ⟨H_k, q⟩_M / ‖q‖_M and q
///   the white-noise probe with [`FINGERPRINT_SEED`] (q(v) = det_random(FINGERPRINT_SEED, v)).
///
/// `SAF1` (earlier encoders; still read), 16 + 8·l bytes: magic, n, l, area as above, then
/// l × f32 λ_k and l × f32 s_k. SAF2 is a quarter of the size (each of RobotExpressive's 70
/// streams repeats its fingerprint) and checks as much: a different basis vector moves its
/// s_k by order 1, far beyond the 1/2048 rounding.
#[derive(Debug, Clone, PartialEq)]
pub struct Fingerprint {
    pub bytes: Vec<u8>,
}

fn probe_value(seed: u64, j: usize, n: usize, v: usize) -> f64 {
    det_random(
        seed,
        (j as u64).wrapping_mul(n as u64).wrapping_add(v as u64),
    )
}

fn read_u32(b: &[u8], at: usize) -> Option<u32> {
    b.get(at..at + 4)
        .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}
fn read_f32(b: &[u8], at: usize) -> Option<f32> {
    read_u32(b, at).map(f32::from_bits)
}

impl Basis {
    /// Derive the basis of a mesh whose every vertex is referenced by a triangle. `requested`
    /// is the wished number of bases; the result may hold fewer (cut at a spectral gap, or n).
    pub fn derive(
        positions: &[[f64; 3]],
        triangles: &[[u32; 3]],
        requested: usize,
    ) -> Result<Basis, DecodeError> {
        let n = positions.len();
        if n == 0 {
            return Err(DecodeError::BadMesh("no vertices".into()));
        }
        if positions.iter().any(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(DecodeError::BadMesh("non-finite vertex position".into()));
        }
        if let Some(t) = triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= n))
        {
            return Err(DecodeError::BadMesh(format!(
                "triangle {t:?} references a vertex ≥ {n}"
            )));
        }
        let lap = cotangent_laplacian(positions, triangles);
        let mass = lumped_mass(positions, triangles);
        if requested == 0 {
            return Ok(Basis {
                eigenvalues: Vec::new(),
                vectors: Mat::zeros(n, 0),
                mass,
            });
        }
        let count = requested.saturating_add(1).min(n);
        let (lambda, h) = smallest_eigenpairs(&lap, &mass, count)?;
        let (ncomp, _) = components(&lap);
        Basis::from_eigenpairs(&lambda, h, mass, ncomp, requested)
    }

    /// The canonical basis from raw eigenpairs (ascending `lambda`, M-orthonormal columns of
    /// `h`, the first `ncomp` being the exact kernel as [`crate::eigen`] returns it): cut at
    /// the largest cluster boundary ≤ `requested` and canonicalize every cluster. The last
    /// computed pair only serves to see whether `requested` is a boundary; if all n pairs are
    /// given, n is a boundary.
    pub fn from_eigenpairs(
        lambda: &[f64],
        h: Mat<f64>,
        mass: Vec<f64>,
        ncomp: usize,
        requested: usize,
    ) -> Result<Basis, DecodeError> {
        let n = h.nrows();
        let count = lambda.len();
        if h.ncols() != count || mass.len() != n {
            return Err(DecodeError::BadMesh("eigenpair shapes do not match".into()));
        }
        let ncomp = ncomp.min(count);
        // Cluster boundaries: b splits [0, b) from [b, count).
        let is_boundary = |b: usize| -> bool {
            if b <= ncomp {
                return true;
            }
            if b >= count {
                return count == n;
            }
            lambda[b] - lambda[b - 1] > CLUSTER_RELATIVE_GAP * lambda[b].abs()
        };
        let mut l = requested.min(count);
        while l > 0 && !is_boundary(l) {
            l -= 1;
        }
        let mut vectors = h.as_ref().subcols(0, l).to_owned();
        let eigenvalues = lambda[..l].to_vec();

        // Canonicalize each cluster in [ncomp, l).
        let mut s = ncomp.min(l);
        while s < l {
            let mut e = s + 1;
            while e < l && !is_boundary(e) {
                e += 1;
            }
            canonicalize_cluster(&mut vectors, &mass, s, e)?;
            s = e;
        }
        Ok(Basis {
            eigenvalues,
            vectors,
            mass,
        })
    }
    pub fn len(&self) -> usize {
        self.eigenvalues.len()
    }
    pub fn is_empty(&self) -> bool {
        self.eigenvalues.is_empty()
    }

    /// Projection s_k of every vector on the fingerprint probe (see [`Fingerprint`]).
    fn fingerprint_projections(&self) -> Vec<f64> {
        let n = self.vectors.nrows();
        let q: Vec<f64> = (0..n)
            .map(|v| det_random(FINGERPRINT_SEED, v as u64))
            .collect();
        let qn: f64 = (0..n)
            .map(|v| self.mass[v] * q[v] * q[v])
            .sum::<f64>()
            .sqrt();
        let scale = if qn > 0.0 {
            (n as f64).sqrt() / qn
        } else {
            0.0
        };
        (0..self.len())
            .map(|k| {
                let col = self.vectors.col(k);
                (0..n).map(|v| self.mass[v] * q[v] * col[v]).sum::<f64>() * scale
            })
            .collect()
    }

    pub fn fingerprint(&self) -> Fingerprint {
        let n = self.vectors.nrows();
        let l = self.len();
        let mut b = Vec::with_capacity(Fingerprint::len_for(b"SAF2", l));
        b.extend_from_slice(b"SAF2");
        b.extend_from_slice(&(n as u32).to_le_bytes());
        b.extend_from_slice(&(l as u32).to_le_bytes());
        b.extend_from_slice(&(self.mass.iter().sum::<f64>() as f32).to_le_bytes());
        b.extend_from_slice(&self.eigenvalues.iter().sum::<f64>().to_le_bytes());
        for x in self.fingerprint_projections() {
            b.extend_from_slice(&stored_projection(x).to_le_bytes());
        }
        Fingerprint { bytes: b }
    }

    /// Ok if `stored` matches this basis within the tolerance cross-platform rounding allows:
    /// n and l equal; area to 1e-5 relative; eigenvalues (each in SAF1, their sum in SAF2) to
    /// 1e-5 relative (+1e-9 · 4π/area absolute per eigenvalue); every projection s_k to 1e-2
    /// absolute (s_k is of order 1; a flipped sign, a rotated cluster or a permuted vertex
    /// order changes it by order 1).
    pub fn check_fingerprint(&self, stored: &Fingerprint) -> Result<(), DecodeError> {
        let b = &stored.bytes;
        let mismatch = |detail: String| Err(DecodeError::BasisMismatch { detail });
        let saf2 = b.get(0..4) == Some(b"SAF2");
        if b.len() < 16 || !(saf2 || &b[0..4] == b"SAF1") {
            return mismatch("stored fingerprint is malformed (bad magic or too short)".into());
        }
        let n = read_u32(b, 4).unwrap_or(0) as usize;
        let l = read_u32(b, 8).unwrap_or(0) as usize;
        let area = read_f32(b, 12).unwrap_or(f32::NAN) as f64;
        if n != self.vectors.nrows() {
            return mismatch(format!(
                "vertex count: stored {n}, derived {}",
                self.vectors.nrows()
            ));
        }
        if l != self.len() {
            return mismatch(format!("basis size l: stored {l}, derived {}", self.len()));
        }
        let expected = Fingerprint::len_for(&b[0..4], l);
        if b.len() != expected {
            return mismatch(format!(
                "stored fingerprint has {} bytes, expected {expected}",
                b.len()
            ));
        }
        let my_area: f64 = self.mass.iter().sum();
        if (area - my_area).abs().is_nan() || (area - my_area).abs() > 1e-5 * my_area.abs() {
            return mismatch(format!("surface area: stored {area}, derived {my_area}"));
        }
        let abs_tol = 1e-9 * 4.0 * std::f64::consts::PI / my_area.max(f64::MIN_POSITIVE);
        let differs = |a: f64, d: f64, abs: f64| {
            (a - d).abs().is_nan() || (a - d).abs() > 1e-5 * d.abs() + abs
        };
        if saf2 {
            let a = b.get(16..24).map_or(f64::NAN, |s| {
                f64::from_le_bytes([s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7]])
            });
            let d: f64 = self.eigenvalues.iter().sum();
            if differs(a, d, abs_tol * l as f64) {
                return mismatch(format!(
                    "eigenvalue sum: stored {a:.9e}, derived {d:.9e} (different mesh?)"
                ));
            }
        } else {
            let mut bad = Vec::new();
            for k in 0..l {
                let a = read_f32(b, 16 + 4 * k).unwrap_or(f32::NAN) as f64;
                let d = self.eigenvalues[k];
                if differs(a, d, abs_tol) {
                    bad.push((k, a, d));
                }
            }
            if let Some(&(k, a, d)) = bad.first() {
                return mismatch(format!(
                    "{} eigenvalue(s) differ, first λ_{k}: stored {a:.7e}, derived {d:.7e} (different mesh?)",
                    bad.len()
                ));
            }
        }
        let proj = self.fingerprint_projections();
        let mut bad = Vec::new();
        for (k, &d) in proj.iter().enumerate() {
            let (a, d) = if saf2 {
                let at = 24 + 2 * k;
                let a = i16::from_le_bytes([b[at], b[at + 1]]) as f64 / PROJECTION_UNITS;
                // stored values are clamped: compare with the clamped derived value
                let lim = 32767.0 / PROJECTION_UNITS;
                (a, d.clamp(-lim, lim))
            } else {
                (
                    read_f32(b, 16 + 4 * l + 4 * k).unwrap_or(f32::NAN) as f64,
                    d,
                )
            };
            if (a - d).abs().is_nan() || (a - d).abs() > 1e-2 {
                bad.push((k, a, d));
            }
        }
        if let Some(&(k, a, d)) = bad.first() {
            return mismatch(format!(
                "{} basis vector(s) differ, first H_{k}: probe projection stored {a:.5}, derived {d:.5} \
                 (vertex order, sign or cluster rotation differs)",
                bad.len()
            ));
        }
        Ok(())
    }
}

/// A probe projection as a `SAF2` fingerprint stores it (a derived basis never gives a
/// non-finite one; 0 then).
fn stored_projection(s: f64) -> i16 {
    if s.is_finite() {
        (s * PROJECTION_UNITS).round().clamp(-32767.0, 32767.0) as i16
    } else {
        0
    }
}

impl Fingerprint {
    /// Byte length of a fingerprint with this magic for l bases (0 for an unknown magic).
    pub fn len_for(magic: &[u8], l: usize) -> usize {
        match magic {
            b"SAF2" => 24 + 2 * l,
            b"SAF1" => 16 + 8 * l,
            _ => 0,
        }
    }
}

/// Canonical rotation of the cluster of columns `s..e` (see the module documentation).
fn canonicalize_cluster(
    vectors: &mut Mat<f64>,
    mass: &[f64],
    s: usize,
    e: usize,
) -> Result<(), DecodeError> {
    let n = vectors.nrows();
    let c = e - s;
    let max_probes = 4 * c + 8;
    // Accepted orthonormal directions in cluster coordinates (c-vectors).
    let mut q: Vec<Vec<f64>> = Vec::with_capacity(c);
    let mut j = 0usize;
    while q.len() < c {
        let mut p: Vec<f64> = if j < max_probes {
            // p_a = ⟨H_{s+a}, r_j⟩_M
            let r: Vec<f64> = (0..n)
                .map(|v| mass[v] * probe_value(PROBE_SEED, j, n, v))
                .collect();
            (0..c)
                .map(|a| (0..n).map(|v| vectors[(v, s + a)] * r[v]).sum::<f64>())
                .collect()
        } else {
            // Completion (only if the probes were degenerate): unit vectors in order.
            let mut u = vec![0.0; c];
            u[(j - max_probes) % c] = 1.0;
            u
        };
        j += 1;
        if j > max_probes + 2 * c {
            return Err(DecodeError::Numerical(
                "basis canonicalization: probes span too little".into(),
            ));
        }
        let norm0 = p.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm0 > 0.0 && norm0.is_finite()) {
            continue;
        }
        for _ in 0..2 {
            for qa in &q {
                let d: f64 = qa.iter().zip(&p).map(|(a, b)| a * b).sum();
                for (x, y) in p.iter_mut().zip(qa) {
                    *x -= d * y;
                }
            }
        }
        let norm = p.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm >= PROBE_ACCEPT * norm0 {
            q.push(p.iter().map(|x| x / norm).collect());
        }
    }
    // H_c ← H_c Q (Q columns = accepted directions).
    let old = vectors.as_ref().subcols(s, c).to_owned();
    for (b, qb) in q.iter().enumerate() {
        for v in 0..n {
            let mut acc = 0.0;
            for a in 0..c {
                acc += old[(v, a)] * qb[a];
            }
            vectors[(v, s + b)] = acc;
        }
    }
    Ok(())
}

/// Embedded basis (`--basis embedded`), little-endian, 12 + 4·l + l·(4 + 2·n) bytes:
/// - `b"SAB1"`, u32 n, u32 l (l ≤ n);
/// - l × f32 eigenvalues (finite);
/// - for each vector k in order: f32 scale_k (finite, ≥ 0), then n × i16 q_{k,v};
///   H_k(v) = q_{k,v} · scale_k / 32767. The encoder writes scale_k = max_v |H_k(v)| and
///   q = round(32767 · H_k(v) / scale_k) (half away from zero).
///
/// The decoder does not re-orthonormalize: the encoder must run its closed loop with the
/// round-tripped basis ([`Basis::from_embedded_bytes`] of its own bytes) so both sides agree.
impl Basis {
    /// Serialize this basis for `--basis embedded` (integer, little-endian; spec above).
    pub fn to_embedded_bytes(&self) -> Vec<u8> {
        let n = self.vectors.nrows();
        let l = self.len();
        let mut b = Vec::with_capacity(12 + 4 * l + l * (4 + 2 * n));
        b.extend_from_slice(b"SAB1");
        b.extend_from_slice(&(n as u32).to_le_bytes());
        b.extend_from_slice(&(l as u32).to_le_bytes());
        for &x in &self.eigenvalues {
            b.extend_from_slice(&(x as f32).to_le_bytes());
        }
        for k in 0..l {
            let col = self.vectors.col(k);
            let scale = (0..n).map(|v| col[v].abs()).fold(0.0f64, f64::max) as f32;
            b.extend_from_slice(&scale.to_le_bytes());
            let inv = if scale > 0.0 {
                32767.0 / scale as f64
            } else {
                0.0
            };
            for v in 0..n {
                let q = (col[v] * inv).round().clamp(-32767.0, 32767.0) as i16;
                b.extend_from_slice(&q.to_le_bytes());
            }
        }
        b
    }
    /// Read an embedded basis for a mesh of `n_vertices`; `mass` is the decoder's own lumped mass.
    pub fn from_embedded_bytes(
        bytes: &[u8],
        n_vertices: usize,
        mass: Vec<f64>,
    ) -> Result<Basis, DecodeError> {
        if bytes.len() < 12 {
            return Err(DecodeError::Truncated {
                what: "embedded basis header",
                offset: bytes.len(),
            });
        }
        if &bytes[0..4] != b"SAB1" {
            return Err(DecodeError::BadMagic {
                what: "embedded basis",
            });
        }
        let n = read_u32(bytes, 4).unwrap_or(0) as u64;
        let l = read_u32(bytes, 8).unwrap_or(0) as u64;
        if n != n_vertices as u64 {
            return Err(DecodeError::BadCount {
                what: "embedded basis vertex count",
                value: n,
                limit: n_vertices as u64,
            });
        }
        if mass.len() != n_vertices {
            return Err(DecodeError::BadCount {
                what: "mass entries",
                value: mass.len() as u64,
                limit: n_vertices as u64,
            });
        }
        if l > n {
            return Err(DecodeError::BadCount {
                what: "embedded basis size",
                value: l,
                limit: n,
            });
        }
        let expected = 12 + 4 * l + l * (4 + 2 * n); // ≤ 2^32 · (2^33) fits in u64
        if (bytes.len() as u64) < expected {
            return Err(DecodeError::Truncated {
                what: "embedded basis vectors",
                offset: bytes.len(),
            });
        }
        if (bytes.len() as u64) > expected {
            return Err(DecodeError::BadCount {
                what: "embedded basis length",
                value: bytes.len() as u64,
                limit: expected,
            });
        }
        let (n, l) = (n as usize, l as usize);
        let mut eigenvalues = Vec::with_capacity(l);
        for k in 0..l {
            let x = read_f32(bytes, 12 + 4 * k).unwrap_or(f32::NAN);
            if !x.is_finite() {
                return Err(DecodeError::BadValue {
                    what: "embedded eigenvalue",
                    detail: format!("λ_{k} = {x}"),
                });
            }
            eigenvalues.push(x as f64);
        }
        let mut vectors = Mat::<f64>::zeros(n, l);
        let mut at = 12 + 4 * l;
        for k in 0..l {
            let scale = read_f32(bytes, at).unwrap_or(f32::NAN);
            if !(scale.is_finite() && scale >= 0.0) {
                return Err(DecodeError::BadValue {
                    what: "embedded basis scale",
                    detail: format!("vector {k}: {scale}"),
                });
            }
            at += 4;
            let f = scale as f64 / 32767.0;
            for v in 0..n {
                let q = i16::from_le_bytes([bytes[at], bytes[at + 1]]);
                vectors[(v, k)] = q as f64 * f;
                at += 2;
            }
        }
        Ok(Basis {
            eigenvalues,
            vectors,
            mass,
        })
    }
}

#[cfg(test)]
mod tests;
