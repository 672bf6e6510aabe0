//! `gimbal-bench sim`, run as a binary: the documented example works as written, `--json`
//! carries the documented keys per scenario, the CSV header names every signal with its unit,
//! and every bad input exits non-zero with one stderr line naming what is wrong.

use std::path::Path;

use gimbal_bench::plant::{Axis, AxisModel};
use serde_json::Value;

fn run(args: &[&str]) -> (i32, String, String) {
    crate::support::run_bin(&[&["sim"], args].concat())
}

/// Runs with `--json --out DIR/NAME.csv`; returns the JSON and the CSV text.
fn run_json(dir: &Path, name: &str, args: &[&str]) -> (Value, String) {
    let out = dir.join(format!("{name}.csv"));
    let mut all: Vec<&str> = args.to_vec();
    let out_s = out.to_str().unwrap().to_owned();
    all.extend(["--json", "--out", &out_s]);
    let (code, stdout, stderr) = run(&all);
    assert_eq!(code, 0, "{name}: {stderr}");
    let v: Value = serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    (v, std::fs::read_to_string(&out).unwrap())
}

#[test]
fn the_documented_controller_example_works_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let (v, csv) = run_json(
        dir.path(),
        "step",
        &[
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--controller",
            "fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5",
        ],
    );
    let step = &v["step"];
    assert_eq!(step["amplitude_deg_s"].as_f64(), Some(10.0));
    assert_eq!(step["stable"].as_bool(), Some(true));
    // docs/cli/sim.md prints this run's output ("Examples (real output)"): every metric and
    // index must be what it shows (the run is deterministic; 1e-9 leaves room for rounding
    // only), and the documented figures of docs/sim-report.md's table 6.1 FOC row follow.
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/cli/sim.md")).unwrap();
    let line = doc
        .lines()
        .find(|l| l.starts_with("{\"real_time_factor\"") && l.contains("\"step\""))
        .expect("docs/cli/sim.md shows the step example's JSON");
    let documented: Value = serde_json::from_str(line).unwrap();
    let mut compared = 0;
    for group in ["metrics", "indexes"] {
        for (key, want) in documented["step"][group].as_object().unwrap() {
            let got = &step[group][key];
            match (want.as_f64(), got.as_f64()) {
                (Some(w), Some(g)) => assert!(
                    (g - w).abs() <= 1e-9 * w.abs().max(1e-12),
                    "{group}.{key}: {g}, docs/cli/sim.md shows {w}"
                ),
                _ => assert_eq!(got, want, "{group}.{key}"),
            }
            compared += 1;
        }
    }
    assert!(
        compared >= 19,
        "only {compared} documented figures compared"
    );
    assert_eq!(step["stable"], documented["step"]["stable"]);
    assert!(v["real_time_factor"].as_f64().unwrap() > 0.0);
    // Default duration: the step at 0.1 s plus 1.5 s, one row per 1 ms tick.
    assert_eq!(csv.lines().count(), 1 + 1600);
    assert_eq!(v["simulated_s"].as_f64(), Some(1.6));
    // The example is the default traverse controller (table 6.1): same seed, same rows.
    let (_, csv_default) = run_json(
        dir.path(),
        "default",
        &["--axis", "traverse", "--scenario", "step"],
    );
    assert_eq!(csv, csv_default);
}

#[test]
fn json_keys_per_scenario_and_the_csv_header() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str], &str); 5] = [
        ("step", &["--scenario", "step", "--step", "5"], "step"),
        (
            "sweep",
            &[
                "--scenario",
                "sweep",
                "--sweep",
                "start=20,end=40,step=20,cycles=10,amplitude=1,settle=4",
            ],
            "frf",
        ),
        (
            "disturbance",
            &[
                "--scenario",
                "disturbance",
                "--disturbance",
                "freq=20,amplitude=0.5",
                "--duration",
                "1",
            ],
            "stabilization_mrad",
        ),
        (
            "stewart",
            &[
                "--scenario",
                "stewart",
                "--stewart",
                "pitch",
                "--duration",
                "1",
            ],
            "stabilization_mrad",
        ),
        (
            "track",
            &["--scenario", "track", "--duration", "2"],
            "tracking_mrad",
        ),
    ];
    let keys = ["step", "frf", "stabilization_mrad", "tracking_mrad"];
    for (name, args, key) in cases {
        let mut all = vec!["--axis", "elevation"];
        all.extend_from_slice(args);
        let (v, csv) = run_json(dir.path(), name, &all);
        assert!(
            v["real_time_factor"].as_f64().is_some_and(|x| x > 0.0),
            "{name}: {v}"
        );
        for k in keys {
            assert_eq!(v.get(k).is_some(), k == key, "{name}: key {k} in {v}");
        }
        if key == "frf" {
            let frf = v["frf"].as_array().unwrap();
            let f: Vec<f64> = frf.iter().map(|p| p["f_hz"].as_f64().unwrap()).collect();
            assert_eq!(f, vec![20.0, 40.0]);
            for p in frf {
                assert!(p["mag_db"].as_f64().is_some() && p["phase_deg"].as_f64().is_some());
            }
        } else if key != "step" {
            assert!(
                v[key].as_f64().is_some_and(|x| x > 0.0 && x.is_finite()),
                "{v}"
            );
        }
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        assert_eq!(header.len(), 17, "{name}: {header:?}");
        assert_eq!(header[0], "time [s]");
        assert!(header.contains(&"gyro_rate [deg/s]") && header.contains(&"torque_command [Nm]"));
        for h in &header {
            let (n, u) = h
                .split_once(" [")
                .unwrap_or_else(|| panic!("no unit in '{h}'"));
            assert!(!n.is_empty() && u.ends_with(']') && u.len() > 1, "'{h}'");
        }
        for line in csv.lines().skip(1).take(5) {
            assert_eq!(line.split(',').count(), 17);
            assert!(line.split(',').all(|x| x.parse::<f64>().is_ok()), "{line}");
        }
    }
}

#[test]
fn bad_input_exits_non_zero_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let mut bad_model = AxisModel::default_for(Axis::Elevation);
    bad_model.inertia_kg_m2 = -0.0098;
    let model_path = dir.path().join("bad.json");
    std::fs::write(&model_path, bad_model.to_json_string()).unwrap();
    let model_s = model_path.to_str().unwrap().to_owned();
    let out = dir.path().join("x.csv");
    let out_s = out.to_str().unwrap().to_owned();
    let cases: [(&[&str], &str); 7] = [
        (
            &["--axis", "traverse", "--scenario", "stewart", "--step", "5"],
            "--step",
        ),
        (&["--axis", "azimuth", "--scenario", "step"], "azimuth"),
        (&["--axis", "traverse", "--scenario", "spin"], "spin"),
        (
            &[
                "--axis",
                "traverse",
                "--scenario",
                "step",
                "--controller",
                "fopid:kp=0.6,ki",
            ],
            "ki",
        ),
        (
            &[
                "--axis",
                "traverse",
                "--scenario",
                "step",
                "--controller",
                "fopid:kp=zero",
            ],
            "kp",
        ),
        (
            &[
                "--axis",
                "traverse",
                "--scenario",
                "step",
                "--duration",
                "-1",
            ],
            "duration",
        ),
        (
            &[
                "--axis",
                "elevation",
                "--scenario",
                "step",
                "--model",
                &model_s,
            ],
            "inertia_kg_m2",
        ),
    ];
    for (args, names) in cases {
        let mut all = args.to_vec();
        all.extend(["--out", &out_s]);
        let (code, stdout, stderr) = run(&all);
        assert_ne!(code, 0, "{args:?} succeeded");
        assert!(stdout.is_empty(), "{args:?}: stdout {stdout}");
        let lines: Vec<&str> = stderr.trim().lines().collect();
        assert_eq!(lines.len(), 1, "{args:?}: {stderr}");
        assert!(lines[0].contains(names), "{args:?}: '{}'", lines[0]);
        assert!(!out.exists(), "{args:?} wrote a file");
    }
}
