//! The disturbance-rejection figures of docs/sim-report.md (thesis tables 6.3/6.4), printed:
//! per frequency and controller, the `disturbance` scenario's stabilization accuracy over the
//! whole record (what `gimbal-bench sim --json` reports) and over the record without its first
//! second (the engagement transient of a disturbance switched on at t = 0 removed).
//!
//! About 100 s of simulated time, so it is ignored by default; run it with
//! `cargo test --release --no-default-features --test integration sim_report:: -- --ignored --nocapture`.

use gimbal_bench::analysis::stabilization_accuracy;
use gimbal_bench::control::spec::parse_controller;
use gimbal_bench::plant::{Axis, AxisModel, Sine};
use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig};

fn accuracies(axis: Axis, spec: &str, f_hz: f64) -> (f64, f64) {
    let r = scenario::run(&ScenarioConfig {
        axis,
        model: AxisModel::default_for(axis),
        controller: parse_controller(spec).unwrap(),
        scenario: Scenario::Disturbance {
            sines: vec![Sine::new(f_hz, 1.0)],
        },
        duration_s: None,
        seed: 1,
    })
    .unwrap();
    let gyro: Vec<f64> = r.rows.iter().map(|row| row[2].to_radians()).collect();
    assert!(gyro.iter().all(|g| g.is_finite()));
    let whole = stabilization_accuracy(1e-3, &gyro).unwrap().sigma_mrad;
    assert_eq!(
        Some(whole),
        r.stabilization_mrad,
        "the scenario's own figure"
    );
    let steady = stabilization_accuracy(1e-3, &gyro[1000..])
        .unwrap()
        .sigma_mrad;
    (whole, steady)
}

#[test]
#[ignore = "about 100 s simulated; prints the report's tables 6.3/6.4 figures"]
fn disturbance_rejection_tables_6_3_and_6_4() {
    let cases = [
        (
            Axis::Traverse,
            "fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5",
            "pi:kp=0.6562,ki=19.998",
        ),
        (
            Axis::Elevation,
            "fopid:kp=0.4141,ki=14.5674,lambda=-0.9481,method=muir,order=5",
            "pi:kp=0.4111,ki=19.9922",
        ),
    ];
    println!("| axis | f (Hz) | FOC whole | IOC whole | FOC after 1 s | IOC after 1 s |");
    for (axis, foc, ioc) in cases {
        for f in [5.0, 10.0, 20.0, 30.0, 40.0] {
            let (fw, fs) = accuracies(axis, foc, f);
            let (iw, is) = accuracies(axis, ioc, f);
            println!("| {axis} | {f} | {fw:.4} | {iw:.4} | {fs:.4} | {is:.4} |");
        }
    }
}
