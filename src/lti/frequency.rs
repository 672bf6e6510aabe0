//! The frequency-response abstraction shared by every analysis: anything that can say what it
//! does to a sinusoid of ω rad/s — rational models, exact fractional operators, delays,
//! measured FRFs — implements [`FrequencyResponse`], and the margin code works on that alone.

use num_complex::Complex64;

use crate::lti::sos::Sos;
use crate::lti::ss::StateSpace;
use crate::lti::zpk::{Domain, Zpk};

/// A system known through its frequency response.
pub trait FrequencyResponse {
    /// The complex response at `w` rad/s (continuous: H(jω); discrete: H(e^{jωT})).
    /// At a pole on the imaginary axis (or unit circle) the value is infinite or NaN.
    fn freq_response(&self, w: f64) -> Complex64;

    /// The highest meaningful frequency (rad/s), if any: π/T for a discrete system, since its
    /// response repeats beyond Nyquist. Analyses stop their grids just below it.
    fn nyquist_limit(&self) -> Option<f64> {
        None
    }
}

impl<T: FrequencyResponse + ?Sized> FrequencyResponse for &T {
    fn freq_response(&self, w: f64) -> Complex64 {
        (**self).freq_response(w)
    }
    fn nyquist_limit(&self) -> Option<f64> {
        (**self).nyquist_limit()
    }
}

/// π/T for a discrete domain.
pub fn domain_nyquist(domain: Domain) -> Option<f64> {
    domain.ts().map(|ts| std::f64::consts::PI / ts)
}

impl FrequencyResponse for Zpk {
    fn freq_response(&self, w: f64) -> Complex64 {
        Zpk::freq_response(self, w)
    }
    fn nyquist_limit(&self) -> Option<f64> {
        domain_nyquist(self.domain)
    }
}

impl FrequencyResponse for Sos {
    fn freq_response(&self, w: f64) -> Complex64 {
        Sos::freq_response(self, w)
    }
    fn nyquist_limit(&self) -> Option<f64> {
        domain_nyquist(self.domain)
    }
}

impl FrequencyResponse for StateSpace {
    fn freq_response(&self, w: f64) -> Complex64 {
        // The only failure is a singular (xI − A): x is a pole, the response is unbounded.
        StateSpace::freq_response(self, w).unwrap_or(Complex64::new(f64::INFINITY, 0.0))
    }
    fn nyquist_limit(&self) -> Option<f64> {
        domain_nyquist(self.domain)
    }
}

/// A frequency response given as a closure (e.g. an interpolated measurement), with an
/// optional Nyquist limit.
pub struct FnResponse<F: Fn(f64) -> Complex64> {
    pub f: F,
    pub nyquist: Option<f64>,
}

impl<F: Fn(f64) -> Complex64> FnResponse<F> {
    /// Wraps a closure with no Nyquist limit.
    pub fn new(f: F) -> Self {
        Self { f, nyquist: None }
    }
}

impl<F: Fn(f64) -> Complex64> FrequencyResponse for FnResponse<F> {
    fn freq_response(&self, w: f64) -> Complex64 {
        (self.f)(w)
    }
    fn nyquist_limit(&self) -> Option<f64> {
        self.nyquist
    }
}

/// `n` logarithmically spaced frequencies from `w_min` to `w_max` inclusive (n ≥ 2 assumed
/// by callers; n = 1 gives `[w_min]`).
pub fn logspace(w_min: f64, w_max: f64, n: usize) -> Vec<f64> {
    if n <= 1 {
        return vec![w_min];
    }
    let (a, b) = (w_min.ln(), w_max.ln());
    (0..n)
        .map(|k| (a + (b - a) * k as f64 / (n - 1) as f64).exp())
        .collect()
}

/// Magnitude in dB.
pub fn db(x: f64) -> f64 {
    20.0 * x.log10()
}
