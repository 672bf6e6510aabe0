//! The linear part of the axis as a state space, and its exact zero-order-hold discretization
//! by the matrix exponential of the augmented matrix `[[A, B], [0, 0]]`.
//!
//! State (index constants below): torque loop (2), motor-side inertial rate, relative angle,
//! four bi-quads (2 each), inertial payload (line-of-sight) angle. The order makes A (and so
//! e^{Ah}) block lower triangular, which the plant exploits to skip the zero upper part. Inputs: the delayed torque
//! command, an external torque (friction, end-stops, disturbances), the base rate projected on
//! the axis, and the payload rate fed to the structure when backlash decouples it from the motor.

use std::f64::consts::PI;

use nalgebra::{DMatrix, SMatrix, SVector};

use super::{AxisModel, MAX_BIQUADS};

/// Number of states.
pub const NX: usize = 5 + 2 * MAX_BIQUADS;
/// Number of inputs.
pub const NU: usize = 4;

/// State index: applied motor torque (torque-loop output), Nm.
pub const X_TORQUE: usize = 0;
/// State index: scaled derivative of the torque-loop output.
pub const X_TORQUE_AUX: usize = 1;
/// State index: motor-side inertial rate ω_b, rad/s.
pub const X_RATE: usize = 2;
/// State index: motor angle relative to the base θ_rel, rad.
pub const X_REL_ANGLE: usize = 3;
/// First bi-quad state index.
pub const X_BIQUAD: usize = 4;
/// State index: inertial payload angle (integral of the true payload rate), rad.
pub const X_LOS_ANGLE: usize = X_BIQUAD + 2 * MAX_BIQUADS;

/// Input index: delayed, saturated torque command, Nm.
pub const U_COMMAND: usize = 0;
/// Input index: external torque on the body (friction, end-stops, disturbances), Nm.
pub const U_EXT_TORQUE: usize = 1;
/// Input index: base rate projected on the axis, rad/s.
pub const U_BASE_RATE: usize = 2;
/// Input index: payload inertial rate driving the structure (backlash only), rad/s.
pub const U_PAYLOAD_RATE: usize = 3;

/// State matrix type.
pub type MatX = SMatrix<f64, NX, NX>;
/// Input matrix type.
pub type MatU = SMatrix<f64, NX, NU>;
/// State vector type.
pub type VecX = SVector<f64, NX>;
/// Input vector type.
pub type VecU = SVector<f64, NU>;

/// Continuous state space `x' = A x + B u`, payload rate `y = C x + D u`.
#[derive(Debug, Clone)]
pub struct ContinuousModel {
    pub a: MatX,
    pub b: MatU,
    pub c: SMatrix<f64, 1, NX>,
    pub d: SMatrix<f64, 1, NU>,
}

impl ContinuousModel {
    /// Builds the linear part of `model`. With `backlash` the structure is driven by input
    /// [`U_PAYLOAD_RATE`] instead of the motor rate.
    pub fn new(model: &AxisModel, backlash: bool) -> Self {
        let mut a = MatX::zeros();
        let mut b = MatU::zeros();
        let j = model.inertia_kg_m2;
        let cv = model.linear_damping_nm_s_per_rad();
        let k = model.linear_stiffness_nm_per_rad();

        // Torque loop in scaled form so the matrix entries stay of order ω (better conditioned
        // exponential than the companion form's ω²).
        if model.torque_loop.enabled {
            let w = 2.0 * PI * model.torque_loop.natural_freq_hz;
            a[(X_TORQUE, X_TORQUE_AUX)] = w;
            a[(X_TORQUE_AUX, X_TORQUE)] = -w;
            a[(X_TORQUE_AUX, X_TORQUE_AUX)] = -2.0 * model.torque_loop.damping * w;
            b[(X_TORQUE_AUX, U_COMMAND)] = w;
            a[(X_RATE, X_TORQUE)] = 1.0 / j;
        } else {
            b[(X_RATE, U_COMMAND)] = 1.0 / j;
        }
        // Rigid body: J ω' = τ + τ_ext − c (ω − ω_base) − k θ_rel.
        b[(X_RATE, U_EXT_TORQUE)] = 1.0 / j;
        a[(X_RATE, X_RATE)] = -cv / j;
        b[(X_RATE, U_BASE_RATE)] = cv / j;
        a[(X_RATE, X_REL_ANGLE)] = -k / j;
        a[(X_REL_ANGLE, X_RATE)] = 1.0;
        b[(X_REL_ANGLE, U_BASE_RATE)] = -1.0;

        // Bi-quad chain: y_i = C_i x + D_i u, section i+1 driven by y_i.
        let mut cy = SMatrix::<f64, 1, NX>::zeros();
        let mut dy = SMatrix::<f64, 1, NU>::zeros();
        if backlash {
            dy[U_PAYLOAD_RATE] = 1.0;
        } else {
            cy[X_RATE] = 1.0;
        }
        for (i, bq) in model.biquads.iter().enumerate() {
            let (ia, ib) = (X_BIQUAD + 2 * i, X_BIQUAD + 2 * i + 1);
            let wn = 2.0 * PI * bq.zero_freq_hz;
            let wd = 2.0 * PI * bq.pole_freq_hz;
            a[(ia, ib)] = wd;
            a[(ib, ia)] = -wd;
            a[(ib, ib)] = -2.0 * bq.pole_damping * wd;
            // Section input u_i = previous output.
            for col in 0..NX {
                a[(ib, col)] += cy[col];
            }
            for col in 0..NU {
                b[(ib, col)] += dy[col];
            }
            let gain = wd * wd / (wn * wn);
            let ca = (wn * wn - wd * wd) / wd;
            let cb = 2.0 * bq.zero_damping * wn - 2.0 * bq.pole_damping * wd;
            let mut next = cy * gain;
            next[ia] += gain * ca;
            next[ib] += gain * cb;
            cy = next;
            dy *= gain;
        }
        // Line-of-sight angle integrates the payload rate.
        for col in 0..NX {
            a[(X_LOS_ANGLE, col)] += cy[col];
        }
        for col in 0..NU {
            b[(X_LOS_ANGLE, col)] += dy[col];
        }
        Self { a, b, c: cy, d: dy }
    }

    /// Exact ZOH discretization over `h` seconds: `(Φ, Γ) = (e^{A h}, ∫₀ʰ e^{A τ} dτ B)`, from
    /// the exponential of the augmented matrix.
    pub fn zoh(&self, h: f64) -> (MatX, MatU) {
        let n = NX + NU;
        let mut m = DMatrix::<f64>::zeros(n, n);
        for r in 0..NX {
            for c in 0..NX {
                m[(r, c)] = self.a[(r, c)] * h;
            }
            for c in 0..NU {
                m[(r, NX + c)] = self.b[(r, c)] * h;
            }
        }
        let e = m.exp();
        let mut phi = MatX::zeros();
        let mut gamma = MatU::zeros();
        for r in 0..NX {
            for c in 0..NX {
                phi[(r, c)] = e[(r, c)];
            }
            for c in 0..NU {
                gamma[(r, c)] = e[(r, NX + c)];
            }
        }
        (phi, gamma)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Axis;
    use num_complex::Complex64;

    /// C (sI − A)⁻¹ B + D from the state space equals the model's transfer function (no delay).
    #[test]
    fn state_space_matches_transfer_function() {
        for axis in Axis::ALL {
            let m = AxisModel::default_for(axis);
            let ss = ContinuousModel::new(&m, false);
            for f in [0.5, 7.0, 31.0, 118.0, 190.0, 400.0] {
                let s = Complex64::new(0.0, 2.0 * PI * f);
                let n = NX;
                let mut lhs = nalgebra::DMatrix::<Complex64>::zeros(n, n);
                for r in 0..n {
                    for c in 0..n {
                        lhs[(r, c)] = Complex64::new(-ss.a[(r, c)], 0.0);
                    }
                    lhs[(r, r)] += s;
                }
                let bcol = nalgebra::DVector::<Complex64>::from_fn(n, |r, _| {
                    Complex64::new(ss.b[(r, U_COMMAND)], 0.0)
                });
                let x = lhs.lu().solve(&bcol).unwrap();
                let y: Complex64 = (0..n).map(|i| x[i] * ss.c[i]).sum();
                let expect = m.transfer(s) * (s * m.transport_delay_s()).exp();
                assert!(
                    (y - expect).norm() < 1e-9 * expect.norm(),
                    "{axis} {f} Hz: {y} vs {expect}"
                );
                // The LOS-angle state is the integral of the payload rate.
                assert!((x[X_LOS_ANGLE] * s - y).norm() < 1e-9 * y.norm());
            }
        }
    }

    #[test]
    fn zoh_of_an_integrator_chain() {
        // With the torque loop off and no biquads/couplings, ω[k+1] = ω[k] + h u / J exactly.
        let mut m = AxisModel::default_for(Axis::Elevation);
        m.torque_loop.enabled = false;
        m.torque_loop.subtract_equivalent_delay = false;
        m.biquads.clear();
        m.base_coupling.enabled = false;
        let (phi, gamma) = ContinuousModel::new(&m, false).zoh(1e-3);
        assert!((gamma[(X_RATE, U_COMMAND)] - 1e-3 / m.inertia_kg_m2).abs() < 1e-15);
        assert!((gamma[(X_REL_ANGLE, U_COMMAND)] - 0.5e-6 / m.inertia_kg_m2).abs() < 1e-15);
        assert!((phi[(X_REL_ANGLE, X_RATE)] - 1e-3).abs() < 1e-15);
    }
}
