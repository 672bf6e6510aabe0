//! `gimbal-bench conform`: runs the conformance suite (`conform::run`) against a device on a
//! serial port (a servo unit, the device kit's reference firmware, `device --pty`) or against
//! the built-in simulator, prints the table (or `--json`) and exits 0 only when every check
//! that applies to the device passed.

use anyhow::{Result, anyhow, bail};
use clap::Args as ClapArgs;

use crate::conform::{self, Options};
use crate::link::channel::check_baud;
use crate::link::{DEFAULT_BAUD, DeviceServer, Pacing, ServerConfig, in_process_pair, serial};
use crate::sim::device::SimDevice;

/// Arguments of `conform`.
#[derive(Debug, ClapArgs)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["port", "sim"])))]
pub struct Args {
    /// Serial port of the device (or the path a pseudo-terminal device printed).
    #[arg(long)]
    pub port: Option<String>,
    /// Line rate of the port, 8N1.
    #[arg(long, default_value_t = DEFAULT_BAUD)]
    pub baud: u32,
    /// Check the built-in simulator (in-process, paced at real time) instead of a port.
    #[arg(long)]
    pub sim: bool,
    /// Leave out the checks that move an axis (for a unit on a bench that must not move).
    #[arg(long)]
    pub no_motion: bool,
    /// Print the report as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `conform`; the error of a device that does not conform says how many checks failed.
pub fn run(args: Args) -> Result<()> {
    check_baud(args.baud).map_err(|e| anyhow!("invalid --baud: {e}"))?;
    let opts = Options {
        motion: !args.no_motion,
        baud: args.baud,
    };
    let mut _server = None;
    let transport = if args.sim {
        let device = SimDevice::new(1).map_err(|e| anyhow!("--sim: {e}"))?;
        let (host, dev) = in_process_pair();
        let config = ServerConfig {
            pacing: Pacing::RealTime,
            baud: args.baud,
            ..ServerConfig::default()
        };
        _server = Some(DeviceServer::new(device, dev, config).spawn());
        host
    } else {
        let path = args.port.as_deref().unwrap_or_default();
        serial::open(path, args.baud).map_err(|e| anyhow!("invalid --port = {path}: {e}"))?
    };
    let report = conform::run(transport, &opts);
    if args.json {
        println!("{}", conform::report::json(&report));
    } else {
        print!("{}", conform::report::table(&report));
    }
    if report.conforms() {
        Ok(())
    } else {
        let failed = report.failed();
        bail!(
            "the device does not conform: {} check(s) failed ({})",
            failed.len(),
            failed.join(", ")
        )
    }
}
