//! Sample 0 of a sweep has one definition (`excitation::SampleZero`: the first telemetry
//! frame after the start's ACK that shows SWEEP_ACTIVE on the axis): the console's sweep
//! panel, which applies it live, and the session reader (`session::sweeps`), which applies it
//! from the ACK in the recorded stream, find the same frame in the same recording.

#![cfg(feature = "gui")]

use crate::gui_app::{connected, harness_for, step_until};
use egui_kittest::kittest::Queryable;
use gimbal_bench::gui::app::SideTab;
use gimbal_bench::gui::backend::{BackendChoice, seeded_simulator};
use gimbal_bench::session::{SessionReader, find_sweeps};

#[test]
fn the_console_and_the_session_reader_agree_on_sample_0() {
    let home = tempfile::tempdir().unwrap();
    let mut h = harness_for(BackendChoice::Simulator, Some(seeded_simulator(1)));
    connected(&mut h);
    step_until(&mut h, "no pending", |a| a.pending_count() == 0);
    h.state_mut().sessions.set_home(home.path().to_path_buf());
    h.state_mut().record_name = "sweep-0".into();
    h.state_mut().start_recording();
    assert!(h.state().recorder.is_some(), "recording started");
    h.state_mut().settings.side_tab = SideTab::Sweep;
    h.state_mut().settings.axis = 1;
    h.step();
    h.get_by_label("multisine").click();
    h.step();
    {
        // 20–60 Hz in 1 Hz lines: one transient and two analysed periods of 1 s.
        let sw = &mut h.state_mut().sweep[1];
        sw.start = "20".into();
        sw.end = "60".into();
        sw.step = "1".into();
        sw.amplitude = "1".into();
        sw.periods = "2".into();
        sw.transient = "1".into();
    }
    h.step();
    h.get_by_label("Start sweep").click();
    step_until(&mut h, "sample 0 seen by the console", |a| {
        a.sweep[1].record_start_s.is_some()
    });
    let console_s = h.state().sweep[1].record_start_s.unwrap();
    // A few frames more, so the recording holds the frames after sample 0.
    let until = h.state().store.len() + 200;
    step_until(&mut h, "frames after sample 0", |a| a.store.len() > until);
    h.state_mut().stop_recording();
    let reader = SessionReader::open(&home.path().join("sweep-0")).unwrap();
    let found = find_sweeps(&reader, None).unwrap();
    let sweep = found
        .sweeps
        .last()
        .expect("the recording holds the multisine");
    let reader_us = sweep.start_time_us.expect("the reader found sample 0");
    assert_eq!(
        (console_s * 1e6).round() as u64,
        reader_us,
        "console {console_s} s, session reader {reader_us} µs"
    );
}
