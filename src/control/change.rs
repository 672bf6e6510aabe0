//! A controller with one parameter changed: the one rule by which a device (the simulator
//! behind the link), the console's closed-loop check and `study` derive a new controller from
//! the one in force, so each checks exactly what the device would run. The change is typed
//! ([`ControllerParam`]); the link decodes its wire form (`link::controller`).

use crate::control::{AntiWindup, FopidParams, Structure};
use crate::fractional::approx::{DEFAULT_BAND, Method, Rule};

/// Rad/s per Hz: the ORA band is held in rad/s, set in Hz.
const HZ: f64 = std::f64::consts::TAU;

/// One field of a controller with its new value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControllerParam {
    /// The structure; λ, μ and Kd return to their fixed values where it has none free.
    Structure(Structure),
    Kp(f64),
    Ki(f64),
    Kd(f64),
    Lambda(f64),
    Mu(f64),
    /// The approximation method (and its generating rule) of both fractional terms.
    Realization(Method, Option<Rule>),
    /// The approximation order of both fractional terms.
    Order(usize),
    /// The ORA band's low edge (Hz) of both terms; the other edge stays.
    OraLowHz(f64),
    /// The ORA band's high edge (Hz) of both terms; the other edge stays.
    OraHighHz(f64),
    /// Clamping anti-windup on or off.
    AntiWindup(bool),
}

/// A change that contradicts the rest of the controller (the ORA band's edges crossed).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ParamConflict(pub String);

impl FopidParams {
    /// These parameters with `change` applied, not yet validated as a whole
    /// ([`FopidParams::validate`] does that); only a change that contradicts the rest (an ORA
    /// band edge past the other) is refused here.
    pub fn with_param(&self, change: ControllerParam) -> Result<FopidParams, ParamConflict> {
        let mut p = self.clone();
        match change {
            ControllerParam::Structure(s) => {
                p.structure = s;
                if !s.free_lambda() {
                    p.lambda = -1.0;
                }
                if !s.has_derivative() {
                    p.kd = 0.0;
                } else if !s.free_mu() {
                    p.mu = 1.0;
                }
            }
            ControllerParam::Kp(v) => p.kp = v,
            ControllerParam::Ki(v) => p.ki = v,
            ControllerParam::Kd(v) => p.kd = v,
            ControllerParam::Lambda(v) => p.lambda = v,
            ControllerParam::Mu(v) => p.mu = v,
            ControllerParam::Realization(m, r) => {
                for t in [&mut p.integral, &mut p.derivative] {
                    t.method = m;
                    t.rule = r;
                }
            }
            ControllerParam::Order(n) => {
                p.integral.order = n;
                p.derivative.order = n;
            }
            ControllerParam::OraLowHz(v) | ControllerParam::OraHighHz(v) => {
                // Without a band the realization uses the default one: the other edge is its.
                let (lo, hi) = p.integral.band.unwrap_or(DEFAULT_BAND);
                let band = if matches!(change, ControllerParam::OraLowHz(_)) {
                    (v * HZ, hi)
                } else {
                    (lo, v * HZ)
                };
                if band.0 >= band.1 {
                    return Err(ParamConflict(format!(
                        "ORA band low {} Hz must be below high {} Hz",
                        band.0 / HZ,
                        band.1 / HZ
                    )));
                }
                p.integral.band = Some(band);
                p.derivative.band = Some(band);
            }
            ControllerParam::AntiWindup(on) => {
                p.anti_windup = if on {
                    AntiWindup::Clamp
                } else {
                    AntiWindup::None
                }
            }
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_structure_without_free_orders_resets_them() {
        let p = FopidParams {
            structure: Structure::PiLambdaDmu,
            lambda: -0.8,
            mu: 0.7,
            kd: 0.01,
            ..FopidParams::default()
        };
        let pid = p
            .with_param(ControllerParam::Structure(Structure::Pid))
            .unwrap();
        assert_eq!((pid.lambda, pid.mu, pid.kd), (-1.0, 1.0, 0.01));
        let pi = p
            .with_param(ControllerParam::Structure(Structure::Pi))
            .unwrap();
        assert_eq!((pi.lambda, pi.kd), (-1.0, 0.0));
        let kp = p.with_param(ControllerParam::Kp(2.5)).unwrap();
        assert_eq!(
            kp,
            FopidParams {
                kp: 2.5,
                ..p.clone()
            }
        );
        let n = p.with_param(ControllerParam::Order(7)).unwrap();
        assert_eq!((n.integral.order, n.derivative.order), (7, 7));
    }

    #[test]
    fn crossed_band_edges_are_refused_and_nothing_changes() {
        let p = FopidParams::default();
        let q = p.with_param(ControllerParam::OraHighHz(100.0)).unwrap();
        assert_eq!(q.integral.band, Some((DEFAULT_BAND.0, 100.0 * HZ)));
        let e = q.with_param(ControllerParam::OraLowHz(200.0)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "ORA band low 200 Hz must be below high 100 Hz"
        );
    }
}
