//! gltfpack baseline: the frames as one morph target per frame (the project's morph export,
//! [`gltf_sac::container::morph`], positions only) through `gltfpack -af 0 -vp N`.
//!
//! Rate: gltfpack is run twice on the same input, with `-cc` (the file a user ships) and
//! without (uncompressed buffers this project's glTF reader can decode; `-cc` only adds
//! lossless meshopt compression of the same buffers — `tools/gltfpack_cc_check.mjs` checks that
//! claim byte for byte with three.js's MeshoptDecoder). Payload = size of the `-cc` file of all
//! frames − size of the `-cc` file of the base mesh alone (the same export with frame 0 as its
//! only frame), so the targets, the weights animation and their JSON count, the base mesh's
//! positions and indices do not.
//!
//! Distortion: the uncompressed output is baked back to per-frame positions
//! ([`gltf_sac::bake`]). gltfpack reorders (and may merge) vertices, so each original vertex is
//! matched to the output vertex with the nearest whole trajectory among those nearest to it in
//! frame 0.

use crate::{check, BenchError, Coded};
use gltf_sac::bake::{self, Document};
use gltf_sac::container::morph::{morph_animation_glb_bytes, MorphOptions};
use std::path::{Path, PathBuf};
use std::process::Command;

/// gltfpack: `$GLTFPACK`, `node_modules/.bin/gltfpack` under `repo`, or on the PATH; None
/// when none of them runs.
pub fn find(repo: &Path) -> Option<PathBuf> {
    let candidates = [
        std::env::var_os("GLTFPACK").map(PathBuf::from),
        Some(repo.join("node_modules/.bin/gltfpack")),
        Some(PathBuf::from("gltfpack")),
    ];
    candidates.into_iter().flatten().find(|p| {
        Command::new(p)
            .arg("-v")
            .output()
            .is_ok_and(|o| o.status.success() || !o.stdout.is_empty() || !o.stderr.is_empty())
    })
}

/// One sequence prepared for gltfpack runs (input GLBs written once to `work`).
pub struct Gltfpack {
    exe: PathBuf,
    work: PathBuf,
    frames: Vec<Vec<[f32; 3]>>,
}

/// Result of one `-vp` setting.
pub struct GltfpackCoded {
    pub coded: Coded,
    /// Size of the `-cc` file of all frames, bytes.
    pub file_bytes: u64,
    /// Size of the `-cc` file of the base mesh alone, bytes.
    pub base_bytes: u64,
}

impl Gltfpack {
    /// Write the morph-target inputs for `frames` (frame 0 = base mesh) into `work` (created).
    pub fn new(
        exe: &Path,
        work: &Path,
        frames: &[Vec<[f32; 3]>],
        triangles: &[[u32; 3]],
        fps: f32,
    ) -> Result<Gltfpack, BenchError> {
        check(frames)?;
        std::fs::create_dir_all(work).map_err(BenchError::io(work))?;
        let opts = MorphOptions { normals: false };
        for (name, fr) in [("all", frames), ("base", &frames[..1])] {
            let glb = morph_animation_glb_bytes(&frames[0], triangles, fr, fps, "clip", &opts)
                .map_err(|e| BenchError::Codec(format!("morph export: {e}")))?;
            let p = work.join(format!("{name}.glb"));
            std::fs::write(&p, glb).map_err(BenchError::io(&p))?;
        }
        Ok(Gltfpack {
            exe: exe.to_path_buf(),
            work: work.to_path_buf(),
            frames: frames.to_vec(),
        })
    }

    fn run(&self, input: &str, output: &str, vp: u32, cc: bool) -> Result<PathBuf, BenchError> {
        let out = self.work.join(output);
        let mut cmd = Command::new(&self.exe);
        cmd.arg("-i")
            .arg(self.work.join(input))
            .arg("-o")
            .arg(&out)
            .args(["-af", "0", "-vp", &vp.to_string()]);
        if cc {
            cmd.arg("-cc");
        }
        let o = cmd.output().map_err(BenchError::io(&self.exe))?;
        if !o.status.success() {
            return Err(BenchError::Gltfpack(format!(
                "gltfpack -vp {vp}{} failed: {}",
                if cc { " -cc" } else { "" },
                String::from_utf8_lossy(&o.stderr)
            )));
        }
        Ok(out)
    }

    /// Run with `-vp vp` (1..=16 bits per position coordinate).
    pub fn code(&self, vp: u32) -> Result<GltfpackCoded, BenchError> {
        if !(1..=16).contains(&vp) {
            return Err(BenchError::Gltfpack(format!(
                "gltfpack -vp {vp}: must be 1..=16"
            )));
        }
        let size = |p: &Path| {
            std::fs::metadata(p)
                .map(|m| m.len())
                .map_err(BenchError::io(p))
        };
        let file_bytes = size(&self.run("all.glb", &format!("all-{vp}-cc.glb"), vp, true)?)?;
        let base_bytes = size(&self.run("base.glb", &format!("base-{vp}-cc.glb"), vp, true)?)?;
        let plain = self.run("all.glb", &format!("all-{vp}.glb"), vp, false)?;
        let decoded = read_frames(&plain)?;
        let frames = match_vertices(&self.frames, &decoded)?;
        Ok(GltfpackCoded {
            coded: Coded {
                bits: file_bytes.saturating_sub(base_bytes) * 8,
                frames,
            },
            file_bytes,
            base_bytes,
        })
    }
}

/// Bake a (non-meshopt) gltfpack output back to world-space frames of its one primitive.
fn read_frames(path: &Path) -> Result<Vec<Vec<[f32; 3]>>, BenchError> {
    let fail = |e: &dyn std::fmt::Display| BenchError::Gltfpack(format!("{}: {e}", path.display()));
    let doc = Document::open(path).map_err(|e| fail(&e))?;
    let clips = bake::bake(&doc).map_err(|e| fail(&e))?;
    let stream = clips
        .first()
        .and_then(|c| c.streams.first())
        .ok_or_else(|| fail(&"no deforming primitive baked"))?;
    Ok(stream.world_frames())
}

/// For each original vertex, the decoded output vertex whose trajectory is nearest, among the
/// output vertices nearest to it in frame 0 (within 1e-3 of the diagonal beyond the nearest,
/// which covers -vp 8's grid), as frames in the original order.
fn match_vertices(
    original: &[Vec<[f32; 3]>],
    decoded: &[Vec<[f32; 3]>],
) -> Result<Vec<Vec<[f32; 3]>>, BenchError> {
    if decoded.len() != original.len() {
        return Err(BenchError::Gltfpack(format!(
            "gltfpack output has {} frames, the input {}",
            decoded.len(),
            original.len()
        )));
    }
    let m = decoded[0].len();
    if m == 0 {
        return Err(BenchError::Gltfpack(
            "gltfpack output has no vertices".into(),
        ));
    }
    let diag = gltf_sac::metrics::bbox_diagonal(&original[0]);
    let d2 = |a: &[f32; 3], b: &[f32; 3]| -> f64 {
        (0..3).map(|c| (a[c] as f64 - b[c] as f64).powi(2)).sum()
    };
    let n = original[0].len();
    let mut map = vec![0usize; n];
    for (v, slot) in map.iter_mut().enumerate() {
        let p = &original[0][v];
        let dist: Vec<f64> = decoded[0].iter().map(|q| d2(p, q)).collect();
        let best = dist.iter().cloned().fold(f64::INFINITY, f64::min).sqrt();
        let reach = (best + 1e-3 * diag).powi(2);
        let mut choice = (f64::INFINITY, 0);
        for (j, _) in dist.iter().enumerate().filter(|(_, &d)| d <= reach) {
            let t: f64 = original
                .iter()
                .zip(decoded)
                .map(|(o, d)| d2(&o[v], &d[j]))
                .sum();
            if t < choice.0 {
                choice = (t, j);
            }
        }
        *slot = choice.1;
    }
    Ok(decoded
        .iter()
        .map(|f| map.iter().map(|&j| f[j]).collect())
        .collect())
}
