//! The closed loop over frames 1..: each frame's analysis against the restored reference,
//! its projection and quantization, and the decoder's own reconstruction of it.

use std::time::Instant;

use faer::Mat;
use nalgebra::{Matrix3, Vector3};
use sac_decoder::mesh::Topology;
use sac_decoder::reconstruct::{FrameData, Reconstructor};
use sac_decoder::rotation::log_map;

use super::projection::Projector;
use super::{analyse, EncodeError, EncoderOptions, Timings, FUNCTIONS};
use crate::input::Sequence;

/// What the frame loop produced.
pub(super) struct Coded {
    /// What each frame 1.. transmits.
    pub frames: Vec<FrameData>,
    /// Restored frames M'_i as the decoder outputs them before any trajectory layer (frame 0
    /// = base mesh).
    pub restored: Vec<Vec<[f32; 3]>>,
    /// Triangle-frames whose gradient was replaced by its neighbours'.
    pub replaced: usize,
    /// Vertex-frames the residual layer corrected.
    pub corrected: usize,
}

/// The state the loop carries from frame to frame.
pub(super) struct FrameLoop<'a> {
    pub seq: &'a Sequence,
    pub opts: &'a EncoderOptions,
    pub projector: Projector,
    /// Edge-adjacent triangles of each triangle ([`triangle_neighbours`]).
    pub neighbours: Vec<Vec<u32>>,
    pub recon: Reconstructor,
    /// Bounding-box diagonal of frame 0.
    pub diag: f64,
}

impl FrameLoop<'_> {
    /// Code frames 1.. in order, each against the decoder's reconstruction of the frames
    /// before it. `progress` is called with (frames done, frame count).
    pub fn run(
        mut self,
        timings: &mut Timings,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<Coded, EncodeError> {
        let (seq, l) = (self.seq, self.recon.basis.len());
        let nframes = seq.frames.len();
        let m = seq.triangles.len();
        let mut f = Mat::<f64>::zeros(m, FUNCTIONS);
        let mut r = Mat::<f64>::zeros(l, FUNCTIONS);
        let mut bad = vec![false; m];
        let mut out = Coded {
            frames: Vec::with_capacity(nframes - 1),
            restored: Vec::with_capacity(nframes),
            replaced: 0,
            corrected: 0,
        };
        out.restored.push(seq.frames[0].clone());
        for i in 1..nframes {
            let tg = Instant::now();
            let target: Vec<[f64; 3]> = seq.frames[i].iter().map(|p| p.map(|x| x as f64)).collect();
            let rot_q = self.component_rotations(&target);
            self.analyse(&target, &rot_q, &mut f, &mut bad);
            out.replaced += fill_bad(&mut f, &bad, &self.neighbours);
            let centroids = self.recon.topology.centroids(&target);
            timings.gradients += tg.elapsed().as_secs_f64();

            let tp = Instant::now();
            self.projector.project(f.as_ref(), &mut r);
            let mut fd = self.quantize_frame(&r, rot_q, &centroids);
            timings.projection += tp.elapsed().as_secs_f64();

            let tr = Instant::now();
            self.reconstruct(i, &mut fd, &target)?;
            out.corrected += fd.corrections.len();
            let restored = self.recon.current();
            out.restored
                .push(restored.iter().map(|p| p.map(|x| x as f32)).collect());
            out.frames.push(fd);
            timings.reconstruction += tr.elapsed().as_secs_f64();
            progress(i, nframes);
        }
        Ok(out)
    }

    /// The quantized rigid rotation of each component from the reference to `target`, or
    /// none with [`EncoderOptions::remove_rotation`] off.
    fn component_rotations(&self, target: &[[f64; 3]]) -> Vec<[i32; 3]> {
        let topology = &self.recon.topology;
        if self.opts.remove_rotation {
            let rs = self.recon.quant.rotation_step as f64;
            rigid_rotations(topology, self.recon.reference(), target, rs)
        } else {
            vec![[0; 3]; topology.component_count]
        }
    }

    /// The per-triangle functions `f` of the frame `target` against the reference, with each
    /// component's rotation `rot_q` removed; `bad` marks the triangles to be filled in.
    fn analyse(&self, target: &[[f64; 3]], rot_q: &[[i32; 3]], f: &mut Mat<f64>, bad: &mut [bool]) {
        let rs = self.recon.quant.rotation_step as f64;
        let rigid_t: Vec<Matrix3<f64>> = rot_q
            .iter()
            .map(|r| {
                sac_decoder::rotation::exp_map(Vector3::new(
                    r[0] as f64 * rs,
                    r[1] as f64 * rs,
                    r[2] as f64 * rs,
                ))
                .transpose()
            })
            .collect();
        // J from the reference to the target with the component's rotation removed is the
        // gradient to the target rotated back: rotate the vertices once, not every triangle's J
        let component = &self.recon.topology.component;
        let rotated: Vec<[f64; 3]> = target
            .iter()
            .enumerate()
            .map(|(v, q)| (rigid_t[component[v] as usize] * Vector3::from(*q)).into())
            .collect();
        analyse::analyse_frame(analyse::FrameAnalysis {
            reference: self.recon.reference(),
            target: &rotated,
            triangles: &self.seq.triangles,
            functions: f.as_mut(),
            bad,
        });
    }

    /// The frame's transmitted data from its projected coefficients `r` (l × functions), its
    /// quantized rotations and its components' centroids.
    fn quantize_frame(
        &self,
        r: &Mat<f64>,
        rot_q: Vec<[i32; 3]>,
        centroids: &[[f64; 3]],
    ) -> FrameData {
        let l = r.nrows();
        let mut coeffs = Vec::with_capacity(l * FUNCTIONS);
        for t in 0..FUNCTIONS {
            for k in 0..l {
                let s = self.recon.coefficient_step(t, k);
                coeffs.push(quantize(r[(k, t)] / s));
            }
        }
        let ts = self.recon.quant.translation_step as f64;
        FrameData {
            rotations: rot_q,
            centroids: centroids
                .iter()
                .map(|c| c.map(|x| quantize(x / ts)))
                .collect(),
            coeffs,
            corrections: Vec::new(),
        }
    }

    /// The decoder's step on frame `i`'s data `fd`, then the residual layer's corrections of
    /// the vertices still farther than the bound from `target` (added to `fd`).
    fn reconstruct(
        &mut self,
        i: usize,
        fd: &mut FrameData,
        target: &[[f64; 3]],
    ) -> Result<(), EncodeError> {
        let name = &self.seq.name;
        self.recon.step(fd).map_err(|source| EncodeError::Decoder {
            context: format!("{name}: frame {i}"),
            source,
        })?;
        if let Some(bound) = self.opts.max_error {
            fd.corrections = corrections(
                self.recon.current(),
                target,
                bound * self.diag,
                self.recon.quant.correction_step as f64,
            );
            self.recon
                .apply_corrections(&fd.corrections)
                .map_err(EncodeError::decoder)?;
        }
        Ok(())
    }
}

/// Residual-layer corrections for the vertices of `restored` farther than `bound` from `target`.
fn corrections(
    restored: &[[f64; 3]],
    target: &[[f64; 3]],
    bound: f64,
    step: f64,
) -> Vec<(u32, [i32; 3])> {
    let b2 = bound * bound;
    restored
        .iter()
        .zip(target)
        .enumerate()
        .filter_map(|(v, (p, q))| {
            let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2] > b2)
                .then(|| (v as u32, d.map(|x| quantize(x / step))))
        })
        .collect()
}

/// Round to the nearest integer, saturating well inside i32 so deltas cannot overflow.
fn quantize(x: f64) -> i32 {
    if x.is_finite() {
        x.round().clamp(-(1 << 30) as f64, (1 << 30) as f64) as i32
    } else {
        0
    }
}

/// Per component, the best rigid rotation (Kabsch, vertices equally weighted about their
/// centroids) from `reference` to `target`, as a quantized rotation vector; identity where the
/// component is too small or flat-degenerate for the rotation to be determined.
fn rigid_rotations(
    topo: &Topology,
    reference: &[[f64; 3]],
    target: &[[f64; 3]],
    step: f64,
) -> Vec<[i32; 3]> {
    let cp = topo.centroids(reference);
    let cq = topo.centroids(target);
    let mut h = vec![Matrix3::<f64>::zeros(); topo.component_count];
    for (v, (p, q)) in reference.iter().zip(target).enumerate() {
        let c = topo.component[v] as usize;
        h[c] += (Vector3::from(*q) - Vector3::from(cq[c]))
            * (Vector3::from(*p) - Vector3::from(cp[c])).transpose();
    }
    h.iter()
        .map(|h| {
            // R maximises tr(Rᵀ H): the orthogonal polar factor of H, made proper
            let svd = h.svd(true, true);
            let s = svd.singular_values;
            let big = s.max();
            // fewer than two independent directions (or nothing moved): no defined rotation
            if !big.is_finite() || big <= 0.0 || s.iter().filter(|&&x| x > 1e-9 * big).count() < 2 {
                return [0; 3];
            }
            let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
            let mut d = Matrix3::identity();
            if (u * vt).determinant() < 0.0 {
                let k = (0..3).min_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(2);
                d[(k, k)] = -1.0;
            }
            let w = log_map(&(u * d * vt));
            [
                quantize(w[0] / step),
                quantize(w[1] / step),
                quantize(w[2] / step),
            ]
        })
        .collect()
}

/// Edge-adjacent triangles of each triangle.
pub(super) fn triangle_neighbours(triangles: &[[u32; 3]], n: usize) -> Vec<Vec<u32>> {
    let mut by_vertex = vec![Vec::new(); n];
    for (j, t) in triangles.iter().enumerate() {
        for &v in t {
            by_vertex[v as usize].push(j as u32);
        }
    }
    triangles
        .iter()
        .enumerate()
        .map(|(j, t)| {
            let mut out = Vec::new();
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                for &k in &by_vertex[a as usize] {
                    if k as usize != j && triangles[k as usize].contains(&b) && !out.contains(&k) {
                        out.push(k);
                    }
                }
            }
            out
        })
        .collect()
}

/// Replace the functions of bad triangles by the mean of their good neighbours, growing
/// inwards a few rings; what is still unreached gets the identity (all zeros). Returns the
/// number of bad triangles.
fn fill_bad(f: &mut Mat<f64>, bad: &[bool], neighbours: &[Vec<u32>]) -> usize {
    let mut todo: Vec<usize> = (0..bad.len()).filter(|&j| bad[j]).collect();
    let count = todo.len();
    let mut known: Vec<bool> = bad.iter().map(|b| !b).collect();
    for _ in 0..8 {
        if todo.is_empty() {
            break;
        }
        let mut filled = Vec::new();
        todo.retain(|&j| {
            let good: Vec<usize> = neighbours[j]
                .iter()
                .map(|&k| k as usize)
                .filter(|&k| known[k])
                .collect();
            if good.is_empty() {
                return true;
            }
            for x in 0..FUNCTIONS {
                f[(j, x)] = good.iter().map(|&k| f[(k, x)]).sum::<f64>() / good.len() as f64;
            }
            filled.push(j);
            false
        });
        for j in filled {
            known[j] = true;
        }
    }
    for j in todo {
        for x in 0..FUNCTIONS {
            f[(j, x)] = 0.0;
        }
    }
    count
}
