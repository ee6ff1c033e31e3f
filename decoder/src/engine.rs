//! Engine-facing API: open a glTF asset that uses `EXT_spectral_animation`, list its clips and
//! the primitives they drive, and play them into buffers the engine owns.
//!
//! ```no_run
//! use sac_decoder::engine::Asset;
//! # fn main() -> Result<(), sac_decoder::DecodeError> {
//! let glb = std::fs::read("out/twist.glb").unwrap();
//! let asset = Asset::from_glb(&glb)?;
//! for clip in asset.clips() {
//!     println!("{}: {} frames at {} fps", clip.name, clip.frame_count, clip.frame_rate);
//! }
//! let mut player = asset.player(0)?; // the basis cost is paid here
//! let mut positions = vec![0f32; 3 * player.vertex_count()];
//! let mut normals = vec![0f32; 3 * player.vertex_count()];
//! while let Some(frame) = player.next_frame_into(&mut positions, Some(&mut normals))? {
//!     // upload positions / normals of `frame` (frames before `first_frame` are reference
//!     // poses that playback skips)
//!     let _ = frame;
//! }
//! # Ok(()) }
//! ```
//!
//! Units and conventions: positions are in the primitive's local space (the glTF POSITION
//! accessor's units, metres by glTF convention), laid out `x0 y0 z0 x1 …` in the glTF
//! primitive's vertex order; normals are unit vectors in the same layout, computed on the glTF
//! triangles so split vertices keep hard edges. Frames are numbered as in the stream: frame 0 is
//! the base mesh stored in the primitive itself, and frame `f ≥ first_frame` is shown
//! `(f - first_frame) / frame_rate` seconds after the clip starts ([`ClipInfo::frame_at`]).
//! Welded streams (`vertexMap`) code fewer vertices than the primitive has; the player expands
//! every frame to the primitive's vertices, so callers never see codec order.
//!
//! Hostile input: everything here returns [`DecodeError`] instead of panicking; declared counts
//! are checked against the bytes present before anything of that size is allocated.

use crate::gltf::{self, BufferData, StreamDesc, VertexMap};
use crate::normals::vertex_normals;
use crate::stream::{BasisMode, Decoder};
use crate::DecodeError;
use serde_json::Value;

/// One clip (one entry of `EXT_spectral_animation.streams`) and the primitive it drives.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipInfo {
    /// Clip name from the file (may be empty).
    pub name: String,
    /// Index into the glTF `meshes` array.
    pub mesh: usize,
    /// Index into that mesh's `primitives`.
    pub primitive: usize,
    /// Node that instantiates the mesh, when the file names one.
    pub node: Option<usize>,
    /// Frames in the stream, including frame 0 (the base mesh).
    pub frame_count: usize,
    /// The frame shown when the clip starts (`firstFrame`, default 0): frame `f ≥ first_frame`
    /// is shown `(f - first_frame) / frame_rate` seconds after the start; earlier frames are
    /// reference poses (glTF conversions: frame 0 is the rest pose, `first_frame` 1).
    pub first_frame: usize,
    /// Frames per second (finite, > 0).
    pub frame_rate: f32,
    /// Vertices of the glTF primitive: the length of every position / normal frame is
    /// `3 * vertex_count` floats.
    pub vertex_count: usize,
    /// Vertices the stream codes: `vertex_count`, or fewer for a welded stream (`vertexMap`).
    pub codec_vertex_count: usize,
    /// Whether opening a player recomputes the basis (slow) or reads it from the file.
    pub basis: BasisMode,
    /// Where the shading normals come from: with [`gltf::NormalSource::MorphTargets`] the
    /// primitive's own NORMAL morph targets (played by the asset's weights animation) shade
    /// the frames, and an engine keeps them rather than uploading the player's normals.
    pub normals: gltf::NormalSource,
    /// How to show the time between two frames: STEP (each frame until the next; what
    /// [`ClipInfo::frame_at`] gives) or LINEAR (blend the two frames around the time).
    pub interpolation: gltf::FrameInterpolation,
}

impl ClipInfo {
    /// Duration in seconds: the time of the last frame, `(frame_count - 1 - first_frame) /
    /// frame_rate`.
    pub fn duration(&self) -> f32 {
        (self.frame_count.saturating_sub(1 + self.first_frame)) as f32 / self.frame_rate
    }

    /// The frame shown `seconds` after the clip starts (STEP: the last frame whose time has
    /// come), clamped to the clip.
    pub fn frame_at(&self, seconds: f32) -> usize {
        let k = (seconds.max(0.0) * self.frame_rate + 1e-4).floor();
        let k = if k.is_finite() { k as usize } else { 0 };
        (self.first_frame + k).min(self.frame_count.saturating_sub(1))
    }
}

/// A parsed glTF document and its buffers, ready to open players on its clips.
pub struct Asset<'a> {
    json: Value,
    buffers: Vec<BufferData<'a>>,
    descs: Vec<StreamDesc>,
    clips: Vec<ClipInfo>,
}

impl<'a> Asset<'a> {
    /// Open a GLB file. Buffer 0 is its BIN chunk; `data:` URIs are decoded; a buffer that
    /// refers to an external file is an error (use [`Asset::from_gltf`] and load it yourself).
    pub fn from_glb(bytes: &'a [u8]) -> Result<Asset<'a>, DecodeError> {
        let (json, bin) = gltf::parse_glb(bytes)?;
        let buffers = gltf::resolve_buffers_in(&json, bin, None)?;
        Asset::with_buffers(json, buffers)
    }

    /// Open a glTF JSON document (`.gltf` text or a GLB's JSON chunk) with the bytes of each of
    /// its `buffers`, in order, as the caller resolved them.
    pub fn from_gltf(json_text: &[u8], buffers: &[&'a [u8]]) -> Result<Asset<'a>, DecodeError> {
        let json: Value =
            serde_json::from_slice(json_text).map_err(|e| DecodeError::Json(e.to_string()))?;
        Asset::from_json(json, buffers)
    }

    /// Like [`Asset::from_gltf`] with the JSON already parsed.
    pub fn from_json(json: Value, buffers: &[&'a [u8]]) -> Result<Asset<'a>, DecodeError> {
        let declared = json
            .get("buffers")
            .and_then(Value::as_array)
            .map_or(0, Vec::len);
        if buffers.len() < declared {
            return Err(DecodeError::BadCount {
                what: "buffers given (fewer than the document declares)",
                value: buffers.len() as u64,
                limit: declared as u64,
            });
        }
        let buffers = buffers.iter().map(|b| BufferData::Borrowed(b)).collect();
        Asset::with_buffers(json, buffers)
    }

    fn with_buffers(json: Value, buffers: Vec<BufferData<'a>>) -> Result<Asset<'a>, DecodeError> {
        // EXT_meshopt_compression (gltf-sac's default output codes the base mesh and the vertex
        // map): the views the streams read are decoded once here, into one more buffer, on
        // native targets; in wasm the host hands over plain views.
        #[cfg(not(target_arch = "wasm32"))]
        let (json, buffers) = {
            let (mut json, mut buffers) = (json, buffers);
            let declared = json
                .get("buffers")
                .and_then(Value::as_array)
                .map_or(0, Vec::len);
            buffers.truncate(declared);
            let slices: Vec<&[u8]> = buffers.iter().map(BufferData::as_slice).collect();
            let extra =
                gltf::meshopt::decode_stream_views(&mut json, &slices).map_err(|detail| {
                    DecodeError::BadValue {
                        what: gltf::meshopt::EXTENSION,
                        detail,
                    }
                })?;
            buffers.extend(extra.map(BufferData::Owned));
            (json, buffers)
        };
        let descs = gltf::stream_descriptors(&json)?;
        let clips = descs
            .iter()
            .map(|d| {
                Ok(ClipInfo {
                    name: d.name.clone(),
                    mesh: d.mesh,
                    primitive: d.primitive,
                    node: d.node,
                    frame_count: d.frame_count,
                    first_frame: d.first_frame,
                    frame_rate: d.frame_rate,
                    vertex_count: d.gltf_vertex_count,
                    codec_vertex_count: d.vertex_count,
                    basis: BasisMode::parse(&d.basis).ok_or_else(|| DecodeError::BadValue {
                        what: "basis",
                        detail: d.basis.clone(),
                    })?,
                    normals: d.normals,
                    interpolation: d.interpolation,
                })
            })
            .collect::<Result<Vec<_>, DecodeError>>()?;
        Ok(Asset {
            json,
            buffers,
            descs,
            clips,
        })
    }

    /// The clips of the asset, in file order (empty when it does not use the extension).
    pub fn clips(&self) -> &[ClipInfo] {
        &self.clips
    }

    /// The glTF JSON document.
    pub fn json(&self) -> &Value {
        &self.json
    }

    /// Open a player on clip `clip`. This reads the stream header, builds (derived mode:
    /// recomputes and checks against the fingerprint; embedded mode: reads) the basis and
    /// factors the Poisson system, so it is the expensive call; frames are cheap after it.
    pub fn player(&self, clip: usize) -> Result<Player<'_>, DecodeError> {
        let d = self.descs.get(clip).ok_or(DecodeError::BadCount {
            what: "clip index",
            value: clip as u64,
            limit: self.descs.len() as u64,
        })?;
        let buffers: Vec<&[u8]> = self.buffers.iter().map(BufferData::as_slice).collect();
        let stream = gltf::buffer_view_bytes(&self.json, &buffers, d.buffer_view)?;
        // The codec mesh: the primitive itself, or welded through the stream's vertexMap.
        let mesh = gltf::read_stream_mesh(&self.json, &buffers, d)?;
        let decoder = Decoder::from_parts(stream, &mesh.positions, &mesh.triangles)?;
        if decoder.frame_count() != d.frame_count
            || decoder.header.vertex_count as usize != d.vertex_count
        {
            return Err(DecodeError::BadValue {
                what: "stream descriptor",
                detail: format!(
                    "JSON says {} frames of {} vertices, the stream {} of {}",
                    d.frame_count,
                    d.vertex_count,
                    decoder.frame_count(),
                    decoder.header.vertex_count
                ),
            });
        }
        Ok(Player {
            info: self.clips[clip].clone(),
            decoder,
            triangles: mesh.gltf_triangles,
            vertex_map: mesh.vertex_map,
            current: None,
            stream_len: stream.len(),
        })
    }
}

/// Plays one clip: frames in order, random access by seeking, or the whole clip at once.
pub struct Player<'a> {
    info: ClipInfo,
    decoder: Decoder<'a>,
    /// Triangles of the glTF primitive (glTF vertex indices), for the normals.
    triangles: Vec<[u32; 3]>,
    /// glTF vertex → codec vertex, for welded streams.
    vertex_map: Option<VertexMap>,
    /// The last frame decoded: (index, positions in glTF vertex order).
    current: Option<(usize, Vec<[f32; 3]>)>,
    stream_len: usize,
}

impl<'a> Player<'a> {
    /// The clip this player plays.
    pub fn info(&self) -> &ClipInfo {
        &self.info
    }

    /// Vertices per frame (glTF primitive vertices).
    pub fn vertex_count(&self) -> usize {
        self.info.vertex_count
    }

    /// Frames including frame 0.
    pub fn frame_count(&self) -> usize {
        self.info.frame_count
    }

    /// Index of the frame [`next_frame_into`](Self::next_frame_into) writes next.
    pub fn next_index(&self) -> usize {
        self.decoder.next_index()
    }

    /// The triangles of the glTF primitive (indices into the glTF vertices).
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Frames the stream can jump to without decoding from the start: 0, 1 and every refresh
    /// frame. [`frame_into`](Self::frame_into) seeks to the nearest one at or before the target.
    pub fn seek_points(&self) -> Vec<usize> {
        self.decoder.seek_points()
    }

    /// Decode the next frame into `positions` (and `normals`, when given), both
    /// `3 * vertex_count()` floats. Returns the index of the frame written, or `None` after the
    /// last frame (buffers untouched).
    pub fn next_frame_into(
        &mut self,
        positions: &mut [f32],
        normals: Option<&mut [f32]>,
    ) -> Result<Option<usize>, DecodeError> {
        self.check_buffers(positions, normals.as_deref())?;
        let index = self.decoder.next_index();
        match self.advance()? {
            false => Ok(None),
            true => {
                self.write_current(positions, normals);
                Ok(Some(index))
            }
        }
    }

    /// Write frame `frame` into the buffers, decoding forward from the current frame when it is
    /// ahead, else from the nearest seek point at or before it. Cost: at most one refresh
    /// interval of frames.
    pub fn frame_into(
        &mut self,
        frame: usize,
        positions: &mut [f32],
        normals: Option<&mut [f32]>,
    ) -> Result<(), DecodeError> {
        self.check_buffers(positions, normals.as_deref())?;
        if frame >= self.frame_count() {
            return Err(DecodeError::BadCount {
                what: "frame index",
                value: frame as u64,
                limit: self.frame_count() as u64,
            });
        }
        let have = self.current.as_ref().map(|c| c.0);
        if have != Some(frame) {
            let seek = self
                .decoder
                .seek_points()
                .into_iter()
                .filter(|&s| s <= frame)
                .max()
                .unwrap_or(0);
            // Decoding forward from here beats seeking when the current frame is at or past
            // the seek point and before the target.
            let forward = matches!(have, Some(h) if h >= seek && h < frame);
            if !forward {
                self.decoder.seek(seek)?;
                self.current = None;
            }
            while self.current.as_ref().map(|c| c.0) != Some(frame) {
                if !self.advance()? {
                    return Err(DecodeError::Truncated {
                        what: "frame",
                        offset: self.stream_len,
                    });
                }
            }
        }
        self.write_current(positions, normals);
        Ok(())
    }

    /// Every frame, frame 0 first, as one array of `frame_count() * 3 * vertex_count()` floats.
    /// Starts from frame 0 whatever the player's position.
    pub fn decode_all(&mut self) -> Result<Vec<f32>, DecodeError> {
        self.decoder.seek(0)?;
        self.current = None;
        let per = 3 * self.vertex_count();
        // Grow as frames actually decode (each costs stream bytes) rather than trusting the
        // declared frame count for the allocation.
        // Every frame carries at least one byte of side data, so the stream length bounds it.
        let bound = self.stream_len;
        let mut out = Vec::with_capacity(per.saturating_mul(self.frame_count().min(bound)));
        while self.advance()? {
            if let Some((_, p)) = &self.current {
                out.extend(p.iter().flatten());
            }
        }
        Ok(out)
    }

    /// Unit normals of the last decoded frame into `normals` (`3 * vertex_count()` floats).
    pub fn normals_into(&self, normals: &mut [f32]) -> Result<(), DecodeError> {
        let (_, p) = self.current.as_ref().ok_or(DecodeError::BadValue {
            what: "normals",
            detail: "no frame decoded yet".into(),
        })?;
        self.check_buffers(normals, None)?;
        write_flat(&vertex_normals(p, &self.triangles), normals);
        Ok(())
    }

    fn check_buffers(&self, positions: &[f32], normals: Option<&[f32]>) -> Result<(), DecodeError> {
        let need = 3 * self.vertex_count();
        for (what, len) in [
            ("position buffer length", Some(positions.len())),
            ("normal buffer length", normals.map(<[f32]>::len)),
        ] {
            if let Some(len) = len {
                if len != need {
                    return Err(DecodeError::BadCount {
                        what,
                        value: len as u64,
                        limit: need as u64,
                    });
                }
            }
        }
        Ok(())
    }

    /// Decode the next frame into `current`; false at the end of the clip.
    fn advance(&mut self) -> Result<bool, DecodeError> {
        let index = self.decoder.next_index();
        match self.decoder.next_frame() {
            None => Ok(false),
            Some(frame) => {
                let frame = match &self.vertex_map {
                    Some(m) => m.expand(&frame?)?,
                    None => frame?,
                };
                if frame.len() != self.vertex_count() {
                    return Err(DecodeError::BadCount {
                        what: "decoded vertex count",
                        value: frame.len() as u64,
                        limit: self.vertex_count() as u64,
                    });
                }
                self.current = Some((index, frame));
                Ok(true)
            }
        }
    }

    fn write_current(&self, positions: &mut [f32], normals: Option<&mut [f32]>) {
        if let Some((_, p)) = &self.current {
            write_flat(p, positions);
            if let Some(n) = normals {
                write_flat(&vertex_normals(p, &self.triangles), n);
            }
        }
    }
}

fn write_flat(src: &[[f32; 3]], dst: &mut [f32]) {
    for (d, s) in dst.chunks_exact_mut(3).zip(src) {
        d.copy_from_slice(s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_extension_gives_no_clips() {
        let json = br#"{"asset":{"version":"2.0"}}"#;
        let asset = Asset::from_gltf(json, &[]).unwrap();
        assert!(asset.clips().is_empty());
        assert!(matches!(
            asset.player(0),
            Err(DecodeError::BadCount {
                what: "clip index",
                ..
            })
        ));
    }

    #[test]
    fn garbage_is_an_error() {
        assert!(matches!(
            Asset::from_gltf(b"{not json", &[]),
            Err(DecodeError::Json(_))
        ));
        assert!(Asset::from_glb(b"glTF\x02\0\0\0").is_err());
        let json = br#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4}]}"#;
        assert!(matches!(
            Asset::from_gltf(json, &[]),
            Err(DecodeError::BadCount { .. })
        ));
    }
}
