//! The nonlinear elements the thesis left as future work, in the form the substep integrator
//! uses: stick-slip bearing friction, end-stop spring-damper, backlash operator.

use super::{Backlash, EndStops, Friction};

/// Bearing friction with a discrete stick-slip (Karnopp-type) rule that is exact about
/// sticking at any substep: the friction torque held over a substep is chosen from the
/// relative rate the substep would end with without friction, `v_free`, and the exact
/// sensitivity `g` of that rate to a held torque (from the ZOH input matrix).
#[derive(Debug, Clone, Copy)]
pub struct StickSlip {
    coulomb: f64,
    excess: f64,
    inv_vs: f64,
    breakaway: f64,
    /// True while the axis sticks to the base.
    pub stuck: bool,
}

impl StickSlip {
    /// From the model's friction parameters (the viscous part is in the linear model).
    pub fn new(f: &Friction) -> Self {
        Self {
            coulomb: f.coulomb_nm,
            excess: f.breakaway_nm - f.coulomb_nm,
            inv_vs: 1.0 / f.stribeck_velocity_rad_s,
            breakaway: f.breakaway_nm,
            stuck: true,
        }
    }

    /// Sliding friction magnitude at relative speed `v ≥ 0`: Coulomb + Stribeck excess.
    #[inline]
    pub fn sliding(&self, v: f64) -> f64 {
        let x = v * self.inv_vs;
        // Beyond 6 Stribeck velocities the excess is below 2e-16 of itself: skip the exp.
        if x > 6.0 {
            self.coulomb
        } else {
            self.coulomb + self.excess * (-x * x).exp()
        }
    }

    /// Friction torque to hold over the substep (it is subtracted from the body torque), given
    /// the relative rate at the start `v0`, the end rate without friction `v_free` and the end
    /// rate's sensitivity `g > 0` to a held torque. Sets `stuck` when the result holds the axis
    /// (then the end rate is exactly zero).
    #[inline]
    pub fn torque(&mut self, v0: f64, v_free: f64, g: f64) -> f64 {
        if !self.stuck && v0 != 0.0 {
            let f = v0.signum() * self.sliding(v0.abs());
            let v_end = v_free - g * f;
            if v_end * v0 > 0.0 {
                return f;
            }
            // Friction alone would reverse the motion within the substep: decide stick/slip.
        }
        let needed = v_free / g;
        if needed.abs() <= self.breakaway {
            self.stuck = true;
            needed
        } else {
            self.stuck = false;
            needed.signum() * self.breakaway
        }
    }
}

/// End-stop torque for relative angle `theta` and rate `v`: a spring-damper beyond the limits
/// that only pushes back (never pulls the axis into the stop).
#[inline]
pub fn end_stop_torque(es: &EndStops, lower: f64, upper: f64, theta: f64, v: f64) -> f64 {
    if theta > upper {
        (-es.stiffness_nm_per_rad * (theta - upper) - es.damping_nm_s_per_rad * v).min(0.0)
    } else if theta < lower {
        (-es.stiffness_nm_per_rad * (theta - lower) - es.damping_nm_s_per_rad * v).max(0.0)
    } else {
        0.0
    }
}

/// The backlash (play) operator: the output follows the input only when the input pushes on
/// one side of a dead band of total `width`; inside the band it stays.
#[derive(Debug, Clone, Copy)]
pub struct BacklashOperator {
    half: f64,
    /// Current output.
    pub output: f64,
}

impl BacklashOperator {
    /// From the model (degrees in the file), output starting centred at 0.
    pub fn new(b: &Backlash) -> Self {
        Self {
            half: 0.5 * b.width_deg.to_radians(),
            output: 0.0,
        }
    }

    /// Updates with a new input and returns the output.
    #[inline]
    pub fn update(&mut self, input: f64) -> f64 {
        if input - self.output > self.half {
            self.output = input - self.half;
        } else if self.output - input > self.half {
            self.output = input + self.half;
        }
        self.output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn friction() -> Friction {
        Friction {
            enabled: true,
            coulomb_nm: 0.3,
            breakaway_nm: 0.4,
            stribeck_velocity_rad_s: 0.01,
            viscous_nm_s_per_rad: 0.0,
        }
    }

    #[test]
    fn stribeck_curve_limits() {
        let f = StickSlip::new(&friction());
        assert!((f.sliding(0.0) - 0.4).abs() < 1e-15);
        assert!((f.sliding(0.01) - (0.3 + 0.1 * (-1.0f64).exp())).abs() < 1e-15);
        assert!((f.sliding(1.0) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn sticks_below_breakaway_and_slips_above() {
        let mut f = StickSlip::new(&friction());
        let g = 0.01; // rad/s per Nm over one substep
        // 0.39 Nm worth of push: held, end rate zero.
        let t = f.torque(0.0, 0.39 * g, g);
        assert!(f.stuck && (t - 0.39).abs() < 1e-15);
        // 0.41 Nm: breaks away, friction at the breakaway level.
        let t = f.torque(0.0, 0.41 * g, g);
        assert!(!f.stuck && (t - 0.4).abs() < 1e-15);
        // Sliding fast: Coulomb level opposing the motion.
        let t = f.torque(-1.0, -1.0, g);
        assert!(!f.stuck && (t + 0.3).abs() < 1e-12);
    }

    #[test]
    fn backlash_dead_band() {
        let mut b = BacklashOperator::new(&Backlash {
            enabled: true,
            width_deg: 2.0,
        });
        let h = 1f64.to_radians();
        assert_eq!(b.update(0.5 * h), 0.0);
        assert!((b.update(3.0 * h) - 2.0 * h).abs() < 1e-15);
        assert!((b.update(2.0 * h) - 2.0 * h).abs() < 1e-15);
        assert!((b.update(0.0) - h).abs() < 1e-15);
    }

    #[test]
    fn end_stop_pushes_only() {
        let es = EndStops {
            enabled: true,
            lower_deg: -10.0,
            upper_deg: 10.0,
            stiffness_nm_per_rad: 100.0,
            damping_nm_s_per_rad: 10.0,
        };
        assert_eq!(end_stop_torque(&es, -1.0, 1.0, 0.5, 3.0), 0.0);
        assert!((end_stop_torque(&es, -1.0, 1.0, 1.1, 0.0) + 10.0).abs() < 1e-12);
        // Leaving the stop fast: the damper would pull; the stop does not.
        assert_eq!(end_stop_torque(&es, -1.0, 1.0, 1.01, -5.0), 0.0);
        assert!(end_stop_torque(&es, -1.0, 1.0, -1.1, 0.0) > 0.0);
    }
}
