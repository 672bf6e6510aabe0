//! Bounded Levenberg–Marquardt nonlinear least squares.
//!
//! Minimizes the **cost ½‖r(p)‖² = ½ Σᵢ rᵢ(p)²** over the box `lower ≤ p ≤ upper` (bounds may
//! be infinite), for `m` residuals and `n ≤ m` parameters. [`Solution::cost`] is that half sum
//! of squares; [`Solution::sum_of_squares`] is Σ rᵢ², the figure published for the classic
//! test problems.
//!
//! ```
//! use gimbal_bench::ident::lm::{Options, Problem};
//! // y = a·exp(-b t) through three points, with b kept in [0, 10].
//! let (t, y) = ([0.0, 1.0, 2.0], [2.0, 0.7358, 0.2707]);
//! let mut problem = Problem::new(2, 3, |p: &[f64], r: &mut [f64]| {
//!     for i in 0..3 {
//!         r[i] = p[0] * (-p[1] * t[i]).exp() - y[i];
//!     }
//! })
//! .with_bounds(&[f64::NEG_INFINITY, 0.0], &[f64::INFINITY, 10.0]);
//! let fit = problem.solve(&[1.0, 0.5], &Options::default()).unwrap();
//! assert!(fit.converged());
//! assert!((fit.params[1] - 1.0).abs() < 1e-3);
//! ```
//!
//! # Algorithm
//!
//! Moré's scaled Levenberg–Marquardt in its trust-region form (J. J. Moré, "The
//! Levenberg–Marquardt algorithm: implementation and theory", 1978), as MINPACK's
//! `lmder`/`lmdif` implement it:
//!
//! - Scaling: `D = diag(d)`, `dⱼ` the Euclidean norm of Jacobian column `j`, each the largest
//!   seen so far (MINPACK's `mode = 1`); a zero column starts at 1.
//! - Step: the minimizer of `‖r + J s‖` subject to `‖D s‖ ≤ Δ`. The damping μ (MINPACK's
//!   `par`) is the multiplier that fits the step into the trust region, found by Moré's
//!   safeguarded Newton iteration on `‖D s(μ)‖ = Δ` (MINPACK's `lmpar`); μ = 0 (the
//!   Gauss–Newton step) when that step is already inside.
//! - Linear algebra: one SVD `J D⁻¹ = U Σ Vᵀ` of the scaled Jacobian per iteration gives the
//!   step for every μ the iteration tries, `D s(μ) = −V diag(σ/(σ² + μ)) Uᵀ r`, which is the
//!   least-squares solution of the augmented system `[J D⁻¹; √μ I] z = −[r; 0]`; the normal
//!   equations (with their squared condition number) are never formed. A rank-deficient
//!   Jacobian gives the minimum-norm Gauss–Newton step.
//! - Acceptance (ratio of actual to predicted reduction ≥ 10⁻⁴), the Δ update and the
//!   convergence tests are MINPACK's, with `ftol`, `xtol` and `gtol` meaning what they mean
//!   there (see [`Options`]). A trial point where a residual is NaN or infinite is a rejected
//!   step: Δ shrinks tenfold (the damping grows), which is not an error.
//!
//! # Bounds
//!
//! A projected LM step with an active set, chosen over a trust-region-reflective method
//! because it reduces exactly to MINPACK's algorithm whenever no bound is in play (so the
//! unconstrained behaviour is the well-tested one), because it puts a parameter that a bound
//! holds back *exactly* on that bound (so the KKT conditions can be checked and the bound
//! reported), and because identification problems have few parameters and few active bounds,
//! where a short active-set search costs nothing. Each iteration:
//!
//! 1. The start point is clamped into the box once, before the first evaluation.
//! 2. A parameter on a bound whose gradient `(Jᵀr)ⱼ` points out of the box (or whose bounds
//!    coincide) is frozen for the step; the trust-region step is computed for the others.
//! 3. When that step crosses no bound it is the trial step, exactly as in MINPACK. Otherwise
//!    three candidates are compared by the reduction of the linear model `‖r + J s‖²` and the
//!    best is tried: the step projected onto the box (each crossing parameter clipped onto its
//!    bound); the refined step, in which the clipped parameters are held on their bounds and
//!    the trust-region step of the remaining free ones is recomputed from the linearization,
//!    repeated until nothing more is clipped; and the scaled-gradient (Cauchy) step, the
//!    model's minimizer along `−D⁻²g` (free parameters) within the trust region, both projected
//!    onto the box and stopped where the first parameter meets its bound. The last reduces the
//!    model whenever the projected gradient is not zero, so every step has a Cauchy-like
//!    decrease and the method cannot stall away from a KKT point.
//! 4. The predicted reduction used in the acceptance ratio is that of the linear model for the
//!    step actually taken, so a projection that spoils the step only makes the trust region
//!    shrink.
//!
//! The gradient test uses the projected gradient: frozen parameters are left out of it. A
//! parameter that ends exactly on a bound is reported in [`Solution::at_bound`].
//!
//! # Finite differences
//!
//! Without an analytic Jacobian, column `j` is a forward difference with step
//! `h = fd_relative_step·|pⱼ|` (or `fd_relative_step` when `pⱼ = 0`), as MINPACK's `fdjac2`.
//! The step stays inside the box: where `pⱼ + h` would cross the upper bound it goes backwards,
//! and where neither side has room for `h` it takes the whole room of the roomier side. Where
//! the residuals are not finite at the stepped point the other side is tried.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};

const CONTEXT: &str = "ident::lm";

/// √ε, MINPACK's usual tolerance and finite-difference step.
const SQRT_EPS: f64 = 1.490_116_119_384_765_6e-8;

/// Relative size below which a singular value of a finite-difference Jacobian (columns scaled
/// to unit norm) is taken as zero by [`Solution::standard_errors`]: the differences carry
/// errors of order √ε, so smaller singular values are noise.
const FD_RANK_TOLERANCE: f64 = 100.0 * SQRT_EPS;

/// Share of a null direction above which a parameter counts as involved in it (and so is
/// unidentifiable); below it the component is rounding noise of the SVD.
const NULL_SHARE: f64 = SQRT_EPS;

type ResidualFn<'a> = Box<dyn FnMut(&[f64], &mut [f64]) + 'a>;
type JacobianFn<'a> = Box<dyn FnMut(&[f64], &mut DMatrix<f64>) + 'a>;

/// A bounded nonlinear least-squares problem: `n` parameters, `m ≥ n` residuals.
pub struct Problem<'a> {
    n_params: usize,
    n_residuals: usize,
    lower: Option<Vec<f64>>,
    upper: Option<Vec<f64>>,
    residual: ResidualFn<'a>,
    jacobian: Option<JacobianFn<'a>>,
}

/// Solver settings; the defaults are MINPACK's (`lmder1`/`lmdif1`), plus an iteration limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Largest number of accepted steps (Jacobian updates). Default 1000.
    pub max_iterations: usize,
    /// Largest number of residual evaluations, finite-difference ones included. `None`:
    /// MINPACK's 100·(n+1) with an analytic Jacobian, 200·(n+1) without. The final Jacobian at
    /// the returned point is computed even when this limit stopped the solver, so the count in
    /// [`Solution::evaluations`] can exceed it by `n`.
    pub max_evaluations: Option<usize>,
    /// Stop when both the actual and the predicted relative reduction of the sum of squares
    /// in a step are at most `ftol`. Default √ε ≈ 1.49e-8.
    pub ftol: f64,
    /// Stop when the trust region is at most `xtol·‖D p‖`, i.e. the relative change of the
    /// scaled parameters is at most about `xtol`. Default √ε.
    pub xtol: f64,
    /// Stop when the projected gradient's scaled infinity norm
    /// `maxⱼ |(Jᵀr)ⱼ| / (‖Jⱼ‖ ‖r‖)` over the free parameters (the largest cosine between the
    /// residual and a Jacobian column) is at most `gtol`. Default 0, MINPACK's: the test then
    /// fires only at an exactly stationary point (e.g. a zero residual, or every parameter held
    /// by a bound).
    pub gtol: f64,
    /// MINPACK's `factor`, which sets the initial damping: the first trust region is
    /// `factor·‖D p₀‖` (or `factor` when that is zero), and the damping μ is its multiplier. A
    /// smaller factor means more initial damping (shorter first steps). Default 100.
    pub step_bound_factor: f64,
    /// Relative forward-difference step when there is no analytic Jacobian. Default √ε.
    pub fd_relative_step: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            max_iterations: 1000,
            max_evaluations: None,
            ftol: SQRT_EPS,
            xtol: SQRT_EPS,
            gtol: 0.0,
            step_bound_factor: 100.0,
            fd_relative_step: SQRT_EPS,
        }
    }
}

/// Why the solver stopped. The first five are convergence; the last two are not.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Actual and predicted relative cost reduction both at most `ftol`.
    Ftol,
    /// Trust region at most `xtol` relative to the scaled parameters.
    Xtol,
    /// Both the `ftol` and the `xtol` tests.
    FtolAndXtol,
    /// Projected gradient's scaled infinity norm at most `gtol` (always true at a zero
    /// residual, or with every parameter held by a bound).
    Gtol,
    /// The tolerances are below what floating point can resolve here: no further reduction of
    /// the cost is possible (MINPACK's `info` 6–8).
    MachinePrecision,
    /// [`Options::max_iterations`] reached: not converged.
    MaxIterations,
    /// [`Options::max_evaluations`] reached: not converged.
    MaxEvaluations,
}

impl Stop {
    /// Whether this is a convergence criterion (not an iteration or evaluation limit).
    pub fn is_converged(self) -> bool {
        !matches!(self, Stop::MaxIterations | Stop::MaxEvaluations)
    }
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stop::Ftol => "converged: relative cost reduction below ftol",
            Stop::Xtol => "converged: relative step below xtol",
            Stop::FtolAndXtol => "converged: relative cost reduction and step below ftol, xtol",
            Stop::Gtol => "converged: projected gradient below gtol",
            Stop::MachinePrecision => "converged: no further reduction possible in floating point",
            Stop::MaxIterations => "not converged: iteration limit reached",
            Stop::MaxEvaluations => "not converged: residual evaluation limit reached",
        })
    }
}

/// Which bound holds a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoundSide {
    /// On its lower bound (also for a parameter whose two bounds coincide).
    Lower,
    /// On its upper bound.
    Upper,
}

/// One parameter's standard error, from [`Solution::standard_errors`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StandardError {
    /// `sqrt(s²·[(JᵀJ)⁻¹]ⱼⱼ)` over the free parameters, `s² = Σr²/(m − k)`, `k` free.
    Finite(f64),
    /// The parameter ended on a bound; it is held fixed for the others' errors and has none.
    AtBound(BoundSide),
    /// Not identifiable from these residuals: it takes part in a null direction of the
    /// Jacobian (rank deficiency), or no residual degree of freedom is left (`m = k`) to
    /// estimate s².
    Unidentifiable,
}

impl StandardError {
    /// The standard error as a number: finite, `+∞` when unidentifiable, `None` at a bound.
    pub fn value(self) -> Option<f64> {
        match self {
            StandardError::Finite(v) => Some(v),
            StandardError::Unidentifiable => Some(f64::INFINITY),
            StandardError::AtBound(_) => None,
        }
    }
}

/// The outcome of [`Problem::solve`]; a stop at a limit is returned too, flagged by [`Stop`].
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The parameters found (inside the bounds).
    pub params: Vec<f64>,
    /// ½ Σ rᵢ² at `params`.
    pub cost: f64,
    /// The residuals at `params`.
    pub residuals: Vec<f64>,
    /// The Jacobian (m × n) at `params`: analytic, or the forward differences.
    pub jacobian: DMatrix<f64>,
    /// For each parameter, the bound it ended on, if any.
    pub at_bound: Vec<Option<BoundSide>>,
    /// Accepted steps.
    pub iterations: usize,
    /// Residual evaluations, finite-difference ones included.
    pub evaluations: usize,
    /// Jacobian evaluations (analytic calls or finite-difference Jacobians), the final one at
    /// `params` included.
    pub jacobian_evaluations: usize,
    /// Why the solver stopped.
    pub stop: Stop,
    finite_difference: bool,
}

impl Solution {
    /// Whether the solver stopped on a convergence criterion rather than a limit.
    pub fn converged(&self) -> bool {
        self.stop.is_converged()
    }

    /// Σ rᵢ² = 2·cost.
    pub fn sum_of_squares(&self) -> f64 {
        2.0 * self.cost
    }

    /// Each parameter's standard error `sqrt(s²·[(JᵀJ)⁻¹]ⱼⱼ)`, `s² = Σr²/(m − k)`, over the `k`
    /// parameters not on a bound (those on one are held fixed and reported
    /// [`StandardError::AtBound`]).
    ///
    /// Computed from the SVD of the Jacobian with its columns scaled to unit norm, never from
    /// JᵀJ: a singular value below `max(m, k)·ε·σ_max` (an analytic Jacobian) or `1.5e-6·σ_max`
    /// (finite differences, whose rounding noise is of order √ε) counts as zero, and a
    /// parameter with a share above √ε in its singular vector is [`StandardError::Unidentifiable`]
    /// rather than given a meaningless huge or NaN error.
    pub fn standard_errors(&self) -> Vec<StandardError> {
        let n = self.params.len();
        let m = self.residuals.len();
        if self.at_bound.len() != n || self.jacobian.shape() != (m, n) {
            return vec![StandardError::Unidentifiable; n];
        }
        let mut out: Vec<StandardError> = self
            .at_bound
            .iter()
            .map(|b| b.map_or(StandardError::Unidentifiable, StandardError::AtBound))
            .collect();
        let free: Vec<usize> = (0..n).filter(|&j| self.at_bound[j].is_none()).collect();
        let k = free.len();
        if k == 0 || m <= k {
            return out;
        }
        let s2 = self.sum_of_squares() / (m - k) as f64;
        let norms: Vec<f64> = free
            .iter()
            .map(|&j| {
                let c = enorm(self.jacobian.column(j).iter().copied());
                if c > 0.0 { c } else { 1.0 }
            })
            .collect();
        let scaled = DMatrix::from_fn(m, k, |i, a| self.jacobian[(i, free[a])] / norms[a]);
        if scaled.iter().any(|v| !v.is_finite()) {
            return out;
        }
        let Some(svd) = scaled.try_svd_unordered(false, true, f64::EPSILON, svd_iterations(k))
        else {
            return out;
        };
        let Some(v_t) = svd.v_t else { return out };
        let sigma = &svd.singular_values;
        let sigma_max = sigma.iter().fold(0.0_f64, |a, &s| a.max(s));
        let relative = if self.finite_difference {
            FD_RANK_TOLERANCE
        } else {
            m.max(k) as f64 * f64::EPSILON
        };
        let tol = sigma_max * relative;
        for (a, &j) in free.iter().enumerate() {
            let mut variance = 0.0;
            let mut null = false;
            for (l, &s) in sigma.iter().enumerate() {
                let v = v_t[(l, a)];
                if s <= tol {
                    null |= v.abs() > NULL_SHARE;
                } else {
                    variance += (v / s) * (v / s);
                }
            }
            let se = (s2 * variance).sqrt() / norms[a];
            out[j] = if null || !se.is_finite() {
                StandardError::Unidentifiable
            } else {
                StandardError::Finite(se)
            };
        }
        out
    }
}

impl<'a> Problem<'a> {
    /// A problem of `n_params` unbounded parameters and `n_residuals` residuals; `residual(p,
    /// r)` fills `r` (length `n_residuals`) at `p` (length `n_params`). Without
    /// [`with_jacobian`](Self::with_jacobian) the Jacobian is taken by forward differences.
    pub fn new(
        n_params: usize,
        n_residuals: usize,
        residual: impl FnMut(&[f64], &mut [f64]) + 'a,
    ) -> Self {
        Self {
            n_params,
            n_residuals,
            lower: None,
            upper: None,
            residual: Box::new(residual),
            jacobian: None,
        }
    }

    /// Box bounds `lower[j] ≤ p[j] ≤ upper[j]`; ±∞ for an open side. Checked by
    /// [`solve`](Self::solve).
    pub fn with_bounds(mut self, lower: &[f64], upper: &[f64]) -> Self {
        self.lower = Some(lower.to_vec());
        self.upper = Some(upper.to_vec());
        self
    }

    /// An analytic Jacobian: `jacobian(p, j)` fills the `n_residuals × n_params` matrix
    /// `j[(i, k)] = ∂rᵢ/∂pₖ` (handed over zeroed, at the right shape).
    pub fn with_jacobian(mut self, jacobian: impl FnMut(&[f64], &mut DMatrix<f64>) + 'a) -> Self {
        self.jacobian = Some(Box::new(jacobian));
        self
    }

    /// Minimizes ½‖r(p)‖² within the bounds from `start` (clamped into them).
    ///
    /// Errors (one, naming what was wrong and what is allowed) for bad input: no parameters,
    /// fewer residuals than parameters, bounds or start of the wrong length, a NaN bound or
    /// `lower > upper`, a NaN or infinite start, options out of range, residuals or an analytic
    /// Jacobian not finite at the start point. Later, a non-finite residual at a trial point
    /// only rejects that step; a non-finite analytic Jacobian at an accepted point, or
    /// finite-difference residuals not finite on either side of it, are a numerical error.
    /// Hitting an iteration or evaluation limit is not an error: see [`Solution::stop`].
    pub fn solve(&mut self, start: &[f64], options: &Options) -> Result<Solution> {
        let n = self.n_params;
        let m = self.n_residuals;
        let (lower, upper) = self.checked_problem()?;
        check_start(start, n)?;
        check_options(options)?;
        let analytic = self.jacobian.is_some();
        let max_evaluations = options
            .max_evaluations
            .unwrap_or((if analytic { 100 } else { 200 }) * (n + 1));

        let mut p: Vec<f64> = (0..n).map(|j| start[j].clamp(lower[j], upper[j])).collect();
        let mut counts = Counts::default();
        let mut r = DVector::zeros(m);
        self.eval(&p, &mut r, &mut counts);
        if let Some((i, v)) = r.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::param(
                format!("residual r[{i}] at the (clamped) start point {p:?}"),
                v,
                "a finite number: the residuals must be finite at the start point",
            ));
        }
        let mut jac = DMatrix::zeros(m, n);
        self.jacobian_at(&p, &r, &lower, &upper, options, &mut jac, &mut counts, true)?;

        let mut fnorm = enorm(r.iter().copied());
        let mut diag = vec![0.0; n];
        let mut delta = 0.0;
        let mut xnorm = 0.0;
        let mut par = 0.0;
        let mut iterations = 0;
        let mut jac_current = true;

        let stop = 'outer: loop {
            if !jac_current {
                self.jacobian_at(
                    &p,
                    &r,
                    &lower,
                    &upper,
                    options,
                    &mut jac,
                    &mut counts,
                    false,
                )?;
                jac_current = true;
            }
            let colnorm: Vec<f64> = (0..n)
                .map(|j| enorm(jac.column(j).iter().copied()))
                .collect();
            if iterations == 0 {
                for j in 0..n {
                    diag[j] = if colnorm[j] > 0.0 { colnorm[j] } else { 1.0 };
                }
                xnorm = scaled_norm(&diag, &p);
                delta = options.step_bound_factor * xnorm;
                if delta == 0.0 {
                    delta = options.step_bound_factor;
                }
            }
            let g = jac.tr_mul(&r);
            let free: Vec<bool> = (0..n)
                .map(|j| {
                    !(lower[j] == upper[j]
                        || (p[j] <= lower[j] && g[j] > 0.0)
                        || (p[j] >= upper[j] && g[j] < 0.0))
                })
                .collect();
            let gnorm = if fnorm == 0.0 {
                0.0
            } else {
                (0..n)
                    .filter(|&j| free[j] && colnorm[j] > 0.0)
                    .map(|j| (g[j] / fnorm / colnorm[j]).abs())
                    .fold(0.0, f64::max)
            };
            if gnorm <= options.gtol {
                break Stop::Gtol;
            }
            for j in 0..n {
                diag[j] = diag[j].max(colnorm[j]);
            }

            loop {
                let (trial, new_par) =
                    trial_point(&jac, &r, &g, &diag, &p, &lower, &upper, &free, delta, par)?;
                par = new_par;
                let s = DVector::from_iterator(n, trial.iter().zip(&p).map(|(t, x)| t - x));
                let pnorm = scaled_norm(&diag, s.as_slice());
                if iterations == 0 {
                    delta = delta.min(pnorm);
                }
                let mut r_trial = DVector::zeros(m);
                self.eval(&trial, &mut r_trial, &mut counts);
                let fnorm1 = if r_trial.iter().all(|v| v.is_finite()) {
                    enorm(r_trial.iter().copied())
                } else {
                    f64::INFINITY
                };

                let actred = if 0.1 * fnorm1 < fnorm {
                    1.0 - (fnorm1 / fnorm) * (fnorm1 / fnorm)
                } else {
                    -1.0
                };
                // The linear model for the step actually taken, normalized by ‖r‖².
                let js = &jac * &s / fnorm;
                let rn = &r / fnorm;
                let dirder = rn.dot(&js);
                let prered = -(2.0 * dirder + js.norm_squared());
                let ratio = if prered > 0.0 { actred / prered } else { 0.0 };

                if ratio <= 0.25 {
                    let mut temp = if actred >= 0.0 {
                        0.5
                    } else {
                        0.5 * dirder / (dirder + 0.5 * actred)
                    };
                    if 0.1 * fnorm1 >= fnorm || temp.is_nan() || temp < 0.1 {
                        temp = 0.1;
                    }
                    delta = temp * delta.min(pnorm / 0.1);
                    par /= temp;
                } else if par == 0.0 || ratio >= 0.75 {
                    delta = pnorm / 0.5;
                    par *= 0.5;
                }

                let accepted = ratio >= 1e-4;
                if accepted {
                    p = trial;
                    r = r_trial;
                    fnorm = fnorm1;
                    xnorm = scaled_norm(&diag, &p);
                    iterations += 1;
                    jac_current = false;
                }

                let ftol_met =
                    actred.abs() <= options.ftol && prered <= options.ftol && ratio <= 2.0;
                let xtol_met = delta <= options.xtol * xnorm;
                match (ftol_met, xtol_met) {
                    (true, true) => break 'outer Stop::FtolAndXtol,
                    (true, false) => break 'outer Stop::Ftol,
                    (false, true) => break 'outer Stop::Xtol,
                    (false, false) => {}
                }
                if counts.evaluations >= max_evaluations {
                    break 'outer Stop::MaxEvaluations;
                }
                if (actred.abs() <= f64::EPSILON && prered <= f64::EPSILON && ratio <= 2.0)
                    || delta <= f64::EPSILON * xnorm
                    || gnorm <= f64::EPSILON
                {
                    break 'outer Stop::MachinePrecision;
                }
                if accepted {
                    if iterations >= options.max_iterations {
                        break 'outer Stop::MaxIterations;
                    }
                    continue 'outer;
                }
            }
        };

        if !jac_current {
            self.jacobian_at(
                &p,
                &r,
                &lower,
                &upper,
                options,
                &mut jac,
                &mut counts,
                false,
            )?;
        }
        let at_bound = (0..n)
            .map(|j| {
                if p[j] <= lower[j] {
                    Some(BoundSide::Lower)
                } else if p[j] >= upper[j] {
                    Some(BoundSide::Upper)
                } else {
                    None
                }
            })
            .collect();
        Ok(Solution {
            params: p,
            cost: 0.5 * fnorm * fnorm,
            residuals: r.iter().copied().collect(),
            jacobian: jac,
            at_bound,
            iterations,
            evaluations: counts.evaluations,
            jacobian_evaluations: counts.jacobians,
            stop,
            finite_difference: !analytic,
        })
    }

    fn checked_problem(&self) -> Result<(Vec<f64>, Vec<f64>)> {
        let n = self.n_params;
        let m = self.n_residuals;
        if n == 0 {
            return Err(Error::param("number of parameters n", n, ">= 1"));
        }
        if m < n {
            return Err(Error::param(
                "number of residuals m",
                m,
                format!(">= the number of parameters n = {n}"),
            ));
        }
        let lower = self
            .lower
            .clone()
            .unwrap_or_else(|| vec![f64::NEG_INFINITY; n]);
        let upper = self.upper.clone().unwrap_or_else(|| vec![f64::INFINITY; n]);
        for (name, b) in [("lower bounds", &lower), ("upper bounds", &upper)] {
            if b.len() != n {
                return Err(Error::param(
                    format!("length of the {name}"),
                    b.len(),
                    format!("the number of parameters n = {n}"),
                ));
            }
        }
        for j in 0..n {
            let (lo, hi) = (lower[j], upper[j]);
            if lo.is_nan() || lo == f64::INFINITY {
                return Err(Error::param(
                    format!("lower bound lower[{j}]"),
                    lo,
                    "a number < +inf (-inf for none)",
                ));
            }
            if hi.is_nan() || hi == f64::NEG_INFINITY {
                return Err(Error::param(
                    format!("upper bound upper[{j}]"),
                    hi,
                    "a number > -inf (+inf for none)",
                ));
            }
            if lo > hi {
                return Err(Error::param(
                    format!("bounds of parameter {j} (lower, upper)"),
                    format!("({lo}, {hi})"),
                    "lower <= upper",
                ));
            }
        }
        Ok((lower, upper))
    }

    fn eval(&mut self, p: &[f64], r: &mut DVector<f64>, counts: &mut Counts) {
        counts.evaluations += 1;
        (self.residual)(p, r.as_mut_slice());
    }

    /// The Jacobian at `p` (residuals `r` there) into `jac`.
    #[allow(clippy::too_many_arguments)]
    fn jacobian_at(
        &mut self,
        p: &[f64],
        r: &DVector<f64>,
        lower: &[f64],
        upper: &[f64],
        options: &Options,
        jac: &mut DMatrix<f64>,
        counts: &mut Counts,
        at_start: bool,
    ) -> Result<()> {
        let (m, n) = (self.n_residuals, self.n_params);
        counts.jacobians += 1;
        if let Some(jf) = self.jacobian.as_mut() {
            if jac.shape() != (m, n) {
                *jac = DMatrix::zeros(m, n);
            } else {
                jac.fill(0.0);
            }
            jf(p, jac);
            if jac.shape() != (m, n) {
                return Err(Error::param(
                    "shape of the Jacobian (rows × columns)",
                    format!("{} × {}", jac.nrows(), jac.ncols()),
                    format!("{m} × {n} (residuals × parameters), left as handed over"),
                ));
            }
            if let Some(idx) = jac.iter().position(|v| !v.is_finite()) {
                let (i, k) = (idx % m, idx / m);
                let v = jac[(i, k)];
                return Err(if at_start {
                    Error::param(
                        format!("Jacobian entry J[{i}, {k}] at the (clamped) start point {p:?}"),
                        v,
                        "a finite number",
                    )
                } else {
                    Error::numerical(
                        CONTEXT,
                        format!("the Jacobian entry J[{i}, {k}] is {v} at p = {p:?}"),
                    )
                });
            }
            return Ok(());
        }

        let mut x = p.to_vec();
        let mut rt = DVector::zeros(m);
        for j in 0..n {
            let xj = p[j];
            let mut h = options.fd_relative_step * xj.abs();
            if h == 0.0 {
                h = options.fd_relative_step;
            }
            let up = upper[j] - xj;
            let down = xj - lower[j];
            let steps = if h <= up {
                [h, -h.min(down)]
            } else if h <= down {
                [-h, up]
            } else if up >= down {
                [up, -down]
            } else {
                [-down, up]
            };
            let mut done = false;
            for step in steps {
                x[j] = (xj + step).clamp(lower[j], upper[j]);
                let hh = x[j] - xj;
                if hh == 0.0 {
                    continue;
                }
                self.eval(&x, &mut rt, counts);
                if rt.iter().all(|v| v.is_finite()) {
                    for i in 0..m {
                        jac[(i, j)] = (rt[i] - r[i]) / hh;
                    }
                    done = true;
                    break;
                }
            }
            x[j] = xj;
            if !done {
                if lower[j] == upper[j] {
                    jac.column_mut(j).fill(0.0);
                } else {
                    return Err(Error::numerical(
                        CONTEXT,
                        format!(
                            "finite differences for parameter {j}: the residuals are not finite \
                             on either side of p = {p:?}"
                        ),
                    ));
                }
            }
        }
        if let Some(idx) = jac.iter().position(|v| !v.is_finite()) {
            let (i, k) = (idx % m, idx / m);
            return Err(Error::numerical(
                CONTEXT,
                format!("the finite difference ∂r[{i}]/∂p[{k}] overflowed at p = {p:?}"),
            ));
        }
        Ok(())
    }
}

#[derive(Default)]
struct Counts {
    evaluations: usize,
    jacobians: usize,
}

fn check_start(start: &[f64], n: usize) -> Result<()> {
    if start.len() != n {
        return Err(Error::param(
            "length of the start point",
            start.len(),
            format!("the number of parameters n = {n}"),
        ));
    }
    if let Some((j, v)) = start.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Error::param(
            format!("start point p[{j}]"),
            v,
            "a finite number (it is clamped into the bounds)",
        ));
    }
    Ok(())
}

fn check_options(o: &Options) -> Result<()> {
    for (name, v) in [("ftol", o.ftol), ("xtol", o.xtol), ("gtol", o.gtol)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Error::param(name, v, "a finite number >= 0"));
        }
    }
    if !(o.step_bound_factor.is_finite() && o.step_bound_factor > 0.0) {
        return Err(Error::param(
            "step_bound_factor",
            o.step_bound_factor,
            "a finite number > 0",
        ));
    }
    if !(o.fd_relative_step.is_finite() && o.fd_relative_step > 0.0 && o.fd_relative_step < 1.0) {
        return Err(Error::param(
            "fd_relative_step",
            o.fd_relative_step,
            "a number in (0, 1)",
        ));
    }
    if o.max_iterations == 0 {
        return Err(Error::param("max_iterations", 0, ">= 1"));
    }
    if o.max_evaluations == Some(0) {
        return Err(Error::param(
            "max_evaluations",
            0,
            ">= 1 (or None for the default)",
        ));
    }
    Ok(())
}

/// Euclidean norm without overflow or underflow in the squares.
fn enorm(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let scale = values.clone().fold(0.0_f64, |a, v| a.max(v.abs()));
    if scale == 0.0 || !scale.is_finite() {
        return scale;
    }
    scale
        * values
            .map(|v| (v / scale) * (v / scale))
            .sum::<f64>()
            .sqrt()
}

/// ‖D x‖.
fn scaled_norm(diag: &[f64], x: &[f64]) -> f64 {
    enorm(diag.iter().zip(x).map(|(d, v)| d * v))
}

fn svd_iterations(k: usize) -> usize {
    1000 + 200 * k
}

/// The trust-region subproblem on a set of columns, `min ‖c + Ĵ z‖, ‖z‖ ≤ Δ`, with `Ĵ` the
/// scaled Jacobian columns, held as the SVD `Ĵ = U Σ Vᵀ` and `Uᵀ r`.
struct Subproblem {
    sigma: Vec<f64>,
    /// Uᵀ r.
    c: Vec<f64>,
    /// V (k × k).
    v: DMatrix<f64>,
    /// Singular values at or below this are zero for the Gauss–Newton step.
    rank_tol: f64,
}

impl Subproblem {
    /// `cols` (non-empty) of `jac`, scaled by `1/diag`, against residuals `r`.
    fn new(jac: &DMatrix<f64>, cols: &[usize], diag: &[f64], r: &DVector<f64>) -> Result<Self> {
        let m = jac.nrows();
        let k = cols.len();
        let scaled = DMatrix::from_fn(m, k, |i, a| jac[(i, cols[a])] / diag[cols[a]]);
        let svd = scaled
            .try_svd_unordered(true, true, f64::EPSILON, svd_iterations(k))
            .ok_or_else(|| {
                Error::numerical(CONTEXT, "the SVD of the scaled Jacobian did not converge")
            })?;
        let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
            return Err(Error::numerical(
                CONTEXT,
                "the SVD gave no singular vectors",
            ));
        };
        let sigma: Vec<f64> = svd.singular_values.iter().copied().collect();
        let c: Vec<f64> = u.tr_mul(r).iter().copied().collect();
        let sigma_max = sigma.iter().fold(0.0_f64, |a, &s| a.max(s));
        Ok(Self {
            rank_tol: sigma_max * m.max(k) as f64 * f64::EPSILON,
            sigma,
            c,
            v: v_t.transpose(),
        })
    }

    /// Coordinates of the step in the V basis for damping `par` (pseudo-inverse at 0).
    fn coefficients(&self, par: f64) -> Vec<f64> {
        self.sigma
            .iter()
            .zip(&self.c)
            .map(|(&s, &c)| {
                if par > 0.0 {
                    -s * c / (s * s + par)
                } else if s > self.rank_tol {
                    -c / s
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// The scaled step `z = D s` for damping `par`.
    fn step(&self, par: f64) -> Vec<f64> {
        let w = DVector::from_vec(self.coefficients(par));
        (&self.v * w).iter().copied().collect()
    }

    /// `‖z(par)‖` and `Σ σ²c²/(σ² + par)³` (the derivative's numerator) for `par > 0`.
    fn norm_and_slope(&self, par: f64) -> (f64, f64) {
        let w = self.coefficients(par);
        let slope = self
            .sigma
            .iter()
            .zip(&w)
            .map(|(&s, &wi)| wi * wi / (s * s + par))
            .sum();
        (enorm(w.iter().copied()), slope)
    }

    /// Moré's `lmpar`: the damping whose step has `|‖z‖ − Δ| ≤ 0.1Δ`, or 0 when the
    /// Gauss–Newton step is within `1.1Δ`; `par0` is the previous damping, a starting guess.
    fn damping(&self, delta: f64, par0: f64) -> f64 {
        let dwarf = f64::MIN_POSITIVE;
        let w0 = self.coefficients(0.0);
        let dxnorm = enorm(w0.iter().copied());
        let mut fp = dxnorm - delta;
        if fp <= 0.1 * delta {
            return 0.0;
        }
        let full_rank = self.sigma.iter().all(|&s| s > self.rank_tol);
        let mut parl = 0.0;
        if full_rank {
            let slope: f64 = self
                .sigma
                .iter()
                .zip(&w0)
                .map(|(&s, &wi)| wi * wi / (s * s))
                .sum();
            if slope > 0.0 && slope.is_finite() {
                parl = fp / delta * dxnorm * dxnorm / slope;
                if !parl.is_finite() {
                    parl = 0.0;
                }
            }
        }
        let gnorm = enorm(self.sigma.iter().zip(&self.c).map(|(s, c)| s * c));
        let mut paru = gnorm / delta;
        if paru == 0.0 {
            paru = dwarf / delta.min(0.1);
        }
        let mut par = par0.max(parl).min(paru);
        if par == 0.0 {
            par = gnorm / dxnorm;
        }
        for iter in 1..=10 {
            if par.is_nan() || par <= 0.0 || par.is_infinite() {
                par = dwarf.max(0.001 * paru);
            }
            let (znorm, slope) = self.norm_and_slope(par);
            let temp = fp;
            fp = znorm - delta;
            if fp.abs() <= 0.1 * delta
                || (parl == 0.0 && fp <= temp && temp < 0.0)
                || iter == 10
                || slope.is_nan()
                || slope <= 0.0
            {
                break;
            }
            let parc = fp / delta * znorm * znorm / slope;
            if fp > 0.0 {
                parl = parl.max(par);
            } else if fp < 0.0 {
                paru = paru.min(par);
            }
            par = parl.max(par + parc);
        }
        if par.is_finite() { par } else { paru }
    }
}

/// The next trial point: the trust-region step of the free parameters; where it crosses a
/// bound, the best (by the linear model) of its projection onto the box, its refinement with
/// the clipped parameters held on their bounds, and the scaled-gradient (Cauchy) steps (see
/// the module doc). Returns the point and the damping of the trust-region step.
#[allow(clippy::too_many_arguments)]
fn trial_point(
    jac: &DMatrix<f64>,
    r: &DVector<f64>,
    g: &DVector<f64>,
    diag: &[f64],
    p: &[f64],
    lower: &[f64],
    upper: &[f64],
    free: &[bool],
    delta: f64,
    par: f64,
) -> Result<(Vec<f64>, f64)> {
    let n = p.len();
    let cols: Vec<usize> = (0..n).filter(|&j| free[j]).collect();
    if cols.is_empty() {
        return Ok((p.to_vec(), par));
    }
    let sub = Subproblem::new(jac, &cols, diag, r)?;
    let par = sub.damping(delta, par);
    let z = sub.step(par);
    let mut trial = p.to_vec();
    let mut held: Vec<bool> = free.iter().map(|f| !f).collect();
    let mut clipped = false;
    for (a, &j) in cols.iter().enumerate() {
        let (x, hit) = clip(p[j] + z[a] / diag[j], lower[j], upper[j]);
        trial[j] = x;
        if hit {
            held[j] = true;
            clipped = true;
        }
    }
    if trial.iter().any(|v| !v.is_finite()) {
        return Err(Error::numerical(CONTEXT, "the step is not finite"));
    }
    if !clipped {
        return Ok((trial, par));
    }

    let projected = trial.clone();
    loop {
        let cols: Vec<usize> = (0..n).filter(|&j| !held[j]).collect();
        if cols.is_empty() {
            break;
        }
        // Residuals of the linear model with the held parameters at their trial values.
        let mut r_held = r.clone();
        for j in (0..n).filter(|&j| held[j]) {
            let sj = trial[j] - p[j];
            if sj != 0.0 {
                r_held.axpy(sj, &jac.column(j), 1.0);
            }
        }
        let sub = Subproblem::new(jac, &cols, diag, &r_held)?;
        let z = sub.step(sub.damping(delta, par));
        let mut more = false;
        for (a, &j) in cols.iter().enumerate() {
            let (x, hit) = clip(p[j] + z[a] / diag[j], lower[j], upper[j]);
            trial[j] = x;
            if hit {
                held[j] = true;
                more = true;
            }
        }
        if !more {
            break;
        }
    }
    let mut best = projected;
    let mut best_reduction = reduction(jac, r, p, &best);
    let [cauchy, cauchy_truncated] = cauchy_points(jac, g, diag, p, lower, upper, free, delta);
    for candidate in [trial, cauchy, cauchy_truncated] {
        let red = reduction(jac, r, p, &candidate);
        if candidate.iter().all(|v| v.is_finite()) && red > best_reduction {
            best = candidate;
            best_reduction = red;
        }
    }
    Ok((best, par))
}

/// The minimizer of the linear model along the scaled steepest-descent direction
/// `d = −D⁻²g` of the free parameters within the trust region, in two forms: projected onto
/// the box, and stopped where the first parameter meets its bound. The second reduces the
/// model whenever the projected gradient is not zero (the first usually by more), which keeps
/// the method convergent when a projection spoils the trust-region step.
#[allow(clippy::too_many_arguments)]
fn cauchy_points(
    jac: &DMatrix<f64>,
    g: &DVector<f64>,
    diag: &[f64],
    p: &[f64],
    lower: &[f64],
    upper: &[f64],
    free: &[bool],
    delta: f64,
) -> [Vec<f64>; 2] {
    let n = p.len();
    let d = DVector::from_fn(n, |j, _| {
        if free[j] {
            -g[j] / (diag[j] * diag[j])
        } else {
            0.0
        }
    });
    let dnorm = scaled_norm(diag, d.as_slice());
    if !(dnorm > 0.0 && dnorm.is_finite()) {
        return [p.to_vec(), p.to_vec()];
    }
    let curvature = (jac * &d).norm_squared();
    let mut t = delta / dnorm;
    if curvature > 0.0 {
        t = t.min(-g.dot(&d) / curvature);
    }
    // Where each parameter meets its bound along d.
    let reach: Vec<f64> = (0..n)
        .map(|j| {
            if d[j] > 0.0 {
                (upper[j] - p[j]) / d[j]
            } else if d[j] < 0.0 {
                (lower[j] - p[j]) / d[j]
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let t_break = reach.iter().fold(t, |a, &b| a.min(b));
    // Parameters that reach their bound are put exactly on it.
    let at = |t: f64| -> Vec<f64> {
        (0..n)
            .map(|j| {
                if t >= reach[j] {
                    if d[j] > 0.0 { upper[j] } else { lower[j] }
                } else {
                    clip(p[j] + t * d[j], lower[j], upper[j]).0
                }
            })
            .collect()
    };
    [at(t), at(t_break)]
}

/// `x` clamped into `[lo, hi]`, and whether it had to be.
fn clip(x: f64, lo: f64, hi: f64) -> (f64, bool) {
    if x < lo {
        (lo, true)
    } else if x > hi {
        (hi, true)
    } else {
        (x, false)
    }
}

/// Reduction of the linear model's sum of squares, ‖r‖² − ‖r + J s‖², for `s = trial − p`.
fn reduction(jac: &DMatrix<f64>, r: &DVector<f64>, p: &[f64], trial: &[f64]) -> f64 {
    let s = DVector::from_iterator(p.len(), trial.iter().zip(p).map(|(t, x)| t - x));
    let js = jac * s;
    -(2.0 * r.dot(&js) + js.norm_squared())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    // ---------------------------------------------------------------------------------------
    // The test problems of Moré, Garbow & Hillstrom (1981), "Testing unconstrained
    // optimization software", ACM TOMS 7(1), with their standard start points.
    // ---------------------------------------------------------------------------------------

    struct Mgh {
        name: &'static str,
        m: usize,
        x0: &'static [f64],
        /// The published minimum of Σ rᵢ², to its published digits.
        published: &'static str,
        /// For a published 0: the largest Σ rᵢ² accepted.
        zero_tol: f64,
        f: fn(&[f64], &mut [f64]),
        j: fn(&[f64], &mut DMatrix<f64>),
    }

    fn rosenbrock(x: &[f64], r: &mut [f64]) {
        r[0] = 10.0 * (x[1] - x[0] * x[0]);
        r[1] = 1.0 - x[0];
    }
    fn rosenbrock_j(x: &[f64], j: &mut DMatrix<f64>) {
        j[(0, 0)] = -20.0 * x[0];
        j[(0, 1)] = 10.0;
        j[(1, 0)] = -1.0;
    }

    fn freudenstein_roth(x: &[f64], r: &mut [f64]) {
        r[0] = -13.0 + x[0] + ((5.0 - x[1]) * x[1] - 2.0) * x[1];
        r[1] = -29.0 + x[0] + ((x[1] + 1.0) * x[1] - 14.0) * x[1];
    }
    fn freudenstein_roth_j(x: &[f64], j: &mut DMatrix<f64>) {
        j[(0, 0)] = 1.0;
        j[(0, 1)] = x[1] * (10.0 - 3.0 * x[1]) - 2.0;
        j[(1, 0)] = 1.0;
        j[(1, 1)] = x[1] * (3.0 * x[1] + 2.0) - 14.0;
    }

    fn powell_singular(x: &[f64], r: &mut [f64]) {
        r[0] = x[0] + 10.0 * x[1];
        r[1] = 5f64.sqrt() * (x[2] - x[3]);
        r[2] = (x[1] - 2.0 * x[2]).powi(2);
        r[3] = 10f64.sqrt() * (x[0] - x[3]).powi(2);
    }
    fn powell_singular_j(x: &[f64], j: &mut DMatrix<f64>) {
        let (a, b) = (x[1] - 2.0 * x[2], x[0] - x[3]);
        j[(0, 0)] = 1.0;
        j[(0, 1)] = 10.0;
        j[(1, 2)] = 5f64.sqrt();
        j[(1, 3)] = -(5f64.sqrt());
        j[(2, 1)] = 2.0 * a;
        j[(2, 2)] = -4.0 * a;
        j[(3, 0)] = 2.0 * 10f64.sqrt() * b;
        j[(3, 3)] = -2.0 * 10f64.sqrt() * b;
    }

    fn helical_valley(x: &[f64], r: &mut [f64]) {
        let tpi = 2.0 * std::f64::consts::PI;
        let theta = if x[0] > 0.0 {
            (x[1] / x[0]).atan() / tpi
        } else if x[0] < 0.0 {
            (x[1] / x[0]).atan() / tpi + 0.5
        } else {
            0.25f64.copysign(x[1])
        };
        r[0] = 10.0 * (x[2] - 10.0 * theta);
        r[1] = 10.0 * ((x[0] * x[0] + x[1] * x[1]).sqrt() - 1.0);
        r[2] = x[2];
    }
    fn helical_valley_j(x: &[f64], j: &mut DMatrix<f64>) {
        let tpi = 2.0 * std::f64::consts::PI;
        let rho2 = x[0] * x[0] + x[1] * x[1];
        let rho = rho2.sqrt();
        j[(0, 0)] = 100.0 * x[1] / (tpi * rho2);
        j[(0, 1)] = -100.0 * x[0] / (tpi * rho2);
        j[(0, 2)] = 10.0;
        j[(1, 0)] = 10.0 * x[0] / rho;
        j[(1, 1)] = 10.0 * x[1] / rho;
        j[(2, 2)] = 1.0;
    }

    const BARD_Y: [f64; 15] = [
        0.14, 0.18, 0.22, 0.25, 0.29, 0.32, 0.35, 0.39, 0.37, 0.58, 0.73, 0.96, 1.34, 2.10, 4.39,
    ];
    fn bard_uvw(i: usize) -> (f64, f64, f64) {
        let u = (i + 1) as f64;
        let v = 16.0 - u;
        (u, v, u.min(v))
    }
    fn bard(x: &[f64], r: &mut [f64]) {
        for (i, y) in BARD_Y.iter().enumerate() {
            let (u, v, w) = bard_uvw(i);
            r[i] = y - (x[0] + u / (v * x[1] + w * x[2]));
        }
    }
    fn bard_j(x: &[f64], j: &mut DMatrix<f64>) {
        for i in 0..15 {
            let (u, v, w) = bard_uvw(i);
            let d = (v * x[1] + w * x[2]).powi(2);
            j[(i, 0)] = -1.0;
            j[(i, 1)] = u * v / d;
            j[(i, 2)] = u * w / d;
        }
    }

    const KO_Y: [f64; 11] = [
        0.1957, 0.1947, 0.1735, 0.1600, 0.0844, 0.0627, 0.0456, 0.0342, 0.0323, 0.0235, 0.0246,
    ];
    const KO_U: [f64; 11] = [
        4.0, 2.0, 1.0, 0.5, 0.25, 0.167, 0.125, 0.1, 0.0833, 0.0714, 0.0625,
    ];
    fn kowalik_osborne(x: &[f64], r: &mut [f64]) {
        for i in 0..11 {
            let u = KO_U[i];
            r[i] = KO_Y[i] - x[0] * (u * u + u * x[1]) / (u * u + u * x[2] + x[3]);
        }
    }
    fn kowalik_osborne_j(x: &[f64], j: &mut DMatrix<f64>) {
        for i in 0..11 {
            let u = KO_U[i];
            let num = u * u + u * x[1];
            let den = u * u + u * x[2] + x[3];
            j[(i, 0)] = -num / den;
            j[(i, 1)] = -x[0] * u / den;
            j[(i, 2)] = x[0] * num * u / (den * den);
            j[(i, 3)] = x[0] * num / (den * den);
        }
    }

    const MEYER_Y: [f64; 16] = [
        34780.0, 28610.0, 23650.0, 19630.0, 16370.0, 13720.0, 11540.0, 9744.0, 8261.0, 7030.0,
        6005.0, 5147.0, 4427.0, 3820.0, 3307.0, 2872.0,
    ];
    fn meyer(x: &[f64], r: &mut [f64]) {
        for (i, y) in MEYER_Y.iter().enumerate() {
            let t = 45.0 + 5.0 * (i + 1) as f64;
            r[i] = x[0] * (x[1] / (t + x[2])).exp() - y;
        }
    }
    fn meyer_j(x: &[f64], j: &mut DMatrix<f64>) {
        for i in 0..16 {
            let d = 45.0 + 5.0 * (i + 1) as f64 + x[2];
            let e = (x[1] / d).exp();
            j[(i, 0)] = e;
            j[(i, 1)] = x[0] * e / d;
            j[(i, 2)] = -x[0] * e * x[1] / (d * d);
        }
    }

    fn box3d(x: &[f64], r: &mut [f64]) {
        for (i, ri) in r.iter_mut().enumerate() {
            let t = 0.1 * (i + 1) as f64;
            *ri = (-t * x[0]).exp() - (-t * x[1]).exp() - x[2] * ((-t).exp() - (-10.0 * t).exp());
        }
    }
    fn box3d_j(x: &[f64], j: &mut DMatrix<f64>) {
        for i in 0..j.nrows() {
            let t = 0.1 * (i + 1) as f64;
            j[(i, 0)] = -t * (-t * x[0]).exp();
            j[(i, 1)] = t * (-t * x[1]).exp();
            j[(i, 2)] = -((-t).exp() - (-10.0 * t).exp());
        }
    }

    fn jennrich_sampson(x: &[f64], r: &mut [f64]) {
        for (i, ri) in r.iter_mut().enumerate() {
            let k = (i + 1) as f64;
            *ri = 2.0 + 2.0 * k - ((k * x[0]).exp() + (k * x[1]).exp());
        }
    }
    fn jennrich_sampson_j(x: &[f64], j: &mut DMatrix<f64>) {
        for i in 0..j.nrows() {
            let k = (i + 1) as f64;
            j[(i, 0)] = -k * (k * x[0]).exp();
            j[(i, 1)] = -k * (k * x[1]).exp();
        }
    }

    fn brown_dennis(x: &[f64], r: &mut [f64]) {
        for (i, ri) in r.iter_mut().enumerate() {
            let t = (i + 1) as f64 / 5.0;
            let a = x[0] + t * x[1] - t.exp();
            let b = x[2] + x[3] * t.sin() - t.cos();
            *ri = a * a + b * b;
        }
    }
    fn brown_dennis_j(x: &[f64], j: &mut DMatrix<f64>) {
        for i in 0..j.nrows() {
            let t = (i + 1) as f64 / 5.0;
            let a = x[0] + t * x[1] - t.exp();
            let b = x[2] + x[3] * t.sin() - t.cos();
            j[(i, 0)] = 2.0 * a;
            j[(i, 1)] = 2.0 * a * t;
            j[(i, 2)] = 2.0 * b;
            j[(i, 3)] = 2.0 * b * t.sin();
        }
    }

    const OSBORNE1_Y: [f64; 33] = [
        0.844, 0.908, 0.932, 0.936, 0.925, 0.908, 0.881, 0.850, 0.818, 0.784, 0.751, 0.718, 0.685,
        0.658, 0.628, 0.603, 0.580, 0.558, 0.538, 0.522, 0.506, 0.490, 0.478, 0.467, 0.457, 0.448,
        0.438, 0.431, 0.424, 0.420, 0.414, 0.411, 0.406,
    ];
    fn osborne1(x: &[f64], r: &mut [f64]) {
        for (i, y) in OSBORNE1_Y.iter().enumerate() {
            let t = 10.0 * i as f64;
            r[i] = y - (x[0] + x[1] * (-t * x[3]).exp() + x[2] * (-t * x[4]).exp());
        }
    }
    fn osborne1_j(x: &[f64], j: &mut DMatrix<f64>) {
        for i in 0..33 {
            let t = 10.0 * i as f64;
            let (e4, e5) = ((-t * x[3]).exp(), (-t * x[4]).exp());
            j[(i, 0)] = -1.0;
            j[(i, 1)] = -e4;
            j[(i, 2)] = -e5;
            j[(i, 3)] = x[1] * t * e4;
            j[(i, 4)] = x[2] * t * e5;
        }
    }

    fn mgh_problems() -> Vec<Mgh> {
        vec![
            Mgh {
                name: "Rosenbrock",
                m: 2,
                x0: &[-1.2, 1.0],
                published: "0",
                zero_tol: 1e-24,
                f: rosenbrock,
                j: rosenbrock_j,
            },
            Mgh {
                name: "Freudenstein-Roth",
                m: 2,
                x0: &[0.5, -2.0],
                published: "48.9842",
                zero_tol: 0.0,
                f: freudenstein_roth,
                j: freudenstein_roth_j,
            },
            Mgh {
                name: "Powell singular",
                m: 4,
                x0: &[3.0, -1.0, 0.0, 1.0],
                published: "0",
                zero_tol: 1e-24,
                f: powell_singular,
                j: powell_singular_j,
            },
            Mgh {
                name: "helical valley",
                m: 3,
                x0: &[-1.0, 0.0, 0.0],
                published: "0",
                zero_tol: 1e-24,
                f: helical_valley,
                j: helical_valley_j,
            },
            Mgh {
                name: "Bard",
                m: 15,
                x0: &[1.0, 1.0, 1.0],
                published: "8.21487e-3",
                zero_tol: 0.0,
                f: bard,
                j: bard_j,
            },
            Mgh {
                name: "Kowalik-Osborne",
                m: 11,
                x0: &[0.25, 0.39, 0.415, 0.39],
                published: "3.07505e-4",
                zero_tol: 0.0,
                f: kowalik_osborne,
                j: kowalik_osborne_j,
            },
            Mgh {
                name: "Meyer",
                m: 16,
                x0: &[0.02, 4000.0, 250.0],
                published: "87.9458",
                zero_tol: 0.0,
                f: meyer,
                j: meyer_j,
            },
            Mgh {
                name: "Box 3-D",
                m: 10,
                x0: &[0.0, 10.0, 20.0],
                published: "0",
                zero_tol: 1e-24,
                f: box3d,
                j: box3d_j,
            },
            Mgh {
                name: "Jennrich-Sampson",
                m: 10,
                x0: &[0.3, 0.4],
                published: "124.362",
                zero_tol: 0.0,
                f: jennrich_sampson,
                j: jennrich_sampson_j,
            },
            Mgh {
                name: "Brown-Dennis",
                m: 20,
                x0: &[25.0, 5.0, -5.0, -1.0],
                published: "85822.2",
                zero_tol: 0.0,
                f: brown_dennis,
                j: brown_dennis_j,
            },
            Mgh {
                name: "Osborne 1",
                m: 33,
                x0: &[0.5, 1.5, -1.0, 0.01, 0.02],
                published: "5.46489e-5",
                zero_tol: 0.0,
                f: osborne1,
                j: osborne1_j,
            },
        ]
    }

    /// Whether `got` agrees with `published` to its published digits (for a published 0: at
    /// most `zero_tol`). Moré, Garbow & Hillstrom truncate rather than round (Meyer's minimum
    /// is 87.945855…, published 87.9458), so `got` must lie in `[published, published + one
    /// unit in the last digit)`, less a rounding allowance below.
    fn matches_published(got: f64, published: &str, zero_tol: f64) -> bool {
        let want: f64 = published.parse().unwrap();
        if want == 0.0 {
            return got <= zero_tol;
        }
        let (mantissa, exp) = match published.split_once('e') {
            Some((a, e)) => (a, e.parse::<i32>().unwrap()),
            None => (published, 0),
        };
        let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
        let unit = 10f64.powi(exp - decimals);
        got >= want * (1.0 - 1e-12) && got < want + unit
    }

    fn solve_mgh(p: &Mgh, analytic: bool, max_evaluations: Option<usize>) -> Solution {
        let mut problem = Problem::new(p.x0.len(), p.m, p.f);
        if analytic {
            problem = problem.with_jacobian(p.j);
        }
        let options = Options {
            max_evaluations,
            ..Options::default()
        };
        problem.solve(p.x0, &options).unwrap()
    }

    fn report_line(p: &Mgh, s: &Solution, how: &str) -> String {
        format!(
            "{:<18} {how:<8} Σr² = {:<16.9e} published {:<11} iterations {:>3}, evaluations {:>4}, \
             Jacobians {:>3}, {}",
            p.name,
            s.sum_of_squares(),
            p.published,
            s.iterations,
            s.evaluations,
            s.jacobian_evaluations,
            s.stop
        )
    }

    #[test]
    fn mgh_problems_with_analytic_jacobians_reach_the_published_minima() {
        let mut failures = Vec::new();
        for p in mgh_problems() {
            let s = solve_mgh(&p, true, None);
            eprintln!("{}", report_line(&p, &s, "analytic"));
            if !s.converged() || !matches_published(s.sum_of_squares(), p.published, p.zero_tol) {
                failures.push(p.name);
            }
        }
        assert!(failures.is_empty(), "failed: {failures:?}");
    }

    #[test]
    fn mgh_problems_with_finite_differences_reach_the_published_minima() {
        // With MINPACK's budget of 200·(n+1) evaluations, as for MINPACK's lmdif, two do not
        // finish: Brown–Dennis (a large-residual problem, linear convergence) needs a little
        // more, and Powell singular (singular Jacobian at the minimum 0, where no relative
        // tolerance can fire) crawls on once Σr² is down to ~1e-47.
        let mut failures = Vec::new();
        for p in mgh_problems() {
            let s = solve_mgh(&p, false, None);
            eprintln!("{}", report_line(&p, &s, "fd"));
            let sum = s.sum_of_squares();
            match p.name {
                "Brown-Dennis" => {
                    assert_eq!(s.stop, Stop::MaxEvaluations);
                    let s = solve_mgh(&p, false, Some(2000));
                    eprintln!("{}", report_line(&p, &s, "fd 2000"));
                    if !s.converged() || !matches_published(s.sum_of_squares(), p.published, 0.0) {
                        failures.push(p.name);
                    }
                }
                "Powell singular" => {
                    assert_eq!(s.stop, Stop::MaxEvaluations);
                    assert!(sum < 1e-40, "{sum:e}");
                }
                _ => {
                    if !s.converged() || !matches_published(sum, p.published, p.zero_tol) {
                        failures.push(p.name);
                    }
                }
            }
        }
        assert!(failures.is_empty(), "failed: {failures:?}");
    }

    #[test]
    fn freudenstein_roth_stops_at_its_local_minimum() {
        let p = &mgh_problems()[1];
        let s = solve_mgh(p, true, None);
        assert!((s.params[0] - 11.4125).abs() < 1e-4, "{:?}", s.params);
        assert!((s.params[1] + 0.89683).abs() < 1e-5, "{:?}", s.params);
    }

    #[test]
    fn analytic_jacobians_match_finite_differences_at_the_start_points() {
        for p in mgh_problems() {
            let n = p.x0.len();
            let mut analytic = DMatrix::zeros(p.m, n);
            (p.j)(p.x0, &mut analytic);
            let mut problem = Problem::new(n, p.m, p.f);
            let mut r = DVector::zeros(p.m);
            let mut counts = Counts::default();
            problem.eval(p.x0, &mut r, &mut counts);
            let mut fd = DMatrix::zeros(p.m, n);
            let inf = vec![f64::INFINITY; n];
            let ninf = vec![f64::NEG_INFINITY; n];
            let options = Options::default();
            problem
                .jacobian_at(p.x0, &r, &ninf, &inf, &options, &mut fd, &mut counts, true)
                .unwrap();
            assert_eq!(counts.evaluations, n + 1);
            let scale = analytic.amax().max(1e-300);
            let err = (&fd - &analytic).amax() / scale;
            assert!(err < 1e-5, "{}: relative Jacobian error {err:e}", p.name);
        }
    }

    // ---------------------------------------------------------------------------------------
    // Bounds
    // ---------------------------------------------------------------------------------------

    /// Projected-gradient KKT check: free parameters' gradients ≈ 0 (relative to ‖J‖‖r‖), and
    /// those on a bound pushed outwards (or ≈ 0).
    fn assert_kkt(s: &Solution, tol: f64) {
        let r = DVector::from_column_slice(&s.residuals);
        let g = s.jacobian.tr_mul(&r);
        let rn = enorm(s.residuals.iter().copied());
        for j in 0..s.params.len() {
            let cn = enorm(s.jacobian.column(j).iter().copied());
            let cosine = g[j] / (cn * rn).max(f64::MIN_POSITIVE);
            match s.at_bound[j] {
                None => assert!(
                    cosine.abs() <= tol,
                    "free p[{j}]: gradient cosine {cosine:e}"
                ),
                Some(BoundSide::Lower) => assert!(cosine >= -tol, "p[{j}] at lower: {cosine:e}"),
                Some(BoundSide::Upper) => assert!(cosine <= tol, "p[{j}] at upper: {cosine:e}"),
            }
        }
    }

    #[test]
    fn rosenbrock_with_x0_at_most_half_ends_on_the_bound_with_kkt_satisfied() {
        for analytic in [true, false] {
            let mut problem = Problem::new(2, 2, rosenbrock)
                .with_bounds(&[f64::NEG_INFINITY; 2], &[0.5, f64::INFINITY]);
            if analytic {
                problem = problem.with_jacobian(rosenbrock_j);
            }
            let s = problem.solve(&[-1.2, 1.0], &Options::default()).unwrap();
            assert!(s.converged(), "{}", s.stop);
            assert_eq!(s.params[0], 0.5);
            assert!((s.params[1] - 0.25).abs() < 1e-10, "{:?}", s.params);
            assert!((s.sum_of_squares() - 0.25).abs() < 1e-12);
            assert_eq!(s.at_bound, vec![Some(BoundSide::Upper), None]);
            assert_kkt(&s, 1e-8);
            // The bound is active: the gradient pushes p[0] out of the box.
            let g0 = s.jacobian[(0, 0)] * s.residuals[0] + s.jacobian[(1, 0)] * s.residuals[1];
            assert!(g0 < -0.1, "gradient {g0}");
            let se = s.standard_errors();
            assert_eq!(se[0], StandardError::AtBound(BoundSide::Upper));
            assert!(matches!(se[1], StandardError::Finite(_)), "{se:?}");
            eprintln!(
                "bounded Rosenbrock ({}): Σr² = {:e}, iterations {}, evaluations {}, {}",
                if analytic { "analytic" } else { "fd" },
                s.sum_of_squares(),
                s.iterations,
                s.evaluations,
                s.stop
            );
        }
    }

    #[test]
    fn exponential_whose_unconstrained_minimum_is_outside_ends_on_two_bounds() {
        // y = 2·exp(-t); the box a ≤ 1.5, b ≥ 1.2 excludes (2, 1): with either held the other
        // wants to cross its bound, so the minimum is the corner.
        let t: Vec<f64> = (0..=20).map(|i| 0.25 * i as f64).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.0 * (-t).exp()).collect();
        let f = |p: &[f64], r: &mut [f64]| {
            for i in 0..t.len() {
                r[i] = p[0] * (-p[1] * t[i]).exp() - y[i];
            }
        };
        for analytic in [true, false] {
            let mut problem = Problem::new(2, t.len(), f).with_bounds(&[0.0, 1.2], &[1.5, 5.0]);
            if analytic {
                problem = problem.with_jacobian(|p: &[f64], j: &mut DMatrix<f64>| {
                    for i in 0..t.len() {
                        let e = (-p[1] * t[i]).exp();
                        j[(i, 0)] = e;
                        j[(i, 1)] = -p[0] * t[i] * e;
                    }
                });
            }
            let s = problem.solve(&[0.5, 3.0], &Options::default()).unwrap();
            assert!(s.converged(), "{}", s.stop);
            assert_eq!(s.params, vec![1.5, 1.2]);
            assert_eq!(
                s.at_bound,
                vec![Some(BoundSide::Upper), Some(BoundSide::Lower)]
            );
            assert_kkt(&s, 1e-12);
            let r = DVector::from_column_slice(&s.residuals);
            let g = s.jacobian.tr_mul(&r);
            assert!(g[0] < 0.0 && g[1] > 0.0, "gradient {g}");
            assert_eq!(
                s.standard_errors(),
                vec![
                    StandardError::AtBound(BoundSide::Upper),
                    StandardError::AtBound(BoundSide::Lower)
                ]
            );
            eprintln!(
                "two-bound exponential ({}): Σr² = {:e}, iterations {}, evaluations {}, {}",
                if analytic { "analytic" } else { "fd" },
                s.sum_of_squares(),
                s.iterations,
                s.evaluations,
                s.stop
            );
        }
    }

    #[test]
    fn start_is_clamped_and_coinciding_bounds_fix_a_parameter() {
        // Rosenbrock with x1 fixed at 2 and x0 started far outside [-3, 3]: from the clamped
        // start 3 it goes to the minimum near √2 of 100(2 − x0²)² + (1 − x0)².
        let mut seen = Vec::new();
        let mut problem = Problem::new(2, 2, |x: &[f64], r: &mut [f64]| {
            seen.push(x.to_vec());
            rosenbrock(x, r);
        })
        .with_bounds(&[-3.0, 2.0], &[3.0, 2.0]);
        let s = problem.solve(&[100.0, 5.0], &Options::default()).unwrap();
        drop(problem);
        assert_eq!(seen[0], vec![3.0, 2.0]);
        assert!(
            seen.iter()
                .all(|x| (-3.0..=3.0).contains(&x[0]) && x[1] == 2.0)
        );
        assert!(s.converged(), "{}", s.stop);
        assert!((s.params[0] - 2f64.sqrt()).abs() < 1e-2, "{:?}", s.params);
        assert_eq!(s.at_bound, vec![None, Some(BoundSide::Lower)]);
        assert_kkt(&s, 1e-6);
        let se = s.standard_errors();
        assert_eq!(se[1], StandardError::AtBound(BoundSide::Lower));
        assert!(matches!(se[0], StandardError::Finite(_)), "{se:?}");
    }

    #[test]
    fn finite_differences_step_backwards_on_an_upper_bound() {
        // The model is undefined above the bound (NaN), and the minimum is on it.
        let mut problem = Problem::new(1, 2, |x: &[f64], r: &mut [f64]| {
            let v = if x[0] > 1.0 { f64::NAN } else { x[0] };
            r[0] = v - 3.0;
            r[1] = 2.0 * (v - 3.0);
        })
        .with_bounds(&[0.0], &[1.0]);
        let s = problem.solve(&[0.2], &Options::default()).unwrap();
        assert!(s.converged(), "{}", s.stop);
        assert_eq!(s.params, vec![1.0]);
        assert_eq!(s.at_bound, vec![Some(BoundSide::Upper)]);
        assert!((s.jacobian[(0, 0)] - 1.0).abs() < 1e-6);
        assert!((s.jacobian[(1, 0)] - 2.0).abs() < 1e-6);
    }

    // ---------------------------------------------------------------------------------------
    // Non-finite trial points, limits, errors
    // ---------------------------------------------------------------------------------------

    #[test]
    fn a_non_finite_trial_residual_is_a_rejected_step() {
        // ln(p) - ln 2 from p = 10: the Gauss-Newton step lands at p < 0, where ln is NaN.
        let mut nan_seen = false;
        let mut problem = Problem::new(1, 1, |x: &[f64], r: &mut [f64]| {
            r[0] = x[0].ln() - 2f64.ln();
            nan_seen |= r[0].is_nan();
        })
        .with_jacobian(|x: &[f64], j: &mut DMatrix<f64>| j[(0, 0)] = 1.0 / x[0]);
        let s = problem.solve(&[10.0], &Options::default()).unwrap();
        drop(problem);
        assert!(nan_seen, "the test should reach a NaN trial point");
        assert!(s.converged(), "{}", s.stop);
        assert!((s.params[0] - 2.0).abs() < 1e-10, "{:?}", s.params);
    }

    #[test]
    fn iteration_and_evaluation_limits_are_reported_as_not_converged() {
        let o = Options {
            max_iterations: 3,
            ..Options::default()
        };
        let s = Problem::new(2, 2, rosenbrock)
            .with_jacobian(rosenbrock_j)
            .solve(&[-1.2, 1.0], &o)
            .unwrap();
        assert_eq!(s.stop, Stop::MaxIterations);
        assert!(!s.converged());
        assert_eq!(s.iterations, 3);

        let o = Options {
            max_evaluations: Some(5),
            ..Options::default()
        };
        let s = Problem::new(2, 2, rosenbrock)
            .solve(&[-1.2, 1.0], &o)
            .unwrap();
        assert_eq!(s.stop, Stop::MaxEvaluations);
        assert!(!s.converged());
        assert!(
            s.evaluations >= 5 && s.evaluations <= 5 + 2 * 2,
            "{}",
            s.evaluations
        );
        // The returned Jacobian is the one at the returned point.
        let mut j = DMatrix::zeros(2, 2);
        rosenbrock_j(&s.params, &mut j);
        assert!((&s.jacobian - j).amax() < 1e-5);
    }

    fn message(e: Error) -> String {
        e.to_string()
    }

    #[test]
    fn bad_input_is_one_clear_error() {
        let o = Options::default();
        let e = Problem::new(3, 2, |_: &[f64], _: &mut [f64]| {}).solve(&[0.0; 3], &o);
        assert_eq!(
            message(e.unwrap_err()),
            "invalid number of residuals m = 2: allowed >= the number of parameters n = 3"
        );
        let e = Problem::new(0, 2, |_: &[f64], _: &mut [f64]| {}).solve(&[], &o);
        assert!(message(e.unwrap_err()).contains("number of parameters n = 0"));

        let e = Problem::new(2, 2, rosenbrock)
            .with_bounds(&[0.0, 1.0], &[1.0, 0.5])
            .solve(&[0.0, 0.0], &o);
        assert_eq!(
            message(e.unwrap_err()),
            "invalid bounds of parameter 1 (lower, upper) = (1, 0.5): allowed lower <= upper"
        );
        let e = Problem::new(2, 2, rosenbrock)
            .with_bounds(&[0.0, f64::NAN], &[1.0, 1.0])
            .solve(&[0.0, 0.0], &o);
        assert!(message(e.unwrap_err()).contains("lower bound lower[1] = NaN"));
        let e = Problem::new(2, 2, rosenbrock)
            .with_bounds(&[0.0], &[1.0])
            .solve(&[0.0, 0.0], &o);
        assert!(message(e.unwrap_err()).contains("length of the lower bounds = 1"));

        let e = Problem::new(2, 2, rosenbrock).solve(&[f64::NAN, 0.0], &o);
        assert_eq!(
            message(e.unwrap_err()),
            "invalid start point p[0] = NaN: allowed a finite number (it is clamped into the bounds)"
        );
        let e = Problem::new(2, 2, rosenbrock).solve(&[0.0], &o);
        assert!(message(e.unwrap_err()).contains("length of the start point = 1"));

        let e = Problem::new(1, 2, |x: &[f64], r: &mut [f64]| {
            r[0] = x[0];
            r[1] = (x[0] - 1.0).sqrt();
        })
        .solve(&[0.0], &o);
        let m = message(e.unwrap_err());
        assert!(
            m.starts_with("invalid residual r[1] at the (clamped) start point [0.0] = NaN"),
            "{m}"
        );

        let e = Problem::new(2, 2, rosenbrock)
            .with_jacobian(|_: &[f64], j: &mut DMatrix<f64>| j[(1, 0)] = f64::INFINITY)
            .solve(&[0.0, 0.0], &o);
        assert!(message(e.unwrap_err()).contains("Jacobian entry J[1, 0]"));
        let e = Problem::new(2, 2, rosenbrock)
            .with_jacobian(|_: &[f64], j: &mut DMatrix<f64>| *j = DMatrix::zeros(3, 2))
            .solve(&[0.0, 0.0], &o);
        assert!(message(e.unwrap_err()).contains("shape of the Jacobian"));

        for (bad, name) in [
            (
                Options {
                    ftol: -1.0,
                    ..o.clone()
                },
                "ftol",
            ),
            (
                Options {
                    xtol: f64::NAN,
                    ..o.clone()
                },
                "xtol",
            ),
            (
                Options {
                    gtol: f64::INFINITY,
                    ..o.clone()
                },
                "gtol",
            ),
            (
                Options {
                    step_bound_factor: 0.0,
                    ..o.clone()
                },
                "step_bound_factor",
            ),
            (
                Options {
                    fd_relative_step: 0.0,
                    ..o.clone()
                },
                "fd_relative_step",
            ),
            (
                Options {
                    max_iterations: 0,
                    ..o.clone()
                },
                "max_iterations",
            ),
            (
                Options {
                    max_evaluations: Some(0),
                    ..o.clone()
                },
                "max_evaluations",
            ),
        ] {
            let e = Problem::new(2, 2, rosenbrock).solve(&[0.0, 0.0], &bad);
            let m = message(e.unwrap_err());
            assert!(m.starts_with(&format!("invalid {name} = ")), "{m}");
        }
    }

    #[test]
    fn zero_residual_at_the_start_stops_at_once() {
        let s = Problem::new(2, 2, rosenbrock)
            .solve(&[1.0, 1.0], &Options::default())
            .unwrap();
        assert_eq!(s.stop, Stop::Gtol);
        assert_eq!(s.params, vec![1.0, 1.0]);
        assert_eq!(s.iterations, 0);
    }

    // ---------------------------------------------------------------------------------------
    // Standard errors
    // ---------------------------------------------------------------------------------------

    #[test]
    fn rank_deficient_jacobian_flags_the_unidentifiable_parameters() {
        // Only p0 + p1 is seen; p2 is identifiable.
        let f = |p: &[f64], r: &mut [f64]| {
            for (i, ri) in r.iter_mut().enumerate() {
                let t = i as f64;
                *ri = (p[0] + p[1]) * t + p[2] - (1.0 + 0.5 * t + 0.01 * (t * 1.3).sin());
            }
        };
        for analytic in [true, false] {
            let mut problem = Problem::new(3, 8, f);
            if analytic {
                problem = problem.with_jacobian(|_: &[f64], j: &mut DMatrix<f64>| {
                    for i in 0..8 {
                        j[(i, 0)] = i as f64;
                        j[(i, 1)] = i as f64;
                        j[(i, 2)] = 1.0;
                    }
                });
            }
            let s = problem
                .solve(&[0.3, -1.0, 0.0], &Options::default())
                .unwrap();
            assert!(s.converged(), "{}", s.stop);
            let se = s.standard_errors();
            assert_eq!(se[0], StandardError::Unidentifiable, "{se:?}");
            assert_eq!(se[1], StandardError::Unidentifiable, "{se:?}");
            assert_eq!(se[0].value(), Some(f64::INFINITY));
            let StandardError::Finite(v) = se[2] else {
                panic!("{se:?}")
            };
            assert!(v.is_finite() && v > 0.0);
        }
        // No residual degree of freedom left: no s², so no error either.
        let s = Problem::new(2, 2, rosenbrock)
            .solve(&[-1.2, 1.0], &Options::default())
            .unwrap();
        assert_eq!(s.standard_errors(), vec![StandardError::Unidentifiable; 2]);
    }

    // ---------------------------------------------------------------------------------------
    // Properties
    // ---------------------------------------------------------------------------------------

    /// A random column-scaled linear least-squares problem `A p ≈ b`, `1 ≤ n ≤ max_n`.
    fn linear_problem(max_n: usize) -> impl Strategy<Value = (DMatrix<f64>, DVector<f64>)> {
        (1usize..=max_n, 2usize..=12).prop_flat_map(|(n, extra)| {
            let m = n + extra;
            (
                proptest::collection::vec(-1.0f64..1.0, m * n),
                proptest::collection::vec(-3i32..=3, n),
                proptest::collection::vec(-1.0f64..1.0, m),
            )
                .prop_map(move |(a, scales, b)| {
                    let a = DMatrix::from_fn(m, n, |i, j| a[i + m * j] * 10f64.powi(scales[j]));
                    (a, DVector::from_vec(b))
                })
        })
    }

    /// The least-squares solution of `A x ≈ b` by nalgebra's SVD, on the column-equilibrated
    /// matrix (nalgebra's SVD of the raw, badly column-scaled one loses digits).
    fn svd_solve(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
        let (m, n) = a.shape();
        let scale: Vec<f64> = (0..n).map(|j| a.column(j).norm().max(1e-300)).collect();
        let ahat = DMatrix::from_fn(m, n, |i, j| a[(i, j)] / scale[j]);
        let x = ahat.svd(true, true).solve(b, 0.0).unwrap();
        DVector::from_fn(n, |j, _| x[j] / scale[j])
    }

    fn scaled_condition(a: &DMatrix<f64>) -> f64 {
        let mut s = a.clone();
        for mut c in s.column_iter_mut() {
            let nrm = c.norm();
            c /= nrm;
        }
        let sv = s.singular_values();
        sv.max() / sv.min()
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 256,
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        #[test]
        fn linear_least_squares_matches_svd_and_closed_form_errors(
            (a, b) in linear_problem(5),
            fd in any::<bool>(),
        ) {
            let (m, n) = a.shape();
            let cond = scaled_condition(&a);
            prop_assume!(cond < 1e6);
            let exact = svd_solve(&a, &b);
            let f = |p: &[f64], r: &mut [f64]| {
                let res = &a * DVector::from_column_slice(p) - &b;
                r.copy_from_slice(res.as_slice());
            };
            let mut problem = Problem::new(n, m, f);
            if !fd {
                problem = problem.with_jacobian(|_: &[f64], j: &mut DMatrix<f64>| j.copy_from(&a));
            }
            let s = problem.solve(&vec![0.0; n], &Options::default()).unwrap();
            prop_assert!(s.converged(), "{}", s.stop);
            let r = &a * &exact - &b;
            let excess = s.sum_of_squares() / r.norm_squared().max(1e-300) - 1.0;
            let limit = if fd { 1e-6 } else { 1e-12 };
            prop_assert!(excess <= limit, "Σr² {} vs {}", s.sum_of_squares(), r.norm_squared());
            // Tolerances in column-scaled units. A forward difference with MINPACK's step
            // √ε·|pⱼ| has a relative error of about √ε·(rounding level of r)/(|pⱼ|·‖Aⱼ‖) in
            // column j, which moves the minimizer and the errors by up to cond² times that.
            let noise = (a.abs() * exact.abs()).norm() + b.norm();
            let fd_rel = (0..n)
                .map(|j| SQRT_EPS * noise / (exact[j].abs() * a.column(j).norm()))
                .fold(0.0, f64::max);
            let tol = if fd { 1e-6 * cond + 10.0 * cond * cond * fd_rel } else { 1e-9 * cond };
            for j in 0..n {
                let scale = a.column(j).norm();
                let err = (s.params[j] - exact[j]).abs() * scale / b.norm().max(1e-12);
                prop_assert!(
                    err <= tol,
                    "p[{}] = {} vs {}: {:e} > {:e} (fd {}, {})",
                    j, s.params[j], exact[j], err, tol, fd, s.stop
                );
            }
            // Closed form: s²(AᵀA)⁻¹, s² = Σr²/(m − n), at the exact solution, with
            // (AᵀA)⁻¹ = S⁻¹(ÂᵀÂ)⁻¹S⁻¹ from the column-equilibrated Â = A S⁻¹ so that the
            // reference is not spoilt by the column scales of up to 10^±3.
            let s2 = r.norm_squared() / (m - n) as f64;
            let scale = DVector::from_fn(n, |j, _| a.column(j).norm());
            let ahat = DMatrix::from_fn(m, n, |i, j| a[(i, j)] / scale[j]);
            let inv = (ahat.transpose() * &ahat).try_inverse().unwrap();
            let cov = DMatrix::from_fn(n, n, |i, j| inv[(i, j)] / (scale[i] * scale[j])) * s2;
            for (j, e) in s.standard_errors().into_iter().enumerate() {
                let StandardError::Finite(v) = e else {
                    return Err(TestCaseError::fail(format!("se[{j}] = {e:?}")));
                };
                let want = cov[(j, j)].sqrt();
                let rel = if want > 0.0 { (v - want).abs() / want } else { v };
                prop_assert!(
                    rel <= tol,
                    "se[{}] = {} vs {}: {:e} > {:e} (fd {})",
                    j, v, want, rel, tol, fd
                );
            }
        }

        #[test]
        fn bounded_linear_least_squares_matches_active_set_enumeration(
            (a, b) in linear_problem(4),
            lo in proptest::collection::vec(-2.0f64..0.5, 5),
            width in proptest::collection::vec(0.0f64..2.0, 5),
        ) {
            let (m, n) = a.shape();
            prop_assume!(scaled_condition(&a) < 1e5);
            // Bounds in the scaled coordinates, so that they bite whatever the column scale.
            let scale: Vec<f64> = (0..n).map(|j| a.column(j).norm()).collect();
            let lower: Vec<f64> = (0..n).map(|j| lo[j] / scale[j]).collect();
            let upper: Vec<f64> = (0..n).map(|j| (lo[j] + width[j]) / scale[j]).collect();
            let best = enumerate_bounded_ls(&a, &b, &lower, &upper);
            let f = |p: &[f64], r: &mut [f64]| {
                let res = &a * DVector::from_column_slice(p) - &b;
                r.copy_from_slice(res.as_slice());
            };
            let s = Problem::new(n, m, f)
                .with_jacobian(|_: &[f64], j: &mut DMatrix<f64>| j.copy_from(&a))
                .with_bounds(&lower, &upper)
                .solve(&vec![0.0; n], &Options::default())
                .unwrap();
            prop_assert!(s.converged(), "{}", s.stop);
            let want = best.norm_squared().max(1e-300);
            let got = (&a * DVector::from_column_slice(&s.params) - &b).norm_squared();
            prop_assert!(got <= want * (1.0 + 1e-9) + 1e-20, "Σr² {} vs enumeration {}", got, want);
            prop_assert!((got - s.sum_of_squares()).abs() <= 1e-12 * got.max(1e-300));
            assert_kkt(&s, 1e-6);
        }

        #[test]
        fn two_exponentials_are_recovered_within_bounds(
            a1 in 0.5f64..2.0, a2 in 0.5f64..2.0, b1 in 0.2f64..0.5, b2 in 1.5f64..3.0,
            perturb in proptest::collection::vec(0.7f64..1.3, 4),
            b2_max in 1.2f64..4.0,
        ) {
            // Finite differences. The bounds keep the slow term first (b1 ≤ 1 ≤ b2), and the
            // upper bound on b2 cuts off the truth about half the time.
            let truth = [a1, b1, a2, b2];
            let t: Vec<f64> = (0..=50).map(|i| 0.1 * i as f64).collect();
            let y: Vec<f64> =
                t.iter().map(|&t| a1 * (-b1 * t).exp() + a2 * (-b2 * t).exp()).collect();
            let f = |p: &[f64], r: &mut [f64]| {
                for i in 0..t.len() {
                    r[i] = p[0] * (-p[1] * t[i]).exp() + p[2] * (-p[3] * t[i]).exp() - y[i];
                }
            };
            let start: Vec<f64> = truth.iter().zip(&perturb).map(|(x, k)| x * k).collect();
            let s = Problem::new(4, t.len(), f)
                .with_bounds(&[0.0, 0.05, 0.0, 1.0], &[10.0, 1.0, 10.0, b2_max])
                .solve(&start, &Options::default())
                .unwrap();
            prop_assert!(s.converged(), "{}", s.stop);
            if b2 <= b2_max {
                let y2: f64 = y.iter().map(|v| v * v).sum();
                prop_assert!(s.sum_of_squares() <= 1e-16 * y2, "Σr² = {:e}", s.sum_of_squares());
                for j in 0..4 {
                    let err = (s.params[j] - truth[j]).abs();
                    prop_assert!(err <= 1e-5 * truth[j], "{:?} vs {:?}", s.params, truth);
                }
            } else {
                prop_assert_eq!(s.params[3], b2_max);
                prop_assert_eq!(s.at_bound[3], Some(BoundSide::Upper));
                // ftol = 1.49e-8 on the relative cost reduction allows gradient cosines of up to
                // about √ftol; a tight re-solve from there must not find a lower cost.
                assert_kkt(&s, 1e-4);
                let tight = Options { ftol: 1e-15, xtol: 1e-15, ..Options::default() };
                let again = Problem::new(4, t.len(), f)
                    .with_bounds(&[0.0, 0.05, 0.0, 1.0], &[10.0, 1.0, 10.0, b2_max])
                    .solve(&s.params, &tight)
                    .unwrap();
                prop_assert!(again.cost >= s.cost * (1.0 - 1e-7), "{} then {}", s.cost, again.cost);
            }
        }
    }

    /// The bounded linear least-squares minimum by trying every active set (each parameter
    /// free, at its lower or at its upper bound): the residual vector of the best feasible one.
    fn enumerate_bounded_ls(
        a: &DMatrix<f64>,
        b: &DVector<f64>,
        lower: &[f64],
        upper: &[f64],
    ) -> DVector<f64> {
        let (m, n) = a.shape();
        let mut best: Option<DVector<f64>> = None;
        for code in 0..3usize.pow(n as u32) {
            let mut p = vec![0.0; n];
            let mut free = Vec::new();
            let mut c = code;
            for j in 0..n {
                match c % 3 {
                    0 => free.push(j),
                    1 => p[j] = lower[j],
                    _ => p[j] = upper[j],
                }
                c /= 3;
            }
            let rhs = b - a * DVector::from_column_slice(&p);
            if !free.is_empty() {
                let af = DMatrix::from_fn(m, free.len(), |i, k| a[(i, free[k])]);
                let x = svd_solve(&af, &rhs);
                for (k, &j) in free.iter().enumerate() {
                    p[j] = x[k];
                }
            }
            let feasible = (0..n).all(|j| {
                let slack = 1e-12 * (lower[j].abs() + upper[j].abs() + 1.0);
                p[j] >= lower[j] - slack && p[j] <= upper[j] + slack
            });
            if feasible {
                let r = a * DVector::from_column_slice(&p) - b;
                if best
                    .as_ref()
                    .is_none_or(|bst| r.norm_squared() < bst.norm_squared())
                {
                    best = Some(r);
                }
            }
        }
        best.unwrap()
    }
}
