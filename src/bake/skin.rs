//! Skinning (glTF 2.0 §3.7.3): joint matrix = world(joint) · inverseBindMatrix; a vertex is
//! Σ over every JOINTS_n / WEIGHTS_n set of w · jointMatrix · p, with the weights normalized to
//! sum 1. The skinned mesh node's own transform is ignored, so the result is in world space.

use super::read::{err, get_ref, BakeError, Document, PrimitiveData};
use nalgebra::{Matrix4, Vector4};

#[derive(Debug, Clone)]
pub struct Skin {
    pub index: usize,
    /// Node index of each joint.
    pub joints: Vec<usize>,
    pub inverse_bind: Vec<Matrix4<f64>>,
}

impl Skin {
    pub fn read(doc: &Document, index: usize) -> Result<Skin, BakeError> {
        let what = || format!("skin {index}");
        let sdef = doc.get("skins", index).unwrap();
        let Some(list) = sdef.get("joints").and_then(|j| j.as_array()) else {
            return err(format!("skin {index}: no joints"));
        };
        let n = doc.count("nodes");
        let mut joints = Vec::with_capacity(list.len());
        for j in list {
            match j.as_u64() {
                Some(j) if (j as usize) < n => joints.push(j as usize),
                _ => return err(format!("skin {index}: joint {j} out of range ({n} nodes)")),
            }
        }
        let inverse_bind = match get_ref(
            &doc.json,
            sdef,
            "inverseBindMatrices",
            "accessors",
            &what,
        )? {
            Some(a) => {
                let d = doc.accessor_checked(a, 16, None, "inverseBindMatrices")?;
                if d.count < joints.len() {
                    return err(format!(
                        "accessor {a} (inverseBindMatrices of skin {index}): {} matrices for {} joints",
                        d.count,
                        joints.len()
                    ));
                }
                d.values
                    .chunks_exact(16)
                    .take(joints.len())
                    .map(Matrix4::from_column_slice)
                    .collect()
            }
            None => vec![Matrix4::identity(); joints.len()],
        };
        Ok(Skin {
            index,
            joints,
            inverse_bind,
        })
    }

    /// Every joint index with a nonzero weight must name a joint of this skin.
    pub fn check_primitive(
        &self,
        data: &PrimitiveData,
        mesh: usize,
        prim: usize,
    ) -> Result<(), BakeError> {
        for (set, (joints, weights)) in data.skin_sets.iter().enumerate() {
            for (v, (j, w)) in joints.iter().zip(weights).enumerate() {
                for k in 0..4 {
                    if w[k] != 0.0 && j[k] as usize >= self.joints.len() {
                        return err(format!(
                            "mesh {mesh} primitive {prim}: JOINTS_{set} of vertex {v} names joint {}, skin {} has {} joints",
                            j[k],
                            self.index,
                            self.joints.len()
                        ));
                    }
                }
            }
        }
        Ok(())
    }

    /// Joint matrices for the node world matrices `world`.
    pub fn joint_matrices(&self, world: &[Matrix4<f64>]) -> Vec<Matrix4<f64>> {
        self.joints
            .iter()
            .zip(&self.inverse_bind)
            .map(|(&j, ibm)| world[j] * ibm)
            .collect()
    }

    /// Joints (indices into `joints`) with a nonzero weight somewhere in `data`.
    pub fn used_joints(&self, data: &PrimitiveData) -> Vec<usize> {
        let mut used = vec![false; self.joints.len()];
        for (joints, weights) in &data.skin_sets {
            for (j, w) in joints.iter().zip(weights) {
                for k in 0..4 {
                    if w[k] != 0.0 {
                        if let Some(u) = used.get_mut(j[k] as usize) {
                            *u = true;
                        }
                    }
                }
            }
        }
        (0..used.len()).filter(|&i| used[i]).collect()
    }
}

/// Whether every used joint moved by the same rigid motion from `first` to `now`.
pub fn moves_rigidly(first: &[Matrix4<f64>], now: &[Matrix4<f64>], used: &[usize]) -> bool {
    let Some(&j0) = used.first() else {
        return true;
    };
    let Some(inv) = first[j0].try_inverse() else {
        return false;
    };
    let m = now[j0] * inv;
    used.iter().all(|&j| {
        let expect = m * first[j];
        let scale = 1.0 + now[j].abs().max();
        (expect - now[j]).abs().max() <= 1e-9 * scale
    })
}

/// Skinned positions of `local` (the morphed positions of `data`) for `joint_mats`.
///
/// Weights are normalized over all sets; a vertex whose weights sum to 0 follows the first
/// joint of its first set (as three.js does).
pub fn apply(
    data: &PrimitiveData,
    local: &[[f64; 3]],
    joint_mats: &[Matrix4<f64>],
) -> Vec<[f64; 3]> {
    blend(data, local, 1.0, joint_mats)
}

/// Skinned normals of `normals` (the morphed normals of `data`): Σ w · (linear part of the
/// joint matrix) · n with the weights normalized as in [`apply`], in world space, not
/// normalized. This is what three.js does (its skinning matrix applied to the normal as a
/// direction), which for joints without shear is the normal of the skinned surface.
pub fn apply_normals(
    data: &PrimitiveData,
    normals: &[[f64; 3]],
    joint_mats: &[Matrix4<f64>],
) -> Vec<[f64; 3]> {
    blend(data, normals, 0.0, joint_mats)
}

/// Linear blend skinning of `vectors` with homogeneous coordinate `w` (1: points, 0: directions).
fn blend(
    data: &PrimitiveData,
    vectors: &[[f64; 3]],
    w: f64,
    joint_mats: &[Matrix4<f64>],
) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(vectors.len());
    for (v, p) in vectors.iter().enumerate() {
        let p4 = Vector4::new(p[0], p[1], p[2], w);
        let total: f64 = data
            .skin_sets
            .iter()
            .map(|(_, w)| w[v].iter().sum::<f64>())
            .sum();
        let mut acc = Vector4::zeros();
        if total == 0.0 || !total.is_finite() {
            let j = data.skin_sets[0].0[v][0] as usize;
            acc = joint_mats.get(j).map(|m| m * p4).unwrap_or(p4);
        } else {
            for (joints, weights) in &data.skin_sets {
                for k in 0..4 {
                    let w = weights[v][k];
                    if w != 0.0 {
                        acc += joint_mats[joints[v][k] as usize] * p4 * (w / total);
                    }
                }
            }
        }
        out.push([acc.x, acc.y, acc.z]);
    }
    out
}
