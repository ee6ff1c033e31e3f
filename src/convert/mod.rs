//! `gltf-sac in.glb out.glb`: bake every clip of a glTF asset, weld, encode each deformed
//! primitive instance per clip as one `EXT_spectral_animation` stream, and write the asset with
//! everything not baked passed through.
//!
//! # What the output holds
//! * The source JSON, copied; only what was baked is edited. Buffers are re-packed into one
//!   (the GLB BIN chunk): every bufferView that is still used keeps its bytes (and its
//!   `byteOffset` modulo 4); external images are embedded as bufferViews with their bytes
//!   unchanged. Accessors and bufferViews that only baked data used are removed and the rest
//!   renumbered — unless the asset uses an extension this module does not know (which might
//!   name accessors), then nothing is removed.
//! * A baked primitive gets a new f32 POSITION: the **rest pose in the node's space** (node
//!   transforms and default morph weights, no animation; for skins, the skinned rest pose taken
//!   into the node's space), so a viewer without the extension shows it where the source stood.
//!   Its JOINTS_n / WEIGHTS_n and morph targets are removed (mesh / node `weights` and
//!   `extras.targetNames` when no target is left), the node's `skin` too, and every animation
//!   channel that only drove baked primitives: `weights` of baked nodes, and joint channels
//!   whose node's whole subtree is joints of removed skins with nothing else to show (no mesh,
//!   camera or extension). Animations left without channels are removed. NORMAL is recomputed
//!   from the rest pose when the rest pose is not the bind pose; otherwise kept.
//! * TANGENT of a baked primitive is removed: the stream deforms the primitive and the tangents
//!   would not follow (the decoder computes normals per frame, not tangents); glTF clients
//!   generate tangents when a material needs them (three.js: per-pixel from screen-space
//!   derivatives). Kept only when the material has a normal texture, where the validator
//!   requires a tangent space (MESH_PRIMITIVE_GENERATED_TANGENT_SPACE), as the rest pose's.
//! * NORMAL morph targets (`normal_targets`, default on): a morph-only primitive (no skin) whose
//!   every target has NORMAL keeps its targets as NORMAL-only targets, with the source NORMAL
//!   as their base, the mesh / node weights and the weights channels; its streams say
//!   `normals: "morphTargets"` (schema/README.md, "Normals"), so clients shade the decoded
//!   frames with the source's own morphed normals. Positions come from the stream only.
//! * Source data the validator rejects and that can be repaired without changing what is shown
//!   ([`crate::bake::repair`]): non-normalized WEIGHTS of primitives that keep their skin, skinned
//!   nodes with a parent or a transform. Each repair is a line of [`Converted::notices`].
//! * `keep_source`: nothing is removed (the extension is additive); the new POSITION holds the
//!   bind pose (the source's POSITION as f32), which the source skin / targets still deform in
//!   viewers without the extension.
//! * Several nodes instancing one mesh: each baked instance shows its own rest pose, so every
//!   baked instance but the first gets its own copy of the mesh (appended to `meshes`; the
//!   copy shares every accessor except POSITION).
//! * Vertex order: a baked primitive (not with `keep_source`) whose triangles and vertices code
//!   smaller in meshoptimizer's order is written in it ([`reorder`]): its triangles, every
//!   attribute it keeps and its streams, all in the one order; the values are the source's.
//!
//! # Streams
//! One per clip and deformed primitive instance, named after the clip: frame 0 is the base
//! POSITION (the rest pose), frames 1… the clip's samples in the node's space (`firstFrame`
//! 1), welded ([`crate::bake::weld`]) through a `vertexMap`. Once an instance is baked, every clip
//! that moves it at all (even rigidly) gets a stream for it, since its skin is gone.

mod edit;
mod extras;
mod output;
mod plan;
mod reorder;

pub use extras::{rate_extras, rate_options_from_extras};
use output::write_output;
pub use plan::{plan, source_frames, stream_sequence, Plan, PlannedStream, PrimitiveWeld};

use crate::bake::read::Document;
use crate::bake::BakeOptions;
use crate::container::StreamRecord;
use crate::encode::{self, Encoded, EncoderOptions};
use crate::input::Sequence;
use crate::rate::{self, Expansion, Request, SearchOptions, Trial};
use serde_json::{json, Value};
use std::path::Path;

/// Options of [`convert`].
#[derive(Debug, Clone)]
pub struct ConvertOptions {
    pub bake: BakeOptions,
    pub encoder: EncoderOptions,
    /// Keep skins, morph targets and channels of baked primitives (the extension is additive).
    pub keep_source: bool,
    /// Morph-only primitives whose every target has NORMAL keep those NORMAL displacements
    /// (as NORMAL-only targets, with the weights and their channels) and their streams say
    /// `normals: "morphTargets"`, so clients shade with the source's morphed normals rather
    /// than normals computed from the decoded positions. Off: every baked primitive's targets
    /// are removed (smaller; normals computed).
    pub normal_targets: bool,
    /// Rate control: each stream's settings are searched for ([`crate::rate::search`]) on
    /// top of `encoder`, instead of `encoder` as it is.
    pub rate: Option<RateOptions>,
    /// Snap each baked base POSITION (the rest pose) to the grid of EXT_meshopt_compression's
    /// exponential filter (one exponent per axis) whose step is at most 2^-this of the base's
    /// bounding-box diagonal, before encoding
    /// ([`crate::gltf::meshopt::snap_to_exponential_grid`]): the streams are coded on the
    /// snapped base the decoder reads, and compression codes it in integer form with no
    /// further loss. `None` (the default): the rest pose as computed. Not with `keep_source`
    /// (its POSITION is the source's bind pose).
    pub position_bits: Option<u32>,
    /// Rotate the corners of the baked triangles to the order EXT_meshopt_compression's
    /// triangle codec keeps ([`Plan::order_triangles_for_meshopt`]; new indices are written),
    /// so compression codes them with it. Off (the default): the source's indices.
    pub meshopt_triangles: bool,
}

/// Rate control of a conversion: one search per stream, each scored where `verify` measures
/// it (the glTF vertices and triangles the welded stream expands to).
#[derive(Debug, Clone)]
pub struct RateOptions {
    pub request: Request,
    /// Limits and candidates of each stream's search (its `scoring` is set per stream).
    pub search: SearchOptions,
    /// Write each stream's chosen settings and achieved figures beside its request
    /// ([`rate_extras`]).
    pub record: bool,
}

impl RateOptions {
    /// `request` with the search options the CLI uses for it.
    pub fn new(request: Request) -> Self {
        RateOptions {
            request,
            search: SearchOptions::for_request(&request),
            record: false,
        }
    }
}

/// What [`convert_with`] reports while it works.
#[derive(Debug)]
pub enum Progress<'a> {
    /// Stream `stream` of `streams` (without rate control): `frame` of `frames` encoded.
    Frame {
        stream: usize,
        streams: usize,
        frame: usize,
        frames: usize,
    },
    /// Stream `stream` of `streams` (rate control): the search starts on it.
    Search {
        stream: usize,
        streams: usize,
        clip: &'a str,
        node: usize,
        /// Codec vertices × (frames − 1).
        vertex_frames: usize,
    },
    /// Rate control on stream `stream`: one trial encode finished.
    Trial {
        stream: usize,
        streams: usize,
        trial: &'a Trial,
    },
    /// Rate control on stream `stream`: the search chose this.
    Chosen {
        stream: usize,
        streams: usize,
        clip: &'a str,
        node: usize,
        rate: &'a rate::Summary,
    },
}

impl Default for ConvertOptions {
    fn default() -> Self {
        ConvertOptions {
            bake: conversion_bake_options(30.0),
            encoder: EncoderOptions::default(),
            keep_source: false,
            normal_targets: true,
            rate: None,
            position_bits: None,
            meshopt_triangles: false,
        }
    }
}

/// The bake options conversion uses at `fps`.
///
/// `resample_sparse_keys` is on: uniform key times are used as they are only when they are not
/// sparser than `fps`. Skinned in-between poses are not linear in vertex positions (joints
/// rotate), so a clip keyed every 1.25 s (RiggedFigure) played back by linear interpolation of
/// its key frames would cut corners that engines, which interpolate the joint rotations, do
/// not; sampling at `fps` keeps what engines show.
pub fn conversion_bake_options(fps: f64) -> BakeOptions {
    BakeOptions {
        fps,
        resample_sparse_keys: true,
        ..BakeOptions::default()
    }
}

/// What [`convert`] produced.
pub struct Converted {
    pub json: Value,
    pub bin: Vec<u8>,
    pub plan: Plan,
    /// Per stream: the encoder's result summary.
    pub encoded: Vec<EncodedSummary>,
    /// Repairs made to passed-through source data ([`super::repair`]), one line each.
    pub notices: Vec<String>,
}

#[derive(Debug, Clone)]
pub struct EncodedSummary {
    pub clip: String,
    pub node: usize,
    pub frames: usize,
    pub gltf_vertices: usize,
    pub codec_vertices: usize,
    pub bytes: usize,
    /// Encode seconds (with rate control: the whole search, every trial and basis).
    pub seconds: f64,
    /// With rate control: what the search chose for this stream and how.
    pub rate: Option<rate::Summary>,
}

/// Convert `doc` (read from a file in `source_dir`, for external images). `progress` gets
/// (stream, stream count, frame, frame count) of streams encoded without rate control.
pub fn convert(
    doc: &Document,
    source_dir: Option<&Path>,
    opts: &ConvertOptions,
    mut progress: impl FnMut(usize, usize, usize, usize),
) -> Result<Converted, String> {
    convert_with(doc, source_dir, opts, |p| {
        if let Progress::Frame {
            stream,
            streams,
            frame,
            frames,
        } = p
        {
            progress(stream, streams, frame, frames)
        }
    })
}

/// [`convert`], reporting every [`Progress`] event (rate-control trials too).
pub fn convert_with(
    doc: &Document,
    source_dir: Option<&Path>,
    opts: &ConvertOptions,
    mut progress: impl FnMut(Progress),
) -> Result<Converted, String> {
    let mut plan = plan(doc, &opts.bake, opts.keep_source).map_err(|e| e.to_string())?;
    if let Some(bits) = opts.position_bits.filter(|_| !opts.keep_source) {
        plan.snap_bases(bits);
    }
    if opts.meshopt_triangles {
        plan.order_triangles_for_meshopt(doc);
    }
    if plan.streams.is_empty() {
        return Err(
            "nothing to bake: no animation deforms a mesh (skins with moving joints, animated \
             morph weights); rigid node animation is kept as it is, so there is nothing to compress"
                .into(),
        );
    }
    let mut records = Vec::with_capacity(plan.streams.len());
    let mut summary = Vec::new();
    for k in 0..plan.streams.len() {
        let (s, r) = convert_stream(doc, &plan, k, opts, &mut progress)?;
        summary.push(s);
        records.push(r);
    }
    let (json, bin, notices) = write_output(doc, source_dir, &plan, records, opts)?;
    Ok(Converted {
        json,
        bin,
        plan,
        encoded: summary,
        notices,
    })
}

/// The document in its source form: nothing baked, every skin, morph target and channel as
/// the source has them, in one buffer (with the repairs [`convert_with`] makes to data it
/// passes through), so that the static-data pass can compress it like a converted file.
/// `--bake auto` writes it when it is smaller than the baked file.
pub fn source_form(
    doc: &Document,
    source_dir: Option<&Path>,
    opts: &ConvertOptions,
) -> Result<(Value, Vec<u8>), String> {
    let (json, bin, _) = write_output(doc, source_dir, &Plan::default(), Vec::new(), opts)?;
    Ok((json, bin))
}

/// Encode planned stream `k` (rate-controlled when `opts.rate` is set): its summary for the
/// CLI and its record for the file; errors name the stream's clip and node.
fn convert_stream(
    doc: &Document,
    plan: &Plan,
    k: usize,
    opts: &ConvertOptions,
    progress: &mut impl FnMut(Progress),
) -> Result<(EncodedSummary, StreamRecord), String> {
    let s = &plan.streams[k];
    let (_, w, _) = &plan.welds[s.weld];
    let seq = stream_sequence(plan, k);
    let in_stream = |e: String| format!("clip {:?} node {}: {e}", s.clip, s.instance.0);
    let (enc, options, rate) = match &opts.rate {
        None => {
            let total = plan.streams.len();
            let enc = encode::encode(&seq, &opts.encoder, |i, n| {
                progress(Progress::Frame {
                    stream: k,
                    streams: total,
                    frame: i,
                    frames: n,
                })
            })
            .map_err(|e| in_stream(e.to_string()))?;
            (enc, opts.encoder.clone(), None)
        }
        Some(r) => {
            let (enc, options, summary) =
                search_stream(&seq, plan, k, r, &opts.encoder, progress).map_err(in_stream)?;
            (enc, options, Some(summary))
        }
    };
    // what the stream cost to make (with rate control, the whole search): reported on
    // stderr, never written into the file, whose bytes depend only on the inputs
    let seconds = rate.as_ref().map_or(enc.timings.total, |r| r.seconds);
    let extras = stream_extras(doc, s, opts, rate.as_ref()).map_err(in_stream)?;
    let summary = EncodedSummary {
        clip: s.clip.clone(),
        node: s.instance.0,
        frames: seq.frames.len(),
        gltf_vertices: s.frames[0].len(),
        codec_vertices: w.codec_count(),
        bytes: enc.bytes.len(),
        seconds,
        rate,
    };
    let record = StreamRecord {
        name: s.clip.clone(),
        bytes: enc.bytes,
        frame_count: seq.frames.len(),
        frame_rate: s.fps as f32,
        vertex_count: w.codec_count(),
        basis: options.basis,
        extras: Some(extras),
    };
    Ok((summary, record))
}

/// Rate control of planned stream `k`: search its settings on top of `encoder`, scored on the
/// glTF vertices (as `verify` measures the file); the chosen encode, its options and summary.
fn search_stream(
    seq: &Sequence,
    plan: &Plan,
    k: usize,
    r: &RateOptions,
    encoder: &EncoderOptions,
    progress: &mut impl FnMut(Progress),
) -> Result<(Encoded, EncoderOptions, rate::Summary), String> {
    let s = &plan.streams[k];
    let (_, w, tris) = &plan.welds[s.weld];
    let total = plan.streams.len();
    let vf = seq.frames[0].len() * (seq.frames.len() - 1);
    progress(Progress::Search {
        stream: k,
        streams: total,
        clip: &s.clip,
        node: s.instance.0,
        vertex_frames: vf,
    });
    let search = SearchOptions {
        scoring: (!w.is_identity()).then(|| Expansion {
            vertex_map: w.map.clone(),
            triangles: tris.clone(),
        }),
        ..r.search.clone()
    };
    let rc = rate::search(seq, r.request, encoder, &search, |t| {
        progress(Progress::Trial {
            stream: k,
            streams: total,
            trial: t,
        })
    })
    .map_err(|e| e.to_string())?;
    let summary = rc.summary(r.request, vf);
    progress(Progress::Chosen {
        stream: k,
        streams: total,
        clip: &s.clip,
        node: s.instance.0,
        rate: &summary,
    });
    Ok((rc.encoded, rc.options, summary))
}

/// The `extras` of stream `s`'s record: what it was baked from (`source`: the animation, the
/// sampling rate, `keepSource` when set, and the glTF times, seconds, of the clip's first
/// frame — omitted when 0 — and last: frame f ≥ 1 is at min(clipStart + (f − 1) / frameRate,
/// clipEnd), so a decoder can line the frames up with the clip's other channels) and the rate
/// control's record. The instance is the stream's own `node` and `primitive`.
fn stream_extras(
    doc: &Document,
    s: &PlannedStream,
    opts: &ConvertOptions,
    rate: Option<&rate::Summary>,
) -> Result<Value, String> {
    let anim = doc.animation(s.animation).map_err(|e| e.to_string())?;
    let (_, times) =
        crate::bake::frame_times_with(&anim, opts.bake.fps, opts.bake.resample_sparse_keys);
    // key times are f32 in glTF: their shortest decimal reads back exactly
    let time = |t: Option<&f64>| Value::from(t.map_or(0.0, |&t| short_f32(t)));
    let mut source = json!({
        "animation": s.animation,
        "fps": opts.bake.fps,
        "clipEnd": time(times.last()),
    });
    if times.first().is_some_and(|&t| t != 0.0) {
        source["clipStart"] = time(times.first());
    }
    if opts.keep_source {
        source["keepSource"] = true.into();
    }
    let mut extras = json!({ "source": source });
    if let Some(r) = rate {
        extras["rateControl"] = rate_extras(r, opts.rate.as_ref().is_some_and(|o| o.record));
    }
    Ok(extras)
}

/// `t` rounded to f32 and written as the shortest decimal that reads back as that f32.
fn short_f32(t: f64) -> f64 {
    (t as f32).to_string().parse().unwrap_or(t)
}
