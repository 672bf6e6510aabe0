//! The device side: the [`DeviceBackend`] trait a servo unit (the simulator, a hardware
//! bridge, a test double) implements, and the [`DeviceServer`] that runs it behind any
//! transport: decodes commands, validates them, de-duplicates retries, replies, ticks the
//! backend at 1 kHz, streams telemetry and enforces the host watchdog.
//!
//! # Writing a backend
//! The server owns everything about the protocol; a backend only models the servo unit:
//! - [`DeviceBackend::hello`]: who it is (`DeviceKind::Simulated` for the simulator) and its
//!   capabilities. Simulator-only commands and signals are refused for `Real` devices.
//! - [`DeviceBackend::handle`]: motion and test commands — `SetMode`, `SetDemand`,
//!   `SetGenerator`, `StartSweep`, `StartMultisine`, `AbortSweep`, `EStop`, `Stabilization`,
//!   `SetDisturbance`, `BaseMotion`. Return `Ok(Some(v))` to acknowledge with an applied value (e.g. a demand
//!   after limiting), `Ok(None)` for a plain ACK, or a [`Nack`] with a code and a reason.
//!   `Hello`, `Heartbeat`, parameters, `ConfigureChannel` and `SetLinkFaults` never reach it.
//! - [`DeviceBackend::get_param`] / [`DeviceBackend::set_param`]: the server has already
//!   checked the id and the table range ([`ParamInfo::check`]); the backend checks what the
//!   table cannot (e.g. `ora_low_hz < ora_high_hz`, NACK `Conflict`) and returns the value it
//!   now holds (it may round, e.g. to the realizable order).
//! - [`DeviceBackend::tick`]: advance exactly 1 ms of device time.
//! - [`DeviceBackend::signal`]: the current value of a catalogue signal in SI units (the
//!   server scales and packs it); [`DeviceBackend::supports_signal`] refuses those it lacks.
//! - [`DeviceBackend::status`]: per-axis and global flags; the server adds WATCHDOG,
//!   HOST_CONNECTED, SIMULATED, LINK_FAULTS and TX_OVERRUN itself.
//! - [`DeviceBackend::poll_event`]: sweep progress and completion, drained after each tick.
//! - [`DeviceBackend::watchdog_tripped`]: the host went silent for 250 ms: set every torque to
//!   zero and every axis to `Mode::Off` at once.
//! - [`DeviceBackend::set_shaping`] / [`DeviceBackend::shaping`] (protocol version 2, with
//!   capability `SHAPING`): the server has already validated the whole shaping
//!   ([`Shaping::validate`] at the 1 ms tick), so nothing invalid reaches the backend; it
//!   applies it and returns what it now runs.
//!
//! # Versions
//! The server decodes frames of versions 1 and 2 alike (2 only added to 1) and writes its
//! frames in the version of the host's last frame: an old (version-1) host gets its `Hello`
//! in a frame it can decode, saying "protocol version 2", and can report the mismatch.

// `Nack` is a 162-byte Copy value on purpose: refusing a command never allocates.
#![allow(clippy::result_large_err)]

use super::channel::{ChannelConfig, DEFAULT_BAUD, frame_budget};
use super::faults::FaultInjector;
use super::frame::{Decoder, DecoderStats, Encoder, MAX_ENCODED};
use super::message::{
    AckValue, Command, DeviceKind, DeviceMsg, Event, Hello, LinkFaults, Nack, NackCode, ParamList,
    StatusFlags, TelemetryView, encode_device, parse_command,
};
use super::message::{Capabilities, WireShaping};
use super::params::{PARAMS, ParamId};
use super::signals::{Axis, SignalId};
use super::sos::{SosWhich, WireSections, WireSos};
use super::transport::Transport;
use crate::shaping::Shaping;
use crossbeam_channel::{RecvTimeoutError, TryRecvError, TrySendError};
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A servo unit as the server sees it. See the module documentation for the contract.
pub trait DeviceBackend: Send {
    /// Identity and capabilities, answered to `Hello`.
    fn hello(&self) -> Hello;
    /// Applies a motion/test command; `Ok(Some(v))` acknowledges with the applied value.
    fn handle(&mut self, cmd: &Command) -> Result<Option<f64>, Nack>;
    /// Current value of a parameter from the table, `None` if the device lacks it.
    fn get_param(&self, id: ParamId) -> Option<f64>;
    /// Sets a parameter already checked against the table; returns the value now held.
    fn set_param(&mut self, id: ParamId, value: f64) -> Result<f64, Nack>;
    /// Advances device time by 1 ms.
    fn tick(&mut self);
    /// Current value of a signal, SI units.
    fn signal(&self, id: SignalId) -> f64;
    /// Whether the device can supply `id`; by default every catalogue signal, except the
    /// simulator-only ones on real hardware.
    fn supports_signal(&self, id: SignalId) -> bool {
        match id.info() {
            Some(i) => !i.sim_only || self.hello().kind == DeviceKind::Simulated,
            None => false,
        }
    }
    /// Status flags (per axis and global).
    fn status(&self) -> StatusFlags;
    /// Next pending event (sweep progress/done), if any.
    fn poll_event(&mut self) -> Option<Event>;
    /// The host went silent: zero torque and mode Off on every axis, now.
    fn watchdog_tripped(&mut self);
    /// Replaces `axis`'s loop shaping (already validated); returns the shaping now in force.
    /// By default the device has none (a wrapper around another backend must forward this
    /// and [`DeviceBackend::shaping`], or its device refuses loop shaping).
    fn set_shaping(&mut self, axis: Axis, shaping: &Shaping) -> Result<Shaping, Nack> {
        let _ = (axis, shaping);
        Err(Nack::new(
            NackCode::Unsupported,
            "this device has no loop-shaping filters",
        ))
    }
    /// `axis`'s loop shaping in force; by default the device has none (Unsupported). A device
    /// whose chain runs uploaded sections answers Conflict (docs/protocol.md).
    fn shaping(&self, axis: Axis) -> Result<Shaping, Nack> {
        let _ = axis;
        Err(Nack::new(
            NackCode::Unsupported,
            "this device has no loop-shaping filters",
        ))
    }
    /// Runs the uploaded controller sections on `axis` (capability `SOS`; the server has
    /// checked them with [`WireSos::check`]); returns the sections now in force. By default
    /// the device takes none (a wrapper must forward this, [`DeviceBackend::set_chain_sos`]
    /// and [`DeviceBackend::sos`]).
    fn set_controller_sos(
        &mut self,
        axis: Axis,
        integral: &WireSections,
        derivative: &WireSections,
    ) -> Result<WireSos, Nack> {
        let _ = (axis, integral, derivative);
        Err(no_sos())
    }
    /// Runs the uploaded filter-chain sections on `axis` (checked); returns what now runs.
    fn set_chain_sos(&mut self, axis: Axis, sections: &WireSections) -> Result<WireSos, Nack> {
        let _ = (axis, sections);
        Err(no_sos())
    }
    /// The sections `axis` runs.
    fn sos(&self, axis: Axis, which: SosWhich) -> Result<WireSos, Nack> {
        let _ = (axis, which);
        Err(no_sos())
    }
}

fn no_sos() -> Nack {
    Nack::new(
        NackCode::Unsupported,
        "this device takes no second-order sections (capability bit 9)",
    )
}

/// How the server paces its 1 kHz ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// One tick per millisecond of wall-clock time (the bench; pty and serial tests).
    RealTime,
    /// Ticks back to back (fast tests; telemetry then outruns any real line).
    AsFastAsPossible,
}

/// Server settings.
#[derive(Debug, Clone, Copy)]
pub struct ServerConfig {
    pub pacing: Pacing,
    /// Line rate used for the budget check of `ConfigureChannel`.
    pub baud: u32,
    /// Host silence after which the watchdog trips (250 ms), in device time: ticks of the
    /// 1 kHz loop under [`Pacing::RealTime`] (the device's own clock, as firmware counts it),
    /// wall time under [`Pacing::AsFastAsPossible`] (ticks back to back are no clock).
    pub watchdog: Duration,
    /// Seed of the link-fault injector.
    pub fault_seed: u64,
}

impl Default for ServerConfig {
    fn default() -> Self {
        ServerConfig {
            pacing: Pacing::RealTime,
            baud: DEFAULT_BAUD,
            watchdog: Duration::from_secs_f64(crate::unit::WATCHDOG_S),
            fault_seed: 1,
        }
    }
}

/// What the server has done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServerStats {
    pub ticks: u64,
    pub telemetry_frames: u64,
    /// Telemetry frames dropped because the transport was full (or stalled by fault injection).
    pub telemetry_dropped: u64,
    pub commands: u64,
    /// Retried commands answered from the de-duplication memory, not applied again.
    pub duplicates: u64,
    pub nacks: u64,
    pub watchdog_trips: u64,
    /// Frame decoder counters of the host → device direction.
    pub rx: DecoderStats,
}

/// Remembered replies for de-duplication.
const DEDUP_DEPTH: usize = 64;

/// A remembered reply: `None` for read-only commands that are simply executed again.
type Remembered = Option<Result<AckValue<'static>, Nack>>;

/// Runs a [`DeviceBackend`] behind a [`Transport`].
pub struct DeviceServer<B: DeviceBackend> {
    backend: B,
    transport: Transport,
    config: ServerConfig,
    hello: Hello,
    enc: Encoder,
    dec: Decoder,
    out: Box<[u8; MAX_ENCODED]>,
    channel: ChannelConfig,
    config_id: u8,
    time_us: u64,
    last_host: Option<Instant>,
    /// Ticks done when the host's last frame was handled.
    last_host_tick: u64,
    tripped: bool,
    overrun: bool,
    dedup: VecDeque<(u32, Remembered)>,
    faults: FaultInjector,
    stats: ServerStats,
    closed: bool,
}

impl<B: DeviceBackend> DeviceServer<B> {
    /// A server with telemetry off, no host yet.
    /// Injects link faults into everything the server sends from now on (simulator testing;
    /// the host can change them with `SetLinkFaults`).
    pub fn set_link_faults(&mut self, faults: LinkFaults) {
        self.faults.configure(faults);
    }

    pub fn new(backend: B, transport: Transport, config: ServerConfig) -> Self {
        let hello = backend.hello();
        DeviceServer {
            backend,
            transport,
            config,
            hello,
            enc: Encoder::new(),
            dec: Decoder::new(),
            out: Box::new([0; MAX_ENCODED]),
            channel: ChannelConfig::off(),
            config_id: 0,
            time_us: 0,
            last_host: None,
            last_host_tick: 0,
            tripped: false,
            overrun: false,
            dedup: VecDeque::with_capacity(DEDUP_DEPTH),
            faults: FaultInjector::new(config.fault_seed),
            stats: ServerStats::default(),
            closed: false,
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> ServerStats {
        ServerStats {
            rx: self.dec.stats(),
            ..self.stats
        }
    }

    /// The backend (e.g. to inspect a test double).
    pub fn backend(&self) -> &B {
        &self.backend
    }

    /// The test channel configuration in force.
    pub fn channel(&self) -> ChannelConfig {
        self.channel
    }

    /// Handles the input that is already there, then one tick: watchdog, backend, events,
    /// telemetry. Returns false once the host side of the transport is gone.
    pub fn step(&mut self) -> bool {
        self.drain_input();
        self.tick();
        !self.closed
    }

    /// Handles every chunk of input already received.
    fn drain_input(&mut self) {
        loop {
            match self.transport.rx.try_recv() {
                Ok(chunk) => self.receive(&chunk),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    self.closed = true;
                    break;
                }
            }
        }
    }

    /// Runs until `stop` is set or the transport closes; returns the backend.
    pub fn run(mut self, stop: &AtomicBool) -> B {
        let start = Instant::now();
        let mut n: u64 = 0;
        while !stop.load(Ordering::Relaxed) && !self.closed {
            match self.config.pacing {
                Pacing::AsFastAsPossible => {
                    self.step();
                }
                Pacing::RealTime => {
                    // Serve commands as they come until this tick is due, then tick.
                    let due = start + Duration::from_millis(n + 1);
                    loop {
                        let now = Instant::now();
                        if now >= due {
                            break;
                        }
                        match self.transport.rx.recv_timeout(due - now) {
                            Ok(chunk) => self.receive(&chunk),
                            Err(RecvTimeoutError::Timeout) => break,
                            Err(RecvTimeoutError::Disconnected) => {
                                self.closed = true;
                                break;
                            }
                        }
                    }
                    // Running late (the wait above was skipped), input that came meanwhile is
                    // still handled before the tick, as firmware reads its receive buffer at
                    // the top of every cycle: a late loop must not take queued heartbeats
                    // for host silence.
                    self.drain_input();
                    self.tick();
                    n += 1;
                    // After a long stall (debugger, overloaded machine) do not burst to catch up.
                    if Instant::now() > start + Duration::from_millis(n + 100) {
                        n = start.elapsed().as_millis() as u64;
                    }
                }
            }
        }
        self.backend
    }

    /// Runs the server on its own thread.
    pub fn spawn(self) -> ServerHandle<B>
    where
        B: 'static,
    {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::Builder::new()
            .name("device-server".into())
            .spawn(move || self.run(&s))
            .expect("spawning the device server thread");
        ServerHandle {
            stop,
            thread: Some(thread),
        }
    }

    fn receive(&mut self, chunk: &[u8]) {
        // Frames borrow the decoder's buffer; copy the parsed commands out first (they are Copy).
        let mut cmds: [(u8, u32, Result<Command, Nack>); 8] =
            [(0, 0, Err(Nack::new(NackCode::Internal, ""))); 8];
        let mut n = 0;
        let mut dec = std::mem::take(&mut self.dec);
        let mut rest = chunk;
        // Feed in slices so that at most 8 commands are pending at once.
        while !rest.is_empty() {
            let take = rest.len().min(64);
            dec.feed(&rest[..take], |f| {
                let parsed = match parse_command(&f) {
                    Ok((id, c)) => Some((f.version, id, Ok(c))),
                    Err(e) if f.payload.len() >= 4 => {
                        let id = u32::from_le_bytes([
                            f.payload[0],
                            f.payload[1],
                            f.payload[2],
                            f.payload[3],
                        ]);
                        Some((f.version, id, Err(decode_refusal(f.kind, e))))
                    }
                    Err(_) => None,
                };
                if let Some(p) = parsed
                    && n < cmds.len()
                {
                    cmds[n] = p;
                    n += 1;
                }
            });
            rest = &rest[take..];
            for &(version, id, c) in &cmds[..n] {
                // Answer (and go on) in the host's version: see the module docs.
                self.enc.set_version(version);
                self.dispatch(id, c);
            }
            n = 0;
        }
        self.dec = dec;
    }

    fn dispatch(&mut self, cmd_id: u32, cmd: Result<Command, Nack>) {
        self.last_host = Some(Instant::now());
        self.last_host_tick = self.stats.ticks;
        if self.tripped {
            self.tripped = false;
            self.send(&DeviceMsg::Event(Event::Watchdog { tripped: false }));
        }
        let cmd = match cmd {
            Ok(c) => c,
            Err(nack) => {
                self.reply(cmd_id, Err(nack));
                return;
            }
        };
        self.stats.commands += 1;
        if matches!(cmd, Command::Hello) {
            self.dedup.clear();
            // No command may keep the device from answering a Hello: it ends a stall.
            self.faults.end_stall();
        } else if let Some(pos) = self.dedup.iter().position(|(id, _)| *id == cmd_id) {
            self.stats.duplicates += 1;
            if let Some(r) = self.dedup[pos].1 {
                self.reply(cmd_id, r);
                return;
            }
            // Read-only command: answering it again is the same as remembering it.
        }
        let result = self.execute(&cmd, cmd_id);
        let configured = matches!((&cmd, &result), (Command::ConfigureChannel(_), Some(Ok(_))));
        if let Some(result) = result {
            self.remember(cmd_id, Some(result));
            self.reply(cmd_id, result);
        } else {
            self.remember(cmd_id, None);
        }
        // The configuration in force is announced after a Hello and whenever a new one takes
        // effect (at once, here: the next telemetry frame already follows it).
        if matches!(cmd, Command::Hello) || configured {
            let ev = Event::ChannelConfig {
                config_id: self.config_id,
                config: self.channel,
            };
            self.send(&DeviceMsg::Event(ev));
        }
    }

    fn remember(&mut self, cmd_id: u32, r: Remembered) {
        if self.dedup.iter().any(|(id, _)| *id == cmd_id) {
            return;
        }
        if self.dedup.len() == DEDUP_DEPTH {
            self.dedup.pop_front();
        }
        self.dedup.push_back((cmd_id, r));
    }

    /// Executes a command; `None` when the reply was already sent (all parameters).
    fn execute(&mut self, cmd: &Command, cmd_id: u32) -> Option<Result<AckValue<'static>, Nack>> {
        let simulated = self.hello.kind == DeviceKind::Simulated;
        Some(match *cmd {
            Command::Hello => Ok(AckValue::Hello(self.hello)),
            Command::Heartbeat => Ok(AckValue::None),
            Command::GetParam { id } => match (id.info(), self.backend.get_param(id)) {
                (Some(_), Some(v)) => Ok(AckValue::Param(id, v)),
                _ => Err(Nack::new(
                    NackCode::UnknownParam,
                    &format!("no parameter with id 0x{:04x}", id.0),
                )),
            },
            Command::SetParam { id, value } => match id.info() {
                None => Err(Nack::new(
                    NackCode::UnknownParam,
                    &format!("no parameter with id 0x{:04x}", id.0),
                )),
                Some(info) => match info.check(value) {
                    Err(e) => Err(Nack::new(NackCode::OutOfRange, &e.to_string())),
                    Ok(v) => self
                        .backend
                        .set_param(id, v)
                        .map(|held| AckValue::Param(id, held)),
                },
            },
            Command::GetAllParams => {
                let mut pairs = [(ParamId(0), 0.0); PARAMS.len()];
                let mut n = 0;
                for p in PARAMS {
                    if let Some(v) = self.backend.get_param(p.id) {
                        pairs[n] = (p.id, v);
                        n += 1;
                    }
                }
                let msg = DeviceMsg::Ack {
                    cmd_id,
                    value: AckValue::Params(ParamList::Pairs(&pairs[..n])),
                };
                self.send(&msg);
                return None;
            }
            Command::ConfigureChannel(c) => self.configure(c),
            Command::SetLinkFaults(f) => {
                if simulated {
                    match f.validate() {
                        Ok(()) => {
                            self.faults.configure(f);
                            Ok(AckValue::None)
                        }
                        Err(e) => Err(Nack::new(NackCode::OutOfRange, &e.to_string())),
                    }
                } else {
                    Err(Nack::new(
                        NackCode::Unsupported,
                        "link-fault injection exists only on the simulator",
                    ))
                }
            }
            Command::SetShaping { axis, shaping } => self.set_shaping(axis, &shaping),
            Command::GetShaping { axis } => self
                .shaping_capable()
                .and_then(|()| self.backend.shaping(axis))
                .and_then(|shaping| Self::shaping_ack(axis, &shaping)),
            Command::SetControllerSos {
                axis,
                integral,
                derivative,
            } => self
                .sos_capable()
                .and_then(|()| {
                    Self::checked(WireSos::Controller {
                        integral,
                        derivative,
                    })
                })
                .and_then(|_| {
                    self.backend
                        .set_controller_sos(axis, &integral, &derivative)
                })
                .map(|sos| AckValue::Sos { axis, sos }),
            Command::SetChainSos { axis, sections } => self
                .sos_capable()
                .and_then(|()| Self::checked(WireSos::Chain(sections)))
                .and_then(|_| self.backend.set_chain_sos(axis, &sections))
                .map(|sos| AckValue::Sos { axis, sos }),
            Command::GetSos { axis, which } => self
                .sos_capable()
                .and_then(|()| self.backend.sos(axis, which))
                .map(|sos| AckValue::Sos { axis, sos }),
            Command::SetDisturbance(_) | Command::BaseMotion { .. } if !simulated => {
                Err(Nack::new(
                    NackCode::Unsupported,
                    "disturbance and base-motion injection exist only on the simulator",
                ))
            }
            other => self
                .backend
                .handle(&other)
                .map(|v| v.map_or(AckValue::None, AckValue::Value)),
        })
    }

    fn shaping_capable(&self) -> Result<(), Nack> {
        if self.hello.capabilities.has(Capabilities::SHAPING) {
            Ok(())
        } else {
            Err(Nack::new(
                NackCode::Unsupported,
                "this device has no loop-shaping filters (capability bit 8)",
            ))
        }
    }

    fn sos_capable(&self) -> Result<(), Nack> {
        if self.hello.capabilities.has(Capabilities::SOS) {
            Ok(())
        } else {
            Err(no_sos())
        }
    }

    /// The sections if they pass the device's checks, else NACK OutOfRange naming the section
    /// and coefficient.
    fn checked(sos: WireSos) -> Result<WireSos, Nack> {
        sos.check()
            .map(|()| sos)
            .map_err(|e| Nack::new(NackCode::OutOfRange, &e.to_string()))
    }

    fn shaping_ack(axis: Axis, shaping: &Shaping) -> Result<AckValue<'static>, Nack> {
        match WireShaping::from_shaping(shaping) {
            Some(shaping) => Ok(AckValue::Shaping { axis, shaping }),
            None => Err(Nack::new(
                NackCode::Internal,
                "the shaping in force does not fit the protocol",
            )),
        }
    }

    /// Validates the whole shaping at the servo tick before the backend sees any of it.
    fn set_shaping(&mut self, axis: Axis, wire: &WireShaping) -> Result<AckValue<'static>, Nack> {
        self.shaping_capable()?;
        let shaping = wire.to_shaping();
        if let Err(e) = shaping.validate(crate::unit::TS) {
            return Err(Nack::new(NackCode::OutOfRange, &e.to_string()));
        }
        let applied = self.backend.set_shaping(axis, &shaping)?;
        Self::shaping_ack(axis, &applied)
    }

    fn configure(&mut self, c: ChannelConfig) -> Result<AckValue<'static>, Nack> {
        if let Some(&s) = c
            .signals()
            .iter()
            .find(|&&s| !self.backend.supports_signal(s))
        {
            return Err(Nack::new(
                NackCode::Unsupported,
                &format!("this device cannot supply signal {s}"),
            ));
        }
        if let Err(reason) = frame_budget(&c, self.config.baud).check(&c) {
            return Err(Nack::new(NackCode::OverBudget, &reason));
        }
        self.channel = c;
        self.config_id = self.config_id.wrapping_add(1);
        Ok(AckValue::Config {
            config_id: self.config_id,
            config: c,
        })
    }

    fn reply(&mut self, cmd_id: u32, r: Result<AckValue<'static>, Nack>) {
        let msg = match r {
            Ok(value) => DeviceMsg::Ack { cmd_id, value },
            Err(nack) => {
                self.stats.nacks += 1;
                DeviceMsg::Nack { cmd_id, nack }
            }
        };
        self.send(&msg);
    }

    /// Encodes and sends; false when the frame was dropped (transport full or stalled).
    fn send(&mut self, msg: &DeviceMsg<'_>) -> bool {
        let Ok(n) = encode_device(&mut self.enc, msg, &mut self.out) else {
            return false;
        };
        let Some(bytes) = self.faults.apply(&self.out[..n]) else {
            return false;
        };
        match self.transport.tx.try_send(bytes) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => false,
            Err(TrySendError::Disconnected(_)) => {
                self.closed = true;
                false
            }
        }
    }

    fn tick(&mut self) {
        // The watchdog is checked before the loop runs, as firmware does at the top of its
        // cycle: the millisecond in which it trips already applies zero torque.
        if let Some(t) = self.last_host
            && !self.tripped
            && self.host_silent_since(t)
        {
            self.tripped = true;
            self.stats.watchdog_trips += 1;
            self.backend.watchdog_tripped();
            self.send(&DeviceMsg::Event(Event::Watchdog { tripped: true }));
        }
        self.backend.tick();
        self.stats.ticks += 1;
        self.time_us += 1000;
        while let Some(ev) = self.backend.poll_event() {
            self.send(&DeviceMsg::Event(ev));
        }
        if !self.channel.is_off() && self.stats.ticks.is_multiple_of(self.channel.divider as u64) {
            self.telemetry();
        }
    }

    /// Whether the host has been silent for the watchdog time since its last frame (handled
    /// at `t`): in device time, the ticks since then; ticking as fast as possible, wall time.
    fn host_silent_since(&self, t: Instant) -> bool {
        match self.config.pacing {
            Pacing::RealTime => {
                (self.stats.ticks - self.last_host_tick) * 1000
                    >= self.config.watchdog.as_micros() as u64
            }
            Pacing::AsFastAsPossible => t.elapsed() > self.config.watchdog,
        }
    }

    fn telemetry(&mut self) {
        let mut data = [0u8; super::frame::MAX_PAYLOAD];
        let mut pos = 0;
        for &s in self.channel.signals() {
            if let Some(info) = s.info() {
                info.encode(self.backend.signal(s), &mut data[pos..]);
                pos += info.wire.size();
            }
        }
        let mut status = self.backend.status().0;
        if self.tripped {
            status |= StatusFlags::WATCHDOG;
        }
        if self.hello.kind == DeviceKind::Simulated {
            status |= StatusFlags::SIMULATED;
        }
        if self.faults.active() {
            status |= StatusFlags::LINK_FAULTS;
        }
        if self.last_host.is_some() && !self.tripped {
            status |= StatusFlags::HOST_CONNECTED;
        }
        if self.overrun {
            status |= StatusFlags::TX_OVERRUN;
        }
        let view = TelemetryView {
            config_id: self.config_id,
            time_us: self.time_us as u32,
            status: StatusFlags(status),
            data: &data[..pos],
        };
        if self.send(&DeviceMsg::Telemetry(view)) {
            self.stats.telemetry_frames += 1;
            self.overrun = false;
        } else {
            self.stats.telemetry_dropped += 1;
            self.overrun = true;
        }
    }
}

/// The NACK for a command frame that does not decode, with a reason naming what is wrong:
/// the field, its value and what is allowed (`invalid axis = 7: allowed 0 (traverse) or 1
/// (elevation)`), as the device kit answers; a type this protocol lacks is UnknownCommand.
fn decode_refusal(kind: u8, e: super::frame::DecodeError) -> Nack {
    use super::frame::DecodeError;
    let name = super::message::kind::name(kind);
    match e {
        DecodeError::UnknownType(t) => Nack::new(
            NackCode::UnknownCommand,
            &format!(
                "unknown command type 0x{t:02x} (this device speaks protocol version {})",
                super::frame::PROTOCOL_VERSION
            ),
        ),
        DecodeError::Invalid { .. } => Nack::new(NackCode::Malformed, &e.to_string()),
        DecodeError::OutOfRange { .. } => Nack::new(NackCode::OutOfRange, &e.to_string()),
        DecodeError::Truncated => Nack::new(
            NackCode::Malformed,
            &format!("malformed {name}: the payload ends inside its fields"),
        ),
        DecodeError::Trailing => Nack::new(
            NackCode::Malformed,
            &format!("malformed {name}: trailing bytes after its fields"),
        ),
        other => Nack::new(NackCode::Malformed, &format!("malformed {name}: {other}")),
    }
}

/// A server running on its own thread.
pub struct ServerHandle<B> {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<B>>,
}

impl<B> ServerHandle<B> {
    /// Stops the server and returns its backend (`None` if the server thread panicked).
    pub fn stop(mut self) -> Option<B> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok())
    }
}

impl<B> Drop for ServerHandle<B> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
