//! The signal catalogue: every quantity the 1 kHz test channel can carry, with its wire id,
//! name, SI unit, wire type and scale (the value of one least significant bit).
//!
//! Values cross the wire as scaled integers (or a raw `u8` for flags and enums) so that a
//! frame of 92 bytes carries as many signals as possible. Encoding rounds to the nearest LSB
//! and clamps to the type's range; a clamped value is the type's extreme, never a wrap-around.

use std::fmt;

pub use crate::axis::Axis;

/// How one signal sample is laid out on the wire (little-endian).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireType {
    /// Unsigned byte, scale 1 (flags, enums).
    U8,
    /// Signed 16-bit integer times the scale.
    I16,
    /// Unsigned 16-bit integer times the scale.
    U16,
    /// Signed 32-bit integer times the scale.
    I32,
    /// IEEE-754 single, scale 1.
    F32,
}

impl WireType {
    /// Bytes one sample occupies.
    pub const fn size(self) -> usize {
        match self {
            WireType::U8 => 1,
            WireType::I16 | WireType::U16 => 2,
            WireType::I32 | WireType::F32 => 4,
        }
    }

    /// Name used in the protocol document.
    pub const fn name(self) -> &'static str {
        match self {
            WireType::U8 => "u8",
            WireType::I16 => "i16",
            WireType::U16 => "u16",
            WireType::I32 => "i32",
            WireType::F32 => "f32",
        }
    }
}

/// A signal's wire id: traverse signals are 0..32, elevation 32..64, global 64 and up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct SignalId(pub u8);

/// Offset of the elevation block of axis signals.
pub const ELEVATION_SIGNAL_BASE: u8 = 32;
/// First id of the global (not per-axis) signals.
pub const GLOBAL_SIGNAL_BASE: u8 = 64;

/// The per-axis signals; `SignalId::axis(axis, kind)` gives the wire id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisSignal {
    SpeedDemand = 0,
    GyroRate = 1,
    SpeedError = 2,
    TorqueCommand = 3,
    TorqueFeedback = 4,
    EncoderPosition = 5,
    PositionDemand = 6,
    BoresightError = 7,
    PTerm = 8,
    ITerm = 9,
    DTerm = 10,
    Saturation = 11,
    TrueRate = 12,
    BaseRate = 13,
    Mode = 14,
    /// Protocol version 2.
    DisturbanceEstimate = 15,
}

/// A signal id resolved to what it measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalRef {
    Axis(Axis, AxisSignal),
    Global(GlobalSignal),
}

/// The global signals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlobalSignal {
    SweepFrequency = 0,
    GyroPeriod = 1,
}

impl SignalId {
    /// The id of a per-axis signal.
    pub const fn axis(axis: Axis, kind: AxisSignal) -> SignalId {
        let base = match axis {
            Axis::Traverse => 0,
            Axis::Elevation => ELEVATION_SIGNAL_BASE,
        };
        SignalId(base + kind as u8)
    }

    /// The id of a global signal.
    pub const fn global(kind: GlobalSignal) -> SignalId {
        SignalId(GLOBAL_SIGNAL_BASE + kind as u8)
    }

    /// The catalogue entry, or `None` for an id not in the catalogue.
    pub fn info(self) -> Option<&'static SignalInfo> {
        SIGNALS.iter().find(|s| s.id == self)
    }

    /// Which signal this is: a per-axis one, or a global one (`None` outside the catalogue).
    pub fn split(self) -> Option<SignalRef> {
        const AXIS_SIGNALS: [AxisSignal; 16] = [
            AxisSignal::SpeedDemand,
            AxisSignal::GyroRate,
            AxisSignal::SpeedError,
            AxisSignal::TorqueCommand,
            AxisSignal::TorqueFeedback,
            AxisSignal::EncoderPosition,
            AxisSignal::PositionDemand,
            AxisSignal::BoresightError,
            AxisSignal::PTerm,
            AxisSignal::ITerm,
            AxisSignal::DTerm,
            AxisSignal::Saturation,
            AxisSignal::TrueRate,
            AxisSignal::BaseRate,
            AxisSignal::Mode,
            AxisSignal::DisturbanceEstimate,
        ];
        let id = self.0;
        if id >= GLOBAL_SIGNAL_BASE {
            return match id - GLOBAL_SIGNAL_BASE {
                0 => Some(SignalRef::Global(GlobalSignal::SweepFrequency)),
                1 => Some(SignalRef::Global(GlobalSignal::GyroPeriod)),
                _ => None,
            };
        }
        let (axis, k) = if id >= ELEVATION_SIGNAL_BASE {
            (Axis::Elevation, id - ELEVATION_SIGNAL_BASE)
        } else {
            (Axis::Traverse, id)
        };
        AXIS_SIGNALS
            .get(k as usize)
            .map(|&s| SignalRef::Axis(axis, s))
    }

    /// Looks a signal up by its full name, e.g. `"traverse.gyro_rate"`.
    pub fn from_name(name: &str) -> Option<SignalId> {
        SIGNALS.iter().find(|s| s.name == name).map(|s| s.id)
    }
}

impl fmt::Display for SignalId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.info() {
            Some(i) => f.write_str(i.name),
            None => write!(f, "signal#{}", self.0),
        }
    }
}

/// One catalogue entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalInfo {
    /// Wire id.
    pub id: SignalId,
    /// Full name, `axis.quantity` or `quantity` for globals.
    pub name: &'static str,
    /// SI unit ("-" for flags and enums).
    pub unit: &'static str,
    /// Wire type of one sample.
    pub wire: WireType,
    /// Value of one LSB in `unit` (1 for `u8` and `f32`).
    pub scale: f64,
    /// True when only a simulated device can supply it (no sensor on the hardware).
    pub sim_only: bool,
    /// What it is.
    pub description: &'static str,
}

impl SignalInfo {
    /// Writes `value` (SI) into `out` (at least `wire.size()` bytes), rounded and clamped.
    /// A NaN is sent as zero.
    pub fn encode(&self, value: f64, out: &mut [u8]) {
        let v = if value.is_nan() { 0.0 } else { value };
        let q = (v / self.scale).round();
        match self.wire {
            WireType::U8 => out[0] = q.clamp(0.0, 255.0) as u8,
            WireType::I16 => {
                out[..2].copy_from_slice(&(q.clamp(-32768.0, 32767.0) as i16).to_le_bytes())
            }
            WireType::U16 => {
                out[..2].copy_from_slice(&(q.clamp(0.0, 65535.0) as u16).to_le_bytes())
            }
            WireType::I32 => out[..4]
                .copy_from_slice(&(q.clamp(i32::MIN as f64, i32::MAX as f64) as i32).to_le_bytes()),
            WireType::F32 => out[..4].copy_from_slice(&(v as f32).to_le_bytes()),
        }
    }

    /// Reads one sample from `bytes` (at least `wire.size()` long) and returns it in SI units.
    pub fn decode(&self, bytes: &[u8]) -> f64 {
        match self.wire {
            WireType::U8 => bytes[0] as f64 * self.scale,
            WireType::I16 => i16::from_le_bytes([bytes[0], bytes[1]]) as f64 * self.scale,
            WireType::U16 => u16::from_le_bytes([bytes[0], bytes[1]]) as f64 * self.scale,
            WireType::I32 => {
                i32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64 * self.scale
            }
            WireType::F32 => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
        }
    }

    /// The largest magnitude the wire type can carry, in SI units.
    pub fn range(&self) -> (f64, f64) {
        match self.wire {
            WireType::U8 => (0.0, 255.0 * self.scale),
            WireType::I16 => (-32768.0 * self.scale, 32767.0 * self.scale),
            WireType::U16 => (0.0, 65535.0 * self.scale),
            WireType::I32 => (i32::MIN as f64 * self.scale, i32::MAX as f64 * self.scale),
            WireType::F32 => (f32::MIN as f64, f32::MAX as f64),
        }
    }
}

macro_rules! catalogue {
    (
        axis { $( $k:ident $name:literal $unit:literal $wire:ident $scale:literal $sim:literal $desc:literal; )* }
        global { $( $g:ident $gname:literal $gunit:literal $gwire:ident $gscale:literal $gsim:literal $gdesc:literal; )* }
    ) => {
        /// The whole catalogue, ordered by id (traverse, elevation, global).
        pub const SIGNALS: &[SignalInfo] = &[
            $( SignalInfo { id: SignalId::axis(Axis::Traverse, AxisSignal::$k), name: concat!("traverse.", $name),
                unit: $unit, wire: WireType::$wire, scale: $scale, sim_only: $sim, description: $desc }, )*
            $( SignalInfo { id: SignalId::axis(Axis::Elevation, AxisSignal::$k), name: concat!("elevation.", $name),
                unit: $unit, wire: WireType::$wire, scale: $scale, sim_only: $sim, description: $desc }, )*
            $( SignalInfo { id: SignalId::global(GlobalSignal::$g), name: $gname,
                unit: $gunit, wire: WireType::$gwire, scale: $gscale, sim_only: $gsim, description: $gdesc }, )*
        ];
    };
}

catalogue! {
    axis {
        SpeedDemand "speed_demand" "rad/s" I32 1e-6 false "speed-loop reference after the limiters";
        GyroRate "gyro_rate" "rad/s" I32 1e-6 false "inertial rate measured by the gyroscope (speed-loop feedback)";
        SpeedError "speed_error" "rad/s" I32 1e-6 false "speed demand minus gyro rate";
        TorqueCommand "torque_command" "Nm" I16 1e-3 false "speed-controller output after saturation";
        TorqueFeedback "torque_feedback" "Nm" I16 1e-3 false "torque from the measured motor current, i*Kt/sqrt(2)";
        EncoderPosition "encoder_position" "rad" I32 1e-7 false "encoder angle wrapped to [-pi, pi]";
        PositionDemand "position_demand" "rad" I32 1e-7 false "position-loop reference";
        BoresightError "boresight_error" "rad" I32 1e-7 false "tracker bore-sight error (track mode input)";
        PTerm "p_term" "Nm" I16 1e-3 false "proportional term of the speed controller";
        ITerm "i_term" "Nm" I16 1e-3 false "integral (s^lambda) term of the speed controller";
        DTerm "d_term" "Nm" I16 1e-3 false "derivative (s^mu) term of the speed controller";
        Saturation "saturation" "-" U8 1.0 false "1 while the torque command saturates (anti-windup active)";
        TrueRate "true_rate" "rad/s" I32 1e-6 true "true inertial rate, without gyro noise or delay";
        BaseRate "base_rate" "rad/s" I32 1e-6 true "base (vehicle) angular rate about this axis";
        Mode "mode" "-" U8 1.0 false "axis mode: 0 off, 1 torque, 2 speed, 3 position, 4 track";
        DisturbanceEstimate "disturbance_estimate" "Nm" I16 1e-3 false "disturbance observer's torque estimate (0 with the observer off)";
    }
    global {
        SweepFrequency "sweep_frequency" "Hz" U16 0.01 false "frequency of the running sweep, 0 when idle";
        GyroPeriod "gyro_period" "s" U16 1e-7 false "measured period of the last gyroscope sample";
    }
}

/// The catalogue as the Markdown table of `docs/protocol.md` (a test keeps the two equal).
pub fn catalogue_markdown() -> String {
    let mut s = String::from(
        "| id | name | unit | type | scale (LSB) | sim only | description |\n|---|---|---|---|---|---|---|\n",
    );
    for i in SIGNALS {
        s.push_str(&format!(
            "| {} | `{}` | {} | {} | {:e} | {} | {} |\n",
            i.id.0,
            i.name,
            i.unit,
            i.wire.name(),
            i.scale,
            if i.sim_only { "yes" } else { "no" },
            i.description
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_unique_and_sorted() {
        for w in SIGNALS.windows(2) {
            assert!(w[0].id < w[1].id, "{} before {}", w[0].name, w[1].name);
        }
        assert_eq!(SIGNALS.len(), 2 * 16 + 2);
    }

    #[test]
    fn encode_rounds_and_clamps() {
        let g = SignalId::axis(Axis::Elevation, AxisSignal::GyroRate)
            .info()
            .unwrap();
        let mut b = [0u8; 4];
        g.encode(0.123_456_7, &mut b);
        assert!((g.decode(&b) - 0.123_457).abs() < 1e-12);
        let t = SignalId::axis(Axis::Traverse, AxisSignal::TorqueCommand)
            .info()
            .unwrap();
        t.encode(1e9, &mut b);
        assert!((t.decode(&b) - 32.767).abs() < 1e-12);
        t.encode(-1e9, &mut b);
        assert!((t.decode(&b) + 32.768).abs() < 1e-12);
        assert_eq!(SignalId::from_name("elevation.mode"), Some(SignalId(46)));
    }
}
