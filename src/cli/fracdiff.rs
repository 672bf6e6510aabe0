//! `gimbal-bench fracdiff`: the fractional differintegral of a sampled signal read from stdin,
//! one sample per line, written to stdout one value per line (see `docs/cli/fracdiff.md`).

use std::io::{BufRead, BufWriter, Write};

use anyhow::{Context, bail};
use clap::Args;

use crate::cli::mlf::format_real;
use crate::fractional::differint::{Definition, ORDER_MAX, differintegral};

/// Arguments of `fracdiff`.
#[derive(Debug, Clone, Args)]
// Hyphen values on the numeric options: clap's negative-number test rejects `-1e-3`.
#[command(allow_negative_numbers = true)]
pub struct FracdiffArgs {
    /// Order q, the exponent of s: q > 0 differentiates, q < 0 integrates (|q| at most 10); required.
    // Optional for clap so that a missing one gets a one-line error naming it (see `run`).
    #[arg(long, allow_hyphen_values = true)]
    pub order: Option<f64>,
    /// Sample step in seconds (> 0); required.
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// Definition: gl (Grünwald–Letnikov), rl (Riemann–Liouville) or caputo.
    #[arg(long, default_value = "gl", value_parser = parse_definition)]
    pub definition: Definition,
    /// Memory length in seconds (short-memory principle); the whole signal if omitted.
    #[arg(long, allow_hyphen_values = true)]
    pub memory: Option<f64>,
}

fn parse_definition(text: &str) -> Result<Definition, String> {
    text.parse().map_err(|e: crate::Error| e.to_string())
}

/// Reads one finite number per line; the error names the line number and its content.
pub fn read_samples(input: impl BufRead) -> anyhow::Result<Vec<f64>> {
    let mut samples = Vec::new();
    for (i, line) in input.lines().enumerate() {
        let line = line.with_context(|| format!("reading stdin line {}", i + 1))?;
        let text = line.trim();
        match text.parse::<f64>() {
            Ok(x) if x.is_finite() => samples.push(x),
            _ => bail!(
                "stdin line {}: expected a finite number, got '{}'",
                i + 1,
                text
            ),
        }
    }
    Ok(samples)
}

/// Runs `fracdiff`: checks the arguments before reading stdin, then prints the differintegral.
pub fn run(args: FracdiffArgs) -> anyhow::Result<()> {
    let Some(order) = args.order else {
        bail!("missing --order: allowed a finite number in [-{ORDER_MAX}, {ORDER_MAX}]");
    };
    let Some(dt) = args.dt else {
        bail!("missing --dt: allowed a finite number of seconds > 0");
    };
    // An empty signal checks order, dt and memory without waiting for input.
    differintegral(&[], dt, order, args.definition, args.memory)?;
    let samples = read_samples(std::io::stdin().lock())?;
    let out = differintegral(&samples, dt, order, args.definition, args.memory)?;
    let mut w = BufWriter::new(std::io::stdout().lock());
    for v in out {
        writeln!(w, "{}", format_real(v)).context("writing to stdout")?;
    }
    w.flush().context("writing to stdout")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_line_is_named() {
        let e = read_samples("1\n2.5\n x7 \n".as_bytes())
            .unwrap_err()
            .to_string();
        assert_eq!(e, "stdin line 3: expected a finite number, got 'x7'");
        assert!(
            read_samples("1\nNaN\n".as_bytes())
                .unwrap_err()
                .to_string()
                .contains("line 2")
        );
        assert_eq!(
            read_samples("1\r\n-2e-3\n".as_bytes()).unwrap(),
            vec![1.0, -2e-3]
        );
    }
}
