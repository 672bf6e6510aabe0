//! The frequency sweep of one axis: parameters prefilled per axis (tables 4.1, 4.2), the
//! estimated duration, start and abort, a progress bar; when the sweep completes, the FRF
//! (torque command → gyro rate) is estimated off the UI thread and opens in the Bode tab's
//! identification workspace.

use eframe::egui;

use super::app::{BenchApp, Purpose};
use crate::analysis::{FrfPoint, SweepPlan, estimate_frf};
use crate::link::{Axis, AxisSignal, Command, SignalId, SweepLoop, SweepSpec};
use crate::store::TelemetryStore;
use crossbeam_channel::Receiver;
use egui::Color32;

/// A finished FRF.
#[derive(Debug, Clone)]
pub struct FrfResult {
    pub axis: Axis,
    pub points: Vec<FrfPoint>,
}

/// The sweep panel of one axis.
#[derive(Debug, Clone)]
pub struct SweepUi {
    pub axis: Axis,
    pub start: String,
    pub end: String,
    pub step: String,
    pub cycles: String,
    pub amplitude: String,
    pub running: bool,
    /// (index, total, frequency) of the last progress event.
    pub progress: Option<(u16, u16, f32)>,
    /// Device time of the first telemetry frame with the sweep active.
    pub record_start_s: Option<f64>,
    pub error: Option<String>,
}

impl SweepUi {
    /// Prefilled with the thesis's sweep of the axis.
    pub fn new(axis: Axis) -> Self {
        let p = match axis {
            Axis::Traverse => SweepPlan::traverse(),
            Axis::Elevation => SweepPlan::elevation(),
        };
        SweepUi {
            axis,
            start: p.start_hz.to_string(),
            end: p.end_hz.to_string(),
            step: p.step_hz.to_string(),
            cycles: p.cycles.to_string(),
            amplitude: p.amplitude.to_string(),
            running: false,
            progress: None,
            record_start_s: None,
            error: None,
        }
    }

    /// The plan typed, checked (the error names the field and what is allowed).
    pub fn plan(&self) -> Result<SweepPlan, String> {
        let num = |name: &str, s: &str| -> Result<f64, String> {
            s.trim()
                .parse::<f64>()
                .map_err(|_| format!("invalid {name} = \"{}\": not a number", s.trim()))
        };
        let cycles = num("cycles", &self.cycles)?;
        if cycles.fract() != 0.0 || !(1.0..=65535.0).contains(&cycles) {
            return Err(format!(
                "invalid cycles = {cycles}: allowed an integer in [1, 65535]"
            ));
        }
        let mut plan = match self.axis {
            Axis::Traverse => SweepPlan::traverse(),
            Axis::Elevation => SweepPlan::elevation(),
        };
        plan.start_hz = num("start (Hz)", &self.start)?;
        plan.end_hz = num("end (Hz)", &self.end)?;
        plan.step_hz = num("step (Hz)", &self.step)?;
        plan.cycles = cycles as u32;
        plan.amplitude = num("amplitude (Nm)", &self.amplitude)?;
        plan.settle_cycles = plan.settle_cycles.min(plan.cycles.saturating_sub(1));
        plan.validate().map_err(|e| e.to_string())?;
        Ok(plan)
    }

    /// Starts the FRF estimation of the completed sweep on a background thread.
    pub fn start_frf(
        &self,
        store: &TelemetryStore,
    ) -> Result<Receiver<Result<FrfResult, String>>, String> {
        let plan = self.plan()?;
        let t0 = self
            .record_start_s
            .ok_or("no telemetry frame showed the sweep running")?;
        let schedule = plan.schedule(1e-3).map_err(|e| e.to_string())?;
        let t1 = t0 + schedule.duration_s();
        let u_key = SignalId::axis(self.axis, AxisSignal::TorqueCommand).0;
        let y_key = SignalId::axis(self.axis, AxisSignal::GyroRate).0;
        let (_, u) = store.window(u_key, t0 - 0.5e-3, t1);
        let (_, y) = store.window(y_key, t0 - 0.5e-3, t1);
        if u.iter().chain(&y).any(|v| v.is_nan()) {
            return Err("the test channel did not carry torque_command and gyro_rate of the axis for the whole sweep".into());
        }
        let axis = self.axis;
        let (tx, rx) = crossbeam_channel::bounded(1);
        std::thread::spawn(move || {
            let r = estimate_frf(&schedule, &u, &y)
                .map(|points| FrfResult { axis, points })
                .map_err(|e| e.to_string());
            let _ = tx.send(r);
        });
        Ok(rx)
    }
}

/// Draws the sweep panel for the selected axis.
pub fn show(app: &mut BenchApp, ui: &mut egui::Ui) {
    let i = app.settings.axis.min(1);
    let axis = Axis::ALL[i];
    ui.heading(format!("Frequency sweep — {axis}"));
    ui.label("Stepped sine into the open torque input; FRF from torque command to gyro rate.");
    let sw = &mut app.sweep[i];
    egui::Grid::new(("sweep", i)).num_columns(2).show(ui, |ui| {
        for (label, text) in [
            ("start (Hz)", &mut sw.start),
            ("end (Hz)", &mut sw.end),
            ("step (Hz)", &mut sw.step),
            ("cycles per step", &mut sw.cycles),
            ("amplitude (Nm)", &mut sw.amplitude),
        ] {
            let l = ui.label(label);
            ui.add(egui::TextEdit::singleline(text).desired_width(80.0))
                .labelled_by(l.id);
            ui.end_row();
        }
    });
    let plan = sw.plan();
    match &plan {
        Ok(p) => match p.duration_s() {
            Ok(d) => {
                ui.label(format!(
                    "estimated duration: {:.0} s ({:.1} min)",
                    d,
                    d / 60.0
                ));
            }
            Err(e) => {
                ui.colored_label(Color32::from_rgb(235, 90, 80), e.to_string());
            }
        },
        Err(e) => {
            ui.colored_label(Color32::from_rgb(235, 90, 80), e);
        }
    }
    let running = sw.running;
    let mut start = None;
    let mut abort = false;
    ui.horizontal(|ui| {
        if ui
            .add_enabled(plan.is_ok() && !running, egui::Button::new("Start sweep"))
            .clicked()
            && let Ok(p) = &plan
        {
            start = Some(SweepSpec {
                axis,
                start_hz: p.start_hz,
                end_hz: p.end_hz,
                step_hz: p.step_hz,
                cycles: p.cycles.min(u16::MAX as u32) as u16,
                amplitude: p.amplitude,
                loop_kind: SweepLoop::OpenTorque,
            });
        }
        if ui
            .add_enabled(running, egui::Button::new("Abort sweep"))
            .clicked()
        {
            abort = true;
        }
    });
    let sw = &app.sweep[i];
    if let Some((k, n, f)) = sw.progress {
        let frac = if n > 0 {
            (k as f32 + if running { 0.0 } else { 1.0 }) / n as f32
        } else {
            0.0
        };
        ui.add(
            egui::ProgressBar::new(frac.clamp(0.0, 1.0))
                .text(format!("step {} of {n}, {f:.2} Hz", k as u32 + 1)),
        );
    }
    if let Some(e) = &sw.error {
        ui.colored_label(
            Color32::from_rgb(230, 150, 60),
            format!("device refused: {e}"),
        );
    }
    if let Some(s) = start {
        let sw = &mut app.sweep[i];
        sw.error = None;
        sw.progress = None;
        sw.record_start_s = None;
        sw.running = true;
        app.send(Command::StartSweep(s), Purpose::Sweep(axis));
    }
    if abort {
        app.send(Command::AbortSweep { axis }, Purpose::Plain);
    }
}
