//! `gimbal-bench frf`, run as a binary on recorded sessions: a `sweep`-recorded session gives
//! exactly what `sweep --json` printed (JSON and CSV); a session the recorder took while a
//! client ran sweeps (one completed, one aborted, on both axes) gives each sweep's FRF, the
//! aborted one with the frequencies it completed; a session from before the command log held
//! wire ids gives the same; and bad input is refused with one stderr line.

use std::path::Path;
use std::time::{Duration, Instant};

use gimbal_bench::cli::record::DEFAULT_SIGNALS;
use gimbal_bench::link::{Axis, Command, Event, SweepLoop, SweepSpec};
use serde_json::Value;

use crate::support::{record, run_bin, sim_client};
use crate::sweep_cli::{PLAN, json_of, sim_frf, worst_difference};

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn a_sweep_session_gives_what_sweep_printed() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("sw");
    let printed = json_of(&[
        "sweep",
        "--sim",
        "--axis",
        "elevation",
        "--sweep",
        PLAN,
        "--json",
        "--out",
        p(&session),
    ]);
    let v = json_of(&["frf", "--session", p(&session), "--json"]);
    let sweeps = v["sweeps"].as_array().unwrap();
    assert_eq!(sweeps.len(), 1);
    let s = &sweeps[0];
    for key in [
        "axis",
        "plan",
        "loop",
        "complete",
        "end",
        "frf",
        "samples",
        "start_device_time_s",
    ] {
        assert_eq!(s[key], printed[key], "{key}");
    }
    assert_eq!(s["settle_from"], "note");
    // The CSV: header, one row per point, the same numbers.
    let csv = tmp.path().join("frf.csv");
    let (code, out, err) = run_bin(&["frf", "--session", p(&session), "--csv", p(&csv)]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with("wrote 3 frequencies of sweep 1 of 1"),
        "{out}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("f_hz,mag_db,phase_deg,coherence"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let frf = printed["frf"].as_array().unwrap();
    assert_eq!(rows.len(), frf.len());
    for (r, q) in rows.iter().zip(frf) {
        let want: Vec<f64> = ["f_hz", "mag_db", "phase_deg", "coherence"]
            .iter()
            .map(|k| q[k].as_f64().unwrap())
            .collect();
        // serde_json's default parser may land one ulp off the shortest round-trip digits
        // that both outputs print; the CSV's numbers parse exactly.
        for (a, b) in r.iter().zip(&want) {
            assert!(
                (a - b).abs() <= 2.0 * f64::EPSILON * a.abs(),
                "{r:?} vs {want:?}"
            );
        }
    }
    // Never overwritten.
    let (code, _, err) = run_bin(&["frf", "--session", p(&session), "--csv", p(&csv)]);
    assert_eq!(code, 1);
    assert!(err.contains("--csv") && err.contains("exists"), "{err}");
    // The table names the sweep.
    let (code, out, _) = run_bin(&["frf", "--session", p(&session)]);
    assert_eq!(code, 0);
    assert!(
        out.starts_with("1. elevation sweep, loop torque: 20–60 Hz in 20 Hz steps, 20 cycles (10 settling), 2.5 Nm: completed, 3 of 3 frequencies"),
        "{out}"
    );
}

/// Waits for the device's SweepDone on `axis`; whether it completed.
fn sweep_done(events: &crossbeam_channel::Receiver<Event>, axis: Axis, within: Duration) -> bool {
    let deadline = Instant::now() + within;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match events.recv_timeout(left) {
            Ok(Event::SweepDone { axis: a, completed }) if a == axis => return completed,
            Ok(_) => {}
            Err(_) => panic!("no SweepDone on {axis} within {within:?}"),
        }
    }
}

fn spec(axis: Axis, start: f64, end: f64, step: f64, cycles: u16, amplitude: f64) -> SweepSpec {
    SweepSpec {
        axis,
        start_hz: start,
        end_hz: end,
        step_hz: step,
        cycles,
        amplitude,
        loop_kind: SweepLoop::OpenTorque,
    }
}

/// A session recorded (by the recorder `record` uses, on its default channel: no
/// sweep_frequency) while a client ran a completed elevation sweep and an aborted traverse one.
fn record_client_sweeps(dir: &Path) {
    let (client, _server) = sim_client(1);
    let signals: Vec<&str> = DEFAULT_SIGNALS.split(',').collect();
    let recorder = record(&client, dir, Some(&signals), None);
    let events = client.events();
    client
        .call(Command::StartSweep(spec(
            Axis::Elevation,
            20.0,
            60.0,
            20.0,
            20,
            2.5,
        )))
        .unwrap();
    assert!(sweep_done(
        &events,
        Axis::Elevation,
        Duration::from_secs(20)
    ));
    // A second sweep, aborted by the client in its second frequency.
    client
        .call(Command::StartSweep(spec(
            Axis::Traverse,
            20.0,
            40.0,
            5.0,
            20,
            7.5,
        )))
        .unwrap();
    std::thread::sleep(Duration::from_millis(1400));
    client
        .call(Command::AbortSweep {
            axis: Axis::Traverse,
        })
        .unwrap();
    assert!(!sweep_done(&events, Axis::Traverse, Duration::from_secs(5)));
    std::thread::sleep(Duration::from_millis(100));
    recorder.stop().unwrap();
}

#[test]
fn a_recorded_session_with_client_sweeps_gives_each_sweeps_frf() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let session = dir.join("rec");
    record_client_sweeps(&session);
    let (code, out, err) = run_bin(&["frf", "--session", p(&session), "--json"]);
    assert_eq!(code, 0, "{err}");
    let full: Value = serde_json::from_str(out.trim()).unwrap();
    let sweeps = full["sweeps"].as_array().unwrap();
    assert_eq!(sweeps.len(), 2, "{full}");
    let (el, tr) = (&sweeps[0], &sweeps[1]);
    assert_eq!(
        (el["axis"].as_str(), tr["axis"].as_str()),
        (Some("elevation"), Some("traverse"))
    );
    assert_eq!(el["complete"], true);
    assert_eq!(el["settle_from"], "default");
    assert_eq!(el["plan"]["settle_cycles"], 5);
    assert!(
        el.get("sweep_frequency_checked").is_none(),
        "no sweep_frequency on this channel"
    );
    // The client's sweep, recorded by the recorder, against `sim` with the same plan and seed.
    let sim = sim_frf(
        dir,
        "elevation",
        &["--sweep", "start=20,end=60,step=20,cycles=20"],
    );
    let (db, deg) = worst_difference(el["frf"].as_array().unwrap(), &sim);
    println!("recorded client sweep vs sim: worst {db:.2e} dB, {deg:.2e}°");
    assert!(db < 0.05 && deg < 0.5, "{db} dB, {deg}°");
    // The aborted sweep: the frequencies it completed, and it says so.
    assert_eq!(tr["complete"], false);
    assert_eq!(tr["end"], "aborted");
    assert_eq!(tr["frequencies_planned"], 5);
    assert_eq!(tr["frf"].as_array().unwrap().len(), 1);
    assert!(
        tr["reason"].as_str().unwrap().contains("stopped the sweep"),
        "{tr}"
    );
    assert!(
        err.contains("note: sweep 2 of 2 (traverse) aborted") && err.contains("1 of 5 frequencies"),
        "{err}"
    );
    // --axis picks; --csv writes the last sweep (of --axis).
    let v = json_of(&[
        "frf",
        "--session",
        p(&session),
        "--axis",
        "elevation",
        "--json",
    ]);
    assert_eq!(v["sweeps"].as_array().unwrap().len(), 1);
    assert_eq!(v["sweeps"][0]["frf"], el["frf"]);
    let csv = dir.join("last.csv");
    let (code, out, _) = run_bin(&["frf", "--session", p(&session), "--csv", p(&csv)]);
    assert_eq!(code, 0);
    assert!(out.contains("sweep 2 of 2 (traverse sweep"), "{out}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 2);
    let csv = dir.join("el.csv");
    let (code, _, _) = run_bin(&[
        "frf",
        "--session",
        p(&session),
        "--axis",
        "elevation",
        "--csv",
        p(&csv),
    ]);
    assert_eq!(code, 0);
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 4);

    // A session from before the command log kept wire ids: found by host time instead, with
    // the same result.
    let old = dir.join("old");
    copy_without_cmd_ids(&session, &old);
    let (code, out_old, err_old) = run_bin(&["frf", "--session", p(&old), "--json"]);
    assert_eq!(code, 0, "{err_old}");
    let v_old: Value = serde_json::from_str(out_old.trim()).unwrap();
    assert_eq!(v_old["sweeps"], full["sweeps"]);
}

/// Copies a session folder, dropping `cmd_id` from its command log (manifest and
/// commands.jsonl), as gimbal-bench wrote sessions before it logged them.
fn copy_without_cmd_ids(from: &Path, to: &Path) {
    std::fs::create_dir(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
    let strip = |v: &mut Value| {
        if let Some(o) = v.as_object_mut() {
            assert!(o.remove("cmd_id").is_some());
        }
    };
    let mpath = to.join("session.json");
    let mut m: Value = serde_json::from_str(&std::fs::read_to_string(&mpath).unwrap()).unwrap();
    m["commands"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .for_each(strip);
    std::fs::write(&mpath, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    let cpath = to.join("commands.jsonl");
    let lines: Vec<String> = std::fs::read_to_string(&cpath)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            strip(&mut v);
            v.to_string()
        })
        .collect();
    std::fs::write(&cpath, lines.join("\n") + "\n").unwrap();
}

/// Asserts a refusal: non-zero exit, nothing on stdout, one stderr line with `needles`.
fn refused(args: &[&str], needles: &[&str]) {
    let (code, out, err) = run_bin(&[&["frf"], args].concat());
    assert_ne!(code, 0, "{args:?} succeeded: {out}");
    assert!(out.is_empty(), "{args:?} printed {out}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: {err}");
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: `{}` lacks `{n}`", lines[0]);
    }
}

#[test]
fn bad_input_is_refused_with_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let nope = dir.join("nope");
    refused(
        &["--session", p(&nope)],
        &["--session", "not a session folder"],
    );
    // A session without a sweep: a plain `record --sim`.
    let plain = dir.join("plain");
    let (code, _, err) = run_bin(&["record", "--sim", "--duration", "0.2", "--out", p(&plain)]);
    assert_eq!(code, 0, "{err}");
    refused(&["--session", p(&plain)], &["--session", "holds no sweep"]);
    // A session with one elevation sweep.
    let session = dir.join("sw");
    json_of(&[
        "sweep",
        "--sim",
        "--axis",
        "elevation",
        "--sweep",
        PLAN,
        "--json",
        "--out",
        p(&session),
    ]);
    refused(
        &["--session", p(&session), "--axis", "roll"],
        &["--axis", "roll", "traverse"],
    );
    refused(
        &["--session", p(&session), "--axis", "traverse"],
        &["--axis", "traverse", "elevation only"],
    );
    refused(
        &["--session", p(&session), "--settle", "20"],
        &["--settle", "20", "below cycles = 20"],
    );
    let csv = dir.join("exists.csv");
    std::fs::write(&csv, "keep").unwrap();
    refused(
        &["--session", p(&session), "--csv", p(&csv)],
        &["--csv", "exists", "nothing was overwritten"],
    );
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "keep");
}
