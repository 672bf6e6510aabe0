//! Time responses of LTI systems: step, impulse and forced (arbitrary input) responses.
//!
//! Continuous systems are simulated by the exact zero-order-hold discretization of their
//! SOS-cascade state space at the output step (`StateSpace::zoh`), so the samples are exact
//! for piecewise-constant inputs (a step is one) up to the matrix exponential's rounding.
//! Discrete systems run their second-order sections ([`SosFilter`]) at their own sample period.

use nalgebra::DVector;

use crate::error::{Error, Result, check_positive};
use crate::lti::filter::SosFilter;
use crate::lti::ss::StateSpace;
use crate::lti::zpk::{Domain, Zpk};

/// Sampled output of a simulation: `y[k]` at time `t[k]`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TimeResponse {
    pub t: Vec<f64>,
    pub y: Vec<f64>,
}

/// Longest simulation accepted, in samples (keeps a typo in `dt` from exhausting memory).
pub const MAX_SAMPLES: usize = 50_000_000;

/// Unit-step response on `t = 0, dt, 2dt, …, ≤ t_final`, zero initial state.
///
/// For a discrete system `dt` must equal its sample period.
pub fn step_response(sys: &Zpk, t_final: f64, dt: f64) -> Result<TimeResponse> {
    let t = time_grid(t_final, dt)?;
    let u = vec![1.0; t.len()];
    simulate(sys, t, &u, dt)
}

/// Impulse response on `t = 0, dt, …, ≤ t_final`, zero initial state.
///
/// Continuous: `y(t) = C e^{At} B`, sampled exactly; a direct feedthrough `D·δ(t)` cannot be
/// sampled and is left out (as MATLAB and python-control do). Discrete: the unit-sample
/// response h[k] (input 1 at k = 0, then 0), whose first value includes the feedthrough.
pub fn impulse_response(sys: &Zpk, t_final: f64, dt: f64) -> Result<TimeResponse> {
    let t = time_grid(t_final, dt)?;
    match sys.domain {
        Domain::Continuous => {
            let ss = proper_ss(sys)?;
            let ad = ss.zoh(dt)?.a; // e^{A dt}
            let mut x = ss.b.clone();
            let mut y = Vec::with_capacity(t.len());
            let mut next = DVector::zeros(x.len());
            for _ in 0..t.len() {
                y.push(ss.c.dot(&x));
                next.gemv(1.0, &ad, &x, 0.0);
                std::mem::swap(&mut x, &mut next);
            }
            Ok(TimeResponse { t, y })
        }
        Domain::Discrete { ts } => {
            check_same_step(dt, ts)?;
            let mut u = vec![0.0; t.len()];
            if let Some(u0) = u.first_mut() {
                *u0 = 1.0;
            }
            simulate(sys, t, &u, dt)
        }
    }
}

/// Response to the input samples `u` at the uniformly spaced times `t` (zero initial state).
/// A continuous system sees `u` held constant over each step (zero-order hold); a discrete one
/// must have `t` spaced at its sample period.
pub fn forced_response(sys: &Zpk, t: &[f64], u: &[f64]) -> Result<TimeResponse> {
    if t.len() != u.len() {
        return Err(Error::param(
            "u",
            format!("{} samples", u.len()),
            format!("as many samples as t ({})", t.len()),
        ));
    }
    if t.len() > MAX_SAMPLES {
        return Err(Error::param(
            "t",
            format!("{} samples", t.len()),
            format!("at most {MAX_SAMPLES} samples"),
        ));
    }
    if let Some(bad) = u.iter().find(|v| !v.is_finite()) {
        return Err(Error::param("u", bad, "finite input samples"));
    }
    if t.len() < 2 {
        // One sample (or none): only the feedthrough acts.
        let y = match t.len() {
            0 => Vec::new(),
            _ => simulate_one(sys, u)?,
        };
        return Ok(TimeResponse { t: t.to_vec(), y });
    }
    if let Some(bad) = t.iter().find(|v| !v.is_finite()) {
        return Err(Error::param("t", bad, "finite times"));
    }
    let dt = t[1] - t[0];
    check_positive("time step t[1] - t[0]", dt)?;
    for (k, w) in t.windows(2).enumerate() {
        let step = w[1] - w[0];
        // Relative 1e-6 tolerates times written with a few significant digits.
        if (step - dt).abs() > 1e-6 * dt {
            return Err(Error::param(
                format!("t[{}] - t[{k}]", k + 1),
                step,
                format!("uniform spacing equal to t[1] - t[0] = {dt}"),
            ));
        }
    }
    simulate(sys, t.to_vec(), u, dt)
}

/// One-sample response: the feedthrough (or first filter output).
fn simulate_one(sys: &Zpk, u: &[f64]) -> Result<Vec<f64>> {
    match sys.domain {
        Domain::Continuous => {
            let d = proper_ss(sys)?.d;
            Ok(u.iter().map(|v| v * d).collect())
        }
        Domain::Discrete { .. } => {
            let mut f = SosFilter::new(&sys.to_sos())?;
            Ok(u.iter().map(|&v| f.process(v)).collect())
        }
    }
}

/// Runs `sys` over the input `u` sampled at step `dt`.
fn simulate(sys: &Zpk, t: Vec<f64>, u: &[f64], dt: f64) -> Result<TimeResponse> {
    let y = match sys.domain {
        Domain::Continuous => {
            let ssd = proper_ss(sys)?.zoh(dt)?;
            run_ss(&ssd, u)
        }
        Domain::Discrete { ts } => {
            check_same_step(dt, ts)?;
            let mut f = SosFilter::new(&sys.to_sos())?;
            u.iter().map(|&v| f.process(v)).collect()
        }
    };
    Ok(TimeResponse { t, y })
}

/// Runs a discrete state space from rest: y[k] = C x[k] + D u[k], x[k+1] = A x[k] + B u[k].
fn run_ss(ss: &StateSpace, u: &[f64]) -> Vec<f64> {
    let n = ss.order();
    let mut x = DVector::zeros(n);
    let mut next = DVector::zeros(n);
    let mut y = Vec::with_capacity(u.len());
    for &uk in u {
        y.push(ss.c.dot(&x) + ss.d * uk);
        next.copy_from(&ss.b);
        next.gemv(1.0, &ss.a, &x, uk);
        std::mem::swap(&mut x, &mut next);
    }
    y
}

/// The state space of a proper system, with a clear error for an improper one.
fn proper_ss(sys: &Zpk) -> Result<StateSpace> {
    if sys.relative_degree() < 0 {
        return Err(Error::param(
            "system",
            format!("{} zeros over {} poles", sys.zeros.len(), sys.poles.len()),
            "a proper system (no more zeros than poles) to simulate",
        ));
    }
    StateSpace::from_zpk(sys)
}

/// `0, dt, 2dt, …` up to `t_final` (inclusive within rounding).
fn time_grid(t_final: f64, dt: f64) -> Result<Vec<f64>> {
    check_positive("dt", dt)?;
    if !(t_final.is_finite() && t_final >= 0.0) {
        return Err(Error::param("t_final", t_final, "a finite number ≥ 0"));
    }
    let steps = (t_final / dt + 1e-9).floor();
    if steps >= MAX_SAMPLES as f64 {
        return Err(Error::param(
            "t_final / dt",
            steps,
            format!("fewer than {MAX_SAMPLES} samples"),
        ));
    }
    let n = steps as usize + 1;
    Ok((0..n).map(|k| k as f64 * dt).collect())
}

/// A discrete system is simulated at its own sample period only.
fn check_same_step(dt: f64, ts: f64) -> Result<()> {
    if (dt - ts).abs() <= 1e-9 * ts {
        Ok(())
    } else {
        Err(Error::param(
            "dt",
            dt,
            format!("the discrete system's sample period {ts}"),
        ))
    }
}
