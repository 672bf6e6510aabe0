//! Transfer functions as zeros, poles and gain: `H(x) = k · Π(x − zᵢ) / Π(x − pᵢ)`, with x = s
//! (continuous) or x = z (discrete, sample period `ts`).

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lti::poly;
use crate::lti::sos::Sos;

/// Whether a system lives in continuous time (s) or discrete time (z, with its sample period).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "domain", rename_all = "snake_case")]
pub enum Domain {
    Continuous,
    Discrete { ts: f64 },
}

impl Domain {
    /// The complex variable at angular frequency `w` (rad/s): jω, or e^{jωT}.
    pub fn point(&self, w: f64) -> Complex64 {
        match *self {
            Domain::Continuous => Complex64::new(0.0, w),
            Domain::Discrete { ts } => Complex64::from_polar(1.0, w * ts),
        }
    }

    /// The sample period, if discrete.
    pub fn ts(&self) -> Option<f64> {
        match *self {
            Domain::Continuous => None,
            Domain::Discrete { ts } => Some(ts),
        }
    }

    /// Whether a pole at `p` is strictly stable in this domain.
    pub fn is_stable_pole(&self, p: Complex64) -> bool {
        match self {
            Domain::Continuous => p.re < 0.0,
            Domain::Discrete { .. } => p.norm() < 1.0,
        }
    }
}

/// A transfer function as zeros, poles and gain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Zpk {
    pub zeros: Vec<Complex64>,
    pub poles: Vec<Complex64>,
    pub gain: f64,
    pub domain: Domain,
}

impl Zpk {
    /// Builds a zpk, checking that every value is finite, complex roots come in conjugate pairs
    /// (so the coefficients are real) and a discrete sample period is positive.
    pub fn new(
        zeros: Vec<Complex64>,
        poles: Vec<Complex64>,
        gain: f64,
        domain: Domain,
    ) -> Result<Self> {
        if !gain.is_finite() {
            return Err(Error::param("gain", gain, "a finite number"));
        }
        if let Domain::Discrete { ts } = domain {
            crate::error::check_positive("ts", ts)?;
        }
        for (name, set) in [("zeros", &zeros), ("poles", &poles)] {
            if let Some(r) = set.iter().find(|r| !(r.re.is_finite() && r.im.is_finite())) {
                return Err(Error::param(name, r, "finite complex numbers"));
            }
            if !conjugates_paired(set) {
                return Err(Error::param(
                    name,
                    format!("{set:?}"),
                    "complex values in conjugate pairs",
                ));
            }
        }
        Ok(Self {
            zeros,
            poles,
            gain,
            domain,
        })
    }

    /// A pure gain.
    pub fn gain_only(gain: f64, domain: Domain) -> Self {
        Self {
            zeros: Vec::new(),
            poles: Vec::new(),
            gain,
            domain,
        }
    }

    /// Evaluates H at a complex point (s or z).
    pub fn eval(&self, x: Complex64) -> Complex64 {
        root_ratio(x, &self.zeros, &self.poles) * self.gain
    }

    /// Frequency response at `w` rad/s: H(jω), or H(e^{jωT}) for a discrete system.
    pub fn freq_response(&self, w: f64) -> Complex64 {
        self.eval(self.domain.point(w))
    }

    /// Poles are all strictly stable (left half plane, or inside the unit circle).
    pub fn is_stable(&self) -> bool {
        self.poles.iter().all(|&p| self.domain.is_stable_pole(p))
    }

    /// Zeros are all strictly inside the stable region too.
    pub fn is_minimum_phase(&self) -> bool {
        self.zeros.iter().all(|&z| self.domain.is_stable_pole(z))
    }

    /// Coefficients (descending powers of s or z) of numerator and denominator, the
    /// denominator normalized to a leading 1. For display and export only: expanding
    /// high-order products loses accuracy, so nothing in the library computes with these.
    pub fn to_tf(&self) -> (Vec<f64>, Vec<f64>) {
        let num: Vec<f64> = poly::from_roots(&self.zeros)
            .into_iter()
            .map(|c| c * self.gain)
            .collect();
        (num, poly::from_roots(&self.poles))
    }

    /// Builds a zpk from coefficient polynomials (descending powers) by root finding.
    pub fn from_tf(num: &[f64], den: &[f64], domain: Domain) -> Result<Self> {
        let num = poly::trim_leading(num, 0.0);
        let den = poly::trim_leading(den, 0.0);
        if den.is_empty() {
            return Err(Error::param("den", "0", "a non-zero polynomial"));
        }
        if num.is_empty() {
            return Ok(Self::gain_only(0.0, domain));
        }
        let gain = num[0] / den[0];
        Self::new(poly::roots(num), poly::roots(den), gain, domain)
    }

    /// Realization as second-order sections (zeros paired with their nearest poles).
    pub fn to_sos(&self) -> Sos {
        Sos::from_zpk(self)
    }

    /// Series connection `self · other` (same domain required).
    pub fn series(&self, other: &Zpk) -> Result<Zpk> {
        self.same_domain(other)?;
        let mut zeros = self.zeros.clone();
        zeros.extend_from_slice(&other.zeros);
        let mut poles = self.poles.clone();
        poles.extend_from_slice(&other.poles);
        Ok(Zpk {
            zeros,
            poles,
            gain: self.gain * other.gain,
            domain: self.domain,
        })
    }

    /// Checks that two systems share a domain (and sample period).
    pub fn same_domain(&self, other: &Zpk) -> Result<()> {
        match (self.domain, other.domain) {
            (Domain::Continuous, Domain::Continuous) => Ok(()),
            (Domain::Discrete { ts: a }, Domain::Discrete { ts: b })
                if (a - b).abs() <= 1e-12 * a.abs() =>
            {
                Ok(())
            }
            (a, b) => Err(Error::param(
                "domain",
                format!("{b:?}"),
                format!("the same domain as the other system, {a:?}"),
            )),
        }
    }

    /// Number of poles minus number of zeros.
    pub fn relative_degree(&self) -> isize {
        self.poles.len() as isize - self.zeros.len() as isize
    }
}

/// Whether every complex value has a conjugate partner in the set (tolerant to rounding).
fn conjugates_paired(set: &[Complex64]) -> bool {
    let scale = |z: &Complex64| 1e-8 * (1.0 + z.norm());
    let mut used = vec![false; set.len()];
    for i in 0..set.len() {
        if used[i] || set[i].im.abs() <= scale(&set[i]) {
            continue;
        }
        let partner = (0..set.len())
            .find(|&j| j != i && !used[j] && (set[j] - set[i].conj()).norm() <= scale(&set[i]));
        match partner {
            Some(j) => {
                used[i] = true;
                used[j] = true;
            }
            None => return false,
        }
    }
    true
}

/// `Π (x − z_i) / Π (x − p_j)`. The two products are formed and divided when that is safe;
/// when either leaves f64's range (47 factors of 2000 are 1e155, and dividing by a complex of
/// norm 1e155 squares it: inf, then NaN — ORA of order 23 at 1 ms did this), the factors are
/// taken in alternation instead, each quotient near 1.
pub(crate) fn root_ratio(x: Complex64, zeros: &[Complex64], poles: &[Complex64]) -> Complex64 {
    let num: Complex64 = zeros.iter().map(|&z| x - z).product();
    let den: Complex64 = poles.iter().map(|&p| x - p).product();
    let d2 = den.norm_sqr();
    let finite = |c: Complex64| c.re.is_finite() && c.im.is_finite();
    if finite(num) && d2.is_finite() && d2 > f64::MIN_POSITIVE {
        let q = num / den;
        if finite(q) {
            return q;
        }
    }
    let mut q = Complex64::new(1.0, 0.0);
    for i in 0..zeros.len().max(poles.len()) {
        if let Some(&z) = zeros.get(i) {
            q *= x - z;
        }
        if let Some(&p) = poles.get(i) {
            q /= x - p;
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn eval_and_tf_agree() {
        let h = Zpk::new(
            vec![c(-3.0, 0.0)],
            vec![c(-1.0, 2.0), c(-1.0, -2.0), c(-5.0, 0.0)],
            4.0,
            Domain::Continuous,
        )
        .unwrap();
        let (num, den) = h.to_tf();
        assert_eq!(den[0], 1.0);
        for w in [0.0, 0.3, 2.0, 40.0] {
            let s = c(0.0, w);
            let want = poly::eval(&num, s) / poly::eval(&den, s);
            assert!((h.freq_response(w) - want).norm() < 1e-12 * want.norm().max(1e-12));
        }
        // DC gain: 4·3/(5·5) = 0.48
        assert!((h.freq_response(0.0).re - 0.48).abs() < 1e-14);
        assert!(h.is_stable() && h.is_minimum_phase());
        let back = Zpk::from_tf(&num, &den, Domain::Continuous).unwrap();
        assert!((back.freq_response(2.0) - h.freq_response(2.0)).norm() < 1e-10);
    }

    #[test]
    fn rejects_unpaired_complex_and_bad_ts() {
        assert!(Zpk::new(vec![c(0.0, 1.0)], vec![], 1.0, Domain::Continuous).is_err());
        assert!(Zpk::new(vec![], vec![], 1.0, Domain::Discrete { ts: 0.0 }).is_err());
        assert!(Zpk::new(vec![], vec![], f64::NAN, Domain::Continuous).is_err());
    }

    #[test]
    fn discrete_stability_is_unit_circle() {
        let d = Domain::Discrete { ts: 1e-3 };
        assert!(
            Zpk::new(vec![], vec![c(0.99, 0.0)], 1.0, d)
                .unwrap()
                .is_stable()
        );
        assert!(
            !Zpk::new(vec![], vec![c(1.0, 0.0)], 1.0, d)
                .unwrap()
                .is_stable()
        );
    }
}
