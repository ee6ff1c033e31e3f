//! Morph targets: base positions plus the weighted POSITION displacements, and base normals
//! plus the weighted NORMAL displacements (glTF 2.0 §3.7.2.2).

use super::read::PrimitiveData;

/// Positions of `data` morphed by `weights` (missing weights count as 0, extra ones are ignored).
pub fn apply(data: &PrimitiveData, weights: &[f64]) -> Vec<[f64; 3]> {
    let mut out = data.positions.clone();
    for (target, &w) in data.targets.iter().zip(weights) {
        if w == 0.0 || target.is_empty() {
            continue;
        }
        for (p, d) in out.iter_mut().zip(target) {
            p[0] += w * d[0];
            p[1] += w * d[1];
            p[2] += w * d[2];
        }
    }
    out
}

/// Normals of `data` morphed by `weights`: NORMAL plus the weighted NORMAL displacements, not
/// normalized (engines normalize after transforming them; three.js does so in its shaders).
/// Empty when the primitive has no NORMAL.
pub fn apply_normals(data: &PrimitiveData, weights: &[f64]) -> Vec<[f64; 3]> {
    let mut out = data.normals.clone();
    for (target, &w) in data.normal_targets.iter().zip(weights) {
        if w == 0.0 || target.is_empty() {
            continue;
        }
        for (n, d) in out.iter_mut().zip(target) {
            n[0] += w * d[0];
            n[1] += w * d[1];
            n[2] += w * d[2];
        }
    }
    out
}
