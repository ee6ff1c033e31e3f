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
    pub triangles: Vec<[u32; 3]>,
    pub frames: Vec<Vec<[f32; 3]>>,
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
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let file = SacFile::from_bytes(&bytes, path.parent())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let buffers: Vec<&[u8]> = file.buffers.iter().map(|b| b.as_slice()).collect();
    let mut clips = Vec::new();
    for (i, d) in file.streams.iter().enumerate() {
        let t0 = Instant::now();
        let mut dec = Decoder::open(&file.json, &buffers, i)
            .map_err(|e| format!("{}: stream {i} ({}): {e}", path.display(), d.name))?;
        let open_seconds = t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let frames = dec
            .decode_all()
            .map_err(|e| format!("{}: stream {i} ({}): {e}", path.display(), d.name))?;
        let decode_seconds = t1.elapsed().as_secs_f64();
        let (_, triangles) =
            sac_decoder::gltf::read_base_mesh(&file.json, &buffers, d.mesh, d.primitive)
                .map_err(|e| e.to_string())?;
        let stream_bytes = sac_decoder::gltf::buffer_view_bytes(&file.json, &buffers, d.buffer_view)
            .map_err(|e| e.to_string())?
            .len() as u64;
        let encode_seconds = file.json["extensions"]["EXT_spectral_animation"]["streams"][i]
            ["extras"]["encodeSeconds"]
            .as_f64();
        clips.push(DecodedClip {
            encode_seconds,
            name: d.name.clone(),
            frame_rate: d.frame_rate,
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

/// Everything `verify` reports for one clip.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub clip: String,
    pub frames: usize,
    pub vertices: usize,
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
    let index_bytes = if n <= 65535 { 2 } else { 4 };
    Ok(Report {
        clip: clip.name.clone(),
        frames: f,
        vertices: n,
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
