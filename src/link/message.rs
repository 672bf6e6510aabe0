//! The messages: host commands, device replies (ACK/NACK), telemetry and events, with their
//! payload encoding. Every type here is `Copy` or borrows from the decoder's buffer, so parsing
//! a frame never allocates.
//!
//! Layouts are specified byte by byte in `docs/protocol.md`; all multi-byte fields are
//! little-endian.

use super::channel::{ChannelConfig, MAX_SIGNALS};
use super::frame::{DecodeError, Encoder, Frame, MAX_ENCODED, Reader, Writer};
use super::params::ParamId;
use super::signals::{Axis, SignalId};
use super::sos::{MAX_CHAIN_SECTIONS, MAX_TERM_SECTIONS, SosWhich, WireSections, WireSos};
use crate::shaping::{FilterSpec, MAX_FILTERS, ObserverSpec, Shaping};
use std::fmt;

/// Message type bytes (frame header byte 1).
pub mod kind {
    pub const HELLO: u8 = 0x01;
    pub const HEARTBEAT: u8 = 0x02;
    pub const SET_MODE: u8 = 0x03;
    pub const SET_DEMAND: u8 = 0x04;
    pub const SET_GENERATOR: u8 = 0x05;
    pub const GET_PARAM: u8 = 0x06;
    pub const SET_PARAM: u8 = 0x07;
    pub const GET_ALL_PARAMS: u8 = 0x08;
    pub const START_SWEEP: u8 = 0x09;
    pub const ABORT_SWEEP: u8 = 0x0A;
    pub const CONFIGURE_CHANNEL: u8 = 0x0B;
    pub const ESTOP: u8 = 0x0C;
    pub const STABILIZATION: u8 = 0x0D;
    pub const SET_DISTURBANCE: u8 = 0x0E;
    pub const BASE_MOTION: u8 = 0x0F;
    pub const LINK_FAULTS: u8 = 0x10;
    pub const START_MULTISINE: u8 = 0x11;
    /// Protocol version 2.
    pub const SET_SHAPING: u8 = 0x12;
    /// Protocol version 2.
    pub const GET_SHAPING: u8 = 0x13;
    /// Capability bit 9 (second-order sections).
    pub const SET_CONTROLLER_SOS: u8 = 0x14;
    /// Capability bit 9.
    pub const SET_CHAIN_SOS: u8 = 0x15;
    /// Capability bit 9.
    pub const GET_SOS: u8 = 0x16;
    pub const ACK: u8 = 0x80;
    pub const NACK: u8 = 0x81;
    pub const TELEMETRY: u8 = 0x82;
    pub const EVENT: u8 = 0x83;
}

/// A short string stored inline (UTF-8, at most `N` bytes), so messages stay `Copy`.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct ShortStr<const N: usize> {
    len: u8,
    bytes: [u8; N],
}

impl<const N: usize> ShortStr<N> {
    /// Copies `s`, cut at a character boundary to at most `N` bytes.
    pub fn new(s: &str) -> Self {
        let mut end = s.len().min(N).min(255);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        let mut bytes = [0u8; N];
        bytes[..end].copy_from_slice(&s.as_bytes()[..end]);
        ShortStr {
            len: end as u8,
            bytes,
        }
    }
    /// The text.
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }
}

impl<const N: usize> fmt::Debug for ShortStr<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl<const N: usize> fmt::Display for ShortStr<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Operating mode of one axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Motor off, zero torque.
    Off = 0,
    /// Open loop: the demand is a torque (Nm).
    Torque = 1,
    /// Speed loop: the demand is an inertial rate (rad/s).
    Speed = 2,
    /// Position loop: the demand is an angle (rad).
    Position = 3,
    /// Video tracking: the bore-sight error drives the position loop.
    Track = 4,
}

impl Mode {
    /// The mode for a wire byte.
    pub fn from_u8(v: u8) -> Option<Mode> {
        Some(match v {
            0 => Mode::Off,
            1 => Mode::Torque,
            2 => Mode::Speed,
            3 => Mode::Position,
            4 => Mode::Track,
            _ => return None,
        })
    }
}

/// A test-signal generator added to an axis's demand (in the unit of the axis's mode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Generator {
    /// No generator.
    Off,
    /// A step of `amplitude` at once.
    Step { amplitude: f64 },
    /// A ramp at `slope` per second until it reaches `target`.
    Ramp { slope: f64, target: f64 },
    /// `amplitude · sin(2π frequency_hz t)`.
    Sine { amplitude: f64, frequency_hz: f64 },
}

/// Which loop a sweep excites.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SweepLoop {
    /// Sine torque into the open torque input (plant identification).
    OpenTorque = 0,
    /// Sine speed demand into the closed speed loop.
    ClosedSpeed = 1,
}

/// A stepped-sine sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepSpec {
    pub axis: Axis,
    pub start_hz: f64,
    pub end_hz: f64,
    pub step_hz: f64,
    /// Sine cycles dwelt at each frequency.
    pub cycles: u16,
    /// Nm (open torque) or rad/s (closed speed).
    pub amplitude: f64,
    pub loop_kind: SweepLoop,
}

/// A periodic Schroeder multisine on a sweep's grid (`analysis::multisine`): lines at
/// `start_hz, start_hz + step_hz, … ≤ end_hz`, harmonics of the period `1/step_hz`; peak
/// `amplitude`; `transient_periods` played and discarded (the first fades in), then `periods`
/// analysed. Build it with [`MultisineSpec::new`], which refuses an invalid plan before anything
/// is sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MultisineSpec {
    pub axis: Axis,
    pub start_hz: f64,
    pub end_hz: f64,
    pub step_hz: f64,
    /// Peak of the signal: Nm (open torque) or rad/s (closed speed).
    pub amplitude: f64,
    /// Analysed periods.
    pub periods: u16,
    /// Leading periods the estimator discards.
    pub transient_periods: u16,
    pub loop_kind: SweepLoop,
}

impl MultisineSpec {
    /// The command's arguments for `plan` on `axis`, after checking the plan as the device
    /// will (the error names the field and what is allowed).
    pub fn new(
        axis: Axis,
        plan: &crate::analysis::MultisinePlan,
        loop_kind: SweepLoop,
    ) -> crate::error::Result<Self> {
        plan.validate()?;
        // validate() bounds both counts by u16::MAX.
        Ok(Self {
            axis,
            start_hz: plan.start_hz,
            end_hz: plan.end_hz,
            step_hz: plan.step_hz,
            amplitude: plan.amplitude,
            periods: plan.periods as u16,
            transient_periods: plan.transient_periods as u16,
            loop_kind,
        })
    }

    /// The plan the arguments describe (for the device to validate and schedule).
    pub fn plan(&self) -> crate::analysis::MultisinePlan {
        crate::analysis::MultisinePlan {
            start_hz: self.start_hz,
            end_hz: self.end_hz,
            step_hz: self.step_hz,
            amplitude: self.amplitude,
            periods: u32::from(self.periods),
            transient_periods: u32::from(self.transient_periods),
        }
    }
}

/// A sinusoidal torque disturbance (simulator only); amplitude 0 switches the slot off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    pub axis: Axis,
    /// Slot 0..4, so up to four sines per axis.
    pub slot: u8,
    pub amplitude_nm: f64,
    pub frequency_hz: f64,
    pub phase_rad: f64,
}

/// Link faults the device side injects into what it sends (simulator only).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkFaults {
    /// Probability that each sent bit is flipped.
    pub bit_flip_rate: f64,
    /// Probability that each sent byte is dropped.
    pub drop_rate: f64,
    /// Probability that a random byte is inserted before each sent byte.
    pub insert_rate: f64,
    /// One stall of the device's output, in ms, starting now (0: none).
    pub stall_ms: u32,
}

/// Filter kind bytes of [`WireShaping`] records.
pub mod filter_kind {
    /// Params: f_hz, zeta_zero, zeta_pole.
    pub const NOTCH: u8 = 1;
    /// Params: f_hz, 0, 0.
    pub const LOW_PASS1: u8 = 2;
    /// Params: f_hz, zeta, 0.
    pub const LOW_PASS2: u8 = 3;
    /// Params: zero_hz, pole_hz, 0.
    pub const LEAD_LAG: u8 = 4;
}

/// One axis's loop shaping as it travels (`SetShaping`, and the ACK of it and of
/// `GetShaping`): up to [`MAX_FILTERS`](crate::shaping::MAX_FILTERS) filters in chain order and
/// the observer. Fixed-size so messages stay `Copy`; convert with
/// [`WireShaping::from_shaping`] and [`WireShaping::to_shaping`]. The values are not checked
/// here: the host checks them before sending and the device again before applying
/// ([`crate::shaping::Shaping::validate`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WireShaping {
    len: u8,
    filters: [FilterSpec; MAX_FILTERS],
    pub observer: Option<ObserverSpec>,
}

impl WireShaping {
    /// The wire form of `shaping`; `None` with more filters than the wire carries.
    pub fn from_shaping(shaping: &Shaping) -> Option<Self> {
        if shaping.filters.len() > MAX_FILTERS {
            return None;
        }
        let mut filters = [FilterSpec::LowPass1 { f_hz: 0.0 }; MAX_FILTERS];
        filters[..shaping.filters.len()].copy_from_slice(&shaping.filters);
        Some(Self {
            len: shaping.filters.len() as u8,
            filters,
            observer: shaping.observer,
        })
    }

    /// The filters in chain order.
    pub fn filters(&self) -> &[FilterSpec] {
        &self.filters[..self.len as usize]
    }

    /// The shaping it describes.
    pub fn to_shaping(&self) -> Shaping {
        Shaping {
            filters: self.filters().to_vec(),
            observer: self.observer,
        }
    }

    fn write(&self, w: &mut Writer<'_>) {
        w.u8(self.len);
        for f in self.filters() {
            let (kind, a, b, c) = match *f {
                FilterSpec::Notch {
                    f_hz,
                    zeta_zero,
                    zeta_pole,
                } => (filter_kind::NOTCH, f_hz, zeta_zero, zeta_pole),
                FilterSpec::LowPass1 { f_hz } => (filter_kind::LOW_PASS1, f_hz, 0.0, 0.0),
                FilterSpec::LowPass2 { f_hz, zeta } => (filter_kind::LOW_PASS2, f_hz, zeta, 0.0),
                FilterSpec::LeadLag { zero_hz, pole_hz } => {
                    (filter_kind::LEAD_LAG, zero_hz, pole_hz, 0.0)
                }
            };
            w.u8(kind);
            w.f64(a);
            w.f64(b);
            w.f64(c);
        }
        // The observer block is always there (zeros when off): one layout to parse.
        let o = self.observer;
        w.u8(o.is_some() as u8);
        w.f64(o.map_or(0.0, |o| o.inertia_kg_m2));
        w.f64(o.map_or(0.0, |o| o.delay_s));
        w.u8(o.map_or(0, |o| o.order));
        w.f64(o.map_or(0.0, |o| o.cutoff_hz));
    }

    fn read(r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let len = r.u8()?;
        if len as usize > MAX_FILTERS {
            return Err(DecodeError::BadValue("filter count"));
        }
        let mut filters = [FilterSpec::LowPass1 { f_hz: 0.0 }; MAX_FILTERS];
        for f in filters.iter_mut().take(len as usize) {
            let kind = r.u8()?;
            let (a, b, c) = (r.f64()?, r.f64()?, r.f64()?);
            *f = match kind {
                filter_kind::NOTCH => FilterSpec::Notch {
                    f_hz: a,
                    zeta_zero: b,
                    zeta_pole: c,
                },
                filter_kind::LOW_PASS1 => FilterSpec::LowPass1 { f_hz: a },
                filter_kind::LOW_PASS2 => FilterSpec::LowPass2 { f_hz: a, zeta: b },
                filter_kind::LEAD_LAG => FilterSpec::LeadLag {
                    zero_hz: a,
                    pole_hz: b,
                },
                _ => return Err(DecodeError::BadValue("filter kind")),
            };
        }
        let on = read_bool(r)?;
        let (inertia_kg_m2, delay_s) = (r.f64()?, r.f64()?);
        let order = r.u8()?;
        let cutoff_hz = r.f64()?;
        Ok(Self {
            len,
            filters,
            observer: on.then_some(ObserverSpec {
                inertia_kg_m2,
                delay_s,
                order,
                cutoff_hz,
            }),
        })
    }
}

/// A host → device command. Every command travels with a command id and is answered by one
/// ACK or NACK with that id.
// Copy values on the wire's fixed-size buffers (no heap): the sections make one variant large.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// Opens a session; answered with the device's [`Hello`]. Clears the de-duplication memory.
    Hello,
    /// Keeps the watchdog fed.
    Heartbeat,
    SetMode {
        axis: Axis,
        mode: Mode,
    },
    /// Demand in the unit of the axis's mode (Nm, rad/s, rad).
    SetDemand {
        axis: Axis,
        value: f64,
    },
    SetGenerator {
        axis: Axis,
        generator: Generator,
    },
    GetParam {
        id: ParamId,
    },
    SetParam {
        id: ParamId,
        value: f64,
    },
    GetAllParams,
    StartSweep(SweepSpec),
    /// Starts a multisine (capability [`Capabilities::MULTISINE`]); aborted by `AbortSweep`,
    /// ended by `SweepDone` like a sweep.
    StartMultisine(MultisineSpec),
    AbortSweep {
        axis: Axis,
    },
    ConfigureChannel(ChannelConfig),
    /// Engage (true) or release (false) the emergency stop.
    EStop {
        engage: bool,
    },
    Stabilization {
        on: bool,
    },
    SetDisturbance(Disturbance),
    BaseMotion {
        on: bool,
    },
    SetLinkFaults(LinkFaults),
    /// Replaces `axis`'s whole filter chain and observer at once (capability
    /// [`Capabilities::SHAPING`], protocol version 2); acknowledged with the shaping applied.
    SetShaping {
        axis: Axis,
        shaping: WireShaping,
    },
    /// Reads `axis`'s shaping (capability [`Capabilities::SHAPING`], protocol version 2).
    GetShaping {
        axis: Axis,
    },
    /// Uploads `axis`'s realized speed controller (capability [`Capabilities::SOS`]): the
    /// integral cascade of s^λ and the derivative cascade of s^μ/(T_f s + 1).
    SetControllerSos {
        axis: Axis,
        integral: WireSections,
        derivative: WireSections,
    },
    /// Uploads `axis`'s filter chain as sections (capability [`Capabilities::SOS`]).
    SetChainSos {
        axis: Axis,
        sections: WireSections,
    },
    /// Reads the sections `axis` runs (capability [`Capabilities::SOS`]).
    GetSos {
        axis: Axis,
        which: SosWhich,
    },
}

impl Command {
    /// The message type byte.
    pub fn kind(&self) -> u8 {
        use kind::*;
        match self {
            Command::Hello => HELLO,
            Command::Heartbeat => HEARTBEAT,
            Command::SetMode { .. } => SET_MODE,
            Command::SetDemand { .. } => SET_DEMAND,
            Command::SetGenerator { .. } => SET_GENERATOR,
            Command::GetParam { .. } => GET_PARAM,
            Command::SetParam { .. } => SET_PARAM,
            Command::GetAllParams => GET_ALL_PARAMS,
            Command::StartSweep(_) => START_SWEEP,
            Command::StartMultisine(_) => START_MULTISINE,
            Command::AbortSweep { .. } => ABORT_SWEEP,
            Command::ConfigureChannel(_) => CONFIGURE_CHANNEL,
            Command::EStop { .. } => ESTOP,
            Command::Stabilization { .. } => STABILIZATION,
            Command::SetDisturbance(_) => SET_DISTURBANCE,
            Command::BaseMotion { .. } => BASE_MOTION,
            Command::SetLinkFaults(_) => LINK_FAULTS,
            Command::SetShaping { .. } => SET_SHAPING,
            Command::GetShaping { .. } => GET_SHAPING,
            Command::SetControllerSos { .. } => SET_CONTROLLER_SOS,
            Command::SetChainSos { .. } => SET_CHAIN_SOS,
            Command::GetSos { .. } => GET_SOS,
        }
    }

    fn write(&self, w: &mut Writer<'_>) {
        match *self {
            Command::Hello | Command::Heartbeat | Command::GetAllParams => {}
            Command::SetMode { axis, mode } => {
                w.u8(axis as u8);
                w.u8(mode as u8);
            }
            Command::SetDemand { axis, value } => {
                w.u8(axis as u8);
                w.f64(value);
            }
            Command::SetGenerator { axis, generator } => {
                w.u8(axis as u8);
                let (tag, a, b) = match generator {
                    Generator::Off => (0, 0.0, 0.0),
                    Generator::Step { amplitude } => (1, amplitude, 0.0),
                    Generator::Ramp { slope, target } => (2, slope, target),
                    Generator::Sine {
                        amplitude,
                        frequency_hz,
                    } => (3, amplitude, frequency_hz),
                };
                w.u8(tag);
                w.f64(a);
                w.f64(b);
            }
            Command::GetParam { id } => w.u16(id.0),
            Command::SetParam { id, value } => {
                w.u16(id.0);
                w.f64(value);
            }
            Command::StartSweep(s) => {
                w.u8(s.axis as u8);
                w.f64(s.start_hz);
                w.f64(s.end_hz);
                w.f64(s.step_hz);
                w.u16(s.cycles);
                w.f64(s.amplitude);
                w.u8(s.loop_kind as u8);
            }
            Command::StartMultisine(s) => {
                w.u8(s.axis as u8);
                w.f64(s.start_hz);
                w.f64(s.end_hz);
                w.f64(s.step_hz);
                w.f64(s.amplitude);
                w.u16(s.periods);
                w.u16(s.transient_periods);
                w.u8(s.loop_kind as u8);
            }
            Command::AbortSweep { axis } | Command::GetShaping { axis } => w.u8(axis as u8),
            Command::SetControllerSos {
                axis,
                integral,
                derivative,
            } => {
                w.u8(axis as u8);
                integral.write(w);
                derivative.write(w);
            }
            Command::SetChainSos { axis, sections } => {
                w.u8(axis as u8);
                sections.write(w);
            }
            Command::GetSos { axis, which } => {
                w.u8(axis as u8);
                w.u8(which as u8);
            }
            Command::SetShaping { axis, shaping } => {
                w.u8(axis as u8);
                shaping.write(w);
            }
            Command::ConfigureChannel(c) => write_config(w, &c),
            Command::EStop { engage } => w.u8(engage as u8),
            Command::Stabilization { on } | Command::BaseMotion { on } => w.u8(on as u8),
            Command::SetDisturbance(d) => {
                w.u8(d.axis as u8);
                w.u8(d.slot);
                w.f64(d.amplitude_nm);
                w.f64(d.frequency_hz);
                w.f64(d.phase_rad);
            }
            Command::SetLinkFaults(f) => {
                w.f64(f.bit_flip_rate);
                w.f64(f.drop_rate);
                w.f64(f.insert_rate);
                w.u32(f.stall_ms);
            }
        }
    }

    fn read(kind: u8, r: &mut Reader<'_>) -> Result<Command, DecodeError> {
        use kind::*;
        Ok(match kind {
            HELLO => Command::Hello,
            HEARTBEAT => Command::Heartbeat,
            GET_ALL_PARAMS => Command::GetAllParams,
            SET_MODE => {
                let axis = read_axis(r)?;
                let mode = Mode::from_u8(r.u8()?).ok_or(DecodeError::BadValue("mode"))?;
                Command::SetMode { axis, mode }
            }
            SET_DEMAND => Command::SetDemand {
                axis: read_axis(r)?,
                value: r.f64()?,
            },
            SET_GENERATOR => {
                let axis = read_axis(r)?;
                let tag = r.u8()?;
                let (a, b) = (r.f64()?, r.f64()?);
                let generator = match tag {
                    0 => Generator::Off,
                    1 => Generator::Step { amplitude: a },
                    2 => Generator::Ramp {
                        slope: a,
                        target: b,
                    },
                    3 => Generator::Sine {
                        amplitude: a,
                        frequency_hz: b,
                    },
                    _ => return Err(DecodeError::BadValue("generator")),
                };
                Command::SetGenerator { axis, generator }
            }
            GET_PARAM => Command::GetParam {
                id: ParamId(r.u16()?),
            },
            SET_PARAM => Command::SetParam {
                id: ParamId(r.u16()?),
                value: r.f64()?,
            },
            START_SWEEP => {
                let axis = read_axis(r)?;
                let (start_hz, end_hz, step_hz) = (r.f64()?, r.f64()?, r.f64()?);
                let cycles = r.u16()?;
                let amplitude = r.f64()?;
                let loop_kind = read_sweep_loop(r)?;
                Command::StartSweep(SweepSpec {
                    axis,
                    start_hz,
                    end_hz,
                    step_hz,
                    cycles,
                    amplitude,
                    loop_kind,
                })
            }
            START_MULTISINE => {
                let axis = read_axis(r)?;
                let (start_hz, end_hz, step_hz) = (r.f64()?, r.f64()?, r.f64()?);
                let amplitude = r.f64()?;
                let (periods, transient_periods) = (r.u16()?, r.u16()?);
                let loop_kind = read_sweep_loop(r)?;
                Command::StartMultisine(MultisineSpec {
                    axis,
                    start_hz,
                    end_hz,
                    step_hz,
                    amplitude,
                    periods,
                    transient_periods,
                    loop_kind,
                })
            }
            ABORT_SWEEP => Command::AbortSweep {
                axis: read_axis(r)?,
            },
            SET_SHAPING => Command::SetShaping {
                axis: read_axis(r)?,
                shaping: WireShaping::read(r)?,
            },
            GET_SHAPING => Command::GetShaping {
                axis: read_axis(r)?,
            },
            SET_CONTROLLER_SOS => Command::SetControllerSos {
                axis: read_axis(r)?,
                integral: WireSections::read(r, MAX_TERM_SECTIONS)?,
                derivative: WireSections::read(r, MAX_TERM_SECTIONS)?,
            },
            SET_CHAIN_SOS => Command::SetChainSos {
                axis: read_axis(r)?,
                sections: WireSections::read(r, MAX_CHAIN_SECTIONS)?,
            },
            GET_SOS => Command::GetSos {
                axis: read_axis(r)?,
                which: SosWhich::from_u8(r.u8()?).ok_or(DecodeError::BadValue("sos which"))?,
            },
            CONFIGURE_CHANNEL => Command::ConfigureChannel(read_config(r)?),
            ESTOP => Command::EStop {
                engage: read_bool(r)?,
            },
            STABILIZATION => Command::Stabilization { on: read_bool(r)? },
            BASE_MOTION => Command::BaseMotion { on: read_bool(r)? },
            SET_DISTURBANCE => Command::SetDisturbance(Disturbance {
                axis: read_axis(r)?,
                slot: r.u8()?,
                amplitude_nm: r.f64()?,
                frequency_hz: r.f64()?,
                phase_rad: r.f64()?,
            }),
            LINK_FAULTS => Command::SetLinkFaults(LinkFaults {
                bit_flip_rate: r.f64()?,
                drop_rate: r.f64()?,
                insert_rate: r.f64()?,
                stall_ms: r.u32()?,
            }),
            other => return Err(DecodeError::UnknownType(other)),
        })
    }
}

fn read_axis(r: &mut Reader<'_>) -> Result<Axis, DecodeError> {
    Axis::from_u8(r.u8()?).ok_or(DecodeError::BadValue("axis"))
}

fn read_sweep_loop(r: &mut Reader<'_>) -> Result<SweepLoop, DecodeError> {
    match r.u8()? {
        0 => Ok(SweepLoop::OpenTorque),
        1 => Ok(SweepLoop::ClosedSpeed),
        _ => Err(DecodeError::BadValue("sweep loop")),
    }
}

fn read_bool(r: &mut Reader<'_>) -> Result<bool, DecodeError> {
    match r.u8()? {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(DecodeError::BadValue("bool")),
    }
}

fn write_config(w: &mut Writer<'_>, c: &ChannelConfig) {
    w.u16(c.divider);
    w.u8(c.signals().len() as u8);
    for s in c.signals() {
        w.u8(s.0);
    }
}

fn read_config(r: &mut Reader<'_>) -> Result<ChannelConfig, DecodeError> {
    let divider = r.u16()?;
    let n = r.u8()? as usize;
    if n > MAX_SIGNALS {
        return Err(DecodeError::BadValue("signal count"));
    }
    let ids = r.take(n)?;
    let mut list = [SignalId(0); MAX_SIGNALS];
    for (d, &s) in list.iter_mut().zip(ids) {
        *d = SignalId(s);
    }
    ChannelConfig::new(divider, &list[..n]).map_err(|_| DecodeError::BadValue("channel config"))
}

/// Real hardware or the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceKind {
    Real = 0,
    Simulated = 1,
}

/// Capability bits announced in [`Hello`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Capabilities(pub u32);

impl Capabilities {
    pub const SWEEP: u32 = 1 << 0;
    pub const FRACTIONAL: u32 = 1 << 1;
    pub const TRACKING: u32 = 1 << 2;
    pub const DISTURBANCE: u32 = 1 << 3;
    pub const BASE_MOTION: u32 = 1 << 4;
    pub const LINK_FAULTS: u32 = 1 << 5;
    pub const TRUE_SIGNALS: u32 = 1 << 6;
    /// `StartMultisine` and its `MultisineProgress` events.
    pub const MULTISINE: u32 = 1 << 7;
    /// `SetShaping` / `GetShaping` and the `disturbance_estimate` signal (protocol version 2).
    pub const SHAPING: u32 = 1 << 8;
    /// `SetControllerSos` / `SetChainSos` / `GetSos`, ACK tag 7 and status bit 7: the device
    /// runs the realized controller and chain the host uploads as second-order sections.
    pub const SOS: u32 = 1 << 9;
    /// True when every bit of `bits` is set.
    pub fn has(self, bits: u32) -> bool {
        self.0 & bits == bits
    }
}

/// The device's answer to [`Command::Hello`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Hello {
    pub protocol_version: u8,
    pub kind: DeviceKind,
    /// Firmware (hardware) or simulator version.
    pub firmware: ShortStr<32>,
    pub capabilities: Capabilities,
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NackCode {
    UnknownCommand = 1,
    Malformed = 2,
    UnknownParam = 3,
    OutOfRange = 4,
    /// Not allowed in the current state (e-stop engaged, axis off, …).
    NotAllowed = 5,
    /// Not supported by this device (e.g. a simulator-only command on hardware).
    Unsupported = 6,
    /// Busy (e.g. a sweep runs on the axis).
    Busy = 7,
    /// Test channel configuration over the line budget.
    OverBudget = 8,
    /// Inconsistent with other parameters (e.g. ORA low edge above high edge).
    Conflict = 9,
    Internal = 10,
}

impl NackCode {
    /// The code for a wire byte (unknown codes read as `Internal`).
    pub fn from_u8(v: u8) -> NackCode {
        use NackCode::*;
        match v {
            1 => UnknownCommand,
            2 => Malformed,
            3 => UnknownParam,
            4 => OutOfRange,
            5 => NotAllowed,
            6 => Unsupported,
            7 => Busy,
            8 => OverBudget,
            9 => Conflict,
            _ => Internal,
        }
    }
}

/// A refusal: code and a human-readable reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Nack {
    pub code: NackCode,
    pub reason: ShortStr<160>,
}

impl Nack {
    /// A NACK with a reason (cut to 160 bytes).
    pub fn new(code: NackCode, reason: &str) -> Nack {
        Nack {
            code,
            reason: ShortStr::new(reason),
        }
    }
}

impl fmt::Display for Nack {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}: {}", self.code, self.reason)
    }
}

/// Parameter values as they travel in an ACK of `GetAllParams`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamList<'a> {
    /// As received: `count` records of id u16 + value f64.
    Wire(&'a [u8]),
    /// As the device builds it.
    Pairs(&'a [(ParamId, f64)]),
}

impl<'a> ParamList<'a> {
    /// The (id, value) pairs.
    pub fn iter(&self) -> impl Iterator<Item = (ParamId, f64)> + 'a {
        let (wire, pairs): (&'a [u8], &'a [(ParamId, f64)]) = match *self {
            ParamList::Wire(w) => (w, &[]),
            ParamList::Pairs(p) => (&[], p),
        };
        wire.chunks_exact(10)
            .map(|c| {
                let mut v = [0u8; 8];
                v.copy_from_slice(&c[2..]);
                (
                    ParamId(u16::from_le_bytes([c[0], c[1]])),
                    f64::from_le_bytes(v),
                )
            })
            .chain(pairs.iter().copied())
    }
    /// Number of pairs.
    pub fn len(&self) -> usize {
        match self {
            ParamList::Wire(w) => w.len() / 10,
            ParamList::Pairs(p) => p.len(),
        }
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What an ACK carries back.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AckValue<'a> {
    /// Nothing beyond "applied".
    None,
    /// The value the device applied (e.g. a demand after limiting).
    Value(f64),
    /// A parameter as the device holds it after the command.
    Param(ParamId, f64),
    Hello(Hello),
    Params(ParamList<'a>),
    /// The test channel configuration now in force, with its id.
    Config {
        config_id: u8,
        config: ChannelConfig,
    },
    /// The loop shaping in force on `axis` after the command (protocol version 2).
    Shaping {
        axis: Axis,
        shaping: WireShaping,
    },
    /// The sections in force on `axis` (capability bit 9).
    Sos {
        axis: Axis,
        sos: WireSos,
    },
}

/// Per-axis and global device status, sent in every telemetry frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatusFlags(pub u32);

impl StatusFlags {
    /// Per-axis bits (shift by 8 for elevation; see [`StatusFlags::axis`]).
    pub const TORQUE_SATURATED: u32 = 1 << 0;
    pub const SPEED_LIMITED: u32 = 1 << 1;
    pub const ACCEL_LIMITED: u32 = 1 << 2;
    pub const POSITION_LIMIT: u32 = 1 << 3;
    pub const AXIS_ENABLED: u32 = 1 << 4;
    pub const SWEEP_ACTIVE: u32 = 1 << 5;
    pub const GENERATOR_ACTIVE: u32 = 1 << 6;
    /// A realization parameter changed since the last `SetControllerSos` on a device that
    /// does not realize s^λ itself: the controller still runs the old sections.
    pub const SECTIONS_STALE: u32 = 1 << 7;
    /// Global bits.
    pub const WATCHDOG: u32 = 1 << 16;
    pub const ESTOP: u32 = 1 << 17;
    pub const STABILIZATION: u32 = 1 << 18;
    pub const SIMULATED: u32 = 1 << 19;
    pub const LINK_FAULTS: u32 = 1 << 20;
    pub const HOST_CONNECTED: u32 = 1 << 21;
    /// Telemetry frames were dropped by the device since the previous frame (output full).
    pub const TX_OVERRUN: u32 = 1 << 22;

    /// A per-axis bit moved to `axis`'s byte.
    pub const fn axis(axis: Axis, bit: u32) -> u32 {
        bit << (8 * axis as u32)
    }
    /// True when every bit of `bits` is set.
    pub fn has(self, bits: u32) -> bool {
        self.0 & bits == bits
    }
    /// True when the per-axis `bit` is set for `axis`.
    pub fn axis_has(self, axis: Axis, bit: u32) -> bool {
        self.has(Self::axis(axis, bit))
    }
}

/// A telemetry frame as received: samples still packed in wire form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TelemetryView<'a> {
    /// Id of the configuration the samples follow (see `AckValue::Config`).
    pub config_id: u8,
    /// Device time in µs (wraps after 2^32 µs, about 71.6 minutes).
    pub time_us: u32,
    pub status: StatusFlags,
    /// Packed samples in configuration order.
    pub data: &'a [u8],
}

impl<'a> TelemetryView<'a> {
    /// Unpacks the samples (SI units) into `out`, in configuration order; returns how many.
    /// Fails when the data length does not match the configuration.
    pub fn values_into(
        &self,
        config: &ChannelConfig,
        out: &mut [f64],
    ) -> Result<usize, DecodeError> {
        if self.data.len() != config.sample_bytes() || out.len() < config.signals().len() {
            return Err(DecodeError::BadValue("telemetry length"));
        }
        let mut pos = 0;
        for (o, s) in out.iter_mut().zip(config.signals()) {
            let info = s.info().ok_or(DecodeError::BadValue("signal"))?;
            *o = info.decode(&self.data[pos..]);
            pos += info.wire.size();
        }
        Ok(config.signals().len())
    }
}

/// Asynchronous device events.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The sweep on `axis` dwells at its `index`-th of `total` frequencies.
    SweepProgress {
        axis: Axis,
        index: u16,
        total: u16,
        frequency_hz: f32,
    },
    /// The multisine on `axis` started period `period` of `total` (counted from 0; the first
    /// `transient` are discarded by the estimator). Sent when each period starts.
    MultisineProgress {
        axis: Axis,
        period: u16,
        total: u16,
        transient: u16,
    },
    /// The sweep or multisine on `axis` ended: `completed` false when aborted.
    SweepDone { axis: Axis, completed: bool },
    /// The watchdog tripped (host silent) or was cleared (host back).
    Watchdog { tripped: bool },
    /// The emergency stop was engaged or released.
    EStop { engaged: bool },
    /// A new test channel configuration is in force from the next telemetry frame.
    ChannelConfig {
        config_id: u8,
        config: ChannelConfig,
    },
}

/// Anything the device sends.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DeviceMsg<'a> {
    Ack { cmd_id: u32, value: AckValue<'a> },
    Nack { cmd_id: u32, nack: Nack },
    Telemetry(TelemetryView<'a>),
    Event(Event),
}

impl<'a> DeviceMsg<'a> {
    /// The message type byte.
    pub fn kind(&self) -> u8 {
        match self {
            DeviceMsg::Ack { .. } => kind::ACK,
            DeviceMsg::Nack { .. } => kind::NACK,
            DeviceMsg::Telemetry(_) => kind::TELEMETRY,
            DeviceMsg::Event(_) => kind::EVENT,
        }
    }

    fn write(&self, w: &mut Writer<'_>) {
        match *self {
            DeviceMsg::Ack { cmd_id, value } => {
                w.u32(cmd_id);
                match value {
                    AckValue::None => w.u8(0),
                    AckValue::Value(v) => {
                        w.u8(1);
                        w.f64(v);
                    }
                    AckValue::Param(id, v) => {
                        w.u8(2);
                        w.u16(id.0);
                        w.f64(v);
                    }
                    AckValue::Hello(h) => {
                        w.u8(3);
                        w.u8(h.protocol_version);
                        w.u8(h.kind as u8);
                        w.u32(h.capabilities.0);
                        w.str(h.firmware.as_str());
                    }
                    AckValue::Params(list) => {
                        w.u8(4);
                        w.u8(list.len().min(255) as u8);
                        for (id, v) in list.iter().take(255) {
                            w.u16(id.0);
                            w.f64(v);
                        }
                    }
                    AckValue::Config { config_id, config } => {
                        w.u8(5);
                        w.u8(config_id);
                        write_config(w, &config);
                    }
                    AckValue::Shaping { axis, shaping } => {
                        w.u8(6);
                        w.u8(axis as u8);
                        shaping.write(w);
                    }
                    AckValue::Sos { axis, sos } => {
                        w.u8(7);
                        w.u8(axis as u8);
                        sos.write(w);
                    }
                }
            }
            DeviceMsg::Nack { cmd_id, nack } => {
                w.u32(cmd_id);
                w.u8(nack.code as u8);
                w.str(nack.reason.as_str());
            }
            DeviceMsg::Telemetry(t) => {
                w.u8(t.config_id);
                w.u32(t.time_us);
                w.u32(t.status.0);
                w.put(t.data);
            }
            DeviceMsg::Event(e) => match e {
                Event::SweepProgress {
                    axis,
                    index,
                    total,
                    frequency_hz,
                } => {
                    w.u8(1);
                    w.u8(axis as u8);
                    w.u16(index);
                    w.u16(total);
                    w.f32(frequency_hz);
                }
                Event::MultisineProgress {
                    axis,
                    period,
                    total,
                    transient,
                } => {
                    w.u8(6);
                    w.u8(axis as u8);
                    w.u16(period);
                    w.u16(total);
                    w.u16(transient);
                }
                Event::SweepDone { axis, completed } => {
                    w.u8(2);
                    w.u8(axis as u8);
                    w.u8(completed as u8);
                }
                Event::Watchdog { tripped } => {
                    w.u8(3);
                    w.u8(tripped as u8);
                }
                Event::EStop { engaged } => {
                    w.u8(4);
                    w.u8(engaged as u8);
                }
                Event::ChannelConfig { config_id, config } => {
                    w.u8(5);
                    w.u8(config_id);
                    write_config(w, &config);
                }
            },
        }
    }

    fn read(kind: u8, r: &mut Reader<'a>) -> Result<DeviceMsg<'a>, DecodeError> {
        Ok(match kind {
            kind::ACK => {
                let cmd_id = r.u32()?;
                let value = match r.u8()? {
                    0 => AckValue::None,
                    1 => AckValue::Value(r.f64()?),
                    2 => AckValue::Param(ParamId(r.u16()?), r.f64()?),
                    3 => {
                        let protocol_version = r.u8()?;
                        let kind = match r.u8()? {
                            0 => DeviceKind::Real,
                            1 => DeviceKind::Simulated,
                            _ => return Err(DecodeError::BadValue("device kind")),
                        };
                        let capabilities = Capabilities(r.u32()?);
                        let firmware = ShortStr::new(r.str()?);
                        AckValue::Hello(Hello {
                            protocol_version,
                            kind,
                            firmware,
                            capabilities,
                        })
                    }
                    4 => {
                        let n = r.u8()? as usize;
                        AckValue::Params(ParamList::Wire(r.take(n * 10)?))
                    }
                    5 => AckValue::Config {
                        config_id: r.u8()?,
                        config: read_config(r)?,
                    },
                    6 => AckValue::Shaping {
                        axis: read_axis(r)?,
                        shaping: WireShaping::read(r)?,
                    },
                    7 => AckValue::Sos {
                        axis: read_axis(r)?,
                        sos: WireSos::read(r)?,
                    },
                    _ => return Err(DecodeError::BadValue("ack value")),
                };
                DeviceMsg::Ack { cmd_id, value }
            }
            kind::NACK => {
                let cmd_id = r.u32()?;
                let code = NackCode::from_u8(r.u8()?);
                let reason = ShortStr::new(r.str()?);
                DeviceMsg::Nack {
                    cmd_id,
                    nack: Nack { code, reason },
                }
            }
            kind::TELEMETRY => DeviceMsg::Telemetry(TelemetryView {
                config_id: r.u8()?,
                time_us: r.u32()?,
                status: StatusFlags(r.u32()?),
                data: r.rest(),
            }),
            kind::EVENT => DeviceMsg::Event(match r.u8()? {
                1 => Event::SweepProgress {
                    axis: read_axis(r)?,
                    index: r.u16()?,
                    total: r.u16()?,
                    frequency_hz: r.f32()?,
                },
                2 => Event::SweepDone {
                    axis: read_axis(r)?,
                    completed: read_bool(r)?,
                },
                3 => Event::Watchdog {
                    tripped: read_bool(r)?,
                },
                4 => Event::EStop {
                    engaged: read_bool(r)?,
                },
                5 => Event::ChannelConfig {
                    config_id: r.u8()?,
                    config: read_config(r)?,
                },
                6 => Event::MultisineProgress {
                    axis: read_axis(r)?,
                    period: r.u16()?,
                    total: r.u16()?,
                    transient: r.u16()?,
                },
                _ => return Err(DecodeError::BadValue("event")),
            }),
            other => return Err(DecodeError::UnknownType(other)),
        })
    }
}

/// Encodes a command with its id into `out`; returns the wire length.
pub fn encode_command(
    enc: &mut Encoder,
    cmd_id: u32,
    cmd: &Command,
    out: &mut [u8; MAX_ENCODED],
) -> Result<usize, DecodeError> {
    enc.encode_with(cmd.kind(), out, |w| {
        w.u32(cmd_id);
        cmd.write(w);
    })
}

/// Parses a received frame as a command: (command id, command).
pub fn parse_command(frame: &Frame<'_>) -> Result<(u32, Command), DecodeError> {
    let mut r = Reader::new(frame.payload);
    let id = r.u32()?;
    let c = Command::read(frame.kind, &mut r)?;
    r.finish()?;
    Ok((id, c))
}

/// Encodes a device message into `out`; returns the wire length.
pub fn encode_device(
    enc: &mut Encoder,
    msg: &DeviceMsg<'_>,
    out: &mut [u8; MAX_ENCODED],
) -> Result<usize, DecodeError> {
    enc.encode_with(msg.kind(), out, |w| msg.write(w))
}

/// Parses a received frame as a device message (borrowing from the frame).
pub fn parse_device<'a>(frame: &Frame<'a>) -> Result<DeviceMsg<'a>, DecodeError> {
    let mut r = Reader::new(frame.payload);
    let m = DeviceMsg::read(frame.kind, &mut r)?;
    r.finish()?;
    Ok(m)
}
