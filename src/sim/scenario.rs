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
use crate::error::{Error, Num, Result, check_positive};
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

    /// The scenario's name as `sim --scenario` spells it (a multisine is `sweep`).
    pub fn name(&self) -> &'static str {
        match self {
            Scenario::Step { .. } => "step",
            Scenario::Sweep { .. } | Scenario::Multisine { .. } => "sweep",
            Scenario::Disturbance { .. } => "disturbance",
            Scenario::Stewart { .. } => "stewart",
            Scenario::Track { .. } => "track",
        }
    }

    /// The shortest duration (s) whose figures mean what they say, and what it holds: the
    /// step and 0.1 s of its response, the whole sweep or multisine (a shorter run measured
    /// only its first frequencies), the first second of tracking (skipped: acquisition) and
    /// 0.1 s more, 0.1 s of stabilization.
    pub fn min_duration(&self) -> Result<(f64, String)> {
        Ok(match self {
            Scenario::Step { at_s, .. } => (
                at_s + MIN_RESPONSE_S,
                format!(
                    "the step at {} s and {MIN_RESPONSE_S} s of its response",
                    Num(*at_s)
                ),
            ),
            Scenario::Sweep { plan, .. } => (
                plan.duration_s()?,
                "the whole sweep plan (a shorter run measures only its first frequencies)".into(),
            ),
            Scenario::Multisine { plan, .. } => (
                plan.duration_s()?,
                "the whole multisine (its transient and analysed periods)".into(),
            ),
            Scenario::Disturbance { .. } | Scenario::Stewart { .. } => (
                MIN_RESPONSE_S,
                format!("{MIN_RESPONSE_S} s of stabilization to measure"),
            ),
            Scenario::Track { .. } => (
                TRACK_SKIP_S + MIN_RESPONSE_S,
                format!(
                    "the first {TRACK_SKIP_S} s, skipped (acquisition), and {MIN_RESPONSE_S} s of \
                     tracking error to measure"
                ),
            ),
        })
    }

    /// `duration` if the scenario's figures can be measured in it ([`Scenario::min_duration`],
    /// at most [`MAX_DURATION_S`]); the error names `duration` (the CLI: `--duration`).
    pub fn check_duration(&self, duration: f64) -> Result<f64> {
        check_positive("duration", duration)?;
        // Every tick is recorded (17 values, 136 bytes): an hour is about 0.5 GB of rows.
        if duration > MAX_DURATION_S {
            return Err(Error::param(
                "duration",
                duration,
                format!("at most {MAX_DURATION_S} s (every 1 ms tick is recorded)"),
            ));
        }
        let (min, why) = self.min_duration()?;
        // Whole ticks: the run is round(duration / 1 ms) ticks long.
        if (duration / TS).round() < (min / TS - 1e-6).ceil() {
            return Err(Error::param(
                "duration",
                duration,
                format!(
                    "at least {} s for --scenario {}: {why}",
                    Num((min / TS - 1e-6).ceil() / (1.0 / TS)),
                    self.name()
                ),
            ));
        }
        Ok(duration)
    }
}

/// Shortest response a scenario's figures are measured over, s.
pub const MIN_RESPONSE_S: f64 = 0.1;

/// The first second of `track` is acquisition: the tracking error is measured after it.
pub const TRACK_SKIP_S: f64 = 1.0;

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
    /// What makes a figure above mean less than it says (a clipped sweep, a step the loop did
    /// not follow, a record shorter than the base motion's period); absent when none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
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
        Some(d) => d,
        None => config.scenario.default_duration()?,
    };
    let duration = config.scenario.check_duration(duration)?;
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
    // The sine of a closed-loop excitation is a speed (rad/s): its column is in deg/s, as the
    // header says (it was written in rad/s).
    let speed_sine = matches!(
        config.scenario,
        Scenario::Sweep {
            sweep_loop: SweepLoop::ClosedSpeed,
            ..
        } | Scenario::Multisine {
            sweep_loop: SweepLoop::ClosedSpeed,
            ..
        }
    );
    for k in 0..n {
        if let Scenario::Step { amplitude, at_s } = config.scenario
            && k == (at_s / TS).round() as usize
        {
            unit.set_generator(axis, Some(Generator::Step { amplitude }))?;
        }
        unit.tick();
        clock.wait_tick();
        let mut r = row(k as f64 * TS, unit.axis(axis).signals());
        if speed_sine {
            r[16] *= 180.0 / std::f64::consts::PI;
        }
        rows.push(r);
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
        warnings: Vec::new(),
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
            // The metrics are relative to the response's own final value: a loop that never
            // moved (kp = 0) "settles" at once. Say so.
            let reached = (metrics.peak_value - metrics.initial_value) / amplitude;
            if reached.is_nan() || reached < 0.5 {
                result.warnings.push(format!(
                    "the gyro rate reached at most {:.1} % of the step: the loop did not follow \
                     it, so these figures describe no step response",
                    100.0 * reached.max(0.0)
                ));
            }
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
            result
                .warnings
                .extend(clipping(&rows, config, schedule.total_samples() as usize));
        }
        Scenario::Multisine { .. } => {
            let schedule = multisine_schedule
                .ok_or_else(|| Error::Other("multisine schedule missing".into()))?;
            let u = col(4);
            let y: Vec<f64> = col(2).iter().map(|v| v * rad).collect();
            result.frf = Some(estimate_multisine_frf(&schedule, &u, &y)?.points);
            result.multisine = Some(schedule.summary());
            result
                .warnings
                .extend(clipping(&rows, config, schedule.total_samples() as usize));
        }
        Scenario::Disturbance { .. } | Scenario::Stewart { .. } => {
            let g: Vec<f64> = col(2).iter().map(|v| v * rad).collect();
            result.stabilization_mrad = Some(stabilization_accuracy(TS, &g)?.sigma_mrad);
            let slowest = match &config.scenario {
                Scenario::Disturbance { sines } => sines
                    .iter()
                    .map(|s| s.freq_hz)
                    .filter(|f| *f > 0.0)
                    .fold(f64::INFINITY, f64::min),
                Scenario::Stewart { motion } => {
                    // What the axis sees (docs/cli/sim.md): the traverse the yaw rate, the
                    // elevation the pitch rate and roll × sin ψ.
                    let seen: Vec<&Sine> = match config.axis {
                        Axis::Traverse => vec![&motion.yaw],
                        Axis::Elevation if motion.traverse_angle_rad.sin() != 0.0 => {
                            vec![&motion.pitch, &motion.roll]
                        }
                        Axis::Elevation => vec![&motion.pitch],
                    };
                    seen.iter()
                        .filter(|s| s.amplitude != 0.0 && s.freq_hz > 0.0)
                        .map(|s| s.freq_hz)
                        .fold(f64::INFINITY, f64::min)
                }
                _ => f64::INFINITY,
            };
            if slowest.is_finite() && duration * slowest < 1.0 {
                result.warnings.push(format!(
                    "the record ({} s) is shorter than one period of the slowest {} ({} s): \
                     the linear detrend removes much of it, so the figure understates the \
                     stabilization error",
                    Num(duration),
                    if matches!(config.scenario, Scenario::Stewart { .. }) {
                        "base motion"
                    } else {
                        "disturbance"
                    },
                    Num(1.0 / slowest)
                ));
            }
        }
        Scenario::Track { .. } => {
            let e: Vec<f64> = col(8).iter().map(|v| v / 1e3).collect();
            // Skip the first second: acquisition transient (check_duration keeps 0.1 s more).
            let skip = (TRACK_SKIP_S / TS).round() as usize;
            let measured = e.get(skip..).filter(|m| m.len() >= 2).ok_or_else(|| {
                Error::param(
                    "duration",
                    duration,
                    "more than the first second (acquisition)",
                )
            })?;
            result.tracking_mrad = Some(tracking_accuracy(measured)?.sigma_mrad);
        }
    }
    result.rows = rows;
    Ok(result)
}

/// Warnings for an excitation the loop clipped: torque saturation during its first
/// `samples` ticks (either loop), and in closed loop a speed demand that is not the sine (the
/// speed and acceleration limiters).
fn clipping(rows: &[[f64; 17]], config: &ScenarioConfig, samples: usize) -> Vec<String> {
    let rows = &rows[..samples.min(rows.len())];
    let mut out = Vec::new();
    let saturated = rows.iter().filter(|r| r[12] != 0.0).count();
    if saturated > 0 {
        out.push(format!(
            "the torque command saturated in {saturated} of the excitation's {} samples (torque \
             limit {} Nm): there the FRF is that of a clipped sine, not of the plant",
            rows.len(),
            Num(config.model.actuator.torque_limit_nm)
        ));
    }
    let closed = matches!(
        config.scenario,
        Scenario::Sweep {
            sweep_loop: SweepLoop::ClosedSpeed,
            ..
        } | Scenario::Multisine {
            sweep_loop: SweepLoop::ClosedSpeed,
            ..
        }
    );
    if closed {
        // Columns 1 (speed demand) and 16 (the sine), both deg/s here.
        let limited = rows
            .iter()
            .filter(|r| (r[1] - r[16]).abs() > 1e-9 + 1e-6 * r[16].abs())
            .count();
        if limited > 0 {
            out.push(format!(
                "the speed and acceleration limiters changed the speed demand in {limited} of \
                 the excitation's {} samples (keep amplitude · 2π f below the acceleration \
                 limit): there the FRF is that of a clipped sine",
                rows.len()
            ));
        }
    }
    out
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
    let mut t = crate::table::Writer::new(w, "", &header)?;
    for r in &result.rows {
        t.row(r.iter().map(|&v| Some(crate::table::Sci(v, 9))))?;
    }
    t.finish().map(|_| ())
}
