//! A tool for the docs, not a test: opens the real console window (eframe, wgpu) on the
//! built-in simulator, in process, drives it through a short scripted session (speed mode, a
//! speed step, a second step, a sine; or an elevation sweep; or an identification), then
//! closes it, so that the screenshots of `docs/screenshots/` can be shot while it runs
//! (`docs/gui.md` shows how, under Xvfb). Needs a display.
//!
//! `cargo run --release --example screenshot [-- TAB [SECONDS]]`, TAB one of `controller`,
//! `channel`, `sweep`, `steps`, `ident`, `loop`, `tune` (what the window shows; default the
//! connection view), SECONDS how long the window stays open (default 12). `ident` and `loop` first write
//! the FRF of a simulated sweep of a traverse axis that is not the shipped one (what
//! `gimbal-bench sim --scenario sweep --json` writes) to a temporary file, open it in the Bode
//! tab as "Open FRF…" does and identify it (`ident` ends there, the fit beside the shipped
//! model); `loop` also puts the fit in use (the simulator is rebuilt on it) and shows the speed
//! loop's Bode view. `tune` runs the step script (so a measured step exists), then a tuning in
//! the Tune tab with its defaults, and ends on its result row and preview. Exits non-zero,
//! naming the stage, unless every scripted stage ran: a screenshot of a window that never got
//! there would be a wrong picture.

use eframe::egui;
use gimbal_bench::gui::app::{BenchApp, CentralTab, SideTab};
use gimbal_bench::gui::backend::{BackendChoice, LaunchOptions, seeded_simulator};
use gimbal_bench::gui::bode_tab::BodeView;
use gimbal_bench::gui::controller::apply_field;
use gimbal_bench::gui::ident_workspace::IdentRequest;
use gimbal_bench::link::{Axis, AxisParam, Command, Generator, Mode, ParamId};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The stage the step script ends in (both steps captured, the sine sent), and the sweep's.
const STEPS_DONE: u32 = 4;
const SWEEP_STARTED: u32 = 10;
/// The identification script's stages: the FRF opened and identifying, the fit put in use,
/// the simulator rebuilt on it and streaming.
const IDENT_RUNNING: u32 = 21;
const IDENT_USED: u32 = 22;
const IDENT_DONE: u32 = 23;
/// The tuning script's stages after the steps: tuning, and a result row shown.
const TUNE_RUNNING: u32 = 31;
const TUNE_DONE: u32 = 32;

/// What the window is driven through.
#[derive(Clone, Copy, PartialEq)]
enum Script {
    Steps,
    Sweep,
    /// Identification; `true`: end on the loop's Bode view.
    Ident(bool),
    /// The steps, then a tuning in the Tune tab.
    Tune,
}

struct Scripted {
    app: BenchApp,
    script: Script,
    /// The FRF file the identification script opens.
    frf_file: Option<std::path::PathBuf>,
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
        if let Script::Ident(loop_view) = self.script {
            ident_script(a, &mut self.stage, self.frf_file.as_deref(), loop_view);
        }
        let sweep = self.script == Script::Sweep;
        if sweep && self.stage == 0 && a.is_connected() && a.store.len() > 200 {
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
        let steps = matches!(self.script, Script::Steps | Script::Tune);
        if steps && self.stage == 0 && a.is_connected() && a.store.len() > 200 {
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
            a.send_demand(Axis::Traverse, 0.2);
            self.stage = 2;
        } else if self.stage == 2 && !a.steps.captures.is_empty() {
            a.commands[0].demand_text = "-0.1".into();
            a.send_demand(Axis::Traverse, -0.1);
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
        } else if self.script == Script::Tune && self.stage == STEPS_DONE {
            // The Run button's call, with the tab's defaults (PI^λ, ITSE, DE, 5000).
            a.tune[0].start(a.models.get(Axis::Traverse), &a.controller[0], &mut a.log);
            if a.tune[0].is_running() {
                self.stage = TUNE_RUNNING;
            }
        } else if self.stage == TUNE_RUNNING
            && !a.tune[0].is_running()
            && !a.tune[0].rows.is_empty()
        {
            // The problem folded away (its header's click), so the row and preview show.
            a.tune[0].show_inputs = false;
            self.stage = TUNE_DONE;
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

/// The identification script, one stage a frame: open the FRF file and Identify (on the model
/// in use), then Use this model (the request the button makes), then wait for the rebuilt
/// simulator's telemetry.
fn ident_script(a: &mut BenchApp, stage: &mut u32, frf: Option<&std::path::Path>, loop_view: bool) {
    let Some(frf) = frf else { return };
    if *stage == 0 && a.is_connected() && a.store.len() > 200 && a.pending_count() == 0 {
        a.settings.central_tab = CentralTab::Bode;
        a.settings.bode_view = BodeView::Identification;
        if a.ident.open_frf_file(frf, Axis::Traverse).is_ok()
            && a.ident.start_identify(a.models.get(Axis::Traverse)).is_ok()
        {
            *stage = IDENT_RUNNING;
        }
    } else if *stage == IDENT_RUNNING && !a.ident.is_running() && !loop_view {
        // `ident` shows the fit beside the shipped model still in use.
        if a.ident.fit.is_some() {
            *stage = IDENT_DONE;
        }
    } else if *stage == IDENT_RUNNING && !a.ident.is_running() {
        if let Some(fit) = &a.ident.fit {
            a.ident
                .requests
                .push(IdentRequest::UseModel(Box::new(fit.as_model_in_use())));
            *stage = IDENT_USED;
        }
    } else if *stage == IDENT_USED
        && a.is_connected()
        && !a.models.get(Axis::Traverse).shipped
        && a.store.len() > 200
    {
        if loop_view {
            a.settings.bode_view = BodeView::Loop;
        }
        *stage = IDENT_DONE;
    }
}

/// The FRF of a simulated sweep of a traverse axis with its own J, delay and three bi-quads,
/// written as `gimbal-bench sim --json` writes it.
fn write_frf(path: &std::path::Path) -> Result<(), String> {
    use gimbal_bench::analysis::sweep::SweepPlan;
    use gimbal_bench::plant::{AxisModel, Biquad};
    use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig};
    let mut m = AxisModel::default_for(Axis::Traverse);
    m.inertia_kg_m2 = 0.0712;
    m.delay_s = 4.8e-3;
    let bq = |zf, zd, pf, pd| Biquad {
        zero_freq_hz: zf,
        zero_damping: zd,
        pole_freq_hz: pf,
        pole_damping: pd,
    };
    m.biquads = vec![
        bq(41.0, 0.06, 47.5, 0.05),
        bq(96.0, 0.04, 104.0, 0.035),
        bq(150.0, 0.07, 172.0, 0.09),
    ];
    let plan = SweepPlan {
        start_hz: 5.0,
        end_hz: 200.0,
        step_hz: 0.5,
        cycles: 25,
        amplitude: 7.5,
        settle_cycles: 15,
    };
    let r = scenario::run(&ScenarioConfig {
        axis: Axis::Traverse,
        model: m,
        controller: gimbal_bench::control::spec::parse_controller("pi:kp=0.6562,ki=19.998")
            .map_err(|e| e.to_string())?,
        scenario: Scenario::Sweep {
            plan,
            sweep_loop: gimbal_bench::sim::generator::SweepLoop::OpenTorque,
        },
        duration_s: None,
        seed: 7,
    })
    .map_err(|e| e.to_string())?;
    std::fs::write(path, serde_json::to_string(&r).map_err(|e| e.to_string())?)
        .map_err(|e| e.to_string())
}

/// Has its own `main` because winit must own the main thread.
fn main() {
    let mut args = std::env::args().skip(1);
    let tab = args.next().unwrap_or_default();
    if ![
        "",
        "controller",
        "channel",
        "sweep",
        "steps",
        "ident",
        "loop",
        "tune",
    ]
    .contains(&tab.as_str())
    {
        eprintln!(
            "screenshot: invalid TAB '{tab}': allowed controller, channel, sweep, steps, ident, loop or tune"
        );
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
    let sim = seeded_simulator(1);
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
    let script = match tab.as_str() {
        "sweep" => Script::Sweep,
        "ident" => Script::Ident(false),
        "loop" => Script::Ident(true),
        "tune" => Script::Tune,
        _ => Script::Steps,
    };
    let frf_dir =
        std::env::temp_dir().join(format!("gimbal-bench-screenshot-{}", std::process::id()));
    let frf_file = match script {
        Script::Ident(_) => {
            let p = frf_dir.join("traverse-sweep.json");
            if let Err(e) = std::fs::create_dir_all(&frf_dir)
                .map_err(|e| e.to_string())
                .and_then(|_| write_frf(&p))
            {
                eprintln!("screenshot: cannot write the sweep's FRF: {e}");
                std::process::exit(1);
            }
            Some(p)
        }
        _ => None,
    };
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
                "ident" | "loop" => app.settings.side_tab = SideTab::Controller,
                "tune" => {
                    app.settings.side_tab = SideTab::Tune;
                    app.settings.central_tab = CentralTab::Steps;
                }
                _ => {}
            }
            Ok(Box::new(Scripted {
                app,
                script,
                frf_file,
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
    let _ = std::fs::remove_dir_all(&frf_dir);
    let stage = reached.load(Ordering::SeqCst);
    let missed = if let Script::Ident(_) = script {
        (stage != IDENT_DONE).then(|| format!("the identification script stopped at stage {stage} (0: no telemetry or the FRF not opened, {IDENT_RUNNING}: no fit, {IDENT_USED}: the simulator not rebuilt on the fit)"))
    } else if script == Script::Tune {
        (stage != TUNE_DONE).then(|| format!("the tuning script stopped at stage {stage} (below {STEPS_DONE}: the steps not done, {STEPS_DONE}: the tuning not started, {TUNE_RUNNING}: no result row)"))
    } else if script == Script::Sweep {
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
