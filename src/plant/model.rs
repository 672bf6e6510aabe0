//! The model file of one axis: its parameters as a serde structure, the JSON loader, the
//! built-in defaults and the validation that names the offending field.
//!
//! The schema is documented in `docs/model-schema.md`; the defaults are
//! `assets/models/{traverse,elevation}.json`, embedded at compile time.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::Axis;
use crate::error::{Error, Result, check_positive, check_range};

const TRAVERSE_JSON: &str = include_str!("../../assets/models/traverse.json");
const ELEVATION_JSON: &str = include_str!("../../assets/models/elevation.json");

/// Highest bi-quad frequency a model file may hold, Hz (well above the 200 Hz sweep limit of
/// the thesis, well below the plant sub-rate).
pub const MAX_BIQUAD_FREQ_HZ: f64 = 1000.0;
/// Largest number of bi-quad sections a model may have (the thesis uses four; the plant state
/// is sized for four).
pub const MAX_BIQUADS: usize = 4;

/// All parameters of one gimbal axis. SI units unless the field name says otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisModel {
    /// Which axis this is.
    pub axis: Axis,
    /// Rigid-body inertia J about the axis, kg·m² (thesis 4.3, read from the 1/(Js) asymptote).
    pub inertia_kg_m2: f64,
    /// The thesis's fitted transport delay T_d of G_plant, s. The delay the plant applies is
    /// [`AxisModel::transport_delay_s`] (this minus the torque loop's equivalent delay when
    /// `torque_loop.subtract_equivalent_delay`).
    pub delay_s: f64,
    /// Structural resonance/anti-resonance pairs, eq 4.3, in series.
    pub biquads: Vec<Biquad>,
    /// Closed current (torque) loop of the drive.
    pub torque_loop: TorqueLoop,
    /// Motor and drive limits.
    pub actuator: Actuator,
    /// Rate gyroscope on the elevation body.
    pub gyro: Gyro,
    /// Position encoder (relative angle to the base).
    pub encoder: Encoder,
    /// Bearing friction relative to the base.
    pub friction: Friction,
    /// Play between the motor and the payload (encoder and gyro side).
    pub backlash: Backlash,
    /// Mechanical end-stops (elevation).
    pub end_stops: EndStops,
    /// Cable spring-damper between base and axis.
    pub base_coupling: BaseCoupling,
    /// Where each number comes from: field path → source or "assumed: why".
    #[serde(default)]
    pub sources: BTreeMap<String, String>,
}

/// One bi-quad of eq 4.3, unit DC gain:
/// `ω_D² (s² + 2ζ_N ω_N s + ω_N²) / (ω_N² (s² + 2ζ_D ω_D s + ω_D²))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Biquad {
    /// Zero (anti-resonance) natural frequency f_N, Hz.
    pub zero_freq_hz: f64,
    /// Zero damping ζ_N, in [0, 1].
    pub zero_damping: f64,
    /// Pole (resonance) natural frequency f_D, Hz.
    pub pole_freq_hz: f64,
    /// Pole damping ζ_D, in (0, 1] (a zero-damped pole would be marginally stable).
    pub pole_damping: f64,
}

/// The closed current loop seen from the torque command: `ω_t² / (s² + 2ζ ω_t s + ω_t²)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueLoop {
    /// When false the applied torque equals the (delayed, saturated) command.
    pub enabled: bool,
    /// Natural frequency, Hz (about the loop bandwidth).
    pub natural_freq_hz: f64,
    /// Damping ratio, in (0, 2].
    pub damping: f64,
    /// Subtract the loop's low-frequency equivalent delay `2ζ/ω_t` from `delay_s`, because the
    /// thesis's fitted delay already contains the lag of the real torque loop.
    pub subtract_equivalent_delay: bool,
}

/// Motor and drive limits. Only the torque limit is enforced by the plant; the speed and
/// acceleration limits are the firmware's limiter settings, carried here with the axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// Saturation of the torque command, Nm (symmetric).
    pub torque_limit_nm: f64,
    /// Torque constant in τ = i·Kt/√2 (eq 4.1), Nm/A.
    pub kt_nm_per_a: f64,
    /// Speed limiter of the firmware, rad/s.
    pub speed_limit_rad_s: f64,
    /// Acceleration limiter of the firmware, rad/s².
    pub accel_limit_rad_s2: f64,
}

/// Rate gyroscope: its own sampling clock and its error sources.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gyro {
    /// Sampling period of the gyro's own clock, s (nominal 1 ms; real units 0.99…1.01 ms).
    pub period_s: f64,
    /// Time of the gyro's first sample after t = 0, s, in [0, period_s).
    pub phase_s: f64,
    /// Time from a sample instant until the servo unit can read it (serial frame), s, in
    /// [0, period_s).
    pub latency_s: f64,
    /// White rate noise.
    pub noise: GyroNoise,
    /// Bias with random-walk drift.
    pub bias: GyroBias,
    /// Output quantization.
    pub quantization: Quantization,
}

/// White rate noise of the gyro.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroNoise {
    /// Switch.
    pub enabled: bool,
    /// Rate noise density, rad/s/√Hz; per-sample σ = density / √period.
    pub density_rad_s_per_sqrt_hz: f64,
}

/// Gyro bias: a constant plus a random walk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroBias {
    /// Switch (off: zero bias).
    pub enabled: bool,
    /// Bias at t = 0, rad/s.
    pub initial_rad_s: f64,
    /// Random-walk coefficient, rad/s/√s; per-sample step σ = coefficient·√period.
    pub random_walk_rad_s_per_sqrt_s: f64,
}

/// Rounding of a sensor output to a multiple of `step`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quantization {
    /// Switch.
    pub enabled: bool,
    /// Least significant bit, in the unit of the output (rad/s for the gyro).
    pub step: f64,
}

/// Absolute encoder on the axis (angle of the payload relative to the base).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Encoder {
    /// Switch for the quantization (off: the encoder reads the exact angle).
    pub quantization_enabled: bool,
    /// Resolution, degrees (thesis: 0.000171°).
    pub resolution_deg: f64,
}

/// Bearing friction on the relative rate ω_rel = ω_axis − ω_base: stick below the breakaway
/// torque, else Coulomb + Stribeck + viscous (see docs/model-schema.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// Switch.
    pub enabled: bool,
    /// Sliding (Coulomb) friction torque, Nm.
    pub coulomb_nm: f64,
    /// Static (breakaway) friction torque, Nm, ≥ coulomb_nm.
    pub breakaway_nm: f64,
    /// Stribeck velocity, rad/s: the excess static friction decays as exp(−(v/v_s)²).
    pub stribeck_velocity_rad_s: f64,
    /// Viscous friction, Nm·s/rad.
    pub viscous_nm_s_per_rad: f64,
}

/// Play between motor and payload (Simulink "Backlash" block on the relative angle).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Backlash {
    /// Switch.
    pub enabled: bool,
    /// Total width of the dead band, degrees.
    pub width_deg: f64,
}

/// Mechanical end-stops: a stiff spring-damper beyond the limits of the relative angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EndStops {
    /// Switch.
    pub enabled: bool,
    /// Lower limit, degrees.
    pub lower_deg: f64,
    /// Upper limit, degrees.
    pub upper_deg: f64,
    /// Stop stiffness, Nm/rad.
    pub stiffness_nm_per_rad: f64,
    /// End damping while in contact, Nm·s/rad (the stop pushes, never pulls).
    pub damping_nm_s_per_rad: f64,
}

/// Cables between base and axis: a linear spring-damper on the relative angle and rate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseCoupling {
    /// Switch.
    pub enabled: bool,
    /// Cable stiffness, Nm/rad.
    pub cable_stiffness_nm_per_rad: f64,
    /// Cable damping, Nm·s/rad.
    pub cable_damping_nm_s_per_rad: f64,
}

impl AxisModel {
    /// Parses and validates a model from JSON text.
    pub fn from_json_str(text: &str) -> Result<Self> {
        Self::parse(text, "model file")
    }

    /// Parses and validates; a type error names the field's path (`biquads[2].pole_damping`).
    fn parse(text: &str, origin: &str) -> Result<Self> {
        let mut de = serde_json::Deserializer::from_str(text);
        let model: AxisModel = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            // JSON has no NaN or infinity: serializers write them as null, people as NaN.
            let hint = if inner.to_string().contains("null")
                || crate::input::non_json_number_at(text, &inner).is_some()
            {
                " (JSON has no NaN or infinity; a number is required)"
            } else {
                ""
            };
            if path == "." {
                Error::Other(format!("{origin}: {inner}{hint}"))
            } else {
                Error::Other(format!("{origin}: {path}: {inner}{hint}"))
            }
        })?;
        model.validate()?;
        Ok(model)
    }

    /// Reads, parses and validates a model file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = crate::input::read_text_capped(path, &crate::input::MODEL_FILE)
            .map_err(|e| Error::Other(format!("model file {}: {e}", path.display())))?;
        Self::parse(&text, &format!("model file {}", path.display()))
    }

    /// The built-in default model of an axis (the thesis's numbers; see `sources`).
    pub fn default_for(axis: Axis) -> Self {
        let text = match axis {
            Axis::Traverse => TRAVERSE_JSON,
            Axis::Elevation => ELEVATION_JSON,
        };
        // The embedded assets are checked by this module's tests, so this cannot fail at run
        // time for a released build.
        Self::from_json_str(text)
            .unwrap_or_else(|e| panic!("built-in {axis} model is invalid: {e}"))
    }

    /// Pretty JSON text of the model (loadable by [`AxisModel::from_json_str`]).
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The thesis's linear model: friction, backlash and end-stops switched off (sensors and
    /// base coupling unchanged).
    pub fn linear(&self) -> Self {
        let mut m = self.clone();
        m.friction.enabled = false;
        m.backlash.enabled = false;
        m.end_stops.enabled = false;
        m
    }

    /// The same model with every sensor error switched off (gyro noise, bias, quantization;
    /// encoder quantization).
    pub fn without_sensor_errors(&self) -> Self {
        let mut m = self.clone();
        m.gyro.noise.enabled = false;
        m.gyro.bias.enabled = false;
        m.gyro.quantization.enabled = false;
        m.encoder.quantization_enabled = false;
        m
    }

    /// Low-frequency equivalent delay of the torque loop, `2ζ/ω_t` s (0 when disabled).
    pub fn torque_loop_equivalent_delay_s(&self) -> f64 {
        if self.torque_loop.enabled {
            2.0 * self.torque_loop.damping
                / (2.0 * std::f64::consts::PI * self.torque_loop.natural_freq_hz)
        } else {
            0.0
        }
    }

    /// The pure transport delay the plant applies to the torque command, s.
    pub fn transport_delay_s(&self) -> f64 {
        if self.torque_loop.subtract_equivalent_delay {
            (self.delay_s - self.torque_loop_equivalent_delay_s()).max(0.0)
        } else {
            self.delay_s
        }
    }

    /// Viscous torque per relative rate from the enabled linear elements (friction's viscous
    /// part and the cable damping), Nm·s/rad.
    pub fn linear_damping_nm_s_per_rad(&self) -> f64 {
        let mut c = 0.0;
        if self.friction.enabled {
            c += self.friction.viscous_nm_s_per_rad;
        }
        if self.base_coupling.enabled {
            c += self.base_coupling.cable_damping_nm_s_per_rad;
        }
        c
    }

    /// Spring torque per relative angle from the enabled cable coupling, Nm/rad.
    pub fn linear_stiffness_nm_per_rad(&self) -> f64 {
        if self.base_coupling.enabled {
            self.base_coupling.cable_stiffness_nm_per_rad
        } else {
            0.0
        }
    }

    /// Checks every field; the error names the first offending field, its value and the range.
    pub fn validate(&self) -> Result<()> {
        check_range("inertia_kg_m2", self.inertia_kg_m2, 1e-6, 1e3)?;
        check_range("delay_s", self.delay_s, 0.0, 0.1)?;
        if self.biquads.len() > MAX_BIQUADS {
            return Err(Error::param(
                "biquads",
                format!("{} sections", self.biquads.len()),
                format!("at most {MAX_BIQUADS} sections"),
            ));
        }
        for (i, b) in self.biquads.iter().enumerate() {
            let f = |name: &str| format!("biquads[{i}].{name}");
            check_range(&f("zero_freq_hz"), b.zero_freq_hz, 1e-3, MAX_BIQUAD_FREQ_HZ)?;
            check_range(&f("zero_damping"), b.zero_damping, 0.0, 1.0)?;
            check_range(&f("pole_freq_hz"), b.pole_freq_hz, 1e-3, MAX_BIQUAD_FREQ_HZ)?;
            check_range(&f("pole_damping"), b.pole_damping, 1e-4, 1.0)?;
        }
        let t = &self.torque_loop;
        check_range(
            "torque_loop.natural_freq_hz",
            t.natural_freq_hz,
            1.0,
            2000.0,
        )?;
        check_range("torque_loop.damping", t.damping, 0.05, 2.0)?;
        if t.subtract_equivalent_delay && self.torque_loop_equivalent_delay_s() > self.delay_s {
            return Err(Error::param(
                "delay_s",
                self.delay_s,
                format!(
                    "at least the torque loop's equivalent delay {:.6} s when torque_loop.subtract_equivalent_delay is true",
                    self.torque_loop_equivalent_delay_s()
                ),
            ));
        }
        let a = &self.actuator;
        check_positive("actuator.torque_limit_nm", a.torque_limit_nm)?;
        check_positive("actuator.kt_nm_per_a", a.kt_nm_per_a)?;
        check_positive("actuator.speed_limit_rad_s", a.speed_limit_rad_s)?;
        check_positive("actuator.accel_limit_rad_s2", a.accel_limit_rad_s2)?;
        let g = &self.gyro;
        check_range("gyro.period_s", g.period_s, 1e-5, 0.1)?;
        if !(g.phase_s.is_finite() && g.phase_s >= 0.0 && g.phase_s < g.period_s) {
            return Err(Error::param(
                "gyro.phase_s",
                g.phase_s,
                format!("in [0, gyro.period_s = {})", g.period_s),
            ));
        }
        if !(g.latency_s.is_finite() && g.latency_s >= 0.0 && g.latency_s < g.period_s) {
            return Err(Error::param(
                "gyro.latency_s",
                g.latency_s,
                format!("in [0, gyro.period_s = {})", g.period_s),
            ));
        }
        check_range(
            "gyro.noise.density_rad_s_per_sqrt_hz",
            g.noise.density_rad_s_per_sqrt_hz,
            0.0,
            1.0,
        )?;
        check_range("gyro.bias.initial_rad_s", g.bias.initial_rad_s, -1.0, 1.0)?;
        check_range(
            "gyro.bias.random_walk_rad_s_per_sqrt_s",
            g.bias.random_walk_rad_s_per_sqrt_s,
            0.0,
            1.0,
        )?;
        check_range("gyro.quantization.step", g.quantization.step, 1e-12, 1.0)?;
        check_range(
            "encoder.resolution_deg",
            self.encoder.resolution_deg,
            1e-9,
            1.0,
        )?;
        let fr = &self.friction;
        check_range("friction.coulomb_nm", fr.coulomb_nm, 0.0, 1e3)?;
        check_range("friction.breakaway_nm", fr.breakaway_nm, fr.coulomb_nm, 1e3).map_err(
            |_| {
                Error::param(
                    "friction.breakaway_nm",
                    fr.breakaway_nm,
                    format!("a finite number ≥ friction.coulomb_nm = {}", fr.coulomb_nm),
                )
            },
        )?;
        check_positive(
            "friction.stribeck_velocity_rad_s",
            fr.stribeck_velocity_rad_s,
        )?;
        check_range(
            "friction.viscous_nm_s_per_rad",
            fr.viscous_nm_s_per_rad,
            0.0,
            1e3,
        )?;
        check_range("backlash.width_deg", self.backlash.width_deg, 0.0, 10.0)?;
        let es = &self.end_stops;
        check_range("end_stops.lower_deg", es.lower_deg, -360.0, 360.0)?;
        check_range("end_stops.upper_deg", es.upper_deg, -360.0, 360.0)?;
        if es.upper_deg <= es.lower_deg {
            return Err(Error::param(
                "end_stops.upper_deg",
                es.upper_deg,
                format!("greater than end_stops.lower_deg = {}", es.lower_deg),
            ));
        }
        check_positive("end_stops.stiffness_nm_per_rad", es.stiffness_nm_per_rad)?;
        check_range(
            "end_stops.damping_nm_s_per_rad",
            es.damping_nm_s_per_rad,
            0.0,
            1e6,
        )?;
        let bc = &self.base_coupling;
        check_range(
            "base_coupling.cable_stiffness_nm_per_rad",
            bc.cable_stiffness_nm_per_rad,
            0.0,
            1e4,
        )?;
        check_range(
            "base_coupling.cable_damping_nm_s_per_rad",
            bc.cable_damping_nm_s_per_rad,
            0.0,
            1e3,
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_load_and_carry_thesis_numbers() {
        let t = AxisModel::default_for(Axis::Traverse);
        assert_eq!(t.axis, Axis::Traverse);
        assert_eq!(t.inertia_kg_m2, 0.0567);
        // The thesis's T_d less the hold's half sample (docs/identification.md, The delay).
        assert!((t.delay_s - (0.006402 - 0.0005)).abs() < 1e-15);
        let f: Vec<(f64, f64)> = t
            .biquads
            .iter()
            .map(|b| (b.zero_freq_hz, b.pole_freq_hz))
            .collect();
        assert_eq!(
            f,
            vec![(26.0, 32.0), (112.0, 115.0), (122.0, 125.0), (160.0, 195.0)]
        );
        let e = AxisModel::default_for(Axis::Elevation);
        assert_eq!(e.axis, Axis::Elevation);
        assert_eq!(e.inertia_kg_m2, 0.0098);
        assert!((e.delay_s - (0.0044986 - 0.0005)).abs() < 1e-15);
        let f: Vec<(f64, f64)> = e
            .biquads
            .iter()
            .map(|b| (b.zero_freq_hz, b.pole_freq_hz))
            .collect();
        assert_eq!(
            f,
            vec![(22.0, 24.0), (34.0, 36.0), (112.0, 116.0), (190.0, 196.0)]
        );
        // Every default has its provenance recorded.
        for m in [&t, &e] {
            for key in [
                "inertia_kg_m2",
                "delay_s",
                "biquads",
                "torque_loop",
                "actuator.torque_limit_nm",
                "gyro",
                "friction",
            ] {
                assert!(
                    m.sources.keys().any(|k| k.starts_with(key)),
                    "{} lacks sources.{key}",
                    m.axis
                );
            }
        }
    }

    #[test]
    fn round_trips_through_json() {
        let t = AxisModel::default_for(Axis::Traverse);
        assert_eq!(AxisModel::from_json_str(&t.to_json_string()).unwrap(), t);
    }

    #[test]
    fn equivalent_delay_of_the_torque_loop() {
        let t = AxisModel::default_for(Axis::Traverse);
        let expect = 2.0 * t.torque_loop.damping
            / (2.0 * std::f64::consts::PI * t.torque_loop.natural_freq_hz);
        assert!((t.transport_delay_s() - (0.005902 - expect)).abs() < 1e-15);
    }
}
