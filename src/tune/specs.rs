//! Frequency-domain design, the FOPID literature's way (Monje, Vinagre, Feliu and Chen's
//! specifications; CRONE's constant phase, thesis 3.4.2): the user states a crossover
//! frequency and a phase margin, optionally a flat phase around the crossover (iso-damping:
//! robustness to gain changes), |T| below a bound above a noise frequency and |S| below a bound
//! under a disturbance frequency. All are evaluated on the realized discrete controller times
//! the model's sampled-data response, and reported with how far each is met.

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::Serialize;

use crate::control::Fopid;
use crate::error::{Error, Result};

use super::margins::PlantGrid;

/// The specifications (`--specs wc=HZ,pm=DEG[,flat=1][,t=DB@HZ][,s=DB@HZ]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Specs {
    /// Gain-crossover frequency (Hz).
    pub wc_hz: f64,
    /// Phase margin at the crossover (degrees).
    pub pm_deg: f64,
    /// Phase flat at the crossover: d∠L/d log ω = 0.
    pub flat: bool,
    /// |T| ≤ `db` for every frequency ≥ `hz`.
    pub t: Option<Bound>,
    /// |S| ≤ `db` for every frequency ≤ `hz`.
    pub s: Option<Bound>,
}

/// A magnitude bound (dB) on one side of a frequency (Hz).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bound {
    pub db: f64,
    pub hz: f64,
}

/// Within these the equality specifications count as met.
pub const TOL_GAIN_DB: f64 = 0.1;
pub const TOL_PHASE_DEG: f64 = 0.5;
/// Phase slope counted as flat (degrees per decade).
pub const TOL_SLOPE_DEG_PER_DECADE: f64 = 2.0;

/// How far one specification is met.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpecResult {
    pub name: String,
    pub target: String,
    pub achieved: f64,
    pub unit: &'static str,
    /// The shortfall beyond the tolerance, in `unit` (0 when met).
    pub error: f64,
    pub met: bool,
}

impl Specs {
    /// A crossover at `wc_hz` with phase margin `pm_deg`, nothing else — the typed form of
    /// `wc=HZ,pm=DEG` in [`Specs::parse`], checked as it is.
    pub fn margins(wc_hz: f64, pm_deg: f64) -> Result<Self> {
        let s = Specs {
            wc_hz,
            pm_deg,
            flat: false,
            t: None,
            s: None,
        };
        s.validate()?;
        Ok(s)
    }

    /// Parses `wc=HZ,pm=DEG[,flat=1][,t=DB@HZ][,s=DB@HZ]`.
    pub fn parse(text: &str) -> Result<Self> {
        let (mut wc, mut pm) = (None, None);
        let mut s = Specs {
            wc_hz: 0.0,
            pm_deg: 0.0,
            flat: false,
            t: None,
            s: None,
        };
        const KEYS: [&str; 5] = ["wc", "pm", "flat", "t", "s"];
        for (k, v) in crate::error::key_values("specs", text, ',', "KEY=VALUE", &KEYS)? {
            let num = |allowed: &str| -> Result<f64> {
                v.parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| Error::param(format!("specs {k}"), v, allowed))
            };
            let bound = || -> Result<Bound> {
                v.split_once('@')
                    .and_then(|(a, b)| Some((a.parse::<f64>().ok()?, b.parse::<f64>().ok()?)))
                    .filter(|(db, hz)| db.is_finite() && hz.is_finite() && *hz > 0.0)
                    .map(|(db, hz)| Bound { db, hz })
                    .ok_or_else(|| Error::param(format!("specs {k}"), v, "DB@HZ, e.g. -20@50"))
            };
            match k {
                "wc" => wc = Some(num("a crossover frequency in Hz")?),
                "pm" => pm = Some(num("a phase margin in degrees")?),
                "flat" => {
                    s.flat = match v {
                        "1" | "on" | "true" => true,
                        "0" | "off" | "false" => false,
                        _ => return Err(Error::param("specs flat", v, "1 or 0")),
                    }
                }
                "t" => s.t = Some(bound()?),
                "s" => s.s = Some(bound()?),
                _ => {
                    return Err(Error::param(
                        "specs key",
                        k,
                        format!("one of {}", KEYS.join(", ")),
                    ));
                }
            }
        }
        s.wc_hz = wc.ok_or_else(|| Error::param("specs", text, "wc=HZ and pm=DEG at least"))?;
        s.pm_deg = pm.ok_or_else(|| Error::param("specs", text, "wc=HZ and pm=DEG at least"))?;
        s.validate()?;
        Ok(s)
    }

    /// Ranges a 1 kHz loop can meet at all.
    pub fn validate(&self) -> Result<()> {
        if !(self.wc_hz > 0.01 && self.wc_hz < 250.0) {
            return Err(Error::param(
                "specs wc",
                self.wc_hz,
                "(0.01, 250) Hz, below half of Nyquist",
            ));
        }
        if !(self.pm_deg > 0.0 && self.pm_deg < 90.0) {
            return Err(Error::param("specs pm", self.pm_deg, "(0, 90) degrees"));
        }
        for (name, b) in [("t", self.t), ("s", self.s)] {
            if let Some(b) = b
                && !(b.hz < 500.0 && b.db.abs() <= 100.0)
            {
                return Err(Error::param(
                    format!("specs {name}"),
                    format!("{}@{}", b.db, b.hz),
                    "DB in [-100, 100] at HZ in (0, 500)",
                ));
            }
        }
        Ok(())
    }

    /// Each specification's result for controller `c` on `plant`.
    pub fn evaluate(&self, c: &Fopid, plant: &PlantGrid) -> Vec<SpecResult> {
        self.evaluate_shaped(c, plant, None)
    }

    /// [`Specs::evaluate`] with a candidate's loop shaping applied to the grid's bare plant.
    pub fn evaluate_shaped(
        &self,
        c: &Fopid,
        plant: &PlantGrid,
        shaping: Option<&crate::shaping::ShapingRuntime>,
    ) -> Vec<SpecResult> {
        let shape = |p: Complex64, w: f64| match shaping {
            Some(rt) => rt.shaped_plant(p, w),
            None => p,
        };
        let model_at = |w: f64| -> Complex64 {
            // The plant between grid points: interpolate log-magnitude and phase.
            let i = plant
                .w
                .partition_point(|&x| x < w)
                .clamp(1, plant.w.len() - 1);
            let (wa, wb) = (plant.w[i - 1].ln(), plant.w[i].ln());
            let t = ((w.ln() - wa) / (wb - wa)).clamp(0.0, 1.0);
            let (a, b) = (plant.plant[i - 1], plant.plant[i]);
            let (pa, mut pb) = (a.arg(), b.arg());
            if pb - pa > PI {
                pb -= 2.0 * PI;
            } else if pa - pb > PI {
                pb += 2.0 * PI;
            }
            let mag = (a.norm().ln() * (1.0 - t) + b.norm().ln() * t).exp();
            shape(Complex64::from_polar(mag, pa + t * (pb - pa)), w)
        };
        let l = |w: f64| c.freq_response(w) * model_at(w);
        let wc = 2.0 * PI * self.wc_hz;
        let lc = l(wc);
        let gain_db = 20.0 * lc.norm().log10();
        let pm = lc.arg().to_degrees().rem_euclid(360.0) - 180.0;
        let mut out = vec![
            spec(
                "crossover gain",
                format!("0 dB at {} Hz", self.wc_hz),
                gain_db,
                "dB",
                gain_db.abs() - TOL_GAIN_DB,
            ),
            spec(
                "phase margin",
                format!("{}° at {} Hz", self.pm_deg, self.wc_hz),
                pm,
                "°",
                (pm - self.pm_deg).abs() - TOL_PHASE_DEG,
            ),
        ];
        if self.flat {
            let r: f64 = 1.05;
            let (a, b) = (l(wc / r).arg(), l(wc * r).arg());
            let mut d = b - a;
            if d > PI {
                d -= 2.0 * PI;
            } else if d < -PI {
                d += 2.0 * PI;
            }
            let slope = d.to_degrees() / (2.0 * r.log10());
            out.push(spec(
                "flat phase",
                "0 °/decade at the crossover".into(),
                slope,
                "°/decade",
                slope.abs() - TOL_SLOPE_DEG_PER_DECADE,
            ));
        }
        let one = Complex64::new(1.0, 0.0);
        if let Some(b) = self.t {
            let worst = plant
                .w
                .iter()
                .zip(&plant.plant)
                .filter(|(w, _)| **w >= 2.0 * PI * b.hz)
                .map(|(&w, &p)| {
                    let x = c.freq_response(w) * shape(p, w);
                    20.0 * (x / (one + x)).norm().log10()
                })
                .fold(f64::NEG_INFINITY, f64::max);
            out.push(spec(
                "|T| above",
                format!("≤ {} dB from {} Hz", b.db, b.hz),
                worst,
                "dB",
                worst - b.db,
            ));
        }
        if let Some(b) = self.s {
            let worst = plant
                .w
                .iter()
                .zip(&plant.plant)
                .filter(|(w, _)| **w <= 2.0 * PI * b.hz)
                .map(|(&w, &p)| {
                    20.0 * (one / (one + c.freq_response(w) * shape(p, w)))
                        .norm()
                        .log10()
                })
                .fold(f64::NEG_INFINITY, f64::max);
            out.push(spec(
                "|S| below",
                format!("≤ {} dB up to {} Hz", b.db, b.hz),
                worst,
                "dB",
                worst - b.db,
            ));
        }
        out
    }

    /// The specification error minimised: Σ shortfall² (0 when all hold).
    pub fn error(results: &[SpecResult]) -> f64 {
        results.iter().map(|r| r.error * r.error).sum()
    }
}

fn spec(
    name: &str,
    target: String,
    achieved: f64,
    unit: &'static str,
    shortfall: f64,
) -> SpecResult {
    let error = if shortfall.is_nan() {
        f64::INFINITY
    } else {
        shortfall.max(0.0)
    };
    SpecResult {
        name: name.into(),
        target,
        achieved,
        unit,
        error,
        met: error == 0.0,
    }
}
