//! How the search judges trials against the request: the tolerance band, feasibility, which
//! of two trials is the better answer, and the local slopes the solves extrapolate with.

use super::search::{Knob, Searcher};
use super::trial::Trial;
use super::{Outcome, Request};

impl<F: FnMut(&Trial)> Searcher<'_, F> {
    fn tol(&self) -> f64 {
        self.opts.tolerance
    }

    /// Whether the figure of trial `i` is inside the request's band.
    pub(super) fn in_band(&self, i: usize) -> bool {
        let v = self.request.figure(&self.trials[i]);
        let r = self.request.value();
        if self.request.is_quality() {
            v <= r && v >= (1.0 - self.tol()) * r
        } else {
            (v - r).abs() <= self.tol() * r
        }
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
    /// a trial anywhere in the band is compared at its own rate, so stopping at the band's
    /// edge would leave quality unbought.
    pub(super) fn settled(&self, i: usize, knob: Knob) -> bool {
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

    /// The figure a solve on `knob` aims at: inside the band, near its costly-side edge for
    /// quality (every bit below the request's figure is wasted) and at the request for a size.
    fn target_figure(&self, knob: Knob) -> f64 {
        let r = self.request.value();
        if self.request.is_quality() {
            r * (1.0 - Self::band_shares(knob).0 * self.tol())
        } else {
            r
        }
    }

    /// log(figure / target) of trial `i` in a solve on `knob`, signed so that it grows with
    /// log(knob): the solves look for its zero.
    pub(super) fn log_offset(&self, i: usize, knob: Knob) -> f64 {
        let v = self.request.figure(&self.trials[i]).max(1e-300);
        let d = (v / self.target_figure(knob)).ln();
        if self.request.is_quality() {
            d
        } else {
            -d
        }
    }

    /// d [`Self::log_offset`] / d log(step) at trial `i` from its configuration's trials, if
    /// it has two far enough apart in step.
    pub(super) fn log_offset_slope(&self, i: usize) -> Option<f64> {
        let u = self.nearest_other_step(i)?;
        let s = (self.log_offset(u, Knob::Step) - self.log_offset(i, Knob::Step))
            / (self.trials[u].step / self.trials[i].step).ln();
        (s.is_finite() && s > 0.02).then_some(s)
    }

    /// The trial of trial `i`'s configuration nearest to it in step, at least 5 % away.
    fn nearest_other_step(&self, i: usize) -> Option<usize> {
        let t = &self.trials[i];
        let far = |u: &Trial| (u.step / t.step).ln().abs();
        self.trials
            .iter()
            .enumerate()
            .filter(|(_, u)| u.config == t.config && far(u) > 0.05)
            .min_by(|a, b| far(a.1).total_cmp(&far(b.1)))
            .map(|(k, _)| k)
    }

    /// Local d log(bpvf)/d log(step) (negative) and d log(quality)/d log(step) (positive) at
    /// trial `i`, from the two trials of its configuration nearest in step, or typical values.
    pub(super) fn slopes(&self, i: usize) -> (f64, f64) {
        let t = &self.trials[i];
        let (mut rs, mut qs) = match self.request {
            Request::MaxKg(_) => (-0.6, 0.4),
            _ => (-0.6, 0.2),
        };
        if let Some(u) = self.nearest_other_step(i).map(|k| &self.trials[k]) {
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

    /// Does trial `i` satisfy the request's hard side: within the worst-error bound, and
    /// figure ≤ request for a quality, rate ≤ (1 + tolerance) × request for a size?
    pub(super) fn feasible(&self, i: usize) -> bool {
        let t = &self.trials[i];
        let r = self.request.value();
        if !self.within_bound(i) {
            false
        } else if self.request.is_quality() {
            self.request.figure(t) <= r
        } else {
            t.bpvf <= (1.0 + self.tol()) * r
        }
    }

    /// Is trial `a` a better final answer than trial `b`? Feasible beats infeasible; among
    /// feasible trials the cheaper wins for a quality request and the lower STED for a size
    /// request (a trial below the size band with a lower STED than one inside it dominates
    /// it); among infeasible ones the closer figure.
    pub(super) fn better(&self, a: usize, b: usize) -> bool {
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

    /// Whether trial `i` keeps every vertex within [`super::SearchOptions::max_error_bound`].
    pub(super) fn within_bound(&self, i: usize) -> bool {
        self.opts
            .max_error_bound
            .is_none_or(|b| self.trials[i].distortion.max_error <= b)
    }

    /// How trial `best`, as the answer, relates to the request.
    pub(super) fn outcome(&self, best: usize) -> Outcome {
        let t = &self.trials[best];
        let r = self.request.value();
        let reachable = if self.request.is_quality() {
            self.request.figure(t) <= r
        } else {
            t.bpvf <= (1.0 + self.tol()) * r
        };
        if reachable && !self.within_bound(best) {
            Outcome::BoundMissed
        } else if self.in_band(best) {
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

    /// The distortion a request weighs candidates by: KG for a KG request, else STED.
    pub(super) fn quality(&self, t: &Trial) -> f64 {
        match self.request {
            Request::MaxKg(_) => t.distortion.kg,
            _ => t.distortion.sted,
        }
    }

    /// Is trial `a` worse than trial `b` on both rate and [`Self::quality`]?
    pub(super) fn dominated(&self, a: usize, b: usize) -> bool {
        let (ta, tb) = (&self.trials[a], &self.trials[b]);
        ta.bpvf >= tb.bpvf && self.quality(ta) >= self.quality(tb)
    }
}
