//! Quantizer and coefficient ideas of issue #5 item 4, measured (BENCHMARKS.md "Improvements beyond the
//! paper"):
//!
//!     cargo run --release --example quantizer_probe -- prediction dance 2e-3 200
//!     cargo run --release --example quantizer_probe -- dead-zone cow 200 0,0.15,0.3 4e-3,2e-3,1e-3
//!
//! `prediction NAME STEP L`: encodes at the defaults (l = L, both steps STEP) and measures the
//! empirical entropy of the coefficient symbols under the coder's contexts (function × band)
//! when each frame's quantized coefficients are predicted from the previous frame's of the same
//! segment (q − round(ρ · q_prev); refresh frames and the first frame of a segment unpredicted),
//! for one ρ for all contexts and for the best ρ of each context. The prediction is lossless on
//! the integers, so the frames do not change: only the rate would.
//!
//! `dead-zone NAME L DZS STEPS`: full encodes (closed loop) with the coefficient quantizer's
//! zero bin widened by each dead zone, at each step; prints bpvf, KG and STED of the decoded
//! frames.
//!
//! `band-steps NAME L ALPHAS STEPS`: per-frequency steps, step_k = step · (1 + k/16)^α for
//! basis index k (α > 0: coarser high frequencies). Emulated without a format change: basis
//! vector k is scaled by (1 + k/16)^α, so the least-squares projection's coefficient is the
//! unscaled one divided by it and quantizing it at `step` is quantizing the unscaled one at
//! step_k; the closed loop runs on the scaled basis (with the encoder's own slope at 0), so the
//! restored frames are exactly what a decoder with that frequency slope would show. Prints bpvf, KG and STED of the restored
//! frames (not decoded from the bytes: the stream's derived basis is the unscaled one).
//!
//!     cargo run --release --example quantizer_probe -- band-steps dance 200 0,0.25,0.5,-0.25 4e-3,2e-3,1e-3
//!
//! `refine NAME L MODES STEPS`: full encodes with the analysis-by-synthesis refinement of the
//! coefficients ([`gltf_sac::encode::refine`]), per-vertex residual layer off so that only
//! the coefficients differ. MODES: `0` (none), `N` (N updates of all nine functions), `sN`
//! (N updates of the stretch only). Prints bpvf, KG and STED of the decoded frames, the edge
//! error the refinement minimises (refined / projected, unquantized) and the encode time.
//!
//!     cargo run --release --example quantizer_probe -- refine dance 200 0,1,3,s1,s3 4e-3,2e-3,1e-3
//!
//! `side NAME STEP L SIDE REFRESH`: the rigid side information's empirical entropy per value,
//! as the temporal prediction leaves it, against an earlier reference component's residual
//! (what the stream's rigid references code: [`sac_decoder::stream::rigid_residuals`]),
//! against the median of the earlier components', and with contexts by the magnitude of the
//! same value's residual in the frame before.
//!
//!     cargo run --release --example quantizer_probe -- side chicken-crossing 4.87e-2 100 1 30
//!
//! `layer NAME STEP L K Q`: the trajectory layer (K components at step Q of the diagonal, on
//! an encode at l = L and both steps STEP, no per-vertex residual layer): the empirical
//! entropy of its per-vertex coefficients plain, against the previous vertex's and against
//! their lower mesh neighbours' mean (the stream's flags bit 4), and its bytes with and
//! without that prediction.
//!
//!     cargo run --release --example quantizer_probe -- layer cow 8e-3 100 64 1e-3

use std::collections::HashMap;
use std::path::PathBuf;

use gltf_sac::encode::{self, refine::Refinement, EncoderOptions};
use gltf_sac::input::{self, Sequence};
use gltf_sac::metrics::{distortion_with, Distortion, StedTopology};
use sac_decoder::stream::{coefficient_contexts, default_band_starts, Decoder};

fn load(name: &str) -> Sequence {
    let dir = PathBuf::from("../shared/data/sequences").join(name);
    input::load(
        Some(&dir.join(format!("{name}.ref.obj"))),
        dir.join(format!("{name}.pc2"))
            .to_str()
            .expect("utf-8 path"),
    )
    .expect("sequence loads (../shared/data/sequences)")
}

/// Σ −log₂ of each symbol's relative frequency within its context, bits.
fn entropy(symbols: &[(u32, i64)]) -> f64 {
    entropy_with_tables(symbols).0
}

/// A clip coded at the defaults with l = `l` and both steps `step`, and the coder's context of
/// each coefficient (function × band).
fn coded_clip(name: &str, step: f32, l: usize) -> (encode::Encoded, Vec<u16>) {
    let o = EncoderOptions {
        bases: l,
        rotation_step: step,
        stretch_step: step,
        ..Default::default()
    };
    let enc = encode::encode(&load(name), &o, |_, _| {}).expect("encode");
    let ctx = coefficient_contexts(enc.bases, &default_band_starts(enc.bases));
    (enc, ctx)
}

/// The quantized coefficients of the frame before `frames[j]` (frame j + 1) when both are in
/// one segment (refresh frames start one), else None.
fn previous_in_segment(enc: &encode::Encoded, j: usize) -> Option<&[i32]> {
    let k = EncoderOptions::default().refresh_interval as usize;
    let refresh = |i: usize| k > 0 && i.is_multiple_of(k);
    let i = j + 1;
    (i >= 2 && !refresh(i) && !refresh(i - 1)).then(|| enc.frames[j - 1].coeffs.as_slice())
}

fn prediction(name: &str, step: f32, l: usize) {
    let (enc, ctx) = coded_clip(name, step, l);
    let symbols = |rho: f64, only: Option<u16>| -> Vec<(u32, i64)> {
        let mut out = Vec::new();
        for (j, fd) in enc.frames.iter().enumerate() {
            let prev = previous_in_segment(&enc, j);
            for (p, &q) in fd.coeffs.iter().enumerate() {
                if only.is_some_and(|c| c != ctx[p]) {
                    continue;
                }
                let pred = prev.map_or(0, |pv| (rho * pv[p] as f64).round() as i64);
                out.push((ctx[p] as u32, q as i64 - pred));
            }
        }
        out
    };
    let base = entropy(&symbols(0.0, None));
    println!(
        "{name}, l = {}, step {step:e}: coefficient entropy {base:.0} bits without prediction (coded {} bits)",
        enc.bases, enc.stats.coefficient_bits
    );
    let rhos = [0.25, 0.5, 0.75, 1.0];
    for rho in rhos {
        let h = entropy(&symbols(rho, None));
        println!(
            "  ρ = {rho}: {h:.0} bits ({:+.1} %)",
            100.0 * (h / base - 1.0)
        );
    }
    let nctx = ctx.iter().copied().max().unwrap_or(0) + 1;
    let best: f64 = (0..nctx)
        .map(|c| {
            [0.0]
                .iter()
                .chain(&rhos)
                .map(|&r| entropy(&symbols(r, Some(c))))
                .fold(f64::INFINITY, f64::min)
        })
        .sum();
    println!(
        "  best ρ per context: {best:.0} bits ({:+.1} %)",
        100.0 * (best / base - 1.0)
    );
}

/// Encode `seq` with `o` on the prepared basis, decode the stream with the decoder and measure it.
fn encode_and_measure(
    seq: &Sequence,
    topo: &StedTopology,
    basis: &encode::PreparedBasis,
    o: &EncoderOptions,
) -> (encode::Encoded, Distortion) {
    let enc = encode::encode_with_basis(seq, o, Some(basis), |_, _| {}).expect("encode");
    let frames = Decoder::from_parts(&enc.bytes, &seq.frames[0], &seq.triangles)
        .expect("open")
        .decode_all()
        .expect("decode");
    let d = distortion_with(topo, &seq.frames, &frames);
    (enc, d)
}

fn dead_zone(name: &str, l: usize, dzs: &[f64], steps: &[f32]) {
    let seq = load(name);
    let topo = StedTopology::new(seq.frames[0].len(), &seq.triangles);
    let basis = encode::prepare_basis(&seq, l).expect("basis");
    let vf = (seq.frames[0].len() * (seq.frames.len() - 1)) as f64;
    println!("| sequence | l | dead zone | step | bpvf | KG % | STED |");
    println!("|---|---|---|---|---|---|---|");
    for &dz in dzs {
        for &s in steps {
            let o = EncoderOptions {
                bases: l,
                rotation_step: s,
                stretch_step: s,
                dead_zone: dz,
                ..Default::default()
            };
            let (enc, d) = encode_and_measure(&seq, &topo, &basis, &o);
            println!(
                "| {name} | {} | {dz} | {s:e} | {:.3} | {:.3} | {:.4} |",
                enc.bases,
                enc.bytes.len() as f64 * 8.0 / vf,
                d.kg,
                d.sted
            );
        }
    }
}

/// Σ over contexts of (empirical entropy + 10 bits per occupied symbol, the coder's estimate
/// of a transmitted table entry), bits.
fn entropy_with_tables(symbols: &[(u32, i64)]) -> (f64, f64) {
    let mut count: HashMap<(u32, i64), u64> = HashMap::new();
    let mut total: HashMap<u32, u64> = HashMap::new();
    for &(c, s) in symbols {
        *count.entry((c, s)).or_default() += 1;
        *total.entry(c).or_default() += 1;
    }
    let h: f64 = count
        .iter()
        .map(|(&(c, _), &k)| k as f64 * (total[&c] as f64 / k as f64).log2())
        .sum();
    (h, h + 10.0 * count.len() as f64)
}

fn contexts(name: &str, step: f32, l: usize) {
    let (enc, ctx) = coded_clip(name, step, l);
    let l = enc.bases;
    // class of a magnitude: 0, 1, 2+ (and 3: nothing known)
    let class = |q: Option<i32>| q.map_or(3u32, |q| q.unsigned_abs().min(2));
    let symbols = |temporal: bool, intra: bool| -> Vec<(u32, i64)> {
        let mut out = Vec::new();
        for (j, fd) in enc.frames.iter().enumerate() {
            let prev = previous_in_segment(&enc, j);
            for (p, &q) in fd.coeffs.iter().enumerate() {
                let mut c = ctx[p] as u32 * 16;
                if temporal {
                    c += class(prev.map(|pv| pv[p]));
                }
                if intra {
                    // the two coefficients decoded just before in the same function
                    let kk = p % l;
                    let left = (kk >= 2).then(|| {
                        (fd.coeffs[p - 1].unsigned_abs() + fd.coeffs[p - 2].unsigned_abs()).min(2)
                            as i32
                    });
                    c += 4 * class(left);
                }
                out.push((c, q as i64));
            }
        }
        out
    };
    let (h0, t0) = entropy_with_tables(&symbols(false, false));
    println!(
        "{name}, l = {l}, step {step:e}: coded coefficient bits {}, tables {} bits",
        enc.stats.coefficient_bits, enc.stats.table_bits
    );
    println!("| contexts | entropy bits | + table estimate | against function × band |");
    println!("|---|---|---|---|");
    println!("| function × band | {h0:.0} | {t0:.0} | – |");
    for (label, t, i) in [
        ("× previous frame's |q| (0, 1, 2+, none)", true, false),
        (
            "× |q| of the two coefficients before (0, 1, 2+, none)",
            false,
            true,
        ),
        ("× both", true, true),
    ] {
        let (h, tt) = entropy_with_tables(&symbols(t, i));
        println!(
            "| {label} | {h:.0} | {tt:.0} | {:+.1} % / {:+.1} % |",
            100.0 * (h / h0 - 1.0),
            100.0 * (tt / t0 - 1.0)
        );
    }
}

fn refine(name: &str, l: usize, modes: &[String], steps: &[f32]) {
    let seq = load(name);
    let topo = StedTopology::new(seq.frames[0].len(), &seq.triangles);
    let basis = encode::prepare_basis(&seq, l).expect("basis");
    let vf = (seq.frames[0].len() * (seq.frames.len() - 1)) as f64;
    println!("| sequence | l | refinement | step | bpvf | KG % | STED | edge error refined / projected | encode s |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for mode in modes {
        let (stretch_only, count) = match mode.strip_prefix('s') {
            Some(c) => (true, c),
            None => (false, mode.as_str()),
        };
        let how = Refinement {
            iterations: count.parse().expect("MODES: 0, N or sN"),
            stretch_only,
        };
        for &s in steps {
            let o = EncoderOptions {
                bases: l,
                rotation_step: s,
                stretch_step: s,
                max_error: None,
                refinement: how,
                ..Default::default()
            };
            let (enc, d) = encode_and_measure(&seq, &topo, &basis, &o);
            let ratio = if how.iterations > 0 {
                format!("{:.3}", enc.refinement[1] / enc.refinement[0])
            } else {
                "–".into()
            };
            println!(
                "| {name} | {} | {mode} | {s:e} | {:.3} | {:.3} | {:.4} | {ratio} | {:.1} |",
                enc.bases,
                enc.bytes.len() as f64 * 8.0 / vf,
                d.kg,
                d.sted,
                enc.timings.total
            );
        }
    }
}

fn band_steps(name: &str, l: usize, alphas: &[f64], steps: &[f32]) {
    let seq = load(name);
    let topo = StedTopology::new(seq.frames[0].len(), &seq.triangles);
    let plain = encode::prepare_basis(&seq, l).expect("basis");
    let vf = (seq.frames[0].len() * (seq.frames.len() - 1)) as f64;
    println!("| sequence | l | α | step | bpvf | KG % | STED |");
    println!("|---|---|---|---|---|---|---|");
    for &alpha in alphas {
        let mut basis = plain.clone();
        let v = &mut basis.basis.vectors;
        for k in 0..v.ncols() {
            let w = (1.0 + k as f64 / 16.0).powf(alpha);
            for i in 0..v.nrows() {
                v[(i, k)] *= w;
            }
        }
        for &s in steps {
            let o = EncoderOptions {
                bases: l,
                rotation_step: s,
                stretch_step: s,
                frequency_slope: 0,
                ..Default::default()
            };
            let enc = encode::encode_with_basis(&seq, &o, Some(&basis), |_, _| {}).expect("encode");
            let d = distortion_with(&topo, &seq.frames, &enc.restored);
            println!(
                "| {name} | {} | {alpha} | {s:e} | {:.3} | {:.3} | {:.4} |",
                enc.bases,
                enc.bytes.len() as f64 * 8.0 / vf,
                d.kg,
                d.sted
            );
        }
    }
}

/// `side NAME STEP L SIDE REFRESH`: the rigid side information's entropy as coded (each value
/// against its temporal prediction) and when each component's temporal residual is further
/// predicted by another component's of the same frame (the reference chosen per component for
/// the clip, among the components coded before it), and by the component-wise median of the
/// ones before it.
fn side(name: &str, step: f32, l: usize, coarseness: u8, refresh: u32) {
    let o = EncoderOptions {
        bases: l,
        rotation_step: step,
        stretch_step: step,
        side_coarseness: coarseness,
        refresh_interval: refresh,
        max_error: None,
        ..Default::default()
    };
    let enc = encode::encode(&load(name), &o, |_, _| {}).expect("encode");
    let starts = sac_decoder::stream::segment_starts(enc.frames.len() + 1, refresh);
    // per frame: (rotation residuals, centroid residuals), component-major, 3 per component
    let mut res: Vec<(Vec<i32>, Vec<i32>)> = Vec::new();
    for (s, &first) in starts.iter().enumerate() {
        let end = starts.get(s + 1).copied().unwrap_or(enc.frames.len() + 1);
        let seg = &enc.frames[first - 1..end - 1];
        for (j, fd) in seg.iter().enumerate() {
            let last = j.checked_sub(1).map(|k| &seg[k]);
            let before = j.checked_sub(2).map(|k| &seg[k]);
            res.push(sac_decoder::stream::temporal_residuals(fd, last, before));
        }
    }
    let comps = enc.frames[0].rotations.len();
    let pick = |r: &(Vec<i32>, Vec<i32>), g: usize| -> Vec<i32> {
        if g == 0 {
            r.0.clone()
        } else {
            r.1.clone()
        }
    };
    for (g, what) in ["rotations", "centroids"].iter().enumerate() {
        let plain: Vec<(u32, i64)> = res
            .iter()
            .flat_map(|r| pick(r, g).into_iter().map(|x| (0u32, x as i64)))
            .collect();
        // reference of component c: the earlier component whose residuals differ least (L1)
        let cost = |c: usize, p: Option<usize>| -> i64 {
            res.iter()
                .map(|r| {
                    let v = pick(r, g);
                    (0..3)
                        .map(|d| (v[3 * c + d] as i64 - p.map_or(0, |p| v[3 * p + d] as i64)).abs())
                        .sum::<i64>()
                })
                .sum()
        };
        let refs: Vec<Option<usize>> = (0..comps)
            .map(|c| {
                (0..c)
                    .map(Some)
                    .chain([None])
                    .min_by_key(|&p| cost(c, p))
                    .unwrap()
            })
            .collect();
        let referenced: Vec<(u32, i64)> = res
            .iter()
            .flat_map(|r| {
                let v = pick(r, g);
                (0..3 * comps)
                    .map(|i| {
                        let p = refs[i / 3].map_or(0, |p| v[3 * p + i % 3]);
                        (0u32, v[i] as i64 - p as i64)
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        let median: Vec<(u32, i64)> = res
            .iter()
            .flat_map(|r| {
                let v = pick(r, g);
                (0..3 * comps)
                    .map(|i| {
                        let (c, d) = (i / 3, i % 3);
                        let mut before: Vec<i32> = (0..c).map(|p| v[3 * p + d]).collect();
                        before.sort_unstable();
                        let m = before.get(before.len() / 2).copied().unwrap_or(0);
                        (0u32, v[i] as i64 - m as i64)
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        // context: magnitude class of the same value's residual in the frame before (0, 1,
        // 2–3, 4–7, 8+; 5 for a segment's first frame), with and without the reference
        let class = |x: i64| (64 - x.unsigned_abs().leading_zeros()).min(4);
        let with_context = |sym: &[(u32, i64)]| -> Vec<(u32, i64)> {
            let per = 3 * comps;
            sym.iter()
                .enumerate()
                .map(|(i, &(_, x))| {
                    let c = if i >= per { class(sym[i - per].1) } else { 5 };
                    (c, x)
                })
                .collect()
        };
        let (hc0, hc1) = (
            entropy_with_tables(&with_context(&plain)),
            entropy_with_tables(&with_context(&referenced)),
        );
        println!(
            "  with previous-magnitude contexts: {:.2} bits each ({:.2} with tables at 10 bits an entry); with the reference too {:.2} ({:.2})",
            hc0.0 / plain.len() as f64,
            hc0.1 / plain.len() as f64,
            hc1.0 / plain.len() as f64,
            hc1.1 / plain.len() as f64
        );
        let n = plain.len() as f64;
        let (h0, h1, h2) = (entropy(&plain), entropy(&referenced), entropy(&median));
        println!(
            "{name} {what}: {} values, {:.2} bits each as coded; {:.2} with a reference component ({} of {comps} referenced); {:.2} against the median of the earlier ones",
            plain.len(),
            h0 / n,
            h1 / n,
            refs.iter().filter(|r| r.is_some()).count(),
            h2 / n
        );
    }
    let plain = encode::encode(
        &load(name),
        &EncoderOptions {
            rigid_references: false,
            ..o
        },
        |_, _| {},
    )
    .expect("encode");
    assert_eq!(plain.restored, enc.restored, "references are lossless");
    let vf = (enc.restored[0].len() * enc.frames.len()) as f64;
    println!(
        "stream with rigid references: side {} of {} bits ({:.3} bpvf); without: side {} of {} bits ({:.3} bpvf)",
        enc.stats.side_bits,
        enc.stats.stream_bits,
        enc.stats.stream_bits as f64 / vf,
        plain.stats.side_bits,
        plain.stats.stream_bits,
        plain.stats.stream_bits as f64 / vf
    );
}

/// `layer NAME STEP L K Q`: the trajectory layer's coefficient symbols (per vertex its K
/// integers, before the stream's own prediction) plain, against the previous vertex's, and
/// against the rounded mean of the same component's integers at the vertex's lower mesh
/// neighbours (what flags bit 4 codes, [`sac_decoder::trajectory::LowerNeighbours`]); and
/// the layer's bytes with and without that prediction.
fn layer(name: &str, step: f32, l: usize, k: usize, q: f64) {
    let seq = load(name);
    let o = EncoderOptions {
        bases: l,
        rotation_step: step,
        stretch_step: step,
        max_error: None,
        trajectory_components: k,
        trajectory_step: q,
        // PROBE_FIT=edge: the layer fitted to edge lengths (rate control's for STED)
        trajectory_fit: if std::env::var("PROBE_FIT").is_ok_and(|f| f == "edge") {
            encode::TrajectoryFit::EdgeLength
        } else {
            encode::TrajectoryFit::Displacement
        },
        ..Default::default()
    };
    let enc = encode::encode(&seq, &o, |_, _| {}).expect("encode");
    let len = (enc.stats.trajectory_bits / 8 - 4) as usize;
    let header = sac_decoder::stream::StreamHeader::read(&mut sac_decoder::bitstream::Reader::new(
        &enc.bytes,
    ))
    .expect("header");
    let n = seq.frames[0].len();
    let lower = sac_decoder::trajectory::LowerNeighbours::new(n, &seq.triangles);
    let mut parts = sac_decoder::trajectory::PcaParts::read_coded(
        &enc.bytes[enc.bytes.len() - len..],
        header.trajectory_contexts.then_some(&lower),
    )
    .expect("layer parses");
    if header.trajectory_contexts {
        sac_decoder::trajectory::temporal_differences(&mut parts.basis, parts.dim / 3, true);
    }
    if header.trajectory_predicted {
        // the integers as quantized, before the stream's neighbour prediction
        lower.apply(&mut parts.coefficients, parts.k, true);
    }
    let mut nb: Vec<Vec<usize>> = vec![Vec::new(); n];
    for t in &seq.triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let (a, b) = (a as usize, b as usize);
            if !nb[a].contains(&b) {
                nb[a].push(b);
                nb[b].push(a);
            }
        }
    }
    let band = sac_decoder::trajectory::band;
    let coef = |v: usize, j: usize| parts.coefficients[v * parts.k + j] as i64;
    let plain: Vec<(u32, i64)> = (0..n)
        .flat_map(|v| (0..parts.k).map(move |j| (band(j) as u32, coef(v, j))))
        .collect();
    let predicted: Vec<(u32, i64)> = (0..n)
        .flat_map(|v| {
            let before: Vec<usize> = nb[v].iter().copied().filter(|&u| u < v).collect();
            (0..parts.k)
                .map(|j| {
                    let p = if before.is_empty() {
                        0
                    } else {
                        let s: i64 = before.iter().map(|&u| coef(u, j)).sum();
                        (s as f64 / before.len() as f64).round() as i64
                    };
                    (band(j) as u32, coef(v, j) - p)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let previous: Vec<(u32, i64)> = (0..n)
        .flat_map(|v| {
            (0..parts.k).map(move |j| {
                let p = if v == 0 { 0 } else { coef(v - 1, j) };
                (band(j) as u32, coef(v, j) - p)
            })
        })
        .collect();
    // the basis columns are error trajectories: 3 coordinate blocks of F−1 frames each
    let frames = parts.dim / 3;
    let basis_symbols = |order: usize| -> Vec<(u32, i64)> {
        let mut out = Vec::new();
        for j in 0..parts.k {
            let col = &parts.basis[j * parts.dim..(j + 1) * parts.dim];
            for c in 0..3 {
                let b = &col[c * frames..(c + 1) * frames];
                for f in 0..frames {
                    let x = b[f] as i64;
                    let p = match (order, f) {
                        (0, _) | (_, 0) => 0,
                        (1, _) | (_, 1) => b[f - 1] as i64,
                        _ => 2 * b[f - 1] as i64 - b[f - 2] as i64,
                    };
                    out.push((band(j) as u32, x - p));
                }
            }
        }
        out
    };
    for order in 0..3 {
        let h = entropy_with_tables(&basis_symbols(order));
        println!(
            "  basis {} values, temporal prediction order {order}: {:.0} bits ({:.0} with tables)",
            parts.basis.len(),
            h.0,
            h.1
        );
    }
    let hp = entropy_with_tables(&previous);
    println!(
        "  against the previous vertex's: {:.0} bits ({:.0} with tables)",
        hp.0, hp.1
    );
    let unpredicted = gltf_sac::encode::pca::write_parts(&parts).0.len();
    println!(
        "  layer bytes: {len} as coded (neighbour prediction {}, contexts {}), {unpredicted} without either; stream {:.3} bpvf, {:.3} without",
        if header.trajectory_predicted { "on" } else { "off" },
        if header.trajectory_contexts { "on" } else { "off" },
        enc.bytes.len() as f64 * 8.0 / (n * (seq.frames.len() - 1)) as f64,
        (enc.bytes.len() - len + unpredicted) as f64 * 8.0 / (n * (seq.frames.len() - 1)) as f64
    );
    let (h0, h1) = (entropy_with_tables(&plain), entropy_with_tables(&predicted));
    println!(
        "{name}: layer {} bits of {} (k = {}), coefficients {} values: {:.0} bits as coded ({:.0} with tables), {:.0} ({:.0}) predicted from decoded neighbours",
        enc.stats.trajectory_bits,
        enc.stats.stream_bits,
        parts.k,
        plain.len(),
        h0.0,
        h0.1,
        h1.0,
        h1.1
    );
    // other predictors from the decoded (lower) vertices: the median of the neighbours, and
    // the parallelogram rule a + b − c over each triangle (v, a, b) whose opposite triangle
    // across (a, b) has its third vertex c below v (the mean where there is none)
    let mut across: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
    for t in &seq.triangles {
        for (a, b, c) in [(t[0], t[1], t[2]), (t[1], t[2], t[0]), (t[2], t[0], t[1])] {
            across.entry((a.min(b), a.max(b))).or_default().push(c);
        }
    }
    let mut tri_of: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (i, t) in seq.triangles.iter().enumerate() {
        for &v in t {
            tri_of[v as usize].push(i);
        }
    }
    let mut para_count = 0usize;
    let alt = |mode: u8, para_count: &mut usize| -> Vec<(u32, i64)> {
        let mut out = Vec::with_capacity(n * parts.k);
        for v in 0..n {
            let before: Vec<usize> = nb[v].iter().copied().filter(|&u| u < v).collect();
            let mut rules: Vec<(usize, usize, usize)> = Vec::new();
            if mode == 1 {
                for &ti in &tri_of[v] {
                    let t = seq.triangles[ti];
                    let o: Vec<u32> = t.iter().copied().filter(|&x| x as usize != v).collect();
                    let (a, b) = (o[0], o[1]);
                    if a as usize >= v || b as usize >= v {
                        continue;
                    }
                    if let Some(cs) = across.get(&(a.min(b), a.max(b))) {
                        if let Some(&c) = cs.iter().find(|&&c| (c as usize) < v) {
                            rules.push((a as usize, b as usize, c as usize));
                        }
                    }
                }
                if !rules.is_empty() {
                    *para_count += 1;
                }
            }
            for j in 0..parts.k {
                let p = if before.is_empty() {
                    0
                } else if mode == 0 {
                    let mut xs: Vec<i64> = before.iter().map(|&u| coef(u, j)).collect();
                    xs.sort();
                    xs[xs.len() / 2]
                } else if !rules.is_empty() {
                    let s: i64 = rules
                        .iter()
                        .map(|&(a, b, c)| coef(a, j) + coef(b, j) - coef(c, j))
                        .sum();
                    let para = s as f64 / rules.len() as f64;
                    let mean = before.iter().map(|&u| coef(u, j)).sum::<i64>() as f64
                        / before.len() as f64;
                    // PROBE_W: the parallelogram's weight against the mean (0.5 unless said)
                    let w: f64 = std::env::var("PROBE_W")
                        .ok()
                        .and_then(|w| w.parse().ok())
                        .unwrap_or(0.5);
                    (w * para + (1.0 - w) * mean).round() as i64
                } else {
                    (before.iter().map(|&u| coef(u, j)).sum::<i64>() as f64 / before.len() as f64)
                        .round() as i64
                };
                out.push((band(j) as u32, coef(v, j) - p));
            }
        }
        out
    };
    let hm = entropy_with_tables(&alt(0, &mut para_count));
    let hq = entropy_with_tables(&alt(1, &mut para_count));
    println!(
        "  median of decoded neighbours: {:.0} bits ({:.0}); parallelogram blended with the mean (PROBE_W): {:.0} ({:.0}), {para_count} of {n} vertices with a parallelogram",
        hm.0, hm.1, hq.0, hq.1
    );
    // contexts by the lower neighbours' activity: mean |residual| of the same component
    let resid: Vec<i64> = predicted.iter().map(|&(_, d)| d).collect();
    for classes in [2u32, 3, 4, 6] {
        let symbols: Vec<(u32, i64)> = (0..n)
            .flat_map(|v| {
                let before: Vec<usize> = nb[v].iter().copied().filter(|&u| u < v).collect();
                let resid = &resid;
                (0..parts.k).map(move |j| {
                    let act = if before.is_empty() {
                        0.0
                    } else {
                        before
                            .iter()
                            .map(|&u| resid[u * parts.k + j].unsigned_abs() as f64)
                            .sum::<f64>()
                            / before.len() as f64
                    };
                    // classes by doubling activity: 0, (0, 1], (1, 2], (2, 4], …
                    let class = if act == 0.0 {
                        0
                    } else {
                        (1 + (act.log2().ceil().max(0.0) as u32)).min(classes - 1)
                    };
                    (band(j) as u32 * 16 + class, resid[v * parts.k + j])
                })
            })
            .collect();
        let h = entropy_with_tables(&symbols);
        println!(
            "  predicted, contexts band × {classes} activity classes: {:.0} bits ({:.0} with tables)",
            h.0, h.1
        );
    }
}

/// Trajectory PCA of the whole motion (the baseline's layout) coded plainly, and coded the way
/// the SAC layer is (neighbour prediction, basis temporal differences, activity contexts):
/// how much of SAC's lead over the baseline those lossless codings alone would give it.
fn trajpca_plus(name: &str, ks: &[usize], qs: &[f64]) {
    use gltf_sac::encode::pca::{self, PcaModel};
    use sac_decoder::trajectory::{temporal_differences, LowerNeighbours};
    let seq = load(name);
    let (n, cf) = (seq.frames[0].len(), seq.frames.len() - 1);
    let diag = gltf_sac::metrics::bbox_diagonal(&seq.frames[0]);
    let data = faer::Mat::from_fn(3 * cf, n, |r, v| {
        let (f, c) = (r % cf + 1, r / cf);
        seq.frames[f][v][c] as f64 - seq.frames[0][v][c] as f64
    });
    let model = PcaModel::fit(data).expect("fit");
    let topo = StedTopology::new(n, &seq.triangles);
    let nb = LowerNeighbours::new(n, &seq.triangles);
    println!("| sequence | k | q | bpvf plain | bpvf with the layer's coding | KG % | STED |");
    println!("|---|---|---|---|---|---|---|");
    for &k in ks {
        for &q in qs {
            let c = model
                .encode(k.min(model.max_components()), q * diag)
                .expect("encode");
            let mut parts = c.parts.clone();
            nb.apply(&mut parts.coefficients, parts.k, false);
            let predicted = pca::write_parts(&parts).0.len();
            temporal_differences(&mut parts.basis, cf, false);
            let contexts = pca::write_parts_coded(&parts, Some(&nb)).0.len();
            let best = c.bytes.len().min(predicted).min(contexts);
            let frames: Vec<Vec<[f32; 3]>> = (0..=cf)
                .map(|f| {
                    (0..n)
                        .map(|v| {
                            std::array::from_fn(|d| {
                                if f == 0 {
                                    seq.frames[0][v][d]
                                } else {
                                    (seq.frames[0][v][d] as f64 + c.decoded[(d * cf + f - 1, v)])
                                        as f32
                                }
                            })
                        })
                        .collect()
                })
                .collect();
            let m = distortion_with(&topo, &seq.frames, &frames);
            let bpvf = |b: usize| b as f64 * 8.0 / (n * cf) as f64;
            println!(
                "| {name} | {k} | {q:e} | {:.3} | {:.3} | {:.3} | {:.4} |",
                bpvf(c.bytes.len()),
                bpvf(best),
                m.kg,
                m.sted
            );
        }
    }
}

/// `layer-steps NAME ROT STR SIDE REFRESH L K QS`: full encodes (edge-length layer fit, no
/// per-vertex residual layer) at each of the layer's steps QS; bpvf (all and the layer's), KG
/// and STED of the decoded frames. How much the layer's step moves STED against the base's.
#[allow(clippy::too_many_arguments)]
fn layer_steps(
    name: &str,
    rot: f32,
    stretch: f32,
    side: u8,
    refresh: u32,
    l: usize,
    k: usize,
    qs: &[f64],
) {
    let seq = load(name);
    let topo = StedTopology::new(seq.frames[0].len(), &seq.triangles);
    let basis = encode::prepare_basis(&seq, l).expect("basis");
    let vf = (seq.frames[0].len() * (seq.frames.len() - 1)) as f64;
    println!("| sequence | layer | bpvf | layer bpvf | KG % | STED |");
    println!("|---|---|---|---|---|---|");
    for &q in qs {
        let o = EncoderOptions {
            bases: l,
            rotation_step: rot,
            stretch_step: stretch,
            side_coarseness: side,
            refresh_interval: refresh,
            max_error: None,
            trajectory_components: k,
            trajectory_step: q,
            trajectory_fit: if std::env::var("PROBE_FIT").is_ok_and(|f| f == "displacement") {
                encode::TrajectoryFit::Displacement
            } else {
                encode::TrajectoryFit::EdgeLength
            },
            // PROBE_SHAPING=off: the layer's coefficients rounded to their nearest levels
            trajectory_shaping: !std::env::var("PROBE_SHAPING").is_ok_and(|f| f == "off"),
            ..Default::default()
        };
        let (enc, d) = encode_and_measure(&seq, &topo, &basis, &o);
        println!(
            "| {name} | {k}@{q:e} | {:.4} | {:.4} | {:.3} | {:.4} |",
            enc.bytes.len() as f64 * 8.0 / vf,
            enc.stats.trajectory_bits as f64 / vf,
            d.kg,
            d.sted
        );
    }
}

fn list<T: std::str::FromStr>(s: &str) -> Vec<T> {
    s.split(',')
        .map(|x| x.parse().unwrap_or_else(|_| panic!("{x}: not a number")))
        .collect()
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    match a.first().map(String::as_str) {
        Some("prediction") if a.len() == 4 => {
            prediction(&a[1], a[2].parse().expect("step"), a[3].parse().expect("l"))
        }
        Some("dead-zone") if a.len() == 5 => {
            dead_zone(&a[1], a[2].parse().expect("l"), &list(&a[3]), &list(&a[4]))
        }
        Some("band-steps") if a.len() == 5 => {
            band_steps(&a[1], a[2].parse().expect("l"), &list(&a[3]), &list(&a[4]))
        }
        Some("contexts") if a.len() == 4 => {
            contexts(&a[1], a[2].parse().expect("step"), a[3].parse().expect("l"))
        }
        Some("side") if a.len() == 6 => side(
            &a[1],
            a[2].parse().expect("step"),
            a[3].parse().expect("l"),
            a[4].parse().expect("side coarseness"),
            a[5].parse().expect("refresh interval"),
        ),
        Some("layer") if a.len() == 6 => layer(
            &a[1],
            a[2].parse().expect("step"),
            a[3].parse().expect("l"),
            a[4].parse().expect("components"),
            a[5].parse().expect("layer step"),
        ),
        Some("layer-steps") if a.len() == 9 => layer_steps(
            &a[1],
            a[2].parse().expect("rotation step"),
            a[3].parse().expect("stretch step"),
            a[4].parse().expect("side coarseness"),
            a[5].parse().expect("refresh"),
            a[6].parse().expect("l"),
            a[7].parse().expect("components"),
            &list(&a[8]),
        ),
        Some("trajpca-plus") if a.len() == 4 => trajpca_plus(&a[1], &list(&a[2]), &list(&a[3])),
        Some("refine") if a.len() == 5 => refine(
            &a[1],
            a[2].parse().expect("l"),
            &a[3].split(',').map(str::to_string).collect::<Vec<_>>(),
            &list(&a[4]),
        ),
        _ => {
            eprintln!(
                "usage: quantizer_probe prediction NAME STEP L | dead-zone NAME L DZS STEPS \
                 | band-steps NAME L ALPHAS STEPS | refine NAME L MODES STEPS \
                 | contexts NAME STEP L | side NAME STEP L SIDE REFRESH \
                 | layer NAME STEP L K Q | trajpca-plus NAME KS QS \
                 | layer-steps NAME ROT STR SIDE REFRESH L K QS"
            )
        }
    }
}
