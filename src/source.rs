//! Opening a source of telemetry: the simulated gimbal in this process, a servo unit on a
//! serial port, or a recorded session replayed — the one rule the CLI (`record`, `sweep`) and
//! the console's connection bar both follow. The simulator is reached exactly as hardware is,
//! through a [`DeviceServer`] on an in-process transport at real-time pacing; a replay is a
//! passive client fed from the recording. What failed comes back as a [`SourceError`] that
//! says which step (building the simulator, opening the port, the handshake, the session),
//! so each front end words it for its own options.

use std::path::PathBuf;

use crate::link::{
    Client, ClientConfig, Command, DeviceBackend, DeviceServer, Event, Hello, LinkError, Nack,
    ParamId, ServerConfig, ServerHandle, SignalId, StatusFlags, Transport, in_process_pair,
};
use crate::plant::AxisModel;
use crate::session::reader::SessionReader;
use crate::session::replay::{Replay, ReplayPacing};
use crate::sim::device::SimDevice;
use crate::sim::unit::UnitConfig;

/// Which source to open.
pub enum SourceChoice {
    /// A device backend served in this process (the simulated gimbal, or a test's device).
    Simulator(Box<dyn DeviceBackend>),
    /// A serial port (RS422 adapter), 8N1.
    Serial { port: String },
    /// A recorded session, replayed from `from_s` s into it at `speed` × its recorded pace.
    Session {
        path: PathBuf,
        from_s: f64,
        speed: f64,
    },
}

/// Why a source could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The serial port could not be opened (missing, busy, a bad rate).
    #[error("{0}")]
    Port(LinkError),
    /// The transport opened but no device completed the handshake (`serial`: on a port).
    #[error("{error}")]
    NoAnswer {
        error: LinkError,
        serial: bool,
        baud: u32,
    },
    /// The session could not be read or replayed.
    #[error("{0}")]
    Session(String),
}

impl SourceError {
    /// The handshake's failure with the hint for a silent line where the line is a port.
    pub fn with_hint(&self) -> String {
        match self {
            SourceError::NoAnswer {
                error,
                serial: true,
                baud,
            } => format!("{error} ({})", crate::link::serial::silence_hint(*baud)),
            other => other.to_string(),
        }
    }
}

/// The thesis's simulated gimbal (its controllers and loop settings) with noise seed `seed`,
/// an axis's model replaced where `models` gives one (traverse, elevation).
pub fn simulated_gimbal(
    seed: u64,
    models: [Option<AxisModel>; 2],
) -> crate::error::Result<SimDevice> {
    let mut config = UnitConfig::thesis_defaults(seed)?;
    let [traverse, elevation] = models;
    if let Some(m) = traverse {
        config.traverse = m;
    }
    if let Some(m) = elevation {
        config.elevation = m;
    }
    SimDevice::with_config(config)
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

/// An open source: the client, and what keeps the simulator's server or the replay running.
pub struct Source {
    pub client: Client,
    pub hello: Hello,
    /// The transport's description (`in-process`, the port's path) or the replay's.
    pub description: String,
    /// Keeps the simulator's server thread alive; dropped (stopped) on close.
    server: Option<ServerHandle<DynBackend>>,
    /// Keeps a session replay running; dropped (stopped) on close.
    replay: Option<Replay>,
    /// Line rate, for the test channel budget.
    pub baud: u32,
}

impl Source {
    /// Opens `choice` at `baud` (the simulator's server checks the test channel's budget at
    /// it too, as a device on a line of that rate does). Blocks for the handshake.
    pub fn open(choice: SourceChoice, baud: u32) -> Result<Source, SourceError> {
        let (transport, server, serial): (Transport, _, bool) = match choice {
            SourceChoice::Simulator(device) => {
                let (host, dev) = in_process_pair();
                let server = DeviceServer::new(
                    DynBackend(device),
                    dev,
                    ServerConfig {
                        baud,
                        ..ServerConfig::default()
                    },
                )
                .spawn();
                (host, Some(server), false)
            }
            SourceChoice::Serial { port } => (
                crate::link::serial::open(&port, baud).map_err(SourceError::Port)?,
                None,
                true,
            ),
            SourceChoice::Session {
                path,
                from_s,
                speed,
            } => {
                let reader = SessionReader::open(&path)
                    .map_err(|e| SourceError::Session(format!("{e:#}")))?;
                let replay =
                    Replay::start_at(&reader, ReplayPacing::RecordedTime { speed }, from_s)
                        .map_err(|e| SourceError::Session(format!("{e:#}")))?;
                let client = replay.client().clone();
                let hello = client.hello();
                return Ok(Source {
                    client,
                    hello,
                    description: format!("replay of {}", path.display()),
                    server: None,
                    replay: Some(replay),
                    baud: crate::link::DEFAULT_BAUD,
                });
            }
        };
        let description = transport.description.clone();
        let client = Client::connect(
            transport,
            ClientConfig {
                baud,
                ..ClientConfig::default()
            },
        )
        .map_err(|error| SourceError::NoAnswer {
            error,
            serial,
            baud,
        })?;
        let hello = client.hello();
        Ok(Source {
            client,
            hello,
            description,
            server,
            replay: None,
            baud,
        })
    }

    /// True when the device is served in this process (the simulator).
    pub fn is_simulated(&self) -> bool {
        self.server.is_some()
    }

    /// The replay behind this source, if it is one.
    pub fn replay(&self) -> Option<&Replay> {
        self.replay.as_ref()
    }

    /// Closes the link and stops the simulator or the replay, if any.
    pub fn close(mut self) {
        self.client.close();
        if let Some(s) = self.server.take() {
            let _ = s.stop();
        }
        drop(self.replay.take());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_simulator_opens_and_a_missing_port_or_session_says_which() {
        let device = simulated_gimbal(1, [None, None]).unwrap();
        let s = Source::open(SourceChoice::Simulator(Box::new(device)), 921_600).unwrap();
        assert!(s.is_simulated());
        assert_eq!(s.hello.kind, crate::link::DeviceKind::Simulated);
        s.close();
        let e = Source::open(
            SourceChoice::Serial {
                port: "/nonexistent/tty".into(),
            },
            921_600,
        )
        .err()
        .unwrap();
        assert!(
            matches!(e, SourceError::Port(LinkError::PortNotFound(_))),
            "{e}"
        );
        let e = Source::open(
            SourceChoice::Session {
                path: "/nonexistent/session".into(),
                from_s: 0.0,
                speed: 1.0,
            },
            921_600,
        )
        .err()
        .unwrap();
        assert!(matches!(e, SourceError::Session(_)), "{e}");
    }
}
