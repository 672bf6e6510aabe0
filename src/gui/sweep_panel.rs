//! The frequency sweep of one axis: a stepped sine or a periodic multisine on the same grid,
//! parameters prefilled per axis (tables 4.1, 4.2), the estimated duration, start and abort, a
//! progress bar; when the excitation completes, the FRF (torque command → gyro rate) is
//! estimated off the UI thread from the recorded store data — `estimate_frf` for the stepped
//! sine, `estimate_multisine_frf` for the multisine — and opens in the Bode tab's
//! identification workspace. Start goes the console's one way: the view submits the command
//! through the client (`BenchApp::send`), the device's ACK or NACK comes back to the view; on a
//! read-only source (a replay) Start and Abort are disabled and the panel says why.

use eframe::egui;

use super::app::Purpose;
use super::app_command::AppCommand;
use super::job::{Job, Repaint};
use super::source_view::SourceView;
use crate::analysis::multisine::{
    DEFAULT_PERIODS, DEFAULT_TRANSIENT_PERIODS, MAX_PERIODS, MultisinePlan,
};
use crate::analysis::{FrfPoint, SweepPlan, estimate_frf, estimate_multisine_frf};
use crate::link::{Axis, AxisSignal, Command, MultisineSpec, SignalId, SweepLoop, SweepSpec};
use crate::store::TelemetryStore;
use egui::Color32;

/// A finished FRF.
#[derive(Debug, Clone)]
pub struct FrfResult {
    pub axis: Axis,
    pub points: Vec<FrfPoint>,
    /// `sweep` (the stepped sine) or `multisine`, for the log and the FRF's origin.
    pub excitation: &'static str,
}

/// Which excitation the panel runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExcitationKind {
    /// `StartSweep`: one frequency after another.
    Stepped,
    /// `StartMultisine`: every line of the grid at once, periodic.
    Multisine,
}

/// The plan of either kind, checked.
#[derive(Debug, Clone, PartialEq)]
pub enum PanelPlan {
    Stepped(SweepPlan),
    Multisine(MultisinePlan),
}

impl PanelPlan {
    /// Duration at the servo unit's 1 kHz (s).
    pub fn duration_s(&self) -> Result<f64, String> {
        match self {
            PanelPlan::Stepped(p) => p.duration_s(),
            PanelPlan::Multisine(p) => p.duration_s(),
        }
        .map_err(|e| e.to_string())
    }
}

/// The sweep panel of one axis.
#[derive(Debug, Clone)]
pub struct SweepUi {
    pub axis: Axis,
    pub excitation: ExcitationKind,
    pub start: String,
    pub end: String,
    pub step: String,
    pub cycles: String,
    pub amplitude: String,
    /// Multisine: analysed periods.
    pub periods: String,
    /// Multisine: leading periods played and discarded.
    pub transient: String,
    pub running: bool,
    /// (index, total, frequency) of the last progress event of a stepped sine.
    pub progress: Option<(u16, u16, f32)>,
    /// (period, total, transient) of the last `MultisineProgress` event, counted from 0.
    pub multisine_progress: Option<(u16, u16, u16)>,
    /// The plan last sent: the one the FRF is estimated with, whatever the fields say now.
    pub started: Option<PanelPlan>,
    /// Device time of the first telemetry frame with the sweep active.
    pub record_start_s: Option<f64>,
    pub error: Option<String>,
}

/// A field as a number, or the message naming it.
fn num(name: &str, s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("invalid {name} = \"{}\": not a number", s.trim()))
}

/// A field as a whole number in `range`, or the message naming it and what is allowed.
fn whole(name: &str, s: &str, range: std::ops::RangeInclusive<u32>) -> Result<u32, String> {
    let v = num(name, s)?;
    if v.fract() != 0.0 || !(*range.start() as f64..=*range.end() as f64).contains(&v) {
        return Err(format!(
            "invalid {name} = {v}: allowed an integer in [{}, {}]",
            range.start(),
            range.end()
        ));
    }
    Ok(v as u32)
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
            excitation: ExcitationKind::Stepped,
            start: p.start_hz.to_string(),
            end: p.end_hz.to_string(),
            step: p.step_hz.to_string(),
            cycles: p.cycles.to_string(),
            amplitude: p.amplitude.to_string(),
            periods: DEFAULT_PERIODS.to_string(),
            transient: DEFAULT_TRANSIENT_PERIODS.to_string(),
            running: false,
            progress: None,
            multisine_progress: None,
            started: None,
            record_start_s: None,
            error: None,
        }
    }

    /// The stepped-sine plan typed, checked (the error names the field and what is allowed).
    pub fn plan(&self) -> Result<SweepPlan, String> {
        let cycles = whole("cycles", &self.cycles, 1..=u16::MAX as u32)?;
        let mut plan = match self.axis {
            Axis::Traverse => SweepPlan::traverse(),
            Axis::Elevation => SweepPlan::elevation(),
        };
        plan.start_hz = num("start (Hz)", &self.start)?;
        plan.end_hz = num("end (Hz)", &self.end)?;
        plan.step_hz = num("step (Hz)", &self.step)?;
        plan.cycles = cycles;
        plan.amplitude = num("amplitude (Nm)", &self.amplitude)?;
        plan.settle_cycles = plan.settle_cycles.min(plan.cycles.saturating_sub(1));
        plan.validate().map_err(|e| e.to_string())?;
        Ok(plan)
    }

    /// The multisine plan typed, checked (the error names the field and what is allowed).
    pub fn multisine_plan(&self) -> Result<MultisinePlan, String> {
        let plan = MultisinePlan {
            start_hz: num("start (Hz)", &self.start)?,
            end_hz: num("end (Hz)", &self.end)?,
            step_hz: num("step (Hz)", &self.step)?,
            amplitude: num("amplitude (Nm)", &self.amplitude)?,
            periods: whole("periods", &self.periods, 2..=MAX_PERIODS)?,
            transient_periods: whole("transient periods", &self.transient, 0..=MAX_PERIODS)?,
        };
        plan.validate().map_err(|e| e.to_string())?;
        Ok(plan)
    }

    /// The plan of the selected excitation, checked.
    pub fn panel_plan(&self) -> Result<PanelPlan, String> {
        match self.excitation {
            ExcitationKind::Stepped => self.plan().map(PanelPlan::Stepped),
            ExcitationKind::Multisine => self.multisine_plan().map(PanelPlan::Multisine),
        }
    }

    /// Starts the FRF estimation of the completed excitation as a background job: the plan
    /// started, the torque command and gyro rate the store holds from its sample 0 on.
    pub fn start_frf(
        &self,
        store: &TelemetryStore,
        repaint: &Repaint,
    ) -> Result<Job<Result<FrfResult, String>>, String> {
        let plan = match &self.started {
            Some(p) => p.clone(),
            None => self.panel_plan()?,
        };
        let t0 = self
            .record_start_s
            .ok_or("no telemetry frame showed the sweep running")?;
        let t1 = t0 + plan.duration_s()?;
        let u_key = SignalId::axis(self.axis, AxisSignal::TorqueCommand).0;
        let y_key = SignalId::axis(self.axis, AxisSignal::GyroRate).0;
        let (_, u) = store.window(u_key, t0 - 0.5e-3, t1);
        let (_, y) = store.window(y_key, t0 - 0.5e-3, t1);
        if u.iter().chain(&y).any(|v| v.is_nan()) {
            return Err("the test channel did not carry torque_command and gyro_rate of the axis for the whole sweep".into());
        }
        let axis = self.axis;
        Ok(Job::spawn("frf", repaint, move |_| {
            match plan {
                PanelPlan::Stepped(p) => p
                    .schedule(1e-3)
                    .and_then(|s| estimate_frf(&s, &u, &y))
                    .map(|points| FrfResult {
                        axis,
                        points,
                        excitation: "sweep",
                    }),
                PanelPlan::Multisine(p) => p
                    .schedule(1e-3)
                    .and_then(|s| estimate_multisine_frf(&s, &u, &y))
                    .map(|f| FrfResult {
                        axis,
                        points: f.points,
                        excitation: "multisine",
                    }),
            }
            .map_err(|e| e.to_string())
        }))
    }
}

/// What the sweep panel reads and changes: the axis's sweep state and the source (its
/// capabilities, whether it is read-only).
pub struct SweepContext<'a> {
    pub sweep: &'a mut SweepUi,
    pub source: SourceView<'a>,
    /// The torque limit the device holds (Nm), once it reported one: the preflight's bound.
    pub torque_limit: Option<f64>,
}

/// Draws the sweep panel for the axis of its context; returns the commands to send.
pub fn show(cx: SweepContext<'_>, ui: &mut egui::Ui) -> Vec<AppCommand> {
    let SweepContext {
        sweep,
        source,
        torque_limit,
    } = cx;
    let mut commands = Vec::new();
    let axis = sweep.axis;
    let i = axis as usize;
    ui.heading(format!("Frequency sweep — {axis}"));
    let sw = &mut *sweep;
    ui.horizontal(|ui| {
        ui.label("excitation");
        ui.radio_value(&mut sw.excitation, ExcitationKind::Stepped, "stepped sine");
        ui.radio_value(&mut sw.excitation, ExcitationKind::Multisine, "multisine");
    });
    let multisine = sw.excitation == ExcitationKind::Multisine;
    ui.label(if multisine {
        "Periodic Schroeder multisine (every line of the grid at once, peak = amplitude) into \
         the open torque input; FRF from torque command to gyro rate over the analysed periods."
    } else {
        "Stepped sine into the open torque input; FRF from torque command to gyro rate."
    });
    egui::Grid::new(("sweep", i)).num_columns(2).show(ui, |ui| {
        let mut fields = vec![
            ("start (Hz)", &mut sw.start),
            ("end (Hz)", &mut sw.end),
            ("step (Hz)", &mut sw.step),
        ];
        if multisine {
            fields.push(("peak amplitude (Nm)", &mut sw.amplitude));
            fields.push(("periods (analysed)", &mut sw.periods));
            fields.push(("transient periods", &mut sw.transient));
        } else {
            fields.push(("cycles per step", &mut sw.cycles));
            fields.push(("amplitude (Nm)", &mut sw.amplitude));
        }
        for (label, text) in fields {
            let l = ui.label(label);
            ui.add(egui::TextEdit::singleline(text).desired_width(80.0))
                .labelled_by(l.id);
            ui.end_row();
        }
    });
    let plan = sw.panel_plan();
    match plan.as_ref().map_err(String::clone).and_then(|p| {
        let d = p.duration_s()?;
        Ok((p, d))
    }) {
        Ok((p, d)) => {
            let detail = match p {
                PanelPlan::Stepped(_) => String::new(),
                PanelPlan::Multisine(m) => format!(
                    ", {} transient + {} analysed periods of {} s",
                    m.transient_periods,
                    m.periods,
                    1.0 / m.step_hz
                ),
            };
            ui.label(format!(
                "estimated duration: {:.0} s ({:.1} min){detail}",
                d,
                d / 60.0
            ));
        }
        Err(e) => {
            ui.colored_label(Color32::from_rgb(235, 90, 80), e);
        }
    }
    // The preflight `gimbal-bench sweep` runs too (`excitation::preflight`): a device without
    // the multisine would answer UnknownCommand, an amplitude above the axis's torque limit
    // would saturate. Say so, send nothing.
    let refusal = match (&plan, source.connection) {
        (Ok(p), Some(c)) => crate::excitation::preflight(
            axis,
            &match p {
                PanelPlan::Stepped(p) => crate::excitation::SweepExcitation::Stepped(p.clone()),
                PanelPlan::Multisine(m) => crate::excitation::SweepExcitation::Multisine(m.clone()),
            },
            SweepLoop::OpenTorque,
            &crate::excitation::DeviceFacts {
                capabilities: c.hello.capabilities,
                limit: torque_limit,
            },
        )
        .err(),
        _ => None,
    };
    if let Some(e) = &refusal {
        ui.colored_label(Color32::from_rgb(235, 90, 80), e.to_string());
    }
    // A replay sends nothing: say so instead of letting the device's refusal show in the log.
    let read_only = source.read_only();
    if let Some(why) = read_only {
        ui.colored_label(
            Color32::from_rgb(200, 170, 60),
            format!("{why}: no sweep can be started"),
        );
    }
    let sw = &*sweep;
    let running = sw.running;
    let mut start = None;
    let mut abort = false;
    ui.horizontal(|ui| {
        let why_not = read_only.unwrap_or(if running {
            "a sweep is running"
        } else {
            "fix the plan first"
        });
        if ui
            .add_enabled(
                plan.is_ok() && !running && refusal.is_none() && read_only.is_none(),
                egui::Button::new("Start sweep"),
            )
            .on_disabled_hover_text(why_not)
            .clicked()
            && let Ok(p) = &plan
        {
            start = Some(p.clone());
        }
        if ui
            .add_enabled(
                running && read_only.is_none(),
                egui::Button::new("Abort sweep"),
            )
            .on_disabled_hover_text(read_only.unwrap_or("no sweep is running"))
            .clicked()
        {
            abort = true;
        }
    });
    if let Some((k, n, transient)) = sw.multisine_progress.filter(|_| multisine) {
        let frac = if n > 0 {
            (k as f32 + if running { 0.0 } else { 1.0 }) / n as f32
        } else {
            0.0
        };
        let phase = if k < transient {
            "transient"
        } else {
            "analysed"
        };
        ui.add(
            egui::ProgressBar::new(frac.clamp(0.0, 1.0))
                .text(format!("period {} of {n} ({phase})", k as u32 + 1)),
        );
    } else if let Some((k, n, f)) = sw.progress.filter(|_| !multisine) {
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
    if let Some(p) = start {
        let cmd = match &p {
            PanelPlan::Stepped(p) => Ok(Command::StartSweep(SweepSpec {
                axis,
                start_hz: p.start_hz,
                end_hz: p.end_hz,
                step_hz: p.step_hz,
                cycles: p.cycles.min(u16::MAX as u32) as u16,
                amplitude: p.amplitude,
                loop_kind: SweepLoop::OpenTorque,
            })),
            // The same check as the device's; the plan passed it already.
            PanelPlan::Multisine(m) => MultisineSpec::new(axis, m, SweepLoop::OpenTorque)
                .map(Command::StartMultisine)
                .map_err(|e| e.to_string()),
        };
        let sw = &mut *sweep;
        match cmd {
            Ok(cmd) => {
                sw.error = None;
                sw.progress = None;
                sw.multisine_progress = None;
                sw.record_start_s = None;
                sw.started = Some(p);
                sw.running = true;
                commands.push(AppCommand::Send(Box::new(cmd), Purpose::Sweep(axis)));
            }
            Err(e) => sw.error = Some(e),
        }
    }
    if abort {
        commands.push(AppCommand::Send(
            Box::new(Command::AbortSweep { axis }),
            Purpose::Plain,
        ));
    }
    commands
}
