//! Fixtures shared by the fuzz targets and by the seed-corpus generator
//! (`cargo run --release -p sac-bench --bin fuzz_seeds`, which includes this file with `#[path]`, so the
//! seeds are streams for exactly this mesh). Dependency-free on purpose.

/// Grid width and height in vertices: 5 × 4 = 20 vertices, 24 triangles. Small so that the
/// derived basis (an eigen-solve per input that gets past the header) stays cheap.
pub const GRID_W: usize = 5;
pub const GRID_H: usize = 4;

/// Positions and triangles of a mesh.
pub type Mesh = (Vec<[f32; 3]>, Vec<[u32; 3]>);

/// The fixed base mesh of the `stream` target: a gently curved grid (curved so that no
/// triangle is degenerate and the Laplacian spectrum has no exact ties beyond the grid's own).
pub fn base_mesh() -> Mesh {
    let mut p = Vec::with_capacity(GRID_W * GRID_H);
    for j in 0..GRID_H {
        for i in 0..GRID_W {
            let x = i as f32 / (GRID_W - 1) as f32;
            let y = j as f32 / (GRID_H - 1) as f32 * 0.8;
            p.push([x, y, 0.15 * (x * 2.7 + y * 1.3).sin()]);
        }
    }
    let mut t = Vec::with_capacity(2 * (GRID_W - 1) * (GRID_H - 1));
    for j in 0..GRID_H - 1 {
        for i in 0..GRID_W - 1 {
            let a = (j * GRID_W + i) as u32;
            let b = a + 1;
            let c = a + GRID_W as u32;
            let d = c + 1;
            t.push([a, b, d]);
            t.push([a, d, c]);
        }
    }
    (p, t)
}

/// At most this many frames are decoded per fuzz input: the fuzzer is after crashes, not the
/// (linear, byte-bounded) cost of long clips.
pub const MAX_FRAMES_PER_INPUT: usize = 8;
