//! Rate control (src/rate/) on the generated samples: each request lands inside its
//! tolerance band, the chosen stream decodes to exactly the figures the search measured, and a
//! request below what SAC reaches is reported as such, quickly. On the classic sequences
//! (`--ignored`, needs SAC_DATA, takes minutes) one request per kind on the two cheapest clips.

use std::path::PathBuf;

use gltf_sac::encode::EncoderOptions;
use gltf_sac::input::{self, Sequence};
use gltf_sac::metrics;
use gltf_sac::rate::{
    search, Outcome, RateControlled, Request, SearchMethod, SearchOptions, Trial,
};
use sac_decoder::stream::Decoder;

fn sample(obj: &str, cache: &str) -> Sequence {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("samples");
    input::load(Some(&root.join(obj)), root.join(cache).to_str().unwrap()).unwrap()
}

/// The exhaustive search's options for `req`, without a worst-error bound: what most tests
/// here examine (its stages and moves).
fn exhaustive(req: &Request) -> SearchOptions {
    SearchOptions {
        method: SearchMethod::Exhaustive,
        max_error_bound: None,
        ..SearchOptions::for_request(req)
    }
}

fn run(seq: &Sequence, req: Request) -> RateControlled {
    search(
        seq,
        req,
        &EncoderOptions::default(),
        &exhaustive(&req),
        |_| {},
    )
    .unwrap()
}

/// The figure of `req` measured on the decoder's output of the chosen stream.
fn decoded_figure(seq: &Sequence, rc: &RateControlled, req: Request) -> f64 {
    let frames = Decoder::from_parts(&rc.encoded.bytes, &seq.frames[0], &seq.triangles)
        .unwrap()
        .decode_all()
        .unwrap();
    let d = metrics::distortion(&seq.frames, &frames, &seq.triangles);
    // the search scored the encoder's restored frames: they must be the decoder's
    assert_eq!(
        d,
        rc.trial().distortion,
        "decoded figures differ from the trial's"
    );
    let bpvf = rc.encoded.bytes.len() as f64 * 8.0
        / (seq.frames[0].len() as f64 * (seq.frames.len() - 1) as f64);
    match req {
        Request::MaxSted(_) => d.sted,
        Request::MaxKg(_) => d.kg,
        Request::Bpvf(_) => bpvf,
    }
}

fn assert_met(seq: &Sequence, req: Request) {
    let rc = run(seq, req);
    let got = decoded_figure(seq, &rc, req);
    let want = req.value();
    assert_eq!(
        rc.outcome,
        Outcome::Met,
        "{}: {req:?} gave {got} after {} trials",
        seq.name,
        rc.trials.len()
    );
    if req.is_quality() {
        assert!(
            got <= want && got >= 0.9 * want,
            "{}: {req:?} achieved {got}",
            seq.name
        );
    } else {
        assert!(
            (got / want - 1.0).abs() <= 0.1,
            "{}: {req:?} achieved {got}",
            seq.name
        );
    }
    // the options reported are the ones that produced the stream
    let again = gltf_sac::encode::encode(seq, &rc.options, |_, _| {}).unwrap();
    assert_eq!(again.bytes, rc.encoded.bytes, "{}: {req:?}", seq.name);
}

#[test]
fn quality_requests_land_in_their_band() {
    let twist = sample("twist.obj", "twist.pc2");
    assert_met(&twist, Request::MaxSted(0.005));
    assert_met(&twist, Request::MaxKg(0.5));
    let wave = sample("wave.obj", "wave.mdd");
    assert_met(&wave, Request::MaxSted(0.01));
}

#[test]
fn size_requests_land_within_ten_percent() {
    let twist = sample("twist.obj", "twist.pc2");
    assert_met(&twist, Request::Bpvf(2.0));
    let wave = sample("wave.obj", "wave.mdd");
    assert_met(&wave, Request::Bpvf(4.0));
}

#[test]
fn an_unreachable_quality_is_reported_with_the_best_figure() {
    let twist = sample("twist.obj", "twist.pc2");
    let req = Request::MaxSted(1e-5);
    let rc = run(&twist, req);
    assert_eq!(rc.outcome, Outcome::Unreachable);
    let got = decoded_figure(&twist, &rc, req);
    assert!(got > 1e-5);
    // the best reported is the best of every trial (within the 2 % the search allows to save rate)
    let best = rc
        .trials
        .iter()
        .map(|t| t.distortion.sted)
        .fold(f64::INFINITY, f64::min);
    assert!(got <= 1.02 * best, "chose STED {got}, best trial {best}");
    // found out quickly, not by trying everything (each escalation layer gets its trial)
    let bound = 19 + SearchOptions::default().trajectory_escalation.len();
    assert!(rc.trials.len() <= bound, "{} trials", rc.trials.len());
}

#[test]
fn only_an_out_of_reach_quality_escalates_to_the_larger_trajectory_layer() {
    let twist = sample("twist.obj", "twist.pc2");
    let esc = SearchOptions::default().trajectory_escalation[0];
    let tried = |rc: &RateControlled| {
        rc.trials
            .iter()
            .any(|t| (t.config.trajectory, t.config.trajectory_step) == esc)
    };
    // nothing reaches STED 1e-5: after the trajectory stage the search tries the escalation
    assert!(tried(&run(&twist, Request::MaxSted(1e-5))));
    // STED 0.04 is reached at the first trials: no escalation
    assert!(!tried(&run(&twist, Request::MaxSted(0.04))));
}

#[test]
fn bad_requests_are_errors() {
    let twist = sample("twist.obj", "twist.pc2");
    for req in [
        Request::MaxSted(0.0),
        Request::MaxKg(-1.0),
        Request::Bpvf(f64::NAN),
    ] {
        let e = search(
            &twist,
            req,
            &EncoderOptions::default(),
            &SearchOptions::default(),
            |_| {},
        )
        .err()
        .expect("an error")
        .to_string();
        assert!(e.contains("positive"), "{e}");
    }
}

/// Minutes on the shared machine (each search is 100–160 trial encodes of a full sequence), so
/// not part of the default run: `cargo test --release --test rate -- --ignored`. The whole
/// corpus table is `cargo run --release -p sac-bench --bin rate_bench` (BENCHMARKS.md).
#[test]
#[ignore = "needs SAC_DATA"]
fn classic_sequences_meet_a_request_of_each_kind() {
    // horse-collapse (53 frames) is the cheapest classic sequence to encode; each search still
    // takes minutes in the test profile (CI), so the other sequences are rate_bench's
    for (name, req) in [
        ("horse-collapse", Request::Bpvf(0.5)),
        ("horse-collapse", Request::MaxKg(4.0)),
    ] {
        let d = sac_testdata::require(format!("sequences/{name}"));
        let pc2 = d.join(format!("{name}.pc2"));
        let seq = input::load(
            Some(&d.join(format!("{name}.ref.obj"))),
            pc2.to_str().unwrap(),
        )
        .unwrap();
        let rc = run(&seq, req);
        let got = decoded_figure(&seq, &rc, req);
        println!(
            "{name}: {req:?}: {got:.4} in {} trials, {:.1} s",
            rc.trials.len(),
            rc.seconds
        );
        assert_eq!(rc.outcome, Outcome::Met, "{name}: {req:?} gave {got}");
    }
}

#[test]
fn the_choice_does_not_depend_on_the_thread_count() {
    let twist = sample("twist.obj", "twist.pc2");
    let req = Request::MaxKg(0.5);
    let go = |threads| {
        let o = SearchOptions {
            threads,
            ..exhaustive(&req)
        };
        search(&twist, req, &EncoderOptions::default(), &o, |_| {}).unwrap()
    };
    let (a, b) = (go(1), go(3));
    assert_eq!(a.encoded.bytes, b.encoded.bytes);
    assert_eq!(a.trials.len(), b.trials.len());
    for (x, y) in a.trials.iter().zip(&b.trials) {
        assert_eq!((x.config, x.step, x.bpvf), (y.config, y.step, y.bpvf));
    }
}

/// Trajectory component counts a search for `req` tries without the layer stage: its
/// candidates', none, and the encoder default.
fn listed_component_counts(req: &Request) -> Vec<usize> {
    exhaustive(req)
        .trajectory
        .iter()
        .map(|t| t.0)
        .chain([0, EncoderOptions::default().trajectory_components])
        .collect()
}

/// The layer stage tries the incumbent's neighbours under its trajectory layer (other base
/// steps, refresh intervals, component counts), the layer's step solved back to the request;
/// it only adds candidates to the descent, so it can only make the chosen stream cheaper, and
/// it runs only when the incumbent has a layer.
#[test]
fn the_layer_stage_refines_a_layered_incumbent() {
    let twist = sample("twist.obj", "twist.pc2");
    let go = |req: Request, per_candidate: usize| {
        let o = SearchOptions {
            layer_trials_per_candidate: per_candidate,
            ..exhaustive(&req)
        };
        search(&twist, req, &EncoderOptions::default(), &o, |_| {}).unwrap()
    };
    // the layer steps the search tries without the stage
    let listed = |req: &Request| -> Vec<f64> {
        let o = exhaustive(req);
        o.trajectory
            .iter()
            .chain(&o.trajectory_escalation)
            .map(|t| t.1)
            .chain([EncoderOptions::default().trajectory_step])
            .collect()
    };
    let solved = |rc: &RateControlled, listed: &[f64]| {
        rc.trials
            .iter()
            .any(|t| t.config.trajectory > 0 && !listed.contains(&t.config.trajectory_step))
    };
    // KG 0.2 %: twist's choice has an 8-component layer
    let req = Request::MaxKg(0.2);
    let (with, without) = (go(req, 7), go(req, 0));
    assert!(
        without.trial().config.trajectory > 0,
        "{}",
        without.trial().settings()
    );
    assert!(
        !solved(&without, &listed(&req)),
        "no stage, no solved layer steps"
    );
    assert!(
        solved(&with, &listed(&req)),
        "a layered incumbent gets its layer step solved"
    );
    // and its neighbours in component count and refresh interval under the layer
    let counts = |rc: &RateControlled| -> Vec<usize> {
        let mut v: Vec<usize> = rc.trials.iter().map(|t| t.config.trajectory).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let listed_counts = listed_component_counts(&req);
    assert!(
        counts(&without).iter().all(|k| listed_counts.contains(k)),
        "{:?}",
        counts(&without)
    );
    assert!(
        counts(&with).iter().any(|k| !listed_counts.contains(k)),
        "component counts beside the listed ones: {:?}",
        counts(&with)
    );
    let refreshes = |rc: &RateControlled| -> Vec<u32> {
        let layered = rc.trials.iter().filter(|t| t.config.trajectory > 0);
        let mut v: Vec<u32> = layered.map(|t| t.config.refresh).collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    assert_eq!(refreshes(&without).len(), 1, "{:?}", refreshes(&without));
    assert!(refreshes(&with).len() > 1, "{:?}", refreshes(&with));
    assert_eq!(
        (with.outcome, without.outcome),
        (Outcome::Met, Outcome::Met)
    );
    assert!(
        with.trial().bpvf <= without.trial().bpvf,
        "{} > {}",
        with.trial().bpvf,
        without.trial().bpvf
    );
    // STED 0.02: no layer in the choice, so no stage and the very same trials
    let req = Request::MaxSted(0.02);
    let (with, without) = (go(req, 7), go(req, 0));
    assert_eq!(without.trial().config.trajectory, 0);
    assert_eq!(with.trials.len(), without.trials.len());
    assert_eq!(with.encoded.bytes, without.encoded.bytes);
}

/// The layer stage's diagonal neighbours move the base step and the component count at once
/// (a coarser base under more components), which one knob at a time cannot reach from an
/// incumbent where either move alone costs more.
#[test]
fn the_layer_stage_tries_base_step_and_component_count_together() {
    let twist = sample("twist.obj", "twist.pc2");
    let req = Request::MaxKg(0.2);
    let go = |diagonal: Vec<(f64, f64)>| {
        let o = SearchOptions {
            layer_step_factors: vec![],
            layer_component_factors: vec![],
            layer_diagonal_factors: diagonal,
            ..exhaustive(&req)
        };
        search(&twist, req, &EncoderOptions::default(), &o, |_| {}).unwrap()
    };
    let listed = listed_component_counts(&req);
    // (component count, base step) of trials whose count no candidate list has
    let unlisted = |rc: &RateControlled| -> Vec<(usize, f64)> {
        let t = rc.trials.iter();
        let t = t.filter(|t| !listed.contains(&t.config.trajectory));
        t.map(|t| (t.config.trajectory, t.step)).collect()
    };
    let without = go(vec![]);
    assert!(unlisted(&without).is_empty(), "{:?}", unlisted(&without));
    let with = go(vec![(2.0, 1.5)]);
    let new = unlisted(&with);
    assert!(!new.is_empty(), "no diagonal neighbour was tried");
    // each sits at twice the base step of a layered trial with 1.5 × fewer components
    for &(k, step) in &new {
        let origin = with.trials.iter().any(|t| {
            t.config.trajectory > 0
                && ((t.config.trajectory as f64 * 1.5).round() as usize) == k
                && t.step * 2.0 == step
        });
        assert!(
            origin,
            "{k} components at base step {step:e}: not a diagonal move"
        );
    }
    assert_eq!(with.outcome, Outcome::Met);
}

/// The layer stage also tries the l of [`SearchOptions::layer_bases`] (l = 1: the layer
/// carries all but each frame's rigid motion and mean rotation and stretch), which no factor
/// of a larger l gives; each such neighbour is a layered trial's configuration at that l.
#[test]
fn the_layer_stage_tries_the_listed_l() {
    let twist = sample("twist.obj", "twist.pc2");
    let req = Request::MaxKg(0.2);
    let go = |bases: Vec<usize>| {
        let o = SearchOptions {
            layer_bases: bases,
            ..exhaustive(&req)
        };
        search(&twist, req, &EncoderOptions::default(), &o, |_| {}).unwrap()
    };
    let at_one = |rc: &RateControlled| -> Vec<usize> {
        let t = rc.trials.iter().enumerate();
        let t = t.filter(|(_, t)| t.config.trajectory > 0 && t.config.bases == 1);
        t.map(|(i, _)| i).collect()
    };
    let without = go(vec![]);
    assert!(at_one(&without).is_empty(), "l = 1 without the list");
    let with = go(vec![1]);
    let first = *at_one(&with).first().expect("no layered trial at l = 1");
    let c = with.trials[first].config;
    let origin = with.trials[..first].iter().any(|t| {
        t.config.bases > 1 && t.config.trajectory > 0 && {
            let mut o = t.config;
            o.bases = 1;
            o == c
        }
    });
    assert!(
        origin,
        "{}: not a move of l alone",
        with.trials[first].settings()
    );
    assert_eq!(with.outcome, Outcome::Met);
}

/// For a size, a solve on the layer's step goes on from a trial inside the ±10 % band until
/// one lands within 2 % of the size (a trial anywhere in the band is compared at its own
/// rate): some solve has a trial in the band followed by another.
#[test]
fn a_size_request_solves_the_layer_step_close_to_the_size() {
    let twist = sample("twist.obj", "twist.pc2");
    let req = Request::Bpvf(2.0);
    // twist's size choices have no layer; start from one, so that the layer stage runs
    let base = EncoderOptions {
        trajectory_components: 8,
        ..EncoderOptions::default()
    };
    let o = SearchOptions {
        trajectory: vec![],
        ..exhaustive(&req)
    };
    let rc = search(&twist, req, &base, &o, |_| {}).unwrap();
    assert_eq!(rc.outcome, Outcome::Met);
    let in_band = |t: &Trial| (t.bpvf / 2.0 - 1.0).abs() <= 0.1;
    let off = |t: &Trial| (t.bpvf / 2.0 - 1.0).abs() > 0.02;
    // a solve's trials after its first follow each other; its knob is all that moves
    let fixed = |t: &Trial| {
        let mut c = t.config;
        c.trajectory_step = 0.0;
        (c, t.step)
    };
    let went_on = rc.trials.windows(2).any(|w| {
        let (a, b) = (&w[0], &w[1]);
        a.config.trajectory > 0
            && in_band(a)
            && off(a)
            && fixed(a) == fixed(b)
            && a.config.trajectory_step != b.config.trajectory_step
    });
    assert!(went_on, "no layer-step solve went on inside the band");
}

/// For a size that every listed trajectory layer overshoots even at the coarsest base step,
/// the trajectory stage solves each one's layer step to the size (`layers_to_size`), so a
/// layer can still enter the search: horse-collapse at 0.5 bpvf.
#[test]
fn a_size_the_listed_layers_overshoot_gets_their_steps_solved_to_it() {
    let twist = sample("twist.obj", "twist.pc2");
    let req = Request::Bpvf(4.0);
    let listed = (8, 1e-5);
    let go = |per: usize| {
        let o = SearchOptions {
            trajectory: vec![listed],
            layer_trials_per_candidate: per,
            ..exhaustive(&req)
        };
        search(&twist, req, &EncoderOptions::default(), &o, |_| {}).unwrap()
    };
    let layered = |rc: &RateControlled| -> Vec<Trial> {
        let t = rc.trials.iter().filter(|t| t.config.trajectory == listed.0);
        t.cloned().collect()
    };
    // the premise: at the listed step the layer alone is over the size
    let without = go(0);
    let listed_trials = layered(&without);
    assert!(!listed_trials.is_empty(), "the listed layer was not tried");
    for t in &listed_trials {
        assert_eq!(t.config.trajectory_step, listed.1, "{}", t.settings());
        assert!(t.bpvf > 4.4, "{}: fits the size", t.settings());
    }
    let with = go(7);
    let solved: Vec<Trial> = layered(&with)
        .into_iter()
        .filter(|t| t.config.trajectory_step > listed.1)
        .collect();
    assert!(!solved.is_empty(), "no layer step was solved");
    assert!(
        solved.iter().any(|t| t.bpvf <= 4.4),
        "no solved layer fits the size: {:?}",
        with.trials
            .iter()
            .map(|t| format!("{} {:.3}", t.settings(), t.bpvf))
            .collect::<Vec<_>>()
    );
}
