//! The `--requests` list of the rate-control benchmarks (`rate_bench`, `gltf_rate_bench`).

use gltf_sac::rate::{Preset, Request};

/// One request of a benchmark's list with the worst-error bound it is held to.
#[derive(Debug, Clone, Copy)]
pub struct Ask {
    pub request: Request,
    /// Fraction of the bounding-box diagonal.
    pub bound: f64,
    /// The preset it stands for, if any.
    pub preset: Option<Preset>,
}

impl Ask {
    /// How the tables name it: `STED 0.04`, `-q medium`.
    pub fn label(&self) -> String {
        match self.preset {
            Some(p) => format!("-q {}", p.name()),
            None => format!("{} {}", self.request.name(), self.request.value()),
        }
    }
}

/// Parse `sted=0.04,kg=1,bpvf=0.5,q=medium` into requests with their bounds (a preset's, else
/// 0.03 as the CLI gives); panics on anything else.
pub fn parse_asks(s: &str) -> Vec<Ask> {
    s.split(',')
        .map(|r| {
            let preset = match r {
                "q=low" => Some(Preset::Low),
                "q=medium" => Some(Preset::Medium),
                "q=high" => Some(Preset::High),
                _ => None,
            };
            match preset {
                Some(p) => Ask {
                    request: p.request(),
                    bound: p.max_error_bound(),
                    preset: Some(p),
                },
                None => Ask {
                    request: parse_requests(r)[0],
                    bound: 0.03,
                    preset: None,
                },
            }
        })
        .collect()
}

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
