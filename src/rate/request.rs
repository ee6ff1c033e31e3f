//! What the user asks for, and what a search returns.

use super::trial::Trial;
use super::RateError;
use crate::encode::{Encoded, EncoderOptions};

/// What the user asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// STED (as `verify` prints it) at most this.
    MaxSted(f64),
    /// KG error in percent (as `verify` prints it) at most this.
    MaxKg(f64),
    /// Bits per vertex per frame (whole stream / (n·(F−1)), as `verify` prints it).
    Bpvf(f64),
}

impl Request {
    /// The requested figure.
    pub fn value(&self) -> f64 {
        match *self {
            Request::MaxSted(x) | Request::MaxKg(x) | Request::Bpvf(x) => x,
        }
    }

    /// The figure of a trial this request is about.
    pub fn figure(&self, t: &Trial) -> f64 {
        match self {
            Request::MaxSted(_) => t.distortion.sted,
            Request::MaxKg(_) => t.distortion.kg,
            Request::Bpvf(_) => t.bpvf,
        }
    }

    /// A bound on a distortion (STED or KG), not a size.
    pub fn is_quality(&self) -> bool {
        !matches!(self, Request::Bpvf(_))
    }

    /// Short name as on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Request::MaxSted(_) => "STED",
            Request::MaxKg(_) => "KG %",
            Request::Bpvf(_) => "bpvf",
        }
    }

    pub(super) fn validate(&self) -> Result<(), RateError> {
        let v = self.value();
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(RateError::BadRequest {
                name: self.name(),
                value: v,
            })
        }
    }
}

/// The quality presets (`-q low|medium|high`): a STED request with a worst-error bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    Low,
    Medium,
    High,
}

impl Preset {
    /// The STED request.
    pub fn request(self) -> Request {
        Request::MaxSted(match self {
            Preset::Low => 0.06,
            Preset::Medium => 0.04,
            Preset::High => 0.025,
        })
    }

    /// The worst-error bound (fraction of the bounding-box diagonal): 4 %, 2 %, 1 %, about
    /// where a single vertex off reads as a visible spike at each STED (at STED 0.04 the
    /// fast search's choices keep their worst vertex near 1–3 %; BENCHMARKS.md, "Rate
    /// control").
    pub fn max_error_bound(self) -> f64 {
        match self {
            Preset::Low => 0.04,
            Preset::Medium => 0.02,
            Preset::High => 0.01,
        }
    }

    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Low => "low",
            Preset::Medium => "medium",
            Preset::High => "high",
        }
    }
}

/// How the result relates to the request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Within the tolerance band.
    Met,
    /// Quality request: no trial landed inside the band (the figure jumps across it, or even
    /// the coarsest setting is better than its lower edge); the result is the cheapest trial
    /// that satisfies the request.
    BetterThanRequested,
    /// Quality request: no setting reaches it; the result is the best figure reached.
    Unreachable,
    /// Size request: even the cheapest setting searched costs more than the band's upper
    /// edge (side information, which does not shrink with the steps, dominates); the result
    /// is the cheapest trial.
    RateTooLow,
    /// Size request: the lowest STED found costs less than the band's lower edge (finer steps
    /// and more bases stop paying); the result is that trial.
    QualitySaturated,
    /// No trial searched keeps every vertex within the worst-error bound
    /// ([`super::SearchOptions::max_error_bound`]) at the request; the result is the nearest.
    BoundMissed,
}

/// The chosen encode and how it was found.
pub struct RateControlled {
    /// The chosen trial's encode (its `restored` and `frames` are dropped to save memory).
    pub encoded: Encoded,
    /// The encoder options that produced it.
    pub options: EncoderOptions,
    /// Index of the chosen trial in `trials`.
    pub chosen: usize,
    pub trials: Vec<Trial>,
    pub outcome: Outcome,
    /// The worst-error bound the trials were held to (fraction of the diagonal).
    pub bound: Option<f64>,
    /// Seconds spent deriving bases.
    pub basis_seconds: f64,
    /// Seconds in all.
    pub seconds: f64,
}

impl RateControlled {
    /// The chosen trial.
    pub fn trial(&self) -> &Trial {
        &self.trials[self.chosen]
    }

    /// What was chosen and how, without the encode (what a caller keeps to report once the
    /// bytes are in a file). `request` is the one searched for; `vertex_frames` the
    /// sequence's vertices × (frames − 1).
    pub fn summary(&self, request: Request, vertex_frames: usize) -> Summary {
        Summary {
            request,
            options: self.options.clone(),
            chosen: self.chosen,
            trials: self.trials.clone(),
            outcome: self.outcome,
            side_bits: self.encoded.stats.side_bits,
            coefficient_bits: self.encoded.stats.coefficient_bits,
            vertex_frames,
            bound: self.bound,
            basis_seconds: self.basis_seconds,
            seconds: self.seconds,
        }
    }
}

/// A search's choice and trials without its encode ([`RateControlled::summary`]).
#[derive(Debug, Clone)]
pub struct Summary {
    pub request: Request,
    /// The encoder options of the chosen trial.
    pub options: EncoderOptions,
    /// Index of the chosen trial in `trials`.
    pub chosen: usize,
    pub trials: Vec<Trial>,
    pub outcome: Outcome,
    /// The chosen encode's side-information and coefficient bits.
    pub side_bits: u64,
    pub coefficient_bits: u64,
    /// Vertices × (frames − 1) of the sequence (what bpvf and shares are per).
    pub vertex_frames: usize,
    /// The worst-error bound the trials were held to (fraction of the diagonal).
    pub bound: Option<f64>,
    pub basis_seconds: f64,
    pub seconds: f64,
}

impl Summary {
    /// The chosen trial.
    pub fn trial(&self) -> &Trial {
        &self.trials[self.chosen]
    }

    /// The chosen trial's figure of the request.
    pub fn achieved(&self) -> f64 {
        self.request.figure(self.trial())
    }
}
