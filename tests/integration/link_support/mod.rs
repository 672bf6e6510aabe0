//! A small, honest test device for the link tests: per axis a rigid body J·dω/dt = τ driven by
//! a PI speed controller `Kp [1 + Ki/s]` with torque saturation and anti-windup, integrated at
//! 1 kHz; a stepped-sine sweep that emits progress and completion events; the parameter table
//! held in memory. Not the simulator (that is `src/sim/`), just enough to exercise the link.

#![allow(dead_code)]

use gimbal_bench::link::*;
use std::collections::HashMap;

const DT: f64 = 1e-3;

#[derive(Default, Clone, Copy)]
struct AxisState {
    mode: u8,
    demand: f64,
    omega: f64,
    angle: f64,
    integral: f64,
    torque: f64,
    p_term: f64,
    i_term: f64,
    saturated: bool,
}

struct Sweep {
    axis: Axis,
    freqs: Vec<f64>,
    index: usize,
    t_in_step: f64,
    cycles: u16,
    amplitude: f64,
}

/// The test backend.
pub struct TestDevice {
    kind: DeviceKind,
    inertia: [f64; 2],
    axes: [AxisState; 2],
    params: HashMap<ParamId, f64>,
    sweep: Option<Sweep>,
    events: Vec<Event>,
    estop: bool,
    pub ticks: u64,
    /// Number of times each kind of command was applied (to check de-duplication).
    pub applied: HashMap<&'static str, u32>,
    pub watchdog_calls: u32,
}

impl TestDevice {
    pub fn new(kind: DeviceKind) -> Self {
        let mut params = HashMap::new();
        for p in PARAMS {
            params.insert(p.id, p.min.max(0.0).min(p.max));
        }
        for (axis, kp, ki) in [
            (Axis::Traverse, 0.6395, 19.6296),
            (Axis::Elevation, 0.4141, 14.5674),
        ] {
            params.insert(ParamId::axis(axis, AxisParam::Kp), kp);
            params.insert(ParamId::axis(axis, AxisParam::Ki), ki);
            params.insert(ParamId::axis(axis, AxisParam::TorqueLimit), 10.0);
            params.insert(ParamId::axis(axis, AxisParam::ApproximationOrder), 5.0);
            params.insert(ParamId::axis(axis, AxisParam::OraLowHz), 0.01);
            params.insert(ParamId::axis(axis, AxisParam::OraHighHz), 500.0);
            params.insert(ParamId::axis(axis, AxisParam::Lambda), -1.0);
        }
        TestDevice {
            kind,
            inertia: [0.0567, 0.0098],
            axes: [AxisState::default(); 2],
            params,
            sweep: None,
            events: Vec::new(),
            estop: false,
            ticks: 0,
            applied: HashMap::new(),
            watchdog_calls: 0,
        }
    }

    fn p(&self, axis: Axis, k: AxisParam) -> f64 {
        self.params[&ParamId::axis(axis, k)]
    }

    pub fn mode(&self, axis: Axis) -> u8 {
        self.axes[axis as usize].mode
    }

    fn count(&mut self, what: &'static str) {
        *self.applied.entry(what).or_default() += 1;
    }
}

impl DeviceBackend for TestDevice {
    fn hello(&self) -> Hello {
        let caps = Capabilities::SWEEP
            | if self.kind == DeviceKind::Simulated {
                Capabilities::LINK_FAULTS
            } else {
                0
            };
        Hello {
            protocol_version: PROTOCOL_VERSION,
            kind: self.kind,
            firmware: ShortStr::new("link-test-device 1"),
            capabilities: Capabilities(caps),
        }
    }

    fn handle(&mut self, cmd: &Command) -> Result<Option<f64>, Nack> {
        match *cmd {
            Command::SetMode { axis, mode } => {
                if self.estop && mode != Mode::Off {
                    return Err(Nack::new(NackCode::NotAllowed, "e-stop engaged"));
                }
                self.count("SetMode");
                let a = &mut self.axes[axis as usize];
                a.mode = mode as u8;
                a.integral = 0.0;
                Ok(None)
            }
            Command::SetDemand { axis, value } => {
                self.count("SetDemand");
                let limit = self.p(axis, AxisParam::SpeedLimit);
                let applied = if self.axes[axis as usize].mode == Mode::Speed as u8 && limit > 0.0 {
                    value.clamp(-limit, limit)
                } else {
                    value
                };
                self.axes[axis as usize].demand = applied;
                Ok(Some(applied))
            }
            Command::StartSweep(s) => {
                if s.step_hz <= 0.0 || s.end_hz < s.start_hz || s.cycles == 0 {
                    return Err(Nack::new(
                        NackCode::OutOfRange,
                        "sweep needs step > 0, end >= start, cycles >= 1",
                    ));
                }
                let n = ((s.end_hz - s.start_hz) / s.step_hz).floor() as usize + 1;
                let freqs = (0..n).map(|i| s.start_hz + i as f64 * s.step_hz).collect();
                self.axes[s.axis as usize].mode = Mode::Torque as u8;
                self.sweep = Some(Sweep {
                    axis: s.axis,
                    freqs,
                    index: 0,
                    t_in_step: 0.0,
                    cycles: s.cycles,
                    amplitude: s.amplitude,
                });
                self.events.push(Event::SweepProgress {
                    axis: s.axis,
                    index: 0,
                    total: n as u16,
                    frequency_hz: s.start_hz as f32,
                });
                Ok(None)
            }
            Command::AbortSweep { axis } => {
                if self.sweep.as_ref().is_some_and(|s| s.axis == axis) {
                    self.sweep = None;
                    self.events.push(Event::SweepDone {
                        axis,
                        completed: false,
                    });
                }
                Ok(None)
            }
            Command::EStop { engage } => {
                self.estop = engage;
                if engage {
                    self.axes.iter_mut().for_each(|a| {
                        a.mode = 0;
                        a.torque = 0.0;
                    });
                }
                self.events.push(Event::EStop { engaged: engage });
                Ok(None)
            }
            _ => Err(Nack::new(
                NackCode::Unsupported,
                "not implemented by the test device",
            )),
        }
    }

    fn get_param(&self, id: ParamId) -> Option<f64> {
        self.params.get(&id).copied()
    }

    fn set_param(&mut self, id: ParamId, value: f64) -> Result<f64, Nack> {
        let axis = id
            .axis_of()
            .ok_or_else(|| Nack::new(NackCode::UnknownParam, "no axis"))?;
        let lo = ParamId::axis(axis, AxisParam::OraLowHz);
        let hi = ParamId::axis(axis, AxisParam::OraHighHz);
        let (l, h) = if id == lo {
            (value, self.params[&hi])
        } else if id == hi {
            (self.params[&lo], value)
        } else {
            (0.0, 1.0)
        };
        if l >= h {
            return Err(Nack::new(
                NackCode::Conflict,
                &format!("ORA band low {l} Hz must be below high {h} Hz"),
            ));
        }
        self.count("SetParam");
        self.params.insert(id, value);
        Ok(value)
    }

    fn tick(&mut self) {
        self.ticks += 1;
        let mut sweep_torque = None;
        if let Some(s) = &mut self.sweep {
            let f = s.freqs[s.index];
            sweep_torque = Some((
                s.axis,
                s.amplitude * (2.0 * std::f64::consts::PI * f * s.t_in_step).sin(),
            ));
            s.t_in_step += DT;
            if s.t_in_step >= s.cycles as f64 / f {
                s.index += 1;
                s.t_in_step = 0.0;
                if s.index == s.freqs.len() {
                    self.events.push(Event::SweepDone {
                        axis: s.axis,
                        completed: true,
                    });
                    self.sweep = None;
                } else {
                    let (index, total) = (s.index as u16, s.freqs.len() as u16);
                    self.events.push(Event::SweepProgress {
                        axis: s.axis,
                        index,
                        total,
                        frequency_hz: s.freqs[s.index] as f32,
                    });
                }
            }
        }
        for axis in Axis::ALL {
            let (kp, ki, lim) = (
                self.p(axis, AxisParam::Kp),
                self.p(axis, AxisParam::Ki),
                self.p(axis, AxisParam::TorqueLimit),
            );
            let j = self.inertia[axis as usize];
            let a = &mut self.axes[axis as usize];
            let raw = match a.mode {
                1 => sweep_torque
                    .filter(|(ax, _)| *ax == axis)
                    .map_or(a.demand, |(_, t)| t),
                2 => {
                    let e = a.demand - a.omega;
                    a.p_term = kp * e;
                    a.i_term = kp * ki * a.integral;
                    let u = a.p_term + a.i_term;
                    // Anti-windup: integrate only while not saturated.
                    if u.abs() < lim {
                        a.integral += e * DT;
                    }
                    u
                }
                _ => 0.0,
            };
            a.saturated = raw.abs() > lim;
            a.torque = raw.clamp(-lim, lim);
            a.omega += a.torque / j * DT;
            a.angle += a.omega * DT;
        }
    }

    fn signal(&self, id: SignalId) -> f64 {
        let axis = if id.0 < 32 {
            Axis::Traverse
        } else if id.0 < 64 {
            Axis::Elevation
        } else {
            return match self.sweep.as_ref() {
                Some(s) if id == SignalId::global(GlobalSignal::SweepFrequency) => s.freqs[s.index],
                _ if id == SignalId::global(GlobalSignal::GyroPeriod) => 1e-3,
                _ => 0.0,
            };
        };
        let a = &self.axes[axis as usize];
        match id.0 % 32 {
            k if k == AxisSignal::SpeedDemand as u8 => a.demand,
            k if k == AxisSignal::GyroRate as u8 => a.omega,
            k if k == AxisSignal::SpeedError as u8 => a.demand - a.omega,
            k if k == AxisSignal::TorqueCommand as u8 || k == AxisSignal::TorqueFeedback as u8 => {
                a.torque
            }
            k if k == AxisSignal::EncoderPosition as u8 => {
                (a.angle + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                    - std::f64::consts::PI
            }
            k if k == AxisSignal::PTerm as u8 => a.p_term,
            k if k == AxisSignal::ITerm as u8 => a.i_term,
            k if k == AxisSignal::Saturation as u8 => a.saturated as u8 as f64,
            k if k == AxisSignal::TrueRate as u8 => a.omega,
            k if k == AxisSignal::Mode as u8 => a.mode as f64,
            _ => 0.0,
        }
    }

    fn status(&self) -> StatusFlags {
        let mut s = 0;
        for axis in Axis::ALL {
            let a = &self.axes[axis as usize];
            if a.saturated {
                s |= StatusFlags::axis(axis, StatusFlags::TORQUE_SATURATED);
            }
            if a.mode != 0 {
                s |= StatusFlags::axis(axis, StatusFlags::AXIS_ENABLED);
            }
        }
        if let Some(sw) = &self.sweep {
            s |= StatusFlags::axis(sw.axis, StatusFlags::SWEEP_ACTIVE);
        }
        if self.estop {
            s |= StatusFlags::ESTOP;
        }
        StatusFlags(s)
    }

    fn poll_event(&mut self) -> Option<Event> {
        if self.events.is_empty() {
            None
        } else {
            Some(self.events.remove(0))
        }
    }

    fn watchdog_tripped(&mut self) {
        self.watchdog_calls += 1;
        for a in &mut self.axes {
            a.mode = 0;
            a.torque = 0.0;
            a.demand = 0.0;
        }
    }
}
