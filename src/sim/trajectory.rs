//! Line-of-sight (LOS) trajectories of a target as seen from the gimbal: the synthetic
//! maneuvering aircraft shipped in `assets/trajectories/aircraft.csv`, its generator, and a
//! loader for recorded trajectories.
//!
//! The generator flies a point target in a local level frame centred on the gimbal (x north,
//! y east, z up): a straight inbound pass at constant speed and altitude with a lateral weave
//! (jinking), then a constant-rate level turn, then straight again. Azimuth (traverse) is
//! `atan2(y, x)` unwrapped, elevation is `atan2(z, √(x²+y²))`; rates are central differences
//! of the 1 kHz-integrated path. The file is regenerated and compared by a test, so the asset
//! always equals the generator's output for [`AircraftParams::default`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Parameters of the synthetic aircraft pass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AircraftParams {
    /// Duration (s).
    pub duration_s: f64,
    /// Output sample rate (Hz).
    pub rate_hz: f64,
    /// Ground speed (m/s).
    pub speed: f64,
    /// Start position north of the gimbal (m, negative: approaching from the south).
    pub start_north: f64,
    /// Crossing offset east of the gimbal (m).
    pub offset_east: f64,
    /// Altitude above the gimbal (m).
    pub altitude: f64,
    /// Lateral weave amplitude (m) and frequency (Hz) during the straight pass.
    pub weave_amplitude: f64,
    pub weave_hz: f64,
    /// Start and duration of the level turn (s) and its turn rate (deg/s, positive to the right).
    pub turn_start_s: f64,
    pub turn_duration_s: f64,
    pub turn_rate_deg_s: f64,
}

impl Default for AircraftParams {
    fn default() -> Self {
        // A 200 m/s pass 1.5 km abeam at 600 m, weaving ±40 m at 0.25 Hz, then a 12°/s
        // (≈ 4.3 g at 200 m/s) level turn of 10 s: azimuth rates up to ≈ 8°/s and a visible
        // acceleration at the turn entry, like the thesis's recorded trajectory (6.3).
        Self {
            duration_s: 40.0,
            rate_hz: 100.0,
            speed: 200.0,
            start_north: -2500.0,
            offset_east: 1500.0,
            altitude: 600.0,
            weave_amplitude: 40.0,
            weave_hz: 0.25,
            turn_start_s: 18.0,
            turn_duration_s: 10.0,
            turn_rate_deg_s: 12.0,
        }
    }
}

/// A LOS trajectory sampled uniformly.
#[derive(Debug, Clone, PartialEq)]
pub struct LosTrajectory {
    pub dt: f64,
    /// Azimuth and elevation (rad) and their rates (rad/s), one entry per sample.
    pub azimuth: Vec<f64>,
    pub elevation: Vec<f64>,
    pub azimuth_rate: Vec<f64>,
    pub elevation_rate: Vec<f64>,
}

/// A LOS sample interpolated at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LosSample {
    pub azimuth: f64,
    pub elevation: f64,
    pub azimuth_rate: f64,
    pub elevation_rate: f64,
}

impl LosTrajectory {
    /// Generates the synthetic aircraft pass.
    pub fn aircraft(p: &AircraftParams) -> Result<Self> {
        crate::error::check_positive("duration_s", p.duration_s)?;
        crate::error::check_range("rate_hz", p.rate_hz, 1.0, 1000.0)?;
        crate::error::check_positive("speed", p.speed)?;
        crate::error::check_positive("altitude", p.altitude)?;
        let h = 1e-3;
        let n = (p.duration_s / h).round() as usize;
        let (mut x, mut y) = (p.start_north, p.offset_east);
        let mut heading = 0.0f64; // rad, 0 = north
        let turn_rate = p.turn_rate_deg_s.to_radians();
        let mut az = Vec::with_capacity(n + 1);
        let mut el = Vec::with_capacity(n + 1);
        let mut prev_az: Option<f64> = None;
        for k in 0..=n {
            let t = k as f64 * h;
            let weave = if t < p.turn_start_s {
                p.weave_amplitude * (2.0 * std::f64::consts::PI * p.weave_hz * t).sin()
            } else {
                0.0
            };
            let (xe, ye) = (x, y + weave);
            let mut a = ye.atan2(xe);
            if let Some(pa) = prev_az {
                // Unwrap: keep azimuth continuous through ±π.
                while a - pa > std::f64::consts::PI {
                    a -= 2.0 * std::f64::consts::PI;
                }
                while a - pa < -std::f64::consts::PI {
                    a += 2.0 * std::f64::consts::PI;
                }
            }
            prev_az = Some(a);
            az.push(a);
            el.push(p.altitude.atan2((xe * xe + ye * ye).sqrt()));
            let turning = t >= p.turn_start_s && t < p.turn_start_s + p.turn_duration_s;
            if turning {
                heading += turn_rate * h;
            }
            x += p.speed * heading.cos() * h;
            y += p.speed * heading.sin() * h;
        }
        let rate = |v: &[f64], i: usize| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(v.len() - 1));
            (v[b] - v[a]) / ((b - a) as f64 * h)
        };
        let step = (1.0 / (p.rate_hz * h)).round().max(1.0) as usize;
        let idx: Vec<usize> = (0..=n).step_by(step).collect();
        Ok(Self {
            dt: step as f64 * h,
            azimuth: idx.iter().map(|&i| az[i]).collect(),
            elevation: idx.iter().map(|&i| el[i]).collect(),
            azimuth_rate: idx.iter().map(|&i| rate(&az, i)).collect(),
            elevation_rate: idx.iter().map(|&i| rate(&el, i)).collect(),
        })
    }

    /// Duration covered (s).
    pub fn duration_s(&self) -> f64 {
        self.azimuth.len().saturating_sub(1) as f64 * self.dt
    }

    /// Linear interpolation at time `t` (clamped to the ends).
    pub fn sample(&self, t: f64) -> LosSample {
        let n = self.azimuth.len();
        if n == 0 {
            return LosSample {
                azimuth: 0.0,
                elevation: 0.0,
                azimuth_rate: 0.0,
                elevation_rate: 0.0,
            };
        }
        let x = (t / self.dt).clamp(0.0, (n - 1) as f64);
        let i = (x.floor() as usize).min(n.saturating_sub(2));
        let f = if n > 1 { x - i as f64 } else { 0.0 };
        let j = (i + 1).min(n - 1);
        let lerp = |v: &[f64]| v[i] + (v[j] - v[i]) * f;
        LosSample {
            azimuth: lerp(&self.azimuth),
            elevation: lerp(&self.elevation),
            azimuth_rate: lerp(&self.azimuth_rate),
            elevation_rate: lerp(&self.elevation_rate),
        }
    }

    /// CSV text: `#` comment lines, a header, then `t_s,azimuth_rad,elevation_rad,
    /// azimuth_rate_rad_s,elevation_rate_rad_s`.
    pub fn to_csv(&self, comment: &str) -> String {
        let columns = [
            "t_s",
            "azimuth_rad",
            "elevation_rad",
            "azimuth_rate_rad_s",
            "elevation_rate_rad_s",
        ];
        use crate::table::Fixed;
        let write = || -> std::io::Result<Vec<u8>> {
            let mut t = crate::table::Writer::new(Vec::new(), comment, &columns)?;
            for i in 0..self.azimuth.len() {
                t.row([
                    Some(Fixed(i as f64 * self.dt, 3)),
                    Some(Fixed(self.azimuth[i], 9)),
                    Some(Fixed(self.elevation[i], 9)),
                    Some(Fixed(self.azimuth_rate[i], 9)),
                    Some(Fixed(self.elevation_rate[i], 9)),
                ])?;
            }
            t.finish()
        };
        // Writing into a Vec cannot fail, and the text is ASCII.
        write()
            .ok()
            .and_then(|b| String::from_utf8(b).ok())
            .unwrap_or_default()
    }

    /// Parses the CSV form (uniform time steps required).
    pub fn from_csv(text: &str) -> Result<Self> {
        let table = crate::table::read("trajectory", text)?;
        table.check(
            "trajectory",
            5..=5,
            "five columns: t_s, azimuth, elevation, azimuth rate, elevation rate",
        )?;
        table.check_finite("trajectory")?;
        let rows: Vec<[f64; 5]> = table
            .rows
            .iter()
            .map(|r| {
                [
                    r.values[0],
                    r.values[1],
                    r.values[2],
                    r.values[3],
                    r.values[4],
                ]
            })
            .collect();
        if rows.len() < 2 {
            return Err(Error::param(
                "trajectory",
                format!("{} samples", rows.len()),
                "at least 2 samples",
            ));
        }
        let dt = rows[1][0] - rows[0][0];
        if dt <= 0.0 {
            return Err(Error::param(
                "trajectory time step",
                dt,
                "a positive, uniform step",
            ));
        }
        for (k, w) in rows.windows(2).enumerate() {
            if ((w[1][0] - w[0][0]) - dt).abs() > 1e-6 + 1e-6 * dt {
                return Err(Error::param(
                    format!("trajectory time at sample {}", k + 2),
                    w[1][0],
                    format!("uniform steps of {dt} s"),
                ));
            }
        }
        Ok(Self {
            dt,
            azimuth: rows.iter().map(|r| r[1]).collect(),
            elevation: rows.iter().map(|r| r[2]).collect(),
            azimuth_rate: rows.iter().map(|r| r[3]).collect(),
            elevation_rate: rows.iter().map(|r| r[4]).collect(),
        })
    }

    /// Loads a trajectory file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::input::read_text_capped(path, &crate::input::TRAJECTORY_FILE)
            .map_err(|e| Error::Other(format!("cannot read trajectory {}: {e}", path.display())))?;
        Self::from_csv(&text)
    }

    /// The shipped synthetic aircraft trajectory.
    pub fn shipped() -> Result<Self> {
        Self::from_csv(SHIPPED_CSV)
    }
}

/// The shipped trajectory file.
pub const SHIPPED_CSV: &str = include_str!("../../assets/trajectories/aircraft.csv");

/// The comment written at the top of the shipped file.
pub fn shipped_comment(p: &AircraftParams) -> String {
    format!(
        "Synthetic maneuvering aircraft LOS trajectory, generated by gimbal_bench::sim::trajectory::LosTrajectory::aircraft\n\
         with AircraftParams::default() (regenerate: cargo test -- --ignored regenerate_shipped_trajectory):\n{}",
        serde_json::to_string(p).unwrap_or_default()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_file_is_the_generators_output() {
        let p = AircraftParams::default();
        let generated = LosTrajectory::aircraft(&p)
            .unwrap()
            .to_csv(&shipped_comment(&p));
        assert!(
            generated == SHIPPED_CSV,
            "assets/trajectories/aircraft.csv is stale: run the ignored regenerate test"
        );
    }

    #[test]
    #[ignore = "a tool, not a test: rewrites assets/trajectories/aircraft.csv"]
    fn regenerate_shipped_trajectory() {
        let p = AircraftParams::default();
        let csv = LosTrajectory::aircraft(&p)
            .unwrap()
            .to_csv(&shipped_comment(&p));
        std::fs::write(
            concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/assets/trajectories/aircraft.csv"
            ),
            csv,
        )
        .unwrap();
    }

    #[test]
    fn geometry_and_rates_are_consistent() {
        let t = LosTrajectory::shipped().unwrap();
        assert!((t.duration_s() - 40.0).abs() < 1e-9);
        // Elevation at the start: atan(600 / √(2500² + 1500²)).
        let el0 = 600f64.atan2((2500f64.powi(2) + 1500f64.powi(2)).sqrt());
        assert!(
            (t.elevation[0] - el0).abs() < 1e-9,
            "{}",
            t.elevation[0].to_degrees()
        );
        // The rates integrate back to the angles (trapezoid over the record).
        let integ: f64 = t
            .azimuth_rate
            .windows(2)
            .map(|w| 0.5 * (w[0] + w[1]) * t.dt)
            .sum();
        let total = t.azimuth.last().unwrap() - t.azimuth[0];
        assert!(
            (integ - total).abs() < 1e-3 * total.abs().max(1.0),
            "{integ} vs {total}"
        );
        let s = t.sample(10.005);
        assert!(
            s.azimuth > t.azimuth[1000].min(t.azimuth[1001]) - 1e-12
                && s.azimuth < t.azimuth[1000].max(t.azimuth[1001]) + 1e-12
        );
        assert!(LosTrajectory::from_csv("t_s,a\n0,1,2,3\n").is_err());
    }
}
