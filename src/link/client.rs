//! The host side: ONE client API through which the GUI, the recorder and the CLI talk to a
//! device over any transport.
//!
//! A [`Client`] is a cheap `Clone` handle. It owns a background thread that decodes what the
//! device sends, matches ACK/NACK to pending commands, resends commands that time out (same
//! command id; the device applies a command once), sends a heartbeat every 50 ms, detects a
//! silent device, unpacks telemetry into a bounded channel and copies the raw received bytes
//! to any raw tap (for the recorder, exactly as received).

use super::channel::{Budget, ChannelConfig, DEFAULT_BAUD, MAX_SIGNALS, frame_budget};
use super::error::LinkError;
use super::frame::{Decoder, DecoderStats, Encoder, MAX_ENCODED};
use super::message::{
    AckValue, Command, DeviceMsg, Event, Hello, StatusFlags, encode_command, parse_device,
};
use super::params::ParamId;
use super::signals::SignalId;
use super::transport::Transport;
use crossbeam_channel::{
    Receiver, RecvTimeoutError, SendTimeoutError, Sender, TrySendError, bounded, unbounded,
};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Client settings.
#[derive(Debug, Clone, Copy)]
pub struct ClientConfig {
    /// Line rate, for the budget check before `ConfigureChannel`.
    pub baud: u32,
    /// Heartbeat period (the device's watchdog trips after 250 ms of silence).
    pub heartbeat: Duration,
    /// Wait for an answer before resending a command.
    pub try_timeout: Duration,
    /// Sends of one command in all (first try included).
    pub tries: u32,
    /// Decoded telemetry frames buffered for the consumer; more are dropped and counted.
    pub telemetry_capacity: usize,
    /// Device silence after which the link counts as disconnected.
    pub silence_timeout: Duration,
}

impl Default for ClientConfig {
    fn default() -> Self {
        ClientConfig {
            baud: DEFAULT_BAUD,
            heartbeat: Duration::from_millis(50),
            try_timeout: Duration::from_millis(100),
            tries: 4,
            telemetry_capacity: 8192,
            silence_timeout: Duration::from_millis(500),
        }
    }
}

/// An acknowledged result, owned.
// The sections of a `Sos` reply stay inline, as in the message they came in.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    None,
    /// The value the device applied.
    Value(f64),
    /// A parameter as the device now holds it.
    Param(ParamId, f64),
    Hello(Hello),
    Params(Vec<(ParamId, f64)>),
    /// The test channel configuration in force and its id.
    Config {
        config_id: u8,
        config: ChannelConfig,
    },
    /// The loop shaping in force on an axis (answer to `SetShaping` and `GetShaping`).
    Shaping {
        axis: super::signals::Axis,
        shaping: crate::shaping::Shaping,
    },
    /// The sections in force on an axis (answer to `SetControllerSos`, `SetChainSos`, `GetSos`).
    Sos {
        axis: super::signals::Axis,
        sos: super::sos::WireSos,
    },
}

impl<'a> From<AckValue<'a>> for Reply {
    fn from(v: AckValue<'a>) -> Self {
        match v {
            AckValue::None => Reply::None,
            AckValue::Value(x) => Reply::Value(x),
            AckValue::Param(id, x) => Reply::Param(id, x),
            AckValue::Hello(h) => Reply::Hello(h),
            AckValue::Params(l) => Reply::Params(l.iter().collect()),
            AckValue::Config { config_id, config } => Reply::Config { config_id, config },
            AckValue::Shaping { axis, shaping } => Reply::Shaping {
                axis,
                shaping: shaping.to_shaping(),
            },
            AckValue::Sos { axis, sos } => Reply::Sos { axis, sos },
        }
    }
}

/// What [`Client::apply_controller`] got acknowledged.
#[derive(Debug, Clone, PartialEq)]
pub struct AppliedController {
    /// Every parameter sent, with the value the device holds.
    pub params: Vec<(ParamId, f64)>,
    /// The sections in force, on a device that takes them.
    pub sos: Option<super::sos::WireSos>,
}

/// One telemetry frame, unpacked (SI units), with 64-bit device time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TelemetrySample {
    /// Frame sequence number.
    pub seq: u16,
    /// Device time in µs, extended past the 32-bit wrap.
    pub time_us: u64,
    pub status: StatusFlags,
    pub config_id: u8,
    /// The configuration the values follow.
    pub config: ChannelConfig,
    values: [f64; MAX_SIGNALS],
}

impl TelemetrySample {
    /// The values in configuration order.
    pub fn values(&self) -> &[f64] {
        &self.values[..self.config.signals().len()]
    }
    /// The value of one signal, if configured.
    pub fn get(&self, id: SignalId) -> Option<f64> {
        self.config.index_of(id).map(|i| self.values[i])
    }
}

/// Keeps the sample layouts announced in a device → host stream (Config ACKs and
/// ChannelConfig events), so telemetry can be unpacked — live, or when a recorder replays
/// stored bytes through a [`Decoder`].
#[derive(Debug, Clone, Default)]
pub struct LayoutTracker {
    layouts: HashMap<u8, ChannelConfig>,
    last_time: Option<u32>,
    wraps: u64,
}

impl LayoutTracker {
    /// An empty tracker.
    pub fn new() -> Self {
        Self::default()
    }
    /// Learns from a message; returns the unpacked sample for telemetry with a known layout.
    pub fn observe(&mut self, seq: u16, msg: &DeviceMsg<'_>) -> Option<TelemetrySample> {
        match *msg {
            DeviceMsg::Ack {
                value: AckValue::Config { config_id, config },
                ..
            }
            | DeviceMsg::Event(Event::ChannelConfig { config_id, config }) => {
                self.layouts.insert(config_id, config);
                None
            }
            DeviceMsg::Telemetry(t) => {
                let config = *self.layouts.get(&t.config_id)?;
                let mut values = [0.0; MAX_SIGNALS];
                t.values_into(&config, &mut values).ok()?;
                if let Some(last) = self.last_time
                    && t.time_us < last
                {
                    self.wraps += 1;
                }
                self.last_time = Some(t.time_us);
                Some(TelemetrySample {
                    seq,
                    time_us: (self.wraps << 32) | t.time_us as u64,
                    status: t.status,
                    config_id: t.config_id,
                    config,
                    values,
                })
            }
            _ => None,
        }
    }
    /// The layout of a configuration id, if announced.
    pub fn layout(&self, config_id: u8) -> Option<ChannelConfig> {
        self.layouts.get(&config_id).copied()
    }
    /// Every layout announced so far, by configuration id.
    pub fn layouts(&self) -> Vec<(u8, ChannelConfig)> {
        let mut all: Vec<_> = self.layouts.iter().map(|(&id, &c)| (id, c)).collect();
        all.sort_by_key(|&(id, _)| id);
        all
    }
}

/// Link health as the host sees it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkHealth {
    /// False once the device has been silent for `silence_timeout`.
    pub connected: bool,
    /// Telemetry frames per second over the last full second.
    pub frames_per_s: f64,
    /// Frame decoder counters (device → host): frames, CRC and framing errors, lost frames.
    pub rx: DecoderStats,
    /// Telemetry frames dropped because the consumer fell behind.
    pub telemetry_dropped: u64,
    /// Telemetry frames with a layout never announced.
    pub telemetry_unknown_layout: u64,
    /// Frames that passed the CRC but did not parse.
    pub malformed: u64,
    /// Commands resent after a timeout, and commands given up.
    pub retries: u64,
    pub timeouts: u64,
    /// Round-trip time of the last acknowledged command and the largest seen, in seconds.
    pub rtt_last_s: f64,
    pub rtt_max_s: f64,
    /// Mean round trip over all acknowledged commands, seconds.
    pub rtt_mean_s: f64,
}

/// One finished command as a command tap sees it: what was sent, when, and how it ended.
/// Heartbeats are not reported (they would drown the log at 20 per second).
#[derive(Debug, Clone, PartialEq)]
pub struct CommandRecord {
    /// The command id on the wire.
    pub cmd_id: u32,
    pub command: Command,
    /// When the first try was sent.
    pub sent_at: Instant,
    /// When the final answer (ACK, NACK, give-up) was known.
    pub finished_at: Instant,
    /// Sends in all (first try included).
    pub tries: u32,
    /// The final answer.
    pub outcome: Result<Reply, LinkError>,
}

/// A submitted command's answer, to wait for or poll (the GUI polls each frame).
pub struct Ticket {
    /// The command id on the wire.
    pub cmd_id: u32,
    rx: Receiver<Result<Reply, LinkError>>,
}

impl Ticket {
    /// Waits up to `timeout` for the final answer (ACK, NACK or give-up after all tries).
    pub fn wait(&self, timeout: Duration) -> Result<Reply, LinkError> {
        match self.rx.recv_timeout(timeout) {
            Ok(r) => r,
            Err(RecvTimeoutError::Timeout) => Err(LinkError::Timeout {
                command: "command (caller's wait)",
                tries: 0,
            }),
            Err(RecvTimeoutError::Disconnected) => {
                Err(LinkError::Disconnected("client closed".into()))
            }
        }
    }
    /// The answer if it has come.
    pub fn try_get(&self) -> Option<Result<Reply, LinkError>> {
        self.rx.try_recv().ok()
    }
}

struct Pending {
    cmd: Command,
    name: &'static str,
    first_sent: Instant,
    sent: Instant,
    deadline: Instant,
    tries: u32,
    done: Sender<Result<Reply, LinkError>>,
}

struct Shared {
    tx: Sender<Vec<u8>>,
    encoder: Mutex<Encoder>,
    pending: Mutex<HashMap<u32, Pending>>,
    next_id: AtomicU32,
    config: ClientConfig,
    health: Mutex<LinkHealth>,
    rtt_count: Mutex<(u64, f64)>,
    taps: Mutex<Vec<Sender<Vec<u8>>>>,
    channel: Mutex<(u8, ChannelConfig)>,
    heartbeat_on: AtomicBool,
    stop: AtomicBool,
    hello: Mutex<Option<Hello>>,
    command_taps: Mutex<Vec<Sender<CommandRecord>>>,
    /// A passive client (replay) sends nothing and blocks instead of dropping telemetry.
    passive: bool,
    /// Layouts known before the stream starts (passive clients only).
    known_layouts: Vec<(u8, ChannelConfig)>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The handle through which everything on the host talks to a device.
#[derive(Clone)]
pub struct Client {
    shared: Arc<Shared>,
    telemetry: Receiver<TelemetrySample>,
    events: Receiver<Event>,
    thread: Arc<Mutex<Option<JoinHandle<()>>>>,
}

/// A start for command ids that differs between sessions (clock and process id).
fn session_start_id() -> u32 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    (t.subsec_nanos() ^ (t.as_secs() as u32).rotate_left(7) ^ std::process::id().rotate_left(16))
        & 0x7fff_ffff
}

fn command_name(c: &Command) -> &'static str {
    match c {
        Command::Hello => "Hello",
        Command::Heartbeat => "Heartbeat",
        Command::SetMode { .. } => "SetMode",
        Command::SetDemand { .. } => "SetDemand",
        Command::SetGenerator { .. } => "SetGenerator",
        Command::GetParam { .. } => "GetParam",
        Command::SetParam { .. } => "SetParam",
        Command::GetAllParams => "GetAllParams",
        Command::StartSweep(_) => "StartSweep",
        Command::StartMultisine(_) => "StartMultisine",
        Command::AbortSweep { .. } => "AbortSweep",
        Command::ConfigureChannel(_) => "ConfigureChannel",
        Command::EStop { .. } => "EStop",
        Command::Stabilization { .. } => "Stabilization",
        Command::SetDisturbance(_) => "SetDisturbance",
        Command::BaseMotion { .. } => "BaseMotion",
        Command::SetLinkFaults(_) => "SetLinkFaults",
        Command::SetShaping { .. } => "SetShaping",
        Command::GetShaping { .. } => "GetShaping",
        Command::SetControllerSos { .. } => "SetControllerSos",
        Command::SetChainSos { .. } => "SetChainSos",
        Command::GetSos { .. } => "GetSos",
    }
}

impl Client {
    /// Connects over `transport`: starts the link thread, exchanges `Hello` and checks the
    /// protocol version.
    ///
    /// The `Hello` goes out in a version-1 frame (its layout is the same in every version), so
    /// a version-1 device, whose decoder drops frames of any other version, still answers it.
    /// A version-1 device is then served in version-1 frames: everything but the loop shaping
    /// works, and [`Client::set_shaping`] says why it cannot. A device of a version newer
    /// than this host's, or of none, is refused with both versions named.
    pub fn connect(transport: Transport, config: ClientConfig) -> Result<Client, LinkError> {
        use super::frame::{MIN_PROTOCOL_VERSION, PROTOCOL_VERSION};
        let client = Client::start(transport, config, false, &[])?;
        lock(&client.shared.encoder).set_version(MIN_PROTOCOL_VERSION);
        let hello = match client.call(Command::Hello)? {
            Reply::Hello(h) => h,
            other => {
                return Err(LinkError::Protocol(format!(
                    "Hello answered with {other:?}"
                )));
            }
        };
        if !(MIN_PROTOCOL_VERSION..=PROTOCOL_VERSION).contains(&hello.protocol_version) {
            return Err(LinkError::Protocol(format!(
                "device speaks protocol version {}, this host {} (and {}): use a gimbal-bench \
                 that speaks version {}",
                hello.protocol_version,
                PROTOCOL_VERSION,
                MIN_PROTOCOL_VERSION,
                hello.protocol_version
            )));
        }
        lock(&client.shared.encoder).set_version(hello.protocol_version);
        *lock(&client.shared.hello) = Some(hello);
        client.shared.heartbeat_on.store(true, Ordering::Relaxed);
        Ok(client)
    }

    /// A passive client for replay: decodes what `transport` delivers exactly like a live
    /// link (same decoder, layouts, health, taps), takes the device's identity from `hello`
    /// (e.g. a session manifest) and sends nothing — no `Hello`, no heartbeat; every command
    /// is refused at once. Telemetry is never dropped: the link thread waits for the consumer
    /// (a replay can outrun any reader). `is_connected` turns false when the stream ends.
    ///
    /// `layouts` are sample layouts known before the stream starts (a recording that began
    /// while telemetry was already flowing carries them in its manifest).
    pub fn passive(
        transport: Transport,
        hello: Hello,
        layouts: &[(u8, ChannelConfig)],
        config: ClientConfig,
    ) -> Result<Client, LinkError> {
        let client = Client::start(transport, config, true, layouts)?;
        *lock(&client.shared.hello) = Some(hello);
        Ok(client)
    }

    /// True for a [`Client::passive`] (replay) client.
    pub fn is_passive(&self) -> bool {
        self.shared.passive
    }

    fn start(
        transport: Transport,
        config: ClientConfig,
        passive: bool,
        layouts: &[(u8, ChannelConfig)],
    ) -> Result<Client, LinkError> {
        let (tel_tx, tel_rx) = bounded(config.telemetry_capacity.max(1));
        let (ev_tx, ev_rx) = unbounded();
        let shared = Arc::new(Shared {
            tx: transport.tx.clone(),
            encoder: Mutex::new(Encoder::new()),
            pending: Mutex::new(HashMap::new()),
            // A random start keeps ids of a new session apart from a previous one's.
            next_id: AtomicU32::new(session_start_id()),
            config,
            health: Mutex::new(LinkHealth {
                connected: true,
                ..Default::default()
            }),
            rtt_count: Mutex::new((0, 0.0)),
            taps: Mutex::new(Vec::new()),
            channel: Mutex::new((0, ChannelConfig::off())),
            heartbeat_on: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            hello: Mutex::new(None),
            command_taps: Mutex::new(Vec::new()),
            passive,
            known_layouts: layouts.to_vec(),
        });
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("link-client".into())
            .spawn(move || link_thread(s, transport, tel_tx, ev_tx))
            .map_err(|e| LinkError::Io(format!("spawning the client thread: {e}")))?;
        let client = Client {
            shared,
            telemetry: tel_rx,
            events: ev_rx,
            thread: Arc::new(Mutex::new(Some(thread))),
        };
        Ok(client)
    }

    /// The device's identity from the `Hello` exchange.
    pub fn hello(&self) -> Hello {
        lock(&self.shared.hello).expect("connect() always stores the hello")
    }

    /// Sends a command without waiting; the ticket yields the final answer.
    pub fn submit(&self, cmd: Command) -> Ticket {
        let (done, rx) = bounded(1);
        let cmd_id = self.shared.next_id.fetch_add(1, Ordering::Relaxed);
        if self.shared.passive {
            let _ = done.send(Err(LinkError::Protocol(format!(
                "{} not sent: a replay (passive) client sends no commands",
                command_name(&cmd)
            ))));
            return Ticket { cmd_id, rx };
        }
        let mut out = [0u8; MAX_ENCODED];
        let mut enc = lock(&self.shared.encoder);
        let n = match encode_command(&mut enc, cmd_id, &cmd, &mut out) {
            Ok(n) => n,
            Err(e) => {
                let _ = done.send(Err(LinkError::Protocol(format!(
                    "encoding {}: {e}",
                    command_name(&cmd)
                ))));
                return Ticket { cmd_id, rx };
            }
        };
        let bytes = out[..n].to_vec();
        let now = Instant::now();
        let pending = Pending {
            cmd,
            name: command_name(&cmd),
            first_sent: now,
            sent: now,
            deadline: now + self.shared.config.try_timeout,
            tries: 1,
            done,
        };
        // Registered before sending so the answer cannot overtake it.
        lock(&self.shared.pending).insert(cmd_id, pending);
        if self.shared.tx.send(bytes).is_err()
            && let Some(p) = lock(&self.shared.pending).remove(&cmd_id)
        {
            let _ = p
                .done
                .send(Err(LinkError::Disconnected("transport closed".into())));
        }
        Ticket { cmd_id, rx }
    }

    /// Sends a command and waits for its ACK (retrying on timeout) or NACK.
    pub fn call(&self, cmd: Command) -> Result<Reply, LinkError> {
        self.submit(cmd).wait(self.call_timeout())
    }

    /// How long [`Client::call`] waits: every try and a margin.
    fn call_timeout(&self) -> Duration {
        let c = self.shared.config;
        c.try_timeout * (c.tries + 1) + Duration::from_millis(100)
    }

    /// Sets a parameter; returns the value the device acknowledged as now held.
    pub fn set_param(&self, id: ParamId, value: f64) -> Result<f64, LinkError> {
        match self.call(Command::SetParam { id, value })? {
            Reply::Param(got, v) if got == id => Ok(v),
            other => Err(LinkError::Protocol(format!(
                "SetParam answered with {other:?}"
            ))),
        }
    }

    /// Reads a parameter.
    pub fn get_param(&self, id: ParamId) -> Result<f64, LinkError> {
        match self.call(Command::GetParam { id })? {
            Reply::Param(got, v) if got == id => Ok(v),
            other => Err(LinkError::Protocol(format!(
                "GetParam answered with {other:?}"
            ))),
        }
    }

    /// Reads every parameter the device has.
    pub fn get_all_params(&self) -> Result<Vec<(ParamId, f64)>, LinkError> {
        match self.call(Command::GetAllParams)? {
            Reply::Params(v) => Ok(v),
            other => Err(LinkError::Protocol(format!(
                "GetAllParams answered with {other:?}"
            ))),
        }
    }

    /// Checks the line budget, then configures the test channel; returns the budget.
    pub fn configure_channel(&self, config: ChannelConfig) -> Result<Budget, LinkError> {
        let budget = frame_budget(&config, self.shared.config.baud);
        budget.check(&config).map_err(LinkError::OverBudget)?;
        match self.call(Command::ConfigureChannel(config))? {
            Reply::Config {
                config_id,
                config: applied,
            } => {
                *lock(&self.shared.channel) = (config_id, applied);
                Ok(budget)
            }
            other => Err(LinkError::Protocol(format!(
                "ConfigureChannel answered with {other:?}"
            ))),
        }
    }

    /// Starts a multisine on `axis`: the plan is checked first (an invalid one is refused here,
    /// naming the field, and never sent), then the device must announce
    /// [`Capabilities::MULTISINE`](super::message::Capabilities::MULTISINE) (a device without it
    /// would answer `UnknownCommand`). Returns the duration the device acknowledged (s).
    pub fn start_multisine(
        &self,
        axis: super::signals::Axis,
        plan: &crate::analysis::MultisinePlan,
        loop_kind: super::message::SweepLoop,
    ) -> Result<f64, LinkError> {
        let spec =
            super::message::MultisineSpec::new(axis, plan, loop_kind).map_err(|e| match e {
                crate::error::Error::Param(p) => LinkError::Param(p),
                other => LinkError::Protocol(other.to_string()),
            })?;
        let caps = self.hello().capabilities;
        if !caps.has(super::message::Capabilities::MULTISINE) {
            return Err(LinkError::Protocol(format!(
                "the device offers no multisine (capabilities 0x{:08x} lack bit 7): use StartSweep",
                caps.0
            )));
        }
        match self.call(Command::StartMultisine(spec))? {
            Reply::Value(d) => Ok(d),
            other => Err(LinkError::Protocol(format!(
                "StartMultisine answered with {other:?}"
            ))),
        }
    }

    /// Submits `axis`'s whole loop shaping (filter chain and observer) without waiting (the
    /// console polls the ticket; the ACK carries the shaping applied). An invalid shaping is
    /// refused here, naming the field and what is allowed, and never sent; so is a device that
    /// cannot take it (a version-1 device, or one without
    /// [`Capabilities::SHAPING`](super::message::Capabilities::SHAPING)).
    pub fn submit_shaping(
        &self,
        axis: super::signals::Axis,
        shaping: &crate::shaping::Shaping,
    ) -> Result<Ticket, LinkError> {
        shaping.validate(crate::unit::TS).map_err(|e| match e {
            crate::error::Error::Param(p) => LinkError::Param(p),
            other => LinkError::Protocol(other.to_string()),
        })?;
        // validate() has bounded the chain by MAX_FILTERS, so the wire form exists.
        let wire = super::message::WireShaping::from_shaping(shaping).ok_or_else(|| {
            LinkError::Protocol(format!(
                "{} filters: the protocol carries at most {}",
                shaping.filters.len(),
                crate::shaping::MAX_FILTERS
            ))
        })?;
        if self.shaping_supported().is_ok() {
            return Ok(self.submit(Command::SetShaping {
                axis,
                shaping: wire,
            }));
        }
        // A device that runs sections but designs no filters (the device kit) takes the chain
        // realized here; it has no observer to take.
        self.shaping_applicable(shaping)?;
        Ok(self.submit(Self::chain_sos_command(axis, &shaping.filters)?))
    }

    /// Whether the device can run `shaping`: by `SetShaping` (bit 8), or — without an observer
    /// — as the chain's sections (bit 9). The error says why not.
    pub fn shaping_applicable(&self, shaping: &crate::shaping::Shaping) -> Result<(), LinkError> {
        let by_specs = self.shaping_supported();
        if by_specs.is_ok() {
            return by_specs;
        }
        if self.sos_supported().is_ok() {
            return match shaping.observer {
                None => Ok(()),
                Some(_) => Err(LinkError::Protocol(
                    "the device takes the filter chain as sections (capability bit 9) but has \
                     no disturbance observer (bit 8): switch the observer off"
                        .into(),
                )),
            };
        }
        by_specs
    }

    /// Whether the device can take a filter chain at all (bit 8, or bit 9 as sections).
    pub fn filters_supported(&self) -> Result<(), LinkError> {
        self.shaping_applicable(&crate::shaping::Shaping::none())
    }

    /// Replaces `axis`'s whole loop shaping (filter chain and observer) at once; returns the
    /// shaping the device acknowledged as applied. Checked as [`Client::submit_shaping`] does.
    pub fn set_shaping(
        &self,
        axis: super::signals::Axis,
        shaping: &crate::shaping::Shaping,
    ) -> Result<crate::shaping::Shaping, LinkError> {
        match self
            .submit_shaping(axis, shaping)?
            .wait(self.call_timeout())?
        {
            Reply::Shaping { axis: got, shaping } if got == axis => Ok(shaping),
            // Sent as sections: the device runs the chain of `shaping` (no observer).
            Reply::Sos {
                axis: got,
                sos: super::sos::WireSos::Chain(_),
            } if got == axis => Ok(shaping.clone()),
            other => Err(LinkError::Protocol(format!(
                "SetShaping answered with {other:?}"
            ))),
        }
    }

    /// Reads `axis`'s loop shaping (the device must support it, as for [`Client::set_shaping`]).
    pub fn get_shaping(
        &self,
        axis: super::signals::Axis,
    ) -> Result<crate::shaping::Shaping, LinkError> {
        self.shaping_supported()?;
        match self.call(Command::GetShaping { axis })? {
            Reply::Shaping { axis: got, shaping } if got == axis => Ok(shaping),
            other => Err(LinkError::Protocol(format!(
                "GetShaping answered with {other:?}"
            ))),
        }
    }

    /// Whether the device takes second-order sections (capability bit 9); the error says why not.
    pub fn sos_supported(&self) -> Result<(), LinkError> {
        let caps = self.hello().capabilities;
        if caps.has(super::message::Capabilities::SOS) {
            Ok(())
        } else {
            Err(LinkError::Protocol(format!(
                "the device takes no second-order sections (capabilities 0x{:08x} lack bit 9): \
                 it realizes its controller from the parameters",
                caps.0
            )))
        }
    }

    /// The command that uploads `params`'s realization to `axis` (capability bit 9): s^λ and
    /// s^μ/(T_f s + 1) realized at the servo period exactly as the loop check and the tuner
    /// realize them (`control::integral_sos`, `control::derivative_sos`), checked as the device
    /// will check them. Nothing is sent; an error names what is wrong.
    pub fn controller_sos_command(
        axis: super::signals::Axis,
        params: &crate::control::FopidParams,
    ) -> Result<Command, LinkError> {
        let ts = crate::unit::TS;
        let param = |e: crate::error::Error| match e {
            crate::error::Error::Param(p) => LinkError::Param(p),
            other => LinkError::Protocol(other.to_string()),
        };
        let integral = crate::control::integral_sos(params, ts).map_err(param)?;
        let derivative = crate::control::derivative_sos(params, ts).map_err(param)?;
        let integral = super::sos::WireSections::from_sos(&integral, "integral").map_err(param)?;
        let derivative = match derivative {
            Some(d) => super::sos::WireSections::from_sos(&d, "derivative").map_err(param)?,
            None => super::sos::WireSections::empty(),
        };
        super::sos::WireSos::Controller {
            integral,
            derivative,
        }
        .check()
        .map_err(param)?;
        Ok(Command::SetControllerSos {
            axis,
            integral,
            derivative,
        })
    }

    /// Uploads `params`'s realization to `axis` (see [`Client::controller_sos_command`]);
    /// returns the sections the device acknowledged as in force.
    pub fn set_controller_sos(
        &self,
        axis: super::signals::Axis,
        params: &crate::control::FopidParams,
    ) -> Result<super::sos::WireSos, LinkError> {
        let cmd = Self::controller_sos_command(axis, params)?;
        self.sos_supported()?;
        self.sos_call(axis, cmd)
    }

    /// Uploads the filter chain of `filters` to `axis` as sections (capability bit 9), designed
    /// as the loop check designs it (`shaping::FilterChain`); returns the sections in force.
    pub fn set_chain_sos(
        &self,
        axis: super::signals::Axis,
        filters: &[crate::shaping::FilterSpec],
    ) -> Result<super::sos::WireSos, LinkError> {
        let cmd = Self::chain_sos_command(axis, filters)?;
        self.sos_supported()?;
        self.sos_call(axis, cmd)
    }

    /// The command that uploads the chain of `filters` (nothing is sent; see
    /// [`Client::set_chain_sos`]).
    pub fn chain_sos_command(
        axis: super::signals::Axis,
        filters: &[crate::shaping::FilterSpec],
    ) -> Result<Command, LinkError> {
        let param = |e: crate::error::Error| match e {
            crate::error::Error::Param(p) => LinkError::Param(p),
            other => LinkError::Protocol(other.to_string()),
        };
        let chain = crate::shaping::FilterChain::new(filters, crate::unit::TS).map_err(param)?;
        let sections = match chain.sections() {
            Some(s) => super::sos::WireSections::from_sos(s, "chain").map_err(param)?,
            None => super::sos::WireSections::empty(),
        };
        super::sos::WireSos::Chain(sections)
            .check()
            .map_err(param)?;
        Ok(Command::SetChainSos { axis, sections })
    }

    /// Reads the sections `axis` runs (capability bit 9).
    pub fn get_sos(
        &self,
        axis: super::signals::Axis,
        which: super::sos::SosWhich,
    ) -> Result<super::sos::WireSos, LinkError> {
        self.sos_supported()?;
        self.sos_call(axis, Command::GetSos { axis, which })
    }

    fn sos_call(
        &self,
        axis: super::signals::Axis,
        cmd: Command,
    ) -> Result<super::sos::WireSos, LinkError> {
        let name = command_name(&cmd);
        match self.call(cmd)? {
            Reply::Sos { axis: got, sos } if got == axis => Ok(sos),
            other => Err(LinkError::Protocol(format!(
                "{name} answered with {other:?}"
            ))),
        }
    }

    /// Applies a whole controller to `axis`: every controller parameter (§6) in turn, each
    /// acknowledged with the value held, then — on a device that takes sections — its
    /// realization (`SetControllerSos`), so the device runs exactly what the parameters say.
    /// Stops at the first refusal (the error names it); the values already acknowledged stay
    /// applied, as they would from the console.
    pub fn apply_controller(
        &self,
        axis: super::signals::Axis,
        params: &crate::control::FopidParams,
    ) -> Result<AppliedController, LinkError> {
        let sos_cmd = if self.sos_supported().is_ok() {
            Some(Self::controller_sos_command(axis, params)?)
        } else {
            None
        };
        let list = super::controller::controller_params(params).map_err(|e| match e {
            crate::error::Error::Param(p) => LinkError::Param(p),
            other => LinkError::Protocol(other.to_string()),
        })?;
        let mut held = Vec::with_capacity(list.len());
        let mut i = 0;
        while i < list.len() {
            let (k, v) = list[i];
            let id = ParamId::axis(axis, k);
            match self.set_param(id, v) {
                Ok(h) => held.push((id, h)),
                // A new band entirely above the old one: its high edge must go first.
                Err(LinkError::Nack {
                    code: super::message::NackCode::Conflict,
                    ..
                }) if k == super::params::AxisParam::OraLowHz && i + 1 < list.len() => {
                    let (k2, v2) = list[i + 1];
                    let id2 = ParamId::axis(axis, k2);
                    held.push((id2, self.set_param(id2, v2)?));
                    held.push((id, self.set_param(id, v)?));
                    i += 1;
                }
                Err(e) => return Err(e),
            }
            i += 1;
        }
        let sos = match sos_cmd {
            Some(cmd) => Some(self.sos_call(axis, cmd)?),
            None => None,
        };
        Ok(AppliedController { params: held, sos })
    }

    /// Whether the device can take `SetShaping`/`GetShaping`; the error says why not.
    pub fn shaping_supported(&self) -> Result<(), LinkError> {
        let hello = self.hello();
        if hello.protocol_version < 2 {
            return Err(LinkError::Protocol(format!(
                "device speaks protocol version {} (no loop-shaping filters): its firmware \
                 needs protocol version 2 for SetShaping",
                hello.protocol_version
            )));
        }
        if !hello
            .capabilities
            .has(super::message::Capabilities::SHAPING)
        {
            return Err(LinkError::Protocol(format!(
                "the device offers no loop-shaping filters (capabilities 0x{:08x} lack bit 8)",
                hello.capabilities.0
            )));
        }
        Ok(())
    }

    /// The test channel configuration last acknowledged, with its id.
    pub fn channel_config(&self) -> (u8, ChannelConfig) {
        *lock(&self.shared.channel)
    }

    /// Decoded telemetry frames (one consumer; clones share the same queue).
    pub fn telemetry(&self) -> Receiver<TelemetrySample> {
        self.telemetry.clone()
    }

    /// Device events (sweep progress and completion, watchdog, e-stop, channel config).
    pub fn events(&self) -> Receiver<Event> {
        self.events.clone()
    }

    /// A new tap of every byte received from the device, exactly as received, from now on.
    /// Unbounded: drop the receiver to stop tapping.
    pub fn raw_tap(&self) -> Receiver<Vec<u8>> {
        let (tx, rx) = unbounded();
        lock(&self.shared.taps).push(tx);
        rx
    }

    /// A new tap of every command sent through this client (any clone) from now on, reported
    /// when its final answer is known, with host times and the outcome. Heartbeats are left
    /// out. Unbounded: drop the receiver to stop tapping.
    pub fn command_tap(&self) -> Receiver<CommandRecord> {
        let (tx, rx) = unbounded();
        lock(&self.shared.command_taps).push(tx);
        rx
    }

    /// Link health now.
    pub fn health(&self) -> LinkHealth {
        *lock(&self.shared.health)
    }

    /// False once the device has gone silent or the transport closed.
    pub fn is_connected(&self) -> bool {
        lock(&self.shared.health).connected
    }

    /// Pauses (false) or resumes (true) the automatic heartbeat — for testing the watchdog.
    pub fn set_heartbeat(&self, on: bool) {
        self.shared.heartbeat_on.store(on, Ordering::Relaxed);
    }

    /// Stops the link thread (also done when the last clone is dropped).
    pub fn close(&self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = lock(&self.thread).take() {
            let _ = t.join();
        }
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        // The last handle (the thread holds `shared`, not a Client) stops the thread.
        if Arc::strong_count(&self.thread) == 1 {
            self.close();
        }
    }
}

fn link_thread(
    s: Arc<Shared>,
    transport: Transport,
    tel_tx: Sender<TelemetrySample>,
    ev_tx: Sender<Event>,
) {
    let mut dec = Decoder::new();
    let mut layouts = LayoutTracker::new();
    for &(config_id, config) in &s.known_layouts {
        layouts.observe(
            0,
            &DeviceMsg::Event(Event::ChannelConfig { config_id, config }),
        );
    }
    let mut last_rx = Instant::now();
    let mut last_hb = Instant::now();
    let mut window_start = Instant::now();
    let mut window_frames = 0u64;
    let (mut malformed, mut unknown, mut dropped) = (0u64, 0u64, 0u64);
    while !s.stop.load(Ordering::Relaxed) {
        let chunk = match transport.rx.recv_timeout(Duration::from_millis(5)) {
            Ok(c) => Some(c),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => {
                fail_all(&s, "transport closed");
                lock(&s.health).connected = false;
                break;
            }
        };
        let now = Instant::now();
        if let Some(chunk) = chunk {
            lock(&s.taps).retain(|t| t.send(chunk.clone()).is_ok());
            let before = dec.stats().frames;
            dec.feed(&chunk, |f| {
                let msg = match parse_device(&f) {
                    Ok(m) => m,
                    Err(_) => {
                        malformed += 1;
                        return;
                    }
                };
                match msg {
                    DeviceMsg::Ack { cmd_id, value } => finish(&s, cmd_id, Ok(Reply::from(value))),
                    DeviceMsg::Nack { cmd_id, nack } => finish(
                        &s,
                        cmd_id,
                        Err(LinkError::Nack {
                            code: nack.code,
                            reason: nack.reason.as_str().to_string(),
                        }),
                    ),
                    DeviceMsg::Event(e) => {
                        // The configuration in force, also when announced rather than acked
                        // (after Hello): a recorder re-applies it to get it into the recording.
                        if let Event::ChannelConfig { config_id, config } = e {
                            *lock(&s.channel) = (config_id, config);
                        }
                        let _ = ev_tx.send(e);
                    }
                    DeviceMsg::Telemetry(_) => window_frames += 1,
                }
                if let DeviceMsg::Telemetry(_) = msg {
                    match layouts.observe(f.seq, &msg) {
                        Some(sample) if s.passive => {
                            // Replay: wait for the consumer rather than drop (stop still works).
                            let mut item = sample;
                            while !s.stop.load(Ordering::Relaxed) {
                                match tel_tx.send_timeout(item, Duration::from_millis(20)) {
                                    Err(SendTimeoutError::Timeout(back)) => item = back,
                                    _ => break,
                                }
                            }
                        }
                        Some(sample) => {
                            if let Err(TrySendError::Full(_)) = tel_tx.try_send(sample) {
                                dropped += 1;
                            }
                        }
                        None => unknown += 1,
                    }
                } else {
                    layouts.observe(f.seq, &msg);
                }
            });
            if dec.stats().frames > before {
                last_rx = now;
            }
        }
        // Retries and give-ups. A retry is the same command id in a new frame (new sequence
        // number), encoded after the pending lock is released (lock order: encoder, pending).
        let mut resend = Vec::new();
        {
            let mut pending = lock(&s.pending);
            let mut gone = Vec::new();
            for (&id, p) in pending.iter_mut() {
                if now < p.deadline {
                    continue;
                }
                if p.tries >= s.config.tries {
                    gone.push(id);
                } else {
                    p.tries += 1;
                    p.sent = now;
                    p.deadline = now + s.config.try_timeout;
                    resend.push((id, p.cmd));
                }
            }
            let mut h = lock(&s.health);
            h.retries += resend.len() as u64;
            for id in gone {
                if let Some(p) = pending.remove(&id) {
                    if !matches!(p.cmd, Command::Heartbeat) {
                        h.timeouts += 1;
                    }
                    let err = LinkError::Timeout {
                        command: p.name,
                        tries: p.tries,
                    };
                    report(&s, id, &p, &err_result(&err), now);
                    let _ = p.done.send(Err(err));
                }
            }
        }
        for (id, cmd) in resend {
            let mut out = [0u8; MAX_ENCODED];
            let mut enc = lock(&s.encoder);
            if let Ok(n) = encode_command(&mut enc, id, &cmd, &mut out) {
                let _ = s.tx.try_send(out[..n].to_vec());
            }
        }
        if s.heartbeat_on.load(Ordering::Relaxed)
            && now.duration_since(last_hb) >= s.config.heartbeat
        {
            last_hb = now;
            send_heartbeat(&s);
        }
        let mut h = lock(&s.health);
        let silent = now.duration_since(last_rx) > s.config.silence_timeout;
        h.connected = !silent;
        if now.duration_since(window_start) >= Duration::from_secs(1) {
            h.frames_per_s = window_frames as f64 / now.duration_since(window_start).as_secs_f64();
            window_frames = 0;
            window_start = now;
        }
        h.rx = dec.stats();
        h.malformed = malformed;
        h.telemetry_unknown_layout = unknown;
        h.telemetry_dropped = dropped;
    }
}

/// Heartbeats go through the normal command path (acknowledged, giving RTT), but with a single
/// try: the next heartbeat is the retry.
fn send_heartbeat(s: &Arc<Shared>) {
    let cmd_id = s.next_id.fetch_add(1, Ordering::Relaxed);
    let mut out = [0u8; MAX_ENCODED];
    let mut enc = lock(&s.encoder);
    if let Ok(n) = encode_command(&mut enc, cmd_id, &Command::Heartbeat, &mut out) {
        let (done, _rx) = bounded(1);
        let now = Instant::now();
        let p = Pending {
            cmd: Command::Heartbeat,
            name: "Heartbeat",
            first_sent: now,
            sent: now,
            deadline: now + s.config.try_timeout,
            tries: s.config.tries,
            done,
        };
        lock(&s.pending).insert(cmd_id, p);
        let _ = s.tx.try_send(out[..n].to_vec());
    }
}

fn finish(s: &Shared, cmd_id: u32, r: Result<Reply, LinkError>) {
    let Some(p) = lock(&s.pending).remove(&cmd_id) else {
        return; // a late answer to a retried command
    };
    let rtt = p.sent.elapsed().as_secs_f64();
    {
        let mut c = lock(&s.rtt_count);
        c.0 += 1;
        c.1 += rtt;
        let mut h = lock(&s.health);
        h.rtt_last_s = rtt;
        h.rtt_max_s = h.rtt_max_s.max(rtt);
        h.rtt_mean_s = c.1 / c.0 as f64;
    }
    if let Ok(Reply::Config { config_id, config }) = &r {
        *lock(&s.channel) = (*config_id, *config);
    }
    report(s, cmd_id, &p, &r, Instant::now());
    let _ = p.done.send(r);
}

fn err_result(e: &LinkError) -> Result<Reply, LinkError> {
    Err(e.clone())
}

/// Tells the command taps how a command ended (heartbeats excepted).
fn report(s: &Shared, cmd_id: u32, p: &Pending, r: &Result<Reply, LinkError>, at: Instant) {
    if matches!(p.cmd, Command::Heartbeat) {
        return;
    }
    let mut taps = lock(&s.command_taps);
    if taps.is_empty() {
        return;
    }
    let rec = CommandRecord {
        cmd_id,
        command: p.cmd,
        sent_at: p.first_sent,
        finished_at: at,
        tries: p.tries,
        outcome: r.clone(),
    };
    taps.retain(|t| t.send(rec.clone()).is_ok());
}

fn fail_all(s: &Shared, why: &str) {
    let now = Instant::now();
    let drained: Vec<(u32, Pending)> = lock(&s.pending).drain().collect();
    for (id, p) in drained {
        let err = Err(LinkError::Disconnected(why.to_string()));
        report(s, id, &p, &err, now);
        let _ = p.done.send(err);
    }
}
