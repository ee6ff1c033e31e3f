//! Properties that restate glTF 2.0's defaults, dropped from a written document: the same
//! asset in fewer bytes of JSON (RobotExpressive: one `"interpolation": "LINEAR"` per
//! sampler, identity transforms on most nodes, 4 KB in all). Only core properties whose
//! default the specification gives are dropped; extensions and extras are not looked into.

use serde_json::{json, Value};

/// Drop from `json` every core property equal to its default: `byteOffset` 0 (accessors and
/// bufferViews), accessor `normalized` false, sampler `interpolation` "LINEAR", primitive
/// `mode` 4, node `translation` [0, 0, 0], `rotation` [0, 0, 0, 1] and `scale` [1, 1, 1].
pub fn strip_defaults(json: &mut Value) {
    let drop = |list: Option<&mut Value>, key: &str, default: &Value| {
        for item in list.and_then(Value::as_array_mut).into_iter().flatten() {
            if let Some(o) = item.as_object_mut() {
                if o.get(key).is_some_and(|v| same(v, default)) {
                    o.remove(key);
                }
            }
        }
    };
    drop(json.get_mut("accessors"), "byteOffset", &json!(0));
    drop(json.get_mut("accessors"), "normalized", &json!(false));
    drop(json.get_mut("bufferViews"), "byteOffset", &json!(0));
    drop(json.get_mut("nodes"), "translation", &json!([0, 0, 0]));
    drop(json.get_mut("nodes"), "rotation", &json!([0, 0, 0, 1]));
    drop(json.get_mut("nodes"), "scale", &json!([1, 1, 1]));
    for anim in json
        .get_mut("animations")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        drop(anim.get_mut("samplers"), "interpolation", &json!("LINEAR"));
    }
    for mesh in json
        .get_mut("meshes")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        drop(mesh.get_mut("primitives"), "mode", &json!(4));
    }
}

/// `v` equals `default`, numbers compared by value (`0.0` is `0`, `1.0` is `1`).
fn same(v: &Value, default: &Value) -> bool {
    match (v, default) {
        (Value::Number(a), Value::Number(b)) => a.as_f64() == b.as_f64(),
        (Value::Array(a), Value::Array(b)) => {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| same(x, y))
        }
        _ => v == default,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_go_and_everything_else_stays() {
        let mut j = json!({
            "accessors": [{"byteOffset": 0, "normalized": false, "count": 3},
                          {"byteOffset": 12, "normalized": true, "count": 3}],
            "bufferViews": [{"byteOffset": 0.0, "byteLength": 4}, {"byteOffset": 8, "byteLength": 4}],
            "nodes": [{"translation": [0.0, 0, 0], "rotation": [0, 0, 0, 1.0], "scale": [1, 1, 1]},
                      {"translation": [0, 1, 0], "rotation": [0, 0, 1, 0], "scale": [1, 2, 1],
                       "extras": {"scale": [1, 1, 1]}}],
            "animations": [{"samplers": [{"input": 0, "output": 1, "interpolation": "LINEAR"},
                                         {"input": 0, "output": 1, "interpolation": "STEP"}]}],
            "meshes": [{"primitives": [{"attributes": {}, "mode": 4}, {"attributes": {}, "mode": 1}]}],
        });
        strip_defaults(&mut j);
        assert_eq!(
            j,
            json!({
                "accessors": [{"count": 3}, {"byteOffset": 12, "normalized": true, "count": 3}],
                "bufferViews": [{"byteLength": 4}, {"byteOffset": 8, "byteLength": 4}],
                "nodes": [{}, {"translation": [0, 1, 0], "rotation": [0, 0, 1, 0], "scale": [1, 2, 1],
                               "extras": {"scale": [1, 1, 1]}}],
                "animations": [{"samplers": [{"input": 0, "output": 1},
                                             {"input": 0, "output": 1, "interpolation": "STEP"}]}],
                "meshes": [{"primitives": [{"attributes": {}}, {"attributes": {}, "mode": 1}]}],
            })
        );
    }
}
