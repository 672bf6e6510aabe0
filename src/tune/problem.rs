//! A tuning problem: what is tuned (structure and parameter bounds), on what (the axis model
//! and the scenario), against what (a cost or frequency-domain specifications), under which
//! constraints, and whether robustly over plant variants.

use std::fmt;

use serde::Serialize;

use crate::analysis::PerformanceIndex;
use crate::control::{FopidParams, Form, Structure};
use crate::error::{Error, Result};
use crate::plant::{Axis, AxisModel, BaseMotion, Sine};
use crate::sim::axis::TS;
use crate::sim::scenario::MIN_RESPONSE_S;

use super::specs::Specs;

/// One tunable parameter, by the name the CLI and the JSON use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    Kp,
    Ki,
    Lambda,
    Kd,
    Mu,
    /// The centre frequency (Hz) of the loop shaping's notch number i (from 0), when the
    /// filters are tuned too.
    NotchF(u8),
    /// That notch's depth (dB).
    NotchDepth(u8),
}

impl Param {
    /// The parameter's name: `kp`, `ki`, `lambda`, `kd`, `mu`.
    pub fn name(self) -> &'static str {
        match self {
            Param::Kp => "kp",
            Param::Ki => "ki",
            Param::Lambda => "lambda",
            Param::Kd => "kd",
            Param::Mu => "mu",
            Param::NotchF(i) => {
                ["notch1_f", "notch2_f", "notch3_f", "notch4_f"][(i as usize).min(3)]
            }
            Param::NotchDepth(i) => [
                "notch1_depth",
                "notch2_depth",
                "notch3_depth",
                "notch4_depth",
            ][(i as usize).min(3)],
        }
    }

    /// Whether it is a loop-shaping parameter (not the controller's).
    pub fn is_shaping(self) -> bool {
        matches!(self, Param::NotchF(_) | Param::NotchDepth(_))
    }

    /// The free parameters of a structure, in this order.
    pub fn of(structure: Structure) -> &'static [Param] {
        match structure {
            Structure::Pi => &[Param::Kp, Param::Ki],
            Structure::PiLambda => &[Param::Kp, Param::Ki, Param::Lambda],
            Structure::Pid => &[Param::Kp, Param::Ki, Param::Kd],
            Structure::PiLambdaDmu => &[Param::Kp, Param::Ki, Param::Lambda, Param::Kd, Param::Mu],
        }
    }

    /// Default bounds: the thesis's (5.3.2) for Kp, Ki and λ; for the derivative terms, a range
    /// in which Kd s^μ stays below Kp at the loop's crossover (a few Hz).
    pub fn default_bounds(self) -> (f64, f64) {
        match self {
            Param::Kp => (0.0, 2.0),
            Param::Ki => (0.0, 20.0),
            Param::Lambda => (-1.0, 0.0),
            Param::Kd => (0.0, 0.05),
            Param::Mu => (0.0, 1.0),
            // Set from the notch itself (`ParamBounds::with_notches`).
            Param::NotchF(_) => (1.0, 450.0),
            Param::NotchDepth(_) => (-40.0, -6.0),
        }
    }

    /// What the realization accepts; a bound outside is refused.
    fn allowed(self) -> (f64, f64, &'static str) {
        match self {
            Param::Kp => (0.0, 1e3, "[0, 1000]"),
            Param::Ki => (0.0, 1e4, "[0, 10000]"),
            Param::Lambda => (
                -1.999,
                0.0,
                "[-1.999, 0] (λ is an exponent of s: s^λ, λ < 0)",
            ),
            Param::Kd => (0.0, 10.0, "[0, 10]"),
            Param::Mu => (0.0, 1.999, "[0, 1.999]"),
            Param::NotchF(_) => (
                0.1,
                450.0,
                "Hz in [0.1, 450] (below the servo unit's Nyquist)",
            ),
            Param::NotchDepth(_) => (-80.0, -0.5, "dB in [-80, -0.5]"),
        }
    }
}

impl fmt::Display for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// λ and μ at 0 are no fractional term at all (the realization refuses s^0): a bound at 0 is
/// evaluated this close to it. The PI^λ with λ → 0 is then a proportional gain Kp (1 + Ki).
pub const ORDER_EPS: f64 = 1e-3;

/// The box searched, one (lo, hi) per free parameter of the structure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParamBounds {
    pub params: Vec<Param>,
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl ParamBounds {
    /// The defaults of every free parameter of `structure`.
    pub fn defaults(structure: Structure) -> Self {
        let params = Param::of(structure).to_vec();
        let (lo, hi) = params.iter().map(|p| p.default_bounds()).unzip();
        Self { params, lo, hi }
    }

    /// The defaults plus, for every notch of `shaping`, its centre within ±20 % and its depth
    /// in [−40, −6] dB: the filters tuned with the controller.
    pub fn with_notches(structure: Structure, shaping: &crate::shaping::Shaping) -> Self {
        let mut b = Self::defaults(structure);
        b.add_notches(shaping);
        b
    }

    fn add_notches(&mut self, shaping: &crate::shaping::Shaping) {
        for (i, f) in shaping.filters.iter().enumerate() {
            let i = i as u8;
            if let crate::shaping::FilterSpec::Notch { f_hz, .. } = *f {
                self.params.push(Param::NotchF(i));
                self.lo.push(0.8 * f_hz);
                self.hi.push((1.2 * f_hz).min(450.0));
                self.params.push(Param::NotchDepth(i));
                self.lo.push(-40.0);
                self.hi.push(-6.0);
            }
        }
    }

    /// The defaults with `text` (`kp=0:2,ki=0:20,lambda=-1:0`) applied; a key the structure
    /// does not have, a malformed range or one outside what the realization accepts is refused.
    pub fn parse(structure: Structure, text: &str) -> Result<Self> {
        Self::parse_with(structure, &crate::shaping::Shaping::none(), false, text)
    }

    /// The defaults with each `(parameter, lo, hi)` of `ranges` applied — the typed form of
    /// [`ParamBounds::parse`] (the console builds values, not text), with its checks.
    pub fn with_ranges(structure: Structure, ranges: &[(Param, f64, f64)]) -> Result<Self> {
        let mut b = Self::defaults(structure);
        for &(param, lo, hi) in ranges {
            let i = b.index_of(structure, param.name())?;
            b.lo[i] = lo;
            b.hi[i] = hi;
        }
        b.validate()?;
        Ok(b)
    }

    /// Where the parameter `key` is, or the error naming the structure's parameters.
    fn index_of(&self, structure: Structure, key: &str) -> Result<usize> {
        self.params
            .iter()
            .position(|p| p.name() == key)
            .ok_or_else(|| {
                let names: Vec<&str> = self.params.iter().map(|p| p.name()).collect();
                Error::param(
                    "bounds key",
                    key,
                    format!(
                        "one of {} (the {} structure's parameters)",
                        names.join(", "),
                        structure
                    ),
                )
            })
    }

    /// [`ParamBounds::parse`] over [`ParamBounds::with_notches`] when `tune_filters`.
    pub fn parse_with(
        structure: Structure,
        shaping: &crate::shaping::Shaping,
        tune_filters: bool,
        text: &str,
    ) -> Result<Self> {
        let mut b = Self::defaults(structure);
        if tune_filters {
            b.add_notches(shaping);
        }
        // The keys are checked here: the message names the structure they belong to.
        for (key, range) in crate::error::key_values("bounds", text, ',', "KEY=LO:HI", &[])? {
            let i = b.index_of(structure, key)?;
            let (lo, hi) = range
                .split_once(':')
                .and_then(|(a, b)| {
                    Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?))
                })
                .ok_or_else(|| {
                    Error::param(format!("bounds {key}"), range, "LO:HI, two numbers")
                })?;
            b.lo[i] = lo;
            b.hi[i] = hi;
        }
        b.validate()?;
        Ok(b)
    }

    /// Every bound finite, lo ≤ hi, within what the realization accepts.
    pub fn validate(&self) -> Result<()> {
        for ((p, &lo), &hi) in self.params.iter().zip(&self.lo).zip(&self.hi) {
            let (amin, amax, allowed) = p.allowed();
            for v in [lo, hi] {
                if !(v.is_finite() && v >= amin && v <= amax) {
                    return Err(Error::param(format!("bounds {p}"), v, allowed));
                }
            }
            if lo > hi {
                return Err(Error::param(
                    format!("bounds {p}"),
                    format!("{lo}:{hi}"),
                    "LO ≤ HI",
                ));
            }
        }
        Ok(())
    }

    /// As `kp=0:2,ki=0:20,lambda=-1:0`.
    pub fn to_text(&self) -> String {
        self.params
            .iter()
            .zip(self.lo.iter().zip(&self.hi))
            .map(|(p, (lo, hi))| format!("{p}={lo}:{hi}"))
            .collect::<Vec<_>>()
            .join(",")
    }
}

/// The scenario a candidate is scored on: the `sim` scenarios that have a speed error to score.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TuneScenario {
    /// `sim --scenario step`: a speed step of `amplitude_rad_s` at `at_s`, scored from the step.
    Step {
        amplitude_rad_s: f64,
        at_s: f64,
        duration_s: f64,
    },
    /// `sim --scenario disturbance`: zero demand under torque sines (tables 6.3/6.4), scored
    /// over the whole record.
    Disturbance { sines: Vec<Sine>, duration_s: f64 },
    /// `sim --scenario stewart`: zero demand under base motion (table 7.6), scored over the
    /// whole record.
    Stewart { motion: BaseMotion, duration_s: f64 },
}

impl TuneScenario {
    /// `sim --scenario step` with its defaults: 10 °/s at 0.1 s, 1.6 s in all.
    pub fn step_default() -> Self {
        TuneScenario::Step {
            amplitude_rad_s: 10f64.to_radians(),
            at_s: 0.1,
            duration_s: 1.6,
        }
    }

    /// Ticks simulated.
    pub fn ticks(&self) -> usize {
        (self.duration_s() / TS).round() as usize
    }

    /// Seconds simulated.
    pub fn duration_s(&self) -> f64 {
        match self {
            TuneScenario::Step { duration_s, .. }
            | TuneScenario::Disturbance { duration_s, .. }
            | TuneScenario::Stewart { duration_s, .. } => *duration_s,
        }
    }

    /// The first scored tick.
    pub fn first_scored(&self) -> usize {
        match self {
            TuneScenario::Step { at_s, .. } => (at_s / TS).round() as usize,
            _ => 0,
        }
    }

    /// The scenario as `sim` runs it.
    pub fn to_sim(&self) -> crate::sim::scenario::Scenario {
        use crate::sim::scenario::Scenario;
        match self {
            TuneScenario::Step {
                amplitude_rad_s,
                at_s,
                ..
            } => Scenario::Step {
                amplitude: *amplitude_rad_s,
                at_s: *at_s,
            },
            TuneScenario::Disturbance { sines, .. } => Scenario::Disturbance {
                sines: sines.clone(),
            },
            TuneScenario::Stewart { motion, .. } => Scenario::Stewart { motion: *motion },
        }
    }

    /// Only the step has a deterministic linear response from rest that the linear loop can
    /// run (the disturbances enter at the plant's substeps, the base motion through friction
    /// and the cable): the others always run on the full simulator.
    pub fn linear_demand(&self) -> Option<Vec<f64>> {
        match self {
            TuneScenario::Step {
                amplitude_rad_s,
                at_s,
                ..
            } => {
                let k0 = (at_s / TS).round() as usize;
                Some(
                    (0..self.ticks())
                        .map(|k| if k >= k0 { *amplitude_rad_s } else { 0.0 })
                        .collect(),
                )
            }
            _ => None,
        }
    }

    /// How far the axis can turn from 0 in the scenario, signed, with a margin for overshoot
    /// (rad; ∞ when the scenario has no bound): for the end-stop check of the linear loop.
    pub fn max_excursion_rad(&self) -> f64 {
        match self {
            TuneScenario::Step {
                amplitude_rad_s,
                at_s,
                duration_s,
            } => 1.3 * amplitude_rad_s * (duration_s - at_s),
            _ => f64::INFINITY,
        }
    }

    /// In words, for reports.
    pub fn describe(&self) -> String {
        match self {
            TuneScenario::Step {
                amplitude_rad_s,
                at_s,
                duration_s,
            } => format!(
                "speed step of {} °/s at {at_s} s, {duration_s} s",
                amplitude_rad_s.to_degrees()
            ),
            TuneScenario::Disturbance { sines, duration_s } => format!(
                "zero speed demand under {} Nm torque sine(s) at {} Hz, {duration_s} s",
                sines
                    .iter()
                    .map(|s| s.amplitude.to_string())
                    .collect::<Vec<_>>()
                    .join("/"),
                sines
                    .iter()
                    .map(|s| s.freq_hz.to_string())
                    .collect::<Vec<_>>()
                    .join("/")
            ),
            TuneScenario::Stewart { duration_s, .. } => {
                format!("zero speed demand under the base motion, {duration_s} s")
            }
        }
    }
}

/// What every candidate must satisfy (each switchable); `none()` is the thesis's unconstrained
/// problem.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Constraints {
    /// The closed loop stable (the console's loop check).
    pub stable: bool,
    /// Gain margin at least this (dB).
    pub gm_db: Option<f64>,
    /// Phase margin at least this (degrees).
    pub pm_deg: Option<f64>,
    /// Peak sensitivity at most this.
    pub ms: Option<f64>,
    /// No torque saturation in the scenario.
    pub no_saturation: bool,
    /// The realized controller's gain at and above `hz` at most `db` (dB of Nm per rad/s):
    /// gyro noise into torque.
    pub hf_gain: Option<HfGain>,
}

/// A bound on the controller's high-frequency gain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HfGain {
    pub db: f64,
    pub hz: f64,
}

/// The range of each margin constraint, with what a message says is allowed.
const MARGINS: [(&str, f64, f64, &str); 3] = [
    ("gm", 0.0, 40.0, "dB in [0, 40], or off"),
    ("pm", 0.0, 90.0, "degrees in [0, 90], or off"),
    ("ms", 1.0, 10.0, "a peak in [1, 10], or off"),
];

/// `v` checked against the range of the margin `key` (one of [`MARGINS`]).
fn margin(key: &str, v: f64) -> Result<f64> {
    let (_, lo, hi, allowed) = MARGINS.iter().find(|m| m.0 == key).copied().unwrap_or((
        key,
        f64::NAN,
        f64::NAN,
        "a known margin",
    ));
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(Error::param(format!("constraints {key}"), v, allowed))
    }
}

impl Default for Constraints {
    /// The console's GREEN (stable, GM ≥ 6 dB, PM ≥ 40°, Ms ≤ 2), no saturation, and
    /// |C| ≤ 20 dB (10 Nm per rad/s) from 100 Hz: the thesis's gyro noise of 1e-5 rad/s/√Hz
    /// over the 500 Hz band becomes about 2 mNm rms of torque at that gain.
    fn default() -> Self {
        Self {
            stable: true,
            gm_db: Some(6.0),
            pm_deg: Some(40.0),
            ms: Some(2.0),
            no_saturation: true,
            hf_gain: Some(HfGain {
                db: 20.0,
                hz: 100.0,
            }),
        }
    }
}

impl Constraints {
    /// No constraint at all.
    pub fn none() -> Self {
        Self {
            stable: false,
            gm_db: None,
            pm_deg: None,
            ms: None,
            no_saturation: false,
            hf_gain: None,
        }
    }

    /// Whether any frequency-domain figure is needed.
    pub fn needs_margins(&self) -> bool {
        self.gm_db.is_some() || self.pm_deg.is_some() || self.ms.is_some()
    }

    /// The defaults with the margins set: GM at least `gm_db` (dB, in [0, 40]), PM at least
    /// `pm_deg` (degrees, in [0, 90]), Ms at most `ms` (in [1, 10]) — the typed form of
    /// `gm=…,pm=…,ms=…` in [`Constraints::parse`], with its ranges.
    pub fn margins(gm_db: f64, pm_deg: f64, ms: f64) -> Result<Self> {
        Ok(Self {
            gm_db: Some(margin("gm", gm_db)?),
            pm_deg: Some(margin("pm", pm_deg)?),
            ms: Some(margin("ms", ms)?),
            ..Self::default()
        })
    }

    /// `default`, `none`, or KEY=VALUE pairs over the defaults' switches:
    /// `gm=6,pm=40,ms=2,stable=on,saturation=off,hf=20@100` (a key given `off` drops it).
    pub fn parse(text: &str) -> Result<Self> {
        match text.trim() {
            "default" | "" => return Ok(Self::default()),
            "none" => return Ok(Self::none()),
            _ => {}
        }
        let mut c = Self::default();
        const KEYS: [&str; 6] = ["gm", "pm", "ms", "stable", "saturation", "hf"];
        for (k, v) in crate::error::key_values(
            "constraints",
            text,
            ',',
            "default, none, or KEY=VALUE",
            &KEYS,
        )? {
            let off = v == "off";
            // The typed constructor's ranges ([`Constraints::margins`]); text that is no
            // number is refused with the same words.
            let margin_of = |key: &str| -> Result<f64> {
                let allowed = MARGINS.iter().find(|m| m.0 == key).map_or("", |m| m.3);
                let x = v
                    .parse::<f64>()
                    .map_err(|_| Error::param(format!("constraints {k}"), v, allowed))?;
                margin(key, x)
            };
            match k {
                "gm" => c.gm_db = if off { None } else { Some(margin_of("gm")?) },
                "pm" => c.pm_deg = if off { None } else { Some(margin_of("pm")?) },
                "ms" => c.ms = if off { None } else { Some(margin_of("ms")?) },
                "stable" | "saturation" => {
                    let on = match v {
                        "on" => true,
                        "off" => false,
                        _ => return Err(Error::param(format!("constraints {k}"), v, "on or off")),
                    };
                    if k == "stable" {
                        c.stable = on;
                    } else {
                        c.no_saturation = on;
                    }
                }
                "hf" => {
                    c.hf_gain = if off {
                        None
                    } else {
                        let (db, hz) = v
                            .split_once('@')
                            .and_then(|(a, b)| {
                                Some((a.parse::<f64>().ok()?, b.parse::<f64>().ok()?))
                            })
                            .filter(|(db, hz)| {
                                db.is_finite() && hz.is_finite() && *hz > 0.0 && *hz < 500.0
                            })
                            .ok_or_else(|| {
                                Error::param(
                                    "constraints hf",
                                    v,
                                    "DB@HZ (e.g. 20@100, HZ in (0, 500)), or off",
                                )
                            })?;
                        Some(HfGain { db, hz })
                    }
                }
                _ => {
                    return Err(Error::param(
                        "constraints key",
                        k,
                        format!("one of {}", KEYS.join(", ")),
                    ));
                }
            }
        }
        Ok(c)
    }
}

/// How the costs over plant variants combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RobustMode {
    Worst,
    Mean,
}

impl std::str::FromStr for RobustMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "worst" => Ok(RobustMode::Worst),
            "mean" => Ok(RobustMode::Mean),
            _ => Err(Error::param("robust", s, "worst or mean")),
        }
    }
}

/// What is minimised.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Objective {
    /// A performance index of the scenario's speed error (`analysis::indexes`).
    Cost { index: PerformanceIndex },
    /// The frequency-domain specifications' error (0 when all hold).
    Specs { specs: Specs },
}

/// A whole tuning problem.
#[derive(Debug, Clone)]
pub struct Problem {
    pub axis: Axis,
    pub model: AxisModel,
    /// Where the model came from (a file name, or "shipped traverse model").
    pub model_name: String,
    pub scenario: TuneScenario,
    pub structure: Structure,
    /// The realization and everything besides the tuned gains and orders (method, order,
    /// band, rule, discretization, anti-windup, derivative filter): the controller the
    /// servo unit will run.
    pub template: FopidParams,
    pub objective: Objective,
    pub bounds: ParamBounds,
    pub constraints: Constraints,
    pub robust: Option<RobustMode>,
    /// Noise seed of the full simulator's runs (as `sim --seed`).
    pub seed: u64,
    /// Loop-shaping filters and observer in the loop while tuning (fixed; `shaping`).
    pub shaping: crate::shaping::Shaping,
}

impl Problem {
    /// The thesis's problem on `axis`'s shipped model: PI^λ, Muir N = 5, ITSE of the `sim` step,
    /// the thesis's bounds, default constraints.
    pub fn thesis(axis: Axis) -> Self {
        Self {
            axis,
            model: AxisModel::default_for(axis),
            model_name: format!("shipped {axis} model"),
            scenario: TuneScenario::step_default(),
            structure: Structure::PiLambda,
            template: FopidParams::default(),
            objective: Objective::Cost {
                index: PerformanceIndex::Itse,
            },
            bounds: ParamBounds::defaults(Structure::PiLambda),
            constraints: Constraints::default(),
            robust: None,
            seed: 1,
            shaping: crate::shaping::Shaping::none(),
        }
    }

    /// Checks the parts against each other.
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        if self.model.axis != self.axis {
            return Err(Error::param(
                "model.axis",
                self.model.axis,
                format!("the tuned axis, {}", self.axis),
            ));
        }
        self.bounds.validate()?;
        let controller_params: Vec<Param> = self
            .bounds
            .params
            .iter()
            .copied()
            .filter(|p| !p.is_shaping())
            .collect();
        if controller_params != Param::of(self.structure) {
            return Err(Error::param(
                "bounds",
                self.bounds.to_text(),
                format!(
                    "one range for each of {}",
                    Param::of(self.structure)
                        .iter()
                        .map(|p| p.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
        let d = self.scenario.duration_s();
        if !(d.is_finite() && (0.2..=60.0).contains(&d)) {
            return Err(Error::param("scenario duration", d, "[0.2, 60] s"));
        }
        if let TuneScenario::Step { at_s, .. } = self.scenario
            && !(at_s >= 0.0 && at_s + MIN_RESPONSE_S <= d + 1e-9)
        {
            // The step's time is fixed (0.1 s): the duration is what to change.
            return Err(Error::param(
                "duration",
                d,
                format!(
                    "at least {} s: the step at {} s and {MIN_RESPONSE_S} s of its response",
                    crate::error::Num(at_s.max(0.0) + MIN_RESPONSE_S),
                    crate::error::Num(at_s)
                ),
            ));
        }
        if let Objective::Specs { specs } = &self.objective {
            specs.validate()?;
        }
        self.shaping.validate(TS)?;
        // The template must realize with mid-box values.
        let mid: Vec<f64> = self
            .bounds
            .lo
            .iter()
            .zip(&self.bounds.hi)
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        self.params_at(&mid)?;
        Ok(())
    }

    /// The controller at the point `x` of the box (in the order of `bounds.params`), in the
    /// tuning form `Kp [1 + Ki s^λ] + Kd s^μ` of the thesis's tables.
    pub fn params_at(&self, x: &[f64]) -> Result<FopidParams> {
        let mut p = self.template.clone();
        p.structure = self.structure;
        p.form = Form::Tuning;
        p.lambda = -1.0;
        p.mu = 1.0;
        p.kd = 0.0;
        for (param, &v) in self.bounds.params.iter().zip(x) {
            match param {
                Param::Kp => p.kp = v,
                Param::Ki => p.ki = v,
                Param::Lambda => p.lambda = v.min(-ORDER_EPS),
                Param::Kd => p.kd = v,
                Param::Mu => p.mu = v.max(ORDER_EPS),
                Param::NotchF(_) | Param::NotchDepth(_) => {}
            }
        }
        p.validate()?;
        Ok(p)
    }

    /// Whether the filters are tuned with the controller.
    pub fn tunes_shaping(&self) -> bool {
        self.bounds.params.iter().any(|p| p.is_shaping())
    }

    /// The loop shaping at the point `x`: the problem's, with every tuned notch moved to the
    /// point's centre and depth (its width in Hz kept).
    pub fn shaping_at(&self, x: &[f64]) -> Result<crate::shaping::Shaping> {
        use crate::shaping::FilterSpec;
        let mut s = self.shaping.clone();
        for (param, &v) in self.bounds.params.iter().zip(x) {
            let (i, is_f) = match *param {
                Param::NotchF(i) => (i as usize, true),
                Param::NotchDepth(i) => (i as usize, false),
                _ => continue,
            };
            let Some(FilterSpec::Notch {
                f_hz,
                zeta_zero,
                zeta_pole,
            }) = s.filters.get(i).copied()
            else {
                return Err(Error::param(
                    param.name(),
                    v,
                    "a parameter of a notch in the loop shaping",
                ));
            };
            let width = 2.0 * zeta_pole * f_hz;
            let depth = 20.0 * (zeta_zero / zeta_pole).log10();
            s.filters[i] = if is_f {
                FilterSpec::notch(v, width, depth)?
            } else {
                FilterSpec::notch(f_hz, width, v)?
            };
        }
        Ok(s)
    }

    /// The parameters of `p` (and of the loop shaping `sh`, for tuned notches) by name, in the
    /// order of `bounds.params`.
    pub fn values_of(&self, p: &FopidParams, sh: &crate::shaping::Shaping) -> Vec<(Param, f64)> {
        let notch = |i: u8, f: bool| match sh.filters.get(i as usize) {
            Some(crate::shaping::FilterSpec::Notch {
                f_hz,
                zeta_zero,
                zeta_pole,
            }) => {
                if f {
                    *f_hz
                } else {
                    20.0 * (zeta_zero / zeta_pole).log10()
                }
            }
            _ => f64::NAN,
        };
        self.bounds
            .params
            .iter()
            .map(|&q| {
                (
                    q,
                    match q {
                        Param::Kp => p.kp,
                        Param::Ki => p.ki,
                        Param::Lambda => p.lambda,
                        Param::Kd => p.kd,
                        Param::Mu => p.mu,
                        Param::NotchF(i) => notch(i, true),
                        Param::NotchDepth(i) => notch(i, false),
                    },
                )
            })
            .collect()
    }
}
