//! The fast rate-control search (the default, `gltf_sac::rate::SearchMethod::Fast`) on the
//! generated samples: requests land in their band within the worst-error bound, the chosen
//! stream decodes to the searched figures and re-encodes from its reported options, a bound
//! nothing searched keeps is reported as missed, and the search costs a few encodes' trials.

use std::path::PathBuf;

use gltf_sac::encode::EncoderOptions;
use gltf_sac::input::{self, Sequence};
use gltf_sac::metrics;
use gltf_sac::rate::{search, Outcome, RateControlled, Request, SearchMethod, SearchOptions};
use sac_decoder::stream::Decoder;

fn sample(obj: &str, cache: &str) -> Sequence {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("samples");
    input::load(Some(&root.join(obj)), root.join(cache).to_str().unwrap()).unwrap()
}

fn fast(seq: &Sequence, req: Request, bound: Option<f64>) -> RateControlled {
    let opts = SearchOptions {
        max_error_bound: bound,
        ..SearchOptions::for_request(&req)
    };
    assert_eq!(
        opts.method,
        SearchMethod::Fast,
        "the fast search is the default"
    );
    search(seq, req, &EncoderOptions::default(), &opts, |_| {}).unwrap()
}

/// Decode the chosen stream and check its figures are the chosen trial's; the chosen options
/// must re-encode to the same bytes.
fn check_chosen(seq: &Sequence, rc: &RateControlled) -> metrics::Distortion {
    let frames = Decoder::from_parts(&rc.encoded.bytes, &seq.frames[0], &seq.triangles)
        .unwrap()
        .decode_all()
        .unwrap();
    let d = metrics::distortion(&seq.frames, &frames, &seq.triangles);
    assert_eq!(
        d,
        rc.trial().distortion,
        "decoded figures differ from the trial's"
    );
    let again = gltf_sac::encode::encode(seq, &rc.options, |_, _| {}).unwrap();
    assert_eq!(
        again.bytes, rc.encoded.bytes,
        "{}: options do not re-encode",
        seq.name
    );
    d
}

#[test]
fn quality_requests_land_within_band_and_bound() {
    for (seq, req, bound) in [
        (
            sample("twist.obj", "twist.pc2"),
            Request::MaxSted(0.005),
            0.03,
        ),
        (sample("twist.obj", "twist.pc2"), Request::MaxKg(0.5), 0.01),
        (sample("wave.obj", "wave.mdd"), Request::MaxSted(0.01), 0.02),
    ] {
        let rc = fast(&seq, req, Some(bound));
        let d = check_chosen(&seq, &rc);
        let got = match req {
            Request::MaxKg(_) => d.kg,
            _ => d.sted,
        };
        assert!(
            matches!(rc.outcome, Outcome::Met | Outcome::BetterThanRequested),
            "{}: {req:?}: {:?} at {got} after {} trials",
            seq.name,
            rc.outcome,
            rc.trials.len()
        );
        assert!(got <= req.value(), "{}: {req:?} gave {got}", seq.name);
        assert!(
            d.max_error <= bound,
            "{}: max error {} over {bound}",
            seq.name,
            d.max_error
        );
        // a few encodes' worth: one spectral pass and cheap layer trials, one solve of steps
        assert!(
            rc.trials.len() <= 40,
            "{}: {} trials",
            seq.name,
            rc.trials.len()
        );
    }
}

#[test]
fn a_size_request_lands_within_ten_percent() {
    let twist = sample("twist.obj", "twist.pc2");
    let rc = fast(&twist, Request::Bpvf(2.0), Some(0.03));
    check_chosen(&twist, &rc);
    assert_eq!(rc.outcome, Outcome::Met, "{:?}", rc.trial());
    assert!((rc.trial().bpvf / 2.0 - 1.0).abs() <= 0.1);
    assert!(rc.trial().distortion.max_error <= 0.03);
}

#[test]
fn a_bound_nothing_keeps_is_reported_as_missed() {
    let twist = sample("twist.obj", "twist.pc2");
    let rc = fast(&twist, Request::Bpvf(2.0), Some(1e-7));
    assert_eq!(rc.outcome, Outcome::BoundMissed);
    // the nearest: the lowest max error of the trials within the size's upper edge
    let best = rc
        .trials
        .iter()
        .filter(|t| t.bpvf <= 2.2)
        .map(|t| t.distortion.max_error)
        .fold(f64::INFINITY, f64::min);
    assert!(rc.trial().distortion.max_error <= best * 1.0001);
}

#[test]
fn the_same_input_gives_the_same_choice() {
    let wave = sample("wave.obj", "wave.mdd");
    let a = fast(&wave, Request::MaxSted(0.01), Some(0.03));
    let b = fast(&wave, Request::MaxSted(0.01), Some(0.03));
    assert_eq!(a.encoded.bytes, b.encoded.bytes);
    assert_eq!(a.trials.len(), b.trials.len());
}
