//! `gimbal-bench record`: records a session from a serial port (hardware, or `device --pty`)
//! or from the in-process simulator for a set duration, then prints one JSON line with the
//! totals. Every argument is checked before anything is opened or created.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use clap::Args as ClapArgs;

use crate::link::channel::check_baud;
use crate::link::{ChannelConfig, DEFAULT_BAUD, SignalId, frame_budget};
use crate::session::{Recorder, RecorderOptions};
use crate::source::{Source, SourceChoice, SourceError, simulated_gimbal};

/// The default channel: the speed loop of both axes (40 sample bytes of the 71 a 1 kHz frame
/// carries at 921 600 baud).
pub const DEFAULT_SIGNALS: &str = "traverse.speed_demand,traverse.gyro_rate,traverse.speed_error,\
traverse.torque_command,traverse.encoder_position,traverse.saturation,traverse.mode,\
elevation.speed_demand,elevation.gyro_rate,elevation.speed_error,elevation.torque_command,\
elevation.encoder_position,elevation.saturation,elevation.mode";

/// Longest recording accepted, s (a week; guards against a typo in the unit).
const MAX_DURATION_S: f64 = 7.0 * 24.0 * 3600.0;

/// Arguments of `record`.
#[derive(Debug, ClapArgs)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["port", "sim"])))]
pub struct Args {
    /// Serial port of the servo unit (or the path `device --pty` printed).
    #[arg(long)]
    pub port: Option<String>,
    /// Line rate of the port, 8N1.
    #[arg(long, default_value_t = DEFAULT_BAUD)]
    pub baud: u32,
    /// Record the in-process simulator instead of a port (paced at real time).
    #[arg(long)]
    pub sim: bool,
    /// Noise seed of the simulator (with --sim).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Comma list of catalogue signal names for the 1 kHz test channel.
    #[arg(long, default_value = DEFAULT_SIGNALS)]
    pub signals: String,
    /// Test-channel rate divider: a frame every N ms (1 = 1 kHz); raise it on a slow line.
    #[arg(long, default_value_t = 1, value_parser = parse_divider)]
    pub divider: u16,
    /// Recording length in seconds (> 0).
    #[arg(long)]
    pub duration: f64,
    /// New session folder, e.g. sessions/step-01 (must not exist).
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_divider(s: &str) -> Result<u16, String> {
    match s.trim().parse::<u16>() {
        Ok(n) if (1..=MAX_DIVIDER).contains(&n) => Ok(n),
        _ => Err(format!(
            "allowed an integer in [1, {MAX_DIVIDER}] (a frame every N ms)"
        )),
    }
}

/// Largest `--divider`: one frame a second.
const MAX_DIVIDER: u16 = 1000;

/// Parses `--signals` into a channel configuration at `divider` that fits the line at `baud`.
pub fn parse_signals(list: &str, divider: u16, baud: u32) -> Result<ChannelConfig> {
    let mut ids = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let id = SignalId::from_name(name).ok_or_else(|| {
            anyhow!(
                "invalid --signals: unknown signal name `{name}`: allowed names of the signal \
                 catalogue, e.g. traverse.gyro_rate (see docs/protocol.md)"
            )
        })?;
        ids.push(id);
    }
    if ids.is_empty() {
        bail!("invalid --signals = `{list}`: allowed a comma list of at least one signal name");
    }
    let config =
        ChannelConfig::new(divider, &ids).map_err(|e| anyhow!("invalid --signals: {e}"))?;
    frame_budget(&config, baud)
        .check(&config)
        .map_err(|e| anyhow!("invalid --signals: {e} (--divider N: a frame every N ms)"))?;
    Ok(config)
}

/// Runs `record`.
pub fn run(args: Args) -> Result<()> {
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= MAX_DURATION_S) {
        bail!(
            "invalid --duration = {}: allowed a number of seconds in (0, {MAX_DURATION_S}]",
            crate::error::Num(args.duration)
        );
    }
    check_baud(args.baud).map_err(|e| anyhow!("invalid --baud: {e}"))?;
    let channel = parse_signals(&args.signals, args.divider, args.baud)?;
    if args.out.exists() {
        bail!(
            "invalid --out = {}: the session folder exists already (nothing was overwritten); \
             allowed a new folder",
            args.out.display()
        );
    }
    let source = if args.sim {
        let device =
            simulated_gimbal(args.seed, [None, None]).map_err(|e| anyhow!("--sim: {e}"))?;
        SourceChoice::Simulator(Box::new(device))
    } else {
        SourceChoice::Serial {
            port: args.port.clone().unwrap_or_default(),
        }
    };
    // The source (and the simulator's server) stays open for the whole recording.
    let source = open_source(source, args.baud)?;
    let client = &source.client;
    let recorder = Recorder::start(
        client,
        RecorderOptions {
            dir: args.out.clone(),
            channel: Some(channel),
            duration: Some(Duration::from_secs_f64(args.duration)),
        },
    )
    .map_err(|e| anyhow!("recording --out {}: {e:#}", args.out.display()))?;
    let interrupted = Arc::new(AtomicBool::new(false));
    on_interrupt(interrupted.clone());
    while recorder.is_running() && !interrupted.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
    }
    // The totals are printed even when the close failed (a full disk): what was written
    // stays in the folder, and the line says how much that is.
    let (summary, closed) = recorder.stop_with_summary();
    // Leave the channel off: the next user of the port starts from a quiet line.
    let _ = client.configure_channel(ChannelConfig::off());
    source.close();
    let s = summary
        .or_else(|| closed.as_ref().ok().and_then(|m| m.summary.clone()))
        .unwrap_or_default();
    let line = serde_json::json!({
        "frames": s.frames,
        "lost": s.lost,
        "crc_errors": s.crc_errors,
        "duration_s": s.duration_s,
        "bytes": s.bytes,
        "messages": s.messages,
        "framing_errors": s.framing_errors,
        "stop_reason": s.stop_reason,
        "path": args.out.display().to_string(),
    });
    println!("{line}");
    if let Err(e) = closed {
        bail!(
            "the recording stopped after {:.3} s: {e:#}; the session up to then is in {} \
             (opening it recovers what was written)",
            s.duration_s,
            args.out.display()
        );
    }
    if s.stop_reason == "device lost" {
        bail!(
            "the device was lost after {:.3} s; the session up to then is in {}",
            s.duration_s,
            args.out.display()
        );
    }
    Ok(())
}

/// Opens the device of `record` and `sweep` at `baud` ([`Source::open`]), the failure
/// worded for their options: `--port` for a port that cannot be opened, "no device answered"
/// (with the hint for a silent line) when the handshake fails.
pub(crate) fn open_source(choice: SourceChoice, baud: u32) -> Result<Source> {
    let what = match &choice {
        SourceChoice::Serial { port } => port.clone(),
        SourceChoice::Simulator(_) => "the simulator".to_string(),
        SourceChoice::Session { path, .. } => path.display().to_string(),
    };
    Source::open(choice, baud).map_err(|e| match e {
        SourceError::Port(e) => anyhow!("invalid --port = {what}: {e}"),
        SourceError::NoAnswer { error, .. } => anyhow!(
            "no device answered on {what} at {baud} baud: {error} ({})",
            crate::link::serial::silence_hint(baud)
        ),
        SourceError::Session(e) => anyhow!("{what}: {e}"),
    })
}

/// Sets `flag` on SIGINT or SIGTERM, so an interrupted recording still closes cleanly.
pub(crate) fn on_interrupt(flag: Arc<AtomicBool>) {
    use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
    use std::sync::OnceLock;
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    let _ = FLAG.set(flag);
    extern "C" fn handler(_: i32) {
        if let Some(f) = FLAG.get() {
            f.store(true, Ordering::SeqCst);
        }
    }
    let action = SigAction::new(
        SigHandler::Handler(handler),
        SaFlags::empty(),
        SigSet::empty(),
    );
    for sig in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
        let _ = unsafe { sigaction(sig, &action) };
    }
}
