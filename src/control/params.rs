//! Parameters of the PI^λD^μ controller: structure, form (parallel or the thesis's tuning
//! form), gains and orders, how each fractional term is realized, the derivative filter, output
//! limits and anti-windup; their validation and the exact conversions between the two forms.
//!
//! Sign convention: λ and μ are exponents of s. λ ∈ (−2, 0) integrates (λ = −0.9 is s^−0.9),
//! μ ∈ (0, 2) differentiates.
//! - parallel form: `C(s) = Kp + Ki s^λ + Kd s^μ`
//! - tuning form (thesis eq 5.5): `C(s) = Kp [1 + Ki s^λ] + Kd s^μ`

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::fractional::approx::{Method, Rule};
use crate::lti::Discretization;

/// Highest approximation order accepted, for every method: the realization's own limit
/// ([`crate::fractional::approx::MAX_ORDER`]), so that the controller never accepts an order
/// its realization then refuses with another range.
pub const MAX_ORDER: usize = crate::fractional::approx::MAX_ORDER;

/// Which terms the controller has and which orders are free.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Structure {
    /// PI: λ = −1 exactly, no derivative term.
    Pi,
    /// PI^λ: fractional integral, no derivative term.
    PiLambda,
    /// PID: λ = −1 and μ = 1 exactly.
    Pid,
    /// PI^λD^μ: both orders free.
    PiLambdaDmu,
}

impl Structure {
    /// All structures.
    pub const ALL: [Structure; 4] = [
        Structure::Pi,
        Structure::PiLambda,
        Structure::Pid,
        Structure::PiLambdaDmu,
    ];

    /// Display name.
    pub fn name(&self) -> &'static str {
        match self {
            Structure::Pi => "PI",
            Structure::PiLambda => "PI^λ",
            Structure::Pid => "PID",
            Structure::PiLambdaDmu => "PI^λD^μ",
        }
    }

    /// Whether the structure has a derivative term.
    pub fn has_derivative(&self) -> bool {
        matches!(self, Structure::Pid | Structure::PiLambdaDmu)
    }

    /// Whether λ is free (otherwise exactly −1).
    pub fn free_lambda(&self) -> bool {
        matches!(self, Structure::PiLambda | Structure::PiLambdaDmu)
    }

    /// Whether μ is free (otherwise exactly 1, when there is a derivative term).
    pub fn free_mu(&self) -> bool {
        matches!(self, Structure::PiLambdaDmu)
    }
}

impl std::fmt::Display for Structure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the gains are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Form {
    /// `Kp + Ki s^λ + Kd s^μ`.
    Parallel,
    /// `Kp [1 + Ki s^λ] + Kd s^μ` (thesis eq 5.5): the integral gain is relative to Kp.
    Tuning,
}

/// The three gains, read in some [`Form`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

/// Tuning-form gains to parallel-form gains: `Ki_par = Kp · Ki_tun` (exact).
pub fn tuning_to_parallel(g: Gains) -> Gains {
    Gains {
        kp: g.kp,
        ki: g.kp * g.ki,
        kd: g.kd,
    }
}

/// Parallel-form gains to tuning-form gains: `Ki_tun = Ki_par / Kp`. Fails when Kp = 0 and
/// Ki ≠ 0 (a pure integral action has no tuning-form equivalent).
pub fn parallel_to_tuning(g: Gains) -> Result<Gains> {
    if g.kp == 0.0 {
        if g.ki == 0.0 {
            return Ok(g);
        }
        return Err(Error::param(
            "kp",
            g.kp,
            format!(
                "a number > 0 to express Ki = {} in the tuning form Kp [1 + Ki s^λ] + Kd s^μ",
                g.ki
            ),
        ));
    }
    Ok(Gains {
        kp: g.kp,
        ki: g.ki / g.kp,
        kd: g.kd,
    })
}

/// How one fractional term s^α is realized at the controller's sample period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TermRealization {
    /// Approximation method (see `fractional::approx`).
    pub method: Method,
    /// Approximation order N (meaning per method).
    pub order: usize,
    /// Band [ωb, ωh] in rad/s for the band-limited methods (Oustaloup): `None` = the method's
    /// default.
    pub band: Option<(f64, f64)>,
    /// Generating function for CFE/PSE (`None` = the method's default).
    pub rule: Option<Rule>,
    /// How continuous methods are discretized.
    pub discretization: Discretization,
    /// When the order is an integer (λ = −1 or μ = 1 exactly), realize it exactly instead of by
    /// the method: Tustin integrator `T/2 (1 + z⁻¹)/(1 − z⁻¹)`, backward-difference derivative
    /// `(1 − z⁻¹)/T`.
    pub exact_integer: bool,
}

impl Default for TermRealization {
    /// Recursive Tustin (Muir) of order 5, the thesis's choice (tables 6.1, 6.2).
    fn default() -> Self {
        Self {
            method: Method::Muir,
            order: 5,
            band: None,
            rule: None,
            discretization: Discretization::Tustin,
            exact_integer: true,
        }
    }
}

impl TermRealization {
    /// Validates the fields; errors are named `<term>.order`, `<term>.band`.
    pub fn validate(&self, term: &str) -> Result<()> {
        let max = MAX_ORDER;
        if self.order == 0 || self.order > max {
            return Err(Error::param(
                format!("{term}.order"),
                self.order,
                format!("an integer in [1, {max}] for method {}", self.method),
            ));
        }
        if let Some((lo, hi)) = self.band
            && !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo)
        {
            return Err(Error::param(
                format!("{term}.band"),
                format!("({lo}, {hi}) rad/s"),
                "finite (ωb, ωh) with 0 < ωb < ωh, in rad/s",
            ));
        }
        Ok(())
    }
}

/// Output limits `[min, max]` of the controller (e.g. the torque limits).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OutputLimits {
    pub min: f64,
    pub max: f64,
}

impl OutputLimits {
    /// Symmetric limits `[−m, m]`.
    pub fn symmetric(m: f64) -> Self {
        Self { min: -m, max: m }
    }
}

/// What the integral term does while the output saturates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "kebab-case")]
pub enum AntiWindup {
    /// Nothing: the integral keeps integrating (winds up).
    None,
    /// The thesis's scheme: the integral term's input is switched to zero while the output (or
    /// the external torque-saturation flag) saturates.
    Clamp,
    /// Back-calculation: the integral's input gets `tracking_gain · (u_applied − u_unsaturated)`
    /// of the previous sample added. `tracking_gain` in 1/s (for an integer integrator it is
    /// 1/Tt, the tracking time constant's inverse).
    BackCalculation { tracking_gain: f64 },
}

/// Everything that defines a PI^λD^μ controller (serde-able for sessions and the link).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FopidParams {
    pub structure: Structure,
    /// How `kp`, `ki`, `kd` are read.
    pub form: Form,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Integral order, exponent of s, in (−2, 0); exactly −1 for PI and PID.
    pub lambda: f64,
    /// Derivative order, exponent of s, in (0, 2); exactly 1 for PID; unused without a D term.
    pub mu: f64,
    /// Realization of s^λ.
    pub integral: TermRealization,
    /// Realization of s^μ.
    pub derivative: TermRealization,
    /// Time constant Tf (s) of the first-order low-pass `1/(Tf s + 1)` in series with the
    /// derivative term, realized by Tustin; 0 = no filter.
    pub derivative_filter: f64,
    /// Output limits; `None` = unlimited.
    pub limits: Option<OutputLimits>,
    pub anti_windup: AntiWindup,
    /// Time constant (s) with which the small residual left by a live parameter change decays
    /// (see `docs/controller.md`, bumpless changes).
    pub transfer_time: f64,
}

impl Default for FopidParams {
    /// The thesis's traverse-axis fractional PI (table 6.1): Kp 0.6395, Ki 19.6296,
    /// λ = −0.9799, tuning form, Muir N = 5, clamping anti-windup, no limits.
    fn default() -> Self {
        Self {
            structure: Structure::PiLambda,
            form: Form::Tuning,
            kp: 0.6395,
            ki: 19.6296,
            kd: 0.0,
            lambda: -0.9799,
            mu: 1.0,
            integral: TermRealization::default(),
            derivative: TermRealization::default(),
            derivative_filter: 0.0,
            limits: None,
            anti_windup: AntiWindup::Clamp,
            transfer_time: 0.02,
        }
    }
}

fn check_nonnegative(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::param(name, v, "a finite number ≥ 0"))
    }
}

impl FopidParams {
    /// A controller of any structure; `lambda`/`mu` must agree with the structure.
    pub fn new(structure: Structure, form: Form, gains: Gains, lambda: f64, mu: f64) -> Self {
        Self {
            structure,
            form,
            kp: gains.kp,
            ki: gains.ki,
            kd: gains.kd,
            lambda,
            mu,
            ..Self::default()
        }
    }

    /// Integer PI, tuning form `Kp [1 + Ki/s]`.
    pub fn pi(kp: f64, ki: f64) -> Self {
        Self::new(
            Structure::Pi,
            Form::Tuning,
            Gains { kp, ki, kd: 0.0 },
            -1.0,
            1.0,
        )
    }

    /// Fractional PI^λ, tuning form `Kp [1 + Ki s^λ]`.
    pub fn pi_lambda(kp: f64, ki: f64, lambda: f64) -> Self {
        Self::new(
            Structure::PiLambda,
            Form::Tuning,
            Gains { kp, ki, kd: 0.0 },
            lambda,
            1.0,
        )
    }

    /// Integer PID, tuning form `Kp [1 + Ki/s] + Kd s`.
    pub fn pid(kp: f64, ki: f64, kd: f64) -> Self {
        Self::new(
            Structure::Pid,
            Form::Tuning,
            Gains { kp, ki, kd },
            -1.0,
            1.0,
        )
    }

    /// PI^λD^μ, tuning form `Kp [1 + Ki s^λ] + Kd s^μ`.
    pub fn pi_lambda_d_mu(kp: f64, ki: f64, lambda: f64, kd: f64, mu: f64) -> Self {
        Self::new(
            Structure::PiLambdaDmu,
            Form::Tuning,
            Gains { kp, ki, kd },
            lambda,
            mu,
        )
    }

    /// The gains as given (in `self.form`).
    pub fn gains(&self) -> Gains {
        Gains {
            kp: self.kp,
            ki: self.ki,
            kd: self.kd,
        }
    }

    /// The parallel-form gains `Kp + Ki s^λ + Kd s^μ` this controller amounts to.
    pub fn parallel_gains(&self) -> Gains {
        match self.form {
            Form::Parallel => self.gains(),
            Form::Tuning => tuning_to_parallel(self.gains()),
        }
    }

    /// The same controller expressed in `form` (exact conversion of the gains).
    pub fn to_form(&self, form: Form) -> Result<FopidParams> {
        let par = self.parallel_gains();
        let g = match form {
            Form::Parallel => par,
            Form::Tuning => parallel_to_tuning(par)?,
        };
        Ok(FopidParams {
            form,
            kp: g.kp,
            ki: g.ki,
            kd: g.kd,
            ..self.clone()
        })
    }

    /// Checks every field; the error names the field, the value and what is allowed.
    pub fn validate(&self) -> Result<()> {
        check_nonnegative("kp", self.kp)?;
        check_nonnegative("ki", self.ki)?;
        check_nonnegative("kd", self.kd)?;
        if self.structure.free_lambda() {
            if !(self.lambda.is_finite() && self.lambda > -2.0 && self.lambda < 0.0) {
                return Err(Error::param(
                    "lambda",
                    self.lambda,
                    "a finite number in (-2, 0) (exponent of s: -0.9 is s^-0.9, a fractional integral)",
                ));
            }
        } else if self.lambda != -1.0 {
            return Err(Error::param(
                "lambda",
                self.lambda,
                format!(
                    "exactly -1 for structure {} (choose PI^λ or PI^λD^μ for a fractional integral)",
                    self.structure
                ),
            ));
        }
        if self.structure.free_mu() {
            if !(self.mu.is_finite() && self.mu > 0.0 && self.mu < 2.0) {
                return Err(Error::param(
                    "mu",
                    self.mu,
                    "a finite number in (0, 2) (exponent of s: 0.5 is s^0.5, a fractional derivative)",
                ));
            }
        } else if self.structure == Structure::Pid && self.mu != 1.0 {
            return Err(Error::param(
                "mu",
                self.mu,
                "exactly 1 for structure PID (choose PI^λD^μ for a fractional derivative)",
            ));
        }
        if !self.structure.has_derivative() && self.kd != 0.0 {
            return Err(Error::param(
                "kd",
                self.kd,
                format!(
                    "0 for structure {} (no derivative term; choose PID or PI^λD^μ)",
                    self.structure
                ),
            ));
        }
        self.integral.validate("integral")?;
        if self.structure.has_derivative() {
            self.derivative.validate("derivative")?;
        }
        check_nonnegative("derivative_filter", self.derivative_filter)?;
        if let Some(l) = self.limits
            && !(l.min.is_finite() && l.max.is_finite() && l.min < l.max)
        {
            return Err(Error::param(
                "limits",
                format!("[{}, {}]", l.min, l.max),
                "finite [min, max] with min < max",
            ));
        }
        if let AntiWindup::BackCalculation { tracking_gain } = self.anti_windup
            && !(tracking_gain.is_finite() && tracking_gain > 0.0)
        {
            return Err(Error::param(
                "anti_windup.tracking_gain",
                tracking_gain,
                "a finite number > 0 (1/s)",
            ));
        }
        if !(self.transfer_time.is_finite() && self.transfer_time > 0.0) {
            return Err(Error::param(
                "transfer_time",
                self.transfer_time,
                "a finite number > 0 (s)",
            ));
        }
        Ok(())
    }

    /// The ideal (continuous, exact-operator) frequency response
    /// `Kp + Ki (jω)^λ + Kd (jω)^μ / (Tf jω + 1)` in parallel gains, at `w` rad/s.
    pub fn ideal_response(&self, w: f64) -> Complex64 {
        let g = self.parallel_gains();
        let jw = Complex64::new(0.0, w);
        let mut c = Complex64::new(g.kp, 0.0) + jw.powf(self.lambda) * g.ki;
        if self.structure.has_derivative() {
            c += jw.powf(self.mu) * g.kd / (jw * self.derivative_filter + 1.0);
        }
        c
    }
}
