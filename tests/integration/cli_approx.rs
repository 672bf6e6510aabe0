//! `gimbal-bench approx`, run as a binary: the JSON carries the documented keys and reproduces
//! the thesis's eq 5.2; every bad input exits non-zero with one stderr line naming the argument.

use serde_json::Value;

fn run(args: &[&str]) -> (i32, String, String) {
    crate::support::run_bin(&[&["approx"], args].concat())
}

fn coeffs(v: &Value, key: &str) -> Vec<f64> {
    v[key]
        .as_array()
        .unwrap_or_else(|| panic!("no {key}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// The thesis's band 0.01–500 Hz reaches Nyquist at 1 ms, and a wider one passes it: with
/// Tustin both are taken, realized stable and accurate in band; with ZOH the wider one is not.
#[test]
fn tustin_takes_a_band_up_to_and_beyond_nyquist() {
    for wh_hz in [500.0, 5000.0] {
        let wb = (2.0 * std::f64::consts::PI * 0.01).to_string();
        let wh = (2.0 * std::f64::consts::PI * wh_hz).to_string();
        let args = [
            "--method",
            "oustaloup",
            "--alpha",
            "-0.9",
            "--order",
            "6",
            "--wb",
            &wb,
            "--wh",
            &wh,
            "--ts",
            "0.001",
            "--bode",
            "0.1,1,10",
            "--json",
        ];
        let (code, out, err) = run(&args);
        assert_eq!(code, 0, "ωh = {wh_hz} Hz: {err}");
        let v: Value = serde_json::from_str(out.trim()).unwrap();
        for p in v["poles"].as_array().unwrap() {
            let (re, im) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            assert!(
                re.hypot(im) < 1.0,
                "pole {re}+{im}j outside the unit circle"
            );
        }
        for (got, want) in v["bode"]
            .as_array()
            .unwrap()
            .iter()
            .zip(v["ideal"].as_array().unwrap())
        {
            let e = (got["mag_db"].as_f64().unwrap() - want["mag_db"].as_f64().unwrap()).abs();
            assert!(
                e < 0.3,
                "ωh = {wh_hz} Hz, {} Hz: {e} dB off s^-0.9",
                got["f_hz"]
            );
        }
    }
    let wide = (2.0 * std::f64::consts::PI * 5000.0).to_string();
    let (code, _, err) = run(&[
        "--method",
        "oustaloup",
        "--alpha",
        "-0.9",
        "--order",
        "6",
        "--wh",
        &wide,
        "--ts",
        "0.001",
        "--discretize",
        "matched",
        "--json",
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--wh") && err.contains("Nyquist") && err.contains("matched"),
        "{err}"
    );
}

#[test]
fn eq_5_2_from_the_command_line() {
    let (code, out, err) = run(&[
        "--method",
        "oustaloup",
        "--alpha",
        "-1",
        "--order",
        "2",
        "--wb",
        "1e-3",
        "--wh",
        "1e3",
        "--ts",
        "0.001",
        "--discretize",
        "tustin",
        "--bode",
        "0.1,1,10",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    let printed_num = [0.0015, -0.006402, 0.01067, -0.008608, 0.003304, -0.0004674];
    let half_num = [5e-5, 5e-7, 5e-6, 5e-7, 5e-7, 5e-8];
    let printed_den = [1.0, -4.935, 9.739, -9.608, 4.739, -0.9349];
    let half_den = [0.0, 5e-4, 5e-4, 5e-4, 5e-4, 5e-5];
    for (k, (x, p)) in coeffs(&v, "num").iter().zip(printed_num).enumerate() {
        assert!(
            (x - p).abs() <= half_num[k] * 1.000001,
            "num[{k}] = {x} vs {p}"
        );
    }
    let den = coeffs(&v, "den");
    assert_eq!(den[0], 1.0);
    for (k, (x, p)) in den.iter().zip(printed_den).enumerate() {
        assert!(
            (x - p).abs() <= half_den[k] * 1.000001 + 1e-15,
            "den[{k}] = {x} vs {p}"
        );
    }
    for key in [
        "zeros",
        "poles",
        "gain",
        "sos",
        "stable",
        "minimum_phase",
        "method",
        "alpha",
        "order",
        "ts",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["zeros"].as_array().unwrap().len(), 5);
    assert_eq!(v["sos"][0].as_array().unwrap().len(), 6);
    assert_eq!(v["stable"], Value::Bool(true));
    // Bode of the realization and of the ideal 1/s at the same frequencies.
    let bode = v["bode"].as_array().unwrap();
    let ideal = v["ideal"].as_array().unwrap();
    assert_eq!(bode.len(), 3);
    assert_eq!(ideal.len(), 3);
    // Ideal 1/s at 1 Hz: −20 log10(2π) dB, −90°.
    let m = ideal[1]["mag_db"].as_f64().unwrap();
    assert!((m + 20.0 * (2.0 * std::f64::consts::PI).log10()).abs() < 1e-9);
    assert!((ideal[1]["phase_deg"].as_f64().unwrap() + 90.0).abs() < 1e-12);
    // ORA at 1 Hz (in band) is within 1.5 dB of the ideal.
    let got = bode[1]["mag_db"].as_f64().unwrap();
    assert!((got - m).abs() < 1.5, "{got} vs {m}");
}

#[test]
fn negative_alpha_parses_both_ways_and_continuous_works() {
    for a in [vec!["--alpha", "-0.9"], vec!["--alpha=-0.9"]] {
        let mut args = vec!["--method", "muir", "--order", "5", "--json"];
        args.extend(a);
        let (code, out, err) = run(&args);
        assert_eq!(code, 0, "{err}");
        let v: Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(v["alpha"].as_f64(), Some(-0.9));
        assert_eq!(v["ts"].as_f64(), Some(1e-3));
    }
    let (code, out, err) = run(&[
        "--method",
        "matsuda",
        "--alpha",
        "0.5",
        "--order",
        "4",
        "--continuous",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert!(v["ts"].is_null());
    assert_eq!(coeffs(&v, "den").len(), 5);
    // CFE with a rule, and the default prewarp of tustin-prewarp is reported.
    let (code, out, _) = run(&[
        "--method",
        "cfe",
        "--rule",
        "al-alaoui",
        "--alpha",
        "0.5",
        "--order",
        "4",
        "--json",
    ]);
    assert_eq!(code, 0);
    assert!(out.contains("\"rule\":\"al-alaoui\""));
    let (code, out, _) = run(&[
        "--method",
        "oustaloup",
        "--alpha",
        "0.5",
        "--order",
        "4",
        "--discretize",
        "tustin-prewarp",
        "--json",
    ]);
    assert_eq!(code, 0);
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["prewarp_rad_s"].as_f64(), Some(1.0)); // √(1e-3·1e3)
}

#[test]
fn bad_input_gives_one_line_naming_the_argument() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["--method", "foo", "--alpha", "0.5", "--order", "3"],
            "method",
        ),
        (
            &["--method", "muir", "--alpha", "2.5", "--order", "3"],
            "alpha",
        ),
        (
            &["--method", "muir", "--alpha", "-2", "--order", "3"],
            "alpha",
        ),
        (
            &["--method", "muir", "--alpha", "NaN", "--order", "3"],
            "alpha",
        ),
        (
            &["--method", "muir", "--alpha", "0.5", "--order", "0"],
            "order",
        ),
        (
            &[
                "--method",
                "oustaloup",
                "--alpha",
                "0.5",
                "--order",
                "3",
                "--wb",
                "10",
                "--wh",
                "1",
            ],
            "wh",
        ),
        (
            &[
                "--method",
                "oustaloup",
                "--alpha",
                "0.5",
                "--order",
                "3",
                "--wh",
                "5000",
                "--discretize",
                "zoh",
            ],
            "wh",
        ),
        (
            &[
                "--method",
                "oustaloup",
                "--alpha",
                "0.5",
                "--order",
                "3",
                "--wb",
                "NaN",
            ],
            "wb",
        ),
        (
            &[
                "--method",
                "muir",
                "--alpha",
                "0.5",
                "--order",
                "3",
                "--continuous",
            ],
            "continuous",
        ),
        (
            &[
                "--method", "muir", "--alpha", "0.5", "--order", "3", "--rule", "tustin",
            ],
            "rule",
        ),
        (
            &[
                "--method", "cfe", "--alpha", "0.5", "--order", "3", "--rule", "simpson",
            ],
            "rule",
        ),
        (
            &[
                "--method", "muir", "--alpha", "0.5", "--order", "3", "--ts", "0",
            ],
            "ts",
        ),
        (
            &[
                "--method",
                "oustaloup",
                "--alpha",
                "0.5",
                "--order",
                "3",
                "--discretize",
                "foh",
            ],
            "discretize",
        ),
        (
            &[
                "--method", "muir", "--alpha", "0.5", "--order", "3", "--bode", "600",
            ],
            "bode",
        ),
        (
            &["--method", "carlson", "--alpha", "0.4", "--order", "2"],
            "alpha",
        ),
    ];
    for (args, name) in cases {
        let (code, out, err) = run(args);
        assert_ne!(code, 0, "{args:?} succeeded: {out}");
        assert!(out.is_empty(), "{args:?} printed to stdout: {out}");
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{args:?}: stderr {err:?}");
        assert!(
            lines[0].contains(name),
            "{args:?}: {:?} does not name {name}",
            lines[0]
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
