//! Where the console's device is: the built-in simulator (in-process transport), a serial
//! port, or a recorded session. Connecting runs as a [`Job`] so the window never waits for a
//! device; the result arrives with a repaint and the app polls it.

use super::job::{Job, Repaint};
use crate::link::{DEFAULT_BAUD, DeviceBackend};
use crate::plant::AxisModel;
use crate::source::SourceChoice;
use std::path::PathBuf;
use std::sync::Arc;

/// Makes a fresh simulated servo unit (one per connection) on the given axis models (traverse,
/// elevation: the console's models in use), or says why it cannot.
pub type SimFactory =
    Arc<dyn Fn(&[AxisModel; 2]) -> Result<Box<dyn DeviceBackend>, String> + Send + Sync>;

/// The built-in simulator: the thesis's gimbal ([`crate::sim::device::SimDevice`], its
/// controllers and loop settings) on the models given, with a fresh seed per connection. Tests
/// may inject another device through [`LaunchOptions::simulator`].
pub fn builtin_simulator() -> Option<SimFactory> {
    Some(Arc::new(|models: &[AxisModel; 2]| {
        let seed = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64);
        simulated_gimbal(seed, models)
    }))
}

/// The built-in simulator with a fixed seed (tests, the screenshot tool).
pub fn seeded_simulator(seed: u64) -> SimFactory {
    Arc::new(move |models: &[AxisModel; 2]| simulated_gimbal(seed, models))
}

/// The thesis's simulated gimbal on `models`.
fn simulated_gimbal(seed: u64, models: &[AxisModel; 2]) -> Result<Box<dyn DeviceBackend>, String> {
    crate::source::simulated_gimbal(seed, [Some(models[0].clone()), Some(models[1].clone())])
        .map(|d| Box::new(d) as Box<dyn DeviceBackend>)
        .map_err(|e| format!("building the simulated gimbal: {e}"))
}

/// Which device to talk to.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum BackendChoice {
    /// The simulated gimbal inside this process.
    #[default]
    Simulator,
    /// A serial port (RS422 adapter) at a baud rate, 8N1.
    Serial { port: String, baud: u32 },
    /// A recorded session directory to replay, from `from_s` seconds into the recording, at
    /// `speed` times its recorded pace.
    Session {
        path: PathBuf,
        #[serde(default)]
        from_s: f64,
        #[serde(default = "real_time")]
        speed: f64,
    },
}

/// The replay speeds the console offers.
pub const REPLAY_SPEEDS: [f64; 6] = [0.25, 0.5, 1.0, 2.0, 5.0, 10.0];

fn real_time() -> f64 {
    1.0
}

impl BackendChoice {
    /// Short description for the connection bar and the log.
    pub fn describe(&self) -> String {
        match self {
            BackendChoice::Simulator => "built-in simulator".into(),
            BackendChoice::Serial { port, baud } => format!("serial {port} @ {baud} 8N1"),
            BackendChoice::Session {
                path,
                from_s,
                speed,
            } => {
                let mut d = format!("session {}", path.display());
                if *from_s > 0.0 {
                    d += &format!(" from {from_s} s");
                }
                if *speed != 1.0 {
                    d += &format!(" at {speed}×");
                }
                d
            }
        }
    }
}

/// How the console starts.
#[derive(Clone, Default)]
pub struct LaunchOptions {
    /// Device to connect to at start (`None`: the last one used, or the simulator).
    pub backend: Option<BackendChoice>,
    /// Connect at start.
    pub autoconnect: bool,
    /// The simulator to use for [`BackendChoice::Simulator`] (default: [`builtin_simulator`]).
    pub simulator: Option<SimFactory>,
    /// Do not read or write persisted settings (tests).
    pub ephemeral: bool,
}

/// A live connection: the client, and the in-process device server when simulating (the
/// library's [`crate::source::Source`], opened as the CLI opens it).
pub use crate::source::{DynBackend, Source as Connection};

/// Starts connecting in the background; the job yields the connection or the reason it
/// failed, in words.
pub fn connect_async(
    choice: BackendChoice,
    simulator: Option<SimFactory>,
    models: [AxisModel; 2],
    repaint: &Repaint,
) -> Job<Result<Connection, String>> {
    Job::spawn("connect", repaint, move |_| {
        connect(&choice, simulator, &models)
    })
}

/// Connects now (blocking; call from a background thread); a simulator is built on `models`.
pub fn connect(
    choice: &BackendChoice,
    simulator: Option<SimFactory>,
    models: &[AxisModel; 2],
) -> Result<Connection, String> {
    let source = match choice {
        BackendChoice::Simulator => {
            let make = simulator.ok_or_else(|| {
                "the built-in simulator is not part of this build yet; choose a serial port"
                    .to_string()
            })?;
            SourceChoice::Simulator(make(models)?)
        }
        BackendChoice::Serial { port, .. } => SourceChoice::Serial { port: port.clone() },
        BackendChoice::Session {
            path,
            from_s,
            speed,
        } => SourceChoice::Session {
            path: path.clone(),
            from_s: *from_s,
            speed: *speed,
        },
    };
    let baud = match choice {
        BackendChoice::Serial { baud, .. } => *baud,
        _ => DEFAULT_BAUD,
    };
    Connection::open(source, baud).map_err(|e| e.with_hint())
}
