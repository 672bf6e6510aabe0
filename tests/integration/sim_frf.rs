//! The whole servo unit's open-loop FRF (torque command → gyro rate, measured by the `sweep`
//! scenario and `analysis::frf::estimate_frf`) against the model's analytic sampled response,
//! and the saw-tooth phase artifact of thesis 4.3.1 through the unit.
//!
//! Timing of one firmware tick (src/sim/axis.rs): the gyro sample read at the start of tick k
//! is the rate at t = k·T, produced by the commands of ticks < k; the torque command computed
//! in tick k is held over [k·T, (k+1)·T). A recorded row pairs the two, so the recorded FRF is
//! exactly `AxisModel::sampled_frequency_response(ω, T, age = 0)`, the ZOH's own one-tick
//! latency included and no extra read delay. The first test checks this against the
//! alternative (one more tick of delay) too, so the timing is measured, not assumed.

use std::f64::consts::PI;

use gimbal_bench::analysis::sweep::SweepPlan;
use gimbal_bench::analysis::{FrfPoint, estimate_frf};
use gimbal_bench::control::FopidParams;
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::sim::generator::SweepLoop;
use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig};
use num_complex::Complex64;

/// The linear model without sensor errors; the cable coupling off, as in tests/integration/plant_frf.rs, so
/// the 1/(Js) integrator is pure (its start-up offset a constant the estimator's offset term
/// absorbs).
fn clean_model(axis: Axis) -> AxisModel {
    let mut m = AxisModel::default_for(axis)
        .linear()
        .without_sensor_errors();
    m.base_coupling.enabled = false;
    m
}

/// Runs the open-loop `sweep` scenario; its FRF and the recorded rows.
fn sweep(model: &AxisModel, plan: SweepPlan) -> (Vec<FrfPoint>, Vec<[f64; 17]>) {
    let result = scenario::run(&ScenarioConfig {
        axis: model.axis,
        model: model.clone(),
        controller: FopidParams::default(),
        scenario: Scenario::Sweep {
            plan,
            sweep_loop: SweepLoop::OpenTorque,
        },
        duration_s: None,
        seed: 7,
    })
    .unwrap();
    (
        result.frf.expect("a sweep scenario reports its FRF"),
        result.rows,
    )
}

fn plan(start: f64, end: f64, step: f64, cycles: u32, settle: u32, amplitude: f64) -> SweepPlan {
    SweepPlan {
        start_hz: start,
        end_hz: end,
        step_hz: step,
        cycles,
        amplitude,
        settle_cycles: settle,
    }
}

fn db(z: Complex64) -> f64 {
    20.0 * z.norm().log10()
}

#[test]
fn open_loop_unit_frf_is_the_sampled_plant_response() {
    let mut worst = (0.0f64, 0.0f64);
    for axis in Axis::ALL {
        let model = clean_model(axis);
        let amp = if axis == Axis::Traverse { 7.5 } else { 2.5 };
        // 5 and 10 Hz (slow), then 20–140 Hz with settling ≥ 7 time constants of the lightest
        // damped bi-quad (ζ = 0.03 at ~115 Hz: τ ≈ 46 ms) at every frequency.
        let mut points = sweep(&model, plan(5.0, 10.0, 5.0, 25, 10, amp)).0;
        points.extend(sweep(&model, plan(20.0, 140.0, 30.0, 80, 50, amp)).0);
        assert_eq!(points.len(), 7);
        for p in &points {
            let w = 2.0 * PI * p.f_hz;
            let expect = model.sampled_frequency_response(w, 1e-3, 0.0, 4000);
            let got = p.response();
            let e_db = (db(got) - db(expect)).abs();
            let e_deg = (got / expect).arg().to_degrees().abs();
            // The alternative timing (the firmware acting on a reading one tick old) is off by
            // ω·T: 1.8° at 5 Hz, 50° at 140 Hz; it must not also fit.
            let delayed = expect * Complex64::from_polar(1.0, -w * 1e-3);
            let e_deg_delayed = (got / delayed).arg().to_degrees().abs();
            println!(
                "{axis} {:6.1} Hz: {:+8.3} dB {:+9.3}°  error {e_db:.2e} dB {e_deg:.2e}°  (one more tick: {e_deg_delayed:.2}°)",
                p.f_hz, p.mag_db, p.phase_deg
            );
            assert!(
                p.coherence > 0.999,
                "{axis} {} Hz coherence {}",
                p.f_hz,
                p.coherence
            );
            assert!(
                e_db < 0.1 && e_deg < 1.0,
                "{axis} {} Hz: {e_db} dB, {e_deg}°",
                p.f_hz
            );
            assert!(
                e_deg_delayed > 1.5,
                "{axis} {} Hz: timing ambiguous",
                p.f_hz
            );
            worst = (worst.0.max(e_db), worst.1.max(e_deg));
        }
    }
    println!(
        "unit FRF vs sampled model: worst {:.2e} dB, {:.2e}°",
        worst.0, worst.1
    );
}

/// Phase (degrees) of the gyro reading relative to the true payload rate at the read instant,
/// per frequency of a 0.25 Hz-step sweep over 125–150 Hz, 25 cycles per frequency (thesis
/// table 4.1), about 4.5 s simulated, traverse with the gyro on `period_s`. Row k holds the
/// gyro read at t = k·T and the true rate after the tick, at (k+1)·T; so the true rate at the
/// read instant is row k−1's. Dividing by it removes the plant (and its step transients).
fn gyro_phase(period_s: f64) -> (Vec<f64>, Vec<f64>, f64) {
    let mut model = clean_model(Axis::Traverse);
    model.gyro.period_s = period_s;
    let p = plan(125.0, 150.0, 0.25, 25, 5, 7.5);
    let schedule = p.schedule(1e-3).unwrap();
    let (_, rows) = sweep(&model, p);
    let gyro: Vec<f64> = rows.iter().map(|r| r[2]).collect();
    let truth: Vec<f64> = std::iter::once(0.0)
        .chain(rows.iter().map(|r| r[13]))
        .take(rows.len())
        .collect();
    let points = estimate_frf(&schedule, &truth, &gyro).unwrap();
    let f = points.iter().map(|p| p.f_hz).collect();
    let ph = points.iter().map(|p| p.phase_deg).collect();
    (f, ph, schedule.duration_s())
}

#[test]
fn saw_tooth_phase_with_a_0_999_ms_gyro_and_none_with_1_000_ms() {
    let (_, clean, _) = gyro_phase(1.000e-3);
    let worst = clean.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    println!("1.000 ms gyro: worst phase deviation {worst:.2e}°");
    assert!(worst < 1e-6, "phase artifact {worst}° with a 1.000 ms gyro");

    let (f, dev, duration) = gyro_phase(0.999e-3);
    // The 0.999 ms gyro gains a sample every 999 servo ticks: the read sample's age ramps from
    // 0 to 1 ms and resets, so the phase ramps down (−ω·age, up to −54° at 150 Hz) and jumps up.
    let expected_jumps = duration * (1.0 / 0.999e-3 - 1.0 / 1e-3);
    let lo = dev.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = dev.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let steps: Vec<f64> = dev.windows(2).map(|w| w[1] - w[0]).collect();
    let up = steps.iter().filter(|d| **d > 10.0).count();
    let down = steps.iter().filter(|d| **d < -10.0).count();
    println!(
        "0.999 ms gyro: phase deviation {lo:.1}° … {hi:.1}° over {:.0}–{:.0} Hz, {up} upward jumps > 10° (expected ≈ {expected_jumps:.1} resets), {down} downward",
        f[0],
        f[f.len() - 1]
    );
    // Ages lie in [0, 1 ms]: the phase in [−ω·1 ms, 0].
    assert!(hi < 0.01 && lo > -360.0 * 150.0e-3, "{lo} … {hi}");
    assert!(hi - lo > 30.0, "spread only {}°", hi - lo);
    assert!(
        up as f64 >= expected_jumps - 1.5 && down == 0,
        "{up} upward, {down} downward jumps"
    );
}

#[test]
fn closed_speed_loop_sweep_matches_the_sampled_loop_formula() {
    // Speed loop closed with the table 6.1 FOC; the sweep (0.02 rad/s, small enough that the
    // 50 rad/s² acceleration limiter stays inactive up to 130 Hz: 0.02·2π·130 = 16 rad/s²) adds
    // to the speed demand. With y = G u (G the sampled plant, age 0) and u = C (r − y),
    // demand → gyro is T = G C / (1 + G C), C the discrete controller's own response.
    let model = clean_model(Axis::Traverse);
    let params = FopidParams::default();
    let controller = gimbal_bench::control::Fopid::new(params.clone(), 1e-3).unwrap();
    let p = plan(10.0, 130.0, 40.0, 60, 40, 0.02);
    let schedule = p.schedule(1e-3).unwrap();
    let result = scenario::run(&ScenarioConfig {
        axis: Axis::Traverse,
        model: model.clone(),
        controller: params,
        scenario: Scenario::Sweep {
            plan: p,
            sweep_loop: SweepLoop::ClosedSpeed,
        },
        duration_s: None,
        seed: 7,
    })
    .unwrap();
    let demand: Vec<f64> = result.rows.iter().map(|r| r[1]).collect();
    let gyro: Vec<f64> = result.rows.iter().map(|r| r[2]).collect();
    let closed = estimate_frf(&schedule, &demand, &gyro).unwrap();
    // The scenario's own FRF is torque command → gyro: the plant, measured in closed loop.
    let plant = result.frf.unwrap();
    assert_eq!((closed.len(), plant.len()), (4, 4));
    for (c, g) in closed.iter().zip(&plant) {
        let w = 2.0 * PI * c.f_hz;
        let gs = model.sampled_frequency_response(w, 1e-3, 0.0, 4000);
        let cz = controller.freq_response(w);
        let t = gs * cz / (1.0 + gs * cz);
        let (e_db, e_deg) = (
            (db(c.response()) - db(t)).abs(),
            (c.response() / t).arg().to_degrees().abs(),
        );
        let (p_db, p_deg) = (
            (db(g.response()) - db(gs)).abs(),
            (g.response() / gs).arg().to_degrees().abs(),
        );
        println!(
            "{:5.1} Hz: |T| {:+7.3} dB ∠T {:+8.2}°, error {e_db:.2e} dB {e_deg:.2e}°; plant in closed loop error {p_db:.2e} dB {p_deg:.2e}°",
            c.f_hz,
            db(t),
            t.arg().to_degrees()
        );
        assert!(
            e_db < 0.1 && e_deg < 1.0,
            "{} Hz closed loop: {e_db} dB {e_deg}°",
            c.f_hz
        );
        assert!(
            p_db < 0.1 && p_deg < 1.0,
            "{} Hz plant: {p_db} dB {p_deg}°",
            c.f_hz
        );
    }
}
