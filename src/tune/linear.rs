//! The lean linear path of tuning: the sampled speed loop of one axis as a handful of
//! multiply-adds a tick, for evaluating thousands of candidate controllers.
//!
//! The plant is the model's linear part (torque loop, rigid body with the cable's spring and
//! damper, bi-quads), discretized once by the exact zero-order hold at the servo unit's 1 ms
//! ([`ContinuousModel::zoh`], the same matrices the full simulator's plant uses) with the
//! delay split into whole ticks (a ring of past commands) and a fraction (two input columns,
//! the command before and after the switch inside the tick). States that never reach the gyro
//! (the line-of-sight angle, unused bi-quads) are dropped. The controller is the servo unit's
//! own realized [`Fopid`], with the torque saturation and the clamping anti-windup flag exactly
//! as `sim::axis` drives them, so a loop that saturates is still simulated exactly.
//!
//! What it leaves out, and so when it is not used: friction, backlash, end-stops that the
//! scenario could reach, a gyro not read on the servo unit's clock, and sensor noise, bias and
//! quantization (the search runs on the deterministic loop; the final check of every result
//! runs the full simulator on the model as given). `tests/integration/tune_agreement.rs` checks
//! that both paths give the same loop.

use crate::control::{Fopid, FopidParams, OutputLimits, SpeedLimiter};
use crate::error::{Error, Result};
use crate::plant::AxisModel;
use crate::plant::discretize::{ContinuousModel, NX, U_COMMAND, X_LOS_ANGLE};
use crate::shaping::{Shaping, ShapingRuntime};
use crate::sim::axis::TS;

/// The sampled speed loop of one axis on the linear plant.
#[derive(Debug, Clone)]
pub struct LinearLoop {
    /// Kept states.
    n: usize,
    /// Φ rows (row-major n × n), each used up to `row_len` (Φ is block lower triangular).
    phi: Vec<f64>,
    row_len: Vec<usize>,
    /// Input columns of the command after (`g_new`) and before (`g_old`) the switch.
    g_new: Vec<f64>,
    g_old: Vec<f64>,
    /// Gyro rate row.
    c: Vec<f64>,
    /// The same plant in real modal form (2 × 2 blocks for complex pole pairs, 1 × 1 for real
    /// poles): some 5 multiply-adds a state and tick instead of n/2 + 3. `None` when the modes
    /// are not distinct enough to separate (repeated poles): the dense rows are used then.
    modal: Option<Modal>,
    /// Whole ticks of delay.
    m: usize,
    torque_max: f64,
    speed_max: f64,
    accel_max: f64,
}

/// What a run of the linear loop saw.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinearRun {
    /// The torque saturated (or the controller limited its output) at some tick.
    pub saturated: bool,
    /// The error left 1000 × the demand's largest magnitude or became non-finite: the run
    /// stopped there and the loop counts as unstable.
    pub diverged: bool,
    /// Largest |torque command| (Nm).
    pub peak_torque: f64,
}

/// Why a model (or scenario) needs the full simulator: `None` when the linear loop is exact.
/// `max_excursion_rad` is the farthest the scenario can turn the axis from 0, signed (its
/// direction), or ∞ when unknown.
pub fn not_linear_reason(model: &AxisModel, max_excursion_rad: f64) -> Option<String> {
    if model.friction.enabled {
        return Some("friction is on".into());
    }
    if model.backlash.enabled {
        return Some("backlash is on".into());
    }
    if model.end_stops.enabled {
        // The axis starts at 0 rad: a positive excursion meets the upper stop, a negative one
        // the lower (an unknown one, ∞, meets both).
        let (lo, hi) = (
            model.end_stops.lower_deg.to_radians(),
            model.end_stops.upper_deg.to_radians(),
        );
        let reached = if max_excursion_rad.is_infinite() {
            true
        } else if max_excursion_rad >= 0.0 {
            max_excursion_rad >= hi
        } else {
            max_excursion_rad <= lo
        };
        if reached {
            return Some(format!(
                "the end-stops ({}°, {}°) are within the scenario's reach",
                model.end_stops.lower_deg, model.end_stops.upper_deg
            ));
        }
    }
    if (model.gyro.period_s - TS).abs() > 1e-12 {
        return Some(format!(
            "the gyro samples every {} s, not on the servo unit's {TS} s clock",
            model.gyro.period_s
        ));
    }
    None
}

impl LinearLoop {
    /// The loop of `model` with the servo unit's torque limit `torque_limit` (Nm; `None` = the
    /// model's actuator limit) and speed/acceleration limits (`None` = the model's). Refuses a
    /// model [`not_linear_reason`] names (with no excursion counted: pass the scenario's).
    pub fn new(
        model: &AxisModel,
        torque_limit: Option<f64>,
        speed_limit: Option<f64>,
        accel_limit: Option<f64>,
        max_excursion_rad: f64,
    ) -> Result<Self> {
        model.validate()?;
        if let Some(why) = not_linear_reason(model, max_excursion_rad) {
            return Err(Error::Other(format!(
                "the linear loop cannot simulate this model exactly: {why}"
            )));
        }
        let ss = ContinuousModel::new(model, false);
        // The gyro sample read at a tick is `age` old (phase and latency on the 1 ms clock);
        // in a linear loop a delay at the output equals one at the input.
        let pl = model.gyro.phase_s + model.gyro.latency_s;
        let age = if pl <= 1e-12 {
            0.0
        } else {
            (pl / TS).ceil() * TS - model.gyro.phase_s
        };
        let td = (model.transport_delay_s() + age) / TS;
        let mut m = td.floor();
        let mut f = td - m;
        if f > 1.0 - 1e-9 {
            m += 1.0;
            f = 0.0;
        }
        let (phi, gamma) = ss.zoh(TS);
        let (g_new_full, g_old_full) = if f > 1e-9 {
            // The old command acts for f·TS, then the new one for (1 − f)·TS.
            let (_, gamma_f) = ss.zoh(f * TS);
            let (phi_rest, gamma_rest) = ss.zoh((1.0 - f) * TS);
            let old = phi_rest * gamma_f.column(U_COMMAND);
            (gamma_rest.column(U_COMMAND).into_owned(), old)
        } else {
            (
                gamma.column(U_COMMAND).into_owned(),
                nalgebra::SVector::<f64, NX>::zeros(),
            )
        };
        // Keep the states that reach the gyro: drop, until none is left to drop, every state
        // that neither the output nor another kept state reads.
        let mut keep: Vec<bool> = (0..NX).map(|i| i != X_LOS_ANGLE).collect();
        loop {
            let mut changed = false;
            for j in 0..NX {
                if !keep[j] || ss.c[j] != 0.0 {
                    continue;
                }
                let read = (0..NX).any(|i| i != j && keep[i] && phi[(i, j)] != 0.0);
                if !read {
                    keep[j] = false;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let idx: Vec<usize> = (0..NX).filter(|&i| keep[i]).collect();
        let n = idx.len();
        let mut phi_k = vec![0.0; n * n];
        let mut row_len = vec![0; n];
        for (r, &i) in idx.iter().enumerate() {
            for (c, &j) in idx.iter().enumerate() {
                let v = phi[(i, j)];
                phi_k[r * n + c] = v;
                if v != 0.0 {
                    row_len[r] = c + 1;
                }
            }
        }
        let g_new: Vec<f64> = idx.iter().map(|&i| g_new_full[i]).collect();
        let g_old: Vec<f64> = idx.iter().map(|&i| g_old_full[i]).collect();
        let c: Vec<f64> = idx.iter().map(|&i| ss.c[i]).collect();
        let modal = Modal::new(n, &phi_k, &g_new, &g_old, &c);
        let torque_max = torque_limit.unwrap_or(model.actuator.torque_limit_nm);
        let speed_max = speed_limit.unwrap_or(model.actuator.speed_limit_rad_s);
        let accel_max = accel_limit.unwrap_or(model.actuator.accel_limit_rad_s2);
        Ok(Self {
            n,
            phi: phi_k,
            row_len,
            g_new,
            g_old,
            c,
            modal,
            m: m as usize,
            torque_max: torque_max.min(model.actuator.torque_limit_nm),
            speed_max,
            accel_max,
        })
    }

    /// States kept.
    pub fn states(&self) -> usize {
        self.n
    }

    /// Whether the plant runs in modal form (else dense rows).
    pub fn is_modal(&self) -> bool {
        self.modal.is_some()
    }

    /// The same loop on the dense rows (for the test that both forms agree).
    pub fn dense(&self) -> Self {
        Self {
            modal: None,
            ..self.clone()
        }
    }

    /// The torque limit the loop saturates at (Nm).
    pub fn torque_max(&self) -> f64 {
        self.torque_max
    }

    /// The speed demand after the servo unit's speed and acceleration limiter, for a requested
    /// demand per tick (the limiter does not depend on the loop, so it is run once).
    pub fn limited_demand(&self, request: &[f64]) -> Result<Vec<f64>> {
        let mut lim = SpeedLimiter::new(self.speed_max, self.accel_max, TS)?;
        Ok(request.iter().map(|&r| lim.update(r)).collect())
    }

    /// The servo unit's controller for `params`: realized at 1 ms, its output limited to the
    /// torque limit (as `sim::axis` does).
    pub fn controller(&self, params: &FopidParams) -> Result<Fopid> {
        let mut p = params.clone();
        p.limits = Some(OutputLimits::symmetric(self.torque_max));
        Fopid::new(p, TS)
    }

    /// Runs the closed loop from rest on the limited `demand` (rad/s per tick), writing the
    /// speed error of every tick to `error` (cleared first). A run that diverges stops there.
    pub fn run(&self, controller: &mut Fopid, demand: &[f64], error: &mut Vec<f64>) -> LinearRun {
        let mut none = ShapingRuntime::new(&Shaping::none(), TS).expect("no shaping is valid");
        self.run_shaped(controller, &mut none, demand, error)
    }

    /// [`LinearLoop::run`] with loop-shaping filters and observer (`shaping`, at rest or where a
    /// previous run left it) between the controller and the saturation, as `sim::axis` has them.
    pub fn run_shaped(
        &self,
        controller: &mut Fopid,
        shaping: &mut ShapingRuntime,
        demand: &[f64],
        error: &mut Vec<f64>,
    ) -> LinearRun {
        let n = self.n;
        let mut x = [0.0f64; NX];
        let mut xn = [0.0f64; NX];
        // Ring of past commands: index k holds the command of tick k (power-of-two length).
        let len = (self.m + 2).next_power_of_two();
        let mask = len - 1;
        let mut ring = vec![0.0f64; len];
        error.clear();
        error.reserve(demand.len());
        let mut out = LinearRun::default();
        let mut saturated_prev = false;
        let bound = 1e3 * demand.iter().fold(0.0f64, |a, d| a.max(d.abs())).max(1e-9);
        let mut y = 0.0;
        for (k, &d) in demand.iter().enumerate() {
            let e = d - y;
            if !e.is_finite() || e.abs() > bound {
                out.diverged = true;
                break;
            }
            error.push(e);
            let c_out = controller.update_with_saturation(e, saturated_prev);
            let request = shaping.command(c_out, y);
            let terms = controller.terms();
            let u = request.clamp(-self.torque_max, self.torque_max);
            shaping.applied(u);
            let sat = request.abs() > self.torque_max || terms.output != terms.unsaturated;
            saturated_prev = sat;
            out.saturated |= sat;
            out.peak_torque = out.peak_torque.max(u.abs());
            ring[k & mask] = u;
            let u_new = if k >= self.m {
                ring[(k - self.m) & mask]
            } else {
                0.0
            };
            let u_old = if k > self.m {
                ring[(k - self.m - 1) & mask]
            } else {
                0.0
            };
            y = match &self.modal {
                Some(md) => md.step(&mut x, u_new, u_old),
                None => {
                    for (r, out) in xn[..n].iter_mut().enumerate() {
                        let row = &self.phi[r * n..r * n + self.row_len[r]];
                        let mut acc = self.g_new[r] * u_new + self.g_old[r] * u_old;
                        for (a, b) in row.iter().zip(&x[..row.len()]) {
                            acc += a * b;
                        }
                        *out = acc;
                    }
                    x[..n].copy_from_slice(&xn[..n]);
                    self.c.iter().zip(&x[..n]).map(|(c, v)| c * v).sum()
                }
            };
        }
        out
    }
}

/// A plant `x⁺ = Φ x + g_new u_new + g_old u_old`, `y = c x` in real modal coordinates: Φ
/// becomes block diagonal (a 2 × 2 block per complex pole pair, a 1 × 1 per real pole).
#[derive(Debug, Clone)]
struct Modal {
    /// Per 2 × 2 block: [m11, m12, m21, m22, gn1, gn2, go1, go2, c1, c2].
    pairs: Vec<[f64; 10]>,
    /// Per real mode: [m, gn, go, c].
    reals: Vec<[f64; 4]>,
}

impl Modal {
    /// The modal form of the dense system, or `None` when its eigenvectors do not separate the
    /// modes cleanly (repeated or nearly repeated poles): the transformed Φ must be block
    /// diagonal to 1e-10 of its largest entry and the transformation well conditioned.
    fn new(n: usize, phi: &[f64], g_new: &[f64], g_old: &[f64], c: &[f64]) -> Option<Self> {
        use nalgebra::DMatrix;
        use num_complex::Complex64;
        let a = DMatrix::from_row_slice(n, n, phi);
        let eig = a.complex_eigenvalues();
        let ac = a.map(|v| Complex64::new(v, 0.0));
        // Columns of T: (Re v, Im v) per complex pair with Im λ > 0, v per real λ.
        let mut cols: Vec<Vec<f64>> = Vec::new();
        let mut kinds: Vec<bool> = Vec::new(); // true = pair
        for lam in eig.iter() {
            if lam.im < -1e-12 * lam.norm().max(1.0) {
                continue;
            }
            let real = lam.im.abs() <= 1e-12 * lam.norm().max(1.0);
            // Inverse iteration beside λ: the solution is dominated by λ's eigenvector.
            let shift = *lam + Complex64::new(1e-9 * lam.norm().max(1.0), 0.0);
            let m = &ac - DMatrix::<Complex64>::identity(n, n) * shift;
            let lu = m.lu();
            let mut v = nalgebra::DVector::<Complex64>::from_fn(n, |i, _| {
                Complex64::new(1.0 + 0.37 * i as f64, 0.11 * i as f64)
            });
            for _ in 0..3 {
                v = lu.solve(&v)?;
                let norm = v.norm();
                if !norm.is_finite() || norm == 0.0 {
                    return None;
                }
                v /= Complex64::new(norm, 0.0);
            }
            if real {
                // Rotate so the vector is real.
                let k = (0..n).max_by(|&i, &j| v[i].norm().total_cmp(&v[j].norm()))?;
                let ph = v[k] / v[k].norm();
                cols.push(v.iter().map(|z| (z / ph).re).collect());
                kinds.push(false);
            } else {
                cols.push(v.iter().map(|z| z.re).collect());
                cols.push(v.iter().map(|z| z.im).collect());
                kinds.push(true);
            }
        }
        if cols.len() != n {
            return None;
        }
        let t = DMatrix::from_fn(n, n, |i, j| cols[j][i]);
        let svd = t.clone().svd(false, false);
        let (smax, smin) = (svd.singular_values.max(), svd.singular_values.min());
        if !(smin > 0.0 && smax / smin < 1e8) {
            return None;
        }
        let ti = t.clone().try_inverse()?;
        let pm = &ti * &a * &t;
        let gn = &ti * nalgebra::DVector::from_column_slice(g_new);
        let go = &ti * nalgebra::DVector::from_column_slice(g_old);
        let cm = nalgebra::RowDVector::from_row_slice(c) * &t;
        // Block diagonal?
        let scale = pm.amax();
        // Block index of every modal coordinate.
        let mut block = Vec::with_capacity(n);
        for (b, &pair) in kinds.iter().enumerate() {
            block.push(b);
            if pair {
                block.push(b);
            }
        }
        for i in 0..n {
            for j in 0..n {
                if block[i] != block[j] && pm[(i, j)].abs() > 1e-10 * scale {
                    return None;
                }
            }
        }
        let mut out = Modal {
            pairs: Vec::new(),
            reals: Vec::new(),
        };
        let mut k = 0;
        for &pair in &kinds {
            if pair {
                out.pairs.push([
                    pm[(k, k)],
                    pm[(k, k + 1)],
                    pm[(k + 1, k)],
                    pm[(k + 1, k + 1)],
                    gn[k],
                    gn[k + 1],
                    go[k],
                    go[k + 1],
                    cm[k],
                    cm[k + 1],
                ]);
                k += 2;
            } else {
                out.reals.push([pm[(k, k)], gn[k], go[k], cm[k]]);
                k += 1;
            }
        }
        Some(out)
    }

    /// One tick: the modal states live in `x` (pairs first, then reals); returns the output
    /// after the tick.
    #[inline]
    fn step(&self, x: &mut [f64; NX], u_new: f64, u_old: f64) -> f64 {
        let mut y = 0.0;
        let np = self.pairs.len();
        for (b, s) in self.pairs.iter().zip(x.chunks_exact_mut(2)) {
            let (a, c) = (s[0], s[1]);
            let p = b[0] * a + b[1] * c + b[4] * u_new + b[6] * u_old;
            let q = b[2] * a + b[3] * c + b[5] * u_new + b[7] * u_old;
            s[0] = p;
            s[1] = q;
            y += b[8] * p + b[9] * q;
        }
        for (b, s) in self.reals.iter().zip(x[2 * np..].iter_mut()) {
            let v = b[0] * *s + b[1] * u_new + b[2] * u_old;
            *s = v;
            y += b[3] * v;
        }
        y
    }
}
