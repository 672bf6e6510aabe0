//! The review workspace driven through egui_kittest: a session recorded from the simulated
//! servo unit (two traverse speed steps with a Kp change between them) opens with
//! `BenchApp::open_review` (what `--review` and the sessions library call), loads off the UI
//! thread, lists its steps with their metrics; scrubbing (the cursor field, a step's "go to")
//! moves the cursor and the parameters shown; "Export span as CSV" writes the span's rows.

#![cfg(feature = "gui")]

use std::time::Duration;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gimbal_bench::gui::app::{BenchApp, CentralTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions};
use gimbal_bench::link::{Axis, AxisParam, Command, Mode, ParamId};

use crate::gui_app::step_until;

fn recorded(dir: &std::path::Path) {
    let (c, _server) = crate::support::sim_client(11);
    let rec = crate::support::record(
        &c,
        dir,
        Some(&[
            "traverse.speed_demand",
            "traverse.gyro_rate",
            "traverse.torque_command",
            "traverse.torque_feedback",
            "traverse.speed_error",
        ]),
        None,
    );
    std::thread::sleep(Duration::from_millis(200));
    c.call(Command::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let demand = |v| Command::SetDemand {
        axis: Axis::Traverse,
        value: v,
    };
    c.call(demand(0.2)).unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    assert_eq!(c.set_param(kp, 0.8).unwrap(), 0.8);
    std::thread::sleep(Duration::from_millis(100));
    c.call(demand(0.0)).unwrap();
    std::thread::sleep(Duration::from_millis(1200));
    rec.stop().unwrap();
}

#[test]
fn review_opens_a_session_lists_its_steps_scrubs_and_exports_csv() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("reviewed");
    recorded(&dir);
    let options = LaunchOptions {
        backend: Some(BackendChoice::Simulator),
        autoconnect: false,
        simulator: None,
        ephemeral: true,
    };
    let mut h: Harness<'static, BenchApp> = Harness::builder()
        .with_size(eframe::egui::vec2(1600.0, 950.0))
        .build_ui_state(
            |ui, app: &mut BenchApp| app.frame(ui),
            BenchApp::new(options, None),
        );
    h.state_mut().review.export_dir = tmp.path().to_path_buf();
    h.state_mut().open_review(dir.clone());
    assert_eq!(h.state().settings.central_tab, CentralTab::Review);
    step_until(&mut h, "the review loaded", |a| a.review.review.is_some());
    h.run_steps(3);
    let r = h.state().review.review.clone().unwrap();
    assert_eq!(r.steps.len(), 2);
    assert!(
        h.state().connection().is_none(),
        "a review connects to nothing"
    );
    // The steps are listed with their metrics, and the plots drew the whole recording.
    h.get_by_label_contains("traverse speed step 0 to 0.2 rad/s (set");
    h.get_by_label_contains("traverse speed step 0.2 to 0 rad/s (set");
    h.get_by_label("Speed steps (2)");
    let rise = r.steps[0]
        .record
        .as_ref()
        .unwrap()
        .metrics
        .as_ref()
        .unwrap()
        .rise_time_s
        .unwrap();
    let rise = format!("{:.2} ms", rise * 1e3);
    assert!(
        h.query_all_by_label(&rise).next().is_some(),
        "no {rise} in the table"
    );
    let drawn = &h.state().review.last_points;
    assert!(
        drawn
            .iter()
            .any(|(n, k)| n == "traverse.gyro_rate" && *k > 100),
        "{drawn:?}"
    );

    // Scrubbing: the cursor field moves the cursor, and the parameters shown follow it.
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    let set_at = r
        .commands
        .iter()
        .find(|c| c.kind() == "SetParam")
        .unwrap()
        .device_s;
    let (t0, _) = r.span().unwrap();
    h.state_mut().review.cursor_text = format!("{:.3}", t0 + 0.1);
    h.step();
    h.get_by_label("Go").click();
    h.run_steps(2);
    let c = h.state().review.cursor_s.unwrap();
    assert!((c - (t0 + 0.1)).abs() < 1e-3, "cursor {c}");
    h.get_by_label_contains("(set 1 of 2)");
    let kp_start = r.parameters_at(t0).iter().find(|p| p.0 == kp).unwrap().1;
    assert_ne!(kp_start, 0.8);
    // The second step's "go to": the cursor jumps to its command, after the Kp change.
    h.query_all_by_label("go to")
        .nth(1)
        .expect("a go to per step")
        .click();
    h.run_steps(2);
    let c = h.state().review.cursor_s.unwrap();
    assert!(c > set_at, "cursor {c} after the change at {set_at}");
    h.get_by_label_contains("(set 2 of 2)");
    assert!(h.query_all_by_label("0.8").next().is_some(), "Kp 0.8 shown");

    // Export of the span as CSV, off the UI thread.
    h.get_by_label("Export span as CSV").click();
    step_until(&mut h, "the export", |a| a.review.last_export.is_some());
    let msg = h.state().review.last_export.clone().unwrap().unwrap();
    let path = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "csv"))
        .expect("a CSV in the export folder");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.starts_with("time [s],traverse.speed_demand [rad/s],"),
        "{}",
        &text[..80]
    );
    assert!(msg.contains("rows"), "{msg}");
    assert!(text.lines().count() > 100);
}
