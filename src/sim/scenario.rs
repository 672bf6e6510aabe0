//! Headless scenarios on the simulated servo unit — speed step, frequency sweep (stepped sine or
//! multisine), torque disturbance, Stewart-platform base motion, video tracking — each
//! recording every signal at 1 kHz and measuring what the thesis measured. The `sim` CLI subcommand and the tests call
//! these; the GUI runs the same unit live.

use std::sync::Arc;

use serde::Serialize;

use crate::analysis::accuracy::{stabilization_accuracy, tracking_accuracy};
use crate::analysis::frf::{FrfPoint, estimate_frf};
use crate::analysis::indexes::{PerformanceIndexes, performance_indexes_uniform};
use crate::analysis::multisine::{MultisinePlan, MultisineSummary};
use crate::analysis::multisine_frf::estimate_multisine_frf;
use crate::analysis::step::{StepMetrics, step_metrics};
use crate::analysis::sweep::SweepPlan;
use crate::control::FopidParams;
use crate::error::{Error, Result, check_positive};
use crate::plant::{Axis, AxisModel, BaseMotion, Sine};
use crate::shaping::Shaping;
use crate::sim::axis::{AxisSignals, Mode, TS};
use crate::sim::clock::{Clock, Pacing};
use crate::sim::generator::{Generator, SweepLoop};
use crate::sim::trajectory::LosTrajectory;
use crate::sim::unit::{ServoUnit, UnitConfig};

/// What to do.
#[derive(Debug, Clone)]
pub enum Scenario {
    /// A speed step of `amplitude` (rad/s) at `at_s`, speed loop closed.
    Step { amplitude: f64, at_s: f64 },
    /// A stepped-sine sweep (open torque loop, or closed speed loop).
    Sweep {
        plan: SweepPlan,
        sweep_loop: SweepLoop,
    },
    /// A periodic multisine on a sweep's grid (open torque loop, or closed speed loop); its FRF
    /// has the stepped sine's shape.
    Multisine {
        plan: MultisinePlan,
        sweep_loop: SweepLoop,
    },
    /// Zero speed demand under torque-disturbance sines.
    Disturbance { sines: Vec<Sine> },
    /// Zero speed demand (stabilization) under base motion.
    Stewart { motion: BaseMotion },
    /// Both axes track a target trajectory through the video tracker.
    Track {
        trajectory: Arc<LosTrajectory>,
        with_base_motion: Option<BaseMotion>,
    },
}

impl Scenario {
    /// Default duration (s) when none is given.
    pub fn default_duration(&self) -> Result<f64> {
        Ok(match self {
            Scenario::Step { at_s, .. } => at_s + 1.5,
            Scenario::Sweep { plan, .. } => plan.duration_s()? + 0.1,
            Scenario::Multisine { plan, .. } => plan.duration_s()? + 0.1,
            Scenario::Disturbance { .. } => 5.0,
            Scenario::Stewart { .. } => 20.0,
            Scenario::Track { trajectory, .. } => trajectory.duration_s(),
        })
    }
}

/// A scenario run's settings.
#[derive(Debug, Clone)]
pub struct ScenarioConfig {
    pub axis: Axis,
    /// Model of the axis under test (the other axis uses its default and stays off unless
    /// tracking).
    pub model: AxisModel,
    pub controller: FopidParams,
    pub scenario: Scenario,
    pub duration_s: Option<f64>,
    pub seed: u64,
}

/// Columns of the recorded table: name and unit (as the CSV header shows them).
pub const COLUMNS: [(&str, &str); 17] = [
    ("time", "s"),
    ("speed_demand", "deg/s"),
    ("gyro_rate", "deg/s"),
    ("speed_error", "deg/s"),
    ("torque_command", "Nm"),
    ("torque_feedback", "Nm"),
    ("encoder_position", "deg"),
    ("position_demand", "deg"),
    ("boresight_error", "mrad"),
    ("p_term", "Nm"),
    ("i_term", "Nm"),
    ("d_term", "Nm"),
    ("saturated", "0/1"),
    ("true_rate", "deg/s"),
    ("base_rate", "deg/s"),
    ("sweep_freq", "Hz"),
    ("sweep_value", "Nm or deg/s"),
];

/// Step-response figures.
#[derive(Debug, Clone, Serialize)]
pub struct StepReport {
    pub amplitude_deg_s: f64,
    pub metrics: StepMetrics,
    pub indexes: PerformanceIndexes,
    /// Whether the response stayed bounded and settled (no sustained oscillation).
    pub stable: bool,
}

/// The outcome of a run.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioResult {
    pub real_time_factor: f64,
    pub simulated_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step: Option<StepReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frf: Option<Vec<FrfPoint>>,
    /// The multisine's design (period, lines, line amplitude, crest factor), beside its `frf`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub multisine: Option<MultisineSummary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stabilization_mrad: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracking_mrad: Option<f64>,
    /// The recorded rows (SI converted to the units of [`COLUMNS`]).
    #[serde(skip)]
    pub rows: Vec<[f64; 17]>,
}

fn row(t: f64, s: &AxisSignals) -> [f64; 17] {
    let d = 180.0 / std::f64::consts::PI;
    [
        t,
        s.speed_demand * d,
        s.gyro_rate * d,
        s.speed_error * d,
        s.torque_command,
        s.torque_feedback,
        s.encoder_position * d,
        s.position_demand * d,
        s.boresight_error * 1e3,
        s.p_term,
        s.i_term,
        s.d_term,
        if s.saturated { 1.0 } else { 0.0 },
        s.true_rate * d,
        s.base_rate * d,
        s.sweep_freq_hz,
        s.sweep_value,
    ]
}

/// Longest run [`run`] accepts, s.
pub const MAX_DURATION_S: f64 = 3600.0;

/// Runs a scenario as fast as possible.
pub fn run(config: &ScenarioConfig) -> Result<ScenarioResult> {
    run_shaped(config, &Shaping::none())
}

/// [`run`] with the loop-shaping filters and observer of `shaping` on the axis under test.
pub fn run_shaped(config: &ScenarioConfig, shaping: &Shaping) -> Result<ScenarioResult> {
    let duration = match config.duration_s {
        Some(d) => check_positive("duration", d)?,
        None => config.scenario.default_duration()?,
    };
    // Every tick is recorded (17 values, 136 bytes): an hour is about 0.5 GB of rows.
    if duration > MAX_DURATION_S {
        return Err(Error::param(
            "duration",
            duration,
            format!("at most {MAX_DURATION_S} s (every 1 ms tick is recorded)"),
        ));
    }
    let mut unit_cfg = UnitConfig::thesis_defaults(config.seed)?;
    match config.axis {
        Axis::Traverse => {
            unit_cfg.traverse = config.model.clone();
            unit_cfg.traverse_controller = config.controller.clone();
        }
        Axis::Elevation => {
            unit_cfg.elevation = config.model.clone();
            unit_cfg.elevation_controller = config.controller.clone();
        }
    }
    let mut unit = ServoUnit::new(unit_cfg)?;
    let axis = config.axis;
    unit.set_shaping(axis, shaping)?;
    let mut sweep_schedule = None;
    let mut multisine_schedule = None;
    match &config.scenario {
        Scenario::Step { .. } => unit.set_mode(axis, Mode::Speed)?,
        Scenario::Sweep { plan, sweep_loop } => {
            unit.start_sweep(axis, plan, *sweep_loop)?;
            sweep_schedule = Some(plan.schedule(TS)?);
        }
        Scenario::Multisine { plan, sweep_loop } => {
            unit.start_multisine(axis, plan, *sweep_loop)?;
            multisine_schedule = Some(plan.schedule(TS)?);
        }
        Scenario::Disturbance { sines } => {
            unit.set_mode(axis, Mode::Speed)?;
            unit.set_torque_disturbance(axis, sines)?;
        }
        Scenario::Stewart { motion } => {
            unit.set_mode(axis, Mode::Speed)?;
            unit.set_base_motion(motion)?;
        }
        Scenario::Track {
            trajectory,
            with_base_motion,
        } => {
            if let Some(m) = with_base_motion {
                unit.set_base_motion(m)?;
            }
            unit.start_tracking(trajectory.clone());
            unit.set_mode(Axis::Traverse, Mode::Track)?;
            unit.set_mode(Axis::Elevation, Mode::Track)?;
        }
    }
    let n = (duration / TS).round() as usize;
    let mut rows = Vec::with_capacity(n);
    let mut clock = Clock::new(Pacing::AsFastAsPossible, TS);
    for k in 0..n {
        if let Scenario::Step { amplitude, at_s } = config.scenario
            && k == (at_s / TS).round() as usize
        {
            unit.set_generator(axis, Some(Generator::Step { amplitude }))?;
        }
        unit.tick();
        clock.wait_tick();
        rows.push(row(k as f64 * TS, unit.axis(axis).signals()));
    }
    let rtf = clock.real_time_factor();
    let col = |c: usize| -> Vec<f64> { rows.iter().map(|r| r[c]).collect() };
    let rad = std::f64::consts::PI / 180.0;
    let mut result = ScenarioResult {
        real_time_factor: rtf,
        simulated_s: n as f64 * TS,
        step: None,
        frf: None,
        multisine: None,
        stabilization_mrad: None,
        tracking_mrad: None,
        rows: Vec::new(),
    };
    match &config.scenario {
        Scenario::Step { amplitude, at_s } => {
            let k0 = (at_s / TS).round() as usize;
            let t: Vec<f64> = rows[k0..].iter().map(|r| r[0]).collect();
            let y: Vec<f64> = rows[k0..].iter().map(|r| r[2] * rad).collect();
            let e: Vec<f64> = rows[k0..].iter().map(|r| r[3] * rad).collect();
            let metrics = step_metrics(&t, &y, *amplitude, *at_s)?;
            let indexes = performance_indexes_uniform(TS, &e)?;
            let tail = &y[y.len() * 3 / 4..];
            let swing = tail.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
                - tail.iter().cloned().fold(f64::INFINITY, f64::min);
            let stable = y.iter().all(|v| v.is_finite())
                && metrics.settling_time_s.is_some()
                && swing < 0.1 * amplitude.abs();
            result.step = Some(StepReport {
                amplitude_deg_s: amplitude / rad,
                metrics,
                indexes,
                stable,
            });
        }
        Scenario::Sweep { .. } => {
            let schedule =
                sweep_schedule.ok_or_else(|| Error::Other("sweep schedule missing".into()))?;
            let u = col(4);
            let y: Vec<f64> = col(2).iter().map(|v| v * rad).collect();
            result.frf = Some(estimate_frf(&schedule, &u, &y)?);
        }
        Scenario::Multisine { .. } => {
            let schedule = multisine_schedule
                .ok_or_else(|| Error::Other("multisine schedule missing".into()))?;
            let u = col(4);
            let y: Vec<f64> = col(2).iter().map(|v| v * rad).collect();
            result.frf = Some(estimate_multisine_frf(&schedule, &u, &y)?.points);
            result.multisine = Some(schedule.summary());
        }
        Scenario::Disturbance { .. } | Scenario::Stewart { .. } => {
            let g: Vec<f64> = col(2).iter().map(|v| v * rad).collect();
            result.stabilization_mrad = Some(stabilization_accuracy(TS, &g)?.sigma_mrad);
        }
        Scenario::Track { .. } => {
            let e: Vec<f64> = col(8).iter().map(|v| v / 1e3).collect();
            // Skip the first second: acquisition transient.
            let skip = (1.0 / TS) as usize;
            result.tracking_mrad = Some(tracking_accuracy(e.get(skip..).unwrap_or(&e))?.sigma_mrad);
        }
    }
    result.rows = rows;
    Ok(result)
}

/// The CSV text of a result: a header of `name [unit]`, then one row per tick.
pub fn to_csv(result: &ScenarioResult) -> String {
    let mut out = Vec::with_capacity(result.rows.len() * 280);
    // Writing into a Vec cannot fail, and the text is ASCII.
    let _ = write_csv(result, &mut out);
    String::from_utf8(out).unwrap_or_default()
}

/// Writes the CSV of a result (as [`to_csv`]) to `w`, row by row, without building the text
/// in memory.
pub fn write_csv<W: std::io::Write>(result: &ScenarioResult, w: &mut W) -> std::io::Result<()> {
    let header: Vec<String> = COLUMNS.iter().map(|(n, u)| format!("{n} [{u}]")).collect();
    writeln!(w, "{}", header.join(","))?;
    for r in &result.rows {
        for (i, v) in r.iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            write!(w, "{v:.9e}")?;
        }
        w.write_all(b"\n")?;
    }
    Ok(())
}
