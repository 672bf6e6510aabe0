//! The console's identification workspace and its model in use, driven through egui_kittest:
//! an FRF simulated from a model that is not the shipped one (its own J, delay and three
//! bi-quads) is opened as a file, identified off the UI thread with a click, shown with a small
//! residual, and put in use — after which the simulated gimbal is rebuilt on it (through a
//! reconnect) and the closed-loop check and the loop's Bode view give the figures of
//! `check_speed_loop` on the identified model. The bi-quads are dragged on the plot, edited and
//! removed before fitting again, and a saved model is never replaced without the user's yes.

#![cfg(feature = "gui")]

use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gimbal_bench::analysis::frf::FrfPoint;
use gimbal_bench::analysis::sweep::SweepPlan;
use gimbal_bench::control::spec::parse_controller;
use gimbal_bench::gui::app::{BenchApp, CentralTab, SideTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions, SimFactory, seeded_simulator};
use gimbal_bench::gui::bode_tab::BodeView;
use gimbal_bench::gui::ident_workspace::Marker;
use gimbal_bench::gui::log::LogKind;
use gimbal_bench::gui::loop_bode::check_text;
use gimbal_bench::link::{AxisParam, ParamId};
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::sim::generator::SweepLoop;
use gimbal_bench::sim::loop_check::{Verdict, check_speed_loop};
use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig};

use crate::gui_app::{connected, harness_for, step_until, step_until_within};

/// An identification in the test profile takes a few seconds (about 0.3–1 s in release).
const IDENT_LIMIT: Duration = Duration::from_secs(120);

/// The axis to identify (`support::recovery_model`).
fn truth() -> AxisModel {
    crate::support::recovery_model()
}

/// Its open-loop torque sweep on the simulator (noise on), 5–200 Hz in 1 Hz steps.
fn sweep(model: &AxisModel) -> Vec<FrfPoint> {
    let plan = SweepPlan {
        start_hz: 5.0,
        end_hz: 200.0,
        step_hz: 1.0,
        cycles: 25,
        amplitude: 7.5,
        settle_cycles: 15,
    };
    scenario::run(&ScenarioConfig {
        axis: Axis::Traverse,
        model: model.clone(),
        controller: parse_controller("pi:kp=0.6562,ki=19.998").unwrap(),
        scenario: Scenario::Sweep {
            plan,
            sweep_loop: SweepLoop::OpenTorque,
        },
        duration_s: None,
        seed: 7,
    })
    .unwrap()
    .frf
    .unwrap()
}

/// The sweep as `gimbal-bench sim --json` prints it, in `dir/sweep.json`.
fn frf_file(dir: &Path) -> std::path::PathBuf {
    let frf = sweep(&truth());
    let p = dir.join("sweep.json");
    let json = serde_json::json!({ "simulated_s": 1.0, "frf": frf });
    std::fs::write(&p, json.to_string()).unwrap();
    p
}

/// The app with no device (an FRF from a file needs none).
fn offline() -> Harness<'static, BenchApp> {
    let options = LaunchOptions {
        backend: Some(BackendChoice::Simulator),
        autoconnect: false,
        simulator: None,
        ephemeral: true,
    };
    Harness::builder()
        .with_size(eframe::egui::vec2(1600.0, 950.0))
        .build_ui_state(
            |ui, app: &mut BenchApp| app.frame(ui),
            BenchApp::new(options, None),
        )
}

/// Opens `path` as the traverse FRF (what "Open FRF…" does with the dialog's answer) on the
/// Bode tab's workspace.
fn open(h: &mut Harness<'static, BenchApp>, path: &Path) {
    let n = h
        .state_mut()
        .ident
        .open_frf_file(path, Axis::Traverse)
        .unwrap();
    assert_eq!(n, 196);
    h.state_mut().settings.central_tab = CentralTab::Bode;
    h.state_mut().settings.bode_view = BodeView::Identification;
    h.step();
}

/// Clicks Identify and steps until the fit is shown.
fn identify(h: &mut Harness<'static, BenchApp>) {
    h.get_by_label("Identify").click();
    h.step();
    assert!(
        h.state().ident.is_running(),
        "identification runs off the UI thread"
    );
    step_until_within(h, "the fit", IDENT_LIMIT, |a| {
        !a.ident.is_running() && a.ident.fit.is_some()
    });
    h.step();
}

#[test]
fn an_identified_model_in_use_drives_the_simulator_and_the_loop_check() {
    let tmp = tempfile::tempdir().unwrap();
    let path = frf_file(tmp.path());
    // The simulator factory notes the models each simulated gimbal is built on.
    let built: Arc<Mutex<Vec<[AxisModel; 2]>>> = Arc::default();
    let seen = built.clone();
    let sim: SimFactory = Arc::new(move |m: &[AxisModel; 2]| {
        seen.lock().unwrap().push(m.clone());
        seeded_simulator(1)(m)
    });
    let mut h = harness_for(BackendChoice::Simulator, Some(sim));
    connected(&mut h);
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    step_until(&mut h, "params read", |a| {
        a.controller[0].fields[&kp.0].acked == Some(0.6395)
    });
    assert_eq!(
        built.lock().unwrap()[0][0],
        AxisModel::default_for(Axis::Traverse)
    );
    // A parameter changed on this simulator is to be carried over to the rebuilt one.
    let limit = ParamId::axis(Axis::Traverse, AxisParam::SpeedLimit);
    gimbal_bench::gui::controller::apply_field(h.state_mut(), limit, "5").unwrap();
    step_until(&mut h, "speed limit ack", |a| a.pending_count() == 0);
    let controller = h.state().controller[0].candidate().unwrap();
    let shipped = check_speed_loop(&AxisModel::default_for(Axis::Traverse), &controller).unwrap();
    h.state_mut().settings.side_tab = SideTab::Controller;
    h.step();
    h.get_by_label("Closed loop on shipped traverse model: GREEN");
    h.get_by_label(&check_text(&shipped));

    open(&mut h, &path);
    h.get_by_label_contains("FRF: sweep.json — traverse, 196 points");
    identify(&mut h);
    let fit = h.state().ident.fit.clone().unwrap();
    let r = &fit.fit.report;
    assert_eq!(r.biquads, 3, "{}", r.biquads_reason);
    assert!(
        r.residual.rms_db < 0.05 && r.residual.rms_deg < 0.5,
        "{:?}",
        r.residual
    );
    let j = fit.fit.model.inertia_kg_m2;
    assert!((j / 0.0712 - 1.0).abs() < 0.02, "J {j}");
    // The report is on screen: residual, count, J and delay with their standard errors.
    h.get_by_label(&format!(
        "residual: rms {:.3} dB / {:.2}°, worst {:.3} dB / {:.2}°",
        r.residual.rms_db, r.residual.rms_deg, r.residual.worst_db, r.residual.worst_deg
    ));
    h.get_by_label("bi-quads: 3");
    h.get_by_label("J");
    h.get_by_label("delay");
    let se_j = r.parameters[0].std_error.unwrap();
    h.get_by_label(&format!("± {se_j:.2e}"));
    assert_eq!(fit.name, format!("identified {} (unsaved)", &today()));
    // The pairs shown for the next fit are the fitted ones.
    assert_eq!(h.state().ident.pairs.len(), 3);

    h.get_by_label("Use this model").click();
    h.step();
    assert!(
        h.state()
            .log
            .entries()
            .any(|e| e.text.contains("reconnecting the simulator with it")),
        "the log says how the model reaches the simulator"
    );
    step_until(&mut h, "the rebuilt simulator", |a| {
        a.is_connected() && a.store.len() > 50 && a.pending_count() == 0
    });
    let acks = |a: &BenchApp| {
        a.log
            .entries()
            .filter(|e| e.kind == LogKind::Ack && e.text.contains("traverse.speed_limit = 5"))
            .count()
    };
    step_until(&mut h, "the speed limit restored", |a| acks(a) == 2);
    assert!(
        h.state().log.entries().any(|e| e.text
            == "restoring on the rebuilt simulator 1 parameter changed on the previous one")
    );
    let models = built.lock().unwrap().clone();
    assert_eq!(models.len(), 2, "one simulated gimbal per connection");
    assert_eq!(
        models[1][0], fit.fit.model,
        "the simulator runs the identified model"
    );
    assert_eq!(models[1][1], AxisModel::default_for(Axis::Elevation));
    h.step();
    h.get_by_label(&format!(
        "simulating traverse: {} · elevation: shipped elevation model",
        fit.name
    ));

    // The closed-loop check now runs on the identified model, and says so.
    let identified = check_speed_loop(&fit.fit.model, &controller).unwrap();
    assert_ne!(check_text(&identified), check_text(&shipped));
    h.state_mut().settings.side_tab = SideTab::Controller;
    h.step();
    let word = match identified.verdict {
        Verdict::Green => "GREEN",
        Verdict::Amber => "AMBER",
        Verdict::Red => "RED",
    };
    h.get_by_label(&format!("Closed loop on {}: {word}", fit.name));
    h.get_by_label(&check_text(&identified));
    assert!(h.query_by_label(&check_text(&shipped)).is_none());
    // The loop's Bode view shows the same figures.
    h.state_mut().settings.bode_view = BodeView::Loop;
    h.step();
    h.step();
    h.get_by_label(&format!("Check: {word}"));
    assert_eq!(h.get_all_by_label(&check_text(&identified)).count(), 2);

    // Back to the shipped model: the simulator is rebuilt on it and the figures return.
    h.get_by_label("Use shipped model").click();
    step_until(&mut h, "the simulator rebuilt on the shipped model", |a| {
        a.is_connected() && a.models.get(Axis::Traverse).shipped && a.store.len() > 50
    });
    assert_eq!(
        built.lock().unwrap()[2][0],
        AxisModel::default_for(Axis::Traverse)
    );
    h.step();
    h.get_by_label("Closed loop on shipped traverse model: GREEN");
}

#[test]
fn biquads_are_dragged_edited_removed_and_a_saved_model_is_never_replaced_unasked() {
    let tmp = tempfile::tempdir().unwrap();
    let path = frf_file(tmp.path());
    let mut h = offline();
    open(&mut h, &path);
    // No device: the FRF from a file is identified all the same.
    assert!(!h.state().is_connected());
    identify(&mut h);
    assert_eq!(h.state().ident.fit.as_ref().unwrap().fit.report.biquads, 3);
    assert!(!h.state().ident.manual);

    // Drag the first pole marker to the right along frequency (where it is once the layout
    // has settled).
    h.run_steps(3);
    let (_, _, at) = *h
        .state()
        .ident
        .marker_screen
        .iter()
        .find(|(i, m, _)| *i == 0 && *m == Marker::Pole)
        .expect("a pole marker on the plot");
    let before: f64 = h.state().ident.pairs[0].pole.parse().unwrap();
    let to = at + eframe::egui::vec2(40.0, 0.0);
    h.hover_at(at);
    h.step();
    h.drag_at(at);
    h.step();
    assert_eq!(h.state().ident.dragging, Some((0, Marker::Pole)), "grabbed");
    for k in 1..=4 {
        h.hover_at(at + eframe::egui::vec2(10.0 * k as f32, 0.0));
        h.step();
    }
    h.drop_at(to);
    h.step();
    let after: f64 = h.state().ident.pairs[0].pole.parse().unwrap();
    assert!(after > before * 1.02, "dragged pole {before} → {after} Hz");
    assert!(
        h.state().ident.manual,
        "a drag makes the pairs the next fit's start"
    );
    assert!(h.state().ident.dragging.is_none());

    // Remove the third pair and type the second's pole: two pairs, count fixed.
    h.get_all_by_label("remove")
        .nth(2)
        .expect("three pairs")
        .click();
    h.step();
    assert_eq!(h.state().ident.pairs.len(), 2);
    h.state_mut().ident.pairs[0].pole = "47.5".into();
    h.state_mut().ident.pairs[0].zero = "41".into();
    h.step();
    let o = h.state().ident.fit_options().unwrap();
    assert_eq!(o.biquads, Some(2));
    assert_eq!(o.init.as_ref().map(|v| v[0]), Some((41.0, 47.5)));
    // Two sections cannot describe this three-section axis (3.5 dB rms left): the fit is
    // refused by name and the previous one stays on screen, as `ident` writes no model.
    identify(&mut h);
    let refused = h.state().ident.error.clone().unwrap_or_default();
    assert!(
        refused.contains("still misses the FRF") && refused.contains("no model written"),
        "{refused}"
    );
    assert_eq!(h.state().ident.fit.as_ref().unwrap().fit.report.biquads, 3);
    // A third pair added back: three pairs, count fixed, the typed pair as its start.
    h.get_by_label("Add bi-quad").click();
    h.step();
    assert_eq!(h.state().ident.pairs.len(), 3);
    let o = h.state().ident.fit_options().unwrap();
    assert_eq!(o.biquads, Some(3));
    assert_eq!(o.init.as_ref().map(|v| v[0]), Some((41.0, 47.5)));
    identify(&mut h);
    assert!(
        h.state().ident.error.is_none(),
        "{:?}",
        h.state().ident.error
    );
    let r = &h.state().ident.fit.as_ref().unwrap().fit.report;
    assert_eq!(
        r.biquads, 3,
        "the count given is kept: {}",
        r.biquads_reason
    );
    assert!(r.biquads_reason.contains("fixed"), "{}", r.biquads_reason);
    // A typed non-number is refused by name and nothing runs.
    h.state_mut().ident.pairs[1].zero = "ninety".into();
    h.step();
    h.get_by_label("bi-quad 2: zero \"ninety\" is not a number");
    h.get_by_label("Identify").click();
    h.step();
    assert!(!h.state().ident.is_running());
    h.get_by_label("Automatic").click();
    h.step();
    assert!(!h.state().ident.manual);

    // Save (what "Save model…" does with the dialog's answer); a second save asks first.
    let out = tmp.path().join("traverse-identified.json");
    let app = h.state_mut();
    app.ident.save_model(&out, false, &mut app.log);
    let saved = AxisModel::load(&out).unwrap();
    assert_eq!(saved.biquads.len(), 3);
    assert!(saved.sources["inertia_kg_m2"].contains("from sweep.json"));
    assert!(saved.sources["identification"].contains("shipped traverse model"));
    let first = std::fs::read(&out).unwrap();
    std::fs::write(&out, "keep me").unwrap();
    let app = h.state_mut();
    app.ident.save_model(&out, false, &mut app.log);
    h.step();
    h.get_by_label(&format!("{} exists. Replace it?", out.display()));
    h.get_by_label("Keep the file").click();
    h.step();
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "keep me");
    let app = h.state_mut();
    app.ident.save_model(&out, false, &mut app.log);
    h.step();
    h.get_by_label("Replace").click();
    h.step();
    assert_eq!(std::fs::read(&out).unwrap(), first);
    let fit_name = h.state().ident.fit.as_ref().unwrap().name.clone();
    assert_eq!(fit_name, "traverse-identified.json");

    // Used while disconnected: the next connect builds the simulator on it.
    h.get_by_label("Use this model").click();
    h.step();
    assert_eq!(h.state().models.get(Axis::Traverse).name, fit_name);
    let last = h.state().log.last_of(LogKind::Info).unwrap().text.clone();
    assert!(
        last.contains("the simulator is built on it at the next connect"),
        "{last}"
    );
    // A model file loads as the model in use of its own axis only.
    let app = h.state_mut();
    app.load_model_file(Axis::Elevation, &out);
    let err = app.log.last_of(LogKind::Error).unwrap().text.clone();
    assert!(err.contains("traverse axis, not the elevation"), "{err}");
    assert!(app.models.get(Axis::Elevation).shipped);
}

fn today() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()[..10].to_string()
}
