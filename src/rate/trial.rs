//! One trial encode and its measurement, and running batches of them.

use std::time::Instant;

use super::search::Searcher;
use super::{Expansion, RateError};
use crate::encode::{encode_with_basis, prepare_basis, Encoded, EncoderOptions, PreparedBasis};
use crate::input::Sequence;
use crate::metrics::{distortion_with, Distortion, StedTopology};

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

impl Trial {
    /// Its settings on one line, as the benchmark tables print them:
    /// `l=… rot=… str=… slope=… side=… refresh=… residual=… trajectory=…` (l as used, the two
    /// steps, α, the side-information coarseness, the refresh interval, the residual threshold
    /// as a fraction of the diagonal, the trajectory layer as components@step).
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
        self.config.options(self.step, base)
    }
}

impl Config {
    /// The encoder options of this configuration at stretch step `step` on top of `base`.
    pub fn options(&self, step: f64, base: &EncoderOptions) -> EncoderOptions {
        EncoderOptions {
            bases: self.bases,
            rotation_step: (step * self.ratio) as f32,
            stretch_step: step as f32,
            refresh_interval: self.refresh,
            max_error: self.max_error,
            trajectory_components: self.trajectory,
            trajectory_step: self.trajectory_step,
            frequency_slope: self.slope,
            side_coarseness: self.side,
            ..base.clone()
        }
    }
}

/// Where trials are scored: the sequence's own topology, and with
/// [`super::SearchOptions::scoring`] the expansion and the sequence's frames expanded through it.
pub(super) struct Scoring<'a> {
    pub topo: &'a StedTopology,
    pub expansion: Option<(&'a Expansion, &'a [Vec<[f32; 3]>])>,
}

/// The trial of `c` at stretch step `step` measured on `enc`, the encode of `seq` with those
/// settings (the decoder's output, see the module doc); `since`: when the encode started.
/// The encode's restored and per-frame data are dropped (only the bytes and the accounting
/// are kept).
pub(super) fn score(
    seq: &Sequence,
    scoring: &Scoring,
    c: Config,
    step: f64,
    enc: &mut Encoded,
    since: Instant,
) -> Trial {
    let n = seq.frames[0].len() as f64;
    let f = (seq.frames.len() - 1) as f64;
    let distortion = match scoring.expansion {
        None => distortion_with(scoring.topo, &seq.frames, &enc.restored),
        Some((x, originals)) => distortion_with(scoring.topo, originals, &x.frames(&enc.restored)),
    };
    enc.restored = Vec::new();
    enc.frames = Vec::new();
    Trial {
        config: c,
        step,
        bases_used: enc.bases,
        bpvf: enc.bytes.len() as f64 * 8.0 / (n * f),
        distortion,
        corrected: enc.corrected_vertices,
        seconds: since.elapsed().as_secs_f64(),
    }
}

/// One trial: encode `seq` with `c` at stretch step `step` on top of `base`, and score the
/// encoder's restored frames.
fn run_trial(
    seq: &Sequence,
    base: &EncoderOptions,
    scoring: &Scoring,
    basis: &PreparedBasis,
    c: Config,
    step: f64,
) -> Result<(Trial, Encoded), RateError> {
    let t = Instant::now();
    let o = c.options(step, base);
    let mut enc = encode_with_basis(seq, &o, Some(basis), |_, _| {})?;
    let trial = score(seq, scoring, c, step, &mut enc, t);
    Ok((trial, enc))
}

/// Steps closer than 1 % count as the same trial.
fn same_step(a: f64, b: f64) -> bool {
    (a / b).ln().abs() < 0.01
}

impl<F: FnMut(&Trial)> Searcher<'_, F> {
    /// Run (or reuse) the trial of `c` at `step`; returns its index.
    pub(super) fn trial(&mut self, c: Config, step: f64) -> Result<usize, RateError> {
        Ok(self.trials_batch(&[(c, step)])?[0])
    }

    /// The index of the trial of `c` at (about) `step`, if it ran.
    fn existing(&self, c: Config, step: f64) -> Option<usize> {
        self.trials
            .iter()
            .position(|t| t.config == c && same_step(t.step, step))
    }

    /// Run (or reuse) several trials, up to [`super::SearchOptions::threads`] at once (each
    /// encode is single-threaded and independent; the results are recorded in `jobs` order,
    /// so the search is the same whatever the thread count). Returns their indices.
    pub(super) fn trials_batch(&mut self, jobs: &[(Config, f64)]) -> Result<Vec<usize>, RateError> {
        let jobs: Vec<(Config, f64)> = jobs
            .iter()
            .map(|&(c, st)| (c, st.clamp(self.opts.min_step, self.opts.max_step)))
            .collect();
        let mut todo: Vec<(Config, f64)> = Vec::new();
        for &(c, st) in &jobs {
            if self.existing(c, st).is_none()
                && !todo.iter().any(|&(d, u)| d == c && same_step(u, st))
            {
                todo.push((c, st));
            }
        }
        // bases first (the eigen-solves are the costliest single items), then the encodes
        let mut need: Vec<usize> = todo.iter().map(|j| j.0.bases).collect();
        need.sort_unstable();
        need.dedup();
        need.retain(|l| !self.bases.contains_key(l));
        self.prepare_bases(&need)?;
        self.run_trials(&todo)?;
        Ok(jobs
            .iter()
            .map(|&(c, st)| self.existing(c, st).expect("every job was run"))
            .collect())
    }

    /// Derive the bases for the l in `need`, [`super::SearchOptions::threads`] at once.
    fn prepare_bases(&mut self, need: &[usize]) -> Result<(), RateError> {
        for chunk in need.chunks(self.opts.threads.max(1)) {
            let seq = self.seq;
            let got: Vec<Result<PreparedBasis, RateError>> = std::thread::scope(|sc| {
                let hs: Vec<_> = chunk
                    .iter()
                    .map(|&l| sc.spawn(move || prepare_basis(seq, l).map_err(RateError::from)))
                    .collect();
                hs.into_iter()
                    .map(|h| h.join().unwrap_or(Err(RateError::ThreadPanicked("basis"))))
                    .collect()
            });
            for p in got {
                let p = p?;
                self.basis_seconds += p.seconds;
                self.bases.insert(p.requested, p);
            }
        }
        Ok(())
    }

    /// Run the trials `todo` (none of which ran before; their bases are prepared),
    /// [`super::SearchOptions::threads`] at once, recording them in order.
    fn run_trials(&mut self, todo: &[(Config, f64)]) -> Result<(), RateError> {
        for chunk in todo.chunks(self.opts.threads.max(1)) {
            let (seq, base, bases) = (self.seq, self.base, &self.bases);
            let scoring = &Scoring {
                topo: &self.topo,
                expansion: self.opts.scoring.as_ref().zip(self.expanded.as_deref()),
            };
            let got: Vec<Result<(Trial, Encoded), RateError>> = std::thread::scope(|sc| {
                let hs: Vec<_> = chunk
                    .iter()
                    .map(|&(c, st)| {
                        sc.spawn(move || run_trial(seq, base, scoring, &bases[&c.bases], c, st))
                    })
                    .collect();
                hs.into_iter()
                    .map(|h| h.join().unwrap_or(Err(RateError::ThreadPanicked("trial"))))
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
        Ok(())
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
}
