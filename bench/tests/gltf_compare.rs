//! The gltfpack comparison's matching and measuring (`sac_bench::gltf_compare`) on hand-made
//! meshes with known answers.

use sac_bench::gltf_compare::{match_trajectories, measure, worst, ClipReference, Trajectories};

/// A 6 × 5 grid bending over 8 frames, and its triangles.
fn grid() -> (Vec<Vec<[f32; 3]>>, Vec<[u32; 3]>) {
    let (w, h) = (6usize, 5usize);
    let frames = (0..8)
        .map(|f| {
            (0..w * h)
                .map(|v| {
                    let (x, y) = ((v % w) as f32, (v / w) as f32);
                    [x, y, 0.05 * f as f32 * x * x + 0.01 * y]
                })
                .collect()
        })
        .collect();
    let mut tris = Vec::new();
    for y in 0..h - 1 {
        for x in 0..w - 1 {
            let v = (y * w + x) as u32;
            tris.push([v, v + 1, v + w as u32]);
            tris.push([v + 1, v + w as u32 + 1, v + w as u32]);
        }
    }
    (frames, tris)
}

/// The grid's vertices reversed, every third one twice (what gltfpack's reordering and a
/// converter's split vertices look like).
fn shuffled(frames: &[Vec<[f32; 3]>]) -> (Vec<Vec<[f32; 3]>>, Vec<usize>) {
    let n = frames[0].len();
    let mut order: Vec<usize> = (0..n).rev().collect();
    order.extend((0..n).step_by(3));
    let out = frames
        .iter()
        .map(|f| order.iter().map(|&v| f[v]).collect())
        .collect();
    (out, order)
}

#[test]
fn a_reordered_duplicated_copy_matches_back_exactly() {
    let (frames, tris) = grid();
    let (copy, order) = shuffled(&frames);
    let reference = Trajectories::from_frames(&frames);
    let output = Trajectories::from_frames(&copy);
    let map = match_trajectories(&reference, &output);
    for (v, &j) in map.iter().enumerate() {
        assert_eq!(order[j], v, "vertex {v} matched output vertex {j}");
    }
    // a duplicate and its original are the same point: the lower output index wins
    assert_eq!(map[0], order.iter().position(|&o| o == 0).unwrap());
    let n = frames[0].len();
    let clip = ClipReference {
        name: "bend".into(),
        vertices: (0..n).collect(),
        triangles: tris,
        frames: 0..frames.len(),
    };
    let figures = measure(&reference, &[clip], &output).unwrap();
    let d = figures[0].distortion;
    assert_eq!((d.sted, d.kg, d.max_error), (0.0, 0.0, 0.0));
}

#[test]
fn trajectories_tell_apart_points_that_start_together() {
    // two output vertices at the same place in frame 0 that part later; the reference follows
    // the second, and a third output vertex is nearer in frame 0 only by a hair
    let r = vec![
        vec![[0.0, 0.0, 0.0]],
        vec![[0.0, 1.0, 0.0]],
        vec![[0.0, 2.0, 0.0]],
    ];
    let o = vec![
        vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1e-6]],
        vec![[0.0, -1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1e-6]],
        vec![[0.0, -2.0, 0.0], [0.0, 2.1, 0.0], [0.0, 0.0, 1e-6]],
    ];
    let map = match_trajectories(
        &Trajectories::from_frames(&r),
        &Trajectories::from_frames(&o),
    );
    assert_eq!(map, vec![1]);
}

#[test]
fn a_moved_vertex_gives_its_distance_over_the_diagonal() {
    let (frames, tris) = grid();
    let mut moved = frames.clone();
    // diagonal of frame 0: the 5 × 4 × 0.04 box
    let diag = (25.0f64 + 16.0 + 0.04f64.powi(2)).sqrt();
    moved[3][7][2] += 0.25;
    let n = frames[0].len();
    let clips: Vec<ClipReference> = [0..4, 4..8]
        .into_iter()
        .enumerate()
        .map(|(i, f)| ClipReference {
            name: format!("half {i}"),
            vertices: (0..n).collect(),
            triangles: tris.clone(),
            frames: f,
        })
        .collect();
    let figures = measure(
        &Trajectories::from_frames(&frames),
        &clips,
        &Trajectories::from_frames(&moved),
    )
    .unwrap();
    let first = figures[0].distortion;
    assert!(
        (first.max_error - 0.25 / diag).abs() < 1e-6,
        "{}",
        first.max_error
    );
    assert!(first.sted > 0.0 && first.kg > 0.0);
    // the second clip (frames 4..8) is untouched, and the asset's figure is the worst clip's
    assert_eq!(figures[1].distortion.max_error, 0.0);
    assert_eq!(worst(&figures).max_error, first.max_error);
    assert_eq!(worst(&figures).sted, first.sted);
}
