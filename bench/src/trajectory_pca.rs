//! Trajectory PCA, the core of CoDDyaC (Váša & Skala 2007): each vertex's displacement from
//! the base mesh over frames 1..F−1 is a 3(F−1)-vector [x₁…x_{F−1}, y₁…, z₁…] (a sample); the
//! codec sends the mean trajectory, k principal trajectories and k coefficients per vertex
//! ([`crate::pca`]). CoDDyaC's connectivity-driven prediction of the coefficients is not part
//! of this baseline (it codes them directly); [`TrajectoryPca::code_predicted`] codes the same
//! quantized values the way SAC's trajectory layer does (neighbour prediction, temporal
//! differences of the basis, activity contexts), for the benchmark's stronger variant.

use crate::pca::{PcaBits, PcaModel};
use crate::{check, displacements, frames_from, BenchError, Coded};
use faer::Mat;
use gltf_sac::encode::pca::code_layer;
use sac_decoder::trajectory::LowerNeighbours;

/// A fitted trajectory PCA of one sequence (fit once, code at many (k, q)).
pub struct TrajectoryPca {
    model: PcaModel,
    base: Vec<[f32; 3]>,
    coded_frames: usize,
}

impl TrajectoryPca {
    /// Fit on all frames (frame 0 is the base mesh the decoder already has).
    pub fn fit(frames: &[Vec<[f32; 3]>]) -> Result<TrajectoryPca, BenchError> {
        let (n, cf) = check(frames)?;
        let d = displacements(frames);
        let data = Mat::from_fn(3 * cf, n, |r, v| d(r % cf, v, r / cf));
        Ok(TrajectoryPca {
            model: PcaModel::fit(data).map_err(|e| BenchError::Codec(format!("PCA fit: {e}")))?,
            base: frames[0].clone(),
            coded_frames: cf,
        })
    }

    /// Largest usable k (3(F−1), or n).
    pub fn max_components(&self) -> usize {
        self.model.max_components()
    }

    /// Code with k components and step `q` in the positions' units.
    pub fn code(&self, k: usize, q: f64) -> Result<(Coded, PcaBits), BenchError> {
        let c = self
            .model
            .encode(k, q)
            .map_err(|e| BenchError::Codec(format!("PCA k = {k}: {e}")))?;
        let x = &c.decoded();
        let cf = self.coded_frames;
        let frames = frames_from(&self.base, cf, |f, v, k| x[(k * cf + f, v)]);
        Ok((
            Coded {
                bits: c.bits.total(),
                frames,
            },
            c.bits,
        ))
    }

    /// [`Self::code`], but the same quantized values coded the smallest of the ways SAC's
    /// trajectory layer may code them (stream flags bits 4 and 5: coefficients against their
    /// lower mesh neighbours' with `neighbours`, then basis columns as temporal differences
    /// and activity contexts): the frames are those of [`Self::code`], only the bits differ.
    pub fn code_predicted(
        &self,
        k: usize,
        q: f64,
        neighbours: &LowerNeighbours,
    ) -> Result<Coded, BenchError> {
        let c = self
            .model
            .encode(k, q)
            .map_err(|e| BenchError::Codec(format!("PCA k = {k}: {e}")))?;
        let (bytes, _) = code_layer(&c, neighbours, self.coded_frames);
        let x = &c.decoded();
        let cf = self.coded_frames;
        Ok(Coded {
            bits: bytes.len() as u64 * 8,
            frames: frames_from(&self.base, cf, |f, v, k| x[(k * cf + f, v)]),
        })
    }
}
