//! The conversion commands: a glTF asset, or a point cache / OBJ sequence, to a file with
//! `EXT_spectral_animation`.

use std::path::Path;
use std::process::ExitCode;

use gltf_sac::container::{self, StreamRecord};
use gltf_sac::encode;
use gltf_sac::input;

use super::report::{progress_bar, rate_controlled, report_rate, request_met, trial_line};
use crate::{check_output, encoder_options, ensure_parent, is_gltf, BakeArg, EncodeArgs};

/// The `-v` lines of EXT_meshopt_compression packing: coded and raw bytes, quantized accessors.
fn report_packing(r: &gltf_sac::gltf::meshopt::PackReport) {
    if let Some(why) = &r.skipped {
        eprintln!("  EXT_meshopt_compression: not applied ({why})");
        return;
    }
    eprintln!(
        "  EXT_meshopt_compression: {} views {} -> {} bytes; raw: {} bytes in {} stream views, {} other",
        r.coded_views,
        r.coded_source_bytes,
        r.coded_bytes,
        r.decoder_bytes,
        r.decoder_views,
        r.other_raw_bytes
    );
    if r.reordered > 0 {
        eprintln!(
            "  EXT_meshopt_compression: {} kept primitive(s) in vertex-cache order",
            r.reordered
        );
    }
    for q in &r.quantized {
        eprintln!(
            "  accessor {} ({}): {} -> {} bytes, {}-bit, max error {:.2e}",
            q.accessor, q.what, q.bytes_before, q.bytes_after, q.bits, q.max_error
        );
    }
}

/// Convert a glTF asset: bake, encode every stream (with rate control on a request), write
/// OUT, print one summary line (and per-stream lines with `-v`). Exit status 1 when a request
/// (not a preset) is missed by any stream.
fn run_convert_gltf(a: &EncodeArgs, input: &Path, output: &Path) -> Result<ExitCode, String> {
    use gltf_sac::convert::{self, ConvertOptions, RateOptions};
    let fps = a.fps.unwrap_or(30.0) as f64;
    // an Alembic archive (input::alembic) goes the same way, without a glTF document
    let abc = input::alembic::is_alembic(&input.to_string_lossy());
    let doc = match abc {
        true => None,
        false => Some(gltf_sac::bake::Document::open(input).map_err(|e| e.to_string())?),
    };
    let files = doc.as_ref().map_or_else(
        || vec![input.to_path_buf()],
        |d| gltf_sac::gltf::referenced_files(input, &d.json),
    );
    check_output(output, &files)?;
    let request = a.request();
    let opts = ConvertOptions {
        bake: convert::conversion_bake_options(fps),
        encoder: encoder_options(a),
        keep_source: a.keep_source,
        normal_targets: !a.computed_normals,
        position_bits: Some(a.position_bits()).filter(|&b| b > 0),
        meshopt_triangles: !a.no_compress,
        rate: request.map(|(r, _)| RateOptions {
            request: r,
            search: a.search_options(&r),
            record: a.record_settings,
        }),
    };
    let best_effort = request.is_some_and(|r| r.1);
    let t0 = std::time::Instant::now();
    let mut shown = ProgressShown::new(a.verbose, best_effort);
    let out = match &doc {
        None => {
            let o = input::alembic::AlembicOptions {
                encoder: opts.encoder.clone(),
                rate: opts.rate.clone(),
                strict: a.strict,
                fps: a.fps.map(f64::from),
            };
            input::alembic::convert_with(input, &o, |p| shown.show(p))?
        }
        Some(doc) => convert::convert_with(doc, input.parent(), &opts, |p| shown.show(p))
            .map_err(|e| format!("{}: {e}", input.display()))?,
    };
    shown.finish();
    for n in &out.notices {
        eprintln!("gltf-sac: notice: {n}");
    }
    ensure_parent(output)?;
    let format = container::OutputFormat::from_path(output);
    let pack = gltf_sac::gltf::meshopt::PackOptions {
        position_bits: Some(a.position_bits()).filter(|&b| b > 0),
    };
    let compress = |json: &serde_json::Value, bin: &[u8]| {
        let (mut json, bin, report) = match a.no_compress {
            true => (json.clone(), bin.to_vec(), None),
            false => gltf_sac::gltf::meshopt::compress_with(json, bin, &pack)
                .map(|(j, b, r)| (j, b, Some(r)))
                .map_err(|e| format!("{}: EXT_meshopt_compression: {e}", output.display()))?,
        };
        gltf_sac::gltf::compact::strip_defaults(&mut json);
        gltf_sac::gltf::compact::shorten_floats(&mut json);
        Ok::<_, String>((json, bin, report))
    };
    let (mut json, mut bin, mut report) = compress(&out.json, &out.bin)?;
    // the asset with nothing baked, compressed alike: what baking is weighed against (with
    // --keep-source the baked file holds the source form too)
    let mut kept = false;
    if let Some(doc) = doc.as_ref().filter(|_| !a.keep_source) {
        let (sj, sb) = convert::source_form(doc, input.parent(), &opts)?;
        let (sj, sb, sr) = compress(&sj, &sb)?;
        let size = |j: &serde_json::Value, b: &[u8]| {
            container::encode_glb(j, b).map_or(usize::MAX, |g| g.len())
        };
        let (baked, source) = (size(&json, &bin), size(&sj, &sb));
        if source < baked {
            kept = a.bake == BakeArg::Auto;
            let what = match kept {
                true => "every clip is kept in its source form",
                false => "--bake auto keeps every clip in its source form",
            };
            eprintln!(
                "gltf-sac: notice: the baked file ({baked} bytes) is larger than the asset in its \
                 source form ({source} bytes, compressed alike, nothing baked): {what}"
            );
            if kept {
                (json, bin, report) = (sj, sb, sr);
            }
        }
    }
    if let Some(r) = report.as_ref().filter(|_| a.verbose) {
        report_packing(r);
    }
    container::write_document(output, &json, &bin, format).map_err(|e| e.to_string())?;
    if kept {
        print_kept(input, output, t0.elapsed().as_secs_f64());
        return Ok(ExitCode::SUCCESS);
    }
    print_summary(input, output, &out, t0.elapsed().as_secs_f64(), a.verbose);
    // unmet requests (not presets): the file holds each stream's closest setting; exit 1
    let unmet: Vec<String> = out
        .encoded
        .iter()
        .filter(|e| {
            e.rate
                .as_ref()
                .is_some_and(|r| !best_effort && !request_met(r.outcome))
        })
        .map(|e| format!("clip {:?} node {}", e.clip, e.node))
        .collect();
    if !unmet.is_empty() {
        eprintln!(
            "gltf-sac: {} of {} stream(s) miss the request ({}); {} holds the closest setting of each",
            unmet.len(),
            out.encoded.len(),
            unmet.join(", "),
            output.display()
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

/// What a glTF conversion shows while it runs: a progress bar per stream on a terminal, and
/// with `-v` every stream and rate-control trial; each rate-control choice always.
struct ProgressShown {
    verbose: bool,
    best_effort: bool,
    bar: Option<indicatif::ProgressBar>,
    stream: usize,
    trial: usize,
    vertex_frames: usize,
}

impl ProgressShown {
    fn new(verbose: bool, best_effort: bool) -> Self {
        ProgressShown {
            verbose,
            best_effort,
            bar: None,
            stream: usize::MAX,
            trial: 0,
            vertex_frames: 0,
        }
    }

    fn show(&mut self, p: gltf_sac::convert::Progress) {
        use gltf_sac::convert::Progress;
        match p {
            Progress::Frame {
                stream,
                streams,
                frame,
                frames,
            } => {
                if stream != self.stream {
                    self.finish();
                    self.stream = stream;
                    self.bar =
                        progress_bar(frames as u64, format!("stream {}/{streams}", stream + 1));
                }
                if let Some(b) = &self.bar {
                    b.set_position(frame as u64);
                }
            }
            Progress::Search {
                stream,
                streams,
                clip,
                node,
                vertex_frames,
            } => {
                (self.trial, self.vertex_frames) = (0, vertex_frames);
                if self.verbose {
                    eprintln!("stream {}/{streams}: clip {clip:?} node {node}", stream + 1);
                }
            }
            Progress::Trial { trial, .. } => {
                self.trial += 1;
                if self.verbose {
                    eprintln!(
                        "  trial {}: {}",
                        self.trial,
                        trial_line(trial, self.vertex_frames)
                    );
                }
            }
            Progress::Chosen {
                clip, node, rate, ..
            } => {
                let name = format!("clip {clip:?} node {node}");
                report_rate(Some(&name), &name, rate, self.best_effort, self.verbose);
            }
        }
    }

    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// One line: streams, clips, bytes in and out, seconds; with `verbose` one line per stream.
fn print_summary(
    input: &Path,
    output: &Path,
    out: &gltf_sac::convert::Converted,
    seconds: f64,
    verbose: bool,
) {
    let src = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
    // a .gltf output's buffer is the .bin beside it
    let bin_size = match container::OutputFormat::from_path(output) {
        container::OutputFormat::Glb => 0,
        _ => std::fs::metadata(output.with_extension("bin")).map_or(0, |m| m.len()),
    };
    let dst = std::fs::metadata(output).map(|m| m.len()).unwrap_or(0) + bin_size;
    let clips = out
        .encoded
        .iter()
        .map(|e| e.clip.as_str())
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    eprintln!(
        "{}: {} stream(s) from {clips} clip(s), {src} -> {dst} bytes, {seconds:.2} s",
        output.display(),
        out.encoded.len(),
    );
    if verbose {
        for e in &out.encoded {
            eprintln!(
                "  {:?} node {}: {} frames, {} glTF / {} codec vertices, {} stream bytes, {:.3} s",
                e.clip, e.node, e.frames, e.gltf_vertices, e.codec_vertices, e.bytes, e.seconds
            );
        }
    }
}

/// The summary line of a conversion that kept the asset in its source form.
fn print_kept(input: &Path, output: &Path, seconds: f64) {
    let size = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len());
    let bin_size = match container::OutputFormat::from_path(output) {
        container::OutputFormat::Glb => 0,
        _ => size(&output.with_extension("bin")),
    };
    eprintln!(
        "{}: source form, nothing baked, {} -> {} bytes, {seconds:.2} s",
        output.display(),
        size(input),
        size(output) + bin_size
    );
}

pub(crate) fn run_encode(a: &EncodeArgs) -> Result<ExitCode, String> {
    let (Some(input), Some(output)) = (&a.input, &a.output) else {
        return Err("usage: gltf-sac [OPTIONS] IN.glb OUT.glb, or --mesh REF.obj IN.pc2 OUT.glb (see --help)".into());
    };
    let request = a.request();
    if request.is_some()
        && (a.step.is_some() || a.rotation_step.is_some() || a.stretch_step.is_some())
    {
        return Err("rate control (--max-sted, --max-kg, --bpvf, -q) chooses the steps itself: drop --step, --rotation-step and --stretch-step".into());
    }
    if a.mesh.is_none() && (is_gltf(input) || input::alembic::is_alembic(input)) {
        return run_convert_gltf(a, Path::new(input), output);
    }
    if a.keep_source || a.computed_normals {
        return Err("--keep-source and --computed-normals apply to glTF input only".into());
    }
    check_output(
        output,
        &input::input_files(a.mesh.as_deref(), input).map_err(|e| e.to_string())?,
    )?;
    let seq = input::load(a.mesh.as_deref(), input).map_err(|e| e.to_string())?;
    let mut opts = encoder_options(a);
    let mut status = ExitCode::SUCCESS;
    let mut rate_record = None;
    let enc = if let Some((request, best_effort)) = request {
        let (rc, ok) = rate_controlled(
            &seq,
            request,
            &a.search_options(&request),
            best_effort,
            &opts,
            a.verbose,
        )?;
        opts = rc.options.clone();
        if !ok {
            status = ExitCode::from(1);
        }
        let vf = seq.frames[0].len() * (seq.frames.len() - 1);
        rate_record = Some(gltf_sac::convert::rate_extras(
            &rc.summary(request, vf),
            a.record_settings,
        ));
        rc.encoded
    } else {
        let bar = progress_bar(
            seq.frames.len() as u64 - 1,
            format!("encoding {}", seq.name),
        );
        let enc = encode::encode(&seq, &opts, |i, _| {
            if let Some(b) = &bar {
                b.set_position(i as u64);
            }
        })?;
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        enc
    };
    let fps = a
        .fps
        .or(seq.fps)
        .filter(|f| f.is_finite() && *f > 0.0)
        .unwrap_or(30.0);
    let record = StreamRecord {
        name: seq.name.clone(),
        bytes: enc.bytes.clone(),
        frame_count: seq.frames.len(),
        frame_rate: fps,
        vertex_count: seq.frames[0].len(),
        basis: opts.basis,
        // no wall time: the same input and options give the same bytes; what rate control
        // chose (verify holds the stream to its request)
        extras: rate_record.map(|r| serde_json::json!({ "rateControl": r })),
    };
    ensure_parent(output)?;
    container::write_sac(output, &seq.frames[0], &seq.triangles, &[record])
        .map_err(|e| e.to_string())?;
    print_encode(&seq, &enc, a.verbose);
    Ok(status)
}

/// The summary line of a point-cache encode and, with `verbose`, its bits, timings and
/// corrections.
fn print_encode(seq: &input::Sequence, enc: &encode::Encoded, verbose: bool) {
    let n = seq.frames[0].len() as f64;
    let f = seq.frames.len() as f64 - 1.0;
    let s = &enc.stats;
    eprintln!(
        "{}: {} frames, {} vertices, l = {}: {} stream bytes, {:.3} bpvf, {:.2} ms/frame encode",
        seq.name,
        seq.frames.len(),
        n,
        enc.bases,
        enc.bytes.len(),
        s.stream_bits as f64 / (n * f),
        enc.timings.total * 1000.0 / f
    );
    if verbose {
        let t = &enc.timings;
        eprintln!(
            "  bits: coefficients {} (entropy {:.0}, ratio {:.4}), tables {}, side {}, trajectory layer {}, whole stream {}",
            s.coefficient_bits,
            s.entropy_bits,
            s.coefficient_bits as f64 / s.entropy_bits.max(1.0),
            s.table_bits,
            s.side_bits,
            s.trajectory_bits,
            s.stream_bits
        );
        eprintln!(
            "  seconds: basis {:.3}, setup {:.3}, gradients {:.3}, projection {:.3}, reconstruction {:.3}, coding {:.3}, total {:.3}",
            t.basis, t.setup, t.gradients, t.projection, t.reconstruction, t.coding, t.total
        );
        eprintln!(
            "  triangle-frames replaced (degenerate or rotating past {} rad): {}",
            encode::MAX_ROTATION,
            enc.replaced_triangles
        );
        eprintln!(
            "  vertex-frames corrected by the residual layer: {}",
            enc.corrected_vertices
        );
    }
}
