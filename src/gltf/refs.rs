//! Every place in a glTF document's JSON that holds an accessor or a bufferView index (core
//! glTF, EXT_mesh_gpu_instancing and EXT_spectral_animation), and the edits built on them:
//! collecting the indices in use, removing entries with renumbering. The converter prunes with
//! them, the meshopt pass merges views with them.

use serde_json::{json, Value};
use std::collections::BTreeSet;

/// Calls `f` on every JSON value of a document that holds an index of one kind.
pub type RefVisitor = fn(&mut Value, &mut dyn FnMut(&mut Value));

/// Call `f` on every JSON value that holds an accessor index.
pub fn accessor_refs(json: &mut Value, f: &mut dyn FnMut(&mut Value)) {
    if let Some(meshes) = json.get_mut("meshes").and_then(Value::as_array_mut) {
        for m in meshes {
            for p in m
                .get_mut("primitives")
                .and_then(Value::as_array_mut)
                .into_iter()
                .flatten()
            {
                if let Some(a) = p.get_mut("attributes").and_then(Value::as_object_mut) {
                    a.values_mut().for_each(&mut *f);
                }
                if let Some(i) = p.get_mut("indices") {
                    f(i);
                }
                for t in p
                    .get_mut("targets")
                    .and_then(Value::as_array_mut)
                    .into_iter()
                    .flatten()
                {
                    if let Some(t) = t.as_object_mut() {
                        t.values_mut().for_each(&mut *f);
                    }
                }
            }
        }
    }
    for s in json
        .get_mut("skins")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if let Some(i) = s.get_mut("inverseBindMatrices") {
            f(i);
        }
    }
    for a in json
        .get_mut("animations")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        for s in a
            .get_mut("samplers")
            .and_then(Value::as_array_mut)
            .into_iter()
            .flatten()
        {
            for k in ["input", "output"] {
                if let Some(i) = s.get_mut(k) {
                    f(i);
                }
            }
        }
    }
    for n in json
        .get_mut("nodes")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if let Some(a) = n
            .pointer_mut("/extensions/EXT_mesh_gpu_instancing/attributes")
            .and_then(Value::as_object_mut)
        {
            a.values_mut().for_each(&mut *f);
        }
    }
    let streams = json.pointer_mut("/extensions/EXT_spectral_animation/streams");
    for s in streams.and_then(Value::as_array_mut).into_iter().flatten() {
        if let Some(a) = s.get_mut("vertexMap") {
            f(a);
        }
    }
}

/// Call `f` on every JSON value that holds a bufferView index.
pub fn view_refs(json: &mut Value, f: &mut dyn FnMut(&mut Value)) {
    for a in json
        .get_mut("accessors")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if let Some(v) = a.get_mut("bufferView") {
            f(v);
        }
        for k in ["/sparse/indices/bufferView", "/sparse/values/bufferView"] {
            if let Some(v) = a.pointer_mut(k) {
                f(v);
            }
        }
    }
    for i in json
        .get_mut("images")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if let Some(v) = i.get_mut("bufferView") {
            f(v);
        }
    }
    let streams = json.pointer_mut("/extensions/EXT_spectral_animation/streams");
    for s in streams.and_then(Value::as_array_mut).into_iter().flatten() {
        if let Some(v) = s.get_mut("bufferView") {
            f(v);
        }
    }
}

/// The indices `refs` visits.
pub fn collect(json: &mut Value, refs: RefVisitor) -> BTreeSet<u64> {
    let mut set = BTreeSet::new();
    refs(json, &mut |v| {
        if let Some(i) = v.as_u64() {
            set.insert(i);
        }
    });
    set
}

/// Remove entries `remove` of the top-level array `key` and renumber the references.
pub fn remove_entries(json: &mut Value, key: &str, remove: &BTreeSet<u64>, refs: RefVisitor) {
    if remove.is_empty() {
        return;
    }
    let Some(arr) = json.get_mut(key).and_then(Value::as_array_mut) else {
        return;
    };
    let n = arr.len();
    let mut new_index = vec![u64::MAX; n];
    let mut next = 0u64;
    for (i, ni) in new_index.iter_mut().enumerate() {
        if !remove.contains(&(i as u64)) {
            *ni = next;
            next += 1;
        }
    }
    let old = std::mem::take(arr);
    *arr = old
        .into_iter()
        .enumerate()
        .filter(|(i, _)| !remove.contains(&(*i as u64)))
        .map(|(_, v)| v)
        .collect();
    refs(json, &mut |v| {
        if let Some(i) = v.as_u64() {
            if let Some(&ni) = new_index.get(i as usize) {
                if ni != u64::MAX {
                    *v = json!(ni);
                }
            }
        }
    });
}
