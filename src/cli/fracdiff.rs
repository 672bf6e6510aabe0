//! `gimbal-bench fracdiff`: the fractional differintegral of a sampled signal read from stdin,
//! one sample per line, written to stdout one value per line (see `docs/cli/fracdiff.md`).

use std::io::{BufRead, BufWriter, Read, Write};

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

/// Most samples read from stdin (80 MB of input values, as much again of output).
pub const MAX_SAMPLES: usize = 10_000_000;

/// Longest line of stdin, in bytes (a number is at most 25 characters): a longer one, such as
/// the single endless line of /dev/zero, is refused when the bound is passed.
pub const MAX_LINE_BYTES: usize = 256;

/// Most work accepted, N × min(N, M) multiply-adds for N samples and a memory of M samples
/// (about 10 s on one core): the full-memory differintegral is O(N²), so 10 million samples
/// without `--memory` would take hours. Without `--memory` that is at most 100 000 samples.
pub const MAX_WORK: f64 = 1e10;

/// Reads one finite number per line; the error names the line number and its content. At most
/// [`MAX_SAMPLES`] lines of at most [`MAX_LINE_BYTES`] bytes, and (with `memory` samples of
/// memory, `None` for the whole signal) no more samples than [`MAX_WORK`] allows: refused as
/// soon as a bound is passed, before anything is computed.
pub fn read_samples_bounded(
    mut input: impl BufRead,
    memory: Option<usize>,
    memory_text: &dyn Fn(usize) -> String,
) -> anyhow::Result<Vec<f64>> {
    let mut samples = Vec::new();
    let mut line = Vec::new();
    for i in 0.. {
        line.clear();
        let n = (&mut input)
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_until(b'\n', &mut line)
            .with_context(|| format!("reading stdin line {}", i + 1))?;
        if n == 0 {
            break;
        }
        if line.len() > MAX_LINE_BYTES && line.last() != Some(&b'\n') {
            bail!(
                "stdin line {}: longer than {MAX_LINE_BYTES} bytes: allowed one number per line",
                i + 1
            );
        }
        let text = String::from_utf8_lossy(&line);
        let text = text.trim();
        match text.parse::<f64>() {
            Ok(x) if x.is_finite() => samples.push(x),
            _ => bail!(
                "stdin line {}: expected a finite number, got '{}'",
                i + 1,
                crate::error::shown_value(text)
            ),
        }
        let count = samples.len();
        if count > MAX_SAMPLES {
            bail!("stdin: more than {MAX_SAMPLES} samples: allowed at most {MAX_SAMPLES}");
        }
        let window = memory.map_or(count, |m| m.min(count));
        if count as f64 * window as f64 > MAX_WORK {
            bail!("{}", memory_text(count));
        }
    }
    Ok(samples)
}

/// Reads one finite number per line, without the work bound ([`read_samples_bounded`]).
pub fn read_samples(input: impl BufRead) -> anyhow::Result<Vec<f64>> {
    read_samples_bounded(input, Some(1), &|_| String::new())
}

/// The message when `count` samples with `memory` (samples; `None`: the whole signal) pass
/// [`MAX_WORK`]: what the cost is and what fits.
fn over_work(count: usize, memory: Option<usize>, dt: f64) -> String {
    let full = MAX_WORK.sqrt() as usize;
    let fits = (MAX_WORK / count as f64).floor().max(1.0) as usize;
    let given = match memory {
        None => "none (the whole signal)".to_string(),
        Some(m) => format!("{} ({m} samples)", crate::error::Num(m as f64 * dt)),
    };
    format!(
        "invalid --memory = {given}: allowed, for more than {} samples, at most {} s ({fits} \
         samples at --dt {}): the work N × memory is bounded at 1e10 multiply-adds (about \
         10 s); the whole signal is the memory up to {full} samples",
        count - 1,
        crate::error::Num(fits as f64 * dt),
        crate::error::Num(dt),
    )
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
    let memory = crate::fractional::differint::memory_samples(args.memory, dt)?;
    let samples = read_samples_bounded(std::io::stdin().lock(), memory, &|n| {
        over_work(n, memory, dt)
    })?;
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
        assert_eq!(read_samples("1\n2".as_bytes()).unwrap(), vec![1.0, 2.0]);
    }

    #[test]
    fn endless_lines_and_quadratic_work_are_refused_before_computing() {
        // /dev/zero is one endless line: refused at the line bound, not read to the end.
        let zeros = std::io::BufReader::new(std::io::repeat(0));
        let e = read_samples(zeros).unwrap_err().to_string();
        assert_eq!(
            e,
            "stdin line 1: longer than 256 bytes: allowed one number per line"
        );
        // A NUL byte inside a line is shown escaped.
        let e = read_samples("1\n2\x003\n".as_bytes())
            .unwrap_err()
            .to_string();
        assert_eq!(e, "stdin line 2: expected a finite number, got '2\\03'");
        // Whole-signal memory: 100 000 samples are accepted, the 100 001st is refused.
        let text = "1\n".repeat(100_001);
        let e = read_samples_bounded(text.as_bytes(), None, &|n| over_work(n, None, 0.001))
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "invalid --memory = none (the whole signal): allowed, for more than 100000 samples, \
             at most 99.999 s (99999 samples at --dt 0.001): the work N × memory is bounded at \
             1e10 multiply-adds (about 10 s); the whole signal is the memory up to 100000 samples"
        );
        assert_eq!(
            read_samples_bounded("1\n".repeat(100_000).as_bytes(), None, &|_| String::new())
                .unwrap()
                .len(),
            100_000
        );
        // With a memory of 1000 samples ten times as many are fine.
        assert!(
            read_samples_bounded("1\n".repeat(1_000_000).as_bytes(), Some(1000), &|_| {
                String::new()
            })
            .is_ok()
        );
    }
}
