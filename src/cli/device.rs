//! `gimbal-bench device --pty`: serves the simulated servo unit (both axes) on a
//! pseudo-terminal, paced at real time, so any serial client (this tool's `record` and GUI
//! included) can connect to it as to hardware. Optional link faults test the host side.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Result, bail};
use clap::Args as ClapArgs;

use crate::link::message::LinkFaults;
use crate::link::{DeviceServer, Pacing, ServerConfig, pty};
use crate::sim::device::SimDevice;

/// Arguments of `device`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Serve on a new pseudo-terminal (prints `pty: /dev/pts/N` first).
    #[arg(long)]
    pub pty: bool,
    /// Noise seed of the simulated gimbal.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Probability that each sent bit is flipped, in [0, 0.01].
    #[arg(long, default_value_t = 0.0)]
    pub bit_flip_rate: f64,
    /// Probability that each sent byte is dropped, in [0, 0.1].
    #[arg(long, default_value_t = 0.0)]
    pub drop_rate: f64,
    /// Probability that a random byte is inserted before each sent byte, in [0, 0.1].
    #[arg(long, default_value_t = 0.0)]
    pub insert_rate: f64,
    /// One stall of the device's output, in ms, at start (0: none).
    #[arg(long, default_value_t = 0)]
    pub stall_ms: u32,
    /// Axis model file(s) replacing the shipped model of the axis each names (repeatable:
    /// one per axis), e.g. what `ident` wrote.
    #[arg(long)]
    pub model: Vec<std::path::PathBuf>,
}

/// Runs `device`.
pub fn run(args: Args) -> Result<()> {
    if !args.pty {
        bail!(
            "missing --pty: the simulated device serves on a pseudo-terminal (gimbal-bench device --pty)"
        );
    }
    // The device's own check of SetLinkFaults, its fields named as the options.
    let faults = LinkFaults {
        bit_flip_rate: args.bit_flip_rate,
        drop_rate: args.drop_rate,
        insert_rate: args.insert_rate,
        stall_ms: args.stall_ms,
    };
    faults.validate().map_err(|mut e| {
        e.name = format!("--{}", e.name.replace('_', "-"));
        anyhow::anyhow!(e)
    })?;
    let mut config = crate::sim::unit::UnitConfig::thesis_defaults(args.seed)?;
    let mut given = Vec::new();
    for path in &args.model {
        let m = crate::plant::AxisModel::load(path)
            .map_err(|e| anyhow::anyhow!("invalid --model: {e}"))?;
        if given.contains(&m.axis) {
            bail!(
                "invalid --model {}: a second {} model; allowed one model per axis",
                path.display(),
                m.axis
            );
        }
        given.push(m.axis);
        match m.axis {
            crate::axis::Axis::Traverse => config.traverse = m,
            crate::axis::Axis::Elevation => config.elevation = m,
        }
    }
    let device = SimDevice::with_config(config)?;
    let port = pty::open()?;
    let mut server = DeviceServer::new(
        device,
        port.transport,
        ServerConfig {
            pacing: Pacing::RealTime,
            ..ServerConfig::default()
        },
    );
    server.set_link_faults(faults);
    println!("pty: {}", port.slave_path);
    use std::io::Write;
    let _ = std::io::stdout().flush();
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [
        nix::sys::signal::Signal::SIGINT,
        nix::sys::signal::Signal::SIGTERM,
    ] {
        let flag = stop.clone();
        // Stop cleanly on Ctrl-C / SIGTERM; SIGKILL needs no cleanup.
        let _ = signal_flag(sig, flag);
    }
    server.run(&stop);
    Ok(())
}

/// Sets `flag` when `sig` arrives.
fn signal_flag(sig: nix::sys::signal::Signal, flag: Arc<AtomicBool>) -> Result<()> {
    use std::sync::OnceLock;
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    let _ = FLAG.set(flag);
    extern "C" fn on_signal(_: i32) {
        if let Some(f) = FLAG.get() {
            f.store(true, Ordering::SeqCst);
        }
    }
    let action = nix::sys::signal::SigAction::new(
        nix::sys::signal::SigHandler::Handler(on_signal),
        nix::sys::signal::SaFlags::empty(),
        nix::sys::signal::SigSet::empty(),
    );
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe { nix::sys::signal::sigaction(sig, &action) }
        .map_err(|e| anyhow::anyhow!("cannot install a handler for {sig}: {e}"))?;
    Ok(())
}
