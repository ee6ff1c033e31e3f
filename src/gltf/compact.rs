//! The JSON of a written document in fewer bytes, the same asset: properties that restate
//! glTF 2.0's defaults are dropped (RobotExpressive: one `"interpolation": "LINEAR"` per
//! sampler, identity transforms on most nodes, 4 KB in all), and numbers that are f32 values
//! printed to 15 or more digits (what many exporters write) are written as the shortest
//! decimal of that f32 (`0.9238795`, not `0.923879504203796`). Only core properties are
//! touched; extensions and extras are not looked into.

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

/// Every number of `json` outside `extras` and `extensions` that is an f32 value printed to 15
/// significant digits or more, as the shortest decimal that reads back as that f32. A number
/// that is not one (a double with digits an f32 lacks) is left as it is.
pub fn shorten_floats(json: &mut Value) {
    match json {
        Value::Number(n) if n.is_f64() => {
            let Some(x) = n.as_f64() else { return };
            let f = x as f32;
            let same = |y: f64| format!("{y:.14e}");
            if f.is_finite() && same(f as f64) == same(x) {
                let short: f64 = f.to_string().parse().unwrap_or(x);
                if let Some(m) = serde_json::Number::from_f64(short) {
                    *n = m;
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(shorten_floats),
        Value::Object(o) => {
            for (k, v) in o.iter_mut() {
                if k != "extras" && k != "extensions" {
                    shorten_floats(v);
                }
            }
        }
        _ => {}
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
    fn f32_values_printed_long_are_written_short_and_doubles_are_kept() {
        let mut j = json!({
            "nodes": [{"rotation": [-0.382683426141739, 0.0, 0.0, 0.923879504203796],
                       "translation": [1234567.891234, 0.1, 3.0],
                       "extras": {"r": 0.382683426141739}}],
            "extensions": {"VENDOR_x": {"r": 0.382683426141739}}
        });
        strip_defaults(&mut j);
        shorten_floats(&mut j);
        let n = &j["nodes"][0];
        assert_eq!(n["rotation"], json!([-0.38268343, 0.0, 0.0, 0.9238795]));
        // not f32 values: kept digit for digit
        assert_eq!(n["translation"], json!([1234567.891234, 0.1, 3.0]));
        assert_eq!(n["extras"]["r"], json!(0.382683426141739));
        assert_eq!(j["extensions"]["VENDOR_x"]["r"], json!(0.382683426141739));
        // the f32 each reads as is the source's
        for (a, b) in [
            (-0.382683426141739f64, -0.38268343f64),
            (0.923879504203796, 0.9238795),
        ] {
            assert_eq!(a as f32, b as f32);
        }
    }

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
