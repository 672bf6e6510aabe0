//! The loop's frequency-domain figures for thousands of candidates: the plant's sampled-data
//! response is computed once on a log grid, so a candidate costs only its realized
//! controller's response on that grid. Gain and phase margins are read from the grid with
//! linear interpolation in log ω (python-control's conventions, as `lti::margins`), Ms and the
//! controller's high-frequency gain are grid maxima. The final check of every result uses the
//! console's exact loop check (`sim::loop_check`); a test keeps the two within a small
//! tolerance.

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::Serialize;

use crate::control::Fopid;
use crate::error::Result;
use crate::lti::GridOptions;
use crate::plant::AxisModel;
use crate::shaping::{Shaping, ShapingRuntime};
use crate::sim::axis::TS;

/// Aliases summed in the plant's sampled response (as the loop check).
const ALIASES: usize = 20;

/// Grid density of the search (the exact check uses 200 per decade and refines).
pub const POINTS_PER_DECADE: usize = 100;

/// The plant is also kept on a grid this many times finer, to refine the sensitivity peak and
/// the crossings: a lightly damped resonance's peak, and its fast phase, fall between the
/// coarse points.
const REFINE: usize = 8;

/// The plant's sampled-data response on the search grid.
#[derive(Debug, Clone)]
pub struct PlantGrid {
    /// rad/s, ascending.
    pub w: Vec<f64>,
    pub plant: Vec<Complex64>,
    /// The fine grid: `REFINE` intervals per coarse one, `fine_w[REFINE·i] = w[i]`.
    fine_w: Vec<f64>,
    fine_plant: Vec<Complex64>,
}

/// A candidate's figures on the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GridMargins {
    pub gain_margin_db: f64,
    pub gain_margin_hz: f64,
    pub phase_margin_deg: f64,
    pub crossover_hz: f64,
    pub ms: f64,
    /// Largest |C| (dB) at and above the high-frequency bound's frequency (−∞ if none).
    pub hf_gain_db: f64,
}

impl PlantGrid {
    /// The grid of the loop check (0.05 Hz to just below Nyquist) for `model` without its
    /// sensor errors.
    pub fn new(model: &AxisModel) -> Result<Self> {
        Self::with_shaping(model, &Shaping::none())
    }

    /// The grid of the plant as the controller's output sees it through `shaping` (filters,
    /// and the observer closed around the plant): fixed for every candidate, so computed here.
    pub fn with_shaping(model: &AxisModel, shaping: &Shaping) -> Result<Self> {
        let rt = ShapingRuntime::new(shaping, TS)?;
        let opts = GridOptions::new(2.0 * PI * 0.05, 0.999 * PI / TS, POINTS_PER_DECADE)?;
        let w = opts.grid(None)?;
        let m = model.without_sensor_errors();
        let at = |w: f64| rt.shaped_plant(m.sampled_frequency_response(w, TS, 0.0, ALIASES), w);
        let plant = w.iter().map(|&w| at(w)).collect();
        let mut fine_w = Vec::with_capacity(w.len() * REFINE);
        for pair in w.windows(2) {
            let (a, b) = (pair[0].ln(), pair[1].ln());
            for k in 0..REFINE {
                fine_w.push((a + (b - a) * k as f64 / REFINE as f64).exp());
            }
        }
        fine_w.extend(w.last());
        let fine_plant = fine_w.iter().map(|&w| at(w)).collect();
        Ok(Self {
            w,
            plant,
            fine_w,
            fine_plant,
        })
    }

    /// The open loop C·P on the grid.
    pub fn open_loop(&self, c: &Fopid) -> Vec<Complex64> {
        self.w
            .iter()
            .zip(&self.plant)
            .map(|(&w, &p)| c.freq_response(w) * p)
            .collect()
    }

    /// Margins, Ms and the controller's gain from `hf_hz` on.
    pub fn margins(&self, c: &Fopid, hf_hz: Option<f64>) -> GridMargins {
        self.margins_shaped(c, hf_hz, None)
    }

    /// [`PlantGrid::margins`] with a candidate's own loop shaping applied on the fly (when the
    /// filters are tuned too, so they differ per candidate; the grid then holds the bare plant).
    pub fn margins_shaped(
        &self,
        c: &Fopid,
        hf_hz: Option<f64>,
        shaping: Option<&ShapingRuntime>,
    ) -> GridMargins {
        let shape = |p: Complex64, w: f64| match shaping {
            Some(rt) => rt.shaped_plant(p, w),
            None => p,
        };
        let hz = |w: f64| w / (2.0 * PI);
        let mut hf = f64::NEG_INFINITY;
        let mut l = Vec::with_capacity(self.w.len());
        for (&w, &p) in self.w.iter().zip(&self.plant) {
            let p = shape(p, w);
            let cw = c.freq_response(w);
            if hf_hz.is_some_and(|f| hz(w) >= f) {
                hf = hf.max(20.0 * cw.norm().log10());
            }
            l.push(cw * p);
        }
        let (mut gm, mut gm_w) = (f64::INFINITY, f64::NAN);
        let (mut pm, mut pm_w) = (f64::INFINITY, f64::NAN);
        let mut ms = 0.0f64;
        let one = Complex64::new(1.0, 0.0);
        // L on the fine grid inside coarse interval i (REFINE + 1 points, both ends included).
        let fine = |i: usize| -> Vec<(f64, Complex64)> {
            let j0 = (i - 1) * REFINE;
            (0..=REFINE)
                .map(|k| {
                    let j = j0 + k;
                    let w = self.fine_w[j];
                    let lw = if k == 0 {
                        l[i - 1]
                    } else if k == REFINE {
                        l[i]
                    } else {
                        c.freq_response(w) * shape(self.fine_plant[j], w)
                    };
                    (w.ln(), lw)
                })
                .collect()
        };
        for i in 0..l.len() {
            let s = (one + l[i]).norm();
            ms = ms.max(if s > 0.0 { 1.0 / s } else { f64::INFINITY });
            if i == 0 {
                continue;
            }
            let (a, b) = (l[i - 1], l[i]);
            let im_change = a.im.signum() != b.im.signum() && a.im != 0.0;
            let mag_change = (a.norm().ln() > 0.0) != (b.norm().ln() > 0.0);
            if !(im_change || mag_change) {
                continue;
            }
            // A crossing in this coarse interval: locate it on the fine grid, where the phase
            // near a resonance is close enough to linear to interpolate.
            let pts = fine(i);
            for win in pts.windows(2) {
                let ((wa, a), (wb, b)) = (win[0], win[1]);
                if a.im.signum() != b.im.signum() && a.im != 0.0 {
                    let t = a.im / (a.im - b.im);
                    let re = a.re + t * (b.re - a.re);
                    if re < 0.0 {
                        let mag = (a.norm().ln() * (1.0 - t) + b.norm().ln() * t).exp();
                        let g = 1.0 / mag;
                        if g.ln().abs() < gm.ln().abs() {
                            gm = g;
                            gm_w = (wa + t * (wb - wa)).exp();
                        }
                    }
                }
                let (la, lb) = (a.norm().ln(), b.norm().ln());
                if (la > 0.0) != (lb > 0.0) {
                    let t = la / (la - lb);
                    // Interpolate the phase along the shorter way round.
                    let (pa, mut pb) = (a.arg(), b.arg());
                    if pb - pa > PI {
                        pb -= 2.0 * PI;
                    } else if pa - pb > PI {
                        pb += 2.0 * PI;
                    }
                    let m = (pa + t * (pb - pa)).to_degrees().rem_euclid(360.0) - 180.0;
                    if m.abs() < pm.abs() {
                        pm = m;
                        pm_w = (wa + t * (wb - wa)).exp();
                    }
                }
            }
        }
        // Refine the sensitivity peak on the fine grid around the coarse maximum.
        let one_s = |w: f64, p: Complex64| {
            let s = (one + c.freq_response(w) * p).norm();
            if s > 0.0 { 1.0 / s } else { f64::INFINITY }
        };
        let i_max = (0..l.len())
            .max_by(|&a, &b| (one + l[b]).norm().total_cmp(&(one + l[a]).norm()))
            .unwrap_or(0);
        let from = i_max.saturating_sub(1) * REFINE;
        let to = ((i_max + 1) * REFINE).min(self.fine_w.len() - 1);
        for j in from..=to {
            if j % REFINE != 0 {
                let w = self.fine_w[j];
                ms = ms.max(one_s(w, shape(self.fine_plant[j], w)));
            }
        }
        GridMargins {
            gain_margin_db: 20.0 * gm.log10(),
            gain_margin_hz: hz(gm_w),
            phase_margin_deg: pm,
            crossover_hz: hz(pm_w),
            ms,
            hf_gain_db: hf,
        }
    }
}
