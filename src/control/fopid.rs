//! The PI^λD^μ controller as it runs in a servo loop: one `update` per sample with O(order)
//! work and no allocation, output limits with anti-windup (the thesis's integrator clamping or
//! back-calculation), a filtered derivative, and bumpless live change of any parameter.
//!
//! Output `u = P + I + D` with, in parallel gains (see [`FopidParams::parallel_gains`]):
//! - `P = Kp e`;
//! - `I = s^λ [Ki e + aw]`: the gain acts BEFORE the filter, so the filter state is the
//!   accumulated integral action and a gain change only affects future inputs;
//! - `D = Kd · s^μ/(Tf s + 1) [e]`: the gain acts AFTER the filter (a gain step in front of a
//!   differentiator would be an impulse).
//!
//! A live parameter change is made exactly continuous at the switch sample: each term's old
//! value (the old filter and gain, run on the current sample) minus its new value is added to
//! the term's offset, which then decays with time constant `transfer_time`. A new integral
//! filter is first put in the steady state that holds the old integral value, so the residual
//! is small and the held integral action (e.g. the torque that holds the load) is kept; a new
//! derivative filter starts in the steady state of the last input. See `docs/controller.md`.

use num_complex::Complex64;

use crate::control::params::{AntiWindup, FopidParams, OutputLimits};
use crate::error::{Error, Result, check_positive};
use crate::fractional::approx::{ApproxSpec, realize};
use crate::lti::{Domain, Sos, SosFilter};

/// The terms of the last sample, as the test channel shows them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Terms {
    /// Proportional term.
    pub p: f64,
    /// Integral term (including any bumpless-transfer offset).
    pub i: f64,
    /// Derivative term (including any bumpless-transfer offset).
    pub d: f64,
    /// `p + i + d` before the output limits.
    pub unsaturated: f64,
    /// The output after the limits.
    pub output: f64,
    /// Whether the output limits or the external saturation flag were active.
    pub saturated: bool,
}

/// What a term was before a pending change.
#[derive(Debug, Clone)]
enum Old {
    /// Same filter, only the gain changed.
    Same,
    /// Another filter (`None`: the term did not exist).
    Other(Option<SosFilter>),
}

/// A change waiting for the next sample, where its residual is measured.
#[derive(Debug, Clone)]
struct Pending {
    old: Old,
    old_gain: f64,
    /// Whether the change is still to be applied (kept, not dropped, so `update` never frees).
    armed: bool,
}

/// One term: a filter with its gain (before or after), an offset that carries residuals of
/// parameter changes and decays, and a possibly pending change.
#[derive(Debug, Clone)]
struct Path {
    filter: Option<SosFilter>,
    sos: Option<Sos>,
    gain: f64,
    gain_before: bool,
    offset: f64,
    /// The filter's last output (without offset).
    last_raw: f64,
    /// The last ungained input `a`.
    last_input: f64,
    pending: Option<Pending>,
}

impl Path {
    fn new(sos: Option<Sos>, gain: f64, gain_before: bool) -> Result<Self> {
        let filter = sos.as_ref().map(SosFilter::new).transpose()?;
        Ok(Self {
            filter,
            sos,
            gain,
            gain_before,
            offset: 0.0,
            last_raw: 0.0,
            last_input: 0.0,
            pending: None,
        })
    }

    /// The filter's input for an ungained input `a`, extra input `b` and gain `g`.
    #[inline]
    fn input(gain_before: bool, g: f64, a: f64, b: f64) -> f64 {
        if gain_before { g * a + b } else { a }
    }

    /// The term value the filter gives for output `y` and gain `g`.
    #[inline]
    fn scale(gain_before: bool, g: f64, y: f64) -> f64 {
        if gain_before { y } else { g * y }
    }

    /// The old term's raw value for this sample, committing only on a retired filter.
    #[inline]
    fn old_raw(&mut self, a: f64, b: f64) -> Option<f64> {
        let gb = self.gain_before;
        let p = self.pending.as_mut().filter(|p| p.armed)?;
        let x = Self::input(gb, p.old_gain, a, b);
        Some(match &mut p.old {
            Old::Same => self
                .filter
                .as_ref()
                .map_or(0.0, |f| Self::scale(gb, p.old_gain, f.peek(x))),
            Old::Other(Some(f)) => Self::scale(gb, p.old_gain, f.process(x)),
            Old::Other(None) => 0.0,
        })
    }

    /// The term value `step(a, b, decay)` would give, without changing anything.
    #[inline]
    fn value(&self, a: f64, b: f64, decay: f64) -> f64 {
        let gb = self.gain_before;
        let raw = match self.pending.as_ref().filter(|p| p.armed) {
            Some(p) => {
                let x = Self::input(gb, p.old_gain, a, b);
                match &p.old {
                    Old::Same => self
                        .filter
                        .as_ref()
                        .map_or(0.0, |f| Self::scale(gb, p.old_gain, f.peek(x))),
                    Old::Other(Some(f)) => Self::scale(gb, p.old_gain, f.peek(x)),
                    Old::Other(None) => 0.0,
                }
            }
            None => {
                let x = Self::input(gb, self.gain, a, b);
                self.filter
                    .as_ref()
                    .map_or(0.0, |f| Self::scale(gb, self.gain, f.peek(x)))
            }
        };
        raw + self.offset * decay
    }

    /// Runs one sample: ungained input `a`, extra filter input `b` (used with the gain before).
    #[inline]
    fn step(&mut self, a: f64, b: f64, decay: f64) -> f64 {
        self.offset *= decay;
        let old = self.old_raw(a, b);
        let x = Self::input(self.gain_before, self.gain, a, b);
        let raw = self.filter.as_mut().map_or(0.0, |f| f.process(x));
        let new = Self::scale(self.gain_before, self.gain, raw);
        if let Some(old) = old {
            self.offset += old - new;
            if let Some(p) = self.pending.as_mut() {
                p.armed = false;
            }
        }
        self.last_raw = raw;
        self.last_input = a;
        new + self.offset
    }

    /// Installs a new gain and, if `sos` is `Some`, a new filter (`Some(None)`: no filter),
    /// arming the transfer that the next sample completes.
    fn change(&mut self, gain: f64, sos: Option<Option<Sos>>) -> Result<()> {
        let new_filter = match &sos {
            Some(Some(s)) => Some(Some(SosFilter::new(s)?)),
            Some(None) => Some(None),
            None => None,
        };
        if new_filter.is_none() && gain == self.gain {
            return Ok(());
        }
        let armed = self.pending.as_ref().is_some_and(|p| p.armed);
        if let Some(mut f) = new_filter {
            if let Some(nf) = f.as_mut() {
                // Hold the current integral value, or assume the last input held forever.
                let ok = if self.gain_before {
                    nf.set_steady_output(self.last_raw).is_some()
                } else {
                    nf.set_steady_input(self.last_input).is_some()
                };
                if !ok {
                    nf.reset();
                }
            }
            let current = std::mem::replace(&mut self.filter, f);
            match self.pending.as_mut() {
                Some(p) if armed => {
                    if matches!(p.old, Old::Same) {
                        p.old = Old::Other(current);
                    }
                }
                _ => {
                    self.pending = Some(Pending {
                        old: Old::Other(current),
                        old_gain: self.gain,
                        armed: true,
                    });
                }
            }
            self.sos = sos.flatten();
        } else if !armed {
            self.pending = Some(Pending {
                old: Old::Same,
                old_gain: self.gain,
                armed: true,
            });
        }
        self.gain = gain;
        Ok(())
    }

    fn reset(&mut self) {
        if let Some(f) = self.filter.as_mut() {
            f.reset();
        }
        self.offset = 0.0;
        self.last_raw = 0.0;
        self.last_input = 0.0;
        if let Some(p) = self.pending.as_mut() {
            p.armed = false;
        }
    }

    fn response(&self, z: Complex64) -> Complex64 {
        self.sos
            .as_ref()
            .map_or(Complex64::new(0.0, 0.0), |s| s.eval(z) * self.gain)
    }
}

/// The running controller at a fixed sample period.
#[derive(Debug, Clone)]
pub struct Fopid {
    params: FopidParams,
    ts: f64,
    kp: f64,
    decay: f64,
    i: Path,
    d: Path,
    last_unsat: f64,
    last_applied: f64,
    terms: Terms,
}

/// Renames the approximation's parameter names to the controller's.
fn rename(e: Error, term: &str, order: &str) -> Error {
    match e {
        Error::Param(mut p) => {
            if p.name == "alpha" {
                p.name = order.to_string();
            } else if p.name == "order" || p.name == "band" || p.name == "method" {
                p.name = format!("{term}.{}", p.name);
            }
            Error::Param(p)
        }
        other => other,
    }
}

/// The realization of the integral term s^λ at `ts`, as sections.
pub fn integral_sos(p: &FopidParams, ts: f64) -> Result<Sos> {
    if p.lambda == -1.0 && p.integral.exact_integer {
        return Ok(Sos {
            sections: vec![[ts / 2.0, ts / 2.0, 0.0, 1.0, -1.0, 0.0]],
            domain: Domain::Discrete { ts },
        });
    }
    let r = &p.integral;
    let spec = ApproxSpec {
        method: r.method,
        alpha: p.lambda,
        order: r.order,
        rule: r.rule,
        band: r.band,
        discretization: r.discretization,
    };
    causal(
        realize(&spec, Some(ts)).map_err(|e| rename(e, "integral", "lambda"))?,
        "integral",
        &spec,
    )
}

/// The realization's sections, if the controller can run them: a realization with more zeros
/// than poles (forward Euler's `(z − 1)/T` raised to α ≥ 1) needs future errors.
fn causal(r: crate::fractional::approx::Realization, term: &str, spec: &ApproxSpec) -> Result<Sos> {
    if r.zpk.relative_degree() < 0 {
        let rule = spec
            .effective_rule()
            .map_or(String::new(), |r| format!(" with rule {}", r.name()));
        return Err(Error::param(
            format!("{term}.method"),
            format!("{}{rule} of s^{}", spec.method, spec.alpha),
            "a causal realization (this one has more zeros than poles and would need future \
             errors): another rule or method",
        ));
    }
    Ok(r.sos)
}

/// The realization of the derivative term s^μ/(Tf s + 1) at `ts`, as sections (`None`
/// without a derivative term).
pub fn derivative_sos(p: &FopidParams, ts: f64) -> Result<Option<Sos>> {
    if !p.structure.has_derivative() {
        return Ok(None);
    }
    let mut sos = if p.mu == 1.0 && p.derivative.exact_integer {
        Sos {
            sections: vec![[1.0 / ts, -1.0 / ts, 0.0, 1.0, 0.0, 0.0]],
            domain: Domain::Discrete { ts },
        }
    } else {
        let r = &p.derivative;
        let spec = ApproxSpec {
            method: r.method,
            alpha: p.mu,
            order: r.order,
            rule: r.rule,
            band: r.band,
            discretization: r.discretization,
        };
        causal(
            realize(&spec, Some(ts)).map_err(|e| rename(e, "derivative", "mu"))?,
            "derivative",
            &spec,
        )?
    };
    let tf = p.derivative_filter;
    if tf > 0.0 {
        // Tustin of 1/(Tf s + 1): T/(T + 2Tf) (1 + z⁻¹) / (1 + (T − 2Tf)/(T + 2Tf) z⁻¹).
        let g = ts / (ts + 2.0 * tf);
        sos.sections
            .push([g, g, 0.0, 1.0, (ts - 2.0 * tf) / (ts + 2.0 * tf), 0.0]);
    }
    Ok(Some(sos))
}

fn realization_of_i_changed(a: &FopidParams, b: &FopidParams) -> bool {
    a.lambda != b.lambda || a.integral != b.integral
}

fn realization_of_d_changed(a: &FopidParams, b: &FopidParams) -> bool {
    a.structure.has_derivative() != b.structure.has_derivative()
        || (b.structure.has_derivative()
            && (a.mu != b.mu
                || a.derivative != b.derivative
                || a.derivative_filter != b.derivative_filter))
}

impl Fopid {
    /// A controller at rest (all states zero) with sample period `ts` (s).
    pub fn new(params: FopidParams, ts: f64) -> Result<Self> {
        check_positive("ts", ts)?;
        params.validate()?;
        let g = params.parallel_gains();
        let i = Path::new(Some(integral_sos(&params, ts)?), g.ki, true)?;
        let d = Path::new(derivative_sos(&params, ts)?, g.kd, false)?;
        Ok(Self {
            decay: (-ts / params.transfer_time).exp(),
            kp: g.kp,
            params,
            ts,
            i,
            d,
            last_unsat: 0.0,
            last_applied: 0.0,
            terms: Terms::default(),
        })
    }

    /// A controller at rest running the given realizations instead of its own: `integral` for
    /// s^λ, `derivative` for s^μ/(T_f s + 1) (`None`: no derivative term), with the gains,
    /// limits and anti-windup of `params` — what a device runs after a `SetControllerSos`.
    pub fn from_sections(
        params: FopidParams,
        ts: f64,
        integral: Sos,
        derivative: Option<Sos>,
    ) -> Result<Self> {
        check_positive("ts", ts)?;
        params.validate()?;
        let g = params.parallel_gains();
        let kd = if params.structure.has_derivative() {
            g.kd
        } else {
            0.0
        };
        Ok(Self {
            decay: (-ts / params.transfer_time).exp(),
            kp: g.kp,
            i: Path::new(Some(integral), g.ki, true)?,
            d: Path::new(derivative, kd, false)?,
            params,
            ts,
            last_unsat: 0.0,
            last_applied: 0.0,
            terms: Terms::default(),
        })
    }

    /// Replaces the realizations while running, bumplessly as a parameter change does (see
    /// [`Fopid::set_params`]): the gains stay. A later [`Fopid::set_params`] that changes a
    /// realization parameter realizes the parameters again. On error nothing changes.
    pub fn set_sections(&mut self, integral: Sos, derivative: Option<Sos>) -> Result<()> {
        let (mut i, mut d) = (self.i.clone(), self.d.clone());
        let (gi, gd) = (i.gain, d.gain);
        i.change(gi, Some(Some(integral)))?;
        d.change(gd, Some(derivative))?;
        self.i = i;
        self.d = d;
        Ok(())
    }

    /// The parameters in force.
    pub fn params(&self) -> &FopidParams {
        &self.params
    }

    /// Sample period (s).
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// The terms of the last sample.
    pub fn terms(&self) -> Terms {
        self.terms
    }

    /// The realization of the integral term s^λ (without Ki).
    pub fn integral_realization(&self) -> Option<&Sos> {
        self.i.sos.as_ref()
    }

    /// The realization of the derivative term s^μ/(Tf s + 1) (without Kd).
    pub fn derivative_realization(&self) -> Option<&Sos> {
        self.d.sos.as_ref()
    }

    /// Frequency response of the discrete controller (limits inactive) at `w` rad/s:
    /// `Kp + Ki H_λ(e^{jωT}) + Kd H_μ(e^{jωT})`.
    pub fn freq_response(&self, w: f64) -> Complex64 {
        let z = Domain::Discrete { ts: self.ts }.point(w);
        Complex64::new(self.kp, 0.0) + self.i.response(z) + self.d.response(z)
    }

    /// One sample with the controller's own limits only.
    #[inline]
    pub fn update(&mut self, error: f64) -> f64 {
        self.step(error, false)
    }

    /// One sample with an external saturation flag (e.g. the torque loop saturated at the
    /// previous sample): with [`AntiWindup::Clamp`] the integral input is zero while it is
    /// set. (Back-calculation needs the applied value: use [`Fopid::update_with_tracking`].)
    #[inline]
    pub fn update_with_saturation(&mut self, error: f64, saturated: bool) -> f64 {
        self.step(error, saturated)
    }

    /// One sample given the value the actuator really applied at the previous sample (e.g. the
    /// saturated torque): back-calculation tracks it, and clamping treats a difference from the
    /// previous output as saturation.
    #[inline]
    pub fn update_with_tracking(&mut self, error: f64, applied_previous: f64) -> f64 {
        let external = applied_previous != self.terms.output;
        if applied_previous.is_finite() {
            self.last_applied = applied_previous;
        }
        self.step(error, external)
    }

    #[inline]
    fn step(&mut self, e: f64, external_saturated: bool) -> f64 {
        let p = self.kp * e;
        let d = self.d.step(e, 0.0, self.decay);
        let aw = match self.params.anti_windup {
            AntiWindup::BackCalculation { tracking_gain } => {
                tracking_gain * (self.last_applied - self.last_unsat)
            }
            _ => 0.0,
        };
        let mut clamped = false;
        if self.params.anti_windup == AntiWindup::Clamp {
            clamped = external_saturated
                || self.params.limits.is_some_and(|l| {
                    let u = p + self.i.value(e, aw, self.decay) + d;
                    u > l.max || u < l.min
                });
        }
        let i = if clamped {
            self.i.step(0.0, 0.0, self.decay)
        } else {
            self.i.step(e, aw, self.decay)
        };
        let unsat = p + i + d;
        let out = match self.params.limits {
            Some(OutputLimits { min, max }) => unsat.clamp(min, max),
            None => unsat,
        };
        self.last_unsat = unsat;
        self.last_applied = out;
        self.terms = Terms {
            p,
            i,
            d,
            unsaturated: unsat,
            output: out,
            saturated: out != unsat || external_saturated,
        };
        out
    }

    /// Changes any parameters while running, bumplessly: at the next sample the output
    /// differs from what the old controller would give only by the change of the
    /// proportional term (ΔKp·e); afterwards it behaves as the new controller. On error
    /// nothing changes. This allocates (new filters); `update` never does.
    pub fn set_params(&mut self, new: FopidParams) -> Result<()> {
        new.validate()?;
        let g = new.parallel_gains();
        let i_sos = if realization_of_i_changed(&self.params, &new) {
            Some(Some(integral_sos(&new, self.ts)?))
        } else {
            None
        };
        let d_sos = if realization_of_d_changed(&self.params, &new) {
            Some(derivative_sos(&new, self.ts)?)
        } else {
            None
        };
        // Build both before changing either, so a failure leaves the controller intact.
        let (mut i, mut d) = (self.i.clone(), self.d.clone());
        i.change(g.ki, i_sos)?;
        d.change(
            if new.structure.has_derivative() {
                g.kd
            } else {
                0.0
            },
            d_sos,
        )?;
        self.i = i;
        self.d = d;
        self.kp = g.kp;
        self.decay = (-self.ts / new.transfer_time).exp();
        self.params = new;
        Ok(())
    }

    /// Back to rest: all filter states, offsets and saturation memory cleared.
    pub fn reset(&mut self) {
        self.i.reset();
        self.d.reset();
        self.last_unsat = 0.0;
        self.last_applied = 0.0;
        self.terms = Terms::default();
    }
}
