//! The console's Tune tab driven through egui_kittest: a small tuning run off the UI thread
//! becomes a result row; a long one is cancelled and says so; an invalid field is named and
//! nothing runs; a result loaded into the controller panel fills its fields without sending
//! anything, and only the controller panel's Apply sends it to the device (through the link,
//! acknowledged).

#![cfg(feature = "gui")]

use std::time::Duration;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gimbal_bench::gui::app::{BenchApp, SideTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions, seeded_simulator};
use gimbal_bench::gui::log::LogKind;
use gimbal_bench::link::{Axis, AxisParam, ParamId};

use crate::gui_app::{connected, harness_for, step_until, step_until_within};

/// A 300-evaluation run with its final check takes several seconds in the test profile.
const TUNE_LIMIT: Duration = Duration::from_secs(180);

/// The app with no device, on the Tune tab.
fn offline() -> Harness<'static, BenchApp> {
    let options = LaunchOptions {
        backend: Some(BackendChoice::Simulator),
        autoconnect: false,
        simulator: None,
        ephemeral: true,
    };
    let mut h = Harness::builder()
        .with_size(eframe::egui::vec2(1600.0, 950.0))
        .build_ui_state(
            |ui, app: &mut BenchApp| app.frame(ui),
            BenchApp::new(options, None),
        );
    h.state_mut().settings.side_tab = SideTab::Tune;
    h.step();
    h
}

fn sent(h: &Harness<'static, BenchApp>) -> usize {
    h.state()
        .log
        .entries()
        .filter(|e| e.kind == LogKind::Sent)
        .count()
}

#[test]
fn a_tuned_result_loads_into_the_controller_fields_and_is_applied_from_there() {
    let mut h = harness_for(BackendChoice::Simulator, Some(seeded_simulator(1)));
    connected(&mut h);
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    step_until(&mut h, "params read", |a| {
        a.controller[0].fields[&kp.0].acked == Some(0.6395) && a.pending_count() == 0
    });
    h.state_mut().settings.side_tab = SideTab::Tune;
    h.step();
    // The tab names the model it tunes on, and follows the controller's realization.
    h.get_by_label_contains("Tunes on shipped traverse model");
    assert!(!h.state().tune[0].realization_edited);
    h.state_mut().tune[0].budget = "300".into();
    h.step();
    h.get_by_label("Run tuning").click();
    h.step();
    assert!(
        h.state().tune[0].is_running(),
        "tuning runs off the UI thread"
    );
    h.get_by_label("Cancel tuning");
    step_until_within(&mut h, "the tuning result", TUNE_LIMIT, |a| {
        !a.tune[0].is_running() && !a.tune[0].rows.is_empty()
    });
    h.step();
    h.step();
    h.get_by_label("run 1");
    h.get_by_label_contains("against the current controller");
    let row = h.state().tune[0].rows[0].clone();
    assert!(!row.result.cancelled);
    assert_eq!(row.result.model, "shipped traverse model");
    assert!(row.result.evaluations <= 300, "{}", row.result.evaluations);
    assert!(!row.curve.is_empty(), "the best-so-far curve was recorded");
    let best = row.result.best.controller.clone();
    let before = sent(&h);
    h.get_by_label("Load into controller").click_accesskit();
    h.step();
    h.step();
    assert_eq!(h.state().settings.side_tab, SideTab::Controller);
    let text = |a: &BenchApp, k: AxisParam| {
        a.controller[0].fields[&ParamId::axis(Axis::Traverse, k).0]
            .text
            .parse::<f64>()
            .unwrap()
    };
    for (k, v) in [
        (AxisParam::Kp, best.kp),
        (AxisParam::Ki, best.ki),
        (AxisParam::Lambda, best.lambda),
        (AxisParam::ControllerStructure, 1.0),
    ] {
        assert_eq!(text(h.state(), k), v, "{k:?}");
    }
    // Loaded, not applied: nothing sent, the device still holds its Kp.
    assert_eq!(sent(&h), before, "Load must not send anything");
    assert_eq!(h.state().controller[0].fields[&kp.0].acked, Some(0.6395));
    h.get_by_label_contains("Closed loop on shipped traverse model:");
    // The controller panel's Apply sends it through the link and the device acknowledges.
    h.get_by_label("Apply all").click();
    step_until(&mut h, "tuned kp acknowledged", |a| {
        a.controller[0].fields[&kp.0].acked == Some(best.kp)
    });
}

#[test]
fn a_cancelled_run_says_so() {
    let mut h = offline();
    h.state_mut().tune[0].budget = "200000".into();
    h.step();
    h.get_by_label("Run tuning").click();
    h.step();
    assert!(h.state().tune[0].is_running());
    step_until(&mut h, "some progress", |a| a.tune[0].progress.is_some());
    h.get_by_label("Cancel tuning").click();
    h.step();
    step_until_within(&mut h, "the cancelled run's end", TUNE_LIMIT, |a| {
        !a.tune[0].is_running()
    });
    h.step();
    let t = &h.state().tune[0];
    let status = t.status.clone().unwrap_or_default();
    assert!(status.contains("cancelled"), "{status}");
    if let Some(row) = t.rows.first() {
        assert!(row.result.cancelled);
        assert!(row.result.evaluations < 200_000);
        h.get_by_label("run 1 (cancelled)");
    }
    h.get_by_label(&status);
}

#[test]
fn an_invalid_field_is_named_and_nothing_runs() {
    let mut h = offline();
    for (set, msg) in [
        (
            (|t: &mut gimbal_bench::gui::tune_panel::TuneUi| t.budget = "lots".into())
                as fn(&mut gimbal_bench::gui::tune_panel::TuneUi),
            "not run: budget \"lots\": allowed a whole number of evaluations from 100 to 200000",
        ),
        (
            |t| t.bounds[0].hi = "50".into(),
            "not run: bounds kp 0 to 50: allowed within [0, 10] (what the device accepts)",
        ),
        (
            |t| t.bounds[2].lo = "x".into(),
            "not run: bounds lambda low \"x\": not a number",
        ),
        (
            |t| t.order = "0".into(),
            "not run: realization order \"0\": allowed a whole number from 1 to 20",
        ),
    ] {
        let mut fresh = gimbal_bench::gui::tune_panel::TuneUi::new(Axis::Traverse);
        fresh.budget = "300".into();
        set(&mut fresh);
        h.state_mut().tune[0] = fresh;
        h.step();
        h.get_by_label("Run tuning").click();
        h.step();
        h.step();
        assert!(!h.state().tune[0].is_running(), "{msg}");
        h.get_by_label(msg);
    }
    assert!(h.state().tune[0].rows.is_empty());
}
