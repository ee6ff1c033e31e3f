//! The `EXT_spectral_animation` stream: segments and the frame decoder (the header, with its
//! limits and flags, is in header.rs and re-exported here).
//! Byte layout: schema/README.md, section "Bitstream" (this file is its reference reader).

use crate::basis::{Basis, Fingerprint};
use crate::bitstream::{Reader, Writer};
use crate::entropy::{ContextModel, SymbolDecoder};
use crate::mesh::Topology;
use crate::reconstruct::{FrameData, Reconstructor, FUNCTIONS};
use crate::trajectory::{LayerCoding, LowerNeighbours, TrajectoryResidual};
use crate::DecodeError;

use crate::header::MIN_FRAME_BYTES;
pub use crate::header::{
    BasisMode, StreamHeader, MAGIC, MAX_BASES, MAX_BASIS_ENTRIES, MAX_FRAMES,
    MAX_REFERENCE_DISTANCE, RIGID_CONTEXTS, VERSION,
};

/// Context of coefficient position t·l + k: t · bands + (band containing k).
pub fn coefficient_contexts(l: usize, band_starts: &[u16]) -> Vec<u16> {
    let bands = band_starts.len();
    let mut out = Vec::with_capacity(l * FUNCTIONS);
    for t in 0..FUNCTIONS {
        let mut b = 0;
        for k in 0..l {
            while b + 1 < bands && k >= band_starts[b + 1] as usize {
                b += 1;
            }
            out.push((t * bands + b) as u16);
        }
    }
    out
}

/// Band starts used by the encoder: 0, 4, 16, 32, 64, … below l.
pub fn default_band_starts(l: usize) -> Vec<u16> {
    let mut v = vec![0u16];
    let mut b = 4usize;
    while b < l {
        v.push(b as u16);
        b = if b == 4 { 16 } else { b * 2 };
    }
    v
}

/// First frame of every segment: frame 1 and every refresh frame.
pub fn segment_starts(frame_count: usize, refresh_interval: u32) -> Vec<usize> {
    let k = refresh_interval as usize;
    (1..frame_count)
        .filter(|&i| i == 1 || (k > 0 && i % k == 0))
        .collect()
}

/// Writes one frame's residual corrections to the segment's side bytes.
pub fn write_corrections(w: &mut Writer, frame: &FrameData) {
    w.varint(frame.corrections.len() as u32);
    let mut next = 0u32;
    for &(v, d) in &frame.corrections {
        w.varint(v - next);
        next = v + 1;
        for x in d {
            w.svarint(x);
        }
    }
}

/// The prediction of one rigid value of a frame from the frames before it in its segment
/// (`last`, then `before`): a component rotation (`centroid` false) is predicted by the last
/// frame's (the rotations are per-frame increments), a centroid by linear extrapolation of the
/// last two (2·last − before; the last alone for a segment's second frame); 0 for a segment's
/// first frame. Wrapping i32 arithmetic, so hostile values cannot overflow.
pub fn rigid_prediction(last: Option<i32>, before: Option<i32>, centroid: bool) -> i32 {
    match (last, before) {
        (Some(a), Some(b)) if centroid => a.wrapping_mul(2).wrapping_sub(b),
        (Some(a), _) => a,
        _ => 0,
    }
}

/// The symbols a frame's rigid side information is coded as: per component c and axis d the
/// rotation ρ_c minus its prediction (its temporal residual), less the temporal residual of
/// its reference component when it has one (`references`, empty for none:
/// [`StreamHeader::rigid_references`]); then the same for the centroids.
pub fn rigid_residuals(
    frame: &FrameData,
    last: Option<&FrameData>,
    before: Option<&FrameData>,
    references: &[[u32; 2]],
) -> (Vec<i32>, Vec<i32>) {
    let (mut rot, mut cen) = temporal_residuals(frame, last, before);
    for (g, v) in [&mut rot, &mut cen].into_iter().enumerate() {
        // descending, so each reference's residual is still its temporal one
        for (c, r) in references.iter().enumerate().rev() {
            if r[g] > 0 {
                let p = r[g] as usize - 1;
                for d in 0..3 {
                    v[3 * c + d] = v[3 * c + d].wrapping_sub(v[3 * p + d]);
                }
            }
        }
    }
    (rot, cen)
}

/// Every rigid value of a frame less its [`rigid_prediction`], component-major (3 per
/// component): rotations, then centroids.
pub fn temporal_residuals(
    frame: &FrameData,
    last: Option<&FrameData>,
    before: Option<&FrameData>,
) -> (Vec<i32>, Vec<i32>) {
    let mut rot = Vec::with_capacity(frame.rotations.len() * 3);
    let mut cen = Vec::with_capacity(frame.centroids.len() * 3);
    for (c, x) in frame.rotations.iter().enumerate() {
        for d in 0..3 {
            let p = rigid_prediction(
                last.map(|f| f.rotations[c][d]),
                before.map(|f| f.rotations[c][d]),
                false,
            );
            rot.push(x[d].wrapping_sub(p));
        }
    }
    for (c, x) in frame.centroids.iter().enumerate() {
        for d in 0..3 {
            let p = rigid_prediction(
                last.map(|f| f.centroids[c][d]),
                before.map(|f| f.centroids[c][d]),
                true,
            );
            cen.push(x[d].wrapping_sub(p));
        }
    }
    (rot, cen)
}

/// Check `header` against the base mesh (`base`, `triangles`) it is opened with, and its frame
/// count against the `remaining` stream bytes: every frame after frame 0 carries at least
/// one byte of side data (its correction count), so a frame count the bytes cannot hold is
/// rejected before anything is sized by it.
fn check_base_mesh(
    header: &StreamHeader,
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    remaining: usize,
) -> Result<(), DecodeError> {
    if header.vertex_count as usize != base.len() {
        return Err(DecodeError::BadCount {
            what: "stream vertex count vs base mesh",
            value: header.vertex_count as u64,
            limit: base.len() as u64,
        });
    }
    if header.triangle_count as usize != triangles.len() {
        return Err(DecodeError::BadCount {
            what: "stream triangle count vs base mesh",
            value: header.triangle_count as u64,
            limit: triangles.len() as u64,
        });
    }
    let min_bytes = (header.frame_count as u64 - 1) * MIN_FRAME_BYTES;
    if min_bytes > remaining as u64 {
        return Err(DecodeError::BadCount {
            what: "frame count (more frames than the stream bytes can hold)",
            value: header.frame_count as u64,
            limit: 1 + remaining as u64 / MIN_FRAME_BYTES,
        });
    }
    Ok(())
}

/// The segment table after the header: each segment's first frame, the segments' bytes and
/// the trajectory layer's bytes, if any.
#[allow(clippy::type_complexity)]
fn read_segments<'a>(
    r: &mut Reader<'a>,
    header: &StreamHeader,
) -> Result<(Vec<usize>, Vec<&'a [u8]>, Option<&'a [u8]>), DecodeError> {
    let starts = segment_starts(header.frame_count as usize, header.quant.refresh_interval);
    let sc = r.u32("segment count")? as usize;
    if sc != starts.len() {
        return Err(DecodeError::BadCount {
            what: "segment count",
            value: sc as u64,
            limit: starts.len() as u64,
        });
    }
    let mut lens = Vec::with_capacity(sc);
    for _ in 0..sc {
        lens.push(r.u32("segment length")? as usize);
    }
    let mut segments = Vec::with_capacity(sc);
    for &n in &lens {
        segments.push(r.take(n, "segment")?);
    }
    let layer = if header.trajectory_residual {
        let len = r.u32("trajectory residual length")? as usize;
        Some(r.take(len, "trajectory residual")?)
    } else {
        None
    };
    Ok((starts, segments, layer))
}

/// The trajectory residual layer `bytes` of `header`'s stream over `topology`.
fn open_layer(
    header: &StreamHeader,
    bytes: &[u8],
    topology: &Topology,
) -> Result<TrajectoryResidual, DecodeError> {
    let nb = header
        .trajectory_predicted
        .then(|| LowerNeighbours::new(header.vertex_count as usize, &topology.triangles));
    TrajectoryResidual::parse(
        bytes,
        header.vertex_count as usize,
        header.frame_count as usize,
        match (&nb, header.trajectory_contexts) {
            (None, _) => LayerCoding::Plain,
            (Some(nb), false) => LayerCoding::Predicted(nb),
            (Some(nb), true) => LayerCoding::Contexts(nb),
        },
    )
}

/// The basis of `header`'s stream over the base mesh's referenced vertices `ref_pos` and
/// triangles `ref_tris`: the embedded one, or derived again and checked against the stored
/// fingerprint.
fn stream_basis(
    header: &StreamHeader,
    ref_pos: &[[f64; 3]],
    ref_tris: &[[u32; 3]],
) -> Result<Basis, DecodeError> {
    let l = header.basis_count as usize;
    Ok(match &header.embedded_basis {
        Some(bytes) => {
            let mass = crate::laplacian::lumped_mass(ref_pos, ref_tris);
            Basis::from_embedded_bytes(bytes, ref_pos.len(), mass)?
        }
        None => {
            // A fingerprint of the wrong size can never match: say so before the
            // eigen-solve, the costliest step of opening a stream (layout: Basis::fingerprint).
            let magic = header.fingerprint.get(0..4).unwrap_or(&[]);
            let expected = Fingerprint::len_for(magic, l);
            if expected == 0 || header.fingerprint.len() != expected {
                return Err(DecodeError::BasisMismatch {
                    detail: if expected == 0 {
                        "stored fingerprint is malformed (magic neither SAF1 nor SAF2)".into()
                    } else {
                        format!(
                            "stored fingerprint has {} bytes, expected {expected} for {l} bases",
                            header.fingerprint.len()
                        )
                    },
                });
            }
            let b = Basis::derive(ref_pos, ref_tris, header.basis_request as usize)?;
            b.check_fingerprint(&Fingerprint {
                bytes: header.fingerprint.clone(),
            })?;
            b
        }
    })
}

/// Frame-by-frame decoder of one stream.
pub struct Decoder<'a> {
    pub header: StreamHeader,
    recon: Reconstructor,
    segments: Vec<&'a [u8]>,
    starts: Vec<usize>,
    contexts: Vec<u16>,
    models: Vec<ContextModel>,
    // current segment
    side: Reader<'a>,
    rigid: Option<SymbolDecoder>,
    coded: Option<SymbolDecoder>,
    last: Option<FrameData>,
    before: Option<FrameData>,
    /// Frame 0 has been returned.
    started: bool,
    residual: Option<TrajectoryResidual>,
    scratch: Vec<f64>,
}

impl<'a> Decoder<'a> {
    /// Open a stream given the base mesh the glTF primitive stores (frame 0).
    pub fn from_parts(
        stream: &'a [u8],
        base: &[[f32; 3]],
        triangles: &[[u32; 3]],
    ) -> Result<Decoder<'a>, DecodeError> {
        let mut r = Reader::new(stream);
        let header = StreamHeader::read(&mut r)?;
        check_base_mesh(&header, base, triangles, r.remaining())?;
        let (starts, segments, layer) = read_segments(&mut r, &header)?;
        let models = header
            .tables
            .iter()
            .map(|t| ContextModel::from_counts(t))
            .collect::<Result<Vec<_>, _>>()?;
        let positions: Vec<[f64; 3]> = base.iter().map(|p| p.map(|x| x as f64)).collect();
        if positions.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(DecodeError::BadMesh("non-finite base position".into()));
        }
        let topology = Topology::new(base.len(), triangles)?;
        let residual = layer
            .map(|bytes| open_layer(&header, bytes, &topology))
            .transpose()?;
        let refs = header.rigid_references.len();
        if refs > 0 && refs != topology.component_count {
            return Err(DecodeError::BadCount {
                what: "rigid references (one per connected component)",
                value: refs as u64,
                limit: topology.component_count as u64,
            });
        }
        let ref_pos: Vec<[f64; 3]> = topology
            .referenced
            .iter()
            .map(|&v| positions[v as usize])
            .collect();
        let ref_tris = topology.compact_triangles();
        let l = header.basis_count as usize;
        let basis = stream_basis(&header, &ref_pos, &ref_tris)?;
        if basis.len() != l {
            return Err(DecodeError::BasisMismatch {
                detail: format!("stream has {l} bases, the base mesh gives {}", basis.len()),
            });
        }
        let contexts = header.contexts();
        let recon = Reconstructor::new(topology, positions, basis, header.quant.clone())?;
        Ok(Decoder {
            header,
            recon,
            segments,
            starts,
            contexts,
            models,
            side: Reader::new(&[]),
            rigid: None,
            coded: None,
            last: None,
            before: None,
            started: false,
            residual,
            scratch: Vec::new(),
        })
    }

    pub fn frame_count(&self) -> usize {
        self.header.frame_count as usize
    }

    /// Index of the frame [`next_frame`](Self::next_frame) returns.
    pub fn next_index(&self) -> usize {
        if !self.started {
            0
        } else {
            self.recon.next_frame()
        }
    }

    /// The reconstruction state (basis, topology) of this stream.
    pub fn reconstructor(&self) -> &Reconstructor {
        &self.recon
    }

    pub fn read_frame(&mut self, i: usize) -> Result<FrameData, DecodeError> {
        if let Some(s) = self.starts.iter().position(|&f| f == i) {
            let seg = self.segments[s];
            let mut r = Reader::new(seg);
            let side_len = r.varint("segment side length")? as usize;
            let side = r.take(side_len, "segment side data")?;
            let rigid_len = r.varint("segment rigid length")? as usize;
            let rigid = r.take(rigid_len, "segment rigid data")?;
            let coded = &seg[r.position()..];
            self.side = Reader::new(side);
            self.rigid = Some(SymbolDecoder::new(rigid)?);
            self.coded = Some(SymbolDecoder::new(coded)?);
            self.last = None;
            self.before = None;
        }
        let comps = self.recon.topology.component_count;
        let mut fd = FrameData {
            rotations: vec![[0; 3]; comps],
            centroids: vec![[0; 3]; comps],
            coeffs: Vec::with_capacity(self.contexts.len()),
            corrections: Vec::new(),
        };
        let rigid = self.rigid.as_mut().ok_or(DecodeError::BadValue {
            what: "segment",
            detail: "no segment open".into(),
        })?;
        let nb = self.header.band_starts.len() * FUNCTIONS;
        let (rot_model, cen_model) = (&self.models[nb], &self.models[nb + 1]);
        let (last, before) = (self.last.as_ref(), self.before.as_ref());
        let refs = &self.header.rigid_references;
        // temporal residuals of the components decoded so far (a reference's is needed)
        let mut residual = vec![[0i32; 3]; comps];
        for g in 0..2 {
            let model = if g == 0 { rot_model } else { cen_model };
            for c in 0..comps {
                let reference = refs.get(c).map_or(0, |r| r[g] as usize);
                for d in 0..3 {
                    let mut e = rigid.decode(model)?;
                    if reference > 0 {
                        e = e.wrapping_add(residual[reference - 1][d]);
                    }
                    residual[c][d] = e;
                    let of = |f: &FrameData| {
                        if g == 0 {
                            f.rotations[c][d]
                        } else {
                            f.centroids[c][d]
                        }
                    };
                    let p = rigid_prediction(last.map(of), before.map(of), g == 1);
                    let x = if g == 0 {
                        &mut fd.rotations[c][d]
                    } else {
                        &mut fd.centroids[c][d]
                    };
                    *x = e.wrapping_add(p);
                }
            }
        }
        let count = self.side.varint("correction count")? as usize;
        if count > self.recon.topology.vertex_count {
            return Err(DecodeError::BadCount {
                what: "corrections in frame",
                value: count as u64,
                limit: self.recon.topology.vertex_count as u64,
            });
        }
        let mut next = 0u32;
        for _ in 0..count {
            let v = next
                .checked_add(self.side.varint("correction vertex")?)
                .ok_or(DecodeError::BadValue {
                    what: "correction vertex",
                    detail: "index overflows".into(),
                })?;
            let d = [
                self.side.svarint("correction")?,
                self.side.svarint("correction")?,
                self.side.svarint("correction")?,
            ];
            fd.corrections.push((v, d));
            next = v.saturating_add(1);
        }
        let dec = self.coded.as_mut().ok_or(DecodeError::BadValue {
            what: "segment",
            detail: "no segment open".into(),
        })?;
        for &ctx in &self.contexts {
            fd.coeffs.push(dec.decode(&self.models[ctx as usize])?);
        }
        self.before = self.last.replace(fd.clone());
        Ok(fd)
    }

    /// The next frame's positions (frame 0 first), or None after the last frame.
    pub fn next_frame(&mut self) -> Option<Result<Vec<[f32; 3]>, DecodeError>> {
        let pos = self.next_index();
        if pos == 0 {
            self.started = true;
            return Some(Ok(to_f32(self.recon.base())));
        }
        if pos >= self.frame_count() {
            return None;
        }
        let r = self
            .read_frame(pos)
            .and_then(|fd| self.recon.step(&fd).map(to_f32))
            .and_then(|mut p| {
                if let Some(t) = &self.residual {
                    t.apply(pos, &mut p, &mut self.scratch)?;
                }
                Ok(p)
            })
            .and_then(finite_f32)
            .map_err(|e| DecodeError::Frame {
                frame: pos,
                error: Box::new(e),
            });
        Some(r)
    }

    /// Frames the decoder can jump to: 0, 1 and every refresh frame (coded against M'_0).
    pub fn seek_points(&self) -> Vec<usize> {
        let mut v = vec![0];
        v.extend(
            self.starts
                .iter()
                .copied()
                .filter(|&f| f == 1 || self.recon.is_refresh(f)),
        );
        v
    }

    /// Make `frame` the next one [`next_frame`](Self::next_frame) returns; `frame` must be one
    /// of [`seek_points`](Self::seek_points).
    pub fn seek(&mut self, frame: usize) -> Result<(), DecodeError> {
        if frame == 0 || frame == 1 {
            self.recon.rewind();
            self.started = frame == 1;
            self.rigid = None;
            self.coded = None;
            self.last = None;
            self.before = None;
            return Ok(());
        }
        if !self.starts.contains(&frame) || !self.recon.is_refresh(frame) {
            return Err(DecodeError::BadValue {
                what: "seek target",
                detail: format!("frame {frame} is not a seek point"),
            });
        }
        self.recon.seek_refresh(frame)?;
        self.started = true;
        self.rigid = None;
        self.coded = None;
        self.last = None;
        self.before = None;
        Ok(())
    }

    /// Every frame, frame 0 first.
    pub fn decode_all(&mut self) -> Result<Vec<Vec<[f32; 3]>>, DecodeError> {
        let mut out = Vec::with_capacity(self.frame_count());
        while let Some(f) = self.next_frame() {
            out.push(f?);
        }
        Ok(out)
    }
}

impl Iterator for Decoder<'_> {
    type Item = Result<Vec<[f32; 3]>, DecodeError>;
    /// Frames in order, frame 0 first; stop at the first error.
    fn next(&mut self) -> Option<Self::Item> {
        self.next_frame()
    }
}

fn to_f32(p: &[[f64; 3]]) -> Vec<[f32; 3]> {
    p.iter().map(|x| x.map(|c| c as f32)).collect()
}

/// The reconstructor checks its f64 positions are finite, but hostile coefficients or
/// corrections can still put a vertex beyond f32's range (~3.4e38), which the cast turns into
/// ±Inf: such a frame is an error, never output (found by the `stream` fuzz target).
fn finite_f32(f: Vec<[f32; 3]>) -> Result<Vec<[f32; 3]>, DecodeError> {
    match f.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
        None => Ok(f),
        Some(v) => Err(DecodeError::Numerical(format!(
            "vertex {v} is outside the f32 range"
        ))),
    }
}

impl<'a> Decoder<'a> {
    /// Open stream `index` of `extensions.EXT_spectral_animation.streams` of a glTF document;
    /// `buffers` holds the bytes of each glTF buffer in order (the GLB BIN chunk for GLB).
    pub fn open(
        json: &serde_json::Value,
        buffers: &[&'a [u8]],
        index: usize,
    ) -> Result<Decoder<'a>, DecodeError> {
        let descs = crate::gltf::stream_descriptors(json)?;
        let d = descs.get(index).ok_or(DecodeError::BadCount {
            what: "stream index",
            value: index as u64,
            limit: descs.len() as u64,
        })?;
        let bytes = crate::gltf::buffer_view_bytes(json, buffers, d.buffer_view)?;
        // the codec mesh: the primitive itself, or welded through the stream's vertexMap
        let mesh = crate::gltf::read_stream_mesh(json, buffers, d)?;
        let dec = Decoder::from_parts(bytes, &mesh.positions, &mesh.triangles)?;
        if dec.frame_count() != d.frame_count || dec.header.vertex_count as usize != d.vertex_count
        {
            return Err(DecodeError::BadValue {
                what: "stream descriptor",
                detail: format!(
                    "JSON says {} frames of {} vertices, the stream {} of {}",
                    d.frame_count,
                    d.vertex_count,
                    dec.frame_count(),
                    dec.header.vertex_count
                ),
            });
        }
        Ok(dec)
    }
}
