//! A measurement, not a test: how long the console's frames take in a real window (eframe,
//! glow) while the UI is busy. It opens the console on the built-in simulator, starts a tuning
//! of the traverse axis from the Tune tab (started again whenever one finishes, so one always
//! runs), shows the Filters tab with one notch and edits that notch's centre frequency every
//! frame, for SECONDS (default 8). Each frame's `logic` + `ui` time (what eframe's update costs
//! the UI thread) is recorded from the first edit on; at the end the worst, p99, median and the
//! count are printed. Needs a display (under Xvfb: see `docs/gui.md`, "Frame times").
//!
//! `cargo run --release --example frame_times [-- SECONDS]`

use eframe::egui;
use gimbal_bench::gui::app::{BenchApp, CentralTab, SideTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions, seeded_simulator};
use gimbal_bench::gui::filters_panel::FilterKind;
use gimbal_bench::link::Axis;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The scenario's state, one step a frame.
struct Measured {
    app: BenchApp,
    /// When the edits started (the measurement's window).
    editing_since: Option<Instant>,
    run_for: Duration,
    /// Frames edited so far (the notch's frequency follows it).
    edits: u64,
    /// `logic`'s time in the frame being drawn.
    logic: Duration,
    /// Each measured frame's `logic` + `ui` time.
    times: Arc<Mutex<Vec<Duration>>>,
    /// Tunings started (a finished one is started again).
    tunings: Arc<Mutex<u32>>,
}

impl Measured {
    /// Starts a tuning of the traverse axis with the Tune tab's defaults when none runs.
    fn keep_tuning(&mut self) {
        if !self.app.tune_running(Axis::Traverse) && self.app.start_tuning(Axis::Traverse) {
            *self.tunings.lock().unwrap() += 1;
        }
    }
}

impl eframe::App for Measured {
    fn logic(&mut self, ctx: &egui::Context, frame: &mut eframe::Frame) {
        let t0 = Instant::now();
        eframe::App::logic(&mut self.app, ctx, frame);
        let a = &mut self.app;
        if self.editing_since.is_none() && a.is_connected() && a.store().len() > 200 {
            a.settings_mut().central_tab = CentralTab::Filters;
            a.settings_mut().side_tab = SideTab::Tune;
            a.settings_mut().axis = 0;
            a.filters_mut(Axis::Traverse).add(FilterKind::Notch);
            self.editing_since = Some(Instant::now());
        }
        if let Some(since) = self.editing_since {
            self.keep_tuning();
            // A new centre each frame: 40.0 … 44.9 Hz, so every frame's figures are new.
            self.edits += 1;
            let f = 40.0 + (self.edits % 50) as f64 * 0.1;
            if let Some(row) = self.app.filters_mut(Axis::Traverse).rows.first_mut() {
                row.texts[0] = format!("{f:.1}");
            }
            if since.elapsed() > self.run_for {
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
            ctx.request_repaint();
        }
        self.logic = t0.elapsed();
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let t0 = Instant::now();
        eframe::App::ui(&mut self.app, ui, frame);
        if self.editing_since.is_some() {
            self.times.lock().unwrap().push(self.logic + t0.elapsed());
        }
    }
}

/// Milliseconds with two decimals.
fn ms(d: Duration) -> String {
    format!("{:.2} ms", d.as_secs_f64() * 1e3)
}

/// Has its own `main` because winit must own the main thread.
fn main() {
    let secs: u64 = match std::env::args().nth(1).map(|s| s.parse::<u64>()) {
        None => 8,
        Some(Ok(s)) if s >= 1 => s,
        Some(_) => {
            eprintln!("frame_times: invalid SECONDS: allowed a whole number of seconds ≥ 1");
            std::process::exit(2);
        }
    };
    let options = LaunchOptions {
        backend: Some(BackendChoice::Simulator),
        autoconnect: true,
        simulator: Some(seeded_simulator(1)),
        ephemeral: true,
    };
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1600.0, 950.0])
            .with_position([0.0, 0.0]),
        ..Default::default()
    };
    let times = Arc::new(Mutex::new(Vec::new()));
    let tunings = Arc::new(Mutex::new(0u32));
    let (t, n) = (times.clone(), tunings.clone());
    let run = eframe::run_native(
        "gimbal-bench frame times",
        native,
        Box::new(move |_cc| {
            Ok(Box::new(Measured {
                app: BenchApp::new(options, None),
                editing_since: None,
                run_for: Duration::from_secs(secs),
                edits: 0,
                logic: Duration::ZERO,
                times: t,
                tunings: n,
            }))
        }),
    );
    if let Err(e) = run {
        eprintln!(
            "frame_times: cannot open the window: {e} (is DISPLAY set to a running X server?)"
        );
        std::process::exit(1);
    }
    let mut v = times.lock().unwrap().clone();
    let tunings = *tunings.lock().unwrap();
    if v.is_empty() || tunings == 0 {
        eprintln!(
            "frame_times: nothing measured within {secs} s (no telemetry from the simulator, or \
             no tuning started)"
        );
        std::process::exit(1);
    }
    v.sort();
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    println!(
        "frame_times: Filters tab edited every frame for {secs} s while tuning ({tunings} \
         tuning run(s) started): {} frames, worst {}, p99 {}, median {}",
        v.len(),
        ms(v[v.len() - 1]),
        ms(at(0.99)),
        ms(at(0.5)),
    );
}
