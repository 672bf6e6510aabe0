//! JSON descriptions of link values for `session.json` and `commands.jsonl`: the device's
//! hello (and back, for replay), the signal catalogue, parameters, the test channel, commands
//! and their outcomes.
//!
//! Hand-written rather than derived: the link's types are wire types without serde, and the
//! session format should name things (signal and parameter names, units) rather than dump ids.

use serde_json::{Value, json};

use crate::link::{
    Capabilities, ChannelConfig, Command, DeviceKind, Generator, Hello, LinkError, PARAMS, ParamId,
    Reply, SIGNALS, ShortStr, SignalId,
};

/// The hello as stored in a manifest.
pub fn hello_json(h: &Hello) -> Value {
    json!({
        "protocol_version": h.protocol_version,
        "kind": match h.kind { DeviceKind::Real => "real", DeviceKind::Simulated => "simulated" },
        "firmware": h.firmware.as_str(),
        "capabilities": h.capabilities.0,
    })
}

/// The hello back from a manifest (for a replay client); `None` if the value is not one.
pub fn hello_from_json(v: &Value) -> Option<Hello> {
    let kind = match v.get("kind")?.as_str()? {
        "real" => DeviceKind::Real,
        "simulated" => DeviceKind::Simulated,
        _ => return None,
    };
    Some(Hello {
        protocol_version: u8::try_from(v.get("protocol_version")?.as_u64()?).ok()?,
        kind,
        firmware: ShortStr::new(v.get("firmware")?.as_str()?),
        capabilities: Capabilities(u32::try_from(v.get("capabilities")?.as_u64()?).ok()?),
    })
}

/// The whole signal catalogue: id, name, unit, wire type, scale, sim-only, description.
pub fn catalogue_json() -> Value {
    Value::Array(
        SIGNALS
            .iter()
            .map(|s| {
                json!({
                    "id": s.id.0,
                    "name": s.name,
                    "unit": s.unit,
                    "wire": s.wire.name(),
                    "scale": s.scale,
                    "sim_only": s.sim_only,
                    "description": s.description,
                })
            })
            .collect(),
    )
}

/// Parameters as `{name: value}` (ids outside the table as `param#0x....`), in table order.
pub fn params_json(params: &[(ParamId, f64)]) -> Value {
    let mut map = serde_json::Map::new();
    for p in PARAMS {
        if let Some(&(_, v)) = params.iter().find(|(id, _)| *id == p.id) {
            map.insert(p.name.to_string(), json!(v));
        }
    }
    for &(id, v) in params.iter().filter(|(id, _)| id.info().is_none()) {
        map.insert(id.to_string(), json!(v));
    }
    Value::Object(map)
}

/// Parameters back from [`params_json`]; names not in the table, and values that are not
/// numbers, are left out.
pub fn params_from_json(v: &Value) -> Vec<(ParamId, f64)> {
    let Some(map) = v.as_object() else {
        return Vec::new();
    };
    map.iter()
        .filter_map(|(name, v)| Some((ParamId::from_name(name)?, v.as_f64()?)))
        .collect()
}

/// A test channel configuration with its id.
pub fn channel_json(config_id: u8, c: &ChannelConfig) -> Value {
    json!({
        "config_id": config_id,
        "divider": c.divider,
        "rate_hz": 1000.0 / c.divider.max(1) as f64,
        "signals": c.signals().iter().map(signal_name).collect::<Vec<_>>(),
    })
}

/// A channel configuration back from [`channel_json`]; `None` if the value is not one.
pub fn channel_from_json(v: &Value) -> Option<(u8, ChannelConfig)> {
    let id = u8::try_from(v.get("config_id")?.as_u64()?).ok()?;
    let divider = u16::try_from(v.get("divider")?.as_u64()?).ok()?;
    let signals = v
        .get("signals")?
        .as_array()?
        .iter()
        .map(|s| SignalId::from_name(s.as_str()?))
        .collect::<Option<Vec<_>>>()?;
    Some((id, ChannelConfig::new(divider, &signals).ok()?))
}

fn signal_name(s: &SignalId) -> String {
    s.to_string()
}

/// A command as logged: its type and arguments by name.
pub fn command_json(c: &Command) -> Value {
    match *c {
        Command::Hello => json!({"type": "Hello"}),
        Command::Heartbeat => json!({"type": "Heartbeat"}),
        Command::SetMode { axis, mode } => {
            json!({"type": "SetMode", "axis": axis.name(), "mode": format!("{mode:?}")})
        }
        Command::SetDemand { axis, value } => {
            json!({"type": "SetDemand", "axis": axis.name(), "value": value})
        }
        Command::SetGenerator { axis, generator } => {
            let g = match generator {
                Generator::Off => json!({"kind": "off"}),
                Generator::Step { amplitude } => json!({"kind": "step", "amplitude": amplitude}),
                Generator::Ramp { slope, target } => {
                    json!({"kind": "ramp", "slope": slope, "target": target})
                }
                Generator::Sine {
                    amplitude,
                    frequency_hz,
                } => json!({"kind": "sine", "amplitude": amplitude, "frequency_hz": frequency_hz}),
            };
            json!({"type": "SetGenerator", "axis": axis.name(), "generator": g})
        }
        Command::GetParam { id } => json!({"type": "GetParam", "param": id.to_string()}),
        Command::SetParam { id, value } => {
            json!({"type": "SetParam", "param": id.to_string(), "value": value})
        }
        Command::GetAllParams => json!({"type": "GetAllParams"}),
        Command::StartSweep(s) => json!({
            "type": "StartSweep", "axis": s.axis.name(), "start_hz": s.start_hz,
            "end_hz": s.end_hz, "step_hz": s.step_hz, "cycles": s.cycles,
            "amplitude": s.amplitude, "loop": format!("{:?}", s.loop_kind),
        }),
        Command::StartMultisine(s) => json!({
            "type": "StartMultisine", "axis": s.axis.name(), "start_hz": s.start_hz,
            "end_hz": s.end_hz, "step_hz": s.step_hz, "amplitude": s.amplitude,
            "periods": s.periods, "transient_periods": s.transient_periods,
            "loop": format!("{:?}", s.loop_kind),
        }),
        Command::AbortSweep { axis } => json!({"type": "AbortSweep", "axis": axis.name()}),
        Command::ConfigureChannel(cfg) => json!({
            "type": "ConfigureChannel", "divider": cfg.divider,
            "signals": cfg.signals().iter().map(signal_name).collect::<Vec<_>>(),
        }),
        Command::EStop { engage } => json!({"type": "EStop", "engage": engage}),
        Command::Stabilization { on } => json!({"type": "Stabilization", "on": on}),
        Command::SetDisturbance(d) => json!({
            "type": "SetDisturbance", "axis": d.axis.name(), "slot": d.slot,
            "amplitude_nm": d.amplitude_nm, "frequency_hz": d.frequency_hz, "phase_rad": d.phase_rad,
        }),
        Command::BaseMotion { on } => json!({"type": "BaseMotion", "on": on}),
        Command::SetLinkFaults(f) => json!({
            "type": "SetLinkFaults", "bit_flip_rate": f.bit_flip_rate, "drop_rate": f.drop_rate,
            "insert_rate": f.insert_rate, "stall_ms": f.stall_ms,
        }),
        Command::SetShaping { axis, shaping } => json!({
            "type": "SetShaping", "axis": axis.name(), "shaping": shaping.to_shaping(),
        }),
        Command::GetShaping { axis } => json!({"type": "GetShaping", "axis": axis.name()}),
        Command::SetControllerSos {
            axis,
            integral,
            derivative,
        } => json!({
            "type": "SetControllerSos", "axis": axis.name(),
            "integral": integral.rows(), "derivative": derivative.rows(),
        }),
        Command::SetChainSos { axis, sections } => json!({
            "type": "SetChainSos", "axis": axis.name(), "sections": sections.rows(),
        }),
        Command::GetSos { axis, which } => json!({
            "type": "GetSos", "axis": axis.name(), "which": format!("{which:?}"),
        }),
    }
}

/// A command's final answer: `{"ack": …}`, `{"nack": {"code", "reason"}}`, `{"timeout": …}`
/// or `{"error": …}`.
pub fn outcome_json(r: &Result<Reply, LinkError>) -> Value {
    match r {
        Ok(reply) => json!({"ack": reply_json(reply)}),
        Err(LinkError::Nack { code, reason }) => {
            json!({"nack": {"code": format!("{code:?}"), "reason": reason}})
        }
        Err(LinkError::Timeout { tries, .. }) => json!({"timeout": {"tries": tries}}),
        Err(e) => json!({"error": e.to_string()}),
    }
}

fn reply_json(r: &Reply) -> Value {
    match r {
        Reply::None => Value::Null,
        Reply::Value(v) => json!({"value": v}),
        Reply::Param(id, v) => json!({"param": id.to_string(), "value": v}),
        Reply::Hello(h) => json!({"hello": hello_json(h)}),
        Reply::Params(p) => json!({"params": params_json(p)}),
        Reply::Config { config_id, config } => json!({"config": channel_json(*config_id, config)}),
        Reply::Shaping { axis, shaping } => {
            json!({"shaping": {"axis": axis.name(), "applied": shaping}})
        }
        Reply::Sos { axis, sos } => json!({"sos": sos_json(*axis, sos)}),
    }
}

/// Sections in force as JSON: `{"axis", "integral", "derivative"}` or `{"axis", "chain"}`.
fn sos_json(axis: crate::link::Axis, sos: &crate::link::WireSos) -> Value {
    match sos {
        crate::link::WireSos::Controller {
            integral,
            derivative,
        } => json!({
            "axis": axis.name(), "integral": integral.rows(), "derivative": derivative.rows(),
        }),
        crate::link::WireSos::Chain(s) => json!({"axis": axis.name(), "chain": s.rows()}),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hello_round_trips_through_json() {
        let h = Hello {
            protocol_version: 1,
            kind: DeviceKind::Simulated,
            firmware: ShortStr::new("sim 0.1.0"),
            capabilities: Capabilities(0b101_1011),
        };
        assert_eq!(hello_from_json(&hello_json(&h)), Some(h));
        assert_eq!(hello_from_json(&json!({"kind": "robot"})), None);
    }

    #[test]
    fn params_round_trip_through_json() {
        let p = vec![
            (ParamId(0x0101), 0.4141),
            (ParamId(0x0104), -0.9481),
            (ParamId(0x0201), 2.5),
        ];
        let mut back = params_from_json(&params_json(&p));
        back.sort_by_key(|&(id, _)| id);
        assert_eq!(back, p);
        let odd = json!({"traverse.kp": "fast", "nonsense": 1.0, "traverse.ki": 3.0});
        assert_eq!(params_from_json(&odd), vec![(ParamId(0x0102), 3.0)]);
    }

    #[test]
    fn channel_round_trips_through_json() {
        let c = ChannelConfig::new(4, &[SignalId(3), SignalId(33), SignalId(65)]).unwrap();
        let v = channel_json(7, &c);
        assert_eq!(v["rate_hz"], 250.0);
        assert_eq!(v["signals"][1], "elevation.gyro_rate");
        assert_eq!(channel_from_json(&v), Some((7, c)));
    }

    #[test]
    fn catalogue_lists_every_signal_with_its_unit() {
        let c = catalogue_json();
        let arr = c.as_array().unwrap();
        assert_eq!(arr.len(), SIGNALS.len());
        let gyro = arr
            .iter()
            .find(|s| s["name"] == "traverse.gyro_rate")
            .unwrap();
        assert_eq!(gyro["unit"], "rad/s");
        assert_eq!(gyro["id"], 1);
    }
}
