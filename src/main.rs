//! `gltf-sac`: compress vertex animations into `EXT_spectral_animation`, decode them back to a
//! standard glTF morph animation, and verify the round trip.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use gltf_sac::container;
use gltf_sac::encode::{EncoderOptions, TrajectoryFit, VertexConversion};
use gltf_sac::input;
use gltf_sac::rate;
use gltf_sac::verify;
use sac_decoder::stream::BasisMode;

mod cli;

#[derive(Parser)]
#[command(
    name = "gltf-sac",
    version,
    about = "Spectral Animation Compression for glTF: compress vertex animations into EXT_spectral_animation",
    long_about = "Compress an animated mesh into a glTF/GLB whose EXT_spectral_animation extension holds \
                  the Spectral Animation Compression stream; the base mesh (frame 0) is an ordinary \
                  primitive, so viewers without the extension show it static.\n\n\
                  Inputs: a glTF asset (in.glb / in.gltf: every animation that deforms a mesh, by skin or \
                  morph targets, is baked and compressed; everything else passes through), an OBJ mesh \
                  with a PC2 or MDD point cache (--mesh REF.obj IN.pc2), or a numbered OBJ sequence \
                  ('frames/mesh_%04d.obj').",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    encode: EncodeArgs,
}

#[derive(Subcommand)]
enum Command {
    /// Decode a compressed file into a standard glTF asset any viewer plays: the source's
    /// nodes, materials and kept channels, every stream as morph targets of its primitive
    /// and a LINEAR weights channel of its node in the animation of its clip's name.
    Decode {
        /// Compressed .glb/.gltf with EXT_spectral_animation.
        input: PathBuf,
        /// Output .glb (or .gltf).
        output: PathBuf,
        /// Decode only this stream (index into the extension's streams); default: all.
        #[arg(long)]
        stream: Option<usize>,
    },
    /// Decode a compressed file, compare every stream with the original frames (KG error,
    /// STED, max/RMS error, bits per vertex per frame, sizes and times) and give a verdict per
    /// stream: exit status 1 when any stream is above a threshold or does not match the source.
    Verify(VerifyArgs),
}

#[derive(Args)]
struct VerifyArgs {
    /// The original: a .glb/.gltf asset (its clips are baked again and compared), a .pc2/.mdd
    /// point cache (with --mesh) or an OBJ sequence pattern.
    original: String,
    /// The compressed .glb/.gltf.
    compressed: PathBuf,
    /// Reference OBJ mesh giving connectivity for a point cache.
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Print one JSON object (one per line and clip) instead of text.
    #[arg(long)]
    json: bool,
    /// A stream fails above this KG error (percent). Default: a stream made by rate control is
    /// held to its request only (extras.rateControl: --max-kg, --max-sted or -q's STED); any
    /// other to KG 5 % and STED 0.06 (above every default conversion in BENCHMARKS.md, worst
    /// KG 3.6 %; 0.06 is the coarsest preset's STED, -q low).
    #[arg(long)]
    max_kg: Option<f64>,
    /// A stream fails above this STED (default: see --max-kg).
    #[arg(long)]
    max_sted: Option<f64>,
    /// A stream fails when a vertex of a frame is farther than this fraction of the bounding
    /// box diagonal from its source (default: a rate-controlled stream's bound,
    /// extras.rateControl.request.maxError; not checked on other streams).
    #[arg(long)]
    max_error: Option<f64>,
}

#[derive(Clone, Copy, ValueEnum)]
enum BasisArg {
    /// The decoder recomputes the basis from the base mesh (zero bits; costs decode time).
    Derived,
    /// The quantized basis is stored in the file (costs bits; fast to open).
    Embedded,
}

#[derive(Clone, Copy, ValueEnum)]
enum TrajectoryFitArg {
    /// The components that remove the most squared displacement (plain trajectory PCA).
    Displacement,
    /// The components that remove the most edge-length error relative to the edges.
    EdgeLength,
}

#[derive(Args)]
struct EncodeArgs {
    /// Input: a .glb / .gltf asset, a .pc2 / .mdd point cache (needs --mesh), or an OBJ sequence
    /// pattern like 'frames/mesh_%04d.obj'.
    input: Option<String>,
    /// Output .glb (or .gltf).
    output: Option<PathBuf>,
    /// Reference OBJ mesh (connectivity and vertex order of the point cache).
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Number of Manifold Harmonics bases l (cut to a spectral gap at or below it).
    #[arg(long, default_value_t = 200)]
    bases: usize,
    /// Quantization step of both function groups (rotation in radians, stretch as strain,
    /// per unit-area-normalised coefficient). Smaller: better quality, more bits.
    #[arg(long)]
    step: Option<f32>,
    /// Step of the rotation group only (overrides --step).
    #[arg(long)]
    rotation_step: Option<f32>,
    /// Step of the stretch group only (overrides --step).
    #[arg(long)]
    stretch_step: Option<f32>,
    /// Face-to-vertex conversion: lsq (least-squares fit, stable; default), average
    /// (area-weighted), seed (the paper's (CᵀC)⁻¹Cᵀ, unstable under truncation).
    #[arg(long, value_enum, default_value_t = VertexConversion::Lsq)]
    vertex_conversion: VertexConversion,
    /// Where the decoder gets the basis.
    #[arg(long, value_enum, default_value_t = BasisArg::Derived)]
    basis: BasisArg,
    /// Every N-th frame is coded against the base mesh instead of the previous frame: bounds
    /// the closed loop's drift and gives seek points (0: never).
    #[arg(long, default_value_t = 10)]
    refresh: u32,
    /// Do not remove each component's per-frame rigid rotation before the log map.
    #[arg(long)]
    keep_rotation: bool,
    /// Residual layer: correct every vertex that strays farther than this fraction of the
    /// bounding-box diagonal from its true position (0: off) [default: 0.03]. With rate
    /// control: the worst-error bound every stream is held to (verify's max error), whatever
    /// the settings chosen; the presets' own bounds are 0.04 (low), 0.02 (medium), 0.01 (high),
    /// the other requests' 0.03.
    #[arg(long)]
    max_error: Option<f64>,
    /// Trajectory residual layer: code what the closed loop leaves as this many principal
    /// error trajectories (0: off). Lowers KG and the largest errors for little rate on
    /// drifting sequences; the decoder adds it to every frame.
    #[arg(long, default_value_t = 0)]
    trajectory_components: usize,
    /// Quantization step of the trajectory residual layer, fraction of the bounding-box diagonal.
    #[arg(long, default_value_t = 1e-3)]
    trajectory_step: f64,
    /// What the trajectory residual layer's components are fitted to: `displacement` (plain
    /// trajectory PCA: lowest KG) or `edge-length` (the edges' relative errors, what STED
    /// measures: lower STED at the same size, higher KG). Rate control picks edge-length for
    /// `--max-sted`, `--bpvf` and the presets, displacement for `--max-kg`.
    #[arg(long, value_enum, default_value_t = TrajectoryFitArg::Displacement)]
    trajectory_fit: TrajectoryFitArg,
    /// Frequency slope α of the coefficient steps: basis function k's step is the group's
    /// step × (1 + k/16)^α, so high frequencies are quantized coarser (lower KG, and as few
    /// or fewer bits, at equal STED). A multiple of 0.25 in [-2, 2]; 0: every basis function
    /// at the same step.
    #[arg(long, default_value = "0", value_parser = parse_slope)]
    frequency_slope: i8,
    /// Coarser rigid side information (each component's rotation and centroid per frame):
    /// their steps may grow to 4^N × the default caps. Pays on assets with many rigid parts at
    /// coarse settings (at equal STED and KG; the parts' frame-to-frame jitter grows). 0 to 3.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=3))]
    side_coarseness: u8,
    /// Frames per second stored in the file (default: the cache's rate, else 30). For glTF
    /// input: the sampling rate of clips whose key times are not uniform or sparser than it
    /// (default 30).
    #[arg(long)]
    fps: Option<f32>,
    /// glTF input: `all` bakes every deforming clip (the format's purpose); `auto` writes the
    /// asset in its source form instead (skins, morph targets and channels as they are,
    /// compressed alike, nothing baked) when that file is smaller than the baked one. Either
    /// way a notice says when the baked file is the larger. The choice is per asset.
    #[arg(long, value_enum, default_value = "all")]
    bake: BakeArg,
    /// glTF input: keep the baked primitives' skins, morph targets and animation channels (the
    /// extension is then additive; viewers without it still play the source animation).
    #[arg(long)]
    keep_source: bool,
    /// glTF input: remove the NORMAL morph targets of baked primitives too; clients then
    /// compute normals from the decoded frames (smaller; by default they are kept and shade
    /// the frames, `normals: "morphTargets"`).
    #[arg(long)]
    computed_normals: bool,
    /// glTF and Alembic input: write the static data (indices, UVs, colours, normals, meshes
    /// not streamed, kept animation) and the base mesh the SAC decoder reads as plain f32 / u32
    /// views instead of EXT_meshopt_compression (a required extension) with 16-bit UVs,
    /// indices and morph weights, 8-bit colours, skin weights and normals
    /// (KHR_mesh_quantization) and 16-bit rotation keys.
    /// For viewers without meshopt support; the streams are raw either way.
    #[arg(long)]
    no_compress: bool,
    /// glTF input: precision of the baked base POSITION (the rest pose) and frames: snapped
    /// before encoding to the grid of EXT_meshopt_compression's exponential filter (one
    /// exponent per axis) with a step of at most 2^-N of its bounding-box diagonal, so it
    /// compresses in integer form; 0 or `--no-compress`: the rest pose's f32 as computed.
    /// Default: 16; with a request or preset, the step is at most 1/64 of its worst-error
    /// bound instead (-q medium, 2 %: 12 bits), at least 10 bits and at most 16. Positions
    /// that are not baked get the same precision: integers (KHR_mesh_quantization, the grid
    /// in the node's translation and scale) where the mesh's nodes are still leaves, else the
    /// exponential filter's grid; 0 keeps them and the nodes as they are.
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=24))]
    position_bits: Option<u32>,
    /// Rate control: pick l, the steps, the refresh interval and the residual threshold so
    /// that STED (as `verify` prints it) lands in [0.9, 1] × this. If SAC cannot reach it on
    /// this sequence, the best file reached is still written and the exit status is 1. glTF
    /// input: every stream (clip × deformed primitive instance) is searched on its own, one
    /// line each; exit status 1 when any stream misses (named by clip and node), the file
    /// holding each stream's closest setting; the request is in the stream's
    /// `extras.rateControl` (the choice too with --record-settings).
    #[arg(long, help_heading = "Rate control", conflicts_with_all = ["max_kg", "bpvf", "quality"])]
    max_sted: Option<f64>,
    /// Rate control: KG error in percent (as `verify` prints it) in [0.9, 1] × this (same
    /// rules as --max-sted).
    #[arg(long, help_heading = "Rate control", conflicts_with_all = ["bpvf", "quality"])]
    max_kg: Option<f64>,
    /// Rate control: bits per vertex per frame within ±10 % of this, at the lowest STED found
    /// (exit status 1, best file written, when no setting lands there).
    #[arg(long, help_heading = "Rate control", conflicts_with = "quality")]
    bpvf: Option<f64>,
    /// Rate control preset: low = STED 0.06 and max error 4 %, medium = STED 0.04 and 2 %,
    /// high = STED 0.025 and 1 %. A preset is best effort: where SAC cannot reach it the best
    /// file reached is written, exit status 0. On dance (201 frames, 7061 vertices) they give
    /// 0.036 / 0.105 / 0.682 bpvf at STED 0.047 / 0.040 / 0.024; on the Khronos Fox (3 clips)
    /// -q medium writes 55 KB (source 163 KB). README.md, "Rate control".
    #[arg(short, long, value_enum, help_heading = "Rate control")]
    quality: Option<Preset>,
    /// Rate control: `fast` solves the step of two families of settings (a trajectory layer
    /// over l = 1, and the spectral code at l with the residual layer at the bound): a few
    /// encodes' time; `exhaustive` searches every setting by coordinate descent (tens to
    /// hundreds of encodes; it does not hold trials to the --max-error bound).
    #[arg(
        long,
        value_enum,
        default_value = "fast",
        help_heading = "Rate control"
    )]
    search: SearchArg,
    /// Rate control: write each stream's chosen settings and achieved figures (l, steps,
    /// layers; bpvf, KG, STED, max error; ≈ 450 bytes a stream) into its
    /// `extras.rateControl`, beside the request that is always there. With them the stream
    /// can be re-encoded exactly.
    #[arg(long, help_heading = "Rate control")]
    record_settings: bool,
    /// Print timings and bit accounting (with rate control: every trial).
    #[arg(short, long)]
    verbose: bool,
    /// Alembic input: refuse meshes whose topology changes over time (by default they are
    /// named in a notice and written as their first sample).
    #[arg(long)]
    strict: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BakeArg {
    All,
    Auto,
}

#[derive(Clone, Copy, ValueEnum)]
enum SearchArg {
    Fast,
    Exhaustive,
}

#[derive(Clone, Copy, ValueEnum)]
enum Preset {
    Low,
    Medium,
    High,
}

impl From<Preset> for rate::Preset {
    fn from(p: Preset) -> Self {
        match p {
            Preset::Low => rate::Preset::Low,
            Preset::Medium => rate::Preset::Medium,
            Preset::High => rate::Preset::High,
        }
    }
}

/// The residual layer's threshold and the worst-error bound when neither a preset nor
/// `--max-error` gives one.
const DEFAULT_MAX_ERROR: f64 = 0.03;

impl EncodeArgs {
    /// The rate-control request, if any, and whether it is a best-effort preset.
    fn request(&self) -> Option<(rate::Request, bool)> {
        use rate::Request;
        if let Some(x) = self.max_sted {
            Some((Request::MaxSted(x), false))
        } else if let Some(x) = self.max_kg {
            Some((Request::MaxKg(x), false))
        } else if let Some(x) = self.bpvf {
            Some((Request::Bpvf(x), false))
        } else {
            self.quality
                .map(|p| (rate::Preset::from(p).request(), true))
        }
    }

    /// Bits of the base POSITION grid (`--position-bits`; see there), 0 for none.
    fn position_bits(&self) -> u32 {
        if self.no_compress {
            return 0;
        }
        let from_bound = |(r, _): (rate::Request, bool)| {
            let bound = self.search_options(&r).max_error_bound?;
            Some(((64.0 / bound).log2().ceil() as u32).clamp(10, 16))
        };
        self.position_bits
            .or_else(|| self.request().and_then(from_bound))
            .unwrap_or(16)
    }

    /// The search options of `request` (from [`Self::request`]): the method, and the
    /// worst-error bound of `--max-error`, else of the preset, else the default.
    fn search_options(&self, request: &rate::Request) -> rate::SearchOptions {
        let bound = self
            .max_error
            .or(self
                .quality
                .map(|p| rate::Preset::from(p).max_error_bound()))
            .unwrap_or(DEFAULT_MAX_ERROR);
        rate::SearchOptions {
            method: match self.search {
                SearchArg::Fast => rate::SearchMethod::Fast,
                SearchArg::Exhaustive => rate::SearchMethod::Exhaustive,
            },
            max_error_bound: (bound > 0.0).then_some(bound),
            ..rate::SearchOptions::for_request(request)
        }
    }
}

/// Create the folder an output file goes into, so `out/x.glb` works in a fresh checkout.
/// Refuse, before any work, an output that is one of the files the run reads or that cannot be
/// replaced (a folder, a device).
fn check_output(output: &std::path::Path, inputs: &[std::path::PathBuf]) -> Result<(), String> {
    let refs: Vec<&std::path::Path> = inputs.iter().map(|p| p.as_path()).collect();
    gltf_sac::output::check_output(output, &refs).map_err(|e| e.to_string())
}

fn ensure_parent(path: &std::path::Path) -> Result<(), String> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => std::fs::create_dir_all(dir)
            .map_err(|e| format!("{}: cannot create folder: {e}", dir.display())),
        _ => Ok(()),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Some(Command::Decode {
            input,
            output,
            stream,
        }) => run_decode(&input, &output, stream),
        Some(Command::Verify(a)) => run_verify(&a),
        None => cli::convert::run_encode(&cli.encode),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            eprintln!("gltf-sac: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn encoder_options(a: &EncodeArgs) -> EncoderOptions {
    let d = EncoderOptions::default();
    EncoderOptions {
        bases: a.bases,
        rotation_step: a.rotation_step.or(a.step).unwrap_or(d.rotation_step),
        stretch_step: a.stretch_step.or(a.step).unwrap_or(d.stretch_step),
        vertex_conversion: a.vertex_conversion,
        basis: match a.basis {
            BasisArg::Derived => BasisMode::Derived,
            BasisArg::Embedded => BasisMode::Embedded,
        },
        refresh_interval: a.refresh,
        remove_rotation: !a.keep_rotation,
        max_error: Some(a.max_error.unwrap_or(DEFAULT_MAX_ERROR)).filter(|&e| e > 0.0),
        trajectory_components: a.trajectory_components,
        trajectory_step: a.trajectory_step,
        trajectory_fit: match a.trajectory_fit {
            TrajectoryFitArg::Displacement => TrajectoryFit::Displacement,
            TrajectoryFitArg::EdgeLength => TrajectoryFit::EdgeLength,
        },
        frequency_slope: a.frequency_slope,
        side_coarseness: a.side_coarseness,
        ..d
    }
}

/// `--frequency-slope`: α as quarters (the stream stores an i8).
fn parse_slope(s: &str) -> Result<i8, String> {
    let a: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    let q = a * 4.0;
    if !(q.abs() <= 8.0 && q == q.round()) {
        return Err(format!("{s}: must be a multiple of 0.25 in [-2, 2]"));
    }
    Ok(q as i8)
}

/// A `.glb` / `.gltf` file name (any case).
fn is_gltf(input: &str) -> bool {
    let l = input.to_ascii_lowercase();
    l.ends_with(".glb") || l.ends_with(".gltf")
}

fn run_decode(
    input: &std::path::Path,
    output: &std::path::Path,
    stream: Option<usize>,
) -> Result<ExitCode, String> {
    check_output(output, &gltf_sac::gltf::asset_files(input)?)?;
    let file = verify::decode_streams(input, stream)?;
    let (json, bin, s) = gltf_sac::decode::decoded_document(&file, stream)
        .map_err(|e| format!("{}: {e}", input.display()))?;
    ensure_parent(output)?;
    container::write_document(
        output,
        &json,
        &bin,
        container::OutputFormat::from_path(output),
    )
    .map_err(|e| e.to_string())?;
    eprintln!(
        "{}: {} stream(s) as {} morph targets in {} animation(s)",
        output.display(),
        s.streams,
        s.targets,
        s.animations
    );
    Ok(ExitCode::SUCCESS)
}

fn run_verify(a: &VerifyArgs) -> Result<ExitCode, String> {
    let file = verify::decode_file(&a.compressed)?;
    if file.clips.is_empty() {
        return Err(format!(
            "{}: no EXT_spectral_animation stream (a file `--bake auto` wrote in its source \
             form has nothing baked to verify; it plays as a plain glTF)",
            a.compressed.display()
        ));
    }
    // one list of original frames per stream, or why the source has none for it
    let originals: Vec<Result<verify::Frames, String>> = if a.mesh.is_none() && is_gltf(&a.original)
    {
        verify::gltf_originals_per_stream(std::path::Path::new(&a.original), &file)?
    } else if a.mesh.is_none() && input::alembic::is_alembic(&a.original) {
        input::alembic::originals(std::path::Path::new(&a.original), &file)?
            .into_iter()
            .map(Ok)
            .collect()
    } else {
        let o = input::load(a.mesh.as_deref(), &a.original).map_err(|e| e.to_string())?;
        vec![Ok(o.frames); file.clips.len()]
    };
    let given = verify::Thresholds {
        max_kg: a.max_kg.unwrap_or(f64::INFINITY),
        max_sted: a.max_sted.unwrap_or(f64::INFINITY),
        max_error: a.max_error,
    };
    let mut failed: Vec<String> = Vec::new();
    // a closed pipe (`| head`) is not an error worth a panic: stop printing, keep the verdict
    let mut out = std::io::stdout().lock();
    for (i, (clip, original)) in file.clips.iter().zip(&originals).enumerate() {
        let name = format!("stream {i} ({:?})", clip.name);
        let report = original
            .as_ref()
            .map_err(|e| e.clone())
            .and_then(|o| verify::report(o, clip, file.file_bytes));
        let r = match report {
            Ok(r) => r,
            Err(e) => {
                // the file does not match this source: a failed stream, not bad input
                let why = format!("does not match {}: {e}", a.original);
                if a.json {
                    let v = serde_json::json!({
                        "stream": i, "clip": clip.name, "verdict": "fail", "reason": why,
                    });
                    let _ = writeln!(out, "{v}");
                } else {
                    let _ = writeln!(out, "{name}: {why}\n  verdict: FAIL (no match)");
                }
                failed.push(format!("{name}: no match"));
                continue;
            }
        };
        let limits = if a.max_kg.is_some() || a.max_sted.is_some() {
            given
        } else {
            let d = verify::default_thresholds(&clip.extras);
            verify::Thresholds {
                max_error: a.max_error.or(d.max_error),
                ..d
            }
        };
        let fails = verify::failures(&r, &limits);
        let why = fails
            .iter()
            .map(|f| f.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        if a.json {
            let mut v = serde_json::to_value(&r).map_err(|e| e.to_string())?;
            v["stream"] = i.into();
            v["verdict"] = if fails.is_empty() { "ok" } else { "fail" }.into();
            v["failures"] = serde_json::to_value(&fails).map_err(|e| e.to_string())?;
            let _ = writeln!(out, "{v}");
        } else {
            let verdict = if fails.is_empty() {
                let mut held = Vec::new();
                if limits.max_kg.is_finite() {
                    held.push(format!("KG <= {} %", limits.max_kg));
                }
                if limits.max_sted.is_finite() {
                    held.push(format!("STED <= {}", limits.max_sted));
                }
                if let Some(m) = limits.max_error {
                    held.push(format!("max error <= {m}"));
                }
                format!("ok ({})", held.join(", "))
            } else {
                format!("FAIL: {why}")
            };
            let _ = writeln!(
                out,
                "{name}: {} frames x {} vertices ({} glTF)\n  bpvf {:.4}  KG {:.4} %  STED {:.5} (spatial {:.5}, temporal {:.5})\n  max error {:.5}  RMS error {:.6} (of the bbox diagonal)\n  stream {} B, base mesh {} B, file {} B\n  decode: open {:.3} s, {:.3} ms/frame\n  verdict: {verdict}",
                r.frames, r.vertices, r.gltf_vertices, r.bpvf, r.kg, r.sted, r.sted_s, r.sted_t, r.max_error, r.rms_error,
                r.stream_bytes, r.base_mesh_bytes, r.file_bytes, r.open_seconds, r.decode_ms_per_frame
            );
        }
        if !fails.is_empty() {
            failed.push(format!("{name}: {why}"));
        }
    }
    if failed.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    eprintln!(
        "gltf-sac verify: {} of {} stream(s) fail: {}",
        failed.len(),
        file.clips.len(),
        failed.join("; ")
    );
    Ok(ExitCode::from(1))
}
