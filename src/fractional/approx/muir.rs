//! Muir's recursive Tustin approximation (thesis 3.63–3.66):
//! `s^α ≈ (2/T)^α A_n(z⁻¹, α) / A_n(z⁻¹, −α)`, with
//! `A_n(z⁻¹, α) = A_{n−1}(z⁻¹, α) − c_n z⁻ⁿ A_{n−1}(z, α)`, `c_n = α/n` (n odd), 0 (n even).

use crate::error::Result;
use crate::lti::{Domain, Zpk, poly};

/// Coefficients of A_n(z⁻¹, α) in ascending powers of z⁻¹.
pub fn muir_polynomial(alpha: f64, n: usize) -> Vec<f64> {
    let mut a = vec![1.0];
    for k in 1..=n {
        let c = if k % 2 == 1 { alpha / k as f64 } else { 0.0 };
        let prev = a.clone();
        a.push(0.0);
        // z^-k A_{k-1}(z): coefficient of z^-j is prev[k - j], for j = 1..=k.
        for (j, aj) in a.iter_mut().enumerate().skip(1) {
            *aj -= c * prev.get(k - j).copied().unwrap_or(0.0);
        }
    }
    a
}

/// The Muir realization of s^α of degree `n` at sample period `ts`, as a discrete zpk.
pub fn muir(alpha: f64, n: usize, ts: f64) -> Result<Zpk> {
    let num = muir_polynomial(alpha, n);
    let den = muir_polynomial(-alpha, n);
    // Ascending in z⁻¹ equals descending in z (after multiplying by zⁿ).
    let gain = (2.0 / ts).powf(alpha) * num[0] / den[0];
    Zpk::new(
        poly::roots(&num),
        poly::roots(&den),
        gain,
        Domain::Discrete { ts },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_orders_by_hand() {
        // A_1 = 1 − α z⁻¹; A_2 = A_1 (c_2 = 0); A_3 = 1 − α z⁻¹ + (α²/3) z⁻² − (α/3) z⁻³.
        let a = 0.5;
        assert_eq!(muir_polynomial(a, 1), vec![1.0, -a]);
        assert_eq!(muir_polynomial(a, 2), vec![1.0, -a, 0.0]);
        let p3 = muir_polynomial(a, 3);
        let want = [1.0, -a, a * a / 3.0, -a / 3.0];
        for (x, y) in p3.iter().zip(want) {
            assert!((x - y).abs() < 1e-15, "{p3:?}");
        }
    }

    #[test]
    fn alpha_one_is_tustin_differentiator() {
        // α = 1, n = 1: (2/T)(1 − z⁻¹)/(1 + z⁻¹), exactly Tustin's s.
        let h = muir(1.0, 1, 1e-3).unwrap();
        let w = 50.0;
        let z = crate::lti::Domain::Discrete { ts: 1e-3 }.point(w);
        let tustin = (z - 1.0) / (z + 1.0) * 2000.0;
        assert!((h.freq_response(w) - tustin).norm() < 1e-9 * tustin.norm());
    }
}
