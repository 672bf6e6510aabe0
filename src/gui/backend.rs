//! Where the console's device is: the built-in simulator (in-process transport), a serial
//! port, or a recorded session. Connecting runs as a [`Job`] so the window never waits for a
//! device; the result arrives with a repaint and the app polls it.

use super::job::{Job, Repaint};
use crate::link::{
    Client, ClientConfig, Command, DEFAULT_BAUD, DeviceBackend, DeviceServer, Event, Hello,
    LinkError, Nack, ParamId, ServerConfig, ServerHandle, SignalId, StatusFlags, Transport,
    in_process_pair,
};
use crate::plant::AxisModel;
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
    let mut config = crate::sim::unit::UnitConfig::thesis_defaults(seed)
        .map_err(|e| format!("building the simulated gimbal: {e}"))?;
    config.traverse = models[0].clone();
    config.elevation = models[1].clone();
    crate::sim::device::SimDevice::with_config(config)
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

/// Adapter so a boxed backend can run in a [`DeviceServer`].
pub struct DynBackend(pub Box<dyn DeviceBackend>);

impl DeviceBackend for DynBackend {
    fn hello(&self) -> Hello {
        self.0.hello()
    }
    fn handle(&mut self, cmd: &Command) -> Result<Option<f64>, Nack> {
        self.0.handle(cmd)
    }
    fn get_param(&self, id: ParamId) -> Option<f64> {
        self.0.get_param(id)
    }
    fn set_param(&mut self, id: ParamId, value: f64) -> Result<f64, Nack> {
        self.0.set_param(id, value)
    }
    fn tick(&mut self) {
        self.0.tick()
    }
    fn signal(&self, id: SignalId) -> f64 {
        self.0.signal(id)
    }
    fn supports_signal(&self, id: SignalId) -> bool {
        self.0.supports_signal(id)
    }
    fn status(&self) -> StatusFlags {
        self.0.status()
    }
    fn poll_event(&mut self) -> Option<Event> {
        self.0.poll_event()
    }
    fn watchdog_tripped(&mut self) {
        self.0.watchdog_tripped()
    }
    fn set_shaping(
        &mut self,
        axis: crate::link::Axis,
        shaping: &crate::shaping::Shaping,
    ) -> Result<crate::shaping::Shaping, Nack> {
        self.0.set_shaping(axis, shaping)
    }
    fn shaping(&self, axis: crate::link::Axis) -> Result<crate::shaping::Shaping, Nack> {
        self.0.shaping(axis)
    }
    fn set_controller_sos(
        &mut self,
        axis: crate::link::Axis,
        integral: &crate::link::WireSections,
        derivative: &crate::link::WireSections,
    ) -> Result<crate::link::WireSos, Nack> {
        self.0.set_controller_sos(axis, integral, derivative)
    }
    fn set_chain_sos(
        &mut self,
        axis: crate::link::Axis,
        sections: &crate::link::WireSections,
    ) -> Result<crate::link::WireSos, Nack> {
        self.0.set_chain_sos(axis, sections)
    }
    fn sos(
        &self,
        axis: crate::link::Axis,
        which: crate::link::SosWhich,
    ) -> Result<crate::link::WireSos, Nack> {
        self.0.sos(axis, which)
    }
}

/// A live connection: the client, and the in-process device server when simulating.
pub struct Connection {
    pub client: Client,
    pub hello: Hello,
    pub description: String,
    /// Keeps the simulator's server thread alive; dropped (stopped) on disconnect.
    server: Option<ServerHandle<DynBackend>>,
    /// Keeps a session replay running; dropped (stopped) on disconnect.
    replay: Option<crate::session::replay::Replay>,
    /// Line rate, for the test channel budget.
    pub baud: u32,
}

impl Connection {
    /// True when the device is the in-process simulator (built on the models given to
    /// [`connect`]).
    pub fn is_simulated(&self) -> bool {
        self.server.is_some()
    }

    /// The replay behind this connection, if it is one.
    pub fn replay(&self) -> Option<&crate::session::replay::Replay> {
        self.replay.as_ref()
    }

    /// Closes the link and stops the simulator, if any.
    pub fn close(mut self) {
        self.client.close();
        if let Some(s) = self.server.take() {
            let _ = s.stop();
        }
        drop(self.replay.take());
    }
}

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
    let (transport, server, baud): (Transport, Option<ServerHandle<DynBackend>>, u32) = match choice
    {
        BackendChoice::Simulator => {
            let make = simulator.ok_or_else(|| {
                "the built-in simulator is not part of this build yet; choose a serial port"
                    .to_string()
            })?;
            let (host, device) = in_process_pair();
            let server =
                DeviceServer::new(DynBackend(make(models)?), device, ServerConfig::default())
                    .spawn();
            (host, Some(server), DEFAULT_BAUD)
        }
        BackendChoice::Serial { port, baud } => {
            let t = crate::link::serial::open(port, *baud).map_err(|e| e.to_string())?;
            (t, None, *baud)
        }
        BackendChoice::Session {
            path,
            from_s,
            speed,
        } => {
            // A replay is a passive client fed from the recording at its recorded pace.
            use crate::session::reader::SessionReader;
            use crate::session::replay::{Replay, ReplayPacing};
            let reader = SessionReader::open(path).map_err(|e| format!("{e:#}"))?;
            let replay = Replay::start_at(
                &reader,
                ReplayPacing::RecordedTime { speed: *speed },
                *from_s,
            )
            .map_err(|e| format!("{e:#}"))?;
            let client = replay.client().clone();
            let hello = client.hello();
            return Ok(Connection {
                client,
                hello,
                description: format!("replay of {}", path.display()),
                server: None,
                replay: Some(replay),
                baud: DEFAULT_BAUD,
            });
        }
    };
    let description = transport.description.clone();
    let config = ClientConfig {
        baud,
        ..ClientConfig::default()
    };
    let serial = matches!(choice, BackendChoice::Serial { .. });
    let client = Client::connect(transport, config).map_err(|e: LinkError| {
        if serial {
            format!("{e} ({})", crate::link::serial::silence_hint(baud))
        } else {
            e.to_string()
        }
    })?;
    let hello = client.hello();
    Ok(Connection {
        client,
        hello,
        description,
        server,
        replay: None,
        baud,
    })
}
