//! `gimbal-bench approx`: realize one approximation of s^α and print it as one JSON object
//! (coefficients, zeros/poles/gain, second-order sections, and optionally its Bode response
//! next to the ideal operator's). See `docs/cli/approx.md`.

use std::f64::consts::PI;
use std::str::FromStr;

use anyhow::Result;
use clap::Args;
use num_complex::Complex64;
use serde_json::{Value, json};

use crate::error::Error;
use crate::fractional::approx::{
    ApproxSpec, DEFAULT_BAND, MAX_BAND_RAD_S, MAX_ORDER, Method, Realization, Rule, ideal_response,
    realize,
};
use crate::lti::Discretization;

/// Arguments of `approx`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct ApproxArgs {
    /// oustaloup, refined-oustaloup, muir, cfe, pse, carlson or matsuda.
    #[arg(long)]
    pub method: String,
    /// Generating function for cfe/pse: euler, backward-euler, tustin, al-alaoui, adams.
    #[arg(long)]
    pub rule: Option<String>,
    /// Exponent of s, in (-2, 2) (negative integrates: -0.9 is s^-0.9).
    #[arg(long, value_parser = parse_alpha, allow_hyphen_values = true)]
    pub alpha: f64,
    /// Approximation order N (meaning per method: see docs/cli/approx.md).
    #[arg(long, value_parser = parse_order)]
    pub order: usize,
    /// Lower band edge ωb, rad/s (continuous methods), default 1e-3.
    #[arg(long, allow_hyphen_values = true)]
    pub wb: Option<f64>,
    /// Upper band edge ωh, rad/s (continuous methods), default 1e3.
    #[arg(long, allow_hyphen_values = true)]
    pub wh: Option<f64>,
    /// Sample period in seconds (default 1e-3).
    #[arg(long, conflicts_with = "continuous", allow_hyphen_values = true)]
    pub ts: Option<f64>,
    /// Keep a continuous method continuous (no discretization).
    #[arg(long)]
    pub continuous: bool,
    /// How continuous methods are discretized: tustin, tustin-prewarp, zoh, matched.
    #[arg(long, default_value = "tustin")]
    pub discretize: String,
    /// Prewarp frequency (rad/s) for tustin-prewarp; default min(√(ωb·ωh), π/(2·ts)).
    #[arg(long, allow_hyphen_values = true)]
    pub prewarp: Option<f64>,
    /// Frequencies in Hz at which to print the response and the ideal s^α.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub bode: Option<Vec<f64>>,
    /// Print JSON (the only format; accepted for explicitness).
    #[arg(long)]
    pub json: bool,
}

fn parse_alpha(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(a) if a.is_finite() && a.abs() < 2.0 => Ok(a),
        _ => Err("allowed a finite number in (-2, 2)".into()),
    }
}

fn parse_order(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=MAX_ORDER).contains(&n) => Ok(n),
        _ => Err(format!("allowed an integer in [1, {MAX_ORDER}]")),
    }
}

/// Turns the arguments into a spec and a sample period (None = continuous), validating all.
pub fn spec_from_args(a: &ApproxArgs) -> Result<(ApproxSpec, Option<f64>), Error> {
    let method = Method::from_str(&a.method)?;
    let rule = a.rule.as_deref().map(Rule::from_str).transpose()?;
    if rule.is_some() && !matches!(method, Method::Cfe | Method::Pse) {
        return Err(Error::param(
            "--rule",
            a.rule.as_deref().unwrap_or(""),
            format!("nothing: only cfe and pse take a rule, not {method}"),
        ));
    }
    let ts = if a.continuous {
        if !method.is_continuous() {
            return Err(Error::param(
                "--continuous",
                "given",
                format!(
                    "only with a continuous method (oustaloup, refined-oustaloup, carlson, matsuda), not the discrete {method}"
                ),
            ));
        }
        None
    } else {
        let ts = a.ts.unwrap_or(1e-3);
        if !(ts.is_finite() && ts > 0.0) {
            return Err(Error::param("--ts", ts, "a finite sample period > 0 s"));
        }
        Some(ts)
    };
    let (wb, wh) = (
        a.wb.unwrap_or(DEFAULT_BAND.0),
        a.wh.unwrap_or(DEFAULT_BAND.1),
    );
    if method.is_continuous() {
        if !(wb.is_finite() && wb > 0.0) {
            return Err(Error::param("--wb", wb, "a finite frequency > 0 rad/s"));
        }
        if !(wh.is_finite() && wh > wb) {
            return Err(Error::param(
                "--wh",
                wh,
                format!("a finite frequency above --wb = {wb} rad/s"),
            ));
        }
    } else if a.wb.is_some() || a.wh.is_some() {
        return Err(Error::param(
            "--wb/--wh",
            "given",
            format!("only with a band-limited continuous method, not {method}"),
        ));
    }
    let discretization = match a.discretize.as_str() {
        "tustin" => Discretization::Tustin,
        "tustin-prewarp" => {
            let ts = ts.unwrap_or(1e-3);
            let w = a
                .prewarp
                .unwrap_or_else(|| (wb * wh).sqrt().min(PI / (2.0 * ts)));
            if !(w.is_finite() && w > 0.0 && w < PI / ts) {
                return Err(Error::param(
                    "--prewarp",
                    w,
                    format!("a frequency in (0, {:.6}) rad/s (below Nyquist)", PI / ts),
                ));
            }
            Discretization::TustinPrewarp { w }
        }
        "zoh" => Discretization::Zoh,
        "matched" => Discretization::Matched,
        other => {
            return Err(Error::param(
                "--discretize",
                other,
                "one of tustin, tustin-prewarp, zoh, matched",
            ));
        }
    };
    // Tustin maps the whole s-plane band into the unit circle (a band up to or beyond Nyquist,
    // such as the thesis's 0.01–500 Hz at 1 kHz, is compressed, not lost); ZOH and matched map
    // each factor by z = e^{sT}, which cannot represent a band beyond Nyquist.
    if let (Some(ts), true) = (ts, method.is_continuous())
        && matches!(
            discretization,
            Discretization::Zoh | Discretization::Matched
        )
        && wh > PI / ts * (1.0 + 1e-12)
    {
        return Err(Error::param(
            "--wh",
            wh,
            format!(
                "at most the Nyquist frequency π/ts = {:.6} rad/s with --discretize {} \
                 (tustin and tustin-prewarp take any band)",
                PI / ts,
                a.discretize
            ),
        ));
    }
    if a.prewarp.is_some() && a.discretize != "tustin-prewarp" {
        return Err(Error::param(
            "--prewarp",
            "given",
            "only with --discretize tustin-prewarp",
        ));
    }
    let spec = ApproxSpec {
        method,
        alpha: a.alpha,
        order: a.order,
        rule,
        band: method.is_continuous().then_some((wb, wh)),
        discretization,
    };
    Ok((spec, ts))
}

fn pair(z: &Complex64) -> Value {
    json!([z.re, z.im])
}

/// The JSON object for a realization (and its Bode points at `bode_hz`).
pub fn to_json(spec: &ApproxSpec, ts: Option<f64>, r: &Realization, bode_hz: &[f64]) -> Value {
    let (num, den) = r.zpk.to_tf();
    let bode: Vec<Value> = bode_hz
        .iter()
        .map(|&f| {
            let h = r.zpk.freq_response(2.0 * PI * f);
            json!({"f_hz": f, "mag_db": 20.0 * h.norm().log10(), "phase_deg": h.arg().to_degrees()})
        })
        .collect();
    let ideal: Vec<Value> = bode_hz
        .iter()
        .map(|&f| {
            let h = ideal_response(spec.alpha, 2.0 * PI * f);
            json!({"f_hz": f, "mag_db": 20.0 * h.norm().log10(), "phase_deg": spec.alpha * 90.0})
        })
        .collect();
    let mut out = json!({
        "method": spec.method.name(),
        "alpha": spec.alpha,
        "order": spec.order,
        "ts": ts,
        "domain": if ts.is_some() { "z" } else { "s" },
        "num": num,
        "den": den,
        "zeros": r.zpk.zeros.iter().map(pair).collect::<Vec<_>>(),
        "poles": r.zpk.poles.iter().map(pair).collect::<Vec<_>>(),
        "gain": r.zpk.gain,
        "sos": r.sos.sections,
        "stable": r.zpk.is_stable(),
        "minimum_phase": r.zpk.is_minimum_phase(),
        "proper": r.zpk.relative_degree() >= 0,
    });
    if let Some(rule) = spec.effective_rule() {
        out["rule"] = json!(rule.name());
    }
    if spec.method.is_continuous() {
        let (wb, wh) = spec.effective_band();
        out["band_rad_s"] = json!([wb, wh]);
        if ts.is_some() {
            out["discretize"] = json!(spec.discretization.name());
            if let Discretization::TustinPrewarp { w } = spec.discretization {
                out["prewarp_rad_s"] = json!(w);
            }
        }
    }
    if !bode_hz.is_empty() {
        out["bode"] = json!(bode);
        out["ideal"] = json!(ideal);
    }
    out
}

/// Runs `approx`.
pub fn run(a: &ApproxArgs) -> Result<()> {
    let (spec, ts) = spec_from_args(a)?;
    let bode = a.bode.clone().unwrap_or_default();
    // Continuous: within the band edges a realization takes (beyond, s^α and the products
    // of the roots leave f64: the points came out as null).
    let f_max = ts.map_or(MAX_BAND_RAD_S / std::f64::consts::TAU, |ts| 0.5 / ts);
    if let Some(f) = bode
        .iter()
        .find(|f| !(f.is_finite() && **f > 0.0 && **f <= f_max))
    {
        return Err(Error::param(
            "--bode",
            crate::error::Num(*f),
            format!(
                "frequencies in Hz in (0, {}] (up to Nyquist for a discrete realization)",
                crate::error::Num(f_max)
            ),
        )
        .into());
    }
    let r = realize(&spec, ts)?;
    println!("{}", to_json(&spec, ts, &r, &bode));
    Ok(())
}
