//! The thesis's experiments on the simulated gimbal: the speed steps of tables 6.1/6.2 and
//! 7.4/7.5, stabilization under the table 7.6 base motion, disturbance rejection of tables
//! 6.3/6.4, the plant's FRF against its model, the speed loop's margins and sensitivity, and
//! the realized s^λ against the exact operator.
//!
//! Every figure is computed here, by the same library calls as `gimbal-bench sim` (one
//! [`scenario::run`] per experiment, seed 1), so the report's numbers equal `sim --json`'s.
//! The thesis's published values, which the report prints beside ours, are the reference
//! data of [`thesis`].

use std::path::Path;

use anyhow::{Context, Result, bail};
use num_complex::Complex64;
use rayon::prelude::*;

use crate::analysis::accuracy::stabilization_accuracy;
use crate::analysis::frf::{FrfPoint, estimate_frf};
use crate::analysis::sweep::SweepPlan;
use crate::control::FopidParams;
use crate::control::realization::{TermComparison, compare_terms, log_frequencies};
use crate::control::spec::parse_controller;
use crate::plant::{Axis, AxisModel, BaseMotion, Sine};
use crate::sim::axis::TS;
use crate::sim::generator::SweepLoop;
use crate::sim::loop_check::{LoopCheck, LoopPoint, check_speed_loop, loop_bode};
use crate::sim::scenario::{self, Scenario, ScenarioConfig, StepReport};

/// The thesis's controllers and published figures: reference data, typed in from the thesis
/// (table numbers beside each), never computed.
pub mod thesis {
    /// Which pair of tables a controller comes from.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Set {
        /// Simulation-optimal gains, tables 6.1 (traverse) and 6.2 (elevation).
        SimOptimal,
        /// Hand-tuned hardware gains, tables 7.4 (traverse) and 7.5 (elevation).
        HandTuned,
    }

    /// One controller of the thesis as a `--controller` SPEC per axis. PI^λ by Muir's
    /// recursive Tustin, N = 5, as the thesis used in chapter 6 (and, with unstated order, on
    /// the hardware, 6.3/7.1).
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct Controller {
        pub set: Set,
        /// "FOC" or "IOC".
        pub kind: &'static str,
        /// The table of each axis, e.g. ("6.1", "6.2").
        pub tables: (&'static str, &'static str),
        pub traverse: &'static str,
        pub elevation: &'static str,
    }

    impl Controller {
        /// The SPEC of `axis`.
        pub fn spec(&self, axis: crate::plant::Axis) -> &'static str {
            match axis {
                crate::plant::Axis::Traverse => self.traverse,
                crate::plant::Axis::Elevation => self.elevation,
            }
        }

        /// "table 6.1 FOC" for the traverse, "table 6.2 FOC" for the elevation.
        pub fn label(&self, axis: crate::plant::Axis) -> String {
            let t = match axis {
                crate::plant::Axis::Traverse => self.tables.0,
                crate::plant::Axis::Elevation => self.tables.1,
            };
            format!("table {t} {}", self.kind)
        }

        /// "sim-optimal FOC, tables 6.1/6.2".
        pub fn name(&self) -> String {
            let set = match self.set {
                Set::SimOptimal => "sim-optimal",
                Set::HandTuned => "hand-tuned",
            };
            format!(
                "{set} {}, tables {}/{}",
                self.kind, self.tables.0, self.tables.1
            )
        }
    }

    /// Tables 6.1/6.2 (the GA's optimum of ITSE) and 7.4/7.5 (tuned by hand on the hardware).
    pub const CONTROLLERS: [Controller; 4] = [
        Controller {
            set: Set::SimOptimal,
            kind: "FOC",
            tables: ("6.1", "6.2"),
            traverse: "fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5",
            elevation: "fopid:kp=0.4141,ki=14.5674,lambda=-0.9481,method=muir,order=5",
        },
        Controller {
            set: Set::SimOptimal,
            kind: "IOC",
            tables: ("6.1", "6.2"),
            traverse: "pi:kp=0.6562,ki=19.998",
            elevation: "pi:kp=0.4111,ki=19.9922",
        },
        Controller {
            set: Set::HandTuned,
            kind: "FOC",
            tables: ("7.4", "7.5"),
            traverse: "fopid:kp=0.11,ki=50,lambda=-0.9,method=muir,order=5",
            elevation: "fopid:kp=0.18,ki=40,lambda=-0.9,method=muir,order=5",
        },
        Controller {
            set: Set::HandTuned,
            kind: "IOC",
            tables: ("7.4", "7.5"),
            traverse: "pi:kp=0.12,ki=5",
            elevation: "pi:kp=0.13,ki=30",
        },
    ];

    /// How much more the IOC overshoots than the FOC, % (thesis 6.2, text under figures
    /// 6.1/6.2: "approximately %11.8 more overshoot"; under 6.3/6.4: "%28.3 bigger").
    pub const IOC_EXTRA_OVERSHOOT_PCT: (f64, f64) = (11.8, 28.3);

    /// Table 7.7, measured stabilization accuracy (mrad) under the table 7.6 base motion:
    /// (given disturbance, axis, FOC, IOC).
    pub const STABILIZATION_MRAD: [(&str, crate::plant::Axis, f64, f64); 4] = [
        ("yaw only", crate::plant::Axis::Traverse, 0.402, 0.728),
        ("pitch only", crate::plant::Axis::Elevation, 0.159, 0.473),
        ("all", crate::plant::Axis::Traverse, 0.442, 0.843),
        ("all", crate::plant::Axis::Elevation, 0.147, 0.434),
    ];

    /// One table: (frequency Hz, FOC mrad, IOC mrad) per row.
    pub type DisturbanceTable = [(f64, f64, f64); 5];

    /// Tables 6.3 (traverse) and 6.4 (elevation), simulated disturbance rejection (mrad):
    /// (frequency Hz, FOC, IOC). Both tables are captioned "Elevation Axis" in the thesis; its
    /// text puts 6.3 on the traverse.
    pub const DISTURBANCE_MRAD: [(crate::plant::Axis, DisturbanceTable); 2] = [
        (
            crate::plant::Axis::Traverse,
            [
                (5.0, 0.266, 0.294),
                (10.0, 0.182, 0.186),
                (20.0, 0.130, 0.134),
                (30.0, 0.109, 0.113),
                (40.0, 0.117, 0.118),
            ],
        ),
        (
            crate::plant::Axis::Elevation,
            [
                (5.0, 0.125, 0.146),
                (10.0, 0.082, 0.091),
                (20.0, 0.056, 0.059),
                (30.0, 0.060, 0.062),
                (40.0, 0.126, 0.125),
            ],
        ),
    ];
}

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

/// One simulation to run.
struct Job {
    axis: Axis,
    model: AxisModel,
    controller: FopidParams,
    scenario: Scenario,
    duration_s: Option<f64>,
    decimate: usize,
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

fn run_job(job: &Job) -> Result<Run> {
    let result = scenario::run(&ScenarioConfig {
        axis: job.axis,
        model: job.model.clone(),
        controller: job.controller.clone(),
        scenario: job.scenario.clone(),
        duration_s: job.duration_s,
        seed: inputs::SEED,
    })?;
    let rad = std::f64::consts::PI / 180.0;
    let max = |c: usize| result.rows.iter().fold(0.0f64, |m, r| m.max(r[c].abs()));
    let skip = (inputs::DISTURBANCE_SKIP_S / TS).round() as usize;
    let after_skip_mrad = match job.scenario {
        Scenario::Disturbance { .. } if result.rows.len() > skip + 2 => {
            let g: Vec<f64> = result.rows[skip..].iter().map(|r| r[2] * rad).collect();
            Some(stabilization_accuracy(TS, &g)?.sigma_mrad)
        }
        _ => None,
    };
    Ok(Run {
        step: result.step.clone(),
        stabilization_mrad: result.stabilization_mrad,
        after_skip_mrad,
        max_abs_torque_nm: max(4),
        any_saturated: result.rows.iter().any(|r| r[12] != 0.0),
        max_abs_gyro_deg_s: max(2),
        max_abs_base_deg_s: max(14),
        trace: result
            .rows
            .iter()
            .step_by(job.decimate.max(1))
            .map(|r| [r[0], r[1], r[2], r[14]])
            .collect(),
    })
}

/// The base motion of a `--stewart` preset (as `sim` reads it; an unknown name is the whole
/// table 7.6, the report only names known ones).
fn preset(name: &str) -> BaseMotion {
    BaseMotion::preset(name).unwrap_or_else(BaseMotion::table_7_6)
}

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
fn plant_frf(model: &AxisModel) -> Result<PlantFrf> {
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
fn closed_loop_frf(model: &AxisModel) -> Result<ClosedLoopFrf> {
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

/// Runs every experiment (the simulations on all cores) and gathers the figures.
pub fn run(models: &Models) -> Result<SimReport> {
    let started = std::time::Instant::now();
    let deg = std::f64::consts::PI / 180.0;
    let step = Scenario::Step {
        amplitude: inputs::STEP_DEG_S * deg,
        at_s: inputs::STEP_AT_S,
    };
    let mut jobs: Vec<Job> = Vec::new();
    // Steps: per axis, per controller, default and long record.
    let mut step_keys = Vec::new();
    for axis in Axis::ALL {
        for c in CONTROLLERS {
            for duration_s in [None, Some(inputs::LONG_STEP_S)] {
                step_keys.push((axis, c, jobs.len()));
                jobs.push(Job {
                    axis,
                    model: models.of(axis).clone(),
                    controller: controller(&c, axis)?,
                    scenario: step.clone(),
                    duration_s,
                    decimate: if duration_s.is_none() { 1 } else { 5 },
                });
            }
        }
    }
    let nocable = |axis: Axis| {
        let mut m = models.of(axis).clone();
        m.base_coupling.enabled = false;
        m
    };
    let friction = |axis: Axis| {
        let mut m = models.of(axis).clone();
        m.friction.enabled = true;
        m
    };
    let nocable_step = jobs.len();
    jobs.push(Job {
        axis: Axis::Traverse,
        model: nocable(Axis::Traverse),
        controller: controller(&find(Set::SimOptimal, "FOC"), Axis::Traverse)?,
        scenario: step.clone(),
        duration_s: Some(inputs::LONG_STEP_S),
        decimate: 5,
    });
    // Stabilization, hand-tuned gains: the rows of table 7.7.
    let (foc74, ioc74) = (find(Set::HandTuned, "FOC"), find(Set::HandTuned, "IOC"));
    let mut stab_keys = Vec::new();
    for (given, axis, _, _) in thesis::STABILIZATION_MRAD {
        let p = given.split_whitespace().next().unwrap_or("all");
        let first = jobs.len();
        for c in [foc74, ioc74] {
            jobs.push(Job {
                axis,
                model: models.of(axis).clone(),
                controller: controller(&c, axis)?,
                scenario: Scenario::Stewart { motion: preset(p) },
                duration_s: None,
                decimate: 10,
            });
        }
        stab_keys.push((given, axis, first));
    }
    let cols = [
        (Axis::Traverse, foc74),
        (Axis::Traverse, ioc74),
        (Axis::Elevation, foc74),
        (Axis::Elevation, ioc74),
    ];
    let mut sens_keys = Vec::new();
    for v in [Variant::RollOnly, Variant::NoCable, Variant::Friction] {
        let first = jobs.len();
        for (axis, c) in cols {
            let (model, p) = match v {
                Variant::RollOnly => (models.of(axis).clone(), "roll"),
                Variant::NoCable => (nocable(axis), "all"),
                Variant::Friction => (friction(axis), "all"),
            };
            jobs.push(Job {
                axis,
                model,
                controller: controller(&c, axis)?,
                scenario: Scenario::Stewart { motion: preset(p) },
                duration_s: None,
                decimate: 10,
            });
        }
        sens_keys.push((v, first));
    }
    // Disturbance rejection, simulation-optimal gains.
    let (foc61, ioc61) = (find(Set::SimOptimal, "FOC"), find(Set::SimOptimal, "IOC"));
    let mut dist_keys = Vec::new();
    for axis in Axis::ALL {
        for f in inputs::DISTURBANCE_HZ {
            let first = jobs.len();
            for c in [foc61, ioc61] {
                let sine = Sine::new(f, inputs::DISTURBANCE_NM);
                sine.validate("disturbance")?;
                jobs.push(Job {
                    axis,
                    model: models.of(axis).clone(),
                    controller: controller(&c, axis)?,
                    scenario: Scenario::Disturbance { sines: vec![sine] },
                    duration_s: None,
                    decimate: 5,
                });
            }
            dist_keys.push((axis, f, first));
        }
    }
    // Two open-loop sweeps per axis and one closed-loop sweep beside the jobs.
    let runs_total = jobs.len() + 2 * Axis::ALL.len() + 1;
    let simulated_s: f64 = jobs
        .iter()
        .map(|j| {
            j.duration_s
                .map_or_else(|| j.scenario.default_duration(), Ok)
        })
        .sum::<crate::error::Result<f64>>()?;
    // The sweeps run beside the scenario runs (they are the longest single jobs).
    let ((runs, frfs), closed) = rayon::join(
        || {
            rayon::join(
                || jobs.par_iter().map(run_job).collect::<Result<Vec<Run>>>(),
                || {
                    Axis::ALL
                        .par_iter()
                        .map(|&a| plant_frf(models.of(a)))
                        .collect::<Result<Vec<PlantFrf>>>()
                },
            )
        },
        || closed_loop_frf(models.of(Axis::Traverse)),
    );
    let (runs, plant_frf, closed_loop_frf) = (runs?, frfs?, closed?);
    let steps = step_keys
        .chunks(2)
        .map(|pair| {
            let (axis, c, i) = pair[0];
            StepRow {
                axis,
                controller: c,
                default_record: runs[i].clone(),
                long_record: runs[pair[1].2].clone(),
            }
        })
        .collect();
    let stabilization = stab_keys
        .into_iter()
        .map(|(g, a, i)| (g, a, runs[i].clone(), runs[i + 1].clone()))
        .collect();
    let sensitivity = sens_keys
        .into_iter()
        .map(|(what, i)| Sensitivity {
            what,
            runs: [
                runs[i].clone(),
                runs[i + 1].clone(),
                runs[i + 2].clone(),
                runs[i + 3].clone(),
            ],
        })
        .collect();
    let disturbance = dist_keys
        .into_iter()
        .map(|(a, f, i)| (a, f, runs[i].clone(), runs[i + 1].clone()))
        .collect();
    // The loops: every controller on its axis.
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
    let gap = |spec: &str| -> Result<f64> {
        let p = parse_controller(spec)?;
        let t = compare_terms(&p, TS, &[0.1], (0.05, 0.2))?;
        let pt = t
            .first()
            .and_then(|t| t.points.first())
            .context("no comparison point")?;
        Ok(pt.realized_db - pt.exact_db)
    };
    let muir_gap_db_at_0_1_hz = (gap(foc61.traverse)?, gap(foc74.traverse)?);
    Ok(SimReport {
        models: models.clone(),
        steps,
        nocable_long_step: runs[nocable_step].clone(),
        stabilization,
        sensitivity,
        disturbance,
        plant_frf,
        closed_loop_frf,
        loops,
        realization,
        muir_gap_db_at_0_1_hz,
        runs: runs_total,
        wall_s: started.elapsed().as_secs_f64(),
        simulated_s,
    })
}
