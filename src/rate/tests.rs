use super::*;
use crate::metrics::Distortion;

fn trial(bpvf: f64, sted: f64, kg: f64) -> Trial {
    Trial {
        config: Config {
            bases: 1,
            refresh: 10,
            max_error: None,
            ratio: 1.0,
            trajectory: 0,
            trajectory_step: 1e-3,
            slope: 0,
            side: 0,
        },
        step: 1e-3,
        bases_used: 1,
        bpvf,
        distortion: Distortion {
            kg,
            sted,
            sted_s: sted,
            sted_t: 0.0,
            max_error: 0.0,
            rms_error: 0.0,
        },
        corrected: 0,
        seconds: 0.0,
    }
}

#[test]
fn a_size_retry_in_the_band_wins_by_lower_sted_or_over_a_first_above_the_size() {
    use Outcome::*;
    let r = Request::Bpvf(2.0);
    let retry = trial(2.04, 0.0198, 0.6);
    // a first below the band with a lower STED stays
    let saturated = trial(1.77, 0.0017, 0.007);
    assert!(!retry_wins(
        r,
        (&saturated, QualitySaturated),
        (&retry, Met)
    ));
    // a first below the band with a higher STED loses
    let poor = trial(1.5, 0.03, 1.0);
    assert!(retry_wins(r, (&poor, QualitySaturated), (&retry, Met)));
    // two in the band: the lower STED wins, either way round
    let met = trial(1.95, 0.0100, 0.3);
    assert!(!retry_wins(r, (&met, Met), (&retry, Met)));
    assert!(retry_wins(r, (&retry, Met), (&met, Met)));
    // a first over the size loses to a retry in the band whatever its STED
    let over = trial(2.6, 0.0010, 0.01);
    assert!(retry_wins(r, (&over, RateTooLow), (&retry, Met)));
}

#[test]
fn a_size_retry_outside_the_band_wins_only_as_the_smaller_of_two_over_the_size() {
    use Outcome::*;
    let r = Request::Bpvf(0.5);
    let (a, b) = (trial(0.7, 0.05, 2.0), trial(0.6, 0.06, 2.5));
    assert!(retry_wins(r, (&a, RateTooLow), (&b, RateTooLow)));
    assert!(!retry_wins(r, (&b, RateTooLow), (&a, RateTooLow)));
    let below = trial(0.3, 0.08, 3.0);
    assert!(!retry_wins(r, (&below, QualitySaturated), (&b, RateTooLow)));
    assert!(!retry_wins(r, (&a, RateTooLow), (&below, QualitySaturated)));
}

#[test]
fn a_quality_retry_wins_only_by_meeting_the_request_smaller() {
    use Outcome::*;
    let r = Request::MaxSted(0.04);
    let first = trial(10.7, 0.030, 1.0);
    assert!(retry_wins(
        r,
        (&first, BetterThanRequested),
        (&trial(9.0, 0.039, 1.2), Met)
    ));
    // smaller but over the request
    assert!(!retry_wins(
        r,
        (&first, BetterThanRequested),
        (&trial(5.0, 0.041, 1.5), Unreachable)
    ));
    // meets it but larger
    assert!(!retry_wins(
        r,
        (&first, BetterThanRequested),
        (&trial(25.0, 0.038, 0.9), Met)
    ));
}
