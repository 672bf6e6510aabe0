//! The tables of docs/sim-report.md, recomputed: each row the report prints is run again through
//! `gimbal-bench sim --json` (seed 1, the runs `gimbal-bench report` makes through the library)
//! and every figure compared with the report's printed digits. The report is read, not copied,
//! so a simulator change that moves a figure fails here until the report is regenerated; and a
//! report edited by hand fails too.
//!
//! About 560 s of simulated time over 56 runs, split by table so the runs share the cores.

use std::path::{Path, PathBuf};

use gimbal_bench::analysis::stabilization_accuracy;
use serde_json::Value;

use crate::support::run_bin;

fn report() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/sim-report.md")).unwrap()
}

/// The rows (cells, trimmed) of the first table after the line that starts with `heading`.
fn table(doc: &str, heading: &str) -> Vec<Vec<String>> {
    let mut lines = doc.lines().skip_while(|l| !l.starts_with(heading));
    assert!(
        lines.next().is_some(),
        "docs/sim-report.md has no '{heading}'"
    );
    lines
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2) // header and separator
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

/// The SPEC the report gives for `axis` under the controller named like "table 6.1 FOC" (or
/// "FOC"/"IOC" with `tables` naming the pair, e.g. "7.4/7.5").
fn spec(doc: &str, axis: &str, kind: &str, tables: &str) -> String {
    let rows = table(doc, "The controllers");
    let row = rows
        .iter()
        .find(|r| r[0].contains(kind) && r[0].contains(tables))
        .unwrap_or_else(|| panic!("no controller row for {kind} {tables}"));
    let col = if axis == "traverse" { 1 } else { 2 };
    row[col].trim_matches('`').to_string()
}

/// The controller pair of a row label such as "table 6.1 FOC".
fn label_spec(doc: &str, axis: &str, label: &str) -> String {
    let mut words = label.split_whitespace().skip(1);
    let (table_no, kind) = (words.next().unwrap(), words.next().unwrap());
    let pair = ["6.1/6.2", "7.4/7.5"]
        .into_iter()
        .find(|p| p.contains(table_no))
        .unwrap();
    spec(doc, axis, kind, pair)
}

/// One `sim --json` run (seed 1, CSV into `dir`); returns its JSON and the CSV's path.
fn sim(dir: &Path, name: &str, args: &[&str]) -> (Value, PathBuf) {
    let out = dir.join(format!("{name}.csv"));
    let mut all = vec!["sim"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--seed", "1", "--json", "--out", out.to_str().unwrap()]);
    let (code, stdout, stderr) = run_bin(&all);
    assert_eq!(code, 0, "sim {args:?}: {stderr}");
    (serde_json::from_str(&stdout).unwrap(), out)
}

/// The CSV's gyro column (rad/s).
fn gyro_rad_s(csv: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "gyro_rate [deg/s]")
        .unwrap();
    lines
        .map(|l| {
            l.split(',')
                .nth(col)
                .unwrap()
                .parse::<f64>()
                .unwrap()
                .to_radians()
        })
        .collect()
}

/// `x` printed with the decimals (or exponent format) of the report's figure `doc`.
fn like(doc: &str, x: f64) -> String {
    if let Some((mantissa, _)) = doc.split_once('e') {
        let d = mantissa.split('.').nth(1).map_or(0, str::len);
        // Rust prints e-5 where the report (Python) prints e-05.
        let s = format!("{x:.d$e}");
        let (m, e) = s.split_once('e').unwrap();
        let (sign, digits) = e.strip_prefix('-').map_or(("+", e), |d| ("-", d));
        return format!("{m}e{sign}{digits:0>2}");
    }
    let d = doc.split('.').nth(1).map_or(0, str::len);
    format!("{x:.d$}")
}

/// Collects mismatches so one failure lists every figure that moved, and the table's rows as
/// they should read (a cell is found by identity: the `doc` text handed in is a slice of it).
struct Check<'a> {
    rows: &'a [Vec<String>],
    moved: Vec<String>,
    fixes: Vec<(usize, usize, usize, String)>,
}

impl<'a> Check<'a> {
    fn new(rows: &'a [Vec<String>]) -> Self {
        Self {
            rows,
            moved: Vec::new(),
            fixes: Vec::new(),
        }
    }

    fn figure(&mut self, row: &str, what: &str, doc: &str, x: f64) {
        let got = like(doc, x);
        if got != doc {
            self.moved.push(format!(
                "{row}: {what} is {got} ({x}), the report says {doc}"
            ));
            self.fix(doc, got);
        }
    }

    fn text(&mut self, row: &str, what: &str, doc: &str, got: &str) {
        if got != doc {
            self.moved
                .push(format!("{row}: {what} is '{got}', the report says '{doc}'"));
            self.fix(doc, got.to_string());
        }
    }

    fn fix(&mut self, doc: &str, got: String) {
        for (i, r) in self.rows.iter().enumerate() {
            for (j, c) in r.iter().enumerate() {
                if c.as_ptr() == doc.as_ptr() {
                    self.fixes.push((i, j, doc.len(), got));
                    return;
                }
            }
        }
    }

    fn done(self, rows: usize) {
        assert!(rows > 0, "no rows read from the report");
        let mut fixed: Vec<Vec<String>> = self.rows.to_vec();
        for (i, j, len, got) in &self.fixes {
            fixed[*i][*j] = format!("{got}{}", &self.rows[*i][*j][*len..]);
        }
        let mut lines: Vec<usize> = self.fixes.iter().map(|f| f.0).collect();
        lines.dedup();
        let table: Vec<String> = lines
            .iter()
            .map(|&i| format!("| {} |", fixed[i].join(" | ")))
            .collect();
        assert!(
            self.moved.is_empty(),
            "docs/sim-report.md disagrees with the simulator (regenerate it):\n{}\n\nthe rows as \
             they should read:\n{}",
            self.moved.join("\n"),
            table.join("\n")
        );
    }
}

fn step_table(heading: &str, duration: Option<&str>) {
    let doc = report();
    let rows = table(&doc, heading);
    assert_eq!(rows.len(), 8, "{heading}");
    let dir = tempfile::tempdir().unwrap();
    let mut check = Check::new(&rows);
    for (i, r) in rows.iter().enumerate() {
        let (axis, label) = (r[0].as_str(), r[1].as_str());
        let spec = label_spec(&doc, axis, label);
        let mut args = vec!["--axis", axis, "--scenario", "step", "--step", "10"];
        if let Some(d) = duration {
            args.extend_from_slice(&["--duration", d]);
        }
        args.extend_from_slice(&["--controller", &spec]);
        let (json, _) = sim(dir.path(), &format!("step{i}"), &args);
        let step = &json["step"];
        let m = &step["metrics"];
        let row = format!("{axis} {label}");
        let stable = if step["stable"].as_bool().unwrap() {
            "yes"
        } else {
            "no"
        };
        check.text(
            &row,
            "stable",
            r[2].split_whitespace().next().unwrap(),
            stable,
        );
        check.figure(
            &row,
            "overshoot",
            &r[3],
            m["overshoot_pct"].as_f64().unwrap(),
        );
        for (cell, key) in [(&r[4], "rise_time_s"), (&r[5], "settling_time_s")] {
            match m[key].as_f64() {
                Some(s) => check.figure(&row, key, cell, s * 1e3),
                None => check.text(&row, key, cell, "not settled"),
            }
        }
        match m["steady_state_value"].as_f64() {
            Some(v) => check.figure(&row, "final", &r[6], v.to_degrees()),
            None => check.text(&row, "final", &r[6], "n/a"),
        }
        check.figure(
            &row,
            "ITSE",
            &r[7],
            step["indexes"]["itse"].as_f64().unwrap(),
        );
    }
    check.done(rows.len());
}

#[test]
fn speed_step_default_record() {
    step_table("Default record", None);
}

#[test]
fn speed_step_long_record() {
    step_table("Long record", Some("6"));
}

#[test]
fn stabilization_under_the_table_7_6_base_motion() {
    let doc = report();
    let rows = table(&doc, "`--scenario stewart`");
    assert_eq!(rows.len(), 4);
    let dir = tempfile::tempdir().unwrap();
    let mut check = Check::new(&rows);
    for (i, r) in rows.iter().enumerate() {
        let (given, axis) = (r[0].as_str(), r[1].as_str());
        let preset = given.split_whitespace().next().unwrap(); // "yaw only" → yaw, "all" → all
        for (kind, cell) in [("FOC", &r[2]), ("IOC", &r[3])] {
            let spec = spec(&doc, axis, kind, "7.4/7.5");
            let args = [
                "--axis",
                axis,
                "--scenario",
                "stewart",
                "--stewart",
                preset,
                "--controller",
                &spec,
            ];
            let (json, _) = sim(dir.path(), &format!("stab{i}{kind}"), &args);
            let mrad = json["stabilization_mrad"].as_f64().unwrap();
            check.figure(&format!("{given} {axis} {kind}"), "accuracy", cell, mrad);
        }
    }
    check.done(rows.len());
}

#[test]
fn disturbance_rejection_tables_6_3_and_6_4() {
    let doc = report();
    let rows = table(&doc, "`--scenario disturbance`");
    assert_eq!(rows.len(), 10);
    let dir = tempfile::tempdir().unwrap();
    let mut check = Check::new(&rows);
    for (i, r) in rows.iter().enumerate() {
        let (axis, f) = (r[0].as_str(), r[1].as_str());
        let row = format!("{axis} {f} Hz");
        let disturbance = format!("freq={f},amplitude=1");
        let mut whole = [0.0; 2];
        for (k, kind) in ["FOC", "IOC"].into_iter().enumerate() {
            let spec = spec(&doc, axis, kind, "6.1/6.2");
            let args = [
                "--axis",
                axis,
                "--scenario",
                "disturbance",
                "--disturbance",
                &disturbance,
                "--controller",
                &spec,
            ];
            let (json, csv) = sim(dir.path(), &format!("dist{i}{kind}"), &args);
            whole[k] = json["stabilization_mrad"].as_f64().unwrap();
            check.figure(&row, &format!("{kind} whole"), &r[2 + k], whole[k]);
            // The same accuracy without the first second (the engagement transient).
            let gyro = gyro_rad_s(&csv);
            let steady = stabilization_accuracy(1e-3, &gyro[1000..])
                .unwrap()
                .sigma_mrad;
            check.figure(&row, &format!("{kind} after 1 s"), &r[5 + k], steady);
        }
        check.figure(&row, "FOC/IOC", &r[4], whole[0] / whole[1]);
        let (thesis_foc, thesis_ioc): (f64, f64) = (r[7].parse().unwrap(), r[8].parse().unwrap());
        check.figure(&row, "thesis FOC/IOC", &r[9], thesis_foc / thesis_ioc);
        check.figure(
            &row,
            "implied amplitude",
            &r[10],
            thesis_foc / whole[0] * 1e3,
        );
    }
    check.done(rows.len());
}

/// The sensitivity table of section 2: the noise floor (`--stewart roll`), the cable coupling
/// off and friction on (model files edited from the shipped ones, as `report` edits its models).
#[test]
fn stabilization_sensitivity_runs() {
    let doc = report();
    let rows = table(&doc, "Sensitivity runs");
    assert_eq!(rows.len(), 3);
    let dir = tempfile::tempdir().unwrap();
    let variant = |axis: &str, name: &str, edit: &dyn Fn(&mut Value)| {
        let path = format!("{}/assets/models/{axis}.json", env!("CARGO_MANIFEST_DIR"));
        let mut m: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        edit(&mut m);
        let out = dir.path().join(format!("{axis}_{name}.json"));
        std::fs::write(&out, serde_json::to_string(&m).unwrap()).unwrap();
        out.to_str().unwrap().to_string()
    };
    let mut check = Check::new(&rows);
    let cols = [
        ("traverse", "FOC"),
        ("traverse", "IOC"),
        ("elevation", "FOC"),
        ("elevation", "IOC"),
    ];
    for (i, r) in rows.iter().enumerate() {
        for (k, (axis, kind)) in cols.into_iter().enumerate() {
            let spec = spec(&doc, axis, kind, "7.4/7.5");
            let mut args: Vec<String> = [
                "--axis",
                axis,
                "--scenario",
                "stewart",
                "--controller",
                &spec,
            ]
            .map(String::from)
            .to_vec();
            if r[0].contains("--stewart roll") {
                args.extend(["--stewart".into(), "roll".into()]);
            } else if r[0].contains("base_coupling.enabled = false") {
                let m = variant(axis, "nocable", &|m| {
                    m["base_coupling"]["enabled"] = false.into()
                });
                args.extend(["--model".into(), m]);
            } else if r[0].contains("friction.enabled = true") {
                let m = variant(axis, "friction", &|m| {
                    m["friction"]["enabled"] = true.into()
                });
                args.extend(["--model".into(), m]);
            } else {
                panic!("unknown sensitivity run '{}'", r[0]);
            }
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let (json, _) = sim(dir.path(), &format!("sens{i}{k}"), &args);
            let mrad = json["stabilization_mrad"].as_f64().unwrap();
            check.figure(
                &format!("{} {axis} {kind}", r[0]),
                "accuracy",
                &r[1 + k],
                mrad,
            );
        }
    }
    check.done(rows.len());
}
