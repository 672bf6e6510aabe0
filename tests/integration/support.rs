//! Fixtures the integration tests share: running the binary, the simulated servo unit served
//! on a pseudo-terminal by `gimbal-bench device --pty`, and an in-process simulator client.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use gimbal_bench::link::{
    Axis, ChannelConfig, Client, ClientConfig, Command as DeviceCommand, DeviceServer, Mode,
    ServerConfig, ServerHandle, SignalId, in_process_pair,
};
use gimbal_bench::session::{Recorder, RecorderOptions};
use gimbal_bench::sim::device::SimDevice;

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_gimbal-bench");

/// Runs the binary with `args`; returns its exit code (-1 if killed), stdout and stderr.
pub fn run_bin(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(BIN).args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Kills the child (one we started, by its handle) when the test ends, pass or fail.
pub struct Reap(pub Child);

impl Drop for Reap {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `gimbal-bench device --pty`; returns it and the pty path from its first line.
pub fn device_pty() -> (Reap, String) {
    let mut child = Command::new(BIN)
        .args(["device", "--pty"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let path = line
        .trim()
        .strip_prefix("pty: ")
        .unwrap_or_else(|| panic!("first line {line:?}"))
        .to_string();
    (Reap(child), path)
}

/// A client connected in process to the simulated servo unit (noise seeded by `seed`).
pub fn sim_client(seed: u64) -> (Client, ServerHandle<SimDevice>) {
    let (host, dev) = in_process_pair();
    let server =
        DeviceServer::new(SimDevice::new(seed).unwrap(), dev, ServerConfig::default()).spawn();
    let client = Client::connect(host, ClientConfig::default()).unwrap();
    (client, server)
}

/// Signal ids by catalogue name.
pub fn signal_ids(names: &[&str]) -> Vec<SignalId> {
    names
        .iter()
        .map(|n| SignalId::from_name(n).unwrap_or_else(|| panic!("no signal {n}")))
        .collect()
}

/// Starts recording `c` into `dir`: the test channel `signals` at 1 kHz (`None`: the one in
/// force), for `duration` (`None`: until stopped).
pub fn record(
    c: &Client,
    dir: &Path,
    signals: Option<&[&str]>,
    duration: Option<Duration>,
) -> Recorder {
    let channel = signals.map(|names| ChannelConfig::new(1, &signal_ids(names)).unwrap());
    Recorder::start(
        c,
        RecorderOptions {
            dir: dir.to_path_buf(),
            channel,
            duration,
        },
    )
    .unwrap()
}

/// Puts the traverse axis in speed mode with a demand of `rad_s`, both acknowledged.
pub fn traverse_speed_step(c: &Client, rad_s: f64) {
    c.call(DeviceCommand::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    c.call(DeviceCommand::SetDemand {
        axis: Axis::Traverse,
        value: rad_s,
    })
    .unwrap();
}
