//! The `EXT_spectral_animation` stream: header, segments, and the frame decoder.
//! Byte layout: schema/README.md, section "Bitstream" (this file is its reference reader).

use crate::basis::{Basis, Fingerprint};
use crate::bitstream::{Reader, Writer};
use crate::entropy::{ContextModel, SymbolDecoder, MAX_ALPHABET};
use crate::mesh::Topology;
use crate::reconstruct::{FrameData, Quantization, Reconstructor, FUNCTIONS, MAX_FREQUENCY_SLOPE};
use crate::trajectory::{LayerCoding, LowerNeighbours, TrajectoryResidual};
use crate::DecodeError;

pub const MAGIC: &[u8; 4] = b"SACS";
/// 2: rigid side information range-coded (1: varints; no longer read).
pub const VERSION: u16 = 2;
const FLAG_EMBEDDED: u16 = 1;
/// A trajectory residual layer ([`crate::trajectory`]) follows the segments.
const FLAG_TRAJECTORY: u16 = 2;
/// The header holds a frequency slope of the coefficient steps (an i8 after the correction
/// step; [`Quantization::frequency_slope`]); without it the slope is 0.
const FLAG_FREQUENCY_SLOPE: u16 = 4;
/// Per-component references of the rigid side information follow the tables
/// ([`StreamHeader::rigid_references`]).
const FLAG_RIGID_REFERENCES: u16 = 8;
/// The trajectory layer's per-vertex coefficients are coded as residuals against their lower
/// mesh neighbours' ([`crate::trajectory::LowerNeighbours`]); only with [`FLAG_TRAJECTORY`].
const FLAG_TRAJECTORY_PREDICTED: u16 = 16;
/// The trajectory layer's basis columns are temporal differences and its coefficients have
/// activity contexts ([`crate::trajectory::LayerCoding::Contexts`]); only with
/// [`FLAG_TRAJECTORY_PREDICTED`].
const FLAG_TRAJECTORY_CONTEXTS: u16 = 32;
/// Farthest back (in component index) a rigid reference may point: bounds the encoder's
/// search, and keeps the references cheap varints.
pub const MAX_REFERENCE_DISTANCE: usize = 64;
/// Limits that keep a hostile header from asking for absurd work.
pub const MAX_BASES: u32 = 4096;
pub const MAX_FRAMES: u32 = 1 << 20;
/// Largest basis a stream may ask for, in entries (vertices × bases; 8 bytes each, so 1 GiB):
/// a derived basis costs the file no bytes, so its memory and eigen-solve time cannot be
/// bounded by the file's size; this cap is what bounds them (dance needs 1.4 M entries, a
/// 250 000-vertex mesh at l = 500 fits).
pub const MAX_BASIS_ENTRIES: u64 = 1 << 27;
/// Fewest bytes one frame after frame 0 can take in a stream (its correction count; see
/// [`Decoder::from_parts`]).
const MIN_FRAME_BYTES: u64 = 1;
/// Entropy contexts of the rigid side information, after the coefficients' 9·B: component
/// rotations, then component centroids.
pub const RIGID_CONTEXTS: usize = 2;

/// Which basis the decoder uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BasisMode {
    /// Recomputed from the base mesh and checked against the stored fingerprint.
    Derived,
    /// Read from the stream.
    Embedded,
}

impl BasisMode {
    /// The string the glTF JSON uses (`"derived"` / `"embedded"`).
    pub fn as_str(self) -> &'static str {
        match self {
            BasisMode::Derived => "derived",
            BasisMode::Embedded => "embedded",
        }
    }

    /// Parse the JSON string; None for anything else.
    pub fn parse(s: &str) -> Option<BasisMode> {
        match s {
            "derived" => Some(BasisMode::Derived),
            "embedded" => Some(BasisMode::Embedded),
            _ => None,
        }
    }
}

impl std::fmt::Display for BasisMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Stream header: everything but the segments.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamHeader {
    pub vertex_count: u32,
    pub triangle_count: u32,
    /// All frames, frame 0 (the base mesh) included.
    pub frame_count: u32,
    pub basis_count: u16,
    /// The basis count the encoder asked [`Basis::derive`] for (≥ `basis_count`, which is cut
    /// at a spectral gap): the decoder repeats the same request so the solver runs identically.
    pub basis_request: u16,
    pub quant: Quantization,
    /// First basis index of each band; bands × functions are the entropy contexts.
    pub band_starts: Vec<u16>,
    pub fingerprint: Vec<u8>,
    pub embedded_basis: Option<Vec<u8>>,
    /// Transmitted counts per context: coefficient context t · bands + band, then the
    /// [`RIGID_CONTEXTS`] (rotation, centroid).
    pub tables: Vec<Vec<u32>>,
    /// A trajectory residual layer (u32 length, then its bytes) follows the segments.
    pub trajectory_residual: bool,
    /// Its coefficients are coded against their mesh neighbours' (needs the layer).
    pub trajectory_predicted: bool,
    /// Its basis as temporal differences and its coefficients with activity contexts (needs
    /// `trajectory_predicted`).
    pub trajectory_contexts: bool,
    /// Empty, or per connected component c its references [rotation, centroid]: 0 for none,
    /// else p + 1 for an earlier component p (c − [`MAX_REFERENCE_DISTANCE`] ≤ p < c), whose
    /// temporal residual of the same frame and axis the component's own is coded against
    /// (parts that move together have nearly equal residuals; [`rigid_residuals`]).
    pub rigid_references: Vec<[u32; 2]>,
}

impl StreamHeader {
    pub fn basis_mode(&self) -> BasisMode {
        if self.embedded_basis.is_some() {
            BasisMode::Embedded
        } else {
            BasisMode::Derived
        }
    }

    /// Context id of every coefficient position t·l + k of a frame.
    pub fn contexts(&self) -> Vec<u16> {
        coefficient_contexts(self.basis_count as usize, &self.band_starts)
    }

    pub fn write(&self, w: &mut Writer) {
        w.bytes(MAGIC);
        w.u16(VERSION);
        let mut flags = 0;
        if self.embedded_basis.is_some() {
            flags |= FLAG_EMBEDDED;
        }
        if self.trajectory_residual {
            flags |= FLAG_TRAJECTORY;
        }
        if self.trajectory_predicted {
            flags |= FLAG_TRAJECTORY_PREDICTED;
        }
        if self.trajectory_contexts {
            flags |= FLAG_TRAJECTORY_CONTEXTS;
        }
        if self.quant.frequency_slope != 0 {
            flags |= FLAG_FREQUENCY_SLOPE;
        }
        if !self.rigid_references.is_empty() {
            flags |= FLAG_RIGID_REFERENCES;
        }
        w.u16(flags);
        w.u32(self.vertex_count);
        w.u32(self.triangle_count);
        w.u32(self.frame_count);
        w.u16(self.basis_count);
        w.u8(self.band_starts.len() as u8);
        w.u8(FUNCTIONS as u8);
        w.u16(self.quant.refresh_interval as u16);
        w.u16(self.basis_request);
        for s in self.quant.steps {
            w.f32(s);
        }
        w.f32(self.quant.translation_step);
        w.f32(self.quant.rotation_step);
        w.f32(self.quant.correction_step);
        if self.quant.frequency_slope != 0 {
            w.u8(self.quant.frequency_slope as u8);
        }
        for &b in &self.band_starts {
            w.u16(b);
        }
        w.u16(self.fingerprint.len() as u16);
        w.bytes(&self.fingerprint);
        if let Some(e) = &self.embedded_basis {
            w.u32(e.len() as u32);
            w.bytes(e);
        }
        for t in &self.tables {
            w.varint(t.len() as u32);
            for &c in t {
                w.varint(c);
            }
        }
        if !self.rigid_references.is_empty() {
            w.varint(self.rigid_references.len() as u32);
            for g in 0..2 {
                for r in &self.rigid_references {
                    w.varint(r[g]);
                }
            }
        }
    }

    pub fn read(r: &mut Reader) -> Result<StreamHeader, DecodeError> {
        if r.take(4, "magic")? != MAGIC {
            return Err(DecodeError::BadMagic { what: "stream" });
        }
        let version = r.u16("version")?;
        if version != VERSION {
            return Err(DecodeError::UnsupportedVersion(version));
        }
        let flags = r.u16("flags")?;
        let known = FLAG_EMBEDDED
            | FLAG_TRAJECTORY
            | FLAG_FREQUENCY_SLOPE
            | FLAG_RIGID_REFERENCES
            | FLAG_TRAJECTORY_PREDICTED
            | FLAG_TRAJECTORY_CONTEXTS;
        let orphan = if flags & FLAG_TRAJECTORY_PREDICTED != 0 && flags & FLAG_TRAJECTORY == 0 {
            Some("bit 4 (trajectory prediction) without bit 1 (trajectory layer)")
        } else if flags & FLAG_TRAJECTORY_CONTEXTS != 0 && flags & FLAG_TRAJECTORY_PREDICTED == 0 {
            Some("bit 5 (trajectory contexts) without bit 4 (trajectory prediction)")
        } else {
            None
        };
        if flags & !known != 0 || orphan.is_some() {
            return Err(DecodeError::BadValue {
                what: "flags",
                detail: match orphan {
                    Some(o) => o.into(),
                    None => format!("unknown bits {flags:#x}"),
                },
            });
        }
        let vertex_count = r.u32("vertex count")?;
        let triangle_count = r.u32("triangle count")?;
        let frame_count = r.u32("frame count")?;
        if frame_count == 0 || frame_count > MAX_FRAMES {
            return Err(DecodeError::BadCount {
                what: "frame count",
                value: frame_count as u64,
                limit: MAX_FRAMES as u64,
            });
        }
        let basis_count = r.u16("basis count")?;
        if basis_count == 0 || basis_count as u32 > MAX_BASES || basis_count as u32 > vertex_count {
            return Err(DecodeError::BadCount {
                what: "basis count",
                value: basis_count as u64,
                limit: (MAX_BASES.min(vertex_count)) as u64,
            });
        }
        if vertex_count as u64 * basis_count as u64 > MAX_BASIS_ENTRIES {
            return Err(DecodeError::BadCount {
                what: "basis entries (vertices × bases)",
                value: vertex_count as u64 * basis_count as u64,
                limit: MAX_BASIS_ENTRIES,
            });
        }
        let bands = r.u8("band count")? as usize;
        if bands == 0 || bands > basis_count as usize {
            return Err(DecodeError::BadCount {
                what: "band count",
                value: bands as u64,
                limit: basis_count as u64,
            });
        }
        let functions = r.u8("function count")?;
        if functions as usize != FUNCTIONS {
            return Err(DecodeError::BadValue {
                what: "function count",
                detail: format!("{functions}, expected {FUNCTIONS}"),
            });
        }
        let refresh_interval = r.u16("refresh interval")? as u32;
        let basis_request = r.u16("basis request")?;
        if basis_request < basis_count || basis_request as u32 > MAX_BASES {
            return Err(DecodeError::BadValue {
                what: "basis request",
                detail: format!("{basis_request} with {basis_count} bases"),
            });
        }
        let mut steps = [0f32; FUNCTIONS];
        for s in steps.iter_mut() {
            *s = positive(r.f32("quantization step")?, "quantization step")?;
        }
        let translation_step = positive(r.f32("translation step")?, "translation step")?;
        let rotation_step = positive(r.f32("rotation step")?, "rotation step")?;
        let correction_step = positive(r.f32("correction step")?, "correction step")?;
        let frequency_slope = if flags & FLAG_FREQUENCY_SLOPE != 0 {
            let e = r.u8("frequency slope")? as i8;
            if e == 0 || e.unsigned_abs() > MAX_FREQUENCY_SLOPE as u8 {
                return Err(DecodeError::BadValue {
                    what: "frequency slope",
                    detail: format!(
                        "{e} quarters (flagged: non-zero, at most ±{MAX_FREQUENCY_SLOPE})"
                    ),
                });
            }
            e
        } else {
            0
        };
        let mut band_starts = Vec::with_capacity(bands);
        for i in 0..bands {
            let b = r.u16("band start")?;
            let ok = if i == 0 {
                b == 0
            } else {
                b > band_starts[i - 1] && b < basis_count
            };
            if !ok {
                return Err(DecodeError::BadValue {
                    what: "band start",
                    detail: format!("band {i} starts at {b}"),
                });
            }
            band_starts.push(b);
        }
        let fl = r.u16("fingerprint length")? as usize;
        let fingerprint = r.take(fl, "fingerprint")?.to_vec();
        let embedded_basis = if flags & FLAG_EMBEDDED != 0 {
            let n = r.u32("embedded basis length")? as usize;
            Some(r.take(n, "embedded basis")?.to_vec())
        } else {
            None
        };
        let mut tables = Vec::with_capacity(FUNCTIONS * bands + RIGID_CONTEXTS);
        for _ in 0..FUNCTIONS * bands + RIGID_CONTEXTS {
            let a = r.varint("table alphabet size")? as usize;
            if a == 0 || a > MAX_ALPHABET {
                return Err(DecodeError::BadCount {
                    what: "table alphabet size",
                    value: a as u64,
                    limit: MAX_ALPHABET as u64,
                });
            }
            let mut t = Vec::with_capacity(a);
            for _ in 0..a {
                t.push(r.varint("table count")?);
            }
            tables.push(t);
        }
        let mut rigid_references = Vec::new();
        if flags & FLAG_RIGID_REFERENCES != 0 {
            // each component has at least one vertex, so more components than vertices is bad
            let c = r.varint("rigid reference count")? as usize;
            if c == 0 || c > vertex_count as usize {
                return Err(DecodeError::BadCount {
                    what: "rigid reference count",
                    value: c as u64,
                    limit: vertex_count as u64,
                });
            }
            rigid_references = vec![[0u32; 2]; c];
            for g in 0..2 {
                for (i, slot) in rigid_references.iter_mut().enumerate() {
                    let v = r.varint("rigid reference")?;
                    if v as usize > i || (v > 0 && i - (v as usize - 1) > MAX_REFERENCE_DISTANCE) {
                        return Err(DecodeError::BadValue {
                            what: "rigid reference",
                            detail: format!(
                                "component {i} refers to {v} (0, or an earlier component + 1 at most {MAX_REFERENCE_DISTANCE} back)"
                            ),
                        });
                    }
                    slot[g] = v;
                }
            }
        }
        Ok(StreamHeader {
            vertex_count,
            triangle_count,
            frame_count,
            basis_count,
            basis_request,
            quant: Quantization {
                steps,
                translation_step,
                rotation_step,
                correction_step,
                refresh_interval,
                frequency_slope,
            },
            band_starts,
            fingerprint,
            embedded_basis,
            trajectory_residual: flags & FLAG_TRAJECTORY != 0,
            trajectory_predicted: flags & FLAG_TRAJECTORY_PREDICTED != 0,
            trajectory_contexts: flags & FLAG_TRAJECTORY_CONTEXTS != 0,
            tables,
            rigid_references,
        })
    }
}

fn positive(x: f32, what: &'static str) -> Result<f32, DecodeError> {
    if x > 0.0 {
        Ok(x)
    } else {
        Err(DecodeError::BadValue {
            what,
            detail: format!("{x} is not positive"),
        })
    }
}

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
        // Every frame after frame 0 carries at least one byte of side data (its correction
        // count), so a frame count the remaining bytes cannot hold is rejected before anything
        // is sized by it.
        let min_bytes = (header.frame_count as u64 - 1) * MIN_FRAME_BYTES;
        if min_bytes > r.remaining() as u64 {
            return Err(DecodeError::BadCount {
                what: "frame count (more frames than the stream bytes can hold)",
                value: header.frame_count as u64,
                limit: 1 + r.remaining() as u64 / MIN_FRAME_BYTES,
            });
        }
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
        let residual = match layer {
            Some(bytes) => {
                let nb = header
                    .trajectory_predicted
                    .then(|| LowerNeighbours::new(base.len(), &topology.triangles));
                Some(TrajectoryResidual::parse(
                    bytes,
                    header.vertex_count as usize,
                    header.frame_count as usize,
                    match (&nb, header.trajectory_contexts) {
                        (None, _) => LayerCoding::Plain,
                        (Some(nb), false) => LayerCoding::Predicted(nb),
                        (Some(nb), true) => LayerCoding::Contexts(nb),
                    },
                )?)
            }
            None => None,
        };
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
        let basis = match &header.embedded_basis {
            Some(bytes) => {
                let mass = crate::laplacian::lumped_mass(&ref_pos, &ref_tris);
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
                let b = Basis::derive(&ref_pos, &ref_tris, header.basis_request as usize)?;
                b.check_fingerprint(&Fingerprint {
                    bytes: header.fingerprint.clone(),
                })?;
                b
            }
        };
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
