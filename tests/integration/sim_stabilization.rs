//! The hand-tuned hardware controllers of thesis tables 7.4/7.5 (FOC and IOC, both axes) on
//! the default models under the table 7.6 base motion: each must stay stable (bounded, no
//! growth); the stabilization accuracy (7.2) is printed beside the thesis's table 7.7, not
//! asserted — the default model is not the thesis's hardware (docs/sim-report.md).

use gimbal_bench::control::spec::parse_controller;
use gimbal_bench::plant::{Axis, AxisModel, BaseMotion};
use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig};

/// Simulated seconds per run: 4 periods of the 0.4 Hz yaw, 3 of the 0.3 Hz pitch.
const DURATION_S: f64 = 10.0;

fn check(axis: Axis, name: &str, spec: &str, thesis_mrad: f64) {
    let controller = parse_controller(spec).unwrap();
    let r = scenario::run(&ScenarioConfig {
        axis,
        model: AxisModel::default_for(axis),
        controller,
        scenario: Scenario::Stewart {
            motion: BaseMotion::table_7_6(),
        },
        duration_s: Some(DURATION_S),
        seed: 1,
    })
    .unwrap();
    let gyro: Vec<f64> = r.rows.iter().map(|row| row[2]).collect(); // deg/s
    let base: Vec<f64> = r.rows.iter().map(|row| row[14]).collect();
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let peak = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let n = gyro.len();
    // Skip the first second (engagement transient), then compare halves.
    let (first, second) = (&gyro[1000..(n + 1000) / 2], &gyro[(n + 1000) / 2..]);
    let acc = r.stabilization_mrad.unwrap();
    println!(
        "{axis} {name} ({spec}): stabilization {acc:.4} mrad (thesis table 7.7: {thesis_mrad}); gyro rms {:.4} / {:.4} deg/s (halves), peak {:.4} deg/s, base peak {:.3} deg/s",
        rms(first),
        rms(second),
        peak(&gyro),
        peak(&base)
    );
    assert!(gyro.iter().all(|g| g.is_finite()) && acc.is_finite());
    // Stabilized: the inertial rate is a small fraction of the base rate it rejects…
    assert!(
        peak(&gyro[1000..]) < 0.2 * peak(&base),
        "{axis} {name}: gyro peak {} vs base {}",
        peak(&gyro[1000..]),
        peak(&base)
    );
    // …and it does not grow.
    assert!(
        rms(second) < 1.5 * rms(first),
        "{axis} {name}: rms {} then {}",
        rms(first),
        rms(second)
    );
}

#[test]
fn traverse_foc_table_7_4_is_stable_under_table_7_6() {
    check(
        Axis::Traverse,
        "FOC",
        "fopid:kp=0.11,ki=50,lambda=-0.9,method=muir,order=5",
        0.442,
    );
}

#[test]
fn traverse_ioc_table_7_4_is_stable_under_table_7_6() {
    check(Axis::Traverse, "IOC", "pi:kp=0.12,ki=5", 0.843);
}

#[test]
fn elevation_foc_table_7_5_is_stable_under_table_7_6() {
    check(
        Axis::Elevation,
        "FOC",
        "fopid:kp=0.18,ki=40,lambda=-0.9,method=muir,order=5",
        0.147,
    );
}

#[test]
fn elevation_ioc_table_7_5_is_stable_under_table_7_6() {
    check(Axis::Elevation, "IOC", "pi:kp=0.13,ki=30", 0.434);
}
