//! The thesis's experiments on the simulated gimbal: the speed steps of tables 6.1/6.2 and
//! 7.4/7.5, stabilization under the table 7.6 base motion, disturbance rejection of tables
//! 6.3/6.4, the plant's FRF against its model, the speed loop's margins and sensitivity, and
//! the realized s^λ against the exact operator.
//!
//! Every figure is computed here, by the same library calls as `gimbal-bench sim` (one
//! [`crate::sim::scenario::run`] per experiment, seed 1), so the report's numbers equal
//! `sim --json`'s. The thesis's published values, which the report prints beside ours, are the
//! reference data of [`thesis`].
//!
//! `plan` lists the scenario runs of every experiment, `sweeps` runs the open- and closed-loop
//! sweeps; [`run`] runs both on all cores and adds the loop checks and the realized terms.

use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::analysis::frf::FrfPoint;
use crate::control::FopidParams;
use crate::control::realization::{TermComparison, compare_terms, log_frequencies};
use crate::control::spec::parse_controller;
use crate::plant::{Axis, AxisModel};
use crate::sim::axis::TS;
use crate::sim::loop_check::{LoopCheck, LoopPoint, check_speed_loop, loop_bode};
use crate::sim::scenario::StepReport;

mod plan;
mod sweeps;
pub mod thesis;

use plan::Plan;

use thesis::{CONTROLLERS, Controller, Set};

/// The experiments' fixed inputs (the thesis does not state them; docs/sim-report.md says why).
pub mod inputs {
    /// Speed step, °/s, at [`STEP_AT_S`].
    pub const STEP_DEG_S: f64 = 10.0;
    pub const STEP_AT_S: f64 = 0.1;
    /// The long record of the step, s.
    pub const LONG_STEP_S: f64 = 6.0;
    /// Disturbance torque amplitude, Nm, and frequencies, Hz (tables 6.3/6.4).
    pub const DISTURBANCE_NM: f64 = 1.0;
    pub const DISTURBANCE_HZ: [f64; 5] = [5.0, 10.0, 20.0, 30.0, 40.0];
    /// The part of a disturbance record left out of the "after" figure (the engagement
    /// transient of a sine switched on at t = 0), s.
    pub const DISTURBANCE_SKIP_S: f64 = 1.0;
    /// The noise seed of every run.
    pub const SEED: u64 = 1;
}

/// The two axis models the experiments run on.
#[derive(Debug, Clone)]
pub struct Models {
    pub traverse: AxisModel,
    pub elevation: AxisModel,
    /// Where they come from: "the shipped models (assets/models/)" or the directory.
    pub source: String,
    /// Whether they are the shipped ones (the report's reading of the figures is written for
    /// those).
    pub shipped: bool,
}

impl Models {
    /// The shipped models.
    pub fn shipped() -> Self {
        Self {
            traverse: AxisModel::default_for(Axis::Traverse),
            elevation: AxisModel::default_for(Axis::Elevation),
            source: "the shipped models (`assets/models/traverse.json`, `elevation.json`)".into(),
            shipped: true,
        }
    }

    /// `dir/traverse.json` and `dir/elevation.json`, each validated and for its axis.
    pub fn load(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            bail!("invalid --model-dir {}: not a directory", dir.display());
        }
        let one = |axis: Axis| -> Result<AxisModel> {
            let path = dir.join(format!("{}.json", axis.name()));
            let m = AxisModel::load(&path).map_err(|e| {
                let msg = e.to_string();
                if msg.contains(&path.display().to_string()) {
                    anyhow::anyhow!("invalid --model-dir: {msg}")
                } else {
                    anyhow::anyhow!("invalid --model-dir: model file {}: {msg}", path.display())
                }
            })?;
            if m.axis != axis {
                bail!(
                    "invalid --model-dir: {} is a model of the {} axis",
                    path.display(),
                    m.axis
                );
            }
            Ok(m)
        };
        let (traverse, elevation) = (one(Axis::Traverse)?, one(Axis::Elevation)?);
        let shipped = traverse == AxisModel::default_for(Axis::Traverse)
            && elevation == AxisModel::default_for(Axis::Elevation);
        Ok(Self {
            traverse,
            elevation,
            source: format!(
                "the models of `{}` (traverse.json, elevation.json)",
                dir.display()
            ),
            shipped,
        })
    }

    pub fn of(&self, axis: Axis) -> &AxisModel {
        match axis {
            Axis::Traverse => &self.traverse,
            Axis::Elevation => &self.elevation,
        }
    }
}

/// A run's figures and the traces the report draws.
#[derive(Debug, Clone)]
pub struct Run {
    pub step: Option<StepReport>,
    pub stabilization_mrad: Option<f64>,
    /// Stabilization accuracy of the record after [`inputs::DISTURBANCE_SKIP_S`].
    pub after_skip_mrad: Option<f64>,
    pub max_abs_torque_nm: f64,
    pub any_saturated: bool,
    pub max_abs_gyro_deg_s: f64,
    pub max_abs_base_deg_s: f64,
    /// (t s, speed demand °/s, gyro °/s, base rate °/s), every `decimate`-th row.
    pub trace: Vec<[f64; 4]>,
}

/// A controller's speed loop on its axis's model.
#[derive(Debug, Clone)]
pub struct LoopFigures {
    pub axis: Axis,
    pub controller: Controller,
    pub check: LoopCheck,
    pub bode: Vec<LoopPoint>,
}

/// The plant's measured FRF against the model's sampled response.
#[derive(Debug, Clone)]
pub struct PlantFrf {
    pub axis: Axis,
    /// The simulated open-loop torque sweep (stepped sine) of the linear model.
    pub measured: Vec<FrfPoint>,
    /// The model's sampled-data response on a dense grid: (Hz, dB, degrees).
    pub model: Vec<(f64, f64, f64)>,
    /// Worst |error| of the measured points against the model, dB and degrees.
    pub worst_db: f64,
    pub worst_deg: f64,
}

/// The closed speed loop measured by a sweep against G C / (1 + G C).
#[derive(Debug, Clone)]
pub struct ClosedLoopFrf {
    pub worst_db: f64,
    pub worst_deg: f64,
    /// The plant measured inside the loop against the sampled plant.
    pub plant_worst_db: f64,
    pub plant_worst_deg: f64,
}

/// A sensitivity run: which change, then the four columns (traverse FOC, IOC, elevation FOC,
/// IOC).
#[derive(Debug, Clone)]
pub struct Sensitivity {
    pub what: Variant,
    pub runs: [Run; 4],
}

/// One change to the stabilization experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// `--stewart roll`: no base motion reaches either axis (ψ = 0).
    RollOnly,
    /// `base_coupling.enabled = false`.
    NoCable,
    /// `friction.enabled = true`.
    Friction,
}

/// Everything the simulated-gimbal report shows.
#[derive(Debug, Clone)]
pub struct SimReport {
    pub models: Models,
    /// [set][kind] → per axis (traverse, elevation): default record, long record.
    pub steps: Vec<StepRow>,
    /// The traverse table 6.1 FOC step (long record) with the cable coupling off.
    pub nocable_long_step: Run,
    /// Table 7.7's rows: (given, axis, FOC run, IOC run).
    pub stabilization: Vec<(&'static str, Axis, Run, Run)>,
    pub sensitivity: Vec<Sensitivity>,
    /// (axis, Hz, FOC run, IOC run) with the table 6.1/6.2 gains.
    pub disturbance: Vec<(Axis, f64, Run, Run)>,
    pub plant_frf: Vec<PlantFrf>,
    pub closed_loop_frf: ClosedLoopFrf,
    pub loops: Vec<LoopFigures>,
    /// The FOCs' integral terms realized at 1 ms against s^λ: (axis, controller, comparison).
    pub realization: Vec<(Axis, Controller, TermComparison)>,
    /// Muir N = 5 of s^λ at 0.1 Hz, realized less exact gain (dB), for the table 6.1 FOC's λ
    /// and for λ = −0.9 (tables 7.4/7.5).
    pub muir_gap_db_at_0_1_hz: (f64, f64),
    /// Simulations run (scenario runs and sweeps).
    pub runs: usize,
    /// Wall time of the runs, s.
    pub wall_s: f64,
    pub simulated_s: f64,
}

/// A controller's step on one axis.
#[derive(Debug, Clone)]
pub struct StepRow {
    pub axis: Axis,
    pub controller: Controller,
    pub default_record: Run,
    pub long_record: Run,
}

impl StepRow {
    /// The long record if `long`, else the default one.
    pub fn record(&self, long: bool) -> &Run {
        if long {
            &self.long_record
        } else {
            &self.default_record
        }
    }
}

fn controller(c: &Controller, axis: Axis) -> Result<FopidParams> {
    parse_controller(c.spec(axis)).with_context(|| format!("controller {}", c.label(axis)))
}

fn find(set: Set, kind: &str) -> Controller {
    // CONTROLLERS holds every (set, kind) pair: the lookup cannot miss.
    *CONTROLLERS
        .iter()
        .find(|c| c.set == set && c.kind == kind)
        .unwrap_or(&CONTROLLERS[0])
}

/// Runs every experiment (the simulations on all cores) and gathers the figures.
pub fn run(models: &Models) -> Result<SimReport> {
    let started = std::time::Instant::now();
    let plan = Plan::new(models)?;
    // Two open-loop sweeps per axis and one closed-loop sweep beside the jobs.
    let runs_total = plan.jobs.len() + 2 * Axis::ALL.len() + 1;
    let simulated_s = plan.simulated_s()?;
    // The sweeps run beside the scenario runs (they are the longest single jobs).
    let ((runs, frfs), closed) = rayon::join(
        || {
            rayon::join(
                || plan.run(),
                || {
                    use rayon::prelude::*;
                    Axis::ALL
                        .par_iter()
                        .map(|&a| sweeps::plant_frf(models.of(a)))
                        .collect::<Result<Vec<PlantFrf>>>()
                },
            )
        },
        || sweeps::closed_loop_frf(models.of(Axis::Traverse)),
    );
    let (runs, plant_frf, closed_loop_frf) = (runs?, frfs?, closed?);
    Ok(SimReport {
        models: models.clone(),
        steps: plan.steps(&runs),
        nocable_long_step: plan.nocable_step(&runs),
        stabilization: plan.stabilization(&runs),
        sensitivity: plan.sensitivity(&runs),
        disturbance: plan.disturbance(&runs),
        plant_frf,
        closed_loop_frf,
        loops: loop_figures(models)?,
        realization: realizations()?,
        muir_gap_db_at_0_1_hz: muir_gaps_at_0_1_hz()?,
        runs: runs_total,
        wall_s: started.elapsed().as_secs_f64(),
        simulated_s,
    })
}

/// Every controller's speed loop on its axis's model: the loop check and the Bode points.
fn loop_figures(models: &Models) -> Result<Vec<LoopFigures>> {
    let grid = log_frequencies(0.1, 499.0, 400);
    let mut loops = Vec::new();
    for axis in Axis::ALL {
        for c in CONTROLLERS {
            let p = controller(&c, axis)?;
            loops.push(LoopFigures {
                axis,
                controller: c,
                check: check_speed_loop(models.of(axis), &p)?,
                bode: loop_bode(models.of(axis), &p, &grid)?,
            });
        }
    }
    Ok(loops)
}

/// Every FOC's integral term realized at 1 ms against the exact s^λ, per axis.
fn realizations() -> Result<Vec<(Axis, Controller, TermComparison)>> {
    let fgrid = log_frequencies(0.01, 499.0, 300);
    let mut realization = Vec::new();
    for axis in Axis::ALL {
        for c in CONTROLLERS.iter().filter(|c| c.kind == "FOC") {
            let p = controller(c, axis)?;
            let cmp = compare_terms(&p, TS, &fgrid, (0.1, 100.0))?;
            if let Some(t) = cmp.into_iter().next() {
                realization.push((axis, *c, t));
            }
        }
    }
    Ok(realization)
}

/// Muir N = 5 of s^λ at 0.1 Hz, realized less exact gain (dB): the traverse table 6.1 FOC's
/// λ, then the table 7.4 FOC's.
fn muir_gaps_at_0_1_hz() -> Result<(f64, f64)> {
    let gap = |spec: &str| -> Result<f64> {
        let p = parse_controller(spec)?;
        let t = compare_terms(&p, TS, &[0.1], (0.05, 0.2))?;
        let pt = t
            .first()
            .and_then(|t| t.points.first())
            .context("no comparison point")?;
        Ok(pt.realized_db - pt.exact_db)
    };
    Ok((
        gap(find(Set::SimOptimal, "FOC").traverse)?,
        gap(find(Set::HandTuned, "FOC").traverse)?,
    ))
}
