//! The rate–distortion sweep behind `sac-bench`: every codec over a grid of settings on one
//! sequence, measured with [`gltf_sac::metrics`], then Markdown tables, the rate–distortion target
//! comparisons and SVG charts.
//!
//! Rate: bpvf = payload bits / (n·(F−1)) for every codec (SAC: the whole stream; PCA: the
//! whole baseline stream; gltfpack: see [`crate::gltfpack`]). Distortion: KG %, STED (with
//! STED_s, STED_t) and the largest vertex error over the bounding-box diagonal of frame 0.

use crate::gltfpack::Gltfpack;
use crate::shape_pca::ShapePca;
use crate::trajectory_pca::TrajectoryPca;
use crate::BenchError;
use gltf_sac::encode::{encode, EncoderOptions, TrajectoryFit};
use gltf_sac::input::Sequence;
use gltf_sac::metrics::{self, StedTopology};
use gltf_sac::rate::{self, Request, SearchOptions};
use sac_decoder::trajectory::LowerNeighbours;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The codecs compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Codec {
    Sac,
    ShapePca,
    TrajectoryPca,
    Gltfpack,
    /// Trajectory PCA coded like SAC's trajectory layer ([`TrajectoryPca::code_predicted`]):
    /// not one of the compared baselines, shown beside them.
    TrajectoryPcaPredicted,
}

impl Codec {
    pub const ALL: [Codec; 5] = [
        Codec::Sac,
        Codec::ShapePca,
        Codec::TrajectoryPca,
        Codec::Gltfpack,
        Codec::TrajectoryPcaPredicted,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Codec::Sac => "SAC",
            Codec::ShapePca => "shape PCA",
            Codec::TrajectoryPca => "trajectory PCA",
            Codec::Gltfpack => "gltfpack -cc",
            Codec::TrajectoryPcaPredicted => "trajectory PCA + layer coding",
        }
    }
}

/// One measured setting.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Point {
    pub codec: Codec,
    pub setting: String,
    pub bpvf: f64,
    /// Percent.
    pub kg: f64,
    pub sted: f64,
    pub sted_s: f64,
    pub sted_t: f64,
    /// Largest vertex error over the bounding-box diagonal of frame 0.
    pub max_error: f64,
    /// Wall-clock seconds to code (and for gltfpack decode) this point.
    pub seconds: f64,
}

/// All points of one sequence.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SequenceResult {
    pub name: String,
    pub frames: usize,
    pub vertices: usize,
    pub triangles: usize,
    pub points: Vec<Point>,
}

/// The settings grids.
#[derive(Debug, Clone)]
pub struct Grid {
    /// SAC: (l, step for both function groups, trajectory residual components, that layer's
    /// step as a fraction of the diagonal), other options at their defaults; with a trajectory
    /// layer the per-vertex residual layer is off.
    pub sac: Vec<(usize, f32, usize, f64)>,
    /// Each point of `sac` with a trajectory layer is encoded once per fit listed here
    /// (settings of [`TrajectoryFit::EdgeLength`] points end in ` edge`).
    pub sac_fits: Vec<TrajectoryFit>,
    /// SAC again, rate-controlled: what the exhaustive search ([`rate::search`], no
    /// worst-error bound) chooses for each of these requests, decoded and measured like every
    /// other point.
    pub sac_requests: Vec<Request>,
    /// PCA component counts (cut to what each layout allows).
    pub shape_k: Vec<usize>,
    pub trajectory_k: Vec<usize>,
    /// [`Codec::TrajectoryPcaPredicted`]'s component counts (same steps).
    pub trajectory_predicted_k: Vec<usize>,
    /// PCA quantization steps, fractions of the bounding-box diagonal of frame 0.
    pub pca_steps: Vec<f64>,
    /// gltfpack -vp values.
    pub gltfpack_vp: Vec<u32>,
}

impl Grid {
    /// The full sweep (BENCHMARKS.md).
    pub fn full() -> Grid {
        let steps = [1.6e-2, 8e-3, 4e-3, 2e-3, 1e-3, 5e-4];
        // l = 400 for the low-STED end (more bases lower SAC's distortion floor)
        let fine = [(400, 4e-3, 0, 0.0), (400, 1e-3, 0, 0.0)];
        // the trajectory residual layer (the improvements over the baselines): l = 200 at three steps, and
        // l = 100 for the cheap end
        let trajectory = [8, 16, 32]
            .into_iter()
            .flat_map(|k| [8e-3, 4e-3, 2e-3].map(|s| (200, s, k, 1e-3)))
            .chain([
                (100, 8e-3, 16, 1e-3),
                (100, 8e-3, 32, 1e-3),
                (100, 4e-3, 32, 1e-3),
            ])
            // the coarser layer step rate control takes for KG requests
            .chain([
                (100, 1.6e-2, 16, 2e-3),
                (100, 8e-3, 16, 2e-3),
                (100, 8e-3, 24, 2e-3),
            ]);
        Grid {
            sac: [100, 200]
                .iter()
                .flat_map(|&l| steps.iter().map(move |&s| (l, s, 0, 0.0)))
                .chain(fine)
                .chain(trajectory)
                .collect(),
            sac_fits: vec![TrajectoryFit::Displacement, TrajectoryFit::EdgeLength],
            // the targets' distortions, and STED 0.05 so that a sequence whose
            // cheapest point is already below 0.04 still gets a bracket there
            sac_requests: vec![
                Request::MaxSted(0.05),
                Request::MaxSted(0.04),
                Request::MaxSted(0.02),
                Request::MaxKg(1.0),
            ],
            shape_k: vec![4, 8, 16, 32, 64, 128],
            trajectory_k: vec![2, 4, 8, 16, 32, 64, 128],
            trajectory_predicted_k: vec![2, 4, 8, 16, 32, 64, 128],
            pca_steps: vec![4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4, 6e-5],
            gltfpack_vp: (8..=16).collect(),
        }
    }
    /// A few points per codec (CI, tests).
    pub fn quick() -> Grid {
        Grid {
            sac: vec![
                (50, 8e-3, 0, 0.0),
                (50, 2e-3, 0, 0.0),
                (50, 5e-4, 0, 0.0),
                (50, 2e-3, 4, 1e-3),
            ],
            sac_fits: vec![TrajectoryFit::Displacement, TrajectoryFit::EdgeLength],
            sac_requests: Vec::new(),
            shape_k: vec![4, 16],
            trajectory_k: vec![4, 16],
            trajectory_predicted_k: vec![4, 16],
            pca_steps: vec![2e-3, 2.5e-4],
            gltfpack_vp: vec![8, 12, 16],
        }
    }
}

/// Measure every codec of `grid` on `seq`. `gltfpack`: the executable, or None to leave that
/// codec out; its temporary files go under `work` (kept when `SAC_BENCH_KEEP` is set). `log` gets one line per point.
pub fn sweep(
    seq: &Sequence,
    grid: &Grid,
    gltfpack: Option<&Path>,
    work: &Path,
    mut log: impl FnMut(&Point),
) -> Result<SequenceResult, BenchError> {
    let fail = |what: &str, e: &dyn std::fmt::Display| {
        BenchError::Codec(format!("{}: {what}: {e}", seq.name))
    };
    seq.validate().map_err(|e| fail("input", &e))?;
    let frames = &seq.frames;
    let (n, cf) = crate::check(frames)?;
    let topo = StedTopology::new(n, &seq.triangles);
    let diag = metrics::bbox_diagonal(&frames[0]);
    let vf = (n * cf) as f64;
    let mut points = Vec::new();
    let mut push = |codec, setting: String, bits: u64, decoded: &[Vec<[f32; 3]>], t: Instant| {
        let d = metrics::distortion_with(&topo, frames, decoded);
        let p = Point {
            codec,
            setting,
            bpvf: bits as f64 / vf,
            kg: d.kg,
            sted: d.sted,
            sted_s: d.sted_s,
            sted_t: d.sted_t,
            max_error: d.max_error,
            seconds: t.elapsed().as_secs_f64(),
        };
        log(&p);
        points.push(p);
    };
    sac_points(seq, grid, &mut push)?;
    pca_points(seq, grid, diag, &mut push)?;
    if let Some(exe) = gltfpack.filter(|_| !grid.gltfpack_vp.is_empty()) {
        gltfpack_points(seq, grid, exe, work, &mut push)?;
    }
    Ok(SequenceResult {
        name: seq.name.clone(),
        frames: frames.len(),
        vertices: n,
        triangles: seq.triangles.len(),
        points,
    })
}

/// Records one measured point: codec, setting, payload bits, decoded frames, start time.
type Push<'a> = dyn FnMut(Codec, String, u64, &[Vec<[f32; 3]>], Instant) + 'a;

/// SAC at the grid's fixed settings, then rate-controlled at its requests.
fn sac_points(seq: &Sequence, grid: &Grid, push: &mut Push) -> Result<(), BenchError> {
    let fail = |what: &str, e: &dyn std::fmt::Display| {
        BenchError::Codec(format!("{}: {what}: {e}", seq.name))
    };
    let frames = &seq.frames;
    let plain = [TrajectoryFit::Displacement];
    for &(l, s, k, q) in &grid.sac {
        for &fit in if k > 0 {
            &grid.sac_fits[..]
        } else {
            &plain[..]
        } {
            let t = Instant::now();
            let d = EncoderOptions::default();
            let o = EncoderOptions {
                bases: l,
                rotation_step: s,
                stretch_step: s,
                trajectory_components: k,
                trajectory_step: if k > 0 { q } else { d.trajectory_step },
                trajectory_fit: fit,
                max_error: if k > 0 { None } else { d.max_error },
                ..d
            };
            let enc = encode(seq, &o, |_, _| {}).map_err(|e| fail("SAC encoder", &e))?;
            let bits = enc.bytes.len() as u64 * 8;
            let edge = if fit == TrajectoryFit::EdgeLength {
                " edge"
            } else {
                ""
            };
            push(
                Codec::Sac,
                if k > 0 {
                    format!("l={} step={s:e} traj={k}@{q:e}{edge}", enc.bases)
                } else {
                    format!("l={} step={s:e}", enc.bases)
                },
                bits,
                &enc.restored,
                t,
            );
        }
    }
    for &req in &grid.sac_requests {
        let t = Instant::now();
        let rc = rate::search(
            seq,
            req,
            &EncoderOptions::default(),
            // the rate–distortion curves show the lowest rate SAC reaches at a figure: the
            // exhaustive search, without a worst-error bound
            &SearchOptions {
                method: rate::SearchMethod::Exhaustive,
                max_error_bound: None,
                ..SearchOptions::for_request(&req)
            },
            |_| {},
        )
        .map_err(|e| fail("rate control", &e))?;
        // measured on the decoder's output like the other points (the search's own figures
        // come from the encoder's restored frames, which rate_bench shows are the same)
        let decoded =
            sac_decoder::stream::Decoder::from_parts(&rc.encoded.bytes, &frames[0], &seq.triangles)
                .and_then(|mut d| d.decode_all())
                .map_err(|e| fail("rate-controlled stream", &e))?;
        push(
            Codec::Sac,
            format!(
                "rate control {} {}: {}",
                req.name(),
                req.value(),
                rc.trial().settings()
            ),
            rc.encoded.bytes.len() as u64 * 8,
            &decoded,
            t,
        );
    }
    Ok(())
}

/// Shape-space PCA, trajectory PCA, and trajectory PCA with SAC's layer coding.
fn pca_points(seq: &Sequence, grid: &Grid, diag: f64, push: &mut Push) -> Result<(), BenchError> {
    let frames = &seq.frames;
    if !grid.shape_k.is_empty() {
        let pca = ShapePca::fit(frames)?;
        for &k in grid.shape_k.iter().filter(|&&k| k <= pca.max_components()) {
            for &q in &grid.pca_steps {
                let t = Instant::now();
                let (c, _) = pca.code(k, q * diag)?;
                push(
                    Codec::ShapePca,
                    format!("k={k} q={q:e}"),
                    c.bits,
                    &c.frames,
                    t,
                );
            }
        }
    }
    if !grid.trajectory_k.is_empty() || !grid.trajectory_predicted_k.is_empty() {
        let pca = TrajectoryPca::fit(frames)?;
        let neighbours = LowerNeighbours::new(frames[0].len(), &seq.triangles);
        for (codec, ks) in [
            (Codec::TrajectoryPca, &grid.trajectory_k),
            (Codec::TrajectoryPcaPredicted, &grid.trajectory_predicted_k),
        ] {
            for &k in ks.iter().filter(|&&k| k <= pca.max_components()) {
                for &q in &grid.pca_steps {
                    let t = Instant::now();
                    let c = if codec == Codec::TrajectoryPca {
                        pca.code(k, q * diag)?.0
                    } else {
                        pca.code_predicted(k, q * diag, &neighbours)?
                    };
                    push(codec, format!("k={k} q={q:e}"), c.bits, &c.frames, t);
                }
            }
        }
    }
    Ok(())
}

/// gltfpack at the grid's `-vp` settings, its files under `work`.
fn gltfpack_points(
    seq: &Sequence,
    grid: &Grid,
    exe: &Path,
    work: &Path,
    push: &mut Push,
) -> Result<(), BenchError> {
    let frames = &seq.frames;
    let dir = work.join(format!("gltfpack-{}", seq.name));
    let g = Gltfpack::new(exe, &dir, frames, &seq.triangles, seq.fps.unwrap_or(30.0))?;
    for &vp in &grid.gltfpack_vp {
        let t = Instant::now();
        let c = g.code(vp)?;
        push(
            Codec::Gltfpack,
            format!("-vp {vp} ({} B − {} B base)", c.file_bytes, c.base_bytes),
            c.coded.bits,
            &c.coded.frames,
            t,
        );
    }
    // kept for inspection (tools/gltfpack_cc_check.mjs) when asked
    if std::env::var_os("SAC_BENCH_KEEP").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    Ok(())
}

/// Which distortion a curve plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Measure {
    Kg,
    Sted,
}

impl Measure {
    pub fn of(self, p: &Point) -> f64 {
        match self {
            Measure::Kg => p.kg,
            Measure::Sted => p.sted,
        }
    }
    pub fn label(self) -> &'static str {
        match self {
            Measure::Kg => "KG error (%)",
            Measure::Sted => "STED",
        }
    }
}

/// The lower-left front of one codec's points: sorted by rate, each point lower in `m` than
/// every cheaper one. (bpvf, distortion) pairs.
pub fn front(points: &[Point], codec: Codec, m: Measure) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.codec == codec && m.of(p).is_finite() && p.bpvf > 0.0)
        .map(|p| (p.bpvf, m.of(p)))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for p in v {
        if out.last().is_none_or(|l| p.1 < l.1) {
            out.push(p);
        }
    }
    out
}

/// Rate at distortion `target` on a front.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RateAt {
    /// Interpolated between two measured points (log rate linear in log distortion).
    Interpolated(f64),
    /// Even the cheapest measured point is below the target: the rate is at most this.
    AtMost(f64),
    /// No measured point reaches the target (the lowest distortion measured).
    Unreached(f64),
}

impl RateAt {
    pub fn value(self) -> Option<f64> {
        match self {
            RateAt::Interpolated(r) | RateAt::AtMost(r) => Some(r),
            RateAt::Unreached(_) => None,
        }
    }
    pub fn show(self) -> String {
        match self {
            RateAt::Interpolated(r) => format!("{r:.3}"),
            RateAt::AtMost(r) => format!("≤ {r:.3}"),
            RateAt::Unreached(d) => format!("not reached (best {d:.4})"),
        }
    }
}

/// Interpolate a front at distortion `target`; None for an empty front.
pub fn rate_at(front: &[(f64, f64)], target: f64) -> Option<RateAt> {
    let first = front.first()?;
    if first.1 <= target {
        return Some(RateAt::AtMost(first.0));
    }
    for w in front.windows(2) {
        let ((r1, d1), (r2, d2)) = (w[0], w[1]);
        if d2 <= target {
            let u = (d1.ln() - target.ln()) / (d1.ln() - d2.ln());
            return Some(RateAt::Interpolated(
                (r1.ln() + u * (r2.ln() - r1.ln())).exp(),
            ));
        }
    }
    Some(RateAt::Unreached(front.last()?.1))
}

/// The Markdown table of one sequence's points: all of them (`all` true; points on the codec's
/// bpvf–STED front in bold), or a short one: per codec its bpvf–STED front, thinned to points
/// at least 10 % below the previous one in STED.
pub fn markdown_table(r: &SequenceResult, all: bool) -> String {
    let mut s = format!(
        "### {}: {} frames, {} vertices, {} triangles\n\n",
        r.name, r.frames, r.vertices, r.triangles
    );
    s += "| codec | setting | bpvf | KG % | STED | STED_s | STED_t | max err | s |\n";
    s += "|---|---|---|---|---|---|---|---|---|\n";
    for c in Codec::ALL {
        let fs = front(&r.points, c, Measure::Sted);
        let mut sorted: Vec<&Point> = r.points.iter().filter(|p| p.codec == c).collect();
        if !all {
            sorted.sort_by(|a, b| a.bpvf.total_cmp(&b.bpvf));
        }
        let mut last = f64::INFINITY;
        for p in sorted {
            let on = fs.iter().any(|&(b, d)| b == p.bpvf && d == p.sted);
            if !all {
                if !on || p.sted > 0.9 * last {
                    continue;
                }
                last = p.sted;
            }
            let b = if on && all { "**" } else { "" };
            s += &format!(
                "| {} | {} | {b}{:.3}{b} | {:.3} | {b}{:.4}{b} | {:.4} | {:.4} | {:.4} | {:.1} |\n",
                c.name(),
                p.setting,
                p.bpvf,
                p.kg,
                p.sted,
                p.sted_s,
                p.sted_t,
                p.max_error,
                p.seconds
            );
        }
    }
    s
}

/// The rate–distortion targets on one sequence: at STED 0.04 and 0.02 SAC ≤ 0.5 × the lowest
/// baseline; at KG 1 % SAC ≤ trajectory PCA. Markdown rows
/// `| sequence | target | SAC | reference | met |`.
pub fn target_rows(r: &SequenceResult) -> String {
    let mut s = String::new();
    let sac = |m| front(&r.points, Codec::Sac, m);
    for target in [0.04, 0.02] {
        let mine = rate_at(&sac(Measure::Sted), target);
        // bounds on the lowest baseline rate: an interpolated rate is exact, an "at most" one
        // only bounds it from above, a codec that never gets there does not count
        let (mut lo, mut hi) = (f64::INFINITY, f64::INFINITY);
        let mut shown = Vec::new();
        for c in [Codec::ShapePca, Codec::TrajectoryPca, Codec::Gltfpack] {
            if let Some(x) = rate_at(&front(&r.points, c, Measure::Sted), target) {
                shown.push(format!("{} {}", c.name(), x.show()));
                let (l, h) = bounds(x);
                lo = lo.min(l);
                hi = hi.min(h);
            }
        }
        let verdict = if hi.is_infinite() {
            "no baseline reaches it".into()
        } else {
            verdict(mine, (0.5 * lo, 0.5 * hi))
        };
        s += &format!(
            "| {} | STED {target}: ≤ 0.5 × lowest baseline | {} | {} | {verdict} | {} |\n",
            r.name,
            mine.map_or("—".into(), |m| m.show()),
            shown.join("; "),
            against_layer_coding(r, mine, Measure::Sted, target)
        );
    }
    let mine = rate_at(&sac(Measure::Kg), 1.0);
    let traj = rate_at(&front(&r.points, Codec::TrajectoryPca, Measure::Kg), 1.0);
    let verdict = match traj.map(bounds) {
        Some((l, h)) if h.is_finite() => verdict(mine, (l, h)),
        _ => "trajectory PCA does not reach it".into(),
    };
    s += &format!(
        "| {} | KG 1 %: ≤ trajectory PCA | {} | trajectory PCA {} | {verdict} | {} |\n",
        r.name,
        mine.map_or("—".into(), |m| m.show()),
        traj.map_or("—".into(), |t| t.show()),
        against_layer_coding(r, mine, Measure::Kg, 1.0)
    );
    s
}

/// The last column of [`target_rows`]: [`Codec::TrajectoryPcaPredicted`]'s rate at the same
/// distortion and SAC's as a multiple of it ("—" when either is unknown).
fn against_layer_coding(
    r: &SequenceResult,
    mine: Option<RateAt>,
    m: Measure,
    target: f64,
) -> String {
    let Some(theirs) = rate_at(&front(&r.points, Codec::TrajectoryPcaPredicted, m), target) else {
        return "—".into();
    };
    let ratio = match (mine.map(bounds), bounds(theirs)) {
        (Some((ml, mh)), (tl, th)) if mh.is_finite() && th.is_finite() => {
            if (ml, tl) == (mh, th) {
                format!(": SAC {:.2} ×", mh / th)
            } else {
                String::new()
            }
        }
        _ => String::new(),
    };
    format!("{}{ratio}", theirs.show())
}

/// (lower, upper) bound of a rate read off a front.
fn bounds(x: RateAt) -> (f64, f64) {
    match x {
        RateAt::Interpolated(v) => (v, v),
        RateAt::AtMost(v) => (0.0, v),
        RateAt::Unreached(_) => (f64::INFINITY, f64::INFINITY),
    }
}

/// SAC's rate against a limit known within (lo, hi).
fn verdict(mine: Option<RateAt>, (lo, hi): (f64, f64)) -> String {
    let Some((m_lo, m_hi)) = mine.map(bounds).filter(|b| b.1.is_finite()) else {
        return "**not met** (SAC does not reach it)".into();
    };
    if m_hi <= lo {
        format!("met ({:.2} × the limit)", m_hi / lo)
    } else if m_lo > hi {
        format!("**not met** ({:.2} × the limit)", m_lo / hi)
    } else {
        "undetermined (the sweep does not bracket it)".into()
    }
}

/// The Markdown report of several sequences: the targets, then per sequence the short table
/// of [`markdown_table`] (`all_points`: every point).
pub fn markdown(results: &[SequenceResult], all_points: bool) -> String {
    let mut s = String::from("#### Targets\n\n");
    s += "| sequence | target | SAC bpvf | baselines' bpvf at the same distortion | | trajectory PCA + layer coding (not a compared baseline) |\n";
    s += "|---|---|---|---|---|---|\n";
    for r in results {
        s += &target_rows(r);
    }
    s += if all_points {
        "\n#### All points (bold: on the codec's bpvf–STED front)\n\n"
    } else {
        "\n#### Each codec's bpvf–STED front (points ≥ 10 % apart in STED; every point: docs/rd-all.md)\n\n"
    };
    for r in results {
        s += &markdown_table(r, all_points);
        s += "\n";
    }
    s
}

/// Write `<out>/<name>-<kg|sted>.svg`: every codec's points and front on log–log axes, dashed
/// lines at the target levels (KG 1 %; STED 0.02 and 0.04).
pub fn write_charts(r: &SequenceResult, out: &Path) -> Result<Vec<PathBuf>, BenchError> {
    use plotters::prelude::*;
    std::fs::create_dir_all(out).map_err(BenchError::io(out))?;
    let mut written = Vec::new();
    for (m, tag) in [(Measure::Kg, "kg"), (Measure::Sted, "sted")] {
        let path = out.join(format!("{}-{tag}.svg", r.name));
        let pts: Vec<&Point> = r
            .points
            .iter()
            .filter(|p| p.bpvf > 0.0 && m.of(p) > 0.0 && m.of(p).is_finite())
            .collect();
        if pts.is_empty() {
            continue;
        }
        let (x0, x1) = range(pts.iter().map(|p| p.bpvf));
        let (y0, y1) = range(pts.iter().map(|p| m.of(p)));
        let e = |e: &dyn std::fmt::Display| BenchError::Chart(format!("{}: {e}", path.display()));
        {
            let root = SVGBackend::new(&path, (720, 480)).into_drawing_area();
            root.fill(&WHITE).map_err(|x| e(&x))?;
            let mut chart = ChartBuilder::on(&root)
                .caption(
                    format!("{}: rate vs {}", r.name, m.label()),
                    ("sans-serif", 20),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .x_desc("bits per vertex per frame")
                .y_desc(m.label())
                .draw()
                .map_err(|x| e(&x))?;
            // the target levels, where they fall inside the plot
            let levels: &[f64] = match m {
                Measure::Kg => &[1.0],
                Measure::Sted => &[0.02, 0.04],
            };
            for &y in levels.iter().filter(|&&y| y > y0 && y < y1) {
                chart
                    .draw_series(DashedLineSeries::new(
                        [(x0, y), (x1, y)],
                        6,
                        4,
                        BLACK.mix(0.4).stroke_width(1),
                    ))
                    .map_err(|x| e(&x))?;
            }
            let colours = [RED, BLUE, GREEN, MAGENTA, CYAN];
            for (c, colour) in Codec::ALL.into_iter().zip(colours) {
                let f = front(&r.points, c, m);
                if f.is_empty() {
                    continue;
                }
                chart
                    .draw_series(LineSeries::new(f.clone(), colour.stroke_width(2)))
                    .map_err(|x| e(&x))?
                    .label(c.name())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                chart
                    .draw_series(
                        pts.iter()
                            .filter(|p| p.codec == c)
                            .map(|p| Circle::new((p.bpvf, m.of(p)), 3, colour.filled())),
                    )
                    .map_err(|x| e(&x))?;
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(|x| e(&x))?;
            root.present().map_err(|x| e(&x))?;
        }
        written.push(path);
    }
    Ok(written)
}

/// Log-axis range with some margin.
fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    (lo / 1.3, hi * 1.3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_on_a_front() {
        let f = [(1.0, 0.1), (4.0, 0.01)];
        assert_eq!(rate_at(&f, 0.2), Some(RateAt::AtMost(1.0)));
        assert_eq!(rate_at(&f, 0.005), Some(RateAt::Unreached(0.01)));
        // log–log: halfway in log distortion is halfway in log rate
        let RateAt::Interpolated(r) = rate_at(&f, 0.001f64.sqrt()).unwrap() else {
            panic!()
        };
        assert!((r - 2.0).abs() < 1e-9, "{r}");
        assert_eq!(rate_at(&[], 1.0), None);
    }

    #[test]
    fn verdicts_only_from_bracketed_rates() {
        use RateAt::*;
        assert!(verdict(Some(Interpolated(1.0)), (3.0, 3.0)).starts_with("met"));
        assert!(verdict(Some(AtMost(1.0)), (3.0, 3.0)).starts_with("met"));
        assert!(verdict(Some(Interpolated(4.0)), (3.0, 3.0)).starts_with("**not met**"));
        assert!(verdict(Some(Interpolated(4.0)), (0.0, 3.0)).starts_with("**not met**"));
        assert!(verdict(Some(AtMost(4.0)), (3.0, 3.0)).starts_with("undetermined"));
        assert!(verdict(Some(Interpolated(1.0)), (0.0, 3.0)).starts_with("undetermined"));
        assert!(verdict(Some(Unreached(0.1)), (3.0, 3.0)).contains("does not reach"));
        assert!(verdict(None, (3.0, 3.0)).contains("does not reach"));
    }
}
