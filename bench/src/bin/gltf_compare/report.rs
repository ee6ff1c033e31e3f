//! The tables and charts of the comparison.

use super::{AssetResult, Point, Setting};

/// The largest worst-vertex error a gltf-sac file may have to stand against gltfpack (1 % of
/// the diagonal: gltfpack's -vp 10 / 11 stay far below it).
pub const MAX_ERROR: f64 = 0.01;

/// The gltfpack settings the summary compares with.
const COMPARED: [u32; 2] = [10, 11];

fn short(s: &Setting) -> String {
    match s {
        Setting::Gltfpack(vp, false) => format!("-vp {vp}"),
        Setting::Gltfpack(vp, true) => format!("-af 0 -vp {vp}"),
        Setting::Sac(l, _) => l
            .replace(" --max-error 0.01", "")
            .replace("--max-sted", "STED"),
    }
}

/// The smallest gltf-sac file at STED ≤ `sted` and max error ≤ [`MAX_ERROR`].
fn best_at(r: &AssetResult, sted: f64) -> Option<&Point> {
    r.points
        .iter()
        .filter(|p| matches!(p.setting, Setting::Sac(..)))
        .filter(|p| p.worst.sted <= sted && p.worst.max_error <= MAX_ERROR)
        .min_by_key(|p| p.bytes)
}

/// The gltf-sac file nearest to qualifying: the lowest STED within the max error, else the
/// lowest max error.
fn closest(r: &AssetResult) -> Option<&Point> {
    let sac = || {
        r.points
            .iter()
            .filter(|p| matches!(p.setting, Setting::Sac(..)))
    };
    sac()
        .filter(|p| p.worst.max_error <= MAX_ERROR)
        .min_by(|a, b| a.worst.sted.total_cmp(&b.worst.sted))
        .or_else(|| sac().min_by(|a, b| a.worst.max_error.total_cmp(&b.worst.max_error)))
}

fn pack(r: &AssetResult, vp: u32, keys: bool) -> Option<&Point> {
    r.points
        .iter()
        .find(|p| matches!(p.setting, Setting::Gltfpack(v, k) if v == vp && k == keys))
}

/// The BENCHMARKS.md table: per asset gltfpack -vp 10 and 11 beside the smallest gltf-sac
/// file at no higher STED within 1 % max error; a closing line counts the target's cases.
/// `keys`: against `-cc -af 0` (the source's keys kept) instead of `-cc`.
pub fn summary(results: &[AssetResult], keys: bool) -> String {
    let af = if keys { "-af 0 " } else { "" };
    let mut s = String::from("| asset |");
    for vp in COMPARED {
        s += &format!(" {af}-vp {vp} bytes | STED | max err | gltf-sac at ≤ STED, ≤ 1 % | bytes | STED | max err | ratio |");
    }
    s += "\n|---|";
    s += &"---|".repeat(8 * COMPARED.len());
    s += "\n";
    let (mut cases, mut met) = (0, 0);
    for r in results {
        s += &format!("| {} |", r.name);
        for vp in COMPARED {
            let Some(g) = pack(r, vp, keys) else {
                s += " failed | | | | | | | |";
                continue;
            };
            let in_range = (0.02..=0.05).contains(&g.worst.sted);
            s += &format!(
                " {} | {:.4} | {:.2} % |",
                g.bytes,
                g.worst.sted,
                100.0 * g.worst.max_error
            );
            let ratio = match best_at(r, g.worst.sted) {
                Some(b) => {
                    let ratio = b.bytes as f64 / g.bytes as f64;
                    s += &format!(
                        " {} | {} | {:.4} | {:.2} % | {:.2} |",
                        short(&b.setting),
                        b.bytes,
                        b.worst.sted,
                        100.0 * b.worst.max_error,
                        ratio
                    );
                    Some(ratio)
                }
                None => {
                    s += &match closest(r) {
                        Some(c) => format!(
                            " none (closest: {}) | {} | {:.4} | {:.2} % | — |",
                            short(&c.setting),
                            c.bytes,
                            c.worst.sted,
                            100.0 * c.worst.max_error
                        ),
                        None => " none | | | | — |".into(),
                    };
                    None
                }
            };
            if in_range {
                cases += 1;
                met += usize::from(ratio.is_some_and(|x| x <= 1.0));
            }
        }
        s += "\n";
    }
    s += &format!(
        "\nWhere gltfpack -cc {af}-vp 10 / 11 lands at STED 0.02–0.05: gltf-sac no larger at ≤ its STED \
         and ≤ 1 % max error in {met} of {cases} cases (ratio = gltf-sac bytes / gltfpack bytes).\n"
    );
    s
}

/// Every point of every asset (docs/gltf-compare.md).
pub fn full(results: &[AssetResult], skipped: &[String]) -> String {
    let mut s = String::new();
    for r in results {
        let check = match &r.self_check {
            Ok(d) => format!("STED {:.1e}, max err {:.1e}", d.sted, d.max_error),
            Err(e) => format!("failed: {e}"),
        };
        s += &format!(
            "### {}\n\n{} source bytes; {} welded vertices; {} clip(s), {} played times; {:.0} s; \
             the source measured as its own output: {check}\n\n",
            r.name, r.source_bytes, r.vertices, r.clips, r.frames, r.seconds
        );
        s += "| tool | setting | bytes | STED | STED_s | STED_t | KG % | max err % | worst clip (STED) | note |\n";
        s += "|---|---|---|---|---|---|---|---|---|---|\n";
        for p in &r.points {
            let worst_clip = p
                .clips
                .iter()
                .max_by(|a, b| a.distortion.sted.total_cmp(&b.distortion.sted))
                .map_or("", |c| c.clip.as_str());
            let d = &p.worst;
            s += &format!(
                "| {} | `{}` | {} | {:.4} | {:.4} | {:.2} | {:.3} | {:.3} | {} | {} |\n",
                p.setting.tool(),
                p.setting.label(),
                p.bytes,
                d.sted,
                d.sted_s,
                d.sted_t,
                d.kg,
                100.0 * d.max_error,
                if p.clips.len() > 1 { worst_clip } else { "" },
                p.note.replace('|', "/")
            );
        }
        for f in &r.failures {
            s += &format!("\nFAILED: {}\n", f.replace('|', "/"));
        }
        s += "\n";
    }
    if !skipped.is_empty() {
        s += &format!(
            "No animation deforms a mesh (not compared): {}.\n",
            skipped.join(", ")
        );
    }
    s
}

/// docs/gltf-compare.md.
pub fn document(summary: &str, keys: &str, full: &str) -> String {
    format!(
        "# glTF assets: gltf-sac against gltfpack -cc at equal STED\n\n\
         Written by `cargo run --release -p sac-bench --bin gltf_compare -- --docs docs` \
         (bench/src/bin/gltf_compare/; summary in BENCHMARKS.md, \"glTF assets against gltfpack \
         at equal STED\"). Each source and each output are played in three.js \
         (tools/gltf_compare_play.mjs: GLTFLoader + AnimationMixer in Node; MeshoptDecoder; \
         gltf-sac's files through the SpectralAnimationPlugin with its default options) at each \
         clip's key times (`bake::frame_times`: the keys when uniform, else about 30 per second; \
         each 20 µs late so that a STEP track's float32 key cannot round to the previous frame). \
         The reference is the source's own poses on its welded mesh (`gltf_sac::bake::weld`: the \
         instances gltf-sac bakes, one vertex per class of glTF vertices the source moves as one \
         point); each welded vertex is matched to the output vertex (any mesh) whose trajectory \
         over all clips' played times is nearest, and STED, KG and max error are \
         `gltf_sac::metrics` per clip. An asset's figure is its worst clip's, each figure its own \
         worst; max err in percent of the clip's first-pose bounding-box diagonal. \
         \"Closest\": where no gltf-sac file qualifies, the one of lowest STED within 1 %, else \
         of lowest max error. Charts: `gltf-compare-<asset>.svg`.\n\n\
         ## Against gltfpack -cc\n\n{summary}\n\
         ## Against gltfpack -cc -af 0 (the source's keys kept)\n\n{keys}\n## Every point\n\n{full}"
    )
}

/// docs/gltf-compare-<asset>.svg: file bytes against STED (log), both tools' points.
pub fn chart(r: &AssetResult, path: &std::path::Path) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |x: &dyn std::fmt::Display| format!("{}: {x}", path.display());
    let floor = r
        .points
        .iter()
        .map(|p| p.worst.sted)
        .filter(|&x| x > 0.0)
        .fold(f64::INFINITY, f64::min);
    if !floor.is_finite() {
        return Err(e(&"no point with STED > 0"));
    }
    let x = |p: &Point| p.worst.sted.max(floor);
    let (x0, x1) = r.points.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(x(p)), b.max(x(p)))
    });
    let y1 = r.points.iter().map(|p| p.bytes).max().unwrap_or(1) as f64 * 1.15;
    let root = SVGBackend::new(path, (760, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("{}: file bytes vs STED", r.name),
            ("sans-serif", 20),
        )
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d((x0 / 1.5..x1 * 1.5).log_scale(), 0.0..y1)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("STED (worst clip, welded source mesh)")
        .y_desc("file bytes")
        .y_label_formatter(&|y| format!("{y:.0}"))
        .x_label_formatter(&|x| format!("{x}"))
        .light_line_style(WHITE)
        .draw()
        .map_err(|x| e(&x))?;
    for (tool, colour) in [("gltfpack", RED), ("gltf-sac", BLUE)] {
        let mut pts: Vec<&Point> = r
            .points
            .iter()
            .filter(|p| p.setting.tool() == tool)
            .collect();
        pts.sort_by(|a, b| x(a).total_cmp(&x(b)));
        let label = |p: &Point| {
            let bad = p.worst.max_error > MAX_ERROR && tool == "gltf-sac";
            format!("{}{}", short(&p.setting), if bad { " (>1 %)" } else { "" })
        };
        chart
            .draw_series(pts.iter().map(|p| {
                EmptyElement::at((x(p), p.bytes as f64))
                    + Circle::new((0, 0), 4, colour.filled())
                    + Text::new(label(p), (6, -12), ("sans-serif", 11).into_font())
            }))
            .map_err(|x| e(&x))?
            .label(format!(
                "{tool}{}",
                if tool == "gltfpack" { " -cc" } else { "" }
            ))
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, colour.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}
