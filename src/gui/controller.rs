//! The speed controller of one axis: structure, Kp, Ki, Kd, λ, μ, realization, order and ORA
//! band. Each field is checked against the parameter table as it is typed (a refused value
//! is never sent, the reason is shown); the value the device acknowledged is shown beside
//! the value typed, and a NACK shows its reason. The closed loop is checked on the axis's model
//! in use (named on the check's line, with Load model… / Use shipped model) before a change is
//! applied, and each realized fractional term is shown against its exact operator. Presets
//! save and load as JSON.

use eframe::egui;

use super::app::{BenchApp, Purpose};
use super::job::{Job, Repaint};
use super::log::LogKind;
use super::loop_bode::{check_text, verdict_word};
use super::model_in_use::{ModelInUse, show_row};
use crate::control::FopidParams;
use crate::control::realization::{
    Term, TermComparison, TermPoint, compare_terms, log_frequencies,
};
use crate::link::controller::with_wire_param;
use crate::link::params::{CONTROLLER_STRUCTURES, REALIZATIONS};
use crate::link::{Axis, AxisParam, Command, ParamId, ParamKind};
use crate::sim::loop_check::{LoopCheck, Verdict, check_speed_loop};
use egui::{Color32, RichText};
use egui_plot::{Legend, Line, Plot};
use std::collections::BTreeMap;

/// The parameters the panel edits, in display order.
pub const FIELDS: [AxisParam; 10] = AxisParam::CONTROLLER;

/// One edited parameter.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParamField {
    /// What the user typed.
    pub text: String,
    /// The value the device acknowledged last.
    pub acked: Option<f64>,
    /// The device's reason for refusing the last value sent.
    pub nack: Option<String>,
}

/// A result computed from the typed texts, kept with the texts it is of.
type Cached<T> = Option<(Vec<String>, Result<T, String>)>;

/// The controller panel of one axis.
#[derive(Debug)]
pub struct ControllerUi {
    pub axis: Axis,
    pub fields: BTreeMap<u16, ParamField>,
    /// Sets the user confirmed although the loop check was red.
    pub last_preset: Option<std::path::PathBuf>,
    dialog: Option<Job<DialogResult>>,
    /// The closed-loop check of the typed values, the texts and the model revision it is of.
    check: Option<(Vec<String>, u64, Result<LoopCheck, String>)>,
    /// The typed terms' realizations against the exact operators, and the texts they are of.
    terms: Cached<Vec<TermComparison>>,
    /// Changes held back because the check was red, until the user confirms or cancels.
    pub pending_red: Option<Vec<ParamId>>,
}

enum DialogResult {
    Save(Option<std::path::PathBuf>),
    Load(Option<std::path::PathBuf>),
}

/// A device value without float noise: the shortest decimal within 1e-12 (relative) of `v`,
/// the tolerance the panel compares typed and acknowledged values with. So a device's
/// 499.99999999999994 reads 500 while 0.123456789 keeps every digit (a value filled into a
/// field and applied again must not lose precision).
pub fn value_text(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    for digits in 0..17 {
        if let Ok(x) = format!("{v:.digits$e}").parse::<f64>()
            && (x - v).abs() <= 1e-12 * v.abs()
        {
            return format!("{x}");
        }
    }
    format!("{v}")
}

/// A device value shown beside what was typed: as typed when it is the same number (to
/// within float noise), otherwise to 6 significant digits.
pub fn shown_value(v: f64, typed: &str) -> String {
    let typed = typed.trim();
    match typed.parse::<f64>() {
        Ok(t) if v.is_finite() && (t - v).abs() <= 1e-12 * v.abs().max(1.0) => typed.to_string(),
        _ => match format!("{v:.5e}").parse::<f64>() {
            Ok(x) if v.is_finite() => format!("{x}"),
            _ => format!("{v}"),
        },
    }
}

/// Checks a typed value against the parameter table: a number, finite, in range (integral
/// where needed). The error names the parameter, the value and what is allowed.
pub fn check_field(id: ParamId, text: &str) -> Result<f64, String> {
    let info = id.info().ok_or_else(|| format!("unknown parameter {id}"))?;
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("invalid {} = \"{}\": not a number", info.name, text.trim()))?;
    info.check(v).map_err(|e| e.to_string())
}

impl ControllerUi {
    /// An empty panel (filled from the device's parameters on connecting).
    pub fn new(axis: Axis) -> Self {
        let fields = FIELDS
            .iter()
            .map(|&k| (ParamId::axis(axis, k).0, ParamField::default()))
            .collect();
        ControllerUi {
            axis,
            fields,
            last_preset: None,
            dialog: None,
            check: None,
            terms: None,
            pending_red: None,
        }
    }

    /// The controller the typed values describe, built exactly as the device builds it.
    pub fn candidate(&self) -> Result<FopidParams, String> {
        let mut p = FopidParams::default();
        for k in FIELDS {
            let id = ParamId::axis(self.axis, k);
            let text = self
                .fields
                .get(&id.0)
                .map(|f| f.text.as_str())
                .unwrap_or("");
            let v = check_field(id, text)?;
            p = with_wire_param(&p, k, v).map_err(|n| n.reason.to_string())?;
        }
        p.validate().map_err(|e| e.to_string())?;
        Ok(p)
    }

    /// The typed texts of every field (what cached figures are keyed on).
    pub fn typed_texts(&self) -> Vec<String> {
        self.fields.values().map(|f| f.text.clone()).collect()
    }

    /// The closed-loop check of the typed values on `model`, the axis's model in use
    /// (recomputed only when a typed value or the model changes).
    pub fn loop_check(&mut self, model: &ModelInUse) -> Result<LoopCheck, String> {
        let texts = self.typed_texts();
        let stale = self
            .check
            .as_ref()
            .is_none_or(|(t, rev, _)| *t != texts || *rev != model.revision);
        if stale {
            let result = self
                .candidate()
                .and_then(|p| check_speed_loop(&model.model, &p).map_err(|e| e.to_string()));
            self.check = Some((texts, model.revision, result));
        }
        self.check
            .as_ref()
            .map_or_else(|| Err("not computed".to_string()), |(_, _, r)| r.clone())
    }

    /// The typed fractional terms as the servo unit realizes them at 1 ms, against the exact
    /// operators (recomputed only when a typed value changes).
    pub fn term_comparison(&mut self) -> Result<Vec<TermComparison>, String> {
        let texts: Vec<String> = self.fields.values().map(|f| f.text.clone()).collect();
        if self.terms.as_ref().is_none_or(|(t, _)| *t != texts) {
            let f = log_frequencies(0.01, 450.0, 120);
            let result = self.candidate().and_then(|p| {
                compare_terms(&p, crate::sim::axis::TS, &f, TERM_BAND_HZ).map_err(|e| e.to_string())
            });
            self.terms = Some((texts, result));
        }
        self.terms
            .as_ref()
            .map_or_else(|| Err("not computed".to_string()), |(_, r)| r.clone())
    }

    /// The device holds `v` for `id`; `fill` also replaces the typed text.
    pub fn acknowledged(&mut self, id: ParamId, v: f64, fill: bool) {
        if let Some(f) = self.fields.get_mut(&id.0) {
            f.acked = Some(v);
            f.nack = None;
            if fill || f.text.is_empty() {
                f.text = value_text(v);
            }
        }
    }

    /// The device refused the value sent for `id`.
    pub fn refused(&mut self, id: ParamId, reason: String) {
        if let Some(f) = self.fields.get_mut(&id.0) {
            f.nack = Some(reason);
        }
    }

    /// The field of one parameter.
    pub fn field_mut(&mut self, k: AxisParam) -> &mut ParamField {
        self.fields
            .entry(ParamId::axis(self.axis, k).0)
            .or_default()
    }

    /// The preset: parameter name → typed value (only valid ones).
    pub fn preset(&self) -> BTreeMap<String, f64> {
        self.fields
            .iter()
            .filter_map(|(&id, f)| {
                let id = ParamId(id);
                let short = id.info()?.name.split('.').nth(1)?.to_string();
                check_field(id, &f.text).ok().map(|v| (short, v))
            })
            .collect()
    }

    /// Fills the typed values from a preset (not sent until applied); returns names unknown
    /// or invalid, with reasons.
    pub fn load_preset(&mut self, preset: &BTreeMap<String, f64>) -> Vec<String> {
        let mut bad = Vec::new();
        for (name, v) in preset {
            let full = format!("{}.{name}", self.axis);
            match ParamId::from_name(&full) {
                Some(id) if self.fields.contains_key(&id.0) => {
                    match check_field(id, &v.to_string()) {
                        Ok(v) => self.fields.entry(id.0).or_default().text = format!("{v}"),
                        Err(e) => bad.push(e),
                    }
                }
                _ => bad.push(format!("{full}: not a controller parameter")),
            }
        }
        bad
    }
}

/// Sends `text` for `id` if it passes the table check; returns the refusal otherwise.
pub fn apply_field(app: &mut BenchApp, id: ParamId, text: &str) -> Result<(), String> {
    let v = check_field(id, text)?;
    if let Some(axis) = id.axis_of()
        && let Some(f) = app.controller[axis as usize].fields.get_mut(&id.0)
    {
        f.nack = None;
    }
    app.send(Command::SetParam { id, value: v }, Purpose::Param(id));
    Ok(())
}

/// Draws the controller panel for the selected axis.
pub fn show(app: &mut BenchApp, ui: &mut egui::Ui) {
    let i = app.settings.axis.min(1);
    let axis = Axis::ALL[i];
    ui.heading(format!("Speed controller — {axis}"));
    ui.label("Tuning form  C(s) = Kp [1 + Ki s^λ] + Kd s^μ");
    ui.label(
        RichText::new(
            "λ, μ are exponents of s: λ = −0.9 is s^−0.9, a fractional integral of order 0.9",
        )
        .italics(),
    );
    // A read-only source takes typed values for the checks below, but sends none.
    let read_only = app.read_only();
    if let Some(why) = read_only {
        ui.colored_label(
            Color32::from_rgb(200, 170, 60),
            format!("{why}: values can be typed and checked, not applied"),
        );
    }
    ui.add_space(4.0);
    let mut to_send: Vec<ParamId> = Vec::new();
    egui::Grid::new(("ctl", i))
        .num_columns(3)
        .striped(true)
        .spacing([8.0, 6.0])
        .show(ui, |ui| {
            for k in FIELDS {
                let id = ParamId::axis(axis, k);
                let Some(info) = id.info() else { continue };
                let label = match k {
                    AxisParam::ControllerStructure => "structure".to_string(),
                    AxisParam::Kp => "Kp".into(),
                    AxisParam::Ki => "Ki".into(),
                    AxisParam::Kd => "Kd".into(),
                    AxisParam::Lambda => "λ (exponent of s)".into(),
                    AxisParam::Mu => "μ (exponent of s)".into(),
                    AxisParam::Realization => "realization".into(),
                    AxisParam::ApproximationOrder => "order".into(),
                    AxisParam::OraLowHz => "ORA band low (Hz)".into(),
                    AxisParam::OraHighHz => "ORA band high (Hz)".into(),
                    _ => info.name.to_string(),
                };
                let l = ui.label(label).on_hover_text(format!(
                    "{} — {} [{}, {}] {}",
                    info.name, info.description, info.min, info.max, info.unit
                ));
                let f = app.controller[i].fields.entry(id.0).or_default();
                match info.kind {
                    ParamKind::Enum(names) => {
                        let cur = f.text.trim().parse::<f64>().ok().map(|v| v as usize);
                        let shown = cur.and_then(|c| names.get(c)).copied().unwrap_or("?");
                        let names_: &[&str] = if k == AxisParam::ControllerStructure {
                            CONTROLLER_STRUCTURES
                        } else if k == AxisParam::Realization {
                            REALIZATIONS
                        } else {
                            names
                        };
                        egui::ComboBox::from_id_salt(("enum", id.0))
                            .selected_text(shown)
                            .show_ui(ui, |ui| {
                                for (n, name) in names_.iter().enumerate() {
                                    if ui.selectable_label(cur == Some(n), *name).clicked() {
                                        f.text = n.to_string();
                                        to_send.push(id);
                                    }
                                }
                            })
                            .response
                            .labelled_by(l.id);
                    }
                    _ => {
                        let r = ui
                            .add(egui::TextEdit::singleline(&mut f.text).desired_width(90.0))
                            .labelled_by(l.id);
                        if r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)) {
                            to_send.push(id);
                        }
                    }
                }
                ui.horizontal(|ui| {
                    let f = &app.controller[i].fields[&id.0];
                    match f.acked {
                        Some(v) => {
                            let typed = check_field(id, &f.text).ok();
                            let same =
                                typed.is_some_and(|t| (t - v).abs() <= 1e-12 * v.abs().max(1.0));
                            let shown = match info.kind {
                                ParamKind::Enum(n) => {
                                    n.get(v as usize).copied().unwrap_or("?").to_string()
                                }
                                _ => shown_value(v, &f.text),
                            };
                            ui.label(RichText::new(format!("device: {shown}")).color(if same {
                                Color32::from_rgb(90, 190, 110)
                            } else {
                                Color32::from_rgb(200, 170, 60)
                            }));
                        }
                        None => {
                            ui.weak("device: —");
                        }
                    }
                });
                ui.end_row();
                let f = &app.controller[i].fields[&id.0];
                if let Err(e) = check_field(id, &f.text)
                    && !f.text.is_empty()
                {
                    ui.label("");
                    ui.label(RichText::new(e).color(Color32::from_rgb(235, 90, 80)));
                    ui.end_row();
                }
                if let Some(n) = &f.nack {
                    ui.label("");
                    ui.label(
                        RichText::new(format!("NACK: {n}")).color(Color32::from_rgb(230, 150, 60)),
                    );
                    ui.end_row();
                }
            }
        });
    ui.add_space(6.0);
    let verdict = show_loop_check(app, ui, i);
    ui.horizontal(|ui| {
        let all_ok = app.controller[i]
            .fields
            .iter()
            .all(|(&id, f)| check_field(ParamId(id), &f.text).is_ok());
        if ui
            .add_enabled(
                all_ok && read_only.is_none(),
                egui::Button::new("Apply all"),
            )
            .on_disabled_hover_text(read_only.unwrap_or("fix the refused fields first"))
            .clicked()
        {
            for k in FIELDS {
                to_send.push(ParamId::axis(axis, k));
            }
        }
        if ui.button("Save preset…").clicked() {
            app.controller[i].dialog =
                Some(Job::spawn("preset-dialog", &Repaint::of(ui.ctx()), |_| {
                    let p = rfd::FileDialog::new()
                        .add_filter("JSON", &["json"])
                        .set_file_name("controller.json")
                        .save_file();
                    DialogResult::Save(p)
                }));
        }
        if ui.button("Load preset…").clicked() {
            app.controller[i].dialog =
                Some(Job::spawn("preset-dialog", &Repaint::of(ui.ctx()), |_| {
                    let p = rfd::FileDialog::new()
                        .add_filter("JSON", &["json"])
                        .pick_file();
                    DialogResult::Load(p)
                }));
        }
    });
    if read_only.is_none() {
        ui.weak("Enter in a field applies it; loaded presets are applied with \"Apply all\".");
    }
    ui.add_space(4.0);
    show_terms(app, ui, i);
    if read_only.is_some() {
        // Enter in a field or a choice in a list edits the value only.
        to_send.clear();
    }
    // A change the check finds unstable waits for an explicit confirmation.
    if !to_send.is_empty() && verdict == Some(Verdict::Red) {
        app.controller[i].pending_red = Some(to_send);
        to_send = Vec::new();
    }
    if let Some(held) = app.controller[i].pending_red.clone() {
        let model_name = app.models.get(axis).name.clone();
        let mut decided = None;
        egui::Window::new("Unstable closed loop")
            .collapsible(false)
            .resizable(false)
            .anchor(egui::Align2::CENTER_CENTER, [0.0, 0.0])
            .show(ui.ctx(), |ui| {
                ui.label(format!(
                    "The speed loop of the {axis} axis is unstable on {model_name} with these values."
                ));
                ui.label("Apply them to the device anyway?");
                ui.horizontal(|ui| {
                    if ui.button("Apply anyway").clicked() {
                        decided = Some(true);
                    }
                    if ui.button("Cancel").clicked() {
                        decided = Some(false);
                    }
                });
            });
        match decided {
            Some(true) => {
                app.log.push(
                    LogKind::Info,
                    format!("{axis}: applying values the loop check found unstable (confirmed)"),
                );
                app.controller[i].pending_red = None;
                to_send = held;
            }
            Some(false) => {
                app.log.push(
                    LogKind::Info,
                    format!("{axis}: unstable values not sent (cancelled)"),
                );
                app.controller[i].pending_red = None;
            }
            None => {}
        }
    }
    for id in to_send {
        let text = app.controller[i]
            .fields
            .get(&id.0)
            .map(|f| f.text.clone())
            .unwrap_or_default();
        if let Err(e) = apply_field(app, id, &text) {
            app.log.push(LogKind::Error, format!("not sent: {e}"));
        }
    }
    poll_dialog(app, i);
}

/// Draws the model in use and the closed-loop check of the typed values on it; returns the
/// check's verdict (None when the values do not form a valid controller).
fn show_loop_check(app: &mut BenchApp, ui: &mut egui::Ui, i: usize) -> Option<Verdict> {
    let axis = Axis::ALL[i];
    if let Some(r) = show_row(ui, axis, app.models.get(axis)) {
        app.model_request(r);
    }
    let model = app.models.get(axis);
    match app.controller[i].loop_check(model) {
        Ok(c) => {
            let (color, word) = verdict_word(c.verdict);
            ui.horizontal_wrapped(|ui| {
                ui.label(
                    RichText::new(format!("Closed loop on {}: {word}", model.name))
                        .color(color)
                        .strong(),
                );
                ui.label(check_text(&c))
                .on_hover_text("Stability from a simulated speed step on the model in use; margins and Ms from the realized discrete controller times the plant's sampled-data response (the Bode tab's speed-loop view plots them). Green: GM >= 6 dB, PM >= 40°, Ms <= 2.");
            });
            Some(c.verdict)
        }
        Err(e) => {
            ui.label(RichText::new(format!("Closed-loop check: {e}")).weak());
            None
        }
    }
}

/// The band the term errors are summarized over: where a speed loop's gains act.
const TERM_BAND_HZ: (f64, f64) = (0.1, 100.0);

/// The realized fractional terms against s^λ and s^μ: the worst errors in words, and a Bode
/// plot of both, as DOMAIN.md asks wherever a realization is chosen.
fn show_terms(app: &mut BenchApp, ui: &mut egui::Ui, i: usize) {
    let terms = match app.controller[i].term_comparison() {
        Ok(t) => t,
        Err(_) => return, // the loop check above already names what is wrong
    };
    egui::CollapsingHeader::new("Realization against the exact operator")
        .id_salt(("terms", i))
        .default_open(true)
        .show(ui, |ui| {
            for t in &terms {
                let what = match t.term {
                    Term::Integral => format!("s^{} (integral term)", t.exponent),
                    Term::Derivative => format!("s^{}/(Tf s+1) (derivative term)", t.exponent),
                };
                ui.label(format!(
                    "{what}: worst {:.2} dB, {:.1}° over {}–{} Hz at 1 ms",
                    t.worst_db, t.worst_deg, t.band_hz.0, t.band_hz.1
                ));
            }
            let group = egui::Id::unique(("terms_x", i));
            let mag = |q: &TermPoint| (q.realized_db, q.exact_db);
            let phase = |q: &TermPoint| (q.realized_deg, q.exact_deg);
            term_plot(ui, ("terms_mag", i), group, &terms, mag, "dB", None);
            let x = Some("frequency (Hz, log)");
            term_plot(ui, ("terms_phase", i), group, &terms, phase, "deg", x);
        });
}

/// One Bode panel of the term comparison: realized (solid) and exact (dashed) per term, against
/// log frequency; `pick` gives (realized, exact) of a point.
fn term_plot(
    ui: &mut egui::Ui,
    id: (&str, usize),
    group: egui::Id,
    terms: &[TermComparison],
    pick: fn(&TermPoint) -> (f64, f64),
    y_label: &str,
    x_label: Option<&str>,
) {
    let mut plot = super::freq_axis::frequency_axis(Plot::new(id), None, y_label)
        .height(if x_label.is_some() { 100.0 } else { 120.0 })
        .link_axis(group, [true, false])
        .y_axis_label(y_label)
        .allow_scroll(false);
    if let Some(x) = x_label {
        plot = plot.x_axis_label(x);
    } else {
        plot = plot.legend(Legend::default());
    }
    plot.show(ui, |p| {
        for t in terms {
            let name = match t.term {
                Term::Integral => "s^λ",
                Term::Derivative => "s^μ",
            };
            let line = |k: fn((f64, f64)) -> f64| -> Vec<[f64; 2]> {
                t.points
                    .iter()
                    .map(|q| [q.f_hz.log10(), k(pick(q))])
                    .collect()
            };
            p.line(Line::new(format!("{name} realized"), line(|v| v.0)));
            p.line(
                Line::new(format!("{name} exact"), line(|v| v.1))
                    .style(egui_plot::LineStyle::dashed_loose()),
            );
        }
    });
}

fn poll_dialog(app: &mut BenchApp, i: usize) {
    let Some(job) = &mut app.controller[i].dialog else {
        return;
    };
    let Some(r) = job.poll() else { return };
    app.controller[i].dialog = None;
    let r = match r {
        Ok(r) => r,
        Err(e) => {
            app.log.push(LogKind::Error, format!("preset dialog: {e}"));
            return;
        }
    };
    match r {
        DialogResult::Save(Some(p)) => {
            let preset = app.controller[i].preset();
            let res = serde_json::to_string_pretty(&preset)
                .map_err(|e| e.to_string())
                // The file dialog asked before replacing; the old preset is kept until the new
                // one is complete.
                .and_then(|s| {
                    crate::output::write_file(&p, true, s.as_bytes()).map_err(|e| e.to_string())
                });
            match res {
                Ok(()) => app
                    .log
                    .push(LogKind::Info, format!("preset saved to {}", p.display())),
                Err(e) => app.log.push(
                    LogKind::Error,
                    format!("saving preset {}: {e}", p.display()),
                ),
            }
        }
        DialogResult::Load(Some(p)) => {
            let res = crate::input::read_text_capped(&p, &crate::input::PRESET_FILE)
                .map_err(|e| e.to_string())
                .and_then(|s| {
                    serde_json::from_str::<BTreeMap<String, f64>>(&s).map_err(|e| e.to_string())
                });
            match res {
                Ok(preset) => {
                    let bad = app.controller[i].load_preset(&preset);
                    app.log.push(
                        LogKind::Info,
                        format!("preset loaded from {} (not applied yet)", p.display()),
                    );
                    for b in bad {
                        app.log.push(LogKind::Error, format!("preset: {b}"));
                    }
                }
                Err(e) => app.log.push(
                    LogKind::Error,
                    format!("loading preset {}: {e}", p.display()),
                ),
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_values_print_without_float_noise_and_keep_their_digits() {
        assert_eq!(value_text(499.999_999_999_999_94), "500");
        assert_eq!(value_text(0.6395), "0.6395");
        assert_eq!(value_text(0.123_456_789), "0.123456789");
        assert_eq!(value_text(0.1 + 0.2), "0.3");
        assert_eq!(value_text(-1.0), "-1");
        assert_eq!(value_text(0.0), "0");
        assert_eq!(value_text(f64::NAN), "NaN");
        // Beside a typed value: as typed when equal, else 6 significant digits.
        assert_eq!(shown_value(499.999_999_999_999_94, "500"), "500");
        assert_eq!(shown_value(500.0, " 500.0 "), "500.0");
        assert_eq!(shown_value(0.123_456_789, "0.5"), "0.123457");
        assert_eq!(shown_value(123_456_789.0, ""), "123457000");
        assert_eq!(shown_value(f64::INFINITY, "1"), "inf");
    }
}
