//! The two speeds of simulation agree: the tuner's linear loop (`tune::LinearLoop`) against the
//! full simulator on the same loop, tick for tick; the tuner's full-simulator run against
//! `sim`'s scenario; and the tuner's grid margins against the console's loop check.

use gimbal_bench::analysis::PerformanceIndex;
use gimbal_bench::analysis::signal::uniform_times;
use gimbal_bench::control::FopidParams;
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::sim::axis::TS;
use gimbal_bench::sim::loop_check::check_speed_loop;
use gimbal_bench::sim::scenario::{self, ScenarioConfig};
use gimbal_bench::tune::evaluate::{GRID_GM_DB, GRID_MS_REL, GRID_PM_DEG};
use gimbal_bench::tune::margins::PlantGrid;
use gimbal_bench::tune::{LinearLoop, TuneScenario, full_run};
use proptest::prelude::*;

fn linear_error(model: &AxisModel, p: &FopidParams, scenario: &TuneScenario) -> (Vec<f64>, bool) {
    let lin = LinearLoop::new(model, None, None, None, scenario.max_excursion_rad()).unwrap();
    let demand = lin
        .limited_demand(&scenario.linear_demand().unwrap())
        .unwrap();
    let mut c = lin.controller(p).unwrap();
    let mut e = Vec::new();
    let run = lin.run(&mut c, &demand, &mut e);
    assert!(!run.diverged, "{p:?}");
    (e, run.saturated)
}

/// Largest difference between the two error records, relative to the step.
fn agreement(model: &AxisModel, p: &FopidParams, scenario: &TuneScenario) -> (f64, bool, bool) {
    let (lin, lin_sat) = linear_error(model, p, scenario);
    let full = full_run(model.axis, model, p, scenario, 1).unwrap();
    assert_eq!(lin.len(), full.error.len());
    let step = 10f64.to_radians();
    let worst = lin
        .iter()
        .zip(&full.error)
        .map(|(a, b)| (a - b).abs() / step)
        .fold(0.0f64, f64::max);
    (worst, lin_sat, full.saturated)
}

fn linear_models() -> Vec<AxisModel> {
    Axis::ALL
        .iter()
        .map(|&a| AxisModel::default_for(a).linear().without_sensor_errors())
        .collect()
}

#[test]
fn the_linear_loop_is_the_full_simulator_on_the_thesis_gains() {
    let s = TuneScenario::step_default();
    let cases = [
        (
            "traverse FOC",
            Axis::Traverse,
            FopidParams::pi_lambda(0.6395, 19.6296, -0.9799),
        ),
        (
            "traverse IOC",
            Axis::Traverse,
            FopidParams::pi(0.6562, 19.998),
        ),
        (
            "elevation FOC",
            Axis::Elevation,
            FopidParams::pi_lambda(0.4141, 14.5674, -0.9481),
        ),
        // Saturates (Kp 2 into a 10 °/s step), so the clamp and the anti-windup flag count.
        (
            "traverse hot",
            Axis::Traverse,
            FopidParams::pi_lambda(2.0, 20.0, -0.5),
        ),
    ];
    for (name, axis, p) in cases {
        let m = AxisModel::default_for(axis)
            .linear()
            .without_sensor_errors();
        let (worst, ls, fs) = agreement(&m, &p, &s);
        eprintln!("{name}: worst tick difference {worst:.3e} of the step, saturated {ls}/{fs}");
        assert!(worst < 1e-9, "{name}: {worst:e}");
        assert_eq!(ls, fs, "{name}: saturation seen differently");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, .. ProptestConfig::default() })]
    /// Over the thesis's box (and the derivative terms), saturating or not, stable or not
    /// within the record, both paths give the same error record. Not bit for bit: the full
    /// plant composes four substeps a tick, the linear loop one exact tick, so rounding
    /// differs at 1e-15 and a lightly damped or unstable loop (λ → 0, high Kp) carries it on and
    /// grows it: 1e-7 of the step plus 1e-6 of the error's envelope so far is far below anything a cost or a plot
    /// can show and far above rounding.
    #[test]
    fn the_linear_loop_agrees_over_the_box(kp in 0.05f64..2.0, ki in 0.0f64..20.0,
        lambda in -1.0f64..-0.01, kd in 0.0f64..0.02, mu in 0.05f64..1.0, axis in 0usize..2, d in proptest::bool::ANY) {
        let m = &linear_models()[axis];
        let p = if d {
            FopidParams::pi_lambda_d_mu(kp, ki, lambda, kd, mu)
        } else {
            FopidParams::pi_lambda(kp, ki, lambda)
        };
        let s = TuneScenario::step_default();
        let lin = LinearLoop::new(m, None, None, None, s.max_excursion_rad()).unwrap();
        let demand = lin.limited_demand(&s.linear_demand().unwrap()).unwrap();
        let mut c = lin.controller(&p).unwrap();
        let mut e = Vec::new();
        let run = lin.run(&mut c, &demand, &mut e);
        let full = full_run(m.axis, m, &p, &s, 1).unwrap();
        prop_assert_eq!(run.diverged, full.diverged);
        prop_assert_eq!(e.len(), full.error.len());
        let step = 10f64.to_radians();
        let envelope = |x: &[f64]| x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        if envelope(&full.error) > 5.0 * step {
            // An unstable loop saturating into its limit cycle: both must see it grow.
            prop_assert!(envelope(&e) > 5.0 * step);
            return Ok(());
        }
        for (k, (a, b)) in e.iter().zip(&full.error).enumerate() {
            prop_assert!((a - b).abs() <= 1e-9 * step, "tick {k}: {a} vs {b}");
        }
        prop_assert_eq!(run.saturated, full.saturated);
    }
}

#[test]
fn the_modal_plant_is_the_dense_one() {
    // The shipped models' poles are distinct: the linear loop runs them in modal form, and
    // that gives the dense rows' record.
    let s = TuneScenario::step_default();
    for m in linear_models() {
        let lin = LinearLoop::new(&m, None, None, None, s.max_excursion_rad()).unwrap();
        assert!(lin.is_modal(), "{}: no modal form", m.axis);
        let dense = lin.dense();
        let demand = lin.limited_demand(&s.linear_demand().unwrap()).unwrap();
        let p = FopidParams::pi_lambda(0.9, 15.0, -0.8);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        lin.run(&mut lin.controller(&p).unwrap(), &demand, &mut a);
        dense.run(&mut dense.controller(&p).unwrap(), &demand, &mut b);
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f64, f64::max);
        assert!(worst < 1e-12, "{}: {worst:e}", m.axis);
    }
}

#[test]
fn the_full_run_is_sims_scenario_with_noise_on() {
    // The shipped model as given (gyro noise, bias, quantization on): the tuner's full run and
    // `sim --scenario step` see the same error, and so the same ITSE.
    for axis in Axis::ALL {
        let model = AxisModel::default_for(axis);
        let p = FopidParams::pi_lambda(0.6, 18.0, -0.95);
        let s = TuneScenario::step_default();
        let full = full_run(axis, &model, &p, &s, 7).unwrap();
        let r = scenario::run(&ScenarioConfig {
            axis,
            model: model.clone(),
            controller: p.clone(),
            scenario: s.to_sim(),
            duration_s: Some(s.duration_s()),
            seed: 7,
        })
        .unwrap();
        let rad = std::f64::consts::PI / 180.0;
        let sim_e: Vec<f64> = r.rows.iter().map(|row| row[3] * rad).collect();
        assert_eq!(sim_e.len(), full.error.len());
        for (k, (a, b)) in full.error.iter().zip(&sim_e).enumerate() {
            // `sim` records deg/s: the round trip through degrees is the only difference.
            assert!(
                (a - b).abs() <= 1e-15 + 1e-12 * a.abs(),
                "{axis} tick {k}: {a} vs {b}"
            );
        }
        let k0 = s.first_scored();
        let t = uniform_times(TS, full.error.len() - k0);
        let itse = PerformanceIndex::Itse
            .evaluate(&t, &full.error[k0..])
            .unwrap();
        let sim_itse = r.step.unwrap().indexes.itse;
        assert!(
            (itse - sim_itse).abs() <= 1e-9 * sim_itse,
            "{axis}: {itse} vs sim {sim_itse}"
        );
    }
}

#[test]
fn grid_margins_agree_with_the_loop_check() {
    let cases = [
        (
            Axis::Traverse,
            FopidParams::pi_lambda(0.6395, 19.6296, -0.9799),
        ),
        (Axis::Traverse, FopidParams::pi(0.6562, 19.998)),
        (Axis::Traverse, FopidParams::pi_lambda(1.2, 5.0, -0.6)),
        (
            Axis::Elevation,
            FopidParams::pi_lambda(0.4141, 14.5674, -0.9481),
        ),
        (
            Axis::Elevation,
            FopidParams::pi_lambda_d_mu(0.5, 10.0, -0.9, 0.005, 0.6),
        ),
    ];
    for (axis, p) in cases {
        let model = AxisModel::default_for(axis);
        let exact = check_speed_loop(&model, &p).unwrap();
        let grid = PlantGrid::new(&model).unwrap();
        let lin = LinearLoop::new(&model.linear(), None, None, None, 1.0).unwrap();
        let g = grid.margins(&lin.controller(&p).unwrap(), Some(100.0));
        eprintln!("{axis} {p:?}\n exact {exact:?}\n grid {g:?}");
        assert_grid_agrees(&g, &exact);
        assert!((g.crossover_hz - exact.crossover_hz).abs() < 0.005 * exact.crossover_hz);
        assert!(g.hf_gain_db.is_finite());
    }
}

fn assert_grid_agrees(
    g: &gimbal_bench::tune::margins::GridMargins,
    exact: &gimbal_bench::sim::loop_check::LoopCheck,
) {
    assert!(
        (g.gain_margin_db - exact.gain_margin_db).abs() < GRID_GM_DB,
        "GM {g:?} {exact:?}"
    );
    assert!(
        (g.phase_margin_deg - exact.phase_margin_deg).abs() < GRID_PM_DEG,
        "PM {g:?} {exact:?}"
    );
    assert!(
        (g.ms - exact.ms).abs() < GRID_MS_REL * exact.ms,
        "Ms {g:?} {exact:?}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, failure_persistence: None, .. ProptestConfig::default() })]
    /// Over a box wider than the thesis's (Kp to 4: lightly damped loops whose sensitivity
    /// peaks sharply at a resonance), the search's grid figures stay within the tolerances the
    /// search keeps from each constraint's edge, wherever the exact check finds the loop stable.
    #[test]
    fn grid_margins_agree_over_the_box(kp in 0.1f64..4.0, ki in 0.0f64..20.0, lambda in -1.0f64..-0.05, axis in 0usize..2) {
        let model = AxisModel::default_for(Axis::ALL[axis]);
        let p = FopidParams::pi_lambda(kp, ki, lambda);
        let exact = check_speed_loop(&model, &p).unwrap();
        prop_assume!(exact.stable && exact.ms < 10.0);
        let grid = PlantGrid::new(&model).unwrap();
        let lin = LinearLoop::new(&model.linear(), None, None, None, 1.0).unwrap();
        let g = grid.margins(&lin.controller(&p).unwrap(), None);
        assert_grid_agrees(&g, &exact);
    }
}
