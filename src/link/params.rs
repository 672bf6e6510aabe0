//! The parameter table: every tunable quantity of the servo unit that the host can get or set
//! by id, with its type, unit and allowed range.
//!
//! The device server checks every `SetParam` against this table before the backend sees it,
//! and answers an out-of-range value with a NACK naming the parameter, the value and the
//! allowed range. Values travel as `f64`; enums and booleans are integral values.

use super::signals::Axis;
use crate::error::ParamError;
use std::fmt;

/// A parameter's wire id: `0x0100 + k` for traverse, `0x0200 + k` for elevation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ParamId(pub u16);

/// The per-axis parameters; `ParamId::axis(axis, kind)` gives the wire id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisParam {
    ControllerStructure = 0,
    Kp = 1,
    Ki = 2,
    Kd = 3,
    Lambda = 4,
    Mu = 5,
    Realization = 6,
    ApproximationOrder = 7,
    OraLowHz = 8,
    OraHighHz = 9,
    TorqueLimit = 10,
    SpeedLimit = 11,
    AccelLimit = 12,
    PositionKp = 13,
    PositionMin = 14,
    PositionMax = 15,
    AntiWindup = 16,
    SpeedFeedForward = 17,
    PositionFeedback = 18,
}

impl AxisParam {
    /// Every per-axis parameter, in id order.
    pub const ALL: [AxisParam; 19] = [
        AxisParam::ControllerStructure,
        AxisParam::Kp,
        AxisParam::Ki,
        AxisParam::Kd,
        AxisParam::Lambda,
        AxisParam::Mu,
        AxisParam::Realization,
        AxisParam::ApproximationOrder,
        AxisParam::OraLowHz,
        AxisParam::OraHighHz,
        AxisParam::TorqueLimit,
        AxisParam::SpeedLimit,
        AxisParam::AccelLimit,
        AxisParam::PositionKp,
        AxisParam::PositionMin,
        AxisParam::PositionMax,
        AxisParam::AntiWindup,
        AxisParam::SpeedFeedForward,
        AxisParam::PositionFeedback,
    ];

    /// The speed controller's parameters (structure, gains, orders, realization and its band):
    /// the first ten of `ALL`, in id order.
    pub const CONTROLLER: [AxisParam; 10] = {
        let mut c = [AxisParam::ControllerStructure; 10];
        let mut i = 0;
        while i < c.len() {
            c[i] = AxisParam::ALL[i];
            i += 1;
        }
        c
    };

    /// The per-axis parameter an id names (`None` for an id outside the table).
    pub fn from_id(id: ParamId) -> Option<AxisParam> {
        id.axis_of()?;
        AxisParam::ALL.get((id.0 & 0xff) as usize).copied()
    }
}

impl ParamId {
    /// The id of a per-axis parameter.
    pub const fn axis(axis: Axis, kind: AxisParam) -> ParamId {
        let base = match axis {
            Axis::Traverse => 0x0100,
            Axis::Elevation => 0x0200,
        };
        ParamId(base + kind as u16)
    }

    /// The table entry, or `None` for an unknown id.
    pub fn info(self) -> Option<&'static ParamInfo> {
        PARAMS.iter().find(|p| p.id == self)
    }

    /// Looks a parameter up by its full name, e.g. `"traverse.kp"`.
    pub fn from_name(name: &str) -> Option<ParamId> {
        PARAMS.iter().find(|p| p.name == name).map(|p| p.id)
    }

    /// The axis the parameter belongs to.
    pub fn axis_of(self) -> Option<Axis> {
        match self.0 >> 8 {
            1 => Some(Axis::Traverse),
            2 => Some(Axis::Elevation),
            _ => None,
        }
    }
}

impl fmt::Display for ParamId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.info() {
            Some(i) => f.write_str(i.name),
            None => write!(f, "param#0x{:04x}", self.0),
        }
    }
}

/// What kind of value a parameter holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    /// Any finite real in the range.
    Real,
    /// An integer in the range.
    Integer,
    /// One of the named values 0, 1, …, `names.len() - 1`.
    Enum(&'static [&'static str]),
    /// 0 (off) or 1 (on).
    Bool,
}

/// Controller structures (`controller_structure` values).
pub const CONTROLLER_STRUCTURES: &[&str] = &["PI", "PI^lambda", "PID", "PI^lambda D^mu"];
/// Realizations of s^α (`realization` values).
pub const REALIZATIONS: &[&str] = &[
    "muir_tustin",
    "oustaloup",
    "cfe_tustin",
    "cfe_al_alaoui",
    "pse_grunwald",
    "refined_oustaloup",
    "carlson",
    "matsuda",
];
/// Position-loop feedback sources (`position_feedback` values).
pub const POSITION_FEEDBACKS: &[&str] = &["encoder", "gyro_integral"];

/// One table entry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamInfo {
    pub id: ParamId,
    /// Full name, `axis.parameter`.
    pub name: &'static str,
    /// SI unit ("-" for dimensionless, enums and booleans).
    pub unit: &'static str,
    pub kind: ParamKind,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    pub description: &'static str,
}

impl ParamInfo {
    /// Checks a value against the table: finite, within `[min, max]`, integral for integer,
    /// enum and boolean parameters. The error names the parameter, the value and what is allowed.
    pub fn check(&self, value: f64) -> Result<f64, ParamError> {
        let allowed = match self.kind {
            ParamKind::Real => format!(
                "a finite number in [{}, {}] {}",
                self.min, self.max, self.unit
            ),
            ParamKind::Integer => format!("an integer in [{}, {}]", self.min, self.max),
            ParamKind::Bool => "0 (off) or 1 (on)".to_string(),
            ParamKind::Enum(names) => {
                let list: Vec<String> = names
                    .iter()
                    .enumerate()
                    .map(|(i, n)| format!("{i} {n}"))
                    .collect();
                format!("one of {}", list.join(", "))
            }
        };
        let integral = !matches!(self.kind, ParamKind::Real);
        let ok = value.is_finite()
            && value >= self.min
            && value <= self.max
            && (!integral || value.fract() == 0.0);
        if ok {
            Ok(value)
        } else {
            Err(ParamError::new(self.name, value, allowed))
        }
    }
}

macro_rules! param_table {
    ( $( $k:ident $name:literal $unit:literal $kind:expr, $min:expr, $max:expr, $desc:literal; )* ) => {
        /// The whole table, traverse block then elevation block.
        pub const PARAMS: &[ParamInfo] = &[
            $( ParamInfo { id: ParamId::axis(Axis::Traverse, AxisParam::$k), name: concat!("traverse.", $name),
                unit: $unit, kind: $kind, min: $min, max: $max, description: $desc }, )*
            $( ParamInfo { id: ParamId::axis(Axis::Elevation, AxisParam::$k), name: concat!("elevation.", $name),
                unit: $unit, kind: $kind, min: $min, max: $max, description: $desc }, )*
        ];
    };
}

param_table! {
    ControllerStructure "controller_structure" "-" ParamKind::Enum(CONTROLLER_STRUCTURES), 0.0, 3.0,
        "speed-controller structure";
    Kp "kp" "Nm/(rad/s)" ParamKind::Real, 0.0, 10.0, "proportional gain of Kp [1 + Ki s^lambda] + Kd s^mu";
    Ki "ki" "s^lambda" ParamKind::Real, 0.0, 1000.0, "integral gain (tuning form, multiplies Kp)";
    Kd "kd" "Nm s^(1+mu)/rad" ParamKind::Real, 0.0, 10.0, "derivative gain";
    Lambda "lambda" "-" ParamKind::Real, -1.0, 0.0, "exponent of s of the integral term (-1: integer integral)";
    Mu "mu" "-" ParamKind::Real, 0.0, 1.0, "exponent of s of the derivative term (1: integer derivative)";
    Realization "realization" "-" ParamKind::Enum(REALIZATIONS), 0.0, 7.0, "discrete realization of s^lambda and s^mu";
    ApproximationOrder "approximation_order" "-" ParamKind::Integer, 1.0, 20.0,
        "order of the realization (Muir n, ORA N, CFE/PSE terms)";
    OraLowHz "ora_low_hz" "Hz" ParamKind::Real, 1e-4, 100.0, "lower edge of the Oustaloup band";
    OraHighHz "ora_high_hz" "Hz" ParamKind::Real, 1.0, 500.0, "upper edge of the Oustaloup band (<= Nyquist)";
    TorqueLimit "torque_limit" "Nm" ParamKind::Real, 0.0, 30.0, "torque saturation (anti-windup acts beyond it)";
    SpeedLimit "speed_limit" "rad/s" ParamKind::Real, 0.0, 10.0, "speed-demand limiter";
    AccelLimit "accel_limit" "rad/s^2" ParamKind::Real, 0.0, 1000.0, "acceleration limiter of the speed demand";
    PositionKp "position_kp" "1/s" ParamKind::Real, 0.0, 100.0, "gain of the proportional position loop";
    PositionMin "position_min" "rad" ParamKind::Real, -std::f64::consts::PI, std::f64::consts::PI,
        "lower travel limit";
    PositionMax "position_max" "rad" ParamKind::Real, -std::f64::consts::PI, std::f64::consts::PI,
        "upper travel limit";
    AntiWindup "anti_windup" "-" ParamKind::Bool, 0.0, 1.0, "freeze the integrator input while the torque saturates";
    SpeedFeedForward "speed_feedforward" "-" ParamKind::Real, 0.0, 2.0, "target-velocity feed-forward gain in track mode";
    PositionFeedback "position_feedback" "-" ParamKind::Enum(POSITION_FEEDBACKS), 0.0, 1.0,
        "position-loop feedback source";
}

/// The table as the Markdown of `docs/protocol.md` (a test keeps the two equal).
pub fn params_markdown() -> String {
    let mut s = String::from(
        "| id | name | unit | kind | min | max | description |\n|---|---|---|---|---|---|---|\n",
    );
    for p in PARAMS {
        let kind = match p.kind {
            ParamKind::Real => "real".to_string(),
            ParamKind::Integer => "integer".to_string(),
            ParamKind::Bool => "bool".to_string(),
            ParamKind::Enum(n) => format!("enum ({})", n.join(", ")),
        };
        s.push_str(&format!(
            "| 0x{:04x} | `{}` | {} | {} | {} | {} | {} |\n",
            p.id.0, p.name, p.unit, kind, p.min, p.max, p.description
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_names_parameter_value_and_range() {
        let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp).info().unwrap();
        assert_eq!(kp.check(0.6395).unwrap(), 0.6395);
        let e = kp.check(12.0).unwrap_err().to_string();
        assert_eq!(
            e,
            "invalid traverse.kp = 12: allowed a finite number in [0, 10] Nm/(rad/s)"
        );
        assert!(kp.check(f64::NAN).is_err());
        let order = ParamId::axis(Axis::Elevation, AxisParam::ApproximationOrder)
            .info()
            .unwrap();
        assert!(order.check(5.0).is_ok());
        assert!(order.check(5.5).is_err());
        assert!(order.check(0.0).is_err());
        let s = ParamId::from_name("elevation.realization")
            .unwrap()
            .info()
            .unwrap();
        assert!(s.check(7.0).is_ok() && s.check(8.0).is_err());
    }

    #[test]
    fn ids_unique() {
        for (i, a) in PARAMS.iter().enumerate() {
            for b in &PARAMS[i + 1..] {
                assert_ne!(a.id, b.id);
            }
        }
        assert_eq!(ParamId(0x0201).axis_of(), Some(Axis::Elevation));
    }
}
