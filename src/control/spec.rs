//! The controller SPEC grammar of the command line (`--controller SPEC`), parsed into
//! [`FopidParams`] and printed back.
//!
//! ```text
//! SPEC  := KIND [ ":" PAIR { "," PAIR } ]
//! KIND  := "fopid" | "pi" | "pid"
//! PAIR  := KEY "=" VALUE
//! KEY   := kp | ki | kd | lambda | mu | form | method | order | rule | wb | wh
//!        | discretize | tf | aw | exact
//! ```
//! - `fopid` is PI^λ, or PI^λD^μ when `kd` or `mu` is given; `pi` and `pid` are the integer
//!   controllers (λ = −1, μ = 1; giving `lambda`/`mu` to them is an error).
//! - `lambda` and `mu` are exponents of s (λ = −0.9799 is s^−0.9799).
//! - `form=tuning` (default, the thesis's tables: `Kp [1 + Ki s^λ] + Kd s^μ`) or `parallel`
//!   (`Kp + Ki s^λ + Kd s^μ`).
//! - `method` (default muir), `order` (default 5), `rule`, `wb`/`wh` (rad/s) and `discretize`
//!   set the realization of both fractional terms; `tf` is the derivative filter time constant
//!   (s); `aw=clamp|none|backcalc:K` the anti-windup; `exact=false` realizes integer orders by
//!   the method too.
//!
//! Example: `fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5`.

use crate::control::{AntiWindup, FopidParams, Form, Structure};
use crate::error::{Error, Result};
use crate::fractional::approx::{Method, Rule};
use crate::lti::Discretization;

const KEYS: &str =
    "kp, ki, kd, lambda, mu, form, method, order, rule, wb, wh, discretize, tf, aw, exact";

/// Parses a controller SPEC; the error names the key and what it allows.
pub fn parse_controller(spec: &str) -> Result<FopidParams> {
    let (kind, rest) = match spec.split_once(':') {
        Some((k, r)) => (k.trim(), r),
        None => (spec.trim(), ""),
    };
    let mut p = match kind {
        "fopid" => FopidParams {
            structure: Structure::PiLambda,
            ..FopidParams::default()
        },
        "pi" => FopidParams::pi(0.0, 0.0),
        "pid" => FopidParams::pid(0.0, 0.0, 0.0),
        other => {
            return Err(Error::param(
                "controller kind",
                other,
                "fopid, pi or pid (as in fopid:kp=0.6,ki=19,lambda=-0.98)",
            ));
        }
    };
    if kind == "fopid" {
        p.kp = 0.0;
        p.ki = 0.0;
        p.kd = 0.0;
    }
    let (mut wb, mut wh) = (None, None);
    let mut has_d = false;
    let mut seen = Vec::new();
    let items: Vec<&str> = if rest.trim().is_empty() {
        Vec::new()
    } else {
        rest.split(',').map(str::trim).collect()
    };
    for pair in items {
        if pair.is_empty() {
            return Err(Error::param(
                "controller spec",
                spec.trim(),
                "KEY=VALUE pairs separated by single commas (there is an empty pair: ',,' or a \
                 ',' at an end)",
            ));
        }
        let Some((key, value)) = pair.split_once('=') else {
            return Err(Error::param(
                "controller spec",
                pair,
                format!("KEY=VALUE pairs separated by commas, keys: {KEYS}"),
            ));
        };
        let (key, value) = (key.trim(), value.trim());
        if seen.contains(&key) {
            return Err(Error::param(
                format!("controller {key}"),
                value,
                "each key once",
            ));
        }
        seen.push(key);
        let num = || -> Result<f64> {
            value
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| Error::param(format!("controller {key}"), value, "a finite number"))
        };
        match key {
            "kp" => p.kp = num()?,
            "ki" => p.ki = num()?,
            "kd" => {
                p.kd = num()?;
                has_d = true;
            }
            "lambda" if kind == "fopid" => p.lambda = num()?,
            "mu" if kind == "fopid" => {
                p.mu = num()?;
                has_d = true;
            }
            "lambda" | "mu" => {
                return Err(Error::param(
                    format!("controller {key}"),
                    value,
                    format!("not settable for {kind} (integer orders); use fopid"),
                ));
            }
            "form" => {
                p.form = match value {
                    "tuning" => Form::Tuning,
                    "parallel" => Form::Parallel,
                    _ => return Err(Error::param("controller form", value, "tuning or parallel")),
                }
            }
            "method" => {
                let m: Method = value.parse()?;
                p.integral.method = m;
                p.derivative.method = m;
            }
            "order" => {
                let max = crate::fractional::approx::MAX_ORDER;
                let n = value
                    .parse::<usize>()
                    .ok()
                    .filter(|n| (1..=max).contains(n))
                    .ok_or_else(|| {
                        Error::param(
                            "controller order",
                            value,
                            format!("a whole number in [1, {max}]"),
                        )
                    })?;
                p.integral.order = n;
                p.derivative.order = n;
            }
            "rule" => {
                let r = parse_rule(value)?;
                p.integral.rule = Some(r);
                p.derivative.rule = Some(r);
            }
            "wb" | "wh" => {
                let w = num()?;
                if w <= 0.0 {
                    return Err(Error::param(
                        format!("controller {key}"),
                        value,
                        "a band edge > 0 in rad/s",
                    ));
                }
                if key == "wb" {
                    wb = Some(w);
                } else {
                    wh = Some(w);
                }
            }
            "discretize" => {
                let d = match value {
                    "tustin" => Discretization::Tustin,
                    "zoh" => Discretization::Zoh,
                    "matched" => Discretization::Matched,
                    _ => {
                        return Err(Error::param(
                            "controller discretize",
                            value,
                            "tustin, zoh or matched",
                        ));
                    }
                };
                p.integral.discretization = d;
                p.derivative.discretization = d;
            }
            "tf" => p.derivative_filter = num()?,
            "aw" => {
                p.anti_windup = match value {
                    "clamp" => AntiWindup::Clamp,
                    "none" => AntiWindup::None,
                    v if v.starts_with("backcalc:") => {
                        let k = v["backcalc:".len()..]
                            .parse::<f64>()
                            .ok()
                            .filter(|k| k.is_finite() && *k > 0.0);
                        AntiWindup::BackCalculation {
                            tracking_gain: k.ok_or_else(|| {
                                Error::param("controller aw", value, "backcalc:K with K > 0 (1/s)")
                            })?,
                        }
                    }
                    _ => {
                        return Err(Error::param(
                            "controller aw",
                            value,
                            "clamp, none or backcalc:K",
                        ));
                    }
                }
            }
            "exact" => {
                let b = match value {
                    "true" => true,
                    "false" => false,
                    _ => return Err(Error::param("controller exact", value, "true or false")),
                };
                p.integral.exact_integer = b;
                p.derivative.exact_integer = b;
            }
            _ => {
                return Err(Error::param(
                    "controller key",
                    key,
                    format!("one of {KEYS}"),
                ));
            }
        }
    }
    match (wb, wh) {
        (Some(b), Some(h)) => {
            p.integral.band = Some((b, h));
            p.derivative.band = Some((b, h));
        }
        (None, None) => {}
        (Some(b), None) | (None, Some(b)) => {
            let (given, missing) = if wb.is_some() {
                ("wb", "wh")
            } else {
                ("wh", "wb")
            };
            return Err(Error::param(
                format!("controller {given}"),
                crate::error::Num(b),
                format!("only with {missing}: the band is both wb and wh (rad/s), or neither"),
            ));
        }
    }
    if kind == "fopid" && has_d {
        p.structure = Structure::PiLambdaDmu;
    }
    p.validate()?;
    Ok(p)
}

/// Prints `p` as a SPEC that [`parse_controller`] reads back to the same parameters: every
/// gain at full precision (Rust prints the shortest text that parses back to the same f64) and
/// every realization key. Refuses what the grammar cannot say (two different realizations of
/// the terms, a prewarped Tustin, output limits, a transfer time other than the default), so
/// a printed SPEC never means a different controller.
pub fn format_controller(p: &FopidParams) -> Result<String> {
    let (i, d) = (&p.integral, &p.derivative);
    if p.structure.has_derivative() && i != d {
        return Err(Error::param(
            "controller realization",
            "different for the integral and the derivative",
            "one realization for both terms (the SPEC grammar has one method, order, band)",
        ));
    }
    if p.limits.is_some() {
        return Err(Error::param(
            "controller limits",
            "set",
            "none (the servo unit applies its torque limit)",
        ));
    }
    if p.transfer_time != FopidParams::default().transfer_time {
        return Err(Error::param(
            "controller transfer_time",
            p.transfer_time,
            format!(
                "the default {} s (not in the SPEC grammar)",
                FopidParams::default().transfer_time
            ),
        ));
    }
    let mut out = match p.structure {
        Structure::Pi => format!("pi:kp={},ki={}", p.kp, p.ki),
        Structure::Pid => format!("pid:kp={},ki={},kd={}", p.kp, p.ki, p.kd),
        Structure::PiLambda => format!("fopid:kp={},ki={},lambda={}", p.kp, p.ki, p.lambda),
        Structure::PiLambdaDmu => format!(
            "fopid:kp={},ki={},lambda={},kd={},mu={}",
            p.kp, p.ki, p.lambda, p.kd, p.mu
        ),
    };
    if p.form == Form::Parallel {
        out.push_str(",form=parallel");
    }
    out.push_str(&format!(",method={},order={}", i.method, i.order));
    if let Some(r) = i.rule {
        out.push_str(&format!(",rule={}", r.name()));
    }
    if let Some((wb, wh)) = i.band {
        out.push_str(&format!(",wb={wb},wh={wh}"));
    }
    let disc = match i.discretization {
        Discretization::Tustin => "tustin",
        Discretization::Zoh => "zoh",
        Discretization::Matched => "matched",
        other => {
            return Err(Error::param(
                "controller discretize",
                format!("{other:?}"),
                "tustin, zoh or matched (what the SPEC grammar can say)",
            ));
        }
    };
    if disc != "tustin" {
        out.push_str(&format!(",discretize={disc}"));
    }
    if p.derivative_filter != 0.0 {
        out.push_str(&format!(",tf={}", p.derivative_filter));
    }
    match p.anti_windup {
        AntiWindup::Clamp => {}
        AntiWindup::None => out.push_str(",aw=none"),
        AntiWindup::BackCalculation { tracking_gain } => {
            out.push_str(&format!(",aw=backcalc:{tracking_gain}"))
        }
    }
    if !i.exact_integer {
        out.push_str(",exact=false");
    }
    Ok(out)
}

fn parse_rule(s: &str) -> Result<Rule> {
    Ok(match s {
        "euler" => Rule::Euler,
        "backward-euler" => Rule::BackwardEuler,
        "tustin" => Rule::Tustin,
        "al-alaoui" => Rule::AlAlaoui,
        "adams" => Rule::Adams,
        _ => {
            return Err(Error::param(
                "controller rule",
                s,
                "euler, backward-euler, tustin, al-alaoui or adams",
            ));
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_example_parses_exactly() {
        let p = parse_controller("fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5")
            .unwrap();
        assert_eq!(p.structure, Structure::PiLambda);
        assert_eq!(p.form, Form::Tuning);
        assert_eq!((p.kp, p.ki, p.lambda), (0.6395, 19.6296, -0.9799));
        assert_eq!((p.integral.method, p.integral.order), (Method::Muir, 5));
        let pi = parse_controller("pi:kp=0.6562,ki=19.998").unwrap();
        assert_eq!((pi.structure, pi.lambda), (Structure::Pi, -1.0));
        let d = parse_controller("fopid:kp=0.5,ki=10,lambda=-0.9,kd=0.01,mu=0.5,tf=0.001").unwrap();
        assert_eq!(d.structure, Structure::PiLambdaDmu);
    }

    #[test]
    fn printed_specs_read_back_to_the_same_controller() {
        for spec in [
            "fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5",
            "pi:kp=0.6562,ki=19.998",
            "pid:kp=0.5,ki=10,kd=0.01,tf=0.002,aw=none",
            "fopid:kp=0.5,ki=10,lambda=-0.9,kd=0.01,mu=0.5,tf=0.001,method=oustaloup,order=4,wb=0.1,wh=1000,discretize=zoh",
            "fopid:kp=0.1234567890123,ki=3,lambda=-0.5,method=cfe,rule=al-alaoui,order=3,aw=backcalc:50,form=parallel",
            "fopid:kp=1,ki=2,lambda=-1,exact=false,method=pse,rule=tustin,order=8",
        ] {
            let p = parse_controller(spec).unwrap();
            let text = format_controller(&p).unwrap();
            assert_eq!(parse_controller(&text).unwrap(), p, "{spec} → {text}");
        }
        let mut p = parse_controller("pi:kp=1,ki=2").unwrap();
        p.limits = Some(crate::control::OutputLimits::symmetric(5.0));
        assert!(
            format_controller(&p)
                .unwrap_err()
                .to_string()
                .contains("limits")
        );
    }

    #[test]
    fn errors_name_the_key() {
        for (spec, needle) in [
            ("pd:kp=1", "controller kind"),
            ("fopid:kp=abc", "controller kp"),
            ("fopid:kp=1,lambda", "KEY=VALUE"),
            ("fopid:kp=1,speed=3", "controller key"),
            ("pi:kp=1,lambda=-0.5", "controller lambda"),
            ("fopid:kp=1,method=foo", "method"),
            ("fopid:kp=1,wb=0.1", "controller wb"),
            ("fopid:kp=1,kp=2", "each key once"),
        ] {
            let e = parse_controller(spec).unwrap_err().to_string();
            assert!(e.contains(needle), "{spec}: {e}");
        }
    }

    #[test]
    fn messages_say_what_was_given_and_agree_with_each_other() {
        for (spec, want) in [
            (
                "fopid:kp=1,wb=-1",
                "invalid controller wb = -1: allowed a band edge > 0 in rad/s",
            ),
            (
                "fopid:kp=1,wb=0.1",
                "invalid controller wb = 0.1: allowed only with wh: the band is both wb and wh \
                 (rad/s), or neither",
            ),
            (
                "fopid:kp=1,order=0",
                "invalid controller order = 0: allowed a whole number in [1, 30]",
            ),
            (
                "fopid:kp=1,order=64",
                "invalid controller order = 64: allowed a whole number in [1, 30]",
            ),
        ] {
            assert_eq!(parse_controller(spec).unwrap_err().to_string(), want);
        }
        for spec in ["fopid:kp=1,,ki=1", "fopid:kp=1,", "pi:,kp=1"] {
            let e = parse_controller(spec).unwrap_err().to_string();
            assert!(e.contains("empty pair"), "{spec}: {e}");
        }
        assert!(parse_controller("fopid:").is_ok());
        assert!(parse_controller("fopid").is_ok());
    }
}
