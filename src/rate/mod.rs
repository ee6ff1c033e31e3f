//! Rate control: the user asks for a quality (a STED or KG bound) or a size (bits per vertex
//! per frame) and the encoder picks l, the quantization steps of the two function groups
//! (rotation, stretch), the refresh interval, the residual layers and the frequency slope and
//! side-information coarseness by measurement on the sequence itself.
//!
//! Every trial is a real encode (`trial`); it is scored with the project's own metrics
//! ([`crate::metrics::distortion_with`]) on the encoder's restored frames, which are
//! bit-identical to what the decoder outputs: the closed loop runs the decoder's own
//! [`Reconstructor::step`](sac_decoder::reconstruct::Reconstructor::step) and adds the residual
//! corrections the same way the decoder does (its frames are the f64 state cast to f32, as
//! the decoder's `next_frame` does; `tests/codec.rs` checks the equality bit for bit). So no
//! trial needs a separate decode. A converted glTF primitive's stream is welded: with
//! [`SearchOptions::scoring`] its trials are scored on the glTF vertices and triangles the
//! decoder's output expands to, where `verify` measures. The basis is derived once per l
//! ([`crate::encode::prepare_basis`]) and shared by every trial at that l.
//!
//! The search ([`search`]):
//! 1. a one-dimensional solve on log(step) for one configuration (l, refresh interval,
//!    residual threshold, rotation/stretch step ratio; `solve`): bracketing, then secant
//!    steps on log(figure) against log(step) (the figures are close to power laws in the
//!    step); it stops at the first trial inside the tolerance band, or when the figure stops
//!    moving (a distortion floor: the representation's, not the quantizer's), or at the step
//!    range's ends;
//! 2. coordinate descent over the other settings, each solve warm-started at the incumbent's
//!    step: refresh interval, trajectory residual components (with the per-vertex residual
//!    layer off), residual threshold, l, step ratio, frequency slope of the steps,
//!    coarseness of the rigid side information; after the trajectory stage and again after
//!    the last stage the incumbent's trajectory layer gets its step solved under nearby
//!    settings (`layer`; [`SearchOptions::layer_step_factors`] and the fields after it). The
//!    candidates of one stage get their first trial at once, on [`SearchOptions::threads`]
//!    threads (recorded in a fixed order: the result does not depend on the thread count). A
//!    candidate is dropped after that first trial when it is worse on both rate and quality
//!    than the incumbent, or when the incumbent configuration's local slopes predict it
//!    cannot beat the incumbent at the requested figure;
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
//! a size request the lowest STED wins (`judge`). When nothing meets the request the result
//! says why ([`Outcome`]) and holds the closest trial.

mod error;
mod fast;
mod judge;
mod layer;
mod options;
mod request;
mod search;
mod solve;
mod trial;

pub use error::RateError;
pub use options::{Expansion, SearchMethod, SearchOptions};
pub use request::{Outcome, Preset, RateControlled, Request, Summary};
pub use trial::{layer_step_text, Config, Trial};

use crate::encode::EncoderOptions;
use crate::input::Sequence;

/// Find the settings that meet `request` on `seq`. `base` gives everything the search does not
/// vary (vertex conversion, basis mode, rigid-rotation removal) and its starting point (l,
/// refresh interval, residual threshold). `on_trial` sees every trial as it finishes.
pub fn search(
    seq: &Sequence,
    request: Request,
    base: &EncoderOptions,
    opts: &SearchOptions,
    mut on_trial: impl FnMut(&Trial),
) -> Result<RateControlled, RateError> {
    if opts.method == SearchMethod::Fast {
        return fast::search(seq, request, base, opts, on_trial);
    }
    let first = search::search_once(seq, request, base, opts, &mut on_trial)?;
    // The descent is local: once the trajectory layer is in the incumbent the later stages
    // keep it, and its own bits can put a request out of its band; and the layer stage can
    // land a layered trial in the band where the layer-less line of the descent would have
    // been cheaper. So search again without it and keep the better. (An unreachable quality
    // is a floor the layer lowers: searching without it cannot help.)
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
    let second = search::search_once(seq, request, &base0, &without, &mut on_trial)?;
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
        // the first is better than requested (or met): a second that also meets the request
        // wins only by being smaller
        request.figure(b) <= request.value() && b.bpvf < a.bpvf
    } else if second == Outcome::Met {
        // as `better` ranks trials: a first over the size loses, else the lower STED wins,
        // also against a first below the band
        first == Outcome::RateTooLow || b.distortion.sted < a.distortion.sted
    } else {
        first == Outcome::RateTooLow && second == Outcome::RateTooLow && b.bpvf < a.bpvf
    }
}

#[cfg(test)]
mod tests;
