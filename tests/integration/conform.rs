//! The conformance suite (`conform`): the simulator conforms, in-process and on a
//! pseudo-terminal, with and without the motion checks; a device that breaks one rule (a
//! watchdog of 500 ms) fails exactly that check; the CLI refuses bad input in one line.

use std::time::Duration;

use gimbal_bench::conform::{self, Options, Outcome};
use gimbal_bench::link::{DeviceServer, Pacing, ServerConfig, in_process_pair};
use gimbal_bench::sim::device::SimDevice;

use crate::support;

fn run_on_sim(config: ServerConfig, opts: Options) -> conform::Report {
    let (host, dev) = in_process_pair();
    let device = SimDevice::new(3).unwrap();
    let _server = DeviceServer::new(device, dev, config).spawn();
    conform::run(host, &opts)
}

#[test]
fn the_simulator_conforms_with_every_check_that_applies() {
    let r = run_on_sim(
        ServerConfig {
            pacing: Pacing::RealTime,
            ..ServerConfig::default()
        },
        Options::default(),
    );
    let table = conform::report::table(&r);
    assert!(r.conforms(), "{table}");
    let (pass, fail, skip) = r.counts();
    assert_eq!(fail, 0, "{table}");
    // Only the real-device check does not apply to the simulator.
    assert_eq!(skip, 1, "{table}");
    assert!(pass >= 45, "{table}");
    assert!(matches!(r.check("6.4").unwrap().outcome, Outcome::Skip(_)));
    for id in ["9.1", "9.5", "11.1", "11.4", "13.1"] {
        assert_eq!(r.check(id).unwrap().outcome, Outcome::Pass, "{table}");
    }
    // Every check has a title and the place of the spec; failures and passes carry evidence.
    for c in &r.checks {
        assert!(
            !c.title.is_empty() && c.spec.starts_with("protocol.md"),
            "{c:?}"
        );
        if !matches!(c.outcome, Outcome::Skip(_)) {
            assert!(!c.evidence.is_empty(), "{c:?}");
        }
    }
    // docs/cli/conform.md lists every check by its id and requirement.
    let doc = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cli/conform.md"),
    )
    .unwrap();
    for c in &r.checks {
        assert!(
            doc.contains(&format!("| {} | {} |", c.id, c.title)),
            "docs/cli/conform.md lacks check {} \"{}\"",
            c.id,
            c.title
        );
    }
    let json: serde_json::Value = serde_json::from_str(&conform::report::json(&r)).unwrap();
    assert_eq!(json["checks"].as_array().unwrap().len(), r.checks.len());
    assert_eq!(json["device"]["kind"], "simulated");
}

#[test]
fn without_motion_the_moving_checks_are_skipped_and_say_why() {
    let r = run_on_sim(
        ServerConfig {
            pacing: Pacing::RealTime,
            ..ServerConfig::default()
        },
        Options {
            motion: false,
            ..Options::default()
        },
    );
    assert!(r.conforms(), "{}", conform::report::table(&r));
    for id in ["8.2", "9.1", "9.2", "9.3", "9.5", "9.6"] {
        match &r.check(id).unwrap().outcome {
            Outcome::Skip(why) => assert!(why.contains("--no-motion"), "{id}: {why}"),
            other => panic!("{id}: {other:?}"),
        }
    }
    // The refusals need no motion and still run.
    assert_eq!(r.check("9.4").unwrap().outcome, Outcome::Pass);
    assert_eq!(r.check("9.7").unwrap().outcome, Outcome::Pass);
}

#[test]
fn a_device_whose_watchdog_waits_500_ms_fails_exactly_that_check() {
    let r = run_on_sim(
        ServerConfig {
            pacing: Pacing::RealTime,
            watchdog: Duration::from_millis(500),
            ..ServerConfig::default()
        },
        Options {
            motion: false,
            ..Options::default()
        },
    );
    assert_eq!(r.failed(), ["13.1"], "{}", conform::report::table(&r));
    assert!(r.check("13.1").unwrap().evidence.contains("ms"));
}

#[test]
fn a_silent_line_is_explained_in_a_person_s_words() {
    // A transport whose other end never answers.
    let (host, _dev) = in_process_pair();
    let r = conform::run(host, &Options::default());
    assert_eq!(r.failed(), ["1.1"]);
    let ev = &r.check("1.1").unwrap().evidence;
    assert!(
        ev.contains("nothing received") && ev.contains("TX and RX"),
        "{ev}"
    );
    assert!(
        r.checks
            .iter()
            .filter(|c| c.id != "1.1")
            .all(|c| matches!(&c.outcome, Outcome::Skip(w) if w.contains("line check"))),
    );
    // Bytes that are no frames: the baud rate or parity.
    let (host, dev) = in_process_pair();
    std::thread::spawn(move || {
        for _ in 0..40 {
            if dev.tx.send(vec![0x55; 64]).is_err() {
                break;
            }
            std::thread::sleep(Duration::from_millis(40));
        }
    });
    let r = conform::run(host, &Options::default());
    let ev = &r.check("1.1").unwrap().evidence;
    assert!(ev.contains("baud rate"), "{ev}");
}

#[test]
fn the_cli_checks_a_pty_device_and_refuses_bad_input_in_one_line() {
    let (_dev, path) = support::device_pty();
    let (code, out, err) = support::run_bin(&["conform", "--port", &path, "--no-motion"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains("0 failed") && out.contains("the device conforms"),
        "{out}"
    );
    let (code, _, err) = support::run_bin(&["conform"]);
    assert_eq!(code, 2);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let (code, _, err) = support::run_bin(&["conform", "--port", "/dev/no-such-port"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("--port") && err.trim().lines().count() == 1,
        "{err}"
    );
    let (code, _, err) = support::run_bin(&["conform", "--sim", "--baud", "7"]);
    assert_ne!(code, 0);
    assert!(err.contains("--baud"), "{err}");
}
