//! The live bench console (feature `gui`): an eframe/egui thin client over the link's client
//! API.
//!
//! Data: device → link (client thread: decoder, telemetry channel) → [`app::BenchApp::tick`]
//! drains it into the [`crate::store::TelemetryStore`] → the views. Commands: a view calls
//! [`app::BenchApp::send`] → client → device → ACK/NACK → the view shows the acknowledged value.
//! Models: one model in use per axis ([`model_in_use`]), changed only by
//! [`app::BenchApp::use_model`]; the loop check, the Bode tab ([`bode_tab`]: identification
//! workspace and loop Bode) and the simulated gimbal all read it.
//! The side panel's Tune tab ([`tune_panel`], the run in [`tune_job`]) tunes on it and only
//! fills the controller panel's fields: Apply there sends them.
//! workspace and loop Bode) and the simulated gimbal all read it. Sessions: the Sessions tab
//! ([`sessions_view`]) lists recordings through [`crate::session::library`] and asks the app
//! (a [`sessions_view::LibraryRequest`]) to open or compare them.
//! See `docs/gui.md` for the window and its keys.

use eframe::egui;

pub mod app;
pub mod app_command;
pub mod backend;
pub mod bode_tab;
pub mod channel_panel;
pub mod commands;
pub mod connection_bar;
pub mod controller;
pub mod filters_panel;
pub mod freq_axis;
pub mod frf_curves;
pub mod ident_job;
pub mod ident_view;
pub mod ident_workspace;
pub mod job;
pub mod log;
pub mod loop_bode;
pub mod model_in_use;
pub mod plots;
pub mod review_job;
pub mod review_view;
pub mod sessions_view;
pub mod source_view;
pub mod step_view;
pub mod sweep_panel;
pub mod tune_job;
pub mod tune_panel;

pub use app::BenchApp;
pub use backend::{BackendChoice, LaunchOptions, SimFactory, builtin_simulator, seeded_simulator};

/// Opens the console window and runs it until closed.
pub fn run(options: LaunchOptions) -> anyhow::Result<()> {
    run_with(options, None)
}

/// Opens the console on the review of the session folder `dir` (`gimbal-bench --review`).
pub fn run_review(options: LaunchOptions, dir: std::path::PathBuf) -> anyhow::Result<()> {
    run_with(options, Some(dir))
}

fn run_with(options: LaunchOptions, review: Option<std::path::PathBuf>) -> anyhow::Result<()> {
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("gimbal-bench — live console")
            .with_inner_size([1600.0, 950.0])
            .with_min_inner_size([1000.0, 650.0]),
        ..Default::default()
    };
    eframe::run_native(
        "gimbal-bench",
        native,
        Box::new(move |cc| {
            let mut app = BenchApp::new(options, cc.storage);
            app.repaint().attach(&cc.egui_ctx);
            if let Some(dir) = review {
                app.open_review(dir);
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| anyhow::anyhow!("the console window failed: {e}"))
}
