//! The nonlinear elements in the time domain: end-stops hold the elevation, friction holds the
//! axis below breakaway and shows stick-slip hysteresis, backlash decouples the encoder.

use gimbal_bench::plant::{Axis, AxisModel, AxisPlant, PlantConfig};

fn quiet(axis: Axis) -> AxisModel {
    AxisModel::default_for(axis)
        .linear()
        .without_sensor_errors()
}

#[test]
fn end_stops_hold_the_elevation_under_full_torque() {
    let mut model = quiet(Axis::Elevation);
    model.end_stops.enabled = true;
    let es = model.end_stops;
    let (lo, hi) = (es.lower_deg.to_radians(), es.upper_deg.to_radians());
    let j = model.inertia_kg_m2;
    let k = es.stiffness_nm_per_rad;
    let tau = model.actuator.torque_limit_nm;
    let kc = model.base_coupling.cable_stiffness_nm_per_rad;
    let mut p = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    let (mut max_th, mut min_th, mut max_v) = (f64::MIN, f64::MAX, 0.0f64);
    for (sign, ticks) in [(1.0, 3000), (-1.0, 3000)] {
        for _ in 0..ticks {
            let th = p.relative_angle_rad();
            if th > lo && th < hi {
                max_v = max_v.max(p.motor_rate_rad_s().abs());
            }
            p.step(sign * 100.0); // far beyond the limit: saturates
            assert!(p.torque_saturated());
            max_th = max_th.max(p.relative_angle_rad());
            min_th = min_th.min(p.relative_angle_rad());
        }
        // At rest against the stop: τ − k_c θ − k (θ − limit) = 0.
        let limit = if sign > 0.0 { hi } else { lo };
        let rest = (sign * tau + k * limit) / (k + kc);
        assert!(
            (p.relative_angle_rad() - rest).abs() < 1e-5,
            "rest {} vs {rest}",
            p.relative_angle_rad()
        );
        assert!(p.motor_rate_rad_s().abs() < 1e-3);
    }
    // Impact bound of a spring with a constant push (damping only lowers it).
    let bound = 2.0 * tau / k + max_v * (j / k).sqrt();
    assert!(
        max_v > 10.0,
        "the axis should hit the stop fast, got {max_v} rad/s"
    );
    assert!(
        max_th <= hi + bound && min_th >= lo - bound,
        "{max_th} / {min_th} vs ±{bound}"
    );
    assert!(max_th > hi && min_th < lo, "the stops were reached");

    // Without stops the same torque carries the axis far past the limits.
    model.end_stops.enabled = false;
    let mut free = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    for _ in 0..500 {
        free.step(100.0);
    }
    assert!(free.relative_angle_rad() > 3.0 * hi);
}

#[test]
fn friction_holds_below_breakaway_and_slides_above() {
    let mut model = quiet(Axis::Traverse);
    model.friction.enabled = true;
    model.encoder.quantization_enabled = true;
    let fr = model.friction;
    let mut p = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    // 95 % of breakaway for 2 s: no motion (not even one encoder count).
    for _ in 0..2000 {
        p.step(0.95 * fr.breakaway_nm);
        assert!(p.is_stuck());
    }
    assert!(
        p.relative_angle_rad().abs() < 1e-7,
        "crept {} rad",
        p.relative_angle_rad()
    );
    assert_eq!(p.encoder_angle_rad(), 0.0);
    assert!((p.torque_feedback_nm() - 0.95 * fr.breakaway_nm).abs() < 1e-9);

    // 105 % of breakaway: it breaks away and accelerates. Reference: the sliding 1-DOF model
    // J v' = τ − (F_c + (F_b − F_c) e^{−(v/v_s)²}) − c v − k_c θ by fine Euler steps, the
    // torque reaching the body after the model's delay (transport delay plus the torque
    // loop's equivalent delay 2ζ/ω_t); what that approximation of the torque loop leaves out is
    // a transient of a few ms, under 1 % of the rate after 1 s.
    let before = p.relative_angle_rad();
    for _ in 0..1000 {
        p.step(1.05 * fr.breakaway_nm);
    }
    assert!(!p.is_stuck());
    let v = p.motor_rate_rad_s();
    let (c, kc) = (
        model.linear_damping_nm_s_per_rad(),
        model.linear_stiffness_nm_per_rad(),
    );
    let delay = model.transport_delay_s() + model.torque_loop_equivalent_delay_s();
    let (mut v_ref, mut th_ref, h) = (0.0f64, before, 1e-6);
    for _ in 0..((1.0 - delay) / h).round() as usize {
        let sliding = fr.coulomb_nm
            + (fr.breakaway_nm - fr.coulomb_nm)
                * (-(v_ref / fr.stribeck_velocity_rad_s).powi(2)).exp();
        let acc =
            (1.05 * fr.breakaway_nm - sliding - c * v_ref - kc * th_ref) / model.inertia_kg_m2;
        th_ref += v_ref * h;
        v_ref += acc * h;
    }
    assert!(
        (v - v_ref).abs() < 0.01 * v_ref,
        "rate {v} rad/s after 1 s, sliding model {v_ref}"
    );

    // Stick-slip hysteresis: once sliding, a torque between Coulomb and breakaway keeps it
    // moving (it would not start it): the rate changes only by the small net torque of the
    // Coulomb level, the viscous terms and the cable spring.
    let between = 0.5 * (fr.coulomb_nm + fr.breakaway_nm);
    // Reference: the sliding 1-DOF model J v' = τ − F_c − c v − k_c θ, θ' = v, by fine Euler
    // steps (the delay and the torque loop shift it by well under 0.02 rad/s).
    let (mut v_expect, mut th) = (v, p.relative_angle_rad());
    for _ in 0..50_000 {
        let acc = (between - fr.coulomb_nm - c * v_expect - kc * th) / model.inertia_kg_m2;
        th += v_expect * 1e-5;
        v_expect += acc * 1e-5;
    }
    for _ in 0..500 {
        p.step(between);
    }
    assert!(!p.is_stuck());
    let v2 = p.motor_rate_rad_s();
    assert!(
        v2 > 0.5 * v && (v2 - v_expect).abs() < 0.02,
        "rate {v2} (from {v}), expected about {v_expect}, angle {}",
        p.relative_angle_rad()
    );
    // No torque: friction stops it, and it stays stopped.
    for _ in 0..3000 {
        p.step(0.0);
    }
    assert!(p.is_stuck());
    let th = p.relative_angle_rad();
    for _ in 0..1000 {
        p.step(0.0);
    }
    assert!((p.relative_angle_rad() - th).abs() < 1e-9);
}

#[test]
fn backlash_leaves_the_encoder_still_inside_the_play() {
    let mut model = quiet(Axis::Elevation);
    model.backlash.enabled = true;
    model.backlash.width_deg = 0.05;
    let mut p = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    // Small push: the motor moves less than half the play, payload stays.
    p.step(0.01);
    for _ in 0..5 {
        p.step(0.0);
    }
    assert!(p.motor_rate_rad_s().abs() > 0.0);
    assert_eq!(p.relative_angle_rad(), 0.0, "payload moved inside the play");
    assert_eq!(p.true_rate_rad_s(), 0.0);
    // A larger push takes up the play and moves the payload.
    for _ in 0..50 {
        p.step(0.2);
    }
    let payload = p.relative_angle_rad();
    assert!(payload > 0.0);
    // True rate (payload) and motor rate agree once in contact.
    assert!((p.true_rate_rad_s() - p.motor_rate_rad_s()).abs() < 0.05 * p.motor_rate_rad_s().abs());
}
