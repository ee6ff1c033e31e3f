//! The encoder's setup stages: checking the options, the base mesh, the basis, the
//! quantizers and the stream header.

use sac_decoder::basis::Basis;
use sac_decoder::mesh::Topology;
use sac_decoder::reconstruct::Quantization;
use sac_decoder::stream::{default_band_starts, BasisMode, StreamHeader, MAX_BASES};

use super::{EncodeError, EncoderOptions, PreparedBasis, MAX_SIDE_COARSENESS};
use crate::input::Sequence;

/// Check `seq` and `opts` before anything is computed: equal vertex counts, finite positions,
/// indices in range (the frame loop relies on them) and options within their ranges.
pub(super) fn validate(seq: &Sequence, opts: &EncoderOptions) -> Result<(), EncodeError> {
    seq.validate()?;
    let frames = seq.frames.len();
    if frames < 2 {
        return Err(EncodeError::TooFewFrames {
            name: seq.name.clone(),
            frames,
        });
    }
    if opts.bases == 0 || opts.bases > MAX_BASES as usize {
        return Err(EncodeError::Bases);
    }
    if opts.trajectory_components > 0
        && !(opts.trajectory_step.is_finite() && opts.trajectory_step > 0.0)
    {
        return Err(EncodeError::TrajectoryStep(opts.trajectory_step));
    }
    if opts.side_coarseness > MAX_SIDE_COARSENESS {
        return Err(EncodeError::SideCoarseness(opts.side_coarseness));
    }
    for s in [opts.rotation_step, opts.stretch_step] {
        if !(s.is_finite() && s > 0.0) {
            return Err(EncodeError::QuantizationStep(s));
        }
    }
    Ok(())
}

/// Frame 0 as the codec's base mesh.
pub(super) struct BaseMesh {
    /// All vertices of frame 0, in f64.
    pub base: Vec<[f64; 3]>,
    pub topology: Topology,
    /// The referenced vertices' positions, in [`Topology::referenced`] order.
    pub ref_pos: Vec<[f64; 3]>,
    /// The triangles over the referenced vertices.
    pub ref_tris: Vec<[u32; 3]>,
}

/// The base mesh of `seq` (at least 3 referenced vertices).
pub(super) fn base_mesh(seq: &Sequence) -> Result<BaseMesh, EncodeError> {
    let n = seq.frames[0].len();
    let base: Vec<[f64; 3]> = seq.frames[0].iter().map(|p| p.map(|x| x as f64)).collect();
    let topology = Topology::new(n, &seq.triangles).map_err(EncodeError::decoder)?;
    if topology.referenced.len() < 3 {
        return Err(EncodeError::TooFewVertices {
            name: seq.name.clone(),
        });
    }
    let ref_pos: Vec<[f64; 3]> = topology
        .referenced
        .iter()
        .map(|&v| base[v as usize])
        .collect();
    let ref_tris = topology.compact_triangles();
    Ok(BaseMesh {
        base,
        topology,
        ref_pos,
        ref_tris,
    })
}

/// The basis the decoder will use, with its embedded bytes for [`BasisMode::Embedded`]:
/// `prepared` (checked against `opts.bases` and the mesh) or derived now.
pub(super) fn basis(
    seq: &Sequence,
    opts: &EncoderOptions,
    prepared: Option<&PreparedBasis>,
    mesh: &BaseMesh,
) -> Result<(Basis, Option<Vec<u8>>), EncodeError> {
    let derived = match prepared {
        Some(p) => {
            if p.requested != opts.bases || p.basis.vectors.nrows() != mesh.ref_pos.len() {
                return Err(EncodeError::PreparedBasis {
                    name: seq.name.clone(),
                    requested: p.requested,
                    rows: p.basis.vectors.nrows(),
                    bases: opts.bases,
                    vertices: mesh.ref_pos.len(),
                });
            }
            p.basis.clone()
        }
        None => Basis::derive(&mesh.ref_pos, &mesh.ref_tris, opts.bases)
            .map_err(EncodeError::decoder)?,
    };
    Ok(match opts.basis {
        BasisMode::Derived => (derived, None),
        BasisMode::Embedded => {
            // the decoder's own reading of the embedded bytes, so both use the same basis
            let bytes = derived.to_embedded_bytes();
            let b = Basis::from_embedded_bytes(&bytes, mesh.ref_pos.len(), derived.mass.clone())
                .map_err(EncodeError::decoder)?;
            (b, Some(bytes))
        }
    })
}

/// The quantizers of `opts` for a mesh whose frame-0 bounding-box diagonal is `diag`.
pub(super) fn quantization(opts: &EncoderOptions, diag: f64) -> Quantization {
    let side_cap = 4f64.powi(opts.side_coarseness as i32);
    let (r, s) = (opts.rotation_step, opts.stretch_step);
    Quantization {
        steps: [r, r, r, s, s, s, s, s, s],
        // the rigid side information (centroids, component rotations) costs whole varint bytes
        // per value and component; its error is rigid (free in STED) and the closed loop takes
        // the rotation's up in the next frame, so it needs only a quarter of the coefficients'
        // precision, within 2⁻¹⁶…2⁻¹² of the diagonal and 2⁻¹⁴…2⁻¹⁰ rad (upper caps ×4 per
        // step of side_coarseness)
        translation_step: (diag
            * (opts.stretch_step as f64 / 4.0).clamp(1.0 / 65536.0, side_cap / 4096.0))
        .max(f32::MIN_POSITIVE as f64) as f32,
        rotation_step: (opts.rotation_step / 4.0).clamp(1.0 / 16384.0, side_cap as f32 / 1024.0),
        // fine enough that a corrected vertex lands well inside the bound
        correction_step: (diag * (1.0f64 / 4096.0).min(opts.max_error.unwrap_or(1.0) / 4.0))
            .max(f32::MIN_POSITIVE as f64) as f32,
        refresh_interval: opts.refresh_interval,
        frequency_slope: opts.frequency_slope,
    }
}

/// The stream header of `seq` coded with `basis` and `quant`; its tables, rigid references
/// and trajectory-layer coding flags are filled in when the clip is coded.
pub(super) fn header(
    seq: &Sequence,
    opts: &EncoderOptions,
    basis: &Basis,
    embedded: Option<Vec<u8>>,
    quant: &Quantization,
) -> StreamHeader {
    let l = basis.len();
    StreamHeader {
        vertex_count: seq.frames[0].len() as u32,
        triangle_count: seq.triangles.len() as u32,
        frame_count: seq.frames.len() as u32,
        basis_count: l as u16,
        basis_request: opts.bases as u16,
        quant: quant.clone(),
        band_starts: default_band_starts(l),
        fingerprint: basis.fingerprint().bytes,
        embedded_basis: embedded,
        tables: Vec::new(),
        trajectory_residual: opts.trajectory_components > 0,
        trajectory_predicted: false,
        trajectory_contexts: false,
        rigid_references: Vec::new(),
    }
}
