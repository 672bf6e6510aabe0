//! The periodic multisine (`analysis::multisine`, `analysis::multisine_frf`) on the simulated
//! servo unit, noise on (the shipped models): the thesis's band and grid in 28 s instead of the
//! stepped sine's six minutes, its FRF against the analytic sampled response and against the
//! thesis's stepped sine, the identification on it, both loops, the elevation's end-stops, the
//! link command and the CLI.
//!
//! # Where the bounds come from (none is read off a run)
//! - **Noise.** The gyro adds white noise of `σ_n = density / √ts` per sample (3.2e-4 rad/s in
//!   the shipped models; the quantization's `q/√12` adds 1.4e-6 in quadrature). Over P periods
//!   of N samples a line of amplitude `a` is `a N P / 2` in the DFT and the noise has
//!   `E|DFT|² = N P σ_n²`, so the multisine's response has the complex standard error
//!   `σ_H = 2 σ_n / (a √(N P))`, relative `σ_rel = σ_H / |H|` with `H` the analytic response.
//!   Per line the error is complex Gaussian: `P(|δH| > 4 σ_H) = e^{−16}`, 9e-5 over 781 lines.
//!   Per decade the rms of n ≥ 20 such errors exceeds 1.5 times its expectation
//!   `8.686 √(mean σ_rel² / 2)` dB (`(180/π) √(mean σ_rel² / 2)` degrees) with probability
//!   under 1e-3 (χ²₂₀ / 20 > 2.25).
//! - **The simulator against the analytic response** agrees to 3e-4 dB / 2e-3° without noise
//!   (tests/integration/sim_frf.rs, docs/cli/sim.md), added to every bound.
//! - **The estimator's own standard error** `σ̂` has `E[σ̂] = 0.975 σ_H` for P = 6 (the mean of
//!   `√(χ²₁₀ / 10)`), each line's ratio with a relative spread of 0.22, so the mean over 781
//!   lines is within ±0.03 of 0.975 far beyond 3 standard deviations (0.008 each); and
//!   `|Ĥ − H|² / σ̂²` follows F(2, 2(P − 1)) = F(2, 10), whose tail `(1 + x/5)^{−5}` puts 8.4 σ̂
//!   at a family-wise 1e-3 over 781 lines.
//! - **Against the stepped sine.** The thesis's stepped sine has no noise to speak of (7.5 Nm
//!   on one frequency at a time) but keeps the transient of its previous step in its window
//!   after 5 settling cycles (docs/identification.md, Settling). So the multisine is asserted to
//!   be at least as close to the analytic response in every decade, and the two to differ per
//!   decade by no more than the stepped sine's own deviation plus the multisine's noise bound
//!   (the triangle inequality on the rms over the decade's lines).

use std::f64::consts::PI;
use std::time::{Duration, Instant};

use gimbal_bench::analysis::FrfPoint;
use gimbal_bench::analysis::multisine::{MultisinePlan, MultisineSchedule};
use gimbal_bench::analysis::sweep::SweepPlan;
use gimbal_bench::control::{Fopid, FopidParams};
use gimbal_bench::ident::{FitOptions, identify};
use gimbal_bench::link::{
    Axis as WireAxis, Client, ClientConfig, Command, DeviceServer, Event, LinkError, MultisineSpec,
    NackCode, ServerConfig, SweepLoop as WireLoop, in_process_pair,
};
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::sim::device::SimDevice;
use gimbal_bench::sim::generator::SweepLoop;
use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig, ScenarioResult};
use gimbal_bench::sim::unit::UnitConfig;
use num_complex::Complex64;

use crate::support::run_bin;

const SEED: u64 = 7;
/// The simulator's deviation from the analytic response without noise (sim_frf.rs).
const SIM_DB: f64 = 3e-4;
const SIM_DEG: f64 = 2e-3;
/// The same as a relative complex error: 3e-4 dB ≈ 3.5e-5, 2e-3° ≈ 3.5e-5 rad.
const SIM_REL: f64 = 5e-5;
const DB_PER_NEPER: f64 = 8.685_889_638_065_035;

fn controller(axis: Axis) -> FopidParams {
    let d = UnitConfig::thesis_defaults(1).unwrap();
    match axis {
        Axis::Traverse => d.traverse_controller,
        Axis::Elevation => d.elevation_controller,
    }
}

fn run(model: &AxisModel, scenario: Scenario, duration_s: Option<f64>) -> ScenarioResult {
    scenario::run(&ScenarioConfig {
        axis: model.axis,
        model: model.clone(),
        controller: controller(model.axis),
        scenario,
        duration_s,
        seed: SEED,
    })
    .unwrap()
}

fn multisine(model: &AxisModel, plan: &MultisinePlan, sweep_loop: SweepLoop) -> ScenarioResult {
    run(
        model,
        Scenario::Multisine {
            plan: plan.clone(),
            sweep_loop,
        },
        None,
    )
}

/// The analytic response the simulator should measure: `sampled_frequency_response(ω, 1 ms,
/// 0, 20)`.
fn analytic(model: &AxisModel, f_hz: f64) -> Complex64 {
    model.sampled_frequency_response(2.0 * PI * f_hz, 1e-3, 0.0, 20)
}

/// `a / b` in dB and degrees.
fn diff(a: Complex64, b: Complex64) -> (f64, f64) {
    (
        20.0 * (a.norm() / b.norm()).log10(),
        (a / b).arg().to_degrees(),
    )
}

/// The decades of the report: 5–10, 10–100, 100–200 Hz.
const DECADES: [(f64, f64); 3] = [(5.0, 10.0), (10.0, 100.0), (100.0, 200.0)];

fn in_decade(f: f64, (lo, hi): (f64, f64)) -> bool {
    f >= lo && (f < hi || (hi == 200.0 && f <= hi))
}

/// Per decade: (lines, rms dB, rms deg, worst dB, worst deg) of `d` over the lines `f`.
fn per_decade(f: &[f64], d: &[(f64, f64)]) -> Vec<(usize, f64, f64, f64, f64)> {
    DECADES
        .iter()
        .map(|&dec| {
            let sel: Vec<(f64, f64)> = f
                .iter()
                .zip(d)
                .filter(|(f, _)| in_decade(**f, dec))
                .map(|(_, d)| *d)
                .collect();
            let n = sel.len().max(1) as f64;
            (
                sel.len(),
                (sel.iter().map(|d| d.0 * d.0).sum::<f64>() / n).sqrt(),
                (sel.iter().map(|d| d.1 * d.1).sum::<f64>() / n).sqrt(),
                sel.iter().map(|d| d.0.abs()).fold(0.0, f64::max),
                sel.iter().map(|d| d.1.abs()).fold(0.0, f64::max),
            )
        })
        .collect()
}

fn print_decades(name: &str, rows: &[(usize, f64, f64, f64, f64)]) {
    for (&(lo, hi), &(n, rdb, rdeg, wdb, wdeg)) in DECADES.iter().zip(rows) {
        println!(
            "{name:>26} {lo:>5}–{hi:<5} Hz ({n:3} lines): rms {rdb:.4} dB {rdeg:.4}°, worst {wdb:.4} dB {wdeg:.4}°"
        );
    }
}

/// The gyro's white noise per sample (rad/s): density / √ts with the quantization in quadrature.
fn gyro_sigma(model: &AxisModel) -> f64 {
    let g = &model.gyro;
    let white = if g.noise.enabled {
        g.noise.density_rad_s_per_sqrt_hz / g.period_s.sqrt()
    } else {
        0.0
    };
    let q = if g.quantization.enabled {
        g.quantization.step / 12f64.sqrt()
    } else {
        0.0
    };
    white.hypot(q)
}

/// The error of a multisine line against the response `h` it should measure, in its own
/// estimated standard errors: `(|Ĥ − h| − SIM_REL |h|)⁺ / σ̂`, `σ̂ = |Ĥ| √(1/γ − 1)` (absolute:
/// where the estimate is poor, `|Ĥ|` is not `|h|`).
fn z_score(p: &FrfPoint, h: Complex64) -> f64 {
    let est = p.response();
    let se = est.norm() * (1.0 / p.coherence - 1.0).sqrt();
    ((est - h).norm() - SIM_REL * h.norm()).max(0.0) / se
}

/// A priori relative standard error of each line: `2 σ_n / (a √(N P) |H|)`.
fn predicted_rel_sigma(model: &AxisModel, s: &MultisineSchedule, f_hz: f64) -> f64 {
    let np = (s.period_samples() * u64::from(s.plan().periods)) as f64;
    2.0 * gyro_sigma(model) / (s.line_amplitude() * np.sqrt() * analytic(model, f_hz).norm())
}

#[test]
fn traverse_multisine_in_28_s_against_the_stepped_sine_and_the_analytic_response() {
    let model = AxisModel::default_for(Axis::Traverse);
    let plan = MultisinePlan::traverse();
    let schedule = plan.schedule(1e-3).unwrap();
    // The thesis's band and grid (5–200 Hz, 0.25 Hz: 781 lines), one transient and six
    // analysed periods of 4 s: 28 s of simulated time, peak 7.5 Nm as the stepped sine's.
    assert_eq!(schedule.lines().len(), 781);
    assert!(schedule.duration_s() <= 30.0, "{} s", schedule.duration_s());
    let ms = multisine(&model, &plan, SweepLoop::OpenTorque);
    let summary = ms.multisine.unwrap();
    assert_eq!(summary.peak, 7.5);
    let torque_peak = ms.rows.iter().map(|r| r[4].abs()).fold(0.0, f64::max);
    assert!(torque_peak <= 7.5, "torque command peak {torque_peak} Nm");
    let frf: Vec<FrfPoint> = ms.frf.unwrap();
    let stepped_plan = SweepPlan::traverse();
    let st = run(
        &model,
        Scenario::Sweep {
            plan: stepped_plan.clone(),
            sweep_loop: SweepLoop::OpenTorque,
        },
        None,
    );
    let sfrf = st.frf.unwrap();
    println!(
        "multisine: {} lines, period {} s, {} + {} periods = {} s, line amplitude {:.4} Nm, crest factor {:.3}; \
         stepped sine (thesis plan): {} frequencies, {:.1} s ({:.1}× longer)",
        summary.lines,
        summary.period_s,
        summary.transient_periods,
        summary.periods,
        summary.duration_s,
        summary.line_amplitude,
        summary.crest_factor,
        sfrf.len(),
        stepped_plan.duration_s().unwrap(),
        stepped_plan.duration_s().unwrap() / summary.duration_s
    );
    assert_eq!(sfrf.len(), frf.len());
    let f: Vec<f64> = frf.iter().map(|p| p.f_hz).collect();
    for (a, b) in frf.iter().zip(&sfrf) {
        assert!((a.f_hz - b.f_hz).abs() < 1e-9);
    }

    // Against the analytic response: every line within 4 σ of the predicted noise, and the
    // per-decade rms within 1.5 times its expectation (module docs).
    let sig: Vec<f64> = f
        .iter()
        .map(|&fi| predicted_rel_sigma(&model, &schedule, fi))
        .collect();
    let ms_an: Vec<(f64, f64)> = frf
        .iter()
        .map(|p| diff(p.response(), analytic(&model, p.f_hz)))
        .collect();
    let mut worst_z: f64 = 0.0;
    for (p, s) in frf.iter().zip(&sig) {
        let rel = (p.response() / analytic(&model, p.f_hz) - 1.0).norm();
        worst_z = worst_z.max(rel / s);
        assert!(
            rel <= 4.0 * s + SIM_REL,
            "{} Hz: relative error {rel:.2e}, predicted σ {s:.2e}",
            p.f_hz
        );
    }
    let ms_rows = per_decade(&f, &ms_an);
    let st_an: Vec<(f64, f64)> = sfrf
        .iter()
        .map(|p| diff(p.response(), analytic(&model, p.f_hz)))
        .collect();
    let st_rows = per_decade(&f, &st_an);
    let ms_st: Vec<(f64, f64)> = frf
        .iter()
        .zip(&sfrf)
        .map(|(a, b)| diff(a.response(), b.response()))
        .collect();
    let diff_rows = per_decade(&f, &ms_st);
    print_decades("multisine − analytic", &ms_rows);
    print_decades("stepped sine − analytic", &st_rows);
    print_decades("multisine − stepped sine", &diff_rows);
    println!("worst line: {worst_z:.2} predicted σ");
    for (i, &dec) in DECADES.iter().enumerate() {
        let mean_var = {
            let v: Vec<f64> = f
                .iter()
                .zip(&sig)
                .filter(|(fi, _)| in_decade(**fi, dec))
                .map(|(_, s)| s * s)
                .collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        let bound_db = 1.5 * DB_PER_NEPER * (mean_var / 2.0).sqrt() + SIM_DB;
        let bound_deg = 1.5 * (mean_var / 2.0).sqrt().to_degrees() + SIM_DEG;
        let (n, rdb, rdeg, _, _) = ms_rows[i];
        println!(
            "{dec:?} Hz: rms bound {bound_db:.4} dB {bound_deg:.4}° (predicted σ {:.2e} dB)",
            DB_PER_NEPER * (mean_var / 2.0).sqrt()
        );
        assert!(n >= 20);
        assert!(
            rdb <= bound_db && rdeg <= bound_deg,
            "{dec:?}: {rdb} dB {rdeg}°"
        );
        // At least as close as the thesis's stepped sine, and the two differ by no more than
        // the stepped sine's deviation plus the multisine's bound.
        let (_, sdb, sdeg, _, _) = st_rows[i];
        assert!(
            rdb <= sdb && rdeg <= sdeg,
            "{dec:?}: multisine {rdb} dB {rdeg}°, stepped {sdb} dB {sdeg}°"
        );
        let (_, ddb, ddeg, _, _) = diff_rows[i];
        assert!(ddb <= sdb + bound_db && ddeg <= sdeg + bound_deg, "{dec:?}");
    }

    // The estimator's own standard errors are the predicted noise (module docs): the
    // coherence says how good each line is, and nothing but the noise is in the scatter.
    let ratio: f64 = frf
        .iter()
        .zip(&sig)
        .map(|(p, s)| (1.0 / p.coherence - 1.0).sqrt() / s)
        .sum::<f64>()
        / frf.len() as f64;
    let min_coherence = frf.iter().map(|p| p.coherence).fold(1.0, f64::min);
    println!(
        "estimated / predicted standard error: mean {ratio:.3} (expected 0.975); least coherence {min_coherence:.7}"
    );
    assert!((ratio - 0.975).abs() < 0.03, "{ratio}");
    let worst = frf
        .iter()
        .map(|p| z_score(p, analytic(&model, p.f_hz)))
        .fold(0.0, f64::max);
    println!("worst error {worst:.2} estimated standard errors");
    assert!(worst <= 8.4, "{worst}");
}

#[test]
fn identification_on_the_multisine_frf_recovers_the_shipped_traverse() {
    let shipped = AxisModel::default_for(Axis::Traverse);
    let ms = multisine(&shipped, &MultisinePlan::traverse(), SweepLoop::OpenTorque);
    let frf = ms.frf.unwrap();
    let fit = identify(&frf, &shipped, &FitOptions::default()).unwrap();
    let m = &fit.model;
    let j_err = m.inertia_kg_m2 / shipped.inertia_kg_m2 - 1.0;
    println!(
        "J {:.6} kg·m² ({:+.4} %), delay {:.4} ms (shipped {:.4}), {} bi-quads, rms residual {:.4} dB {:.4}°",
        m.inertia_kg_m2,
        100.0 * j_err,
        m.delay_s * 1e3,
        shipped.delay_s * 1e3,
        m.biquads.len(),
        fit.report.residual.rms_db,
        fit.report.residual.rms_deg
    );
    assert!(j_err.abs() < 0.02, "J off by {:.3} %", 100.0 * j_err);
    assert_eq!(m.biquads.len(), shipped.biquads.len());
    for (got, want) in m.biquads.iter().zip(&shipped.biquads) {
        let ez = got.zero_freq_hz / want.zero_freq_hz - 1.0;
        let ep = got.pole_freq_hz / want.pole_freq_hz - 1.0;
        println!(
            "  {:.3}/{:.3} Hz (shipped {}/{}): {:+.4} % / {:+.4} %",
            got.zero_freq_hz,
            got.pole_freq_hz,
            want.zero_freq_hz,
            want.pole_freq_hz,
            100.0 * ez,
            100.0 * ep
        );
        assert!(ez.abs() < 0.01 && ep.abs() < 0.01);
    }
}

#[test]
fn closed_speed_loop_multisine_measures_the_plant_and_the_loop() {
    for axis in Axis::ALL {
        // 0.02 rad/s peak: the largest step between samples (about 20 rad/s² here) stays below
        // the 50 rad/s² acceleration limiter, so the demand passes unclipped.
        let plan = MultisinePlan {
            amplitude: 0.02,
            ..match axis {
                Axis::Traverse => MultisinePlan::traverse(),
                Axis::Elevation => MultisinePlan::elevation(),
            }
        };
        let schedule = plan.schedule(1e-3).unwrap();
        let shipped = AxisModel::default_for(axis);
        assert!(schedule.peak_slope_per_s() < shipped.actuator.accel_limit_rad_s2);
        // Without sensor errors: the plant (torque command → gyro) and the loop (demand →
        // gyro, T = G C / (1 + G C)) as the sampled-loop formula gives them, to the simulator's
        // own agreement with it.
        let clean = shipped.without_sensor_errors();
        let r = multisine(&clean, &plan, SweepLoop::ClosedSpeed);
        let rows = &r.rows;
        let demand: Vec<f64> = rows.iter().map(|r| r[1].to_radians()).collect();
        let gyro: Vec<f64> = rows.iter().map(|r| r[2].to_radians()).collect();
        let closed =
            gimbal_bench::analysis::estimate_multisine_frf(&schedule, &demand, &gyro).unwrap();
        let c = Fopid::new(controller(axis), 1e-3).unwrap();
        let (mut worst_plant, mut worst_loop) = ((0.0f64, 0.0f64), (0.0f64, 0.0f64));
        for (g, t) in r.frf.unwrap().iter().zip(&closed.points) {
            let gs = analytic(&clean, g.f_hz);
            let cz = c.freq_response(2.0 * PI * g.f_hz);
            let tz = gs * cz / (1.0 + gs * cz);
            let (a, b) = diff(g.response(), gs);
            let (x, y) = diff(t.response(), tz);
            worst_plant = (worst_plant.0.max(a.abs()), worst_plant.1.max(b.abs()));
            worst_loop = (worst_loop.0.max(x.abs()), worst_loop.1.max(y.abs()));
        }
        println!(
            "{axis} closed loop, no noise: plant worst {:.1e} dB {:.1e}°, loop worst {:.1e} dB {:.1e}°",
            worst_plant.0, worst_plant.1, worst_loop.0, worst_loop.1
        );
        for (db, deg) in [worst_plant, worst_loop] {
            assert!(db < SIM_DB && deg < SIM_DEG, "{axis}: {db} dB {deg}°");
        }
        // With the noise on, the plant measured inside the loop is poor where the loop leaves
        // the torque command little excitation (identification.md, Closed-loop sweeps: here
        // some 600 times less torque per line than in the open loop), and the standard errors
        // say so: every line's error stays within 8.4 of them (module docs).
        let noisy = multisine(&shipped, &plan, SweepLoop::ClosedSpeed);
        let frf = noisy.frf.unwrap();
        let worst_z = frf
            .iter()
            .map(|p| z_score(p, analytic(&shipped, p.f_hz)))
            .fold(0.0, f64::max);
        let poor = frf.iter().filter(|p| p.coherence < 0.5).count();
        let worst_rel = frf
            .iter()
            .map(|p| (p.response() / analytic(&shipped, p.f_hz) - 1.0).norm())
            .fold(0.0, f64::max);
        let least = frf.iter().map(|p| p.coherence).fold(1.0, f64::min);
        println!(
            "{axis} closed loop, noise on: worst relative error {worst_rel:.2}, least γ {least:.3} ({poor} of {} lines below 0.5), worst error {worst_z:.2} estimated standard errors",
            frf.len()
        );
        assert!(worst_z <= 8.4, "{axis}: {worst_z}");
    }
}

#[test]
fn open_loop_elevation_multisine_stays_far_from_its_end_stops() {
    // The shipped elevation (end-stops at −20° and +60°, noise on), open loop at the thesis's
    // 2.5 Nm peak. Each line moves the angle by |H| a / ω; their sum B bounds the periodic
    // angle, and the fade-in leaves no rate offset, so the angle stays within B of its start (2B
    // allows any offset a start could give the periodic part).
    let model = AxisModel::default_for(Axis::Elevation);
    assert!(model.end_stops.enabled);
    let plan = MultisinePlan::elevation();
    let schedule = plan.schedule(1e-3).unwrap();
    let bound_deg = schedule
        .lines()
        .iter()
        .map(|l| analytic(&model, l.f_hz).norm() * schedule.line_amplitude() / (2.0 * PI * l.f_hz))
        .sum::<f64>()
        .to_degrees();
    // 3 s past the end: the axis coasts at the rate the excitation left.
    let r = run(
        &model,
        Scenario::Multisine {
            plan,
            sweep_loop: SweepLoop::OpenTorque,
        },
        Some(31.0),
    );
    let angle: Vec<f64> = r.rows.iter().map(|r| r[6]).collect();
    let (lo, hi) = angle
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
    let coast = r.rows[30_000..].iter().map(|r| r[13]).sum::<f64>() / 1000.0;
    println!(
        "elevation open loop: angle {lo:.3}° … {hi:.3}° (bound ±{bound_deg:.2}°, stops −20° / +60°), coasting at {coast:.2e} °/s after the excitation"
    );
    assert!(lo >= -2.0 * bound_deg && hi <= 2.0 * bound_deg);
    assert!(2.0 * bound_deg < 20.0);
}

#[test]
fn the_device_runs_a_multisine_over_the_link_period_by_period() {
    let (host, dev) = in_process_pair();
    let server =
        DeviceServer::new(SimDevice::new(3).unwrap(), dev, ServerConfig::default()).spawn();
    let c = Client::connect(host, ClientConfig::default()).unwrap();
    assert!(
        c.hello()
            .capabilities
            .has(gimbal_bench::link::Capabilities::MULTISINE)
    );
    let events = c.events();
    // 10–50 Hz in 5 Hz lines: a 0.2 s period; one transient and three analysed periods.
    let plan = MultisinePlan {
        start_hz: 10.0,
        end_hz: 50.0,
        step_hz: 5.0,
        amplitude: 1.0,
        periods: 3,
        transient_periods: 1,
    };
    // An invalid plan is refused by the host before anything is sent.
    let bad = MultisinePlan {
        step_hz: 3.0,
        ..plan.clone()
    };
    match c.start_multisine(WireAxis::Traverse, &bad, WireLoop::OpenTorque) {
        Err(LinkError::Param(p)) => assert_eq!(p.name, "step_hz"),
        other => panic!("{other:?}"),
    }
    // The same plan sent raw is refused by the device, naming the field.
    let mut raw = MultisineSpec::new(WireAxis::Traverse, &plan, WireLoop::OpenTorque).unwrap();
    raw.step_hz = 3.0;
    match c.call(Command::StartMultisine(raw)) {
        Err(LinkError::Nack { code, reason }) => {
            assert_eq!(code, NackCode::OutOfRange);
            assert!(reason.contains("step_hz"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    let started = Instant::now();
    let d = c
        .start_multisine(WireAxis::Traverse, &plan, WireLoop::OpenTorque)
        .unwrap();
    assert!((d - 0.8).abs() < 1e-12, "{d}");
    // A second excitation on the same axis is busy.
    match c.call(Command::StartMultisine(
        MultisineSpec::new(WireAxis::Traverse, &plan, WireLoop::OpenTorque).unwrap(),
    )) {
        Err(LinkError::Nack { code, .. }) => assert_eq!(code, NackCode::Busy),
        other => panic!("{other:?}"),
    }
    let mut periods = Vec::new();
    let completed = loop {
        match events.recv_timeout(Duration::from_secs(5)).unwrap() {
            Event::MultisineProgress {
                axis,
                period,
                total,
                transient,
            } => {
                assert_eq!((axis, total, transient), (WireAxis::Traverse, 4, 1));
                periods.push(period);
            }
            Event::SweepDone { axis, completed } => {
                assert_eq!(axis, WireAxis::Traverse);
                break completed;
            }
            _ => {}
        }
    };
    println!(
        "periods announced {periods:?}, done after {:?}",
        started.elapsed()
    );
    assert!(completed);
    assert_eq!(periods, [0, 1, 2, 3]);
    // Aborting one ends it with SweepDone { completed: false }.
    c.start_multisine(WireAxis::Elevation, &plan, WireLoop::OpenTorque)
        .unwrap();
    c.call(Command::AbortSweep {
        axis: WireAxis::Elevation,
    })
    .unwrap();
    let aborted = loop {
        if let Event::SweepDone { axis, completed } =
            events.recv_timeout(Duration::from_secs(5)).unwrap()
        {
            assert_eq!(axis, WireAxis::Elevation);
            break !completed;
        }
    };
    assert!(aborted);
    let device = server.stop().unwrap();
    assert!(!device.unit().axis(Axis::Traverse).sweep_active());
}

#[test]
fn sim_cli_selects_the_multisine_and_refuses_what_does_not_belong() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ms.csv");
    let out = out.to_str().unwrap();
    let (code, stdout, stderr) = run_bin(&[
        "sim",
        "--axis",
        "elevation",
        "--scenario",
        "sweep",
        "--sweep",
        "start=20,end=60,step=5,amplitude=2,excitation=multisine,periods=3,transient=1",
        "--out",
        out,
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let frf = v["frf"].as_array().unwrap();
    assert_eq!(frf.len(), 9);
    for p in frf {
        for key in ["f_hz", "mag_db", "phase_deg", "coherence"] {
            assert!(p[key].is_f64(), "{p}");
        }
    }
    let m = &v["multisine"];
    assert_eq!(
        (m["lines"].as_u64(), m["periods"].as_u64()),
        (Some(9), Some(3))
    );
    assert_eq!(m["period_s"].as_f64(), Some(0.2));
    assert_eq!(m["peak"].as_f64(), Some(2.0));
    // 4 periods of 0.2 s, plus 0.1 s.
    assert!((v["simulated_s"].as_f64().unwrap() - 0.9).abs() < 1e-9);
    for (sweep, says) in [
        (
            "excitation=multisine,cycles=10",
            "invalid --sweep cycles=10: allowed only with excitation=stepped",
        ),
        (
            "periods=3",
            "invalid --sweep periods=3: allowed only with excitation=multisine",
        ),
        (
            "excitation=chirp",
            "invalid --sweep excitation=chirp: allowed stepped or multisine",
        ),
        (
            "excitation=multisine,step=0.3",
            "invalid step_hz = 0.3: allowed a line spacing whose period 1/step_hz is a whole number of samples",
        ),
        (
            "excitation=multisine,periods=1",
            "invalid periods = 1: allowed a whole number in [2, 65535]",
        ),
    ] {
        let (code, stdout, stderr) = run_bin(&[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "sweep",
            "--sweep",
            sweep,
            "--out",
            out,
            "--force",
        ]);
        assert_eq!(code, 1, "{sweep}");
        assert!(stdout.is_empty());
        assert!(stderr.contains(says), "{sweep}: {stderr}");
    }
}
