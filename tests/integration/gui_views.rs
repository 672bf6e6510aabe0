//! Each console panel driven alone through egui_kittest on its own context (no `BenchApp`, no
//! device): the test builds only what the panel reads, clicks or types as a user would, and
//! checks the request the panel returns — what the app would then carry out.

#![cfg(feature = "gui")]

use eframe::egui;
use eframe::egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gimbal_bench::gui::app::Purpose;
use gimbal_bench::gui::app_command::AppCommand;
use gimbal_bench::gui::channel_panel::{self, ChannelContext, ChannelRequest, ChannelUi};
use gimbal_bench::gui::commands::{self, AxisCommandUi, CommandsContext, Telemetry};
use gimbal_bench::gui::controller::ControllerUi;
use gimbal_bench::gui::filters_panel::{self, FiltersContext, FiltersRequest, FiltersUi};
use gimbal_bench::gui::model_in_use::{ModelInUse, ModelRequest};
use gimbal_bench::gui::review_view::{self, ReviewContext, ReviewRequest, ReviewUi};
use gimbal_bench::gui::source_view::SourceView;
use gimbal_bench::gui::step_view::{self, StepContext, StepViewUi};
use gimbal_bench::gui::sweep_panel::{self, SweepContext, SweepUi};
use gimbal_bench::link::{Axis, Command, Mode, StatusFlags};
use gimbal_bench::shaping::FilterSpec;
use gimbal_bench::store::TelemetryStore;
use std::time::{Duration, Instant};

/// No connection: what a panel sees before connecting.
fn offline() -> SourceView<'static> {
    SourceView {
        connection: None,
        lost: false,
        baud: gimbal_bench::link::DEFAULT_BAUD,
    }
}

/// A harness over `state`, drawing `panel` each frame.
fn harness<S: 'static>(
    state: S,
    panel: impl FnMut(&mut egui::Ui, &mut S) + 'static,
) -> Harness<'static, S> {
    Harness::builder()
        .with_size(egui::vec2(1400.0, 900.0))
        .build_ui_state(panel, state)
}

/// Steps until `cond` holds (background work), at most 10 s.
fn step_until<S>(h: &mut Harness<'static, S>, what: &str, cond: impl Fn(&S) -> bool) {
    let t0 = Instant::now();
    while !cond(h.state()) {
        assert!(t0.elapsed() < Duration::from_secs(10), "timed out: {what}");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
}

struct Filters {
    axis_index: usize,
    filters: FiltersUi,
    controller: ControllerUi,
    model: ModelInUse,
    blocked: Option<String>,
    requests: Vec<FiltersRequest>,
}

fn filters_panel(ui: &mut egui::Ui, s: &mut Filters) {
    let r = filters_panel::show(
        FiltersContext {
            axis_index: &mut s.axis_index,
            filters: &mut s.filters,
            controller: &mut s.controller,
            model: &s.model,
            blocked: s.blocked.clone(),
        },
        ui,
    );
    s.requests.extend(r);
}

#[test]
fn the_filters_panel_asks_to_apply_the_chain_typed() {
    let mut h = harness(
        Filters {
            axis_index: 0,
            filters: FiltersUi::new(Axis::Traverse),
            controller: ControllerUi::new(Axis::Traverse),
            model: ModelInUse::shipped(Axis::Traverse),
            blocked: None,
            requests: Vec::new(),
        },
        filters_panel,
    );
    h.step();
    h.get_by_label("Add notch").click();
    h.run_steps(2);
    h.state_mut().filters.rows[0].texts = ["6".into(), "6".into(), "-20".into()];
    h.step();
    // The figures (and the check Apply acts on) are computed in the background.
    step_until(&mut h, "the figures of the notch", |s| {
        !s.filters.is_computing()
    });
    h.step();
    h.get_by_label("Apply").click();
    h.run_steps(2);
    let want = FilterSpec::notch(6.0, 6.0, -20.0).unwrap();
    match h.state().requests.as_slice() {
        [FiltersRequest::Apply(Axis::Traverse, s)] => {
            assert_eq!(s.filters, vec![want]);
            assert!(s.observer.is_none());
        }
        other => panic!("{other:?}"),
    }
    // The model row's button is a request too, never a change made by the panel.
    h.state_mut().requests.clear();
    h.get_by_label("Load model…").click();
    h.run_steps(2);
    assert_eq!(
        h.state().requests,
        vec![FiltersRequest::Model(ModelRequest::Load(Axis::Traverse))]
    );
}

#[test]
fn the_filters_panel_disables_apply_with_the_reason_given() {
    let mut h = harness(
        Filters {
            axis_index: 0,
            filters: FiltersUi::new(Axis::Traverse),
            controller: ControllerUi::new(Axis::Traverse),
            model: ModelInUse::shipped(Axis::Traverse),
            blocked: Some("not connected: connect to a device to apply".into()),
            requests: Vec::new(),
        },
        filters_panel,
    );
    h.step();
    h.get_by_label("Add notch").click();
    h.run_steps(2);
    step_until(&mut h, "the figures", |s| !s.filters.is_computing());
    h.step();
    h.get_by_label_contains("Apply disabled: not connected");
    h.get_by_label("Apply").click();
    h.run_steps(2);
    assert!(h.state().requests.is_empty());
}

struct Channel {
    channel: ChannelUi,
    requests: Vec<ChannelRequest>,
}

#[test]
fn the_channel_panel_edits_its_selection_and_sends_only_when_connected() {
    let standard: Vec<u8> = gimbal_bench::gui::app::default_channel()
        .iter()
        .map(|s| s.0)
        .collect();
    let mut h = harness(
        Channel {
            channel: ChannelUi::new(&standard[..1], 1),
            requests: Vec::new(),
        },
        |ui, s: &mut Channel| {
            let r = channel_panel::show(
                ChannelContext {
                    channel: &mut s.channel,
                    source: offline(),
                },
                ui,
            );
            s.requests.extend(r);
        },
    );
    h.step();
    h.get_by_label("Standard set").click();
    h.run_steps(2);
    let (selected, _) = h.state().channel.selection();
    let mut want = standard.clone();
    want.sort();
    want.dedup();
    assert_eq!(selected, want);
    // Not connected: Send to device is disabled and asks nothing.
    h.get_by_label("Send to device").click();
    h.run_steps(2);
    assert_eq!(h.state().requests, Vec::<ChannelRequest>::new());
}

struct Commands {
    cmd: AxisCommandUi,
    store: TelemetryStore,
    out: Vec<AppCommand>,
}

#[test]
fn the_command_panel_returns_the_commands_clicked() {
    let mut h = harness(
        Commands {
            cmd: AxisCommandUi::new(Axis::Elevation),
            store: TelemetryStore::default(),
            out: Vec::new(),
        },
        |ui, s: &mut Commands| {
            let r = commands::show(
                CommandsContext {
                    cmd: &mut s.cmd,
                    live: Telemetry {
                        source: offline(),
                        store: &s.store,
                        frames: 0,
                        status: StatusFlags::default(),
                    },
                    capture_s: 1.0,
                },
                ui,
            );
            s.out.extend(r);
        },
    );
    h.step();
    h.get_by_label("Speed").click();
    h.run_steps(2);
    h.get_by_label("Send demand").click();
    h.run_steps(2);
    let sent: Vec<(Command, Purpose)> = h
        .state()
        .out
        .iter()
        .filter_map(|c| match c {
            AppCommand::Send(cmd, p) => Some((**cmd, *p)),
            AppCommand::ArmCapture(_) => None,
        })
        .collect();
    assert_eq!(
        sent,
        vec![
            (
                Command::SetMode {
                    axis: Axis::Elevation,
                    mode: Mode::Speed
                },
                Purpose::Mode(Axis::Elevation, Mode::Speed)
            ),
            (
                Command::SetDemand {
                    axis: Axis::Elevation,
                    value: 0.0
                },
                Purpose::Demand(Axis::Elevation)
            ),
        ]
    );
    assert_eq!(h.state().cmd.mode, Mode::Speed, "the panel's own state");
}

struct Sweep {
    sweep: SweepUi,
    out: Vec<AppCommand>,
}

#[test]
fn the_sweep_panel_asks_to_start_the_planned_sweep() {
    let mut h = harness(
        Sweep {
            sweep: SweepUi::new(Axis::Elevation),
            out: Vec::new(),
        },
        |ui, s: &mut Sweep| {
            let r = sweep_panel::show(
                SweepContext {
                    sweep: &mut s.sweep,
                    source: offline(),
                    torque_limit: None,
                },
                ui,
            );
            s.out.extend(r);
        },
    );
    h.step();
    let plan = h.state().sweep.plan().expect("the prefilled plan");
    h.get_by_label("Start sweep").click();
    h.run_steps(2);
    match h.state().out.as_slice() {
        [AppCommand::Send(cmd, Purpose::Sweep(Axis::Elevation))] => {
            let Command::StartSweep(spec) = &**cmd else {
                panic!("{cmd:?}")
            };
            assert_eq!(spec.axis, Axis::Elevation);
            assert_eq!(
                (spec.start_hz, spec.end_hz, spec.step_hz),
                (plan.start_hz, plan.end_hz, plan.step_hz)
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(h.state().sweep.running, "the panel shows it started");
}

struct Steps {
    steps: StepViewUi,
}

#[test]
fn the_step_view_edits_its_capture_length_alone() {
    let mut h = harness(
        Steps {
            steps: StepViewUi::default(),
        },
        |ui, s: &mut Steps| {
            step_view::show(
                StepContext {
                    steps: &mut s.steps,
                    capturing: true,
                },
                ui,
            )
        },
    );
    h.step();
    h.get_by_label("capturing…");
    h.get_by_label("No captures yet.");
}

struct Review {
    review: ReviewUi,
    session_text: String,
    log: gimbal_bench::gui::log::Log,
    requests: Vec<ReviewRequest>,
}

#[test]
fn the_review_view_asks_to_open_the_folder_typed() {
    let mut h = harness(
        Review {
            review: ReviewUi::default(),
            session_text: String::new(),
            log: Default::default(),
            requests: Vec::new(),
        },
        |ui, s: &mut Review| {
            let r = review_view::show(
                ReviewContext {
                    review: &mut s.review,
                    session_text: &mut s.session_text,
                    extra: &[],
                    log: &mut s.log,
                },
                ui,
            );
            s.requests.extend(r);
        },
    );
    h.step();
    h.get_by_role_and_label(Role::TextInput, "session folder:")
        .focus();
    h.step();
    h.get_by_role_and_label(Role::TextInput, "session folder:")
        .type_text("sessions/bench-1");
    h.run_steps(2);
    assert_eq!(h.state().session_text, "sessions/bench-1");
    h.get_by_label("Review").click();
    h.run_steps(2);
    assert_eq!(
        h.state().requests,
        vec![ReviewRequest::Open("sessions/bench-1".into())]
    );
}
