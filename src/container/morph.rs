//! Decoded frames as a standard glTF morph-target animation (three.js, Blender, any viewer).
//!
//! Layout: the base mesh primitive (as in the SAC file) with one morph target per frame,
//! target f = frames[f] − base (POSITION deltas, f32 VEC3 with min/max as the spec requires; and
//! optionally NORMAL deltas against the base normals). Mesh `weights` are all 0. One animation
//! with one STEP sampler on the node's `weights`: keyframe f at time f / frame_rate holds the
//! one-hot weight vector on target f. Frame 0 is a target like every other one (usually a zero
//! delta), so frame f always means target f. Target names (`frame_0000`, ...) go in
//! `mesh.extras.targetNames`, which three.js and Blender read.

use super::document::{write_document, OutputFormat, ARRAY_BUFFER};
use super::sac::base_mesh_builder;
use super::{invalid, ContainerError};
use sac_decoder::normals::vertex_normals;
use serde_json::{json, Value};
use std::path::Path;

/// Options of the morph export.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphOptions {
    /// Also write per-frame NORMAL deltas (area-weighted normals of each frame), so lighting
    /// follows the deformation. Doubles the target data.
    pub normals: bool,
}

impl Default for MorphOptions {
    fn default() -> Self {
        MorphOptions { normals: true }
    }
}

fn morph_document(
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    frames: &[Vec<[f32; 3]>],
    frame_rate: f32,
    clip_name: &str,
    opts: &MorphOptions,
) -> Result<(Value, Vec<u8>), ContainerError> {
    if frames.is_empty() {
        return Err(invalid("morph animation needs at least one frame"));
    }
    if !(frame_rate.is_finite() && frame_rate > 0.0) {
        return Err(invalid(format!(
            "frame rate {frame_rate} (must be finite and > 0)"
        )));
    }
    for (f, fr) in frames.iter().enumerate() {
        if fr.len() != base.len() {
            return Err(invalid(format!(
                "frame {f} has {} vertices, the base mesh {}",
                fr.len(),
                base.len()
            )));
        }
        if let Some(v) = fr.iter().position(|p| !p.iter().all(|c| c.is_finite())) {
            return Err(invalid(format!("frame {f} vertex {v} is not finite")));
        }
    }
    let n_frames = frames.len();
    // The weights output holds n_frames² floats; keep it within GLB limits.
    let weights_len = n_frames
        .checked_mul(n_frames)
        .filter(|&w| w <= (1 << 28))
        .ok_or_else(|| ContainerError::TooLarge(format!("{n_frames} frames as morph targets")))?;

    let mut b = base_mesh_builder(base, triangles, clip_name)?;
    let base_normals = opts.normals.then(|| vertex_normals(base, triangles));
    let mut targets = Vec::with_capacity(n_frames);
    for fr in frames {
        let delta: Vec<[f32; 3]> = fr
            .iter()
            .zip(base)
            .map(|(p, q)| [p[0] - q[0], p[1] - q[1], p[2] - q[2]])
            .collect();
        let pos = b.push_vec3(&delta, Some(ARRAY_BUFFER), true);
        let mut t = json!({"POSITION": pos});
        if let Some(bn) = &base_normals {
            let nd: Vec<[f32; 3]> = vertex_normals(fr, triangles)
                .iter()
                .zip(bn)
                .map(|(p, q)| [p[0] - q[0], p[1] - q[1], p[2] - q[2]])
                .collect();
            t["NORMAL"] = json!(b.push_vec3(&nd, Some(ARRAY_BUFFER), false));
        }
        targets.push(t);
    }
    let times: Vec<f32> = (0..n_frames).map(|f| f as f32 / frame_rate).collect();
    if times.windows(2).any(|w| w[1] <= w[0]) {
        return Err(invalid(format!(
            "frame rate {frame_rate} too high for distinct f32 key times over {n_frames} frames"
        )));
    }
    let mut weights = vec![0f32; weights_len];
    for f in 0..n_frames {
        weights[f * n_frames + f] = 1.0;
    }
    let input = b.push_scalars(&times, true);
    let output = b.push_scalars(&weights, false);
    let names: Vec<String> = (0..n_frames).map(|f| format!("frame_{f:04}")).collect();
    {
        let mesh = &mut b.root["meshes"][0];
        mesh["primitives"][0]["targets"] = Value::Array(targets);
        mesh["weights"] = Value::Array(vec![json!(0.0); n_frames]);
        mesh["extras"] = json!({"targetNames": names});
    }
    b.push(
        "animations",
        json!({
            "name": clip_name,
            "samplers": [{"input": input, "output": output, "interpolation": "STEP"}],
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]
        }),
    );
    Ok(b.finish())
}

/// GLB bytes of the morph-target animation (see the module docs).
pub fn morph_animation_glb_bytes(
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    frames: &[Vec<[f32; 3]>],
    frame_rate: f32,
    clip_name: &str,
    opts: &MorphOptions,
) -> Result<Vec<u8>, ContainerError> {
    let (json, bin) = morph_document(base, triangles, frames, frame_rate, clip_name, opts)?;
    super::document::encode_glb(&json, &bin)
}

/// Write decoded frames as a morph-target animation with [`MorphOptions::default`]
/// (GLB, or `.gltf` + `.bin` when `path` ends in `.gltf`). `frames` are all frames, frame 0
/// included; each has `base.len()` vertices.
pub fn write_morph_animation(
    path: &Path,
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    frames: &[Vec<[f32; 3]>],
    frame_rate: f32,
    clip_name: &str,
) -> Result<(), ContainerError> {
    write_morph_animation_with(
        path,
        base,
        triangles,
        frames,
        frame_rate,
        clip_name,
        &MorphOptions::default(),
    )
}

/// [`write_morph_animation`] with explicit options.
pub fn write_morph_animation_with(
    path: &Path,
    base: &[[f32; 3]],
    triangles: &[[u32; 3]],
    frames: &[Vec<[f32; 3]>],
    frame_rate: f32,
    clip_name: &str,
    opts: &MorphOptions,
) -> Result<(), ContainerError> {
    let (json, bin) = morph_document(base, triangles, frames, frame_rate, clip_name, opts)?;
    write_document(path, &json, &bin, OutputFormat::from_path(path))
}
