//! The console's Filters tab driven through egui_kittest on the built-in simulator behind the
//! real device server and client: a notch added with a click changes the closed-loop check
//! shown before anything is applied; Apply sends it through the client API and the device's
//! ACK (its applied values) is shown, and the simulated axis runs it; auto-notch proposes a
//! notch on a lightly damped resonance of the model in use and accepting it adds it to the
//! chain; an invalid field gives one message naming it and disables Apply; so does a replay,
//! saying why.

#![cfg(feature = "gui")]

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use gimbal_bench::gui::app::{BenchApp, CentralTab};
use gimbal_bench::gui::backend::{BackendChoice, seeded_simulator};
use gimbal_bench::gui::filters_panel::FilterKind;
use gimbal_bench::gui::loop_bode::check_text;
use gimbal_bench::gui::model_in_use::ModelInUse;
use gimbal_bench::link::{Axis, AxisParam, ParamId};
use gimbal_bench::plant::AxisModel;
use gimbal_bench::shaping::{FilterSpec, Shaping};
use gimbal_bench::sim::loop_check::LoopCheck;

use crate::gui_app::{connected, harness_for, step_until};

/// The connected console on the Filters tab (traverse), the device's parameters and shaping
/// read.
fn on_the_filters_tab(model: Option<ModelInUse>) -> Harness<'static, BenchApp> {
    let mut h = harness_for(BackendChoice::Simulator, Some(seeded_simulator(1)));
    if let Some(m) = model {
        h.state_mut().use_model(m);
    }
    connected(&mut h);
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    step_until(&mut h, "params and shaping read", |a| {
        a.controller[0].fields[&kp.0].acked.is_some() && a.filters[0].loaded
    });
    h.state_mut().settings.central_tab = CentralTab::Filters;
    h.state_mut().settings.axis = 0;
    h.step();
    h
}

/// The check with the typed chain, as the tab computes it.
fn check(a: &mut BenchApp) -> Result<LoopCheck, String> {
    let m = a.models.get(Axis::Traverse).clone();
    let c = a.controller[0].candidate();
    a.filters[0].loop_check(c, &m)
}

/// Steps until the tab shows the figures of the fields as they are (computed in the
/// background), then draws them.
fn figures_shown(h: &mut Harness<'static, BenchApp>) {
    h.step();
    step_until(h, "the figures of the fields", |a| {
        !a.filters[0].is_computing()
    });
    h.step();
}

fn apply_disabled(h: &Harness<'static, BenchApp>) -> bool {
    h.get_by_label("Apply").accesskit_node().is_disabled()
}

#[test]
fn a_notch_changes_the_check_and_the_device_acknowledges_it() {
    let mut h = on_the_filters_tab(None);
    assert!(h.state().filters[0].rows.is_empty(), "the device runs none");
    h.get_by_label_contains("Model in use (traverse):");
    h.get_by_label("shipped traverse model");
    let plain = check(h.state_mut()).unwrap();
    h.get_by_label("Add notch").click();
    h.run_steps(2);
    assert_eq!(h.state().filters[0].rows.len(), 1);
    assert_eq!(h.state().filters[0].rows[0].kind, FilterKind::Notch);
    // A wide deep notch near the crossover: the check (shown before Apply) changes.
    h.state_mut().filters[0].rows[0].texts = ["6".into(), "6".into(), "-20".into()];
    figures_shown(&mut h);
    let notched = check(h.state_mut()).unwrap();
    assert_ne!(check_text(&plain), check_text(&notched));
    h.get_by_label(&check_text(&plain));
    h.get_by_label(&check_text(&notched));
    assert!(!apply_disabled(&h));
    h.get_by_label("Apply").click();
    let want = Shaping {
        filters: vec![FilterSpec::notch(6.0, 6.0, -20.0).unwrap()],
        observer: None,
    };
    step_until(&mut h, "the device's ACK", |a| {
        a.filters[0].acked.as_ref() == Some(&want)
    });
    h.step();
    h.get_by_label_contains("device applied: notch 6.00 Hz, width 6 Hz, depth -20 dB");
    // The simulated axis runs it: read back through the link.
    let on_device = h
        .state()
        .connection()
        .unwrap()
        .client
        .get_shaping(Axis::Traverse)
        .unwrap();
    assert_eq!(on_device, want);
    // The observer, switched on, has J and delay from the model in use.
    let m = AxisModel::default_for(Axis::Traverse);
    h.get_by_label("Disturbance observer").click();
    h.run_steps(2);
    let o = h.state().filters[0].candidate().unwrap().observer.unwrap();
    assert_eq!((o.inertia_kg_m2, o.order), (m.inertia_kg_m2, 2));
    assert!((o.delay_s - m.delay_s).abs() < 1e-12);
}

#[test]
fn auto_notch_proposes_and_accepting_adds_the_notch() {
    // The shipped traverse model with its first resonance lightly damped.
    let mut model = AxisModel::default_for(Axis::Traverse);
    model.biquads[0].pole_damping = 0.01;
    let f0 = model.biquads[0].pole_freq_hz;
    let mut h = on_the_filters_tab(Some(ModelInUse::named(model, "lightly damped traverse")));
    h.get_by_label("lightly damped traverse");
    h.get_by_label("Auto-notch").click();
    h.run_steps(2);
    let list = match &h.state().filters[0].proposals {
        Some(Ok(l)) => l.clone(),
        other => panic!("{other:?}"),
    };
    let k = list
        .iter()
        .position(|p| (p.resonance_hz - f0).abs() < 1e-9)
        .unwrap_or_else(|| panic!("no notch at {f0} Hz: {list:?}"));
    h.step();
    h.get_by_label(&format!("Accept {}", k + 1)).click();
    h.run_steps(2);
    let f = &h.state().filters[0];
    assert_eq!(f.rows.len(), 1);
    // The notch as proposed, to the 9 digits its fields show.
    let (
        FilterSpec::Notch {
            f_hz,
            zeta_zero,
            zeta_pole,
        },
        FilterSpec::Notch {
            f_hz: f1,
            zeta_zero: z1,
            zeta_pole: p1,
        },
    ) = (f.candidate().unwrap().filters[0], list[k].notch)
    else {
        panic!("{:?}", f.rows)
    };
    for (a, b) in [(f_hz, f1), (zeta_zero, z1), (zeta_pole, p1)] {
        assert!((a - b).abs() <= 1e-7 * b.abs(), "{a} vs {b}");
    }
    assert_eq!(
        f.proposals.as_ref().unwrap().as_ref().unwrap().len(),
        list.len() - 1
    );
    // Dropping the others leaves the chain as it is.
    while let Some(Ok(l)) = &h.state().filters[0].proposals
        && !l.is_empty()
    {
        h.get_by_label("Drop 1").click();
        h.run_steps(2);
    }
    assert_eq!(h.state().filters[0].rows.len(), 1);
}

#[test]
fn an_invalid_field_is_named_and_disables_apply() {
    let mut h = on_the_filters_tab(None);
    h.get_by_label("Add low-pass 2").click();
    h.run_steps(2);
    h.get_by_label("Add notch").click();
    h.run_steps(2);
    figures_shown(&mut h);
    assert!(!apply_disabled(&h));
    // A notch above what 1 ms can realize.
    h.state_mut().filters[0].rows[1].texts[0] = "600".into();
    h.step();
    h.step();
    h.get_by_label_contains("filter 2: invalid notch f = 600: allowed Hz in (0, 450]");
    assert!(apply_disabled(&h));
    h.get_by_label_contains("Apply disabled: fix the field above first");
    // Not a number, in the first filter.
    h.state_mut().filters[0].rows[1].texts[0] = "40".into();
    h.state_mut().filters[0].rows[0].texts[1] = "abc".into();
    h.step();
    h.step();
    h.get_by_label_contains("invalid filter 1 lowpass2 zeta = \"abc\": allowed a finite number");
    assert!(apply_disabled(&h));
    // Fixed, and reordered: Apply is enabled again and nothing was sent meanwhile.
    h.state_mut().filters[0].rows[0].texts[1] = "0.7".into();
    h.step();
    // Row 2's Up (row 1's is disabled: it is first already).
    h.get_all_by_label("Up").nth(1).unwrap().click();
    h.run_steps(2);
    figures_shown(&mut h);
    assert_eq!(h.state().filters[0].rows[0].kind, FilterKind::Notch);
    assert!(!apply_disabled(&h));
    assert!(
        h.state().filters[0]
            .acked
            .as_ref()
            .is_some_and(Shaping::is_none)
    );
}

#[test]
fn on_a_replay_apply_is_disabled_and_says_why() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("replay");
    crate::gui_app::recorded_session(&dir);
    let mut h = harness_for(
        BackendChoice::Session {
            path: dir,
            from_s: 0.0,
            speed: 1.0,
        },
        None,
    );
    step_until(&mut h, "replayed telemetry", |a| a.store.len() > 20);
    h.state_mut().settings.central_tab = CentralTab::Filters;
    h.step();
    h.get_by_label("Add notch").click();
    h.run_steps(2);
    assert_eq!(h.state().filters[0].rows.len(), 1);
    assert!(h.state().filters[0].candidate().is_ok());
    assert!(apply_disabled(&h));
    h.get_by_label_contains("Apply disabled: a replay is read-only");
    // Asked anyway, nothing is sent.
    let s = h.state().filters[0].candidate().unwrap();
    assert!(!h.state_mut().apply_shaping(Axis::Traverse, &s));
    assert_eq!(h.state().pending_count(), 0);
}
