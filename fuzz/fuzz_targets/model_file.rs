//! The model-file loader (`plant::AxisModel::from_json_str`) on any text: never a panic, and a
//! model it accepts is valid and loads again from what it writes, unchanged.

#![no_main]

use gimbal_bench::plant::AxisModel;
use libfuzzer_sys::fuzz_target;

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
    assert_eq!(
        again.to_json_string(),
        written,
        "a round trip changes nothing"
    );
});
