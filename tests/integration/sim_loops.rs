//! The servo unit's firmware loops: clamping anti-windup against none on a saturating speed
//! step, the elevation end-stops under a full torque command, and determinism of a seeded run.

use gimbal_bench::analysis::step_metrics;
use gimbal_bench::control::{AntiWindup, FopidParams};
use gimbal_bench::plant::{Axis, AxisModel, BaseMotion};
use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig};
use gimbal_bench::sim::{LoopSettings, Mode, ServoUnit, UnitConfig};

/// Overshoot (%) and the number of torque-saturated ticks of a traverse speed step of
/// `step` rad/s with the torque limited to `torque_limit` Nm.
fn saturating_step(anti_windup: AntiWindup, step: f64, torque_limit: f64) -> (f64, usize) {
    let mut cfg = UnitConfig::thesis_defaults(1).unwrap();
    cfg.traverse = AxisModel::default_for(Axis::Traverse)
        .linear()
        .without_sensor_errors();
    cfg.traverse_controller = FopidParams {
        anti_windup,
        ..FopidParams::default() // table 6.1 FOC: 0.6395, 19.6296, −0.9799, Muir N = 5
    };
    cfg.traverse_loops = LoopSettings {
        torque_limit: Some(torque_limit),
        ..LoopSettings::default()
    };
    let mut unit = ServoUnit::new(cfg).unwrap();
    unit.set_mode(Axis::Traverse, Mode::Speed).unwrap();
    unit.set_demand(Axis::Traverse, step).unwrap();
    let (mut t, mut y) = (Vec::new(), Vec::new());
    let mut saturated = 0;
    for k in 0..3000 {
        unit.tick();
        let s = unit.axis(Axis::Traverse).signals();
        t.push(k as f64 * 1e-3);
        y.push(s.gyro_rate);
        saturated += usize::from(s.saturated);
        assert!(s.torque_command.abs() <= torque_limit);
    }
    let m = step_metrics(&t, &y, step, 0.0).unwrap();
    (m.overshoot_pct, saturated)
}

#[test]
fn clamping_anti_windup_reduces_the_overshoot_of_a_saturating_step() {
    // 1.5 rad/s with 0.5 Nm: Kp·e alone asks 0.96 Nm, and the 0.0567 kg m² traverse needs
    // ≥ 170 ms at 0.5 Nm to get there, during which an unclamped integral winds up.
    let (step, limit) = (1.5, 0.5);
    let (none, sat_none) = saturating_step(AntiWindup::None, step, limit);
    let (clamp, sat_clamp) = saturating_step(AntiWindup::Clamp, step, limit);
    println!(
        "overshoot without anti-windup {none:.2} % ({sat_none} saturated ticks), with clamping {clamp:.2} % ({sat_clamp} ticks)"
    );
    assert!(sat_none > 50 && sat_clamp > 50, "the step did not saturate");
    assert!(none > 20.0, "wind-up overshoot only {none} %");
    assert!(clamp < 0.5 * none, "clamp {clamp} % vs none {none} %");
}

#[test]
fn elevation_end_stops_hold_a_full_torque_command() {
    let mut cfg = UnitConfig::thesis_defaults(1).unwrap();
    let model = AxisModel::default_for(Axis::Elevation);
    assert!(
        model.end_stops.enabled,
        "the shipped elevation model has end-stops"
    );
    cfg.elevation = model.clone();
    let mut unit = ServoUnit::new(cfg).unwrap();
    let es = model.end_stops;
    let (lower, upper) = (es.lower_deg.to_radians(), es.upper_deg.to_radians());
    let k = es.stiffness_nm_per_rad;
    let tau = model.actuator.torque_limit_nm;
    // Energy bound on the penetration x when the axis starts at rest at θs and the full torque
    // pushes it over travel d into the stop: ½ k x² ≤ τ (d + x) + E0 (E0 the spring energy
    // stored at the start). Damping, the cable spring and the hold only lower it.
    let bound = |d: f64, e0: f64| (tau + (tau * tau + 2.0 * k * (tau * d + e0)).sqrt()) / k;
    unit.set_mode(Axis::Elevation, Mode::Torque).unwrap();
    for (sign, stop) in [(1.0, upper), (-1.0, lower)] {
        let start = unit.axis(Axis::Elevation).plant().relative_angle_rad();
        let e0 = 0.5 * k * (start - start.clamp(lower, upper)).powi(2);
        let x_max = bound((stop - start).abs(), e0);
        unit.set_demand(Axis::Elevation, sign * tau).unwrap();
        let mut peak: f64 = 0.0;
        for _ in 0..3000 {
            unit.tick();
            let a = unit.axis(Axis::Elevation).plant().relative_angle_rad();
            peak = peak.max(sign * (a - stop));
            assert!(
                a <= upper + x_max && a >= lower - x_max,
                "angle {a} rad beyond the stops [{lower}, {upper}] by more than {x_max}"
            );
        }
        let a = unit.axis(Axis::Elevation).plant().relative_angle_rad();
        // At rest on the stop: penetration τ/k less what the cable spring takes.
        let c = model.base_coupling.cable_stiffness_nm_per_rad;
        let x_static = (tau - c * stop.abs()) / k;
        println!(
            "stop {:.1}°: peak penetration {:.3} mrad (energy bound {:.3}), at rest {:.4} mrad (static {:.4})",
            stop.to_degrees(),
            peak * 1e3,
            x_max * 1e3,
            sign * (a - stop) * 1e3,
            x_static * 1e3
        );
        assert!(peak > x_static, "never reached the stop");
        assert!(
            (sign * (a - stop) - x_static).abs() < 0.02 * x_static,
            "rest penetration {} vs {x_static}",
            sign * (a - stop)
        );
    }
}

fn stewart(seed: u64) -> scenario::ScenarioResult {
    scenario::run(&ScenarioConfig {
        axis: Axis::Elevation,
        model: AxisModel::default_for(Axis::Elevation),
        controller: UnitConfig::thesis_defaults(seed)
            .unwrap()
            .elevation_controller,
        scenario: Scenario::Stewart {
            motion: BaseMotion::table_7_6(),
        },
        duration_s: Some(2.0),
        seed,
    })
    .unwrap()
}

#[test]
fn same_seed_gives_bit_identical_rows_and_another_seed_differs() {
    let (a, b, c) = (stewart(11), stewart(11), stewart(12));
    assert_eq!(a.rows.len(), 2000);
    let bits = |r: &scenario::ScenarioResult| -> Vec<u64> {
        r.rows.iter().flatten().map(|v| v.to_bits()).collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(scenario::to_csv(&a), scenario::to_csv(&b));
    // The streaming writer (the CLI's) gives the same text.
    let mut streamed = Vec::new();
    scenario::write_csv(&a, &mut streamed).unwrap();
    assert_eq!(String::from_utf8(streamed).unwrap(), scenario::to_csv(&a));
    // Another seed: other gyro noise, so the gyro column (2) differs on most rows.
    let differ = a
        .rows
        .iter()
        .zip(&c.rows)
        .filter(|(x, y)| x[2] != y[2])
        .count();
    assert!(differ > 1900, "only {differ} of 2000 gyro samples differ");
}
