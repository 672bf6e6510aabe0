//! Connections of transfer functions held as zeros/poles/gain: series, parallel and feedback
//! (python-control's names and sign convention), computed without expanding polynomials.
//!
//! Method and accuracy:
//! - `series` concatenates roots: exact.
//! - `feedback(G, C)`: the closed-loop zeros are exactly zeros(G) ∪ poles(C); the closed-loop
//!   poles are the eigenvalues of the closed-loop state matrix built from the SOS-cascade
//!   realizations of G and C (nalgebra's real Schur solver, backward stable: each pole is
//!   perturbed by about ε·‖A_cl‖·cond(pole)). Expanding D_G·D_C ∓ N_G·N_C into coefficients and
//!   taking roots would instead amplify rounding by the coefficients' dynamic range, which grows
//!   geometrically with the order.
//! - `parallel(A, B)`: poles are exactly poles(A) ∪ poles(B); the zeros are the invariant zeros
//!   of the parallel state-space realization, found as the eigenvalues of its zero dynamics
//!   (normal form: the null space of [C; CA; …; CA^{r−1}] restricted by the output-zeroing
//!   feedback), r being the relative degree found from the Markov parameters C A^k B.
//!
//! The result is not minimal: a pole shared by both parallel branches reappears as a zero.
//! [`minreal`] cancels pole/zero pairs closer than a tolerance.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lti::ss::StateSpace;
use crate::lti::zpk::{Domain, Zpk};

/// Sign of the feedback path: python-control's `sign = -1` (negative, the default) or `+1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedbackSign {
    /// u = r − C·y: closed loop G / (1 + G C).
    #[default]
    Negative,
    /// u = r + C·y: closed loop G / (1 − G C).
    Positive,
}

impl FeedbackSign {
    /// The sign as a number (−1 or +1).
    pub fn value(self) -> f64 {
        match self {
            FeedbackSign::Negative => -1.0,
            FeedbackSign::Positive => 1.0,
        }
    }
}

/// Series connection `a · b` (same domain required). Exact: the roots are concatenated.
pub fn series(a: &Zpk, b: &Zpk) -> Result<Zpk> {
    a.series(b)
}

/// Parallel connection `a + b` (same domain required).
///
/// Poles are the union of both sets (exact); zeros are the invariant zeros of the parallel
/// realization (see the module notes). Both systems must be proper.
pub fn parallel(a: &Zpk, b: &Zpk) -> Result<Zpk> {
    a.same_domain(b)?;
    // A zero branch adds nothing (and has no relative degree to find).
    if a.gain == 0.0 {
        return Ok(b.clone());
    }
    if b.gain == 0.0 {
        return Ok(a.clone());
    }
    let (sa, sb) = (realize(a, "a")?, realize(b, "b")?);
    let ss = parallel_ss(&sa, &sb);
    let mut poles = a.poles.clone();
    poles.extend_from_slice(&b.poles);
    // The leading coefficient of the sum is known structurally unless the two leading terms
    // have equal degree and cancel; the Markov parameters handle every case uniformly.
    let (zeros, gain) = invariant_zeros(&ss)?;
    let poles_n = poles.len();
    if zeros.len() > poles_n {
        return Err(Error::numerical(
            "parallel connection",
            "more zeros than poles (improper result)",
        ));
    }
    Zpk::new(tidy_conjugates(zeros), poles, gain, a.domain)
}

/// Feedback connection (python-control's `feedback(sys1, sys2, sign)`):
/// `plant / (1 − sign · plant · controller)`, so the default [`FeedbackSign::Negative`] gives
/// `G / (1 + G C)`. For the unity loop `L / (1 + L)` pass a unit gain as `controller`.
///
/// Both systems must be proper, and the loop must be well posed (1 − sign·G(∞)C(∞) ≠ 0).
pub fn feedback(plant: &Zpk, controller: &Zpk, sign: FeedbackSign) -> Result<Zpk> {
    plant.same_domain(controller)?;
    let g = realize(plant, "plant")?;
    let c = realize(controller, "controller")?;
    let sgn = sign.value();
    let e = 1.0 - sgn * g.d * c.d;
    let scale = 1.0 + (g.d * c.d).abs();
    if e.abs() <= 1e-12 * scale {
        return Err(Error::param(
            "feedback loop",
            format!("1 − sign·G(∞)·C(∞) = {e:e}"),
            "a well-posed loop (the direct feedthrough around the loop must not equal 1)",
        ));
    }
    let a_cl = closed_loop_a(&g, &c, sgn, e);
    let poles = eigenvalues(&a_cl)?;
    let mut zeros = plant.zeros.clone();
    zeros.extend_from_slice(&controller.poles);
    // Leading coefficient of D_G D_C − sign N_G N_C is 1 − sign·G(∞)C(∞) when the loop is
    // biproper, else 1; the numerator's is the plant gain.
    Zpk::new(zeros, tidy_conjugates(poles), plant.gain / e, plant.domain)
}

/// Cancels pole/zero pairs whose distance is at most `tol · (1 + |pole|)`, nearest pairs
/// first. The gain is unchanged (each cancelled factor is monic on both sides).
pub fn minreal(h: &Zpk, tol: f64) -> Result<Zpk> {
    crate::error::check_positive("tol", tol)?;
    let mut zeros = h.zeros.clone();
    let mut poles = Vec::with_capacity(h.poles.len());
    for &p in &h.poles {
        let nearest = zeros
            .iter()
            .enumerate()
            .map(|(i, z)| (i, (z - p).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match nearest {
            Some((i, d)) if d <= tol * (1.0 + p.norm()) => {
                zeros.swap_remove(i);
            }
            _ => poles.push(p),
        }
    }
    Zpk::new(zeros, poles, h.gain, h.domain)
}

/// State-space realization of a proper zpk, with the argument name in the error.
fn realize(h: &Zpk, name: &str) -> Result<StateSpace> {
    if h.relative_degree() < 0 {
        return Err(Error::param(
            name,
            format!("{} zeros over {} poles", h.zeros.len(), h.poles.len()),
            "a proper system (no more zeros than poles)",
        ));
    }
    StateSpace::from_zpk(h)
}

/// The parallel realization: block-diagonal A, stacked B, concatenated C, summed D.
fn parallel_ss(a: &StateSpace, b: &StateSpace) -> StateSpace {
    let (n1, n2) = (a.order(), b.order());
    let mut am = DMatrix::zeros(n1 + n2, n1 + n2);
    am.view_mut((0, 0), (n1, n1)).copy_from(&a.a);
    am.view_mut((n1, n1), (n2, n2)).copy_from(&b.a);
    let mut bv = DVector::zeros(n1 + n2);
    bv.rows_mut(0, n1).copy_from(&a.b);
    bv.rows_mut(n1, n2).copy_from(&b.b);
    let mut cv = DVector::zeros(n1 + n2);
    cv.rows_mut(0, n1).copy_from(&a.c);
    cv.rows_mut(n1, n2).copy_from(&b.c);
    StateSpace {
        a: am,
        b: bv,
        c: cv,
        d: a.d + b.d,
        domain: a.domain,
    }
}

/// Closed-loop state matrix of u₁ = r + sign·y₂, y₁ = G u₁, y₂ = C y₁ (e = 1 − sign·D_G·D_C).
fn closed_loop_a(g: &StateSpace, c: &StateSpace, sgn: f64, e: f64) -> DMatrix<f64> {
    // u₁ = (r + sign·(C_c x_c + D_c C_g x_g)) / e
    // ẋ_g = A_g x_g + B_g u₁
    // ẋ_c = A_c x_c + B_c (C_g x_g + D_g u₁)
    let (n1, n2) = (g.order(), c.order());
    let ku_g = &g.c * (sgn * c.d / e); // u₁ per x_g (as a row, stored as a column vector)
    let ku_c = &c.c * (sgn / e); // u₁ per x_c
    let mut a = DMatrix::zeros(n1 + n2, n1 + n2);
    a.view_mut((0, 0), (n1, n1))
        .copy_from(&(&g.a + &g.b * ku_g.transpose()));
    a.view_mut((0, n1), (n1, n2))
        .copy_from(&(&g.b * ku_c.transpose()));
    let y_g = &g.c + &ku_g * g.d; // y₁ per x_g
    a.view_mut((n1, 0), (n2, n1))
        .copy_from(&(&c.b * y_g.transpose()));
    a.view_mut((n1, n1), (n2, n2))
        .copy_from(&(&c.a + &c.b * (&ku_c * g.d).transpose()));
    a
}

/// Eigenvalues of a real square matrix, refusing non-finite results.
fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>> {
    if a.nrows() == 0 {
        return Ok(Vec::new());
    }
    if !a.iter().all(|v| v.is_finite()) {
        return Err(Error::numerical("eigenvalues", "non-finite matrix entry"));
    }
    let mut a = a.clone();
    balance(&mut a);
    let ev: Vec<Complex64> = a.complex_eigenvalues().iter().copied().collect();
    if ev.iter().all(|z| z.re.is_finite() && z.im.is_finite()) {
        Ok(ev)
    } else {
        Err(Error::numerical(
            "eigenvalues",
            "Schur iteration did not converge",
        ))
    }
}

/// Balances a matrix in place by a diagonal similarity with powers of two (Parlett–Reinsch,
/// as LAPACK's gebal): rows and columns of comparable norm make the Schur solver's eigenvalue
/// errors scale with the balanced norm instead of the (companion blocks') huge raw norm.
fn balance(a: &mut DMatrix<f64>) {
    let n = a.nrows();
    for _ in 0..100 {
        let mut done = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / 2.0;
            while c < g && f < 1e150 {
                f *= 2.0;
                c *= 4.0;
            }
            g = r * 2.0;
            while c > g && f > 1e-150 {
                f /= 2.0;
                c /= 4.0;
            }
            if (c + r) / f < 0.95 * s {
                done = false;
                for j in 0..n {
                    a[(i, j)] /= f;
                    a[(j, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
}

/// Invariant zeros and high-frequency gain of a SISO state space (its transfer function is
/// `gain · Π(x − zᵢ) / det(xI − A)`).
pub(crate) fn invariant_zeros(ss: &StateSpace) -> Result<(Vec<Complex64>, f64)> {
    let n = ss.order();
    let scale = ss.d.abs().max(markov_scale(ss));
    if ss.d != 0.0 && ss.d.abs() > 1e-13 * scale {
        // Biproper: the zeros are the eigenvalues of A − B C / D.
        let az = &ss.a - &ss.b * ss.c.transpose() / ss.d;
        return Ok((eigenvalues(&az)?, ss.d));
    }
    // Relative degree r: the first non-negligible Markov parameter C A^{r−1} B.
    let a_norm = ss.a.norm().max(f64::MIN_POSITIVE);
    let bc = ss.b.norm() * ss.c.norm();
    let mut rows: Vec<DVector<f64>> = Vec::new(); // (C A^k)ᵀ
    let mut cak = ss.c.clone();
    for k in 0..n {
        let m = cak.dot(&ss.b);
        rows.push(cak.clone());
        let tol = 1e-11 * bc * a_norm.powi(k as i32) * (n as f64);
        if m.abs() > tol {
            let r = k + 1;
            if r == n {
                return Ok((Vec::new(), m));
            }
            // Output-zeroing feedback u = −(C A^{r−1} B)⁻¹ C A^r x.
            let car = ss.a.transpose() * &cak; // (C A^r)ᵀ
            let az = &ss.a - &ss.b * car.transpose() / m;
            let v = null_space(&rows, n)?;
            let m_z = v.transpose() * az * &v;
            return Ok((eigenvalues(&m_z)?, m));
        }
        cak = ss.a.transpose() * &cak;
    }
    // Every Markov parameter vanished: the transfer function is zero.
    Ok((Vec::new(), 0.0))
}

/// Largest plausible magnitude of the Markov parameters, for the feedthrough test.
fn markov_scale(ss: &StateSpace) -> f64 {
    ss.b.norm() * ss.c.norm() / ss.a.norm().max(1.0)
}

/// Orthonormal basis of the null space of the rows given (as column vectors), n − rows.len()
/// columns, from the SVD of the zero-padded square matrix.
fn null_space(rows: &[DVector<f64>], n: usize) -> Result<DMatrix<f64>> {
    let r = rows.len();
    let mut m = DMatrix::zeros(n, n);
    for (i, row) in rows.iter().enumerate() {
        m.row_mut(i).copy_from(&row.transpose());
    }
    let svd = m.svd(false, true);
    let v_t = svd
        .v_t
        .ok_or_else(|| Error::numerical("null space", "SVD gave no right vectors"))?;
    // Columns of V for the n − r smallest singular values.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]));
    let cols: Vec<DVector<f64>> = order[..n - r]
        .iter()
        .map(|&i| v_t.row(i).transpose())
        .collect();
    Ok(DMatrix::from_columns(&cols))
}

/// Makes near-conjugate eigenvalues exact conjugates and near-real ones real, so the roots
/// describe a real-coefficient transfer function exactly.
pub(crate) fn tidy_conjugates(roots: Vec<Complex64>) -> Vec<Complex64> {
    let tol = |z: &Complex64| 1e-10 * (1.0 + z.norm());
    let mut out = Vec::with_capacity(roots.len());
    let mut rest = roots;
    while let Some(z) = rest.pop() {
        if z.im.abs() <= tol(&z) {
            out.push(Complex64::new(z.re, 0.0));
            continue;
        }
        let partner = rest
            .iter()
            .enumerate()
            .map(|(i, w)| (i, (w - z.conj()).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match partner {
            Some((i, d)) if d <= 1e-6 * (1.0 + z.norm()) => {
                let w = rest.swap_remove(i);
                let m = (z + w.conj()) / 2.0;
                out.push(m);
                out.push(m.conj());
            }
            // No partner (should not happen for a real matrix): keep it as computed.
            _ => out.push(z),
        }
    }
    out
}

/// The unit gain in a domain, for unity feedback `feedback(L, &unity(d), …)`.
pub fn unity(domain: Domain) -> Zpk {
    Zpk::gain_only(1.0, domain)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn unity_feedback_of_integrator_lag() {
        // K/(s(s+1)) under unity feedback: K/(s² + s + K), poles −1/2 ± j√(K − 1/4).
        let k = 4.0;
        let l = Zpk::new(
            vec![],
            vec![c(0.0, 0.0), c(-1.0, 0.0)],
            k,
            Domain::Continuous,
        )
        .unwrap();
        let t = feedback(&l, &unity(Domain::Continuous), FeedbackSign::Negative).unwrap();
        let wd = (k - 0.25f64).sqrt();
        assert_eq!(t.poles.len(), 2);
        for p in [c(-0.5, wd), c(-0.5, -wd)] {
            let d = t
                .poles
                .iter()
                .map(|q| (q - p).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(d < 1e-13, "{p} not in {:?}", t.poles);
        }
        assert!((t.gain - k).abs() < 1e-14 && t.zeros.is_empty());
    }
}
