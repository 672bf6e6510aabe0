//! `gimbal-bench mlf`: the Mittag-Leffler function E_{α,β}(z) of real or complex arguments,
//! one value per line (see `docs/cli/mlf.md`).

use std::io::Write;

use anyhow::{Context, bail};
use clap::Args;
use num_complex::Complex64;

use crate::fractional::special::{ALPHA_MAX, mittag_leffler, mittag_leffler_complex};

/// Arguments of `mlf`.
#[derive(Debug, Clone, Args)]
// Hyphen values on the numeric options: clap's negative-number test rejects `-1e-3`.
#[command(allow_negative_numbers = true)]
pub struct MlfArgs {
    /// α > 0 (at most 16); required.
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: Option<f64>,
    /// β (|β| at most 64).
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub beta: f64,
    /// Arguments z: real (-0.5, 2e3) or complex written re+imj (1.5-2j, 3j, -j); after the options.
    // Hyphen values so that `-3j` is an argument, not a flag; `required` is checked in `run` so
    // that the one-line error can say what is missing.
    #[arg(allow_hyphen_values = true, value_parser = parse_argument, value_name = "Z")]
    pub z: Vec<Argument>,
}

/// One argument z as given: real numbers are evaluated and printed as reals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Argument {
    /// The value.
    pub z: Complex64,
    /// Whether it was written with an imaginary part.
    pub complex: bool,
}

const FORMS: &str = "finite real or complex numbers such as -0.5, 3j or 1.5-2j";

/// Parses `re`, `imj` or `re±imj` (also `j`, `-j`, `1+j`, exponents such as `1e-3-2.5e2j`).
pub fn parse_argument(text: &str) -> Result<Argument, String> {
    let bad = || format!("invalid z = '{text}': allowed {FORMS}");
    let s = text.trim();
    if s.starts_with("--") {
        // With hyphen values allowed, an option after the first Z lands here.
        return Err(format!(
            "options such as '{s}' must come before the arguments Z"
        ));
    }
    let finite = |x: f64| if x.is_finite() { Ok(x) } else { Err(bad()) };
    let Some(body) = s.strip_suffix(['j', 'J']) else {
        let x: f64 = s.parse().map_err(|_| bad())?;
        return Ok(Argument {
            z: Complex64::new(finite(x)?, 0.0),
            complex: false,
        });
    };
    // Split at the last sign that is neither leading nor an exponent's sign.
    let bytes = body.as_bytes();
    let split = (1..bytes.len())
        .rev()
        .find(|&i| (bytes[i] == b'+' || bytes[i] == b'-') && !matches!(bytes[i - 1], b'e' | b'E'));
    let (re_text, im_text) = match split {
        Some(i) => (&body[..i], &body[i..]),
        None => ("", body),
    };
    let re = if re_text.is_empty() {
        0.0
    } else {
        finite(re_text.parse().map_err(|_| bad())?)?
    };
    let im = match im_text {
        "" | "+" => 1.0,
        "-" => -1.0,
        t => finite(t.parse().map_err(|_| bad())?)?,
    };
    Ok(Argument {
        z: Complex64::new(re, im),
        complex: true,
    })
}

/// Formats a real so that it reads back to the same f64 (shortest round-trip), in plain
/// notation for moderate magnitudes and in exponent notation otherwise.
pub fn format_real(x: f64) -> String {
    crate::error::fmt_num(x)
}

/// Formats a complex number as `re+imj` / `re-imj`, each part round-trip exact.
pub fn format_complex(z: Complex64) -> String {
    let sign = if z.im.is_sign_negative() { '-' } else { '+' };
    format!("{}{sign}{}j", format_real(z.re), format_real(z.im.abs()))
}

/// Runs `mlf`: prints E_{α,β}(z) for each z, one per line.
pub fn run(args: MlfArgs) -> anyhow::Result<()> {
    let Some(alpha) = args.alpha else {
        bail!("missing --alpha: allowed a finite number in (0, {ALPHA_MAX}]");
    };
    if args.z.is_empty() {
        bail!("missing argument Z: give one or more of {FORMS}");
    }
    let mut lines = Vec::with_capacity(args.z.len());
    for arg in &args.z {
        let line = if arg.complex {
            format_complex(mittag_leffler_complex(alpha, args.beta, arg.z)?)
        } else {
            format_real(mittag_leffler(alpha, args.beta, arg.z.re)?)
        };
        lines.push(line);
    }
    let mut out = std::io::stdout().lock();
    for line in lines {
        writeln!(out, "{line}").context("writing to stdout")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_forms() {
        let c = |re, im| Argument {
            z: Complex64::new(re, im),
            complex: true,
        };
        assert_eq!(parse_argument("1.5-2j").unwrap(), c(1.5, -2.0));
        assert_eq!(parse_argument("3j").unwrap(), c(0.0, 3.0));
        assert_eq!(parse_argument("-j").unwrap(), c(0.0, -1.0));
        assert_eq!(parse_argument("1e-3+2.5e-2j").unwrap(), c(1e-3, 2.5e-2));
        assert_eq!(parse_argument("-2e+1-1E-1j").unwrap(), c(-20.0, -0.1));
        assert_eq!(
            parse_argument("-0.5").unwrap(),
            Argument {
                z: Complex64::new(-0.5, 0.0),
                complex: false
            }
        );
        for bad in ["", "abc", "1+2", "1+2jj", "nan", "1+infj", "j1", "1..2j"] {
            let e = parse_argument(bad).unwrap_err();
            assert!(e.contains(&format!("z = '{bad}'")), "{e}");
        }
    }

    #[test]
    fn formats_round_trip() {
        for x in [0.1 + 0.2, -1e-300, std::f64::consts::E, 1e20, -7.0] {
            assert_eq!(format_real(x).parse::<f64>().unwrap(), x);
        }
        assert_eq!(format_complex(Complex64::new(1.5, -2.0)), "1.5-2j");
        assert_eq!(format_complex(Complex64::new(-0.25, 3.0)), "-0.25+3j");
    }
}
