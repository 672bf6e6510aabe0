//! Commands per axis: mode, demand with its unit and limits, step/ramp/sine generators and a
//! jog control. A speed step (demand change or step generator in speed mode) arms a
//! step-response capture. The device's mode is shown from its telemetry as soon as it
//! streams; on a read-only source (a replay) every control that sends is disabled, and the
//! panel says why.

use eframe::egui;

use super::app::Purpose;
use super::app_command::AppCommand;
use super::controller::{shown_value, value_text};
use super::source_view::SourceView;
use crate::link::{
    Axis, AxisParam, AxisSignal, Command, Generator, Mode, ParamId, SignalId, StatusFlags,
};
use crate::store::{StepCaptureSpec, TelemetryStore};
use egui::{Color32, RichText};

/// Which generator the panel edits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GenKind {
    Step,
    Ramp,
    Sine,
}

/// The command panel of one axis.
#[derive(Debug, Clone)]
pub struct AxisCommandUi {
    pub axis: Axis,
    pub mode: Mode,
    pub acked_mode: Option<Mode>,
    pub demand_text: String,
    pub acked_demand: Option<f64>,
    pub error: Option<String>,
    pub gen_kind: GenKind,
    pub gen_a: String,
    pub gen_b: String,
    pub jog_text: String,
    /// Limits known from the device's parameters: torque, speed, position min/max.
    torque_limit: f64,
    speed_limit: f64,
    pos_min: f64,
    pos_max: f64,
}

impl AxisCommandUi {
    /// A panel with safe defaults until the device's limits are read.
    pub fn new(axis: Axis) -> Self {
        AxisCommandUi {
            axis,
            mode: Mode::Off,
            acked_mode: None,
            demand_text: "0".into(),
            acked_demand: None,
            error: None,
            gen_kind: GenKind::Step,
            gen_a: "0.1".into(),
            gen_b: "1".into(),
            jog_text: "0.05".into(),
            torque_limit: 0.0,
            speed_limit: 0.0,
            pos_min: -std::f64::consts::PI,
            pos_max: std::f64::consts::PI,
        }
    }

    /// Records a limit parameter the device holds.
    pub fn param_known(&mut self, id: ParamId, v: f64) {
        let is = |k| id == ParamId::axis(self.axis, k);
        if is(AxisParam::TorqueLimit) {
            self.torque_limit = v;
        } else if is(AxisParam::SpeedLimit) {
            self.speed_limit = v;
        } else if is(AxisParam::PositionMin) {
            self.pos_min = v;
        } else if is(AxisParam::PositionMax) {
            self.pos_max = v;
        }
    }

    /// The torque limit the device holds (Nm), once it reported one (0 means none set).
    pub fn device_torque_limit(&self) -> Option<f64> {
        (self.torque_limit > 0.0).then_some(self.torque_limit)
    }

    /// Unit and allowed range of the demand in `mode`.
    pub fn demand_range(&self, mode: Mode) -> Option<(&'static str, f64, f64)> {
        // A limit of 0 means the device has none set: the table's range applies.
        let table_max = |k: AxisParam| ParamId::axis(self.axis, k).info().map_or(0.0, |i| i.max);
        let tl = if self.torque_limit > 0.0 {
            self.torque_limit
        } else {
            table_max(AxisParam::TorqueLimit)
        };
        let sl = if self.speed_limit > 0.0 {
            self.speed_limit
        } else {
            table_max(AxisParam::SpeedLimit)
        };
        match mode {
            Mode::Torque => Some(("Nm", -tl, tl)),
            Mode::Speed => Some(("rad/s", -sl, sl)),
            Mode::Position => Some(("rad", self.pos_min, self.pos_max)),
            Mode::Off | Mode::Track => None,
        }
    }

    /// Parses and checks a demand for the current mode; the error says what is allowed.
    pub fn check_demand(&self, text: &str) -> Result<f64, String> {
        let Some((unit, lo, hi)) = self.demand_range(self.mode) else {
            return Err(format!("no demand in {:?} mode", self.mode));
        };
        let v: f64 = text
            .trim()
            .parse()
            .map_err(|_| format!("demand \"{text}\" is not a number"))?;
        crate::error::check_range(&format!("{} demand ({unit})", self.axis), v, lo, hi)
            .map_err(|e| e.to_string())
    }
}

/// The axis's mode as the device streams it: the `<axis>.mode` signal when the test channel
/// carries it, otherwise the status's "axis enabled" bit (mode ≠ Off), which every telemetry
/// frame carries. `None` before the first frame.
pub fn telemetry_mode(app: &Telemetry<'_>, axis: Axis) -> Option<String> {
    if !app.source.has_connection() || app.frames == 0 {
        return None;
    }
    let t = app.store.newest_time()?;
    let v = app.store.value_at(
        SignalId::axis(axis, AxisSignal::Mode).0,
        app.store.index_at_or_after(t),
    );
    if v.is_finite()
        && (0.0..=255.0).contains(&v)
        && let Some(m) = Mode::from_u8(v.round() as u8)
    {
        return Some(format!("{m:?}"));
    }
    Some(if app.status.axis_has(axis, StatusFlags::AXIS_ENABLED) {
        format!("not Off (add {axis}.mode to the test channel to see which)")
    } else {
        "Off".to_string()
    })
}

/// What the panel reads of the live data: the source, the store, the frames stored since
/// connecting and the last status.
#[derive(Clone, Copy)]
pub struct Telemetry<'a> {
    pub source: SourceView<'a>,
    pub store: &'a TelemetryStore,
    pub frames: u64,
    pub status: StatusFlags,
}

/// What the command panel reads and changes: the axis's panel state, the live data, and how
/// long a step capture runs.
pub struct CommandsContext<'a> {
    pub cmd: &'a mut AxisCommandUi,
    pub live: Telemetry<'a>,
    /// Seconds captured after a speed step (the step view's setting).
    pub capture_s: f64,
}

/// The context while drawing, and the commands gathered.
struct Cx<'a> {
    cmd: &'a mut AxisCommandUi,
    live: Telemetry<'a>,
    capture_s: f64,
    out: Vec<AppCommand>,
}

impl Cx<'_> {
    fn send(&mut self, cmd: Command, purpose: Purpose) {
        self.out.push(AppCommand::Send(Box::new(cmd), purpose));
    }

    fn arm_capture(&mut self, spec: StepCaptureSpec) {
        self.out.push(AppCommand::ArmCapture(spec));
    }

    fn read_only(&self) -> Option<&'static str> {
        self.live.source.read_only()
    }
}

/// The commands that send demand `v` to the panel's axis (with a step capture armed first in
/// speed mode when the level changes), as the panel's Send demand does.
pub fn demand_commands(cx: CommandsContext<'_>, v: f64) -> Vec<AppCommand> {
    let CommandsContext {
        cmd,
        live,
        capture_s,
    } = cx;
    let axis = cmd.axis;
    let mut app = Cx {
        cmd,
        live,
        capture_s,
        out: Vec::new(),
    };
    send_demand_now(&mut app, axis, v);
    app.out
}

/// Draws the command panel for the axis of its context; returns the commands to send.
pub fn show(cx: CommandsContext<'_>, ui: &mut egui::Ui) -> Vec<AppCommand> {
    let CommandsContext {
        cmd,
        live,
        capture_s,
    } = cx;
    let mut app = Cx {
        cmd,
        live,
        capture_s,
        out: Vec::new(),
    };
    draw(&mut app, ui);
    app.out
}

fn draw(app: &mut Cx<'_>, ui: &mut egui::Ui) {
    let axis = app.cmd.axis;
    let i = axis as usize;
    ui.heading(format!("Commands — {axis}"));
    let read_only = app.read_only();
    let can_send = read_only.is_none();
    let no_send = read_only.unwrap_or("");
    if let Some(why) = read_only {
        ui.colored_label(
            Color32::from_rgb(200, 170, 60),
            format!("{why}: commands are disabled"),
        );
    }
    ui.horizontal(|ui| {
        ui.label("Mode:");
        for (m, name) in [
            (Mode::Off, "Off"),
            (Mode::Torque, "Torque"),
            (Mode::Speed, "Speed"),
            (Mode::Position, "Position"),
            (Mode::Track, "Track"),
        ] {
            let cur = app.cmd.mode;
            if ui
                .add_enabled(can_send, egui::Button::selectable(cur == m, name))
                .on_disabled_hover_text(no_send)
                .clicked()
                && cur != m
            {
                app.cmd.mode = m;
                app.cmd.error = None;
                app.send(Command::SetMode { axis, mode: m }, Purpose::Mode(axis, m));
            }
        }
    });
    // The telemetry says what the device does now; an acknowledgement only what it did
    // when the command was answered.
    let streamed = telemetry_mode(&app.live, axis);
    let c = &app.cmd;
    ui.label(format!(
        "device mode: {}",
        match (streamed, c.acked_mode) {
            (Some(m), _) => format!("{m} (telemetry)"),
            (None, Some(m)) => format!("{m:?} (acknowledged)"),
            (None, None) => "not known yet (no telemetry)".into(),
        }
    ));
    ui.separator();
    let Some((unit, lo, hi)) = c.demand_range(c.mode) else {
        ui.weak("No demand in this mode. Choose torque, speed or position.");
        show_error(app, ui);
        return;
    };
    ui.label(format!(
        "Demand ({unit}), allowed [{}, {}] (device limits):",
        value_text(lo),
        value_text(hi)
    ));
    let mut send_demand = None;
    ui.horizontal(|ui| {
        let c = &mut app.cmd;
        let check = c.check_demand(&c.demand_text);
        let r = ui.add(egui::TextEdit::singleline(&mut c.demand_text).desired_width(90.0));
        let enter = r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        let b = ui
            .add_enabled(check.is_ok() && can_send, egui::Button::new("Send demand"))
            .on_disabled_hover_text(if can_send {
                "fix the demand first"
            } else {
                no_send
            });
        if let Ok(v) = check
            && can_send
            && (b.clicked() || enter)
        {
            send_demand = Some(v);
        }
        if let Some(v) = c.acked_demand {
            ui.label(format!("device: {} {unit}", shown_value(v, &c.demand_text)));
        }
    });
    if let Err(e) = app.cmd.check_demand(&app.cmd.demand_text.clone()) {
        ui.colored_label(Color32::from_rgb(230, 120, 60), e);
    }
    ui.horizontal(|ui| {
        ui.label("Jog ±");
        let c = &mut app.cmd;
        ui.add(egui::TextEdit::singleline(&mut c.jog_text).desired_width(60.0));
        ui.label(unit);
        let jog: Option<f64> = c
            .jog_text
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite() && *v > 0.0);
        let base = c.acked_demand.unwrap_or(0.0);
        for (label, sign) in [("− jog", -1.0), ("+ jog", 1.0)] {
            if ui
                .add_enabled(jog.is_some() && can_send, egui::Button::new(label))
                .on_disabled_hover_text(if can_send {
                    "type a jog step > 0"
                } else {
                    no_send
                })
                .clicked()
                && let Some(j) = jog
            {
                let v = (base + sign * j).clamp(lo, hi);
                c.demand_text = value_text(v);
                send_demand = Some(v);
            }
        }
    });
    if let Some(v) = send_demand {
        send_demand_now(app, axis, v);
    }
    ui.separator();
    ui.label("Generator (added to the demand, same unit):");
    let mut send_gen = None;
    {
        let c = &mut app.cmd;
        ui.horizontal(|ui| {
            ui.selectable_value(&mut c.gen_kind, GenKind::Step, "Step");
            ui.selectable_value(&mut c.gen_kind, GenKind::Ramp, "Ramp");
            ui.selectable_value(&mut c.gen_kind, GenKind::Sine, "Sine");
        });
        let (la, lb) = match c.gen_kind {
            GenKind::Step => (format!("amplitude ({unit})"), None),
            GenKind::Ramp => (
                format!("slope ({unit}/s)"),
                Some(format!("target ({unit})")),
            ),
            GenKind::Sine => (
                format!("amplitude ({unit})"),
                Some("frequency (Hz)".to_string()),
            ),
        };
        egui::Grid::new(("gen", i)).num_columns(2).show(ui, |ui| {
            ui.label(la);
            ui.add(egui::TextEdit::singleline(&mut c.gen_a).desired_width(80.0));
            ui.end_row();
            if let Some(lb) = lb {
                ui.label(lb);
                ui.add(egui::TextEdit::singleline(&mut c.gen_b).desired_width(80.0));
                ui.end_row();
            }
        });
        let a: Result<f64, _> = c.gen_a.trim().parse::<f64>();
        let b: Result<f64, _> = c.gen_b.trim().parse::<f64>();
        let gen_ok = match (c.gen_kind, &a, &b) {
            (GenKind::Step, Ok(a), _) => a.is_finite() && a.abs() <= (hi - lo).abs(),
            (GenKind::Ramp, Ok(s), Ok(t)) => s.is_finite() && *s != 0.0 && *t >= lo && *t <= hi,
            (GenKind::Sine, Ok(a), Ok(f)) => {
                a.is_finite() && a.abs() <= (hi - lo).abs() && *f > 0.0 && *f < 500.0
            }
            _ => false,
        };
        ui.horizontal(|ui| {
            if ui
                .add_enabled(gen_ok && can_send, egui::Button::new("Start generator"))
                .on_disabled_hover_text(if can_send {
                    "fix the generator values first"
                } else {
                    no_send
                })
                .clicked()
            {
                let g = match c.gen_kind {
                    GenKind::Step => Generator::Step {
                        amplitude: *a.as_ref().unwrap_or(&0.0),
                    },
                    GenKind::Ramp => Generator::Ramp {
                        slope: *a.as_ref().unwrap_or(&0.0),
                        target: *b.as_ref().unwrap_or(&0.0),
                    },
                    GenKind::Sine => Generator::Sine {
                        amplitude: *a.as_ref().unwrap_or(&0.0),
                        frequency_hz: *b.as_ref().unwrap_or(&1.0),
                    },
                };
                send_gen = Some(g);
            }
            if ui
                .add_enabled(can_send, egui::Button::new("Stop generator"))
                .on_disabled_hover_text(no_send)
                .clicked()
            {
                send_gen = Some(Generator::Off);
            }
        });
        if !gen_ok {
            ui.colored_label(
                Color32::from_rgb(230, 120, 60),
                format!(
                    "generator values must be numbers within the demand range [{}, {}] {unit} \
                     (sine below 500 Hz)",
                    value_text(lo),
                    value_text(hi)
                ),
            );
        }
    }
    if let Some(g) = send_gen {
        if let (Generator::Step { amplitude }, Mode::Speed) = (g, app.cmd.mode) {
            let base = app.cmd.acked_demand.unwrap_or(0.0);
            arm_speed_capture(
                app,
                axis,
                base + amplitude,
                format!("{axis} step generator {amplitude:+} rad/s"),
            );
        }
        app.send(Command::SetGenerator { axis, generator: g }, Purpose::Plain);
    }
    show_error(app, ui);
}

fn show_error(app: &Cx<'_>, ui: &mut egui::Ui) {
    if let Some(e) = &app.cmd.error {
        ui.label(
            RichText::new(format!("device refused: {e}")).color(Color32::from_rgb(230, 120, 60)),
        );
    }
}

/// Sends a demand; in speed mode a change of level also arms a step-response capture.
fn send_demand_now(app: &mut Cx<'_>, axis: Axis, v: f64) {
    app.cmd.error = None;
    if app.cmd.mode == Mode::Speed {
        let before = app.cmd.acked_demand.unwrap_or(0.0);
        if (v - before).abs() > 1e-9 {
            arm_speed_capture(
                app,
                axis,
                v,
                format!("{axis} speed step {before} to {v} rad/s"),
            );
        }
    }
    app.send(Command::SetDemand { axis, value: v }, Purpose::Demand(axis));
}

fn arm_speed_capture(app: &mut Cx<'_>, axis: Axis, reference: f64, label: String) {
    let Some(now) = app.live.store.newest_time() else {
        return;
    };
    let spec = StepCaptureSpec {
        label,
        demand: SignalId::axis(axis, AxisSignal::SpeedDemand).0,
        response: SignalId::axis(axis, AxisSignal::GyroRate).0,
        reference,
        commanded_at_s: now,
        pre_s: 0.1,
        duration_s: app.capture_s,
        timeout_s: 2.0,
    };
    app.arm_capture(spec);
}
