//! Numerical Grünwald–Letnikov, Riemann–Liouville and Caputo differintegrals of uniformly sampled
//! signals (thesis 3.1), of any real order q (q > 0 differentiates, q < 0 integrates), with an
//! optional finite memory (the short-memory principle, Podlubny 1999 §7.3).
//!
//! Sample n is the value at t_n = n·dt, and the lower terminal is t = 0 (or t_n − L with a
//! memory of L seconds).
//!
//! Schemes and their accuracy for smooth signals, at fixed t > 0 as dt → 0 (measured in
//! `tests/integration/differint.rs`):
//! - **Grünwald–Letnikov**: h^-q Σ_k w_k f_{n-k} with w_0 = 1, w_k = w_{k-1}(1 − (q+1)/k);
//!   first order, O(dt). It approximates the Riemann–Liouville operator, and is causal
//!   ([`GlDifferintegrator`] is the same sum, one sample at a time).
//! - **Riemann–Liouville / Caputo**, product integration of the piecewise-linear interpolant of
//!   the signal, differentiated exactly. For q ≤ 1 this is the product trapezoidal rule
//!   (q < 0, O(dt²); Diethelm, Ford & Freed, Numer. Algorithms 36, 2004) and the L1 scheme
//!   (0 < q ≤ 1, O(dt^(2−q)); Oldham & Spanier 1974 §8.2, Lin & Xu, J. Comput. Phys. 225, 2007).
//!   For q > 1 the signal is first differentiated k = ⌈q⌉ − 1 times by second-order one-sided
//!   three-point differences (backward, hence causal, except at samples 0 and 1 which look up to
//!   two samples ahead) and the L1 scheme of order r = q − k ∈ (0, 1] is applied: O(dt^(2−r)).
//!   Caputo is the L1/trapezoid part; Riemann–Liouville adds the initial-value terms
//!   Σ_{j<⌈q⌉} f^(j)(a)(t−a)^(j−q)/Γ(j+1−q), with a the lower terminal and f^(j)(a) taken from
//!   the same differences. For q ≤ 0 the two coincide.
//!
//! At t = 0 (sample 0), where the exact value of a derivative of positive order is an empty
//! integral (Caputo: 0) or singular (Riemann–Liouville with f(0) ≠ 0), Riemann–Liouville
//! returns the Grünwald–Letnikov value dt^-q f(0), the discrete impulse that tends to the
//! singular value as dt → 0; integrals return 0 (GL returns its rectangle-rule value dt^|q| f(0)).

use std::collections::VecDeque;
use std::fmt;
use std::str::FromStr;

use crate::error::{Error, Result, check_positive};
use crate::fractional::special::reciprocal_gamma;

/// Largest |order| accepted: beyond it dt^-q overflows for ordinary sample steps and the
/// repeated differencing of the Riemann–Liouville/Caputo scheme has no accuracy left.
pub const ORDER_MAX: f64 = 10.0;

/// Which definition of the differintegral to approximate (thesis 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Definition {
    /// Grünwald–Letnikov: the limit of fractional backward differences.
    GrunwaldLetnikov,
    /// Riemann–Liouville: D^m of the fractional integral of order m − q.
    RiemannLiouville,
    /// Caputo: the fractional integral of order m − q of f^(m); no initial-value singularities.
    Caputo,
}

impl Definition {
    /// The short names accepted by [`FromStr`] (and the CLI): `gl`, `rl`, `caputo`.
    pub const NAMES: &'static str = "gl, rl or caputo";
}

impl FromStr for Definition {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "gl" | "grunwald-letnikov" | "grunwald_letnikov" => Ok(Definition::GrunwaldLetnikov),
            "rl" | "riemann-liouville" | "riemann_liouville" => Ok(Definition::RiemannLiouville),
            "caputo" => Ok(Definition::Caputo),
            _ => Err(Error::param("definition", s, Definition::NAMES)),
        }
    }
}

impl fmt::Display for Definition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Definition::GrunwaldLetnikov => "gl",
            Definition::RiemannLiouville => "rl",
            Definition::Caputo => "caputo",
        })
    }
}

/// The first `n` Grünwald–Letnikov weights w_k = (−1)^k C(q, k) of order `order`, by the
/// recursion w_0 = 1, w_k = w_{k−1}(1 − (q+1)/k).
pub fn gl_weights(order: f64, n: usize) -> Vec<f64> {
    let mut w = Vec::with_capacity(n);
    let mut current = 1.0;
    for k in 0..n {
        if k > 0 {
            current *= 1.0 - (order + 1.0) / k as f64;
        }
        w.push(current);
    }
    w
}

/// Checks the order: finite, |q| ≤ [`ORDER_MAX`].
fn check_order(order: f64) -> Result<f64> {
    if order.is_finite() && order.abs() <= ORDER_MAX {
        Ok(order)
    } else {
        Err(Error::param(
            "order",
            order,
            format!("a finite number in [-{ORDER_MAX}, {ORDER_MAX}]"),
        ))
    }
}

/// The memory length in whole samples (rounded, at least one), or `None` for the full history.
///
/// Errors (naming `memory`) unless the memory is a finite number of seconds > 0.
pub fn memory_samples(memory: Option<f64>, dt: f64) -> Result<Option<usize>> {
    let dt = check_positive("dt", dt)?;
    match memory {
        None => Ok(None),
        Some(m) => {
            if !(m.is_finite() && m > 0.0) {
                return Err(Error::param("memory", m, "a finite number of seconds > 0"));
            }
            let samples = (m / dt).round();
            // Anything beyond usize is the full history in practice.
            Ok(Some(if samples >= usize::MAX as f64 {
                usize::MAX
            } else {
                (samples as usize).max(1)
            }))
        }
    }
}

/// The differintegral of order `order` (q > 0 differentiates, q < 0 integrates) of `samples`
/// taken every `dt` seconds from t = 0, by `definition`, with an optional `memory` in seconds
/// (short-memory principle: only the last `memory` seconds are used, rounded to whole samples).
///
/// Returns one value per sample. See the module documentation for the schemes and their order
/// of accuracy. Cost O(N·min(N, M)) for N samples and a memory of M samples.
///
/// Errors: `dt` not finite and > 0, `order` outside [−[`ORDER_MAX`], [`ORDER_MAX`]], `memory`
/// not finite and > 0, a non-finite sample (named by index), a non-finite result.
pub fn differintegral(
    samples: &[f64],
    dt: f64,
    order: f64,
    definition: Definition,
    memory: Option<f64>,
) -> Result<Vec<f64>> {
    let dt = check_positive("dt", dt)?;
    let order = check_order(order)?;
    let memory = memory_samples(memory, dt)?;
    if let Some(i) = samples.iter().position(|x| !x.is_finite()) {
        return Err(Error::param(
            format!("samples[{i}]"),
            samples[i],
            "a finite number",
        ));
    }
    let out = match definition {
        Definition::GrunwaldLetnikov => gl_batch(samples, dt, order, memory),
        Definition::RiemannLiouville => product_scheme(samples, dt, order, memory, true)?,
        Definition::Caputo => product_scheme(samples, dt, order, memory, false)?,
    };
    if let Some(i) = out.iter().position(|x| !x.is_finite()) {
        return Err(Error::numerical(
            "differintegral",
            format!("result at sample {i} is not finite (order {order} with dt {dt} overflows)"),
        ));
    }
    Ok(out)
}

/// Grünwald–Letnikov differintegral (see [`differintegral`]).
pub fn grunwald_letnikov(
    samples: &[f64],
    dt: f64,
    order: f64,
    memory: Option<f64>,
) -> Result<Vec<f64>> {
    differintegral(samples, dt, order, Definition::GrunwaldLetnikov, memory)
}

/// Riemann–Liouville differintegral (see [`differintegral`]).
pub fn riemann_liouville(
    samples: &[f64],
    dt: f64,
    order: f64,
    memory: Option<f64>,
) -> Result<Vec<f64>> {
    differintegral(samples, dt, order, Definition::RiemannLiouville, memory)
}

/// Caputo differintegral (see [`differintegral`]).
pub fn caputo(samples: &[f64], dt: f64, order: f64, memory: Option<f64>) -> Result<Vec<f64>> {
    differintegral(samples, dt, order, Definition::Caputo, memory)
}

/// GL sum h^-q Σ_{k ≤ min(n, M)} w_k f_{n−k} for every n.
fn gl_batch(f: &[f64], h: f64, q: f64, memory: Option<usize>) -> Vec<f64> {
    let n = f.len();
    let len = memory.map_or(n, |m| m.saturating_add(1).min(n));
    let w = gl_weights(q, len);
    let scale = h.powf(-q);
    (0..n)
        .map(|i| {
            let taps = (i + 1).min(len);
            let sum: f64 = w[..taps]
                .iter()
                .zip(f[..=i].iter().rev())
                .map(|(wk, x)| wk * x)
                .sum();
            scale * sum
        })
        .collect()
}

/// Second-order derivative of uniformly sampled data by the three-point one-sided formulas:
/// backward (3f_i − 4f_{i−1} + f_{i−2})/2h from sample 2 on (causal), forward for samples 0 and 1.
/// Both have the same leading error −h² f'''/3, so the error is smooth along the signal and the
/// L1 scheme applied afterwards does not amplify a jump in it. Shorter signals fall back to
/// central / two-point differences.
fn derivative(f: &[f64], h: f64) -> Vec<f64> {
    let n = f.len();
    let forward = |i: usize| (-3.0 * f[i] + 4.0 * f[i + 1] - f[i + 2]) / (2.0 * h);
    let backward = |i: usize| (3.0 * f[i] - 4.0 * f[i - 1] + f[i - 2]) / (2.0 * h);
    match n {
        0 => Vec::new(),
        1 => vec![0.0],
        2 => {
            let d = (f[1] - f[0]) / h;
            vec![d, d]
        }
        3 => vec![forward(0), (f[2] - f[0]) / (2.0 * h), backward(2)],
        _ => (0..n)
            .map(|i| if i < 2 { forward(i) } else { backward(i) })
            .collect(),
    }
}

/// Riemann–Liouville (`with_initial_terms`) or Caputo differintegral by product integration of
/// the piecewise-linear interpolant (see the module documentation).
fn product_scheme(
    f: &[f64],
    h: f64,
    q: f64,
    memory: Option<usize>,
    with_initial_terms: bool,
) -> Result<Vec<f64>> {
    if f.is_empty() {
        return Ok(Vec::new());
    }
    // q = k + r with r ≤ 1: differentiate k times, then the L1 / trapezoid scheme of order r.
    let k = if q > 1.0 {
        (q.ceil() as usize).saturating_sub(1)
    } else {
        0
    };
    let r = q - k as f64;
    let mut derivs = vec![f.to_vec()];
    for j in 0..k {
        let next = derivative(&derivs[j], h);
        derivs.push(next);
    }
    let g = &derivs[k];

    // b_i = K(i+1) − K(i) with K(0) = 0, K(i) = i^(1−r): the weight of the slope i intervals back.
    let n = f.len();
    let window = memory.map_or(n, |m| m.min(n));
    let kernel = |i: usize| {
        if i == 0 {
            0.0
        } else {
            (i as f64).powf(1.0 - r)
        }
    };
    let b: Vec<f64> = (0..window).map(|i| kernel(i + 1) - kernel(i)).collect();
    let rg_step = reciprocal_gamma(1.0 - r)?;
    let rg_ramp = reciprocal_gamma(2.0 - r)?;
    // Initial-value terms of the derivatives below g: f^(j)(a) (t−a)^(j−q) / Γ(j+1−q).
    let rg_lower: Vec<f64> = (0..k)
        .map(|j| reciprocal_gamma(j as f64 + 1.0 - q))
        .collect::<Result<_>>()?;
    let scale = h.powf(-r);

    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        if i == 0 {
            // Empty integral; RL of positive order gets the discrete impulse (module docs).
            out.push(if with_initial_terms && q > 0.0 {
                h.powf(-q) * f[0]
            } else if q == 0.0 {
                f[0]
            } else {
                0.0
            });
            continue;
        }
        let s = i.saturating_sub(window); // lower terminal sample
        let span = (i - s) as f64; // (t − a)/h
        let mut acc: f64 = (s..i)
            .map(|j| (g[j + 1] - g[j]) * b[i - 1 - j])
            .sum::<f64>()
            * rg_ramp;
        // For q ≤ 0 the step f(a)(t−a)^(−q)/Γ(1−q) is part of the integral itself.
        if with_initial_terms || q <= 0.0 {
            acc += g[s] * span.powf(-r) * rg_step;
        }
        let mut value = scale * acc;
        if with_initial_terms {
            for (j, rg) in rg_lower.iter().enumerate() {
                value += derivs[j][s] * (span * h).powf(j as f64 - q) * rg;
            }
        }
        out.push(value);
    }
    Ok(out)
}

/// Streaming Grünwald–Letnikov differintegrator: the GL sum of [`differintegral`], one sample at
/// a time, for use inside a filter or a simulation loop.
///
/// With a memory of M samples it keeps M + 1 samples and costs O(M) per step; without one the
/// history (and the cost per step) grows with every sample.
#[derive(Debug, Clone)]
pub struct GlDifferintegrator {
    order: f64,
    scale: f64,
    weights: Vec<f64>,
    history: VecDeque<f64>,
    memory: Option<usize>,
}

impl GlDifferintegrator {
    /// A differintegrator of order `order` for samples `dt` seconds apart, remembering the last
    /// `memory` seconds (or everything); same argument checks as [`differintegral`].
    pub fn new(order: f64, dt: f64, memory: Option<f64>) -> Result<Self> {
        let dt = check_positive("dt", dt)?;
        let order = check_order(order)?;
        let memory = memory_samples(memory, dt)?;
        let weights = memory.map_or_else(
            || gl_weights(order, 1),
            |m| gl_weights(order, m.saturating_add(1).min(1 << 20)),
        );
        Ok(Self {
            order,
            scale: dt.powf(-order),
            weights,
            history: VecDeque::new(),
            memory,
        })
    }

    /// Feeds one sample and returns the differintegral at that sample.
    pub fn step(&mut self, x: f64) -> f64 {
        self.history.push_front(x);
        let limit = self.memory.map_or(usize::MAX, |m| m.saturating_add(1));
        if self.history.len() > limit {
            self.history.pop_back();
        }
        while self.weights.len() < self.history.len() {
            let k = self.weights.len();
            let prev = self.weights[k - 1];
            self.weights
                .push(prev * (1.0 - (self.order + 1.0) / k as f64));
        }
        self.scale
            * self
                .history
                .iter()
                .zip(&self.weights)
                .map(|(x, w)| x * w)
                .sum::<f64>()
    }

    /// Forgets the history (the signal is zero before the next sample).
    pub fn reset(&mut self) {
        self.history.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_binomial() {
        // (1 − z)^0.5 = 1 − z/2 − z²/8 − z³/16 − …
        let w = gl_weights(0.5, 4);
        assert_eq!(w, vec![1.0, -0.5, -0.125, -0.0625]);
    }

    #[test]
    fn definition_parses_and_rejects() {
        assert_eq!("Caputo".parse::<Definition>().unwrap(), Definition::Caputo);
        let e = "gx".parse::<Definition>().unwrap_err().to_string();
        assert!(
            e.contains("definition = gx") && e.contains("gl, rl or caputo"),
            "{e}"
        );
    }

    #[test]
    fn bad_arguments_name_themselves() {
        let d = Definition::GrunwaldLetnikov;
        assert!(
            differintegral(&[1.0], 0.0, 0.5, d, None)
                .unwrap_err()
                .to_string()
                .contains("dt = 0")
        );
        assert!(
            differintegral(&[1.0], 1.0, f64::NAN, d, None)
                .unwrap_err()
                .to_string()
                .contains("order = NaN")
        );
        assert!(
            differintegral(&[1.0], 1.0, 0.5, d, Some(-1.0))
                .unwrap_err()
                .to_string()
                .contains("memory = -1")
        );
        let e = differintegral(&[1.0, f64::NAN], 1.0, 0.5, d, None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("samples[1]"), "{e}");
    }
}
