//! Scoring one candidate controller: its cost on every plant variant (the linear loop where it
//! is exact, the full simulator elsewhere), its constraints, and the penalized objective the
//! optimizers minimise.

use serde::Serialize;

use crate::analysis::PerformanceIndex;
use crate::analysis::signal::uniform_times;
use crate::control::FopidParams;
use crate::error::{Error, Result};
use crate::plant::{Axis, AxisModel};
use crate::shaping::{Shaping, ShapingRuntime};
use crate::sim::axis::{AxisServo, LoopSettings, Mode, TS, TrackInput};
use crate::sim::generator::Generator;
use crate::sim::loop_check::{STABLE_DECAY, simulated_decay_shaped};

use super::linear::LinearLoop;
use super::margins::{GridMargins, PlantGrid};
use super::problem::{Constraints, Objective, Problem, RobustMode, TuneScenario};
use super::robust::VariantSet;
use super::specs::{SpecResult, Specs};

/// The objective of an infeasible candidate: above any feasible cost, growing with how far the
/// constraints are missed so the search is led back.
pub const PENALTY: f64 = 1e3;

/// How far the search's grid margins may be from the exact loop check's (gain margin dB, phase
/// margin degrees, relative Ms): tested in `tests/integration/tune_agreement.rs`.
pub const GRID_GM_DB: f64 = 0.05;
pub const GRID_PM_DEG: f64 = 0.2;
pub const GRID_MS_REL: f64 = 0.005;

/// Which path simulated a variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SimPath {
    /// [`LinearLoop`]: exact for the linear model, sensor errors off.
    Linear,
    /// The full simulator (`sim::axis::AxisServo`), the model as given.
    Full,
}

/// One variant's figures for one candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantScore {
    pub name: String,
    pub path: SimPath,
    /// The objective's value on this variant (∞ if the loop diverged).
    pub cost: f64,
    pub stable: bool,
    pub saturated: bool,
    pub peak_torque_nm: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margins: Option<GridMargins>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub specs: Option<Vec<SpecResult>>,
    /// The constraints' shortfall on this variant (0 when all hold).
    pub violation: f64,
}

/// A candidate's score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Score {
    /// Worst or mean of the variants' costs (the nominal's without robust mode).
    pub cost: f64,
    /// Σ of the variants' shortfalls.
    pub violation: f64,
    pub variants: Vec<VariantScore>,
}

impl Score {
    /// Whether every constraint holds on every variant.
    pub fn feasible(&self) -> bool {
        self.violation == 0.0 && self.cost.is_finite()
    }

    /// The value minimised.
    pub fn objective(&self) -> f64 {
        if self.feasible() {
            self.cost
        } else {
            PENALTY * (1.0 + self.violation.min(1e9))
        }
    }
}

/// A variant ready to score candidates on.
#[derive(Debug, Clone)]
struct Prepared {
    name: String,
    model: AxisModel,
    /// The linear loop of the variant (its linear part with sensor errors off), for the
    /// scenario when it is linear and for the stability test in any case.
    linear: LinearLoop,
    /// The scenario through the linear loop: the limited demand.
    scenario_demand: Option<Vec<f64>>,
    /// End-stops (rad) that are the only nonlinearity within the scenario's generous reach:
    /// the linear run counts for a candidate whose travel stays well inside them (then the
    /// stops exert no torque), and the full simulator runs it otherwise.
    stops: Option<(f64, f64)>,
    grid: Option<PlantGrid>,
    /// The loop check's stability test: a 1 °/s step held 3 s, limited.
    decay_demand: Vec<f64>,
    /// Friction, backlash or reachable end-stops: stability is then tested on the full
    /// simulator (a limit cycle of stick-slip shows only there), as the loop check does.
    nonlinear: bool,
}

/// Scores candidates of one problem (built once; `score` is called from many threads).
#[derive(Debug, Clone)]
pub struct Evaluator {
    problem: Problem,
    /// The problem's loop shaping, designed once.
    shaping_rt: ShapingRuntime,
    variants: Vec<Prepared>,
    times: Vec<f64>,
}

impl Evaluator {
    /// Prepares the variants (nominal only, unless the problem is robust).
    pub fn new(problem: &Problem) -> Result<Self> {
        problem.validate()?;
        let models = if problem.robust.is_some() {
            VariantSet::default().variants(&problem.model)?
        } else {
            super::robust::VariantSet::default().variants(&problem.model)?[..1].to_vec()
        };
        let want_grid = problem.constraints.needs_margins()
            || problem.constraints.hf_gain.is_some()
            || matches!(problem.objective, Objective::Specs { .. });
        let mut variants = Vec::new();
        for v in models {
            let excursion = problem.scenario.max_excursion_rad();
            // The search runs the linear loop wherever the variant is linear: its sensor errors
            // (noise, bias, quantization) are left out there, so the search is deterministic;
            // the final check of every result runs the full simulator on the model as given.
            let exact = super::linear::not_linear_reason(&v.model, excursion).is_none();
            let mut stopless = v.model.clone();
            stopless.end_stops.enabled = false;
            let stops = (!exact
                && super::linear::not_linear_reason(&stopless, excursion).is_none())
            .then(|| {
                let es = &v.model.end_stops;
                (es.lower_deg.to_radians(), es.upper_deg.to_radians())
            });
            let lin_model = v.model.linear().without_sensor_errors();
            let linear = LinearLoop::new(&lin_model, None, None, None, f64::INFINITY)?;
            let scenario_demand = match (exact || stops.is_some(), problem.scenario.linear_demand())
            {
                (true, Some(d)) => Some(linear.limited_demand(&d)?),
                _ => None,
            };
            let decay_demand =
                linear.limited_demand(&vec![1f64.to_radians(); (3.0 / TS) as usize])?;
            let grid = if want_grid {
                Some(if problem.tunes_shaping() {
                    PlantGrid::new(&v.model)?
                } else {
                    PlantGrid::with_shaping(&v.model, &problem.shaping)?
                })
            } else {
                None
            };
            let nonlinear = super::linear::not_linear_reason(&v.model, 0.1).is_some();
            variants.push(Prepared {
                nonlinear,
                stops,
                name: v.name,
                model: v.model,
                linear,
                scenario_demand,
                grid,
                decay_demand,
            });
        }
        let n = problem.scenario.ticks() - problem.scenario.first_scored();
        Ok(Self {
            shaping_rt: ShapingRuntime::new(&problem.shaping, TS)?,
            problem: problem.clone(),
            variants,
            times: uniform_times(TS, n),
        })
    }

    /// The problem scored.
    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// The variants' names and paths, in order (`Linear` for a variant with end-stops in reach
    /// is its usual path: a candidate that travels near a stop runs on the full simulator).
    pub fn variant_paths(&self) -> Vec<(String, SimPath)> {
        self.variants
            .iter()
            .map(|v| {
                (
                    v.name.clone(),
                    if v.scenario_demand.is_some() {
                        SimPath::Linear
                    } else {
                        SimPath::Full
                    },
                )
            })
            .collect()
    }

    /// The penalized objective at the box point `x` (∞-safe: a controller that cannot be
    /// realized scores as the worst infeasible one).
    pub fn objective(&self, x: &[f64]) -> f64 {
        let scored = self.problem.params_at(x).and_then(|p| {
            let sh = if self.problem.tunes_shaping() {
                self.problem.shaping_at(x)?
            } else {
                self.problem.shaping.clone()
            };
            self.score_with(&p, &sh)
        });
        match scored {
            Ok(s) => s.objective(),
            Err(_) => PENALTY * 1e9,
        }
    }

    /// Scores the controller `params` on every variant.
    pub fn score(&self, params: &FopidParams) -> Result<Score> {
        self.score_with(params, &self.problem.shaping)
    }

    /// Scores the controller `params` with the loop shaping `shaping` (the problem's, or a
    /// candidate's when the filters are tuned too).
    pub fn score_with(&self, params: &FopidParams, shaping: &Shaping) -> Result<Score> {
        let c = &self.problem.constraints;
        let mut out = Vec::with_capacity(self.variants.len());
        // Realized once (the variants share the torque limit of the nominal model's actuator
        // unless a variant changed it).
        let proto = self.variants[0].linear.controller(params)?;
        for v in &self.variants {
            let ctl = if v.linear.torque_max() == self.variants[0].linear.torque_max() {
                proto.clone()
            } else {
                v.linear.controller(params)?
            };
            out.push(self.score_variant(v, params, shaping, ctl, c)?);
        }
        let costs = out.iter().map(|v| v.cost);
        let cost = match self.problem.robust {
            Some(RobustMode::Mean) => costs.sum::<f64>() / out.len() as f64,
            _ => costs.fold(f64::NEG_INFINITY, f64::max),
        };
        Ok(Score {
            cost,
            violation: out.iter().map(|v| v.violation).sum(),
            variants: out,
        })
    }

    fn score_variant(
        &self,
        v: &Prepared,
        params: &FopidParams,
        shaping: &Shaping,
        mut controller: crate::control::Fopid,
        c: &Constraints,
    ) -> Result<VariantScore> {
        let fresh = controller.clone();
        // Designed once per candidate (the problem's own once per evaluator), cloned per run.
        let rt_proto = if *shaping == self.problem.shaping {
            self.shaping_rt.clone()
        } else {
            ShapingRuntime::new(shaping, TS)?
        };
        // The grid holds the shaped plant unless the shaping is tuned (then it is applied here).
        let candidate_rt = self.problem.tunes_shaping().then(|| rt_proto.clone());
        let margins = v
            .grid
            .as_ref()
            .map(|g| g.margins_shaped(&controller, c.hf_gain.map(|h| h.hz), candidate_rt.as_ref()));
        let specs = match (&self.problem.objective, &v.grid) {
            (Objective::Specs { specs }, Some(g)) => {
                Some(specs.evaluate_shaped(&controller, g, candidate_rt.as_ref()))
            }
            _ => None,
        };
        // The time-domain scenario: the linear loop when exact, else the full simulator.
        let linear = v.scenario_demand.as_ref().and_then(|d| {
            let mut e = Vec::new();
            let mut rt = rt_proto.clone();
            let run = v.linear.run_shaped(&mut controller, &mut rt, d, &mut e);
            // A diverging loop scores ∞ whatever the stops do; otherwise the linear run is
            // the scenario only if the travel stays well inside the end-stops.
            let inside = run.diverged || v.stops.is_none_or(|s| travel_inside(s, d, &e));
            inside.then_some((
                e,
                run.saturated,
                run.diverged,
                run.peak_torque,
                SimPath::Linear,
            ))
        });
        let (error, saturated, diverged, peak, path) = match linear {
            Some(l) => l,
            None => {
                let r = full_run_shaped(
                    self.problem.axis,
                    &v.model,
                    params,
                    shaping,
                    &self.problem.scenario,
                    self.problem.seed,
                )?;
                (
                    r.error,
                    r.saturated,
                    r.diverged,
                    r.peak_torque,
                    SimPath::Full,
                )
            }
        };
        let k0 = self.problem.scenario.first_scored();
        let scenario_cost = if diverged || error.len() < self.times.len() + k0 {
            f64::INFINITY
        } else {
            match &self.problem.objective {
                Objective::Cost { index } => index_of(*index, &self.times, &error[k0..]),
                Objective::Specs { .. } => 0.0,
            }
        };
        let cost = match &specs {
            Some(s) => Specs::error(s),
            None => scenario_cost,
        };
        // Stability: with both margins constrained, a loop whose margins hold and whose
        // scenario did not diverge is taken as stable in the search (the exact check of the
        // result simulates it); otherwise the loop check's own test, on the linear loop.
        let by_margins = c.gm_db.is_some() && c.pm_deg.is_some() && margins.is_some();
        let stable = !diverged
            && (!c.stable
                || if v.nonlinear {
                    let d =
                        simulated_decay_shaped(&v.model.without_sensor_errors(), params, shaping)?;
                    d.is_finite() && d < STABLE_DECAY
                } else if by_margins {
                    margins.is_some_and(|m| m.gain_margin_db > 0.0 && m.phase_margin_deg > 0.0)
                } else {
                    let mut ctl = fresh.clone();
                    let mut rt = rt_proto.clone();
                    decay_stable(&v.linear, &mut ctl, &mut rt, &v.decay_demand)
                });
        let mut violation = 0.0;
        if c.stable && !stable {
            violation += 10.0;
        }
        if diverged {
            violation += 10.0;
        }
        if let Some(m) = margins {
            // The grid figures are within these of the exact check's (tune_agreement.rs):
            // the search keeps that far from each edge so its best candidates pass the check.
            if let Some(req) = c.gm_db {
                violation += shortfall(req + GRID_GM_DB - m.gain_margin_db, req.max(1.0));
            }
            if let Some(req) = c.pm_deg {
                violation += shortfall(req + GRID_PM_DEG - m.phase_margin_deg, req.max(1.0));
            }
            if let Some(req) = c.ms {
                violation += shortfall(m.ms - req * (1.0 - GRID_MS_REL), req);
            }
            if let Some(h) = c.hf_gain {
                violation += shortfall(m.hf_gain_db - h.db, 20.0);
            }
        }
        if c.no_saturation && saturated {
            violation += 1.0;
        }
        Ok(VariantScore {
            name: v.name.clone(),
            path,
            cost,
            stable,
            saturated,
            peak_torque_nm: peak,
            margins,
            specs,
            violation,
        })
    }
}

/// Whether the axis angle of a linear run (from rest at 0, the integral of the rate
/// `demand − error`) stays within the middle half-distance to each end-stop `(lo, hi)` (rad):
/// the margin covers the gap between this rate and the plant's rigid-body angle (delay,
/// bi-quads), so inside it the stops never touch.
fn travel_inside((lo, hi): (f64, f64), demand: &[f64], error: &[f64]) -> bool {
    let mut angle = 0.0;
    for (d, e) in demand.iter().zip(error) {
        angle += (d - e) * TS;
        if angle <= 0.5 * lo || angle >= 0.5 * hi {
            return false;
        }
    }
    true
}

/// A normalized shortfall: 0 when met; NaN (a figure that does not exist) counts as met only
/// when it is an infinite margin, so NaN itself is a shortfall of 1.
fn shortfall(by: f64, scale: f64) -> f64 {
    if by.is_nan() {
        1.0
    } else {
        (by / scale).max(0.0)
    }
}

fn index_of(index: PerformanceIndex, t: &[f64], e: &[f64]) -> f64 {
    index.evaluate(t, e).unwrap_or(f64::INFINITY)
}

/// The loop check's stability test on the linear loop: the error's envelope over the last
/// 0.5 s of a 3 s step below half its peak.
fn decay_stable(
    lin: &LinearLoop,
    c: &mut crate::control::Fopid,
    shaping: &mut ShapingRuntime,
    demand: &[f64],
) -> bool {
    let mut e = Vec::new();
    let run = lin.run_shaped(c, shaping, demand, &mut e);
    if run.diverged {
        return false;
    }
    let tail = (0.5 / TS) as usize;
    let peak = e.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let last = e[e.len().saturating_sub(tail)..]
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    peak > 0.0 && last / peak < STABLE_DECAY
}

/// A full-simulator run of one axis.
#[derive(Debug, Clone, Default)]
pub struct FullRun {
    /// Speed error of every tick (rad/s).
    pub error: Vec<f64>,
    pub saturated: bool,
    pub diverged: bool,
    pub peak_torque: f64,
}

/// The scenario on the full simulator for one axis, tick for tick as `sim::scenario::run`
/// drives it (the other axis there is off and independent), with the same noise seed.
pub fn full_run(
    axis: Axis,
    model: &AxisModel,
    params: &FopidParams,
    scenario: &TuneScenario,
    seed: u64,
) -> Result<FullRun> {
    full_run_shaped(axis, model, params, &Shaping::none(), scenario, seed)
}

/// [`full_run`] with loop-shaping filters and observer on the axis.
pub fn full_run_shaped(
    axis: Axis,
    model: &AxisModel,
    params: &FopidParams,
    shaping: &Shaping,
    scenario: &TuneScenario,
    seed: u64,
) -> Result<FullRun> {
    let axis_seed = match axis {
        Axis::Traverse => seed.wrapping_mul(2),
        Axis::Elevation => seed.wrapping_mul(2).wrapping_add(1),
    };
    let mut servo = AxisServo::new(model, params.clone(), LoopSettings::default(), axis_seed)?;
    servo.set_shaping(shaping)?;
    servo.set_mode(Mode::Speed);
    match scenario {
        TuneScenario::Step { .. } => {}
        TuneScenario::Disturbance { sines, .. } => {
            servo.plant_mut().set_torque_disturbance(sines)?
        }
        TuneScenario::Stewart { motion, .. } => servo.plant_mut().set_base_motion(motion)?,
    }
    let n = scenario.ticks();
    let k_step = match scenario {
        TuneScenario::Step {
            amplitude_rad_s,
            at_s,
            ..
        } => Some(((at_s / TS).round() as usize, *amplitude_rad_s)),
        _ => None,
    };
    let mut out = FullRun {
        error: Vec::with_capacity(n),
        ..FullRun::default()
    };
    let bound = 1e3 * k_step.map_or(1.0, |(_, a)| a.abs()).max(1e-3);
    for k in 0..n {
        if let Some((k0, a)) = k_step
            && k == k0
        {
            servo.set_generator(Some(Generator::Step { amplitude: a }))?;
        }
        servo.tick(TrackInput::default(), false);
        let s = servo.signals();
        if !s.speed_error.is_finite() || s.speed_error.abs() > bound {
            out.diverged = true;
            break;
        }
        out.error.push(s.speed_error);
        out.saturated |= s.saturated;
        out.peak_torque = out.peak_torque.max(s.torque_command.abs());
    }
    Ok(out)
}

/// Checks that `x` has one value per tuned parameter.
pub fn check_dim(problem: &Problem, x: &[f64]) -> Result<()> {
    if x.len() != problem.bounds.params.len() {
        return Err(Error::param(
            "candidate",
            format!("{} values", x.len()),
            format!("{} (one per tuned parameter)", problem.bounds.params.len()),
        ));
    }
    Ok(())
}
