//! Stability and robustness figures of a loop: poles and stability of rational models; gain and
//! phase margins with their crossover frequencies (python-control's `stability_margins`
//! semantics), peak sensitivity Ms, peak complementary sensitivity Mt and bandwidth.
//!
//! Everything except `poles`/`is_stable` works on any [`FrequencyResponse`] — rational models,
//! exact fractional controllers, delays, measured FRFs — by a dense log-spaced grid followed by
//! refinement: bisection (in log ω) for crossings, golden-section search for peaks. A feature
//! narrower than the grid spacing (a resonance with damping ξ well below the relative spacing
//! ln(10)/points_per_decade) can be missed entirely; raise `points_per_decade` for such loops.
//! Likewise a delay e^{−sT} turns the phase once every 2π/T rad/s: phase crossovers are all
//! found only where the grid step ω·ln(10)/points_per_decade is below about π/T (up to
//! ≈ 5·10⁴ rad/s for T = 6.4 ms at the default density); crossings missed there have |L| ≪ 1
//! in practice and would not set the reported (closest to 0 dB) gain margin anyway.

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_positive};
use crate::lti::frequency::{FrequencyResponse, db, logspace};
use crate::lti::zpk::Zpk;

/// The frequency grid searched (rad/s), before refinement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridOptions {
    pub w_min: f64,
    pub w_max: f64,
    pub points_per_decade: usize,
}

impl Default for GridOptions {
    /// 1e-3 to 1e5 rad/s (capped below Nyquist for discrete systems), 400 points per decade.
    fn default() -> Self {
        Self {
            w_min: 1e-3,
            w_max: 1e5,
            points_per_decade: 400,
        }
    }
}

impl GridOptions {
    /// Checked constructor: 0 < w_min < w_max, 10 ≤ points_per_decade ≤ 100 000.
    pub fn new(w_min: f64, w_max: f64, points_per_decade: usize) -> Result<Self> {
        let o = Self {
            w_min,
            w_max,
            points_per_decade,
        };
        o.validate()?;
        Ok(o)
    }

    fn validate(&self) -> Result<()> {
        check_positive("w_min", self.w_min)?;
        check_positive("w_max", self.w_max)?;
        if self.w_max <= self.w_min {
            return Err(Error::param(
                "w_max",
                self.w_max,
                format!("a frequency above w_min = {}", self.w_min),
            ));
        }
        if !(10..=100_000).contains(&self.points_per_decade) {
            return Err(Error::param(
                "points_per_decade",
                self.points_per_decade,
                "10 to 100000",
            ));
        }
        Ok(())
    }

    /// The grid for a system: capped just below its Nyquist limit, if it has one.
    pub fn grid(&self, nyquist: Option<f64>) -> Result<Vec<f64>> {
        self.validate()?;
        let w_max = match nyquist {
            Some(n) => self.w_max.min(n * (1.0 - 1e-6)),
            None => self.w_max,
        };
        if w_max <= self.w_min {
            return Err(Error::param(
                "w_min",
                self.w_min,
                format!("a frequency below the Nyquist limit {w_max} rad/s"),
            ));
        }
        let decades = (w_max / self.w_min).log10();
        let n = ((decades * self.points_per_decade as f64).ceil() as usize).max(2) + 1;
        Ok(logspace(self.w_min, w_max, n))
    }
}

/// Gain and phase margins, python-control's `stability_margins` (gm, pm, sm, wpc, wgc, wms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// Gain margin as a ratio, 1/|L| at the phase crossover; of several, the one closest to
    /// 1 (0 dB). Infinite when L never crosses the negative real axis in the grid.
    pub gm: f64,
    /// The gain margin in dB.
    pub gm_db: f64,
    /// Phase margin in degrees, `(∠L mod 360°) − 180°` at the gain crossover, in [−180, 180);
    /// of several, the one smallest in magnitude. Infinite when |L| never crosses 1.
    pub pm: f64,
    /// Phase-crossover frequency (rad/s) where `gm` is measured; NaN if none.
    pub wcg: f64,
    /// Gain-crossover frequency (rad/s) where `pm` is measured; NaN if none.
    pub wcp: f64,
    /// Stability margin: the smallest distance |1 + L| from the critical point, = 1/Ms.
    pub sm: f64,
    /// Frequency (rad/s) of the stability margin (of the sensitivity peak).
    pub wsm: f64,
}

/// A peak of a magnitude: its value and frequency (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    pub value: f64,
    pub w: f64,
}

/// Poles of a rational model.
pub fn poles(sys: &Zpk) -> Vec<Complex64> {
    sys.poles.clone()
}

/// Whether every pole is strictly stable (open left half plane, or inside the unit circle).
pub fn is_stable(sys: &Zpk) -> bool {
    sys.is_stable()
}

/// Every phase crossover in the grid: (ω, gain margin 1/|L(jω)|), where L crosses the
/// negative real axis.
pub fn phase_crossovers<L: FrequencyResponse>(
    l: &L,
    opts: &GridOptions,
) -> Result<Vec<(f64, f64)>> {
    let (grid, vals) = sample(l, opts)?;
    Ok(phase_crossovers_on(l, &grid, &vals))
}

/// Every gain crossover in the grid: (ω, phase margin in degrees) where |L(jω)| crosses 1.
pub fn gain_crossovers<L: FrequencyResponse>(l: &L, opts: &GridOptions) -> Result<Vec<(f64, f64)>> {
    let (grid, vals) = sample(l, opts)?;
    Ok(gain_crossovers_on(l, &grid, &vals))
}

/// The grid for `l` and the response on it (evaluated once, shared by the analyses).
fn sample<L: FrequencyResponse>(l: &L, opts: &GridOptions) -> Result<(Vec<f64>, Vec<Complex64>)> {
    let grid = opts.grid(l.nyquist_limit())?;
    let vals = grid.iter().map(|&w| l.freq_response(w)).collect();
    Ok((grid, vals))
}

fn phase_crossovers_on<L: FrequencyResponse>(
    l: &L,
    grid: &[f64],
    vals: &[Complex64],
) -> Vec<(f64, f64)> {
    let im: Vec<f64> = vals.iter().map(|v| v.im).collect();
    let mut out = Vec::new();
    for w in sign_changes(grid, &im, |w| l.freq_response(w).im) {
        let v = l.freq_response(w);
        // A sign change of Im L through a pole, or on the positive real axis, is no crossover.
        if v.re < 0.0 && v.norm().is_finite() && v.im.abs() <= 1e-6 * v.norm() {
            out.push((w, 1.0 / v.norm()));
        }
    }
    out
}

fn gain_crossovers_on<L: FrequencyResponse>(
    l: &L,
    grid: &[f64],
    vals: &[Complex64],
) -> Vec<(f64, f64)> {
    let logmag: Vec<f64> = vals.iter().map(|v| v.norm().ln()).collect();
    sign_changes(grid, &logmag, |w| l.freq_response(w).norm().ln())
        .into_iter()
        .map(|w| (w, phase_margin_at(l.freq_response(w))))
        .collect()
}

/// `(∠L in degrees mod 360) − 180`, python-control's phase margin formula.
fn phase_margin_at(v: Complex64) -> f64 {
    v.arg().to_degrees().rem_euclid(360.0) - 180.0
}

/// Gain, phase and stability margins of the loop `l`, with their frequencies.
pub fn stability_margins<L: FrequencyResponse>(l: &L, opts: &GridOptions) -> Result<Margins> {
    let (grid, vals) = sample(l, opts)?;
    let (wcg, gm) = phase_crossovers_on(l, &grid, &vals)
        .into_iter()
        .min_by(|a, b| a.1.ln().abs().total_cmp(&b.1.ln().abs()))
        .unwrap_or((f64::NAN, f64::INFINITY));
    let (wcp, pm) = gain_crossovers_on(l, &grid, &vals)
        .into_iter()
        .min_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        .unwrap_or((f64::NAN, f64::INFINITY));
    let s = Sensitivity(l);
    let mags: Vec<f64> = vals.iter().map(|&v| magnitude(sensitivity_of(v))).collect();
    let ms = peak_on(&|w| magnitude(s.freq_response(w)), &grid, &mags);
    Ok(Margins {
        gm,
        gm_db: db(gm),
        pm,
        wcg,
        wcp,
        sm: 1.0 / ms.value,
        wsm: ms.w,
    })
}

/// |H|, with NaN (0/0 at a pole-zero point on the axis) read as unbounded.
fn magnitude(v: Complex64) -> f64 {
    let m = v.norm();
    if m.is_nan() { f64::INFINITY } else { m }
}

/// Peak of |H(jω)| over the grid, refined by golden-section search around the largest local
/// maxima. A non-finite magnitude (a pole on the axis) is returned as an infinite peak.
pub fn peak_gain<H: FrequencyResponse>(h: &H, opts: &GridOptions) -> Result<Peak> {
    let grid = opts.grid(h.nyquist_limit())?;
    let mag = |w: f64| magnitude(h.freq_response(w));
    let vals: Vec<f64> = grid.iter().map(|&w| mag(w)).collect();
    Ok(peak_on(&mag, &grid, &vals))
}

/// Peak of a magnitude sampled as `vals` on `grid`, refined with `mag`.
fn peak_on(mag: &impl Fn(f64) -> f64, grid: &[f64], vals: &[f64]) -> Peak {
    if let Some(k) = vals.iter().position(|v| v.is_infinite()) {
        return Peak {
            value: f64::INFINITY,
            w: grid[k],
        };
    }
    // Local maxima of the sampled magnitude (ends included), largest first.
    let n = vals.len();
    let mut maxima: Vec<usize> = (0..n)
        .filter(|&k| (k == 0 || vals[k] >= vals[k - 1]) && (k + 1 == n || vals[k] >= vals[k + 1]))
        .collect();
    maxima.sort_by(|&a, &b| vals[b].total_cmp(&vals[a]));
    let mut best = Peak {
        value: vals.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        w: grid[maxima.first().copied().unwrap_or(0)],
    };
    for &k in maxima.iter().take(8) {
        let lo = grid[k.saturating_sub(1)];
        let hi = grid[(k + 1).min(n - 1)];
        let (w, v) = golden_max(mag, lo, hi);
        if v > best.value {
            best = Peak { value: v, w };
        }
    }
    best
}

/// Peak sensitivity Ms = max |1 / (1 + L(jω))|, and its frequency.
pub fn peak_sensitivity<L: FrequencyResponse>(l: &L, opts: &GridOptions) -> Result<Peak> {
    peak_gain(&Sensitivity(l), opts)
}

/// Peak complementary sensitivity Mt = max |L / (1 + L)|, and its frequency.
pub fn peak_complementary_sensitivity<L: FrequencyResponse>(
    l: &L,
    opts: &GridOptions,
) -> Result<Peak> {
    peak_gain(&Complementary(l), opts)
}

/// First frequency where |H(jω)| falls `drop_db` (e.g. 3) below its value at the grid's lowest
/// frequency, which stands in for the DC gain (python-control's `bandwidth(sys, dbdrop)`;
/// for loops with integral action that reference is 1). `None` if it never falls that far in
/// the grid.
pub fn bandwidth<H: FrequencyResponse>(
    h: &H,
    opts: &GridOptions,
    drop_db: f64,
) -> Result<Option<f64>> {
    check_positive("drop_db", drop_db)?;
    let grid = opts.grid(h.nyquist_limit())?;
    let reference = h.freq_response(grid[0]).norm();
    if !(reference.is_finite() && reference > 0.0) {
        return Err(Error::numerical(
            "bandwidth",
            format!(
                "the response at w_min = {} rad/s is {reference}: no finite reference gain",
                grid[0]
            ),
        ));
    }
    let threshold = (reference.ln()) - drop_db / 20.0 * std::f64::consts::LN_10;
    let f = |w: f64| h.freq_response(w).norm().ln() - threshold;
    let Some(k) = grid.iter().position(|&w| f(w) < 0.0) else {
        return Ok(None);
    };
    if k == 0 {
        return Ok(Some(grid[0]));
    }
    Ok(Some(bisect_log(&f, grid[k - 1], grid[k])))
}

/// Closed-loop bandwidth: the −3 dB frequency of T = L / (1 + L).
pub fn closed_loop_bandwidth<L: FrequencyResponse>(
    l: &L,
    opts: &GridOptions,
) -> Result<Option<f64>> {
    bandwidth(&Complementary(l), opts, 3.0)
}

/// S = 1/(1 + L) of a loop.
pub struct Sensitivity<L>(pub L);

impl<L: FrequencyResponse> FrequencyResponse for Sensitivity<L> {
    fn freq_response(&self, w: f64) -> Complex64 {
        sensitivity_of(self.0.freq_response(w))
    }
    fn nyquist_limit(&self) -> Option<f64> {
        self.0.nyquist_limit()
    }
}

/// 1/(1 + L), with S = 0 where L is unbounded.
fn sensitivity_of(l: Complex64) -> Complex64 {
    if l.norm().is_infinite() {
        return Complex64::new(0.0, 0.0);
    }
    (Complex64::new(1.0, 0.0) + l).inv()
}

/// T = L/(1 + L) of a loop.
pub struct Complementary<L>(pub L);

impl<L: FrequencyResponse> FrequencyResponse for Complementary<L> {
    fn freq_response(&self, w: f64) -> Complex64 {
        let l = self.0.freq_response(w);
        if l.norm().is_infinite() {
            return Complex64::new(1.0, 0.0);
        }
        l / (Complex64::new(1.0, 0.0) + l)
    }
    fn nyquist_limit(&self) -> Option<f64> {
        self.0.nyquist_limit()
    }
}

/// Roots of `f` between consecutive grid points where its samples `vals` change sign, refined
/// by bisection. Non-finite samples break the chain (no crossing is claimed across them).
fn sign_changes(grid: &[f64], vals: &[f64], f: impl Fn(f64) -> f64) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 0..grid.len().saturating_sub(1) {
        let (a, b) = (vals[k], vals[k + 1]);
        if !(a.is_finite() && b.is_finite()) {
            continue;
        }
        if b == 0.0 && a != 0.0 {
            out.push(grid[k + 1]);
        } else if a * b < 0.0 {
            out.push(bisect_log(&f, grid[k], grid[k + 1]));
        }
    }
    out
}

/// Root of `f` bracketed by a sign change on [lo, hi], in log ω: the Illinois variant of
/// regula falsi (superlinear on smooth crossings, the bracket kept), with a bisection step
/// whenever interpolation is impossible; stops when the bracket or the step is a few ulps.
fn bisect_log(f: &impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    let (mut a, mut b) = (lo.ln(), hi.ln());
    let (mut fa, mut fb) = (f(lo), f(hi));
    let mut side = 0i8;
    let mut prev = f64::NAN;
    for _ in 0..200 {
        let tol = 4.0 * f64::EPSILON * a.abs().max(b.abs()).max(1.0);
        if (b - a).abs() <= tol {
            break;
        }
        let x = if fa.is_finite() && fb.is_finite() && fa != fb {
            let x = b - fb * (b - a) / (fb - fa);
            if x > a && x < b { x } else { 0.5 * (a + b) }
        } else {
            0.5 * (a + b)
        };
        let fx = f(x.exp());
        if fx == 0.0 || (x - prev).abs() <= tol {
            return x.exp();
        }
        prev = x;
        if (fx < 0.0) == (fa < 0.0) {
            a = x;
            fa = fx;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            b = x;
            fb = fx;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    // The end with the smaller residual.
    if fa.abs() <= fb.abs() {
        a.exp()
    } else {
        b.exp()
    }
}

/// Golden-section search for the maximum of `f` on [lo, hi] in log ω.
fn golden_max(f: &impl Fn(f64) -> f64, lo: f64, hi: f64) -> (f64, f64) {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (lo.ln(), hi.ln());
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c.exp()), f(d.exp()));
    for _ in 0..200 {
        if (b - a).abs() <= 1e-13 * (1.0 + a.abs().max(b.abs())) {
            break;
        }
        if fc >= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c.exp());
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d.exp());
        }
    }
    let candidates = [(lo, f(lo)), (hi, f(hi)), (c.exp(), fc), (d.exp(), fd)];
    candidates.into_iter().fold(
        (lo, f64::NEG_INFINITY),
        |best, x| if x.1 > best.1 { x } else { best },
    )
}

/// Phase of a response in degrees, unwrapped along a grid (for plotting and reports).
pub fn unwrapped_phase_deg<H: FrequencyResponse>(h: &H, grid: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(grid.len());
    for &w in grid {
        let p = h.freq_response(w).arg();
        let v = match out.last() {
            Some(&prev) => {
                let prev_rad = prev.to_radians();
                let k = ((prev_rad - p) / (2.0 * PI)).round();
                (p + 2.0 * PI * k).to_degrees()
            }
            None => p.to_degrees(),
        };
        out.push(v);
    }
    out
}
