//! Fixtures the integration tests share: running the binary, the simulated servo unit served
//! on a pseudo-terminal by `gimbal-bench device --pty`, and an in-process simulator client.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crossbeam_channel::Receiver;
use gimbal_bench::link::{
    Axis, ChannelConfig, Client, ClientConfig, Command as DeviceCommand, DeviceServer, Mode,
    ServerConfig, ServerHandle, SignalId, StatusFlags, TelemetrySample, in_process_pair,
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
    device_pty_with(&[])
}

/// `gimbal-bench device --pty` with more arguments (e.g. `--model FILE`).
pub fn device_pty_with(extra: &[&str]) -> (Reap, String) {
    let mut args = vec!["device", "--pty"];
    args.extend_from_slice(extra);
    pty_program(BIN, &args)
}

/// Starts a program that serves a device on a pseudo-terminal and prints `pty: /dev/pts/N`
/// as its first line (`device --pty`, the device kit's reference firmware); returns it and
/// the path.
pub fn pty_program(program: &str, args: &[&str]) -> (Reap, String) {
    let mut child = Command::new(program)
        .args(args)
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

/// A watchdog trip as the telemetry shows it, in device time.
#[derive(Debug)]
pub struct WatchdogTrip {
    /// Device time (µs) of the first frame that shows the host's last command applied, and of
    /// the first frame with the WATCHDOG status bit.
    pub last_command_us: u64,
    pub trip_us: u64,
    /// Wall time from just before the last command was sent until the trip frame arrived.
    pub wall: Duration,
    /// Whether the client retried a command meanwhile (a late retry would reach the device
    /// after the last command and feed the watchdog later).
    pub retried: bool,
    /// Every frame from just before the last command to the trip frame, in order.
    pub frames: Vec<TelemetrySample>,
}

impl WatchdogTrip {
    /// Host silence the device waited for, in device ms: from the tick that applied the
    /// host's last frame to the tick that tripped.
    pub fn device_ms(&self) -> f64 {
        (self.trip_us - self.last_command_us) as f64 / 1e3
    }
}

/// Stops `c`'s heartbeat, sends `flush` and then `last`, and follows the telemetry on `rx`
/// (a 1 kHz test channel, its only reader, with signals that show `last` applied: `applied`
/// is false before it and true on the first frame after it) until the device's watchdog
/// trips. The deadline, 10 s, is only a generous bound on host-side delays.
///
/// `last` is certainly the host's last frame: the client sends its heartbeat from its receive
/// thread, which reads the switch once per turn, so a heartbeat decided on before the switch
/// was turned off has left before that thread handles `flush`'s answer; `last` is sent after
/// that answer. (A retried command could still follow it: `retried` says so.)
pub fn watchdog_trip(
    c: &Client,
    rx: &Receiver<TelemetrySample>,
    flush: DeviceCommand,
    last: DeviceCommand,
    applied: impl Fn(&TelemetrySample) -> bool,
) -> WatchdogTrip {
    c.set_heartbeat(false);
    c.call(flush).unwrap();
    let retries = c.health().retries;
    while rx.try_recv().is_ok() {}
    let sent = Instant::now();
    c.call(last).unwrap();
    let deadline = sent + Duration::from_secs(10);
    let mut frames: Vec<TelemetrySample> = Vec::new();
    loop {
        let s = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("no watchdog trip within 10 s");
        if let Some(p) = frames.last() {
            assert_eq!(
                s.time_us - p.time_us,
                1000,
                "telemetry gap after {} µs",
                p.time_us
            );
        }
        frames.push(s);
        if s.status.has(StatusFlags::WATCHDOG) {
            break;
        }
    }
    let wall = sent.elapsed();
    let last_command_us = frames
        .iter()
        .find(|s| applied(s))
        .expect("no frame shows the last command applied")
        .time_us;
    WatchdogTrip {
        last_command_us,
        trip_us: frames.last().unwrap().time_us,
        wall,
        retried: c.health().retries != retries,
        frames,
    }
}

/// Checks a trip against the documented watchdog (docs/protocol.md): the device trips once
/// the host has been silent for `watchdog` of its own time — exactly, in device ms. In wall
/// time only what load cannot break: a real-time device server runs at most 100 ms behind
/// the clock (then it skips ticks) and catches up, so no trip comes 100 ms early.
pub fn assert_watchdog_trip(trip: &WatchdogTrip, watchdog: Duration) {
    let want = watchdog.as_secs_f64() * 1e3;
    if trip.retried {
        // A retry of the last command may have fed the watchdog after it.
        assert!(trip.device_ms() >= want, "{trip:?}");
    } else {
        assert_eq!(
            trip.device_ms(),
            want,
            "device time from the last command to the trip"
        );
    }
    assert!(
        trip.wall + Duration::from_millis(100) >= watchdog,
        "tripped {:?} after the last command",
        trip.wall
    );
}

/// The identification tests' axis: the shipped traverse model with its own J (0.0712 kg·m²),
/// delay (4.8 ms) and three bi-quads (41/47.5, 96/104, 150/172 Hz), none of them the shipped
/// ones; everything else (noise, bias, quantization, cable coupling) the shipped model's.
pub fn recovery_model() -> gimbal_bench::plant::AxisModel {
    use gimbal_bench::plant::{Axis, AxisModel, Biquad};
    let mut m = AxisModel::default_for(Axis::Traverse);
    m.inertia_kg_m2 = 0.0712;
    m.delay_s = 4.8e-3;
    m.biquads = vec![
        Biquad {
            zero_freq_hz: 41.0,
            zero_damping: 0.06,
            pole_freq_hz: 47.5,
            pole_damping: 0.05,
        },
        Biquad {
            zero_freq_hz: 96.0,
            zero_damping: 0.04,
            pole_freq_hz: 104.0,
            pole_damping: 0.035,
        },
        Biquad {
            zero_freq_hz: 150.0,
            zero_damping: 0.07,
            pole_freq_hz: 172.0,
            pole_damping: 0.09,
        },
    ];
    m.validate().unwrap();
    m
}
