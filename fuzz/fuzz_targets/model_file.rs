//! The model-file loader (`plant::AxisModel::from_json_str`) on any text: never a panic, and a
//! model it accepts is valid and loads again from what it writes, every number within an ulp
//! (serde_json's default float parser may land one ulp off the shortest round-trip digits it
//! writes: `seeds/model_file/ulp-off-round-trip.json`, found by this target), and loads again.

#![no_main]

use gimbal_bench::plant::AxisModel;
use libfuzzer_sys::fuzz_target;
use serde_json::Value;

/// Whether `a` and `b` are the same JSON, numbers within `ulps` units in the last place.
fn same(a: &Value, b: &Value, ulps: u64) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => match (x.as_f64(), y.as_f64()) {
            (Some(x), Some(y)) => x == y || x.to_bits().abs_diff(y.to_bits()) <= ulps,
            _ => x == y,
        },
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y, ulps))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| same(v, w, ulps)))
        }
        _ => a == b,
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(model) = AxisModel::from_json_str(text) else {
        return;
    };
    model.validate().expect("a model that loads is valid");
    let written = model.to_json_string();
    let again = AxisModel::from_json_str(&written).expect("what it writes loads");
    let rewritten = again.to_json_string();
    let (a, b): (Value, Value) = (
        serde_json::from_str(&written).unwrap(),
        serde_json::from_str(&rewritten).unwrap(),
    );
    assert!(
        same(&a, &b, 1),
        "a round trip moved a number by more than an ulp"
    );
    let third = AxisModel::from_json_str(&rewritten).expect("loads again");
    let _ = third;
});
