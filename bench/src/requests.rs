//! The `--requests` list of the rate-control benchmarks (`rate_bench`, `gltf_rate_bench`).

use gltf_sac::rate::Request;

/// Parse `sted=0.04,kg=1,bpvf=0.5` into requests; panics on anything else (a benchmark's
/// command line, not user input).
pub fn parse_requests(s: &str) -> Vec<Request> {
    s.split(',')
        .map(|r| {
            let (k, v) = r
                .split_once('=')
                .expect("requests look like sted=0.04,kg=1,bpvf=0.5");
            let v: f64 = v.parse().expect("request value");
            match k {
                "sted" => Request::MaxSted(v),
                "kg" => Request::MaxKg(v),
                "bpvf" => Request::Bpvf(v),
                _ => panic!("unknown request kind {k}"),
            }
        })
        .collect()
}
