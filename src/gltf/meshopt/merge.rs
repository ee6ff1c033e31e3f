//! Views that will be coded alike are merged into one, as gltfpack does: every view object of
//! a coded view costs about 190 bytes of JSON, and an asset with many small accessors (one
//! view each: RobotExpressive's 70 streams, 19 baked parts and their kept animation) had more
//! JSON than gltfpack's whole file. A merged view is one `ATTRIBUTES` stream of its members'
//! bytes in order; each accessor keeps its data and gains the byteOffset of its member.
//!
//! Merged: views that only accessors name (no image, no sparse part, no stream's bytes), coded
//! as vertex data without a filter, with the same element stride and the same kind of use
//! (vertex attributes or animation / skin data), or through the same filter (positions on an
//! exponential grid merge through the `EXPONENTIAL` filter's input, which holds an exponent a
//! value); and triangle lists of the same index size, coded as one `TRIANGLES` stream (each
//! list a whole number of triangles, so a list's triangles stay its own). Left alone: other
//! index lists, the triangles and base POSITION the SAC decoder reads.

use super::{arr, index, Use};
use crate::gltf::refs::view_refs;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// How a view quantized by [`super::quantize`] is coded, where that is not its bytes at their
/// element stride: through a filter (the filter's input), or at a wider stride.
#[derive(Debug, Clone)]
pub(super) struct CodedAs {
    /// What the vertex codec codes in place of the view's bytes.
    pub input: Vec<u8>,
    pub filter: Option<&'static str>,
    /// Bytes per coded element.
    pub stride: usize,
}

/// [`CodedAs`] of each view it applies to.
pub(super) type Filtered = BTreeMap<usize, CodedAs>;

/// (kind, element stride, filter)
type Key = (Kind, usize, Option<&'static str>);

/// Merge the views of `json` that qualify (see the module docs). `views` are the views' bytes
/// and `raw` why each must stay raw ([`super::forced_raw`]); returns both for the new views.
pub(super) fn merge_views(
    json: &mut Value,
    views: Vec<Vec<u8>>,
    raw: Vec<Option<bool>>,
    uses: &[Vec<Use>],
    filtered: &mut Filtered,
) -> (Vec<Vec<u8>>, Vec<Option<bool>>) {
    let mut by_view: Vec<Vec<usize>> = vec![Vec::new(); views.len()];
    for (a, acc) in arr(json, "accessors").iter().enumerate() {
        if let Some(list) = index(acc.get("bufferView")).and_then(|v| by_view.get_mut(v)) {
            list.push(a);
        }
    }
    // group key: (kind, stride, filter) → member views, in order
    // the triangles the decoder reads are coded alone, exactly (see the module docs)
    let exact = super::decoder_triangles(json);
    let mut groups: BTreeMap<Key, Vec<usize>> = BTreeMap::new();
    for v in 0..views.len() {
        if by_view[v].iter().any(|a| exact.contains(a)) {
            continue;
        }
        if let Some((kind, stride)) =
            mergeable(json, v, &views[v], &by_view[v], &raw, uses, filtered)
        {
            let filter = filtered.get(&v).and_then(|f| f.filter);
            groups.entry((kind, stride, filter)).or_default().push(v);
        }
    }
    groups.retain(|_, members| members.len() > 1);
    if groups.is_empty() {
        return (views, raw);
    }
    // new index of each old view: merged ones take their group's first member's place
    let mut target: Vec<Option<usize>> = vec![None; views.len()];
    let mut first_of: BTreeMap<usize, Key> = BTreeMap::new();
    for (key, members) in &groups {
        first_of.insert(members[0], *key);
        for &m in &members[1..] {
            target[m] = Some(members[0]);
        }
    }
    let mut new_index = vec![0usize; views.len()];
    let mut kept = 0;
    for v in 0..views.len() {
        if target[v].is_none() {
            new_index[v] = kept;
            kept += 1;
        }
    }
    let mut new_views = Vec::with_capacity(kept);
    let mut new_raw = Vec::with_capacity(kept);
    let mut new_json = Vec::with_capacity(kept);
    let old_json = arr(json, "bufferViews").to_vec();
    let mut offset_in = vec![0usize; views.len()];
    let mut views = views;
    for v in 0..views.len() {
        if target[v].is_some() {
            continue;
        }
        let mut view = old_json[v].clone();
        let mut bytes = std::mem::take(&mut views[v]);
        if let Some(&key @ (kind, stride, filter)) = first_of.get(&v) {
            for &m in &groups[&key][1..] {
                offset_in[m] = bytes.len();
                bytes.extend_from_slice(&views[m]);
                if filter.is_some() {
                    let input = filtered.remove(&m).map(|f| f.input).unwrap_or_default();
                    if let Some(first) = filtered.get_mut(&v) {
                        first.input.extend_from_slice(&input);
                    }
                }
            }
            view["byteLength"] = json!(bytes.len());
            // several accessors in a vertex view: glTF requires its byteStride
            if kind == Kind::Vertex {
                view["byteStride"] = json!(stride);
            }
        }
        new_views.push(bytes);
        new_raw.push(raw[v]);
        new_json.push(view);
    }
    json["bufferViews"] = Value::Array(new_json);
    *filtered = std::mem::take(filtered)
        .into_iter()
        .map(|(v, f)| (new_index[v], f))
        .collect();
    renumber_views(json, &new_index, &target, &offset_in);
    (new_views, new_raw)
}

/// Point every reference to a view at its new index (`new_index`, a merged view's member
/// through `target`); accessors of a member also move by the member's offset in its view.
fn renumber_views(
    json: &mut Value,
    new_index: &[usize],
    target: &[Option<usize>],
    offset_in: &[usize],
) {
    for acc in json["accessors"].as_array_mut().into_iter().flatten() {
        if let Some(v) =
            index(acc.get("bufferView")).filter(|&v| target.get(v).is_some_and(Option::is_some))
        {
            let off = acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0);
            acc["byteOffset"] = json!(off as usize + offset_in[v]);
        }
    }
    view_refs(json, &mut |r| {
        if let Some(v) = r
            .as_u64()
            .map(|v| v as usize)
            .filter(|&v| v < new_index.len())
        {
            *r = json!(new_index[target[v].unwrap_or(v)]);
        }
    });
}

/// What a merged view holds: its accessors' kind of use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    /// Animation and skin data (no byteStride).
    Data,
    /// Vertex attributes and morph targets (byteStride required when merged).
    Vertex,
    /// Triangle lists the SAC decoder does not read, coded with `TRIANGLES`.
    Triangles,
}

/// The group key of view `v`, if it may be merged: (kind, element stride).
fn mergeable(
    json: &Value,
    v: usize,
    bytes: &[u8],
    accessors: &[usize],
    raw: &[Option<bool>],
    uses: &[Vec<Use>],
    filtered: &Filtered,
) -> Option<(Kind, usize)> {
    if raw[v].is_some() || accessors.is_empty() || bytes.is_empty() {
        return None;
    }
    let accs = arr(json, "accessors");
    let stride = super::view_stride(json, v, accessors)?;
    let kinds: Vec<Kind> = accessors
        .iter()
        .flat_map(|&a| uses[a].iter())
        .map(|u| match u {
            Use::Data | Use::Rotation | Use::MorphWeights { .. } => Some(Kind::Data),
            Use::Attribute
            | Use::Normal { .. }
            | Use::TexCoord
            | Use::Color
            | Use::Weights
            | Use::Joints => Some(Kind::Vertex),
            Use::Indices { triangles: true } => Some(Kind::Triangles),
            Use::Indices { triangles: false } | Use::VertexMap | Use::Raw => None,
        })
        .collect::<Option<Vec<Kind>>>()?;
    let kind = *kinds.first()?;
    if kinds.iter().any(|&k| k != kind) {
        return None;
    }
    if kind == Kind::Triangles {
        // one whole list of 16- or 32-bit indices
        let [a] = accessors else { return None };
        let count = accs[*a]["count"].as_u64()? as usize;
        let whole = accs[*a]
            .get("byteOffset")
            .and_then(Value::as_u64)
            .unwrap_or(0)
            == 0
            && count.is_multiple_of(3)
            && count * stride == bytes.len();
        return (whole && matches!(stride, 2 | 4)).then_some((kind, stride));
    }
    if stride == 0
        || !stride.is_multiple_of(4)
        || stride > super::codec::MAX_STRIDE
        || !bytes.len().is_multiple_of(stride)
    {
        return None;
    }
    // f32 VEC3 vertex data merges only through the exponential filter (its input holds an
    // exponent a value): a stream's base POSITION, which the SAC decoder reads, is not given it
    let f32_vec3 = accessors.iter().any(|&a| {
        accs[a]["componentType"].as_u64() == Some(5126) && accs[a]["type"].as_str() == Some("VEC3")
    });
    let exponential = filtered.get(&v).and_then(|f| f.filter) == Some("EXPONENTIAL");
    if kind == Kind::Vertex && f32_vec3 && !exponential {
        return None;
    }
    Some((kind, stride))
}
