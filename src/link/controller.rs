//! A controller's parameters on the wire (docs/protocol.md §6): the structure and realization
//! indices, a wire parameter decoded into a typed [`ControllerParam`], the parameters that
//! describe a controller in the order a device takes them, and the controller the parameters a
//! device holds describe. The device (the simulator), the host's `Client::apply_controller`,
//! the console and the conformance suite all read and write a controller through these.

// `Nack` is a 162-byte Copy value on purpose (refusing never allocates), as in the server.
#![allow(clippy::result_large_err)]

use crate::control::{AntiWindup, ControllerParam, FopidParams, Structure};
use crate::fractional::approx::{Method, Rule};
use crate::link::message::{Nack, NackCode};
use crate::link::params::{AxisParam, ParamId};
use crate::link::signals::Axis;

/// Rad/s per Hz: the ORA band is held in rad/s, sent in Hz.
const HZ: f64 = std::f64::consts::TAU;

/// Protocol realization index → (method, rule).
pub fn realization(index: f64) -> Option<(Method, Option<Rule>)> {
    Some(match index as u32 {
        0 => (Method::Muir, None),
        1 => (Method::Oustaloup, None),
        2 => (Method::Cfe, Some(Rule::Tustin)),
        3 => (Method::Cfe, Some(Rule::AlAlaoui)),
        4 => (Method::Pse, Some(Rule::BackwardEuler)),
        5 => (Method::RefinedOustaloup, None),
        6 => (Method::Carlson, None),
        7 => (Method::Matsuda, None),
        _ => return None,
    })
}

/// (method, rule) → protocol realization index.
pub fn realization_index(method: Method, rule: Option<Rule>) -> f64 {
    match (method, rule) {
        (Method::Muir, _) => 0.0,
        (Method::Oustaloup, _) => 1.0,
        (Method::Cfe, Some(Rule::AlAlaoui)) => 3.0,
        (Method::Cfe, _) => 2.0,
        (Method::Pse, _) => 4.0,
        (Method::RefinedOustaloup, _) => 5.0,
        (Method::Carlson, _) => 6.0,
        (Method::Matsuda, _) => 7.0,
    }
}

/// Structure → protocol structure index.
pub fn structure_index(s: Structure) -> f64 {
    match s {
        Structure::Pi => 0.0,
        Structure::PiLambda => 1.0,
        Structure::Pid => 2.0,
        Structure::PiLambdaDmu => 3.0,
    }
}

/// The wire parameter `kind` at `value` as a typed controller change; a value the table has no
/// meaning for (a realization index past the last) or a parameter that is not the
/// controller's is refused as the device refuses it.
pub fn decode(kind: AxisParam, value: f64) -> Result<ControllerParam, Nack> {
    Ok(match kind {
        AxisParam::ControllerStructure => ControllerParam::Structure(match value as u32 {
            0 => Structure::Pi,
            1 => Structure::PiLambda,
            2 => Structure::Pid,
            _ => Structure::PiLambdaDmu,
        }),
        AxisParam::Kp => ControllerParam::Kp(value),
        AxisParam::Ki => ControllerParam::Ki(value),
        AxisParam::Kd => ControllerParam::Kd(value),
        AxisParam::Lambda => ControllerParam::Lambda(value),
        AxisParam::Mu => ControllerParam::Mu(value),
        AxisParam::Realization => {
            let (m, r) = realization(value)
                .ok_or_else(|| Nack::new(NackCode::OutOfRange, "unknown realization"))?;
            ControllerParam::Realization(m, r)
        }
        AxisParam::ApproximationOrder => ControllerParam::Order(value as usize),
        AxisParam::OraLowHz => ControllerParam::OraLowHz(value),
        AxisParam::OraHighHz => ControllerParam::OraHighHz(value),
        AxisParam::AntiWindup => ControllerParam::AntiWindup(value != 0.0),
        _ => {
            return Err(Nack::new(
                NackCode::UnknownParam,
                "not a controller parameter",
            ));
        }
    })
}

/// The controller parameters with one protocol parameter changed ([`decode`], then
/// [`FopidParams::with_param`]; not yet validated as a whole: [`FopidParams::validate`] does
/// that). A band whose edges cross is a Conflict, as the device answers it.
pub fn with_wire_param(
    current: &FopidParams,
    kind: AxisParam,
    value: f64,
) -> Result<FopidParams, Nack> {
    current
        .with_param(decode(kind, value)?)
        .map_err(|e| Nack::new(NackCode::Conflict, &e.to_string()))
}

/// The protocol parameters (§6) that describe the controller `p` — the inverse of
/// [`with_wire_param`] over the controller's fields — in the order a device takes them
/// (the structure first, as it resets λ, μ and Kd; gains in tuning form). The ORA band is
/// included only when `p` sets one.
pub fn controller_params(p: &FopidParams) -> crate::error::Result<Vec<(AxisParam, f64)>> {
    let t = p.to_form(crate::control::Form::Tuning)?;
    let mut out = vec![
        (AxisParam::ControllerStructure, structure_index(t.structure)),
        (AxisParam::Kp, t.kp),
        (AxisParam::Ki, t.ki),
        (AxisParam::Kd, t.kd),
        (AxisParam::Lambda, t.lambda),
        (AxisParam::Mu, t.mu),
        (
            AxisParam::Realization,
            realization_index(t.integral.method, t.integral.rule),
        ),
        (AxisParam::ApproximationOrder, t.integral.order as f64),
    ];
    if let Some((lo, hi)) = t.integral.band {
        out.push((AxisParam::OraLowHz, lo / HZ));
        out.push((AxisParam::OraHighHz, hi / HZ));
    }
    out.push((
        AxisParam::AntiWindup,
        if t.anti_windup == AntiWindup::None {
            0.0
        } else {
            1.0
        },
    ));
    Ok(out)
}

/// The controller the parameters a device holds describe (`held` gives a parameter's value,
/// `None` where the device lacks it): [`with_wire_param`] applied to each controller
/// field, structure first, from the default controller; validated as a whole.
pub fn controller_from_params(
    axis: Axis,
    held: impl Fn(ParamId) -> Option<f64>,
) -> crate::error::Result<FopidParams> {
    let mut p = FopidParams::default();
    for k in [
        AxisParam::ControllerStructure,
        AxisParam::Kp,
        AxisParam::Ki,
        AxisParam::Kd,
        AxisParam::Lambda,
        AxisParam::Mu,
        AxisParam::Realization,
        AxisParam::ApproximationOrder,
        AxisParam::OraLowHz,
        AxisParam::OraHighHz,
        AxisParam::AntiWindup,
    ] {
        if let Some(v) = held(ParamId::axis(axis, k)) {
            p = with_wire_param(&p, k, v)
                .map_err(|n| crate::error::Error::Other(n.reason.as_str().to_string()))?;
        }
    }
    p.validate()?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_controller_reads_back_from_its_wire_parameters() {
        let p = FopidParams {
            structure: Structure::PiLambdaDmu,
            kd: 0.02,
            mu: 0.6,
            ..FopidParams::default()
        };
        let list = controller_params(&p).unwrap();
        let back = controller_from_params(Axis::Traverse, |id| {
            list.iter()
                .find(|(k, _)| ParamId::axis(Axis::Traverse, *k) == id)
                .map(|(_, v)| *v)
        })
        .unwrap();
        assert_eq!(
            (back.structure, back.kd, back.mu),
            (p.structure, p.kd, p.mu)
        );
        assert_eq!(
            decode(AxisParam::Realization, 9.0).unwrap_err().code,
            NackCode::OutOfRange
        );
        assert_eq!(
            decode(AxisParam::TorqueLimit, 1.0).unwrap_err().code,
            NackCode::UnknownParam
        );
        let e = with_wire_param(&p, AxisParam::OraLowHz, 1e9).unwrap_err();
        assert_eq!(e.code, NackCode::Conflict);
    }
}
