//! The settings rate control chose, as a stream's `extras.rateControl`, and back.

use crate::encode::{EncoderOptions, TrajectoryFit};
use crate::rate::{self, Request};
use serde_json::{json, Value};

/// A stream's `extras.rateControl`: the request (what `verify` holds the stream to) and, with
/// `record`, what the chosen setting achieved and the settings it chose, which
/// [`rate_options_from_extras`] turns back into the encoder options that reproduce the
/// stream's bytes (with the conversion's other options). Without `record` the record is
/// ≈ 40 bytes a stream instead of ≈ 450: on an asset of 70 streams, 30 KB of JSON.
pub fn rate_extras(r: &rate::Summary, record: bool) -> Value {
    let key = match r.request {
        Request::MaxSted(_) => "maxSted",
        Request::MaxKg(_) => "maxKg",
        Request::Bpvf(_) => "bpvf",
    };
    let request = match r.bound {
        Some(b) => json!({ key: r.request.value(), "maxError": b }),
        None => json!({ key: r.request.value() }),
    };
    if !record {
        return json!({ "request": request });
    }
    let t = r.trial();
    let o = &r.options;
    json!({
        "request": request,
        "outcome": match r.outcome {
            rate::Outcome::Met => "met",
            rate::Outcome::BetterThanRequested => "betterThanRequested",
            rate::Outcome::Unreachable => "unreachable",
            rate::Outcome::RateTooLow => "rateTooLow",
            rate::Outcome::QualitySaturated => "qualitySaturated",
            rate::Outcome::BoundMissed => "boundMissed",
        },
        "achieved": {
            "bpvf": significant(t.bpvf),
            "kg": significant(t.distortion.kg),
            "sted": significant(t.distortion.sted),
            "maxError": significant(t.distortion.max_error),
        },
        "settings": {
            "bases": o.bases,
            "basesUsed": t.bases_used,
            "rotationStep": shortest(o.rotation_step),
            "stretchStep": shortest(o.stretch_step),
            "refresh": o.refresh_interval,
            "maxError": o.max_error,
            "trajectoryComponents": o.trajectory_components,
            "trajectoryStep": o.trajectory_step,
            "trajectoryFit": match o.trajectory_fit {
                TrajectoryFit::Displacement => "displacement",
                TrajectoryFit::EdgeLength => "edgeLength",
            },
            "frequencySlope": o.frequency_slope as f64 / 4.0,
            "sideCoarseness": o.side_coarseness,
        },
        "trials": r.trials.len(),
    })
}

/// A figure to 4 significant digits: what the record is read for (the stream's own bytes are
/// what `verify` measures).
fn significant(x: f64) -> f64 {
    format!("{x:.3e}").parse().unwrap_or(x)
}

/// An f32 setting as the shortest decimal that reads back as the same f32 (`0.02`, not the
/// f64 expansion `0.019999999552965164`).
fn shortest(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(x as f64)
}

/// The encoder options recorded in a stream's `extras.rateControl.settings` on top of `base`
/// (the conversion's options the search did not vary), or None without them.
pub fn rate_options_from_extras(extras: &Value, base: &EncoderOptions) -> Option<EncoderOptions> {
    let s = extras.get("rateControl")?.get("settings")?;
    Some(EncoderOptions {
        bases: s.get("bases")?.as_u64()? as usize,
        rotation_step: s.get("rotationStep")?.as_f64()? as f32,
        stretch_step: s.get("stretchStep")?.as_f64()? as f32,
        refresh_interval: s.get("refresh")?.as_u64()? as u32,
        max_error: match s.get("maxError")? {
            Value::Null => None,
            v => Some(v.as_f64()?),
        },
        trajectory_components: s.get("trajectoryComponents")?.as_u64()? as usize,
        trajectory_step: s.get("trajectoryStep")?.as_f64()?,
        // absent in files written before the fit was recorded: the displacement fit
        trajectory_fit: match s.get("trajectoryFit").map(|v| v.as_str()) {
            None => TrajectoryFit::Displacement,
            Some(Some("displacement")) => TrajectoryFit::Displacement,
            Some(Some("edgeLength")) => TrajectoryFit::EdgeLength,
            Some(_) => return None,
        },
        // absent in files written before the slope existed: their streams have none
        frequency_slope: match s.get("frequencySlope") {
            None => 0,
            Some(v) => (v.as_f64()? * 4.0).round() as i8,
        },
        // absent in files written before side coarseness existed: the default caps
        side_coarseness: match s.get("sideCoarseness") {
            None => 0,
            Some(v) => u8::try_from(v.as_u64()?).ok()?,
        },
        ..base.clone()
    })
}

#[cfg(test)]
mod tests {
    use super::{shortest, significant};

    #[test]
    fn settings_read_back_exactly_and_figures_are_short() {
        for x in [0.02f32, 2e-3, 0.123_456_79, 1e-7, 3.5e4] {
            assert_eq!(shortest(x) as f32, x);
        }
        assert_eq!(shortest(0.02).to_string(), "0.02");
        assert_eq!(significant(0.036_662_647_147_482_61), 0.03666);
        assert_eq!(significant(2.918_016_194_331_984), 2.918);
    }
}
