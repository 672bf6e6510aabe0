//! The joint fit of an axis model to a measured FRF (torque command → gyro rate).
//!
//! What is fitted is what the servo unit measures: the model's **sampled** response
//! ([`AxisModel::sampled_frequency_response`]: the command zero-order held over each 1 ms tick,
//! the rate read at the tick, aliases summed), so the half sample of hold lag is not pushed into
//! the delay. The parameters are J, the delay `delay_s` and each bi-quad's frequencies and
//! dampings; the torque loop, couplings and everything a sweep cannot see come from the base
//! model and stay fixed.
//!
//! The method (docs/identification.md): J from the 1/(Js) asymptote of the lowest frequencies;
//! the FRF times jωJ, over the torque loop, leaves the structure and the delay, whose magnitude's
//! dips and peaks give the starting anti-resonance/resonance pairs (or the user's `init`) and
//! whose phase slope gives the starting delay; then one bounded Levenberg–Marquardt fit of every
//! parameter at once on the complex FRF, residuals `√γ·ln(G_model/G_measured)` (log-magnitude in
//! nepers and phase in radians together, each point weighted by its coherence γ), with an
//! analytic Jacobian. Without a fixed count, every count 0…4 is fitted and the one with the
//! least Bayesian information criterion `M ln(RSS/M) + P ln M` is kept (M residuals, P
//! parameters): a section must lower the residual by more than its four parameters cost.

use std::f64::consts::PI;
use std::time::Instant;

use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use crate::analysis::frf::FrfPoint;
use crate::error::{Error, Result};
use crate::ident::data::select_band;
use crate::ident::lm::{Options, Problem, Solution, StandardError};
use crate::plant::{AxisModel, Biquad, MAX_BIQUAD_FREQ_HZ, MAX_BIQUADS};

/// The largest coherence-weighted rms error a fit may leave and still be written as a model: a
/// good sweep of a gimbal fits to tenths of a dB (docs/identification.md); 3 dB or 20° means the
/// data are not an FRF of this model structure.
pub const MAX_WEIGHTED_RMS_DB: f64 = 3.0;
pub const MAX_WEIGHTED_RMS_DEG: f64 = 20.0;

/// Parameters per bi-quad (f_N, ζ_N, f_D, ζ_D) and of the rigid body (J, T_d).
const PER_BIQUAD: usize = 4;
const BODY: usize = 2;

/// What to fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// A fixed number of bi-quads (0…4); `None` chooses it from the data.
    pub biquads: Option<usize>,
    /// Starting (zero Hz, pole Hz) pairs instead of the detected ones.
    pub init: Option<Vec<(f64, f64)>>,
    /// Only the points inside this band (Hz).
    pub band: Option<(f64, f64)>,
    /// The servo unit's sample period (s): the hold and the sampling of the model.
    pub sample_period_s: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            biquads: None,
            init: None,
            band: None,
            sample_period_s: crate::sim::axis::TS,
        }
    }
}

/// The identified model and how it was found.
#[derive(Debug, Clone)]
pub struct Fit {
    pub model: AxisModel,
    pub report: FitReport,
}

/// One identified number with its standard error (from the Jacobian at the optimum).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    pub name: String,
    pub value: f64,
    pub unit: &'static str,
    /// `None` when the parameter ended on a bound (held there) or is unidentifiable.
    pub std_error: Option<f64>,
    /// "lower bound", "upper bound" or "unidentifiable", when it is one of those.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<&'static str>,
}

/// A fitted bi-quad count considered by the order selection.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    pub biquads: usize,
    pub rms_db: f64,
    pub rms_deg: f64,
    pub bic: f64,
    pub converged: bool,
}

/// Residual of the model against the data over one stretch of frequency.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResidualBand {
    pub from_hz: f64,
    pub to_hz: f64,
    pub points: usize,
    pub rms_db: f64,
    pub worst_db: f64,
    pub rms_deg: f64,
    pub worst_deg: f64,
}

/// The fit's figures (what `gimbal-bench ident --json` prints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitReport {
    pub parameters: Vec<Estimate>,
    pub biquads: usize,
    /// Why this number of bi-quads.
    pub biquads_reason: String,
    pub candidates: Vec<Candidate>,
    /// Over the whole band, then per decade.
    pub residual: ResidualBand,
    pub residual_per_decade: Vec<ResidualBand>,
    pub points: usize,
    pub band_hz: (f64, f64),
    pub iterations: usize,
    pub evaluations: usize,
    pub stop: String,
    pub wall_s: f64,
}

/// Fits `base`'s J, delay and bi-quads to `frf`; everything else is `base`'s.
pub fn identify(frf: &[FrfPoint], base: &AxisModel, options: &FitOptions) -> Result<Fit> {
    let started = Instant::now();
    let ts = crate::error::check_positive("sample period", options.sample_period_s)?;
    if let Some(n) = options.biquads
        && n > MAX_BIQUADS
    {
        return Err(Error::param("biquads", n, format!("0 to {MAX_BIQUADS}")));
    }
    let points = select_band(frf, options.band)?;
    let nyquist = 0.5 / ts;
    if let Some(p) = points.iter().find(|p| p.f_hz >= nyquist) {
        return Err(Error::param(
            "FRF frequency",
            format!("{} Hz", p.f_hz),
            format!(
                "below the Nyquist frequency {nyquist} Hz of the {} Hz servo rate",
                1.0 / ts
            ),
        ));
    }
    let shape = Shape::new(base, ts);
    let start = initial_guess(&points, &shape, options)?;
    // Every count up to the largest asked for is fitted, each from two starts: the detected
    // pairs, and the previous count's fit grown by the pair its residual misses most.
    let top = options.biquads.unwrap_or(MAX_BIQUADS);
    let m = 2 * points.len();
    let mut candidates = Vec::new();
    let mut best: Option<(usize, Solution, f64)> = None;
    let mut previous: Option<Vec<f64>> = None;
    for n in 0..=top {
        if BODY + PER_BIQUAD * n >= m {
            break;
        }
        let mut starts = vec![start.theta(n, &points)];
        if let Some(prev) = &previous
            && let Some(t) = grown(&points, &shape, n - 1, prev)
        {
            starts.push(t);
        }
        let mut fitted: Option<Solution> = None;
        for theta0 in &starts {
            let sol = solve(&points, &shape, n, theta0)?;
            let better = fitted
                .as_ref()
                .is_none_or(|f| (sol.converged(), -sol.cost) > (f.converged(), -f.cost));
            if better {
                fitted = Some(sol);
            }
        }
        let Some(sol) = fitted else { continue };
        previous = Some(sol.params.clone());
        let rss = sol.sum_of_squares();
        let p = (BODY + PER_BIQUAD * n) as f64;
        let bic = m as f64 * (rss.max(1e-300) / m as f64).ln() + p * (m as f64).ln();
        let (rms_db, rms_deg) = rms_errors(&points, &shape, n, &sol.params);
        candidates.push(Candidate {
            biquads: n,
            rms_db,
            rms_deg,
            bic,
            converged: sol.converged(),
        });
        let eligible = options.biquads.is_none_or(|k| k == n);
        if eligible && sol.converged() && best.as_ref().is_none_or(|(_, _, b)| bic < *b) {
            best = Some((n, sol, bic));
        }
    }
    let Some((n, sol, _)) = best else {
        let why = candidates
            .iter()
            .map(|c| format!("{} bi-quads: {} dB rms", c.biquads, fmt3(c.rms_db)))
            .collect::<Vec<_>>()
            .join("; ");
        return Err(Error::numerical(
            "identification",
            format!("the fit did not converge for any bi-quad count tried ({why})"),
        ));
    };
    // A fit that describes the data no better than this is no model of them: refuse it.
    let (w_db, w_deg) = weighted_rms(&points, &shape, n, &sol.params);
    if w_db > MAX_WEIGHTED_RMS_DB || w_deg > MAX_WEIGHTED_RMS_DEG {
        let low = points.iter().filter(|p| p.coherence < 0.5).count();
        return Err(Error::numerical(
            "identification",
            format!(
                "the best fit ({n} bi-quads) still misses the FRF by {w_db:.2} dB / {w_deg:.1}° rms \
                 (coherence-weighted; allowed at most {MAX_WEIGHTED_RMS_DB} dB / \
                 {MAX_WEIGHTED_RMS_DEG}°): no model written; {low} of {} points have coherence \
                 below 0.5 — check the sweep (amplitude against the noise, settling, a drifting \
                 or saturating axis)",
                points.len()
            ),
        ));
    }
    let reason = match options.biquads {
        Some(_) => format!("{n} fixed by --biquads"),
        None => reason_for(&candidates, n),
    };
    let model = shape.model(base, n, &sol.params)?;
    let (residual, per_decade) = residual_bands(&points, &shape, n, &sol.params);
    let report = FitReport {
        parameters: estimates(n, &sol),
        biquads: n,
        biquads_reason: reason,
        candidates,
        residual,
        residual_per_decade: per_decade,
        points: points.len(),
        band_hz: (points[0].f_hz, points[points.len() - 1].f_hz),
        iterations: sol.iterations,
        evaluations: sol.evaluations,
        stop: sol.stop.to_string(),
        wall_s: started.elapsed().as_secs_f64(),
    };
    Ok(Fit { model, report })
}

fn fmt3(x: f64) -> String {
    format!("{x:.3}")
}

/// In words: the count chosen against its neighbours.
fn reason_for(candidates: &[Candidate], n: usize) -> String {
    let chosen = candidates.iter().find(|c| c.biquads == n);
    let Some(c) = chosen else {
        return format!("{n}");
    };
    let mut s = format!(
        "{n}: the least BIC ({:.1}; rms {} dB, {}°)",
        c.bic,
        fmt3(c.rms_db),
        fmt3(c.rms_deg)
    );
    if let Some(more) = candidates.iter().find(|d| d.biquads == n + 1) {
        s += &format!(
            "; {} gave BIC {:.1} (rms {} dB, {}°): its four parameters buy too little",
            n + 1,
            more.bic,
            fmt3(more.rms_db),
            fmt3(more.rms_deg)
        );
    }
    if let Some(fewer) = n
        .checked_sub(1)
        .and_then(|k| candidates.iter().find(|d| d.biquads == k))
    {
        s += &format!(
            "; {} left rms {} dB, {}° (BIC {:.1})",
            n - 1,
            fmt3(fewer.rms_db),
            fmt3(fewer.rms_deg),
            fewer.bic
        );
    }
    s
}

/// What of the base model the fit holds fixed, and how the sampled response is summed.
struct Shape {
    ts: f64,
    aliases: usize,
    torque_loop: Option<(f64, f64)>,
    /// Delay the plant subtracts from `delay_s` (the torque loop's equivalent delay).
    delay_offset: f64,
    damping: f64,
    stiffness: f64,
}

impl Shape {
    fn new(base: &AxisModel, ts: f64) -> Self {
        let tl = &base.torque_loop;
        Self {
            ts,
            aliases: fit_aliases(base),
            torque_loop: tl
                .enabled
                .then_some((2.0 * PI * tl.natural_freq_hz, tl.damping)),
            delay_offset: if tl.subtract_equivalent_delay {
                base.torque_loop_equivalent_delay_s()
            } else {
                0.0
            },
            damping: base.linear_damping_nm_s_per_rad(),
            stiffness: base.linear_stiffness_nm_per_rad(),
        }
    }

    /// The model with the fitted parameters.
    fn model(&self, base: &AxisModel, n: usize, theta: &[f64]) -> Result<AxisModel> {
        let mut m = base.clone();
        m.inertia_kg_m2 = theta[0].exp();
        m.delay_s = theta[1];
        m.biquads = sections(n, theta)
            .into_iter()
            .map(|(z, p)| Biquad {
                zero_freq_hz: theta[z].exp(),
                zero_damping: theta[z + 1],
                pole_freq_hz: theta[p].exp(),
                pole_damping: theta[p + 1],
            })
            .collect();
        m.validate()?;
        Ok(m)
    }

    fn torque_loop(&self, s: Complex64) -> Complex64 {
        match self.torque_loop {
            Some((w, z)) => w * w / (s * s + 2.0 * z * w * s + w * w),
            None => Complex64::new(1.0, 0.0),
        }
    }

    /// The sampled response at `w` and its derivatives with respect to `theta` (written into
    /// `d`, when given): the same sum as [`AxisModel::sampled_frequency_response`] with age 0.
    fn response(
        &self,
        n: usize,
        theta: &[f64],
        w: f64,
        mut d: Option<&mut [Complex64]>,
    ) -> Complex64 {
        let j = theta[0].exp();
        let delay = (theta[1] - self.delay_offset).max(0.0);
        let ws = 2.0 * PI / self.ts;
        let hold = Complex64::new(1.0, 0.0) - Complex64::from_polar(1.0, -w * self.ts);
        let mut sum = Complex64::new(0.0, 0.0);
        if let Some(d) = d.as_deref_mut() {
            d.iter_mut().for_each(|x| *x = Complex64::new(0.0, 0.0));
        }
        let a = self.aliases as i64;
        for m in -a..=a {
            let wm = w + ws * m as f64;
            if wm == 0.0 {
                continue;
            }
            let s = Complex64::new(0.0, wm);
            let body_den = j * s * s + self.damping * s + self.stiffness;
            let mut h =
                self.torque_loop(s) * s / body_den * Complex64::from_polar(1.0, -wm * delay);
            // ∂ ln H / ∂θ, factor by factor.
            let dlog_j = -j * s * s / body_den;
            let dlog_delay = -s;
            for i in 0..n {
                let q = &theta[BODY + PER_BIQUAD * i..];
                let (wn, zn, wd, zd) = (2.0 * PI * q[0].exp(), q[1], 2.0 * PI * q[2].exp(), q[3]);
                let num = s * s + 2.0 * zn * wn * s + wn * wn;
                let den = s * s + 2.0 * zd * wd * s + wd * wd;
                h *= (wd * wd) / (wn * wn) * num / den;
            }
            let term = h / (s * self.ts);
            sum += term;
            if let Some(d) = d.as_deref_mut() {
                d[0] += term * dlog_j;
                d[1] += term * dlog_delay;
                for i in 0..n {
                    let q = &theta[BODY + PER_BIQUAD * i..];
                    let (wn, zn, wd, zd) =
                        (2.0 * PI * q[0].exp(), q[1], 2.0 * PI * q[2].exp(), q[3]);
                    let num = s * s + 2.0 * zn * wn * s + wn * wn;
                    let den = s * s + 2.0 * zd * wd * s + wd * wd;
                    let k = BODY + PER_BIQUAD * i;
                    d[k] += term * (-2.0 + wn * (2.0 * zn * s + 2.0 * wn) / num);
                    d[k + 1] += term * (2.0 * wn * s / num);
                    d[k + 2] += term * (2.0 - wd * (2.0 * zd * s + 2.0 * wd) / den);
                    d[k + 3] += term * (-2.0 * wd * s / den);
                }
            }
        }
        if delay == 0.0
            && let Some(d) = d.as_deref_mut()
        {
            d[1] = Complex64::new(0.0, 0.0); // clamped at the torque loop's equivalent delay
        }
        if let Some(d) = d {
            d.iter_mut().for_each(|x| *x *= hold);
        }
        sum * hold
    }
}

/// The sampled response of `model` at `f_hz` as the fit evaluates it (the command held over
/// each tick of `ts`, the rate read at the tick, the fit's number of aliases): what a residual
/// of an identified model against its FRF is taken on.
pub fn model_response(model: &AxisModel, f_hz: f64, ts: f64) -> Complex64 {
    model.sampled_frequency_response(2.0 * PI * f_hz, ts, 0.0, fit_aliases(model))
}

/// Writes where the identified numbers came from into `model.sources` (what `ident` and the
/// console put in a model file): J, the delay and the bi-quads identified on `date`
/// (YYYY-MM-DD) from `frf_origin` with the fit's residual, every other field from `base_name`.
pub fn record_sources(
    model: &mut AxisModel,
    report: &FitReport,
    frf_origin: &str,
    base_name: &str,
    date: &str,
) {
    let from = format!(
        "identified {date} from {frf_origin} ({} points, {:.1}–{:.1} Hz; rms error {:.3} dB / {:.2}°)",
        report.points,
        report.band_hz.0,
        report.band_hz.1,
        report.residual.rms_db,
        report.residual.rms_deg
    );
    model.sources.retain(|k, _| !k.starts_with("biquads"));
    for key in ["inertia_kg_m2", "delay_s", "biquads"] {
        model.sources.insert(key.into(), from.clone());
    }
    model.sources.insert(
        "identification".into(),
        format!(
            "{} bi-quads ({}); every other field from {base_name}",
            report.biquads, report.biquads_reason
        ),
    );
}

/// Aliases summed in the fit: with the torque loop on, the terms fall as 1/m⁴ and 6 leave
/// under 1e-4 dB at 200 Hz; without it as 1/m², which needs far more.
fn fit_aliases(base: &AxisModel) -> usize {
    if base.torque_loop.enabled { 6 } else { 400 }
}

/// √coherence: each point's squared residual weighted by its coherence.
fn weight(p: &FrfPoint) -> f64 {
    p.coherence.sqrt()
}

fn residuals(points: &[FrfPoint], shape: &Shape, n: usize, theta: &[f64], r: &mut [f64]) {
    for (k, p) in points.iter().enumerate() {
        let g = shape.response(n, theta, 2.0 * PI * p.f_hz, None);
        let q = (g / p.response()).ln();
        let w = weight(p);
        r[2 * k] = w * q.re;
        r[2 * k + 1] = w * q.im;
    }
}

fn jacobian(points: &[FrfPoint], shape: &Shape, n: usize, theta: &[f64], jac: &mut DMatrix<f64>) {
    let mut d = vec![Complex64::new(0.0, 0.0); theta.len()];
    for (k, p) in points.iter().enumerate() {
        let g = shape.response(n, theta, 2.0 * PI * p.f_hz, Some(&mut d));
        let w = weight(p);
        for (c, dc) in d.iter().enumerate() {
            let dl = dc / g;
            jac[(2 * k, c)] = w * dl.re;
            jac[(2 * k + 1, c)] = w * dl.im;
        }
    }
}

/// Bounds of θ = [ln J, delay_s, (ln f_N, ζ_N, ln f_D, ζ_D)…], from the model schema.
fn bounds(n: usize, shape: &Shape) -> (Vec<f64>, Vec<f64>) {
    let mut lo = vec![1e-6f64.ln(), shape.delay_offset];
    let mut hi = vec![1e3f64.ln(), 0.1];
    for _ in 0..n {
        lo.extend([1e-3f64.ln(), 0.0, 1e-3f64.ln(), 1e-4]);
        hi.extend([MAX_BIQUAD_FREQ_HZ.ln(), 1.0, MAX_BIQUAD_FREQ_HZ.ln(), 1.0]);
    }
    (lo, hi)
}

fn solve(points: &[FrfPoint], shape: &Shape, n: usize, theta0: &[f64]) -> Result<Solution> {
    let (lo, hi) = bounds(n, shape);
    let m = 2 * points.len();
    let mut problem = Problem::new(theta0.len(), m, |t: &[f64], r: &mut [f64]| {
        residuals(points, shape, n, t, r)
    })
    .with_bounds(&lo, &hi)
    .with_jacobian(|t: &[f64], j: &mut DMatrix<f64>| jacobian(points, shape, n, t, j));
    let options = Options {
        max_iterations: 200,
        ..Options::default()
    };
    problem.solve(theta0, &options)
}

/// Starting values: J, the delay, and the candidate bi-quad pairs (most prominent first).
struct Start {
    ln_j: f64,
    delay: f64,
    pairs: Vec<Pair>,
}

impl Start {
    /// θ₀ for `n` bi-quads: the first `n` pairs, padded with weak sections at the band's top.
    fn theta(&self, n: usize, points: &[FrfPoint]) -> Vec<f64> {
        let mut theta = vec![self.ln_j, self.delay];
        theta.extend((0..n).flat_map(|i| self.pair(i, points).theta()));
        theta
    }

    fn pair(&self, i: usize, points: &[FrfPoint]) -> Pair {
        let f_top = points[points.len() - 1].f_hz;
        self.pairs.get(i).copied().unwrap_or(Pair {
            zero_hz: 0.9 * f_top,
            pole_hz: 0.95 * f_top,
            dip_db: -1.0,
            peak_db: 1.0,
        })
    }
}

/// θ₀ for one more bi-quad than `theta` has: the pair the fit with `n` misses most, from the
/// peaks and dips of the residual |data/model| in dB.
fn grown(points: &[FrfPoint], shape: &Shape, n: usize, theta: &[f64]) -> Option<Vec<f64>> {
    let db: Vec<f64> = points
        .iter()
        .map(|p| {
            let g = shape.response(n, theta, 2.0 * PI * p.f_hz, None);
            20.0 * (p.response() / g).norm().log10()
        })
        .collect();
    let pair = pairs_in(points, &db).into_iter().next()?;
    let mut t = theta.to_vec();
    t.extend(pair.theta());
    Some(t)
}

/// |R| = |G·jωJ / torque loop| at the point nearest `f`.
fn structure_mag(points: &[FrfPoint], shape: &Shape, j: f64, f: f64) -> f64 {
    let p = points
        .iter()
        .min_by(|a, b| (a.f_hz - f).abs().total_cmp(&(b.f_hz - f).abs()))
        .unwrap_or(&points[0]);
    let w = 2.0 * PI * p.f_hz;
    10f64.powf(p.mag_db / 20.0) * w * j / shape.torque_loop(Complex64::new(0.0, w)).norm()
}

fn initial_guess(points: &[FrfPoint], shape: &Shape, options: &FitOptions) -> Result<Start> {
    // J from the lowest points (the lowest 2 % of them, at least three): |G| ≈ 1/(Jω) there,
    // below the first resonance (the thesis reads it at 10 Hz).
    let low = (points.len() / 50).max(3).min(points.len());
    let mut js: Vec<f64> = points[..low]
        .iter()
        .map(|p| 1.0 / (2.0 * PI * p.f_hz * 10f64.powf(p.mag_db / 20.0)))
        .collect();
    js.sort_by(f64::total_cmp);
    let j = js[js.len() / 2].clamp(1e-6, 1e3);
    // Delay from the phase of R = G·jωJ / torque loop: −ω(T + T_s/2) on average.
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for p in points {
        let w = 2.0 * PI * p.f_hz;
        let tl = shape.torque_loop(Complex64::new(0.0, w)).arg();
        let phase = p.phase_deg.to_radians() + PI / 2.0 - tl;
        sxx += w * w;
        sxy += w * phase;
    }
    let lag = -sxy / sxx;
    let delay = (lag - shape.ts / 2.0 + shape.delay_offset).clamp(shape.delay_offset, 0.1);
    let pairs = match &options.init {
        Some(init) => {
            for (i, (fz, fp)) in init.iter().enumerate() {
                for (what, f) in [("zero", fz), ("pole", fp)] {
                    if !(f.is_finite() && *f >= 1e-3 && *f <= MAX_BIQUAD_FREQ_HZ) {
                        return Err(Error::param(
                            format!("init[{i}] {what}"),
                            f,
                            format!("a frequency in [0.001, {MAX_BIQUAD_FREQ_HZ}] Hz"),
                        ));
                    }
                }
            }
            if let Some(n) = options.biquads
                && n != init.len()
            {
                return Err(Error::param(
                    "init",
                    format!("{} pairs", init.len()),
                    format!("as many pairs as --biquads ({n})"),
                ));
            }
            let db = |f: f64| 20.0 * structure_mag(points, shape, j, f).log10();
            init.iter()
                .map(|&(fz, fp)| Pair {
                    zero_hz: fz,
                    pole_hz: fp,
                    dip_db: db(fz),
                    peak_db: db(fp),
                })
                .collect()
        }
        None => detect_pairs(points, shape, j),
    };
    Ok(Start {
        ln_j: j.ln(),
        delay,
        pairs,
    })
}

/// Anti-resonance/resonance pairs from the dips and peaks of |R| in dB (R = G·jωJ over the
/// torque loop: the structure), most prominent first.
fn detect_pairs(points: &[FrfPoint], shape: &Shape, j: f64) -> Vec<Pair> {
    let db: Vec<f64> = points
        .iter()
        .map(|p| 20.0 * structure_mag(points, shape, j, p.f_hz).log10())
        .collect();
    pairs_in(points, &db)
}

/// A starting pair: zero and pole frequencies (Hz) and the curve's dip and peak there (dB).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Pair {
    zero_hz: f64,
    pole_hz: f64,
    dip_db: f64,
    peak_db: f64,
}

impl Pair {
    /// Dampings of an isolated pair from its peak height and dip depth:
    /// |B(jω_D)| ≈ |ω_N² − ω_D²|/(2ζ_D ω_N²), |B(jω_N)| ≈ 2ζ_N ω_D²/|ω_D² − ω_N²|.
    fn dampings(&self) -> (f64, f64) {
        let (wn2, wd2) = (self.zero_hz.powi(2), self.pole_hz.powi(2));
        let gap = (wn2 - wd2).abs().max(1e-3 * wd2);
        let peak = 10f64.powf(self.peak_db / 20.0);
        let dip = 10f64.powf(self.dip_db / 20.0);
        let zd = (gap / (2.0 * wn2 * peak)).clamp(0.01, 0.5);
        let zn = (dip * gap / (2.0 * wd2)).clamp(0.005, 0.5);
        (zn, zd)
    }

    fn theta(&self) -> [f64; PER_BIQUAD] {
        let (zn, zd) = self.dampings();
        [self.zero_hz.ln(), zn, self.pole_hz.ln(), zd]
    }
}

/// Pairs from the peaks and dips of a dB curve over the points (a 5-point moving average
/// against noise; prominence above 0.5 dB), most prominent peak first. Each peak (a pole)
/// takes the nearest unused dip (a zero), preferring one below it.
fn pairs_in(points: &[FrfPoint], db: &[f64]) -> Vec<Pair> {
    let n = db.len();
    let smooth: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(2), (i + 3).min(n));
            db[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect();
    let at = |f: f64| {
        let k = points.iter().position(|p| p.f_hz == f).unwrap_or(0);
        smooth[k]
    };
    let mut peaks = prominent(points, &smooth, 1.0);
    let mut dips = prominent(points, &smooth, -1.0);
    peaks.retain(|p| p.1 > 0.5);
    dips.retain(|p| p.1 > 0.5);
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut used = vec![false; dips.len()];
    let mut pairs = Vec::new();
    for (fp, _) in peaks {
        let pick = (0..dips.len())
            .filter(|&k| !used[k])
            .min_by(|&a, &b| {
                let cost = |k: usize| {
                    let (fz, _) = dips[k];
                    (fz / fp).ln().abs() + if fz < fp { 0.0 } else { 0.5 }
                };
                cost(a).total_cmp(&cost(b))
            })
            .filter(|&k| (dips[k].0 / fp).ln().abs() < 0.7);
        let (fz, dip_db) = match pick {
            Some(k) => {
                used[k] = true;
                (dips[k].0, at(dips[k].0))
            }
            // A resonance with no dip near it: start the zero just below it.
            None => (0.9 * fp, at(fp) - 6.0),
        };
        pairs.push(Pair {
            zero_hz: fz,
            pole_hz: fp,
            dip_db,
            peak_db: at(fp),
        });
    }
    pairs
}

/// Local maxima of `sign·y` with their topographic prominence (dB): the height above the higher
/// of the lowest points between the maximum and the nearest higher point on each side (or the
/// end of the data).
fn prominent(points: &[FrfPoint], y: &[f64], sign: f64) -> Vec<(f64, f64)> {
    let v: Vec<f64> = y.iter().map(|x| sign * x).collect();
    let n = v.len();
    let mut out = Vec::new();
    for i in 0..n {
        let left_ok = i == 0 || v[i] > v[i - 1];
        let right_ok = i + 1 == n || v[i] >= v[i + 1];
        if !(left_ok && right_ok) || i == 0 || i + 1 == n {
            continue;
        }
        let mut left_min = v[i];
        for k in (0..i).rev() {
            if v[k] > v[i] {
                break;
            }
            left_min = left_min.min(v[k]);
        }
        let mut right_min = v[i];
        for &x in &v[i + 1..] {
            if x > v[i] {
                break;
            }
            right_min = right_min.min(x);
        }
        out.push((points[i].f_hz, v[i] - left_min.max(right_min)));
    }
    out
}

/// Coherence-weighted rms error (dB, degrees) of the fit: what the fit minimized, in units a
/// user can judge.
fn weighted_rms(points: &[FrfPoint], shape: &Shape, n: usize, theta: &[f64]) -> (f64, f64) {
    let (mut db, mut deg, mut w) = (0.0, 0.0, 0.0);
    for p in points {
        let q = (shape.response(n, theta, 2.0 * PI * p.f_hz, None) / p.response()).ln();
        let (e_db, e_deg) = (q.re * 20.0 / std::f64::consts::LN_10, q.im.to_degrees());
        db += p.coherence * e_db * e_db;
        deg += p.coherence * e_deg * e_deg;
        w += p.coherence;
    }
    ((db / w).sqrt(), (deg / w).sqrt())
}

fn rms_errors(points: &[FrfPoint], shape: &Shape, n: usize, theta: &[f64]) -> (f64, f64) {
    let b = band(points, shape, n, theta, 0.0, f64::INFINITY);
    (b.rms_db, b.rms_deg)
}

/// Unweighted residual (dB, degrees) of the model against the data over [lo, hi) Hz.
fn band(
    points: &[FrfPoint],
    shape: &Shape,
    n: usize,
    theta: &[f64],
    lo: f64,
    hi: f64,
) -> ResidualBand {
    let mut b = ResidualBand {
        from_hz: f64::INFINITY,
        to_hz: 0.0,
        points: 0,
        rms_db: 0.0,
        worst_db: 0.0,
        rms_deg: 0.0,
        worst_deg: 0.0,
    };
    for p in points.iter().filter(|p| p.f_hz >= lo && p.f_hz < hi) {
        let q = (shape.response(n, theta, 2.0 * PI * p.f_hz, None) / p.response()).ln();
        let (db, deg) = (q.re * 20.0 / std::f64::consts::LN_10, q.im.to_degrees());
        b.from_hz = b.from_hz.min(p.f_hz);
        b.to_hz = b.to_hz.max(p.f_hz);
        b.points += 1;
        b.rms_db += db * db;
        b.rms_deg += deg * deg;
        b.worst_db = b.worst_db.max(db.abs());
        b.worst_deg = b.worst_deg.max(deg.abs());
    }
    if b.points > 0 {
        b.rms_db = (b.rms_db / b.points as f64).sqrt();
        b.rms_deg = (b.rms_deg / b.points as f64).sqrt();
    }
    b
}

fn residual_bands(
    points: &[FrfPoint],
    shape: &Shape,
    n: usize,
    theta: &[f64],
) -> (ResidualBand, Vec<ResidualBand>) {
    let whole = band(points, shape, n, theta, 0.0, f64::INFINITY);
    let first = points[0].f_hz.log10().floor() as i32;
    let last = points[points.len() - 1].f_hz.log10().floor() as i32;
    let decades = (first..=last)
        .map(|d| band(points, shape, n, theta, 10f64.powi(d), 10f64.powi(d + 1)))
        .filter(|b| b.points > 0)
        .collect();
    (whole, decades)
}

/// The sections as the model file lists them: (θ index of a zero's ln f, of a pole's ln f),
/// zeros and poles each sorted by frequency and paired in that order. Which zero shares a section
/// with which pole does not change the product, so the fit cannot tell; this pairing (the k-th
/// anti-resonance with the k-th resonance) is the one a collocated axis shows.
fn sections(n: usize, theta: &[f64]) -> Vec<(usize, usize)> {
    let sorted = |offset: usize| {
        let mut idx: Vec<usize> = (0..n).map(|i| BODY + PER_BIQUAD * i + offset).collect();
        idx.sort_by(|&a, &b| theta[a].total_cmp(&theta[b]));
        idx
    };
    sorted(0).into_iter().zip(sorted(2)).collect()
}

/// The parameters in the model's units, with standard errors mapped from θ (ln f → f).
fn estimates(n: usize, sol: &Solution) -> Vec<Estimate> {
    let se = sol.standard_errors();
    let theta = &sol.params;
    let entry = |name: String, k: usize, unit: &'static str, log: bool| {
        let value = if log { theta[k].exp() } else { theta[k] };
        let (std_error, note) = match se[k] {
            StandardError::Finite(s) => (Some(if log { value * s } else { s }), None),
            StandardError::AtBound(side) => (
                None,
                Some(match side {
                    crate::ident::lm::BoundSide::Lower => "lower bound",
                    crate::ident::lm::BoundSide::Upper => "upper bound",
                }),
            ),
            StandardError::Unidentifiable => (None, Some("unidentifiable")),
        };
        Estimate {
            name,
            value,
            unit,
            std_error,
            note,
        }
    };
    let mut out = vec![
        entry("inertia_kg_m2".into(), 0, "kg·m²", true),
        entry("delay_s".into(), 1, "s", false),
    ];
    for (i, (z, p)) in sections(n, theta).into_iter().enumerate() {
        out.push(entry(format!("biquads[{i}].zero_freq_hz"), z, "Hz", true));
        out.push(entry(
            format!("biquads[{i}].zero_damping"),
            z + 1,
            "",
            false,
        ));
        out.push(entry(format!("biquads[{i}].pole_freq_hz"), p, "Hz", true));
        out.push(entry(
            format!("biquads[{i}].pole_damping"),
            p + 1,
            "",
            false,
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Axis;

    fn theta_of(m: &AxisModel) -> Vec<f64> {
        let mut t = vec![m.inertia_kg_m2.ln(), m.delay_s];
        for b in &m.biquads {
            t.extend([
                b.zero_freq_hz.ln(),
                b.zero_damping,
                b.pole_freq_hz.ln(),
                b.pole_damping,
            ]);
        }
        t
    }

    #[test]
    fn the_fitted_response_is_the_models_sampled_response() {
        for axis in Axis::ALL {
            let m = AxisModel::default_for(axis);
            let shape = Shape::new(&m, 1e-3);
            let theta = theta_of(&m);
            for f in [5.0, 31.0, 113.0, 199.0, 420.0] {
                let w = 2.0 * PI * f;
                let want = m.sampled_frequency_response(w, 1e-3, 0.0, shape.aliases);
                let got = shape.response(m.biquads.len(), &theta, w, None);
                assert!(
                    (got - want).norm() <= 1e-12 * want.norm(),
                    "{axis} {f}: {got} {want}"
                );
            }
        }
    }

    #[test]
    fn the_analytic_jacobian_matches_central_differences() {
        let m = AxisModel::default_for(Axis::Traverse);
        let shape = Shape::new(&m, 1e-3);
        let n = m.biquads.len();
        let theta = theta_of(&m);
        let mut d = vec![Complex64::new(0.0, 0.0); theta.len()];
        for f in [7.0, 30.0, 121.0, 190.0] {
            let w = 2.0 * PI * f;
            let g = shape.response(n, &theta, w, Some(&mut d));
            for k in 0..theta.len() {
                let h = 1e-6 * theta[k].abs().max(1e-3);
                let (mut a, mut b) = (theta.clone(), theta.clone());
                a[k] += h;
                b[k] -= h;
                let fd =
                    (shape.response(n, &a, w, None) - shape.response(n, &b, w, None)) / (2.0 * h);
                assert!(
                    (fd - d[k]).norm() <= 1e-6 * g.norm().max(d[k].norm()),
                    "{f} Hz θ[{k}]: analytic {} vs {fd}",
                    d[k]
                );
            }
        }
    }

    #[test]
    fn the_shipped_models_own_response_is_identified_back_exactly() {
        // Noise-free data from the model itself: the fit must return the model.
        let m = AxisModel::default_for(Axis::Traverse);
        let frf: Vec<FrfPoint> = (0..=780)
            .map(|k| {
                let f = 5.0 + 0.25 * k as f64;
                let g = m.sampled_frequency_response(2.0 * PI * f, 1e-3, 0.0, fit_aliases(&m));
                FrfPoint {
                    f_hz: f,
                    mag_db: 20.0 * g.norm().log10(),
                    phase_deg: g.arg().to_degrees(),
                    coherence: 1.0,
                }
            })
            .collect();
        let fit = identify(&frf, &m, &FitOptions::default()).unwrap();
        let r = &fit.report;
        println!("{:#?}", r);
        assert_eq!(r.biquads, 4, "{}", r.biquads_reason);
        assert!(
            r.residual.worst_db < 1e-3 && r.residual.worst_deg < 1e-2,
            "{r:?}"
        );
        assert!((fit.model.inertia_kg_m2 / m.inertia_kg_m2 - 1.0).abs() < 1e-4);
        assert!((fit.model.delay_s - m.delay_s).abs() < 1e-6);
    }
}
