//! The one-dimensional solves: on log(knob) for one configuration, by bracketing and then
//! secant steps on log(figure) (the figures are close to power laws in the steps).

use super::options::{MAX_LAYER_STEP, MAX_RESIDUAL, MIN_LAYER_STEP};
use super::search::{Knob, Searcher};
use super::trial::{Config, Trial};
use super::{RateError, Request};

/// The next value a solve tries, or why it stops.
enum Next {
    Try(f64),
    Stop,
}

impl<F: FnMut(&Trial)> Searcher<'_, F> {
    /// Solve configuration `c` on the step from `step`. Returns its best trial.
    pub(super) fn solve(&mut self, c: Config, step: f64) -> Result<usize, RateError> {
        let first = self.trial(c, step)?;
        self.solve_knob(c, first, None, Knob::Step)
    }

    /// Solve configuration `c` on the step from its `first` trial at the incumbent's step;
    /// give up after that trial when it is worse than the incumbent on both rate and quality,
    /// or when the incumbent configuration's local slopes predict that `c` cannot beat the
    /// incumbent at the request.
    pub(super) fn solve_against(
        &mut self,
        c: Config,
        incumbent: usize,
        first: usize,
    ) -> Result<usize, RateError> {
        if self.dominated(first, incumbent) {
            return Ok(first);
        }
        if self.in_band(incumbent) && !self.in_band(first) {
            let (rs, qs) = self.slopes(incumbent);
            let (a, b) = (&self.trials[first], &self.trials[incumbent]);
            let ln_q = |t: &Trial| self.quality(t).max(1e-300).ln();
            let promising = if self.request.is_quality() {
                // step change that brings a's figure to the target, and a's rate there
                let dx = -self.log_offset(first, Knob::Step) / qs;
                (a.bpvf.ln() + rs * dx) < b.bpvf.ln()
            } else {
                let dx = (self.request.value().ln() - a.bpvf.ln()) / rs;
                (ln_q(a) + qs * dx) < ln_q(b)
            };
            if !promising {
                return Ok(first);
            }
        }
        let prior = self.log_offset_slope(incumbent);
        self.solve_knob(c, first, prior, Knob::Step)
    }

    /// The one-dimensional solve on log(knob) from trial `first` (of configuration `c`): the
    /// step at `c`, or the residual threshold or the trajectory layer's step at `first`'s
    /// step. It stops inside the band ([`Self::settled`]), when the figure stops moving (a
    /// floor of the representation, not the quantizer), or at the knob's range's ends.
    /// `prior`: d log_offset / d log(knob) to extrapolate with while the solve has one trial
    /// only. Returns the best of its trials (by [`Self::better`]).
    pub(super) fn solve_knob(
        &mut self,
        c: Config,
        first: usize,
        prior: Option<f64>,
        knob: Knob,
    ) -> Result<usize, RateError> {
        let fixed_step = self.trials[first].step;
        let mut mine = vec![first];
        let mut cur = first;
        // the layer's step moves STED little and then steeply (its small components drop
        // out): the secant needs more trials there
        let trials = match knob {
            Knob::LayerStep => self.opts.trials_per_config + 2,
            _ => self.opts.trials_per_config,
        };
        while mine.len() < trials && self.trials.len() < self.limit {
            if self.settled(cur, knob) || self.coarser_cost_more(cur, &mine, knob) {
                break;
            }
            let x = match self.next_knob_value(&mine, cur, prior, knob) {
                Next::Try(x) => x,
                Next::Stop => break,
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

    /// log(knob) of trial `t` on a solve's axis.
    fn knob_value(t: &Trial, knob: Knob) -> f64 {
        match knob {
            Knob::Step => t.step.ln(),
            Knob::Residual => t.config.max_error.unwrap_or(MAX_RESIDUAL).ln(),
            Knob::LayerStep => t.config.trajectory_step.ln(),
        }
    }

    /// The range of log(knob) a solve keeps to.
    fn knob_range(&self, knob: Knob) -> (f64, f64) {
        match knob {
            Knob::Step => (self.opts.min_step.ln(), self.opts.max_step.ln()),
            Knob::Residual => (self.opts.min_residual.ln(), MAX_RESIDUAL.ln()),
            Knob::LayerStep => (MIN_LAYER_STEP.ln(), MAX_LAYER_STEP.ln()),
        }
    }

    /// Typical |d log(figure) / d log(knob)| for a solve's first extrapolation: the
    /// distortions are flat in the step (they approach a floor), the rate is steeper; the
    /// residual threshold moves KG most.
    fn typical_slope(&self, knob: Knob) -> f64 {
        match (knob, self.request) {
            (Knob::Step, Request::MaxSted(_)) => 0.2,
            (Knob::Step, Request::MaxKg(_)) => 0.4,
            (Knob::Step, Request::Bpvf(_)) => 0.6,
            (Knob::Residual, Request::MaxSted(_)) => 0.3,
            (Knob::Residual, _) => 0.6,
            (Knob::LayerStep, Request::MaxSted(_)) => 0.3,
            (Knob::LayerStep, Request::MaxKg(_)) => 0.2,
            (Knob::LayerStep, Request::Bpvf(_)) => 0.4,
        }
    }

    /// A quality request already met at `cur`, where a coarser setting of this solve cost
    /// more (the residual layer corrects more vertices than the coarser step saves): going
    /// coarser cannot get cheaper.
    fn coarser_cost_more(&self, cur: usize, mine: &[usize], knob: Knob) -> bool {
        if !(self.request.is_quality() && self.feasible(cur)) {
            return false;
        }
        let t = &self.trials[cur];
        mine.iter().any(|&i| {
            let u = &self.trials[i];
            Self::knob_value(u, knob) > Self::knob_value(t, knob) && u.bpvf >= t.bpvf
        })
    }

    /// The next log(knob) of a solve whose trials are `mine` (the last `cur`): a secant step
    /// inside the bracket once there is one, else an extrapolation from the two nearest
    /// trials (or `prior`, or a typical slope).
    fn next_knob_value(&self, mine: &[usize], cur: usize, prior: Option<f64>, knob: Knob) -> Next {
        let pts: Vec<(f64, f64)> = mine
            .iter()
            .map(|&i| {
                (
                    Self::knob_value(&self.trials[i], knob),
                    self.log_offset(i, knob),
                )
            })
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
        if let (Some(l), Some(h)) = (lo, hi) {
            if h.0 - l.0 < 0.02 {
                return Next::Stop; // bracket collapsed: the figure jumps across the band
            }
            // secant inside the bracket, kept off its ends
            let t = (-l.1 / (h.1 - l.1)).clamp(0.15, 0.85);
            return Next::Try(l.0 + t * (h.0 - l.0));
        }
        // one side only: extrapolate with the slope of the two nearest points
        let (x0, h0) = (
            Self::knob_value(&self.trials[cur], knob),
            self.log_offset(cur, knob),
        );
        let slope = if pts.len() >= 2 {
            let mut by = pts.clone();
            by.sort_by(|a, b| (a.0 - x0).abs().total_cmp(&(b.0 - x0).abs()));
            let (p, q) = (by[0], by[1]);
            let s = (q.1 - p.1) / (q.0 - p.0);
            if s.is_finite() && s > 0.0 {
                s.max(0.02)
            } else {
                self.typical_slope(knob)
            }
        } else {
            prior.unwrap_or_else(|| self.typical_slope(knob))
        };
        // a figure that barely moves over a factor 4 in the knob: a floor or ceiling
        if pts.len() >= 2 {
            let spread = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
                - pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
            if spread >= 4f64.ln() && slope <= 0.025 {
                return Next::Stop;
            }
        }
        // a measured slope is trusted further than a typical one
        let reach = if pts.len() >= 2 {
            16f64.ln()
        } else {
            8f64.ln()
        };
        let (xmin, xmax) = self.knob_range(knob);
        let dx = (-h0 / slope).clamp(-reach, reach);
        let x = (x0 + dx).clamp(xmin, xmax);
        if (x - x0).abs() < 1e-9 {
            return Next::Stop; // at the end of the knob's range
        }
        Next::Try(x)
    }

    /// For a quality request no setting reaches: coarser steps of the best trial's
    /// configuration while the figure stays within 2 % of the best (the file such a request
    /// gets is near the best figure, not at any rate).
    pub(super) fn coarsen_along_floor(&mut self, best: usize) -> Result<(), RateError> {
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
}
