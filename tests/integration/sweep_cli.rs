//! `gimbal-bench sweep`, run as a binary: its FRF on the in-process simulator and over a
//! pseudo-terminal (`device --pty` + `sweep --port`) against `sim --scenario sweep` with the
//! same plan and seed (and the analytic sampled response); Ctrl-C and a lost device mid-sweep
//! (non-zero exit, the session closed and readable, the axis stopped); and every bad input
//! refused with one stderr line before anything is created. The multisine (`excitation=
//! multisine`) the same way: against `sim`, read back by `frf --session`, and interrupted.

use std::f64::consts::PI;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use gimbal_bench::link::{Axis as LinkAxis, AxisSignal, SignalId};
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::session::{SessionReader, SweepEnd, decode, find_sweeps};
use num_complex::Complex64;
use serde_json::Value;

use crate::support::{BIN, Reap, device_pty, run_bin};

/// The plan of the short sweeps here: 20–60 Hz in 20 Hz steps, 20 cycles, 10 of them settling
/// (1.8 s at real time).
pub const PLAN: &str = "start=20,end=60,step=20,cycles=20,settle=10";

/// The axis model without sensor errors or nonlinearities (as tests/integration/sim_frf.rs),
/// written to `dir/clean-AXIS.json`.
pub fn clean_model_file(dir: &Path, axis: Axis) -> PathBuf {
    let mut m = AxisModel::default_for(axis)
        .linear()
        .without_sensor_errors();
    m.base_coupling.enabled = false;
    let path = dir.join(format!("clean-{}.json", axis.name()));
    std::fs::write(&path, serde_json::to_string_pretty(&m).unwrap()).unwrap();
    path
}

/// Runs the binary, expecting success; the JSON it printed.
pub fn json_of(args: &[&str]) -> Value {
    let (code, out, err) = run_bin(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

/// `sim --scenario sweep` with `args`; its `frf`.
pub fn sim_frf(dir: &Path, axis: &str, args: &[&str]) -> Vec<Value> {
    let csv = dir.join(format!(
        "sim-{}.csv",
        args.join("_").replace(['/', '='], "-")
    ));
    let mut all = vec![
        "sim",
        "--axis",
        axis,
        "--scenario",
        "sweep",
        "--json",
        "--out",
        csv.to_str().unwrap(),
    ];
    all.extend(args);
    let _ = std::fs::remove_file(&csv);
    json_of(&all)["frf"].as_array().unwrap().clone()
}

fn point(p: &Value) -> (f64, Complex64) {
    let (mag, ph) = (
        p["mag_db"].as_f64().unwrap(),
        p["phase_deg"].as_f64().unwrap(),
    );
    (
        p["f_hz"].as_f64().unwrap(),
        Complex64::from_polar(10f64.powf(mag / 20.0), ph.to_radians()),
    )
}

/// Worst gain (dB) and phase (°) differences between two FRFs of the same frequencies.
pub fn worst_difference(a: &[Value], b: &[Value]) -> (f64, f64) {
    assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
    let mut worst = (0.0f64, 0.0f64);
    for (p, q) in a.iter().zip(b) {
        let ((fa, za), (fb, zb)) = (point(p), point(q));
        assert_eq!(fa, fb);
        let r = za / zb;
        worst.0 = worst.0.max((20.0 * r.norm().log10()).abs());
        worst.1 = worst.1.max(r.arg().to_degrees().abs());
    }
    worst
}

/// Runs `sweep ARGS --json --out DIR/NAME`; the JSON and the session path.
fn sweep_json(dir: &Path, name: &str, args: &[&str]) -> (Value, PathBuf) {
    let out = dir.join(name);
    let mut all = vec!["sweep"];
    all.extend(args);
    all.extend(["--json", "--out", out.to_str().unwrap()]);
    (json_of(&all), out)
}

/// Checks the recorded session of a sweep: closed cleanly, nothing lost, sample 0 exactly
/// where the simulator drew it (every sample's `sweep_frequency` and, for a torque sweep, its
/// torque command are the schedule's, to the wire's resolution).
fn check_alignment(session: &Path, torque_loop: bool) {
    let r = SessionReader::open(session).unwrap();
    assert!(
        r.recovery.is_clean() && r.recovery.closed_cleanly,
        "{:?}",
        r.recovery
    );
    let found = find_sweeps(&r, None).unwrap();
    assert_eq!(found.sweeps.len(), 1, "{:?}", found.remarks);
    let s = &found.sweeps[0];
    assert_eq!(s.end, SweepEnd::Completed);
    let schedule = s.schedule().unwrap();
    assert_eq!(s.samples() as u64, schedule.total_samples());
    assert_eq!(s.filled_samples, 0);
    assert_eq!(s.frequency_checked, schedule.total_samples());
    assert_eq!(s.frequency_mismatches, 0);
    if torque_loop {
        for (k, &u) in s.torque_command.iter().enumerate() {
            let (_, v) = schedule.value_at_sample(k as u64).unwrap();
            // i16 at 1 mNm: the recorded value is the schedule's rounded to the LSB.
            assert!((u - v).abs() <= 0.5e-3 + 1e-12, "sample {k}: {u} vs {v}");
        }
    }
    // The frame before sample 0, if the channel ran before the command came (it may have been
    // configured in the same millisecond), shows no sweep yet: its frequency is 0.
    let d = decode(&r);
    let t0 = s.start_time_us.unwrap();
    if let Some(before) = d.samples.iter().rfind(|f| f.time_us < t0) {
        assert_eq!(before.time_us + 1000, t0);
        let hz = SignalId::global(gimbal_bench::link::GlobalSignal::SweepFrequency);
        assert_eq!(before.get(hz), Some(0.0));
    }
}

#[test]
fn sweep_on_the_simulator_matches_sim_and_the_sampled_model() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let model = clean_model_file(dir, Axis::Elevation);
    let m = model.to_str().unwrap();
    let sweep_args = [
        "--sim",
        "--model",
        m,
        "--axis",
        "elevation",
        "--sweep",
        PLAN,
    ];
    let (v, session) = sweep_json(dir, "clean", &sweep_args);
    assert_eq!(v["complete"], true);
    assert_eq!(v["axis"], "elevation");
    assert_eq!(v["loop"], "torque");
    assert_eq!(v["lost"], 0);
    assert_eq!(v["plan"]["settle_cycles"], 10);
    assert_eq!(v["session"], session.to_str().unwrap());
    let frf = v["frf"].as_array().unwrap();
    assert_eq!(frf.len(), 3);
    check_alignment(&session, true);
    // The same plan in `sim`: noise-free, the two differ only by the wire's quantization
    // (torque 1 mNm, rate 1 µrad/s).
    let sim = sim_frf(dir, "elevation", &["--model", m, "--sweep", PLAN]);
    let (db, deg) = worst_difference(frf, &sim);
    println!("sweep --sim vs sim (noise-free model): worst {db:.2e} dB, {deg:.2e}°");
    assert!(db < 2e-3 && deg < 2e-2, "{db} dB, {deg}°");
    // And the analytic sampled response, within what 10 settling cycles allow at 20 Hz.
    let model = AxisModel::load(&model).unwrap();
    for p in frf {
        let (f, z) = point(p);
        let want = model.sampled_frequency_response(2.0 * PI * f, 1e-3, 0.0, 4000);
        let r = z / want;
        let (e_db, e_deg) = ((20.0 * r.norm().log10()).abs(), r.arg().to_degrees().abs());
        println!("  {f} Hz: vs sampled model {e_db:.2e} dB {e_deg:.2e}°");
        assert!(e_db < 0.5 && e_deg < 3.0, "{f} Hz: {e_db} dB {e_deg}°");
    }
    // With the shipped model (gyro noise, bias, quantization) and the same seed: the noise
    // realizations differ (the device has run a few ms before the sweep), the FRFs barely.
    let (v, _) = sweep_json(
        dir,
        "noisy",
        &["--sim", "--axis", "elevation", "--sweep", PLAN],
    );
    let sim = sim_frf(dir, "elevation", &["--sweep", PLAN]);
    let (db, deg) = worst_difference(v["frf"].as_array().unwrap(), &sim);
    println!("sweep --sim vs sim (shipped model, seed 1): worst {db:.2e} dB, {deg:.2e}°");
    assert!(db < 0.05 && deg < 0.5, "{db} dB, {deg}°");
}

#[test]
fn a_speed_loop_sweep_measures_the_plant_inside_the_loop() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let model = clean_model_file(dir, Axis::Traverse);
    let m = model.to_str().unwrap();
    // 0.05 rad/s keeps the 50 rad/s² acceleration limiter out of the way up to 130 Hz
    // (0.05 · 2π · 130 = 41 rad/s²).
    let plan = "start=50,end=130,step=40,cycles=40,settle=25,amplitude=0.05,loop=speed";
    let (v, session) = sweep_json(
        dir,
        "speed",
        &["--sim", "--model", m, "--axis", "traverse", "--sweep", plan],
    );
    assert_eq!(v["loop"], "speed");
    assert_eq!(v["complete"], true);
    check_alignment(&session, false);
    let sim = sim_frf(dir, "traverse", &["--model", m, "--sweep", plan]);
    let (db, deg) = worst_difference(v["frf"].as_array().unwrap(), &sim);
    println!("speed-loop sweep --sim vs sim: worst {db:.2e} dB, {deg:.2e}°");
    // Inside the loop the torque command is only about ±35 mNm, and the wire carries it at
    // 1 mNm (i16): a quantization error that repeats with the sine (a whole number of samples
    // per period) does not average out, up to 0.5 mNm / 35 mNm ≈ 1.4 % (0.12 dB, 0.8°).
    assert!(db < 0.12 && deg < 0.8, "{db} dB, {deg}°");
}

#[test]
fn sweep_over_a_pty_matches_sim() {
    let (_device, pty) = device_pty();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (v, session) = sweep_json(
        dir,
        "pty",
        &["--port", &pty, "--axis", "elevation", "--sweep", PLAN],
    );
    assert_eq!(v["complete"], true);
    assert_eq!(
        (v["lost"].as_u64(), v["crc_errors"].as_u64()),
        (Some(0), Some(0))
    );
    check_alignment(&session, true);
    // `device --pty` runs the shipped models with seed 1, as `sim` does by default.
    let sim = sim_frf(dir, "elevation", &["--sweep", PLAN]);
    let (db, deg) = worst_difference(v["frf"].as_array().unwrap(), &sim);
    println!("sweep --port (device --pty) vs sim: worst {db:.2e} dB, {deg:.2e}°");
    assert!(db < 0.05 && deg < 0.5, "{db} dB, {deg}°");
    // The axis was left off.
    let r = SessionReader::open(&session).unwrap();
    let last = decode(&r).samples.pop().unwrap();
    assert_eq!(
        last.get(SignalId::axis(LinkAxis::Elevation, AxisSignal::Mode)),
        Some(0.0)
    );
}

/// Starts `sweep ARGS --out OUT` with stdout and stderr piped; returns it once its progress
/// line for `percent` % came, with the receiver of its further stderr lines.
fn sweep_until(
    args: &[&str],
    out: &Path,
    percent: u32,
) -> (Reap, crossbeam_channel::Receiver<String>) {
    let mut child = Command::new(BIN)
        .arg("sweep")
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = crossbeam_channel::unbounded();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let want = format!("sweep: {percent:3}% done");
    let mut lines = Vec::new();
    loop {
        let line = rx
            .recv_timeout(Duration::from_secs(20))
            .unwrap_or_else(|_| panic!("no {percent} % progress line; stderr so far: {lines:?}"));
        let reached = line.starts_with(&want);
        lines.push(line);
        if reached {
            break;
        }
    }
    (Reap(child), rx)
}

/// Waits for the child to end; its exit code, stdout and its last stderr line.
fn finish(child: &mut Reap, stderr: &crossbeam_channel::Receiver<String>) -> (i32, String, String) {
    let mut out = String::new();
    std::io::Read::read_to_string(child.0.stdout.as_mut().unwrap(), &mut out).unwrap();
    let status = child.0.wait().unwrap();
    // The reader thread ends at the end of stderr.
    let last = stderr.iter().last().unwrap_or_default();
    (status.code().unwrap_or(-1), out, last)
}

fn interrupt(child: &Reap) {
    let pid = nix::unistd::Pid::from_raw(child.0.id() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGINT).unwrap();
}

/// The session of an interrupted sweep: closed, readable, partial FRF, the axis stopped.
fn check_stopped_session(session: &Path, stop_commands: bool) {
    let r = SessionReader::open(session).unwrap();
    assert!(r.recovery.closed_cleanly, "{:?}", r.recovery);
    assert!(r.recovery.is_clean(), "{:?}", r.recovery);
    let found = find_sweeps(&r, None).unwrap();
    assert_eq!(found.sweeps.len(), 1);
    let s = &found.sweeps[0];
    assert_ne!(s.end, SweepEnd::Completed);
    let schedule = s.schedule().unwrap();
    assert!(
        s.samples() as u64 >= schedule.total_samples() / 5,
        "{}",
        s.samples()
    );
    let frf = s.frf().unwrap();
    assert!(
        !frf.is_empty() && frf.len() < schedule.points(),
        "{}",
        frf.len()
    );
    if stop_commands {
        let kinds: Vec<&str> = r
            .commands
            .iter()
            .map(|c| c.command["type"].as_str().unwrap())
            .collect();
        let n = kinds.len();
        assert_eq!(
            &kinds[n - 3..],
            ["AbortSweep", "SetDemand", "SetMode"],
            "{kinds:?}"
        );
        let last3 = &r.commands[n - 3..];
        assert_eq!(last3[1].command["value"], 0.0);
        assert_eq!(last3[2].command["mode"], "Off");
        assert!(
            last3.iter().all(|c| c.outcome.get("ack").is_some()),
            "{last3:?}"
        );
        // The telemetry shows the axis off with zero torque at the end.
        let last = decode(&r).samples.pop().unwrap();
        let id = |s| SignalId::axis(LinkAxis::Traverse, s);
        assert_eq!(last.get(id(AxisSignal::Mode)), Some(0.0));
        assert_eq!(last.get(id(AxisSignal::TorqueCommand)), Some(0.0));
    }
}

/// 20–40 Hz in 5 Hz steps, 20 cycles: 3.5 s; at 40 % the first frequency is done.
const LONG_PLAN: &str = "start=20,end=40,step=5,cycles=20";

#[test]
fn ctrl_c_mid_sweep_aborts_stops_the_axis_and_keeps_the_session() {
    let (_device, pty) = device_pty();
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("interrupted");
    let (mut child, stderr) = sweep_until(
        &["--port", &pty, "--axis", "traverse", "--sweep", LONG_PLAN],
        &session,
        40,
    );
    interrupt(&child);
    let (code, out, last) = finish(&mut child, &stderr);
    assert_eq!(code, 1, "{last}");
    assert!(last.starts_with("error: interrupted at "), "{last}");
    assert!(
        last.contains("aborted and the traverse axis set to demand 0, mode off"),
        "{last}"
    );
    // The partial result was printed, marked as such.
    assert!(out.contains(": aborted, 1 of 5 frequencies"), "{out}");
    check_stopped_session(&session, true);
}

#[test]
fn ctrl_c_on_the_simulator_prints_the_partial_json() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("interrupted-sim");
    let (mut child, stderr) = sweep_until(
        &[
            "--sim", "--axis", "traverse", "--sweep", LONG_PLAN, "--json",
        ],
        &session,
        40,
    );
    interrupt(&child);
    let (code, out, last) = finish(&mut child, &stderr);
    assert_eq!(code, 1, "{last}");
    let v: Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(v["complete"], false);
    assert_eq!(v["end"], "aborted");
    assert_eq!(v["frequencies_planned"], 5);
    assert_eq!(v["frf"].as_array().unwrap().len(), 1);
    check_stopped_session(&session, true);
}

#[test]
fn a_lost_device_mid_sweep_closes_the_session_and_fails() {
    let (mut device, pty) = device_pty();
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("lost");
    let (mut child, stderr) = sweep_until(
        &["--port", &pty, "--axis", "traverse", "--sweep", LONG_PLAN],
        &session,
        40,
    );
    device.0.kill().unwrap(); // the device we started, by its handle
    let _ = device.0.wait();
    let (code, _, last) = finish(&mut child, &stderr);
    assert_eq!(code, 1, "{last}");
    assert!(last.starts_with("error: the device was lost at "), "{last}");
    check_stopped_session(&session, false);
}

/// Asserts a refusal: non-zero exit, nothing on stdout, one stderr line with `needles`.
fn refused(args: &[&str], needles: &[&str]) {
    let (code, out, err) = run_bin(&[&["sweep"], args].concat());
    assert_ne!(code, 0, "{args:?} succeeded: {out}");
    assert!(out.is_empty(), "{args:?} printed {out}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{args:?}: {err}");
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: `{}` lacks `{n}`", lines[0]);
    }
}

#[test]
fn bad_input_is_refused_with_one_line_before_anything_is_created() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let o = out.to_str().unwrap();
    let sim = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = ["--sim", "--axis", "elevation"].map(String::from).to_vec();
        v.extend(extra.iter().map(|s| s.to_string()));
        v.extend(["--out".to_string(), o.to_string()]);
        v
    };
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            sim(&["--sweep", "span=3"]),
            vec!["--sweep", "span", "allowed start, end"],
        ),
        (
            sim(&["--sweep", "start=fast"]),
            vec!["--sweep", "start = fast", "finite number"],
        ),
        (
            sim(&["--sweep", "end=600"]),
            vec!["--sweep", "end_hz", "Nyquist"],
        ),
        (
            sim(&["--sweep", "cycles=4"]),
            vec!["--sweep", "cycles=4", "settle"],
        ),
        (
            sim(&["--sweep", "loop=position"]),
            vec!["--sweep", "loop=position", "torque or speed"],
        ),
        (
            sim(&["--sweep", "cycles=70000"]),
            vec!["--sweep", "cycles=70000", "65535"],
        ),
        // Checked against the device's limit before the session is created.
        (
            sim(&["--sweep", "amplitude=40"]),
            vec!["--sweep", "amplitude=40", "torque_limit"],
        ),
        (sim(&["--baud", "115200"]), vec!["--baud", "115200"]),
        (
            vec!["--sim", "--axis", "azimuth", "--out", o]
                .into_iter()
                .map(String::from)
                .collect(),
            vec!["axis", "azimuth", "traverse"],
        ),
        (
            vec!["--sim", "--out", o]
                .into_iter()
                .map(String::from)
                .collect(),
            vec!["--axis"],
        ),
        (
            vec![
                "--port",
                "/dev/pts/999",
                "--sim",
                "--axis",
                "traverse",
                "--out",
                o,
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec!["--port", "--sim", "cannot be used with"],
        ),
        (
            vec![
                "--port",
                "/dev/does-not-exist-9",
                "--axis",
                "traverse",
                "--out",
                o,
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec!["--port", "/dev/does-not-exist-9", "does not exist"],
        ),
        (
            vec![
                "--port",
                "/dev/does-not-exist-9",
                "--model",
                "m.json",
                "--axis",
                "traverse",
                "--out",
                o,
            ]
            .into_iter()
            .map(String::from)
            .collect(),
            vec!["--model", "only with --sim"],
        ),
    ];
    for (args, needles) in &cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(&a, needles);
        assert!(!out.exists(), "{a:?} created {o}");
    }
    // An existing --out is never overwritten.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("keep"), "x").unwrap();
    refused(
        &["--sim", "--axis", "elevation", "--out", o],
        &["--out", "exists already", "nothing was overwritten"],
    );
    assert_eq!(std::fs::read_to_string(out.join("keep")).unwrap(), "x");
}

/// A short multisine: 20–60 Hz in 5 Hz lines (a 0.2 s period), one transient and three
/// analysed periods, peak 1 Nm (0.8 s at real time).
const MULTISINE: &str =
    "start=20,end=60,step=5,amplitude=1,excitation=multisine,periods=3,transient=1";

#[test]
fn a_multisine_on_the_simulator_matches_sim_and_frf_reads_it_back() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let model = clean_model_file(dir, Axis::Elevation);
    let m = model.to_str().unwrap();
    let started = std::time::Instant::now();
    let (v, session) = sweep_json(
        dir,
        "ms",
        &[
            "--sim",
            "--model",
            m,
            "--axis",
            "elevation",
            "--sweep",
            MULTISINE,
        ],
    );
    println!(
        "sweep --sim multisine: {:.2} s wall",
        started.elapsed().as_secs_f64()
    );
    assert_eq!(v["excitation"], "multisine");
    assert_eq!(v["complete"], true, "{v}");
    assert_eq!(v["settle_from"], "command");
    assert_eq!(
        (
            v["plan"]["periods"].as_u64(),
            v["plan"]["transient_periods"].as_u64()
        ),
        (Some(3), Some(1))
    );
    assert_eq!(v["frequencies_planned"], 9);
    // Every sample's sweep_frequency is the fundamental, 5 Hz.
    assert_eq!(v["sweep_frequency_checked"], 800);
    assert_eq!(v["sweep_frequency_mismatches"], 0);
    let frf = v["frf"].as_array().unwrap();
    let hz: Vec<f64> = frf.iter().map(|p| p["f_hz"].as_f64().unwrap()).collect();
    assert_eq!(hz, [20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0]);
    // Sample 0 where the device drew it: the torque command is the schedule, sample for sample.
    check_alignment(&session, true);
    let r = SessionReader::open(&session).unwrap();
    let found = find_sweeps(&r, None).unwrap();
    assert!(found.sweeps[0].is_multisine());
    // No plan note: the command carries the whole plan.
    assert!(
        !r.manifest
            .notes
            .iter()
            .any(|n| n.text.starts_with("sweep plan ")),
        "{:?}",
        r.manifest.notes
    );
    // `sim` with the same plan, noise-free: the wire's quantization only.
    let sim = sim_frf(dir, "elevation", &["--model", m, "--sweep", MULTISINE]);
    let (db, deg) = worst_difference(frf, &sim);
    println!("multisine sweep --sim vs sim (noise-free model): worst {db:.2e} dB, {deg:.2e}°");
    assert!(db < 2e-3 && deg < 2e-2, "{db} dB, {deg}°");
    // `frf --session` reads the same FRF back; --settle does not apply to it and says so.
    let s = session.to_str().unwrap();
    let back = json_of(&["frf", "--session", s, "--json"]);
    assert_eq!(back["sweeps"][0]["frf"], v["frf"]);
    let (code, out, err) = run_bin(&["frf", "--session", s, "--settle", "3"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("--settle does not apply to the elevation multisine"),
        "{err}"
    );
    assert!(
        out.starts_with(
            "1. elevation multisine, loop torque: 20–60 Hz in 5 Hz lines, 1 transient + 3 \
             analysed periods of 0.2 s, peak 1 Nm: completed, 9 of 9 frequencies"
        ),
        "{out}"
    );
}

#[test]
fn ctrl_c_mid_multisine_aborts_it_and_keeps_the_periods_recorded() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("interrupted-ms");
    // 1 s periods, one transient and eight analysed: 9 s.
    let plan = "start=20,end=60,step=1,amplitude=1,excitation=multisine,periods=8,transient=1";
    let (mut child, stderr) = sweep_until(
        &["--sim", "--axis", "elevation", "--sweep", plan, "--json"],
        &session,
        50,
    );
    interrupt(&child);
    let (code, out, last) = finish(&mut child, &stderr);
    assert_eq!(code, 1, "{last}");
    assert!(
        last.starts_with("error: interrupted at the multisine's period "),
        "{last}"
    );
    assert!(
        last.contains("aborted and the elevation axis set to demand 0, mode off"),
        "{last}"
    );
    let v: Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(
        (v["complete"].as_bool(), v["end"].as_str()),
        (Some(false), Some("aborted"))
    );
    // Half-way: the transient and at least three analysed periods, so every line.
    assert!(v["samples"].as_u64().unwrap() >= 4500, "{v}");
    assert_eq!(v["frf"].as_array().unwrap().len(), 41);
    let r = SessionReader::open(&session).unwrap();
    assert!(
        r.recovery.closed_cleanly && r.recovery.is_clean(),
        "{:?}",
        r.recovery
    );
    let kinds: Vec<&str> = r
        .commands
        .iter()
        .map(|c| c.command["type"].as_str().unwrap())
        .collect();
    let n = kinds.len();
    assert_eq!(
        &kinds[n - 4..],
        ["StartMultisine", "AbortSweep", "SetDemand", "SetMode"],
        "{kinds:?}"
    );
}

#[test]
fn multisine_input_is_refused_with_one_line_naming_the_key() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s");
    let o = out.to_str().unwrap();
    for (sweep, needles) in [
        (
            "excitation=multisine,cycles=10",
            &["--sweep cycles=10", "only with excitation=stepped"][..],
        ),
        (
            "periods=3",
            &["--sweep periods=3", "only with excitation=multisine"][..],
        ),
        (
            "excitation=chirp",
            &["--sweep excitation=chirp", "stepped or multisine"][..],
        ),
        (
            "excitation=multisine,step=0.3",
            &["--sweep", "step_hz = 0.3", "whole number of samples"][..],
        ),
        (
            "excitation=multisine,periods=1",
            &["--sweep", "periods = 1", "[2, 65535]"][..],
        ),
        (
            "excitation=multisine,transient=-1",
            &["--sweep transient=-1", "whole number"][..],
        ),
        // The peak against the device's torque limit, before the session is created.
        (
            "excitation=multisine,amplitude=40",
            &["--sweep amplitude=40", "torque_limit", "multisine's peak"][..],
        ),
    ] {
        refused(
            &["--sim", "--axis", "elevation", "--sweep", sweep, "--out", o],
            needles,
        );
        assert!(!out.exists(), "{sweep}: the session folder was created");
    }
}
