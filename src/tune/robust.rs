//! The plant variants of robust tuning: the result must hold beyond the nominal model, on the
//! errors a sweep's identification leaves and on what the linear model lacks (thesis chapter 7:
//! the optimized gains oscillated on the real gimbal, with friction, backlash and noise).

use serde::Serialize;

use crate::error::Result;
use crate::plant::AxisModel;

/// One plant the robust cost is taken over.
#[derive(Debug, Clone)]
pub struct Variant {
    /// As reports show it (`J −20 %`, …).
    pub name: String,
    pub model: AxisModel,
}

/// How the variants are made from the nominal model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VariantSet {
    /// Relative inertia change (0.2 = ±20 %).
    pub inertia: f64,
    /// Extra delay (s).
    pub extra_delay_s: f64,
    /// Relative change of every bi-quad frequency (0.05 = ±5 %).
    pub biquad_freq: f64,
    /// A variant with friction, backlash and the sensor errors on.
    pub nonlinear: bool,
}

impl Default for VariantSet {
    /// J ±20 %, delay +1 ms, bi-quad frequencies ±5 %, and friction + backlash + sensor noise.
    fn default() -> Self {
        Self {
            inertia: 0.2,
            extra_delay_s: 1e-3,
            biquad_freq: 0.05,
            nonlinear: true,
        }
    }
}

impl VariantSet {
    /// The nominal model first, then each variant (each validated).
    pub fn variants(&self, nominal: &AxisModel) -> Result<Vec<Variant>> {
        let mut out = vec![Variant {
            name: "nominal".into(),
            model: nominal.clone(),
        }];
        let pct = |x: f64| format!("{:.0} %", 100.0 * x);
        for sign in [-1.0, 1.0] {
            let mut m = nominal.clone();
            m.inertia_kg_m2 *= 1.0 + sign * self.inertia;
            out.push(Variant {
                name: format!(
                    "J {}{}",
                    if sign < 0.0 { "−" } else { "+" },
                    pct(self.inertia)
                ),
                model: m,
            });
        }
        let mut m = nominal.clone();
        m.delay_s += self.extra_delay_s;
        out.push(Variant {
            name: format!("delay +{} ms", self.extra_delay_s * 1e3),
            model: m,
        });
        for sign in [-1.0, 1.0] {
            let mut m = nominal.clone();
            for b in &mut m.biquads {
                b.zero_freq_hz *= 1.0 + sign * self.biquad_freq;
                b.pole_freq_hz *= 1.0 + sign * self.biquad_freq;
            }
            out.push(Variant {
                name: format!(
                    "bi-quad frequencies {}{}",
                    if sign < 0.0 { "−" } else { "+" },
                    pct(self.biquad_freq)
                ),
                model: m,
            });
        }
        if self.nonlinear {
            let mut m = nominal.clone();
            m.friction.enabled = true;
            m.backlash.enabled = true;
            m.gyro.noise.enabled = true;
            m.gyro.bias.enabled = true;
            m.gyro.quantization.enabled = true;
            out.push(Variant {
                name: "friction, backlash and sensor noise".into(),
                model: m,
            });
        }
        for v in &out {
            v.model.validate().map_err(|e| {
                crate::error::Error::Other(format!("robust variant '{}': {e}", v.name))
            })?;
        }
        Ok(out)
    }
}
