//! Real polynomials: evaluation, products, expansion from roots and root finding.
//!
//! Coefficients are stored in descending powers (`c[0]` multiplies the highest power), as in
//! MATLAB and python-control. Roots come from the eigenvalues of the companion matrix.

use nalgebra::DMatrix;
use num_complex::Complex64;

/// Evaluates a real polynomial (descending powers) at a complex point by Horner's rule.
pub fn eval(coeffs: &[f64], x: Complex64) -> Complex64 {
    coeffs
        .iter()
        .fold(Complex64::new(0.0, 0.0), |acc, &c| acc * x + c)
}

/// Product of two polynomials (descending powers).
pub fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Sum of two polynomials (descending powers, so they are aligned at the constant term).
pub fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    let mut out = vec![0.0; n];
    for (k, x) in a.iter().rev().enumerate() {
        out[n - 1 - k] += x;
    }
    for (k, x) in b.iter().rev().enumerate() {
        out[n - 1 - k] += x;
    }
    out
}

/// Monic polynomial with the given roots (descending powers). Complex roots are expected in
/// conjugate pairs; the imaginary residue of the expansion is dropped.
pub fn from_roots(roots: &[Complex64]) -> Vec<f64> {
    let mut c = vec![Complex64::new(1.0, 0.0)];
    for &r in roots {
        let mut next = vec![Complex64::new(0.0, 0.0); c.len() + 1];
        for (i, &ci) in c.iter().enumerate() {
            next[i] += ci;
            next[i + 1] -= ci * r;
        }
        c = next;
    }
    c.into_iter().map(|z| z.re).collect()
}

/// Strips leading (highest-power) coefficients whose magnitude is at most `tol` times the
/// largest coefficient.
pub fn trim_leading(coeffs: &[f64], tol: f64) -> &[f64] {
    let max = coeffs.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    let first = coeffs
        .iter()
        .position(|c| c.abs() > tol * max)
        .unwrap_or(coeffs.len());
    &coeffs[first..]
}

/// Roots of a real polynomial (descending powers). Leading zeros are ignored; a constant has no
/// roots. Uses the eigenvalues of the companion matrix (balanced by nalgebra's Schur solver).
pub fn roots(coeffs: &[f64]) -> Vec<Complex64> {
    let c = trim_leading(coeffs, 0.0);
    if c.len() < 2 {
        return Vec::new();
    }
    // Roots at the origin are exact: strip trailing zeros first.
    let trailing = c.iter().rev().take_while(|&&x| x == 0.0).count();
    let c = &c[..c.len() - trailing];
    let mut out = vec![Complex64::new(0.0, 0.0); trailing];
    let n = c.len() - 1;
    if n == 0 {
        return out;
    }
    if n == 1 {
        out.push(Complex64::new(-c[1] / c[0], 0.0));
        return out;
    }
    let mut m = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        m[(0, j)] = -c[j + 1] / c[0];
    }
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    out.extend(m.complex_eigenvalues().iter().copied());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_of_known_polynomials() {
        // (s+1)(s+2)(s^2+2s+5): roots -1, -2, -1±2j
        let p = mul(&mul(&[1.0, 1.0], &[1.0, 2.0]), &[1.0, 2.0, 5.0]);
        let r = roots(&p);
        assert_eq!(r.len(), 4);
        let want = [
            Complex64::new(-2.0, 0.0),
            Complex64::new(-1.0, -2.0),
            Complex64::new(-1.0, 0.0),
            Complex64::new(-1.0, 2.0),
        ];
        for b in want {
            let nearest = r
                .iter()
                .map(|a| (a - b).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(nearest < 1e-10, "{b} not among {r:?}");
        }
        assert_eq!(from_roots(&r).len(), 5);
        for (a, b) in from_roots(&r).iter().zip(p.iter()) {
            assert!((a - b).abs() < 1e-9);
        }
        assert_eq!(roots(&[0.0, 3.0, 0.0]), vec![Complex64::new(0.0, 0.0)]);
    }

    #[test]
    fn horner_matches_expansion() {
        let p = [2.0, -3.0, 0.5];
        let x = Complex64::new(0.3, -1.2);
        assert!((eval(&p, x) - (2.0 * x * x - 3.0 * x + 0.5)).norm() < 1e-14);
    }
}
