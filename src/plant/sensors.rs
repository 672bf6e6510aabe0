//! Sensor models: the rate gyroscope on its own sampling clock (white noise, random-walk bias,
//! quantization, each switchable, deterministic from a seed) and the quantized encoder.

use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

use super::{Encoder, Gyro};

/// One completed gyro sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GyroSample {
    /// Index on the gyro's clock (0 is the sample at `phase_s`).
    pub index: u64,
    /// Sampling instant, s.
    pub time_s: f64,
    /// Measured rate, rad/s.
    pub rate_rad_s: f64,
}

/// The gyroscope: samples the true payload rate at `phase + m·period`, adds bias and noise,
/// quantizes, and keeps the last few samples for the asynchronous reader.
#[derive(Debug, Clone)]
pub struct GyroSensor {
    params: Gyro,
    seed: u64,
    noise_rng: Pcg64Mcg,
    bias_rng: Pcg64Mcg,
    noise_sigma: f64,
    walk_sigma: f64,
    bias: f64,
    next_index: u64,
    ring: [GyroSample; 4],
    count: u64,
}

impl GyroSensor {
    /// A gyro with the model's parameters and noise streams derived from `seed`.
    pub fn new(params: &Gyro, seed: u64) -> Self {
        let mut g = Self {
            params: *params,
            seed,
            noise_rng: Pcg64Mcg::seed_from_u64(0),
            bias_rng: Pcg64Mcg::seed_from_u64(0),
            noise_sigma: params.noise.density_rad_s_per_sqrt_hz / params.period_s.sqrt(),
            walk_sigma: params.bias.random_walk_rad_s_per_sqrt_s * params.period_s.sqrt(),
            bias: 0.0,
            next_index: 0,
            ring: [GyroSample {
                index: 0,
                time_s: f64::NEG_INFINITY,
                rate_rad_s: 0.0,
            }; 4],
            count: 0,
        };
        g.reset();
        g
    }

    /// Back to t = 0 with the noise streams restarted from the seed.
    pub fn reset(&mut self) {
        // Separate, fixed streams per noise source, so switching one source does not change
        // the numbers of another.
        self.noise_rng = Pcg64Mcg::seed_from_u64(self.seed ^ 0x6a09_e667_f3bc_c908);
        self.bias_rng = Pcg64Mcg::seed_from_u64(self.seed ^ 0xbb67_ae85_84ca_a73b);
        self.bias = if self.params.bias.enabled {
            self.params.bias.initial_rad_s
        } else {
            0.0
        };
        self.next_index = 0;
        self.ring = [GyroSample {
            index: 0,
            time_s: f64::NEG_INFINITY,
            rate_rad_s: 0.0,
        }; 4];
        self.count = 0;
    }

    /// Instant of the next sample to take, s.
    #[inline]
    pub fn next_time_s(&self) -> f64 {
        self.params.phase_s + self.next_index as f64 * self.params.period_s
    }

    /// Takes the next sample of the true rate `true_rate` (at [`GyroSensor::next_time_s`]).
    pub fn take(&mut self, true_rate: f64) {
        let time_s = self.next_time_s();
        let mut v = true_rate;
        if self.params.bias.enabled {
            v += self.bias;
            let z: f64 = StandardNormal.sample(&mut self.bias_rng);
            self.bias += self.walk_sigma * z;
        }
        if self.params.noise.enabled {
            let z: f64 = StandardNormal.sample(&mut self.noise_rng);
            v += self.noise_sigma * z;
        }
        if self.params.quantization.enabled {
            let q = self.params.quantization.step;
            v = (v / q).round() * q;
        }
        self.ring[(self.count % 4) as usize] = GyroSample {
            index: self.next_index,
            time_s,
            rate_rad_s: v,
        };
        self.count += 1;
        self.next_index += 1;
    }

    /// The latest sample the servo unit can have received by `t_s` (sample time + latency ≤
    /// t_s, with a tolerance of `eps`), if any.
    pub fn latest_completed(&self, t_s: f64, eps: f64) -> Option<GyroSample> {
        let n = self.count.min(4);
        (0..n)
            .map(|back| self.ring[((self.count - 1 - back) % 4) as usize])
            .find(|s| s.time_s + self.params.latency_s <= t_s + eps)
    }

    /// Current bias (including the random walk so far), rad/s.
    pub fn bias_rad_s(&self) -> f64 {
        self.bias
    }
}

/// Encoder reading of relative angle `theta` (rad): rounded to the resolution when enabled.
#[inline]
pub fn encoder_reading(enc: &Encoder, resolution_rad: f64, theta: f64) -> f64 {
    if enc.quantization_enabled {
        (theta / resolution_rad).round() * resolution_rad
    } else {
        theta
    }
}
