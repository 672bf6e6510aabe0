//! The Sessions tab and the §5 console polish, driven through egui_kittest: sessions recorded
//! in the test (one of them damaged) listed in the library, a note typed and saved that
//! survives a restart without changing a recorded byte, Compare and Open as requests the app
//! carries out; on a replay every sending control disabled, the device's mode shown from its
//! telemetry, and a device value typed 500 printed as 500.

#![cfg(feature = "gui")]

use std::path::{Path, PathBuf};
use std::time::Duration;

use crc::{CRC_32_ISO_HDLC, Crc};
use eframe::egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use gimbal_bench::gui::app::{BenchApp, CentralTab, SideTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions, seeded_simulator};
use gimbal_bench::link::{Axis, AxisParam, Mode, ParamId};
use gimbal_bench::session::{Condition, SessionEntry};

use crate::gui_app::{connected, step_until};

/// The app with `sessions` as its sessions folder, connecting to `backend` when given.
fn app_on(sessions: &Path, backend: Option<BackendChoice>) -> Harness<'static, BenchApp> {
    let options = LaunchOptions {
        autoconnect: backend.is_some(),
        backend,
        simulator: Some(seeded_simulator(1)),
        ephemeral: true,
    };
    let app = BenchApp::new(options, None).with_sessions_dir(sessions);
    Harness::builder()
        .with_size(eframe::egui::vec2(1600.0, 950.0))
        .build_ui_state(|ui, app: &mut BenchApp| app.frame(ui), app)
}

/// Records `ms` of the simulator into `dir`; `speed_step` puts the traverse axis in speed
/// mode with a demand while recording.
fn record(dir: &Path, ms: u64, speed_step: bool) {
    let (c, _server) = crate::support::sim_client(7);
    let rec = crate::support::record(
        &c,
        dir,
        Some(&["traverse.gyro_rate", "traverse.mode", "elevation.mode"]),
        None,
    );
    std::thread::sleep(Duration::from_millis(ms / 2));
    if speed_step {
        crate::support::traverse_speed_step(&c, 0.2);
    }
    std::thread::sleep(Duration::from_millis(ms / 2));
    rec.stop().unwrap();
}

/// CRC-32 and length of every recorded file of a session.
fn checksums(dir: &Path) -> Vec<(String, u32, usize)> {
    const CRC: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);
    [
        "session.json",
        "telemetry.bin",
        "index.bin",
        "commands.jsonl",
    ]
    .iter()
    .map(|f| {
        let b = std::fs::read(dir.join(f)).unwrap();
        (f.to_string(), CRC.checksum(&b), b.len())
    })
    .collect()
}

fn listed(h: &mut Harness<'static, BenchApp>, n: usize) {
    h.state_mut().settings.central_tab = CentralTab::Sessions;
    h.step();
    step_until(h, "the sessions listed", |a| {
        !a.sessions.is_listing() && a.sessions.entries.len() == n
    });
    h.step();
}

fn entry<'a>(a: &'a BenchApp, folder: &str) -> &'a SessionEntry {
    a.sessions
        .entries
        .iter()
        .find(|e| e.folder == folder)
        .unwrap_or_else(|| panic!("no entry {folder}"))
}

#[test]
fn the_library_lists_recorded_sessions_and_a_saved_note_survives_a_restart() {
    let tmp = tempfile::tempdir().unwrap();
    let sessions = tmp.path().join("sessions");
    let (a, b) = (sessions.join("bench-a"), sessions.join("bench-b"));
    record(&a, 400, true);
    record(&b, 300, false);
    // bench-b loses the end of its last chunk: a damaged recording, still openable.
    let t = b.join("telemetry.bin");
    let len = std::fs::metadata(&t).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&t)
        .unwrap()
        .set_len(len - 30)
        .unwrap();
    std::fs::create_dir_all(sessions.join("holiday-photos")).unwrap();
    let before = checksums(&a);

    let mut h = app_on(&sessions, None);
    listed(&mut h, 3);
    {
        let app = h.state();
        let ia = entry(app, "bench-a").info.as_ref().unwrap();
        assert_eq!(ia.condition, Condition::Clean, "{:?}", ia.remarks);
        assert_eq!(ia.modes_text(), "traverse: Speed");
        assert_eq!(ia.speed_steps, 1);
        assert!(ia.frames.is_some_and(|f| f > 100), "{:?}", ia.frames);
        let ib = entry(app, "bench-b").info.as_ref().unwrap();
        assert_eq!(ib.condition, Condition::Damaged);
        assert!(
            ib.remarks.iter().any(|r| r.contains("truncated")),
            "{:?}",
            ib.remarks
        );
    }
    h.get_by_label("damaged");
    h.get_by_label("holiday-photos: not a session: no session.json");
    // A click on a header sorts by it; a second click the other way.
    h.get_by_label("duration").click();
    // One frame takes the click, the next draws the new order.
    h.run_steps(2);
    let order = |h: &Harness<'static, BenchApp>| {
        h.state()
            .sessions
            .entries
            .iter()
            .map(|e| e.folder.clone())
            .collect::<Vec<_>>()
    };
    assert_eq!(order(&h), ["bench-b", "bench-a", "holiday-photos"]);
    h.get_by_label("duration (asc)").click();
    h.run_steps(2);
    assert_eq!(order(&h), ["bench-a", "bench-b", "holiday-photos"]);

    // The damaged one: what the reader recovers, shown when it is checked.
    h.get_by_label("bench-b").click();
    h.run_steps(2);
    step_until(&mut h, "the recovery check", |a| !a.sessions.is_waiting());
    h.step();
    h.get_by_label_contains("a torn last write of");
    h.get_by_label("bench-b").click(); // unchecked again
    h.step();

    // A note and tags typed and saved for bench-a.
    h.get_by_label("bench-a").click();
    h.run_steps(2);
    let note = "Kp 0.8 rings at 7 Hz";
    let notes = h.get_by_role_and_label(Role::MultilineTextInput, "notes");
    notes.focus();
    h.step();
    h.get_by_role_and_label(Role::MultilineTextInput, "notes")
        .type_text(note);
    h.step();
    let tags = h.get_by_role_and_label(Role::TextInput, "tags (comma-separated)");
    tags.focus();
    h.step();
    h.get_by_role_and_label(Role::TextInput, "tags (comma-separated)")
        .type_text("ringing, notch");
    h.step();
    h.get_by_label("Save notes and tags").click();
    h.run_steps(2);
    h.get_by_label("saved to annotations.json");
    assert_eq!(
        checksums(&a),
        before,
        "saving notes changes no recorded byte"
    );
    // The filter finds it by its tag.
    h.state_mut().sessions.filter = "NOTCH".into();
    h.step();
    assert_eq!(h.state().sessions.shown().len(), 1);
    h.get_by_label("1 of 2 sessions");
    drop(h);

    // A restart: a new console on the same folder shows the note, the recording unchanged.
    let mut h = app_on(&sessions, None);
    listed(&mut h, 3);
    let ia = entry(h.state(), "bench-a").info.as_ref().unwrap();
    assert_eq!(ia.annotations.notes, note);
    assert_eq!(ia.annotations.tags, ["ringing", "notch"]);
    h.get_by_label(note);
    h.get_by_label("ringing, notch");
    assert_eq!(checksums(&a), before);
    let r = gimbal_bench::session::SessionReader::open(&a).unwrap();
    assert!(r.recovery.is_clean() && !r.recovery.index_rebuilt);

    // Two checked: Compare opens them in the review workspace; then Replay replays the
    // damaged one (Open reviews it whole).
    h.get_by_label("bench-a").click();
    h.run_steps(2);
    h.get_by_label("bench-b").click();
    h.run_steps(2);
    h.get_by_label("Compare").click();
    h.run_steps(2);
    assert_eq!(h.state().compare_request, Some((a.clone(), b.clone())));
    assert_eq!(h.state().settings.central_tab, CentralTab::Review);
    h.state_mut().settings.central_tab = CentralTab::Sessions;
    h.run_steps(2);
    h.get_by_label("bench-a").click();
    h.run_steps(2);
    h.get_by_label("Replay").click();
    h.run_steps(2);
    step_until(&mut h, "the damaged session replaying", |a| {
        a.connection().is_some_and(|c| c.replay().is_some()) && a.frames > 20
    });
    assert_eq!(h.state().settings.central_tab, CentralTab::Plots);
}

/// Records a session whose traverse axis goes into speed mode half-way.
fn speed_session(tmp: &Path) -> PathBuf {
    let dir = tmp.join("sessions").join("speed");
    record(&dir, 600, true);
    dir
}

fn disabled(h: &Harness<'static, BenchApp>, label: &str) -> bool {
    h.get_by_label(label).accesskit_node().is_disabled()
}

#[test]
fn on_a_replay_every_sending_control_is_disabled_and_the_mode_comes_from_telemetry() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = speed_session(tmp.path());
    let mut h = app_on(
        &tmp.path().join("sessions"),
        Some(BackendChoice::Session {
            path: dir,
            from_s: 0.0,
            speed: 2.0,
        }),
    );
    step_until(&mut h, "replayed telemetry", |a| a.frames > 20);
    let why = "a replay is read-only: nothing is sent to a device";
    assert_eq!(h.state().read_only(), Some(why));
    h.state_mut().settings.side_tab = SideTab::Sweep;
    h.step();
    assert!(disabled(&h, "Start sweep"), "Start sweep on a replay");
    assert!(disabled(&h, "Abort sweep"));
    h.get_by_label(&format!("{why}: no sweep can be started"));
    h.state_mut().settings.side_tab = SideTab::Commands;
    h.step();
    h.get_by_label(&format!("{why}: commands are disabled"));
    for b in ["Off", "Torque", "Speed", "Position", "Track"] {
        assert!(disabled(&h, b), "mode {b}");
    }
    // The recording's device went into speed mode: the panel shows it with no ACK at all.
    step_until(&mut h, "the mode from telemetry", |a| {
        gimbal_bench::gui::commands::telemetry_mode(&a.telemetry(), Axis::Traverse).as_deref()
            == Some("Speed")
    });
    h.step();
    h.get_by_label("device mode: Speed (telemetry)");
    assert_eq!(h.state().commands[0].acked_mode, None);
    // The demand's controls show for a mode with a demand.
    h.state_mut().commands[0].mode = Mode::Speed;
    h.step();
    assert!(disabled(&h, "Send demand"));
    assert!(disabled(&h, "+ jog"));
    assert!(disabled(&h, "Start generator"));
    assert!(disabled(&h, "Stop generator"));
    h.state_mut().settings.side_tab = SideTab::Controller;
    h.step();
    assert!(disabled(&h, "Apply all"));
    h.get_by_label(&format!(
        "{why}: values can be typed and checked, not applied"
    ));
    h.state_mut().settings.side_tab = SideTab::Channel;
    h.step();
    assert!(disabled(&h, "Send to device"));
    assert!(
        h.get_by_label_contains("(Esc)")
            .accesskit_node()
            .is_disabled()
    );
    // Nothing was sent, and nothing refused in the log.
    let noisy: Vec<String> = h
        .state()
        .log
        .entries()
        .filter(|e| {
            matches!(
                e.kind,
                gimbal_bench::gui::log::LogKind::Sent | gimbal_bench::gui::log::LogKind::Nack
            ) || e.text.contains("not sent")
        })
        .map(|e| e.text.clone())
        .collect();
    assert!(noisy.is_empty(), "{noisy:?}");
}

#[test]
fn on_connect_the_mode_shows_from_telemetry_and_a_typed_500_prints_as_500() {
    let tmp = tempfile::tempdir().unwrap();
    let mut h = app_on(tmp.path(), Some(BackendChoice::Simulator));
    connected(&mut h);
    h.state_mut().settings.side_tab = SideTab::Commands;
    h.step();
    // No mode was commanded: the device's own Off, streamed, not "not acknowledged yet".
    h.get_by_label("device mode: Off (telemetry)");
    assert!(!disabled(&h, "Speed"), "a live device takes commands");
    h.get_by_label("Speed").click();
    step_until(&mut h, "speed mode in telemetry", |a| {
        a.commands[0].acked_mode == Some(Mode::Speed)
            && gimbal_bench::gui::commands::telemetry_mode(&a.telemetry(), Axis::Traverse)
                .as_deref()
                == Some("Speed")
    });
    h.step();
    h.get_by_label("device mode: Speed (telemetry)");

    // 500 Hz typed and applied as the ORA band's upper edge prints as 500.
    h.state_mut().settings.side_tab = SideTab::Controller;
    h.step();
    let hi = ParamId::axis(Axis::Traverse, AxisParam::OraHighHz);
    step_until(&mut h, "params read", |a| {
        a.controller[0].fields[&hi.0].acked.is_some() && a.pending_count() == 0
    });
    h.state_mut().controller[0]
        .fields
        .get_mut(&hi.0)
        .unwrap()
        .text = "500".into();
    gimbal_bench::gui::controller::apply_field(h.state_mut(), hi, "500").unwrap();
    step_until(&mut h, "the ACK", |a| a.pending_count() == 0);
    h.step();
    h.get_by_label("device: 500");
    // A device that reads it back through rad/s and Hz holds 499.99999999999994: still 500.
    h.state_mut().controller[0].acknowledged(hi, 499.999_999_999_999_94, false);
    h.step();
    h.get_by_label("device: 500");
    assert!(h.query_by_label_contains("499.99").is_none());
}

#[test]
fn no_sessions_folder_yet_is_an_empty_library_not_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let mut h = app_on(&tmp.path().join("sessions"), None);
    listed(&mut h, 0);
    assert!(h.state().sessions.root_errors.is_empty());
    h.get_by_label_contains("No sessions yet");
}
