//! The filter that runs a discrete SOS cascade, in transposed direct form II: O(sections)
//! work per sample, no allocation after construction, and a state that can be placed at a
//! steady state (for a given input, or a given output) — what bumpless live parameter changes
//! of the controller need.

use crate::error::{Error, Result};
use crate::lti::sos::Sos;

/// Relative tolerance below which `1 + a1 + a2` counts as zero (a pole at z = 1).
const INTEGRATOR_TOL: f64 = 1e-12;

/// A running TDF-II cascade: O(sections) work per sample, no allocation after construction.
#[derive(Debug, Clone)]
pub struct SosFilter {
    /// Rows `[b0, b1, b2, a1, a2]` (a0 normalized to 1).
    coeffs: Vec<[f64; 5]>,
    state: Vec<[f64; 2]>,
}

impl SosFilter {
    /// Prepares a cascade from discrete sections.
    pub fn new(sos: &Sos) -> Result<Self> {
        if sos.domain.ts().is_none() {
            return Err(Error::param(
                "sos domain",
                "continuous",
                "a discrete system (discretize it first)",
            ));
        }
        Self::from_rows(&sos.sections)
    }

    /// Prepares a cascade from rows `[b0, b1, b2, a0, a1, a2]` in powers of z⁻¹.
    pub fn from_rows(rows: &[[f64; 6]]) -> Result<Self> {
        let mut coeffs = Vec::with_capacity(rows.len());
        for r in rows {
            if r[3] == 0.0 || !r.iter().all(|c| c.is_finite()) {
                return Err(Error::param(
                    "sos row",
                    format!("{r:?}"),
                    "finite coefficients with a0 ≠ 0",
                ));
            }
            let a0 = r[3];
            coeffs.push([r[0] / a0, r[1] / a0, r[2] / a0, r[4] / a0, r[5] / a0]);
        }
        let n = coeffs.len();
        Ok(Self {
            coeffs,
            state: vec![[0.0; 2]; n],
        })
    }

    /// Processes one sample.
    #[inline]
    pub fn process(&mut self, x: f64) -> f64 {
        let mut v = x;
        for (c, s) in self.coeffs.iter().zip(self.state.iter_mut()) {
            let y = c[0] * v + s[0];
            s[0] = c[1] * v - c[3] * y + s[1];
            s[1] = c[2] * v - c[4] * y;
            v = y;
        }
        v
    }

    /// The output `process(x)` would give, without changing the state.
    #[inline]
    pub fn peek(&self, x: f64) -> f64 {
        self.coeffs
            .iter()
            .zip(self.state.iter())
            .fold(x, |v, (c, s)| c[0] * v + s[0])
    }

    /// Clears the state.
    pub fn reset(&mut self) {
        self.state.iter_mut().for_each(|s| *s = [0.0; 2]);
    }

    /// Number of sections.
    pub fn len(&self) -> usize {
        self.coeffs.len()
    }

    /// Whether there are no sections (unit gain).
    pub fn is_empty(&self) -> bool {
        self.coeffs.is_empty()
    }

    /// The section's DC numerator and denominator `(b0+b1+b2, 1+a1+a2)`.
    fn dc_parts(c: &[f64; 5]) -> (f64, f64) {
        (c[0] + c[1] + c[2], 1.0 + c[3] + c[4])
    }

    fn is_integrating(c: &[f64; 5]) -> bool {
        let (_, d) = Self::dc_parts(c);
        d.abs() <= INTEGRATOR_TOL * (1.0 + c[3].abs() + c[4].abs())
    }

    /// DC gain H(z = 1) (infinite with a pole at z = 1).
    pub fn dc_gain(&self) -> f64 {
        self.coeffs
            .iter()
            .map(|c| {
                let (n, d) = Self::dc_parts(c);
                if Self::is_integrating(c) {
                    f64::INFINITY * n.signum()
                } else {
                    n / d
                }
            })
            .product()
    }

    /// Puts section `i` at steady state with constant input `v` and output `y`.
    fn set_section(&mut self, i: usize, v: f64, y: f64) {
        if let (Some(c), Some(s)) = (self.coeffs.get(i), self.state.get_mut(i)) {
            s[1] = c[2] * v - c[4] * y;
            s[0] = c[1] * v - c[3] * y + s[1];
        }
    }

    /// Steady state for the constant input `x` held forever; returns the output it gives.
    /// With a pole at z = 1 there is no steady state for x ≠ 0: the state is cleared and
    /// `None` returned.
    pub fn set_steady_input(&mut self, x: f64) -> Option<f64> {
        let mut v = x;
        for i in 0..self.coeffs.len() {
            let c = self.coeffs[i];
            if Self::is_integrating(&c) {
                if v != 0.0 {
                    self.reset();
                    return None;
                }
                self.set_section(i, 0.0, 0.0);
                continue;
            }
            let (n, d) = Self::dc_parts(&c);
            let y = n / d * v;
            self.set_section(i, v, y);
            v = y;
        }
        Some(v)
    }

    /// A steady state whose constant output is `y` (the input held at `y / H(1)`, or at zero
    /// when a section integrates: that section then holds the value). Returns the constant
    /// input it assumed, or `None` (state cleared) when no such state exists: a zero of the DC
    /// gain, or two integrating sections.
    pub fn set_steady_output(&mut self, y: f64) -> Option<f64> {
        let integrating: Vec<usize> = (0..self.coeffs.len())
            .filter(|&i| Self::is_integrating(&self.coeffs[i]))
            .collect();
        match integrating.as_slice() {
            [] => {
                let h = self.dc_gain();
                if !(h.is_finite() && h != 0.0) {
                    self.reset();
                    return None;
                }
                let x = y / h;
                self.set_steady_input(x)?;
                Some(x)
            }
            [k] => {
                let k = *k;
                // Sections after the integrator pass its constant output with their DC gains.
                let after: f64 = self.coeffs[k + 1..]
                    .iter()
                    .map(|c| {
                        let (n, d) = Self::dc_parts(c);
                        n / d
                    })
                    .product();
                if !(after.is_finite() && after != 0.0) {
                    self.reset();
                    return None;
                }
                let mut v = y / after;
                for i in 0..k {
                    self.set_section(i, 0.0, 0.0);
                }
                self.set_section(k, 0.0, v);
                for i in k + 1..self.coeffs.len() {
                    let (n, d) = Self::dc_parts(&self.coeffs[i]);
                    let out = n / d * v;
                    self.set_section(i, v, out);
                    v = out;
                }
                Some(0.0)
            }
            _ => {
                self.reset();
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_input_holds_the_output() {
        // 0.2 (1 + z⁻¹) / (1 − 0.6 z⁻¹), DC gain 1, then a second-order section.
        let mut c = SosFilter::from_rows(&[
            [0.2, 0.2, 0.0, 1.0, -0.6, 0.0],
            [1.0, 0.5, 0.1, 1.0, -0.3, 0.02],
        ])
        .unwrap();
        let h = 1.0 * (1.6 / (1.0 - 0.3 + 0.02));
        assert!((c.dc_gain() - h).abs() < 1e-14);
        let y = c.set_steady_input(2.5).unwrap();
        assert!((y - 2.5 * h).abs() < 1e-13);
        for _ in 0..5 {
            assert!((c.process(2.5) - y).abs() < 1e-13);
        }
    }

    #[test]
    fn steady_output_through_an_integrator() {
        let ts = 1e-3;
        // Low-pass, then Tustin integrator, then a gain-2 section.
        let mut c = SosFilter::from_rows(&[
            [0.5, 0.0, 0.0, 1.0, -0.5, 0.0],
            [ts / 2.0, ts / 2.0, 0.0, 1.0, -1.0, 0.0],
            [2.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        ])
        .unwrap();
        assert!(c.dc_gain().is_infinite());
        assert_eq!(c.set_steady_output(3.0), Some(0.0));
        for _ in 0..5 {
            assert!((c.process(0.0) - 3.0).abs() < 1e-14);
        }
        assert!(c.set_steady_input(1.0).is_none());
        let peeked = c.peek(1.0);
        assert_eq!(peeked, c.process(1.0));
    }
}
