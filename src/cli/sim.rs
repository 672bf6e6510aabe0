//! `gimbal-bench sim`: runs a headless scenario on the simulated servo unit, writes every
//! signal to a CSV and prints the measured figures.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Result, bail};
use clap::Args as ClapArgs;

use crate::analysis::multisine::MultisinePlan;
use crate::analysis::sweep::SweepPlan;
use crate::control::FopidParams;
use crate::control::spec::parse_controller;
use crate::error::Error;
use crate::plant::{Axis, AxisModel, BaseMotion, Sine};
use crate::sim::generator::SweepLoop;
use crate::sim::scenario::{self, Scenario, ScenarioConfig};
use crate::sim::trajectory::LosTrajectory;
use crate::sim::unit::UnitConfig;

/// Arguments of `sim`.
#[derive(Debug, ClapArgs)]
#[command(allow_negative_numbers = true)]
pub struct Args {
    /// Axis under test: traverse or elevation.
    #[arg(long)]
    pub axis: String,
    /// Axis model file (JSON, docs/model-schema.md); default the shipped model of the axis.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// step, sweep, disturbance, stewart or track.
    #[arg(long)]
    pub scenario: String,
    /// Speed-step size for --scenario step, deg/s (default 10).
    #[arg(long, value_name = "AMPLITUDE")]
    pub step: Option<f64>,
    /// Sweep settings for --scenario sweep: start=HZ,end=HZ,step=HZ,cycles=N,amplitude=NM[,settle=N][,loop=speed|torque]; excitation=multisine[,periods=P][,transient=T] for a multisine on the same grid.
    #[arg(long)]
    pub sweep: Option<String>,
    /// Torque disturbance for --scenario disturbance: freq=HZ,amplitude=NM (default 10 Hz, 1 Nm).
    #[arg(long)]
    pub disturbance: Option<String>,
    /// Base-motion preset of table 7.6 for --scenario stewart (and track): all, yaw, pitch or roll.
    #[arg(long, num_args = 0..=1, default_missing_value = "all")]
    pub stewart: Option<String>,
    /// LOS trajectory file for --scenario track (default the shipped aircraft pass).
    #[arg(long, num_args = 0..=1, default_missing_value = "")]
    pub track: Option<String>,
    /// Speed controller SPEC, e.g. fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5 (docs/cli/sim.md).
    #[arg(long)]
    pub controller: Option<String>,
    /// Loop-shaping filters and observer between the controller and the torque saturation, e.g. notch:f=40,width=8,depth=-20;observer:cutoff=20 (docs/filters.md).
    #[arg(long, allow_hyphen_values = true)]
    pub filters: Option<String>,
    /// Simulated duration, s (default per scenario).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Noise seed (same seed and inputs: bit-identical output).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Gyroscope sampling period, s (e.g. 0.000999).
    #[arg(long)]
    pub gyro_period: Option<f64>,
    /// CSV file to write (refused if it exists, unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing --out file (kept until the new one is complete).
    #[arg(long)]
    pub force: bool,
    /// Print the measured figures as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Parses `key=value,key=value` into pairs ([`crate::error::key_values`]), naming the option.
fn pairs<'a>(option: &str, text: &'a str, keys: &[&str]) -> Result<Vec<(&'a str, &'a str)>> {
    Ok(crate::error::key_values(
        &format!("--{option}"),
        text,
        ',',
        "KEY=VALUE",
        keys,
    )?)
}

fn number(option: &str, key: &str, v: &str) -> Result<f64> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| super::invalid(&format!("{option} {key}"), v, "a finite number"))
}

/// The `sweep` scenario from `--sweep KEY=VALUE,...` ([`parse_sweep`]).
fn sweep_scenario(axis: Axis, text: Option<&str>) -> Result<Scenario> {
    Ok(match parse_sweep(axis, text)? {
        (SweepRequest::Stepped(plan), sweep_loop) => Scenario::Sweep { plan, sweep_loop },
        (SweepRequest::Multisine(plan), sweep_loop) => Scenario::Multisine { plan, sweep_loop },
    })
}

/// The excitation `--sweep` asks for.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum SweepRequest {
    /// `excitation=stepped` (the default).
    Stepped(SweepPlan),
    /// `excitation=multisine`: on the same grid and peak amplitude.
    Multisine(MultisinePlan),
}

/// `--sweep KEY=VALUE,...` of an axis, shared by `sim --scenario sweep` and `sweep`: a stepped
/// sine (default, [`sweep_plan`]) or, with `excitation=multisine`, a multisine on the same grid
/// and peak amplitude (`periods`, `transient`). Unnamed keys keep the axis's thesis plan;
/// checked for the servo unit's 1 kHz. Every error is one line naming `--sweep`, the key and
/// what is allowed.
pub(crate) fn parse_sweep(axis: Axis, text: Option<&str>) -> Result<(SweepRequest, SweepLoop)> {
    parse_sweep_keys(axis, text).map_err(|e| {
        // The plans' own checks name their field (end_hz, …): say which argument holds it.
        if e.to_string().starts_with("invalid --sweep") {
            e
        } else {
            anyhow::anyhow!("invalid --sweep: {e}")
        }
    })
}

fn parse_sweep_keys(axis: Axis, text: Option<&str>) -> Result<(SweepRequest, SweepLoop)> {
    const STEPPED_ONLY: [&str; 2] = ["cycles", "settle"];
    const MULTISINE_ONLY: [&str; 2] = ["periods", "transient"];
    let items = match text {
        Some(t) => pairs(
            "sweep",
            t,
            &[
                "start",
                "end",
                "step",
                "cycles",
                "amplitude",
                "settle",
                "loop",
                "excitation",
                "periods",
                "transient",
            ],
        )?,
        None => Vec::new(),
    };
    let multisine = match items.iter().rev().find(|(k, _)| *k == "excitation") {
        None | Some((_, "stepped")) => false,
        Some((_, "multisine")) => true,
        Some((_, v)) => bail!("invalid --sweep excitation={v}: allowed stepped or multisine"),
    };
    if !multisine {
        if let Some((k, v)) = items.iter().find(|(k, _)| MULTISINE_ONLY.contains(k)) {
            bail!("invalid --sweep {k}={v}: allowed only with excitation=multisine");
        }
        let stepped: Vec<String> = items
            .iter()
            .filter(|(k, _)| *k != "excitation")
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        let text = (!stepped.is_empty()).then(|| stepped.join(","));
        let (plan, sweep_loop) = sweep_plan(axis, text.as_deref())?;
        return Ok((SweepRequest::Stepped(plan), sweep_loop));
    }
    let whole = |k: &str, v: &str, allowed: &str| -> Result<u32> {
        v.parse()
            .map_err(|_| anyhow::anyhow!("invalid --sweep {k}={v}: allowed {allowed}"))
    };
    let mut plan = SweepPlan::for_axis(axis.name())?;
    let mut ms = MultisinePlan::from_sweep(&plan);
    let mut sweep_loop = SweepLoop::OpenTorque;
    for (k, v) in items {
        if STEPPED_ONLY.contains(&k) {
            bail!("invalid --sweep {k}={v}: allowed only with excitation=stepped");
        }
        match k {
            "start" => plan.start_hz = number("sweep", k, v)?,
            "end" => plan.end_hz = number("sweep", k, v)?,
            "step" => plan.step_hz = number("sweep", k, v)?,
            "amplitude" => plan.amplitude = number("sweep", k, v)?,
            "periods" => ms.periods = whole(k, v, "a whole number ≥ 2")?,
            "transient" => ms.transient_periods = whole(k, v, "a whole number ≥ 0")?,
            "excitation" => {}
            _ => {
                sweep_loop = match v {
                    "torque" => SweepLoop::OpenTorque,
                    "speed" => SweepLoop::ClosedSpeed,
                    _ => bail!("invalid --sweep loop={v}: allowed torque or speed"),
                }
            }
        }
    }
    let ms = MultisinePlan {
        start_hz: plan.start_hz,
        end_hz: plan.end_hz,
        step_hz: plan.step_hz,
        amplitude: plan.amplitude,
        ..ms
    };
    ms.validate_for(crate::sim::axis::TS)?;
    Ok((SweepRequest::Multisine(ms), sweep_loop))
}

pub(crate) fn base_motion(preset: &str) -> Result<BaseMotion> {
    BaseMotion::preset(preset)
        .ok_or_else(|| super::invalid("stewart", preset, "all, yaw, pitch or roll (table 7.6)"))
}

/// The stepped-sine keys of `--sweep` ([`parse_sweep`]): unnamed keys keep the axis's thesis
/// plan ([`SweepPlan::for_axis`]); checked for the servo unit's 1 kHz.
fn sweep_plan(axis: Axis, text: Option<&str>) -> Result<(SweepPlan, SweepLoop)> {
    let mut plan = SweepPlan::for_axis(axis.name())?;
    let mut sweep_loop = SweepLoop::OpenTorque;
    let mut settle_given = false;
    if let Some(text) = text {
        for (k, v) in pairs(
            "sweep",
            text,
            &[
                "start",
                "end",
                "step",
                "cycles",
                "amplitude",
                "settle",
                "loop",
            ],
        )? {
            match k {
                "start" => plan.start_hz = number("sweep", k, v)?,
                "end" => plan.end_hz = number("sweep", k, v)?,
                "step" => plan.step_hz = number("sweep", k, v)?,
                "cycles" => {
                    plan.cycles = v.parse().map_err(|_| {
                        anyhow::anyhow!("invalid --sweep cycles={v}: allowed a whole number ≥ 1")
                    })?
                }
                "settle" => {
                    settle_given = true;
                    plan.settle_cycles = v.parse().map_err(|_| {
                        anyhow::anyhow!(
                            "invalid --sweep settle={v}: allowed a whole number < cycles"
                        )
                    })?
                }
                "amplitude" => plan.amplitude = number("sweep", k, v)?,
                _ => {
                    sweep_loop = match v {
                        "torque" => SweepLoop::OpenTorque,
                        "speed" => SweepLoop::ClosedSpeed,
                        _ => bail!("invalid --sweep loop={v}: allowed torque or speed"),
                    }
                }
            }
        }
    }
    if !settle_given && plan.cycles >= 1 && plan.settle_cycles >= plan.cycles {
        bail!(
            "invalid --sweep cycles={}: allowed more than the default settle={} settling cycles, \
             or give settle=N below cycles",
            plan.cycles,
            plan.settle_cycles
        );
    }
    plan.validate_for(crate::sim::axis::TS)?;
    Ok((plan, sweep_loop))
}

/// The `--model` file of `axis` (validated, and for that axis), or its shipped model. Errors
/// name the option (`invalid --model: model file X: …`; `option` is the one that gave the path).
pub(crate) fn load_model(path: Option<&std::path::Path>, axis: Axis) -> Result<AxisModel> {
    load_model_of("model", path, axis)
}

/// [`load_model`] for a path given by `--{option}`.
pub(crate) fn load_model_of(
    option: &str,
    path: Option<&std::path::Path>,
    axis: Axis,
) -> Result<AxisModel> {
    let model = match path {
        // Parse errors already name the file; validation errors name the field only.
        Some(path) => AxisModel::load(path).map_err(|e| {
            let msg = e.to_string();
            if msg.contains(&path.display().to_string()) {
                anyhow::anyhow!("invalid --{option}: {msg}")
            } else {
                anyhow::anyhow!("invalid --{option}: model file {}: {msg}", path.display())
            }
        })?,
        None => AxisModel::default_for(axis),
    };
    if model.axis != axis {
        bail!(
            "model file is for the {} axis but --axis is {axis}",
            model.axis
        );
    }
    Ok(model)
}

/// Runs `sim`: the arguments checked in turn (the first wrong one named), the scenario run on
/// the servo unit's model, the CSV written, the figures printed.
pub fn run(args: Args) -> Result<()> {
    let axis: Axis = args.axis.parse().map_err(|e: Error| anyhow::anyhow!(e))?;
    super::check_output(
        "out",
        &args.out,
        crate::output::Kind::File,
        Some(args.force),
    )?;
    let model = model_of(&args, axis)?;
    let controller = controller_of(&args, axis)?;
    refuse_other_scenarios_options(&args)?;
    let scenario = scenario_of(&args, axis)?;
    if let Some(d) = args.duration {
        scenario
            .check_duration(d)
            .map_err(|e| super::as_option(e, "duration", "duration"))?;
    }
    let shaping = match &args.filters {
        Some(text) => crate::shaping::Shaping::parse(text, &model, crate::sim::axis::TS)
            .map_err(|e| anyhow::anyhow!("invalid --filters: {e}"))?,
        None => crate::shaping::Shaping::none(),
    };
    let result = scenario::run_shaped(
        &ScenarioConfig {
            axis,
            model,
            controller,
            scenario,
            duration_s: args.duration,
            seed: args.seed,
        },
        &shaping,
    )
    // The servo unit refuses an excitation it would clip, naming its amplitude.
    .map_err(|e| super::as_option(e, "amplitude", "sweep amplitude"))?;
    write_new(&args.out, &result, args.force)?;
    super::print_warnings(&result.warnings);
    if args.json {
        println!("{}", serde_json::to_string(&result)?);
    } else {
        eprintln!(
            "wrote {} rows to {} ({:.0}× real time)",
            result.rows.len(),
            args.out.display(),
            result.real_time_factor
        );
    }
    Ok(())
}

/// The axis's model (`--model` or the shipped one) with the `--gyro-period` given.
fn model_of(args: &Args, axis: Axis) -> Result<AxisModel> {
    let mut model = load_model(args.model.as_deref(), axis)?;
    if let Some(p) = args.gyro_period {
        if !(p.is_finite() && (0.5e-3..=2e-3).contains(&p)) {
            return Err(super::invalid(
                "gyro-period",
                crate::error::Num(p),
                "a period in [0.0005, 0.002] s",
            ));
        }
        model.gyro.period_s = p;
        model.validate()?;
    }
    Ok(model)
}

/// The `--controller` SPEC, or the servo unit's default controller of the axis.
fn controller_of(args: &Args, axis: Axis) -> Result<FopidParams> {
    let defaults = UnitConfig::thesis_defaults(args.seed)?;
    Ok(match &args.controller {
        Some(spec) => parse_controller(spec)?,
        None => match axis {
            Axis::Traverse => defaults.traverse_controller,
            Axis::Elevation => defaults.elevation_controller,
        },
    })
}

/// An option of another scenario would be silently ignored: refused instead.
fn refuse_other_scenarios_options(args: &Args) -> Result<()> {
    for (option, given, scenarios) in [
        ("step", args.step.is_some(), &["step"][..]),
        ("sweep", args.sweep.is_some(), &["sweep"][..]),
        (
            "disturbance",
            args.disturbance.is_some(),
            &["disturbance"][..],
        ),
        ("stewart", args.stewart.is_some(), &["stewart", "track"][..]),
        ("track", args.track.is_some(), &["track"][..]),
    ] {
        let known = ["step", "sweep", "disturbance", "stewart", "track"];
        let scenario = args.scenario.as_str();
        if given && known.contains(&scenario) && !scenarios.contains(&scenario) {
            bail!(
                "invalid --{option} with --scenario {}: allowed only with --scenario {}",
                args.scenario,
                scenarios.join(" or ")
            );
        }
    }
    Ok(())
}

/// The `--scenario` with its own option (`--step`, `--sweep`, `--disturbance`, `--stewart`,
/// `--track`).
fn scenario_of(args: &Args, axis: Axis) -> Result<Scenario> {
    let deg = std::f64::consts::PI / 180.0;
    Ok(match args.scenario.as_str() {
        "step" => {
            let a = args.step.unwrap_or(10.0);
            if !(a.is_finite() && a != 0.0 && a.abs() <= 1e4) {
                return Err(super::invalid(
                    "step",
                    crate::error::Num(a),
                    "a non-zero speed step in deg/s, |step| ≤ 10000",
                ));
            }
            Scenario::Step {
                amplitude: a * deg,
                at_s: 0.1,
            }
        }
        "sweep" => sweep_scenario(axis, args.sweep.as_deref())?,
        "disturbance" => Scenario::Disturbance {
            sines: disturbance_sines(args.disturbance.as_deref())?,
        },
        "stewart" => Scenario::Stewart {
            motion: base_motion(args.stewart.as_deref().unwrap_or("all"))?,
        },
        "track" => {
            let trajectory = match args.track.as_deref() {
                None | Some("") => LosTrajectory::shipped()?,
                Some(path) => LosTrajectory::load(std::path::Path::new(path))?,
            };
            let with_base_motion = args.stewart.as_deref().map(base_motion).transpose()?;
            Scenario::Track {
                trajectory: Arc::new(trajectory),
                with_base_motion,
            }
        }
        other => {
            return Err(super::invalid(
                "scenario",
                other,
                "step, sweep, disturbance, stewart or track",
            ));
        }
    })
}

/// Writes the CSV atomically: a file that exists is kept unless `force`, and then until the new
/// one is complete.
fn write_new(path: &std::path::Path, result: &scenario::ScenarioResult, force: bool) -> Result<()> {
    super::write_output("out", path, Some(force), |w| {
        Ok(scenario::write_csv(result, w)?)
    })
}

/// The torque-disturbance sine of `--disturbance freq=HZ,amplitude=NM` (default 10 Hz, 1 Nm).
pub(crate) fn disturbance_sines(text: Option<&str>) -> Result<Vec<Sine>> {
    let (mut f, mut a) = (10.0, 1.0);
    if let Some(text) = text {
        for (k, v) in pairs("disturbance", text, &["freq", "amplitude"])? {
            match k {
                "freq" => f = number("disturbance", k, v)?,
                _ => a = number("disturbance", k, v)?,
            }
        }
    }
    if !(f > 0.0 && f < 500.0) {
        return Err(super::invalid(
            "disturbance freq",
            crate::error::Num(f),
            "(0, 500) Hz",
        ));
    }
    let s = Sine::new(f, a);
    s.validate("disturbance")?;
    Ok(vec![s])
}
