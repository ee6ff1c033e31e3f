use super::*;

#[test]
fn bands() {
    assert_eq!(
        (0..9).map(band).collect::<Vec<_>>(),
        [0, 1, 2, 2, 3, 3, 3, 3, 4]
    );
}

#[test]
fn neighbour_prediction_by_hand() {
    // a quad as two triangles: lower neighbours 1: [0]; 2: [0, 1, 1]; 3: [1, 2]
    let nb = LowerNeighbours::new(4, &[[0, 1, 2], [1, 3, 2]]);
    let original = [10, 20, 31, 7, -1, -2, 0, -5];
    // k = 2 (columns 10 20 31 7 and −1 −2 0 −5 interleaved per vertex)
    let a: Vec<i32> = (0..4)
        .flat_map(|v| [original[v], original[4 + v]])
        .collect();
    let mut r = a.clone();
    nb.apply(&mut r, 2, false);
    // column 0: 10, 20 − 10, 31 − ⌊(2·50 + 3)/6⌋ = 31 − 17, 7 − ⌊(2·51 + 2)/4⌋ = 7 − 26
    // column 1: −1, −2 + 1, 0 − ⌊(2·(−5) + 3)/6⌋ = 0 + 2, −5 − ⌊(2·(−2) + 2)/4⌋ = −5 + 1
    assert_eq!(r, [10, -1, 10, -1, 14, 2, -19, -4]);
    nb.apply(&mut r, 2, true);
    assert_eq!(r, a);
    // wrapping, never a panic, on extreme values
    let mut x = vec![i32::MAX, i32::MIN, i32::MAX, i32::MIN];
    let y = x.clone();
    let one = LowerNeighbours::new(4, &[[0, 1, 2], [1, 3, 2]]);
    one.apply(&mut x, 1, false);
    one.apply(&mut x, 1, true);
    assert_eq!(x, y);
}

#[test]
fn temporal_differences_by_hand() {
    // two columns of 3 blocks of 2 frames, and a wrap
    let original = [5, 7, -1, -4, 0, 0, 9, 9, i32::MAX, i32::MIN, 3, 1];
    let mut b = original;
    temporal_differences(&mut b, 2, false);
    assert_eq!(b, [5, 2, -1, -3, 0, 0, 9, 0, i32::MAX, 1, 3, -2]);
    temporal_differences(&mut b, 2, true);
    assert_eq!(b, original);
}

#[test]
fn activity_classes_by_hand() {
    // lower neighbours 1: [0]; 2: [0, 1, 1]; 3: [1, 2]
    let nb = LowerNeighbours::new(4, &[[0, 1, 2], [1, 3, 2]]);
    // k = 1, coded values per vertex
    let d = [3, 0, -2, 7];
    assert_eq!(nb.activity_class(&d, 1, 0, 0), 0, "no lower neighbours");
    assert_eq!(nb.activity_class(&d, 1, 1, 0), 3, "|3| > 2·1");
    // vertex 2: |3| + 0 + 0 = 3 ≤ 3
    assert_eq!(nb.activity_class(&d, 1, 2, 0), 1);
    // vertex 3: 0 + |−2| = 2, c = 2: ≤ 2
    assert_eq!(nb.activity_class(&[3, 0, -2, 7], 1, 3, 0), 1);
    assert_eq!(nb.activity_class(&[3, 0, -4, 7], 1, 3, 0), 2);
    assert_eq!(nb.activity_class(&[3, 0, -5, 7], 1, 3, 0), 3);
    assert_eq!(nb.activity_class(&[3, 0, 0, 7], 1, 3, 0), 0);
    // no overflow on extreme values
    assert_eq!(nb.activity_class(&[i32::MIN; 4], 1, 2, 0), 3);
}

#[test]
fn synthesis_by_hand() {
    // dim 2, samples 3, k 1: b = [3, 4] (‖b‖ = 5), a = [5, −10, 0], q = 0.5, mean [2, −2]
    let p = PcaParts {
        dim: 2,
        samples: 3,
        k: 1,
        q: 0.5,
        mean: vec![2, -2],
        basis: vec![3, 4],
        coefficients: vec![5, -10, 0],
    };
    let s = PcaSynthesis::new(&p);
    let ms = 0.5 / 3f64.sqrt();
    let mut row = vec![0.0; 3];
    s.row_into(0, &mut row);
    // X[0, s] = 3 · a_s · 0.5/5 + 2·ms
    assert_eq!(row, vec![1.5 + 2.0 * ms, -3.0 + 2.0 * ms, 2.0 * ms]);
    s.row_into(1, &mut row);
    assert_eq!(row, vec![2.0 - 2.0 * ms, -4.0 - 2.0 * ms, -2.0 * ms]);
}

/// Parts of a `dim × samples` code with k components and pseudo-random levels.
fn parts(dim: usize, samples: usize, k: usize) -> PcaParts {
    let mut x = 12345u32;
    let mut next = |m: i32| {
        x = x.wrapping_mul(1103515245).wrapping_add(12345);
        ((x >> 8) % (2 * m as u32 + 1)) as i32 - m
    };
    PcaParts {
        dim,
        samples,
        k,
        q: 0.01,
        mean: (0..dim).map(|_| next(50)).collect(),
        basis: (0..dim * k).map(|_| next(1000)).collect(),
        coefficients: (0..samples * k).map(|_| next(300)).collect(),
    }
}

#[test]
fn blocked_synthesis_has_the_bits_of_the_plain_sum() {
    // more samples than a block, more rows than a sweep, a zero column
    let (dim, samples, k) = (3 * 7, 600, 5);
    let mut p = parts(dim, samples, k);
    for r in 0..dim {
        p.basis[3 * dim + r] = 0;
    }
    let s = PcaSynthesis::new(&p);
    let rows: Vec<usize> = (0..dim).rev().collect();
    let mut out = vec![0.0; dim * samples];
    s.rows_into(&rows, &mut out);
    let q = p.q as f64;
    let norm = |j: usize| {
        (0..dim)
            .map(|r| (p.basis[j * dim + r] as f64).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    for (i, &r) in rows.iter().enumerate() {
        for v in 0..samples {
            let mut acc = 0.0;
            for j in 0..k {
                let a = if norm(j) == 0.0 {
                    0.0
                } else {
                    p.coefficients[v * k + j] as f64 * q / norm(j)
                };
                acc += p.basis[j * dim + r] as f64 * a;
            }
            let want = acc + p.mean[r] as f64 * mean_step(q, samples);
            assert_eq!(
                out[i * samples + v].to_bits(),
                want.to_bits(),
                "row {r} sample {v}"
            );
        }
    }
}

#[test]
fn frames_at_once_equal_frame_by_frame() {
    let (cf, n, k) = (9, 300, 4);
    let t = TrajectoryResidual {
        synthesis: PcaSynthesis::new(&parts(3 * cf, n, k)),
        coded_frames: cf,
    };
    let base: Vec<Vec<[f32; 3]>> = (0..=cf)
        .map(|f| (0..n).map(|v| [v as f32, f as f32, 0.5]).collect())
        .collect();
    let mut one = base.clone();
    let mut scratch = Vec::new();
    for (f, p) in one.iter_mut().enumerate().skip(1) {
        t.apply(f, p, &mut scratch).unwrap();
    }
    let mut all = base.clone();
    t.apply_frames(&mut all).unwrap();
    assert_eq!(all, one);
    assert_eq!(all[0], base[0], "frame 0 untouched");
    assert_ne!(all[1], base[1]);
    let mut long = vec![vec![[0.0; 3]; n]; cf + 2];
    assert!(t.apply_frames(&mut long).is_err(), "a frame past the layer");
    assert!(long.iter().all(|f| f.iter().all(|p| *p == [0.0; 3])));
}

#[test]
fn hostile_sizes_are_refused_before_allocation() {
    let mut b = Vec::new();
    for x in [1u32 << 30, 1 << 30, 1000] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.extend_from_slice(&1.0f32.to_le_bytes());
    let e = PcaParts::read(&b).unwrap_err().to_string();
    assert!(e.contains("PCA"), "{e}");
    // zero step
    let mut b = Vec::new();
    for x in [4u32, 4, 1] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.extend_from_slice(&0.0f32.to_le_bytes());
    assert!(PcaParts::read(&b).unwrap_err().to_string().contains("step"));
}
