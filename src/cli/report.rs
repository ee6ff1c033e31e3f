//! What the converter prints about rate control and progress: one line per trial or choice,
//! and a progress bar on a terminal.

use std::io::IsTerminal;

use gltf_sac::encode::EncoderOptions;
use gltf_sac::{input, rate};

pub(crate) fn progress_bar(len: u64, msg: String) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() || len <= 20 {
        return None;
    }
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames, {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b.set_message(msg);
    Some(b)
}

/// Describe one trial's settings and figures on one line.
pub(crate) fn trial_line(t: &rate::Trial, vertex_frames: usize) -> String {
    let c = &t.config;
    format!(
        "l = {}{}, steps rotation {:.3e} / stretch {:.3e}, frequency slope {}, side coarseness {}, refresh {}, residual {}, trajectory layer {}: {:.3} bpvf, KG {:.3} %, STED {:.4}, max error {:.4}, {:.1} % of vertex-frames corrected, {:.2} s",
        t.bases_used,
        if t.bases_used != c.bases { format!(" (of {})", c.bases) } else { String::new() },
        t.step * c.ratio,
        t.step,
        c.slope as f64 / 4.0,
        c.side,
        if c.refresh == 0 { "off".to_string() } else { format!("every {}", c.refresh) },
        c.max_error.map_or("off".to_string(), |e| format!("{:.2} %", e * 100.0)),
        if c.trajectory == 0 { "off".to_string() } else { format!("{} components at {}", c.trajectory, gltf_sac::rate::layer_step_text(c.trajectory_step)) },
        t.bpvf,
        t.distortion.kg,
        t.distortion.sted,
        t.distortion.max_error,
        100.0 * t.corrected as f64 / vertex_frames.max(1) as f64,
        t.seconds
    )
}

/// Whether an outcome counts as meeting the request (a quality met more cheaply than its band
/// allows does).
pub(crate) fn request_met(o: rate::Outcome) -> bool {
    use rate::Outcome;
    matches!(o, Outcome::Met | Outcome::BetterThanRequested)
}

/// Run the rate-control search on a point cache or OBJ sequence and print what it chose; the
/// bool is false when the request is not met and this is not a best-effort preset (the caller
/// exits with status 1).
pub(crate) fn rate_controlled(
    seq: &input::Sequence,
    request: rate::Request,
    search_options: &rate::SearchOptions,
    best_effort: bool,
    base: &EncoderOptions,
    verbose: bool,
) -> Result<(rate::RateControlled, bool), String> {
    use rate::search;
    let mut k = 0;
    let vf = seq.frames[0].len() * (seq.frames.len() - 1);
    let rc = search(seq, request, base, search_options, |t| {
        k += 1;
        if verbose {
            eprintln!("  trial {k}: {}", trial_line(t, vf));
        }
    })?;
    let ok = report_rate(
        None,
        &seq.name,
        &rc.summary(request, vf),
        best_effort,
        verbose,
    );
    Ok((rc, ok))
}

/// Print what a rate-control search chose, one line: request, achieved figure, settings,
/// trials; then a line saying why when the request is not met (or met only more cheaply
/// than its band allows). `stream` names a converted glTF stream (clip and node); `on` is
/// what the messages call the sequence. Returns false when the request is not met and this
/// is not a best-effort preset.
pub(crate) fn report_rate(
    stream: Option<&str>,
    on: &str,
    r: &rate::Summary,
    best_effort: bool,
    verbose: bool,
) -> bool {
    use rate::Outcome;
    let t = r.trial();
    let request = r.request;
    let got = r.achieved();
    let want = request.value();
    let vf = r.vertex_frames.max(1) as f64;
    eprintln!(
        "rate control{}: {} {} requested, {:.4} achieved ({:+.1} %) with {}; {} trials in {:.1} s (bases {:.1} s)",
        stream.map_or(String::new(), |s| format!(", {s}")),
        request.name(),
        want,
        got,
        (got / want - 1.0) * 100.0,
        trial_line(t, r.vertex_frames),
        r.trials.len(),
        r.seconds,
        r.basis_seconds
    );
    let share = t.corrected as f64 / vf;
    if share > 0.2 {
        eprintln!(
            "  note: the residual layer corrects {:.0} % of the vertex-frames: most of this rate is explicit vertex corrections, not the spectral code",
            share * 100.0
        );
    }
    // what is not coefficients (frequency tables, headers, per-frame rigid rotations and
    // centroids of each component) barely shrinks with the steps: on small meshes, and at
    // coarse steps, it sets the rate
    let side = r.side_bits as f64 / vf;
    let coefficients = r.coefficient_bits as f64 / vf;
    let fixed = (t.bpvf - coefficients).max(0.0);
    let fixed_share = if t.bpvf > 0.0 { fixed / t.bpvf } else { 0.0 };
    if verbose && r.outcome == Outcome::Met && fixed_share > 0.5 {
        eprintln!(
            "  note: {:.0} % of the rate ({fixed:.3} bpvf) is tables, headers and per-frame side information ({side:.3} bpvf rigid rotations and centroids), which the steps barely change",
            100.0 * fixed_share
        );
    }
    match r.outcome {
        Outcome::Met => true,
        Outcome::BetterThanRequested => {
            let why = if got <= 1e-3 * want {
                " (coded nearly exactly: the stream moves each connected part rigidly, which the per-frame side information carries)".to_string()
            } else if fixed_share > 0.5 {
                format!(" ({:.0} % of the rate is tables, headers and per-frame side information, which coarser steps do not shrink)", 100.0 * fixed_share)
            } else {
                String::new()
            };
            eprintln!(
                "  note: no setting searched lands in [0.9, 1] x {want}{why}; the cheapest one that meets the request gives {} {got:.4}",
                request.name()
            );
            true
        }
        Outcome::Unreachable => {
            eprintln!(
                "gltf-sac: {} {want} is below what SAC reaches on {on}: its best is {got:.4} (a floor of the representation, not of the rate); the file holds that best setting",
                request.name(),
            );
            best_effort
        }
        Outcome::RateTooLow => {
            eprintln!(
                "gltf-sac: {want} bpvf is below what SAC reaches on {on}: its cheapest setting costs {got:.3} bpvf, {side:.3} of it side information that does not shrink with the steps (per-component rigid rotations and centroids, residual corrections), {:.3} frequency tables and headers, {coefficients:.3} coefficients; the file holds that setting",
                (fixed - side).max(0.0),
            );
            best_effort
        }
        Outcome::QualitySaturated => {
            eprintln!(
                "gltf-sac: more than {got:.3} bpvf buys no better STED on {on} (finer steps and more bases stop paying: a floor of the representation); the file holds that setting, below the requested {want} bpvf",
            );
            best_effort
        }
        Outcome::BoundMissed => {
            eprintln!(
                "gltf-sac: no setting searched keeps every vertex of {on} within the max-error bound ({}) at {} {want}: the nearest moves a vertex {:.4} of the diagonal off; the file holds that setting (--max-error sets the bound, 0: none)",
                r.bound.map_or("none".to_string(), |b| format!("{b}")),
                request.name(),
                t.distortion.max_error,
            );
            best_effort
        }
    }
}
