//! Where the document's meshes stand at rest, so that position grids take their step from the
//! whole asset's size, as gltfpack's one position grid does, rather than from each mesh's own:
//! a small part (an eye, a button) needs no finer grid than the body it sits on, and the
//! error a request bounds is a fraction of the asset's diagonal.

use super::{arr, index};
use nalgebra::{Matrix3, Matrix4, Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;

/// The asset's size at rest and how each mesh's local space maps into it.
pub(super) struct Placement {
    /// Rest world matrix of every node reached from a root ([`world_matrices`]).
    pub world: Vec<Option<Matrix4<f64>>>,
    /// Diagonal of the world-space box of every shown mesh's positions at rest (0 when no
    /// mesh is shown).
    diagonal: f64,
    /// Per mesh, the largest factor by which a node showing it (skinned: a joint's bind
    /// transform) stretches its local space into the world; `None` where it is not shown.
    stretch: Vec<Option<f64>>,
}

impl Placement {
    /// The length in mesh `m`'s local units that spans the asset's world diagonal (for the
    /// mesh's most stretched placement), if the mesh is shown.
    pub fn local_diagonal(&self, m: usize) -> Option<f64> {
        let s = self.stretch.get(m).copied().flatten()?;
        let d = self.diagonal / s;
        (d > 0.0 && d.is_finite()).then_some(d)
    }
}

/// The placement of `json`'s meshes; `views` are the views' bytes (for inverse bind
/// matrices).
pub(super) fn placement(json: &Value, views: &[Vec<u8>]) -> Placement {
    let world = world_matrices(json);
    let meshes = arr(json, "meshes").len();
    let mut stretch: Vec<Option<f64>> = vec![None; meshes];
    let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    for (i, node) in arr(json, "nodes").iter().enumerate() {
        let Some(m) = index(node.get("mesh")).filter(|&m| m < meshes) else {
            continue;
        };
        let Some(w) = world[i] else { continue };
        // skinned: each joint's world matrix times its inverse bind matrix
        let places: Vec<Matrix4<f64>> = match index(node.get("skin")) {
            Some(s) => match skin_bind_transforms(json, views, s, &world) {
                Some(p) => p,
                None => continue,
            },
            None => vec![w],
        };
        let Some(first) = places.first() else {
            continue;
        };
        let s = places.iter().map(largest_stretch).fold(0f64, f64::max);
        stretch[m] = Some(stretch[m].map_or(s, |x: f64| x.max(s)));
        let Some((mlo, mhi)) = mesh_bounds(json, m) else {
            continue;
        };
        for c in 0..8 {
            let p = Vector3::from_fn(|k, _| if c >> k & 1 == 0 { mlo[k] } else { mhi[k] });
            let q = first.transform_point(&p.into());
            lo = lo.inf(&q.coords);
            hi = hi.sup(&q.coords);
        }
    }
    let diagonal = Some((hi - lo).norm())
        .filter(|d| *d > 0.0 && d.is_finite())
        .unwrap_or(0.0);
    Placement {
        world,
        diagonal,
        stretch,
    }
}

/// Rest world matrix of every node reached from a root (`None` for nodes in a cycle or with
/// a malformed transform).
fn world_matrices(json: &Value) -> Vec<Option<Matrix4<f64>>> {
    let nodes = arr(json, "nodes");
    let mut has_parent = vec![false; nodes.len()];
    for n in nodes {
        for c in arr(n, "children").iter().filter_map(|c| index(Some(c))) {
            if let Some(p) = has_parent.get_mut(c) {
                *p = true;
            }
        }
    }
    let mut world: Vec<Option<Matrix4<f64>>> = vec![None; nodes.len()];
    let mut stack: Vec<(usize, Matrix4<f64>)> = (0..nodes.len())
        .filter(|&i| !has_parent[i])
        .map(|i| (i, Matrix4::identity()))
        .collect();
    while let Some((i, parent)) = stack.pop() {
        if world[i].is_some() {
            continue;
        }
        let Some(local) = local_matrix(&nodes[i]) else {
            continue;
        };
        let w = parent * local;
        world[i] = Some(w);
        for c in arr(&nodes[i], "children")
            .iter()
            .filter_map(|c| index(Some(c)))
        {
            if c < nodes.len() && world[c].is_none() {
                stack.push((c, w));
            }
        }
    }
    world
}

fn numbers(v: Option<&Value>, len: usize) -> Option<Option<Vec<f64>>> {
    let Some(v) = v else { return Some(None) };
    let x: Vec<f64> = v
        .as_array()?
        .iter()
        .map(Value::as_f64)
        .collect::<Option<_>>()?;
    (x.len() == len && x.iter().all(|f| f.is_finite())).then_some(Some(x))
}

/// A node's `matrix`, or its T · R · S.
fn local_matrix(n: &Value) -> Option<Matrix4<f64>> {
    if let Some(m) = numbers(n.get("matrix"), 16)? {
        return Some(Matrix4::from_column_slice(&m));
    }
    let t = numbers(n.get("translation"), 3)?.unwrap_or(vec![0.0; 3]);
    let r = numbers(n.get("rotation"), 4)?.unwrap_or(vec![0.0, 0.0, 0.0, 1.0]);
    let s = numbers(n.get("scale"), 3)?.unwrap_or(vec![1.0; 3]);
    let q = UnitQuaternion::from_quaternion(Quaternion::new(r[3], r[0], r[1], r[2]));
    let mut m =
        q.to_homogeneous() * Matrix4::new_nonuniform_scaling(&Vector3::new(s[0], s[1], s[2]));
    m[(0, 3)] = t[0];
    m[(1, 3)] = t[1];
    m[(2, 3)] = t[2];
    Some(m)
}

/// World matrix · inverse bind matrix of every joint of skin `s` (identity inverse bind
/// matrices where the skin has none).
fn skin_bind_transforms(
    json: &Value,
    views: &[Vec<u8>],
    s: usize,
    world: &[Option<Matrix4<f64>>],
) -> Option<Vec<Matrix4<f64>>> {
    let skin = json["skins"].get(s)?;
    let joints: Vec<usize> = arr(skin, "joints")
        .iter()
        .filter_map(|j| index(Some(j)))
        .collect();
    let ibm = match index(skin.get("inverseBindMatrices")) {
        Some(a) => Some(read_mat4(json, views, a)?),
        None => None,
    };
    joints
        .iter()
        .enumerate()
        .map(|(k, &j)| {
            let w = (*world.get(j)?)?;
            let b = ibm
                .as_ref()
                .map_or(Some(Matrix4::identity()), |m| m.get(k).copied())?;
            Some(w * b)
        })
        .collect()
}

/// The f32 MAT4 elements of accessor `a`, when it is one in its view's bytes.
fn read_mat4(json: &Value, views: &[Vec<u8>], a: usize) -> Option<Vec<Matrix4<f64>>> {
    let acc = json["accessors"].get(a)?;
    if acc["componentType"].as_u64() != Some(5126) || acc["type"].as_str() != Some("MAT4") {
        return None;
    }
    let v = index(acc.get("bufferView"))?;
    let start = acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize;
    let stride = json["bufferViews"][v]
        .get("byteStride")
        .and_then(Value::as_u64)
        .unwrap_or(64) as usize;
    let count = acc["count"].as_u64()? as usize;
    (0..count)
        .map(|k| {
            let at = start.checked_add(k.checked_mul(stride)?)?;
            let b = views.get(v)?.get(at..at.checked_add(64)?)?;
            let e: Vec<f64> = b
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
                .collect();
            Some(Matrix4::from_column_slice(&e)).filter(|m| m.iter().all(|x| x.is_finite()))
        })
        .collect()
}

/// The largest column norm of the linear part: how far the transform stretches a unit step
/// along an axis (the scale, for T · R · S).
fn largest_stretch(m: &Matrix4<f64>) -> f64 {
    let l: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into();
    l.column_iter().map(|c| c.norm()).fold(0f64, f64::max)
}

/// The box of mesh `m`'s POSITION accessors from their min / max (normalized integers
/// scaled to their range).
fn mesh_bounds(json: &Value, m: usize) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let (mut lo, mut hi) = (Vector3::repeat(f64::MAX), Vector3::repeat(f64::MIN));
    for p in arr(&json["meshes"][m], "primitives") {
        let Some(acc) =
            index(p.pointer("/attributes/POSITION")).and_then(|a| json["accessors"].get(a))
        else {
            continue;
        };
        let unit = match (
            acc.get("normalized").and_then(Value::as_bool),
            acc["componentType"].as_u64(),
        ) {
            (Some(true), Some(5120)) => 127.0,
            (Some(true), Some(5121)) => 255.0,
            (Some(true), Some(5122)) => 32767.0,
            (Some(true), Some(5123)) => 65535.0,
            _ => 1.0,
        };
        let (Some(Some(a)), Some(Some(b))) =
            (numbers(acc.get("min"), 3), numbers(acc.get("max"), 3))
        else {
            continue;
        };
        lo = lo.inf(&Vector3::new(a[0], a[1], a[2]).map(|x| x / unit));
        hi = hi.sup(&Vector3::new(b[0], b[1], b[2]).map(|x| x / unit));
    }
    (lo.x <= hi.x).then_some((lo, hi))
}
