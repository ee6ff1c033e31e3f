//! The fast search ([`super::SearchMethod::Fast`]): a few solves in two families of settings
//! instead of a descent over every setting, for a cost of a few encodes.
//!
//! The exhaustive search's choices on the corpus fall into two families, and this search
//! tries each with the settings the corpus's choices share:
//! - **trajectory**: l = 1 (the spectral code keeps each frame's rigid side information and
//!   mean rotation and stretch), no refresh, no per-vertex residual layer, and a trajectory
//!   layer that codes the rest. The spectral pass and the layer's principal trajectories are
//!   computed once ([`crate::encode::spectral_pass`], [`LayerModel::fit`]); every trial then
//!   codes only a layer (component count k, step q), a fraction of an encode. For k in a
//!   doubling ladder the layer's step is solved to the request, until the rate (quality
//!   requests) or the STED (size requests) has stopped improving twice;
//! - **spectral**: the caller's l, its refresh interval, frequency slope 1/4, side
//!   coarseness 1, the per-vertex residual layer at the worst-error bound, no trajectory
//!   layer; the step is solved to the request (each trial a full encode on one shared basis).
//!
//! Every trial is also held to the worst-error bound ([`super::SearchOptions::max_error_bound`],
//! verify's max error): a trial above it is infeasible, so the solves pay for the bound (a
//! finer layer step, more components, or the residual layer's corrections). The cheapest
//! feasible trial wins a quality request, the lowest STED among those in the size band wins
//! a size request (`Fast::better`).

use std::time::Instant;

use super::options::scaled_bases;
use super::search::scoring_topology;
use super::trial::{score, Config, Scoring, Trial};
use super::{Outcome, RateControlled, RateError, Request, SearchOptions};
use crate::encode::{
    finish, prepare_basis, spectral_pass, EncodeError, Encoded, EncoderOptions, LayerModel,
    SpectralPass,
};
use crate::input::Sequence;
use crate::metrics::StedTopology;

/// Aim of the solves inside a quality band: 5 % below the request (the band is 10 %).
const QUALITY_AIM: f64 = 0.95;
/// Aim of the solves at the worst-error bound (the max error moves little with the steps).
const BOUND_AIM: f64 = 0.98;
/// Largest component count whose neighbours (0.75 ×, 1.5 ×) the trajectory family also
/// solves: beyond it a layer trial costs about an encode.
const REFINE_UP_TO: usize = 64;
/// Trials per solve at most.
const SOLVE_TRIALS: usize = 4;
/// Components of the trajectory family's ladder (doubling; cut to what the clip allows).
const LADDER: [usize; 8] = [2, 4, 8, 16, 32, 64, 128, 255];
/// How much worse than the best feasible trial a spectral-family solve is predicted to end
/// before it stops after its first trial.
const HOPELESS: f64 = 1.25;
/// Log offset above which a trajectory-family solve moves on to more components after its
/// first trial (25 % above the aim).
const FLOOR_OFFSET: f64 = 0.223;
/// First layer step of the trajectory family (fraction of the diagonal).
const START_LAYER_STEP: f64 = 1e-3;
/// The trajectory family's spectral step (stretch; rotation at twice it): with l = 1 the
/// spectral code is side information, which barely depends on it.
const LAYER_FAMILY_STEP: f64 = 1e-2;

type Frames = Vec<Vec<[f32; 3]>>;

struct Fast<'a, F: FnMut(&Trial)> {
    seq: &'a Sequence,
    request: Request,
    base: EncoderOptions,
    opts: &'a SearchOptions,
    topo: StedTopology,
    expanded: Option<Frames>,
    bound: Option<f64>,
    trials: Vec<Trial>,
    /// The best trial so far and its encode.
    best: Option<(usize, Encoded)>,
    on_trial: F,
    basis_seconds: f64,
}

/// Run the fast search (see the module doc).
pub(super) fn search(
    seq: &Sequence,
    request: Request,
    base: &EncoderOptions,
    opts: &SearchOptions,
    on_trial: impl FnMut(&Trial),
) -> Result<RateControlled, RateError> {
    request.validate()?;
    seq.validate().map_err(EncodeError::from)?;
    if seq.frames.len() < 2 {
        return Err(EncodeError::TooFewFrames {
            name: seq.name.clone(),
            frames: seq.frames.len(),
        }
        .into());
    }
    let t0 = Instant::now();
    let (topo, expanded) = scoring_topology(seq, opts)?;
    let mut s = Fast {
        seq,
        request,
        base: EncoderOptions {
            trajectory_fit: opts.trajectory_fit,
            ..base.clone()
        },
        opts,
        topo,
        expanded,
        bound: opts.max_error_bound.filter(|b| *b > 0.0),
        trials: Vec::new(),
        best: None,
        on_trial,
        basis_seconds: 0.0,
    };
    s.trajectory_family()?;
    s.spectral_family()?;
    let (chosen, encoded) = s.best.take().ok_or(RateError::ChosenNotKept)?;
    let outcome = s.outcome(chosen);
    let options = s.trials[chosen].options(&s.base);
    Ok(RateControlled {
        encoded,
        options,
        chosen,
        trials: s.trials,
        outcome,
        bound: s.bound,
        basis_seconds: s.basis_seconds,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The result of one solve: its trials, the index of its best.
struct Solved {
    best: usize,
    /// The knob's value at the best trial.
    at: f64,
}

impl<F: FnMut(&Trial)> Fast<'_, F> {
    fn scoring(&self) -> Scoring<'_> {
        Scoring {
            topo: &self.topo,
            expansion: self.opts.scoring.as_ref().zip(self.expanded.as_deref()),
        }
    }

    /// Record a trial measured on `enc`; keep `enc` if it is the best so far.
    fn record(&mut self, c: Config, step: f64, mut enc: Encoded, since: Instant) -> usize {
        let trial = score(self.seq, &self.scoring(), c, step, &mut enc, since);
        (self.on_trial)(&trial);
        self.trials.push(trial);
        let i = self.trials.len() - 1;
        if self.best.as_ref().is_none_or(|(b, _)| self.better(i, *b)) {
            self.best = Some((i, enc));
        }
        i
    }

    /// The trajectory family (module doc).
    fn trajectory_family(&mut self) -> Result<(), RateError> {
        let c = Config {
            bases: 1,
            refresh: 0,
            max_error: None,
            ratio: 2.0,
            trajectory: 0,
            trajectory_step: START_LAYER_STEP,
            slope: 0,
            side: 1,
        };
        let o = c.options(LAYER_FAMILY_STEP, &self.base);
        let t = Instant::now();
        let basis = prepare_basis(self.seq, 1)?;
        self.basis_seconds += basis.seconds;
        let pass = spectral_pass(self.seq, &o, Some(&basis), |_, _| {})?;
        let model = LayerModel::fit(self.seq, &pass, self.base.trajectory_fit)?;
        let enc = finish(self.seq, &o, &pass, None)?;
        self.record(c, LAYER_FAMILY_STEP, enc, t);
        let kmax = model_components(self.seq);
        let mut q = START_LAYER_STEP;
        let (mut best_k, mut worse) = (None::<usize>, 0);
        for &k in LADDER.iter().filter(|&&k| k <= kmax) {
            let ck = Config { trajectory: k, ..c };
            let solved = self.solve(
                |s, q| s.layer_trial(&pass, &model, ck, q),
                q,
                (1e-5, 3.2e-2),
                FLOOR_OFFSET,
                |_, _| false,
            )?;
            // a feasible step carries over to the next k (more components share the error,
            // so its step is about as coarse or coarser); a floor's does not
            q = if self.feasible(solved.best) {
                solved.at
            } else {
                START_LAYER_STEP
            };
            let improved = match best_k {
                None => true,
                Some(b) => self.better(solved.best, b),
            };
            if improved {
                best_k = Some(solved.best);
                worse = 0;
            } else {
                // misses count once a count is feasible (below it more components still buy
                // a lower worst error); past 64 components a layer trial costs about an
                // encode: one miss ends it
                if best_k.is_some_and(|b| self.feasible(b)) {
                    worse += 1;
                    if worse == 2 || k >= 64 {
                        break;
                    }
                }
            }
        }
        // the counts between the ladder's around the best, while a layer trial is cheap
        let Some(b) = best_k else { return Ok(()) };
        let (k, q) = (
            self.trials[b].config.trajectory,
            self.trials[b].config.trajectory_step,
        );
        if k == 0 || k > REFINE_UP_TO || !self.feasible(b) {
            return Ok(());
        }
        for f in [0.75, 1.5] {
            let kf = ((k as f64 * f).round() as usize).clamp(1, kmax);
            if kf == k || LADDER.contains(&kf) {
                continue;
            }
            let ck = Config {
                trajectory: kf,
                ..c
            };
            self.solve(
                |s, q| s.layer_trial(&pass, &model, ck, q),
                q,
                (1e-5, 3.2e-2),
                FLOOR_OFFSET,
                |_, _| false,
            )?;
        }
        Ok(())
    }

    /// One trial of the trajectory family: `c`'s layer at step `q` on `pass`.
    fn layer_trial(
        &mut self,
        pass: &SpectralPass,
        model: &LayerModel,
        c: Config,
        q: f64,
    ) -> Result<usize, RateError> {
        let c = Config {
            trajectory_step: q,
            ..c
        };
        let t = Instant::now();
        let o = c.options(LAYER_FAMILY_STEP, &self.base);
        let enc = finish(self.seq, &o, pass, Some(model))?;
        Ok(self.record(c, LAYER_FAMILY_STEP, enc, t))
    }

    /// The spectral family (module doc).
    fn spectral_family(&mut self) -> Result<(), RateError> {
        let n = self.seq.frames[0].len();
        let c = Config {
            bases: scaled_bases(self.base.bases.clamp(1, n), 1.0, n),
            refresh: self.base.refresh_interval,
            max_error: self.bound,
            ratio: 1.0,
            trajectory: 0,
            trajectory_step: self.base.trajectory_step,
            slope: 1,
            side: 1,
        };
        let basis = prepare_basis(self.seq, c.bases)?;
        self.basis_seconds += basis.seconds;
        let (lo, hi) = (self.opts.min_step, self.opts.max_step);
        self.solve(
            |s, step| {
                let t = Instant::now();
                let o = c.options(step, &s.base);
                let enc = crate::encode::encode_with_basis(s.seq, &o, Some(&basis), |_, _| {})?;
                Ok(s.record(c, step, enc, t))
            },
            self.opts.start_step,
            (lo, hi),
            f64::INFINITY,
            Self::hopeless,
        )?;
        Ok(())
    }

    /// Whether trial `i`'s configuration, solved to the request, is predicted to lose to the
    /// best feasible trial by more than [`HOPELESS`], from typical local slopes of the spectral
    /// code (d log bpvf / d log step ≈ −0.6, d log figure / d log step ≈ 0.4): its solve is
    /// then not worth its full encodes.
    fn hopeless(&self, i: usize) -> bool {
        let Some((b, _)) = &self.best else {
            return false;
        };
        let (t, best) = (&self.trials[i], &self.trials[*b]);
        if *b == i || !self.feasible(*b) {
            return false;
        }
        let h = self.offset(i);
        if self.request.is_quality() {
            (t.bpvf.ln() + 1.5 * h) > (HOPELESS * best.bpvf).ln()
        } else {
            let sted = t.distortion.sted.max(1e-300).ln() - h * 0.4 / 0.6;
            sted > (HOPELESS * best.distortion.sted.max(1e-300)).ln()
        }
    }

    /// Solve a knob whose growth lowers the rate and raises the errors (a step) on log(knob)
    /// by secant steps, from `start` within [lo, hi], at most [`SOLVE_TRIALS`] trials: a
    /// quality request aims at [`QUALITY_AIM`] × the request, a size request at the size, and
    /// both at no more than [`BOUND_AIM`] × the worst-error bound. Stops in the band, at the
    /// range's ends, when the offset stops moving (a floor), or after the first trial when its
    /// log offset is above `far_above` or `give_up` says so.
    fn solve(
        &mut self,
        mut trial: impl FnMut(&mut Self, f64) -> Result<usize, RateError>,
        start: f64,
        (lo, hi): (f64, f64),
        far_above: f64,
        give_up: impl Fn(&Self, usize) -> bool,
    ) -> Result<Solved, RateError> {
        let mut x = start.clamp(lo, hi);
        let mut prev: Option<(f64, f64)> = None;
        let mut solved: Option<Solved> = None;
        for _ in 0..SOLVE_TRIALS {
            let i = trial(self, x)?;
            if solved.as_ref().is_none_or(|s| self.better(i, s.best)) {
                solved = Some(Solved { best: i, at: x });
            }
            let h = self.offset(i);
            if self.in_band(i) && self.within_bound(i) {
                break;
            }
            // far above the aim at the first step: a floor of the configuration (the
            // trajectory family's first steps are fine enough that the components, not the
            // step, set the error), not worth a finer step
            if prev.is_none() && (h > far_above || give_up(self, i)) {
                break;
            }
            // d offset / d log x: from the last two trials, else a typical slope
            let slope = match prev {
                Some((px, ph)) if (x / px).ln().abs() > 1e-3 => (h - ph) / (x / px).ln(),
                _ => 0.8,
            };
            if let Some((_, ph)) = prev {
                // the offset no longer moves: a floor of this configuration
                if (h - ph).abs() < 0.02 && h > 0.0 {
                    break;
                }
            }
            let slope = if slope.is_finite() && slope > 0.1 {
                slope
            } else {
                0.8
            };
            let next = (x * (-h / slope).clamp(-2.5, 2.5).exp()).clamp(lo, hi);
            if (next / x).ln().abs() < 1e-3 {
                break;
            }
            prev = Some((x, h));
            x = next;
        }
        solved.ok_or(RateError::ChosenNotKept)
    }

    /// log of how far trial `i` is above its aim: the larger of the request's offset and the
    /// worst-error bound's (positive: the knob must shrink).
    fn offset(&self, i: usize) -> f64 {
        let t = &self.trials[i];
        let r = self.request.value();
        let figure = match self.request {
            Request::Bpvf(_) => (r / t.bpvf.max(1e-300)).ln(),
            _ => (self.request.figure(t).max(1e-300) / (QUALITY_AIM * r)).ln(),
        };
        match self.bound {
            // the residual layer at or inside the bound holds every vertex there whatever the
            // step: the bound does not steer the solve
            Some(b) if t.config.max_error.is_some_and(|e| e <= b) => figure,
            Some(b) => figure.max((t.distortion.max_error.max(1e-300) / (BOUND_AIM * b)).ln()),
            None => figure,
        }
    }

    fn within_bound(&self, i: usize) -> bool {
        self.bound
            .is_none_or(|b| self.trials[i].distortion.max_error <= b)
    }

    fn in_band(&self, i: usize) -> bool {
        let v = self.request.figure(&self.trials[i]);
        let (r, tol) = (self.request.value(), self.opts.tolerance);
        if self.request.is_quality() {
            v <= r && v >= (1.0 - tol) * r
        } else {
            (v - r).abs() <= tol * r
        }
    }

    /// Within the worst-error bound, and for a quality at most the request, for a size at
    /// most the band's upper edge.
    fn feasible(&self, i: usize) -> bool {
        self.within_bound(i) && self.meets_request(i)
    }

    /// The request's side of [`Self::feasible`], without the bound.
    fn meets_request(&self, i: usize) -> bool {
        let t = &self.trials[i];
        let r = self.request.value();
        if self.request.is_quality() {
            self.request.figure(t) <= r
        } else {
            t.bpvf <= (1.0 + self.opts.tolerance) * r
        }
    }

    /// How far trial `i` is from feasible, for ranking infeasible trials (0 when feasible).
    fn violation(&self, i: usize) -> f64 {
        let t = &self.trials[i];
        let r = self.request.value();
        let over_request = if self.request.is_quality() {
            (self.request.figure(t) / r).ln()
        } else {
            (t.bpvf / ((1.0 + self.opts.tolerance) * r)).ln()
        };
        let over_bound = self
            .bound
            .map_or(0.0, |b| (t.distortion.max_error / b).ln());
        over_request.max(over_bound).max(0.0)
    }

    /// Is trial `a` a better answer than trial `b`? Feasible beats infeasible; among feasible
    /// trials the cheaper wins a quality request, and for a size the one in the band (then the
    /// lower STED); among infeasible ones the nearer to feasible.
    fn better(&self, a: usize, b: usize) -> bool {
        let (ta, tb) = (&self.trials[a], &self.trials[b]);
        match (self.feasible(a), self.feasible(b)) {
            (true, false) => true,
            (false, true) => false,
            (true, true) if self.request.is_quality() => ta.bpvf < tb.bpvf,
            (true, true) => match (self.in_band(a), self.in_band(b)) {
                (true, false) => true,
                (false, true) => false,
                (true, true) => ta.distortion.sted < tb.distortion.sted,
                // both below the band: the larger rate buys the lower STED
                (false, false) => ta.bpvf > tb.bpvf,
            },
            // the request's side before the bound's, then the nearer
            (false, false) => match (self.meets_request(a), self.meets_request(b)) {
                (true, false) => true,
                (false, true) => false,
                _ => self.violation(a) < self.violation(b),
            },
        }
    }

    /// How trial `i` relates to the request: a request out of reach is named before the bound.
    fn outcome(&self, i: usize) -> Outcome {
        if !self.meets_request(i) {
            if self.request.is_quality() {
                Outcome::Unreachable
            } else {
                Outcome::RateTooLow
            }
        } else if !self.within_bound(i) {
            Outcome::BoundMissed
        } else if self.in_band(i) {
            Outcome::Met
        } else if self.request.is_quality() {
            if self.feasible(i) {
                Outcome::BetterThanRequested
            } else {
                Outcome::Unreachable
            }
        } else if self.feasible(i) {
            Outcome::QualitySaturated
        } else {
            Outcome::RateTooLow
        }
    }
}

/// Components a trajectory layer on `seq` can have: min(3(F − 1), n), at most the format's.
fn model_components(seq: &Sequence) -> usize {
    (3 * (seq.frames.len() - 1))
        .min(seq.frames[0].len())
        .min(sac_decoder::trajectory::MAX_COMPONENTS)
}
