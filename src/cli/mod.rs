//! The command-line interface: one subcommand per file, each a thin wrapper over library calls.
//!
//! Every subcommand reports bad input as one line on stderr (naming the argument and what is
//! allowed) and a non-zero exit; see `docs/cli.md`.

use clap::{Parser, Subcommand};

pub mod approx;
pub mod campaign;
pub mod conform;
pub mod device;
pub mod export;
pub mod fracdiff;
pub mod frf;
pub mod ident;
pub mod mlf;
pub mod record;
pub mod report;
pub mod scenario_args;
pub mod sim;
pub mod study;
pub mod sweep;
pub mod tune;
pub mod validate;

/// Parsed command line.
#[derive(Debug, Parser)]
#[command(
    name = "gimbal-bench",
    version,
    about = "Tuning bench for fractional-order servo loops of a stabilized gimbal"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Console only: connect to this serial port instead of the built-in simulator.
    #[arg(long, global = false)]
    pub port: Option<String>,
    /// Console only: baud rate of `--port` (8N1).
    #[arg(long, default_value_t = 921_600)]
    pub baud: u32,
    /// Console only: replay this recorded session instead of connecting to a device.
    #[arg(long, conflicts_with = "port")]
    pub session: Option<std::path::PathBuf>,
    /// Console only: open this recorded session whole in the review workspace (plots over the
    /// whole recording, commands, parameters, steps, sweeps, comparison, export).
    #[arg(long, conflicts_with_all = ["port", "session"], value_name = "DIR")]
    pub review: Option<std::path::PathBuf>,
    /// Console only: start the replay of `--session` this many seconds into the recording.
    #[arg(
        long,
        default_value_t = 0.0,
        requires = "session",
        value_name = "SECONDS",
        value_parser = parse_seconds,
        allow_hyphen_values = true
    )]
    pub from: f64,
    /// Console only: replay `--session` at this many times its recorded pace.
    #[arg(
        long,
        default_value_t = 1.0,
        requires = "session",
        value_name = "FACTOR",
        value_parser = parse_speed,
        allow_hyphen_values = true
    )]
    pub speed: f64,
}

/// A time into a recording: a finite number of seconds ≥ 0 (its upper bound, the recording's
/// length, is checked when the session is opened).
fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(t) if t.is_finite() && t >= 0.0 => Ok(t),
        _ => Err("allowed a finite number of seconds ≥ 0".into()),
    }
}

/// A replay speed: a finite factor in [0.01, 100].
fn parse_speed(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(k) if k.is_finite() && (0.01..=100.0).contains(&k) => Ok(k),
        _ => Err("allowed a factor in [0.01, 100] (1 = the recorded pace)".into()),
    }
}

/// Refuses the output of option `--{option}` before the command's work (see
/// [`crate::output::check`]): one that exists, unless `force` is `Some(true)`; `force` is
/// `None` for a command without `--force` (the message then offers only a new name).
pub(crate) fn check_output(
    option: &str,
    path: &std::path::Path,
    kind: crate::output::Kind,
    force: Option<bool>,
) -> anyhow::Result<()> {
    crate::output::check(path, kind, force == Some(true))
        .map_err(|e| e.for_option(option, force.is_some()))
}

/// Writes the output file of option `--{option}` atomically with `fill` (see
/// [`crate::output::NewFile`]): complete or not at all, an existing one replaced only when
/// `force` is `Some(true)` and only once the new one is complete.
pub(crate) fn write_output<T>(
    option: &str,
    path: &std::path::Path,
    force: Option<bool>,
    fill: impl FnOnce(&mut crate::output::NewFile) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    crate::output::write_file_with(path, force == Some(true), fill)
        .map_err(|e| e.for_option(option, force.is_some()))
}

/// A library error about the field `field` as the CLI says it: the field renamed to the option
/// `--{option}` that gave it (`invalid duration = 0.05` → `invalid --duration = 0.05`); any
/// other error as it is.
pub(crate) fn as_option(e: crate::Error, field: &str, option: &str) -> anyhow::Error {
    match e {
        crate::Error::Param(mut p) if p.name == field => {
            p.name = format!("--{option}");
            anyhow::anyhow!(p)
        }
        other => anyhow::anyhow!(other),
    }
}

/// `invalid --{option} = VALUE: allowed ALLOWED`, the one style of every message (the value
/// shown as [`crate::error::ParamError`] shows it).
pub(crate) fn invalid(
    option: &str,
    value: impl std::fmt::Display,
    allowed: impl Into<String>,
) -> anyhow::Error {
    anyhow::anyhow!(crate::error::ParamError::new(
        format!("--{option}"),
        value,
        allowed
    ))
}

/// Prints each warning of a result as one line on stderr (`warning: …`); JSON outputs carry
/// them in their `warnings` array as well.
pub(crate) fn print_warnings(warnings: &[String]) {
    for w in warnings {
        eprintln!("warning: {w}");
    }
}

/// The subcommands. Each variant's arguments live in the module of the same name.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a headless scenario on the simulated servo unit (step, sweep, disturbance, stewart, track).
    Sim(sim::Args),
    /// Serve the simulated servo unit on a pseudo-terminal (prints `pty: /dev/pts/N`).
    Device(device::Args),
    /// Approximate s^α by one method and print it (zpk, tf, sos, Bode) as JSON.
    Approx(approx::ApproxArgs),
    /// Fractional differintegral (GL, RL or Caputo) of samples read from stdin.
    Fracdiff(fracdiff::FracdiffArgs),
    /// Mittag-Leffler function E_{α,β}(z) of real or complex arguments.
    Mlf(mlf::MlfArgs),
    /// Record a session (every received byte, commands, parameters) from a port or the simulator.
    Record(record::Args),
    /// Export a recorded session's telemetry as CSV, or its manifest as JSON.
    Export(export::Args),
    /// Identify an axis model (J, delay, bi-quads) from a measured FRF into a model file.
    Ident(ident::Args),
    /// Replay a recorded session's inputs on a model and compare the simulated gyro rate.
    Validate(validate::Args),
    /// Run a stepped-sine sweep on a device (port or simulator), record it, print its FRF.
    Sweep(sweep::Args),
    /// The FRF (torque command → gyro rate) of every sweep in a recorded session.
    Frf(frf::Args),
    /// Optimal tuning of an axis's speed controller on a model (cost or specifications, constraints, robust).
    Tune(Box<tune::Args>),
    /// One-parameter study (thesis table 5.1): one SPEC key stepped over a range, each value simulated and loop-checked.
    Study(Box<study::Args>),
    /// The thesis's tuning campaign (tables 5.16–5.19, 6.1, 6.2): every run, beside the published values.
    Campaign(campaign::Args),
    /// The thesis's experiments on the simulated gimbal, or recorded sessions, as a Markdown report with SVG/PNG figures.
    Report(report::Args),
    /// Check a device against docs/protocol.md: every requirement as a numbered check, with evidence.
    Conform(conform::Args),
}

/// Runs a parsed subcommand.
pub fn run(command: Command) -> anyhow::Result<()> {
    match command {
        Command::Sim(a) => sim::run(a),
        Command::Device(a) => device::run(a),
        Command::Approx(args) => approx::run(&args),
        Command::Fracdiff(args) => fracdiff::run(args),
        Command::Mlf(args) => mlf::run(args),
        Command::Record(a) => record::run(a),
        Command::Export(a) => export::run(a),
        Command::Ident(a) => ident::run(a),
        Command::Validate(a) => validate::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Frf(a) => frf::run(a),
        Command::Tune(a) => tune::run(*a),
        Command::Study(a) => study::run(*a),
        Command::Campaign(a) => campaign::run(a),
        Command::Report(a) => report::run(a),
        Command::Conform(a) => conform::run(a),
    }
}

/// Parses the process arguments; on a usage error prints one line and exits with status 2.
pub fn parse_or_exit() -> Cli {
    match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => exit_on_clap_error(e),
    }
}

/// Prints help/version in full, and any other clap error as its first line only.
pub fn exit_on_clap_error(e: clap::Error) -> ! {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp
        | ErrorKind::DisplayVersion
        | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            std::process::exit(
                if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
                    2
                } else {
                    0
                },
            );
        }
        _ => {
            // One line: clap's first line, joined with the next when it ends in ':' (e.g.
            // "required arguments were not provided:" followed by their names).
            let text = e.render().to_string();
            let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
            let mut line = lines
                .next()
                .unwrap_or("error: invalid arguments")
                .to_string();
            if line.ends_with(':')
                && let Some(next) = lines.next()
            {
                line.push(' ');
                line.push_str(next);
            }
            eprintln!("{line}");
            std::process::exit(2);
        }
    }
}

/// Prints an error as one line (the error and its causes joined by ": ") and exits with status 1.
pub fn exit_on_error(e: anyhow::Error) -> ! {
    let mut line = format!("error: {e}");
    for cause in e.chain().skip(1) {
        line.push_str(": ");
        line.push_str(&cause.to_string());
    }
    eprintln!("{line}");
    std::process::exit(1);
}
