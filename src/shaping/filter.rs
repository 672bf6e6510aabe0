//! The loop-shaping filters of the servo unit: notch, first- and second-order low-pass and
//! lead-lag, each designed in s, discretized at the servo unit's 1 ms by Tustin prewarped at
//! its characteristic frequency (so the notch sits exactly where it was placed), and realized
//! as second-order sections. A chain of up to [`MAX_FILTERS`] sits between the speed controller
//! and the torque saturation; every filter has unit DC gain, so a change of the chain while
//! running is bumpless (the new chain starts in the steady state of the last input).

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lti::{Discretization, Domain, Sos, SosFilter, Zpk, discretize};

/// Filters in a chain at most (the protocol carries four).
pub const MAX_FILTERS: usize = 4;

/// Highest characteristic frequency a filter may have at 1 kHz (Hz): 0.45 of the sample rate,
/// below Nyquist with room for the prewarping's tangent.
pub fn max_freq_hz(ts: f64) -> f64 {
    0.45 / ts
}

/// One filter, by its designer's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FilterSpec {
    /// `(s² + 2 ζz ω s + ω²) / (s² + 2 ζp ω s + ω²)` at `f_hz`: depth `20 log10(ζz/ζp)` dB at
    /// the centre, −3 dB width about `2 ζp f` (see [`FilterSpec::notch`]).
    Notch {
        f_hz: f64,
        zeta_zero: f64,
        zeta_pole: f64,
    },
    /// `ω / (s + ω)`.
    LowPass1 { f_hz: f64 },
    /// `ω² / (s² + 2 ζ ω s + ω²)`.
    LowPass2 { f_hz: f64, zeta: f64 },
    /// `(s/ωz + 1) / (s/ωp + 1)`: lead when the zero is below the pole, lag above.
    LeadLag { zero_hz: f64, pole_hz: f64 },
}

impl FilterSpec {
    /// A notch at `f_hz` of `depth_db` (< 0) at its centre and a −3 dB width of about
    /// `width_hz` (the pole damping ζp = width / (2 f), the zero damping ζz = ζp·10^(depth/20)).
    pub fn notch(f_hz: f64, width_hz: f64, depth_db: f64) -> Result<Self> {
        if !(width_hz.is_finite() && width_hz > 0.0 && width_hz < 2.0 * f_hz) {
            return Err(Error::param(
                "notch width",
                width_hz,
                format!(
                    "a width in Hz in (0, {}) (below twice the centre)",
                    2.0 * f_hz
                ),
            ));
        }
        if !(depth_db.is_finite() && (-80.0..0.0).contains(&depth_db)) {
            return Err(Error::param("notch depth", depth_db, "dB in [-80, 0)"));
        }
        let zeta_pole = width_hz / (2.0 * f_hz);
        Ok(FilterSpec::Notch {
            f_hz,
            zeta_zero: zeta_pole * 10f64.powf(depth_db / 20.0),
            zeta_pole,
        })
    }

    /// The name the SPEC grammar and the console use.
    pub fn kind_name(&self) -> &'static str {
        match self {
            FilterSpec::Notch { .. } => "notch",
            FilterSpec::LowPass1 { .. } => "lowpass1",
            FilterSpec::LowPass2 { .. } => "lowpass2",
            FilterSpec::LeadLag { .. } => "leadlag",
        }
    }

    /// The frequency the Tustin map is prewarped at (Hz): the notch's centre, the corner, the
    /// geometric mean of a lead-lag's zero and pole.
    pub fn characteristic_hz(&self) -> f64 {
        match *self {
            FilterSpec::Notch { f_hz, .. }
            | FilterSpec::LowPass1 { f_hz }
            | FilterSpec::LowPass2 { f_hz, .. } => f_hz,
            FilterSpec::LeadLag { zero_hz, pole_hz } => (zero_hz * pole_hz).sqrt(),
        }
    }

    /// Checks every parameter against what a 1 ms servo unit can realize; the error names the
    /// filter's field and the allowed range.
    pub fn validate(&self, ts: f64) -> Result<()> {
        let fmax = max_freq_hz(ts);
        let freq = |name: &str, f: f64| -> Result<()> {
            if f.is_finite() && f > 0.0 && f <= fmax {
                Ok(())
            } else {
                Err(Error::param(
                    format!("{} {name}", self.kind_name()),
                    f,
                    format!(
                        "Hz in (0, {fmax}] (below the servo unit's Nyquist frequency {} Hz)",
                        0.5 / ts
                    ),
                ))
            }
        };
        let damping = |name: &str, z: f64, lo: f64| -> Result<()> {
            if z.is_finite() && z >= lo && z <= 2.0 {
                Ok(())
            } else {
                Err(Error::param(
                    format!("{} {name}", self.kind_name()),
                    z,
                    format!("[{lo}, 2]"),
                ))
            }
        };
        match *self {
            FilterSpec::Notch {
                f_hz,
                zeta_zero,
                zeta_pole,
            } => {
                freq("f", f_hz)?;
                damping("zeta_pole", zeta_pole, 1e-3)?;
                damping("zeta_zero", zeta_zero, 0.0)?;
                if zeta_zero >= zeta_pole {
                    return Err(Error::param(
                        "notch zeta_zero",
                        zeta_zero,
                        format!("below zeta_pole = {zeta_pole} (else it is no notch)"),
                    ));
                }
                Ok(())
            }
            FilterSpec::LowPass1 { f_hz } => freq("f", f_hz),
            FilterSpec::LowPass2 { f_hz, zeta } => {
                freq("f", f_hz)?;
                damping("zeta", zeta, 0.05)
            }
            FilterSpec::LeadLag { zero_hz, pole_hz } => {
                freq("zero", zero_hz)?;
                freq("pole", pole_hz)?;
                let r = zero_hz / pole_hz;
                if !(0.01..=100.0).contains(&r) || r == 1.0 {
                    return Err(Error::param(
                        "leadlag zero/pole",
                        format!("{zero_hz}/{pole_hz}"),
                        "a ratio in [0.01, 100], not 1",
                    ));
                }
                Ok(())
            }
        }
    }

    /// The continuous filter.
    pub fn continuous(&self) -> Result<Zpk> {
        let w = 2.0 * PI * self.characteristic_hz();
        let c = Domain::Continuous;
        match *self {
            FilterSpec::Notch {
                zeta_zero,
                zeta_pole,
                ..
            } => Zpk::from_tf(
                &[1.0, 2.0 * zeta_zero * w, w * w],
                &[1.0, 2.0 * zeta_pole * w, w * w],
                c,
            ),
            FilterSpec::LowPass1 { .. } => Zpk::from_tf(&[w], &[1.0, w], c),
            FilterSpec::LowPass2 { zeta, .. } => {
                Zpk::from_tf(&[w * w], &[1.0, 2.0 * zeta * w, w * w], c)
            }
            FilterSpec::LeadLag { zero_hz, pole_hz } => {
                let (wz, wp) = (2.0 * PI * zero_hz, 2.0 * PI * pole_hz);
                Zpk::from_tf(&[1.0 / wz, 1.0], &[1.0 / wp, 1.0], c)
            }
        }
    }

    /// The filter the servo unit runs: Tustin at `ts`, prewarped at the characteristic
    /// frequency.
    pub fn discrete(&self, ts: f64) -> Result<Zpk> {
        self.validate(ts)?;
        let w = 2.0 * PI * self.characteristic_hz();
        discretize(&self.continuous()?, ts, Discretization::TustinPrewarp { w })
    }

    /// The continuous filter's response at `w` rad/s.
    pub fn analog_response(&self, w: f64) -> Result<Complex64> {
        Ok(self.continuous()?.freq_response(w))
    }
}

/// A chain of filters as the servo unit runs it.
#[derive(Debug, Clone)]
pub struct FilterChain {
    specs: Vec<FilterSpec>,
    ts: f64,
    /// The discrete chain as one cascade of sections (`None`: no filter, the identity).
    sos: Option<Sos>,
    filter: Option<SosFilter>,
    last_input: f64,
    /// Whether the sections were uploaded as such (`set_sections`), not designed from specs.
    uploaded: bool,
}

impl FilterChain {
    /// No filter.
    pub fn empty(ts: f64) -> Self {
        Self {
            specs: Vec::new(),
            ts,
            sos: None,
            filter: None,
            last_input: 0.0,
            uploaded: false,
        }
    }

    /// The chain of `specs` at rest; refuses more than [`MAX_FILTERS`] or an invalid filter
    /// (the error names its position: `filter 2: invalid notch f = …`).
    pub fn new(specs: &[FilterSpec], ts: f64) -> Result<Self> {
        let (sos, filter) = Self::realize(specs, ts)?;
        Ok(Self {
            specs: specs.to_vec(),
            ts,
            sos,
            filter,
            last_input: 0.0,
            uploaded: false,
        })
    }

    fn realize(specs: &[FilterSpec], ts: f64) -> Result<(Option<Sos>, Option<SosFilter>)> {
        if specs.len() > MAX_FILTERS {
            return Err(Error::param(
                "filters",
                specs.len(),
                format!("at most {MAX_FILTERS} filters in the chain"),
            ));
        }
        if specs.is_empty() {
            return Ok((None, None));
        }
        let mut all: Option<Zpk> = None;
        for (i, s) in specs.iter().enumerate() {
            let d = s.discrete(ts).map_err(|e| match e {
                Error::Param(mut p) => {
                    p.name = format!("filter {} {}", i + 1, p.name);
                    Error::Param(p)
                }
                other => other,
            })?;
            all = Some(match all {
                None => d,
                Some(a) => a.series(&d)?,
            });
        }
        let sos = all.map(|z| z.to_sos());
        let filter = sos.as_ref().map(SosFilter::new).transpose()?;
        Ok((sos, filter))
    }

    /// The filters in force.
    pub fn specs(&self) -> &[FilterSpec] {
        &self.specs
    }

    /// Replaces the chain while running, bumplessly: the new chain starts in the steady state
    /// of the last input (every filter has unit DC gain, so its output continues from it). On
    /// error nothing changes.
    pub fn set_specs(&mut self, specs: &[FilterSpec]) -> Result<()> {
        let (sos, mut filter) = Self::realize(specs, self.ts)?;
        if let Some(f) = filter.as_mut()
            && f.set_steady_input(self.last_input).is_none()
        {
            f.reset();
        }
        self.specs = specs.to_vec();
        self.sos = sos;
        self.filter = filter;
        self.uploaded = false;
        Ok(())
    }

    /// Replaces the chain by discrete sections as uploaded (rows `[b0, b1, b2, a0, a1, a2]`,
    /// none: the identity), bumplessly as [`FilterChain::set_specs`]; the chain then has no
    /// specs and [`FilterChain::uploaded`] is true. On error nothing changes.
    pub fn set_sections(&mut self, rows: &[[f64; 6]]) -> Result<()> {
        let (sos, mut filter) = if rows.is_empty() {
            (None, None)
        } else {
            let sos = Sos {
                sections: rows.to_vec(),
                domain: crate::lti::Domain::Discrete { ts: self.ts },
            };
            let f = SosFilter::new(&sos)?;
            (Some(sos), Some(f))
        };
        if let Some(f) = filter.as_mut()
            && f.set_steady_input(self.last_input).is_none()
        {
            f.reset();
        }
        self.specs.clear();
        self.sos = sos;
        self.filter = filter;
        self.uploaded = true;
        Ok(())
    }

    /// The chain as one cascade of discrete sections (`None`: no filter).
    pub fn sections(&self) -> Option<&Sos> {
        self.sos.as_ref()
    }

    /// Whether the chain runs uploaded sections rather than filters designed from specs.
    pub fn uploaded(&self) -> bool {
        self.uploaded
    }

    /// One sample.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        self.last_input = x;
        match self.filter.as_mut() {
            Some(f) => f.process(x),
            None => x,
        }
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.last_input = 0.0;
        if let Some(f) = self.filter.as_mut() {
            f.reset();
        }
    }

    /// The discrete chain's response at `w` rad/s.
    pub fn freq_response(&self, w: f64) -> Complex64 {
        match &self.sos {
            Some(s) => s.freq_response(w),
            None => Complex64::new(1.0, 0.0),
        }
    }
}
