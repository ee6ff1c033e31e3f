//! Morph targets: base positions plus the weighted POSITION displacements (glTF 2.0 §3.7.2.2).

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
