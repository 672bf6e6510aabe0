//! The `mlf` and `fracdiff` subcommands, run as the built binary: output values against the
//! library and closed forms, and wrong input giving one line on stderr and a non-zero exit.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use gimbal_bench::fractional::differint::{Definition, differintegral};
use num_complex::Complex64;

fn run(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gimbal-bench"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary starts");
    // A command that fails on its arguments exits without reading stdin: ignore a broken pipe.
    let _ = child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes());
    child.wait_with_output().expect("binary finishes")
}

fn stdout_lines(out: &Output) -> Vec<String> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_owned)
        .collect()
}

/// Asserts a failed run: non-zero exit, nothing on stdout, one line on stderr containing `needle`.
fn assert_one_line_error(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "expected failure, stderr: {err}");
    assert_eq!(err.lines().count(), 1, "stderr should be one line: {err:?}");
    assert!(
        err.contains(needle),
        "stderr {err:?} should mention {needle:?}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        out.stdout.is_empty(),
        "stdout should be empty: {:?}",
        String::from_utf8_lossy(&out.stdout)
    );
}

fn parse_complex(s: &str) -> Complex64 {
    let body = s.strip_suffix('j').expect("complex output ends in j");
    let i = body
        .rfind(['+', '-'])
        .filter(|&i| i > 0 && !body[..i].ends_with('e'))
        .expect("sign");
    Complex64::new(body[..i].parse().unwrap(), body[i..].parse().unwrap())
}

#[test]
fn mlf_real_and_complex_values() {
    let out = run(&["mlf", "--alpha", "1", "-0.5", "1.5-2j", "3j", "2"], "");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines = stdout_lines(&out);
    assert_eq!(lines.len(), 4);
    // E_1(z) = e^z; real z prints a real, complex z prints re±imj, round-trip exact.
    assert_eq!(lines[0].parse::<f64>().unwrap(), (-0.5f64).exp());
    let z = parse_complex(&lines[1]);
    assert!(
        (z - Complex64::new(1.5, -2.0).exp()).norm() <= 1e-14 * z.norm(),
        "{z}"
    );
    let z = parse_complex(&lines[2]);
    assert!((z - Complex64::new(0.0, 3.0).exp()).norm() <= 1e-14, "{z}");
    assert_eq!(lines[3].parse::<f64>().unwrap(), 2f64.exp());
}

#[test]
fn mlf_beta_and_negative_arguments() {
    // E_{2,2}(−x²) = sin x / x; the negative argument needs no `--`.
    let out = run(&["mlf", "--alpha", "2", "--beta", "2", "-4", "-0.25"], "");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: Vec<f64> = stdout_lines(&out)
        .iter()
        .map(|l| l.parse().unwrap())
        .collect();
    for (g, x) in got.iter().zip([2.0f64, 0.5]) {
        assert!((g - x.sin() / x).abs() <= 1e-14, "{g} vs {}", x.sin() / x);
    }
    // A negative imaginary part is an argument too.
    let out = run(&["mlf", "--alpha", "0.5", "-2j"], "");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let z = parse_complex(&stdout_lines(&out)[0]);
    let want = gimbal_bench::fractional::special::mittag_leffler_complex(
        0.5,
        1.0,
        Complex64::new(0.0, -2.0),
    )
    .unwrap();
    assert!((z - want).norm() <= 1e-15 * want.norm());
}

#[test]
fn mlf_errors_are_one_line() {
    assert_one_line_error(&run(&["mlf", "--alpha", "0", "1"], ""), "alpha = 0");
    assert_one_line_error(&run(&["mlf", "--alpha", "-1", "1"], ""), "alpha = -1");
    assert_one_line_error(&run(&["mlf", "--alpha", "nan", "1"], ""), "alpha = NaN");
    assert_one_line_error(
        &run(&["mlf", "--alpha", "1", "--beta", "inf", "1"], ""),
        "beta = inf",
    );
    assert_one_line_error(&run(&["mlf", "--alpha", "1", "1+2"], ""), "z = '1+2'");
    assert_one_line_error(&run(&["mlf", "--alpha", "1", "nan"], ""), "z = 'nan'");
    assert_one_line_error(&run(&["mlf", "--alpha", "1"], ""), "missing argument Z");
    assert_one_line_error(&run(&["mlf", "1"], ""), "missing --alpha");
    assert_one_line_error(
        &run(&["mlf", "--alpha", "1", "1", "--beta", "2"], ""),
        "'--beta' must come before",
    );
    assert_one_line_error(&run(&["mlf", "--alpha", "1", "1000"], ""), "overflows");
}

fn parse_all(out: &Output) -> Vec<f64> {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout_lines(out)
        .iter()
        .map(|l| l.parse().unwrap())
        .collect()
}

#[test]
fn fracdiff_matches_the_library_for_each_definition() {
    let dt = 0.01;
    let samples: Vec<f64> = (0..300)
        .map(|i| (i as f64 * dt * 2.0).sin() + 0.3)
        .collect();
    let input: String = samples.iter().map(|x| format!("{x}\n")).collect();
    for (name, def) in [
        ("gl", Definition::GrunwaldLetnikov),
        ("rl", Definition::RiemannLiouville),
        ("caputo", Definition::Caputo),
    ] {
        for (order, memory) in [("-0.5", None), ("0.7", Some("0.5")), ("1.5", None)] {
            let mut args = vec![
                "fracdiff",
                "--order",
                order,
                "--dt",
                "0.01",
                "--definition",
                name,
            ];
            if let Some(m) = memory {
                args.extend(["--memory", m]);
            }
            let got = parse_all(&run(&args, &input));
            let q: f64 = order.parse().unwrap();
            let want =
                differintegral(&samples, dt, q, def, memory.map(|m| m.parse().unwrap())).unwrap();
            // Output is shortest round-trip: exactly the library's numbers.
            assert_eq!(got, want, "{name} order {order}");
        }
    }
}

#[test]
fn fracdiff_integer_orders_are_difference_and_sum() {
    let input = "1\n4\n9\n16\n";
    let d = parse_all(&run(&["fracdiff", "--order", "1", "--dt", "0.5"], input));
    assert_eq!(d, vec![2.0, 6.0, 10.0, 14.0]);
    let s = parse_all(&run(&["fracdiff", "--order=-1", "--dt", "0.5"], input));
    assert_eq!(s, vec![0.5, 2.5, 7.0, 15.0]);
}

#[test]
fn fracdiff_errors_are_one_line() {
    let ok = ["fracdiff", "--order", "0.5", "--dt", "0.001"];
    let out = run(&ok, "1\n2\n3.5\nabc\n5\n");
    assert_one_line_error(&out, "stdin line 4: expected a finite number, got 'abc'");
    assert_one_line_error(&run(&ok, "1\nNaN\n"), "stdin line 2");
    assert_one_line_error(
        &run(&ok, "1\n\n2\n"),
        "stdin line 2: expected a finite number, got ''",
    );
    assert_one_line_error(
        &run(&["fracdiff", "--order", "0.5", "--dt", "0"], "1\n"),
        "dt = 0",
    );
    assert_one_line_error(
        &run(&["fracdiff", "--order", "0.5", "--dt", "-1e-3"], "1\n"),
        "dt = -0.001",
    );
    assert_one_line_error(
        &run(&["fracdiff", "--order", "nan", "--dt", "1"], "1\n"),
        "order = NaN",
    );
    assert_one_line_error(
        &run(&["fracdiff", "--order", "11", "--dt", "1"], "1\n"),
        "[-10, 10]",
    );
    assert_one_line_error(
        &run(
            &["fracdiff", "--order", "0.5", "--dt", "1", "--memory", "0"],
            "1\n",
        ),
        "memory = 0",
    );
    assert_one_line_error(
        &run(
            &[
                "fracdiff",
                "--order",
                "0.5",
                "--dt",
                "1",
                "--definition",
                "xyz",
            ],
            "1\n",
        ),
        "definition = xyz",
    );
    assert_one_line_error(&run(&["fracdiff", "--dt", "1"], "1\n"), "missing --order");
    assert_one_line_error(&run(&["fracdiff", "--order", "1"], "1\n"), "missing --dt");
}
