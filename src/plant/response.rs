//! Analytic frequency responses of an axis model: the continuous one from torque command to
//! true payload rate, and the sampled-data one a 1 kHz servo unit sees (zero-order hold on the
//! command, output sampled at the tick, aliasing included).

use std::f64::consts::PI;

use num_complex::Complex64;

use super::{AxisModel, Biquad};

impl Biquad {
    /// Value of the bi-quad at `s`.
    pub fn eval(&self, s: Complex64) -> Complex64 {
        let wn = 2.0 * PI * self.zero_freq_hz;
        let wd = 2.0 * PI * self.pole_freq_hz;
        let num = s * s + 2.0 * self.zero_damping * wn * s + wn * wn;
        let den = s * s + 2.0 * self.pole_damping * wd * s + wd * wd;
        (wd * wd) / (wn * wn) * num / den
    }
}

impl AxisModel {
    /// Closed torque loop at `s` (1 when disabled).
    pub fn torque_loop_response(&self, s: Complex64) -> Complex64 {
        if !self.torque_loop.enabled {
            return Complex64::new(1.0, 0.0);
        }
        let w = 2.0 * PI * self.torque_loop.natural_freq_hz;
        w * w / (s * s + 2.0 * self.torque_loop.damping * w * s + w * w)
    }

    /// Rigid body from net torque to rate, with the enabled linear couplings to a still base:
    /// `s / (J s² + c s + k)`; `1/(J s)` when `c = k = 0`.
    pub fn body_response(&self, s: Complex64) -> Complex64 {
        let c = self.linear_damping_nm_s_per_rad();
        let k = self.linear_stiffness_nm_per_rad();
        s / (self.inertia_kg_m2 * s * s + c * s + k)
    }

    /// Product of the bi-quads at `s`.
    pub fn structure_response(&self, s: Complex64) -> Complex64 {
        self.biquads
            .iter()
            .fold(Complex64::new(1.0, 0.0), |acc, b| acc * b.eval(s))
    }

    /// Transfer function of the linearized plant at complex `s`, torque command → true payload
    /// rate: torque loop × body × Π bi-quads × e^{−s T}, T = [`AxisModel::transport_delay_s`].
    /// Friction's Coulomb/Stribeck parts, backlash and end-stops are not in it; the viscous
    /// and cable terms of enabled elements are.
    pub fn transfer(&self, s: Complex64) -> Complex64 {
        self.torque_loop_response(s)
            * self.body_response(s)
            * self.structure_response(s)
            * (-s * self.transport_delay_s()).exp()
    }

    /// Frequency response at `w_rad_s` (rad/s), torque command (Nm) → true payload rate (rad/s).
    /// The gyro measures the same rate; its sampling is in
    /// [`AxisModel::sampled_frequency_response`].
    pub fn frequency_response(&self, w_rad_s: f64) -> Complex64 {
        self.transfer(Complex64::new(0.0, w_rad_s))
    }

    /// Sampled-data frequency response at `w_rad_s`: the command held over each tick of `dt_s`
    /// (zero-order hold), the rate sampled `age_s` before each tick (0 for
    /// the true rate read at the tick; a constant gyro sample age otherwise). Maps u\[k\] (applied over
    /// \[k dt, (k+1) dt)) to y(k dt − age): `(1 − e^{−jω dt}) Σ_m G(jω_m) e^{−jω_m age} / (jω_m dt)`
    /// with ω_m = ω + 2π m/dt, summed for |m| ≤ `aliases`.
    pub fn sampled_frequency_response(
        &self,
        w_rad_s: f64,
        dt_s: f64,
        age_s: f64,
        aliases: usize,
    ) -> Complex64 {
        let ws = 2.0 * PI / dt_s;
        let hold_num = Complex64::new(1.0, 0.0) - Complex64::new(0.0, -w_rad_s * dt_s).exp();
        let mut sum = Complex64::new(0.0, 0.0);
        let n = aliases as i64;
        for m in -n..=n {
            let wm = w_rad_s + ws * m as f64;
            if wm == 0.0 {
                continue;
            }
            let s = Complex64::new(0.0, wm);
            sum += self.transfer(s) * (-s * age_s).exp() / (s * dt_s);
        }
        sum * hold_num
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Axis;

    /// The traverse model stripped to its rigid body: J, the delay, nothing else.
    fn bare(delay_s: f64) -> AxisModel {
        let mut m = AxisModel::default_for(Axis::Traverse);
        m.biquads.clear();
        m.torque_loop.enabled = false;
        m.friction.enabled = false;
        m.base_coupling.enabled = false;
        m.delay_s = delay_s;
        m
    }

    fn close(a: Complex64, b: Complex64, rel: f64) -> bool {
        (a - b).norm() <= rel * b.norm()
    }

    #[test]
    fn rigid_body_with_delay_is_exp_over_j_s() {
        // G(jω) = e^{−jωT}/(jωJ), written out: magnitude 1/(Jω), phase −90° − ωT.
        let m = bare(6.402e-3);
        for f in [0.1, 1.0, 10.0, 37.0, 200.0] {
            let w = 2.0 * PI * f;
            let (mag, ph) = (1.0 / (0.0567 * w), -PI / 2.0 - w * 6.402e-3);
            let g = m.frequency_response(w);
            assert!(
                close(g, Complex64::from_polar(mag, ph), 1e-12),
                "{f} Hz: {g}"
            );
        }
        // Thesis eq 4.4-4.5: −11.04 dB at 10 Hz is J = 0.0567 for the traverse.
        let db = 20.0 * m.frequency_response(2.0 * PI * 10.0).norm().log10();
        assert!((db + 11.04).abs() < 0.01, "{db}");
    }

    #[test]
    fn a_biquad_at_its_own_corners() {
        // B(s) = (ω_D²/ω_N²)(s² + 2ζ_N ω_N s + ω_N²)/(s² + 2ζ_D ω_D s + ω_D²). At s = jω_N the
        // numerator is 2jζ_N ω_N², at s = jω_D the denominator is 2jζ_D ω_D²; unit gain at DC.
        let mut m = bare(0.0);
        let (f_n, z_n, f_d, z_d) = (26.0, 0.05, 32.0, 0.1);
        m.biquads.push(Biquad {
            zero_freq_hz: f_n,
            zero_damping: z_n,
            pole_freq_hz: f_d,
            pole_damping: z_d,
        });
        let (wn, wd) = (2.0 * PI * f_n, 2.0 * PI * f_d);
        let j = Complex64::i();
        let body = |w: f64| 1.0 / (j * w * 0.0567);
        let at_zero = (wd * wd / (wn * wn)) * (2.0 * j * z_n * wn * wn)
            / (wd * wd - wn * wn + 2.0 * j * z_d * wd * wn);
        let at_pole = (wd * wd / (wn * wn)) * (wn * wn - wd * wd + 2.0 * j * z_n * wn * wd)
            / (2.0 * j * z_d * wd * wd);
        assert!(close(m.frequency_response(wn), at_zero * body(wn), 1e-12));
        assert!(close(m.frequency_response(wd), at_pole * body(wd), 1e-12));
        let w = 1e-6;
        assert!(close(m.frequency_response(w), body(w), 1e-9));
    }

    #[test]
    fn torque_loop_and_cable_at_their_natural_frequencies() {
        // Second-order torque loop at ω_t: −j/(2ζ). Body s/(Js² + cs + k) at √(k/J): 1/c.
        let mut m = bare(0.0);
        m.torque_loop.enabled = true;
        m.torque_loop.subtract_equivalent_delay = false;
        m.torque_loop.natural_freq_hz = 250.0;
        m.torque_loop.damping = 0.7;
        let wt = 2.0 * PI * 250.0;
        let t = m.torque_loop_response(Complex64::new(0.0, wt));
        assert!(close(t, Complex64::new(0.0, -1.0 / 1.4), 1e-12), "{t}");
        let mut m = bare(0.0);
        m.base_coupling.enabled = true;
        m.base_coupling.cable_stiffness_nm_per_rad = 0.02;
        m.base_coupling.cable_damping_nm_s_per_rad = 0.001;
        let w0 = (0.02f64 / 0.0567).sqrt();
        let g = m.frequency_response(w0);
        assert!(close(g, Complex64::new(1000.0, 0.0), 1e-9), "{g}");
    }

    #[test]
    fn sampled_rigid_body_is_the_discrete_integrator() {
        // A command held over [kT, (k+1)T) into 1/(Js), delayed by d whole samples and read at
        // the ticks: y[k] = y[k−1] + (T/J) u[k−1−d], i.e. (T/J) z^{−1−d}/(1 − z^{−1}). The
        // alias sum Σ 1/(ω + m ω_s)² cut at |m| ≤ M leaves a relative error of about
        // 2 (ω/ω_s)²/M.
        let (dt, aliases) = (1e-3, 20_000);
        let m = bare(3.0 * dt);
        for f in [1.0, 20.0, 100.0, 300.0] {
            let w = 2.0 * PI * f;
            let zinv = Complex64::from_polar(1.0, -w * dt);
            let want = (dt / 0.0567) * zinv.powi(4) / (1.0 - zinv);
            let tol = 1e-10f64.max(3.0 * 2.0 * (f * dt).powi(2) / aliases as f64);
            let g = m.sampled_frequency_response(w, dt, 0.0, aliases);
            assert!(close(g, want, tol), "{f} Hz: {g} vs {want}");
            // Reading the rate one tick before each tick sees the state one sample older.
            let older = m.sampled_frequency_response(w, dt, dt, aliases);
            assert!(close(older, want * zinv, tol), "{f} Hz aged: {older}");
        }
    }
}
