//! A tool for the docs, not a test: opens the real console window (eframe, wgpu) on the
//! built-in simulator, in process, drives it through a short scripted session (speed mode, a
//! speed step, a second step, a sine; or an elevation sweep), then closes it, so that the
//! screenshots of `docs/screenshots/` can be shot while it runs (`docs/gui.md` shows how, under
//! Xvfb). Needs a display.
//!
//! `cargo run --release --example screenshot [-- TAB [SECONDS]]`, TAB one of `controller`,
//! `channel`, `sweep`, `steps` (what the window shows; default the connection view), SECONDS
//! how long the window stays open (default 12). Exits non-zero, naming the stage, unless every
//! scripted stage ran: a screenshot of a window that never got there would be a wrong picture.

use eframe::egui;
use gimbal_bench::gui::app::{BenchApp, CentralTab, SideTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions, SimFactory};
use gimbal_bench::gui::commands::send_demand_now;
use gimbal_bench::gui::controller::apply_field;
use gimbal_bench::link::{Axis, AxisParam, Command, Generator, Mode, ParamId};
use gimbal_bench::sim::device::SimDevice;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The stage the step script ends in (both steps captured, the sine sent), and the sweep's.
const STEPS_DONE: u32 = 4;
const SWEEP_STARTED: u32 = 10;

struct Scripted {
    app: BenchApp,
    sweep: bool,
    start: Instant,
    stage: u32,
    run_for: Duration,
    /// What the script reached, read after the window closed.
    reached: Arc<AtomicU32>,
    sweep_progressed: Arc<AtomicBool>,
}

impl eframe::App for Scripted {
    fn logic(&mut self, ctx: &egui::Context, frame: &mut eframe::Frame) {
        eframe::App::logic(&mut self.app, ctx, frame);
        let t = self.start.elapsed();
        let a = &mut self.app;
        if self.sweep && self.stage == 0 && a.is_connected() && a.store.len() > 200 {
            a.settings.axis = 1;
            let plan = a.sweep[1].plan().expect("prefilled plan");
            a.sweep[1].running = true;
            a.send(
                Command::StartSweep(gimbal_bench::link::SweepSpec {
                    axis: Axis::Elevation,
                    start_hz: plan.start_hz,
                    end_hz: plan.end_hz,
                    step_hz: plan.step_hz,
                    cycles: plan.cycles as u16,
                    amplitude: plan.amplitude,
                    loop_kind: gimbal_bench::link::SweepLoop::OpenTorque,
                }),
                gimbal_bench::gui::app::Purpose::Sweep(Axis::Elevation),
            );
            a.plots.settings.axes = 1;
            self.stage = SWEEP_STARTED;
        }
        if self.stage == SWEEP_STARTED && a.sweep[1].progress.is_some() {
            self.sweep_progressed.store(true, Ordering::SeqCst);
        }
        if self.stage == 0 && a.is_connected() && a.store.len() > 200 {
            let _ = apply_field(a, ParamId::axis(Axis::Traverse, AxisParam::SpeedLimit), "5");
            a.commands[0].mode = Mode::Speed;
            a.send(
                Command::SetMode {
                    axis: Axis::Traverse,
                    mode: Mode::Speed,
                },
                gimbal_bench::gui::app::Purpose::Mode(Axis::Traverse, Mode::Speed),
            );
            self.stage = 1;
        } else if self.stage == 1 && a.commands[0].acked_mode == Some(Mode::Speed) {
            a.commands[0].demand_text = "0.2".into();
            send_demand_now(a, Axis::Traverse, 0.2);
            self.stage = 2;
        } else if self.stage == 2 && !a.steps.captures.is_empty() {
            a.commands[0].demand_text = "-0.1".into();
            send_demand_now(a, Axis::Traverse, -0.1);
            self.stage = 3;
        } else if self.stage == 3 && a.steps.captures.len() >= 2 {
            a.send(
                Command::SetGenerator {
                    axis: Axis::Traverse,
                    generator: Generator::Sine {
                        amplitude: 0.1,
                        frequency_hz: 1.0,
                    },
                },
                gimbal_bench::gui::app::Purpose::Plain,
            );
            self.stage = STEPS_DONE;
        }
        self.reached.store(self.stage, Ordering::SeqCst);
        if t > self.run_for {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        eframe::App::ui(&mut self.app, ui, frame);
    }
}

/// Has its own `main` because winit must own the main thread.
fn main() {
    let mut args = std::env::args().skip(1);
    let tab = args.next().unwrap_or_default();
    if !["", "controller", "channel", "sweep", "steps"].contains(&tab.as_str()) {
        eprintln!("screenshot: invalid TAB '{tab}': allowed controller, channel, sweep or steps");
        std::process::exit(2);
    }
    let secs: u64 = match args.next().map(|s| s.parse::<u64>()) {
        None => 12,
        Some(Ok(s)) if s >= 1 => s,
        Some(_) => {
            eprintln!("screenshot: invalid SECONDS: allowed a whole number of seconds ≥ 1");
            std::process::exit(2);
        }
    };
    let sim: SimFactory = Arc::new(|| Ok(Box::new(SimDevice::new(1).map_err(|e| e.to_string())?)));
    let options = LaunchOptions {
        backend: Some(BackendChoice::Simulator),
        autoconnect: true,
        simulator: Some(sim),
        ephemeral: true,
    };
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1600.0, 950.0])
            .with_position([0.0, 0.0]),
        ..Default::default()
    };
    let sweep = tab == "sweep";
    let reached = Arc::new(AtomicU32::new(0));
    let sweep_progressed = Arc::new(AtomicBool::new(false));
    let (r, p) = (reached.clone(), sweep_progressed.clone());
    let run = eframe::run_native(
        "gimbal-bench screenshot",
        native,
        Box::new(move |_cc| {
            let mut app = BenchApp::new(options, None);
            match tab.as_str() {
                "sweep" => app.settings.side_tab = SideTab::Sweep,
                "controller" => app.settings.side_tab = SideTab::Controller,
                "channel" => app.settings.side_tab = SideTab::Channel,
                "steps" => {
                    app.settings.side_tab = SideTab::Controller;
                    app.settings.central_tab = CentralTab::Steps;
                }
                _ => {}
            }
            Ok(Box::new(Scripted {
                app,
                sweep,
                start: Instant::now(),
                stage: 0,
                run_for: Duration::from_secs(secs),
                reached: r,
                sweep_progressed: p,
            }))
        }),
    );
    if let Err(e) = run {
        eprintln!(
            "screenshot: cannot open the window: {e} (is DISPLAY set to a running X server?)"
        );
        std::process::exit(1);
    }
    let stage = reached.load(Ordering::SeqCst);
    let missed = if sweep {
        (stage != SWEEP_STARTED)
            .then(|| "the sweep never started (no connection or telemetry)".to_string())
            .or_else(|| {
                (!sweep_progressed.load(Ordering::SeqCst))
                    .then(|| "the sweep started but reported no progress".to_string())
            })
    } else {
        (stage != STEPS_DONE).then(|| format!("the script stopped at stage {stage} of {STEPS_DONE} (0: no telemetry, 1: speed mode not acknowledged, 2-3: a step not captured)"))
    };
    if let Some(why) = missed {
        eprintln!(
            "screenshot: {why} within {secs} s: the window did not show what the docs picture"
        );
        std::process::exit(1);
    }
    println!("screenshot: every scripted stage ran");
}
