//! The limits and candidate settings of a search.

use super::Request;
use crate::encode::TrajectoryFit;

/// Finest trajectory-layer step (fraction of the diagonal) the layer-step solve goes to: fine
/// enough for large sizes on clips the layer nearly reproduces.
pub(super) const MIN_LAYER_STEP: f64 = 1e-5;
/// Coarsest trajectory-layer step the layer-step solve goes to.
pub(super) const MAX_LAYER_STEP: f64 = 3.2e-2;
/// Coarsest residual threshold (fraction of the diagonal) the residual solve goes to; it also
/// stands for "off" on the solve's axis.
pub(super) const MAX_RESIDUAL: f64 = 0.05;

/// Which search [`super::search`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SearchMethod {
    /// Solves in two families of settings, each trial as cheap as the family allows
    /// (`fast`'s module doc): a few encodes' time.
    #[default]
    Fast,
    /// The coordinate descent over every setting (the module doc of [`super`]): tens to
    /// hundreds of encodes.
    Exhaustive,
}

/// Limits and candidate settings of the search. [`SearchOptions::default`] is what the CLI
/// uses; each default's reason is on its field.
#[derive(Debug, Clone)]
pub struct SearchOptions {
    /// Which search runs ([`SearchMethod::Fast`]).
    pub method: SearchMethod,
    /// Worst-error bound, fraction of the bounding-box diagonal (verify's max error): a trial
    /// above it does not meet the request (None: no bound). 0.03 unless a preset
    /// ([`super::Preset::max_error_bound`]) or the caller says otherwise.
    pub max_error_bound: Option<f64>,
    /// Relative tolerance (0.1: ±10 % for a size, [0.9, 1] × the request for a quality):
    /// 10 % is within the spread of the figures between neighbouring settings.
    pub tolerance: f64,
    /// Finest stretch step searched (1.25e-4): below it the coefficients cost far more than
    /// the residual layers do for the same figure.
    pub min_step: f64,
    /// Coarsest stretch step searched (0.128): beyond it a frame is mostly its side
    /// information and the distortion no longer falls with the rate.
    pub max_step: f64,
    /// First step tried (2e-3): the middle of the range the corpus's requests land in.
    pub start_step: f64,
    /// Trials per configuration at most (5): the secant solve lands in the band in 2–4.
    pub trials_per_config: usize,
    /// Trials in all at most (44), besides the layer stage's (see
    /// [`Self::layer_trials_per_candidate`]): enough that the trajectory stage's candidates
    /// leave room for the later stages.
    pub max_trials: usize,
    /// Candidate l beside the caller's, as multiples of it (0.5, 2; cut to the vertex count):
    /// one step each way of the coarse l axis.
    pub bases_factors: Vec<f64>,
    /// Candidate refresh intervals beside the caller's (0: never, 30): drift against
    /// random access.
    pub refresh: Vec<u32>,
    /// Candidate residual thresholds beside the caller's (None: off; 0.015): off saves the
    /// layer's bits where no vertex needs it, 0.015 bounds the worst vertices.
    pub max_error: Vec<Option<f64>>,
    /// Candidate rotation/stretch step ratios beside 1 (2, 0.5): which group's error weighs
    /// more depends on the clip.
    pub ratios: Vec<f64>,
    /// Candidate trajectory residual layers beside the caller's: (components, step as a
    /// fraction of the diagonal). Fine steps pay at low STED, more components where the
    /// spectral code leaves much.
    pub trajectory: Vec<(usize, f64)>,
    /// Trajectory layers tried after those when a quality request is still out of reach
    /// (every trial so far above it): many fine components, costly, but they lower the floor
    /// the spectral code leaves.
    pub trajectory_escalation: Vec<(usize, f64)>,
    /// How every trial's trajectory layer chooses its components (overrides the caller's
    /// options): [`TrajectoryFit::EdgeLength`] for STED and size requests (size requests
    /// maximise STED), [`TrajectoryFit::Displacement`] for KG.
    pub trajectory_fit: TrajectoryFit,
    /// Factors of the base step tried under the incumbent's trajectory layer (0.7, 2), each
    /// with the layer's step solved back to the request, after the trajectory stage and after
    /// the last (skipped without a layer): a finer base under a coarser layer can be cheaper.
    pub layer_step_factors: Vec<f64>,
    /// Factors of the incumbent's trajectory component count that stage also tries, the
    /// layer's step solved likewise (besides its other refresh intervals); 0.875 and 1.125
    /// reach the counts between the coarse factors'.
    pub layer_component_factors: Vec<f64>,
    /// (base step factor, component count factor) pairs that stage also tries together, the
    /// layer's step solved likewise: one knob at a time misses a coarser base under more
    /// components.
    pub layer_diagonal_factors: Vec<(f64, f64)>,
    /// Factors of the incumbent's l that stage also tries, the layer's step solved likewise:
    /// under a layer fewer bases can pay.
    pub layer_bases_factors: Vec<f64>,
    /// Values of l that stage also tries whatever the incumbent's, the layer's step solved
    /// likewise. l = 1 leaves the spectral code only each frame's rigid side information and
    /// mean rotation and stretch (the constant basis), and the layer the rest, which a factor
    /// of a larger l does not reach.
    pub layer_bases: Vec<usize>,
    /// Trials that stage may run per candidate, beyond [`Self::max_trials`] (0: no such
    /// stage); 7 is a solve of [`Self::trials_per_config`] + 2, as the layer-step solve needs.
    pub layer_trials_per_candidate: usize,
    /// Rounds of that stage after the last stage at most (6): another while the previous moved
    /// the incumbent's refresh interval, component count or l, since a move in one makes the
    /// others' neighbours worth another look.
    pub layer_stage_rounds: usize,
    /// Candidate frequency slopes (quarters) beside the caller's (1: α = 0.25, the slope
    /// that lowers KG at equal rate on plain encodes).
    pub slopes: Vec<i8>,
    /// Candidate side-information coarsenesses beside the caller's (1, 2): coarser rigid
    /// side information pays with the edge-length layer fit (not for KG, where the parts'
    /// offsets are the error).
    pub side: Vec<u8>,
    /// Finest residual threshold a quality request may escalate to (0.002 of the diagonal):
    /// below it the layer codes nearly every vertex, a position codec, not SAC.
    pub min_residual: f64,
    /// Trial encodes run at once (the candidates of one stage are independent); at most 4,
    /// beyond which the stages rarely have more candidates.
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
    /// `frames` (of the sequence's vertices) as the expanded vertex set shows them.
    pub(super) fn frames(&self, frames: &[Vec<[f32; 3]>]) -> Vec<Vec<[f32; 3]>> {
        frames
            .iter()
            .map(|f| self.vertex_map.iter().map(|&v| f[v as usize]).collect())
            .collect()
    }
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            method: SearchMethod::Fast,
            max_error_bound: Some(0.03),
            tolerance: 0.1,
            min_step: 1.25e-4,
            max_step: 0.128,
            start_step: 2e-3,
            trials_per_config: 5,
            max_trials: 44,
            bases_factors: vec![0.5, 2.0],
            refresh: vec![0, 30],
            max_error: vec![None, Some(0.015)],
            ratios: vec![2.0, 0.5],
            trajectory: vec![(8, 1e-3), (16, 1e-3), (16, 6e-4), (32, 6e-4), (64, 1e-3)],
            trajectory_escalation: vec![(64, 3e-4), (128, 1e-3)],
            trajectory_fit: TrajectoryFit::EdgeLength,
            layer_step_factors: vec![0.7, 2.0],
            layer_component_factors: vec![0.75, 0.875, 1.125, 1.5],
            layer_diagonal_factors: vec![(2.0, 1.5), (0.7, 0.75)],
            layer_bases_factors: vec![0.5, 2.0],
            layer_bases: vec![1],
            layer_trials_per_candidate: 7,
            layer_stage_rounds: 6,
            slopes: vec![1],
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
            // for KG the layer's component count matters, not its step: a coarser step saves
            // bits at the same KG (it costs STED, so not for the other requests)
            o.trajectory = vec![(8, 2e-3), (16, 2e-3), (32, 2e-3)];
            o.trajectory_escalation = Vec::new();
            o.trajectory_fit = TrajectoryFit::Displacement;
            o.side = vec![1];
        }
        o
    }
}

/// `f` × l, at least 1 and at most n/2 (or l, if larger): l near n costs rate for nothing,
/// the bases beyond n/2 are the noise band. Used by the l stage and the layer stage alike.
pub(super) fn scaled_bases(l: usize, f: f64, n: usize) -> usize {
    ((l as f64 * f).round() as usize).clamp(1, (n / 2).max(l))
}
