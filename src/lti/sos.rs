//! Second-order sections: the numerically robust realization of a transfer function, and the
//! discrete filter that runs one.
//!
//! A row is `[b0, b1, b2, a0, a1, a2]`.
//! - Discrete (scipy's convention): `(b0 + b1 z⁻¹ + b2 z⁻²) / (a0 + a1 z⁻¹ + a2 z⁻²)`, a0 = 1.
//!   A first-order section is `[b0, b1, 0, 1, a1, 0]`.
//! - Continuous: `(b0 s² + b1 s + b2) / (a0 s² + a1 s + a2)`; a first-order section is
//!   `[0, b1, b2, 0, a1, a2]`.
//!
//! The overall gain is folded into the first row. [`crate::lti::SosFilter`] runs a discrete
//! cascade.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lti::poly;
use crate::lti::zpk::{Domain, Zpk};

/// A cascade of second-order sections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sos {
    pub sections: Vec<[f64; 6]>,
    pub domain: Domain,
}

impl Sos {
    /// Realizes a zpk as sections: complex pairs stay together, real poles are paired with
    /// their neighbours, and each section takes the zeros nearest its poles.
    pub fn from_zpk(h: &Zpk) -> Sos {
        // Each section takes the zeros nearest its poles, in the grouping's order (which sets
        // the conditioning of the state space). If that strands a conjugate pair of zeros on
        // the lone real pole of an odd count, the lone pole chooses first instead (it can only
        // take a real zero).
        let pole_groups = group_roots(&h.poles);
        let assign = |lone_first: bool| {
            let mut order: Vec<usize> = (0..pole_groups.len()).collect();
            if lone_first {
                order.sort_by_key(|&i| pole_groups[i].len());
            }
            let mut zeros: Vec<Complex64> = h.zeros.clone();
            let mut picked_for = vec![Vec::new(); pole_groups.len()];
            for &i in &order {
                let want = pole_groups[i].len().min(zeros.len());
                picked_for[i] = take_nearest(&mut zeros, &pole_groups[i], want);
            }
            (picked_for, zeros)
        };
        let (mut picked_for, mut zeros) = assign(false);
        if !zeros.is_empty() && h.zeros.len() <= h.poles.len() {
            (picked_for, zeros) = assign(true);
        }
        let mut sections: Vec<[f64; 6]> = pole_groups
            .iter()
            .zip(&picked_for)
            .map(|(poles, picked)| section_row(picked, poles, h.domain))
            .collect();
        // Zeros left over (an improper system): zero-only sections.
        for zs in group_roots(&zeros) {
            sections.push(section_row(&zs, &[], h.domain));
        }
        if sections.is_empty() {
            sections.push(section_row(&[], &[], h.domain));
        }
        for c in &mut sections[0][..3] {
            *c *= h.gain;
        }
        Sos {
            sections,
            domain: h.domain,
        }
    }

    /// Converts back to zeros/poles/gain by factoring each section.
    pub fn to_zpk(&self) -> Result<Zpk> {
        let mut zeros = Vec::new();
        let mut poles = Vec::new();
        let mut gain = 1.0;
        for r in &self.sections {
            let (b, a) = (&r[..3], &r[3..]);
            // Both forms read as polynomials of the same nominal degree 2 (in z, after
            // multiplying a z⁻¹ row by z²; in s as written), so roots come straight out.
            let (nb, na) = (b.to_vec(), a.to_vec());
            let nb_t = poly::trim_leading(&nb, 0.0);
            let na_t = poly::trim_leading(&na, 0.0);
            if na_t.is_empty() {
                return Err(Error::param(
                    "sos denominator",
                    format!("{a:?}"),
                    "a non-zero polynomial",
                ));
            }
            if nb_t.is_empty() {
                return Ok(Zpk::gain_only(0.0, self.domain));
            }
            gain *= nb_t[0] / na_t[0];
            zeros.extend(poly::roots(nb_t));
            poles.extend(poly::roots(na_t));
        }
        cancel_origin(&mut zeros, &mut poles);
        Zpk::new(zeros, poles, gain, self.domain)
    }

    /// Frequency response at `w` rad/s.
    pub fn freq_response(&self, w: f64) -> Complex64 {
        let x = self.domain.point(w);
        self.eval(x)
    }

    /// Evaluates the cascade at a complex point (s, or z).
    pub fn eval(&self, x: Complex64) -> Complex64 {
        let one = Complex64::new(1.0, 0.0);
        self.sections
            .iter()
            .map(|r| match self.domain {
                Domain::Discrete { .. } => {
                    let q = one / x;
                    (r[0] + q * (r[1] + q * r[2])) / (r[3] + q * (r[4] + q * r[5]))
                }
                Domain::Continuous => {
                    (x * (x * r[0] + r[1]) + r[2]) / (x * (x * r[3] + r[4]) + r[5])
                }
            })
            .product()
    }

    /// Number of sections.
    pub fn len(&self) -> usize {
        self.sections.len()
    }

    /// Whether there are no sections.
    pub fn is_empty(&self) -> bool {
        self.sections.is_empty()
    }
}

/// Groups roots into section-sized sets: each conjugate pair together, real roots in sorted
/// neighbouring pairs (a lone real root last).
fn group_roots(roots: &[Complex64]) -> Vec<Vec<Complex64>> {
    let tol = |z: &Complex64| 1e-9 * (1.0 + z.norm());
    let mut reals: Vec<f64> = roots
        .iter()
        .filter(|z| z.im.abs() <= tol(z))
        .map(|z| z.re)
        .collect();
    let mut upper: Vec<Complex64> = roots.iter().filter(|z| z.im > tol(z)).copied().collect();
    reals.sort_by(|a, b| a.total_cmp(b));
    upper.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    let mut groups: Vec<Vec<Complex64>> = upper.into_iter().map(|z| vec![z, z.conj()]).collect();
    for pair in reals.chunks(2) {
        groups.push(pair.iter().map(|&r| Complex64::new(r, 0.0)).collect());
    }
    groups
}

/// Removes from `zeros` the `n` zeros nearest to `poles` (a conjugate pair counts as one pick
/// when both members fit), keeping the remaining zeros' conjugate pairing intact.
fn take_nearest(zeros: &mut Vec<Complex64>, poles: &[Complex64], n: usize) -> Vec<Complex64> {
    let mut picked = Vec::new();
    let tol = |z: &Complex64| 1e-9 * (1.0 + z.norm());
    while picked.len() < n && !zeros.is_empty() {
        let dist = |z: &Complex64| {
            poles
                .iter()
                .map(|p| (z - p).norm())
                .fold(f64::INFINITY, f64::min)
        };
        let room = n - picked.len();
        // Candidates: real zeros always; complex zeros (upper member) only with room for two.
        let best = zeros
            .iter()
            .enumerate()
            .filter(|(_, z)| z.im.abs() <= tol(z) || (z.im > 0.0 && room >= 2))
            .min_by(|a, b| dist(a.1).total_cmp(&dist(b.1)))
            .map(|(i, _)| i);
        let Some(i) = best else { break };
        let z = zeros.swap_remove(i);
        if z.im.abs() > tol(&z) {
            if let Some(j) = zeros
                .iter()
                .position(|w| (w - z.conj()).norm() <= tol(&z) * 10.0)
            {
                zeros.swap_remove(j);
            }
            picked.push(z);
            picked.push(z.conj());
        } else {
            picked.push(Complex64::new(z.re, 0.0));
        }
    }
    picked
}

/// One section row from at most two zeros and two poles.
fn section_row(zeros: &[Complex64], poles: &[Complex64], domain: Domain) -> [f64; 6] {
    let b = poly::from_roots(zeros);
    let a = poly::from_roots(poles);
    let mut row = [0.0; 6];
    match domain {
        Domain::Continuous => {
            // Right-aligned: coefficients of s², s, 1.
            for (k, c) in b.iter().rev().enumerate() {
                row[2 - k] = *c;
            }
            for (k, c) in a.iter().rev().enumerate() {
                row[5 - k] = *c;
            }
        }
        Domain::Discrete { .. } => {
            // Multiply by z^-deg(D) (or z^-deg(N) if larger): left-aligned in powers of z⁻¹.
            let d = a.len().max(b.len());
            let shift_b = d - b.len();
            let shift_a = d - a.len();
            for (k, c) in b.iter().enumerate() {
                row[shift_b + k] = *c;
            }
            for (k, c) in a.iter().enumerate() {
                row[3 + shift_a + k] = *c;
            }
        }
    }
    row
}

/// Cancels pairs of exact roots at the origin that appear in both sets.
fn cancel_origin(zeros: &mut Vec<Complex64>, poles: &mut Vec<Complex64>) {
    loop {
        let zi = zeros.iter().position(|z| z.norm() == 0.0);
        let pi = poles.iter().position(|p| p.norm() == 0.0);
        match (zi, pi) {
            (Some(i), Some(j)) => {
                zeros.swap_remove(i);
                poles.swap_remove(j);
            }
            _ => break,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lti::SosFilter;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn sos_matches_zpk_continuous_and_discrete() {
        let zc = Zpk::new(
            vec![c(-0.5, 0.0), c(-3.0, 4.0), c(-3.0, -4.0)],
            vec![
                c(-1.0, 0.0),
                c(-2.0, 0.0),
                c(-1.0, 10.0),
                c(-1.0, -10.0),
                c(-50.0, 0.0),
            ],
            7.0,
            Domain::Continuous,
        )
        .unwrap();
        let zd = Zpk::new(
            vec![c(-1.0, 0.0), c(0.5, 0.3), c(0.5, -0.3)],
            vec![c(0.9, 0.0), c(0.2, 0.0), c(0.7, 0.6), c(0.7, -0.6)],
            0.3,
            Domain::Discrete { ts: 1e-3 },
        )
        .unwrap();
        for h in [zc, zd] {
            let sos = h.to_sos();
            assert_eq!(sos.len(), h.poles.len().div_ceil(2));
            for w in [0.0, 1.0, 7.0, 100.0, 2000.0] {
                let (a, b) = (h.freq_response(w), sos.freq_response(w));
                assert!((a - b).norm() <= 1e-12 * a.norm(), "w={w}: {a} vs {b}");
            }
            let back = sos.to_zpk().unwrap();
            assert_eq!(back.poles.len(), h.poles.len());
            assert_eq!(back.zeros.len(), h.zeros.len());
            assert!((back.freq_response(3.0) - h.freq_response(3.0)).norm() < 1e-10);
        }
    }

    #[test]
    fn odd_pole_count_keeps_every_section_proper() {
        // Five poles at the origin (an FIR), the real zero nearest them: every
        // section must stay causal (a0 = 1), none zero-only.
        let zeros = vec![
            c(0.5, 0.5),
            c(0.5, -0.5),
            c(-0.6, 0.4),
            c(-0.6, -0.4),
            c(0.1, 0.0),
        ];
        let h = Zpk::new(
            zeros,
            vec![c(0.0, 0.0); 5],
            2.0,
            Domain::Discrete { ts: 1e-3 },
        )
        .unwrap();
        let sos = h.to_sos();
        assert_eq!(sos.len(), 3);
        assert!(
            sos.sections.iter().all(|r| r[3] == 1.0),
            "{:?}",
            sos.sections
        );
        assert!(SosFilter::new(&sos).is_ok());
        assert!((sos.freq_response(100.0) - h.freq_response(100.0)).norm() < 1e-12);
    }

    #[test]
    fn filter_impulse_response_matches_recursion() {
        // H(z) = 0.5 / (1 - 0.8 z^-1): impulse response 0.5 · 0.8^n.
        let h = Zpk::new(
            vec![c(0.0, 0.0)],
            vec![c(0.8, 0.0)],
            0.5,
            Domain::Discrete { ts: 1e-3 },
        )
        .unwrap();
        let mut f = SosFilter::new(&h.to_sos()).unwrap();
        for n in 0..20 {
            let y = f.process(if n == 0 { 1.0 } else { 0.0 });
            assert!((y - 0.5 * 0.8f64.powi(n)).abs() < 1e-15);
        }
        assert!(SosFilter::new(&Zpk::gain_only(1.0, Domain::Continuous).to_sos()).is_err());
    }
}
