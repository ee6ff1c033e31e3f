//! A small hand-written Ogawa Alembic writer (no crate writes Ogawa), for tests and the
//! generated samples: Xforms (an operation stack, animated or not) and PolyMeshes (points per
//! sample, faces constant or per sample, optional face-varying indexed UVs), under one uniform
//! time sampling.
//!
//! The layout is Alembic's: the 16-byte header (`Ogawa`, frozen flag, version, root group
//! offset); the root group `[version, file version, root object, metadata, time samplings,
//! indexed metadata]`; object groups `[properties, children…, child headers + 32-byte
//! hashes]`; compound groups `[properties…, property headers]`; one link per scalar sample,
//! two per array sample (data, then empty dimensions). Every sample is stored (no
//! changed-range compaction); content keys are zero.

/// One object to write.
#[derive(Debug, Clone)]
pub struct WriteObject {
    pub name: String,
    pub kind: WriteKind,
    pub children: Vec<WriteObject>,
}

/// Alembic Xform operation codes (`type << 4`): scale, translate, rotate (axis + degrees),
/// matrix, rotate about X / Y / Z.
pub const OP_SCALE: u8 = 0x00;
pub const OP_TRANSLATE: u8 = 0x10;
pub const OP_ROTATE: u8 = 0x20;
pub const OP_MATRIX: u8 = 0x30;

/// What an object is.
#[derive(Debug, Clone)]
pub enum WriteKind {
    /// An Xform: operations (outermost first) and their values per sample.
    Xform {
        ops: Vec<u8>,
        vals: Vec<Vec<f64>>,
        inherits: bool,
    },
    /// A PolyMesh: points per sample; faces (Alembic's clockwise winding) once, or per sample
    /// when the topology changes; UVs as face-varying values and one index per corner.
    PolyMesh {
        points: Vec<Vec<[f32; 3]>>,
        counts: Vec<Vec<i32>>,
        indices: Vec<Vec<i32>>,
        uv: Option<(Vec<[f32; 2]>, Vec<u32>)>,
    },
}

const DATA: u64 = 1 << 63;
const POD_BOOL: u32 = 0;
const POD_U8: u32 = 1;
const POD_U32: u32 = 5;
const POD_I32: u32 = 6;
const POD_F32: u32 = 10;
const POD_F64: u32 = 11;

struct W {
    out: Vec<u8>,
}

impl W {
    fn data(&mut self, payload: &[u8]) -> u64 {
        if payload.is_empty() {
            return DATA;
        }
        let pos = self.out.len() as u64;
        self.out
            .extend_from_slice(&(payload.len() as u64).to_le_bytes());
        self.out.extend_from_slice(payload);
        pos | DATA
    }
    /// A sample: 16-byte content key, then the values.
    fn sample(&mut self, values: &[u8]) -> u64 {
        let mut b = vec![0u8; 16];
        b.extend_from_slice(values);
        self.data(&b)
    }
    fn group(&mut self, links: &[u64]) -> u64 {
        if links.is_empty() {
            return 0;
        }
        let pos = self.out.len() as u64;
        self.out
            .extend_from_slice(&(links.len() as u64).to_le_bytes());
        for l in links {
            self.out.extend_from_slice(&l.to_le_bytes());
        }
        pos
    }
}

/// A property of a compound: its group link and header bytes.
struct Prop {
    link: u64,
    header: Vec<u8>,
}

fn put_str(h: &mut Vec<u8>, s: &str) {
    h.extend_from_slice(&(s.len() as u32).to_le_bytes());
    h.extend_from_slice(s.as_bytes());
}

/// A scalar (`array` false) or array property with every sample stored.
#[allow(clippy::too_many_arguments)]
fn value_prop(
    w: &mut W,
    name: &str,
    meta: &str,
    pod: u32,
    extent: u32,
    array: bool,
    samples: &[Vec<u8>],
    animated: bool,
) -> Prop {
    let mut links = Vec::new();
    for s in samples {
        links.push(w.sample(s));
        if array {
            links.push(DATA);
        }
    }
    let link = w.group(&links);
    let kind = if array { 2 } else { 1 };
    let ts = if animated { 0x100 } else { 0 };
    let info = kind | (2 << 2) | (pod << 4) | ts | 0x400 | (extent << 12) | (0xff << 20);
    let mut header = info.to_le_bytes().to_vec();
    header.extend_from_slice(&(samples.len() as u32).to_le_bytes());
    if animated {
        header.extend_from_slice(&1u32.to_le_bytes());
    }
    put_str(&mut header, name);
    put_str(&mut header, meta);
    Prop { link, header }
}

fn compound(w: &mut W, name: &str, meta: &str, props: Vec<Prop>) -> Prop {
    let mut links: Vec<u64> = props.iter().map(|p| p.link).collect();
    let headers: Vec<u8> = props.into_iter().flat_map(|p| p.header).collect();
    links.push(w.data(&headers));
    let link = w.group(&links);
    let info: u32 = (2 << 2) | (0xff << 20);
    let mut header = info.to_le_bytes().to_vec();
    put_str(&mut header, name);
    put_str(&mut header, meta);
    Prop { link, header }
}

fn bytes_f32(v: impl IntoIterator<Item = f32>) -> Vec<u8> {
    v.into_iter().flat_map(f32::to_le_bytes).collect()
}

const XFORM_META: &str = "schema=AbcGeom_Xform_v3;schemaObjTitle=AbcGeom_Xform_v3:.xform";
const MESH_META: &str = "schema=AbcGeom_PolyMesh_v1;schemaBaseType=AbcGeom_GeomBase_v1;schemaObjTitle=AbcGeom_PolyMesh_v1:.geom";

/// Writes an object's group; returns its link and metadata.
fn object(w: &mut W, o: &WriteObject) -> (u64, &'static str) {
    let (schema, meta) = match &o.kind {
        WriteKind::Xform {
            ops,
            vals,
            inherits,
        } => (xform_schema(w, ops, vals, *inherits), XFORM_META),
        WriteKind::PolyMesh {
            points,
            counts,
            indices,
            uv,
        } => (
            mesh_schema(w, points, counts, indices, uv.as_ref()),
            MESH_META,
        ),
    };
    let top = compound(w, "", "", vec![schema]);
    let (children, headers) = children(w, &o.children);
    let mut links = vec![top.link];
    links.extend(children);
    links.push(w.data(&headers));
    (w.group(&links), meta)
}

/// The `.xform` compound: `.inherits`, and `.ops` / `.vals` (f64 per op value, one sample per
/// entry of `vals`) unless `vals` is empty (the identity).
fn xform_schema(w: &mut W, ops: &[u8], vals: &[Vec<f64>], inherits: bool) -> Prop {
    let animated = vals.len() > 1;
    let mut props = vec![value_prop(
        w,
        ".inherits",
        "",
        POD_BOOL,
        1,
        false,
        &[vec![inherits as u8]],
        false,
    )];
    if !vals.is_empty() {
        props.push(value_prop(
            w,
            ".ops",
            "",
            POD_U8,
            ops.len() as u32,
            false,
            &[ops.to_vec()],
            false,
        ));
        props.push(value_prop(
            w,
            ".vals",
            "",
            POD_F64,
            vals.first().map_or(0, Vec::len) as u32,
            false,
            &vals
                .iter()
                .map(|v| v.iter().flat_map(|x| x.to_le_bytes()).collect())
                .collect::<Vec<_>>(),
            animated,
        ));
    }
    compound(w, ".xform", XFORM_META, props)
}

/// The `.geom` compound: `.selfBnds`, `P` (animated when there is more than one sample), the
/// faces (animated when given per sample) and the optional face-varying `uv`.
fn mesh_schema(
    w: &mut W,
    points: &[Vec<[f32; 3]>],
    counts: &[Vec<i32>],
    indices: &[Vec<i32>],
    uv: Option<&(Vec<[f32; 2]>, Vec<u32>)>,
) -> Prop {
    let animated = points.len() > 1;
    let ints = |v: &[Vec<i32>]| -> Vec<Vec<u8>> {
        v.iter()
            .map(|s| s.iter().flat_map(|x| x.to_le_bytes()).collect())
            .collect()
    };
    let topo = counts.len() > 1;
    let mut props = vec![
        value_prop(
            w,
            ".selfBnds",
            "interpretation=box",
            POD_F64,
            6,
            false,
            &[self_bounds(points)],
            false,
        ),
        value_prop(
            w,
            "P",
            "interpretation=point;geoScope=vtx",
            POD_F32,
            3,
            true,
            &points
                .iter()
                .map(|f| bytes_f32(f.iter().flatten().copied()))
                .collect::<Vec<_>>(),
            animated,
        ),
        value_prop(
            w,
            ".faceIndices",
            "",
            POD_I32,
            1,
            true,
            &ints(indices),
            topo,
        ),
        value_prop(w, ".faceCounts", "", POD_I32, 1, true, &ints(counts), topo),
    ];
    if let Some((vals, idx)) = uv {
        props.push(uv_param(w, vals, idx));
    }
    compound(w, ".geom", MESH_META, props)
}

/// `.selfBnds` of every sample's points together: min x y z then max x y z, as f64.
fn self_bounds(points: &[Vec<[f32; 3]>]) -> Vec<u8> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points.iter().flatten() {
        for c in 0..3 {
            lo[c] = lo[c].min(p[c] as f64);
            hi[c] = hi[c].max(p[c] as f64);
        }
    }
    lo.iter().chain(&hi).flat_map(|x| x.to_le_bytes()).collect()
}

/// The `uv` geometry parameter: indexed face-varying values (`.vals`, then one `.indices`
/// entry per corner), constant over time.
fn uv_param(w: &mut W, vals: &[[f32; 2]], idx: &[u32]) -> Prop {
    let v = value_prop(
        w,
        ".vals",
        "interpretation=vector",
        POD_F32,
        2,
        true,
        &[bytes_f32(vals.iter().flatten().copied())],
        false,
    );
    let i = value_prop(
        w,
        ".indices",
        "",
        POD_U32,
        1,
        true,
        &[idx.iter().flat_map(|x| x.to_le_bytes()).collect()],
        false,
    );
    compound(
        w,
        "uv",
        "podName=float32_t;podExtent=2;interpretation=vector;isGeomParam=true;geoScope=fvr",
        vec![v, i],
    )
}

/// Child object groups and their header chunk (names, inline metadata, 32-byte hashes).
fn children(w: &mut W, objs: &[WriteObject]) -> (Vec<u64>, Vec<u8>) {
    let mut links = Vec::new();
    let mut headers = Vec::new();
    for o in objs {
        let (link, meta) = object(w, o);
        links.push(link);
        put_str(&mut headers, &o.name);
        headers.push(0xff);
        put_str(&mut headers, meta);
    }
    headers.extend_from_slice(&[0u8; 32]);
    (links, headers)
}

/// The archive holding `roots`, animated samples `i` at `start + i / fps` seconds.
pub fn write_archive(roots: &[WriteObject], fps: f64, start: f64) -> Vec<u8> {
    let mut w = W {
        out: b"Ogawa\xff\x00\x01".to_vec(),
    };
    w.out.extend_from_slice(&[0u8; 8]);
    let version = w.data(&0i32.to_le_bytes());
    let file_version = w.data(&10709i32.to_le_bytes());
    // the root object: no properties of its own
    let (kids, headers) = children(&mut w, roots);
    let mut links = vec![0u64];
    links.extend(kids);
    links.push(w.data(&headers));
    let root = w.group(&links);
    let meta = w.data(b"_ai_Application=gltf-sac;_ai_DCC_FPS=30");
    let mut ts = Vec::new();
    for (max, tpc, t0) in [(1u32, 1.0, 0.0), (u32::MAX, 1.0 / fps, start)] {
        ts.extend_from_slice(&max.to_le_bytes());
        ts.extend_from_slice(&f64::to_le_bytes(tpc));
        ts.extend_from_slice(&1u32.to_le_bytes());
        ts.extend_from_slice(&f64::to_le_bytes(t0));
    }
    let ts = w.data(&ts);
    let mut indexed = Vec::new();
    for m in ["interpretation=point", "interpretation=box"] {
        indexed.push(m.len() as u8);
        indexed.extend_from_slice(m.as_bytes());
    }
    let indexed = w.data(&indexed);
    let top = w.group(&[version, file_version, root, meta, ts, indexed]);
    w.out[8..16].copy_from_slice(&top.to_le_bytes());
    w.out
}

/// A deforming triangle mesh as an Alembic PolyMesh object: triangles counter-clockwise
/// (glTF, OBJ) are written in Alembic's clockwise order.
pub fn mesh_object(name: &str, triangles: &[[u32; 3]], frames: &[Vec<[f32; 3]>]) -> WriteObject {
    WriteObject {
        name: name.to_string(),
        kind: WriteKind::PolyMesh {
            points: frames.to_vec(),
            counts: vec![vec![3; triangles.len()]],
            indices: vec![triangles
                .iter()
                .flat_map(|t| [t[0] as i32, t[2] as i32, t[1] as i32])
                .collect()],
            uv: None,
        },
        children: Vec::new(),
    }
}

/// The point-cache sequence `seq` as an archive: an identity Xform holding its mesh, at
/// `fps`.
pub fn sequence_archive(seq: &crate::input::Sequence, fps: f64) -> Vec<u8> {
    let mesh = mesh_object(&format!("{}Shape", seq.name), &seq.triangles, &seq.frames);
    let root = WriteObject {
        name: seq.name.clone(),
        kind: WriteKind::Xform {
            ops: Vec::new(),
            vals: Vec::new(),
            inherits: true,
        },
        children: vec![mesh],
    };
    write_archive(&[root], fps, 0.0)
}

/// Rings and segments of the sample tube.
const RINGS: usize = 9;
const SEGMENTS: usize = 12;
/// Frames of the samples, at [`SAMPLE_FPS`].
pub const SAMPLE_FRAMES: usize = 16;
pub const SAMPLE_FPS: f64 = 24.0;

fn point_index(r: usize, s: usize) -> i32 {
    (r * SEGMENTS + s % SEGMENTS) as i32
}

/// The tube's points at frame `f`: twisted about and bent along its axis.
fn tube_frame(f: usize) -> Vec<[f32; 3]> {
    let t = f as f64 / SAMPLE_FRAMES as f64;
    let mut out = Vec::with_capacity(RINGS * SEGMENTS);
    for r in 0..RINGS {
        let y = r as f64 / (RINGS - 1) as f64 * 2.0;
        let twist = 0.9 * (std::f64::consts::TAU * t).sin() * y / 2.0;
        let bend = 0.25 * (std::f64::consts::TAU * t).sin() * y * y / 4.0;
        for s in 0..SEGMENTS {
            let th = s as f64 / SEGMENTS as f64 * std::f64::consts::TAU + twist;
            let radius = 0.5 + 0.1 * (std::f64::consts::PI * y / 2.0).sin();
            out.push([
                (radius * th.cos() + bend) as f32,
                y as f32,
                (radius * th.sin()) as f32,
            ]);
        }
    }
    out
}

/// The tube's side quads in Alembic's clockwise order, optionally triangulated.
fn tube_faces(triangles: bool) -> (Vec<i32>, Vec<i32>) {
    let (mut counts, mut idx) = (Vec::new(), Vec::new());
    for r in 0..RINGS - 1 {
        for s in 0..SEGMENTS {
            let q = [
                point_index(r, s),
                point_index(r, s + 1),
                point_index(r + 1, s + 1),
                point_index(r + 1, s),
            ];
            if triangles {
                counts.extend([3, 3]);
                idx.extend([q[0], q[1], q[2], q[0], q[2], q[3]]);
            } else {
                counts.push(4);
                idx.extend(q);
            }
        }
    }
    (counts, idx)
}

fn tube(name: &str, triangles: bool, frames: usize) -> WriteObject {
    let (counts, indices) = tube_faces(triangles);
    WriteObject {
        name: name.to_string(),
        kind: WriteKind::PolyMesh {
            points: (0..frames).map(tube_frame).collect(),
            counts: vec![counts],
            indices: vec![indices],
            uv: None,
        },
        children: Vec::new(),
    }
}

fn xform(name: &str, ops: Vec<u8>, vals: Vec<Vec<f64>>, children: Vec<WriteObject>) -> WriteObject {
    WriteObject {
        name: name.to_string(),
        kind: WriteKind::Xform {
            ops,
            vals,
            inherits: true,
        },
        children,
    }
}

/// The generated samples (file name, bytes): a deforming triangle mesh; a hierarchy with an
/// animated transform, a static child transform, a deforming and a constant mesh; face-varying
/// UVs with a seam; a quad mesh with an octagonal cap; a mesh whose topology changes beside
/// a deforming one.
pub fn samples() -> Vec<(&'static str, Vec<u8>)> {
    let f = SAMPLE_FRAMES;
    let deform = vec![xform(
        "tube",
        vec![],
        vec![],
        vec![tube("tubeShape", true, f)],
    )];
    let rig_vals = (0..f)
        .map(|i| {
            let t = i as f64 / f as f64;
            vec![1.5 * t, 0.0, 0.0, 0.0, 1.0, 0.0, 90.0 * t]
        })
        .collect();
    let hierarchy = vec![xform(
        "rig",
        vec![OP_TRANSLATE, OP_ROTATE],
        rig_vals,
        vec![
            xform(
                "arm",
                vec![OP_TRANSLATE, OP_SCALE],
                vec![vec![0.0, 0.5, 0.0, 0.5, 0.5, 0.5]],
                vec![tube("armShape", true, f)],
            ),
            xform(
                "base",
                vec![OP_TRANSLATE],
                vec![vec![0.0, -0.2, 0.0]],
                vec![tube("baseShape", false, 1)],
            ),
        ],
    )];
    // face-varying UVs: a (SEGMENTS + 1) × RINGS grid, the seam column doubled
    let mut uv_tube = tube("uvShape", false, f);
    if let WriteKind::PolyMesh { uv, .. } = &mut uv_tube.kind {
        let vals: Vec<[f32; 2]> = (0..RINGS)
            .flat_map(|r| {
                (0..=SEGMENTS)
                    .map(move |s| [s as f32 / SEGMENTS as f32, r as f32 / (RINGS - 1) as f32])
            })
            .collect();
        let at = |r: usize, s: usize| (r * (SEGMENTS + 1) + s) as u32;
        let mut idx = Vec::new();
        for r in 0..RINGS - 1 {
            for s in 0..SEGMENTS {
                idx.extend([at(r, s), at(r, s + 1), at(r + 1, s + 1), at(r + 1, s)]);
            }
        }
        *uv = Some((vals, idx));
    }
    let uvs = vec![xform("uv", vec![], vec![], vec![uv_tube])];
    let mut quad_tube = tube("quadShape", false, f);
    if let WriteKind::PolyMesh {
        counts, indices, ..
    } = &mut quad_tube.kind
    {
        counts[0].push(SEGMENTS as i32);
        indices[0].extend((0..SEGMENTS).map(|s| point_index(RINGS - 1, s)));
    }
    let quads = vec![xform("quad", vec![], vec![], vec![quad_tube])];
    // a "fluid" whose point count and faces change at frame 8
    let blob = |n: usize, k: usize| -> Vec<[f32; 3]> {
        (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                [a.cos() * (1.0 + 0.05 * k as f32), 3.0, a.sin()]
            })
            .collect()
    };
    let fluid = WriteObject {
        name: "fluidShape".into(),
        kind: WriteKind::PolyMesh {
            points: (0..f).map(|k| blob(if k < 8 { 6 } else { 8 }, k)).collect(),
            counts: (0..f).map(|k| vec![if k < 8 { 6 } else { 8 }]).collect(),
            indices: (0..f)
                .map(|k| (0..if k < 8 { 6 } else { 8 }).collect())
                .collect(),
            uv: None,
        },
        children: Vec::new(),
    };
    let topology = vec![
        xform("fluid", vec![], vec![], vec![fluid]),
        xform("tube", vec![], vec![], vec![tube("tubeShape", true, f)]),
    ];
    vec![
        ("deform.abc", write_archive(&deform, SAMPLE_FPS, 0.0)),
        ("hierarchy.abc", write_archive(&hierarchy, SAMPLE_FPS, 0.0)),
        ("uvs.abc", write_archive(&uvs, SAMPLE_FPS, 0.0)),
        ("quads.abc", write_archive(&quads, SAMPLE_FPS, 0.0)),
        ("topology.abc", write_archive(&topology, SAMPLE_FPS, 0.0)),
    ]
}

/// Small archives (under 4 KB) for the fuzz target's seed corpus: a deforming quad with
/// face-varying UVs under an animated Xform, a pentagon beside a degenerate face, and a mesh
/// whose topology changes.
pub fn fuzz_seeds() -> Vec<(&'static str, Vec<u8>)> {
    let quad = |k: usize| {
        let z = 0.1 * k as f32;
        vec![
            [0.0, 0.0, z],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, z],
            [1.0, 0.0, 0.0],
        ]
    };
    let mesh = WriteObject {
        name: "quadShape".into(),
        kind: WriteKind::PolyMesh {
            points: (0..3).map(quad).collect(),
            counts: vec![vec![4]],
            indices: vec![vec![0, 1, 2, 3]],
            uv: Some((
                vec![[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]],
                vec![0, 1, 2, 3],
            )),
        },
        children: Vec::new(),
    };
    let rig = xform(
        "rig",
        vec![OP_TRANSLATE, OP_ROTATE, OP_SCALE],
        (0..3)
            .map(|k| {
                vec![
                    k as f64,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    1.0,
                    30.0 * k as f64,
                    1.0,
                    1.0,
                    1.0,
                ]
            })
            .collect(),
        vec![mesh],
    );
    let poly = WriteObject {
        name: "polyShape".into(),
        kind: WriteKind::PolyMesh {
            points: vec![vec![
                [3.0, 0.0, 0.0],
                [3.0, 1.0, 0.0],
                [4.0, 2.0, 0.0],
                [5.0, 1.0, 0.0],
                [5.0, 0.0, 0.0],
            ]],
            counts: vec![vec![5, 2]],
            indices: vec![vec![0, 1, 2, 3, 4, 0, 1]],
            uv: None,
        },
        children: Vec::new(),
    };
    let fluid = WriteObject {
        name: "fluidShape".into(),
        kind: WriteKind::PolyMesh {
            points: vec![quad(0)[..3].to_vec(), quad(1)],
            counts: vec![vec![3], vec![4]],
            indices: vec![vec![0, 1, 2], vec![0, 1, 2, 3]],
            uv: None,
        },
        children: Vec::new(),
    };
    let matrix = xform(
        "m",
        vec![OP_MATRIX],
        vec![vec![
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 2.0, 3.0, 1.0,
        ]],
        vec![fluid],
    );
    vec![
        ("rig_quad_uv.abc", write_archive(&[rig], 24.0, 1.0 / 24.0)),
        ("polygons.abc", write_archive(&[poly], 24.0, 0.0)),
        ("matrix_topology.abc", write_archive(&[matrix], 30.0, 0.0)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::input::alembic::check::{check_archive, Tree};

    #[test]
    fn archive_layout_is_alembics() {
        let seq = crate::input::Sequence {
            name: "tri".into(),
            triangles: vec![[0, 1, 2]],
            frames: vec![vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]; 2],
            fps: None,
        };
        let b = sequence_archive(&seq, 30.0);
        assert_eq!(&b[..8], b"Ogawa\xff\x00\x01");
        let t = Tree { bytes: &b };
        let root = t
            .group(u64::from_le_bytes(b[8..16].try_into().unwrap()))
            .unwrap();
        assert_eq!(root.len(), 6);
        assert_eq!(t.data(root[1]).unwrap(), 10709i32.to_le_bytes());
        // time samplings: identity, then 1/30 s per sample from 0
        let ts = t.data(root[4]).unwrap();
        assert_eq!(
            f64::from_le_bytes(ts[24 + 4..24 + 12].try_into().unwrap()),
            1.0 / 30.0
        );
        let layout = check_archive(&b).unwrap();
        // .inherits; .selfBnds, P, .faceIndices, .faceCounts
        assert_eq!(layout.props.len(), 5);
        let p = layout.props.values().find(|p| p.extent == 3).unwrap();
        assert_eq!(
            (p.array, p.pod, p.samples, p.time_sampling),
            (true, 10, 2, 1)
        );
        assert_eq!((p.stored(0), p.stored(1)), (0, 1));
    }
}
