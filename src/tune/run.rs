//! A tuning run: the optimizer over the evaluator's penalized objective, then the final check
//! of the best candidates on the full simulator (exactly `sim`'s scenario on the model as
//! given, noise included) and on the console's exact loop check, and the report.
//!
//! The search sees the linear loop without sensor errors (deterministic, fast); a candidate
//! close to a constraint's edge may then miss it in the exact check. So every feasible
//! candidate the search met is kept, and the best ones are checked in order until one passes;
//! the report says how many were checked, and says so plainly if none passed.

use std::sync::Mutex;
use std::time::Instant;

use serde::Serialize;

use crate::analysis::signal::uniform_times;
use crate::control::FopidParams;
use crate::control::spec::format_controller;
use crate::error::{Error, Result};
use crate::lti::frequency::logspace;
use crate::shaping::Shaping;
use crate::sim::axis::TS;
use crate::sim::loop_check::{LoopCheck, Verdict, check_speed_loop_shaped};
use crate::sim::scenario::{self, ScenarioConfig};

use super::evaluate::{Evaluator, PENALTY, SimPath};
use super::optim::{self, Bounds, Monitor, Optimizer, Options};
use super::problem::{Objective, Problem, RobustMode};
use super::robust::VariantSet;
use super::specs::SpecResult;

/// How to search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TuneOptions {
    pub optimizer: Optimizer,
    /// Objective evaluations at most.
    pub budget: usize,
    /// The optimizer's seed (the simulator's noise seed is the problem's).
    pub seed: u64,
}

impl Default for TuneOptions {
    /// Our best optimizer, the thesis's run size (population 50 × 100 generations).
    fn default() -> Self {
        Self {
            optimizer: Optimizer::default(),
            budget: 5000,
            seed: 1,
        }
    }
}

/// Candidates from the search given to the exact check at most.
pub const MAX_CHECKED: usize = 12;

/// One tuned parameter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tuned {
    pub name: &'static str,
    pub value: f64,
}

/// The best controller found; serialized as `{"kp": …, "ki": …, "lambda": …, "spec": …}`.
#[derive(Debug, Clone, PartialEq)]
pub struct Best {
    /// Each tuned parameter by name.
    pub params: Vec<Tuned>,
    /// The SPEC string for `sim --controller`.
    pub spec: String,
    pub controller: FopidParams,
}

impl Serialize for Best {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.params.len() + 1))?;
        for t in &self.params {
            m.serialize_entry(t.name, &t.value)?;
        }
        m.serialize_entry("spec", &self.spec)?;
        m.end()
    }
}

/// The cost as reported.
#[derive(Debug, Clone, PartialEq)]
struct CostReport {
    index: String,
    value: f64,
    search_value: f64,
}

/// One constraint's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintCheck {
    pub name: &'static str,
    pub limit: String,
    pub value: f64,
    pub pass: bool,
}

/// The exact check of `best`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConstraintReport {
    /// Every enabled constraint holds.
    pub pass: bool,
    /// The console's loop check of `best` on the model.
    pub loop_check: LoopCheck,
    pub saturated: bool,
    pub peak_torque_nm: f64,
    /// Largest |C| (dB) from the high-frequency bound's frequency up (NaN when not asked).
    pub hf_gain_db: f64,
    pub checks: Vec<ConstraintCheck>,
}

/// One variant's figures for `best`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantReport {
    pub name: String,
    pub path: SimPath,
    pub cost: f64,
    pub loop_check: LoopCheck,
    pub saturated: bool,
    /// The enabled constraints hold on this variant.
    pub pass: bool,
    /// The constraints that failed on it.
    pub failed: Vec<&'static str>,
}

/// Robust mode's figures for `best`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustReport {
    pub mode: RobustMode,
    pub nominal_cost: f64,
    pub worst_cost: f64,
    pub mean_cost: f64,
    pub variants: Vec<VariantReport>,
}

/// Everything a run reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TuneResult {
    pub axis: String,
    pub model: String,
    pub scenario: String,
    pub structure: String,
    pub optimizer: Optimizer,
    pub seed: u64,
    pub best: Best,
    /// The loop shaping in the loop (`sim --filters` text), tuned when the filters were.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub filters: Option<String>,
    /// What `sim` measures for `best` on the same model, scenario and seed (for the specs: the
    /// specification error on the model).
    pub cost: f64,
    /// `ITSE`, … or `specification error`.
    pub cost_index: String,
    /// What the search saw for `best` (linear loop, sensor errors off; robust: the combined
    /// cost over the variants).
    pub search_cost: f64,
    pub constraints: ConstraintReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust: Option<RobustReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub specs: Option<Vec<SpecResult>>,
    pub evaluations: usize,
    pub wall_s: f64,
    /// Best objective per generation (iteration) of the search.
    pub history: Vec<f64>,
    /// Global search: the distinct local minima (parameters in `best.params` order, cost).
    pub basins: Vec<optim::Basin>,
    pub cancelled: bool,
    /// Candidates given to the exact check before one passed (or all that were).
    pub candidates_checked: usize,
    /// A plain remark when the result is not what was asked (no candidate passed, …).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Runs the search and the final check.
pub fn tune(problem: &Problem, options: &TuneOptions, monitor: &dyn Monitor) -> Result<TuneResult> {
    let started = Instant::now();
    let evaluator = Evaluator::new(problem)?;
    let bounds = Bounds::new(problem.bounds.lo.clone(), problem.bounds.hi.clone())?;
    let feasible: Mutex<Vec<(f64, Vec<f64>)>> = Mutex::new(Vec::new());
    let f = |x: &[f64]| {
        let v = evaluator.objective(x);
        if v < PENALTY
            && let Ok(mut list) = feasible.lock()
        {
            list.push((v, x.to_vec()));
        }
        v
    };
    // The faces where the realization changes: λ = −1 exactly is the integer integrator and
    // μ = 1 the integer derivative (`exact_integer`), a different controller from the
    // approximation of s^−0.9999, so a point the box's interior never reaches. Each such face
    // in the box is searched as its own problem with a share of the budget.
    let faces = integer_faces(problem);
    let face_budget = if faces.is_empty() {
        0
    } else {
        (options.budget / 5 / faces.len()).max(options.optimizer.min_budget())
    };
    let main_budget = options.budget.saturating_sub(face_budget * faces.len());
    if main_budget < options.optimizer.min_budget() {
        return Err(budget_error(problem, options.optimizer, options.budget));
    }
    let mut outcome = optim::minimize(
        options.optimizer,
        &f,
        &bounds,
        &Options {
            budget: main_budget,
            seed: options.seed,
        },
        &Offset {
            inner: monitor,
            offset: 0,
            budget: options.budget,
        },
    )?;
    for (k, (i, v)) in faces.iter().enumerate() {
        if outcome.cancelled {
            break;
        }
        let mut lo = bounds.lo.clone();
        let mut hi = bounds.hi.clone();
        lo[*i] = *v;
        hi[*i] = *v;
        let face = optim::minimize(
            options.optimizer,
            &f,
            &Bounds::new(lo, hi)?,
            &Options {
                budget: face_budget,
                seed: options.seed.wrapping_add(1 + k as u64),
            },
            &Offset {
                inner: monitor,
                offset: outcome.evaluations,
                budget: options.budget,
            },
        )?;
        outcome.evaluations += face.evaluations;
        outcome.cancelled |= face.cancelled;
        outcome.basins.extend(face.basins);
        if face.cost < outcome.cost {
            outcome.cost = face.cost;
            outcome.x = face.x;
        }
        // The history goes on from the best so far.
        let best = outcome.history.last().copied().unwrap_or(f64::INFINITY);
        outcome
            .history
            .extend(face.history.iter().map(|h| h.min(best)));
    }
    outcome.basins.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    let mut candidates = feasible.into_inner().unwrap_or_default();
    // Sorted by cost, then by the point's bits: the order does not depend on the threads.
    candidates.sort_by(|a, b| {
        a.0.total_cmp(&b.0).then_with(|| {
            let ka: Vec<u64> = a.1.iter().map(|v| v.to_bits()).collect();
            let kb: Vec<u64> = b.1.iter().map(|v| v.to_bits()).collect();
            ka.cmp(&kb)
        })
    });
    candidates.dedup_by(|a, b| a.1 == b.1);
    if candidates.is_empty() {
        // Nothing feasible: report the least infeasible point honestly.
        candidates.push((outcome.cost, outcome.x.clone()));
    }
    let mut checked = 0;
    let mut chosen = None;
    let mut first = None;
    for (search_value, x) in candidates.iter().take(MAX_CHECKED) {
        checked += 1;
        let params = problem.params_at(x)?;
        let shaping = problem.shaping_at(x)?;
        let report = final_check(problem, &evaluator, &params, &shaping, *search_value)?;
        if report.0.pass {
            chosen = Some(((params, shaping), report));
            break;
        }
        if first.is_none() {
            first = Some(((params, shaping), report));
        }
    }
    let note = if chosen.is_some() {
        None
    } else if candidates[0].0 >= PENALTY {
        Some(format!(
            "no candidate met the constraints in the search ({} evaluations): the best \
             infeasible one is reported; widen the bounds, relax --constraints or raise --budget",
            outcome.evaluations
        ))
    } else {
        Some(format!(
            "the best {checked} feasible candidates of the search all failed the exact check \
             (the search's grid margins and noise-free loop sit at a constraint's edge): the best \
             one is reported with its failing checks"
        ))
    };
    let ((params, shaping), (constraints, cost, specs, robust)) = chosen
        .or(first)
        .ok_or_else(|| Error::Other("the search evaluated no candidate".into()))?;
    let values = problem
        .values_of(&params, &shaping)
        .into_iter()
        .map(|(p, v)| Tuned {
            name: p.name(),
            value: v,
        })
        .collect();
    Ok(TuneResult {
        axis: problem.axis.name().into(),
        model: problem.model_name.clone(),
        scenario: problem.scenario.describe(),
        structure: problem.structure.name().into(),
        optimizer: options.optimizer,
        seed: options.seed,
        filters: (!shaping.is_none()).then(|| shaping.to_text()),
        best: Best {
            params: values,
            spec: format_controller(&params)?,
            controller: params,
        },
        cost: cost.value,
        cost_index: cost.index,
        search_cost: cost.search_value,
        constraints,
        robust,
        specs,
        evaluations: outcome.evaluations,
        wall_s: started.elapsed().as_secs_f64(),
        history: outcome.history,
        basins: outcome.basins,
        cancelled: outcome.cancelled,
        candidates_checked: checked,
        note,
    })
}

/// Progress of one part of a run as progress of the whole.
struct Offset<'a> {
    inner: &'a dyn Monitor,
    offset: usize,
    budget: usize,
}

impl Monitor for Offset<'_> {
    fn progress(&self, p: &optim::Progress) {
        self.inner.progress(&optim::Progress {
            evaluations: p.evaluations + self.offset,
            budget: self.budget,
            ..p.clone()
        });
    }
    fn cancelled(&self) -> bool {
        self.inner.cancelled()
    }
}

/// The integer faces of the box: (parameter index, value) for λ = −1 and μ = 1 when the box
/// holds them and the realization is exact there.
/// The smallest budget [`tune`] runs `problem` with by `optimizer`: the optimizer's own least
/// budget for the box and for each integer face it also searches (λ = −1, μ = 1 when in the
/// box): `min · (faces + 1)` (a face takes the larger of a fifth of the budget shared among
/// the faces and `min`, so this is where the box's share first reaches `min`).
pub fn min_budget(problem: &Problem, optimizer: optim::Optimizer) -> usize {
    optimizer.min_budget() * (integer_faces(problem).len() + 1)
}

/// The refusal of a budget below [`min_budget`] (or above a million), naming `budget`.
pub fn budget_error(problem: &Problem, optimizer: optim::Optimizer, budget: usize) -> Error {
    let faces: Vec<String> = integer_faces(problem)
        .iter()
        .map(|&(i, v)| format!("{} = {v}", problem.bounds.params[i].name()))
        .collect();
    let why = if faces.is_empty() {
        String::new()
    } else {
        format!(
            " ({0} for the box and {0} for each integer face it searches too: {1})",
            optimizer.min_budget(),
            faces.join(", ")
        )
    };
    Error::param(
        "budget",
        budget,
        format!(
            "[{}, 1000000] evaluations for {optimizer} on this problem{why}",
            min_budget(problem, optimizer)
        ),
    )
}

fn integer_faces(problem: &Problem) -> Vec<(usize, f64)> {
    use super::problem::Param;
    let b = &problem.bounds;
    let mut out = Vec::new();
    for (i, p) in b.params.iter().enumerate() {
        let (v, exact) = match p {
            Param::Lambda => (-1.0, problem.template.integral.exact_integer),
            Param::Mu => (1.0, problem.template.derivative.exact_integer),
            _ => continue,
        };
        if exact && b.lo[i] <= v && v <= b.hi[i] && b.lo[i] < b.hi[i] {
            out.push((i, v));
        }
    }
    out
}

type Checked = (
    ConstraintReport,
    CostReport,
    Option<Vec<SpecResult>>,
    Option<RobustReport>,
);

/// What `sim` and the loop check say of `params`.
fn final_check(
    problem: &Problem,
    evaluator: &Evaluator,
    params: &FopidParams,
    shaping: &Shaping,
    search_value: f64,
) -> Result<Checked> {
    let c = &problem.constraints;
    let (value, saturated, peak) = sim_cost_shaped(problem, params, shaping)?;
    let lc = check_speed_loop_shaped(&problem.model, params, shaping)?;
    let hf = match c.hf_gain {
        Some(h) => hf_gain_db(params, h.hz)?,
        None => f64::NAN,
    };
    let checks = constraint_checks(problem, &lc, saturated, hf);
    let pass_nominal = checks.iter().all(|k| k.pass);
    let score = evaluator.score_with(params, shaping)?;
    let specs = score.variants.first().and_then(|v| v.specs.clone());
    let index = match &problem.objective {
        Objective::Cost { index } => index.label().to_string(),
        Objective::Specs { .. } => "specification error".to_string(),
    };
    let value = match &specs {
        Some(s) => super::specs::Specs::error(s),
        None => value,
    };
    let robust = match problem.robust {
        None => None,
        Some(mode) => {
            let models = VariantSet::default().variants(&problem.model)?;
            let mut variants = Vec::new();
            for (v, s) in models.iter().zip(&score.variants) {
                let lc = check_speed_loop_shaped(&v.model, params, shaping)?;
                let checks = constraint_checks(problem, &lc, s.saturated, hf);
                variants.push(VariantReport {
                    name: v.name.clone(),
                    path: s.path,
                    cost: s.cost,
                    loop_check: lc,
                    saturated: s.saturated,
                    pass: checks.iter().all(|k| k.pass),
                    failed: checks.iter().filter(|k| !k.pass).map(|k| k.name).collect(),
                });
            }
            let costs: Vec<f64> = variants.iter().map(|v| v.cost).collect();
            Some(RobustReport {
                mode,
                nominal_cost: costs[0],
                worst_cost: costs.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
                mean_cost: costs.iter().sum::<f64>() / costs.len() as f64,
                variants,
            })
        }
    };
    let pass = pass_nominal
        && robust
            .as_ref()
            .is_none_or(|r| r.variants.iter().all(|v| v.pass));
    Ok((
        ConstraintReport {
            pass,
            loop_check: lc,
            saturated,
            peak_torque_nm: peak,
            hf_gain_db: hf,
            checks,
        },
        CostReport {
            index,
            value,
            search_value,
        },
        specs,
        robust,
    ))
}

/// The enabled constraints against the exact figures.
fn constraint_checks(
    problem: &Problem,
    lc: &LoopCheck,
    saturated: bool,
    hf: f64,
) -> Vec<ConstraintCheck> {
    let c = &problem.constraints;
    let mut out = Vec::new();
    if c.stable {
        out.push(ConstraintCheck {
            name: "stable",
            limit: "closed loop stable".into(),
            value: lc.decay,
            pass: lc.stable && lc.verdict != Verdict::Red,
        });
    }
    if let Some(gm) = c.gm_db {
        out.push(ConstraintCheck {
            name: "gain margin",
            limit: format!("≥ {gm} dB"),
            value: lc.gain_margin_db,
            pass: lc.gain_margin_db >= gm,
        });
    }
    if let Some(pm) = c.pm_deg {
        out.push(ConstraintCheck {
            name: "phase margin",
            limit: format!("≥ {pm}°"),
            value: lc.phase_margin_deg,
            pass: lc.phase_margin_deg >= pm,
        });
    }
    if let Some(ms) = c.ms {
        out.push(ConstraintCheck {
            name: "Ms",
            limit: format!("≤ {ms}"),
            value: lc.ms,
            pass: lc.ms <= ms,
        });
    }
    if c.no_saturation {
        out.push(ConstraintCheck {
            name: "no torque saturation",
            limit: "never saturated in the scenario".into(),
            value: if saturated { 1.0 } else { 0.0 },
            pass: !saturated,
        });
    }
    if let Some(h) = c.hf_gain {
        out.push(ConstraintCheck {
            name: "controller gain above",
            limit: format!("≤ {} dB from {} Hz", h.db, h.hz),
            value: hf,
            pass: hf <= h.db,
        });
    }
    out
}

/// `sim`'s scenario for `params` on the problem's model and seed: the cost (the objective's
/// index of the scored speed error), whether it saturated, the peak torque.
pub fn sim_cost(problem: &Problem, params: &FopidParams) -> Result<(f64, bool, f64)> {
    sim_cost_shaped(problem, params, &problem.shaping)
}

/// [`sim_cost`] with the loop shaping `shaping` (a tuned one) instead of the problem's.
pub fn sim_cost_shaped(
    problem: &Problem,
    params: &FopidParams,
    shaping: &Shaping,
) -> Result<(f64, bool, f64)> {
    let r = scenario::run_shaped(
        &ScenarioConfig {
            axis: problem.axis,
            model: problem.model.clone(),
            controller: params.clone(),
            scenario: problem.scenario.to_sim(),
            duration_s: Some(problem.scenario.duration_s()),
            seed: problem.seed,
        },
        shaping,
    )?;
    let rad = std::f64::consts::PI / 180.0;
    let k0 = problem.scenario.first_scored();
    let e: Vec<f64> = r.rows[k0..].iter().map(|row| row[3] * rad).collect();
    let saturated = r.rows.iter().any(|row| row[12] != 0.0);
    let peak = r.rows.iter().fold(0.0f64, |a, row| a.max(row[4].abs()));
    let cost = match &problem.objective {
        Objective::Cost { index } => index
            .evaluate(&uniform_times(TS, e.len()), &e)
            .unwrap_or(f64::INFINITY),
        Objective::Specs { .. } => f64::NAN,
    };
    Ok((cost, saturated, peak))
}

/// The realized controller's largest gain (dB) from `hz` to just below Nyquist, on a dense grid.
fn hf_gain_db(params: &FopidParams, hz: f64) -> Result<f64> {
    let c = crate::control::Fopid::new(params.clone(), TS)?;
    let nyq = 0.999 * std::f64::consts::PI / TS;
    let w0 = (2.0 * std::f64::consts::PI * hz).min(nyq);
    Ok(logspace(w0, nyq, 400)
        .into_iter()
        .map(|w| 20.0 * c.freq_response(w).norm().log10())
        .fold(f64::NEG_INFINITY, f64::max))
}
