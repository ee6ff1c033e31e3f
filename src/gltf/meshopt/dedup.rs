//! Accessors with the same data stored once: every reference to a copy names the first, and
//! the copies and their views go. MorphStressTest carries its TEXCOORD_0 a second time as
//! TEXCOORD_1 (4.5 KB coded); exporters also repeat key-time lists per channel. An accessor is
//! a copy when its JSON (all but `bufferView`) and its view's bytes and stride are the first's,
//! and each is alone in a view only accessors name. What the SAC decoder reads (a stream's
//! primitive, its vertex map) stays its own.

use super::{arr, index};
use crate::gltf::refs::{accessor_refs, collect, remove_entries, view_refs};
use serde_json::{json, Value};
use std::collections::{BTreeSet, HashMap};

/// Store the copies in `json` once; `views` (each view's bytes) loses the copies' views.
/// Returns how many accessors went.
pub(super) fn dedup_accessors(json: &mut Value, views: &mut Vec<Vec<u8>>) -> usize {
    let per_view = super::accessors_per_view(json, views.len());
    // views something other than an accessor names (images, streams, sparse parts) stay
    let mut others = json.clone();
    if let Some(o) = others.as_object_mut() {
        o.remove("accessors");
    }
    let named_elsewhere = collect(&mut others, view_refs);
    // the data the SAC decoder reads (a stream's primitive, its vertex map) stays its own
    let decoder_read = super::decoder_accessors(json);
    let mut first: HashMap<(String, Option<u64>, &[u8]), usize> = HashMap::new();
    let mut copy_of: Vec<Option<usize>> = vec![None; arr(json, "accessors").len()];
    for (a, acc) in arr(json, "accessors").iter().enumerate() {
        let Some(v) = index(acc.get("bufferView")) else {
            continue;
        };
        if per_view.get(v) != Some(&1)
            || named_elsewhere.contains(&(v as u64))
            || decoder_read.contains(&a)
            || acc.get("sparse").is_some()
            || acc.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) != 0
        {
            continue;
        }
        let mut key = acc.clone();
        if let Some(o) = key.as_object_mut() {
            o.remove("bufferView");
        }
        let stride = json["bufferViews"][v]
            .get("byteStride")
            .and_then(Value::as_u64);
        let k = (key.to_string(), stride, &views[v][..]);
        match first.get(&k) {
            Some(&f) => copy_of[a] = Some(f),
            None => {
                first.insert(k, a);
            }
        }
    }
    let gone: BTreeSet<u64> = (0..copy_of.len())
        .filter(|&a| copy_of[a].is_some())
        .map(|a| a as u64)
        .collect();
    if gone.is_empty() {
        return 0;
    }
    accessor_refs(json, &mut |r| {
        if let Some(f) = r
            .as_u64()
            .and_then(|a| copy_of.get(a as usize).copied().flatten())
        {
            *r = json!(f);
        }
    });
    let views_before = collect(json, view_refs);
    remove_entries(json, "accessors", &gone, accessor_refs);
    let unused: BTreeSet<u64> = views_before
        .difference(&collect(json, view_refs))
        .copied()
        .collect();
    remove_entries(json, "bufferViews", &unused, view_refs);
    let mut v = 0u64;
    views.retain(|_| {
        v += 1;
        !unused.contains(&(v - 1))
    });
    gone.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_repeated_accessor_is_stored_once() {
        let mut json = json!({
            "accessors": [
                {"bufferView": 0, "componentType": 5126, "type": "VEC2", "count": 2},
                {"bufferView": 1, "componentType": 5126, "type": "VEC2", "count": 2},
                {"bufferView": 2, "componentType": 5126, "type": "VEC2", "count": 2},
                {"bufferView": 3, "componentType": 5126, "type": "VEC2", "count": 2, "name": "uv"}
            ],
            "bufferViews": [
                {"buffer": 0, "byteLength": 16}, {"buffer": 0, "byteLength": 16},
                {"buffer": 0, "byteLength": 16}, {"buffer": 0, "byteLength": 16}
            ],
            "meshes": [{"primitives": [{"attributes":
                {"TEXCOORD_0": 0, "TEXCOORD_1": 1, "TEXCOORD_2": 2, "TEXCOORD_3": 3}}]}]
        });
        let same = vec![1u8; 16];
        let mut views = vec![same.clone(), same.clone(), vec![2u8; 16], same];
        assert_eq!(dedup_accessors(&mut json, &mut views), 1);
        // the copy (1) goes; another value (2) and another name (3) stay
        assert_eq!(arr(&json, "accessors").len(), 3);
        assert_eq!(views.len(), 3);
        let attrs = &json["meshes"][0]["primitives"][0]["attributes"];
        assert_eq!(attrs["TEXCOORD_0"], attrs["TEXCOORD_1"]);
        assert_eq!(
            attrs,
            &json!({"TEXCOORD_0": 0, "TEXCOORD_1": 0, "TEXCOORD_2": 1, "TEXCOORD_3": 2})
        );
        assert_eq!(json["accessors"][1]["bufferView"], json!(1));
        assert_eq!(views[1], vec![2u8; 16]);
    }
}
