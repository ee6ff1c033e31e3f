//! Alembic (`.abc`, Ogawa container) vertex caches as input.
//!
//! [`read_alembic`] turns an archive into a [`Scene`]: one [`Node`] per object (Xforms with
//! their local matrices per sample, PolyMeshes with their triangulated glTF vertices and
//! point frames); [`convert_with`] writes it as a glTF document with one
//! `EXT_spectral_animation` stream per deforming mesh, and [`originals`] gives `verify` the
//! frames to compare.
//!
//! - **Winding.** Alembic polygons are clockwise seen from the front; glTF's are
//!   counter-clockwise. A polygon `i₀ … i_{k−1}` becomes the fan `(i₀, i_{j+1}, i_j)`,
//!   `j = 1 … k−2`. Faces with fewer than three corners are skipped (counted in a notice).
//! - **Attributes.** UVs (`uv`, V flipped to glTF's top-left origin) and normals (`N`) of any
//!   scope; face-varying or per-face values split points into several glTF vertices, which the
//!   stream's vertex map joins again (codec vertex = Alembic point), so seams cannot crack.
//! - **Frames.** A mesh is a stream when its topology (point count, `.faceCounts`,
//!   `.faceIndices`) is constant and `P` differs between samples; frame *i* is sample *i*
//!   (frame 0, the base mesh, the first sample), at the rate of `P`'s time sampling (uniform
//!   or listed; listed times that are not uniform play at their mean rate, with a notice).
//!   A mesh whose topology changes is named in a notice and written as its first sample.
//! - **Transforms.** Xforms become glTF nodes with translation / rotation / scale; animated
//!   ones become node animation (LINEAR, keyed at the samples' times). An Xform that does not
//!   inherit its parent's transform becomes a scene root.
//! - **Untrusted input.** The file is checked whole ([`check`]) before `ogawa-rs` parses it;
//!   counts are checked against the bytes before anything is sized by them, and all meshes'
//!   samples together may hold at most [`Limits::max_coordinates`] coordinates.
//!
//! [`write`] is a small hand-written Ogawa writer (no crate writes Ogawa) for tests and the
//! generated samples.

pub mod check;
mod gltf;
mod read;
pub mod write;

pub use gltf::{convert_with, originals, AlembicOptions};
pub use read::{compose, mul, IDENTITY};

use super::source::open_regular;
use super::{InputError, InputErrorKind, Limits};
use crate::bake::weld::Weld;
use std::io::Read;
use std::path::Path;

/// Largest Alembic file read: 2 GiB (it is read whole).
pub const MAX_ABC_BYTES: u64 = 1 << 31;

/// An Alembic archive as glTF will show it.
#[derive(Debug, Default, Clone)]
pub struct Scene {
    /// Objects in depth-first order (a parent before its children).
    pub nodes: Vec<Node>,
    /// What was skipped or changed on the way, one line each.
    pub notices: Vec<String>,
}

/// One Alembic object.
#[derive(Debug, Clone)]
pub struct Node {
    pub name: String,
    /// Full Alembic path, `/parent/name`.
    pub path: String,
    /// Index of the parent object in [`Scene::nodes`] (None: a child of the archive's root).
    pub parent: Option<usize>,
    /// Local matrix (column-major, column vectors, the source's units) per sample; empty for
    /// the identity.
    pub xform: Vec<[f64; 16]>,
    /// Time of each entry of `xform`, in seconds.
    pub xform_times: Vec<f64>,
    /// False when the object ignores its parent's transform.
    pub inherits: bool,
    pub mesh: Option<Mesh>,
}

impl Default for Node {
    fn default() -> Self {
        Node {
            name: String::new(),
            path: String::new(),
            parent: None,
            xform: Vec::new(),
            xform_times: Vec::new(),
            inherits: true,
            mesh: None,
        }
    }
}

/// A PolyMesh, triangulated and split for glTF.
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    /// `points[v]`: the Alembic point of glTF vertex `v`.
    pub points: Vec<u32>,
    /// Counter-clockwise triangles of glTF vertices.
    pub triangles: Vec<[u32; 3]>,
    /// Per glTF vertex, glTF's convention (V down from the top).
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Per glTF vertex, unit length (None when the source has none or a zero normal).
    pub normals: Option<Vec<[f32; 3]>>,
    /// `frames[f][p]`: point `p` in sample `f`; one frame unless the mesh deforms.
    pub frames: Vec<Vec<[f32; 3]>>,
    /// Time of each frame, in seconds.
    pub times: Vec<f64>,
    /// First sample whose topology differs from sample 0's, if any.
    pub topology_change: Option<u32>,
    /// Samples of `P` in the source.
    pub samples: u32,
    /// Faces with fewer than three corners, skipped.
    pub skipped_faces: usize,
}

impl Mesh {
    /// Whether this mesh becomes a stream.
    pub fn deforms(&self) -> bool {
        self.frames.len() > 1 && !self.triangles.is_empty()
    }

    /// Frame `f` per glTF vertex.
    pub fn gltf_frame(&self, f: usize) -> Vec<[f32; 3]> {
        self.points
            .iter()
            .map(|&p| self.frames[f][p as usize])
            .collect()
    }

    /// Codec vertices = Alembic points, numbered by their first glTF vertex.
    pub fn weld(&self) -> Weld {
        let n = self.frames.first().map_or(0, Vec::len);
        let mut codec = vec![u32::MAX; n];
        let mut representative = Vec::new();
        let map = self
            .points
            .iter()
            .enumerate()
            .map(|(v, &p)| {
                let c = &mut codec[p as usize];
                if *c == u32::MAX {
                    *c = representative.len() as u32;
                    representative.push(v as u32);
                }
                *c
            })
            .collect();
        Weld {
            map,
            representative,
        }
    }
}

/// A geometry parameter with indices resolved: `items[k]` is the value of item `k` (a point,
/// face or corner as `scope` says), `values` holds `width` floats per value.
#[derive(Debug, Clone)]
pub(crate) struct Param {
    pub scope: String,
    pub width: usize,
    pub values: Vec<f32>,
    pub items: Vec<u32>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Scope {
    Constant,
    Face,
    Point,
    Corner,
}

impl Param {
    fn scope(&self, points: usize, faces: usize, corners: usize) -> Result<Scope, String> {
        let n = self.items.len();
        let s = match self.scope.as_str() {
            "con" => Scope::Constant,
            "uni" => Scope::Face,
            "var" | "vtx" => Scope::Point,
            "fvr" => Scope::Corner,
            _ if n == corners => Scope::Corner,
            _ if n == points => Scope::Point,
            _ if n == faces => Scope::Face,
            _ if n == 1 => Scope::Constant,
            other => return Err(format!("unknown geometry scope {other:?}")),
        };
        let need = match s {
            Scope::Constant => 1,
            Scope::Face => faces,
            Scope::Point => points,
            Scope::Corner => corners,
        };
        if n < need {
            return Err(format!("{n} values where the scope needs {need}"));
        }
        Ok(s)
    }

    fn value(&self, s: Scope, face: usize, point: usize, corner: usize) -> &[f32] {
        let item = match s {
            Scope::Constant => 0,
            Scope::Face => face,
            Scope::Point => point,
            Scope::Corner => corner,
        };
        let k = self.items[item] as usize * self.width;
        &self.values[k..k + self.width]
    }
}

/// A corner's glTF vertex key: its point and the bits of its UV (2) and normal (3).
type Key = (u32, [u32; 5]);

/// Triangulates and splits one PolyMesh (see the module documentation). `frames` are the
/// point frames read; `change` the first sample with another topology.
#[allow(clippy::too_many_arguments)]
pub(crate) fn build_mesh(
    npoints: usize,
    counts: &[i32],
    indices: &[i32],
    uv: Option<Param>,
    normals: Option<Param>,
    frames: Vec<Vec<[f32; 3]>>,
    times: Vec<f64>,
    change: Option<u32>,
    samples: u32,
) -> Result<Mesh, String> {
    check_faces(npoints, counts, indices)?;
    let faces = counts.len();
    let corners = indices.len();
    let attrs = Attributes::resolve(uv.as_ref(), normals.as_ref(), npoints, faces, corners)?;
    let split = attrs.splits();
    let (corner_vertex, vertex_key) = if split {
        split_corners(counts, indices, &attrs)
    } else {
        (indices.iter().map(|&i| i as u32).collect(), Vec::new())
    };
    let capacity = corners.saturating_sub(2 * faces);
    let (triangles, skipped_faces) = fan_triangles(counts, &corner_vertex, capacity);
    let points: Vec<u32> = if split {
        vertex_key.iter().map(|k| k.0).collect()
    } else {
        (0..npoints as u32).collect()
    };
    // per glTF vertex keys: the split ones, else each point's own (its values are per point)
    let keys = if split {
        vertex_key
    } else if attrs.uv.is_some() || attrs.normal.is_some() {
        (0..npoints).map(|p| attrs.key(0, p, 0)).collect()
    } else {
        Vec::new()
    };
    Ok(Mesh {
        points,
        triangles,
        uvs: attrs.uv.map(|_| gltf_uvs(&keys)),
        normals: attrs.normal.and_then(|_| gltf_normals(&keys)),
        frames,
        times,
        topology_change: change,
        samples,
        skipped_faces,
    })
}

/// Checks the faces before anything is indexed by them: no negative corner count, the counts
/// add up to the index count, every index names a point.
fn check_faces(npoints: usize, counts: &[i32], indices: &[i32]) -> Result<(), String> {
    let mut total: u64 = 0;
    for (f, &c) in counts.iter().enumerate() {
        if c < 0 {
            return Err(format!("face {f} has {c} corners"));
        }
        total += c as u64;
    }
    if total != indices.len() as u64 {
        return Err(format!(
            ".faceCounts add up to {total} corners, .faceIndices holds {}",
            indices.len()
        ));
    }
    if let Some((k, &i)) = indices
        .iter()
        .enumerate()
        .find(|(_, &i)| i < 0 || i as usize >= npoints)
    {
        return Err(format!(
            ".faceIndices[{k}] = {i}, not a point (0 … {})",
            npoints as i64 - 1
        ));
    }
    Ok(())
}

/// A mesh's UV and normal parameters with their scopes resolved.
#[derive(Clone, Copy)]
struct Attributes<'a> {
    uv: Option<(&'a Param, Scope)>,
    normal: Option<(&'a Param, Scope)>,
}

impl<'a> Attributes<'a> {
    /// Resolves the scopes of `uv` and `normals` against the mesh's counts (errors name the
    /// parameter: `uv`, `N`).
    fn resolve(
        uv: Option<&'a Param>,
        normals: Option<&'a Param>,
        npoints: usize,
        faces: usize,
        corners: usize,
    ) -> Result<Self, String> {
        let uv = uv
            .map(|p| p.scope(npoints, faces, corners).map(|s| (p, s)))
            .transpose()
            .map_err(|e| format!("uv: {e}"))?;
        let normal = normals
            .map(|p| p.scope(npoints, faces, corners).map(|s| (p, s)))
            .transpose()
            .map_err(|e| format!("N: {e}"))?;
        Ok(Attributes { uv, normal })
    }

    /// Whether a value is per face or per corner, so a point may need several glTF vertices.
    fn splits(&self) -> bool {
        [self.uv.map(|u| u.1), self.normal.map(|n| n.1)]
            .iter()
            .flatten()
            .any(|&s| s == Scope::Corner || s == Scope::Face)
    }

    /// The key of corner `c` (of face `f`, on point `p`): the point and its attribute bits.
    fn key(&self, f: usize, p: usize, c: usize) -> Key {
        let mut k = [0u32; 5];
        if let Some((u, s)) = self.uv {
            let v = u.value(s, f, p, c);
            (k[0], k[1]) = (v[0].to_bits(), v[1].to_bits());
        }
        if let Some((n, s)) = self.normal {
            let v = n.value(s, f, p, c);
            (k[2], k[3], k[4]) = (v[0].to_bits(), v[1].to_bits(), v[2].to_bits());
        }
        (p as u32, k)
    }
}

/// One glTF vertex per distinct corner key: each corner's vertex, and each vertex's key.
/// Vertices are ordered by point, then by first use, so codec order follows point order.
fn split_corners(counts: &[i32], indices: &[i32], attrs: &Attributes) -> (Vec<u32>, Vec<Key>) {
    let mut first: std::collections::HashMap<Key, usize> = std::collections::HashMap::new();
    let mut c = 0;
    for (f, &n) in counts.iter().enumerate() {
        for _ in 0..n {
            let k = attrs.key(f, indices[c] as usize, c);
            let next = first.len();
            first.entry(k).or_insert(next);
            c += 1;
        }
    }
    let mut order: Vec<(Key, usize)> = first.into_iter().collect();
    order.sort_by_key(|(k, at)| (k.0, *at));
    let index: std::collections::HashMap<Key, u32> = order
        .iter()
        .enumerate()
        .map(|(v, (k, _))| (*k, v as u32))
        .collect();
    let mut corner_vertex = vec![0u32; indices.len()];
    let mut c = 0;
    for (f, &n) in counts.iter().enumerate() {
        for _ in 0..n {
            corner_vertex[c] = index[&attrs.key(f, indices[c] as usize, c)];
            c += 1;
        }
    }
    (corner_vertex, order.into_iter().map(|(k, _)| k).collect())
}

/// Fans each clockwise polygon counter-clockwise, `(i₀, i_{j+1}, i_j)`; returns the triangles
/// and the number of faces skipped for having fewer than three corners.
fn fan_triangles(counts: &[i32], corner_vertex: &[u32], capacity: usize) -> (Vec<[u32; 3]>, usize) {
    let mut triangles = Vec::with_capacity(capacity);
    let mut skipped_faces = 0;
    let mut o = 0;
    for &n in counts {
        let n = n as usize;
        if n < 3 {
            skipped_faces += 1;
        } else {
            for j in 1..n - 1 {
                triangles.push([
                    corner_vertex[o],
                    corner_vertex[o + j + 1],
                    corner_vertex[o + j],
                ]);
            }
        }
        o += n;
    }
    (triangles, skipped_faces)
}

/// Per glTF vertex UVs from their keys, V flipped (1 − v) to glTF's top-left origin.
fn gltf_uvs(keys: &[Key]) -> Vec<[f32; 2]> {
    keys.iter()
        .map(|k| [f32::from_bits(k.1[0]), 1.0 - f32::from_bits(k.1[1])])
        .collect()
}

/// Per glTF vertex normals from their keys, scaled to unit length; None when any is not
/// finite (a zero normal in the source).
fn gltf_normals(keys: &[Key]) -> Option<Vec<[f32; 3]>> {
    let n: Vec<[f32; 3]> = keys
        .iter()
        .map(|k| {
            let v = [k.1[2], k.1[3], k.1[4]].map(f32::from_bits);
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            v.map(|x| x / l)
        })
        .collect();
    n.iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
        .then_some(n)
}

/// Whether `path` names an Alembic file (`.abc`, any case).
pub fn is_alembic(path: &str) -> bool {
    path.to_ascii_lowercase().ends_with(".abc")
}

/// Reads an Alembic archive (Ogawa) under the default [`Limits`].
pub fn read_alembic(path: &Path) -> Result<Scene, InputError> {
    read_alembic_with(path, &Limits::default())
}

/// [`read_alembic`] under `limits`.
pub fn read_alembic_with(path: &Path, limits: &Limits) -> Result<Scene, InputError> {
    let (mut r, len) = open_regular(path, MAX_ABC_BYTES, "an Alembic file")?;
    let mut bytes = Vec::with_capacity(len as usize);
    r.read_to_end(&mut bytes)
        .map_err(|e| InputError::new(InputErrorKind::Io, path, format!("cannot read file: {e}")))?;
    read::parse(path, &bytes, limits)
}

/// Parses Alembic bytes (`name` appears in errors), for fuzzing and tests.
pub fn parse_alembic(name: &Path, bytes: &[u8], limits: &Limits) -> Result<Scene, InputError> {
    read::parse(name, bytes, limits)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn param(scope: &str, width: usize, values: Vec<f32>, items: Vec<u32>) -> Param {
        Param {
            scope: scope.into(),
            width,
            values,
            items,
        }
    }

    #[test]
    fn per_face_normals_split_shared_points() {
        // two triangles (Alembic clockwise) sharing the edge 0-2, each with its own normal
        let pts = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let n = param("uni", 3, vec![0.0, 0.0, 2.0, 0.0, 1.0, 1.0], vec![0, 1]);
        let m = build_mesh(
            4,
            &[3, 3],
            &[0, 2, 1, 0, 3, 2],
            None,
            Some(n),
            vec![pts],
            vec![0.0],
            None,
            1,
        )
        .unwrap();
        // points 0 and 2 get one glTF vertex per face; ordered by point
        assert_eq!(m.points, vec![0, 0, 1, 2, 2, 3]);
        assert_eq!(m.triangles, vec![[0, 2, 3], [1, 4, 5]]);
        let nr = m.normals.as_ref().unwrap();
        assert_eq!(nr[0], [0.0, 0.0, 1.0]);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert!((nr[1][1] - h).abs() < 1e-6 && (nr[1][2] - h).abs() < 1e-6);
        let w = m.weld();
        assert_eq!(w.codec_count(), 4);
        assert_eq!(w.map, vec![0, 0, 1, 2, 2, 3]);
    }

    #[test]
    fn bad_counts_and_indices_are_errors() {
        let p = vec![vec![[0.0f32; 3]; 3]];
        let e = build_mesh(
            3,
            &[3, 3],
            &[0, 1, 2],
            None,
            None,
            p.clone(),
            vec![0.0],
            None,
            1,
        );
        assert!(e.unwrap_err().contains("add up to 6"));
        let e = build_mesh(
            3,
            &[3],
            &[0, 1, 3],
            None,
            None,
            p.clone(),
            vec![0.0],
            None,
            1,
        );
        assert!(e.unwrap_err().contains("not a point"));
        let e = build_mesh(3, &[-1], &[], None, None, p.clone(), vec![0.0], None, 1);
        assert!(e.unwrap_err().contains("-1 corners"));
        // too few face-varying values for the corners
        let uv = param("fvr", 2, vec![0.0, 0.0], vec![0, 0]);
        let e = build_mesh(3, &[3], &[0, 1, 2], Some(uv), None, p, vec![0.0], None, 1);
        assert!(e.unwrap_err().contains("uv"));
    }
}
