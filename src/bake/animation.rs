//! Animation evaluation as glTF 2.0 specifies it (§3.11 and Appendix C): STEP, LINEAR
//! (quaternions by shortest-path slerp) and CUBICSPLINE samplers (tangents scaled by the key
//! interval, quaternions normalized afterwards), clamped before the first and after the last
//! key; node local transforms (TRS or matrix) and the hierarchy's world matrices.
//!
//! Everything is evaluated in `f64`.

use super::read::{err, Animation, BakeError, Document, Interpolation, Path, Sampler};
use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion, Vector3};
use serde_json::Value;

/// A node's local transform as translation, rotation (x, y, z, w) and scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trs {
    pub translation: [f64; 3],
    pub rotation: [f64; 4],
    pub scale: [f64; 3],
}

impl Default for Trs {
    fn default() -> Self {
        Trs {
            translation: [0.0; 3],
            rotation: [0.0, 0.0, 0.0, 1.0],
            scale: [1.0; 3],
        }
    }
}

impl Trs {
    /// T · R · S with the usual quaternion-to-matrix formula. The quaternion is used as given:
    /// the spec requires unit quaternions, and files whose keys are slightly off unit (rounded
    /// or quantized keys) then render as three.js renders them (it does not normalize either).
    pub fn matrix(&self) -> Matrix4<f64> {
        let [x, y, z, w] = self.rotation;
        let [sx, sy, sz] = self.scale;
        let (x2, y2, z2) = (x + x, y + y, z + z);
        let (xx, xy, xz) = (x * x2, x * y2, x * z2);
        let (yy, yz, zz) = (y * y2, y * z2, z * z2);
        let (wx, wy, wz) = (w * x2, w * y2, w * z2);
        let [tx, ty, tz] = self.translation;
        Matrix4::new(
            (1.0 - (yy + zz)) * sx,
            (xy - wz) * sy,
            (xz + wy) * sz,
            tx,
            (xy + wz) * sx,
            (1.0 - (xx + zz)) * sy,
            (yz - wx) * sz,
            ty,
            (xz - wy) * sx,
            (yz + wx) * sy,
            (1.0 - (xx + yy)) * sz,
            tz,
            0.0,
            0.0,
            0.0,
            1.0,
        )
    }

    /// Decompose an affine matrix (no shear) into TRS, as engines do for animated nodes that
    /// carry a `matrix` (which the spec forbids, but files have it).
    pub fn from_matrix(m: &Matrix4<f64>) -> Trs {
        let mut cols = [Vector3::zeros(); 3];
        let mut scale = [0.0; 3];
        for c in 0..3 {
            cols[c] = Vector3::new(m[(0, c)], m[(1, c)], m[(2, c)]);
            scale[c] = cols[c].norm();
        }
        let mut r = Matrix3::from_columns(&cols);
        if r.determinant() < 0.0 {
            scale[0] = -scale[0];
        }
        for c in 0..3 {
            if scale[c] != 0.0 {
                for row in 0..3 {
                    r[(row, c)] /= scale[c];
                }
            }
        }
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        Trs {
            translation: [m[(0, 3)], m[(1, 3)], m[(2, 3)]],
            rotation: [q.i, q.j, q.k, q.w],
            scale,
        }
    }
}

/// Evaluate `sampler` at time `t` into `out` (`sampler.components` values).
pub fn sample(s: &Sampler, t: f64, rotation: bool, out: &mut [f64]) {
    let c = s.components;
    let n = s.times.len();
    let cubic = s.interpolation == Interpolation::CubicSpline;
    // Element `e` of key `k`: for CUBICSPLINE 0 = in-tangent, 1 = value, 2 = out-tangent.
    let elem = |k: usize, e: usize| -> &[f64] {
        let base = if cubic { (3 * k + e) * c } else { k * c };
        &s.values[base..base + c]
    };
    let value_of = |k: usize| elem(k, if cubic { 1 } else { 0 });
    // Strictly before the first key: clamp. At the first key itself the interpolation path is
    // taken (u = 0), which for nearly equal rotation keys normalizes them, as three.js does.
    if t < s.times[0] || n == 1 {
        out.copy_from_slice(value_of(0));
        return;
    }
    if t >= s.times[n - 1] {
        out.copy_from_slice(value_of(n - 1));
        return;
    }
    // times[k] <= t < times[k + 1]
    let k = s.times.partition_point(|&x| x <= t) - 1;
    let (t0, t1) = (s.times[k], s.times[k + 1]);
    let dt = t1 - t0;
    let u = if dt > 0.0 { (t - t0) / dt } else { 0.0 };
    match s.interpolation {
        Interpolation::Step => out.copy_from_slice(value_of(k)),
        Interpolation::Linear => {
            let (a, b) = (value_of(k), value_of(k + 1));
            if rotation {
                slerp(a, b, u, out);
            } else {
                for i in 0..c {
                    out[i] = a[i] * (1.0 - u) + b[i] * u;
                }
            }
        }
        Interpolation::CubicSpline => {
            let (v0, b0) = (elem(k, 1), elem(k, 2));
            let (a1, v1) = (elem(k + 1, 0), elem(k + 1, 1));
            let (u2, u3) = (u * u, u * u * u);
            let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
            let h10 = u3 - 2.0 * u2 + u;
            let h01 = -2.0 * u3 + 3.0 * u2;
            let h11 = u3 - u2;
            for i in 0..c {
                out[i] = h00 * v0[i] + h10 * dt * b0[i] + h01 * v1[i] + h11 * dt * a1[i];
            }
            if rotation {
                normalize(out);
            }
        }
    }
}

fn normalize(q: &mut [f64]) {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n > 0.0 {
        q.iter_mut().for_each(|x| *x /= n);
    }
}

/// Shortest-path spherical linear interpolation of quaternions (x, y, z, w). Keys are used as
/// given (see [`Trs::matrix`]); for nearly equal keys a normalized linear interpolation is used
/// (both as three.js's `Quaternion.slerpFlat` does).
pub fn slerp(a: &[f64], b: &[f64], u: f64, out: &mut [f64]) {
    if a == b {
        out.copy_from_slice(a);
        return;
    }
    let mut dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
    let dir = if dot < 0.0 { -1.0 } else { 1.0 };
    dot *= dir;
    if dot < 0.9995 {
        let theta = dot.acos();
        let sin = theta.sin();
        let s0 = ((1.0 - u) * theta).sin() / sin;
        let s1 = (u * theta).sin() / sin;
        for i in 0..4 {
            out[i] = a[i] * s0 + b[i] * s1 * dir;
        }
    } else {
        for i in 0..4 {
            out[i] = a[i] * (1.0 - u) + b[i] * u * dir;
        }
        normalize(out);
    }
}

/// The node graph: parents, an order in which parents come before children, rest transforms.
#[derive(Debug, Clone)]
pub struct Hierarchy {
    pub parent: Vec<Option<usize>>,
    /// Parents before children (every node once).
    pub order: Vec<usize>,
    /// Rest local transform; `matrix` nodes are decomposed lazily (see [`Pose`]).
    pub rest: Vec<Trs>,
    /// `Some` for nodes given by `matrix` (used as is unless the node is animated).
    pub rest_matrix: Vec<Option<Matrix4<f64>>>,
    /// `weights` of each node (overrides the mesh's default morph weights).
    pub node_weights: Vec<Option<Vec<f64>>>,
}

fn f64_array(
    v: &Value,
    key: &str,
    len: usize,
    what: &dyn Fn() -> String,
) -> Result<Option<Vec<f64>>, BakeError> {
    match v.get(key) {
        None => Ok(None),
        Some(Value::Array(a)) => {
            let vals: Option<Vec<f64>> = a.iter().map(Value::as_f64).collect();
            match vals {
                Some(x) if (len == 0 || x.len() == len) && x.iter().all(|f| f.is_finite()) => {
                    Ok(Some(x))
                }
                _ => err(format!("{}: \"{key}\" must be {len} numbers", what())),
            }
        }
        Some(_) => err(format!("{}: \"{key}\" is not an array", what())),
    }
}

impl Hierarchy {
    pub fn new(doc: &Document) -> Result<Hierarchy, BakeError> {
        let n = doc.count("nodes");
        let mut parent = vec![None; n];
        let mut rest = vec![Trs::default(); n];
        let mut rest_matrix = vec![None; n];
        let mut node_weights = vec![None; n];
        for i in 0..n {
            let what = || format!("node {i}");
            let node = doc.get("nodes", i).unwrap();
            if let Some(children) = node.get("children") {
                let Some(children) = children.as_array() else {
                    return err(format!("node {i}: children is not an array"));
                };
                for c in children {
                    let Some(c) = c.as_u64().filter(|&c| (c as usize) < n) else {
                        return err(format!("node {i}: child {c} out of range ({n} nodes)"));
                    };
                    let c = c as usize;
                    if c == i || parent[c].is_some() {
                        return err(format!(
                            "node {c}: has more than one parent or is its own child"
                        ));
                    }
                    parent[c] = Some(i);
                }
            }
            let mut trs = Trs::default();
            if let Some(t) = f64_array(node, "translation", 3, &what)? {
                trs.translation = [t[0], t[1], t[2]];
            }
            if let Some(r) = f64_array(node, "rotation", 4, &what)? {
                trs.rotation = [r[0], r[1], r[2], r[3]];
            }
            if let Some(s) = f64_array(node, "scale", 3, &what)? {
                trs.scale = [s[0], s[1], s[2]];
            }
            if let Some(m) = f64_array(node, "matrix", 16, &what)? {
                let m = Matrix4::from_column_slice(&m);
                trs = Trs::from_matrix(&m);
                rest_matrix[i] = Some(m);
            }
            rest[i] = trs;
            node_weights[i] = f64_array(node, "weights", 0, &what)?;
        }
        // Parents before children; a cycle leaves nodes unvisited.
        let mut order = Vec::with_capacity(n);
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (c, p) in parent.iter().enumerate() {
            if let Some(p) = p {
                children[*p].push(c);
            }
        }
        let mut stack: Vec<usize> = (0..n).filter(|&i| parent[i].is_none()).rev().collect();
        while let Some(i) = stack.pop() {
            order.push(i);
            stack.extend(children[i].iter().rev());
        }
        if order.len() != n {
            let mut seen = vec![false; n];
            for &i in &order {
                seen[i] = true;
            }
            let first = seen.iter().position(|s| !s).unwrap_or(0);
            return err(format!(
                "node {first}: part of a cycle in the node hierarchy"
            ));
        }
        Ok(Hierarchy {
            parent,
            order,
            rest,
            rest_matrix,
            node_weights,
        })
    }

    /// For every node, whether one of `moved` is the node or one of its ancestors: one pass in
    /// hierarchy order, so asking it for many (node, channel) pairs stays linear.
    pub fn moved_subtrees(&self, moved: impl IntoIterator<Item = usize>) -> Vec<bool> {
        let mut out = vec![false; self.parent.len()];
        for m in moved {
            if let Some(o) = out.get_mut(m) {
                *o = true;
            }
        }
        for &i in &self.order {
            if let Some(p) = self.parent[i] {
                out[i] |= out[p];
            }
        }
        out
    }

    /// Whether `ancestor` is `node` or one of its ancestors.
    pub fn is_ancestor_or_self(&self, ancestor: usize, mut node: usize) -> bool {
        loop {
            if node == ancestor {
                return true;
            }
            match self.parent[node] {
                Some(p) => node = p,
                None => return false,
            }
        }
    }

    /// World matrices of every node for local transforms `pose`.
    pub fn world(&self, pose: &Pose) -> Vec<Matrix4<f64>> {
        let n = self.parent.len();
        let mut world = vec![Matrix4::identity(); n];
        for &i in &self.order {
            let local = match (&self.rest_matrix[i], pose.animated[i]) {
                (Some(m), false) => *m,
                _ => pose.local[i].matrix(),
            };
            world[i] = match self.parent[i] {
                Some(p) => world[p] * local,
                None => local,
            };
        }
        world
    }
}

/// Local transforms and morph weights of every node at one time.
#[derive(Debug, Clone)]
pub struct Pose {
    pub local: Vec<Trs>,
    /// Whether a TRS channel drives the node (then a `matrix` node uses its decomposition).
    pub animated: Vec<bool>,
    /// Animated morph weights (`None`: not animated by this clip).
    pub weights: Vec<Option<Vec<f64>>>,
}

impl Pose {
    /// The pose of `anim` at time `t` (nodes it does not drive keep their rest transform).
    pub fn at(h: &Hierarchy, anim: &Animation, t: f64) -> Pose {
        let n = h.parent.len();
        let mut pose = Pose {
            local: h.rest.clone(),
            animated: vec![false; n],
            weights: vec![None; n],
        };
        let mut buf = [0.0f64; 4];
        for ch in &anim.channels {
            let s = &ch.sampler;
            match ch.path {
                Path::Translation => {
                    sample(s, t, false, &mut buf[..3]);
                    pose.local[ch.node].translation = [buf[0], buf[1], buf[2]];
                    pose.animated[ch.node] = true;
                }
                Path::Scale => {
                    sample(s, t, false, &mut buf[..3]);
                    pose.local[ch.node].scale = [buf[0], buf[1], buf[2]];
                    pose.animated[ch.node] = true;
                }
                Path::Rotation => {
                    sample(s, t, true, &mut buf);
                    pose.local[ch.node].rotation = buf;
                    pose.animated[ch.node] = true;
                }
                Path::Weights => {
                    let mut w = vec![0.0; s.components];
                    sample(s, t, false, &mut w);
                    pose.weights[ch.node] = Some(w);
                }
            }
        }
        pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sampler(times: &[f64], values: &[f64], c: usize, i: Interpolation) -> Sampler {
        Sampler {
            times: times.to_vec(),
            values: values.to_vec(),
            components: c,
            interpolation: i,
        }
    }

    #[test]
    fn clamp_step_linear() {
        let s = sampler(&[1.0, 2.0], &[0.0, 10.0], 1, Interpolation::Linear);
        let mut o = [0.0];
        sample(&s, 0.0, false, &mut o);
        assert_eq!(o[0], 0.0);
        sample(&s, 1.25, false, &mut o);
        assert!((o[0] - 2.5).abs() < 1e-12);
        sample(&s, 5.0, false, &mut o);
        assert_eq!(o[0], 10.0);
        let s = sampler(&[1.0, 2.0], &[0.0, 10.0], 1, Interpolation::Step);
        sample(&s, 1.99, false, &mut o);
        assert_eq!(o[0], 0.0);
        sample(&s, 2.0, false, &mut o);
        assert_eq!(o[0], 10.0);
    }

    #[test]
    fn cubic_tangents_scaled_by_interval() {
        // p(u) = v0 h00 + dt b0 h10 + v1 h01 + dt a1 h11 over [0, 2]; tangent 1 everywhere on
        // a straight line p(t) = t gives exactly t.
        let s = sampler(
            &[0.0, 2.0],
            &[1.0, 0.0, 1.0, 1.0, 2.0, 1.0],
            1,
            Interpolation::CubicSpline,
        );
        let mut o = [0.0];
        for t in [0.3, 1.0, 1.7] {
            sample(&s, t, false, &mut o);
            assert!((o[0] - t).abs() < 1e-12, "{t}: {}", o[0]);
        }
    }

    #[test]
    fn slerp_shortest_path() {
        let a = [0.0, 0.0, 0.0, 1.0];
        let h = std::f64::consts::FRAC_1_SQRT_2;
        // -b is the same rotation as b (90° about z); the midpoint must be 45° about z.
        let b = [0.0, 0.0, -h, -h];
        let mut o = [0.0; 4];
        slerp(&a, &b, 0.5, &mut o);
        let ang = 2.0 * o[2].abs().atan2(o[3].abs());
        assert!((ang - std::f64::consts::FRAC_PI_4).abs() < 1e-12, "{o:?}");
        assert!(o[3] > 0.0);
    }
}
