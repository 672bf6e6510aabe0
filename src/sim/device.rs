//! The simulated servo unit behind the link: implements [`DeviceBackend`] for [`ServoUnit`],
//! so the device server speaks exactly the hardware's protocol for it (in-process or on a
//! pseudo-terminal) and only its hello says "simulated".
//!
//! Protocol parameters map onto the simulator's controller and loop settings; every change is
//! validated by the library (e.g. [`FopidParams::validate`]) and a refusal becomes a NACK with
//! the library's one-line reason, so nothing invalid reaches the simulated firmware.

// `Nack` is a 162-byte Copy value on purpose (refusing never allocates), as in the server.
#![allow(clippy::result_large_err)]

use std::collections::VecDeque;
use std::sync::Arc;

use crate::analysis::sweep::SweepPlan;
use crate::control::{AntiWindup, FopidParams};
use crate::link::controller::{realization_index, structure_index, with_wire_param};
use crate::link::frame::PROTOCOL_VERSION;
use crate::link::message::{
    Capabilities, Command, DeviceKind, Event, Generator as WireGenerator, Hello, Mode as WireMode,
    Nack, NackCode, ShortStr, StatusFlags, SweepLoop as WireSweepLoop,
};
use crate::link::params::{AxisParam, ParamId};
use crate::link::server::DeviceBackend;
use crate::link::signals::{AxisSignal, GlobalSignal, SignalId, SignalRef};
use crate::link::sos::{SosWhich, WireSections, WireSos};
use crate::plant::{Axis, BaseMotion, Sine};
use crate::sim::axis::{LoopSettings, Mode};
use crate::sim::generator::{Generator, SweepLoop};
use crate::sim::trajectory::LosTrajectory;
use crate::sim::unit::{ServoUnit, UnitConfig, UnitEvent};

/// The simulator as a link device.
#[derive(Debug)]
pub struct SimDevice {
    unit: ServoUnit,
    disturbances: [[Option<Sine>; 4]; 2],
    events: VecDeque<Event>,
    base_motion: BaseMotion,
}

fn mode_of(m: WireMode) -> Mode {
    match m {
        WireMode::Off => Mode::Off,
        WireMode::Torque => Mode::Torque,
        WireMode::Speed => Mode::Speed,
        WireMode::Position => Mode::Position,
        WireMode::Track => Mode::Track,
    }
}

fn refuse(code: NackCode, e: impl std::fmt::Display) -> Nack {
    Nack::new(code, &e.to_string())
}

const HZ: f64 = std::f64::consts::TAU;

/// The ORA band a simulated controller starts with (Hz).
const ORA_DEFAULT_HZ: (f64, f64) = (0.01, 500.0);

impl SimDevice {
    /// The default simulated gimbal (thesis models and simulation-optimal controllers).
    pub fn new(seed: u64) -> crate::error::Result<Self> {
        Self::with_config(UnitConfig::thesis_defaults(seed)?)
    }

    /// A simulated gimbal built from `config`.
    pub fn with_config(config: UnitConfig) -> crate::error::Result<Self> {
        let mut unit = ServoUnit::new(config)?;
        // The ORA band is a device parameter: give a controller without one the band its
        // parameters report (0.01–500 Hz, where ORA of order 5 stays within a dB of s^λ), so
        // an Oustaloup realization chosen later runs the band the host sees.
        for axis in Axis::ALL {
            let p = unit.axis(axis).controller().params().clone();
            if p.integral.band.is_none() {
                let band = Some((ORA_DEFAULT_HZ.0 * HZ, ORA_DEFAULT_HZ.1 * HZ));
                let mut q = p;
                q.integral.band = band;
                q.derivative.band = band;
                unit.set_controller(axis, q)?;
            }
        }
        Ok(Self {
            unit,
            disturbances: [[None; 4]; 2],
            events: VecDeque::with_capacity(64),
            base_motion: BaseMotion::table_7_6(),
        })
    }

    /// The simulated unit (for tests that look behind the protocol).
    pub fn unit(&self) -> &ServoUnit {
        &self.unit
    }

    fn set_controller_field(
        &mut self,
        axis: Axis,
        kind: AxisParam,
        value: f64,
    ) -> Result<f64, Nack> {
        let p = with_wire_param(self.unit.axis(axis).controller().params(), kind, value)?;
        self.unit
            .set_controller(axis, p)
            .map_err(|e| refuse(NackCode::OutOfRange, e))?;
        Ok(value)
    }

    fn set_loop_field(&mut self, axis: Axis, kind: AxisParam, value: f64) -> Result<f64, Nack> {
        let mut s: LoopSettings = self.unit.axis(axis).settings().clone();
        match kind {
            AxisParam::TorqueLimit => s.torque_limit = Some(value),
            AxisParam::SpeedLimit => s.speed_limit = Some(value),
            AxisParam::AccelLimit => s.accel_limit = Some(value),
            AxisParam::PositionKp => s.position_kp = value,
            AxisParam::PositionMin => s.position_min = value,
            AxisParam::PositionMax => s.position_max = value,
            AxisParam::SpeedFeedForward => s.feedforward_gain = value,
            _ => return Err(refuse(NackCode::UnknownParam, "not a loop parameter")),
        }
        let code = if matches!(kind, AxisParam::PositionMin | AxisParam::PositionMax) {
            NackCode::Conflict
        } else {
            NackCode::OutOfRange
        };
        self.unit
            .axis_mut(axis)
            .set_loop_settings(s)
            .map_err(|e| refuse(code, e))?;
        Ok(value)
    }

    fn apply_disturbances(&mut self, axis: Axis) -> Result<(), Nack> {
        let sines: Vec<Sine> = self.disturbances[axis as usize]
            .iter()
            .flatten()
            .copied()
            .collect();
        self.unit
            .set_torque_disturbance(axis, &sines)
            .map_err(|e| refuse(NackCode::OutOfRange, e))
    }
}

impl DeviceBackend for SimDevice {
    fn hello(&self) -> Hello {
        Hello {
            protocol_version: PROTOCOL_VERSION,
            kind: DeviceKind::Simulated,
            firmware: ShortStr::new(concat!("gimbal-bench sim ", env!("CARGO_PKG_VERSION"))),
            capabilities: Capabilities(
                Capabilities::SWEEP
                    | Capabilities::FRACTIONAL
                    | Capabilities::TRACKING
                    | Capabilities::DISTURBANCE
                    | Capabilities::BASE_MOTION
                    | Capabilities::LINK_FAULTS
                    | Capabilities::TRUE_SIGNALS
                    | Capabilities::MULTISINE
                    | Capabilities::SHAPING
                    | Capabilities::SOS,
            ),
        }
    }

    fn handle(&mut self, cmd: &Command) -> Result<Option<f64>, Nack> {
        match *cmd {
            Command::SetMode { axis, mode } => {
                let mode = mode_of(mode);
                if mode == Mode::Track
                    && self.unit.axis(Axis::Traverse).mode() != Mode::Track
                    && self.unit.axis(Axis::Elevation).mode() != Mode::Track
                {
                    // The simulated target: the shipped aircraft pass, acquired now.
                    let t = LosTrajectory::shipped().map_err(|e| refuse(NackCode::Internal, e))?;
                    self.unit.start_tracking(Arc::new(t));
                }
                let code = if self.unit.status().estop {
                    NackCode::NotAllowed
                } else {
                    NackCode::OutOfRange
                };
                self.unit
                    .set_mode(axis, mode)
                    .map_err(|e| refuse(code, e))?;
                Ok(None)
            }
            Command::SetDemand { axis, value } => {
                self.unit
                    .set_demand(axis, value)
                    .map_err(|e| refuse(NackCode::OutOfRange, e))?;
                Ok(Some(value))
            }
            Command::SetGenerator { axis, generator } => {
                let g = match generator {
                    WireGenerator::Off => None,
                    WireGenerator::Step { amplitude } => Some(Generator::Step { amplitude }),
                    WireGenerator::Ramp { slope, target } => Some(Generator::Ramp {
                        rate: slope,
                        limit: target.abs(),
                    }),
                    WireGenerator::Sine {
                        amplitude,
                        frequency_hz,
                    } => Some(Generator::Sine {
                        amplitude,
                        freq_hz: frequency_hz,
                    }),
                };
                if g.is_some() && self.unit.axis(axis).mode() == Mode::Off {
                    return Err(refuse(
                        NackCode::NotAllowed,
                        "the axis is off: choose torque, speed or position mode first",
                    ));
                }
                self.unit
                    .set_generator(axis, g)
                    .map_err(|e| refuse(NackCode::OutOfRange, e))?;
                Ok(None)
            }
            Command::StartSweep(s) => {
                let axis = s.axis;
                if self.unit.axis(axis).sweep_active() {
                    return Err(refuse(
                        NackCode::Busy,
                        "a sweep already runs on this axis: abort it first",
                    ));
                }
                // Checked before the settling cycles are derived from it (cycles − 1).
                if s.cycles == 0 {
                    return Err(refuse(
                        NackCode::OutOfRange,
                        "invalid cycles = 0: allowed a whole number ≥ 1",
                    ));
                }
                let plan = SweepPlan {
                    start_hz: s.start_hz,
                    end_hz: s.end_hz,
                    step_hz: s.step_hz,
                    cycles: s.cycles as u32,
                    amplitude: s.amplitude,
                    settle_cycles: (s.cycles as u32 / 5).min(s.cycles as u32 - 1),
                };
                let sweep_loop = match s.loop_kind {
                    WireSweepLoop::OpenTorque => SweepLoop::OpenTorque,
                    WireSweepLoop::ClosedSpeed => SweepLoop::ClosedSpeed,
                };
                let code = if self.unit.status().estop {
                    NackCode::NotAllowed
                } else {
                    NackCode::OutOfRange
                };
                let d = self
                    .unit
                    .start_sweep(axis, &plan, sweep_loop)
                    .map_err(|e| refuse(code, e))?;
                let total = plan
                    .frequencies()
                    .map(|f| f.len())
                    .unwrap_or(0)
                    .min(u16::MAX as usize) as u16;
                self.events.push_back(Event::SweepProgress {
                    axis: s.axis,
                    index: 0,
                    total,
                    frequency_hz: s.start_hz as f32,
                });
                Ok(Some(d))
            }
            Command::StartMultisine(s) => {
                let axis = s.axis;
                if self.unit.axis(axis).sweep_active() {
                    return Err(refuse(
                        NackCode::Busy,
                        "a sweep already runs on this axis: abort it first",
                    ));
                }
                let sweep_loop = match s.loop_kind {
                    WireSweepLoop::OpenTorque => SweepLoop::OpenTorque,
                    WireSweepLoop::ClosedSpeed => SweepLoop::ClosedSpeed,
                };
                let code = if self.unit.status().estop {
                    NackCode::NotAllowed
                } else {
                    NackCode::OutOfRange
                };
                let plan = s.plan();
                let d = self
                    .unit
                    .start_multisine(axis, &plan, sweep_loop)
                    .map_err(|e| refuse(code, e))?;
                self.events.push_back(Event::MultisineProgress {
                    axis,
                    period: 0,
                    total: s.periods.saturating_add(s.transient_periods),
                    transient: s.transient_periods,
                });
                Ok(Some(d))
            }
            Command::AbortSweep { axis } => {
                self.unit.abort_sweep(axis);
                Ok(None)
            }
            Command::EStop { engage } => {
                if engage {
                    self.unit.estop();
                } else {
                    self.unit.clear_estop();
                }
                self.events.push_back(Event::EStop { engaged: engage });
                Ok(None)
            }
            Command::Stabilization { on } => {
                self.unit.set_stabilization(on);
                Ok(None)
            }
            Command::SetDisturbance(d) => {
                let axis = d.axis;
                // Checked before it is kept: a refused sine must not stay in its slot (every
                // later SetDisturbance of the axis was refused for it).
                let mut slots = self.disturbances[axis as usize];
                let slot = slots.get_mut(d.slot as usize).ok_or_else(|| {
                    refuse(
                        NackCode::OutOfRange,
                        format!("invalid slot = {}: allowed 0..3", d.slot),
                    )
                })?;
                *slot = if d.amplitude_nm == 0.0 {
                    None
                } else {
                    let s = Sine {
                        freq_hz: d.frequency_hz,
                        amplitude: d.amplitude_nm,
                        phase_rad: d.phase_rad,
                    };
                    s.validate(&format!("slot {}", d.slot))
                        .map_err(|e| refuse(NackCode::OutOfRange, e))?;
                    Some(s)
                };
                let previous = std::mem::replace(&mut self.disturbances[axis as usize], slots);
                if let Err(n) = self.apply_disturbances(axis) {
                    self.disturbances[axis as usize] = previous;
                    return Err(n);
                }
                Ok(None)
            }
            Command::BaseMotion { on } => {
                let m = if on {
                    self.base_motion
                } else {
                    BaseMotion::still()
                };
                self.unit
                    .set_base_motion(&m)
                    .map_err(|e| refuse(NackCode::OutOfRange, e))?;
                Ok(None)
            }
            _ => Err(refuse(
                NackCode::Unsupported,
                "handled by the device server",
            )),
        }
    }

    fn get_param(&self, id: ParamId) -> Option<f64> {
        let axis = id.axis_of()?;
        let kind = AxisParam::from_id(id)?;
        let ax = self.unit.axis(axis);
        let p = ax.controller().params();
        let s = ax.settings();
        let m = &ax.plant().model().actuator;
        // A controller without a band of its own runs the realization's default band: report
        // that one (the simulator gives its controllers 0.01–500 Hz at the start).
        let (lo, hi) = p
            .integral
            .band
            .unwrap_or(crate::fractional::approx::DEFAULT_BAND);
        let band_hz = (lo / HZ, hi / HZ);
        Some(match kind {
            AxisParam::ControllerStructure => structure_index(p.structure),
            AxisParam::Kp => p.kp,
            AxisParam::Ki => p.ki,
            AxisParam::Kd => p.kd,
            AxisParam::Lambda => p.lambda,
            AxisParam::Mu => p.mu,
            AxisParam::Realization => realization_index(p.integral.method, p.integral.rule),
            AxisParam::ApproximationOrder => p.integral.order as f64,
            AxisParam::OraLowHz => band_hz.0,
            AxisParam::OraHighHz => band_hz.1,
            AxisParam::TorqueLimit => s.torque_limit.unwrap_or(m.torque_limit_nm),
            AxisParam::SpeedLimit => s.speed_limit.unwrap_or(m.speed_limit_rad_s),
            AxisParam::AccelLimit => s.accel_limit.unwrap_or(m.accel_limit_rad_s2),
            AxisParam::PositionKp => s.position_kp,
            AxisParam::PositionMin => s.position_min,
            AxisParam::PositionMax => s.position_max,
            AxisParam::AntiWindup => {
                if p.anti_windup == AntiWindup::None {
                    0.0
                } else {
                    1.0
                }
            }
            AxisParam::SpeedFeedForward => s.feedforward_gain,
            AxisParam::PositionFeedback => {
                if ax.stabilized() {
                    1.0
                } else {
                    0.0
                }
            }
        })
    }

    fn set_param(&mut self, id: ParamId, value: f64) -> Result<f64, Nack> {
        let axis = id
            .axis_of()
            .ok_or_else(|| refuse(NackCode::UnknownParam, format!("{id} has no axis")))?;
        let kind = AxisParam::from_id(id)
            .ok_or_else(|| refuse(NackCode::UnknownParam, format!("unknown parameter {id}")))?;
        match kind {
            AxisParam::TorqueLimit
            | AxisParam::SpeedLimit
            | AxisParam::AccelLimit
            | AxisParam::PositionKp
            | AxisParam::PositionMin
            | AxisParam::PositionMax
            | AxisParam::SpeedFeedForward => self.set_loop_field(axis, kind, value),
            AxisParam::PositionFeedback => {
                self.unit.axis_mut(axis).set_stabilized(value != 0.0);
                Ok(value)
            }
            _ => self.set_controller_field(axis, kind, value),
        }
    }

    fn tick(&mut self) {
        self.unit.tick();
        for e in self.unit.drain_events() {
            let ev = match e {
                UnitEvent::SweepProgress { axis, progress } => Event::SweepProgress {
                    axis,
                    index: progress.step_index.min(u16::MAX as usize) as u16,
                    total: progress.steps.min(u16::MAX as usize) as u16,
                    frequency_hz: progress.f_hz as f32,
                },
                UnitEvent::MultisineProgress { axis, progress } => Event::MultisineProgress {
                    axis,
                    period: progress.period.min(u16::MAX as u32) as u16,
                    total: (progress.transient_periods + progress.periods).min(u16::MAX as u32)
                        as u16,
                    transient: progress.transient_periods.min(u16::MAX as u32) as u16,
                },
                UnitEvent::SweepDone { axis } => Event::SweepDone {
                    axis,
                    completed: true,
                },
                UnitEvent::SweepAborted { axis } => Event::SweepDone {
                    axis,
                    completed: false,
                },
            };
            if self.events.len() >= 256 {
                self.events.pop_front();
            }
            self.events.push_back(ev);
        }
    }

    fn signal(&self, id: SignalId) -> f64 {
        let (axis, which) = match id.split() {
            Some(SignalRef::Axis(a, s)) => (a, s),
            Some(SignalRef::Global(GlobalSignal::SweepFrequency)) => {
                return Axis::ALL
                    .iter()
                    .map(|&a| self.unit.axis(a).signals().sweep_freq_hz)
                    .fold(0.0, f64::max);
            }
            Some(SignalRef::Global(GlobalSignal::GyroPeriod)) => {
                return self
                    .unit
                    .axis(Axis::Elevation)
                    .plant()
                    .model()
                    .gyro
                    .period_s;
            }
            None => return 0.0,
        };
        let ax = self.unit.axis(axis);
        let s = ax.signals();
        match which {
            AxisSignal::SpeedDemand => s.speed_demand,
            AxisSignal::GyroRate => s.gyro_rate,
            AxisSignal::SpeedError => s.speed_error,
            AxisSignal::TorqueCommand => s.torque_command,
            AxisSignal::TorqueFeedback => s.torque_feedback,
            AxisSignal::EncoderPosition => s.encoder_position,
            AxisSignal::PositionDemand => s.position_demand,
            AxisSignal::BoresightError => s.boresight_error,
            AxisSignal::PTerm => s.p_term,
            AxisSignal::ITerm => s.i_term,
            AxisSignal::DTerm => s.d_term,
            AxisSignal::Saturation => f64::from(u8::from(s.saturated)),
            AxisSignal::TrueRate => s.true_rate,
            AxisSignal::BaseRate => s.base_rate,
            AxisSignal::Mode => ax.mode() as u8 as f64,
            AxisSignal::DisturbanceEstimate => s.disturbance_estimate,
        }
    }

    fn status(&self) -> StatusFlags {
        let st = self.unit.status();
        let mut bits = 0;
        for a in Axis::ALL {
            let i = a as usize;
            if st.saturated[i] {
                bits |= StatusFlags::axis(a, StatusFlags::TORQUE_SATURATED);
            }
            if st.modes[i] != Mode::Off {
                bits |= StatusFlags::axis(a, StatusFlags::AXIS_ENABLED);
            }
            if st.sweep_active[i] {
                bits |= StatusFlags::axis(a, StatusFlags::SWEEP_ACTIVE);
            }
        }
        if st.estop {
            bits |= StatusFlags::ESTOP;
        }
        if st.stabilization {
            bits |= StatusFlags::STABILIZATION;
        }
        StatusFlags(bits)
    }

    fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    fn watchdog_tripped(&mut self) {
        self.unit.safe_stop();
    }

    fn set_shaping(
        &mut self,
        axis: Axis,
        shaping: &crate::shaping::Shaping,
    ) -> Result<crate::shaping::Shaping, Nack> {
        self.unit
            .set_shaping(axis, shaping)
            .map_err(|e| refuse(NackCode::OutOfRange, e))?;
        Ok(self.unit.axis(axis).shaping())
    }

    fn shaping(&self, axis: Axis) -> Result<crate::shaping::Shaping, Nack> {
        if self.unit.axis(axis).chain().uploaded() {
            return Err(refuse(
                NackCode::Conflict,
                "the filter chain runs uploaded sections: read them with GetSos",
            ));
        }
        Ok(self.unit.axis(axis).shaping())
    }

    fn set_controller_sos(
        &mut self,
        axis: Axis,
        integral: &WireSections,
        derivative: &WireSections,
    ) -> Result<WireSos, Nack> {
        let ts = crate::sim::axis::TS;
        let d = (!derivative.is_empty()).then(|| derivative.to_sos(ts));
        self.unit
            .axis_mut(axis)
            .set_controller_sections(integral.to_sos(ts), d)
            .map_err(|e| refuse(NackCode::OutOfRange, e))?;
        self.sos(axis, SosWhich::Controller)
    }

    fn set_chain_sos(&mut self, axis: Axis, sections: &WireSections) -> Result<WireSos, Nack> {
        let ts = crate::sim::axis::TS;
        self.unit
            .axis_mut(axis)
            .set_chain_sections(&sections.to_sos(ts).sections)
            .map_err(|e| refuse(NackCode::OutOfRange, e))?;
        self.sos(axis, SosWhich::Chain)
    }

    /// The simulator realizes s^λ itself: until sections are uploaded it answers its own
    /// realization of the parameters in force.
    fn sos(&self, axis: Axis, which: SosWhich) -> Result<WireSos, Nack> {
        let ax = self.unit.axis(axis);
        let wire = |s: Option<&crate::lti::Sos>, name: &str| match s {
            Some(s) => WireSections::from_sos(s, name).map_err(|e| refuse(NackCode::Internal, e)),
            None => Ok(WireSections::empty()),
        };
        Ok(match which {
            SosWhich::Controller => WireSos::Controller {
                integral: wire(ax.controller().integral_realization(), "integral")?,
                derivative: wire(ax.controller().derivative_realization(), "derivative")?,
            },
            SosWhich::Chain => WireSos::Chain(wire(ax.chain().sections(), "chain")?),
        })
    }
}

/// Convenience for unit-level tests and the CLI: the unit's parameters as FopidParams.
pub fn controller_of(device: &SimDevice, axis: Axis) -> FopidParams {
    device.unit.axis(axis).controller().params().clone()
}
