//! The link: the wire protocol, its codec, the transports (serial, pseudo-terminal,
//! in-process) and the client API through which every host-side part talks to a device.
//!
//! Layers, bottom up (the protocol itself is specified in `docs/protocol.md`):
//! - [`cobs`], [`frame`]: COBS framing with a 0x00 delimiter, CRC-32, sequence numbers; the
//!   streaming [`Decoder`] (fixed buffer, no allocation per frame).
//! - [`signals`], [`params`]: the signal catalogue and the parameter table; [`controller`]: a
//!   controller's parameters on the wire.
//! - [`channel`]: test channel configuration and its line budget ([`frame_budget`]).
//! - [`message`]: commands, ACK/NACK, telemetry, events and their payload layouts; [`sos`]:
//!   second-order sections on the wire (capability bit 9) and the checks a device applies.
//! - [`transport`], [`serial`], [`pty`]: byte pipes as crossbeam channels (in-process, serial
//!   port, pseudo-terminal); [`faults`]: device-side link-fault injection.
//! - [`server`]: the [`DeviceBackend`] trait and the [`DeviceServer`] (device side).
//! - [`client`]: the [`Client`], the only way the host talks to a device.

pub mod channel;
pub mod cobs;
pub mod controller;
pub mod frame;
pub mod message;
pub mod params;
pub mod signals;
pub mod sos;

pub use channel::{Budget, ChannelConfig, DEFAULT_BAUD, MAX_SIGNALS, check_baud, frame_budget};
pub use frame::{
    DecodeError, Decoder, DecoderStats, Encoder, Frame, MAX_ENCODED, MIN_PROTOCOL_VERSION,
    PROTOCOL_VERSION,
};
pub use message::{
    AckValue, Capabilities, Command, DeviceKind, DeviceMsg, Disturbance, Event, Generator, Hello,
    LinkFaults, Mode, MultisineSpec, Nack, NackCode, ParamList, ShortStr, StatusFlags, SweepLoop,
    SweepSpec, TelemetryView, WireShaping, encode_command, encode_device, parse_command,
    parse_device,
};
pub use params::{AxisParam, PARAMS, ParamId, ParamInfo, ParamKind};
pub use signals::{
    Axis, AxisSignal, GlobalSignal, SIGNALS, SignalId, SignalInfo, SignalRef, WireType,
};
pub use sos::{Cascade, SosWhich, WireSections, WireSos};

pub mod client;
pub mod error;
pub mod faults;
pub mod pty;
pub mod serial;
pub mod server;
pub mod transport;

pub use client::CommandRecord;
pub use client::{
    AppliedController, Client, ClientConfig, LayoutTracker, LinkHealth, Reply, TelemetrySample,
    Ticket,
};
pub use error::LinkError;
pub use server::{DeviceBackend, DeviceServer, Pacing, ServerConfig, ServerHandle, ServerStats};
pub use transport::{Transport, in_process_pair};
