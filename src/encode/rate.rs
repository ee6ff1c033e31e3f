//! Rate control (issue #5): the user asks for a quality (a STED or KG bound) or a size (bits
//! per vertex per frame) and the encoder picks l, the quantization steps of the two function
//! groups (rotation, stretch), the refresh interval and the residual layer's threshold by
//! measurement on the sequence itself.
//!
//! Every trial is a real encode; it is scored with the project's own metrics
//! ([`crate::metrics::distortion_with`]) on the encoder's restored frames, which are
//! bit-identical to what the decoder outputs: the closed loop runs the decoder's own
//! [`Reconstructor::step`](sac_decoder::reconstruct::Reconstructor::step) and adds the residual
//! corrections the same way the decoder does (its frames are the f64 state cast to f32, as
//! the decoder's `next_frame` does; `tests/codec.rs` checks the equality bit for bit). So no
//! trial needs a separate decode. A converted glTF primitive's stream is welded: with
//! [`SearchOptions::scoring`] its trials are scored on the glTF vertices and triangles the
//! decoder's output expands to, where `verify` measures (src/bake/convert.rs sets it). The basis is derived once per l ([`super::prepare_basis`])
//! and shared by every trial at that l.
//!
//! The search ([`search`]):
//! 1. a one-dimensional solve on log(step) for one configuration (l, refresh interval,
//!    residual threshold, rotation/stretch step ratio): bracketing, then secant steps on
//!    log(figure) against log(step) (the figures are close to power laws in the step); it
//!    stops at the first trial inside the tolerance band, or when the figure stops moving
//!    (a distortion floor: the representation's, not the quantizer's), or at the step range's
//!    ends;
//! 2. coordinate descent over the other settings, each solve warm-started at the incumbent's
//!    step: refresh interval, trajectory residual components (with the per-vertex residual
//!    layer off), residual threshold, l, step ratio, frequency slope of the steps,
//!    coarseness of the rigid side information; after the trajectory stage the incumbent's
//!    trajectory layer gets its step solved at other base steps
//!    ([`SearchOptions::layer_step_factors`]), other refresh intervals and other component
//!    counts ([`SearchOptions::layer_component_factors`]), both together
//!    ([`SearchOptions::layer_diagonal_factors`]) and other l
//!    ([`SearchOptions::layer_bases_factors`], [`SearchOptions::layer_bases`]), and again
//!    after the last stage
//!    (up to [`SearchOptions::layer_stage_rounds`] rounds). The candidates of one stage get
//!    their first trial at once, on [`SearchOptions::threads`] threads (recorded in a
//!    fixed order: the result does not depend on the thread count). A candidate is dropped
//!    after that first trial when it is worse on both rate and quality than the incumbent, or
//!    when the incumbent configuration's local slopes predict it cannot beat the incumbent
//!    at the requested figure;
//! 3. a quality request still outside its band: a solve on log(residual threshold) at the
//!    best trial's step, down to [`SearchOptions::min_residual`] (the residual layer bounds
//!    every vertex's error, so it reaches low KG and, at a high rate, low STED where the
//!    spectral part has a floor; the CLI says how many vertex-frames it corrects);
//! 4. a quality request that is still out of reach: coarser steps of the best configuration
//!    while the figure stays within 2 % of the best reached (the file it gets is near the best
//!    figure, not at any rate);
//! 5. when the choice has a trajectory layer and the request is not out of reach: the whole
//!    search again without the layer (the descent is local, and the layer is a discrete
//!    switch), keeping the better of the two.
//!
//! A quality request is met when the achieved figure is ≤ the request and ≥ (1 − tolerance) ×
//! the request (not wastefully better); a size request when the rate is within ± tolerance.
//! Among configurations that meet a quality request the lowest rate wins; among those that meet
//! a size request the lowest STED wins. When nothing meets the request the result says why
//! ([`Outcome`]) and holds the closest trial.

use std::collections::HashMap;
use std::time::Instant;

use super::{
    encode_with_basis, prepare_basis, Encoded, EncoderOptions, PreparedBasis, TrajectoryFit,
};
use crate::input::Sequence;
use crate::metrics::{distortion_with, Distortion, StedTopology};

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

    fn validate(&self) -> Result<(), String> {
        let v = self.value();
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(format!(
                "rate control: the requested {} must be a positive number, not {v}",
                self.name()
            ))
        }
    }
}

/// A trajectory layer's step as the settings print it: one digit (`1e-3`) when that is the
/// value, three (`2.83e-3`) for the steps the layer-step solve finds.
pub fn layer_step_text(step: f64) -> String {
    let short = format!("{step:.0e}");
    if short
        .parse::<f64>()
        .is_ok_and(|v| (v / step - 1.0).abs() < 1e-3)
    {
        short
    } else {
        format!("{step:.2e}")
    }
}

/// Range of the trajectory layer's step (fraction of the diagonal) the layer-step solve keeps
/// to. The finest is for large sizes on clips the layer nearly reproduces: dance at 2 bpvf,
/// l = 1 under 48 components, is 1.771 bpvf at STED 0.0017 with the step at 1e-4 and lands
/// on the size at 6.6e-5.
const MIN_LAYER_STEP: f64 = 1e-5;
const MAX_LAYER_STEP: f64 = 3.2e-2;

/// The settings the search varies (everything else comes from the caller's options).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Requested l.
    pub bases: usize,
    /// Every k-th frame coded against the base mesh (0: never).
    pub refresh: u32,
    /// Residual layer threshold (fraction of the diagonal), None: off.
    pub max_error: Option<f64>,
    /// Rotation step / stretch step.
    pub ratio: f64,
    /// Components of the trajectory residual layer (0: off).
    pub trajectory: usize,
    /// That layer's step, fraction of the bounding-box diagonal.
    pub trajectory_step: f64,
    /// Frequency slope of the coefficient steps, quarters
    /// ([`EncoderOptions::frequency_slope`]).
    pub slope: i8,
    /// Coarseness of the rigid side information ([`EncoderOptions::side_coarseness`]).
    pub side: u8,
}

/// One trial encode and its measured figures.
#[derive(Debug, Clone)]
pub struct Trial {
    pub config: Config,
    /// Stretch-group step; the rotation group's is `step × config.ratio`.
    pub step: f64,
    /// l actually used (cut to a spectral gap).
    pub bases_used: usize,
    pub bpvf: f64,
    pub distortion: Distortion,
    /// Vertex-frames the residual layer corrected.
    pub corrected: usize,
    /// Wall-clock seconds of the encode and its scoring (basis excluded).
    pub seconds: f64,
}

impl Trial {
    /// Its settings on one line, as the benchmark tables print them:
    /// `l=… rot=… str=… slope=… side=… refresh=… residual=… trajectory=…` (l as used, the two
    /// steps, α, the side-information coarseness, the refresh interval, the residual threshold as a fraction of the diagonal, the
    /// trajectory layer as components@step).
    pub fn settings(&self) -> String {
        let c = &self.config;
        format!(
            "l={} rot={:.2e} str={:.2e} slope={} side={} refresh={} residual={} trajectory={}",
            self.bases_used,
            self.step * c.ratio,
            self.step,
            c.slope as f64 / 4.0,
            c.side,
            c.refresh,
            c.max_error.map_or("off".into(), |e| format!("{e:.4}")),
            if c.trajectory == 0 {
                "off".to_string()
            } else {
                format!("{}@{}", c.trajectory, layer_step_text(c.trajectory_step))
            }
        )
    }

    /// The encoder options of this trial on top of `base`.
    pub fn options(&self, base: &EncoderOptions) -> EncoderOptions {
        EncoderOptions {
            bases: self.config.bases,
            rotation_step: (self.step * self.config.ratio) as f32,
            stretch_step: self.step as f32,
            refresh_interval: self.config.refresh,
            max_error: self.config.max_error,
            trajectory_components: self.config.trajectory,
            trajectory_step: self.config.trajectory_step,
            frequency_slope: self.config.slope,
            side_coarseness: self.config.side,
            ..base.clone()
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
}

/// Limits and candidate settings of the search. [`SearchOptions::default`] is what the CLI uses.
#[derive(Debug, Clone)]
pub struct SearchOptions {
    /// Relative tolerance (0.1: ±10 % for a size, [0.9, 1] × the request for a quality).
    pub tolerance: f64,
    /// Stretch-step range searched.
    pub min_step: f64,
    pub max_step: f64,
    /// First step tried.
    pub start_step: f64,
    /// Trials per configuration at most.
    pub trials_per_config: usize,
    /// Trials in all at most, besides the layer stage's (see [`Self::layer_trials_per_candidate`]).
    pub max_trials: usize,
    /// Candidate l beside the caller's (multiples of it; cut to the vertex count).
    pub bases_factors: Vec<f64>,
    /// Candidate refresh intervals beside the caller's.
    pub refresh: Vec<u32>,
    /// Candidate residual thresholds beside the caller's (None: off).
    pub max_error: Vec<Option<f64>>,
    /// Candidate rotation/stretch step ratios beside 1.
    pub ratios: Vec<f64>,
    /// Candidate trajectory residual layers beside the caller's: (components, step as a
    /// fraction of the diagonal).
    pub trajectory: Vec<(usize, f64)>,
    /// Trajectory layers tried after those when a quality request is still out of reach
    /// (every trial so far above it): many fine components, costly, but they lower the floor
    /// the spectral code leaves (horse-collapse at STED 0.02).
    pub trajectory_escalation: Vec<(usize, f64)>,
    /// How every trial's trajectory layer chooses its components (overrides the caller's
    /// options): [`TrajectoryFit::EdgeLength`] for STED and size requests (size requests
    /// maximise STED), [`TrajectoryFit::Displacement`] for KG.
    pub trajectory_fit: TrajectoryFit,
    /// Factors of the base step tried under the incumbent's trajectory layer, each with the
    /// layer's step solved back to the request, after the trajectory stage and after the last
    /// (skipped without a layer).
    pub layer_step_factors: Vec<f64>,
    /// Factors of the incumbent's trajectory component count that stage also tries, the
    /// layer's step solved likewise (besides its other refresh intervals). 0.875 and 1.125
    /// reach between the coarse factors' counts: cow at STED 0.02, l = 1, 84 components
    /// 2.109 bpvf where 72 (from 96 × 0.75) needed 2.136.
    pub layer_component_factors: Vec<f64>,
    /// (base step factor, component count factor) pairs that stage also tries together, the
    /// layer's step solved likewise: one knob at a time misses a coarser base under more
    /// components (dance at STED 0.025).
    pub layer_diagonal_factors: Vec<(f64, f64)>,
    /// Factors of the incumbent's l that stage also tries, the layer's step solved likewise:
    /// under a layer fewer bases can pay (horse-collapse at STED 0.02: l = 25 with 24
    /// components at 4.5e-4, 2.181 bpvf at STED 0.0198, where l = 99 needed 2.306).
    pub layer_bases_factors: Vec<f64>,
    /// Values of l that stage also tries whatever the incumbent's, the layer's step solved
    /// likewise. l = 1 leaves the spectral code only each frame's rigid side information and
    /// mean rotation and stretch (the constant basis), and the layer the rest, which a factor
    /// of a larger l does not reach: cow at STED 0.02, l = 1 with 80 components at 1.3e-3 is
    /// 2.10 bpvf at STED 0.0199, where l = 4 with 96 components needed 2.38 (and l = 2, 2.42
    /// at 0.0192).
    pub layer_bases: Vec<usize>,
    /// Trials that stage may run per candidate, beyond [`Self::max_trials`] (0: no such
    /// stage).
    pub layer_trials_per_candidate: usize,
    /// Rounds of that stage after the last stage at most: another while the previous moved
    /// the incumbent's refresh interval, component count or l (a move in one makes the
    /// others' neighbours worth another look; horse-collapse at STED 0.02 needs more than 3
    /// to go l = 99 → 25).
    pub layer_stage_rounds: usize,
    /// Candidate frequency slopes (quarters) beside the caller's.
    pub slopes: Vec<i8>,
    /// Candidate side-information coarsenesses beside the caller's.
    pub side: Vec<u8>,
    /// Finest residual threshold a quality request may escalate to (fraction of the
    /// diagonal): below it the layer codes nearly every vertex, a position codec, not SAC.
    pub min_residual: f64,
    /// Trial encodes run at once (the candidates of one stage are independent).
    pub threads: usize,
    /// Where trials are scored: None, on the sequence's own vertices and triangles; Some, on
    /// the vertices a welded stream expands to (a converted glTF primitive, whose figures
    /// `verify` measures on the glTF vertices and triangles).
    pub scoring: Option<Expansion>,
}

/// A vertex set each of whose vertices copies one of the sequence's (a welded stream's glTF
/// vertices: `vertex_map[v]` is the sequence vertex glTF vertex `v` shows), with its own
/// triangles. Trials scored on it measure what a decoder's expanded output shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Expansion {
    pub vertex_map: Vec<u32>,
    pub triangles: Vec<[u32; 3]>,
}

impl Expansion {
    fn frames(&self, frames: &[Vec<[f32; 3]>]) -> Vec<Vec<[f32; 3]>> {
        frames
            .iter()
            .map(|f| self.vertex_map.iter().map(|&v| f[v as usize]).collect())
            .collect()
    }
}

/// `f` × l, at least 1 and at most n/2 (or l, if larger): l near n costs rate for nothing,
/// the bases beyond n/2 are the noise band. Used by the l stage and the layer stage alike.
fn scaled_bases(l: usize, f: f64, n: usize) -> usize {
    ((l as f64 * f).round() as usize).clamp(1, (n / 2).max(l))
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            tolerance: 0.1,
            min_step: 1.25e-4,
            max_step: 0.128,
            start_step: 2e-3,
            trials_per_config: 5,
            // 36 before the two larger trajectory-layer candidates: their trials left the
            // last stages (side coarseness) out of twist's search, 0.703 → 0.800 bpvf
            max_trials: 44,
            bases_factors: vec![0.5, 2.0],
            refresh: vec![0, 30],
            max_error: vec![None, Some(0.015)],
            ratios: vec![2.0, 0.5],
            // the finer layer step pays for low STED: dance at STED 0.02, l = 100 with 16
            // components at 6e-4 costs 0.774 bpvf where 1e-3 needed 0.972 at l = 200; more
            // components pay where the spectral code leaves much: chicken at STED 0.02 1.49
            // bpvf with 32@6e-4 against 3.26, cow l = 100 step 8e-3 STED 0.041 at 2.59 bpvf
            // with 64@1e-3 where the search without it chose 6.06 bpvf for STED 0.039
            trajectory: vec![(8, 1e-3), (16, 1e-3), (16, 6e-4), (32, 6e-4), (64, 1e-3)],
            trajectory_escalation: vec![(64, 3e-4), (128, 1e-3)],
            trajectory_fit: TrajectoryFit::EdgeLength,
            layer_step_factors: vec![0.7, 2.0],
            layer_component_factors: vec![0.75, 0.875, 1.125, 1.5],
            layer_diagonal_factors: vec![(2.0, 1.5), (0.7, 0.75)],
            layer_bases_factors: vec![0.5, 2.0],
            layer_bases: vec![1],
            // a solve of [`Self::trials_per_config`] + 2 (the stage's knob needs more)
            layer_trials_per_candidate: 7,
            layer_stage_rounds: 6,
            slopes: vec![1],
            // 2 pays with the edge-length layer fit: chicken-crossing l = 100, step 4.87e-2,
            // 16 components, 0.669 → 0.620 bpvf at STED 0.0375 → 0.0382 (not for KG: the
            // parts' offsets are KG error)
            side: vec![1, 2],
            min_residual: 0.002,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get().min(4)),
            scoring: None,
        }
    }
}

impl SearchOptions {
    /// The defaults, with finer residual thresholds and more trajectory-layer components at a
    /// coarser step for a KG request: these lower KG most, while they barely lower STED and
    /// cost rate when nothing asks for KG.
    pub fn for_request(request: &Request) -> Self {
        let mut o = SearchOptions::default();
        if let Request::MaxKg(_) = request {
            o.max_error = vec![None, Some(0.015), Some(0.0075)];
            // for KG the trajectory layer's components matter, not its step: a coarser step
            // saves a fifth of its bits at the same KG (it costs STED, so not for the others)
            o.trajectory = vec![(8, 2e-3), (16, 2e-3), (32, 2e-3)];
            o.trajectory_escalation = Vec::new();
            o.trajectory_fit = TrajectoryFit::Displacement;
            o.side = vec![1];
        }
        o
    }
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
    /// Seconds spent deriving bases.
    pub basis_seconds: f64,
    /// Seconds in all.
    pub seconds: f64,
}

impl RateControlled {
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
    pub basis_seconds: f64,
    pub seconds: f64,
}

impl Summary {
    pub fn trial(&self) -> &Trial {
        &self.trials[self.chosen]
    }

    /// The chosen trial's figure of the request.
    pub fn achieved(&self) -> f64 {
        self.request.figure(self.trial())
    }
}

/// Find the settings that meet `request` on `seq`. `base` gives everything the search does not
/// vary (vertex conversion, basis mode, rigid-rotation removal) and its starting point (l,
/// refresh interval, residual threshold). `on_trial` sees every trial as it finishes.
pub fn search(
    seq: &Sequence,
    request: Request,
    base: &EncoderOptions,
    opts: &SearchOptions,
    mut on_trial: impl FnMut(&Trial),
) -> Result<RateControlled, String> {
    let first = search_once(seq, request, base, opts, &mut on_trial)?;
    // The descent is local: once the trajectory layer is in the incumbent, the later stages
    // keep it, and its own bits can put a request out of its band (cow at 0.5 bpvf: 0.617
    // with the layer, 0.504 without; horse-collapse at KG 2 %: 1.10 % even at the coarsest
    // step). Then search again without it and keep the better. (An unreachable quality is a
    // floor the layer lowers: searching without it cannot help.)
    // A request the layered search met is searched again too: the layer stage can
    // land a layered trial in the band where the layer-less line of the descent would have
    // been cheaper (chicken-crossing at STED 0.05: 0.328 bpvf with an 8-component layer,
    // 0.240 without).
    let retry = first.outcome != Outcome::Unreachable;
    if !retry || opts.trajectory.is_empty() || first.trial().config.trajectory == 0 {
        return Ok(first);
    }
    let without = SearchOptions {
        trajectory: Vec::new(),
        trajectory_escalation: Vec::new(),
        ..opts.clone()
    };
    let base0 = EncoderOptions {
        trajectory_components: 0,
        ..base.clone()
    };
    let second = search_once(seq, request, &base0, &without, &mut on_trial)?;
    let second_better = retry_wins(
        request,
        (first.trial(), first.outcome),
        (second.trial(), second.outcome),
    );
    let (mut win, lose) = if second_better {
        (second, first)
    } else {
        (first, second)
    };
    // every trial of both searches, the winner's first so `chosen` still points at it
    win.trials.extend(lose.trials);
    win.basis_seconds += lose.basis_seconds;
    win.seconds += lose.seconds;
    Ok(win)
}

/// Whether the layer-less retry's choice `second` replaces the first search's `first` (each a
/// chosen trial with its outcome) in [`search`].
fn retry_wins(request: Request, first: (&Trial, Outcome), second: (&Trial, Outcome)) -> bool {
    let ((a, first), (b, second)) = (first, second);
    if request.is_quality() {
        // the first is better than requested: a second that also meets the request wins
        // only by being smaller (Fox "Run" at STED 0.04: 10.7 bpvf with the layer at its
        // coarsest steps, 25.0 bpvf in the band without it)
        request.figure(b) <= request.value() && b.bpvf < a.bpvf
    } else if second == Outcome::Met {
        // as `better` ranks trials: a first over the size loses, else the lower STED wins,
        // also against a first below the band (dance at 2 bpvf: l = 1 under 48 components,
        // 1.774 bpvf at STED 0.0017, quality saturated, against 2.043 at 0.0198 without it)
        first == Outcome::RateTooLow || b.distortion.sted < a.distortion.sted
    } else {
        first == Outcome::RateTooLow && second == Outcome::RateTooLow && b.bpvf < a.bpvf
    }
}

fn search_once(
    seq: &Sequence,
    request: Request,
    base: &EncoderOptions,
    opts: &SearchOptions,
    on_trial: &mut impl FnMut(&Trial),
) -> Result<RateControlled, String> {
    let base = &EncoderOptions {
        trajectory_fit: opts.trajectory_fit,
        ..base.clone()
    };
    request.validate()?;
    seq.validate().map_err(|e| e.to_string())?;
    if seq.frames.len() < 2 {
        return Err(format!(
            "{}: needs at least 2 frames, has {}",
            seq.name,
            seq.frames.len()
        ));
    }
    let t0 = Instant::now();
    let (topo, expanded) = match &opts.scoring {
        None => (StedTopology::new(seq.frames[0].len(), &seq.triangles), None),
        Some(x) => {
            let n = seq.frames[0].len();
            if let Some(&v) = x.vertex_map.iter().find(|&&v| v as usize >= n) {
                return Err(format!(
                    "rate control: the scoring vertex map names vertex {v}, the sequence has {n}"
                ));
            }
            let m = x.vertex_map.len();
            if let Some(t) = x
                .triangles
                .iter()
                .find(|t| t.iter().any(|&v| v as usize >= m))
            {
                return Err(format!(
                    "rate control: scoring triangle {t:?} is out of range ({m} vertices)"
                ));
            }
            (
                StedTopology::new(m, &x.triangles),
                Some(x.frames(&seq.frames)),
            )
        }
    };
    let mut s = Searcher {
        seq,
        request,
        base,
        opts,
        topo,
        expanded,
        bases: HashMap::new(),
        trials: Vec::new(),
        encodes: Vec::new(),
        on_trial,
        basis_seconds: 0.0,
        limit: opts.max_trials,
        stage_trials: 0,
    };
    // a quality request keeps trials for the residual-threshold solve after the stages
    let reserve = if request.is_quality() { 5 } else { 0 };
    s.limit = opts.max_trials.saturating_sub(reserve);
    let n = seq.frames[0].len();
    let l0 = base.bases.clamp(1, n);
    let start = Config {
        bases: l0,
        refresh: base.refresh_interval,
        max_error: base.max_error,
        ratio: 1.0,
        trajectory: base.trajectory_components,
        trajectory_step: base.trajectory_step,
        slope: base.frequency_slope,
        side: base.side_coarseness,
    };
    let mut best = s.solve(start, opts.start_step)?;
    // coordinate descent: each setting in turn, the others at the incumbent's
    let stages: Vec<Vec<Config>> = vec![
        opts.refresh
            .iter()
            .map(|&r| Config {
                refresh: r,
                ..start
            })
            .collect(),
        opts.trajectory
            .iter()
            .map(|&(t, q)| Config {
                trajectory: t,
                trajectory_step: q,
                ..start
            })
            .collect(),
        opts.max_error
            .iter()
            .map(|&e| Config {
                max_error: e,
                ..start
            })
            .collect(),
        opts.bases_factors
            .iter()
            .map(|&f| Config {
                bases: scaled_bases(l0, f, n),
                ..start
            })
            .collect(),
        opts.ratios
            .iter()
            .map(|&r| Config { ratio: r, ..start })
            .collect(),
        opts.slopes
            .iter()
            .map(|&e| Config { slope: e, ..start })
            .collect(),
        opts.side
            .iter()
            .map(|&c| Config { side: c, ..start })
            .collect(),
    ];
    let escalation: Vec<Config> = opts
        .trajectory_escalation
        .iter()
        .map(|&(t, q)| Config {
            trajectory: t,
            trajectory_step: q,
            ..start
        })
        .collect();
    let mut order: Vec<(usize, &Vec<Config>)> = stages.iter().enumerate().collect();
    let (mut next, mut escalated) = (0, escalation.is_empty());
    while next < order.len() {
        let (k, stage) = order[next];
        // a quality no trial reached after the trajectory stage: its costlier layers next
        if k == 2 && !escalated && request.is_quality() && !s.feasible(best) {
            escalated = true;
            order.insert(next, (1, &escalation));
            continue;
        }
        next += 1;
        // apply only this stage's setting on top of the incumbent
        let inc = s.trials[best].config;
        let mut cands: Vec<Config> = Vec::new();
        for cand in stage {
            let c = match k {
                0 => Config {
                    refresh: cand.refresh,
                    ..inc
                },
                // the trajectory layer replaces the per-vertex residual layer (the next stage
                // may add a threshold back on top of it)
                1 => Config {
                    trajectory: cand.trajectory,
                    trajectory_step: cand.trajectory_step,
                    max_error: None,
                    ..inc
                },
                2 => Config {
                    max_error: cand.max_error,
                    ..inc
                },
                3 => Config {
                    bases: cand.bases,
                    ..inc
                },
                4 => Config {
                    ratio: cand.ratio,
                    ..inc
                },
                5 => Config {
                    slope: cand.slope,
                    ..inc
                },
                _ => Config {
                    side: cand.side,
                    ..inc
                },
            };
            if c == inc || cands.contains(&c) || s.trials.iter().any(|t| t.config == c) {
                continue;
            }
            // where the incumbent's layer corrected no vertex and its largest error stays
            // below the candidate threshold, the candidate corrects none either: same stream
            if k == 2
                && s.trials[best].corrected == 0
                && s.trials[best].distortion.max_error < 0.99 * c.max_error.unwrap_or(f64::INFINITY)
            {
                continue;
            }
            cands.push(c);
        }
        if cands.is_empty() || s.trials.len() + cands.len() > s.limit {
            continue;
        }
        // every candidate's first trial at the incumbent's step, concurrently
        let step = s.trials[best].step;
        let jobs: Vec<(Config, f64)> = cands.iter().map(|&c| (c, step)).collect();
        let firsts = s.trials_batch(&jobs)?;
        let incumbent = best;
        let mut solved = Vec::new();
        for (&c, &first) in cands.iter().zip(&firsts) {
            let b = s.solve_against(c, incumbent, first)?;
            solved.push(b);
            if s.better(b, best) {
                best = b;
            }
        }
        if k == 1 {
            best = s.layers_to_size(best, &solved)?;
            best = s.layer_stage(best, 1)?;
        }
    }
    // the layer's neighbourhood once more, under the settings the later stages chose, again
    // while it moves the incumbent's refresh or components (one at a time per round)
    best = s.layer_stage(best, s.opts.layer_stage_rounds)?;
    // a quality request still outside its band: the residual threshold is the setting that
    // moves the figures most at a given step (it bounds every vertex), solve on it
    s.limit = opts.max_trials + s.stage_trials;
    if request.is_quality() && !s.in_band(best) && s.trials.len() < s.limit {
        let b = s.solve_knob(s.trials[best].config, best, None, Knob::Residual)?;
        if s.better(b, best) {
            best = b;
        }
    }
    // unreachable: the solve went to the finest step; find the cheaper knee where the
    // figure is still within 2 % of the best reached
    if request.is_quality() && s.outcome(best) == Outcome::Unreachable {
        s.knee(best)?;
    }
    // the only encode still kept is the best trial of all (see `forget_losers`)
    if let Some(k) = s.encodes.iter().position(Option::is_some) {
        best = k;
    }
    let outcome = s.outcome(best);
    let trial = s.trials[best].clone();
    let options = trial.options(base);
    let encoded = s.encodes[best]
        .take()
        .ok_or("rate control: the chosen encode was not kept")?;
    Ok(RateControlled {
        encoded,
        options,
        chosen: best,
        trials: s.trials,
        outcome,
        basis_seconds: s.basis_seconds,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// One trial: encode `seq` with `c` at stretch step `step` on top of `base`, and score the
/// encoder's restored frames (the decoder's output, see the module doc).
fn run_trial(
    seq: &Sequence,
    base: &EncoderOptions,
    topo: &StedTopology,
    scoring: Option<(&Expansion, &[Vec<[f32; 3]>])>,
    basis: &PreparedBasis,
    c: Config,
    step: f64,
) -> Result<(Trial, Encoded), String> {
    let t = Instant::now();
    let mut trial = Trial {
        config: c,
        step,
        bases_used: 0,
        bpvf: 0.0,
        distortion: Distortion {
            kg: 0.0,
            sted: 0.0,
            sted_s: 0.0,
            sted_t: 0.0,
            max_error: 0.0,
            rms_error: 0.0,
        },
        corrected: 0,
        seconds: 0.0,
    };
    let o = trial.options(base);
    let mut enc = encode_with_basis(seq, &o, Some(basis), |_, _| {})?;
    let n = seq.frames[0].len() as f64;
    let f = (seq.frames.len() - 1) as f64;
    trial.distortion = match scoring {
        None => distortion_with(topo, &seq.frames, &enc.restored),
        Some((x, originals)) => distortion_with(topo, originals, &x.frames(&enc.restored)),
    };
    trial.bases_used = enc.bases;
    trial.bpvf = enc.bytes.len() as f64 * 8.0 / (n * f);
    trial.corrected = enc.corrected_vertices;
    trial.seconds = t.elapsed().as_secs_f64();
    // only the bytes and the accounting are kept
    enc.restored = Vec::new();
    enc.frames = Vec::new();
    Ok((trial, enc))
}

/// The setting a one-dimensional solve moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Knob {
    /// The stretch step (the rotation step follows at the configuration's ratio).
    Step,
    /// The residual layer's threshold.
    Residual,
    /// The trajectory residual layer's step.
    LayerStep,
}

struct Searcher<'a, F: FnMut(&Trial)> {
    seq: &'a Sequence,
    request: Request,
    base: &'a EncoderOptions,
    opts: &'a SearchOptions,
    topo: StedTopology,
    /// With [`SearchOptions::scoring`]: the sequence's frames expanded through it.
    expanded: Option<Vec<Vec<[f32; 3]>>>,
    bases: HashMap<usize, PreparedBasis>,
    trials: Vec<Trial>,
    /// The encode of each trial while it may still be chosen (None once it cannot).
    encodes: Vec<Option<Encoded>>,
    on_trial: F,
    basis_seconds: f64,
    /// Trials the current phase may run up to (the stages leave some for the last solves).
    limit: usize,
    /// Trials the layer stages ran (beyond `max_trials`).
    stage_trials: usize,
}

impl<F: FnMut(&Trial)> Searcher<'_, F> {
    fn tol(&self) -> f64 {
        self.opts.tolerance
    }

    /// Whether the figure of trial `i` is inside the request's band.
    fn in_band(&self, i: usize) -> bool {
        let v = self.request.figure(&self.trials[i]);
        let r = self.request.value();
        if self.request.is_quality() {
            v <= r && v >= (1.0 - self.tol()) * r
        } else {
            (v - r).abs() <= self.tol() * r
        }
    }

    /// The trajectory layer's neighbourhood, for an incumbent `best` with a layer: its
    /// configuration at each [`SearchOptions::layer_step_factors`] of its base step, at the
    /// other refresh intervals ([`SearchOptions::refresh`] and the caller's), at
    /// [`SearchOptions::layer_component_factors`] of its component count, at both together
    /// ([`SearchOptions::layer_diagonal_factors`]) and at
    /// [`SearchOptions::layer_bases_factors`] of its l and at [`SearchOptions::layer_bases`],
    /// each with the layer's step solved
    /// back to the request. A finer base under a coarser layer is cheaper where the layer's
    /// components set the quality, not its step (chicken-crossing l = 100, 16 components,
    /// 0.494 → 0.460 bpvf at STED 0.0398 → 0.0388 for base steps ÷ 1.4 and the layer's 2e-3
    /// → 4e-3); where the layer's step sets it, the solve finds it
    /// directly (horse-collapse, whose base step barely moves STED). The refresh stage ran
    /// before any layer, and refresh frames pay for the drift a layer removes anyway
    /// (horse-collapse l = 99, 9.36e-3 / 4.68e-3, 12@8e-4: 1.149 bpvf at STED 0.0401 with
    /// refresh 10, 1.121 at 0.0353 with refresh 0); the trajectory stage's component counts
    /// are a coarse grid (horse-collapse at STED 0.04: 12 components 0.913 bpvf where the
    /// grid's 16 ended at 1.259). Runs after the trajectory stage (and after its
    /// escalation, which is that stage again) and after the last, for an incumbent
    /// that meets a quality request (or any, for a size); a candidate is not solved when its
    /// first trial is worse on both rate and quality than the incumbent. Its trials, at most
    /// [`SearchOptions::layer_trials_per_candidate`] per candidate, do not count against the
    /// stages' share of `max_trials`. Returns the best.
    fn layer_stage(&mut self, best: usize, rounds: usize) -> Result<usize, String> {
        let mut best = best;
        for _ in 0..rounds {
            let before = self.trials[best].config;
            best = self.layer_round(best)?;
            let after = self.trials[best].config;
            let moved = (after.refresh, after.trajectory, after.bases)
                != (before.refresh, before.trajectory, before.bases);
            if !moved {
                break;
            }
        }
        Ok(best)
    }

    /// For a size request whose layered candidates `solved` (each one's best trial after the
    /// trajectory stage's step solve) all still cost more than the band: each one's layer
    /// step solved to the size at that trial's base step, so a layer
    /// can enter the incumbent and [`Self::layer_stage`] refine it. The stage's listed layer
    /// steps are set for quality, and the layer alone can cost more than a small size
    /// (horse-collapse at 0.5 bpvf: 8 components at 1e-3 cost 0.756 bpvf at a base step of
    /// 6.9e-2, where the layer-less incumbent reads STED 0.0885). Its trials, at most
    /// [`SearchOptions::layer_trials_per_candidate`] per candidate, count as the layer stage's.
    /// Returns the best.
    fn layers_to_size(&mut self, best: usize, solved: &[usize]) -> Result<usize, String> {
        let per = self.opts.layer_trials_per_candidate;
        if self.request.is_quality() || per == 0 || solved.iter().any(|&b| self.feasible(b)) {
            return Ok(best);
        }
        // the stage's candidates are distinct configurations, and each solve keeps its own
        let starts: Vec<usize> = solved
            .iter()
            .copied()
            .filter(|&b| self.trials[b].config.trajectory > 0)
            .collect();
        self.beyond_limit(per * starts.len(), |s| {
            let mut best = best;
            for &b in &starts {
                let t = s.solve_knob(s.trials[b].config, b, None, Knob::LayerStep)?;
                if s.better(t, best) {
                    best = t;
                }
            }
            Ok(best)
        })
    }

    /// Run `f` with `extra` trials beyond the current limit, counted as the layer stage's
    /// ([`SearchOptions::layer_trials_per_candidate`] does not take from `max_trials`).
    fn beyond_limit(
        &mut self,
        extra: usize,
        f: impl FnOnce(&mut Self) -> Result<usize, String>,
    ) -> Result<usize, String> {
        let (saved, before) = (self.limit, self.trials.len());
        self.limit = before + extra;
        let out = f(self);
        let used = self.trials.len() - before;
        self.stage_trials += used;
        self.limit = saved + used;
        out
    }

    /// One round of [`Self::layer_stage`].
    fn layer_round(&mut self, best: usize) -> Result<usize, String> {
        let inc = self.trials[best].clone();
        let c = inc.config;
        // a refinement of cost: a quality no trial reached is the other stages' (and the
        // escalation's) to reach
        let unmet = self.request.is_quality() && !self.feasible(best);
        let per = self.opts.layer_trials_per_candidate;
        if c.trajectory == 0 || unmet || per == 0 {
            return Ok(best);
        }
        let mut jobs: Vec<(Config, f64)> = self
            .opts
            .layer_step_factors
            .iter()
            .map(|&f| (c, inc.step * f))
            .collect();
        for &r in self
            .opts
            .refresh
            .iter()
            .chain([&self.base.refresh_interval])
        {
            jobs.push((Config { refresh: r, ..c }, inc.step));
        }
        let components = |f: f64| ((c.trajectory as f64 * f).round() as usize).max(1);
        for &f in &self.opts.layer_component_factors {
            jobs.push((
                Config {
                    trajectory: components(f),
                    ..c
                },
                inc.step,
            ));
        }
        for &(fs, fc) in &self.opts.layer_diagonal_factors {
            jobs.push((
                Config {
                    trajectory: components(fc),
                    ..c
                },
                inc.step * fs,
            ));
        }
        let n = self.seq.frames[0].len();
        let factored = self
            .opts
            .layer_bases_factors
            .iter()
            .map(|&f| scaled_bases(c.bases, f, n));
        for l in factored.chain(self.opts.layer_bases.iter().map(|&l| l.clamp(1, n))) {
            jobs.push((Config { bases: l, ..c }, inc.step));
        }
        let mut seen: Vec<(Config, f64)> = Vec::new();
        jobs.retain(|j| {
            let new = (j.0 != c || j.1 != inc.step) && !seen.contains(j);
            seen.push(*j);
            new
        });
        if jobs.is_empty() {
            return Ok(best);
        }
        self.beyond_limit(per * jobs.len(), |s| {
            let mut best = best;
            let firsts = s.trials_batch(&jobs)?;
            for (&(cand, _), &first) in jobs.iter().zip(&firsts) {
                if cand != c && s.dominated(first, best) {
                    continue;
                }
                let b = s.solve_knob(cand, first, None, Knob::LayerStep)?;
                if s.better(b, best) {
                    best = b;
                }
            }
            Ok(best)
        })
    }

    /// Where a solve on `knob` aims and where it stops, for a quality request: (aim, stop) as
    /// fractions of the band below the request. The step and the residual threshold aim at
    /// 30 % into the band and stop anywhere in it; the layer's step moves the rate much and
    /// the quality little, so its solve aims at 10 % and goes on while in the band's costly
    /// lower 80 %. For a size request [`Self::settled`] reads the stop share as one of the
    /// band around the size.
    fn band_shares(knob: Knob) -> (f64, f64) {
        match knob {
            Knob::Step | Knob::Residual => (0.3, 1.0),
            Knob::LayerStep => (0.1, 0.2),
        }
    }

    /// Whether a solve on `knob` stops at trial `i`: inside the band, and for a quality
    /// request inside the share of it [`Self::band_shares`] gives the knob. For a size, a
    /// solve on the layer's step stops only within that share of the band around the size:
    /// a trial anywhere in the band is compared at its own rate, so stopping at its edge
    /// leaves quality unbought (cow at 1 bpvf kept STED 0.0491 from a trial at the band's
    /// lower edge, where its STED 0.04 search reaches 1.005 bpvf).
    fn settled(&self, i: usize, knob: Knob) -> bool {
        let v = self.request.figure(&self.trials[i]);
        let r = self.request.value();
        let stop = Self::band_shares(knob).1;
        self.in_band(i)
            && if self.request.is_quality() {
                v >= (1.0 - stop * self.tol()) * r
            } else {
                knob != Knob::LayerStep || (v - r).abs() <= stop * self.tol() * r
            }
    }

    /// The value a solve on `knob` aims at: inside the band, near its costly-side edge for
    /// quality (every bit below the request's figure is wasted) and at the request for a size.
    fn aim(&self, knob: Knob) -> f64 {
        let r = self.request.value();
        if self.request.is_quality() {
            r * (1.0 - Self::band_shares(knob).0 * self.tol())
        } else {
            r
        }
    }

    /// log(figure / aim) of a solve on the step, signed so that it grows with log(step).
    fn h(&self, i: usize) -> f64 {
        self.h_for(i, Knob::Step)
    }

    /// log(figure / aim) of a solve on `knob`, signed so that it grows with log(knob).
    fn h_for(&self, i: usize, knob: Knob) -> f64 {
        let v = self.request.figure(&self.trials[i]).max(1e-300);
        let d = (v / self.aim(knob)).ln();
        if self.request.is_quality() {
            d
        } else {
            -d
        }
    }

    /// Coarser steps of the best trial's configuration while the figure stays within 2 % of
    /// the best (the file an unreachable request gets: near the best figure, not at any rate).
    fn knee(&mut self, best: usize) -> Result<(), String> {
        let c = self.trials[best].config;
        let mut step = self.trials[best].step;
        let limit = self.request.figure(&self.trials[best]) * 1.02;
        for factor in [4.0, 4.0, 2.0] {
            if self.trials.len() >= self.opts.max_trials + 3 || step >= self.opts.max_step {
                break;
            }
            let i = self.trial(c, step * factor)?;
            if self.request.figure(&self.trials[i]) <= limit {
                step *= factor;
            } else {
                break;
            }
        }
        Ok(())
    }

    /// Does trial `i` satisfy the request's hard side: figure ≤ request for a quality, rate ≤
    /// (1 + tolerance) × request for a size?
    fn feasible(&self, i: usize) -> bool {
        let t = &self.trials[i];
        let r = self.request.value();
        if self.request.is_quality() {
            self.request.figure(t) <= r
        } else {
            t.bpvf <= (1.0 + self.tol()) * r
        }
    }

    /// Is trial `a` a better final answer than trial `b`? Feasible beats infeasible; among
    /// feasible trials the cheaper wins for a quality request and the lower STED for a size
    /// request (a trial below the size band with a lower STED than one inside it dominates
    /// it); among infeasible ones the closer figure.
    fn better(&self, a: usize, b: usize) -> bool {
        let (ta, tb) = (&self.trials[a], &self.trials[b]);
        match (self.feasible(a), self.feasible(b)) {
            (true, false) => true,
            (false, true) => false,
            (true, true) => {
                if self.request.is_quality() {
                    ta.bpvf < tb.bpvf
                } else {
                    ta.distortion.sted < tb.distortion.sted
                }
            }
            (false, false) => {
                let (fa, fb) = (self.request.figure(ta), self.request.figure(tb));
                // a figure within 2 % of the other's at a lower rate wins (a floor is flat:
                // do not pay for its last digits)
                if self.request.is_quality() && fa <= 1.02 * fb && fb <= 1.02 * fa {
                    ta.bpvf < tb.bpvf
                } else {
                    fa < fb
                }
            }
        }
    }

    fn outcome(&self, best: usize) -> Outcome {
        if self.in_band(best) {
            Outcome::Met
        } else if self.request.is_quality() {
            if self.feasible(best) {
                Outcome::BetterThanRequested
            } else {
                Outcome::Unreachable
            }
        } else if self.feasible(best) {
            Outcome::QualitySaturated
        } else {
            Outcome::RateTooLow
        }
    }

    /// Run (or reuse) the trial of `c` at `step`; returns its index.
    fn trial(&mut self, c: Config, step: f64) -> Result<usize, String> {
        Ok(self.trials_batch(&[(c, step)])?[0])
    }

    /// Run (or reuse) several trials, up to [`SearchOptions::threads`] at once (each encode
    /// is single-threaded and independent; the results are recorded in `jobs` order, so the
    /// search is the same whatever the thread count). Returns their indices.
    fn trials_batch(&mut self, jobs: &[(Config, f64)]) -> Result<Vec<usize>, String> {
        let jobs: Vec<(Config, f64)> = jobs
            .iter()
            .map(|&(c, st)| (c, st.clamp(self.opts.min_step, self.opts.max_step)))
            .collect();
        // steps closer than 1 % count as the same trial
        let existing = |trials: &[Trial], c: Config, st: f64| {
            trials
                .iter()
                .position(|t| t.config == c && (t.step / st).ln().abs() < 0.01)
        };
        let mut todo: Vec<(Config, f64)> = Vec::new();
        for &(c, st) in &jobs {
            if existing(&self.trials, c, st).is_none()
                && !todo
                    .iter()
                    .any(|&(d, u)| d == c && (u / st).ln().abs() < 0.01)
            {
                todo.push((c, st));
            }
        }
        let threads = self.opts.threads.max(1);
        // bases first (the eigen-solves are the costliest single items), then the encodes
        let mut need: Vec<usize> = todo.iter().map(|j| j.0.bases).collect();
        need.sort_unstable();
        need.dedup();
        need.retain(|l| !self.bases.contains_key(l));
        for chunk in need.chunks(threads) {
            let seq = self.seq;
            let got: Vec<Result<PreparedBasis, String>> = std::thread::scope(|sc| {
                let hs: Vec<_> = chunk
                    .iter()
                    .map(|&l| sc.spawn(move || prepare_basis(seq, l)))
                    .collect();
                hs.into_iter()
                    .map(|h| {
                        h.join()
                            .unwrap_or_else(|_| Err("basis thread panicked".into()))
                    })
                    .collect()
            });
            for p in got {
                let p = p?;
                self.basis_seconds += p.seconds;
                self.bases.insert(p.requested, p);
            }
        }
        for chunk in todo.chunks(threads) {
            let (seq, base, topo, bases) = (self.seq, self.base, &self.topo, &self.bases);
            let scoring = self.opts.scoring.as_ref().zip(self.expanded.as_deref());
            let got: Vec<Result<(Trial, Encoded), String>> = std::thread::scope(|sc| {
                let hs: Vec<_> = chunk
                    .iter()
                    .map(|&(c, st)| {
                        sc.spawn(move || {
                            run_trial(seq, base, topo, scoring, &bases[&c.bases], c, st)
                        })
                    })
                    .collect();
                hs.into_iter()
                    .map(|h| {
                        h.join()
                            .unwrap_or_else(|_| Err("trial thread panicked".into()))
                    })
                    .collect()
            });
            for r in got {
                let (trial, enc) = r?;
                (self.on_trial)(&trial);
                self.trials.push(trial);
                self.encodes.push(Some(enc));
                self.forget_losers();
            }
        }
        Ok(jobs
            .iter()
            .map(|&(c, st)| existing(&self.trials, c, st).expect("every job was run"))
            .collect())
    }

    /// Drop the encodes that can no longer be chosen (only the best of the trials so far can).
    fn forget_losers(&mut self) {
        let Some(best) = (0..self.trials.len())
            .filter(|&i| self.encodes[i].is_some())
            .reduce(|a, b| if self.better(b, a) { b } else { a })
        else {
            return;
        };
        for (i, e) in self.encodes.iter_mut().enumerate() {
            if i != best {
                *e = None;
            }
        }
    }

    /// The distortion a request weighs candidates by: KG for a KG request, else STED.
    fn quality(&self, t: &Trial) -> f64 {
        match self.request {
            Request::MaxKg(_) => t.distortion.kg,
            _ => t.distortion.sted,
        }
    }

    /// Is trial `a` worse than trial `b` on both rate and [`Self::quality`]?
    fn dominated(&self, a: usize, b: usize) -> bool {
        let (ta, tb) = (&self.trials[a], &self.trials[b]);
        ta.bpvf >= tb.bpvf && self.quality(ta) >= self.quality(tb)
    }

    /// Solve configuration `c` starting from the incumbent's step; give up after one trial
    /// when that trial is worse than the incumbent on both rate and quality.
    fn solve_against(
        &mut self,
        c: Config,
        incumbent: usize,
        first: usize,
    ) -> Result<usize, String> {
        if self.dominated(first, incumbent) {
            return Ok(first);
        }
        // predict where `c` lands at the request with the incumbent configuration's local
        // slopes; solve on only when that beats the incumbent
        if self.in_band(incumbent) && !self.in_band(first) {
            let (rs, qs) = self.slopes(incumbent);
            let (a, b) = (&self.trials[first], &self.trials[incumbent]);
            let ln_q = |t: &Trial| self.quality(t).max(1e-300).ln();
            let promising = if self.request.is_quality() {
                // step change that brings a's figure to the aim, and a's rate there
                let dx = -self.h(first) / qs;
                (a.bpvf.ln() + rs * dx) < b.bpvf.ln()
            } else {
                let dx = (self.request.value().ln() - a.bpvf.ln()) / rs;
                (ln_q(a) + qs * dx) < ln_q(b)
            };
            if !promising {
                return Ok(first);
            }
        }
        let prior = self.h_slope(incumbent);
        self.solve_from(c, first, prior)
    }

    /// Local d log(bpvf)/d log(step) (negative) and d log(quality)/d log(step) (positive) at
    /// trial `i`, from the two trials of its configuration nearest in step, or typical values.
    fn slopes(&self, i: usize) -> (f64, f64) {
        let t = &self.trials[i];
        let other = self
            .trials
            .iter()
            .filter(|u| u.config == t.config && (u.step / t.step).ln().abs() > 0.05)
            .min_by(|a, b| {
                (a.step / t.step)
                    .ln()
                    .abs()
                    .total_cmp(&(b.step / t.step).ln().abs())
            });
        let (mut rs, mut qs) = match self.request {
            Request::MaxKg(_) => (-0.6, 0.4),
            _ => (-0.6, 0.2),
        };
        if let Some(u) = other {
            let dx = (u.step / t.step).ln();
            let r = (u.bpvf / t.bpvf).ln() / dx;
            let q = (self.quality(u).max(1e-300) / self.quality(t).max(1e-300)).ln() / dx;
            if r.is_finite() && r < -0.05 {
                rs = r;
            }
            if q.is_finite() && q > 0.02 {
                qs = q;
            }
        }
        (rs, qs)
    }

    fn solve(&mut self, c: Config, step: f64) -> Result<usize, String> {
        let first = self.trial(c, step)?;
        self.solve_from(c, first, None)
    }

    /// d h / d log(step) at trial `i` from its configuration's trials, if it has two.
    fn h_slope(&self, i: usize) -> Option<f64> {
        let t = &self.trials[i];
        let u = self
            .trials
            .iter()
            .enumerate()
            .filter(|(_, u)| u.config == t.config && (u.step / t.step).ln().abs() > 0.05)
            .min_by(|a, b| {
                (a.1.step / t.step)
                    .ln()
                    .abs()
                    .total_cmp(&(b.1.step / t.step).ln().abs())
            })?
            .0;
        let s = (self.h(u) - self.h(i)) / (self.trials[u].step / t.step).ln();
        (s.is_finite() && s > 0.02).then_some(s)
    }

    /// The one-dimensional solve on log(step) for configuration `c`, given its first trial.
    /// Returns the best trial of `c` (by [`Self::better`]).
    /// `prior`: d h / d log(step) to extrapolate with while `c` has one trial only (the
    /// incumbent configuration's, which is closer than a typical value).
    fn solve_from(&mut self, c: Config, first: usize, prior: Option<f64>) -> Result<usize, String> {
        self.solve_knob(c, first, prior, Knob::Step)
    }

    /// The one-dimensional solve on log(knob) from trial `first` (of configuration `c`):
    /// the step at `c`, or the residual threshold or the trajectory layer's step at `first`'s
    /// step.
    fn solve_knob(
        &mut self,
        c: Config,
        first: usize,
        prior: Option<f64>,
        knob: Knob,
    ) -> Result<usize, String> {
        let (xmin, xmax) = match knob {
            Knob::Step => (self.opts.min_step.ln(), self.opts.max_step.ln()),
            Knob::Residual => (self.opts.min_residual.ln(), 0.05f64.ln()),
            Knob::LayerStep => (MIN_LAYER_STEP.ln(), MAX_LAYER_STEP.ln()),
        };
        let fixed_step = self.trials[first].step;
        let x_of = |t: &Trial| match knob {
            Knob::Step => t.step.ln(),
            Knob::Residual => t.config.max_error.unwrap_or(0.05).ln(),
            Knob::LayerStep => t.config.trajectory_step.ln(),
        };
        // typical |d log(figure) / d log(knob)| for the first extrapolation: the distortions
        // are flat in the step (they approach a floor), the rate is steeper; the residual
        // threshold moves KG most
        let default_slope = match (knob, self.request) {
            (Knob::Step, Request::MaxSted(_)) => 0.2,
            (Knob::Step, Request::MaxKg(_)) => 0.4,
            (Knob::Step, Request::Bpvf(_)) => 0.6,
            (Knob::Residual, Request::MaxSted(_)) => 0.3,
            (Knob::Residual, _) => 0.6,
            // horse-collapse l = 99, 16 components: STED 0.040 → 0.053 for twice the step
            (Knob::LayerStep, Request::MaxSted(_)) => 0.3,
            (Knob::LayerStep, Request::MaxKg(_)) => 0.2,
            (Knob::LayerStep, Request::Bpvf(_)) => 0.4,
        };
        let mut mine = vec![first];
        let mut cur = first;
        // the layer's step moves STED little and then steeply (its small components drop
        // out): the secant needs more trials there
        let trials = match knob {
            Knob::LayerStep => self.opts.trials_per_config + 2,
            _ => self.opts.trials_per_config,
        };
        while mine.len() < trials && self.trials.len() < self.limit {
            if self.settled(cur, knob) {
                break;
            }
            // a quality request already met, where a coarser setting of this solve cost more
            // (the residual layer corrects more vertices than the coarser step saves): going
            // coarser cannot get cheaper
            if self.request.is_quality() && self.feasible(cur) {
                let t = &self.trials[cur];
                if mine.iter().any(|&i| {
                    let u = &self.trials[i];
                    x_of(u) > x_of(t) && u.bpvf >= t.bpvf
                }) {
                    break;
                }
            }
            let pts: Vec<(f64, f64)> = mine
                .iter()
                .map(|&i| (x_of(&self.trials[i]), self.h_for(i, knob)))
                .collect();
            let lo = pts
                .iter()
                .filter(|p| p.1 < 0.0)
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .copied();
            let hi = pts
                .iter()
                .filter(|p| p.1 > 0.0)
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .copied();
            let x = match (lo, hi) {
                (Some(l), Some(h)) => {
                    if h.0 - l.0 < 0.02 {
                        break; // bracket collapsed: the figure jumps across the band
                    }
                    // secant inside the bracket, kept off its ends
                    let t = (-l.1 / (h.1 - l.1)).clamp(0.15, 0.85);
                    l.0 + t * (h.0 - l.0)
                }
                _ => {
                    // one side only: extrapolate with the slope of the two nearest points
                    let (x0, h0) = (x_of(&self.trials[cur]), self.h_for(cur, knob));
                    let slope = if pts.len() >= 2 {
                        let mut by = pts.clone();
                        by.sort_by(|a, b| (a.0 - x0).abs().total_cmp(&(b.0 - x0).abs()));
                        let (p, q) = (by[0], by[1]);
                        let s = (q.1 - p.1) / (q.0 - p.0);
                        if s.is_finite() && s > 0.0 {
                            s.max(0.02)
                        } else {
                            default_slope
                        }
                    } else {
                        prior.unwrap_or(default_slope)
                    };
                    // a figure that barely moves over a factor 4 in step: a floor or ceiling
                    if pts.len() >= 2 {
                        let spread = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
                            - pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
                        if spread >= 4f64.ln() && slope <= 0.025 {
                            break;
                        }
                    }
                    // a measured slope is trusted further than a typical one
                    let reach = if pts.len() >= 2 {
                        16f64.ln()
                    } else {
                        8f64.ln()
                    };
                    let dx = (-h0 / slope).clamp(-reach, reach);
                    let x = (x0 + dx).clamp(xmin, xmax);
                    if (x - x0).abs() < 1e-9 {
                        break; // at the end of the step range
                    }
                    x
                }
            };
            cur = match knob {
                Knob::Step => self.trial(c, x.exp())?,
                Knob::Residual => self.trial(
                    Config {
                        max_error: Some(x.exp()),
                        ..c
                    },
                    fixed_step,
                )?,
                Knob::LayerStep => self.trial(
                    Config {
                        trajectory_step: x.exp(),
                        ..c
                    },
                    fixed_step,
                )?,
            };
            if mine.contains(&cur) {
                break;
            }
            mine.push(cur);
        }
        Ok(mine
            .iter()
            .copied()
            .reduce(|a, b| if self.better(b, a) { b } else { a })
            .unwrap_or(first))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(bpvf: f64, sted: f64, kg: f64) -> Trial {
        Trial {
            config: Config {
                bases: 1,
                refresh: 10,
                max_error: None,
                ratio: 1.0,
                trajectory: 0,
                trajectory_step: 1e-3,
                slope: 0,
                side: 0,
            },
            step: 1e-3,
            bases_used: 1,
            bpvf,
            distortion: Distortion {
                kg,
                sted,
                sted_s: sted,
                sted_t: 0.0,
                max_error: 0.0,
                rms_error: 0.0,
            },
            corrected: 0,
            seconds: 0.0,
        }
    }

    #[test]
    fn a_size_retry_in_the_band_wins_by_lower_sted_or_over_a_first_above_the_size() {
        use Outcome::*;
        let r = Request::Bpvf(2.0);
        let retry = trial(2.04, 0.0198, 0.6);
        // dance at 2 bpvf: a first below the band with a lower STED stays
        let saturated = trial(1.77, 0.0017, 0.007);
        assert!(!retry_wins(
            r,
            (&saturated, QualitySaturated),
            (&retry, Met)
        ));
        // a first below the band with a higher STED loses
        let poor = trial(1.5, 0.03, 1.0);
        assert!(retry_wins(r, (&poor, QualitySaturated), (&retry, Met)));
        // two in the band: the lower STED wins, either way round
        let met = trial(1.95, 0.0100, 0.3);
        assert!(!retry_wins(r, (&met, Met), (&retry, Met)));
        assert!(retry_wins(r, (&retry, Met), (&met, Met)));
        // a first over the size loses to a retry in the band whatever its STED
        let over = trial(2.6, 0.0010, 0.01);
        assert!(retry_wins(r, (&over, RateTooLow), (&retry, Met)));
    }

    #[test]
    fn a_size_retry_outside_the_band_wins_only_as_the_smaller_of_two_over_the_size() {
        use Outcome::*;
        let r = Request::Bpvf(0.5);
        let (a, b) = (trial(0.7, 0.05, 2.0), trial(0.6, 0.06, 2.5));
        assert!(retry_wins(r, (&a, RateTooLow), (&b, RateTooLow)));
        assert!(!retry_wins(r, (&b, RateTooLow), (&a, RateTooLow)));
        let below = trial(0.3, 0.08, 3.0);
        assert!(!retry_wins(r, (&below, QualitySaturated), (&b, RateTooLow)));
        assert!(!retry_wins(r, (&a, RateTooLow), (&below, QualitySaturated)));
    }

    #[test]
    fn a_quality_retry_wins_only_by_meeting_the_request_smaller() {
        use Outcome::*;
        let r = Request::MaxSted(0.04);
        let first = trial(10.7, 0.030, 1.0);
        assert!(retry_wins(
            r,
            (&first, BetterThanRequested),
            (&trial(9.0, 0.039, 1.2), Met)
        ));
        // smaller but over the request
        assert!(!retry_wins(
            r,
            (&first, BetterThanRequested),
            (&trial(5.0, 0.041, 1.5), Unreachable)
        ));
        // meets it but larger
        assert!(!retry_wins(
            r,
            (&first, BetterThanRequested),
            (&trial(25.0, 0.038, 0.9), Met)
        ));
    }
}
