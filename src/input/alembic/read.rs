//! Reading an Ogawa Alembic archive into a [`Scene`].
//!
//! `ogawa-rs` parses the archive (metadata, time samplings), walks the object tree and reads
//! the property headers. Written here by hand, because `ogawa-rs` 0.4 does not do it: the
//! structural checks before it runs ([`super::check`]); reading the samples of scalar and
//! array properties (it reads an array's sample `i` from link `i` where Ogawa stores two links
//! per sample, data then dimensions, and it takes the changed-sample range of a property that
//! does not state one as starting at 0 where Alembic starts it at 1); the Xform operation
//! stack (its Xform schema does not decode `.ops` / `.vals`); geometry parameters (UVs,
//! normals and their scopes); and the mapping to glTF (winding, triangulation, splitting).

use super::check::{self, Layout, PropInfo, Tree};
use super::{Mesh, Node, Scene};
use crate::input::source::check_point;
use crate::input::{InputError, InputErrorKind, Limits};
use ogawa_rs::{Archive, ArchiveReader, ObjectReader, PropertyReader};
use std::collections::HashMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// `ogawa-rs`'s reader over the file's bytes (already in memory and checked).
struct SliceReader<'a> {
    cur: std::io::Cursor<&'a [u8]>,
}

impl Read for SliceReader<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.cur.read(buf)
    }
}
impl Seek for SliceReader<'_> {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.cur.seek(pos)
    }
}
impl ArchiveReader for SliceReader<'_> {
    fn size(&self) -> u64 {
        self.cur.get_ref().len() as u64
    }
}

/// Alembic POD codes used here.
const POD_BOOL: u8 = 0;
const POD_U8: u8 = 1;
const POD_U32: u8 = 5;
const POD_I32: u8 = 6;
const POD_F32: u8 = 10;
const POD_F64: u8 = 11;

/// Parses `bytes` (the content of `path`, named in errors) under `limits`.
pub fn parse(path: &Path, bytes: &[u8], limits: &Limits) -> Result<Scene, InputError> {
    let layout = check::check_archive(bytes)
        .map_err(|e| InputError::at(path, format!("malformed Alembic archive: {}", e.0)))?;
    let mut rd = SliceReader {
        cur: std::io::Cursor::new(bytes),
    };
    let lib =
        |e: ogawa_rs::OgawaError| InputError::at(path, format!("malformed Alembic archive: {e}"));
    let archive = Archive::new(&mut rd).map_err(lib)?;
    let root = archive.load_root_object(&mut rd).map_err(lib)?;
    let mut r = Reader {
        path,
        tree: Tree { bytes },
        layout,
        rd,
        archive,
        limits: *limits,
        coordinates: 0,
        scene: Scene::default(),
    };
    r.children(&root, None, 0)?;
    Ok(r.scene)
}

struct Reader<'a> {
    path: &'a Path,
    tree: Tree<'a>,
    layout: Layout,
    rd: SliceReader<'a>,
    archive: Archive,
    limits: Limits,
    /// Coordinates read so far (all meshes, all samples), against `limits`.
    coordinates: u64,
    scene: Scene,
}

/// A scalar or array property: its group's links and its header.
struct Prop {
    links: Vec<u64>,
    info: PropInfo,
    meta: HashMap<String, String>,
    name: String,
}

/// A geometry parameter (UV, normal): values, optional indices, scope.
struct GeomParam {
    values: Prop,
    indices: Option<Prop>,
    scope: String,
}

impl<'a> Reader<'a> {
    fn err(&self, obj: &str, msg: impl std::fmt::Display) -> InputError {
        InputError::at(self.path, format!("object {obj}: {msg}"))
    }

    /// Counts `units` of work (a coordinate read, a sample visited) against the coordinate
    /// budget, so that declared sample counts cannot make the reader run long.
    fn spend(&mut self, units: u64, obj: &str, what: &str) -> Result<(), InputError> {
        self.coordinates = self.coordinates.saturating_add(units);
        if self.coordinates > self.limits.max_coordinates {
            return Err(InputError::new(
                InputErrorKind::Limit,
                self.path,
                format!(
                    "object {obj}: {what}: the archive holds more than the limit of {} coordinates",
                    self.limits.max_coordinates
                ),
            ));
        }
        Ok(())
    }

    fn lib(&self, obj: &str) -> impl Fn(ogawa_rs::OgawaError) -> InputError + '_ {
        let obj = obj.to_string();
        move |e| self.err(&obj, format!("malformed Alembic object: {e}"))
    }

    fn children(
        &mut self,
        obj: &ObjectReader,
        parent: Option<usize>,
        depth: usize,
    ) -> Result<(), InputError> {
        for i in 0..obj.children.len() {
            let child = obj
                .load_child(
                    i,
                    &mut self.rd,
                    &self.archive.indexed_meta_data,
                    &self.archive.time_samplings,
                )
                .map_err(|e| {
                    self.err(
                        &obj.children[i].full_name,
                        format!("malformed Alembic object: {e}"),
                    )
                })?;
            let index = self.object(&child, parent)?;
            if depth < check::MAX_DEPTH {
                self.children(&child, index.or(parent), depth + 1)?;
            }
        }
        Ok(())
    }

    /// Adds a node for `obj` (an Xform, a PolyMesh, or any other object as a plain group) and
    /// returns its index.
    fn object(
        &mut self,
        obj: &ObjectReader,
        parent: Option<usize>,
    ) -> Result<Option<usize>, InputError> {
        let path = obj.header.full_name.clone();
        let schema = obj
            .header
            .meta_data
            .tokens
            .get("schema")
            .cloned()
            .unwrap_or_default();
        let mut node = Node {
            name: obj.header.name.clone(),
            path: path.clone(),
            parent,
            ..Node::default()
        };
        // the object's own compound (its type is private to ogawa-rs: used in place)
        let mut schema_props = |name: &str| -> Result<Option<PropertyReader>, InputError> {
            let Some(p) = obj.properties() else {
                return Ok(None);
            };
            let Some(i) = p.find_sub_property_index(name) else {
                return Ok(None);
            };
            let r = p
                .load_sub_property(i, &mut self.rd, &self.archive)
                .map_err(|e| {
                    InputError::at(
                        self.path,
                        format!("object {path}: malformed Alembic object: {e}"),
                    )
                })?;
            match r {
                PropertyReader::Compound(_) => Ok(Some(r)),
                _ => Err(InputError::at(
                    self.path,
                    format!("object {path}: {name} is not a compound property"),
                )),
            }
        };
        match schema.as_str() {
            "AbcGeom_Xform_v3" => {
                if let Some(x) = schema_props(".xform")? {
                    self.xform(&x, &path, &mut node)?;
                }
            }
            "AbcGeom_PolyMesh_v1" => {
                let Some(g) = schema_props(".geom")? else {
                    return Err(self.err(&path, "PolyMesh without its .geom properties"));
                };
                node.mesh = Some(self.mesh(&g, &path)?);
            }
            "" => {}
            other => self.scene.notices.push(format!(
                "{}: object {path} ({other}) is not a PolyMesh or Xform; kept as an empty node",
                self.path.display()
            )),
        }
        self.scene.nodes.push(node);
        Ok(Some(self.scene.nodes.len() - 1))
    }

    fn load(
        &mut self,
        cp: &PropertyReader,
        name: &str,
        obj: &str,
    ) -> Result<Option<PropertyReader>, InputError> {
        let PropertyReader::Compound(cp) = cp else {
            return Err(self.err(obj, format!("looking for {name} in a value property")));
        };
        let Some(i) = cp.find_sub_property_index(name) else {
            return Ok(None);
        };
        let r = cp
            .load_sub_property(i, &mut self.rd, &self.archive)
            .map_err(self.lib(obj))?;
        Ok(Some(r))
    }

    /// A scalar or array property `name` of `cp` with its header, if present.
    fn prop(
        &mut self,
        cp: &PropertyReader,
        name: &str,
        obj: &str,
    ) -> Result<Option<Prop>, InputError> {
        let (group, header) = match self.load(cp, name, obj)? {
            None => return Ok(None),
            Some(PropertyReader::Array(a)) => (a.group, a.header),
            Some(PropertyReader::Scalar(s)) => (s.group, s.header),
            Some(PropertyReader::Compound(_)) => {
                return Err(self.err(obj, format!("{name} is a compound, not a value property")))
            }
        };
        let info = *self
            .layout
            .props
            .get(&group.position)
            .ok_or_else(|| self.err(obj, format!("{name} has no stored samples")))?;
        let links = self
            .tree
            .group(group.position)
            .map_err(|e| self.err(obj, e.0))?;
        Ok(Some(Prop {
            links,
            info,
            meta: header.meta_data.tokens.clone().into_iter().collect(),
            name: name.to_string(),
        }))
    }

    /// The payload of sample `i` of `p` (its 16-byte content key removed).
    fn sample(&self, p: &Prop, i: u32, obj: &str) -> Result<&'a [u8], InputError> {
        let stored = p.info.stored(i);
        let link = stored * if p.info.array { 2 } else { 1 };
        let l = *p.links.get(link).ok_or_else(|| {
            self.err(
                obj,
                format!(
                    "{}: sample {i} is not stored ({} links)",
                    p.name,
                    p.links.len()
                ),
            )
        })?;
        let d = self
            .tree
            .data(l)
            .map_err(|e| self.err(obj, format!("{}: sample {i}: {}", p.name, e.0)))?;
        match d.len() {
            0 => Ok(&[]),
            1..=15 => Err(self.err(
                obj,
                format!(
                    "{}: sample {i} is {} bytes, shorter than its key",
                    p.name,
                    d.len()
                ),
            )),
            _ => Ok(&d[16..]),
        }
    }

    fn expect(&self, p: &Prop, pods: &[u8], extent: u8, obj: &str) -> Result<(), InputError> {
        if !pods.contains(&p.info.pod) || (extent != 0 && p.info.extent != extent) {
            return Err(self.err(
                obj,
                format!(
                    "{} has data type {} × {}, expected {:?} × {extent}",
                    p.name, p.info.pod, p.info.extent, pods
                ),
            ));
        }
        Ok(())
    }

    /// The time of sample `i` of `p`, in seconds.
    fn time(&self, p: &Prop, i: u32, obj: &str) -> Result<f64, InputError> {
        let ts = self
            .archive
            .time_samplings
            .get(p.info.time_sampling)
            .ok_or_else(|| self.err(obj, "time sampling index out of range"))?;
        let n = ts.sampling_type.num_samples_per_cycle;
        let t = if n == u32::MAX {
            *ts.samples.get(i as usize).ok_or_else(|| {
                self.err(
                    obj,
                    format!(
                        "{}: sample {i} has no time ({} times listed)",
                        p.name,
                        ts.samples.len()
                    ),
                )
            })?
        } else if n == 0 || ts.samples.len() != n as usize {
            return Err(self.err(obj, format!("{}: empty time sampling", p.name)));
        } else {
            ts.samples[(i % n) as usize] + (i / n) as f64 * ts.sampling_type.time_per_cycle
        };
        if !t.is_finite() {
            return Err(self.err(obj, format!("{}: sample {i} has a non-finite time", p.name)));
        }
        Ok(t)
    }

    fn xform(&mut self, x: &PropertyReader, obj: &str, node: &mut Node) -> Result<(), InputError> {
        let ops = match self.prop(x, ".ops", obj)? {
            None => Vec::new(),
            Some(p) => {
                self.expect(&p, &[POD_U8], 0, obj)?;
                self.sample(&p, 0, obj)?.to_vec()
            }
        };
        let channels: usize = ops
            .iter()
            .map(|&o| op_channels(o >> 4))
            .sum::<Option<usize>>()
            .ok_or_else(|| self.err(obj, "unknown Xform operation in .ops"))?;
        if let Some(p) = self.prop(x, ".inherits", obj)? {
            self.expect(&p, &[POD_BOOL], 1, obj)?;
            node.inherits = self.sample(&p, 0, obj)?.first().is_none_or(|&b| b != 0);
        }
        let vals = self.prop(x, ".vals", obj)?;
        let Some(vals) = vals else {
            if !ops.is_empty() {
                node.xform = vec![compose(&ops, &op_defaults(&ops))];
                node.xform_times = vec![0.0];
            }
            return Ok(());
        };
        self.expect(&vals, &[POD_F64, POD_F32], 0, obj)?;
        let n = vals.info.samples;
        for i in 0..n {
            self.spend(16, obj, &format!(".vals sample {i}"))?;
            let b = self.sample(&vals, i, obj)?;
            let v: Vec<f64> = if vals.info.pod == POD_F64 {
                b.chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8")))
                    .collect()
            } else {
                b.chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().expect("4")) as f64)
                    .collect()
            };
            if v.len() != channels {
                return Err(self.err(
                    obj,
                    format!(
                        ".vals sample {i} has {} values, the operations need {channels}",
                        v.len()
                    ),
                ));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite() || x.abs() > 1e15) {
                return Err(self.err(obj, format!(".vals sample {i} holds {x}")));
            }
            node.xform.push(compose(&ops, &v));
            node.xform_times.push(self.time(&vals, i, obj)?);
        }
        Ok(())
    }

    fn geom_param(
        &mut self,
        g: &PropertyReader,
        name: &str,
        obj: &str,
    ) -> Result<Option<GeomParam>, InputError> {
        match self.load(g, name, obj)? {
            None => Ok(None),
            Some(c @ PropertyReader::Compound(_)) => {
                let scope = match &c {
                    PropertyReader::Compound(inner) => {
                        inner.header.meta_data.tokens.get("geoScope")
                    }
                    _ => None,
                }
                .cloned()
                .unwrap_or_default();
                let values = self
                    .prop(&c, ".vals", obj)?
                    .ok_or_else(|| self.err(obj, format!("{name} has no .vals")))?;
                let indices = self.prop(&c, ".indices", obj)?;
                Ok(Some(GeomParam {
                    values,
                    indices,
                    scope,
                }))
            }
            Some(_) => {
                let Some(values) = self.prop(g, name, obj)? else {
                    return Ok(None);
                };
                let scope = values.meta.get("geoScope").cloned().unwrap_or_default();
                Ok(Some(GeomParam {
                    values,
                    indices: None,
                    scope,
                }))
            }
        }
    }

    fn mesh(&mut self, g: &PropertyReader, obj: &str) -> Result<Mesh, InputError> {
        let need = |r: &mut Self, name: &str| -> Result<Prop, InputError> {
            r.prop(g, name, obj)?
                .ok_or_else(|| r.err(obj, format!("PolyMesh without {name}")))
        };
        let p = need(self, "P")?;
        let fi = need(self, ".faceIndices")?;
        let fc = need(self, ".faceCounts")?;
        self.expect(&p, &[POD_F32], 3, obj)?;
        self.expect(&fi, &[POD_I32], 1, obj)?;
        self.expect(&fc, &[POD_I32], 1, obj)?;
        let counts = i32s(self.sample(&fc, 0, obj)?);
        let indices = i32s(self.sample(&fi, 0, obj)?);
        let p0 = self.sample(&p, 0, obj)?;
        if p0.len() % 12 != 0 {
            return Err(self.err(
                obj,
                format!("P sample 0 is {} bytes, not whole points", p0.len()),
            ));
        }
        let npoints = p0.len() / 12;
        // topology: point count and faces equal to sample 0's in every sample
        let samples = p.info.samples;
        let mut change = None;
        for i in 1..samples.max(fi.info.samples).max(fc.info.samples) {
            self.spend(1, obj, &format!("sample {i}"))?;
            let differs = (i < samples && self.sample(&p, i, obj)?.len() != p0.len())
                || (i < fi.info.samples
                    && self.sample(&fi, i, obj)? != self.sample(&fi, 0, obj)?)
                || (i < fc.info.samples
                    && self.sample(&fc, i, obj)? != self.sample(&fc, 0, obj)?);
            if differs {
                change = Some(i);
                break;
            }
        }
        let animated = change.is_none()
            && (1..samples).try_fold(false, |acc, i| {
                Ok::<_, InputError>(acc || self.sample(&p, i, obj)? != p0)
            })?;
        let frame_count = if animated { samples } else { 1 };
        let mut frames = Vec::with_capacity(frame_count.min(1 << 16) as usize);
        let mut times = Vec::new();
        for i in 0..frame_count {
            let b = self.sample(&p, i, obj)?;
            self.spend(npoints.max(1) as u64 * 3, obj, &format!("sample {i}"))?;
            let mut f = Vec::with_capacity(npoints);
            for (v, c) in b.chunks_exact(12).enumerate() {
                let q = [0, 4, 8].map(|o| f32::from_le_bytes(c[o..o + 4].try_into().expect("4")));
                check_point(self.path, i as usize, v, q)
                    .map_err(|e| self.err(obj, format!("P: {e}")))?;
                f.push(q);
            }
            frames.push(f);
            times.push(self.time(&p, i, obj)?);
        }
        if let Some(i) = change {
            self.scene.notices.push(format!(
                "{}: mesh {obj} changes topology at sample {i} of {samples} (points or faces differ); written as its first sample",
                self.path.display()
            ));
        }
        let uv = self.geom_param(g, "uv", obj)?;
        let nrm = self.geom_param(g, "N", obj)?;
        let uv = match uv {
            Some(u) => {
                self.expect(&u.values, &[POD_F32], 2, obj)?;
                Some(self.resolve(&u, 2, obj)?)
            }
            None => None,
        };
        let nrm = match nrm {
            Some(u) => {
                self.expect(&u.values, &[POD_F32], 3, obj)?;
                Some(self.resolve(&u, 3, obj)?)
            }
            None => None,
        };
        super::build_mesh(
            npoints, &counts, &indices, uv, nrm, frames, times, change, samples,
        )
        .map_err(|e| self.err(obj, e))
    }

    /// A geometry parameter's values and scope, with indices resolved: (scope, per-item
    /// values) where items are what the scope names (points, faces, corners).
    fn resolve(&self, gp: &GeomParam, width: usize, obj: &str) -> Result<super::Param, InputError> {
        let vb = self.sample(&gp.values, 0, obj)?;
        let vals: Vec<f32> = vb
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4")))
            .collect();
        if !vals.len().is_multiple_of(width) || !vb.len().is_multiple_of(4) {
            return Err(self.err(
                obj,
                format!("{}: values are not whole elements", gp.values.name),
            ));
        }
        if let Some(x) = vals.iter().find(|x| !x.is_finite() || x.abs() > 1e15) {
            return Err(self.err(obj, format!("{} holds {x}", gp.values.name)));
        }
        let n = vals.len() / width;
        let items: Vec<u32> = match &gp.indices {
            None => (0..n as u32).collect(),
            Some(ix) => {
                self.expect(ix, &[POD_U32, POD_I32], 1, obj)?;
                let b = self.sample(ix, 0, obj)?;
                let items: Vec<u32> = b
                    .chunks_exact(4)
                    .map(|c| u32::from_le_bytes(c.try_into().expect("4")))
                    .collect();
                if let Some(&bad) = items.iter().find(|&&i| i as usize >= n) {
                    return Err(self.err(
                        obj,
                        format!("{}.indices names value {bad} of {n}", gp.values.name),
                    ));
                }
                items
            }
        };
        Ok(super::Param {
            scope: gp.scope.clone(),
            width,
            values: vals,
            items,
        })
    }
}

fn i32s(b: &[u8]) -> Vec<i32> {
    b.chunks_exact(4)
        .map(|c| i32::from_le_bytes(c.try_into().expect("4")))
        .collect()
}

/// Channels of an Xform operation type: scale 3, translate 3, rotate 4 (axis, degrees),
/// matrix 16, rotate X / Y / Z 1 (degrees).
fn op_channels(t: u8) -> Option<usize> {
    match t {
        0 | 1 => Some(3),
        2 => Some(4),
        3 => Some(16),
        4..=6 => Some(1),
        _ => None,
    }
}

fn op_defaults(ops: &[u8]) -> Vec<f64> {
    let mut v = Vec::new();
    for &o in ops {
        match o >> 4 {
            0 => v.extend([1.0; 3]),
            3 => v.extend(IDENTITY),
            t => v.extend(std::iter::repeat_n(0.0, op_channels(t).unwrap_or(0))),
        }
    }
    v
}

/// Column-major identity.
pub const IDENTITY: [f64; 16] = [
    1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
];

/// Column-major product a · b.
pub fn mul(a: &[f64; 16], b: &[f64; 16]) -> [f64; 16] {
    let mut m = [0.0; 16];
    for c in 0..4 {
        for r in 0..4 {
            m[c * 4 + r] = (0..4).map(|k| a[k * 4 + r] * b[c * 4 + k]).sum();
        }
    }
    m
}

fn rotation(axis: [f64; 3], degrees: f64) -> [f64; 16] {
    let l = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if l == 0.0 || !l.is_finite() {
        return IDENTITY;
    }
    let [x, y, z] = axis.map(|a| a / l);
    let (s, c) = degrees.to_radians().sin_cos();
    let t = 1.0 - c;
    [
        t * x * x + c,
        t * x * y + s * z,
        t * x * z - s * y,
        0.0,
        t * x * y - s * z,
        t * y * y + c,
        t * y * z + s * x,
        0.0,
        t * x * z + s * y,
        t * y * z - s * x,
        t * z * z + c,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
    ]
}

/// The local matrix (column-major, column vectors) of an Xform operation stack: operations
/// are listed outermost first (translate, rotate, scale applies the scale first), so the
/// matrix is op₀ · op₁ · …; a matrix operation's 16 values are Imath's row-major row-vector
/// matrix, which is the same 16 numbers as the column-major column-vector one.
pub fn compose(ops: &[u8], vals: &[f64]) -> [f64; 16] {
    let mut m = IDENTITY;
    let mut k = 0;
    for &o in ops {
        let t = o >> 4;
        let n = op_channels(t).unwrap_or(0);
        let v = &vals[k..k + n];
        k += n;
        let op = match t {
            0 => {
                let mut s = IDENTITY;
                (s[0], s[5], s[10]) = (v[0], v[1], v[2]);
                s
            }
            1 => {
                let mut s = IDENTITY;
                (s[12], s[13], s[14]) = (v[0], v[1], v[2]);
                s
            }
            2 => rotation([v[0], v[1], v[2]], v[3]),
            3 => v.try_into().expect("16 values"),
            4 => rotation([1.0, 0.0, 0.0], v[0]),
            5 => rotation([0.0, 1.0, 0.0], v[0]),
            _ => rotation([0.0, 0.0, 1.0], v[0]),
        };
        m = mul(&m, &op);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operations_compose_outermost_first() {
        // translate (1, 2, 3), rotate 90° about z, scale 2: the point (1, 0, 0) goes to
        // scale (2, 0, 0), rotate (0, 2, 0), translate (1, 4, 3)
        let ops = [0x10, 0x20, 0x00];
        let vals = [1.0, 2.0, 3.0, 0.0, 0.0, 1.0, 90.0, 2.0, 2.0, 2.0];
        let m = compose(&ops, &vals);
        let p = [m[0] + m[12], m[1] + m[13], m[2] + m[14]];
        for (a, b) in p.iter().zip([1.0, 4.0, 3.0]) {
            assert!((a - b).abs() < 1e-12, "{p:?}");
        }
    }
}
