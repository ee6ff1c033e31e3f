//! The round trip `gltf-sac verify` performs: decode every stream of a compressed file and
//! compare it with the source frames.

use std::path::Path;
use std::time::Instant;

use sac_decoder::stream::Decoder;
use serde::Serialize;

use crate::container::SacFile;
use crate::metrics::{self, Distortion};

/// The decoded clips of a file, with what decoding cost.
pub struct DecodedFile {
    pub file_bytes: u64,
    pub clips: Vec<DecodedClip>,
    /// The file's JSON and its buffers (resolved: GLB BIN chunk, data URIs, files beside it).
    pub json: serde_json::Value,
    pub buffers: Vec<Vec<u8>>,
}

pub struct DecodedClip {
    pub name: String,
    /// Index of the stream in the extension's `streams`.
    pub stream: usize,
    /// The animated mesh, primitive and (when the stream names it) node.
    pub mesh: usize,
    pub primitive: usize,
    pub node: Option<usize>,
    pub frame_rate: f32,
    /// How players show the time between frames (the stream's `interpolation`).
    pub interpolation: sac_decoder::gltf::FrameInterpolation,
    /// The stream's `firstFrame`: frames before it are reference poses (frame 0, the rest pose
    /// of a converted glTF asset), not part of the clip's playback.
    pub first_frame: usize,
    /// The glTF primitive's triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Decoded frames in glTF-vertex order (expanded through the stream's `vertexMap`), in the
    /// primitive's own space, frame 0 the base mesh.
    pub frames: Vec<Vec<[f32; 3]>>,
    /// Codec vertices (the stream's `vertexCount`; fewer than the glTF vertices when welded).
    pub codec_vertices: usize,
    /// The stream's `extras` (the encoder's notes, the conversion's source instance).
    pub extras: serde_json::Value,
    pub stream_bytes: u64,
    /// Seconds to open the stream (basis derivation or embedded-basis read, factorization).
    pub open_seconds: f64,
    /// Seconds to decode all frames after opening.
    pub decode_seconds: f64,
}

/// Decode every `EXT_spectral_animation` stream of `path`.
pub fn decode_file(path: &Path) -> Result<DecodedFile, String> {
    decode_streams(path, None)
}

/// Decode stream `only` of `path` (every stream with `None`); `clips` holds the decoded ones.
pub fn decode_streams(path: &Path, only: Option<usize>) -> Result<DecodedFile, String> {
    let bytes = crate::gltf::read_asset_file(path)?;
    let file = SacFile::from_bytes(&bytes, path.parent())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let buffers: Vec<&[u8]> = file.buffers.iter().map(|b| b.as_slice()).collect();
    let mut clips = Vec::new();
    if let Some(k) = only.filter(|&k| k >= file.streams.len()) {
        return Err(format!(
            "{}: has {} streams, no stream {k}",
            path.display(),
            file.streams.len()
        ));
    }
    for (i, d) in file.streams.iter().enumerate() {
        if only.is_some_and(|k| k != i) {
            continue;
        }
        let t0 = Instant::now();
        let mut dec = Decoder::open(&file.json, &buffers, i)
            .map_err(|e| format!("{}: stream {i} ({}): {e}", path.display(), d.name))?;
        let open_seconds = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let frames = dec
            .decode_all()
            .map_err(|e| format!("{}: stream {i} ({}): {e}", path.display(), d.name))?;
        let decode_seconds = t1.elapsed().as_secs_f64();
        let mesh = sac_decoder::gltf::read_stream_mesh(&file.json, &buffers, d)
            .map_err(|e| format!("{}: stream {i} ({}): {e}", path.display(), d.name))?;
        let frames = frames
            .iter()
            .map(|f| mesh.expand(f))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| format!("{}: stream {i} ({}): {e}", path.display(), d.name))?;
        let triangles = mesh.gltf_triangles;
        let stream_bytes = sac_decoder::gltf::buffer_view_bytes(&file.json, &buffers, d.buffer_view)
            .map_err(|e| e.to_string())?
            .len() as u64;
        let extras =
            file.json["extensions"]["EXT_spectral_animation"]["streams"][i]["extras"].clone();
        clips.push(DecodedClip {
            name: d.name.clone(),
            stream: i,
            mesh: d.mesh,
            primitive: d.primitive,
            node: d.node,
            frame_rate: d.frame_rate,
            interpolation: d.interpolation,
            first_frame: d.first_frame,
            codec_vertices: d.vertex_count,
            extras,
            triangles,
            frames,
            stream_bytes,
            open_seconds,
            decode_seconds,
        });
    }
    Ok(DecodedFile {
        file_bytes: bytes.len() as u64,
        clips,
        json: file.json,
        buffers: file.buffers,
    })
}

/// The original frames of every stream of a file converted from the glTF asset `source`: the
/// source is baked again with the conversion's settings (from the streams' `extras.source`)
/// and each stream is matched to its clip and primitive instance. Frame 0 is the base mesh.
/// Fails on the first stream that has no match; [`gltf_originals_per_stream`] reports each.
pub fn gltf_originals(
    source: &Path,
    file: &DecodedFile,
) -> Result<Vec<Vec<Vec<[f32; 3]>>>, String> {
    gltf_originals_per_stream(source, file)?
        .into_iter()
        .collect()
}

/// A clip's frames: frame 0 the base mesh, each a list of vertex positions.
pub type Frames = Vec<Vec<[f32; 3]>>;

/// Like [`gltf_originals`], with one result per stream: the outer error is a source that
/// cannot be read or baked, an inner one a stream the source has no clip and primitive for
/// (a file verified against the wrong source, or not converted from a glTF asset).
pub fn gltf_originals_per_stream(
    source: &Path,
    file: &DecodedFile,
) -> Result<Vec<Result<Frames, String>>, String> {
    let doc = crate::bake::Document::open(source).map_err(|e| e.to_string())?;
    let mut planned: Vec<(f64, bool, Vec<crate::convert::PlannedStream>)> = Vec::new();
    let mut out = Vec::with_capacity(file.clips.len());
    for (i, clip) in file.clips.iter().enumerate() {
        let src = &clip.extras["source"];
        // the instance is the stream's own node and primitive (older files also name them here)
        let (Some(animation), Some(node), Some(primitive), Some(fps)) = (
            src["animation"].as_u64(),
            src["node"].as_u64().or(clip.node.map(|n| n as u64)),
            src["primitive"].as_u64().or(Some(clip.primitive as u64)),
            src["fps"].as_f64(),
        ) else {
            out.push(Err(format!(
                "stream {i} ({}): no extras.source (animation, fps) or node: not converted \
                 from a glTF asset by gltf-sac",
                clip.name
            )));
            continue;
        };
        let keep = src["keepSource"].as_bool().unwrap_or(false);
        let k = match planned.iter().position(|p| p.0 == fps && p.1 == keep) {
            Some(k) => k,
            None => {
                let streams = crate::convert::source_frames(&doc, fps, keep)
                    .map_err(|e| format!("{}: {e}", source.display()))?;
                planned.push((fps, keep, streams));
                planned.len() - 1
            }
        };
        let found = planned[k].2.iter().find(|s| {
            s.animation as u64 == animation
                && s.instance.0 as u64 == node
                && s.instance.2 as u64 == primitive
        });
        out.push(match found {
            Some(s) => Ok(s.frames.clone()),
            None => Err(format!(
                "stream {i} ({}): {} bakes no animation {animation} for node {node} primitive {primitive}",
                clip.name,
                source.display()
            )),
        });
    }
    Ok(out)
}

/// The limits `verify` holds every stream to. A figure above its limit, or not finite, fails
/// the stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// KG error, percent.
    pub max_kg: f64,
    /// STED (relative edge-length deviation, dimensionless).
    pub max_sted: f64,
    /// Worst vertex distance over the bounding-box diagonal of the original frame 0 (a
    /// fraction, 0.03 = 3 %); `None`: not checked.
    pub max_error: Option<f64>,
}

impl Thresholds {
    /// KG 5 %: above every stream the converter writes at its defaults in BENCHMARKS.md (worst
    /// 3.6 %, MorphStressTest). STED 0.06: the coarsest preset's target (`-q low`).
    pub const DEFAULT: Thresholds = Thresholds {
        max_kg: 5.0,
        max_sted: 0.06,
        max_error: None,
    };
}

/// The thresholds `verify` holds a stream to without flags: a stream made by rate control for
/// a STED or KG request (`extras.rateControl.request`, presets included) to that request and
/// its worst-error bound (`maxError`), since the encoder scored exactly what `verify`
/// measures; any other stream to [`Thresholds::DEFAULT`] (and a size request's bound).
pub fn default_thresholds(extras: &serde_json::Value) -> Thresholds {
    let request = &extras["rateControl"]["request"];
    // the worst-error bound the search held the stream to, if any
    let bound = request["maxError"].as_f64().filter(|m| *m > 0.0);
    let open = Thresholds {
        max_kg: f64::INFINITY,
        max_sted: f64::INFINITY,
        max_error: bound,
    };
    if let Some(m) = request["maxSted"].as_f64().filter(|m| *m > 0.0) {
        return Thresholds {
            max_sted: m,
            ..open
        };
    }
    if let Some(m) = request["maxKg"].as_f64().filter(|m| *m > 0.0) {
        return Thresholds { max_kg: m, ..open };
    }
    Thresholds {
        max_error: bound,
        ..Thresholds::DEFAULT
    }
}

impl Default for Thresholds {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One figure of a stream above its limit.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Failure {
    /// `"kg"`, `"sted"` or `"maxError"`.
    pub figure: &'static str,
    pub value: f64,
    pub limit: f64,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (name, unit, digits) = match self.figure {
            "kg" => ("KG", " %", 3),
            "sted" => ("STED", "", 5),
            _ => ("max error", " of the diagonal", 4),
        };
        if !self.value.is_finite() {
            return write!(f, "{name} is {} (limit {}{unit})", self.value, self.limit);
        }
        write!(
            f,
            "{name} {:.digits$}{unit} > {}{unit} (+{:.0} %)",
            self.value,
            self.limit,
            (self.value / self.limit - 1.0) * 100.0
        )
    }
}

/// The figures of `r` above `t`, KG first; empty when the stream passes.
pub fn failures(r: &Report, t: &Thresholds) -> Vec<Failure> {
    let mut out = Vec::new();
    let mut check = |figure, value: f64, limit: f64| {
        if value.is_nan() || value > limit {
            out.push(Failure {
                figure,
                value,
                limit,
            });
        }
    };
    check("kg", r.kg, t.max_kg);
    check("sted", r.sted, t.max_sted);
    if let Some(m) = t.max_error {
        check("maxError", r.max_error, m);
    }
    out
}

/// Everything `verify` reports for one clip.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub clip: String,
    pub frames: usize,
    /// Codec vertices (what the stream codes; bpvf counts these).
    pub vertices: usize,
    /// glTF vertices compared (the primitive's POSITION count).
    pub gltf_vertices: usize,
    /// Stream bits / (vertices × (frames − 1)).
    pub bpvf: f64,
    pub kg: f64,
    pub sted: f64,
    pub sted_s: f64,
    pub sted_t: f64,
    /// Over the bounding-box diagonal of the original frame 0.
    pub max_error: f64,
    pub rms_error: f64,
    pub stream_bytes: u64,
    /// POSITION, NORMAL and index data of the base mesh, as float32/uint data in the file.
    pub base_mesh_bytes: u64,
    pub file_bytes: u64,
    pub open_seconds: f64,
    pub decode_seconds: f64,
    pub decode_ms_per_frame: f64,
}

/// Compare a decoded clip with its source frames.
pub fn report(
    original: &[Vec<[f32; 3]>],
    clip: &DecodedClip,
    file_bytes: u64,
) -> Result<Report, String> {
    if original.len() != clip.frames.len() {
        return Err(format!(
            "frame count differs: original {} vs decoded {}",
            original.len(),
            clip.frames.len()
        ));
    }
    let n = original[0].len();
    if clip.frames[0].len() != n {
        return Err(format!(
            "vertex count differs: original {n} vs decoded {}",
            clip.frames[0].len()
        ));
    }
    let d: Distortion = metrics::distortion(original, &clip.frames, &clip.triangles);
    let f = original.len();
    // the stream codes codec vertices: bits per codec vertex and frame
    let gltf_vertices = n;
    let n = clip.codec_vertices.min(n).max(1);
    let index_bytes = if n <= 65535 { 2 } else { 4 };
    Ok(Report {
        clip: clip.name.clone(),
        frames: f,
        vertices: n,
        gltf_vertices,
        bpvf: clip.stream_bytes as f64 * 8.0 / (n as f64 * (f as f64 - 1.0).max(1.0)),
        kg: d.kg,
        sted: d.sted,
        sted_s: d.sted_s,
        sted_t: d.sted_t,
        max_error: d.max_error,
        rms_error: d.rms_error,
        stream_bytes: clip.stream_bytes,
        base_mesh_bytes: (n * 24 + clip.triangles.len() * 3 * index_bytes) as u64,
        file_bytes,
        open_seconds: clip.open_seconds,
        decode_seconds: clip.decode_seconds,
        decode_ms_per_frame: clip.decode_seconds * 1000.0 / (f as f64 - 1.0).max(1.0),
    })
}
