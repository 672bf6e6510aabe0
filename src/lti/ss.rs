//! Single-input single-output state-space models `ẋ = Ax + Bu, y = Cx + Du` (or the discrete
//! recurrence), built from second-order sections so that wide-band realizations stay well
//! conditioned.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::error::{Error, Result};
use crate::lti::sos::Sos;
use crate::lti::zpk::{Domain, Zpk};

/// A SISO state-space model.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DVector<f64>,
    pub c: DVector<f64>,
    pub d: f64,
    pub domain: Domain,
}

impl StateSpace {
    /// A static gain (no states).
    pub fn gain(d: f64, domain: Domain) -> Self {
        Self {
            a: DMatrix::zeros(0, 0),
            b: DVector::zeros(0),
            c: DVector::zeros(0),
            d,
            domain,
        }
    }

    /// Number of states.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Realization of a zpk through its second-order sections (each in controllable canonical
    /// form, cascaded). Improper systems have no state-space form and are refused.
    pub fn from_zpk(h: &Zpk) -> Result<Self> {
        Self::from_sos(&h.to_sos())
    }

    /// Realization of a continuous or discrete SOS cascade.
    pub fn from_sos(sos: &Sos) -> Result<Self> {
        let mut acc = StateSpace::gain(1.0, sos.domain);
        for row in &sos.sections {
            acc = acc.series(&section_ss(row, sos.domain)?);
        }
        Ok(acc)
    }

    /// Series connection: `other` after `self` (y = other(self(u))).
    pub fn series(&self, other: &StateSpace) -> StateSpace {
        let (n1, n2) = (self.order(), other.order());
        let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
        a.view_mut((0, 0), (n1, n1)).copy_from(&self.a);
        a.view_mut((n1, n1), (n2, n2)).copy_from(&other.a);
        a.view_mut((n1, 0), (n2, n1))
            .copy_from(&(&other.b * self.c.transpose()));
        let mut b = DVector::zeros(n1 + n2);
        b.rows_mut(0, n1).copy_from(&self.b);
        b.rows_mut(n1, n2).copy_from(&(&other.b * self.d));
        let mut c = DVector::zeros(n1 + n2);
        c.rows_mut(0, n1).copy_from(&(&self.c * other.d));
        c.rows_mut(n1, n2).copy_from(&other.c);
        StateSpace {
            a,
            b,
            c,
            d: self.d * other.d,
            domain: self.domain,
        }
    }

    /// Evaluates the transfer function C (xI − A)⁻¹ B + D at a complex point.
    pub fn eval(&self, x: Complex64) -> Result<Complex64> {
        let n = self.order();
        if n == 0 {
            return Ok(Complex64::new(self.d, 0.0));
        }
        let m = DMatrix::<Complex64>::from_fn(n, n, |i, j| {
            let diag = if i == j { x } else { Complex64::new(0.0, 0.0) };
            diag - Complex64::new(self.a[(i, j)], 0.0)
        });
        let rhs = DVector::<Complex64>::from_fn(n, |i, _| Complex64::new(self.b[i], 0.0));
        let sol = m
            .lu()
            .solve(&rhs)
            .ok_or_else(|| Error::numerical("state-space evaluation", format!("{x} is a pole")))?;
        let y: Complex64 = sol.iter().zip(self.c.iter()).map(|(s, &c)| s * c).sum();
        Ok(y + self.d)
    }

    /// Frequency response at `w` rad/s.
    pub fn freq_response(&self, w: f64) -> Result<Complex64> {
        self.eval(self.domain.point(w))
    }

    /// Exact zero-order-hold discretization: Ad = e^{AT}, Bd = ∫₀ᵀ e^{Aτ} dτ B, from the
    /// matrix exponential of the augmented matrix [[A, B], [0, 0]]·T.
    pub fn zoh(&self, ts: f64) -> Result<StateSpace> {
        crate::error::check_positive("ts", ts)?;
        if self.domain != Domain::Continuous {
            return Err(Error::param("domain", "discrete", "a continuous system"));
        }
        let n = self.order();
        let mut m = DMatrix::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(&(&self.a * ts));
        m.view_mut((0, n), (n, 1)).copy_from(&(&self.b * ts));
        let e = m.exp();
        if !e.iter().all(|v| v.is_finite()) {
            return Err(Error::numerical(
                "ZOH discretization",
                "matrix exponential overflowed",
            ));
        }
        Ok(StateSpace {
            a: e.view((0, 0), (n, n)).into_owned(),
            b: e.view((0, n), (n, 1)).column(0).into_owned(),
            c: self.c.clone(),
            d: self.d,
            domain: Domain::Discrete { ts },
        })
    }
}

/// Controllable canonical form of one SOS row.
fn section_ss(r: &[f64; 6], domain: Domain) -> Result<StateSpace> {
    // Bring both domains to "b(x)/a(x)" in descending powers of x (s, or z for z⁻¹ rows).
    let (mut b, mut a) = ([r[0], r[1], r[2]], [r[3], r[4], r[5]]);
    // A first-order z⁻¹ row [b0, b1, 0, 1, a1, 0] read in z is z(b0 z + b1) / z(z + a1):
    // cancel the common z so the realization is minimal (no spurious state at z = 0).
    while domain != Domain::Continuous && a[2] == 0.0 && b[2] == 0.0 && a[..2] != [0.0, 0.0] {
        a = [0.0, a[0], a[1]];
        b = [0.0, b[0], b[1]];
    }
    let lead = |p: &[f64; 3]| p.iter().position(|&c| c != 0.0);
    let (Some(la), lb) = (lead(&a), lead(&b)) else {
        return Err(Error::param(
            "sos row",
            format!("{r:?}"),
            "a non-zero denominator",
        ));
    };
    let lb = lb.unwrap_or(3);
    if lb < la {
        return Err(Error::param(
            "sos row",
            format!("{r:?}"),
            "a proper section (numerator degree ≤ denominator degree)",
        ));
    }
    let a0 = a[la];
    let an: Vec<f64> = a[la..].iter().map(|c| c / a0).collect();
    let bn: Vec<f64> = b[la..].iter().map(|c| c / a0).collect();
    let d = bn[0];
    let n = an.len() - 1;
    if n == 0 {
        return Ok(StateSpace::gain(d, domain));
    }
    let mut am = DMatrix::zeros(n, n);
    for j in 0..n {
        am[(0, j)] = -an[j + 1];
    }
    for i in 1..n {
        am[(i, i - 1)] = 1.0;
    }
    let mut bv = DVector::zeros(n);
    bv[0] = 1.0;
    let cv = DVector::from_fn(n, |j, _| bn[j + 1] - d * an[j + 1]);
    Ok(StateSpace {
        a: am,
        b: bv,
        c: cv,
        d,
        domain,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ss_from_zpk_matches_response() {
        let c = Complex64::new;
        let h = Zpk::new(
            vec![c(-2.0, 0.0)],
            vec![c(-1.0, 3.0), c(-1.0, -3.0), c(-10.0, 0.0)],
            5.0,
            Domain::Continuous,
        )
        .unwrap();
        let ss = StateSpace::from_zpk(&h).unwrap();
        assert_eq!(ss.order(), 3);
        for w in [0.0, 0.5, 3.0, 30.0] {
            assert!((ss.freq_response(w).unwrap() - h.freq_response(w)).norm() < 1e-12);
        }
    }

    #[test]
    fn zoh_of_first_order_lag_is_exact() {
        // 1/(s+a): Ad = e^{-aT}, Bd = (1 - e^{-aT})/a.
        let c = Complex64::new;
        let h = Zpk::new(vec![], vec![c(-4.0, 0.0)], 1.0, Domain::Continuous).unwrap();
        let d = StateSpace::from_zpk(&h).unwrap().zoh(0.01).unwrap();
        let e = (-0.04f64).exp();
        assert!((d.a[(0, 0)] - e).abs() < 1e-15);
        assert!((d.b[0] * d.c[0] - (1.0 - e) / 4.0).abs() < 1e-15);
    }
}
