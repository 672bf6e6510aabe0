//! The video tracker model: the bore-sight error a 720×288 camera tracker reports to the servo
//! unit in tracking mode, and the target velocity it estimates for feed-forward.
//!
//! Each video field (50 Hz by default, PAL fields of 288 lines) the tracker measures
//! `target LOS − gimbal LOS` per axis, quantizes it to whole pixels of the field of view, and
//! delivers it `delay_s` later; the servo unit holds the last delivered value between fields.
//! The target velocity it reports is the true LOS rate with a settable gain error and white
//! noise. Errors are expressed in the gimbal's axis angles (azimuth, elevation): with the small
//! fields of view of a sight the cos(elevation) scaling of the horizontal pixel is applied when
//! quantizing and removed again, so the pixel grid is honest at any elevation.

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::error::{Result, check_positive, check_range};
use crate::sim::trajectory::LosSample;

/// Settings of the camera and tracker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerParams {
    /// Image size in pixels.
    pub width_px: u32,
    pub height_px: u32,
    /// Horizontal and vertical field of view (degrees).
    pub fov_h_deg: f64,
    pub fov_v_deg: f64,
    /// Field rate (Hz) and processing delay (s) from exposure to the servo unit.
    pub field_rate_hz: f64,
    pub delay_s: f64,
    /// Relative gain error of the reported target velocity (0.05 = 5 % high).
    pub velocity_gain_error: f64,
    /// White noise on the reported target velocity (rad/s, 1σ).
    pub velocity_noise: f64,
}

impl Default for TrackerParams {
    fn default() -> Self {
        // A narrow-field sight: 2.4° × 1.2° (thesis 7.3: 720×288, "about one pixel" accuracy),
        // 50 Hz fields, 40 ms from exposure to the servo unit (two fields).
        Self {
            width_px: 720,
            height_px: 288,
            fov_h_deg: 2.4,
            fov_v_deg: 1.2,
            field_rate_hz: 50.0,
            delay_s: 0.04,
            velocity_gain_error: 0.0,
            velocity_noise: 0.0,
        }
    }
}

impl TrackerParams {
    /// Checks every field, naming the one that is wrong.
    pub fn validate(&self) -> Result<()> {
        check_range("tracker.width_px", self.width_px as f64, 16.0, 8192.0)?;
        check_range("tracker.height_px", self.height_px as f64, 16.0, 8192.0)?;
        check_range("tracker.fov_h_deg", self.fov_h_deg, 1e-3, 90.0)?;
        check_range("tracker.fov_v_deg", self.fov_v_deg, 1e-3, 90.0)?;
        check_range("tracker.field_rate_hz", self.field_rate_hz, 1.0, 1000.0)?;
        check_range("tracker.delay_s", self.delay_s, 0.0, 1.0)?;
        check_range(
            "tracker.velocity_gain_error",
            self.velocity_gain_error,
            -1.0,
            1.0,
        )?;
        check_range("tracker.velocity_noise", self.velocity_noise, 0.0, 1.0)?;
        Ok(())
    }

    /// Angular size of one pixel (rad), horizontal and vertical.
    pub fn pixel_rad(&self) -> (f64, f64) {
        (
            self.fov_h_deg.to_radians() / self.width_px as f64,
            self.fov_v_deg.to_radians() / self.height_px as f64,
        )
    }
}

/// What the tracker reports.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackerOutput {
    /// Bore-sight error, azimuth and elevation (rad), quantized to pixels.
    pub error_az: f64,
    pub error_el: f64,
    /// Estimated target LOS rate (rad/s) for feed-forward.
    pub velocity_az: f64,
    pub velocity_el: f64,
    /// Whether the target is inside the field of view.
    pub locked: bool,
}

/// The tracker, stepped by the servo unit at its own rate.
#[derive(Debug)]
pub struct VideoTracker {
    params: TrackerParams,
    next_field_t: f64,
    in_flight: VecDeque<(f64, TrackerOutput)>,
    held: TrackerOutput,
    rng: Pcg64Mcg,
    noise: Normal<f64>,
}

impl VideoTracker {
    /// A tracker with the given settings and noise seed.
    pub fn new(params: TrackerParams, seed: u64) -> Result<Self> {
        params.validate()?;
        check_positive("tracker.field_rate_hz", params.field_rate_hz)?;
        let fields_in_flight = (params.delay_s * params.field_rate_hz).ceil() as usize + 2;
        let noise = Normal::new(0.0, params.velocity_noise.max(0.0))
            .map_err(|e| crate::error::Error::Other(format!("tracker noise: {e}")))?;
        Ok(Self {
            params,
            next_field_t: 0.0,
            in_flight: VecDeque::with_capacity(fields_in_flight),
            held: TrackerOutput::default(),
            rng: Pcg64Mcg::seed_from_u64(seed),
            noise,
        })
    }

    /// The settings.
    pub fn params(&self) -> &TrackerParams {
        &self.params
    }

    /// Advances to time `t` with the target's and the gimbal's LOS; returns the output held by
    /// the servo unit now.
    pub fn update(
        &mut self,
        t: f64,
        target: &LosSample,
        gimbal_az: f64,
        gimbal_el: f64,
    ) -> TrackerOutput {
        if t + 1e-12 >= self.next_field_t {
            self.next_field_t += 1.0 / self.params.field_rate_hz;
            let (px_h, px_v) = self.pixel_size(gimbal_el);
            let d_az = wrap_pi(target.azimuth - gimbal_az);
            let d_el = target.elevation - gimbal_el;
            let (half_w, half_h) = (
                0.5 * self.params.width_px as f64,
                0.5 * self.params.height_px as f64,
            );
            let (col, row) = ((d_az / px_h).round(), (d_el / px_v).round());
            let locked = col.abs() <= half_w && row.abs() <= half_h;
            let gain = 1.0 + self.params.velocity_gain_error;
            let mut out = TrackerOutput {
                error_az: if locked { col * px_h } else { 0.0 },
                error_el: if locked { row * px_v } else { 0.0 },
                velocity_az: target.azimuth_rate * gain,
                velocity_el: target.elevation_rate * gain,
                locked,
            };
            if self.params.velocity_noise > 0.0 {
                out.velocity_az += self.noise.sample(&mut self.rng);
                out.velocity_el += self.noise.sample(&mut self.rng);
            }
            if self.in_flight.len() == self.in_flight.capacity() {
                self.in_flight.pop_front();
            }
            self.in_flight.push_back((t + self.params.delay_s, out));
        }
        while let Some(&(ready, out)) = self.in_flight.front() {
            if ready > t + 1e-12 {
                break;
            }
            self.held = out;
            self.in_flight.pop_front();
        }
        self.held
    }

    /// Pixel size in the gimbal's azimuth and elevation angles at an elevation.
    fn pixel_size(&self, elevation: f64) -> (f64, f64) {
        let (h, v) = self.params.pixel_rad();
        (h / elevation.cos().abs().max(1e-3), v)
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r - two_pi
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(az: f64, el: f64) -> LosSample {
        LosSample {
            azimuth: az,
            elevation: el,
            azimuth_rate: 0.01,
            elevation_rate: 0.0,
        }
    }

    #[test]
    fn quantizes_to_pixels_and_delays_by_the_set_latency() {
        let p = TrackerParams::default();
        let (px, _) = p.pixel_rad();
        let mut tr = VideoTracker::new(p, 1).unwrap();
        // 3.4 pixels of azimuth error at zero elevation → reported as 3 pixels, 40 ms later.
        let tg = target(3.4 * px, 0.0);
        let mut first_nonzero = None;
        for k in 0..100 {
            let t = k as f64 * 1e-3;
            let o = tr.update(t, &tg, 0.0, 0.0);
            if o.error_az != 0.0 && first_nonzero.is_none() {
                first_nonzero = Some(k);
                assert!((o.error_az - 3.0 * px).abs() < 1e-15);
                assert!(o.locked);
            }
        }
        assert_eq!(first_nonzero, Some(40));
        // Outside the field of view: not locked, no error reported.
        let mut tr = VideoTracker::new(TrackerParams::default(), 1).unwrap();
        let far = tr.update(0.0, &target(0.9, 0.0), 0.0, 0.0);
        assert_eq!(far, TrackerOutput::default());
        let o = (0..50)
            .map(|k| tr.update(k as f64 * 1e-3, &target(0.5, 0.0), 0.0, 0.0))
            .last()
            .unwrap();
        assert!(!o.locked);
        assert!(
            TrackerParams {
                fov_h_deg: 0.0,
                ..TrackerParams::default()
            }
            .validate()
            .is_err()
        );
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
