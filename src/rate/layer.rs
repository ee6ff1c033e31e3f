//! The trajectory layer's neighbourhood: the stage that refines an incumbent with a
//! trajectory residual layer by solving that layer's step under nearby settings.

use super::options::scaled_bases;
use super::search::{Knob, Searcher};
use super::trial::{Config, Trial};
use super::RateError;

impl<F: FnMut(&Trial)> Searcher<'_, F> {
    /// The trajectory layer's neighbourhood, for an incumbent `best` with a layer, up to
    /// `rounds` rounds ([`Self::layer_round`]) while a round moves the incumbent's refresh
    /// interval, component count or l. A finer base under a coarser layer is cheaper where
    /// the layer's components set the quality, not its step; where the layer's step sets it,
    /// the solve finds it directly. The refresh stage ran before any layer, and the trajectory
    /// stage's component counts are a coarse grid, so both are looked at again here. Runs
    /// after the trajectory stage (and after its escalation, which is that stage again) and
    /// after the last, for an incumbent that meets a quality request (or any, for a size).
    /// Its trials, at most [`super::SearchOptions::layer_trials_per_candidate`] per
    /// candidate, do not count against the stages' share of `max_trials`. Returns the best.
    pub(super) fn layer_stage(&mut self, best: usize, rounds: usize) -> Result<usize, RateError> {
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
    /// step solved to the size at that trial's base step, so that a layer can enter the
    /// incumbent and [`Self::layer_stage`] refine it. The stage's listed layer steps are set
    /// for quality, and the layer alone can cost more than a small size. Its trials, at most
    /// [`super::SearchOptions::layer_trials_per_candidate`] per candidate, count as the layer
    /// stage's. Returns the best.
    pub(super) fn layers_to_size(
        &mut self,
        best: usize,
        solved: &[usize],
    ) -> Result<usize, RateError> {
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
    /// ([`super::SearchOptions::layer_trials_per_candidate`] does not take from
    /// `max_trials`).
    fn beyond_limit(
        &mut self,
        extra: usize,
        f: impl FnOnce(&mut Self) -> Result<usize, RateError>,
    ) -> Result<usize, RateError> {
        let (saved, before) = (self.limit, self.trials.len());
        self.limit = before + extra;
        let out = f(self);
        let used = self.trials.len() - before;
        self.stage_trials += used;
        self.limit = saved + used;
        out
    }

    /// One round of [`Self::layer_stage`]: every neighbour of the incumbent
    /// ([`Self::layer_neighbours`]) gets a first trial, and those not dominated by the
    /// incumbent their layer's step solved.
    fn layer_round(&mut self, best: usize) -> Result<usize, RateError> {
        let c = self.trials[best].config;
        // a refinement of cost: a quality no trial reached is the other stages' (and the
        // escalation's) to reach
        let unmet = self.request.is_quality() && !self.feasible(best);
        let per = self.opts.layer_trials_per_candidate;
        if c.trajectory == 0 || unmet || per == 0 {
            return Ok(best);
        }
        let jobs = self.layer_neighbours(best);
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

    /// The (configuration, base step) neighbours of trial `best` a layer round tries, distinct
    /// and other than `best`'s own: its configuration at each
    /// [`super::SearchOptions::layer_step_factors`] of its base step, at the other refresh
    /// intervals ([`super::SearchOptions::refresh`] and the caller's), at
    /// [`super::SearchOptions::layer_component_factors`] of its component count, at both
    /// together ([`super::SearchOptions::layer_diagonal_factors`]), at
    /// [`super::SearchOptions::layer_bases_factors`] of its l and at
    /// [`super::SearchOptions::layer_bases`].
    fn layer_neighbours(&self, best: usize) -> Vec<(Config, f64)> {
        let inc = &self.trials[best];
        let c = inc.config;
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
            let cand = Config {
                trajectory: components(f),
                ..c
            };
            jobs.push((cand, inc.step));
        }
        for &(fs, fc) in &self.opts.layer_diagonal_factors {
            let cand = Config {
                trajectory: components(fc),
                ..c
            };
            jobs.push((cand, inc.step * fs));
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
        jobs
    }
}
