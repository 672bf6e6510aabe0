//! Opens the real console window (eframe, wgpu) on the built-in simulator, in process, drives
//! it through a short scripted session (speed mode, a speed step, a sine), then closes it.
//! Runs only with `GUI_SHOT=1`: it needs a display. `docs/gui.md` shows how to run it under Xvfb and
//! shoot the screenshots of `docs/screenshots/` while it runs
//! (`GUI_SHOT_TAB=controller|channel|sweep|steps` picks what the window shows).

use eframe::egui;
use gimbal_bench::gui::app::{BenchApp, CentralTab, SideTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions, SimFactory};
use gimbal_bench::gui::commands::send_demand_now;
use gimbal_bench::gui::controller::apply_field;
use gimbal_bench::link::{Axis, AxisParam, Command, Generator, Mode, ParamId};
use gimbal_bench::sim::device::SimDevice;
use std::sync::Arc;
use std::time::{Duration, Instant};

struct Scripted {
    app: BenchApp,
    sweep: bool,
    start: Instant,
    stage: u32,
    run_for: Duration,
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
            self.stage = 10;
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
            self.stage = 4;
        }
        if t > self.run_for {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        eframe::App::ui(&mut self.app, ui, frame);
    }
}

/// Runs only with `GUI_SHOT=1` (it needs a display); otherwise says so and passes. Has its
/// own `main` (`harness = false`) because winit must own the main thread.
fn main() {
    if std::env::var("GUI_SHOT").as_deref() != Ok("1") {
        println!("gui_screenshot: skipped (set GUI_SHOT=1 and a DISPLAY to open the window)");
        return;
    }
    let sim: SimFactory = Arc::new(|| Ok(Box::new(SimDevice::new(1).map_err(|e| e.to_string())?)));
    let options = LaunchOptions {
        backend: Some(BackendChoice::Simulator),
        autoconnect: true,
        simulator: Some(sim),
        ephemeral: true,
    };
    let secs: u64 = std::env::var("GUI_SHOT_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12);
    let tab = std::env::var("GUI_SHOT_TAB").unwrap_or_default();
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1600.0, 950.0])
            .with_position([0.0, 0.0]),
        ..Default::default()
    };
    eframe::run_native(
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
            let sweep = tab == "sweep";
            Ok(Box::new(Scripted {
                app,
                sweep,
                start: Instant::now(),
                stage: 0,
                run_for: Duration::from_secs(secs),
            }))
        }),
    )
    .expect("window");
}
