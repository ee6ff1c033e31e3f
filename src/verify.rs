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
}

pub struct DecodedClip {
    pub name: String,
    pub frame_rate: f32,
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
    /// The encoder's wall-clock seconds, when it wrote them into the stream's extras.
    pub encode_seconds: Option<f64>,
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
        let encode_seconds = file.json["extensions"]["EXT_spectral_animation"]["streams"][i]
            ["extras"]["encodeSeconds"]
            .as_f64();
        let extras =
            file.json["extensions"]["EXT_spectral_animation"]["streams"][i]["extras"].clone();
        clips.push(DecodedClip {
            encode_seconds,
            name: d.name.clone(),
            frame_rate: d.frame_rate,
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
    })
}

/// The original frames of every stream of a file converted from the glTF asset `source`: the
/// source is baked again with the conversion's settings (from the streams' `extras.source`)
/// and each stream is matched to its clip and primitive instance. Frame 0 is the base mesh.
pub fn gltf_originals(
    source: &Path,
    file: &DecodedFile,
) -> Result<Vec<Vec<Vec<[f32; 3]>>>, String> {
    let doc = crate::bake::Document::open(source).map_err(|e| e.to_string())?;
    let mut planned: Vec<(f64, bool, Vec<crate::convert::PlannedStream>)> = Vec::new();
    let mut out = Vec::with_capacity(file.clips.len());
    for (i, clip) in file.clips.iter().enumerate() {
        let src = &clip.extras["source"];
        let (Some(animation), Some(node), Some(primitive), Some(fps)) = (
            src["animation"].as_u64(),
            src["node"].as_u64(),
            src["primitive"].as_u64(),
            src["fps"].as_f64(),
        ) else {
            return Err(format!(
                "stream {i} ({}): no extras.source (animation, node, primitive, fps): not \
                 converted from a glTF asset by gltf-sac",
                clip.name
            ));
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
        let s = planned[k]
            .2
            .iter()
            .find(|s| {
                s.animation as u64 == animation
                    && s.instance.0 as u64 == node
                    && s.instance.2 as u64 == primitive
            })
            .ok_or_else(|| {
                format!(
                    "stream {i} ({}): {} bakes no animation {animation} for node {node} primitive {primitive}",
                    clip.name,
                    source.display()
                )
            })?;
        out.push(s.frames.clone());
    }
    Ok(out)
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
    /// From the file's extras (None when the writer did not record it).
    pub encode_seconds: Option<f64>,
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
        encode_seconds: clip.encode_seconds,
        open_seconds: clip.open_seconds,
        decode_seconds: clip.decode_seconds,
        decode_ms_per_frame: clip.decode_seconds * 1000.0 / (f as f64 - 1.0).max(1.0),
    })
}
