//! `record` and `export` refuse bad input with a non-zero exit and one stderr line naming the
//! argument, and never overwrite anything.

use std::path::Path;

use crate::support::{device_pty, run_bin as run};

/// Asserts a refusal: non-zero exit, nothing on stdout, one stderr line containing `needles`.
fn refused(args: &[&str], needles: &[&str]) -> String {
    let (code, out, err) = run(args);
    assert_ne!(code, 0, "{args:?} succeeded: {out}");
    assert!(out.is_empty(), "{args:?} printed {out}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: {err}");
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: `{}` lacks `{n}`", lines[0]);
    }
    lines[0].to_string()
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn record_refuses_bad_arguments_before_creating_anything() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let o = p(&out);
    refused(
        &[
            "record",
            "--port",
            "/dev/does-not-exist-7",
            "--duration",
            "1",
            "--out",
            o,
        ],
        &["--port", "/dev/does-not-exist-7", "does not exist"],
    );
    refused(
        &[
            "record",
            "--sim",
            "--baud",
            "12345",
            "--duration",
            "1",
            "--out",
            o,
        ],
        &["--baud", "12345", "allowed one of"],
    );
    for n in ["0", "1001", "x"] {
        refused(
            &[
                "record",
                "--sim",
                "--divider",
                n,
                "--duration",
                "1",
                "--out",
                o,
            ],
            &["--divider", n, "[1, 1000]"],
        );
    }
    // A channel that does not fit the line names the way out.
    refused(
        &[
            "record",
            "--sim",
            "--baud",
            "115200",
            "--duration",
            "1",
            "--out",
            o,
        ],
        &["--signals", "over budget", "--divider N"],
    );
    for d in ["0", "-1", "nan", "inf"] {
        refused(
            &["record", "--sim", &format!("--duration={d}"), "--out", o],
            &["--duration"],
        );
    }
    refused(
        &[
            "record",
            "--sim",
            "--signals",
            "traverse.gyro_rate,traverse.bogus",
            "--duration",
            "1",
            "--out",
            o,
        ],
        &["--signals", "traverse.bogus"],
    );
    refused(
        &[
            "record",
            "--sim",
            "--signals",
            "traverse.gyro_rate,traverse.gyro_rate",
            "--duration",
            "1",
            "--out",
            o,
        ],
        &["--signals", "at most once"],
    );
    let all: Vec<&str> = gimbal_bench::link::SIGNALS.iter().map(|s| s.name).collect();
    refused(
        &[
            "record",
            "--sim",
            "--signals",
            &all.join(","),
            "--duration",
            "1",
            "--out",
            o,
        ],
        &[
            "--signals",
            "over budget",
            "115 bytes per frame",
            "92 bytes per 1 ms frame",
        ],
    );
    refused(
        &["record", "--duration", "1", "--out", o],
        &["required", "--port", "--sim"],
    );
    assert!(!out.exists(), "a refused record created {o}");

    // An existing session is never touched.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("session.json"), "precious").unwrap();
    refused(
        &["record", "--sim", "--duration", "1", "--out", o],
        &["--out", "exists already"],
    );
    assert_eq!(
        std::fs::read_to_string(out.join("session.json")).unwrap(),
        "precious"
    );

    // A folder that cannot be created (its parent is a file).
    let file = tmp.path().join("plain-file");
    std::fs::write(&file, "x").unwrap();
    let bad = file.join("s");
    refused(
        &["record", "--sim", "--duration", "1", "--out", p(&bad)],
        &["--out", "cannot create"],
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "x");
}

#[test]
fn a_silent_port_names_the_baud_when_it_is_not_the_units() {
    // A pseudo-terminal nobody serves: the recorder hears nothing.
    let silent = gimbal_bench::link::pty::open().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("silent");
    let line = refused(
        &[
            "record",
            "--port",
            &silent.slave_path,
            "--baud",
            "115200",
            "--signals",
            "traverse.gyro_rate",
            "--divider",
            "4",
            "--duration",
            "1",
            "--out",
            p(&out),
        ],
        &["no device answered", "115200"],
    );
    assert!(
        line.contains("the servo unit talks at 921600 baud 8N1, this port was opened at 115200"),
        "{line}"
    );
    assert!(!out.exists(), "nothing recorded, nothing created");
}

#[test]
fn record_refuses_a_busy_port() {
    let (_device, path) = device_pty();
    let holder = gimbal_bench::link::serial::open(&path, 921_600).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("busy");
    refused(
        &[
            "record",
            "--port",
            &path,
            "--duration",
            "1",
            "--out",
            p(&out),
        ],
        &["--port", &path, "busy"],
    );
    assert!(!out.exists());
    drop(holder);
}

#[test]
fn export_refuses_a_missing_session_and_never_overwrites_a_csv() {
    let tmp = tempfile::tempdir().unwrap();
    refused(
        &[
            "export",
            "--session",
            p(&tmp.path().join("nope")),
            "--csv",
            "x.csv",
        ],
        &["--session", "no such directory"],
    );
    let s = tmp.path().join("short");
    let (code, out, err) = run(&["record", "--sim", "--duration", "0.3", "--out", p(&s)]);
    assert_eq!(code, 0, "{err}");
    let rec: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    refused(
        &["export", "--session", p(&s)],
        &["required", "--csv", "--json"],
    );
    let csv = tmp.path().join("t.csv");
    std::fs::write(&csv, "keep me").unwrap();
    refused(
        &["export", "--session", p(&s), "--csv", p(&csv)],
        &["--csv", "exists", "--force"],
    );
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "keep me");
    let unwritable = tmp.path().join("plain").join("t.csv");
    std::fs::write(tmp.path().join("plain"), "x").unwrap();
    refused(
        &["export", "--session", p(&s), "--csv", p(&unwritable)],
        &["--csv", "cannot create"],
    );
    let (code, out, err) = run(&["export", "--session", p(&s), "--csv", p(&csv), "--force"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["rows"], rec["frames"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        text.lines().count() as u64,
        rec["frames"].as_u64().unwrap() + 1
    );
    assert!(text.starts_with("time [s],traverse.speed_demand [rad/s],traverse.gyro_rate [rad/s],"));
    // --json: the manifest with the recovery report and the decoded totals.
    let (code, out, _) = run(&["export", "--session", p(&s), "--json"]);
    assert_eq!(code, 0);
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(m["summary"]["frames"], rec["frames"]);
    assert_eq!(m["recovery"]["closed_cleanly"], true);
    assert_eq!(m["decoded"]["telemetry"], rec["frames"]);
    assert_eq!(m["signal_catalogue"].as_array().unwrap().len(), 34);
}
