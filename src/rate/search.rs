//! One search: the first solve, the coordinate descent over the stages, and the last solves
//! of a request still outside its band.

use std::collections::HashMap;
use std::time::Instant;

use super::options::scaled_bases;
use super::trial::{Config, Trial};
use super::{Outcome, RateControlled, RateError, Request, SearchOptions};
use crate::encode::{EncodeError, Encoded, EncoderOptions, PreparedBasis};
use crate::input::Sequence;
use crate::metrics::StedTopology;

/// The setting a one-dimensional solve moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Knob {
    /// The stretch step (the rotation step follows at the configuration's ratio).
    Step,
    /// The residual layer's threshold.
    Residual,
    /// The trajectory residual layer's step.
    LayerStep,
}

/// A stage of the coordinate descent: the setting it varies, the others at the incumbent's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    /// [`SearchOptions::refresh`].
    Refresh,
    /// [`SearchOptions::trajectory`] (or its escalation), with the residual layer off.
    Trajectory,
    /// [`SearchOptions::max_error`].
    Residual,
    /// [`SearchOptions::bases_factors`].
    Bases,
    /// [`SearchOptions::ratios`].
    Ratio,
    /// [`SearchOptions::slopes`].
    Slope,
    /// [`SearchOptions::side`].
    Side,
}

impl Stage {
    /// The stages in the order the descent runs them.
    const ORDER: [Stage; 7] = [
        Stage::Refresh,
        Stage::Trajectory,
        Stage::Residual,
        Stage::Bases,
        Stage::Ratio,
        Stage::Slope,
        Stage::Side,
    ];

    /// The stage's candidates, each `start` with the stage's setting changed. `n`: vertices.
    fn candidates(self, opts: &SearchOptions, start: Config, n: usize) -> Vec<Config> {
        match self {
            Stage::Refresh => opts
                .refresh
                .iter()
                .map(|&r| Config {
                    refresh: r,
                    ..start
                })
                .collect(),
            Stage::Trajectory => layers(&opts.trajectory, start),
            Stage::Residual => opts
                .max_error
                .iter()
                .map(|&e| Config {
                    max_error: e,
                    ..start
                })
                .collect(),
            Stage::Bases => opts
                .bases_factors
                .iter()
                .map(|&f| Config {
                    bases: scaled_bases(start.bases, f, n),
                    ..start
                })
                .collect(),
            Stage::Ratio => opts
                .ratios
                .iter()
                .map(|&r| Config { ratio: r, ..start })
                .collect(),
            Stage::Slope => opts
                .slopes
                .iter()
                .map(|&e| Config { slope: e, ..start })
                .collect(),
            Stage::Side => opts
                .side
                .iter()
                .map(|&c| Config { side: c, ..start })
                .collect(),
        }
    }

    /// The incumbent's configuration `inc` with this stage's setting taken from `cand`.
    fn apply(self, cand: &Config, inc: Config) -> Config {
        match self {
            Stage::Refresh => Config {
                refresh: cand.refresh,
                ..inc
            },
            // the trajectory layer replaces the per-vertex residual layer (the next stage may
            // add a threshold back on top of it)
            Stage::Trajectory => Config {
                trajectory: cand.trajectory,
                trajectory_step: cand.trajectory_step,
                max_error: None,
                ..inc
            },
            Stage::Residual => Config {
                max_error: cand.max_error,
                ..inc
            },
            Stage::Bases => Config {
                bases: cand.bases,
                ..inc
            },
            Stage::Ratio => Config {
                ratio: cand.ratio,
                ..inc
            },
            Stage::Slope => Config {
                slope: cand.slope,
                ..inc
            },
            Stage::Side => Config {
                side: cand.side,
                ..inc
            },
        }
    }
}

/// `start` with each of the trajectory layers `list` (components, step).
fn layers(list: &[(usize, f64)], start: Config) -> Vec<Config> {
    list.iter()
        .map(|&(t, q)| Config {
            trajectory: t,
            trajectory_step: q,
            ..start
        })
        .collect()
}

/// Frames of vertex positions.
type Frames = Vec<Vec<[f32; 3]>>;

/// The state of one search: its trials, their encodes while they may be chosen, and the bases
/// derived so far.
pub(super) struct Searcher<'a, F: FnMut(&Trial)> {
    pub(super) seq: &'a Sequence,
    pub(super) request: Request,
    pub(super) base: &'a EncoderOptions,
    pub(super) opts: &'a SearchOptions,
    pub(super) topo: StedTopology,
    /// With [`SearchOptions::scoring`]: the sequence's frames expanded through it.
    pub(super) expanded: Option<Frames>,
    pub(super) bases: HashMap<usize, PreparedBasis>,
    pub(super) trials: Vec<Trial>,
    /// The encode of each trial while it may still be chosen (None once it cannot).
    pub(super) encodes: Vec<Option<Encoded>>,
    pub(super) on_trial: F,
    pub(super) basis_seconds: f64,
    /// Trials the current phase may run up to (the stages leave some for the last solves).
    pub(super) limit: usize,
    /// Trials the layer stages ran (beyond `max_trials`).
    pub(super) stage_trials: usize,
}

/// The topology trials are scored on and, with [`SearchOptions::scoring`], the sequence's
/// frames expanded through it (checked against the sequence).
pub(super) fn scoring_topology(
    seq: &Sequence,
    opts: &SearchOptions,
) -> Result<(StedTopology, Option<Frames>), RateError> {
    let n = seq.frames[0].len();
    let Some(x) = &opts.scoring else {
        return Ok((StedTopology::new(n, &seq.triangles), None));
    };
    if let Some(&v) = x.vertex_map.iter().find(|&&v| v as usize >= n) {
        return Err(RateError::ScoringVertex {
            vertex: v,
            vertices: n,
        });
    }
    let m = x.vertex_map.len();
    if let Some(t) = x
        .triangles
        .iter()
        .find(|t| t.iter().any(|&v| v as usize >= m))
    {
        return Err(RateError::ScoringTriangle {
            triangle: *t,
            vertices: m,
        });
    }
    Ok((
        StedTopology::new(m, &x.triangles),
        Some(x.frames(&seq.frames)),
    ))
}

/// One search for `request` from `base` (the whole search of [`super::search`] without its
/// layer-less retry).
pub(super) fn search_once(
    seq: &Sequence,
    request: Request,
    base: &EncoderOptions,
    opts: &SearchOptions,
    on_trial: &mut impl FnMut(&Trial),
) -> Result<RateControlled, RateError> {
    let base = &EncoderOptions {
        trajectory_fit: opts.trajectory_fit,
        ..base.clone()
    };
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
    // a quality request keeps trials for the residual-threshold solve after the stages
    let reserve = if request.is_quality() { 5 } else { 0 };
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
        limit: opts.max_trials.saturating_sub(reserve),
        stage_trials: 0,
    };
    let n = seq.frames[0].len();
    let start = Config {
        bases: base.bases.clamp(1, n),
        refresh: base.refresh_interval,
        max_error: base.max_error,
        ratio: 1.0,
        trajectory: base.trajectory_components,
        trajectory_step: base.trajectory_step,
        slope: base.frequency_slope,
        side: base.side_coarseness,
    };
    let best = s.solve(start, opts.start_step)?;
    let best = s.descend(start, best)?;
    let best = s.last_solves(best)?;
    s.finish(best, t0)
}

impl<F: FnMut(&Trial)> Searcher<'_, F> {
    /// The coordinate descent from trial `best` of configuration `start`: each stage in
    /// [`Stage::ORDER`], and the trajectory escalation before the residual stage when a
    /// quality request is still out of reach. Returns the best trial.
    fn descend(&mut self, start: Config, mut best: usize) -> Result<usize, RateError> {
        let n = self.seq.frames[0].len();
        let mut order: Vec<(Stage, Vec<Config>)> = Stage::ORDER
            .iter()
            .map(|&k| (k, k.candidates(self.opts, start, n)))
            .collect();
        let escalation = layers(&self.opts.trajectory_escalation, start);
        let (mut next, mut escalated) = (0, escalation.is_empty());
        while next < order.len() {
            let stage = order[next].0;
            // a quality no trial reached after the trajectory stage: its costlier layers next
            if stage == Stage::Residual
                && !escalated
                && self.request.is_quality()
                && !self.feasible(best)
            {
                escalated = true;
                order.insert(next, (Stage::Trajectory, escalation.clone()));
                continue;
            }
            next += 1;
            let cands = self.stage_candidates(stage, &order[next - 1].1, best);
            if cands.is_empty() || self.trials.len() + cands.len() > self.limit {
                continue;
            }
            best = self.run_stage(stage, &cands, best)?;
        }
        Ok(best)
    }

    /// The configurations `stage` tries from the incumbent `best`: its setting from each of
    /// `list` on top of the incumbent's, new ones only.
    fn stage_candidates(&self, stage: Stage, list: &[Config], best: usize) -> Vec<Config> {
        let inc = self.trials[best].config;
        let mut cands: Vec<Config> = Vec::new();
        for cand in list {
            let c = stage.apply(cand, inc);
            if c == inc || cands.contains(&c) || self.trials.iter().any(|t| t.config == c) {
                continue;
            }
            // where the incumbent's layer corrected no vertex and its largest error stays
            // below the candidate threshold, the candidate corrects none either: same stream
            if stage == Stage::Residual
                && self.trials[best].corrected == 0
                && self.trials[best].distortion.max_error
                    < 0.99 * c.max_error.unwrap_or(f64::INFINITY)
            {
                continue;
            }
            cands.push(c);
        }
        cands
    }

    /// Run one stage's candidates: every first trial at the incumbent's step at once, then
    /// each one's solve ([`Self::solve_against`]); after the trajectory stage, the layer's
    /// neighbourhood. Returns the best trial.
    fn run_stage(
        &mut self,
        stage: Stage,
        cands: &[Config],
        mut best: usize,
    ) -> Result<usize, RateError> {
        let step = self.trials[best].step;
        let jobs: Vec<(Config, f64)> = cands.iter().map(|&c| (c, step)).collect();
        let firsts = self.trials_batch(&jobs)?;
        let incumbent = best;
        let mut solved = Vec::new();
        for (&c, &first) in cands.iter().zip(&firsts) {
            let b = self.solve_against(c, incumbent, first)?;
            solved.push(b);
            if self.better(b, best) {
                best = b;
            }
        }
        if stage == Stage::Trajectory {
            best = self.layers_to_size(best, &solved)?;
            best = self.layer_stage(best, 1)?;
        }
        Ok(best)
    }

    /// After the descent: the layer's neighbourhood once more (under the settings the later
    /// stages chose), then for a quality request still outside its band a solve on the
    /// residual threshold (it bounds every vertex, so it moves the figures most at a given
    /// step), and for one still out of reach coarser steps along the floor.
    fn last_solves(&mut self, mut best: usize) -> Result<usize, RateError> {
        best = self.layer_stage(best, self.opts.layer_stage_rounds)?;
        self.limit = self.opts.max_trials + self.stage_trials;
        let quality = self.request.is_quality();
        if quality && !self.in_band(best) && self.trials.len() < self.limit {
            let b = self.solve_knob(self.trials[best].config, best, None, Knob::Residual)?;
            if self.better(b, best) {
                best = b;
            }
        }
        if quality && self.outcome(best) == Outcome::Unreachable {
            self.coarsen_along_floor(best)?;
        }
        // the only encode still kept is the best trial of all (see `forget_losers`)
        if let Some(k) = self.encodes.iter().position(Option::is_some) {
            best = k;
        }
        Ok(best)
    }

    /// The search's result with trial `best` chosen; `t0` is when it started.
    fn finish(mut self, best: usize, t0: Instant) -> Result<RateControlled, RateError> {
        let outcome = self.outcome(best);
        let options = self.trials[best].options(self.base);
        let encoded = self.encodes[best].take().ok_or(RateError::ChosenNotKept)?;
        Ok(RateControlled {
            encoded,
            options,
            chosen: best,
            trials: self.trials,
            outcome,
            bound: self.opts.max_error_bound,
            basis_seconds: self.basis_seconds,
            seconds: t0.elapsed().as_secs_f64(),
        })
    }
}
