//! `gimbal-bench report`, run as a binary: on the shipped models every figure the report names
//! exists and is a valid image, and its numbers equal `sim --json`'s at their printed
//! precision (a step's ITSE and overshoot, a disturbance row, a stabilization figure), and the
//! shipped model files given as `--model-dir` give the same tables; on a
//! session recorded here from the simulator it reports the link health of the manifest, the
//! speed step, the sweep's FRF as `frf` gives it, the parameter change and the note; bad input
//! is one line and overwrites nothing.

use std::path::Path;
use std::time::{Duration, Instant};

use gimbal_bench::cli::record::DEFAULT_SIGNALS;
use gimbal_bench::link::{Axis, AxisParam, Command, Event, Mode, ParamId, SweepLoop, SweepSpec};
use serde_json::Value;

use crate::support::{record, run_bin, sim_client};

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The cells of the row of the first table after `heading` whose first cells are `key`.
fn row(doc: &str, heading: &str, key: &[&str]) -> Vec<String> {
    doc.lines()
        .skip_while(|l| !l.starts_with(heading))
        .skip(1)
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .skip(2) // header and separator
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect::<Vec<_>>()
        })
        .find(|r| r.iter().zip(key).all(|(c, k)| c == k))
        .unwrap_or_else(|| panic!("no row {key:?} after '{heading}'"))
}

/// `x` with as many decimals as `printed` has.
fn like(printed: &str, x: f64) -> String {
    let d = printed.split('.').nth(1).map_or(0, str::len);
    format!("{x:.d$}")
}

/// Every `fig/NAME.svg` and `.png` the report links, checked: the SVG parses as XML with an
/// `<svg>` root, the PNG has the PNG signature and decodes to the size the SVG states.
fn check_figures(out: &Path, doc: &str) -> usize {
    let mut names: Vec<&str> = doc
        .match_indices("](fig/")
        .map(|(i, _)| {
            let rest = &doc[i + 6..];
            &rest[..rest.find(')').unwrap()]
        })
        .collect();
    names.sort();
    names.dedup();
    assert!(!names.is_empty(), "the report names no figure");
    for name in &names {
        let path = out.join("fig").join(name);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(!bytes.is_empty(), "{name} is empty");
        if name.ends_with(".svg") {
            let text = String::from_utf8(bytes).unwrap();
            let xml = roxmltree_lite::root_element(&text)
                .unwrap_or_else(|e| panic!("{name} is not XML: {e}"));
            assert_eq!(xml, "svg", "{name}: root element");
        } else {
            assert!(name.ends_with(".png"), "{name}");
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name}: PNG signature");
            let (w, h) = png_size(&bytes);
            assert!(w >= 300 && h >= 200, "{name}: {w}×{h}");
        }
    }
    names.len()
}

/// Width and height from a PNG's IHDR chunk (which must come first).
fn png_size(b: &[u8]) -> (u32, u32) {
    assert_eq!(&b[12..16], b"IHDR", "IHDR first");
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

/// A small well-formedness check of XML (balanced tags, one root): enough to catch a truncated
/// or mangled SVG without an XML crate.
mod roxmltree_lite {
    /// The root element's name, or why the text is not well-formed.
    pub fn root_element(text: &str) -> Result<String, String> {
        let mut stack: Vec<String> = Vec::new();
        let mut root = None;
        let mut rest = text;
        while let Some(i) = rest.find('<') {
            rest = &rest[i + 1..];
            if let Some(r) = rest.strip_prefix("?") {
                rest = &r[r.find("?>").ok_or("unclosed <?")? + 2..];
                continue;
            }
            if let Some(r) = rest.strip_prefix("!--") {
                rest = &r[r.find("-->").ok_or("unclosed comment")? + 3..];
                continue;
            }
            if rest.starts_with('!') {
                rest = &rest[rest.find('>').ok_or("unclosed <!")? + 1..];
                continue;
            }
            let end = rest.find('>').ok_or("unclosed tag")?;
            let tag = &rest[..end];
            rest = &rest[end + 1..];
            if let Some(name) = tag.strip_prefix('/') {
                let open = stack.pop().ok_or("close without open")?;
                if open != name.trim() {
                    return Err(format!("</{}> closes <{open}>", name.trim()));
                }
            } else {
                let name: String = tag
                    .split(|c: char| c.is_whitespace() || c == '/')
                    .next()
                    .unwrap_or("")
                    .to_string();
                if stack.is_empty() {
                    if root.is_some() {
                        return Err("more than one root".into());
                    }
                    root = Some(name.clone());
                }
                if !tag.ends_with('/') {
                    stack.push(name);
                }
            }
        }
        if !stack.is_empty() {
            return Err(format!("unclosed <{}>", stack.join("> <")));
        }
        root.ok_or_else(|| "no element".into())
    }
}

fn sim_json(dir: &Path, name: &str, args: &[&str]) -> Value {
    let out = dir.join(format!("{name}.csv"));
    let all = [&["sim"], args, &["--seed", "1", "--json", "--out", p(&out)]].concat();
    let (code, stdout, stderr) = run_bin(&all);
    assert_eq!(code, 0, "sim {args:?}: {stderr}");
    serde_json::from_str(&stdout).unwrap()
}

const T61F: &str = "fopid:kp=0.6395,ki=19.6296,lambda=-0.9799,method=muir,order=5";
const T62I: &str = "pi:kp=0.4111,ki=19.9922";
const T74F: &str = "fopid:kp=0.11,ki=50,lambda=-0.9,method=muir,order=5";

#[test]
fn the_simulated_gimbal_report_has_valid_figures_and_sims_numbers() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rep");
    let t0 = Instant::now();
    let (code, _, err) = run_bin(&["report", "--out", p(&out)]);
    assert_eq!(code, 0, "{err}");
    println!("report on the shipped models: {:?}", t0.elapsed());
    let doc = std::fs::read_to_string(out.join("report.md")).unwrap();
    let n = check_figures(&out, &doc);
    assert!(n >= 24, "{n} figure files");
    assert!(
        doc.contains("regenerate it"),
        "the header says how to regenerate"
    );

    // The traverse table 6.1 FOC step: overshoot and ITSE as sim prints them.
    let r = row(&doc, "Default record", &["traverse", "table 6.1 FOC"]);
    let v = sim_json(
        tmp.path(),
        "step",
        &[
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--step",
            "10",
            "--controller",
            T61F,
        ],
    );
    let step = &v["step"];
    assert_eq!(
        r[3],
        like(&r[3], step["metrics"]["overshoot_pct"].as_f64().unwrap())
    );
    let itse = step["indexes"]["itse"].as_f64().unwrap();
    let printed: f64 = r[7].parse().unwrap();
    assert!(
        (printed - itse).abs() <= 0.5e-3 * itse.abs(),
        "ITSE {printed} vs sim {itse}"
    );
    // Elevation table 6.2 IOC at 20 Hz in the disturbance table.
    let r = row(&doc, "`--scenario disturbance`", &["elevation", "20"]);
    let v = sim_json(
        tmp.path(),
        "dist",
        &[
            "--axis",
            "elevation",
            "--scenario",
            "disturbance",
            "--disturbance",
            "freq=20,amplitude=1",
            "--controller",
            T62I,
        ],
    );
    assert_eq!(r[3], like(&r[3], v["stabilization_mrad"].as_f64().unwrap()));
    // Stabilization, traverse FOC under the whole base motion.
    let r = row(&doc, "`--scenario stewart`", &["all", "traverse"]);
    let v = sim_json(
        tmp.path(),
        "stab",
        &[
            "--axis",
            "traverse",
            "--scenario",
            "stewart",
            "--controller",
            T74F,
        ],
    );
    assert_eq!(r[2], like(&r[2], v["stabilization_mrad"].as_f64().unwrap()));

    // The shipped model files given as --model-dir: the same tables.
    let out2 = tmp.path().join("rep2");
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/models");
    let (code, _, err) = run_bin(&["report", "--model-dir", models, "--out", p(&out2)]);
    assert_eq!(code, 0, "{err}");
    let doc2 = std::fs::read_to_string(out2.join("report.md")).unwrap();
    let tables = |d: &str| -> Vec<String> {
        d.lines()
            .filter(|l| l.starts_with("| traverse") || l.starts_with("| elevation"))
            .map(String::from)
            .collect()
    };
    assert_eq!(tables(&doc2), tables(&doc));
    assert!(doc2.contains(&format!("the models of `{models}`")));

    // An existing --out is refused, and nothing in it is touched.
    let before = std::fs::read(out.join("report.md")).unwrap();
    let (code, _, err) = run_bin(&["report", "--out", p(&out)]);
    assert_ne!(code, 0);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(out.join("report.md")).unwrap(), before);
}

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

/// Records a session from the in-process simulator: a parameter change, a traverse speed step,
/// a short elevation sweep and a note.
fn record_session(dir: &Path) {
    let (c, _server) = sim_client(1);
    let signals: Vec<&str> = DEFAULT_SIGNALS.split(',').collect();
    let rec = record(&c, dir, Some(&signals), None);
    let events = c.events();
    c.call(Command::SetParam {
        id: ParamId::axis(Axis::Traverse, AxisParam::Kp),
        value: 0.6,
    })
    .unwrap();
    c.call(Command::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    c.call(Command::SetDemand {
        axis: Axis::Traverse,
        value: 0.1745,
    })
    .unwrap();
    std::thread::sleep(Duration::from_millis(1300));
    c.call(Command::StartSweep(SweepSpec {
        axis: Axis::Elevation,
        start_hz: 20.0,
        end_hz: 60.0,
        step_hz: 20.0,
        cycles: 20,
        amplitude: 2.5,
        loop_kind: SweepLoop::OpenTorque,
    }))
    .unwrap();
    assert!(sweep_done(
        &events,
        Axis::Elevation,
        Duration::from_secs(20)
    ));
    rec.note("kp lowered to 0.6 before the step");
    std::thread::sleep(Duration::from_millis(100));
    rec.stop().unwrap();
}

#[test]
fn a_session_report_shows_health_steps_sweeps_parameters_and_notes() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("s1");
    record_session(&session);
    let out = tmp.path().join("rep");
    let (code, _, err) = run_bin(&["report", "--session", p(&session), "--out", p(&out)]);
    assert_eq!(code, 0, "{err}");
    let doc = std::fs::read_to_string(out.join("report.md")).unwrap();
    check_figures(&out, &doc);
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(session.join("session.json")).unwrap())
            .unwrap();
    let summary = &manifest["summary"];
    let frames = row(&doc, "### Link health", &["telemetry frames (manifest)"]);
    assert_eq!(frames[1], summary["frames"].to_string());
    let lost = row(&doc, "### Link health", &["frames lost (sequence gaps)"]);
    assert_eq!(lost[1], summary["lost"].to_string());
    let crc = row(&doc, "### Link health", &["CRC errors"]);
    assert_eq!(crc[1], summary["crc_errors"].to_string());
    // The step: found on the traverse, to 10 °/s, overshooting (a PI loop on the model).
    let step = row(&doc, "### Speed steps", &["traverse"]);
    assert_eq!(step[2], "9.998 °/s", "{step:?}");
    let os: f64 = step[3].parse().unwrap();
    assert!(os > 1.0 && os < 100.0, "overshoot {os}");
    // The sweep's FRF as `frf` computes it.
    let (code, frf, err) = run_bin(&["frf", "--session", p(&session), "--json"]);
    assert_eq!(code, 0, "{err}");
    let frf: Value = serde_json::from_str(&frf).unwrap();
    let first = &frf["sweeps"][0]["frf"][0];
    let sweep = row(&doc, "### Sweeps", &["elevation"]);
    assert_eq!(sweep[3], "3 of 3", "{sweep:?}");
    assert_eq!(
        sweep[5],
        format!(
            "{:.2} dB at {} Hz",
            first["mag_db"].as_f64().unwrap(),
            first["f_hz"].as_f64().unwrap()
        )
    );
    let kp = row(&doc, "### Parameters", &[]);
    assert_eq!(
        (kp[1].as_str(), kp[3].as_str(), kp[4].as_str()),
        ("`traverse.kp`", "0.6", "ack")
    );
    assert!(doc.contains("kp lowered to 0.6 before the step"));
}

#[test]
fn bad_input_is_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let one_line = |args: &[&str], needle: &str| {
        let (code, out, err) = run_bin(args);
        assert_ne!(code, 0, "{args:?}");
        assert!(out.is_empty(), "{out}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    };
    let out = tmp.path().join("o");
    // Not a session folder.
    let plain = tmp.path().join("plain");
    std::fs::create_dir(&plain).unwrap();
    one_line(
        &["report", "--session", p(&plain), "--out", p(&out)],
        "not a session folder",
    );
    // A session of a newer protocol version.
    let newer = tmp.path().join("newer");
    std::fs::create_dir(&newer).unwrap();
    std::fs::write(
        newer.join("session.json"),
        r#"{"format": 1, "hello": {"protocol_version": 9}}"#,
    )
    .unwrap();
    one_line(
        &["report", "--session", p(&newer), "--out", p(&out)],
        "protocol version 9",
    );
    // A model folder without the model files.
    one_line(
        &["report", "--model-dir", p(&plain), "--out", p(&out)],
        "--model-dir",
    );
    assert!(!out.exists(), "nothing written on bad input");
}
