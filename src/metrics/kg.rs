//! Karni–Gotsman error and plain vertex-error figures.

/// KG error in percent: 100·‖A − Ã‖_F / ‖A − E(A)‖_F over all coordinates of all frames,
/// E(A) being each original frame's centroid repeated over its vertices. 0 when both norms
/// are 0; +∞ when only the original has no spread.
pub fn kg_error(original: &[Vec<[f32; 3]>], decoded: &[Vec<[f32; 3]>]) -> f64 {
    let mut num = 0.0f64;
    let mut den = 0.0f64;
    for (fo, fd) in original.iter().zip(decoded) {
        if fo.is_empty() {
            continue;
        }
        let mut c = [0.0f64; 3];
        for p in fo {
            for k in 0..3 {
                c[k] += p[k] as f64;
            }
        }
        let inv = 1.0 / fo.len() as f64;
        let c = [c[0] * inv, c[1] * inv, c[2] * inv];
        for (p, q) in fo.iter().zip(fd) {
            for k in 0..3 {
                let a = p[k] as f64;
                let d = a - q[k] as f64;
                let e = a - c[k];
                num += d * d;
                den += e * e;
            }
        }
    }
    if num == 0.0 {
        0.0
    } else if den == 0.0 {
        f64::INFINITY
    } else {
        100.0 * (num / den).sqrt()
    }
}

/// Axis-aligned bounding box (lowest corner, highest corner) of `points`, in f64.
pub fn bounding_box(points: &[[f32; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] as f64);
            hi[k] = hi[k].max(p[k] as f64);
        }
    }
    (lo, hi)
}

/// Diagonal of the axis-aligned bounding box of `points` (0 for no points).
pub fn bbox_diagonal(points: &[[f32; 3]]) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let (lo, hi) = bounding_box(points);
    ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt()
}

/// Largest Euclidean vertex error of each frame, in source units.
pub fn frame_max_errors(original: &[Vec<[f32; 3]>], decoded: &[Vec<[f32; 3]>]) -> Vec<f64> {
    original
        .iter()
        .zip(decoded)
        .map(|(fo, fd)| {
            fo.iter()
                .zip(fd)
                .map(|(p, q)| {
                    (0..3)
                        .map(|k| (p[k] as f64 - q[k] as f64).powi(2))
                        .sum::<f64>()
                })
                .fold(0.0, f64::max)
                .sqrt()
        })
        .collect()
}

/// (largest, RMS) Euclidean vertex error over all vertices of all frames, in source units.
pub fn vertex_errors(original: &[Vec<[f32; 3]>], decoded: &[Vec<[f32; 3]>]) -> (f64, f64) {
    let mut max2 = 0.0f64;
    let mut sum2 = 0.0f64;
    let mut count = 0usize;
    for (fo, fd) in original.iter().zip(decoded) {
        for (p, q) in fo.iter().zip(fd) {
            let d2 = (0..3)
                .map(|k| (p[k] as f64 - q[k] as f64).powi(2))
                .sum::<f64>();
            max2 = max2.max(d2);
            sum2 += d2;
            count += 1;
        }
    }
    let rms = if count == 0 {
        0.0
    } else {
        (sum2 / count as f64).sqrt()
    };
    (max2.sqrt(), rms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kg_hand_computed() {
        // Frame 0: centroid (1,0,0), spread 1+1 = 2; error 1 → 100·sqrt(1/2).
        // Frame 1: points (0,0,0),(0,2,0),(0,4,0): centroid (0,2,0), spread 4+0+4 = 8; error 0.
        let o = vec![
            vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            vec![[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 4.0, 0.0]],
        ];
        let mut d = o.clone();
        d[0][1] = [2.0, 1.0, 0.0];
        let kg = kg_error(&o, &d);
        assert!((kg - 100.0 * (1.0f64 / 10.0).sqrt()).abs() < 1e-12, "{kg}");
        assert_eq!(kg_error(&o, &o), 0.0);
        let (mx, rms) = vertex_errors(&o, &d);
        assert!((mx - 1.0).abs() < 1e-12);
        assert!((rms - (1.0f64 / 6.0).sqrt()).abs() < 1e-12);
        assert!((bbox_diagonal(&o[0]) - 2.0).abs() < 1e-12);
    }
}
