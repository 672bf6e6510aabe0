//! The review of a whole recorded session (`review::load`), headless: a session recorded from
//! the simulated servo unit with two traverse speed steps and a parameter change opens; its
//! steps carry the metrics the live console's capture (`store::step`, armed at sending as the
//! console arms it) measured during the recording; the commands sit on the device time axis
//! at their ACKs; the parameters in force follow the change; a span's CSV is row for row
//! `gimbal-bench export`'s; a damaged session opens with its losses reported; a folder that
//! is not a session, and a session of a newer format or protocol, give one clear error.

use std::path::Path;
use std::time::{Duration, Instant};

use gimbal_bench::link::{Axis, AxisParam, AxisSignal, Client, Command, Mode, ParamId, SignalId};
use gimbal_bench::review::{self, LoadError, LossKind, Placement, compare};
use gimbal_bench::store::{CaptureState, StepCapture, StepCaptureSpec, StepRecord, TelemetryStore};

use crate::support::{record, run_bin};

const NAMES: [&str; 5] = [
    "traverse.speed_demand",
    "traverse.gyro_rate",
    "traverse.torque_command",
    "traverse.speed_error",
    "elevation.gyro_rate",
];

fn key(kind: AxisSignal) -> u8 {
    SignalId::axis(Axis::Traverse, kind).0
}

/// Feeds the client's telemetry into the live store for `d`.
fn drain_for(
    c: &Client,
    rx: &crossbeam_channel::Receiver<gimbal_bench::link::TelemetrySample>,
    store: &mut TelemetryStore,
    d: Duration,
) {
    let _ = c;
    let end = Instant::now() + d;
    loop {
        while let Ok(s) = rx.try_recv() {
            let _ = store.push_frame(
                s.time_us as f64 / 1e6,
                s.config
                    .signals()
                    .iter()
                    .map(|i| i.0)
                    .zip(s.values().iter().copied()),
            );
        }
        if Instant::now() >= end {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A speed step sent as the console sends it: the capture armed on the live store at the
/// newest telemetry time, then polled as telemetry arrives.
fn live_step(
    c: &Client,
    rx: &crossbeam_channel::Receiver<gimbal_bench::link::TelemetrySample>,
    store: &mut TelemetryStore,
    value: f64,
) -> StepRecord {
    drain_for(c, rx, store, Duration::ZERO);
    let spec = StepCaptureSpec {
        label: "live".into(),
        demand: key(AxisSignal::SpeedDemand),
        response: key(AxisSignal::GyroRate),
        reference: value,
        commanded_at_s: store.newest_time().unwrap(),
        pre_s: 0.1,
        duration_s: 1.0,
        timeout_s: 2.0,
    };
    let mut cap = StepCapture::arm(spec, store);
    c.call(Command::SetDemand {
        axis: Axis::Traverse,
        value,
    })
    .unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        drain_for(c, rx, store, Duration::from_millis(20));
        match cap.poll(store).clone() {
            CaptureState::Done(r) => return *r,
            CaptureState::Failed(why) => panic!("live capture failed: {why}"),
            _ => assert!(Instant::now() < deadline, "no live capture"),
        }
    }
}

/// Records a session with two traverse speed steps (0 → 0.2 rad/s, then Kp changed, 0.2 → 0)
/// and returns the live captures of both.
fn recorded(dir: &Path) -> (StepRecord, StepRecord, f64) {
    let (c, _server) = crate::support::sim_client(5);
    let rx = c.telemetry();
    let rec = record(&c, dir, Some(&NAMES), None);
    let mut live = TelemetryStore::new(100_000);
    drain_for(&c, &rx, &mut live, Duration::from_millis(300));
    c.call(Command::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    drain_for(&c, &rx, &mut live, Duration::from_millis(300));
    let first = live_step(&c, &rx, &mut live, 0.2);
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    assert_eq!(c.set_param(kp, 0.8).unwrap(), 0.8);
    drain_for(&c, &rx, &mut live, Duration::from_millis(200));
    let second = live_step(&c, &rx, &mut live, 0.0);
    drain_for(&c, &rx, &mut live, Duration::from_millis(200));
    rec.stop().unwrap();
    (first, second, live.newest_time().unwrap())
}

fn assert_same_metrics(review: &StepRecord, live: &StepRecord) {
    assert!(
        (review.step_time_s - live.step_time_s).abs() < 1e-9,
        "step time"
    );
    let (a, b) = (
        review.metrics.as_ref().unwrap(),
        live.metrics.as_ref().unwrap(),
    );
    let close = |x: Option<f64>, y: Option<f64>, what: &str| match (x, y) {
        (Some(x), Some(y)) => assert!((x - y).abs() <= 1e-9 + 1e-9 * y.abs(), "{what}: {x} vs {y}"),
        (x, y) => assert_eq!(x.is_some(), y.is_some(), "{what}: {x:?} vs {y:?}"),
    };
    close(a.rise_time_s, b.rise_time_s, "rise");
    close(Some(a.overshoot_pct), Some(b.overshoot_pct), "overshoot");
    close(a.settling_time_s, b.settling_time_s, "settling");
    close(
        a.steady_state_error,
        b.steady_state_error,
        "steady-state error",
    );
    let (ia, ib) = (
        review.indexes.as_ref().unwrap(),
        live.indexes.as_ref().unwrap(),
    );
    close(Some(ia.itse), Some(ib.itse), "ITSE");
}

#[test]
fn a_recorded_session_opens_with_its_steps_measured_as_live_and_its_span_exports_as_export_does() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("steps");
    let (live1, live2, _) = recorded(&dir);
    let r = review::load(&dir).unwrap();
    assert!(!r.lost_anything(), "{:?}", r.loss_report());
    let (t0, t1) = r.span().unwrap();
    assert!(t1 - t0 > 2.5, "{t0} … {t1}");
    assert_eq!(r.store.len() as u64, r.stats.telemetry);

    // Two steps, measured as the live capture measured them.
    assert_eq!(
        r.steps.len(),
        2,
        "{:?}",
        r.steps.iter().map(|s| &s.label).collect::<Vec<_>>()
    );
    let rec = |i: usize| r.steps[i].record.as_ref().unwrap();
    assert_same_metrics(rec(0), &live1);
    assert_same_metrics(rec(1), &live2);
    let m = rec(0).metrics.as_ref().unwrap();
    println!(
        "review step 1: rise {:?} s, overshoot {:.2} %, settling {:?} s, ITSE {:.3e}",
        m.rise_time_s,
        m.overshoot_pct,
        m.settling_time_s,
        rec(0).indexes.as_ref().unwrap().itse
    );

    // Commands at their ACKs on the device time axis, each with its answer.
    let demands: Vec<_> = r
        .commands
        .iter()
        .filter(|c| c.kind() == "SetDemand")
        .collect();
    assert_eq!(demands.len(), 2);
    for d in &demands {
        assert_eq!(d.placement, Placement::Answer);
        assert!(d.outcome.is_ack(), "{:?}", d.outcome);
        assert!(d.device_s >= t0 && d.device_s <= t1);
    }
    assert!(
        rec(0).step_time_s - demands[0].device_s < 0.005,
        "the step follows its ACK"
    );

    // Parameters in force: Kp 0.8 from its SetParam on; the steps are in two sets.
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    let kp_at = |t: f64| r.parameters_at(t).iter().find(|p| p.0 == kp).unwrap().1;
    let set = r.commands.iter().find(|c| c.kind() == "SetParam").unwrap();
    assert_ne!(kp_at(set.device_s - 0.05), 0.8);
    assert_eq!(kp_at(set.device_s + 0.05), 0.8);
    let groups = compare::step_groups(&r);
    assert_eq!(groups.len(), 2);
    let diff = compare::param_diff(&groups[0].params, &groups[1].params);
    assert_eq!(diff.len(), 1);
    assert_eq!(diff[0].0, kp);
    assert_eq!(compare::group_summary(&r, &groups[0]).steps, 1);

    // The overview of the whole recording: at most two points per column.
    let ov = r.overview(1500);
    assert_eq!(ov.len(), NAMES.len());
    assert!(ov.iter().all(|(_, p)| p.len() <= 3000 && !p.is_empty()));

    // The CSV of a span equals `gimbal-bench export`'s rows for it.
    let whole = tmp.path().join("whole.csv");
    let (code, _, err) = run_bin(&[
        "export",
        "--session",
        dir.to_str().unwrap(),
        "--csv",
        whole.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let whole = std::fs::read_to_string(&whole).unwrap();
    let (a, b) = (t0 + 0.7, t0 + 1.9);
    let span = tmp.path().join("span.csv");
    let rows = review::export::export_span_csv(&r, a, b, &span).unwrap();
    let span = std::fs::read_to_string(&span).unwrap();
    let mut lines = whole.lines();
    let header = lines.next().unwrap();
    let want: Vec<&str> = lines
        .filter(|l| {
            let t: f64 = l.split(',').next().unwrap().parse().unwrap();
            t >= a && t <= b
        })
        .collect();
    let mut got = span.lines();
    assert_eq!(got.next().unwrap(), header, "same header");
    let got: Vec<&str> = got.collect();
    assert_eq!(rows, want.len());
    assert!(rows > 1000, "{rows} rows");
    assert_eq!(got, want);
    assert!(
        review::export::export_span_csv(&r, a, b, tmp.path().join("span.csv").as_path()).is_err(),
        "an existing file is never overwritten"
    );

    // A plot of the span as PNG and SVG.
    let fig = review::figure::PlotFigure {
        title: "traverse speed".into(),
        x_label: "device time (s)".into(),
        y_label: "rad/s".into(),
        x_range: Some((a, b)),
        series: vec![review::figure::Series {
            name: "traverse.gyro_rate".into(),
            points: r.decimated(key(AxisSignal::GyroRate), a, b, 800),
        }],
    };
    let png = tmp.path().join("plot.png");
    fig.write_png(&png).unwrap();
    assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let svg = fig.to_svg_string().unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("traverse.gyro_rate"),
        "{}",
        &svg[..200]
    );
}

#[test]
fn a_damaged_session_opens_with_what_was_recovered_and_says_what_was_lost() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("damaged");
    {
        let (c, _server) = crate::support::sim_client(9);
        let rec = record(&c, &dir, Some(&NAMES[..2]), None);
        std::thread::sleep(Duration::from_millis(1500));
        rec.stop().unwrap();
    }
    let clean = review::load(&dir).unwrap();
    let path = dir.join("telemetry.bin");
    let mut data = std::fs::read(&path).unwrap();
    // A flipped byte in the middle, and a torn end.
    let mid = data.len() / 2;
    data[mid] ^= 0x5A;
    data.truncate(data.len() - 700);
    std::fs::write(&path, &data).unwrap();
    let r = review::load(&dir).unwrap();
    assert!(r.lost_anything());
    assert!(r.store.len() < clean.store.len() && r.store.len() > clean.store.len() / 2);
    assert!(
        r.recovery.truncated_tail > 0 && !r.recovery.damaged.is_empty(),
        "{:?}",
        r.recovery
    );
    let kinds: Vec<LossKind> = r.lost.iter().map(|l| l.kind).collect();
    assert!(
        kinds.contains(&LossKind::Damaged) && kinds.contains(&LossKind::TruncatedTail),
        "{kinds:?}"
    );
    let damaged = r.lost.iter().find(|l| l.kind == LossKind::Damaged).unwrap();
    let (from, to) = (damaged.from_s.unwrap(), damaged.to_s.unwrap());
    assert!(
        to > from,
        "the damaged region lies between two frames: {damaged:?}"
    );
    let report = r.loss_report().join("; ");
    assert!(
        report.contains("damaged bytes") && report.contains("torn end"),
        "{report}"
    );
}

#[test]
fn a_folder_that_is_not_a_session_or_is_newer_gives_one_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let e = review::load(&tmp.path().join("nope")).unwrap_err();
    assert!(matches!(e, LoadError::NotASession { .. }), "{e}");
    let plain = tmp.path().join("plain");
    std::fs::create_dir(&plain).unwrap();
    std::fs::write(plain.join("notes.txt"), "hello").unwrap();
    let e = review::load(&plain).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{} is not a session folder: it has no session.json",
            plain.display()
        )
    );
    // A newer format: named as newer, not as broken, even with fields this build lacks.
    let newer = tmp.path().join("newer");
    std::fs::create_dir(&newer).unwrap();
    std::fs::write(
        newer.join("session.json"),
        r#"{"format": 2, "tool_version": "9.0.0", "streams": []}"#,
    )
    .unwrap();
    let e = review::load(&newer).unwrap_err();
    assert!(
        matches!(e, LoadError::NewerFormat { found: 2, .. }),
        "{e:?}"
    );
    assert!(
        e.to_string().contains("newer than this gimbal-bench reads"),
        "{e}"
    );
    assert!(e.to_string().contains("9.0.0"), "{e}");
    std::fs::write(
        newer.join("session.json"),
        r#"{"format": 1, "hello": {"protocol_version": 7}}"#,
    )
    .unwrap();
    let e = review::load(&newer).unwrap_err();
    assert!(
        matches!(e, LoadError::NewerProtocol { found: 7, .. }),
        "{e:?}"
    );
    std::fs::write(newer.join("session.json"), "not json").unwrap();
    let e = review::load(&newer).unwrap_err();
    assert!(e.to_string().contains("is not a session folder"), "{e}");
}
