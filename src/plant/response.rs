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

    #[test]
    fn low_frequency_is_the_inertia_asymptote() {
        // Thesis eq 4.4-4.5: -11.04 dB at 10 Hz gives J = 0.0567 for the traverse.
        let m = AxisModel::default_for(Axis::Traverse);
        let g = m.frequency_response(2.0 * PI * 10.0);
        let db = 20.0 * g.norm().log10();
        let ideal = -20.0 * (0.0567 * 2.0 * PI * 10.0f64).log10();
        assert!((ideal - -11.04).abs() < 0.01, "{ideal}");
        // Bi-quad 1 (26/32 Hz) bends the curve a little already at 10 Hz.
        let bq = 20.0
            * m.structure_response(Complex64::new(0.0, 2.0 * PI * 10.0))
                .norm()
                .log10();
        assert!((db - ideal - bq).abs() < 0.02, "{db} vs {ideal} + {bq}");
    }

    #[test]
    fn unit_dc_biquads_and_delay_phase() {
        let m = AxisModel::default_for(Axis::Elevation);
        for b in &m.biquads {
            assert!((b.eval(Complex64::new(0.0, 1e-6)) - 1.0).norm() < 1e-9);
        }
        // Phase at 1 Hz: -90° (integrator) minus the delay and loop lag, which is the thesis delay.
        let w = 2.0 * PI;
        let ph = m.frequency_response(w).arg();
        let structure = m.structure_response(Complex64::new(0.0, w)).arg();
        let body = m.body_response(Complex64::new(0.0, w)).arg();
        let lag = -(ph - structure - body) / w;
        assert!((lag - m.delay_s).abs() < 2e-6, "lag {lag} vs {}", m.delay_s);
    }
}
