//! Disturbances: base motion of the Stewart platform (roll / pitch / yaw rate sines, table 7.6
//! as a preset) projected on an axis, and torque disturbances as sums of sines (tables 6.3/6.4).
//!
//! Kinematics (small angles): the traverse axis is the base's vertical, so it sees the base yaw
//! rate; the elevation axis lies in the traverse frame, rotated by the traverse angle ψ about
//! the vertical, so it sees `pitch·cos ψ + roll·sin ψ` (ψ fixed per run, 0 by default: pure
//! pitch, roll neglected). Tilting of the yaw axis by the elevation angle and the cross terms of
//! finite angles are neglected.

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::Axis;
use crate::error::{Result, check_range};

/// One sine `amplitude · sin(2π f t + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sine {
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// Amplitude, in the unit of the signal (rad/s or Nm).
    pub amplitude: f64,
    /// Phase at t = 0, rad.
    #[serde(default)]
    pub phase_rad: f64,
}

impl Sine {
    /// A sine of zero phase.
    pub fn new(freq_hz: f64, amplitude: f64) -> Self {
        Self {
            freq_hz,
            amplitude,
            phase_rad: 0.0,
        }
    }

    /// Value at time `t_s`.
    pub fn value(&self, t_s: f64) -> f64 {
        self.amplitude * (2.0 * PI * self.freq_hz * t_s + self.phase_rad).sin()
    }

    /// Checks the fields; `name` prefixes the field names in the error.
    pub fn validate(&self, name: &str) -> Result<()> {
        check_range(&format!("{name}.freq_hz"), self.freq_hz, 0.0, 1e4)?;
        check_range(&format!("{name}.amplitude"), self.amplitude, -1e6, 1e6)?;
        check_range(&format!("{name}.phase_rad"), self.phase_rad, -1e3, 1e3)?;
        Ok(())
    }
}

/// Base (Stewart platform) angular rates about the base's roll, pitch and yaw axes, rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseMotion {
    /// Roll rate.
    pub roll: Sine,
    /// Pitch rate.
    pub pitch: Sine,
    /// Yaw rate.
    pub yaw: Sine,
    /// Fixed traverse angle ψ used to project roll and pitch on the elevation axis, rad.
    #[serde(default)]
    pub traverse_angle_rad: f64,
}

impl BaseMotion {
    /// No base motion.
    pub fn still() -> Self {
        let z = Sine::new(0.0, 0.0);
        Self {
            roll: z,
            pitch: z,
            yaw: z,
            traverse_angle_rad: 0.0,
        }
    }

    /// A named preset: `all` (or `table-7.6`) is table 7.6, `yaw`, `pitch` or `roll` its one
    /// component alone; `None` for any other name.
    pub fn preset(name: &str) -> Option<Self> {
        let all = Self::table_7_6();
        let still = Self::still();
        Some(match name {
            "all" | "table-7.6" => all,
            "yaw" => Self {
                yaw: all.yaw,
                ..still
            },
            "pitch" => Self {
                pitch: all.pitch,
                ..still
            },
            "roll" => Self {
                roll: all.roll,
                ..still
            },
            _ => return None,
        })
    }

    /// Thesis table 7.6: roll 0.3 Hz 0.2°/s, yaw 0.4 Hz 9°/s, pitch 0.3 Hz 4°/s (phases 0).
    pub fn table_7_6() -> Self {
        let d = PI / 180.0;
        Self {
            roll: Sine::new(0.3, 0.2 * d),
            pitch: Sine::new(0.3, 4.0 * d),
            yaw: Sine::new(0.4, 9.0 * d),
            traverse_angle_rad: 0.0,
        }
    }

    /// The base rate about `axis` as a sum of sines (see the module doc for the kinematics).
    pub fn projected(&self, axis: Axis) -> Vec<Sine> {
        match axis {
            Axis::Traverse => vec![self.yaw],
            Axis::Elevation => {
                let (s, c) = self.traverse_angle_rad.sin_cos();
                let mut p = self.pitch;
                p.amplitude *= c;
                let mut r = self.roll;
                r.amplitude *= s;
                vec![p, r]
            }
        }
    }

    /// Checks the fields.
    pub fn validate(&self) -> Result<()> {
        self.roll.validate("base_motion.roll")?;
        self.pitch.validate("base_motion.pitch")?;
        self.yaw.validate("base_motion.yaw")?;
        check_range(
            "base_motion.traverse_angle_rad",
            self.traverse_angle_rad,
            -2.0 * PI,
            2.0 * PI,
        )?;
        Ok(())
    }
}

/// Evaluates a sum of sines at the midpoints of equal substeps without calling `sin` on every
/// substep: each component is a phasor rotated by `e^{jωh}` per substep and re-synchronized
/// exactly every [`SineBank::RESYNC`] substeps so rounding cannot accumulate.
#[derive(Debug, Clone)]
pub struct SineBank {
    sines: Vec<Sine>,
    rot: Vec<Complex64>,
    phasor: Vec<Complex64>,
    h: f64,
    n: u64,
}

impl SineBank {
    /// Substeps between exact re-synchronizations.
    pub const RESYNC: u64 = 1024;

    /// A bank for `sines` evaluated at substep midpoints `(n + ½) h`, starting at n = 0.
    pub fn new(sines: &[Sine], h: f64) -> Self {
        let rot = sines
            .iter()
            .map(|s| Complex64::from_polar(1.0, 2.0 * PI * s.freq_hz * h))
            .collect();
        let mut bank = Self {
            sines: sines.to_vec(),
            rot,
            phasor: vec![Complex64::new(0.0, 0.0); sines.len()],
            h,
            n: 0,
        };
        bank.resync();
        bank
    }

    fn resync(&mut self) {
        let t = (self.n as f64 + 0.5) * self.h;
        for (p, s) in self.phasor.iter_mut().zip(&self.sines) {
            *p = Complex64::from_polar(s.amplitude, 2.0 * PI * s.freq_hz * t + s.phase_rad);
        }
    }

    /// True when the bank has no components (its value is always 0).
    pub fn is_empty(&self) -> bool {
        self.sines.is_empty()
    }

    /// Value at the midpoint of the current substep.
    #[inline]
    pub fn value(&self) -> f64 {
        self.phasor.iter().map(|p| p.im).sum()
    }

    /// Moves to the next substep.
    #[inline]
    pub fn advance(&mut self) {
        if self.sines.is_empty() {
            return;
        }
        self.n += 1;
        if self.n.is_multiple_of(Self::RESYNC) {
            self.resync();
        } else {
            for (p, r) in self.phasor.iter_mut().zip(&self.rot) {
                *p *= r;
            }
        }
    }

    /// Goes back to substep 0.
    pub fn restart(&mut self) {
        self.n = 0;
        self.resync();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bank_matches_direct_evaluation() {
        let sines = [
            Sine::new(5.0, 1.0),
            Sine {
                freq_hz: 37.0,
                amplitude: 0.3,
                phase_rad: 1.1,
            },
        ];
        let h = 1.25e-4;
        let mut bank = SineBank::new(&sines, h);
        let mut worst: f64 = 0.0;
        for n in 0..5000u64 {
            let t = (n as f64 + 0.5) * h;
            let direct: f64 = sines.iter().map(|s| s.value(t)).sum();
            worst = worst.max((bank.value() - direct).abs());
            bank.advance();
        }
        assert!(worst < 1e-12, "{worst}");
    }

    #[test]
    fn projection_follows_the_traverse_angle() {
        let mut b = BaseMotion::table_7_6();
        let d = PI / 180.0;
        assert_eq!(b.projected(Axis::Traverse)[0].amplitude, 9.0 * d);
        let e = b.projected(Axis::Elevation);
        assert_eq!((e[0].amplitude, e[1].amplitude), (4.0 * d, 0.0));
        b.traverse_angle_rad = PI / 2.0;
        let e = b.projected(Axis::Elevation);
        assert!(e[0].amplitude.abs() < 1e-15 && (e[1].amplitude - 0.2 * d).abs() < 1e-15);
    }
}
