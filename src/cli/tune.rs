//! `gimbal-bench tune`: optimal tuning of an axis's speed controller on a model (the shipped
//! one or a model file) by a time-domain cost or frequency-domain specifications, with
//! constraints and optionally robustly over plant variants; progress on stderr, Ctrl-C stops
//! the search and reports the best so far; the result as a table or one JSON object.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Result, anyhow, bail};
use clap::Args as ClapArgs;

use super::record::on_interrupt;
use crate::analysis::PerformanceIndex;
use crate::control::spec::parse_controller;
use crate::control::{FopidParams, Structure};
use crate::error::Error;
use crate::plant::Axis;
use crate::tune::optim::{Monitor, Optimizer, Progress};
use crate::tune::run::{TuneOptions, TuneResult, tune};
use crate::tune::{Constraints, Objective, ParamBounds, Problem, RobustMode, Specs};

/// Arguments of `tune`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Axis to tune: traverse or elevation.
    #[arg(long)]
    pub axis: String,
    /// The axis's model file (JSON, docs/model-schema.md); default the shipped model.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// pi, pi-lambda, pid or pi-lambda-d-mu.
    #[arg(long, default_value = "pi-lambda")]
    pub structure: String,
    /// Realization of s^λ and s^μ, as the SPEC's `method` (default muir).
    #[arg(long)]
    pub method: Option<String>,
    /// Approximation order N (default 5).
    #[arg(long)]
    pub order: Option<String>,
    /// Generating function for cfe/pse, as the SPEC's `rule`.
    #[arg(long)]
    pub rule: Option<String>,
    /// Band [wb, wh] (rad/s) of the band-limited methods.
    #[arg(long, allow_hyphen_values = true)]
    pub wb: Option<String>,
    #[arg(long, allow_hyphen_values = true)]
    pub wh: Option<String>,
    /// How continuous methods are discretized: tustin, zoh or matched.
    #[arg(long)]
    pub discretize: Option<String>,
    /// Derivative filter time constant (s).
    #[arg(long)]
    pub tf: Option<String>,
    /// Anti-windup: clamp, none or backcalc:K.
    #[arg(long)]
    pub aw: Option<String>,
    /// Realize integer orders exactly (true) or by the method too (false).
    #[arg(long)]
    pub exact: Option<String>,
    /// iae, ise, itae, itse, ise-de2, iae-de or itse-first (default itse).
    #[arg(long)]
    pub cost: Option<String>,
    /// Frequency-domain design instead of --cost: wc=HZ,pm=DEG[,flat=1][,t=DB@HZ][,s=DB@HZ].
    #[arg(long, conflicts_with = "cost", allow_hyphen_values = true)]
    pub specs: Option<String>,
    #[command(flatten)]
    pub scenario: super::scenario_args::ScenarioArgs,
    /// Loop-shaping filters and observer in the loop while tuning, as `sim --filters` (docs/filters.md).
    #[arg(long, allow_hyphen_values = true)]
    pub filters: Option<String>,
    /// Tune every notch of --filters too: its centre within ±20 % and its depth in [-40, -6] dB (bounds keys notch1_f, notch1_depth, …).
    #[arg(long, requires = "filters")]
    pub tune_filters: bool,
    /// Parameter bounds, e.g. kp=0:2,ki=0:20,lambda=-1:0 (unnamed: the thesis's).
    #[arg(long, allow_hyphen_values = true)]
    pub bounds: Option<String>,
    /// default, none, or gm=DB,pm=DEG,ms=M,stable=on|off,saturation=on|off,hf=DB@HZ|off.
    #[arg(long, default_value = "default")]
    pub constraints: String,
    /// Robust tuning over plant variants: worst or mean.
    #[arg(long)]
    pub robust: Option<String>,
    /// ga, global-search or de (default de).
    #[arg(long, default_value = "de")]
    pub optimizer: String,
    /// Objective evaluations at most (default 5000: the thesis's 50 × 100).
    #[arg(long, default_value_t = 5000)]
    pub budget: usize,
    /// Seed of the optimizer (and of the simulator's noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The CLI names of the costs.
pub fn parse_cost(s: &str) -> Result<PerformanceIndex> {
    Ok(match s {
        "iae" => PerformanceIndex::Iae,
        "ise" => PerformanceIndex::Ise,
        "itae" => PerformanceIndex::Itae,
        "itse" => PerformanceIndex::Itse,
        "ise-de2" => PerformanceIndex::IseDerivative,
        "iae-de" => PerformanceIndex::IaeDerivative,
        "itse-first" => PerformanceIndex::ItseFirstCrossing,
        _ => {
            bail!("invalid --cost {s}: allowed iae, ise, itae, itse, ise-de2, iae-de or itse-first")
        }
    })
}

/// The CLI names of the structures.
pub fn parse_structure(s: &str) -> Result<Structure> {
    Ok(match s {
        "pi" => Structure::Pi,
        "pi-lambda" => Structure::PiLambda,
        "pid" => Structure::Pid,
        "pi-lambda-d-mu" => Structure::PiLambdaDmu,
        _ => bail!("invalid --structure {s}: allowed pi, pi-lambda, pid or pi-lambda-d-mu"),
    })
}

/// The realization template from the SPEC keys given as options.
fn template(args: &Args, structure: Structure) -> Result<FopidParams> {
    let kind = match structure {
        Structure::Pi => "pi:kp=1,ki=1",
        Structure::Pid => "pid:kp=1,ki=1,kd=0.001",
        Structure::PiLambda => "fopid:kp=1,ki=1,lambda=-0.5",
        Structure::PiLambdaDmu => "fopid:kp=1,ki=1,lambda=-0.5,kd=0.001,mu=0.5",
    };
    let mut spec = kind.to_string();
    for (key, v) in [
        ("method", &args.method),
        ("order", &args.order),
        ("rule", &args.rule),
        ("wb", &args.wb),
        ("wh", &args.wh),
        ("discretize", &args.discretize),
        ("tf", &args.tf),
        ("aw", &args.aw),
        ("exact", &args.exact),
    ] {
        if let Some(v) = v {
            if v.contains(',') || v.contains('=') {
                bail!("invalid --{key} {v}: allowed one value (no ',' or '=')");
            }
            spec.push_str(&format!(",{key}={v}"));
        }
    }
    parse_controller(&spec)
        .map_err(|e| anyhow!("{e}").context("the realization options"))
        .map_err(|e| anyhow!("{}", e.root_cause()))
}

/// The problem the arguments describe (checked before anything runs).
pub fn problem(args: &Args) -> Result<Problem> {
    let axis: Axis = args
        .axis
        .parse()
        .map_err(|e: Error| anyhow!("invalid --axis: {e}"))?;
    let model = super::sim::load_model(args.model.as_deref(), axis)?;
    let model_name = match &args.model {
        Some(p) => p.display().to_string(),
        None => format!("shipped {axis} model"),
    };
    let structure = parse_structure(&args.structure)?;
    let template = template(args, structure)?;
    let objective = match (&args.specs, &args.cost) {
        (Some(s), _) => Objective::Specs {
            specs: Specs::parse(s).map_err(|e| anyhow!("{e}"))?,
        },
        (None, c) => Objective::Cost {
            index: parse_cost(c.as_deref().unwrap_or("itse"))?,
        },
    };
    let scenario = args.scenario.to_tune()?;
    let shaping = match &args.filters {
        Some(text) => crate::shaping::Shaping::parse(text, &model, crate::sim::axis::TS)
            .map_err(|e| anyhow!("invalid --filters: {e}"))?,
        None => crate::shaping::Shaping::none(),
    };
    if args.tune_filters && !shaping.filters.iter().any(|f| f.kind_name() == "notch") {
        bail!("invalid --tune-filters: allowed only with a notch in --filters (it tunes notches)");
    }
    let bounds = ParamBounds::parse_with(
        structure,
        &shaping,
        args.tune_filters,
        args.bounds.as_deref().unwrap_or(""),
    )
    .map_err(|e| anyhow!("{e}"))?;
    let constraints = Constraints::parse(&args.constraints).map_err(|e| anyhow!("{e}"))?;
    let robust = args
        .robust
        .as_deref()
        .map(|r| r.parse::<RobustMode>())
        .transpose()
        .map_err(|e| anyhow!("{e}"))?;
    let p = Problem {
        shaping,
        axis,
        model,
        model_name,
        scenario,
        structure,
        template,
        objective,
        bounds,
        constraints,
        robust,
        seed: args.seed,
    };
    p.validate()
        .map_err(|e| super::as_option(e, "duration", "duration"))?;
    Ok(p)
}

/// Runs `tune`.
pub fn run(args: Args) -> Result<()> {
    let problem = problem(&args)?;
    let optimizer: Optimizer = args.optimizer.parse().map_err(|e: Error| anyhow!("{e}"))?;
    // Checked before the header line: a refusal is the only line printed.
    if args.budget < crate::tune::run::min_budget(&problem, optimizer) || args.budget > 1_000_000 {
        return Err(super::as_option(
            crate::tune::run::budget_error(&problem, optimizer, args.budget),
            "budget",
            "budget",
        ));
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    on_interrupt(interrupted.clone());
    let monitor = CliMonitor {
        interrupted,
        tty: std::io::stderr().is_terminal(),
        state: Mutex::new((Instant::now(), 0)),
    };
    eprintln!(
        "tune: {} {} on the {}, {}, {} by {optimizer}, budget {}{}",
        problem.axis,
        problem.structure,
        problem.model_name,
        problem.scenario.describe(),
        match &problem.objective {
            Objective::Cost { index } => index.label().to_string(),
            Objective::Specs { .. } => "specifications".into(),
        },
        args.budget,
        match problem.robust {
            Some(RobustMode::Worst) => ", robust (worst case)",
            Some(RobustMode::Mean) => ", robust (mean)",
            None => "",
        }
    );
    let result = tune(
        &problem,
        &TuneOptions {
            optimizer,
            budget: args.budget,
            seed: args.seed,
        },
        &monitor,
    )
    .map_err(|e| anyhow!("{e}"))?;
    if monitor.tty {
        eprintln!();
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&result)?)?;
    } else {
        print_table(&mut out, &result)?;
    }
    if result.cancelled {
        bail!(
            "interrupted after {} evaluations: the best so far is shown above",
            result.evaluations
        );
    }
    Ok(())
}

/// Progress on stderr; Ctrl-C asks the search to stop.
struct CliMonitor {
    interrupted: Arc<AtomicBool>,
    tty: bool,
    state: Mutex<(Instant, usize)>,
}

impl Monitor for CliMonitor {
    fn progress(&self, p: &Progress) {
        let Ok(mut st) = self.state.lock() else {
            return;
        };
        let pct = 100 * p.evaluations / p.budget.max(1);
        if self.tty {
            if st.0.elapsed().as_millis() < 100 && p.evaluations < p.budget {
                return;
            }
            st.0 = Instant::now();
            let filled = pct * 30 / 100;
            eprint!(
                "\r\x1b[K[{}{}] {pct:3}%  {} evaluations  best {:.6e}",
                "#".repeat(filled),
                "-".repeat(30 - filled),
                p.evaluations,
                p.best_cost
            );
            let _ = std::io::stderr().flush();
        } else if pct / 10 > st.1 {
            st.1 = pct / 10;
            eprintln!(
                "tune: {:3}% ({} evaluations), best {:.6e}",
                st.1 * 10,
                p.evaluations,
                p.best_cost
            );
        }
    }
    fn cancelled(&self) -> bool {
        self.interrupted.load(Ordering::Relaxed)
    }
}

fn print_table(out: &mut impl Write, r: &TuneResult) -> Result<()> {
    writeln!(
        out,
        "best {} on the {} ({}):",
        r.structure, r.model, r.scenario
    )?;
    for t in &r.best.params {
        writeln!(out, "  {:<7} {}", t.name, t.value)?;
    }
    writeln!(out, "  spec    {}", r.best.spec)?;
    writeln!(
        out,
        "{} {:.6e} (sim, the model as given; the search saw {:.6e})",
        r.cost_index, r.cost, r.search_cost
    )?;
    let lc = &r.constraints.loop_check;
    writeln!(
        out,
        "loop check: {:?}, GM {:.1} dB at {:.1} Hz, PM {:.1}° at {:.2} Hz, Ms {:.2}; peak torque {:.3} Nm{}",
        lc.verdict,
        lc.gain_margin_db,
        lc.gain_margin_hz,
        lc.phase_margin_deg,
        lc.crossover_hz,
        lc.ms,
        r.constraints.peak_torque_nm,
        if r.constraints.saturated {
            " (saturated)"
        } else {
            ""
        }
    )?;
    for c in &r.constraints.checks {
        writeln!(
            out,
            "  {:<4} {:<22} {:<28} {:.4}",
            if c.pass { "ok" } else { "FAIL" },
            c.name,
            c.limit,
            c.value
        )?;
    }
    if let Some(specs) = &r.specs {
        writeln!(out, "specifications:")?;
        for s in specs {
            writeln!(
                out,
                "  {:<4} {:<15} {:<28} {:.3} {}",
                if s.met { "met" } else { "MISS" },
                s.name,
                s.target,
                s.achieved,
                s.unit
            )?;
        }
    }
    if let Some(rb) = &r.robust {
        writeln!(
            out,
            "robust ({:?}): worst {:.6e}, mean {:.6e}, nominal {:.6e}",
            rb.mode, rb.worst_cost, rb.mean_cost, rb.nominal_cost
        )?;
        for v in &rb.variants {
            writeln!(
                out,
                "  {:<4} {:<36} {:.6e}  GM {:5.1} dB  PM {:5.1}°  Ms {:.2}{}{}",
                if v.pass { "ok" } else { "FAIL" },
                v.name,
                v.cost,
                v.loop_check.gain_margin_db,
                v.loop_check.phase_margin_deg,
                v.loop_check.ms,
                if v.saturated { "  saturated" } else { "" },
                if v.failed.is_empty() {
                    String::new()
                } else {
                    format!("  failed: {}", v.failed.join(", "))
                }
            )?;
        }
    }
    writeln!(
        out,
        "{} evaluations in {:.2} s by {}, seed {}; {} candidate(s) given to the exact check",
        r.evaluations, r.wall_s, r.optimizer, r.seed, r.candidates_checked
    )?;
    if let Some(f) = &r.filters {
        writeln!(out, "filters {f}")?;
    }
    if let Some(n) = &r.note {
        writeln!(out, "note: {n}")?;
    }
    Ok(())
}
