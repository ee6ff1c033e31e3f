//! Shape-space PCA (Alexa & Müller 2000): each frame's displacement from the base mesh is a
//! 3n-vector (a sample); the codec sends their mean, k principal shapes and k coefficients per
//! frame ([`crate::pca`]).

use crate::pca::{PcaBits, PcaModel};
use crate::{check, displacements, frames_from, BenchError, Coded};
use faer::Mat;

/// A fitted shape-space PCA of one sequence (fit once, code at many (k, q)).
pub struct ShapePca {
    model: PcaModel,
    base: Vec<[f32; 3]>,
    coded_frames: usize,
}

impl ShapePca {
    /// Fit on all frames (frame 0 is the base mesh the decoder already has).
    pub fn fit(frames: &[Vec<[f32; 3]>]) -> Result<ShapePca, BenchError> {
        let (n, cf) = check(frames)?;
        let d = displacements(frames);
        let data = Mat::from_fn(3 * n, cf, |r, f| d(f, r / 3, r % 3));
        Ok(ShapePca {
            model: PcaModel::fit(data).map_err(|e| BenchError::Codec(format!("PCA fit: {e}")))?,
            base: frames[0].clone(),
            coded_frames: cf,
        })
    }

    /// Largest usable k (the number of coded frames, or 3n).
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
        let frames = frames_from(&self.base, self.coded_frames, |f, v, k| x[(3 * v + k, f)]);
        Ok((
            Coded {
                bits: c.bits.total(),
                frames,
            },
            c.bits,
        ))
    }
}
