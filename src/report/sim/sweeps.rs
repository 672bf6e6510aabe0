//! The sweeps of the simulated gimbal's report: the open-loop FRF of the simulated unit and
//! the closed speed loop's, each against what the model says it must be.

use anyhow::Result;
use num_complex::Complex64;

use super::{ClosedLoopFrf, PlantFrf, controller, find, inputs, thesis::Set};
use crate::analysis::frf::estimate_frf;
use crate::analysis::sweep::SweepPlan;
use crate::control::FopidParams;
use crate::control::realization::log_frequencies;
use crate::plant::{Axis, AxisModel};
use crate::sim::axis::TS;
use crate::sim::generator::SweepLoop;
use crate::sim::scenario::{self, Scenario, ScenarioConfig};

/// The linear model without sensor errors and without the cable coupling: its FRF is the
/// model's sampled response exactly (tests/integration/sim_frf.rs checks the same).
fn clean(model: &AxisModel) -> AxisModel {
    let mut m = model.linear().without_sensor_errors();
    m.base_coupling.enabled = false;
    m
}

fn sweep_plan(start: f64, end: f64, step: f64, cycles: u32, settle: u32, amp: f64) -> SweepPlan {
    SweepPlan {
        start_hz: start,
        end_hz: end,
        step_hz: step,
        cycles,
        amplitude: amp,
        settle_cycles: settle,
    }
}

fn db(z: Complex64) -> f64 {
    20.0 * z.norm().log10()
}

/// The open-loop unit FRF of the clean model: 5 and 10 Hz, then 20–140 Hz, each frequency
/// settled for ≥ 7 time constants of the lightest-damped bi-quad.
pub(super) fn plant_frf(model: &AxisModel) -> Result<PlantFrf> {
    let m = clean(model);
    let amp = 0.4 * model.actuator.torque_limit_nm;
    let mut measured = Vec::new();
    for plan in [
        sweep_plan(5.0, 10.0, 5.0, 25, 10, amp),
        sweep_plan(20.0, 140.0, 30.0, 80, 50, amp),
    ] {
        let r = scenario::run(&ScenarioConfig {
            axis: m.axis,
            model: m.clone(),
            controller: FopidParams::default(),
            scenario: Scenario::Sweep {
                plan,
                sweep_loop: SweepLoop::OpenTorque,
            },
            duration_s: None,
            seed: inputs::SEED,
        })?;
        measured.extend(r.frf.unwrap_or_default());
    }
    let (mut worst_db, mut worst_deg) = (0.0f64, 0.0f64);
    for p in &measured {
        let expect =
            m.sampled_frequency_response(2.0 * std::f64::consts::PI * p.f_hz, TS, 0.0, 4000);
        worst_db = worst_db.max((db(p.response()) - db(expect)).abs());
        worst_deg = worst_deg.max((p.response() / expect).arg().to_degrees().abs());
    }
    let model_curve = log_frequencies(1.0, 450.0, 300)
        .into_iter()
        .map(|f| {
            let h = m.sampled_frequency_response(2.0 * std::f64::consts::PI * f, TS, 0.0, 4000);
            (f, db(h), h.arg().to_degrees())
        })
        .collect();
    Ok(PlantFrf {
        axis: model.axis,
        measured,
        model: model_curve,
        worst_db,
        worst_deg,
    })
}

/// The traverse table 6.1 FOC's closed speed loop swept (0.02 rad/s, 10–130 Hz) against
/// G C / (1 + G C), G the sampled plant and C the discrete controller's response.
pub(super) fn closed_loop_frf(model: &AxisModel) -> Result<ClosedLoopFrf> {
    let m = clean(model);
    let params = controller(&find(Set::SimOptimal, "FOC"), Axis::Traverse)?;
    let fopid = crate::control::Fopid::new(params.clone(), TS)?;
    let plan = sweep_plan(10.0, 130.0, 40.0, 60, 40, 0.02);
    let schedule = plan.schedule(TS)?;
    let r = scenario::run(&ScenarioConfig {
        axis: Axis::Traverse,
        model: m.clone(),
        controller: params,
        scenario: Scenario::Sweep {
            plan,
            sweep_loop: SweepLoop::ClosedSpeed,
        },
        duration_s: None,
        seed: inputs::SEED,
    })?;
    let demand: Vec<f64> = r.rows.iter().map(|x| x[1]).collect();
    let gyro: Vec<f64> = r.rows.iter().map(|x| x[2]).collect();
    let closed = estimate_frf(&schedule, &demand, &gyro)?;
    let plant = r.frf.unwrap_or_default();
    let mut out = ClosedLoopFrf {
        worst_db: 0.0,
        worst_deg: 0.0,
        plant_worst_db: 0.0,
        plant_worst_deg: 0.0,
    };
    for (c, g) in closed.iter().zip(&plant) {
        let w = 2.0 * std::f64::consts::PI * c.f_hz;
        let gs = m.sampled_frequency_response(w, TS, 0.0, 4000);
        let cz = fopid.freq_response(w);
        let t = gs * cz / (1.0 + gs * cz);
        out.worst_db = out.worst_db.max((db(c.response()) - db(t)).abs());
        out.worst_deg = out
            .worst_deg
            .max((c.response() / t).arg().to_degrees().abs());
        out.plant_worst_db = out.plant_worst_db.max((db(g.response()) - db(gs)).abs());
        out.plant_worst_deg = out
            .plant_worst_deg
            .max((g.response() / gs).arg().to_degrees().abs());
    }
    Ok(out)
}
