//! The device kit (`device-kit/`, C99) seen from the host: its reference firmware, built by
//! `make -C device-kit` and served on a pseudo-terminal, conforms to docs/protocol.md; a build
//! that breaks one rule fails exactly that check; and every host part works against it
//! unchanged — `record`, `sweep --port` with both excitations, `ident --session` (which
//! recovers the inertia and delay the firmware was started with), the sections of a
//! controller and of a filter chain through the client, and the console.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use gimbal_bench::conform::{self, Options, Outcome};
use gimbal_bench::control::FopidParams;
use gimbal_bench::link::{
    Axis, AxisParam, Capabilities, Client, ClientConfig, DeviceKind, ParamId, SosWhich,
    StatusFlags, WireSos, serial,
};

use crate::support::{self, Reap};

fn kit() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("device-kit")
}

/// Builds the kit once per test process (the host's gcc and make, present on every machine
/// of this kind); panics with make's output when the build fails.
fn built() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let out = std::process::Command::new("make")
            .arg("-C")
            .arg(kit())
            .args([
                "-s",
                "build/reference-device",
                "build/reference-device-broken",
            ])
            .output()
            .expect("running make (the device kit needs gcc and make)");
        assert!(
            out.status.success(),
            "make -C device-kit failed:\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        kit().join("build")
    })
}

/// The reference firmware on a pty with `args`; returns it and the pty path.
fn reference(args: &[&str]) -> (Reap, String) {
    let bin = built().join("reference-device");
    support::pty_program(bin.to_str().unwrap(), args)
}

fn connect(path: &str) -> Client {
    let transport = serial::open(path, gimbal_bench::link::DEFAULT_BAUD).unwrap();
    Client::connect(transport, ClientConfig::default()).unwrap()
}

#[test]
fn the_reference_firmware_conforms_to_the_protocol() {
    let (_dev, path) = reference(&[]);
    let transport = serial::open(&path, gimbal_bench::link::DEFAULT_BAUD).unwrap();
    let r = conform::run(transport, &Options::default());
    let table = conform::report::table(&r);
    assert!(r.conforms(), "{table}");
    let d = r.device.as_ref().unwrap();
    assert_eq!(d.kind, "real");
    let caps = Capabilities(d.capabilities);
    assert!(caps.has(Capabilities::SOS | Capabilities::MULTISINE | Capabilities::SWEEP));
    assert!(
        !caps.has(Capabilities::SHAPING),
        "the kit designs no filters"
    );
    // What a real device must do and the simulator need not: refuse the simulator's signals.
    assert_eq!(r.check("6.4").unwrap().outcome, Outcome::Pass, "{table}");
    // The excitations and the sections are the kit's own code, checked sample for sample.
    for id in ["9.1", "9.5", "11.1", "11.3", "11.4", "11.5", "13.1"] {
        assert_eq!(r.check(id).unwrap().outcome, Outcome::Pass, "{id}\n{table}");
    }
    assert!(
        r.check("11.4").unwrap().evidence.contains("status bit 7"),
        "the kit does not realize s^λ itself: {table}"
    );
}

#[test]
fn a_reference_firmware_built_to_break_the_watchdog_fails_exactly_that_check() {
    let bin = built().join("reference-device-broken");
    let (_dev, path) = support::pty_program(bin.to_str().unwrap(), &[]);
    let transport = serial::open(&path, gimbal_bench::link::DEFAULT_BAUD).unwrap();
    let r = conform::run(
        transport,
        &Options {
            motion: false,
            ..Options::default()
        },
    );
    assert_eq!(r.failed(), ["13.1"], "{}", conform::report::table(&r));
    let ev = &r.check("13.1").unwrap().evidence;
    assert!(ev.contains("500 ms") || ev.contains("50"), "{ev}");
}

#[test]
fn controller_and_chain_sections_reach_the_firmware_and_come_back_in_force() {
    let (_dev, path) = reference(&[]);
    let c = connect(&path);
    assert_eq!(c.hello().kind, DeviceKind::Real);
    // The thesis's elevation FOC, Muir N = 5: parameters, then its sections.
    let p = FopidParams {
        kp: 0.4141,
        ki: 14.5674,
        lambda: -0.9481,
        ..FopidParams::default()
    };
    let applied = c.apply_controller(Axis::Elevation, &p).unwrap();
    let sos = applied.sos.expect("the kit takes sections");
    let got = c.get_sos(Axis::Elevation, SosWhich::Controller).unwrap();
    assert_eq!(got, sos);
    let (integral, derivative) = match sos {
        WireSos::Controller {
            integral,
            derivative,
        } => (integral, derivative),
        other => panic!("{other:?}"),
    };
    let want = gimbal_bench::control::integral_sos(&p, 1e-3).unwrap();
    let want = gimbal_bench::link::WireSections::from_sos(&want, "integral").unwrap();
    // A double-precision kit runs exactly the coefficients sent.
    assert_eq!(integral, want);
    assert!(derivative.is_empty());
    for (id, v) in &applied.params {
        assert_eq!(c.get_param(*id).unwrap(), *v, "{id}");
    }
    // A realization parameter alone leaves the sections stale until the next upload.
    c.configure_channel(
        gimbal_bench::link::ChannelConfig::new(
            10,
            &[gimbal_bench::link::SignalId::axis(
                Axis::Elevation,
                gimbal_bench::link::AxisSignal::Mode,
            )],
        )
        .unwrap(),
    )
    .unwrap();
    let lambda = ParamId::axis(Axis::Elevation, AxisParam::Lambda);
    c.set_param(lambda, -0.9).unwrap();
    let stale = |c: &Client| {
        let rx = c.telemetry();
        while rx.try_recv().is_ok() {}
        let s = rx.recv_timeout(Duration::from_millis(500)).unwrap();
        s.status
            .axis_has(Axis::Elevation, StatusFlags::SECTIONS_STALE)
    };
    assert!(stale(&c));
    c.set_controller_sos(
        Axis::Elevation,
        &FopidParams {
            lambda: -0.9,
            ..p.clone()
        },
    )
    .unwrap();
    assert!(!stale(&c));
    // A filter chain goes as sections to a unit without loop-shaping filters of its own.
    let shaping = gimbal_bench::shaping::Shaping {
        filters: vec![gimbal_bench::shaping::FilterSpec::notch(45.0, 10.0, -20.0).unwrap()],
        observer: None,
    };
    assert!(c.shaping_supported().is_err());
    assert_eq!(c.set_shaping(Axis::Elevation, &shaping).unwrap(), shaping);
    let WireSos::Chain(chain) = c.get_sos(Axis::Elevation, SosWhich::Chain).unwrap() else {
        panic!("not a chain");
    };
    assert_eq!(chain.len(), 1);
    // An observer it cannot run is refused here, never sent.
    let with_observer = gimbal_bench::shaping::Shaping {
        observer: Some(gimbal_bench::shaping::ObserverSpec {
            inertia_kg_m2: 0.01,
            delay_s: 0.004,
            order: 2,
            cutoff_hz: 20.0,
        }),
        ..shaping
    };
    let e = c.set_shaping(Axis::Elevation, &with_observer).unwrap_err();
    assert!(e.to_string().contains("observer"), "{e}");
}

/// Runs the binary, asserting success; returns stdout.
fn ok(args: &[&str]) -> String {
    let (code, out, err) = support::run_bin(args);
    assert_eq!(code, 0, "gimbal-bench {}: {err}", args.join(" "));
    out
}

#[test]
fn record_sweep_and_ident_work_on_the_reference_firmware() {
    // A unit of known inertia and delay: ident must find them again.
    let (j, delay) = (0.05, 0.004);
    let (_dev, path) = reference(&[
        "--inertia",
        "0.05",
        "--delay",
        "0.004",
        "--resonance",
        "45,0.03",
        "--torque-limit",
        "5",
    ]);
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let out = ok(&[
        "record",
        "--port",
        &path,
        "--duration",
        "0.5",
        "--out",
        rec.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(v["frames"].as_u64().unwrap() >= 400, "{out}");
    // Both excitations through the client, each recorded as a session.
    let stepped = dir.path().join("stepped");
    let out = ok(&[
        "sweep",
        "--port",
        &path,
        "--axis",
        "traverse",
        "--sweep",
        "start=10,end=40,step=10,cycles=10,amplitude=0.5,settle=2",
        "--out",
        stepped.to_str().unwrap(),
        "--json",
    ]);
    let sw: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(sw["frf"].as_array().unwrap().len(), 4, "{out}");
    let multi = dir.path().join("multi");
    ok(&[
        "sweep",
        "--port",
        &path,
        "--axis",
        "traverse",
        "--sweep",
        "excitation=multisine,start=2,end=150,step=1,amplitude=0.5,periods=4,transient=1",
        "--out",
        multi.to_str().unwrap(),
        "--json",
    ]);
    let model = dir.path().join("ident.json");
    let out = ok(&[
        "ident",
        "--session",
        multi.to_str().unwrap(),
        "--axis",
        "traverse",
        "--out",
        model.to_str().unwrap(),
        "--json",
    ]);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    let got_j = m["inertia_kg_m2"].as_f64().unwrap();
    let got_delay = m["delay_s"].as_f64().unwrap();
    eprintln!(
        "ident on the reference firmware: J {got_j:.6} ({:+.2} %), delay {:.4} ms ({:+.3} ms)",
        (got_j / j - 1.0) * 100.0,
        got_delay * 1e3,
        (got_delay - delay) * 1e3
    );
    assert!((got_j / j - 1.0).abs() < 0.03, "J {got_j}: {out}");
    assert!(
        (got_delay - delay).abs() < 0.5e-3,
        "delay {got_delay}: {out}"
    );
}

/// The console on the reference firmware (`--port`): a controller field applied is followed by
/// the controller's sections, and the Filters tab's chain goes as sections.
#[cfg(feature = "gui")]
#[test]
fn the_console_applies_controller_and_filters_to_the_reference_firmware() {
    use crate::gui_app::{connected, harness_for, step_until};
    use gimbal_bench::gui::backend::BackendChoice;
    use gimbal_bench::gui::log::LogKind;

    let (_dev, path) = reference(&[]);
    let mut h = harness_for(
        BackendChoice::Serial {
            port: path.clone(),
            baud: gimbal_bench::link::DEFAULT_BAUD,
        },
        None,
    );
    connected(&mut h);
    let lambda = ParamId::axis(Axis::Traverse, AxisParam::Lambda);
    step_until(&mut h, "params read", |a| {
        a.controller[0]
            .fields
            .get(&lambda.0)
            .is_some_and(|f| f.acked.is_some())
    });
    // A fractional integral: the structure PI^λ first (the kit boots as an integer PI).
    let structure = ParamId::axis(Axis::Traverse, AxisParam::ControllerStructure);
    gimbal_bench::gui::controller::apply_field(h.state_mut(), structure, "1").unwrap();
    gimbal_bench::gui::controller::apply_field(h.state_mut(), lambda, "-0.95").unwrap();
    step_until(&mut h, "the sections uploaded", |a| {
        a.pending_count() == 0
            && a.log
                .entries()
                .any(|e| e.text.contains("runs a controller of"))
    });
    assert!(
        !h.state()
            .status
            .axis_has(Axis::Traverse, StatusFlags::SECTIONS_STALE)
    );
    let shaping = gimbal_bench::shaping::Shaping {
        filters: vec![gimbal_bench::shaping::FilterSpec::LowPass1 { f_hz: 200.0 }],
        observer: None,
    };
    assert!(h.state_mut().apply_shaping(Axis::Traverse, &shaping));
    step_until(&mut h, "the chain acknowledged", |a| {
        a.filters[0].acked.as_ref() == Some(&shaping)
    });
    assert!(h.state().log.entries().all(|e| e.kind != LogKind::Error));
}
