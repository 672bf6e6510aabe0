//! Second-order sections on the wire (capability bit 9, docs/protocol.md "Second-order
//! sections"): the realized speed controller and filter chain a host uploads to a device that
//! does not realize s^λ itself, the checks a device applies before running them, and the
//! conversion to and from the host's [`Sos`] form.
//!
//! A wire section is `b0 b1 b2 a1 a2` with a0 = 1 (the host's rows are normalized first). The
//! layouts are fixed-size so that messages stay `Copy`.

use super::frame::{DecodeError, Reader, Writer};
use crate::error::{Error, Result};
use crate::lti::{Domain, Sos};

/// Most sections a term of the controller (integral or derivative) carries.
pub const MAX_TERM_SECTIONS: usize = 12;
/// Most sections a filter chain carries.
pub const MAX_CHAIN_SECTIONS: usize = 8;
/// Relative tolerance of "a pole at z = 1": `|1 + a1 + a2| ≤ 1e-12 (1 + |a1| + |a2|)`.
pub const INTEGRATOR_TOL: f64 = 1e-12;

/// Which cascade of an axis a message is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SosWhich {
    /// The speed controller's integral and derivative cascades.
    Controller = 0,
    /// The filter chain between the controller and the torque saturation.
    Chain = 1,
}

impl SosWhich {
    /// The kind for a wire byte.
    pub fn from_u8(v: u8) -> Option<Self> {
        match v {
            0 => Some(SosWhich::Controller),
            1 => Some(SosWhich::Chain),
            _ => None,
        }
    }
}

/// The role of a cascade, which sets its count limits and which poles it may have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cascade {
    /// s^λ: 1…12 sections, one pole at z = 1 allowed (an integer integrator).
    Integral,
    /// s^μ/(T_f s + 1): 0…12 sections, stable.
    Derivative,
    /// The filter chain: 0…8 sections, stable.
    Chain,
}

impl Cascade {
    /// Its name in messages (and in the device's NACK reasons).
    pub fn name(self) -> &'static str {
        match self {
            Cascade::Integral => "integral",
            Cascade::Derivative => "derivative",
            Cascade::Chain => "chain",
        }
    }

    /// The allowed section counts.
    pub fn counts(self) -> (usize, usize) {
        match self {
            Cascade::Integral => (1, MAX_TERM_SECTIONS),
            Cascade::Derivative => (0, MAX_TERM_SECTIONS),
            Cascade::Chain => (0, MAX_CHAIN_SECTIONS),
        }
    }
}

/// Up to [`MAX_TERM_SECTIONS`] sections `[b0, b1, b2, a1, a2]` (a0 = 1), as they travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WireSections {
    len: u8,
    rows: [[f64; 5]; MAX_TERM_SECTIONS],
}

impl Default for WireSections {
    fn default() -> Self {
        Self::empty()
    }
}

impl WireSections {
    /// No section.
    pub const fn empty() -> Self {
        Self {
            len: 0,
            rows: [[0.0; 5]; MAX_TERM_SECTIONS],
        }
    }

    /// From rows `[b0, b1, b2, a1, a2]`; an error names the count when there are too many.
    pub fn from_rows(rows: &[[f64; 5]]) -> Result<Self> {
        if rows.len() > MAX_TERM_SECTIONS {
            return Err(Error::param(
                "sections",
                rows.len(),
                format!("at most {MAX_TERM_SECTIONS} second-order sections"),
            ));
        }
        let mut out = Self::empty();
        out.rows[..rows.len()].copy_from_slice(rows);
        out.len = rows.len() as u8;
        Ok(out)
    }

    /// The host's discrete cascade as wire rows: each row divided by its a0. `name` labels
    /// the error of a cascade that is too long or not discrete.
    pub fn from_sos(sos: &Sos, name: &str) -> Result<Self> {
        if !matches!(sos.domain, Domain::Discrete { .. }) {
            return Err(Error::param(
                name,
                "a continuous-time cascade",
                "discrete sections at the servo period",
            ));
        }
        let rows: Vec<[f64; 5]> = sos
            .sections
            .iter()
            .map(|r| {
                let a0 = r[3];
                [r[0] / a0, r[1] / a0, r[2] / a0, r[4] / a0, r[5] / a0]
            })
            .collect();
        Self::from_rows(&rows).map_err(|_| {
            Error::param(
                name,
                format!("{} sections", rows.len()),
                format!(
                    "at most {MAX_TERM_SECTIONS} second-order sections (a lower approximation \
                     order)"
                ),
            )
        })
    }

    /// The rows.
    pub fn rows(&self) -> &[[f64; 5]] {
        &self.rows[..self.len as usize]
    }

    /// How many sections.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The host's form at sample period `ts` (rows `[b0, b1, b2, 1, a1, a2]`).
    pub fn to_sos(&self, ts: f64) -> Sos {
        Sos {
            sections: self
                .rows()
                .iter()
                .map(|r| [r[0], r[1], r[2], 1.0, r[3], r[4]])
                .collect(),
            domain: Domain::Discrete { ts },
        }
    }

    /// Checks the sections for their role as a device does before running them (see the module
    /// docs and docs/protocol.md): counts, finite coefficients, stability (the integral cascade
    /// may hold one pole at z = 1). The error names the section (from 1) and the coefficient.
    pub fn check(&self, cascade: Cascade) -> Result<()> {
        let (lo, hi) = cascade.counts();
        let name = cascade.name();
        if self.len() < lo || self.len() > hi {
            return Err(Error::param(
                format!("{name} sections"),
                self.len(),
                format!("{lo} to {hi} sections"),
            ));
        }
        const COEFF: [&str; 5] = ["b0", "b1", "b2", "a1", "a2"];
        let mut integrators = 0;
        for (i, r) in self.rows().iter().enumerate() {
            let field = |c: usize| format!("{name} section {} {}", i + 1, COEFF[c]);
            if let Some(c) = r.iter().position(|v| !v.is_finite()) {
                return Err(Error::param(field(c), r[c], "a finite number"));
            }
            let (a1, a2) = (r[3], r[4]);
            // Jury's conditions for 1 + a1 z⁻¹ + a2 z⁻²: both poles inside the unit circle iff
            // |a2| < 1 and |a1| < 1 + a2. A pole at z = 1 makes 1 + a1 + a2 = 0 (within the
            // tolerance the runtime's steady-state logic uses, `lti::filter`).
            let at_one = (1.0 + a1 + a2).abs() <= INTEGRATOR_TOL * (1.0 + a1.abs() + a2.abs());
            let stable = a2.abs() < 1.0 && a1.abs() < 1.0 + a2;
            // With a pole at 1, (1 − z⁻¹)(1 − p z⁻¹): the other pole p = a2 must be inside.
            let allowed_integrator = cascade == Cascade::Integral && at_one && a2.abs() < 1.0;
            if allowed_integrator {
                integrators += 1;
                if integrators > 1 {
                    return Err(Error::param(
                        field(3),
                        a1,
                        "at most one pole at z = 1 in the integral cascade (one integrator)",
                    ));
                }
            } else if !stable {
                let which = if a2.abs() >= 1.0 { 4 } else { 3 };
                let allowed = if cascade == Cascade::Integral {
                    "a stable section (|a2| < 1, |a1| < 1 + a2) or one pole at z = 1 exactly"
                } else {
                    "a stable section (|a2| < 1, |a1| < 1 + a2)"
                };
                return Err(Error::param(field(which), r[which], allowed));
            }
        }
        Ok(())
    }

    pub(super) fn write(&self, w: &mut Writer<'_>) {
        w.u8(self.len);
        for r in self.rows() {
            for &v in r {
                w.f64(v);
            }
        }
    }

    /// Reads a count and its sections; a count beyond `max` is malformed.
    pub(super) fn read(r: &mut Reader<'_>, max: usize) -> std::result::Result<Self, DecodeError> {
        let n = r.u8()? as usize;
        if n > max {
            return Err(DecodeError::BadValue("section count"));
        }
        let mut out = Self::empty();
        for row in out.rows.iter_mut().take(n) {
            for v in row.iter_mut() {
                *v = r.f64()?;
            }
        }
        out.len = n as u8;
        Ok(out)
    }
}

/// What a device runs on one axis as sections (ACK tag 7, the answer to `SetControllerSos`,
/// `SetChainSos` and `GetSos`).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WireSos {
    Controller {
        integral: WireSections,
        derivative: WireSections,
    },
    Chain(WireSections),
}

impl WireSos {
    /// Which cascade it is.
    pub fn which(&self) -> SosWhich {
        match self {
            WireSos::Controller { .. } => SosWhich::Controller,
            WireSos::Chain(_) => SosWhich::Chain,
        }
    }

    /// Checks every cascade for its role (see [`WireSections::check`]).
    pub fn check(&self) -> Result<()> {
        match self {
            WireSos::Controller {
                integral,
                derivative,
            } => {
                integral.check(Cascade::Integral)?;
                derivative.check(Cascade::Derivative)
            }
            WireSos::Chain(s) => s.check(Cascade::Chain),
        }
    }

    pub(super) fn write(&self, w: &mut Writer<'_>) {
        w.u8(self.which() as u8);
        match self {
            WireSos::Controller {
                integral,
                derivative,
            } => {
                integral.write(w);
                derivative.write(w);
            }
            WireSos::Chain(s) => s.write(w),
        }
    }

    pub(super) fn read(r: &mut Reader<'_>) -> std::result::Result<Self, DecodeError> {
        match SosWhich::from_u8(r.u8()?).ok_or(DecodeError::BadValue("sos which"))? {
            SosWhich::Controller => Ok(WireSos::Controller {
                integral: WireSections::read(r, MAX_TERM_SECTIONS)?,
                derivative: WireSections::read(r, MAX_TERM_SECTIONS)?,
            }),
            SosWhich::Chain => Ok(WireSos::Chain(WireSections::read(r, MAX_CHAIN_SECTIONS)?)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checks_counts_finiteness_and_stability_by_name() {
        let integ = WireSections::from_rows(&[[0.0005, 0.0005, 0.0, -1.0, 0.0]]).unwrap();
        integ.check(Cascade::Integral).unwrap();
        let e = integ.check(Cascade::Chain).unwrap_err().to_string();
        assert!(
            e.contains("chain section 1 a1") && e.contains("stable"),
            "{e}"
        );
        let two = WireSections::from_rows(&[
            [0.0005, 0.0005, 0.0, -1.0, 0.0],
            [1.0, -0.5, 0.0, -1.0, 0.0],
        ])
        .unwrap();
        let e = two.check(Cascade::Integral).unwrap_err().to_string();
        assert!(
            e.contains("integral section 2 a1") && e.contains("one pole"),
            "{e}"
        );
        let at_minus_one = WireSections::from_rows(&[[1.0, 0.0, 0.0, 1.0, 0.0]]).unwrap();
        assert!(at_minus_one.check(Cascade::Integral).is_err());
        let nan = WireSections::from_rows(&[[1.0, f64::NAN, 0.0, 0.5, 0.0]]).unwrap();
        let e = nan.check(Cascade::Derivative).unwrap_err().to_string();
        assert!(
            e.contains("derivative section 1 b1") && e.contains("finite"),
            "{e}"
        );
        let unstable = WireSections::from_rows(&[[1.0, 0.0, 0.0, 0.0, 1.2]]).unwrap();
        let e = unstable.check(Cascade::Chain).unwrap_err().to_string();
        assert!(e.contains("a2 = 1.2"), "{e}");
        assert!(WireSections::empty().check(Cascade::Integral).is_err());
        WireSections::empty().check(Cascade::Chain).unwrap();
        let nine = WireSections::from_rows(&[[1.0, 0.0, 0.0, 0.0, 0.0]; 9]).unwrap();
        assert!(nine.check(Cascade::Chain).is_err());
        nine.check(Cascade::Derivative).unwrap();
        assert!(WireSections::from_rows(&[[1.0, 0.0, 0.0, 0.0, 0.0]; 13]).is_err());
    }

    #[test]
    fn host_rows_are_normalized_and_come_back() {
        let sos = Sos {
            sections: vec![[2.0, 1.0, 0.0, 2.0, -1.0, 0.5]],
            domain: Domain::Discrete { ts: 1e-3 },
        };
        let w = WireSections::from_sos(&sos, "integral").unwrap();
        assert_eq!(w.rows(), &[[1.0, 0.5, 0.0, -0.5, 0.25]]);
        assert_eq!(
            w.to_sos(1e-3).sections,
            vec![[1.0, 0.5, 0.0, 1.0, -0.5, 0.25]]
        );
    }
}
