//! Issue 17, §3–§6: every input bounded, every command checked on the device, no result that
//! does not mean what it says, messages that help. Each hostile input of the issue (and more of
//! our own) run as the built binary or sent raw to the simulated servo unit, with what it must
//! give now: a refusal in one line naming the option or field, the value and what is allowed,
//! or the result with its warning.

use std::io::Read;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use gimbal_bench::conform::raw::{Answer, RawLink};
use gimbal_bench::link::message::kind;
use gimbal_bench::link::{
    Client, ClientConfig, Command as DeviceCommand, DeviceServer, LinkFaults, NackCode,
    ServerConfig, ServerHandle, in_process_pair,
};
use gimbal_bench::sim::device::SimDevice;

use crate::support::run_bin;

/// Runs the binary with `stdin` fed from `input` (ignoring a broken pipe: a refusal may come
/// before all of it is read).
fn run_stdin(args: &[&str], input: impl std::io::Read + Send + 'static) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gimbal-bench"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        let mut input = input;
        let _ = std::io::copy(&mut input, &mut stdin);
    });
    let out = child.wait_with_output().unwrap();
    let _ = feeder.join();
    out
}

/// A refusal: exit 1, nothing on stdout, exactly `want` as the one line on stderr.
fn refused(args: &[&str], want: &str) {
    let (code, out, err) = run_bin(args);
    assert_eq!(code, 1, "{args:?}: {err}");
    assert!(out.is_empty(), "{args:?}: {out}");
    assert_eq!(err, format!("error: {want}\n"), "{args:?}");
}

/// A refusal whose one line contains each of `needles`.
fn refused_with(args: &[&str], needles: &[&str]) -> String {
    let (code, out, err) = run_bin(args);
    assert_eq!(code, 1, "{args:?}: {err}");
    assert!(out.is_empty(), "{args:?}: {out}");
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: {err} lacks {n:?}");
    }
    err
}

fn sim_json(dir: &std::path::Path, name: &str, args: &[&str]) -> (serde_json::Value, String) {
    let out = dir.join(format!("{name}.csv"));
    let mut all = vec!["sim", "--out", out.to_str().unwrap(), "--json"];
    all.extend_from_slice(args);
    let (code, stdout, err) = run_bin(&all);
    assert_eq!(code, 0, "{args:?}: {err}");
    (serde_json::from_str(&stdout).unwrap(), err)
}

// ---- §3 Every input bounded -------------------------------------------------------------

#[test]
fn carlson_with_a_tiny_alpha_is_refused_at_once() {
    let t = Instant::now();
    refused(
        &[
            "approx", "--method", "carlson", "--alpha", "1e-300", "--order", "1", "--json",
        ],
        "invalid alpha = 1e-300: allowed for carlson, an integer plus or minus 1/q with q = 1, \
         2, …, 13: e.g. ±0.5, ±1/3, 1.25 (this alpha needs q = 1/|alpha| > 13)",
    );
    // A controller with λ = −1e-9 by Carlson (it ran forever), and α = 1/14 (q one too many).
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    refused_with(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--controller",
            "fopid:kp=1,ki=1,lambda=-1e-9,method=carlson",
            "--out",
            out.to_str().unwrap(),
        ],
        &[
            "invalid lambda = -1e-9: allowed for carlson",
            "q = 1, 2, …, 13",
        ],
    );
    refused_with(
        &[
            "approx",
            "--method",
            "carlson",
            "--alpha",
            "0.07142857142857142",
            "--order",
            "1",
            "--json",
        ],
        &["invalid alpha = 0.07142857142857142", "1/|alpha| > 13"],
    );
    assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
    assert!(!out.exists());
}

#[test]
fn endless_and_huge_files_are_refused_at_their_bound() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let o = out.to_str().unwrap();
    let model_bound = "larger than 1 MiB, the most a model file may be (a model file is a few \
                       kilobytes of JSON): not read further";
    let t = Instant::now();
    refused(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--model",
            "/dev/zero",
            "--out",
            o,
        ],
        &format!("invalid --model: model file /dev/zero: {model_bound}"),
    );
    // Every reader of a model file: tune, validate, ident's --base, the device.
    refused_with(
        &["tune", "--axis", "traverse", "--model", "/dev/zero"],
        &["--model", model_bound],
    );
    refused_with(
        &[
            "validate",
            "--model",
            "/dev/zero",
            "--session",
            d.path().to_str().unwrap(),
        ],
        &["--model", model_bound],
    );
    refused_with(
        &["device", "--pty", "--model", "/dev/zero"],
        &["--model", model_bound],
    );
    // An FRF file, and a trajectory, each at its own bound.
    refused_with(
        &[
            "ident",
            "--frf",
            "/dev/zero",
            "--axis",
            "traverse",
            "--out",
            o,
        ],
        &["--frf", "FRF file /dev/zero: larger than 16 MiB"],
    );
    refused_with(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "track",
            "--track",
            "/dev/zero",
            "--out",
            o,
        ],
        &["trajectory /dev/zero: larger than 128 MiB, the most a trajectory file may be"],
    );
    // A regular file over the bound is refused by its size, without reading it.
    let big = d.path().join("big.json");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(2 << 20)
        .unwrap();
    refused_with(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--model",
            big.to_str().unwrap(),
            "--out",
            o,
        ],
        &[model_bound],
    );
    assert!(t.elapsed() < Duration::from_secs(60), "{:?}", t.elapsed());
    assert!(!out.exists());
}

#[test]
fn durations_too_short_for_a_scenario_are_refused_with_the_minimum() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let o = out.to_str().unwrap();
    let sim = |extra: &[&str], want: &str| {
        let mut a = vec!["sim", "--axis", "traverse", "--out", o];
        a.extend_from_slice(extra);
        refused(&a, want);
    };
    // It panicked at src/sim/scenario.rs:253.
    sim(
        &["--scenario", "step", "--duration", "0.05"],
        "invalid --duration = 0.05: allowed at least 0.2 s for --scenario step: the step at 0.1 \
         s and 0.1 s of its response",
    );
    sim(
        &["--scenario", "step", "--duration", "0.199"],
        "invalid --duration = 0.199: allowed at least 0.2 s for --scenario step: the step at \
         0.1 s and 0.1 s of its response",
    );
    // It reported a tracking error the docs define from 1 s on.
    sim(
        &["--scenario", "track", "--duration", "0.5"],
        "invalid --duration = 0.5: allowed at least 1.1 s for --scenario track: the first 1 s, \
         skipped (acquisition), and 0.1 s of tracking error to measure",
    );
    // It measured 1 of 3 frequencies.
    sim(
        &[
            "--scenario",
            "sweep",
            "--sweep",
            "start=20,end=40,step=10,cycles=20,amplitude=2",
            "--duration",
            "1",
        ],
        "invalid --duration = 1: allowed at least 2.167 s for --scenario sweep: the whole sweep \
         plan (a shorter run measures only its first frequencies)",
    );
    sim(
        &[
            "--scenario",
            "sweep",
            "--sweep",
            "start=20,end=40,step=5,amplitude=1,excitation=multisine",
            "--duration",
            "1",
        ],
        "invalid --duration = 1: allowed at least 1.4 s for --scenario sweep: the whole \
         multisine (its transient and analysed periods)",
    );
    sim(
        &["--scenario", "disturbance", "--duration", "0.05"],
        "invalid --duration = 0.05: allowed at least 0.1 s for --scenario disturbance: 0.1 s of \
         stabilization to measure",
    );
    sim(
        &["--scenario", "step", "--duration", "nan"],
        "invalid --duration = NaN: allowed a finite number > 0",
    );
    sim(
        &["--scenario", "step", "--duration", "1e308"],
        "invalid --duration = 1e308: allowed at most 3600 s (every 1 ms tick is recorded)",
    );
    assert!(!out.exists());
    // Exactly the minimum runs.
    let (v, _) = sim_json(
        d.path(),
        "min",
        &[
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--duration",
            "0.2",
        ],
    );
    assert_eq!(v["simulated_s"], 0.2);
}

#[test]
fn fracdiff_bounds_its_work_and_its_lines_before_computing() {
    let args = ["fracdiff", "--order", "0.5", "--dt", "0.001"];
    // 100 001 samples with the whole signal as memory: refused while reading, at once.
    let t = Instant::now();
    let out = run_stdin(&args, std::io::Cursor::new("1\n".repeat(100_001)));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(out.stdout.is_empty());
    assert_eq!(
        err,
        "error: invalid --memory = none (the whole signal): allowed, for more than 100000 \
         samples, at most 99.999 s (99999 samples at --dt 0.001): the work N × memory is \
         bounded at 1e10 multiply-adds (about 10 s); the whole signal is the memory up to \
         100000 samples\n"
    );
    // Ten million samples, endless: refused at the bound, not read to the end.
    let out = run_stdin(
        &args,
        std::io::repeat(b'1').take(u64::MAX).chain(std::io::empty()),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err,
        "error: stdin line 1: longer than 256 bytes: allowed one number per line\n"
    );
    let out = run_stdin(&args, std::fs::File::open("/dev/zero").unwrap());
    assert!(String::from_utf8_lossy(&out.stderr).contains("longer than 256 bytes"));
    // A short memory takes many samples: 300 000 with 10 ms.
    let out = run_stdin(
        &[&args[..], &["--memory", "0.01"]].concat(),
        std::io::Cursor::new("1\n".repeat(300_000)),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(out.stdout.iter().filter(|&&b| b == b'\n').count(), 300_000);
    // A memory too long for the signal: the message gives the one that fits.
    let out = run_stdin(
        &[&args[..], &["--memory", "100"]].concat(),
        std::io::Cursor::new("1\n".repeat(100_001)),
    );
    assert!(String::from_utf8_lossy(&out.stderr).starts_with(
        "error: invalid --memory = 100 (100000 samples): allowed, for more than 100000 samples, \
         at most 99.999 s"
    ));
    assert!(t.elapsed() < Duration::from_secs(120), "{:?}", t.elapsed());
}

// ---- §4 The device checks every command --------------------------------------------------

const WAIT: Duration = Duration::from_secs(2);

fn sim_device() -> (RawLink, ServerHandle<SimDevice>) {
    let (host, dev) = in_process_pair();
    let server =
        DeviceServer::new(SimDevice::new(3).unwrap(), dev, ServerConfig::default()).spawn();
    (RawLink::new(host), server)
}

/// The NACK (code, reason) of a raw command, or a panic naming what came instead.
fn nack(raw: &mut RawLink, k: u8, args: &[u8]) -> (NackCode, String) {
    match raw.call(2, k, args, WAIT).1 {
        Some(Answer::Nack(_, n)) => (n.code, n.reason.as_str().to_string()),
        Some(Answer::Ack(_)) => panic!("type 0x{k:02x} {args:?} was ACKed"),
        None => panic!("type 0x{k:02x} {args:?}: no answer"),
    }
}

fn hello_answered(raw: &mut RawLink) -> bool {
    matches!(raw.call(1, kind::HELLO, &[], WAIT).1, Some(Answer::Ack(_)))
}

fn f64s(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn faults(bit: f64, drop: f64, insert: f64, stall: u32) -> Vec<u8> {
    [f64s(&[bit, drop, insert]), stall.to_le_bytes().to_vec()].concat()
}

#[test]
fn link_faults_out_of_range_are_refused_and_hello_is_always_answered() {
    let (mut raw, _server) = sim_device();
    assert!(hello_answered(&mut raw));
    let o = NackCode::OutOfRange;
    for (args, want) in [
        (
            faults(0.5, 0.0, 0.0, 0),
            "invalid bit_flip_rate = 0.5: allowed a probability per bit in [0, 0.01]",
        ),
        (
            faults(0.0, f64::NAN, 0.0, 0),
            "invalid drop_rate = NaN: allowed a probability per byte in [0, 0.1]",
        ),
        (
            faults(0.0, 0.0, -1.0, 0),
            "invalid insert_rate = -1: allowed a probability per byte in [0, 0.1]",
        ),
        (
            faults(0.0, 0.0, f64::INFINITY, 0),
            "invalid insert_rate = inf: allowed a probability per byte in [0, 0.1]",
        ),
        (
            faults(0.0, 0.0, 0.0, 4_000_000_000),
            "invalid stall_ms = 4000000000: allowed at most 60000 ms",
        ),
        (
            faults(0.0, 1e308, 0.0, 0),
            "invalid drop_rate = 1e308: allowed a probability per byte in [0, 0.1]",
        ),
    ] {
        assert_eq!(
            nack(&mut raw, kind::LINK_FAULTS, &args),
            (o, want.to_string())
        );
        assert!(hello_answered(&mut raw), "{want}");
    }
    // The longest stall allowed mutes the device, until a Hello ends it.
    let (_, a) = raw.call(2, kind::LINK_FAULTS, &faults(0.0, 0.0, 0.0, 60_000), WAIT);
    assert!(a.is_none(), "the stall started before the ACK left: {a:?}");
    let t = Instant::now();
    assert!(hello_answered(&mut raw));
    assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
    // The device CLI gives the same refusal, naming its options.
    refused(
        &["device", "--pty", "--drop-rate", "0.5"],
        "invalid --drop-rate = 0.5: allowed a probability per byte in [0, 0.1]",
    );
    refused(
        &["device", "--pty", "--stall-ms", "4000000000"],
        "invalid --stall-ms = 4000000000: allowed at most 60000 ms",
    );
}

#[test]
fn every_command_field_is_checked_and_named() {
    let (mut raw, _server) = sim_device();
    let (m, o) = (NackCode::Malformed, NackCode::OutOfRange);
    let cases: Vec<(&str, u8, Vec<u8>, NackCode, &str)> = vec![
        (
            "SetMode axis 7",
            kind::SET_MODE,
            vec![7, 0],
            m,
            "invalid axis = 7: allowed 0 (traverse) or 1 (elevation)",
        ),
        (
            "SetMode mode 9",
            kind::SET_MODE,
            vec![0, 9],
            m,
            "invalid mode = 9: allowed 0 off, 1 torque, 2 speed, 3 position, 4 track",
        ),
        (
            "ConfigureChannel divider 0",
            kind::CONFIGURE_CHANNEL,
            vec![0, 0, 1, 1],
            o,
            "invalid divider = 0: allowed an integer >= 1 (frame every divider ms)",
        ),
        (
            "ConfigureChannel signal 99",
            kind::CONFIGURE_CHANNEL,
            vec![1, 0, 1, 99],
            m,
            "invalid signal = 99: allowed an id of the signal catalogue",
        ),
        (
            "ConfigureChannel signal twice",
            kind::CONFIGURE_CHANNEL,
            vec![10, 0, 2, 1, 1],
            m,
            "invalid signal = 1: allowed each signal at most once",
        ),
        (
            "ConfigureChannel 65 signals",
            kind::CONFIGURE_CHANNEL,
            [vec![1, 0, 65], (0..65).collect()].concat(),
            m,
            "invalid signal count = 65: allowed at most 64 signals",
        ),
        (
            "SetGenerator kind 9",
            kind::SET_GENERATOR,
            [vec![0, 9], f64s(&[0.0, 0.0])].concat(),
            m,
            "invalid generator kind = 9: allowed 0 off, 1 step, 2 ramp, 3 sine",
        ),
        (
            "EStop engage 2",
            kind::ESTOP,
            vec![2],
            m,
            "invalid engage = 2: allowed 0 or 1",
        ),
        (
            "Stabilization on 255",
            kind::STABILIZATION,
            vec![255],
            m,
            "invalid on = 255: allowed 0 or 1",
        ),
        (
            "AbortSweep axis 2",
            kind::ABORT_SWEEP,
            vec![2],
            m,
            "invalid axis = 2: allowed 0 (traverse) or 1 (elevation)",
        ),
        (
            "StartSweep loop 4",
            kind::START_SWEEP,
            [
                vec![0],
                f64s(&[20.0, 40.0, 10.0]),
                vec![10, 0],
                f64s(&[0.05]),
                vec![4],
            ]
            .concat(),
            m,
            "invalid loop = 4: allowed 0 (open torque) or 1 (closed speed)",
        ),
        (
            "GetSos which 5",
            kind::GET_SOS,
            vec![0, 5],
            m,
            "invalid which = 5: allowed 0 (controller) or 1 (chain)",
        ),
        (
            "SetChainSos 9 sections",
            kind::SET_CHAIN_SOS,
            vec![0, 9],
            m,
            "invalid chain count = 9: allowed 0 to 8 sections",
        ),
        (
            "SetShaping filter kind 7",
            kind::SET_SHAPING,
            [
                vec![0, 1, 7],
                f64s(&[1.0, 0.0, 0.0]),
                vec![0],
                f64s(&[0.0, 0.0]),
                vec![0],
                f64s(&[0.0]),
            ]
            .concat(),
            m,
            "invalid filter kind = 7: allowed 1 notch, 2 low-pass, 3 second-order low-pass, 4 \
             lead-lag",
        ),
        (
            "SetDemand cut short",
            kind::SET_DEMAND,
            vec![0, 1, 2],
            m,
            "malformed SetDemand: the payload ends inside its fields",
        ),
        (
            "Heartbeat with trailing bytes",
            kind::HEARTBEAT,
            vec![1, 2, 3],
            m,
            "malformed Heartbeat: trailing bytes after its fields",
        ),
        (
            "type 0x7f",
            0x7f,
            vec![],
            NackCode::UnknownCommand,
            "unknown command type 0x7f (this device speaks protocol version 2)",
        ),
        // Values of a valid layout, checked by the simulated unit.
        (
            "StartSweep amplitude 1e308",
            kind::START_SWEEP,
            [
                vec![0],
                f64s(&[20.0, 40.0, 10.0]),
                vec![10, 0],
                f64s(&[1e308]),
                vec![0],
            ]
            .concat(),
            o,
            "invalid amplitude = 1e308: allowed a peak in (0, 18.75] Nm, the axis's torque limit \
             (a larger sine is clipped there and its FRF is not the plant's)",
        ),
        (
            "StartSweep closed loop 5 rad/s",
            kind::START_SWEEP,
            [
                vec![0],
                f64s(&[20.0, 40.0, 10.0]),
                vec![10, 0],
                f64s(&[5.0]),
                vec![1],
            ]
            .concat(),
            o,
            "invalid amplitude = 5: allowed a peak in (0, 2] rad/s, the axis's speed limit (a \
             larger sine is clipped there and its FRF is not the plant's)",
        ),
        (
            "SetDisturbance slot 9",
            kind::SET_DISTURBANCE,
            [vec![0, 9], f64s(&[1.0, 10.0, 0.0])].concat(),
            o,
            "invalid slot = 9: allowed 0..3",
        ),
    ];
    for (what, k, args, code, want) in cases {
        assert_eq!(nack(&mut raw, k, &args), (code, want.to_string()), "{what}");
    }
    // NaN and huge values of the simulator's own commands are refused, each naming itself.
    for (what, k, args, field) in [
        (
            "SetDemand NaN",
            kind::SET_DEMAND,
            [vec![0], f64s(&[f64::NAN])].concat(),
            "demand",
        ),
        (
            "SetDisturbance amplitude NaN",
            kind::SET_DISTURBANCE,
            [vec![0, 0], f64s(&[f64::NAN, 10.0, 0.0])].concat(),
            "amplitude",
        ),
        (
            "SetDisturbance frequency 1e308",
            kind::SET_DISTURBANCE,
            [vec![0, 0], f64s(&[1.0, 1e308, 0.0])].concat(),
            "freq_hz = 1e308",
        ),
        (
            "StartSweep start NaN",
            kind::START_SWEEP,
            [
                vec![0],
                f64s(&[f64::NAN, 40.0, 10.0]),
                vec![10, 0],
                f64s(&[0.05]),
                vec![0],
            ]
            .concat(),
            "start_hz",
        ),
        (
            "StartMultisine amplitude 1e9",
            kind::START_MULTISINE,
            [vec![0], f64s(&[10.0, 50.0, 10.0, 1e9]), vec![2, 0, 1, 0, 0]].concat(),
            "amplitude = 1000000000",
        ),
    ] {
        let (code, reason) = nack(&mut raw, k, &args);
        assert!(
            matches!(code, NackCode::OutOfRange | NackCode::NotAllowed),
            "{what}: {code:?} {reason}"
        );
        assert!(reason.contains(field), "{what}: {reason}");
    }
    // A refused disturbance did not stay in its slot: the next good one is taken.
    let good = [vec![0, 1], f64s(&[0.5, 10.0, 0.0])].concat();
    assert!(matches!(
        raw.call(2, kind::SET_DISTURBANCE, &good, WAIT).1,
        Some(Answer::Ack(_))
    ));
    // Nothing above stopped the device answering a Hello.
    assert!(hello_answered(&mut raw));
}

#[test]
fn the_conformance_check_of_fields_requires_them_named() {
    // The simulator passes the stricter 4.2 (the device kit's tests run it against the kit).
    let (host, dev) = in_process_pair();
    let _server =
        DeviceServer::new(SimDevice::new(5).unwrap(), dev, ServerConfig::default()).spawn();
    let mut raw = RawLink::new(host);
    let mut rec = gimbal_bench::conform::Recorder::default();
    assert!(gimbal_bench::conform::line::run(&mut raw, &mut rec));
    let c = rec
        .checks
        .iter()
        .find(|c| c.id == "4.2")
        .expect("check 4.2");
    assert_eq!(c.outcome, gimbal_bench::conform::Outcome::Pass, "{c:?}");
    assert!(c.evidence.contains("invalid divider = 0"), "{}", c.evidence);
    assert!(c.evidence.contains("stall_ms"), "{}", c.evidence);
}

#[test]
fn a_client_gets_the_reason_of_a_bad_link_fault() {
    let (host, dev) = in_process_pair();
    let _server =
        DeviceServer::new(SimDevice::new(5).unwrap(), dev, ServerConfig::default()).spawn();
    let c = Client::connect(host, ClientConfig::default()).unwrap();
    let e = c
        .call(DeviceCommand::SetLinkFaults(LinkFaults {
            stall_ms: u32::MAX,
            ..Default::default()
        }))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("invalid stall_ms = 4294967295: allowed at most 60000 ms"),
        "{e}"
    );
    assert_eq!(c.hello().protocol_version, 2);
}

// ---- §5 No result that does not mean what it says ----------------------------------------

#[test]
fn a_step_the_loop_never_followed_is_not_stable_and_says_so() {
    let d = tempfile::tempdir().unwrap();
    let (v, err) = sim_json(
        d.path(),
        "kp0",
        &[
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--controller",
            "fopid:kp=0",
        ],
    );
    let step = &v["step"];
    assert_eq!(step["stable"], false, "{v}");
    assert!(step["metrics"]["settling_time_s"].is_null(), "{v}");
    let w = v["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 1, "{v}");
    let w = w[0].as_str().unwrap();
    assert!(w.starts_with("the gyro rate reached at most "), "{w}");
    assert!(w.ends_with(
        "% of the step: the loop did not follow it, so these figures describe no step response"
    ));
    assert_eq!(err, format!("warning: {w}\n"));
    // A loop that follows has no warnings key at all.
    let (v, err) = sim_json(
        d.path(),
        "ok",
        &["--axis", "traverse", "--scenario", "step"],
    );
    assert!(v.get("warnings").is_none(), "{v}");
    assert_eq!(v["step"]["stable"], true);
    assert!(err.is_empty(), "{err}");
}

#[test]
fn a_study_carries_the_warning_of_each_value() {
    let (code, out, err) = run_bin(&[
        "study",
        "--axis",
        "traverse",
        "--controller",
        "fopid:kp=0.6,ki=19,lambda=-0.9",
        "--vary",
        "kp=0:0.6:2",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows[0]["stable"], false);
    assert!(
        rows[0]["warnings"][0]
            .as_str()
            .unwrap()
            .starts_with("the gyro rate reached")
    );
    assert!(rows[1].get("warnings").is_none(), "{}", rows[1]);
    assert!(
        err.starts_with("warning: kp = 0: the gyro rate reached at most "),
        "{err}"
    );
}

#[test]
fn clipped_sweeps_are_refused_or_warned() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let o = out.to_str().unwrap();
    // Amplitude 1e308: the FRF of a saturated sine, with coherence 0.8–0.95 and no warning.
    refused(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "sweep",
            "--sweep",
            "start=20,end=40,step=10,cycles=20,amplitude=1e308",
            "--out",
            o,
        ],
        "invalid --sweep amplitude = 1e308: allowed a peak in (0, 18.75] Nm, the axis's torque \
         limit (a larger sine is clipped there and its FRF is not the plant's)",
    );
    refused_with(
        &[
            "sim",
            "--axis",
            "elevation",
            "--scenario",
            "sweep",
            "--sweep",
            "start=20,end=40,step=5,amplitude=7,excitation=multisine",
            "--out",
            o,
        ],
        &["invalid --sweep amplitude = 7: allowed a peak in (0, 6.25] Nm"],
    );
    assert!(!out.exists());
    // In closed loop within the speed limit but above the acceleration limit (1.5 rad/s at
    // 20 Hz is 188 rad/s², the limit 50): the sine is clipped, and the result says so.
    let (v, err) = sim_json(
        d.path(),
        "clipped",
        &[
            "--axis",
            "traverse",
            "--scenario",
            "sweep",
            "--sweep",
            "start=20,end=40,step=10,cycles=20,amplitude=1.5,loop=speed",
        ],
    );
    let w: Vec<&str> = v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert!(
        w.iter()
            .any(|w| w
                .starts_with("the speed and acceleration limiters changed the speed demand in ")),
        "{w:?}"
    );
    for w in &w {
        assert!(err.contains(&format!("warning: {w}")), "{err}");
    }
    // A small open-loop sweep has none.
    let (v, _) = sim_json(
        d.path(),
        "clean",
        &[
            "--axis",
            "traverse",
            "--scenario",
            "sweep",
            "--sweep",
            "start=20,end=40,step=10,cycles=20,amplitude=2",
        ],
    );
    assert!(v.get("warnings").is_none(), "{v}");
    assert_eq!(v["frf"].as_array().unwrap().len(), 3);
}

#[test]
fn a_record_shorter_than_the_base_motion_says_so() {
    let d = tempfile::tempdir().unwrap();
    let (v, _) = sim_json(
        d.path(),
        "short",
        &[
            "--axis",
            "elevation",
            "--scenario",
            "stewart",
            "--stewart",
            "pitch",
            "--duration",
            "1",
        ],
    );
    let w = v["warnings"][0].as_str().unwrap();
    assert!(
        w.starts_with("the record (1 s) is shorter than one period of the slowest base motion (3.3333333333333335 s)"),
        "{w}"
    );
    assert!(v["stabilization_mrad"].as_f64().unwrap() > 0.0);
}

#[test]
fn mittag_leffler_of_huge_arguments_is_not_zero() {
    let (code, out, err) = run_bin(&["mlf", "--alpha", "0.5", "--", "-2e154", "-1e300", "-1e60"]);
    assert_eq!(code, 0, "{err}");
    let v: Vec<f64> = out.lines().map(|l| l.parse().unwrap()).collect();
    for (x, got) in [2e154, 1e300, 1e60].iter().zip(&v) {
        let want = 1.0 / (x * std::f64::consts::PI.sqrt());
        assert!(((got - want) / want).abs() < 1e-14, "{x}: {got} vs {want}");
    }
    assert_eq!(out.lines().next(), Some("2.8209479177387815e-155"));
    refused_with(
        &["mlf", "--alpha", "2.5", "--", "-1e60"],
        &["invalid z = -1e60+0j", "|z| below 1e50"],
    );
}

#[test]
fn repeated_keys_and_empty_items_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let o = out.to_str().unwrap();
    let sim = |extra: &[&str], want: &str| {
        let mut a = vec!["sim", "--axis", "traverse", "--out", o];
        a.extend_from_slice(extra);
        refused(&a, want);
    };
    sim(
        &[
            "--scenario",
            "sweep",
            "--sweep",
            "start=20,end=40,step=10,amplitude=1,amplitude=2",
        ],
        "invalid --sweep amplitude = 2: allowed each key once (amplitude=1 came first)",
    );
    sim(
        &[
            "--scenario",
            "sweep",
            "--sweep",
            "excitation=multisine,periods=3,periods=4",
        ],
        "invalid --sweep periods = 4: allowed each key once (periods=3 came first)",
    );
    sim(
        &[
            "--scenario",
            "disturbance",
            "--disturbance",
            "freq=10,amplitude=1,freq=20",
        ],
        "invalid --disturbance freq = 20: allowed each key once (freq=10 came first)",
    );
    sim(
        &[
            "--scenario",
            "disturbance",
            "--disturbance",
            "freq=10,,amplitude=1",
        ],
        "invalid --disturbance = freq=10,,amplitude=1: allowed items separated by single ',' \
         (there is an empty one: ',,' or a ',' at an end)",
    );
    sim(
        &["--scenario", "step", "--controller", "fopid:kp=1,,ki=1"],
        "invalid controller spec = fopid:kp=1,,ki=1: allowed KEY=VALUE pairs separated by \
         single commas (there is an empty pair: ',,' or a ',' at an end)",
    );
    sim(
        &["--scenario", "step", "--controller", "fopid:kp=1,ki=1,"],
        "invalid controller spec = fopid:kp=1,ki=1,: allowed KEY=VALUE pairs separated by \
         single commas (there is an empty pair: ',,' or a ',' at an end)",
    );
    sim(
        &[
            "--scenario",
            "step",
            "--filters",
            "notch:f=40,f=50,width=8,depth=-20",
        ],
        "invalid --filters: invalid notch f = 50: allowed each key once (f=40 came first)",
    );
    assert!(!out.exists());
    let tune = |extra: &[&str], want: &str| {
        let mut a = vec!["tune", "--axis", "traverse"];
        a.extend_from_slice(extra);
        refused(&a, want);
    };
    tune(
        &["--bounds", "kp=0:1,kp=0:2"],
        "invalid bounds kp = 0:2: allowed each key once (kp=0:1 came first)",
    );
    tune(
        &["--bounds", "kp=0:1,,ki=0:20"],
        "invalid bounds = kp=0:1,,ki=0:20: allowed items separated by single ',' (there is an \
         empty one: ',,' or a ',' at an end)",
    );
    tune(
        &["--constraints", "gm=6,gm=3"],
        "invalid constraints gm = 3: allowed each key once (gm=6 came first)",
    );
    tune(
        &["--specs", "wc=3,pm=40,wc=5"],
        "invalid specs wc = 5: allowed each key once (wc=3 came first)",
    );
}

// ---- §6 Messages that help ---------------------------------------------------------------

#[test]
fn tune_messages_agree_with_themselves_and_are_one_line() {
    // "invalid step at = 0.1: allowed [0, 0.1] s" for a duration that now runs.
    refused(
        &["tune", "--axis", "traverse", "--duration", "0.15"],
        "invalid --duration = 0.15: allowed [0.2, 60] s",
    );
    // "allowed at least 200" though 50 runs, after the header line: now one line, right.
    refused(
        &["tune", "--axis", "traverse", "--budget", "20"],
        "invalid --budget = 20: allowed [40, 1000000] evaluations for de on this problem (20 \
         for the box and 20 for each integer face it searches too: lambda = -1)",
    );
    refused(
        &[
            "tune",
            "--axis",
            "traverse",
            "--bounds",
            "lambda=-0.99:-0.5",
            "--budget",
            "19",
        ],
        "invalid --budget = 19: allowed [20, 1000000] evaluations for de on this problem",
    );
    let (code, _, err) = run_bin(&[
        "tune",
        "--axis",
        "traverse",
        "--duration",
        "0.2",
        "--budget",
        "40",
        "--seed",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn orders_and_bands_say_one_range() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let o = out.to_str().unwrap();
    for (spec, want) in [
        (
            "fopid:kp=1,order=0",
            "invalid controller order = 0: allowed a whole number in [1, 30]",
        ),
        (
            "fopid:kp=1,order=64",
            "invalid controller order = 64: allowed a whole number in [1, 30]",
        ),
        (
            "fopid:kp=1,wb=-1",
            "invalid controller wb = -1: allowed a band edge > 0 in rad/s",
        ),
        (
            "fopid:kp=1,wh=100",
            "invalid controller wh = 100: allowed only with wb: the band is both wb and wh \
             (rad/s), or neither",
        ),
    ] {
        refused(
            &[
                "sim",
                "--axis",
                "traverse",
                "--scenario",
                "step",
                "--controller",
                spec,
                "--out",
                o,
            ],
            want,
        );
    }
    // Oustaloup orders 23–30, documented as allowed, failed with "invalid gain = NaN".
    for method in ["oustaloup", "refined-oustaloup"] {
        for n in [23, 25, 30] {
            let n = n.to_string();
            let (code, json, err) = run_bin(&[
                "approx", "--method", method, "--alpha", "0.5", "--order", &n, "--json",
            ]);
            assert_eq!(code, 0, "{method} {n}: {err}");
            let v: serde_json::Value = serde_json::from_str(&json).unwrap();
            assert!(
                v["gain"].as_f64().is_some_and(f64::is_finite),
                "{method} {n}"
            );
            assert_eq!(v["stable"], true, "{method} {n}");
        }
    }
    // A controller of order 30 by ORA realizes too.
    let (v, _) = sim_json(
        d.path(),
        "ora30",
        &[
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--controller",
            "fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=oustaloup,order=30",
        ],
    );
    assert!(v["step"]["metrics"]["peak_value"].as_f64().is_some());
}

#[test]
fn values_are_echoed_as_given_short_and_on_one_line() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("x.csv");
    let o = out.to_str().unwrap();
    // 1e308 was echoed as 309 digits.
    refused(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--step",
            "1e308",
            "--out",
            o,
        ],
        "invalid --step = 1e308: allowed a non-zero speed step in deg/s, |step| ≤ 10000",
    );
    refused(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--gyro-period",
            "1e-300",
            "--out",
            o,
        ],
        "invalid --gyro-period = 1e-300: allowed a period in [0.0005, 0.002] s",
    );
    refused(
        &["tune", "--axis", "traverse", "--step", "-1e300"],
        "invalid --step = -1e300: allowed a non-zero speed step in deg/s, |step| ≤ 100",
    );
    refused(
        &["record", "--sim", "--duration", "1e308", "--out", o],
        "invalid --duration = 1e308: allowed a number of seconds in (0, 604800]",
    );
    refused(
        &[
            "approx",
            "--method",
            "oustaloup",
            "--alpha",
            "0.5",
            "--order",
            "30",
            "--wb",
            "1e-300",
            "--wh",
            "1e300",
            "--continuous",
            "--json",
        ],
        "invalid wb = 1e-300: allowed a band edge in [1e-12, 1e12] rad/s",
    );
    // Control characters are shown escaped (an ESC would recolour a terminal).
    refused(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "spin\u{1b}[31m",
            "--out",
            o,
        ],
        "invalid --scenario = spin\\u{1b}[31m: allowed step, sweep, disturbance, stewart or track",
    );
    let piped = run_stdin(
        &["fracdiff", "--order", "0.5", "--dt", "0.001"],
        std::io::Cursor::new(b"1\n2\x003\n".to_vec()),
    );
    assert_eq!(
        String::from_utf8_lossy(&piped.stderr),
        "error: stdin line 2: expected a finite number, got '2\\03'\n"
    );
    // A NaN token in a model file: JSON has no NaN, and the message says so.
    let model = d.path().join("nan.json");
    let text = gimbal_bench::plant::AxisModel::default_for(gimbal_bench::plant::Axis::Traverse)
        .to_json_string();
    let i = text.find("\"inertia_kg_m2\": ").unwrap() + "\"inertia_kg_m2\": ".len();
    let j = i + text[i..].find(',').unwrap();
    std::fs::write(&model, format!("{}NaN{}", &text[..i], &text[j..])).unwrap();
    refused_with(
        &[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--model",
            model.to_str().unwrap(),
            "--out",
            o,
        ],
        &[
            "invalid --model: model file",
            "(JSON has no NaN or infinity; a number is required)",
        ],
    );
    // The same in an FRF file.
    let frf = d.path().join("frf.json");
    std::fs::write(&frf, r#"[{"f_hz": 1, "mag_db": NaN, "phase_deg": 0}]"#).unwrap();
    refused_with(
        &[
            "ident",
            "--frf",
            frf.to_str().unwrap(),
            "--axis",
            "traverse",
            "--out",
            o,
        ],
        &["NaN: JSON has no NaN or infinity"],
    );
    assert!(!out.exists());
}
