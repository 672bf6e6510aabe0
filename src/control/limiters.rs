//! The small nonlinear blocks of the servo cascade (thesis 5.1): saturation, a rate limiter
//! (used as the acceleration limit of a speed command), a speed-and-acceleration limiter, the
//! ±180° angle wrap and the proportional position controller.

use std::f64::consts::PI;

use crate::error::{Error, Result, check_positive};

/// Clamps a signal to `[min, max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Saturation {
    min: f64,
    max: f64,
}

impl Saturation {
    /// Limits `[min, max]`, finite with `min < max`.
    pub fn new(min: f64, max: f64) -> Result<Self> {
        if !(min.is_finite() && max.is_finite() && min < max) {
            return Err(Error::param(
                "saturation limits",
                format!("[{min}, {max}]"),
                "finite [min, max] with min < max",
            ));
        }
        Ok(Self { min, max })
    }

    /// Symmetric limits `[−limit, limit]`, `limit > 0`.
    pub fn symmetric(limit: f64) -> Result<Self> {
        check_positive("saturation limit", limit)?;
        Ok(Self {
            min: -limit,
            max: limit,
        })
    }

    /// The limited value and whether the limit was active.
    #[inline]
    pub fn apply(&self, x: f64) -> (f64, bool) {
        let y = x.clamp(self.min, self.max);
        (y, y != x)
    }

    /// Lower limit.
    pub fn min(&self) -> f64 {
        self.min
    }

    /// Upper limit.
    pub fn max(&self) -> f64 {
        self.max
    }
}

/// Limits the slope of a signal to `±rate` per second at sample period `ts`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimiter {
    step: f64,
    y: f64,
}

impl RateLimiter {
    /// `rate` in units per second (> 0), sample period `ts` (> 0); starts at 0.
    pub fn new(rate: f64, ts: f64) -> Result<Self> {
        check_positive("rate limit", rate)?;
        check_positive("ts", ts)?;
        Ok(Self {
            step: rate * ts,
            y: 0.0,
        })
    }

    /// One sample: moves toward `x` by at most `rate · ts`.
    #[inline]
    pub fn update(&mut self, x: f64) -> f64 {
        self.y += (x - self.y).clamp(-self.step, self.step);
        self.y
    }

    /// Sets the output (e.g. to the measured speed when a loop is engaged).
    pub fn reset(&mut self, y: f64) {
        self.y = y;
    }

    /// The current output.
    pub fn output(&self) -> f64 {
        self.y
    }
}

/// Speed and acceleration limiter for a speed command: the command is clamped to
/// `±speed_max` and its change limited to `±accel_max · ts` per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedLimiter {
    speed: Saturation,
    accel: RateLimiter,
}

impl SpeedLimiter {
    /// `speed_max` (rad/s, > 0), `accel_max` (rad/s², > 0), sample period `ts` (s).
    pub fn new(speed_max: f64, accel_max: f64, ts: f64) -> Result<Self> {
        Ok(Self {
            speed: Saturation::symmetric(speed_max).map_err(|_| {
                Error::param("speed limit", speed_max, "a finite number > 0 (rad/s)")
            })?,
            accel: RateLimiter::new(accel_max, ts).map_err(|e| match e {
                Error::Param(p) if p.name == "rate limit" => Error::param(
                    "acceleration limit",
                    accel_max,
                    "a finite number > 0 (rad/s²)",
                ),
                e => e,
            })?,
        })
    }

    /// One sample of the limited speed command.
    #[inline]
    pub fn update(&mut self, speed_command: f64) -> f64 {
        let (v, _) = self.speed.apply(speed_command);
        self.accel.update(v)
    }

    /// Sets the output (e.g. to the measured speed).
    pub fn reset(&mut self, speed: f64) {
        self.accel.reset(speed);
    }
}

/// Wraps an angle (rad) into (−π, π]: the shortest signed way round.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    let r = (a + PI).rem_euclid(2.0 * PI) - PI;
    // rem_euclid maps odd multiples of π to −π; the interval is (−π, π].
    if r <= -PI { r + 2.0 * PI } else { r }
}

/// The position loop: proportional only (an integral makes the line of sight oscillate round
/// the target, thesis 5.1), on the wrapped position error, plus a speed feed-forward (the
/// target's velocity in video tracking), clamped to `±speed_max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionP {
    kp: f64,
    speed: Saturation,
}

impl PositionP {
    /// Gain `kp` (1/s, ≥ 0) and speed limit `speed_max` (rad/s, > 0).
    pub fn new(kp: f64, speed_max: f64) -> Result<Self> {
        if !(kp.is_finite() && kp >= 0.0) {
            return Err(Error::param("position kp", kp, "a finite number ≥ 0 (1/s)"));
        }
        Ok(Self {
            kp,
            speed: Saturation::symmetric(speed_max).map_err(|_| {
                Error::param("speed limit", speed_max, "a finite number > 0 (rad/s)")
            })?,
        })
    }

    /// Speed command (rad/s) from target and measured position (rad), plus feed-forward.
    #[inline]
    pub fn update(&self, target: f64, measured: f64, speed_feedforward: f64) -> f64 {
        self.update_error(wrap_angle(target - measured), speed_feedforward)
    }

    /// Speed command from a position error already formed (e.g. a tracker's bore-sight error,
    /// rad); the error is wrapped.
    #[inline]
    pub fn update_error(&self, error: f64, speed_feedforward: f64) -> f64 {
        self.speed
            .apply(self.kp * wrap_angle(error) + speed_feedforward)
            .0
    }

    /// The gain.
    pub fn kp(&self) -> f64 {
        self.kp
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_angle_interval_and_identity() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        // 350° − 10° = 340° is −20° the short way.
        let e = wrap_angle(350f64.to_radians() - 10f64.to_radians());
        assert!((e - (-20f64).to_radians()).abs() < 1e-12);
        for k in -5..=5 {
            let a = 0.3 + 2.0 * PI * k as f64;
            assert!((wrap_angle(a) - 0.3).abs() < 1e-12, "k={k}");
        }
    }

    #[test]
    fn rate_limiter_ramps_at_the_rate() {
        let mut r = RateLimiter::new(10.0, 1e-3).unwrap();
        // A step of 1 at 10 /s moves 0.01 per sample and takes 100 samples.
        let ys: Vec<f64> = (0..150).map(|_| r.update(1.0)).collect();
        assert!((ys[49] - 0.5).abs() < 1e-12);
        assert!((ys[98] - 0.99).abs() < 1e-12);
        assert_eq!(ys[120], 1.0);
        assert!(RateLimiter::new(0.0, 1e-3).is_err());
    }

    #[test]
    fn speed_limiter_clamps_then_limits_acceleration() {
        let mut s = SpeedLimiter::new(2.0, 100.0, 1e-3).unwrap();
        // 100 rad/s² at 1 ms: 0.1 rad/s per sample, up to the 2 rad/s clamp after 20 samples.
        for k in 0..40 {
            let y = s.update(5.0);
            let want = (0.1 * (k + 1) as f64).min(2.0);
            assert!((y - want).abs() < 1e-12, "k={k}: {y}");
        }
        s.reset(2.0);
        assert!((s.update(-5.0) - 1.9).abs() < 1e-12);
        let e = SpeedLimiter::new(2.0, -1.0, 1e-3).unwrap_err();
        assert!(e.to_string().contains("acceleration limit"), "{e}");
    }

    #[test]
    fn position_p_wraps_and_limits() {
        let p = PositionP::new(20.0, 1.0).unwrap();
        // Target 179°, measured −179°: error −2°, not +358°.
        let u = p.update(179f64.to_radians(), -179f64.to_radians(), 0.0);
        assert!((u - 20.0 * (-2f64).to_radians()).abs() < 1e-12, "{u}");
        assert_eq!(p.update(1.0, 0.0, 0.0), 1.0);
        assert_eq!(p.update(0.0, 0.0, 0.3), 0.3);
        let s = Saturation::new(-1.0, 2.0).unwrap();
        assert_eq!(s.apply(3.0), (2.0, true));
        assert_eq!(s.apply(0.5), (0.5, false));
        assert!(Saturation::new(1.0, 1.0).is_err());
    }
}
