//! A damaged session never reads as a clean one. Real recordings of the simulated servo unit,
//! damaged as a file can be — cut after a chunk or to its file magic, a chunk removed,
//! repeated or swapped, a byte flipped, the index or the summary gone — and read by every
//! reader: `export` says what it lost (frames and seconds, against the manifest) and writes
//! only rows of the intact recording, in order, never with a time jump; `frf` keeps the
//! frequencies a gap does not cut; `validate` skips a gap and says so; the review, the report
//! and the library say the same; a newer format or protocol is refused by each in one line.
//! Then a property test over random damage.

use std::path::Path;
use std::time::Duration;

use gimbal_bench::link::Axis;
use gimbal_bench::plant::AxisModel;
use gimbal_bench::session::format::{FILE_MAGIC, Parse, parse_chunk};
use gimbal_bench::session::{LossKind, SessionReader, StreamItem, decode};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use serde_json::Value;

use crate::support::{record, run_bin, sim_client, traverse_speed_step};

const SIGNALS: [&str; 4] = [
    "traverse.mode",
    "traverse.speed_demand",
    "traverse.torque_command",
    "traverse.gyro_rate",
];

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// Records about `ms` milliseconds of the simulated unit at 1 kHz, with a speed step at 0.2 s
/// and another at half time.
fn record_steps(dir: &Path, seed: u64, ms: u64) {
    let (c, server) = sim_client(seed);
    let rec = record(&c, dir, Some(&SIGNALS), None);
    std::thread::sleep(Duration::from_millis(200));
    traverse_speed_step(&c, 0.2);
    std::thread::sleep(Duration::from_millis(ms / 2));
    traverse_speed_step(&c, -0.1);
    std::thread::sleep(Duration::from_millis(ms / 2));
    rec.stop().unwrap();
    drop(c);
    let _ = server.stop();
}

/// The chunks of a `telemetry.bin`, whole (header and payload).
fn file_chunks(data: &[u8]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut pos = FILE_MAGIC.len();
    while let Parse::Chunk { total, .. } = parse_chunk(&data[pos..]) {
        out.push(data[pos..pos + total].to_vec());
        pos += total;
    }
    assert_eq!(pos, data.len(), "an intact recording is chunks end to end");
    out
}

fn chunk_host_us(chunk: &[u8]) -> u64 {
    u64::from_le_bytes(chunk[4..12].try_into().unwrap())
}

/// A copy of the session `from` at `to`, its telemetry made of `chunks` (or left as it is).
fn copy_session(from: &Path, to: &Path, chunks: Option<&[Vec<u8>]>) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
    if let Some(chunks) = chunks {
        let mut data = FILE_MAGIC.to_vec();
        for c in chunks {
            data.extend_from_slice(c);
        }
        std::fs::write(to.join("telemetry.bin"), data).unwrap();
    }
}

/// `export --csv`: the JSON line, stderr, and the rows (time first) as text.
fn export(dir: &Path, csv: &Path) -> (Value, String, Vec<String>) {
    let (code, out, err) = run_bin(&["export", "--session", p(dir), "--csv", p(csv)]);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"));
    let text = std::fs::read_to_string(csv).unwrap();
    let rows = text.lines().skip(1).map(str::to_string).collect();
    (v, err, rows)
}

/// Whether `part` is `whole` with some rows left out, in order.
fn is_subsequence(part: &[String], whole: &[String]) -> bool {
    let mut it = whole.iter();
    part.iter().all(|r| it.any(|w| w == r))
}

/// The device time column never goes back and never jumps more than `max_s`.
fn assert_time_sane(rows: &[String], max_s: f64) {
    let t: Vec<f64> = rows
        .iter()
        .map(|r| r.split(',').next().unwrap().parse().unwrap())
        .collect();
    for w in t.windows(2) {
        assert!(w[1] > w[0], "time went back: {} → {}", w[0], w[1]);
        assert!(w[1] - w[0] < max_s, "time jumped: {} → {}", w[0], w[1]);
    }
}

/// The file chunk that holds the frame at device time `t_s` (or the first after it).
fn chunk_at_device_time(dir: &Path, chunks: &[Vec<u8>], t_s: f64) -> usize {
    let r = SessionReader::open(dir).unwrap();
    let mut host = None;
    r.decode_items(|h, item| {
        if let StreamItem::Telemetry(s) = item
            && host.is_none()
            && s.time_us as f64 / 1e6 >= t_s
        {
            host = Some(h);
        }
    });
    let h = host.expect("a frame at that time");
    chunks.iter().position(|c| chunk_host_us(c) == h).unwrap()
}

#[test]
fn export_says_what_every_damage_lost_and_reads_clean_only_when_intact() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("intact");
    record_steps(&base, 21, 1200);
    let (v, err, intact) = export(&base, &tmp.path().join("intact.csv"));
    let frames = v["rows"].as_u64().unwrap();
    assert_eq!(v["recovered_cleanly"], true, "{v}");
    assert_eq!(v["frames_expected"].as_u64(), Some(frames));
    assert_eq!(
        (v["frames_lost"].as_u64(), v["gaps"].as_u64()),
        (Some(0), Some(0))
    );
    assert!(err.is_empty(), "{err}");
    assert_time_sane(&intact, 0.0011);
    let chunks = file_chunks(&std::fs::read(base.join("telemetry.bin")).unwrap());
    let n = chunks.len();
    assert!(n > 40, "{n} chunks");

    struct Case {
        name: &'static str,
        /// Rows as the intact recording's, exactly (nothing lost, the damage put right).
        same_rows: bool,
        /// Words stderr must hold.
        says: &'static [&'static str],
    }
    type Damage<'a> = Box<dyn Fn(&Path) + 'a>;
    let cases: Vec<(Case, Damage<'_>)> = vec![
        (
            Case {
                name: "cut after a chunk",
                same_rows: false,
                says: &["ends early", "summary counts"],
            },
            Box::new(|d: &Path| copy_session(&base, d, Some(&chunks[..n / 2]))),
        ),
        (
            Case {
                name: "cut to the file magic",
                same_rows: false,
                says: &["ends early", "0 were read"],
            },
            Box::new(|d: &Path| copy_session(&base, d, Some(&[]))),
        ),
        (
            Case {
                name: "a chunk removed from the middle",
                same_rows: false,
                says: &["chunks the index lists", "missing from telemetry.bin"],
            },
            Box::new(|d: &Path| {
                let mut c = chunks.clone();
                c.remove(n / 2);
                copy_session(&base, d, Some(&c));
            }),
        ),
        (
            Case {
                name: "a chunk repeated",
                same_rows: true,
                says: &["found twice", "repeat skipped"],
            },
            Box::new(|d: &Path| {
                let mut c = chunks.clone();
                c.insert(n / 2 + 1, chunks[n / 2].clone());
                copy_session(&base, d, Some(&c));
            }),
        ),
        (
            Case {
                name: "two chunks swapped",
                same_rows: true,
                says: &["out of order", "put back"],
            },
            Box::new(|d: &Path| {
                let mut c = chunks.clone();
                c.swap(n / 2, n / 2 + 1);
                copy_session(&base, d, Some(&c));
            }),
        ),
        (
            Case {
                name: "a byte flipped",
                same_rows: false,
                says: &["damaged bytes"],
            },
            Box::new(|d: &Path| {
                copy_session(&base, d, None);
                let path = d.join("telemetry.bin");
                let mut data = std::fs::read(&path).unwrap();
                let mid = data.len() / 2;
                data[mid] ^= 0x20;
                std::fs::write(&path, data).unwrap();
            }),
        ),
        (
            Case {
                name: "a chunk removed and the index gone",
                same_rows: false,
                says: &[
                    "missing from the recording",
                    "summary says the link lost none",
                ],
            },
            Box::new(|d: &Path| {
                let mut c = chunks.clone();
                c.remove(n / 3);
                copy_session(&base, d, Some(&c));
                std::fs::remove_file(d.join("index.bin")).unwrap();
            }),
        ),
        (
            Case {
                name: "cut after a chunk, the index cut alike",
                same_rows: false,
                says: &["summary counts", "nothing in the file marks where"],
            },
            Box::new(|d: &Path| {
                copy_session(&base, d, Some(&chunks[..n / 2]));
                let index = std::fs::read(d.join("index.bin")).unwrap();
                std::fs::write(d.join("index.bin"), &index[..16 * (n / 2)]).unwrap();
            }),
        ),
        (
            Case {
                name: "a chunk removed from a session not closed",
                same_rows: false,
                says: &["missing from telemetry.bin", "not closed cleanly"],
            },
            Box::new(|d: &Path| {
                let mut c = chunks.clone();
                c.remove(n / 2);
                copy_session(&base, d, Some(&c));
                let mpath = d.join("session.json");
                let mut m: Value = serde_json::from_slice(&std::fs::read(&mpath).unwrap()).unwrap();
                m.as_object_mut().unwrap().remove("summary");
                std::fs::write(&mpath, m.to_string()).unwrap();
            }),
        ),
    ];
    for (i, (case, damage)) in cases.iter().enumerate() {
        let dir = tmp.path().join(format!("case-{i}"));
        damage(&dir);
        let (v, err, rows) = export(&dir, &tmp.path().join(format!("case-{i}.csv")));
        println!(
            "{}: {} rows, {} frames lost ({} s), {} gaps; {}",
            case.name,
            v["rows"],
            v["frames_lost"],
            v["seconds_lost"],
            v["gaps"],
            err.lines().next().unwrap_or("")
        );
        assert_eq!(v["recovered_cleanly"], false, "{}: {v}", case.name);
        for w in case.says {
            assert!(err.contains(w), "{}: stderr lacks `{w}`: {err}", case.name);
        }
        assert!(
            err.lines().all(|l| l.starts_with("note: ")),
            "{}: {err}",
            case.name
        );
        assert!(
            is_subsequence(&rows, &intact),
            "{}: rows not the intact ones",
            case.name
        );
        assert_time_sane(&rows, 1.0);
        if case.same_rows {
            assert_eq!(rows, intact, "{}", case.name);
        } else {
            assert!(rows.len() < intact.len(), "{}", case.name);
        }
        // Every frame missing is accounted for, where the summary says how many there were.
        if v["frames_expected"].is_u64() {
            let lost = v["frames_lost"].as_u64().unwrap();
            assert_eq!(
                rows.len() as u64 + lost,
                frames,
                "{}: {} rows + {lost} lost",
                case.name,
                rows.len()
            );
        }
        // The reader's own report says the same.
        let r = SessionReader::open(&dir).unwrap();
        let d = decode(&r);
        assert_eq!(d.samples.len(), rows.len());
        assert!(!d.integrity.clean && !d.integrity.remarks.is_empty());
    }
}

#[test]
fn a_newer_format_or_protocol_is_refused_by_every_reader_in_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("s");
    record_steps(&base, 22, 300);
    let model = tmp.path().join("model.json");
    std::fs::write(
        &model,
        AxisModel::default_for(Axis::Traverse).to_json_string(),
    )
    .unwrap();
    for (name, key, value, says) in [
        (
            "format",
            "format",
            serde_json::json!(2),
            "session format 2 is newer",
        ),
        (
            "protocol",
            "hello",
            serde_json::json!({"protocol_version": 9, "kind": "simulated"}),
            "protocol version 9, newer",
        ),
    ] {
        let dir = tmp.path().join(name);
        copy_session(&base, &dir, None);
        let mpath = dir.join("session.json");
        let mut m: Value = serde_json::from_slice(&std::fs::read(&mpath).unwrap()).unwrap();
        m[key] = value;
        std::fs::write(&mpath, m.to_string()).unwrap();
        let d = p(&dir);
        let out = tmp.path().join(format!("{name}-out.json"));
        let csv = tmp.path().join(format!("{name}.csv"));
        for args in [
            vec!["export", "--session", d, "--json"],
            vec!["export", "--session", d, "--csv", p(&csv)],
            vec!["frf", "--session", d],
            vec![
                "ident",
                "--session",
                d,
                "--axis",
                "traverse",
                "--out",
                p(&out),
            ],
            vec!["validate", "--model", p(&model), "--session", d],
            vec!["report", "--session", d, "--out", p(&out)],
        ] {
            let (code, stdout, err) = run_bin(&args);
            assert_ne!(code, 0, "{args:?} read it: {stdout}");
            assert!(stdout.is_empty(), "{args:?}: {stdout}");
            let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
            assert_eq!(lines.len(), 1, "{args:?}: {err}");
            assert!(lines[0].contains(says), "{args:?}: {}", lines[0]);
            assert!(!out.exists() && !csv.exists(), "{args:?} wrote something");
        }
        assert!(SessionReader::open(&dir).is_err());
        assert!(gimbal_bench::review::load(&dir).is_err());
        let listed = gimbal_bench::session::library::read_session(&dir);
        assert!(
            listed.info.as_ref().is_err_and(|e| e.contains(says)),
            "{:?}",
            listed.info.err()
        );
    }
}

/// The FRF JSON's points of a sweep, by frequency.
fn points(sweep: &Value) -> Vec<(f64, Value)> {
    sweep["frf"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["f_hz"].as_f64().unwrap(), p.clone()))
        .collect()
}

#[test]
fn an_frf_across_a_gap_keeps_the_frequencies_the_gap_does_not_cut() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("sweep");
    // 20, 40 and 60 Hz, 20 cycles each of which 10 settle: samples 0–999, 1000–1499 (its
    // analysis window 1250–1499) and 1500–1832.
    let (code, _, err) = run_bin(&[
        "sweep",
        "--sim",
        "--axis",
        "elevation",
        "--sweep",
        crate::sweep_cli::PLAN,
        "--json",
        "--out",
        p(&base),
    ]);
    assert_eq!(code, 0, "{err}");
    let frf = |dir: &Path| -> (Value, String) {
        let (code, out, err) = run_bin(&["frf", "--session", p(dir), "--json"]);
        assert_eq!(code, 0, "{err}");
        (serde_json::from_str(out.trim()).unwrap(), err)
    };
    let (intact, err) = frf(&base);
    assert!(err.is_empty(), "{err}");
    assert_eq!(intact["integrity"]["clean"], true);
    let sweep = &intact["sweeps"][0];
    assert_eq!(sweep["complete"], true);
    let all = points(sweep);
    assert_eq!(all.len(), 3);
    let t0 = sweep["start_device_time_s"].as_f64().unwrap();
    let chunks = file_chunks(&std::fs::read(base.join("telemetry.bin")).unwrap());

    // A chunk gone from the 40 Hz analysis window: 20 and 60 Hz stand, exactly as intact.
    let k = chunk_at_device_time(&base, &chunks, t0 + 1.35);
    let gap = tmp.path().join("gap");
    let mut c = chunks.clone();
    c.remove(k);
    copy_session(&base, &gap, Some(&c));
    let (v, err) = frf(&gap);
    println!("{err}");
    let s = &v["sweeps"][0];
    assert_eq!(v["integrity"]["clean"], false);
    assert_eq!(s["complete"], false);
    assert_eq!(s["end"], "completed", "the device ran it to its end");
    let kept = points(s);
    assert_eq!(
        kept.iter().map(|k| k.0).collect::<Vec<_>>(),
        vec![20.0, 60.0],
        "{s}"
    );
    for (f, q) in &kept {
        let want = &all.iter().find(|a| a.0 == *f).unwrap().1;
        assert_eq!(q, want, "{f} Hz");
    }
    // The gap overlaps the 40 Hz window (a chunk holds 20 ms or more of frames).
    let g = &s["gaps"][0];
    let (a, n) = (
        g["from_sample"].as_u64().unwrap(),
        g["samples"].as_u64().unwrap(),
    );
    assert!(a < 1500 && a + n > 1250, "{g}");
    assert!(err.contains("missing from telemetry.bin"), "{err}");
    assert!(err.contains("samples missing"), "{err}");
    assert!(
        err.contains("the frequencies they cut are left out"),
        "{err}"
    );

    // Repeated and swapped chunks inside the sweep: put right, the FRF exactly as intact.
    let fixed = tmp.path().join("fixed");
    let mut c = chunks.clone();
    c.insert(k + 1, chunks[k].clone());
    c.swap(k - 10, k - 9);
    copy_session(&base, &fixed, Some(&c));
    let (v, err) = frf(&fixed);
    assert_eq!(v["sweeps"][0]["frf"], sweep["frf"]);
    assert_eq!(v["sweeps"][0]["complete"], true);
    assert!(
        err.contains("found twice") && err.contains("out of order"),
        "{err}"
    );

    // Cut in the 60 Hz step: the frequencies before it.
    let k60 = chunk_at_device_time(&base, &chunks, t0 + 1.7);
    let cut = tmp.path().join("cut");
    copy_session(&base, &cut, Some(&chunks[..k60]));
    let (v, err) = frf(&cut);
    let s = &v["sweeps"][0];
    assert_eq!(s["end"], "recording_ended");
    assert_eq!(
        points(s).iter().map(|k| k.0).collect::<Vec<_>>(),
        vec![20.0, 40.0]
    );
    assert!(err.contains("ends early"), "{err}");
}

/// `validate --json` on `dir` with the shipped traverse model.
fn validate_json(dir: &Path, model: &Path) -> (Value, String) {
    let (code, out, err) = run_bin(&[
        "validate",
        "--model",
        p(model),
        "--session",
        p(dir),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    (serde_json::from_str(out.trim()).unwrap(), err)
}

#[test]
fn a_validation_skips_a_gap_and_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("steps");
    record_steps(&base, 23, 2000);
    let model = tmp.path().join("model.json");
    std::fs::write(
        &model,
        AxisModel::default_for(Axis::Traverse).to_json_string(),
    )
    .unwrap();
    let (intact, _) = validate_json(&base, &model);
    let rms = intact["rms_pct"].as_f64().unwrap();
    println!("intact: rms {rms:.2} %");
    assert!(intact["gaps"].as_array().unwrap().is_empty());
    let chunks = file_chunks(&std::fs::read(base.join("telemetry.bin")).unwrap());
    // The chunks where the second step's demand first shows: it changes inside the gap.
    let r = SessionReader::open(&base).unwrap();
    let demand = gimbal_bench::link::SignalId::from_name("traverse.speed_demand").unwrap();
    let t_step = decode(&r)
        .samples
        .iter()
        .find(|s| s.get(demand).is_some_and(|v| v < -0.05))
        .unwrap()
        .time_us as f64
        / 1e6;
    let k = chunk_at_device_time(&base, &chunks, t_step - 0.002);
    let mut c = chunks.clone();
    c.drain(k..k + 2);
    let stepped = tmp.path().join("gap-at-step");
    copy_session(&base, &stepped, Some(&c));
    let (v, err) = validate_json(&stepped, &model);
    let gaps = v["gaps"].as_array().unwrap();
    println!(
        "gap at the step: rms {:.2} %, {} of {} frames compared; {gaps:?}",
        v["rms_pct"], v["frames_compared"], v["frames"]
    );
    assert_eq!(gaps.len(), 1, "{v}");
    assert_eq!(gaps[0]["cause"], "chunks missing from telemetry.bin");
    assert_eq!(gaps[0]["inputs_changed"], true);
    assert!(gaps[0]["frames"].as_u64().unwrap() >= 20);
    assert!(
        v["steps"].as_array().unwrap().iter().any(|s| s["skipped"]
            .as_str()
            .is_some_and(|w| w.contains("after a gap"))),
        "{v}"
    );
    assert!(v["frames_compared"].as_u64() < v["frames"].as_u64());
    let with_gap = v["rms_pct"].as_f64().unwrap();
    assert!(with_gap < 2.0 * rms + 0.5, "{with_gap} % against {rms} %");
    assert!(err.contains("missing from telemetry.bin"), "{err}");
    // A gap in a steady stretch: the inputs did not change across it, so all is compared.
    let k = chunks.len() - 10;
    let mut c = chunks.clone();
    c.remove(k);
    let steady = tmp.path().join("gap-steady");
    copy_session(&base, &steady, Some(&c));
    let (v, _) = validate_json(&steady, &model);
    assert_eq!(v["gaps"][0]["inputs_changed"], false, "{v}");
    assert!((v["rms_pct"].as_f64().unwrap() - rms).abs() < 0.5 + 0.2 * rms);
    // A repeated chunk: no time jump, nothing lost, the same figures.
    let mut c = chunks.clone();
    c.insert(k, chunks[k - 1].clone());
    let repeated = tmp.path().join("repeat");
    copy_session(&base, &repeated, Some(&c));
    let (v, err) = validate_json(&repeated, &model);
    assert_eq!(v["rms_pct"], intact["rms_pct"]);
    assert!(v["gaps"].as_array().unwrap().is_empty());
    assert!(err.contains("found twice"), "{err}");
    // The text output lists the gap.
    let (code, out, err) = run_bin(&["validate", "--model", p(&model), "--session", p(&stepped)]);
    assert_eq!(code, 0);
    println!("{err}{out}");
    assert!(
        out.contains("gaps (") && out.contains("inputs changed across it"),
        "{out}"
    );
}

#[test]
fn the_review_the_report_and_the_library_say_what_the_export_says() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("intact");
    record_steps(&base, 24, 800);
    let chunks = file_chunks(&std::fs::read(base.join("telemetry.bin")).unwrap());
    let n = chunks.len();
    let dir = tmp.path().join("damaged");
    let mut c = chunks.clone();
    c.remove(n / 3);
    c.insert(n / 2, chunks[n / 2 + 3].clone());
    c.truncate(n - 3);
    copy_session(&base, &dir, Some(&c));
    let r = SessionReader::open(&dir).unwrap();
    let d = decode(&r);
    let kinds: Vec<LossKind> = d.integrity.losses.iter().map(|l| l.kind).collect();
    assert_eq!(
        kinds,
        vec![LossKind::MissingChunk, LossKind::MissingChunk],
        "{kinds:?}"
    );
    assert_eq!(d.integrity.reordered_chunks, 1);
    // The review streams the file and meets the same losses.
    let review = gimbal_bench::review::load(&dir).unwrap();
    assert_eq!(review.integrity, d.integrity);
    assert_eq!(review.store.len(), d.samples.len());
    assert!(review.lost_anything());
    assert!(
        review
            .loss_report()
            .iter()
            .any(|l| l.contains("ends early")),
        "{:?}",
        review.loss_report()
    );
    // Its span export is the export's rows.
    let (_, _, rows) = export(&dir, &tmp.path().join("all.csv"));
    let (t0, t1) = review.span().unwrap();
    let mut span = Vec::new();
    gimbal_bench::review::export::write_span_csv(&review, t0, t1, &mut span).unwrap();
    let span: Vec<String> = String::from_utf8(span)
        .unwrap()
        .lines()
        .skip(1)
        .map(str::to_string)
        .collect();
    assert_eq!(span, rows);
    // The report's link health says it.
    let out = tmp.path().join("report");
    let (code, _, err) = run_bin(&["report", "--session", p(&dir), "--out", p(&out)]);
    assert_eq!(code, 0, "{err}");
    let md = std::fs::read_to_string(
        std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p.extension().is_some_and(|e| e == "md"))
            .unwrap(),
    )
    .unwrap();
    assert!(md.contains("What the recording lost"), "{md}");
    assert!(md.contains("chunks the index lists"), "{md}");
    // The library, without decoding, calls it damaged.
    let listed = gimbal_bench::session::library::read_session(&dir);
    let info = listed.info.unwrap();
    assert_eq!(
        info.condition,
        gimbal_bench::session::Condition::Damaged,
        "{:?}",
        info.remarks
    );
}

/// One way to damage a recording.
#[derive(Debug, Clone)]
enum Damage {
    /// Cut the file at this fraction of its length.
    Cut(f64),
    /// Flip bits of the byte at this fraction.
    Flip(f64, u8),
    /// Remove the chunk at this fraction of the chunk list.
    Remove(f64),
    /// Put a copy of one chunk at another place.
    Duplicate(f64, f64),
    /// Swap two chunks.
    Swap(f64, f64),
}

fn damage() -> impl Strategy<Value = Damage> {
    let f = 0.0..1.0f64;
    prop_oneof![
        f.clone().prop_map(Damage::Cut),
        (f.clone(), 1u8..=255).prop_map(|(a, b)| Damage::Flip(a, b)),
        f.clone().prop_map(Damage::Remove),
        (f.clone(), f.clone()).prop_map(|(a, b)| Damage::Duplicate(a, b)),
        (f.clone(), f).prop_map(|(a, b)| Damage::Swap(a, b)),
    ]
}

/// Applies `damages` in order to the intact file's chunks (`Cut` and `Flip` to the bytes).
fn apply(intact: &[u8], damages: &[Damage]) -> Vec<u8> {
    let at = |x: f64, n: usize| ((x * n as f64) as usize).min(n.saturating_sub(1));
    let mut data = intact.to_vec();
    for d in damages {
        // Chunk edits read the chunks as they are now (a damaged one is kept as its bytes).
        let mut chunks = Vec::new();
        let mut pos = FILE_MAGIC.len().min(data.len());
        let mut rest_at = pos;
        while pos < data.len() {
            match parse_chunk(&data[pos..]) {
                Parse::Chunk { total, .. } => {
                    chunks.push(data[pos..pos + total].to_vec());
                    pos += total;
                    rest_at = pos;
                }
                _ => break,
            }
        }
        let rest = data[rest_at..].to_vec();
        let rebuild = |chunks: &[Vec<u8>]| {
            let mut out = data[..FILE_MAGIC.len().min(data.len())].to_vec();
            for c in chunks {
                out.extend_from_slice(c);
            }
            out.extend_from_slice(&rest);
            out
        };
        match *d {
            Damage::Cut(x) => data.truncate((x * data.len() as f64) as usize),
            Damage::Flip(x, bits) if !data.is_empty() => {
                let i = at(x, data.len());
                data[i] ^= bits;
            }
            Damage::Flip(..) => {}
            Damage::Remove(x) if !chunks.is_empty() => {
                chunks.remove(at(x, chunks.len()));
                data = rebuild(&chunks);
            }
            Damage::Duplicate(x, y) if !chunks.is_empty() => {
                let c = chunks[at(x, chunks.len())].clone();
                chunks.insert(at(y, chunks.len() + 1), c);
                data = rebuild(&chunks);
            }
            Damage::Swap(x, y) if !chunks.is_empty() => {
                let n = chunks.len();
                chunks.swap(at(x, n), at(y, n));
                data = rebuild(&chunks);
            }
            _ => {}
        }
    }
    data
}

/// A sample as comparable text: device time and values.
fn key(s: &gimbal_bench::link::TelemetrySample) -> (u64, Vec<u64>) {
    (s.time_us, s.values().iter().map(|v| v.to_bits()).collect())
}

/// Cases of the property test (each damages a copy of one real recording — up to three
/// damages, and in a quarter of the cases the index removed — and reads it twice, whole and
/// streamed).
const DAMAGE_CASES: u32 = 256;

#[test]
fn random_damage_never_invents_time_and_always_says_what_it_lost() {
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join("intact");
    record_steps(&base, 25, 1000);
    let intact_file = std::fs::read(base.join("telemetry.bin")).unwrap();
    let r = SessionReader::open(&base).unwrap();
    let intact = decode(&r);
    assert!(intact.integrity.clean);
    let whole: Vec<_> = intact.samples.iter().map(key).collect();
    let expected = r.manifest.summary.as_ref().unwrap().frames;
    assert_eq!(whole.len() as u64, expected);
    let work = tmp.path().join("case");
    let started = std::time::Instant::now();
    let opened = std::cell::Cell::new(0u32);
    let mut runner = TestRunner::new(Config {
        cases: DAMAGE_CASES,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(
            &(
                prop::collection::vec(damage(), 1..4),
                prop::bool::weighted(0.25),
            ),
            |(damages, drop_index)| {
                let data = apply(&intact_file, &damages);
                let _ = std::fs::remove_dir_all(&work);
                copy_session(&base, &work, None);
                std::fs::write(work.join("telemetry.bin"), &data).unwrap();
                // Without the index, only the frames and the summary can tell.
                if drop_index {
                    std::fs::remove_file(work.join("index.bin")).unwrap();
                }
                let reader = match SessionReader::open(&work) {
                    Ok(r) => r,
                    Err(e) => {
                        // Only a file that lost its magic is refused, in one line.
                        let e = format!("{e:#}");
                        prop_assert!(data.len() < 8 || data[..8] != intact_file[..8], "{e}");
                        prop_assert!(e.contains("bad magic") && !e.contains('\n'), "{e}");
                        return Ok(());
                    }
                };
                opened.set(opened.get() + 1);
                let d = decode(&reader);
                let got: Vec<_> = d.samples.iter().map(key).collect();
                // Never a time jump, never a step back.
                for w in got.windows(2) {
                    prop_assert!(
                        w[1].0 > w[0].0 && w[1].0 - w[0].0 < 2_000_000,
                        "{:?}",
                        (w[0].0, w[1].0)
                    );
                }
                // Rows of the intact recording, in order.
                let mut it = whole.iter();
                prop_assert!(
                    got.iter().all(|g| it.any(|w| w == g)),
                    "rows not the intact ones"
                );
                // Anything done to the file is said; every frame missing is counted.
                if data != intact_file {
                    prop_assert!(!d.integrity.clean, "{damages:?} read clean");
                    prop_assert!(!d.integrity.remarks.is_empty());
                }
                prop_assert_eq!(
                    got.len() as u64 + d.integrity.frames_lost + d.integrity.frames_without_layout,
                    expected,
                    "{:?}: {}",
                    damages,
                    d.integrity.remarks.join("; ")
                );
                // Streamed (the review) the same.
                let review = gimbal_bench::review::load(&work).unwrap();
                prop_assert_eq!(&review.integrity, &d.integrity);
                prop_assert_eq!(review.store.len(), got.len());
                Ok(())
            },
        )
        .unwrap();
    println!(
        "{DAMAGE_CASES} random damages ({} opened) in {:.1} s",
        opened.get(),
        started.elapsed().as_secs_f64()
    );
    assert!(opened.get() > DAMAGE_CASES / 2);
}
