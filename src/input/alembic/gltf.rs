//! An Alembic [`Scene`] as a glTF document: nodes, meshes, node animation and one stream per
//! deforming mesh, encoded as the glTF path encodes its streams (with rate control when asked).

use super::{read_alembic, Mesh, Node, Scene};
use crate::bake::weld::Weld;
use crate::container::document::{GltfBuilder, ARRAY_BUFFER, FLOAT, UNSIGNED_INT, UNSIGNED_SHORT};
use crate::container::{add_streams, StreamRecord, StreamTarget};
use crate::convert::{rate_extras, Converted, EncodedSummary, Plan, Progress, RateOptions};
use crate::encode::{self, Encoded, EncoderOptions};
use crate::input::Sequence;
use crate::rate::{self, Expansion, SearchOptions};
use crate::verify::DecodedFile;
use sac_decoder::normals::vertex_normals;
use serde_json::json;
use std::path::Path;

/// Options of an Alembic conversion.
#[derive(Debug, Clone, Default)]
pub struct AlembicOptions {
    pub encoder: EncoderOptions,
    /// Rate control: one search per stream, scored on the glTF vertices.
    pub rate: Option<RateOptions>,
    /// Refuse meshes whose topology changes instead of writing their first sample.
    pub strict: bool,
    /// Frames per second of every stream instead of the cache's own rate.
    pub fps: Option<f64>,
}

/// Mean rate of `times` (seconds) and whether they are uniform (within 10⁻⁴ of a step).
fn rate_of(times: &[f64]) -> (f64, bool) {
    let n = times.len();
    let dt = (times[n - 1] - times[0]) / (n - 1) as f64;
    let uniform = times
        .iter()
        .enumerate()
        .all(|(i, t)| (t - (times[0] + i as f64 * dt)).abs() <= 1e-4 * dt.abs());
    (1.0 / dt, uniform)
}

/// The deforming meshes' node indices, in node order: the streams' order.
fn stream_nodes(scene: &Scene) -> Vec<usize> {
    (0..scene.nodes.len())
        .filter(|&i| scene.nodes[i].mesh.as_ref().is_some_and(Mesh::deforms))
        .collect()
}

/// What stream of `mesh` encodes: its codec vertices (the Alembic points) and triangles.
fn sequence(node: &Node, mesh: &Mesh, weld: &Weld, fps: f64) -> Sequence {
    Sequence {
        name: node.name.clone(),
        triangles: weld.codec_triangles(&mesh.triangles),
        frames: mesh
            .frames
            .iter()
            .map(|f| {
                weld.representative
                    .iter()
                    .map(|&v| f[mesh.points[v as usize] as usize])
                    .collect()
            })
            .collect(),
        fps: Some(fps as f32),
    }
}

/// Converts the Alembic file `path` (see the module documentation of [`super`]). The result's
/// `plan` is empty: nothing is baked from a glTF document.
pub fn convert_with(
    path: &Path,
    opts: &AlembicOptions,
    mut progress: impl FnMut(Progress),
) -> Result<Converted, String> {
    let scene = read_alembic(path).map_err(|e| e.to_string())?;
    let mut notices = scene.notices.clone();
    check_meshes(&scene, path, opts.strict, &mut notices)?;
    let streams = stream_nodes(&scene);
    let start = animation_start(&scene);
    let mut b = GltfBuilder::new();
    let mut mesh_of = vec![None; scene.nodes.len()];
    write_nodes(&scene, &mut b, &mut mesh_of);
    write_animation(&scene, &mut b, start, path)?;

    let mut placed = Vec::new();
    let mut summary = Vec::new();
    for (k, &i) in streams.iter().enumerate() {
        let node = &scene.nodes[i];
        let mesh = node.mesh.as_ref().expect("a deforming mesh");
        let fps = stream_fps(path, node, mesh, start, opts.fps, &mut notices)?;
        let spec = StreamSpec {
            stream: k,
            streams: streams.len(),
            index: i,
            node,
            mesh,
            gltf_mesh: mesh_of[i].expect("a deforming mesh has a glTF mesh"),
            fps,
        };
        let (record, target, s) = convert_stream(path, &spec, opts, &mut b, &mut progress)?;
        placed.push((record, target));
        summary.push(s);
    }
    if streams.is_empty() {
        notices.push(format!(
            "{}: no mesh deforms (constant topology, animated P): written as plain glTF without a stream",
            path.display()
        ));
    }
    let (mut json, mut bin) = b.finish();
    add_streams(&mut json, &mut bin, &placed).map_err(|e| e.to_string())?;
    Ok(Converted {
        json,
        bin,
        plan: Plan::default(),
        encoded: summary,
        notices,
    })
}

/// Refuses a topology change under `strict`; notices skipped faces and meshes without faces.
fn check_meshes(
    scene: &Scene,
    path: &Path,
    strict: bool,
    notices: &mut Vec<String>,
) -> Result<(), String> {
    for n in &scene.nodes {
        let Some(m) = &n.mesh else { continue };
        if let Some(i) = m.topology_change {
            if strict {
                return Err(format!(
                    "{}: mesh {} changes topology at sample {i} of {} (--strict)",
                    path.display(),
                    n.path,
                    m.samples
                ));
            }
        }
        if m.skipped_faces > 0 {
            notices.push(format!(
                "{}: mesh {}: {} faces with fewer than 3 corners skipped",
                path.display(),
                n.path,
                m.skipped_faces
            ));
        }
        if m.triangles.is_empty() {
            notices.push(format!(
                "{}: mesh {} has no faces; written as an empty node",
                path.display(),
                n.path
            ));
        }
    }
    Ok(())
}

/// Time of the earliest sample of anything animated (animated Xforms, deforming meshes), in
/// seconds: time 0 of the animation and of every stream (infinite when nothing is animated).
fn animation_start(scene: &Scene) -> f64 {
    scene
        .nodes
        .iter()
        .flat_map(|n| {
            let x = (n.xform.len() > 1).then(|| n.xform_times[0]);
            let m = n.mesh.as_ref().filter(|m| m.deforms()).map(|m| m.times[0]);
            x.into_iter().chain(m)
        })
        .fold(f64::INFINITY, f64::min)
}

/// Frames per second of the stream of `mesh`: `fixed` (`--fps`) or the mean rate of its
/// sample times; notices times that are not uniform and a start after the animation's.
fn stream_fps(
    path: &Path,
    node: &Node,
    mesh: &Mesh,
    start: f64,
    fixed: Option<f64>,
    notices: &mut Vec<String>,
) -> Result<f64, String> {
    let (cache_fps, uniform) = rate_of(&mesh.times);
    if !uniform && fixed.is_none() {
        notices.push(format!(
            "{}: mesh {}: sample times are not uniform; the stream plays them at their mean rate, {cache_fps:.4} fps",
            path.display(),
            node.path
        ));
    }
    let fps = fixed.unwrap_or(cache_fps);
    if !(fps.is_finite() && fps > 0.0) {
        return Err(format!(
            "{}: mesh {}: sample times give a rate of {fps} frames per second",
            path.display(),
            node.path
        ));
    }
    if (mesh.times[0] - start).abs() > 0.5 / fps {
        notices.push(format!(
            "{}: mesh {} starts {:.4} s after the animation; its stream starts with it",
            path.display(),
            node.path,
            mesh.times[0] - start
        ));
    }
    Ok(fps)
}

/// One stream to encode: its place among the streams, its node and meshes, its rate.
struct StreamSpec<'a> {
    /// Index among the streams, and their count (for [`Progress`]).
    stream: usize,
    streams: usize,
    /// Index of `node` in the scene (= its glTF node).
    index: usize,
    node: &'a Node,
    mesh: &'a Mesh,
    /// The glTF mesh written for `mesh`.
    gltf_mesh: usize,
    /// Frames per second.
    fps: f64,
}

/// Encodes one deforming mesh and writes its vertex map (when points split); returns its
/// stream record and target and its line of the report.
fn convert_stream(
    path: &Path,
    spec: &StreamSpec,
    opts: &AlembicOptions,
    b: &mut GltfBuilder,
    progress: &mut impl FnMut(Progress),
) -> Result<(StreamRecord, StreamTarget, EncodedSummary), String> {
    let (node, mesh) = (spec.node, spec.mesh);
    let weld = mesh.weld();
    let seq = sequence(node, mesh, &weld, spec.fps);
    let (enc, options, rate) = encode_stream(&seq, &weld, spec, opts, progress)
        .map_err(|e| format!("{}: mesh {}: {e}", path.display(), node.path))?;
    let seconds = rate.as_ref().map_or(enc.timings.total, |r| r.seconds);
    let record = opts.rate.as_ref().is_some_and(|r| r.record);
    let extras = stream_extras(node, mesh, rate.as_ref(), record);
    let vertex_map = (!weld.is_identity()).then(|| push_map(b, &weld));
    let summary = EncodedSummary {
        clip: node.name.clone(),
        node: spec.index,
        frames: seq.frames.len(),
        gltf_vertices: mesh.points.len(),
        codec_vertices: weld.codec_count(),
        bytes: enc.bytes.len(),
        seconds,
        rate,
    };
    let record = StreamRecord {
        name: node.name.clone(),
        bytes: enc.bytes,
        frame_count: seq.frames.len(),
        frame_rate: spec.fps as f32,
        vertex_count: weld.codec_count(),
        basis: options.basis,
        extras: Some(extras),
    };
    let target = StreamTarget {
        mesh: spec.gltf_mesh,
        primitive: 0,
        node: Some(spec.index),
        vertex_map,
        first_frame: 0,
        normals: sac_decoder::gltf::NormalSource::Computed,
        interpolation: sac_decoder::gltf::FrameInterpolation::Step,
    };
    Ok((record, target, summary))
}

/// Encodes `seq` with the encoder options, or under rate control with the search scored on
/// the glTF vertices; returns the stream, the options used and the search's summary.
fn encode_stream(
    seq: &Sequence,
    weld: &Weld,
    spec: &StreamSpec,
    opts: &AlembicOptions,
    progress: &mut impl FnMut(Progress),
) -> Result<(Encoded, EncoderOptions, Option<rate::Summary>), String> {
    let Some(r) = &opts.rate else {
        let enc = encode::encode(seq, &opts.encoder, |f, n| {
            progress(Progress::Frame {
                stream: spec.stream,
                streams: spec.streams,
                frame: f,
                frames: n,
            })
        })
        .map_err(|e| e.to_string())?;
        return Ok((enc, opts.encoder.clone(), None));
    };
    let vf = seq.frames[0].len() * (seq.frames.len() - 1);
    progress(Progress::Search {
        stream: spec.stream,
        streams: spec.streams,
        clip: &spec.node.name,
        node: spec.index,
        vertex_frames: vf,
    });
    let search = SearchOptions {
        scoring: (!weld.is_identity()).then(|| Expansion {
            vertex_map: weld.map.clone(),
            triangles: spec.mesh.triangles.clone(),
        }),
        ..r.search.clone()
    };
    let rc = rate::search(seq, r.request, &opts.encoder, &search, |t| {
        progress(Progress::Trial {
            stream: spec.stream,
            streams: spec.streams,
            trial: t,
        })
    })
    .map_err(|e| e.to_string())?;
    let s = rc.summary(r.request, vf);
    progress(Progress::Chosen {
        stream: spec.stream,
        streams: spec.streams,
        clip: &spec.node.name,
        node: spec.index,
        rate: &s,
    });
    Ok((rc.encoded, rc.options, Some(s)))
}

/// The stream's `extras`: the Alembic source (path, sample count, first sample time) and the
/// rate control's record; no wall time, so the same input gives the same bytes.
fn stream_extras(
    node: &Node,
    mesh: &Mesh,
    rate: Option<&rate::Summary>,
    record: bool,
) -> serde_json::Value {
    let mut extras = json!({
        "source": {"alembic": node.path, "samples": mesh.samples, "clipStart": mesh.times[0]},
    });
    if let Some(r) = rate {
        extras["rateControl"] = rate_extras(r, record);
    }
    extras
}

fn push_map(b: &mut GltfBuilder, w: &Weld) -> usize {
    let small = w.codec_count() <= 65536;
    let mut bytes = Vec::with_capacity(w.map.len() * 4);
    for &c in &w.map {
        if small {
            bytes.extend_from_slice(&(c as u16).to_le_bytes());
        } else {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    let view = b.push_view(&bytes, None);
    let ct = if small { UNSIGNED_SHORT } else { UNSIGNED_INT };
    b.push(
        "accessors",
        json!({"bufferView": view, "componentType": ct, "count": w.map.len(), "type": "SCALAR"}),
    )
}

/// Translation, rotation (unit quaternion x y z w) and scale of a column-major matrix; the
/// scale's x is negative for a mirroring matrix; shear is lost.
pub fn decompose(m: &[f64; 16]) -> ([f64; 3], [f64; 4], [f64; 3]) {
    let t = [m[12], m[13], m[14]];
    let col = |c: usize| [m[c * 4], m[c * 4 + 1], m[c * 4 + 2]];
    let len = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let (c0, c1, c2) = (col(0), col(1), col(2));
    let det = c0[0] * (c1[1] * c2[2] - c1[2] * c2[1]) - c1[0] * (c0[1] * c2[2] - c0[2] * c2[1])
        + c2[0] * (c0[1] * c1[2] - c0[2] * c1[1]);
    // lengths within rounding of 1 are 1 (a rotation's columns), so unscaled nodes stay so
    let snap = |x: f64| if (x - 1.0).abs() < 1e-12 { 1.0 } else { x };
    let mut s = [snap(len(c0)), snap(len(c1)), snap(len(c2))];
    if det < 0.0 {
        s[0] = -s[0];
    }
    if s.contains(&0.0) {
        return (t, [0.0, 0.0, 0.0, 1.0], s);
    }
    let r = [
        c0.map(|x| x / s[0]),
        c1.map(|x| x / s[1]),
        c2.map(|x| x / s[2]),
    ];
    // r[c][row]
    let (m00, m11, m22) = (r[0][0], r[1][1], r[2][2]);
    let tr = m00 + m11 + m22;
    let q = if tr > 0.0 {
        let w = (1.0 + tr).sqrt() * 2.0;
        [
            (r[1][2] - r[2][1]) / w,
            (r[2][0] - r[0][2]) / w,
            (r[0][1] - r[1][0]) / w,
            0.25 * w,
        ]
    } else if m00 > m11 && m00 > m22 {
        let w = (1.0 + m00 - m11 - m22).sqrt() * 2.0;
        [
            0.25 * w,
            (r[1][0] + r[0][1]) / w,
            (r[2][0] + r[0][2]) / w,
            (r[1][2] - r[2][1]) / w,
        ]
    } else if m11 > m22 {
        let w = (1.0 + m11 - m00 - m22).sqrt() * 2.0;
        [
            (r[1][0] + r[0][1]) / w,
            0.25 * w,
            (r[2][1] + r[1][2]) / w,
            (r[2][0] - r[0][2]) / w,
        ]
    } else {
        let w = (1.0 + m22 - m00 - m11).sqrt() * 2.0;
        [
            (r[2][0] + r[0][2]) / w,
            (r[2][1] + r[1][2]) / w,
            0.25 * w,
            (r[0][1] - r[1][0]) / w,
        ]
    };
    let l = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    (t, q.map(|x| x / l), s)
}

fn write_nodes(scene: &Scene, b: &mut GltfBuilder, mesh_of: &mut [Option<usize>]) {
    let mut roots = Vec::new();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); scene.nodes.len()];
    for (i, n) in scene.nodes.iter().enumerate() {
        match n.parent {
            Some(p) if n.inherits => children[p].push(i),
            _ => roots.push(i),
        }
    }
    for (i, n) in scene.nodes.iter().enumerate() {
        let mut node = json!({"name": n.name});
        if let Some(m) = n.xform.first() {
            let (t, r, s) = decompose(m);
            if t != [0.0; 3] {
                node["translation"] = json!(t);
            }
            if r != [0.0, 0.0, 0.0, 1.0] {
                node["rotation"] = json!(r);
            }
            if s != [1.0; 3] {
                node["scale"] = json!(s);
            }
        }
        if !children[i].is_empty() {
            node["children"] = json!(children[i]);
        }
        if let Some(m) = n.mesh.as_ref().filter(|m| !m.triangles.is_empty()) {
            mesh_of[i] = Some(write_mesh(b, n, m));
            node["mesh"] = json!(mesh_of[i]);
        }
        b.push("nodes", node);
    }
    if !roots.is_empty() {
        b.push("scenes", json!({"nodes": roots}));
        b.root.insert("scene".into(), json!(0));
    }
}

fn write_mesh(b: &mut GltfBuilder, n: &Node, m: &Mesh) -> usize {
    let base = m.gltf_frame(0);
    let normals = m
        .normals
        .clone()
        .unwrap_or_else(|| vertex_normals(&base, &m.triangles));
    let pos = b.push_vec3(&base, Some(ARRAY_BUFFER), true);
    let nrm = b.push_vec3(&normals, Some(ARRAY_BUFFER), false);
    let mut attributes = json!({"POSITION": pos, "NORMAL": nrm});
    if let Some(uv) = &m.uvs {
        let bytes: Vec<u8> = uv
            .iter()
            .flat_map(|v| v.iter().flat_map(|x| x.to_le_bytes()))
            .collect();
        let view = b.push_view(&bytes, Some(ARRAY_BUFFER));
        attributes["TEXCOORD_0"] = json!(b.push(
            "accessors",
            json!({"bufferView": view, "componentType": FLOAT, "count": uv.len(), "type": "VEC2"})
        ));
    }
    let idx = b.push_indices(&m.triangles, base.len());
    b.push(
        "meshes",
        json!({"name": n.name, "primitives": [{"attributes": attributes, "indices": idx, "mode": 4}]}),
    )
}

/// One animation for every animated Xform: LINEAR translation / rotation / scale keyed at the
/// samples' times (from `start`), only the paths that change.
fn write_animation(
    scene: &Scene,
    b: &mut GltfBuilder,
    start: f64,
    path: &Path,
) -> Result<(), String> {
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    for (i, n) in scene.nodes.iter().enumerate() {
        if n.xform.len() < 2 || n.xform.iter().all(|m| m == &n.xform[0]) {
            continue;
        }
        let times: Vec<f32> = n.xform_times.iter().map(|t| (t - start) as f32).collect();
        if times.windows(2).any(|w| w[1] <= w[0]) {
            return Err(format!(
                "{}: Xform {}: sample times do not increase",
                path.display(),
                n.path
            ));
        }
        let trs: Vec<_> = n.xform.iter().map(decompose).collect();
        let mut rot: Vec<[f64; 4]> = trs.iter().map(|x| x.1).collect();
        for k in 1..rot.len() {
            let d: f64 = (0..4).map(|c| rot[k][c] * rot[k - 1][c]).sum();
            if d < 0.0 {
                rot[k] = rot[k].map(|x| -x);
            }
        }
        let input = b.push_scalars(&times, true);
        let mut add =
            |b: &mut GltfBuilder, path: &str, ty: &str, values: Vec<f32>, count: usize| {
                let bytes: Vec<u8> = values.iter().flat_map(|x| x.to_le_bytes()).collect();
                let view = b.push_view(&bytes, None);
                let out = b.push(
                    "accessors",
                    json!({"bufferView": view, "componentType": FLOAT, "count": count, "type": ty}),
                );
                samplers.push(json!({"input": input, "output": out, "interpolation": "LINEAR"}));
                channels.push(
                    json!({"sampler": samplers.len() - 1, "target": {"node": i, "path": path}}),
                );
            };
        let k = trs.len();
        let varies = |a: &[f64], b: &[f64]| a.iter().zip(b).any(|(x, y)| (x - y).abs() > 1e-9);
        if trs.iter().any(|x| varies(&x.0, &trs[0].0)) {
            let v = trs.iter().flat_map(|x| x.0.map(|c| c as f32)).collect();
            add(b, "translation", "VEC3", v, k);
        }
        if rot.iter().any(|r| varies(r, &rot[0])) {
            let v = rot.iter().flat_map(|r| r.map(|c| c as f32)).collect();
            add(b, "rotation", "VEC4", v, k);
        }
        if trs.iter().any(|x| varies(&x.2, &trs[0].2)) {
            let v = trs.iter().flat_map(|x| x.2.map(|c| c as f32)).collect();
            add(b, "scale", "VEC3", v, k);
        }
    }
    if !channels.is_empty() {
        let name = crate::input::clip_name(path);
        b.push(
            "animations",
            json!({"name": name, "samplers": samplers, "channels": channels}),
        );
    }
    Ok(())
}

/// The source frames of every stream of `file` converted from the Alembic file `source`
/// (frame 0 the first sample), matched by the Alembic object path in `extras.source`, per
/// glTF vertex.
pub fn originals(source: &Path, file: &DecodedFile) -> Result<Vec<Vec<Vec<[f32; 3]>>>, String> {
    let scene = read_alembic(source).map_err(|e| e.to_string())?;
    file.clips
        .iter()
        .enumerate()
        .map(|(k, clip)| {
            let obj = clip.extras["source"]["alembic"].as_str().ok_or_else(|| {
                format!(
                    "stream {k} ({}): no extras.source.alembic: not converted from an Alembic file by gltf-sac",
                    clip.name
                )
            })?;
            let mesh = scene
                .nodes
                .iter()
                .find(|n| n.path == obj)
                .and_then(|n| n.mesh.as_ref())
                .filter(|m| m.deforms())
                .ok_or_else(|| {
                    format!(
                        "stream {k} ({}): {} has no deforming mesh {obj}",
                        clip.name,
                        source.display()
                    )
                })?;
            Ok((0..mesh.frames.len()).map(|f| mesh.gltf_frame(f)).collect())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::alembic::compose;

    #[test]
    fn decompose_recovers_translation_rotation_scale() {
        // translate (1, 2, 3), rotate 90° about z, scale (2, 3, 4)
        let m = compose(
            &[0x10, 0x20, 0x00],
            &[1.0, 2.0, 3.0, 0.0, 0.0, 1.0, 90.0, 2.0, 3.0, 4.0],
        );
        let (t, r, s) = decompose(&m);
        assert_eq!(t, [1.0, 2.0, 3.0]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        for (a, b) in r.iter().zip([0.0, 0.0, h, h]) {
            assert!((a - b).abs() < 1e-12, "{r:?}");
        }
        for (a, b) in s.iter().zip([2.0, 3.0, 4.0]) {
            assert!((a - b).abs() < 1e-12, "{s:?}");
        }
        // a mirror: negative x scale
        let (_, _, s) = decompose(&compose(&[0x00], &[-1.0, 1.0, 1.0]));
        assert_eq!(s, [-1.0, 1.0, 1.0]);
    }

    #[test]
    fn sample_rate_of_uniform_and_listed_times() {
        let (fps, uniform) = rate_of(&[1.0 / 24.0, 2.0 / 24.0, 3.0 / 24.0]);
        assert!((fps - 24.0).abs() < 1e-9 && uniform);
        let (fps, uniform) = rate_of(&[0.0, 0.1, 0.3]);
        assert!((fps - 6.666_666_666).abs() < 1e-6 && !uniform);
    }
}
