//! The exact integer part `s^n` (n = −2 … 1) that the band-limited methods split off when
//! |α| > 1 (or, for the refined Oustaloup filter, whenever α is not in [0, 1)).
//!
//! Continuous: n zeros (n > 0) or |n| poles (n < 0) at s = 0. Discrete: the integer part is
//! discretized by the same rule as the fractional part wherever that rule can take it:
//! Tustin and prewarped Tustin map `s` to `c (z − 1)/(z + 1)`; ZOH maps `1/s` to its exact
//! ZOH equivalent `T/(z − 1)`; matched maps `1/s` to `(T/2)(z + 1)/(z − 1)` (pole z = e^{0·T} = 1,
//! the zero at infinity to z = −1, the gain matched at low frequency). ZOH and matched cannot
//! take the improper `s`, so it becomes the backward difference `(z − 1)/(T z)`, the causal
//! differentiator with the same pole/zero at z = 1.

use num_complex::Complex64;

use crate::error::Result;
use crate::lti::{Discretization, Domain, Zpk, discretize};

/// `s^n` as a continuous zpk (roots at the origin).
pub fn integer_power(n: i32) -> Zpk {
    let origin = vec![Complex64::new(0.0, 0.0); n.unsigned_abs() as usize];
    let (zeros, poles) = if n >= 0 {
        (origin, Vec::new())
    } else {
        (Vec::new(), origin)
    };
    Zpk {
        zeros,
        poles,
        gain: 1.0,
        domain: Domain::Continuous,
    }
}

/// `s^n` discretized at `ts` by `rule` (see the module doc for the per-rule maps).
pub fn integer_power_discrete(n: i32, ts: f64, rule: Discretization) -> Result<Zpk> {
    let one = Zpk::gain_only(1.0, Domain::Discrete { ts });
    let mut out = one.clone();
    let unit = match (n >= 0, rule) {
        (_, Discretization::Tustin | Discretization::TustinPrewarp { .. }) | (false, _) => {
            discretize(&integer_power(n.signum()), ts, rule)?
        }
        (true, _) => Zpk::new(
            vec![Complex64::new(1.0, 0.0)],
            vec![Complex64::new(0.0, 0.0)],
            1.0 / ts,
            Domain::Discrete { ts },
        )?,
    };
    for _ in 0..n.unsigned_abs() {
        out = out.series(&unit)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_parts_per_rule() {
        let ts = 1e-3;
        let w = 2.0 * std::f64::consts::PI * 5.0;
        let z = Domain::Discrete { ts }.point(w);
        // Tustin integrator (T/2)(z+1)/(z−1).
        let h = integer_power_discrete(-1, ts, Discretization::Tustin).unwrap();
        let want = (z + 1.0) / (z - 1.0) * (ts / 2.0);
        assert!((h.freq_response(w) - want).norm() < 1e-12 * want.norm());
        // ZOH integrator T/(z−1).
        let h = integer_power_discrete(-1, ts, Discretization::Zoh).unwrap();
        let want = ts / (z - 1.0);
        assert!((h.freq_response(w) - want).norm() < 1e-9 * want.norm());
        // ZOH "differentiator": backward difference (z−1)/(Tz).
        let h = integer_power_discrete(1, ts, Discretization::Zoh).unwrap();
        let want = (z - 1.0) / (z * ts);
        assert!((h.freq_response(w) - want).norm() < 1e-12 * want.norm());
        // Zero power is unity.
        let h = integer_power_discrete(0, ts, Discretization::Matched).unwrap();
        assert_eq!(h.freq_response(w), Complex64::new(1.0, 0.0));
    }
}
