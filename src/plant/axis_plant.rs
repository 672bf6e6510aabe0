//! The time-domain plant of one axis, advanced one firmware tick at a time.
//!
//! The linear part (torque loop, rigid body with cable coupling and viscous friction,
//! structural bi-quads, line-of-sight angle) is propagated by its exact ZOH discretization at
//! `dt / substeps`. The transport delay needs no interpolation: the command is piecewise
//! constant over the firmware tick, so the delayed command is too, and the one substep in each
//! tick in which it switches is split exactly (two precomputed ZOH columns). Friction,
//! end-stops, backlash, disturbances and base motion enter as torques/rates held over each
//! substep. The gyro samples the true payload rate on its own clock (cubic Hermite
//! interpolation inside the substep, from the exact state and its derivative at both ends).

use nalgebra::SMatrix;

use super::AxisModel;
use super::discretize::{
    ContinuousModel, MatU, NU, NX, U_BASE_RATE, U_COMMAND, U_EXT_TORQUE, U_PAYLOAD_RATE, VecU,
    VecX, X_LOS_ANGLE, X_RATE, X_REL_ANGLE, X_TORQUE,
};
use super::disturbance::{BaseMotion, Sine, SineBank};
use super::nonlinear::{BacklashOperator, StickSlip, end_stop_torque};
use super::sensors::{GyroSample, GyroSensor, encoder_reading};
use crate::error::{Error, Result, check_range};

/// How the plant is stepped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConfig {
    /// Firmware tick: time advanced by one [`AxisPlant::step`], s (default 1 ms).
    pub dt_s: f64,
    /// Plant substeps per tick (default 4, i.e. 4 kHz at a 1 ms tick; see docs/model-schema.md).
    pub substeps: usize,
    /// Seed of every noise source.
    pub seed: u64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            dt_s: 1e-3,
            substeps: 4,
            seed: 0,
        }
    }
}

type Row = SMatrix<f64, 1, NX>;
type RowU = SMatrix<f64, 1, NU>;

/// One axis of the gimbal in the time domain. No allocation per step.
#[derive(Debug, Clone)]
pub struct AxisPlant {
    model: AxisModel,
    config: PlantConfig,
    h: f64,
    eps: f64,
    gamma: MatU,
    /// `[Φ Γ]` row-major, for the fused per-substep product (faster than two generic ones).
    fused: [[f64; NX + NU]; NX],
    /// Per row of `Φ`, one past its last nonzero column (Φ is block lower triangular).
    row_len: [usize; NX],
    /// Command columns of the substep in which the delayed command switches (old, new).
    g_old: VecX,
    g_new: VecX,
    /// Per substep index within a tick: (tick offset of the old command, of the new command,
    /// whether the delayed command switches inside this substep).
    schedule: Vec<(i64, i64, bool)>,
    cy: Row,
    dy: RowU,
    ca: Row,
    cb: RowU,
    x: VecX,
    u_last: VecU,
    cmd_ring: Vec<f64>,
    tick: u64,
    applied_cmd: f64,
    saturated: bool,
    gyro: GyroSensor,
    gyro_read: Option<GyroSample>,
    friction: Option<StickSlip>,
    end_stops: Option<(f64, f64)>,
    backlash: Option<BacklashOperator>,
    base_sines: Vec<Sine>,
    base: SineBank,
    dist: SineBank,
    ext_torque: f64,
    enc_res_rad: f64,
}

impl AxisPlant {
    /// Builds the plant of a validated `model`; checks `config` and that the stiff elements
    /// are stable at the substep.
    pub fn new(model: &AxisModel, config: PlantConfig) -> Result<Self> {
        model.validate()?;
        check_range("dt_s", config.dt_s, 1e-5, 0.1)?;
        if !(1..=1000).contains(&config.substeps) {
            return Err(Error::param(
                "substeps",
                config.substeps,
                "an integer in [1, 1000]",
            ));
        }
        let h = config.dt_s / config.substeps as f64;
        let j = model.inertia_kg_m2;
        if model.end_stops.enabled {
            // Explicitly held stop torque: keep ω h and c h / J small so it stays stable.
            let k_max = (0.5 / h).powi(2) * j;
            if model.end_stops.stiffness_nm_per_rad > k_max {
                return Err(Error::param(
                    "end_stops.stiffness_nm_per_rad",
                    model.end_stops.stiffness_nm_per_rad,
                    format!(
                        "at most {k_max:.4e} at a substep of {h:e} s (more substeps allow more)"
                    ),
                ));
            }
            let c_max = 0.5 * j / h;
            if model.end_stops.damping_nm_s_per_rad > c_max {
                return Err(Error::param(
                    "end_stops.damping_nm_s_per_rad",
                    model.end_stops.damping_nm_s_per_rad,
                    format!(
                        "at most {c_max:.4e} at a substep of {h:e} s (more substeps allow more)"
                    ),
                ));
            }
        }
        let backlash = model.backlash.enabled;
        let ss = ContinuousModel::new(model, backlash);
        let (phi, gamma) = ss.zoh(h);

        // Delay = m substeps + fraction f; the switch falls at f·h into one substep per tick.
        let td = model.transport_delay_s() / h;
        let mut m = td.floor();
        let mut f = td - m;
        if f > 1.0 - 1e-9 {
            m += 1.0;
            f = 0.0;
        }
        let split = f > 1e-9;
        let (g_old, g_new) = if split {
            let (_, gamma1) = ss.zoh(f * h);
            let (phi2, gamma2) = ss.zoh((1.0 - f) * h);
            (
                phi2 * gamma1.column(U_COMMAND),
                gamma2.column(U_COMMAND).into_owned(),
            )
        } else {
            (VecX::zeros(), VecX::zeros())
        };
        let delay_substeps = m as i64;
        let ring_len = ((delay_substeps as usize + 1) / config.substeps + 3).next_power_of_two();
        // Substep n = tick·N + j sees q = n − m; q mod N and q div N − tick depend on j only,
        // so the command indices are tick + a fixed offset (no division per substep).
        let nsub = config.substeps as i64;
        let schedule = (0..nsub)
            .map(|j| {
                let q = j - delay_substeps;
                if split && q.rem_euclid(nsub) == 0 {
                    let k = q.div_euclid(nsub);
                    (k - 1, k, true)
                } else if split {
                    let k = (q - 1).div_euclid(nsub);
                    (k, k, false)
                } else {
                    let k = q.div_euclid(nsub);
                    (k, k, false)
                }
            })
            .collect();

        let ca = ss.c * ss.a;
        let cb = ss.c * ss.b;
        let es = &model.end_stops;
        let mut fused = [[0.0; NX + NU]; NX];
        for (r, row) in fused.iter_mut().enumerate() {
            for c in 0..NX {
                row[c] = phi[(r, c)];
            }
            for c in 0..NU {
                row[NX + c] = gamma[(r, c)];
            }
        }
        let mut row_len = [0usize; NX];
        for (r, len) in row_len.iter_mut().enumerate() {
            *len = (0..NX)
                .rev()
                .find(|&c| phi[(r, c)] != 0.0)
                .map_or(0, |c| c + 1);
        }
        Ok(Self {
            fused,
            row_len,
            model: model.clone(),
            config,
            h,
            eps: 1e-6 * h,
            gamma,
            g_old,
            g_new,
            schedule,
            cy: ss.c,
            dy: ss.d,
            ca,
            cb,
            x: VecX::zeros(),
            u_last: VecU::zeros(),
            cmd_ring: vec![0.0; ring_len],
            tick: 0,
            applied_cmd: 0.0,
            saturated: false,
            gyro: GyroSensor::new(&model.gyro, config.seed),
            gyro_read: None,
            friction: model
                .friction
                .enabled
                .then(|| StickSlip::new(&model.friction)),
            end_stops: es
                .enabled
                .then(|| (es.lower_deg.to_radians(), es.upper_deg.to_radians())),
            backlash: backlash.then(|| BacklashOperator::new(&model.backlash)),
            base_sines: Vec::new(),
            base: SineBank::new(&[], h),
            dist: SineBank::new(&[], h),
            ext_torque: 0.0,
            enc_res_rad: model.encoder.resolution_deg.to_radians(),
        })
    }

    /// The model this plant was built from.
    pub fn model(&self) -> &AxisModel {
        &self.model
    }

    /// The stepping configuration.
    pub fn config(&self) -> PlantConfig {
        self.config
    }

    /// Plant substep, s.
    pub fn substep_s(&self) -> f64 {
        self.h
    }

    /// Back to t = 0, at rest, noise streams restarted (disturbance settings kept).
    pub fn reset(&mut self) {
        self.x = VecX::zeros();
        self.u_last = VecU::zeros();
        self.cmd_ring.iter_mut().for_each(|c| *c = 0.0);
        self.tick = 0;
        self.applied_cmd = 0.0;
        self.saturated = false;
        self.gyro.reset();
        self.gyro_read = None;
        if let Some(f) = &mut self.friction {
            f.stuck = true;
        }
        if let Some(b) = &mut self.backlash {
            b.output = 0.0;
        }
        self.base.restart();
        self.dist.restart();
    }

    /// Sets the base (Stewart platform) motion; its projection on this axis drives the base
    /// rate from t = 0 of the plant's clock.
    pub fn set_base_motion(&mut self, motion: &BaseMotion) -> Result<()> {
        motion.validate()?;
        self.base_sines = motion.projected(self.model.axis);
        self.base = SineBank::new(&self.base_sines, self.h);
        self.skip_bank_to_now(true);
        Ok(())
    }

    /// Sets a torque disturbance on the body as a sum of sines (Nm), timed on the plant clock.
    pub fn set_torque_disturbance(&mut self, sines: &[Sine]) -> Result<()> {
        for (i, s) in sines.iter().enumerate() {
            s.validate(&format!("torque_disturbance[{i}]"))?;
        }
        self.dist = SineBank::new(sines, self.h);
        self.skip_bank_to_now(false);
        Ok(())
    }

    fn skip_bank_to_now(&mut self, base: bool) {
        let n = self.tick * self.config.substeps as u64;
        let bank = if base { &mut self.base } else { &mut self.dist };
        for _ in 0..n {
            bank.advance();
        }
    }

    /// An extra torque on the body (Nm), held until changed (e.g. a disturbance the firmware
    /// injects tick by tick).
    pub fn set_external_torque_nm(&mut self, torque_nm: f64) {
        self.ext_torque = if torque_nm.is_finite() {
            torque_nm
        } else {
            0.0
        };
    }

    #[inline]
    fn command_at(&self, k: i64) -> f64 {
        // The ring length is a power of two: masking instead of a division.
        if k < 0 {
            0.0
        } else {
            self.cmd_ring[(k as usize) & (self.cmd_ring.len() - 1)]
        }
    }

    /// Advances one firmware tick with the torque command (Nm) held over it. The command is
    /// saturated at ± `actuator.torque_limit_nm` (a non-finite command counts as 0).
    pub fn step(&mut self, torque_command_nm: f64) {
        let lim = self.model.actuator.torque_limit_nm;
        let cmd = if torque_command_nm.is_finite() {
            torque_command_nm
        } else {
            0.0
        };
        self.saturated = cmd.abs() > lim;
        self.applied_cmd = cmd.clamp(-lim, lim);
        let len = self.cmd_ring.len();
        self.cmd_ring[(self.tick as usize) & (len - 1)] = self.applied_cmd;
        let nsub = self.config.substeps;
        let tick = self.tick as i64;
        for j in 0..nsub {
            let (ko, kn, split) = self.schedule[j];
            let (old, new) = (self.command_at(tick + ko), self.command_at(tick + kn));
            self.substep(self.tick * nsub as u64 + j as u64, old, new, split);
        }
        self.tick += 1;
        let t = self.time_s();
        if let Some(s) = self.gyro.latest_completed(t, self.eps) {
            self.gyro_read = Some(s);
        }
    }

    /// `Φ x + Γ u` for the current state.
    #[inline]
    fn propagate(&self, u: &VecU) -> VecX {
        let x = self.x.as_slice();
        let mut out = VecX::zeros();
        for ((o, row), &len) in out
            .iter_mut()
            .zip(self.fused.iter())
            .zip(self.row_len.iter())
        {
            let (phi_row, gamma_row) = row.split_at(NX);
            let mut acc = gamma_row[0] * u[0]
                + gamma_row[1] * u[1]
                + gamma_row[2] * u[2]
                + gamma_row[3] * u[3];
            for (a, b) in phi_row[..len].iter().zip(&x[..len]) {
                acc += a * b;
            }
            *o = acc;
        }
        out
    }

    #[inline]
    fn substep(&mut self, n: u64, u_old: f64, u_new: f64, split: bool) {
        let wb = self.base.value();
        let mut tau = self.dist.value() + self.ext_torque;
        let v0 = self.x[X_RATE] - wb;
        if let Some((lo, hi)) = self.end_stops {
            tau += end_stop_torque(&self.model.end_stops, lo, hi, self.x[X_REL_ANGLE], v0);
        }
        let mut u = VecU::new(u_new, tau, wb, 0.0);
        let mut xn = if split {
            u[U_COMMAND] = 0.0;
            let mut xn = self.propagate(&u);
            xn += self.g_old * u_old + self.g_new * u_new;
            u[U_COMMAND] = u_new;
            xn
        } else {
            self.propagate(&u)
        };
        if let Some(fr) = &mut self.friction {
            let g = self.gamma[(X_RATE, U_EXT_TORQUE)];
            let f = fr.torque(v0, xn[X_RATE] - wb, g);
            xn -= self.gamma.column(U_EXT_TORQUE) * f;
            u[U_EXT_TORQUE] -= f;
            if fr.stuck {
                // Exactly at rest relative to the base (removes rounding).
                xn[X_RATE] = wb;
            }
        }
        if let Some(bl) = &mut self.backlash {
            let old = bl.output;
            let new = bl.update(xn[X_REL_ANGLE]);
            let r = wb + (new - old) / self.h;
            xn += self.gamma.column(U_PAYLOAD_RATE) * r;
            u[U_PAYLOAD_RATE] = r;
        }
        let t1 = (n + 1) as f64 * self.h;
        if self.gyro.next_time_s() <= t1 + self.eps {
            let t0 = n as f64 * self.h;
            let mut u0 = u;
            u0[U_COMMAND] = u_old;
            let y0 = (self.cy * self.x + self.dy * u)[0];
            let y1 = (self.cy * xn + self.dy * u)[0];
            let d0 = (self.ca * self.x + self.cb * u0)[0] * self.h;
            let d1 = (self.ca * xn + self.cb * u)[0] * self.h;
            while self.gyro.next_time_s() <= t1 + self.eps {
                let s = ((self.gyro.next_time_s() - t0) / self.h).clamp(0.0, 1.0);
                let (s2, s3) = (s * s, s * s * s);
                let y = (2.0 * s3 - 3.0 * s2 + 1.0) * y0
                    + (s3 - 2.0 * s2 + s) * d0
                    + (-2.0 * s3 + 3.0 * s2) * y1
                    + (s3 - s2) * d1;
                self.gyro.take(y);
            }
        }
        self.x = xn;
        self.u_last = u;
        self.base.advance();
        self.dist.advance();
    }

    /// Plant time, s (ticks × dt).
    pub fn time_s(&self) -> f64 {
        self.tick as f64 * self.config.dt_s
    }

    /// Number of ticks stepped since t = 0.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// Gyro rate as the servo unit reads it at this tick: the latest completed gyro sample
    /// (0 before the first), rad/s.
    pub fn gyro_rate_rad_s(&self) -> f64 {
        self.gyro_read.map_or(0.0, |s| s.rate_rad_s)
    }

    /// The gyro sample read at this tick (index and time on the gyro's clock), if any.
    pub fn gyro_sample(&self) -> Option<GyroSample> {
        self.gyro_read
    }

    /// Current gyro bias, rad/s.
    pub fn gyro_bias_rad_s(&self) -> f64 {
        self.gyro.bias_rad_s()
    }

    /// Encoder angle (payload relative to the base), quantized when enabled, rad.
    pub fn encoder_angle_rad(&self) -> f64 {
        encoder_reading(
            &self.model.encoder,
            self.enc_res_rad,
            self.relative_angle_rad(),
        )
    }

    /// Torque feedback: the torque applied by the motor (torque-loop output), Nm.
    pub fn torque_feedback_nm(&self) -> f64 {
        if self.model.torque_loop.enabled {
            self.x[X_TORQUE]
        } else {
            self.u_last[U_COMMAND]
        }
    }

    /// Motor current feedback, A (eq 4.1: τ = i Kt/√2).
    pub fn current_feedback_a(&self) -> f64 {
        self.torque_feedback_nm() * std::f64::consts::SQRT_2 / self.model.actuator.kt_nm_per_a
    }

    /// The command after saturation at the last step, Nm.
    pub fn applied_command_nm(&self) -> f64 {
        self.applied_cmd
    }

    /// True when the last command exceeded the torque limit.
    pub fn torque_saturated(&self) -> bool {
        self.saturated
    }

    /// True inertial payload (line-of-sight) rate, what the gyro would read without errors, rad/s.
    pub fn true_rate_rad_s(&self) -> f64 {
        (self.cy * self.x + self.dy * self.u_last)[0]
    }

    /// True inertial payload angle (integral of the true rate from t = 0), rad.
    pub fn true_angle_rad(&self) -> f64 {
        self.x[X_LOS_ANGLE]
    }

    /// Exact payload angle relative to the base (after backlash), rad.
    pub fn relative_angle_rad(&self) -> f64 {
        self.backlash.map_or(self.x[X_REL_ANGLE], |b| b.output)
    }

    /// Motor-side inertial rate (rigid body, before the structure), rad/s.
    pub fn motor_rate_rad_s(&self) -> f64 {
        self.x[X_RATE]
    }

    /// Base rate projected on this axis over the last substep, rad/s.
    pub fn base_rate_rad_s(&self) -> f64 {
        self.u_last[U_BASE_RATE]
    }

    /// True when friction currently holds the axis to the base.
    pub fn is_stuck(&self) -> bool {
        self.friction.is_some_and(|f| f.stuck)
    }
}
