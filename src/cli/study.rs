//! `gimbal-bench study`: a one-parameter study as in thesis table 5.1 (simulations 1–14): one
//! of a SPEC's kp, ki, kd, lambda, mu or order stepped evenly over a range, each value run
//! through `sim`'s scenario (the same `sim::scenario::run`) and the console's loop check; a
//! table (or one JSON object) of step figures, every performance index and the margins, and
//! optionally the gyro-rate responses side by side as CSV.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Result, anyhow, bail};
use clap::Args as ClapArgs;
use rayon::prelude::*;
use serde::Serialize;

use crate::analysis::{PerformanceIndex, PerformanceIndexes, performance_indexes_uniform};
use crate::control::spec::{format_controller, parse_controller};
use crate::control::{ControllerParam, FopidParams, Structure};
use crate::error::Error;
use crate::plant::Axis;
use crate::sim::axis::TS;
use crate::sim::loop_check::{LoopCheck, check_speed_loop};
use crate::sim::scenario::{self, ScenarioConfig};

/// Arguments of `study`.
#[derive(Debug, ClapArgs)]
#[command(allow_negative_numbers = true)]
pub struct Args {
    /// Axis under test: traverse or elevation.
    #[arg(long)]
    pub axis: String,
    /// The controller SPEC the study starts from (grammar of `sim --controller`).
    #[arg(long)]
    pub controller: String,
    /// The varied key and its values: KEY=FROM:TO:COUNT, KEY one of kp, ki, kd, lambda, mu,
    /// order; COUNT values evenly spaced from FROM to TO inclusive, 2 ≤ COUNT ≤ 100.
    #[arg(long, allow_hyphen_values = true)]
    pub vary: String,
    /// Axis model file (JSON, docs/model-schema.md); default the shipped model of the axis.
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub scenario: super::scenario_args::ScenarioArgs,
    /// Noise seed of every run (as `sim --seed`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write the responses as CSV: time, then one gyro-rate column per value.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Replace an existing --csv file (kept until the new one is complete).
    #[arg(long)]
    pub force: bool,
    /// Print the study as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// The keys `--vary` accepts.
const KEYS: &str = "kp, ki, kd, lambda, mu or order";

/// The keys `--vary` takes.
const VARIED: [&str; 6] = ["kp", "ki", "kd", "lambda", "mu", "order"];

/// Values per study at most: each is a full simulation and a loop check.
pub const MAX_COUNT: usize = 100;

/// A parsed `--vary`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Vary {
    pub key: String,
    pub from: f64,
    pub to: f64,
    pub count: usize,
}

impl Vary {
    /// `KEY=FROM:TO:COUNT`; every error names `--vary` and what is allowed.
    pub fn parse(text: &str) -> Result<Self> {
        let pairs = crate::error::key_values("--vary", text, ',', "KEY=FROM:TO:COUNT", &VARIED)?;
        let [(key, range)] = pairs[..] else {
            bail!("invalid --vary = {text}: allowed one KEY=FROM:TO:COUNT with KEY one of {KEYS}");
        };
        let parts: Vec<&str> = range.split(':').map(str::trim).collect();
        let [from, to, count] = parts[..] else {
            bail!("invalid --vary {text}: allowed KEY=FROM:TO:COUNT (three fields after '=')");
        };
        let num = |name: &str, v: &str| -> Result<f64> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| anyhow!("invalid --vary {name} '{v}': allowed a finite number"))
        };
        let (from, to) = (num("FROM", from)?, num("TO", to)?);
        let count: usize = count.parse().map_err(|_| {
            anyhow!("invalid --vary COUNT '{count}': allowed a whole number in [2, {MAX_COUNT}]")
        })?;
        if !(2..=MAX_COUNT).contains(&count) {
            bail!("invalid --vary COUNT {count}: allowed a whole number in [2, {MAX_COUNT}]");
        }
        if from == to {
            bail!("invalid --vary {key}={from}:{to}: allowed FROM ≠ TO (a range to step over)");
        }
        Ok(Self {
            key: key.to_string(),
            from,
            to,
            count,
        })
    }

    /// The values, evenly spaced from `from` to `to` inclusive, each rounded to 13 significant
    /// digits so that 0.1 + 2 × 0.05 prints (and runs) as 0.2, not 0.20000000000000004.
    pub fn values(&self) -> Vec<f64> {
        let n = self.count - 1;
        (0..self.count)
            .map(|i| {
                let v = if i == n {
                    self.to
                } else {
                    self.from + (self.to - self.from) * i as f64 / n as f64
                };
                format!("{v:.12e}").parse::<f64>().unwrap_or(v)
            })
            .collect()
    }
}

/// The keys a controller of `base`'s structure can vary: kd and mu only where the structure
/// has them, lambda only for fopid, order only where a term is realized by the method.
fn key_applies(base: &FopidParams, key: &str) -> bool {
    let s = base.structure;
    let fractional = matches!(s, Structure::PiLambda | Structure::PiLambdaDmu);
    match key {
        "kp" | "ki" => true,
        "kd" => s.has_derivative(),
        "lambda" => fractional,
        "mu" => s == Structure::PiLambdaDmu,
        "order" => fractional || !base.integral.exact_integer,
        _ => false,
    }
}

/// `base` with the varied key at `v`, checked: a key the structure has no use for, or a value
/// the realization refuses, is an error naming `--vary`.
pub fn controller_at(base: &FopidParams, key: &str, v: f64) -> Result<FopidParams> {
    if !key_applies(base, key) {
        let hint = match key {
            "kd" | "mu" => "give kd= (and mu= for fopid) in the --controller SPEC",
            "lambda" => "use a fopid SPEC",
            _ => "use a fopid SPEC, or exact=false",
        };
        let allowed: Vec<&str> = VARIED
            .into_iter()
            .filter(|k| key_applies(base, k))
            .collect();
        bail!(
            "invalid --vary {key}: the {} controller has no {key} to vary ({hint}); allowed for it: {}",
            base.structure,
            allowed.join(", ")
        );
    }
    let change = match key {
        "kp" => ControllerParam::Kp(v),
        "ki" => ControllerParam::Ki(v),
        "kd" => ControllerParam::Kd(v),
        "lambda" => ControllerParam::Lambda(v),
        "mu" => ControllerParam::Mu(v),
        _ => {
            if !(v >= 1.0 && v.fract() == 0.0) {
                bail!(
                    "invalid --vary order={v}: allowed whole numbers ≥ 1 (choose FROM, TO and COUNT so that every value is whole)"
                );
            }
            ControllerParam::Order(v as usize)
        }
    };
    let p = base
        .with_param(change)
        .map_err(|e| anyhow!("invalid --vary {key}={v}: {e}"))?;
    p.validate().map_err(|e| {
        let e = e.to_string();
        // The realization's own message starts "invalid lambda = 0: …": name --vary once.
        let why = e.strip_prefix("invalid ").unwrap_or(&e).to_string();
        anyhow!("invalid --vary {key}={v}: the controller refuses {why}")
    })?;
    Ok(p)
}

/// One value's figures.
#[derive(Debug, Clone, Serialize)]
pub struct StudyRow {
    pub value: f64,
    /// The SPEC that `sim --controller` runs to the same figures.
    pub spec: String,
    /// 10–90 % rise time, s (step scenario; `None` when never reached or not a step).
    pub rise_time_s: Option<f64>,
    /// Overshoot, % of the step (step scenario).
    pub overshoot_pct: Option<f64>,
    /// Settling time, s, after the step (step scenario; `None` when it never settles).
    pub settling_time_s: Option<f64>,
    /// Whether the step response settled without sustained oscillation (step scenario).
    pub stable: Option<bool>,
    /// Every index of the speed error (rad/s): from the step for the step scenario, as
    /// `sim --json`'s `step.indexes`; over the whole record for the others.
    pub indexes: PerformanceIndexes,
    /// Stabilization accuracy, mrad 1σ (disturbance and stewart scenarios, as `sim`).
    pub stabilization_mrad: Option<f64>,
    pub loop_check: LoopCheck,
    /// `sim`'s warnings for this value (a step the loop did not follow, …); absent when none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// The whole study as `--json` prints it.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    pub axis: String,
    pub controller: String,
    pub vary: Vary,
    pub scenario: String,
    pub seed: u64,
    pub rows: Vec<StudyRow>,
}

/// Runs `study`.
pub fn run(args: Args) -> Result<()> {
    let axis: Axis = args
        .axis
        .parse()
        .map_err(|e: Error| anyhow!("invalid --axis: {e}"))?;
    let base =
        parse_controller(&args.controller).map_err(|e| anyhow!("invalid --controller: {e}"))?;
    let vary = Vary::parse(&args.vary)?;
    let scenario = args.scenario.to_sim()?;
    if let Some(d) = args.scenario.duration
        && !(d.is_finite() && d > 0.2 && d <= 600.0)
    {
        return Err(super::invalid(
            "duration",
            crate::error::Num(d),
            "(0.2, 600] s",
        ));
    }
    if let Some(path) = &args.csv {
        super::check_output("csv", path, crate::output::Kind::File, Some(args.force))?;
    }
    let model = super::sim::load_model(args.model.as_deref(), axis)?;
    // Every value is checked before anything runs.
    let values = vary.values();
    let controllers = values
        .iter()
        .map(|&v| controller_at(&base, &vary.key, v))
        .collect::<Result<Vec<_>>>()?;
    let started = std::time::Instant::now();
    let runs = controllers
        .par_iter()
        .map(|p| -> Result<(scenario::ScenarioResult, LoopCheck)> {
            let r = scenario::run(&ScenarioConfig {
                axis,
                model: model.clone(),
                controller: p.clone(),
                scenario: scenario.clone(),
                duration_s: args.scenario.duration,
                seed: args.seed,
            })
            .map_err(|e| super::as_option(e, "duration", "duration"))?;
            Ok((r, check_speed_loop(&model, p)?))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut rows = Vec::with_capacity(runs.len());
    for ((&value, p), (r, lc)) in values.iter().zip(&controllers).zip(&runs) {
        let (rise, over, settle, stable, indexes) = match &r.step {
            Some(s) => (
                s.metrics.rise_time_s,
                Some(s.metrics.overshoot_pct),
                s.metrics.settling_time_s,
                Some(s.stable),
                s.indexes,
            ),
            None => {
                let rad = std::f64::consts::PI / 180.0;
                let e: Vec<f64> = r.rows.iter().map(|row| row[3] * rad).collect();
                (None, None, None, None, performance_indexes_uniform(TS, &e)?)
            }
        };
        rows.push(StudyRow {
            value,
            spec: format_controller(p)?,
            rise_time_s: rise,
            overshoot_pct: over,
            settling_time_s: settle,
            stable,
            indexes,
            stabilization_mrad: r.stabilization_mrad,
            loop_check: *lc,
            warnings: r.warnings.clone(),
        });
        for w in &r.warnings {
            eprintln!("warning: {} = {}: {w}", vary.key, crate::error::Num(value));
        }
    }
    if let Some(path) = &args.csv {
        write_csv(path, args.force, &vary, &values, &runs)?;
    }
    let study = Study {
        axis: axis.name().into(),
        controller: format_controller(&base)?,
        vary,
        scenario: args.scenario.scenario.clone(),
        seed: args.seed,
        rows,
    };
    let mut out = std::io::stdout().lock();
    if args.json {
        writeln!(out, "{}", serde_json::to_string(&study)?)?;
    } else {
        print_table(&mut out, &study)?;
    }
    eprintln!(
        "study: {} runs in {:.2} s{}",
        study.rows.len(),
        started.elapsed().as_secs_f64(),
        match &args.csv {
            Some(p) => format!(", responses in {}", p.display()),
            None => String::new(),
        }
    );
    Ok(())
}

/// Time, then the gyro rate of each value, `name [unit]` headers as `sim`'s CSV.
fn write_csv(
    path: &std::path::Path,
    force: bool,
    vary: &Vary,
    values: &[f64],
    runs: &[(scenario::ScenarioResult, LoopCheck)],
) -> Result<()> {
    let mut header = vec!["time [s]".to_string()];
    header.extend(
        values
            .iter()
            .map(|v| format!("gyro_rate {}={v} [deg/s]", vary.key)),
    );
    super::write_output("csv", path, Some(force), |w| {
        use crate::table::Sci;
        let mut t = crate::table::Writer::new(w, "", &header)?;
        let n = runs.iter().map(|(r, _)| r.rows.len()).min().unwrap_or(0);
        for k in 0..n {
            let time = std::iter::once(Some(Sci(runs[0].0.rows[k][0], 9)));
            t.row(time.chain(runs.iter().map(|(r, _)| Some(Sci(r.rows[k][2], 9)))))?;
        }
        t.finish()?;
        Ok(())
    })
}

fn opt(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) => format!("{x:.prec$}"),
        None => "-".into(),
    }
}

fn print_table(out: &mut impl Write, s: &Study) -> Result<()> {
    writeln!(
        out,
        "study of {} on the {} axis, {} scenario, from {}",
        s.vary.key, s.axis, s.scenario, s.controller
    )?;
    let step = s.scenario == "step";
    let mut head = format!("{:>10}", s.vary.key);
    if step {
        head.push_str(&format!(
            " {:>8} {:>9} {:>8}",
            "rise [s]", "over [%]", "settl [s]"
        ));
    } else {
        head.push_str(&format!(" {:>11}", "σ [mrad]"));
    }
    for i in PerformanceIndex::ALL {
        let label = match i {
            PerformanceIndex::IseDerivative => "ISE+ė²",
            PerformanceIndex::IaeDerivative => "IAE+|ė|",
            PerformanceIndex::ItseFirstCrossing => "ITSE t₀",
            _ => i.label(),
        };
        head.push_str(&format!(" {label:>10}"));
    }
    head.push_str(&format!(
        "  {:<6} {:>7} {:>7} {:>5}",
        "loop", "GM [dB]", "PM [°]", "Ms"
    ));
    writeln!(out, "{head}")?;
    for r in &s.rows {
        let mut line = format!("{:>10}", r.value);
        if step {
            line.push_str(&format!(
                " {:>8} {:>9} {:>9}",
                opt(r.rise_time_s, 4),
                opt(r.overshoot_pct, 2),
                opt(r.settling_time_s, 4)
            ));
        } else {
            line.push_str(&format!(" {:>11}", opt(r.stabilization_mrad, 4)));
        }
        for i in PerformanceIndex::ALL {
            line.push_str(&format!(" {:>10.4e}", r.indexes.get(i)));
        }
        let lc = &r.loop_check;
        line.push_str(&format!(
            "  {:<6} {:>7.1} {:>7.1} {:>5.2}",
            format!("{:?}", lc.verdict),
            lc.gain_margin_db,
            lc.phase_margin_deg,
            lc.ms
        ));
        writeln!(out, "{line}")?;
    }
    Ok(())
}
