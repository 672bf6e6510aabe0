//! The console driven through egui_kittest on the built-in simulator (`sim::device::SimDevice`)
//! behind the real device server and client, in process. Every check goes through the window
//! (clicks, typed text) and the device's answers.

#![cfg(feature = "gui")]

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use gimbal_bench::gui::app::{BenchApp, CentralTab, SideTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions, SimFactory, seeded_simulator};
use gimbal_bench::gui::bode_tab::BodeView;
use gimbal_bench::gui::log::LogKind;
use gimbal_bench::gui::sweep_panel::ExcitationKind;
use gimbal_bench::link::{Axis, AxisParam, AxisSignal, ParamId, SignalId};
use std::time::{Duration, Instant};

fn harness() -> Harness<'static, BenchApp> {
    harness_for(BackendChoice::Simulator, Some(seeded_simulator(1)))
}

/// The app, connecting at once to `backend`, in a window of the screenshots' size.
pub(crate) fn harness_for(
    backend: BackendChoice,
    simulator: Option<SimFactory>,
) -> Harness<'static, BenchApp> {
    let options = LaunchOptions {
        backend: Some(backend),
        autoconnect: true,
        simulator,
        ephemeral: true,
    };
    Harness::builder()
        .with_size(eframe::egui::vec2(1600.0, 950.0))
        .build_ui_state(
            |ui, app: &mut BenchApp| app.frame(ui),
            BenchApp::new(options, None),
        )
}

/// Steps the live app (`run()` would never settle while plots repaint) until `cond` holds.
pub(crate) fn step_until(
    h: &mut Harness<'static, BenchApp>,
    what: &str,
    cond: impl Fn(&BenchApp) -> bool,
) {
    step_until_within(h, what, Duration::from_secs(10), cond)
}

/// [`step_until`] with its own time limit.
pub(crate) fn step_until_within(
    h: &mut Harness<'static, BenchApp>,
    what: &str,
    limit: Duration,
    cond: impl Fn(&BenchApp) -> bool,
) {
    let start = Instant::now();
    while !cond(h.state()) {
        if start.elapsed() > limit {
            let log: Vec<String> = h
                .state()
                .log
                .entries()
                .map(|e| format!("{:?} {}", e.kind, e.text))
                .collect();
            panic!("timed out waiting for: {what}; log:\n{}", log.join("\n"));
        }
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub(crate) fn connected(h: &mut Harness<'static, BenchApp>) {
    step_until(h, "connection and channel config", |a| {
        a.is_connected() && a.channel.applied.is_some()
    });
    step_until(h, "telemetry", |a| a.store.len() > 50);
}

/// The connected app on the controller tab, the traverse Kp read from the device; returns
/// the harness and that parameter's id.
fn on_the_controller_tab() -> (Harness<'static, BenchApp>, ParamId) {
    let mut h = harness();
    connected(&mut h);
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    step_until(&mut h, "params read", |a| {
        a.controller[0].fields[&kp.0].acked == Some(0.6395)
    });
    h.state_mut().settings.side_tab = SideTab::Controller;
    h.step();
    (h, kp)
}

fn signal(axis: Axis, k: AxisSignal) -> u8 {
    SignalId::axis(axis, k).0
}

#[test]
fn speed_mode_demand_reaches_the_plot_data() {
    let mut h = harness();
    connected(&mut h);
    // Give the axis a speed limit through the link, as the device holds none.
    let id = ParamId::axis(Axis::Traverse, AxisParam::SpeedLimit);
    gimbal_bench::gui::controller::apply_field(h.state_mut(), id, "5").unwrap();
    step_until(&mut h, "speed limit ack", |a| a.pending_count() == 0);
    h.state_mut().settings.side_tab = SideTab::Commands;
    h.step();
    h.get_by_label("Speed").click();
    step_until(&mut h, "speed mode acknowledged", |a| {
        a.commands[0].acked_mode == Some(gimbal_bench::link::Mode::Speed)
    });
    h.state_mut().commands[0].demand_text = "0.2".into();
    h.step();
    h.get_by_label("Send demand").click();
    step_until(&mut h, "demand acknowledged", |a| {
        a.commands[0].acked_demand == Some(0.2)
    });
    // The gyro rate in the store rises toward 0.2 rad/s, and the plot draws it.
    let gyro = signal(Axis::Traverse, AxisSignal::GyroRate);
    step_until(&mut h, "gyro rate near the demand", |a| {
        a.store.newest_time().is_some_and(|t| {
            let n = a.store.index_at_or_after(t);
            (a.store.value_at(gyro, n) - 0.2).abs() < 0.02
        })
    });
    h.step();
    let drawn = h
        .state()
        .plots
        .last_points
        .iter()
        .find(|(n, _)| n == "traverse.gyro_rate")
        .map(|p| p.1);
    assert!(
        drawn.is_some_and(|n| n > 10),
        "plot points of the gyro rate: {drawn:?}"
    );
    // The speed step was captured with its metrics.
    step_until(&mut h, "step capture", |a| !a.steps.captures.is_empty());
    let rec = &h.state().steps.captures[0];
    let m = rec.metrics.as_ref().expect("metrics");
    assert!(
        m.rise_time_s.is_some_and(|r| r > 0.0 && r < 0.5),
        "rise {:?}",
        m.rise_time_s
    );
}

#[test]
fn kp_change_shows_the_acknowledged_value() {
    let (mut h, kp) = on_the_controller_tab();
    h.state_mut().controller[0]
        .fields
        .get_mut(&kp.0)
        .unwrap()
        .text = "0.5".into();
    h.step();
    h.get_by_label("Apply all").click();
    step_until(&mut h, "kp ack", |a| {
        a.controller[0].fields[&kp.0].acked == Some(0.5)
    });
    assert!(
        h.state()
            .log
            .entries()
            .any(|e| e.kind == LogKind::Ack && e.text.contains("traverse.kp = 0.5"))
    );
    h.step();
    h.get_by_label("device: 0.5");
}

#[test]
fn invalid_lambda_is_refused_and_not_sent() {
    let mut h = harness();
    connected(&mut h);
    step_until(&mut h, "no pending", |a| a.pending_count() == 0);
    h.state_mut().settings.side_tab = SideTab::Controller;
    h.step();
    let lambda = ParamId::axis(Axis::Traverse, AxisParam::Lambda);
    let sent_before = h
        .state()
        .log
        .entries()
        .filter(|e| e.kind == LogKind::Sent)
        .count();
    for (text, msg) in [
        (
            "0.5",
            "invalid traverse.lambda = 0.5: allowed a finite number in [-1, 0] -",
        ),
        ("abc", "invalid traverse.lambda = \"abc\": not a number"),
    ] {
        h.state_mut().controller[0]
            .fields
            .get_mut(&lambda.0)
            .unwrap()
            .text = text.into();
        h.step();
        h.get_by_label(msg);
        assert!(gimbal_bench::gui::controller::apply_field(h.state_mut(), lambda, text).is_err());
        assert!(h.query_by_label("Apply all").is_some());
        h.get_by_label("Apply all").click();
        h.step();
    }
    let sent_after = h
        .state()
        .log
        .entries()
        .filter(|e| e.kind == LogKind::Sent)
        .count();
    assert_eq!(sent_before, sent_after, "an invalid λ must never be sent");
}

#[test]
fn sweep_starts_reports_progress_and_aborts() {
    let mut h = harness();
    connected(&mut h);
    h.state_mut().settings.side_tab = SideTab::Sweep;
    h.state_mut().settings.axis = 1;
    h.step();
    h.get_by_label("Start sweep").click();
    step_until(&mut h, "sweep progress", |a| {
        a.sweep[1].progress.is_some_and(|p| p.0 >= 1)
    });
    let (_, total, _) = h.state().sweep[1].progress.unwrap();
    assert_eq!(total, 761, "10–200 Hz in 0.25 Hz steps");
    h.get_by_label("Abort sweep").click();
    step_until(&mut h, "sweep aborted", |a| !a.sweep[1].running);
    assert!(
        h.state()
            .log
            .entries()
            .any(|e| e.text.contains("sweep on elevation aborted"))
    );
}

#[test]
fn a_multisine_from_the_sweep_panel_opens_its_frf_in_the_bode_tab() {
    let mut h = harness();
    connected(&mut h);
    step_until(&mut h, "no pending", |a| a.pending_count() == 0);
    h.state_mut().settings.side_tab = SideTab::Sweep;
    h.state_mut().settings.axis = 1;
    h.step();
    h.get_by_label("multisine").click();
    h.step();
    assert_eq!(h.state().sweep[1].excitation, ExcitationKind::Multisine);
    // 20–60 Hz in 1 Hz lines: a 1 s period, one transient and three analysed periods.
    {
        let sw = &mut h.state_mut().sweep[1];
        sw.start = "20".into();
        sw.end = "60".into();
        sw.step = "1".into();
        sw.amplitude = "1".into();
        sw.periods = "3".into();
        sw.transient = "1".into();
    }
    h.step();
    h.get_by_label_contains("estimated duration: 4 s (0.1 min), 1 transient + 3 analysed");
    let sent = |h: &Harness<'static, BenchApp>| {
        h.state()
            .log
            .entries()
            .filter(|e| e.kind == LogKind::Sent)
            .count()
    };
    // Invalid fields are named with what is allowed, and nothing is sent.
    for (field, text, msg) in [
        (
            0,
            "1",
            "invalid periods = 1: allowed an integer in [2, 65535]",
        ),
        (1, "x", "invalid transient periods = \"x\": not a number"),
        (
            2,
            "0.3",
            "invalid step_hz = 0.3: allowed a line spacing whose period 1/step_hz is a whole",
        ),
    ] {
        let before = sent(&h);
        {
            let sw = &mut h.state_mut().sweep[1];
            match field {
                0 => sw.periods = text.into(),
                1 => sw.transient = text.into(),
                _ => sw.step = text.into(),
            }
        }
        h.step();
        h.get_by_label_contains(msg);
        h.get_by_label("Start sweep").click();
        h.run_steps(2);
        assert_eq!(sent(&h), before, "{msg}: nothing invalid may be sent");
        assert!(!h.state().sweep[1].running);
        let sw = &mut h.state_mut().sweep[1];
        (sw.periods, sw.transient, sw.step) = ("3".into(), "1".into(), "1".into());
    }
    h.step();
    h.get_by_label("Start sweep").click();
    step_until(&mut h, "multisine progress", |a| {
        a.sweep[1].multisine_progress.is_some_and(|p| p.0 >= 1)
    });
    assert_eq!(h.state().sweep[1].multisine_progress.unwrap().1, 4);
    assert!(h.state().sweep[1].progress.is_none());
    step_until_within(
        &mut h,
        "the multisine's FRF",
        Duration::from_secs(20),
        |a| a.ident.frf.is_some(),
    );
    let app = h.state();
    let log: Vec<&str> = app.log.entries().map(|e| e.text.as_str()).collect();
    assert!(
        log.iter().any(|e| e.starts_with(
            "start multisine on elevation: 20–60 Hz in 1 Hz lines, 1 transient + 3 analysed"
        )),
        "{log:?}"
    );
    // The ACK's value is the duration the device will play.
    assert!(
        log.iter()
            .any(|e| e.starts_with("start multisine on elevation") && e.ends_with(" → runs 4.0 s")),
        "{log:?}"
    );
    assert!(log.contains(&"multisine on elevation completed"), "{log:?}");
    assert!(
        log.contains(&"FRF of the elevation multisine: 41 frequencies"),
        "{log:?}"
    );
    let frf = app.ident.frf.as_ref().unwrap();
    assert_eq!(frf.axis, Axis::Elevation);
    assert!(
        frf.origin.starts_with("the elevation multisine at "),
        "{}",
        frf.origin
    );
    let hz: Vec<f64> = frf.points.iter().map(|p| p.f_hz).collect();
    assert_eq!(hz, (20..=60).map(f64::from).collect::<Vec<_>>());
    for p in &frf.points {
        assert!(p.coherence > 0.99, "{p:?}");
    }
    // The simulated axis's response, sampled at 1 kHz, to a few tenths of a dB and degrees.
    let model = gimbal_bench::plant::AxisModel::default_for(gimbal_bench::plant::Axis::Elevation);
    let (mut worst_db, mut worst_deg) = (0.0f64, 0.0f64);
    for p in &frf.points {
        let want =
            model.sampled_frequency_response(2.0 * std::f64::consts::PI * p.f_hz, 1e-3, 0.0, 20);
        let got = num_complex::Complex64::from_polar(
            10f64.powf(p.mag_db / 20.0),
            p.phase_deg.to_radians(),
        );
        let r = got / want;
        worst_db = worst_db.max((20.0 * r.norm().log10()).abs());
        worst_deg = worst_deg.max(r.arg().to_degrees().abs());
    }
    println!("console multisine vs the sampled model: worst {worst_db:.3} dB, {worst_deg:.3}°");
    assert!(
        worst_db < 0.05 && worst_deg < 0.5,
        "{worst_db} dB, {worst_deg}°"
    );
    assert_eq!(app.settings.central_tab, CentralTab::Bode);
    assert_eq!(app.settings.bode_view, BodeView::Identification);
}

#[test]
fn estop_sets_torque_command_to_zero() {
    let mut h = harness();
    connected(&mut h);
    h.state_mut().settings.side_tab = SideTab::Commands;
    h.step();
    h.get_by_label("Torque").click();
    step_until(&mut h, "torque mode", |a| {
        a.commands[0].acked_mode == Some(gimbal_bench::link::Mode::Torque)
    });
    h.state_mut().commands[0].demand_text = "1.5".into();
    h.step();
    h.get_by_label("Send demand").click();
    let tq = signal(Axis::Traverse, AxisSignal::TorqueCommand);
    let latest = |a: &BenchApp| {
        a.store
            .newest_time()
            .map(|t| a.store.value_at(tq, a.store.index_at_or_after(t)))
    };
    step_until(&mut h, "torque applied", |a| {
        latest(a).is_some_and(|v| (v - 1.5).abs() < 1e-3)
    });
    // The key binding: Escape engages the E-STOP.
    h.key_press(eframe::egui::Key::Escape);
    step_until(&mut h, "e-stop engaged", |a| a.estop_engaged);
    step_until(&mut h, "torque zero", |a| latest(a) == Some(0.0));
    h.get_by_label("E-STOP ENGAGED");
}

#[test]
fn an_unstable_change_waits_for_confirmation() {
    let (mut h, kp) = on_the_controller_tab();
    h.get_by_label("Closed loop on shipped traverse model: GREEN");
    // Ten times Kp: the check simulates the loop on the traverse model and finds it unstable.
    h.state_mut().controller[0]
        .fields
        .get_mut(&kp.0)
        .unwrap()
        .text = "6.395".into();
    h.step();
    h.step();
    h.get_by_label("Closed loop on shipped traverse model: RED");
    h.get_by_label("Apply all").click();
    h.step();
    h.step();
    assert!(
        h.state().controller[0].pending_red.is_some(),
        "a red change must be held back"
    );
    h.get_by_label("Apply them to the device anyway?");
    h.get_by_label("Cancel").click();
    h.step();
    h.step();
    assert!(h.state().controller[0].pending_red.is_none());
    // Nothing was sent: the device still holds the old Kp.
    for _ in 0..20 {
        h.step();
    }
    assert_eq!(h.state().controller[0].fields[&kp.0].acked, Some(0.6395));
    assert!(
        !h.state()
            .log
            .entries()
            .any(|e| e.text.contains("traverse.kp = 6.395"))
    );
    // Confirmed, it is sent and acknowledged.
    h.get_by_label("Apply all").click();
    h.step();
    h.step();
    h.get_by_label("Apply anyway").click();
    step_until(&mut h, "kp ack", |a| {
        a.controller[0].fields[&kp.0].acked == Some(6.395)
    });
}

/// Records 0.6 s of the simulator with one Kp change at about 0.3 s, through the library.
pub(crate) fn recorded_session(dir: &std::path::Path) -> f64 {
    let (c, _server) = crate::support::sim_client(5);
    let rec = crate::support::record(&c, dir, Some(&["traverse.gyro_rate"]), None);
    std::thread::sleep(Duration::from_millis(300));
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    assert_eq!(c.set_param(kp, 0.8).unwrap(), 0.8);
    let changed_at = rec.status().host_time_s;
    std::thread::sleep(Duration::from_millis(300));
    rec.stop().unwrap();
    changed_at
}

#[test]
fn a_replay_shows_the_parameters_in_force_at_its_start_and_sends_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("replay");
    let changed_at = recorded_session(&dir);
    let kp = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    for (from_s, want) in [(0.0, 0.6395), (changed_at + 0.1, 0.8)] {
        let path = dir.clone();
        // Twice the recorded pace: the bar's speed reaches the replay.
        let speed = 2.0;
        let mut h = harness_for(
            BackendChoice::Session {
                path,
                from_s,
                speed,
            },
            None,
        );
        step_until(&mut h, "replayed telemetry", |a| a.store.len() > 20);
        let app = h.state();
        assert_eq!(
            app.controller[0].fields[&kp.0].acked,
            Some(want),
            "from {from_s} s"
        );
        assert_eq!(app.controller[0].fields[&kp.0].text, want.to_string());
        let noisy: Vec<&str> = app
            .log
            .entries()
            .filter(|e| matches!(e.kind, LogKind::Sent | LogKind::Error | LogKind::Nack))
            .map(|e| e.text.as_str())
            .collect();
        assert!(noisy.is_empty(), "a replay sends nothing: {noisy:?}");
        // A command given anyway is not sent, and the log says why.
        h.state_mut().estop();
        let last = h.state().log.last_of(LogKind::Info).unwrap();
        assert_eq!(last.text, "replay is read-only: E-STOP engage not sent");
        assert_eq!(h.state().pending_count(), 0);
        h.state_mut().start_recording();
        let last = h.state().log.last_of(LogKind::Info).unwrap();
        assert_eq!(
            last.text,
            "a replay is a recording already: nothing recorded"
        );
        assert!(h.state().recorder.is_none());
        // Its end is the end of the recording, not a lost device.
        step_until(&mut h, "the end of the replay", |a| a.lost);
        let log = &h.state().log;
        assert!(log.entries().all(|e| e.kind != LogKind::Error));
        let last = log.last_of(LogKind::Info).unwrap();
        assert!(
            last.text.starts_with("end of the recording"),
            "{}",
            last.text
        );
    }
}

#[test]
fn the_realization_is_shown_against_the_exact_operator() {
    use gimbal_bench::control::realization::Term;
    let (mut h, _kp) = on_the_controller_tab();
    let label = |t: &gimbal_bench::control::realization::TermComparison| {
        format!(
            "s^{} (integral term): worst {:.2} dB, {:.1}° over {}–{} Hz at 1 ms",
            t.exponent, t.worst_db, t.worst_deg, t.band_hz.0, t.band_hz.1
        )
    };
    // The device's Muir N = 5 of s^-0.9799 has almost no integral action below 1 Hz.
    let muir = h.state_mut().controller[0].term_comparison().unwrap();
    assert_eq!((muir.len(), muir[0].term), (1, Term::Integral));
    assert!(muir[0].worst_db > 10.0, "{}", muir[0].worst_db);
    h.step();
    h.get_by_label(&label(&muir[0]));
    // Typed (not yet applied) ORA of order 5 over 0.01–500 Hz: the panel follows the typing.
    let ora = ParamId::axis(Axis::Traverse, AxisParam::Realization);
    h.state_mut().controller[0]
        .fields
        .get_mut(&ora.0)
        .unwrap()
        .text = "1".into();
    h.step();
    let now = h.state_mut().controller[0].term_comparison().unwrap();
    assert!(now[0].worst_db < 1.0, "ORA worst {} dB", now[0].worst_db);
    h.step();
    h.get_by_label(&label(&now[0]));
}

/// The simulator with the multisine hidden from its hello (a device of an older firmware).
struct WithoutMultisine(Box<dyn gimbal_bench::link::DeviceBackend>);

impl gimbal_bench::link::DeviceBackend for WithoutMultisine {
    fn hello(&self) -> gimbal_bench::link::Hello {
        let mut h = self.0.hello();
        h.capabilities.0 &= !gimbal_bench::link::Capabilities::MULTISINE;
        h
    }
    fn handle(
        &mut self,
        cmd: &gimbal_bench::link::Command,
    ) -> Result<Option<f64>, gimbal_bench::link::Nack> {
        self.0.handle(cmd)
    }
    fn get_param(&self, id: ParamId) -> Option<f64> {
        self.0.get_param(id)
    }
    fn set_param(&mut self, id: ParamId, value: f64) -> Result<f64, gimbal_bench::link::Nack> {
        self.0.set_param(id, value)
    }
    fn tick(&mut self) {
        self.0.tick()
    }
    fn signal(&self, id: SignalId) -> f64 {
        self.0.signal(id)
    }
    fn supports_signal(&self, id: SignalId) -> bool {
        self.0.supports_signal(id)
    }
    fn status(&self) -> gimbal_bench::link::StatusFlags {
        self.0.status()
    }
    fn poll_event(&mut self) -> Option<gimbal_bench::link::Event> {
        self.0.poll_event()
    }
    fn watchdog_tripped(&mut self) {
        self.0.watchdog_tripped()
    }
    fn set_shaping(
        &mut self,
        axis: Axis,
        shaping: &gimbal_bench::shaping::Shaping,
    ) -> Result<gimbal_bench::shaping::Shaping, gimbal_bench::link::Nack> {
        self.0.set_shaping(axis, shaping)
    }
    fn shaping(
        &self,
        axis: Axis,
    ) -> Result<gimbal_bench::shaping::Shaping, gimbal_bench::link::Nack> {
        self.0.shaping(axis)
    }
}

#[test]
fn a_device_without_the_multisine_is_sent_none() {
    let factory: SimFactory = std::sync::Arc::new(|models| {
        let inner = seeded_simulator(1)(models)?;
        Ok(Box::new(WithoutMultisine(inner)) as Box<dyn gimbal_bench::link::DeviceBackend>)
    });
    let mut h = harness_for(BackendChoice::Simulator, Some(factory));
    connected(&mut h);
    step_until(&mut h, "no pending", |a| a.pending_count() == 0);
    h.state_mut().settings.side_tab = SideTab::Sweep;
    h.step();
    h.get_by_label("multisine").click();
    h.step();
    h.get_by_label_contains("the device does not offer the multisine");
    let sent = |h: &Harness<'static, BenchApp>| {
        h.state()
            .log
            .entries()
            .filter(|e| e.kind == LogKind::Sent)
            .count()
    };
    let before = sent(&h);
    h.get_by_label("Start sweep").click();
    h.run_steps(3);
    assert_eq!(sent(&h), before);
    // The stepped sine is still offered.
    h.get_by_label("stepped sine").click();
    h.step();
    assert!(
        h.query_by_label_contains("does not offer the multisine")
            .is_none()
    );
}
