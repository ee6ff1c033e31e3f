//! The stream header of `EXT_spectral_animation`: its limits, flags and fields, written and
//! read (schema/README.md, section "Bitstream"). [`crate::stream`] re-exports it.

use crate::bitstream::{Reader, Writer};
use crate::entropy::MAX_ALPHABET;
use crate::reconstruct::{Quantization, FUNCTIONS, MAX_FREQUENCY_SLOPE};
use crate::stream::coefficient_contexts;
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
/// [`Decoder::from_parts`](crate::stream::Decoder::from_parts)).
pub(crate) const MIN_FRAME_BYTES: u64 = 1;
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
    /// The basis count the encoder asked [`Basis::derive`](crate::basis::Basis::derive) for (≥ `basis_count`, which is cut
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
    /// (parts that move together have nearly equal residuals;
    /// [`rigid_residuals`](crate::stream::rigid_residuals)).
    pub rigid_references: Vec<[u32; 2]>,
}

impl StreamHeader {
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

    /// Read a header written by [`Self::write`], checking every field against the limits
    /// that keep a hostile stream from asking for absurd work.
    pub fn read(r: &mut Reader) -> Result<StreamHeader, DecodeError> {
        if r.take(4, "magic")? != MAGIC {
            return Err(DecodeError::BadMagic { what: "stream" });
        }
        let version = r.u16("version")?;
        if version != VERSION {
            return Err(DecodeError::UnsupportedVersion(version));
        }
        let flags = read_flags(r)?;
        let counts = Counts::read(r)?;
        let refresh_interval = r.u16("refresh interval")? as u32;
        let basis_request = r.u16("basis request")?;
        if basis_request < counts.basis_count || basis_request as u32 > MAX_BASES {
            return Err(DecodeError::BadValue {
                what: "basis request",
                detail: format!("{basis_request} with {} bases", counts.basis_count),
            });
        }
        let quant = read_quantization(r, flags, refresh_interval)?;
        let band_starts = read_band_starts(r, counts.bands, counts.basis_count)?;
        let fl = r.u16("fingerprint length")? as usize;
        let fingerprint = r.take(fl, "fingerprint")?.to_vec();
        let embedded_basis = if flags & FLAG_EMBEDDED != 0 {
            let n = r.u32("embedded basis length")? as usize;
            Some(r.take(n, "embedded basis")?.to_vec())
        } else {
            None
        };
        let tables = read_tables(r, FUNCTIONS * counts.bands + RIGID_CONTEXTS)?;
        let rigid_references = if flags & FLAG_RIGID_REFERENCES != 0 {
            read_rigid_references(r, counts.vertex_count)?
        } else {
            Vec::new()
        };
        Ok(StreamHeader {
            vertex_count: counts.vertex_count,
            triangle_count: counts.triangle_count,
            frame_count: counts.frame_count,
            basis_count: counts.basis_count,
            basis_request,
            quant,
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

/// The flags field: known bits only, and no bit without the one it refines.
fn read_flags(r: &mut Reader) -> Result<u16, DecodeError> {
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
    Ok(flags)
}

/// The header's counts, each within its limit.
struct Counts {
    vertex_count: u32,
    triangle_count: u32,
    frame_count: u32,
    basis_count: u16,
    bands: usize,
}

impl Counts {
    /// Vertex, triangle, frame, basis, band and function counts, in stream order.
    fn read(r: &mut Reader) -> Result<Counts, DecodeError> {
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
        Ok(Counts {
            vertex_count,
            triangle_count,
            frame_count,
            basis_count,
            bands,
        })
    }
}

/// The quantization steps and, where flagged, the frequency slope.
fn read_quantization(
    r: &mut Reader,
    flags: u16,
    refresh_interval: u32,
) -> Result<Quantization, DecodeError> {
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
                detail: format!("{e} quarters (flagged: non-zero, at most ±{MAX_FREQUENCY_SLOPE})"),
            });
        }
        e
    } else {
        0
    };
    Ok(Quantization {
        steps,
        translation_step,
        rotation_step,
        correction_step,
        refresh_interval,
        frequency_slope,
    })
}

/// `bands` band starts: 0 first, then strictly ascending below `basis_count`.
fn read_band_starts(
    r: &mut Reader,
    bands: usize,
    basis_count: u16,
) -> Result<Vec<u16>, DecodeError> {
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
    Ok(band_starts)
}

/// `count` frequency tables, each its alphabet size (at most [`MAX_ALPHABET`]) and counts.
fn read_tables(r: &mut Reader, count: usize) -> Result<Vec<Vec<u32>>, DecodeError> {
    let mut tables = Vec::with_capacity(count);
    for _ in 0..count {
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
    Ok(tables)
}

/// The rigid references ([`StreamHeader::rigid_references`]): their count, then the rotation
/// and the centroid references of every component.
fn read_rigid_references(r: &mut Reader, vertex_count: u32) -> Result<Vec<[u32; 2]>, DecodeError> {
    // each component has at least one vertex, so more components than vertices is bad
    let c = r.varint("rigid reference count")? as usize;
    if c == 0 || c > vertex_count as usize {
        return Err(DecodeError::BadCount {
            what: "rigid reference count",
            value: c as u64,
            limit: vertex_count as u64,
        });
    }
    let mut rigid_references = vec![[0u32; 2]; c];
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
    Ok(rigid_references)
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
