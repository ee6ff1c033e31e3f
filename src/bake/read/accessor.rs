//! Accessors: every component type (normalized or not), `byteStride`, matrix column padding,
//! sparse accessors with and without a base buffer view, each offset and count checked against
//! the buffer view's bytes.

use super::{
    array, err, get_ref, get_uint, to_usize, BakeError, Document, MAX_ELEMENTS, MAX_VALUES,
};
use serde_json::Value;

/// An accessor's elements as `f64` (integers exactly, normalized integers mapped to [0, 1] or
/// [-1, 1] as the glTF spec says), `components` values per element.
#[derive(Debug, Clone, PartialEq)]
pub struct AccessorData {
    pub count: usize,
    pub components: usize,
    pub values: Vec<f64>,
}

impl AccessorData {
    pub fn element(&self, i: usize) -> &[f64] {
        &self.values[i * self.components..(i + 1) * self.components]
    }
}

fn component_size(ctype: u64) -> Option<usize> {
    match ctype {
        5120 | 5121 => Some(1),
        5122 | 5123 => Some(2),
        5125 | 5126 => Some(4),
        _ => None,
    }
}

fn type_components(ty: &str) -> Option<(usize, usize)> {
    // (columns, rows)
    match ty {
        "SCALAR" => Some((1, 1)),
        "VEC2" => Some((1, 2)),
        "VEC3" => Some((1, 3)),
        "VEC4" => Some((1, 4)),
        "MAT2" => Some((2, 2)),
        "MAT3" => Some((3, 3)),
        "MAT4" => Some((4, 4)),
        _ => None,
    }
}

fn read_component(b: &[u8], ctype: u64, normalized: bool) -> f64 {
    match ctype {
        5120 => {
            let c = b[0] as i8 as f64;
            if normalized {
                (c / 127.0).max(-1.0)
            } else {
                c
            }
        }
        5121 => {
            let c = b[0] as f64;
            if normalized {
                c / 255.0
            } else {
                c
            }
        }
        5122 => {
            let c = i16::from_le_bytes([b[0], b[1]]) as f64;
            if normalized {
                (c / 32767.0).max(-1.0)
            } else {
                c
            }
        }
        5123 => {
            let c = u16::from_le_bytes([b[0], b[1]]) as f64;
            if normalized {
                c / 65535.0
            } else {
                c
            }
        }
        5125 => {
            let c = u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64;
            if normalized {
                c / 4_294_967_295.0
            } else {
                c
            }
        }
        _ => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
    }
}

/// How an accessor's elements sit in memory: component type, normalization, count,
/// components per element, each component's byte offset in the element, element size.
struct Elements {
    ctype: u64,
    normalized: bool,
    count: usize,
    components: usize,
    offsets: Vec<usize>,
    size: usize,
}

/// Byte layout of one element: offsets of its components, and its total size.
fn element_layout(cols: usize, rows: usize, csize: usize) -> (Vec<usize>, usize) {
    // Matrix columns start on 4-byte boundaries (glTF 2.0 §3.6.2.4).
    let col_stride = if cols > 1 {
        (rows * csize).div_ceil(4) * 4
    } else {
        rows * csize
    };
    let mut offs = Vec::with_capacity(cols * rows);
    for c in 0..cols {
        for r in 0..rows {
            offs.push(c * col_stride + r * csize);
        }
    }
    (offs, cols * col_stride)
}

impl Document {
    fn view_bytes(
        &self,
        view: usize,
        what: &dyn Fn() -> String,
    ) -> Result<(&[u8], Option<usize>), BakeError> {
        let refs: Vec<&[u8]> = self.buffers.iter().map(|b| b.as_slice()).collect();
        let bytes = sac_decoder::gltf::buffer_view_bytes(&self.json, &refs, view)
            .map_err(|e| BakeError(format!("{}: bufferView {view}: {e}", what())))?;
        let vdef = &array(&self.json, "bufferViews")[view];
        let stride =
            get_uint(vdef, "byteStride", &|| format!("bufferView {view}"))?.map(|s| s as usize);
        Ok((bytes, stride))
    }

    /// Read accessor `index` as `f64` values.
    pub fn accessor(&self, index: usize) -> Result<AccessorData, BakeError> {
        let what = || format!("accessor {index}");
        let Some(acc) = self.get("accessors", index) else {
            return err(format!(
                "accessor {index} does not exist (the document has {} accessors)",
                self.count("accessors")
            ));
        };
        let ctype = get_uint(acc, "componentType", &what)?
            .ok_or_else(|| BakeError(format!("{}: no componentType", what())))?;
        let csize = component_size(ctype)
            .ok_or_else(|| BakeError(format!("{}: invalid componentType {ctype}", what())))?;
        let ty = acc.get("type").and_then(Value::as_str).unwrap_or("");
        let (cols, rows) = type_components(ty)
            .ok_or_else(|| BakeError(format!("{}: invalid type {ty:?}", what())))?;
        let comps = cols * rows;
        let normalized = acc
            .get("normalized")
            .and_then(Value::as_bool)
            .unwrap_or(false);
        if normalized && ctype == 5126 {
            return err(format!("{}: a FLOAT accessor cannot be normalized", what()));
        }
        let count = to_usize(
            get_uint(acc, "count", &what)?
                .ok_or_else(|| BakeError(format!("{}: no count", what())))?,
            &what,
        )?;
        if count > MAX_ELEMENTS || count * comps > MAX_VALUES {
            return err(format!("{}: count {count} is too large", what()));
        }
        let (offsets, size) = element_layout(cols, rows, csize);
        let layout = Elements {
            ctype,
            normalized,
            count,
            components: comps,
            offsets,
            size,
        };
        let mut values = vec![0.0f64; count * comps];
        if let Some(view) = get_ref(&self.json, acc, "bufferView", "bufferViews", &what)? {
            self.read_dense(acc, view, &layout, &mut values, &what)?;
        }
        if let Some(sparse) = acc.get("sparse") {
            self.apply_sparse(index, sparse, &layout, &mut values)?;
        }
        if ctype == 5126 && values.iter().any(|v| !v.is_finite()) {
            return err(format!("{}: contains NaN or infinite values", what()));
        }
        Ok(AccessorData {
            count,
            components: comps,
            values,
        })
    }

    /// Fill `values` from the accessor's buffer view (stride and bounds checked).
    fn read_dense(
        &self,
        acc: &Value,
        view: usize,
        layout: &Elements,
        values: &mut [f64],
        what: &dyn Fn() -> String,
    ) -> Result<(), BakeError> {
        let &Elements {
            ctype,
            normalized,
            count,
            components: comps,
            offsets: ref offs,
            size: elem_size,
        } = layout;
        let (bytes, stride) = self.view_bytes(view, what)?;
        let stride = stride.unwrap_or(elem_size);
        if stride < elem_size {
            return err(format!(
                "{}: bufferView {view} byteStride {stride} is smaller than the element size {elem_size}",
                what()
            ));
        }
        let offset = to_usize(get_uint(acc, "byteOffset", what)?.unwrap_or(0), what)?;
        if count > 0 {
            let need = (count - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(offset))
                .and_then(|x| x.checked_add(elem_size));
            match need {
                Some(n) if n <= bytes.len() => {}
                _ => {
                    return err(format!(
                        "{}: {count} elements of {elem_size} bytes (stride {stride}, offset {offset}) run past the end of bufferView {view} ({} bytes)",
                        what(),
                        bytes.len()
                    ))
                }
            }
        }
        for i in 0..count {
            let base = offset + i * stride;
            for (k, &o) in offs.iter().enumerate() {
                values[i * comps + k] = read_component(&bytes[base + o..], ctype, normalized);
            }
        }
        Ok(())
    }

    /// Overwrite the elements a sparse accessor names (indices and values bounds checked).
    fn apply_sparse(
        &self,
        index: usize,
        sparse: &Value,
        layout: &Elements,
        values: &mut [f64],
    ) -> Result<(), BakeError> {
        let &Elements {
            ctype,
            normalized,
            count,
            components: comps,
            offsets: ref offs,
            size: elem_size,
        } = layout;
        let swhat = || format!("accessor {index} sparse");
        let n = to_usize(
            get_uint(sparse, "count", &swhat)?
                .ok_or_else(|| BakeError(format!("{}: no count", swhat())))?,
            &swhat,
        )?;
        if n > count {
            return err(format!(
                "{}: count {n} exceeds the accessor count {count}",
                swhat()
            ));
        }
        let idx = sparse
            .get("indices")
            .ok_or_else(|| BakeError(format!("{}: no indices", swhat())))?;
        let iwhat = || format!("accessor {index} sparse indices");
        let ictype = get_uint(idx, "componentType", &iwhat)?.unwrap_or(0);
        let isize = match ictype {
            5121 => 1,
            5123 => 2,
            5125 => 4,
            _ => return err(format!("{}: invalid componentType {ictype}", iwhat())),
        };
        let iview = get_ref(&self.json, idx, "bufferView", "bufferViews", &iwhat)?
            .ok_or_else(|| BakeError(format!("{}: no bufferView", iwhat())))?;
        let (ibytes, _) = self.view_bytes(iview, &iwhat)?;
        let ioff = to_usize(get_uint(idx, "byteOffset", &iwhat)?.unwrap_or(0), &iwhat)?;
        if ioff.checked_add(n * isize).is_none_or(|e| e > ibytes.len()) {
            return err(format!(
                "{}: {n} indices run past the end of bufferView {iview}",
                iwhat()
            ));
        }
        let vals = sparse
            .get("values")
            .ok_or_else(|| BakeError(format!("{}: no values", swhat())))?;
        let vwhat = || format!("accessor {index} sparse values");
        let vview = get_ref(&self.json, vals, "bufferView", "bufferViews", &vwhat)?
            .ok_or_else(|| BakeError(format!("{}: no bufferView", vwhat())))?;
        let (vbytes, _) = self.view_bytes(vview, &vwhat)?;
        let voff = to_usize(get_uint(vals, "byteOffset", &vwhat)?.unwrap_or(0), &vwhat)?;
        if voff
            .checked_add(n * elem_size)
            .is_none_or(|e| e > vbytes.len())
        {
            return err(format!(
                "{}: {n} values run past the end of bufferView {vview}",
                vwhat()
            ));
        }
        for s in 0..n {
            let target = read_component(&ibytes[ioff + s * isize..], ictype, false) as usize;
            if target >= count {
                return err(format!(
                    "{}: index {target} (entry {s}) out of range (count {count})",
                    iwhat()
                ));
            }
            for (k, &o) in offs.iter().enumerate() {
                values[target * comps + k] =
                    read_component(&vbytes[voff + s * elem_size + o..], ctype, normalized);
            }
        }
        Ok(())
    }

    /// Read an accessor and check its element width (`components`) and, if given, its count.
    pub fn accessor_checked(
        &self,
        index: usize,
        components: usize,
        count: Option<usize>,
        role: &str,
    ) -> Result<AccessorData, BakeError> {
        let a = self.accessor(index)?;
        if a.components != components {
            return err(format!(
                "accessor {index} ({role}): {} components per element, expected {components}",
                a.components
            ));
        }
        if let Some(c) = count {
            if a.count != c {
                return err(format!(
                    "accessor {index} ({role}): count {} does not match the expected {c}",
                    a.count
                ));
            }
        }
        Ok(a)
    }
}
