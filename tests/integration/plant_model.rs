//! Model-file validation: every rejection names the field, the value and what is allowed.

use gimbal_bench::plant::{Axis, AxisModel, AxisPlant, PlantConfig};
use serde_json::Value;

fn edited(axis: Axis, edit: impl FnOnce(&mut Value)) -> String {
    let mut v: Value =
        serde_json::from_str(&AxisModel::default_for(axis).to_json_string()).unwrap();
    edit(&mut v);
    v.to_string()
}

fn error_of(text: &str) -> String {
    AxisModel::from_json_str(text).unwrap_err().to_string()
}

#[test]
fn range_errors_name_the_field_and_the_range() {
    let e = error_of(&edited(Axis::Traverse, |v| {
        v["biquads"][2]["pole_damping"] = 1.5.into()
    }));
    assert!(
        e.contains("biquads[2].pole_damping = 1.5") && e.contains("[0.0001, 1]"),
        "{e}"
    );
    let e = error_of(&edited(Axis::Elevation, |v| {
        v["inertia_kg_m2"] = (-1.0).into()
    }));
    assert!(e.contains("inertia_kg_m2 = -1"), "{e}");
    let e = error_of(&edited(Axis::Traverse, |v| {
        v["gyro"]["phase_s"] = 0.002.into()
    }));
    assert!(
        e.contains("gyro.phase_s = 0.002") && e.contains("gyro.period_s"),
        "{e}"
    );
    let e = error_of(&edited(Axis::Traverse, |v| {
        v["friction"]["breakaway_nm"] = 0.1.into()
    }));
    assert!(
        e.contains("friction.breakaway_nm = 0.1") && e.contains("coulomb"),
        "{e}"
    );
    let e = error_of(&edited(Axis::Elevation, |v| {
        v["end_stops"]["upper_deg"] = (-30.0).into()
    }));
    assert!(
        e.contains("end_stops.upper_deg = -30") && e.contains("lower_deg"),
        "{e}"
    );
    let e = error_of(&edited(Axis::Elevation, |v| v["delay_s"] = 0.0005.into()));
    assert!(
        e.contains("delay_s = 0.0005") && e.contains("equivalent delay"),
        "{e}"
    );
    let e = error_of(&edited(Axis::Elevation, |v| {
        v["torque_loop"]["natural_freq_hz"] = f64::NAN.into()
    }));
    // serde_json writes NaN as null: a type error naming the field and why.
    assert!(
        e.contains("torque_loop.natural_freq_hz: invalid type: null") && e.contains("no NaN"),
        "{e}"
    );
}

#[test]
fn unknown_and_missing_fields_are_named() {
    let e = error_of(&edited(Axis::Traverse, |v| {
        v["gyro"]["noise"]["colour"] = "pink".into()
    }));
    assert!(e.contains("unknown field `colour`"), "{e}");
    let e = error_of(&edited(Axis::Traverse, |v| {
        v.as_object_mut().unwrap().remove("inertia_kg_m2");
    }));
    assert!(e.contains("missing field `inertia_kg_m2`"), "{e}");
    let e = error_of(&edited(Axis::Traverse, |v| v["axis"] = "roll".into()));
    assert!(e.contains("roll"), "{e}");
}

#[test]
fn load_reads_a_file_and_names_it_on_error() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("el.json");
    std::fs::write(
        &good,
        AxisModel::default_for(Axis::Elevation).to_json_string(),
    )
    .unwrap();
    assert_eq!(
        AxisModel::load(&good).unwrap(),
        AxisModel::default_for(Axis::Elevation)
    );
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{ \"axis\": \"traverse\" ").unwrap();
    let e = AxisModel::load(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.json"), "{e}");
    let e = AxisModel::load(dir.path().join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.json"), "{e}");
}

#[test]
fn plant_rejects_a_stop_too_stiff_for_its_substep() {
    let mut m = AxisModel::default_for(Axis::Elevation);
    m.end_stops.stiffness_nm_per_rad = 1e7;
    let e = AxisPlant::new(&m, PlantConfig::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("end_stops.stiffness_nm_per_rad = 10000000") && e.contains("substep"),
        "{e}"
    );
    // More substeps make it acceptable.
    assert!(
        AxisPlant::new(
            &m,
            PlantConfig {
                substeps: 64,
                ..PlantConfig::default()
            }
        )
        .is_ok()
    );
    let e = AxisPlant::new(
        &m,
        PlantConfig {
            substeps: 0,
            ..PlantConfig::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("substeps = 0"), "{e}");
}

#[test]
fn torque_command_saturates_at_the_limit() {
    let m = AxisModel::default_for(Axis::Traverse)
        .linear()
        .without_sensor_errors();
    let mut p = AxisPlant::new(&m, PlantConfig::default()).unwrap();
    for _ in 0..100 {
        p.step(1e3);
    }
    assert!(p.torque_saturated());
    assert_eq!(p.applied_command_nm(), m.actuator.torque_limit_nm);
    assert!((p.torque_feedback_nm() - m.actuator.torque_limit_nm).abs() < 1e-6);
    let i = p.current_feedback_a();
    assert!(
        (i * m.actuator.kt_nm_per_a / std::f64::consts::SQRT_2 - m.actuator.torque_limit_nm).abs()
            < 1e-6
    );
    p.step(f64::NAN);
    assert_eq!(p.applied_command_nm(), 0.0);
}
