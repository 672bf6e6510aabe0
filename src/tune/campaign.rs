//! The thesis's optimal-tuning campaign (5.3.2, tables 5.16–5.19, and the integer PI of tables
//! 6.1 and 6.2), rerun with our tuner: both axes × ITAE, ITSE, IAE, ISE × the ORA (Oustaloup),
//! CFE and recursive-Tustin (Muir) realizations × the genetic algorithm and global search, each
//! a [`tune`](super::run::tune) of the thesis's problem (PI^λ, Kp ∈ [0, 2], Ki ∈ [0, 20],
//! λ ∈ [−1, 0], no constraints, `sim`'s speed step), plus the integer PI by global search on
//! ITSE of each axis.
//!
//! The thesis's published values are typed in [`PUBLISHED`] as reference data only; every
//! number of ours comes from the run. Runs go in parallel (each is independent and
//! deterministic for its seed), the output keeps the fixed order of [`thesis_runs`].

use std::fmt::Write as _;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::analysis::PerformanceIndex;
use crate::control::{FopidParams, Structure};
use crate::error::{Error, Result};
use crate::fractional::approx::Method;
use crate::plant::{Axis, AxisModel};

use super::optim::Optimizer;
use super::problem::{Constraints, Objective, ParamBounds, Problem, TuneScenario};
use super::run::{TuneOptions, TuneResult, sim_cost, tune};

/// How s^λ is realized in a run; `Integer` is the thesis's IOC (λ = −1 exactly, PI).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Realization {
    /// Oustaloup's recursive approximation (the thesis's ORA).
    Ora,
    /// Continued-fraction expansion.
    Cfe,
    /// Recursive Tustin (Muir); the thesis's tables call it "Tustin".
    Muir,
    /// The integer PI (no fractional term).
    Integer,
}

impl Realization {
    /// As the tables name it.
    pub fn label(self) -> &'static str {
        match self {
            Realization::Ora => "ORA",
            Realization::Cfe => "CFE",
            Realization::Muir => "Muir (Tustin)",
            Realization::Integer => "IOC (PI)",
        }
    }

    fn method(self) -> Method {
        match self {
            Realization::Ora => Method::Oustaloup,
            Realization::Cfe => Method::Cfe,
            Realization::Muir | Realization::Integer => Method::Muir,
        }
    }
}

/// One run of the campaign.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunSpec {
    /// The thesis table the run reproduces (`"5.16"`, …, `"6.1"`).
    pub table: &'static str,
    pub axis: Axis,
    pub cost: PerformanceIndex,
    pub realization: Realization,
    pub optimizer: Optimizer,
}

/// One published result (Kp always; the rest where our copy of the thesis text has it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Published {
    pub table: &'static str,
    pub axis: Axis,
    pub cost: PerformanceIndex,
    pub realization: Realization,
    pub optimizer: Optimizer,
    pub kp: f64,
    pub ki: Option<f64>,
    pub lambda: Option<f64>,
    /// The thesis's "Fval": its cost on its Simulink model (units not stated).
    pub fval: Option<f64>,
}

/// The costs of tables 5.16–5.19, in their order.
pub const COSTS: [PerformanceIndex; 4] = [
    PerformanceIndex::Itae,
    PerformanceIndex::Itse,
    PerformanceIndex::Iae,
    PerformanceIndex::Ise,
];

/// The realizations of tables 5.16–5.19, in their column order.
pub const REALIZATIONS: [Realization; 3] = [Realization::Ora, Realization::Cfe, Realization::Muir];

/// The thesis tables of the campaign: (table, axis, optimizer, title).
pub const TABLES: [(&str, Axis, Optimizer, &str); 4] = [
    (
        "5.16",
        Axis::Traverse,
        Optimizer::Ga,
        "Genetic algorithm, traverse axis",
    ),
    (
        "5.17",
        Axis::Traverse,
        Optimizer::GlobalSearch,
        "Global search, traverse axis",
    ),
    (
        "5.18",
        Axis::Elevation,
        Optimizer::Ga,
        "Genetic algorithm, elevation axis",
    ),
    (
        "5.19",
        Axis::Elevation,
        Optimizer::GlobalSearch,
        "Global search, elevation axis",
    ),
];

/// The integer PI runs: tables 6.1 (traverse) and 6.2 (elevation), ITSE, beside the FOC of
/// global search (the thesis's chosen optimizer).
pub const IOC_TABLES: [(&str, Axis); 2] = [("6.1", Axis::Traverse), ("6.2", Axis::Elevation)];

const fn p(
    table: &'static str,
    axis: Axis,
    optimizer: Optimizer,
    cost: PerformanceIndex,
    realization: Realization,
    v: [f64; 4],
) -> Published {
    Published {
        table,
        axis,
        cost,
        realization,
        optimizer,
        kp: v[0],
        ki: Some(v[1]),
        lambda: Some(v[2]),
        fval: Some(v[3]),
    }
}

use Axis::{Elevation as EL, Traverse as TR};
use Optimizer::{Ga as GA, GlobalSearch as GS};
use PerformanceIndex::{Iae as IAE, Ise as ISE, Itae as ITAE, Itse as ITSE};
use Realization::{Cfe as CFE, Muir as MUIR, Ora as ORA};

/// The thesis's published values, typed from tables 5.16–5.19 (Kp, Ki, λ, Fval per cost and
/// realization; the "Tustin" column is the recursive Tustin, Muir) and tables 6.1/6.2 (the
/// IOC columns). Reference data, not results. Our copy of the thesis text (thesis.txt) breaks
/// off inside table 5.19's ISE block after the Kp row: those Ki, λ and Fval are `None`.
pub const PUBLISHED: [Published; 50] = [
    // Table 5.16: genetic algorithm, traverse axis.
    p(
        "5.16",
        TR,
        GA,
        ITAE,
        ORA,
        [0.5343, 18.9317, -0.8703, 0.1461],
    ),
    p("5.16", TR, GA, ITAE, CFE, [0.6269, 18.5387, -0.996, 0.1567]),
    p(
        "5.16",
        TR,
        GA,
        ITAE,
        MUIR,
        [0.5756, 19.9946, -0.9972, 0.1529],
    ),
    p("5.16", TR, GA, ITSE, ORA, [0.5726, 17.9648, -0.822, 0.0616]),
    p(
        "5.16",
        TR,
        GA,
        ITSE,
        CFE,
        [0.6305, 19.8966, -0.9564, 0.0598],
    ),
    p(
        "5.16",
        TR,
        GA,
        ITSE,
        MUIR,
        [0.6510, 19.2280, -0.9754, 0.0613],
    ),
    p("5.16", TR, GA, IAE, ORA, [0.5329, 19.7198, -0.8785, 0.1019]),
    p("5.16", TR, GA, IAE, CFE, [0.6209, 19.9867, -0.9935, 0.1080]),
    p(
        "5.16",
        TR,
        GA,
        IAE,
        MUIR,
        [0.6490, 19.9749, -0.9981, 0.1081],
    ),
    p("5.16", TR, GA, ISE, ORA, [0.5672, 16.1737, -0.7873, 0.0563]),
    p("5.16", TR, GA, ISE, CFE, [0.6282, 16.2816, -0.9566, 0.0574]),
    p(
        "5.16",
        TR,
        GA,
        ISE,
        MUIR,
        [0.6548, 18.3463, -0.9740, 0.0565],
    ),
    // Table 5.17: global search, traverse axis.
    p(
        "5.17",
        TR,
        GS,
        ITAE,
        ORA,
        [0.5288, 18.6786, -0.8650, 0.1468],
    ),
    p("5.17", TR, GS, ITAE, CFE, [0.5765, 19.1558, -0.995, 0.1557]),
    p(
        "5.17",
        TR,
        GS,
        ITAE,
        MUIR,
        [0.5852, 19.0056, -0.9963, 0.1579],
    ),
    p(
        "5.17",
        TR,
        GS,
        ITSE,
        ORA,
        [0.5848, 19.9959, -0.8743, 0.0612],
    ),
    p(
        "5.17",
        TR,
        GS,
        ITSE,
        CFE,
        [0.6291, 19.2331, -0.9541, 0.0605],
    ),
    p(
        "5.17",
        TR,
        GS,
        ITSE,
        MUIR,
        [0.6395, 19.6296, -0.9799, 0.0612],
    ),
    p("5.17", TR, GS, IAE, ORA, [0.6527, 19.2720, -0.9984, 0.1120]),
    p("5.17", TR, GS, IAE, CFE, [0.6475, 18.9515, -0.998, 0.1120]),
    p(
        "5.17",
        TR,
        GS,
        IAE,
        MUIR,
        [0.6412, 19.2202, -0.9974, 0.1106],
    ),
    p("5.17", TR, GS, ISE, ORA, [0.5622, 18.9246, -0.8511, 0.0559]),
    p("5.17", TR, GS, ISE, CFE, [0.6171, 19.9535, -0.9507, 0.0547]),
    p(
        "5.17",
        TR,
        GS,
        ISE,
        MUIR,
        [0.6483, 19.0092, -0.9768, 0.0560],
    ),
    // Table 5.18: genetic algorithm, elevation axis.
    p(
        "5.18",
        EL,
        GA,
        ITAE,
        ORA,
        [0.3232, 19.9922, -0.8885, 0.1253],
    ),
    p("5.18", EL, GA, ITAE, CFE, [0.3891, 18.5896, -0.994, 0.1332]),
    p(
        "5.18",
        EL,
        GA,
        ITAE,
        MUIR,
        [0.414, 16.9454, -0.9968, 0.1382],
    ),
    p(
        "5.18",
        EL,
        GA,
        ITSE,
        ORA,
        [0.3438, 19.9298, -0.8922, 0.0442],
    ),
    p("5.18", EL, GA, ITSE, CFE, [0.3812, 18.890, -0.9645, 0.0416]),
    p(
        "5.18",
        EL,
        GA,
        ITSE,
        MUIR,
        [0.4059, 17.0237, -0.9790, 0.0427],
    ),
    p("5.18", EL, GA, IAE, ORA, [0.3327, 19.992, -0.8994, 0.0848]),
    p("5.18", EL, GA, IAE, CFE, [0.3826, 19.9621, -0.9944, 0.0881]),
    p(
        "5.18",
        EL,
        GA,
        IAE,
        MUIR,
        [0.3882, 19.9903, -0.9975, 0.0878],
    ),
    p("5.18", EL, GA, ISE, ORA, [0.3471, 19.9521, -0.9026, 0.0399]),
    p("5.18", EL, GA, ISE, CFE, [0.3778, 19.179, -0.9677, 0.0376]),
    p(
        "5.18",
        EL,
        GA,
        ISE,
        MUIR,
        [0.3867, 19.9722, -0.9810, 0.0376],
    ),
    // Table 5.19: global search, elevation axis.
    p(
        "5.19",
        EL,
        GS,
        ITAE,
        ORA,
        [0.3368, 19.3915, -0.9374, 0.1287],
    ),
    p(
        "5.19",
        EL,
        GS,
        ITAE,
        CFE,
        [0.3246, 14.4069, -0.9652, 0.1844],
    ),
    p(
        "5.19",
        EL,
        GS,
        ITAE,
        MUIR,
        [0.3773, 19.0039, -0.9959, 0.1323],
    ),
    p(
        "5.19",
        EL,
        GS,
        ITSE,
        ORA,
        [0.3217, 13.7352, -0.7251, 0.0517],
    ),
    p("5.19", EL, GS, ITSE, CFE, [0.320, 18.8846, -0.9215, 0.0477]),
    p(
        "5.19",
        EL,
        GS,
        ITSE,
        MUIR,
        [0.4141, 14.5674, -0.9481, 0.0453],
    ),
    p("5.19", EL, GS, IAE, ORA, [0.3344, 19.9295, -0.9414, 0.0873]),
    p("5.19", EL, GS, IAE, CFE, [0.3888, 18.7861, -0.9794, 0.0958]),
    p(
        "5.19",
        EL,
        GS,
        IAE,
        MUIR,
        [0.3911, 19.7425, -0.9990, 0.0893],
    ),
    kp_only("5.19", EL, GS, ISE, ORA, 0.330),
    kp_only("5.19", EL, GS, ISE, CFE, 0.4131),
    kp_only("5.19", EL, GS, ISE, MUIR, 0.3844),
    // Tables 6.1 and 6.2: the IOC (integer PI, λ = −1), ITSE.
    p(
        "6.1",
        TR,
        GS,
        ITSE,
        Realization::Integer,
        [0.6562, 19.998, -1.0, 0.0678],
    ),
    p(
        "6.2",
        EL,
        GS,
        ITSE,
        Realization::Integer,
        [0.4111, 19.9922, -1.0, 0.0473],
    ),
];

const fn kp_only(
    table: &'static str,
    axis: Axis,
    optimizer: Optimizer,
    cost: PerformanceIndex,
    realization: Realization,
    kp: f64,
) -> Published {
    Published {
        table,
        axis,
        cost,
        realization,
        optimizer,
        kp,
        ki: None,
        lambda: None,
        fval: None,
    }
}

/// The published values of the run `r`, if the thesis tabulates it.
pub fn published(r: &RunSpec) -> Option<Published> {
    PUBLISHED.iter().copied().find(|p| {
        p.table == r.table
            && p.axis == r.axis
            && p.cost == r.cost
            && p.realization == r.realization
            && p.optimizer == r.optimizer
    })
}

/// Every run of the campaign in the fixed report order: tables 5.16–5.19 (cost, then
/// realization, as the thesis lays them out), then 6.1 and 6.2.
pub fn thesis_runs() -> Vec<RunSpec> {
    let mut out = Vec::new();
    for (table, axis, optimizer, _) in TABLES {
        for cost in COSTS {
            for realization in REALIZATIONS {
                out.push(RunSpec {
                    table,
                    axis,
                    cost,
                    realization,
                    optimizer,
                });
            }
        }
    }
    for (table, axis) in IOC_TABLES {
        out.push(RunSpec {
            table,
            axis,
            cost: PerformanceIndex::Itse,
            realization: Realization::Integer,
            optimizer: Optimizer::GlobalSearch,
        });
    }
    out
}

/// The model of each axis and where it came from.
#[derive(Debug, Clone)]
pub struct Models {
    pub traverse: (AxisModel, String),
    pub elevation: (AxisModel, String),
}

impl Models {
    /// The shipped models.
    pub fn shipped() -> Self {
        Self {
            traverse: (
                AxisModel::default_for(Axis::Traverse),
                "shipped traverse model".into(),
            ),
            elevation: (
                AxisModel::default_for(Axis::Elevation),
                "shipped elevation model".into(),
            ),
        }
    }

    fn of(&self, axis: Axis) -> &(AxisModel, String) {
        match axis {
            Axis::Traverse => &self.traverse,
            Axis::Elevation => &self.elevation,
        }
    }
}

/// The thesis's problem of run `r`: PI^λ (PI for the IOC) with the realization's defaults
/// (order 5; ORA over the thesis's 1e-3…1e3 rad/s), the thesis's bounds, no constraints, the
/// `sim` step of 10 °/s, the run's cost; `seed` is the simulator's noise seed of the exact check.
pub fn problem(r: &RunSpec, model: &AxisModel, model_name: &str, seed: u64) -> Problem {
    let structure = match r.realization {
        Realization::Integer => Structure::Pi,
        _ => Structure::PiLambda,
    };
    let mut template = FopidParams::default();
    template.integral.method = r.realization.method();
    template.derivative.method = r.realization.method();
    Problem {
        axis: r.axis,
        model: model.clone(),
        model_name: model_name.to_string(),
        scenario: TuneScenario::step_default(),
        structure,
        template,
        objective: Objective::Cost { index: r.cost },
        bounds: ParamBounds::defaults(structure),
        constraints: Constraints::none(),
        robust: None,
        seed,
        shaping: crate::shaping::Shaping::none(),
    }
}

/// How big the campaign's runs are.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CampaignOptions {
    /// Evaluations per run (the thesis's 50 × 100 = 5000 by default).
    pub budget: usize,
    /// Every run's optimizer seed and simulator noise seed.
    pub seed: u64,
}

impl Default for CampaignOptions {
    fn default() -> Self {
        Self {
            budget: 5000,
            seed: 1,
        }
    }
}

/// One run's outcome beside what the thesis published for it.
#[derive(Debug, Clone, Serialize)]
pub struct CampaignRun {
    pub run: RunSpec,
    pub published: Option<Published>,
    /// What `sim` measures for the thesis's published controller on our model, same problem
    /// (`None` where the thesis's Ki or λ is missing): whether our optimum beats the thesis's
    /// gains on the model we tune, which the two Fval scales cannot say.
    pub published_cost: Option<f64>,
    pub result: TuneResult,
}

/// The whole campaign.
#[derive(Debug, Clone, Serialize)]
pub struct Campaign {
    pub options: CampaignOptions,
    pub traverse_model: String,
    pub elevation_model: String,
    /// Wall time of all runs, s.
    pub wall_s: f64,
    pub runs: Vec<CampaignRun>,
}

/// Runs `runs` (in parallel; the result keeps their order). `on_done(k, n, run)` is called as
/// each finishes, `k` counting finished runs of `n`.
pub fn run(
    runs: &[RunSpec],
    models: &Models,
    options: &CampaignOptions,
    on_done: &(dyn Fn(usize, usize, &CampaignRun) + Sync),
) -> Result<Campaign> {
    if runs.is_empty() {
        return Err(Error::param("campaign runs", 0, "at least one run"));
    }
    let started = Instant::now();
    let done = AtomicUsize::new(0);
    let out = runs
        .par_iter()
        .map(|r| -> Result<CampaignRun> {
            let (model, name) = models.of(r.axis);
            let problem = problem(r, model, name, options.seed);
            let result = tune(
                &problem,
                &TuneOptions {
                    optimizer: r.optimizer,
                    budget: options.budget,
                    seed: options.seed,
                },
                &(),
            )?;
            let published = published(r);
            let published_cost = match published {
                Some(Published {
                    kp,
                    ki: Some(ki),
                    lambda: Some(lambda),
                    ..
                }) => {
                    let x: Vec<f64> = match r.realization {
                        Realization::Integer => vec![kp, ki],
                        _ => vec![kp, ki, lambda],
                    };
                    let params = problem.params_at(&x)?;
                    Some(sim_cost(&problem, &params)?.0)
                }
                _ => None,
            };
            let c = CampaignRun {
                run: *r,
                published,
                published_cost,
                result,
            };
            on_done(done.fetch_add(1, Ordering::Relaxed) + 1, runs.len(), &c);
            Ok(c)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(Campaign {
        options: *options,
        traverse_model: models.traverse.1.clone(),
        elevation_model: models.elevation.1.clone(),
        wall_s: started.elapsed().as_secs_f64(),
        runs: out,
    })
}

/// A tuned parameter of a result by name.
pub fn param(r: &TuneResult, name: &str) -> Option<f64> {
    r.best
        .params
        .iter()
        .find(|t| t.name == name)
        .map(|t| t.value)
}

fn thesis(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), |x| x.to_string())
}

/// `campaign.md`: one Markdown table per thesis table, ours beside the thesis's.
pub fn markdown(c: &Campaign) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Tuning campaign: thesis tables 5.16–5.19, 6.1, 6.2\n");
    let _ = writeln!(
        s,
        "Models: traverse = {}, elevation = {}. Every run: `tune` of PI^λ (the IOC: PI) on \
         `sim`'s 10 °/s speed step (1.6 s, scored from the step), bounds Kp 0:2, Ki 0:20, \
         λ −1:0, no constraints (as the thesis), realization order 5 (ORA over 1e-3…1e3 rad/s), \
         budget {} evaluations, seed {}. {} runs in {:.1} s wall time.\n",
        c.traverse_model,
        c.elevation_model,
        c.options.budget,
        c.options.seed,
        c.runs.len(),
        c.wall_s
    );
    let _ = writeln!(
        s,
        "\"ours\" is computed in this run; \"thesis\" is the published value (typed from the \
         thesis; — where our copy of the text lacks it). Our cost is `sim`'s measure of the \
         tuned SPEC (the index of the speed error in rad/s, time from the step); the thesis's \
         Fval is on its Simulink model with its own error units and record, so compare trends \
         and parameters rather than the cost values. The thesis's \"Tustin\" column is the \
         recursive Tustin (Muir). \"thesis gains here\": `sim`'s cost of the thesis's published \
         controller on our model, in the same problem (the fair comparison of the two optima). \
         Loop: the console's loop check of our result.\n"
    );
    let mut tables: Vec<(&str, String)> = TABLES
        .iter()
        .map(|(t, _, _, title)| (*t, title.to_string()))
        .collect();
    tables.push((
        "6.1",
        "Integer PI (IOC), ITSE, global search, traverse axis".into(),
    ));
    tables.push((
        "6.2",
        "Integer PI (IOC), ITSE, global search, elevation axis".into(),
    ));
    for (table, title) in tables {
        let rows: Vec<&CampaignRun> = c.runs.iter().filter(|r| r.run.table == table).collect();
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(s, "## Table {table}: {title}\n");
        let _ = writeln!(
            s,
            "| cost | realization | Kp ours | Kp thesis | Ki ours | Ki thesis | λ ours | λ thesis | cost ours | thesis gains here | Fval thesis | loop (GM dB, PM °) |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
        for r in rows {
            let res = &r.result;
            let p = r.published;
            let lambda = param(res, "lambda").unwrap_or(res.best.controller.lambda);
            let lc = &res.constraints.loop_check;
            let _ = writeln!(
                s,
                "| {} | {} | {:.4} | {} | {:.4} | {} | {:.4} | {} | {:.4e} | {} | {} | {:?} ({:.1}, {:.1}) |",
                r.run.cost.label(),
                r.run.realization.label(),
                param(res, "kp").unwrap_or(f64::NAN),
                p.map_or_else(|| "—".into(), |p| p.kp.to_string()),
                param(res, "ki").unwrap_or(f64::NAN),
                thesis(p.and_then(|p| p.ki)),
                lambda,
                thesis(p.and_then(|p| p.lambda)),
                res.cost,
                r.published_cost
                    .map_or_else(|| "—".to_string(), |c| format!("{c:.4e}")),
                thesis(p.and_then(|p| p.fval)),
                lc.verdict,
                lc.gain_margin_db,
                lc.phase_margin_deg
            );
        }
        let _ = writeln!(s);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_run_has_its_published_values_and_the_order_is_the_tables() {
        let runs = thesis_runs();
        assert_eq!(runs.len(), 50);
        assert!(runs.iter().all(|r| published(r).is_some()));
        assert_eq!(runs[0].table, "5.16");
        assert_eq!(runs[49].table, "6.2");
        // The thesis's chosen controllers (tables 6.1, 6.2 FOC columns) are where they belong.
        let chosen = published(&RunSpec {
            table: "5.17",
            axis: Axis::Traverse,
            cost: PerformanceIndex::Itse,
            realization: Realization::Muir,
            optimizer: Optimizer::GlobalSearch,
        })
        .unwrap();
        assert_eq!((chosen.kp, chosen.ki), (0.6395, Some(19.6296)));
    }

    #[test]
    fn the_problems_are_the_thesis_ones_and_validate() {
        let m = Models::shipped();
        for r in thesis_runs() {
            let (model, name) = m.of(r.axis);
            let p = problem(&r, model, name, 1);
            p.validate().unwrap();
            assert_eq!(p.constraints, Constraints::none());
            assert_eq!(p.template.integral.method, r.realization.method());
        }
    }
}
