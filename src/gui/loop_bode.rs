//! The speed loop's Bode plot (the Bode tab's second view): the typed controller of the axis
//! chosen in the side panel times the axis's model in use — open loop L with its gain and phase
//! crossovers marked, closed loop T and sensitivity S with its peak Ms. It is computed by
//! `sim::loop_check::loop_bode`, the same realized discrete controller and sampled plant
//! response as the closed-loop check, and shows the check's figures beside it, so the plot and
//! the controller panel's verdict cannot disagree.
//!
//! Narrow context: the controller panel's typed values (and its check), the model in use.

use eframe::egui;

use super::controller::ControllerUi;
use super::freq_axis::{frequency_axis, log_space};
use super::model_in_use::ModelInUse;
use crate::sim::loop_check::{LoopCheck, LoopPoint, Verdict, loop_bode};
use egui::{Color32, RichText};
use egui_plot::{HLine, Legend, Line, LineStyle, MarkerShape, Plot, PlotPoint, Points, Text};

/// The plot's band: from the check's lowest frequency to just below Nyquist at 1 kHz.
const BAND_HZ: (f64, f64) = (0.05, 490.0);
const POINTS: usize = 500;

const OPEN: Color32 = Color32::from_rgb(110, 160, 230);
const CLOSED: Color32 = Color32::from_rgb(90, 200, 110);
const SENS: Color32 = Color32::from_rgb(230, 150, 60);
const MARK: Color32 = Color32::from_rgb(240, 90, 90);

/// The computed loop of one axis and what it was computed from.
#[derive(Debug)]
pub struct LoopBode {
    key: Option<(Vec<String>, u64)>,
    points: Result<Vec<LoopPoint>, String>,
}

impl Default for LoopBode {
    fn default() -> Self {
        LoopBode {
            key: None,
            points: Err("not computed".into()),
        }
    }
}

impl LoopBode {
    /// The loop's points for the typed controller on `model` (recomputed when either changes).
    pub fn points(
        &mut self,
        controller: &ControllerUi,
        model: &ModelInUse,
    ) -> &Result<Vec<LoopPoint>, String> {
        let key = (controller.typed_texts(), model.revision);
        if self.key.as_ref() != Some(&key) {
            let f = log_space(BAND_HZ.0, BAND_HZ.1, POINTS);
            self.points = controller
                .candidate()
                .and_then(|p| loop_bode(&model.model, &p, &f).map_err(|e| e.to_string()));
            self.key = Some(key);
        }
        &self.points
    }
}

/// What the loop view reads.
pub struct LoopContext<'a> {
    pub cache: &'a mut LoopBode,
    pub controller: &'a mut ControllerUi,
    pub model: &'a ModelInUse,
}

/// Draws the loop's Bode plot.
pub fn show(cx: LoopContext<'_>, ui: &mut egui::Ui) {
    let LoopContext {
        cache,
        controller,
        model,
    } = cx;
    let axis = controller.axis;
    let check = controller.loop_check(model);
    ui.label(format!(
        "Speed loop of the {axis} axis: the controller typed in the side panel (realized at 1 ms, \
         as the device runs it) × {} (sampled, with the hold)",
        model.name
    ));
    match &check {
        Ok(c) => {
            let (color, word) = verdict_word(c.verdict);
            ui.horizontal_wrapped(|ui| {
                ui.label(
                    RichText::new(format!("Check: {word}"))
                        .color(color)
                        .strong(),
                );
                ui.label(check_text(c));
            });
        }
        Err(e) => {
            ui.weak(format!("No loop to draw: {e}"));
            return;
        }
    }
    let points = match cache.points(controller, model) {
        Ok(p) => p.clone(),
        Err(e) => {
            ui.weak(format!("No loop to draw: {e}"));
            return;
        }
    };
    let Ok(c) = check else { return };
    let db = |z: num_complex::Complex64| 20.0 * z.norm().log10();
    let x = |f: f64| f.log10();
    let mag = |pick: fn(&LoopPoint) -> num_complex::Complex64| -> Vec<[f64; 2]> {
        points.iter().map(|q| [x(q.f_hz), db(pick(q))]).collect()
    };
    let mut phase: Vec<f64> = points
        .iter()
        .map(|q| q.open_loop.arg().to_degrees())
        .collect();
    crate::analysis::frf::unwrap_phase_deg(&mut phase);
    // Phase of L at a frequency, on the unwrapped curve.
    let phase_at = |f: f64| -> f64 {
        let k = points
            .partition_point(|q| q.f_hz < f)
            .clamp(1, points.len() - 1);
        let (a, b) = (&points[k - 1], &points[k]);
        let t = (x(f) - x(a.f_hz)) / (x(b.f_hz) - x(a.f_hz));
        phase[k - 1] + t * (phase[k] - phase[k - 1])
    };
    let ms_at = points
        .iter()
        .max_by(|a, b| a.sensitivity.norm().total_cmp(&b.sensitivity.norm()))
        .map(|q| q.f_hz)
        .unwrap_or(1.0);
    let group = egui::Id::unique("loop_x");
    let h = ((ui.available_height() - 10.0) * 0.55).max(160.0);
    frequency_axis(Plot::new("loop_mag"), None, "dB")
        .height(h)
        .legend(Legend::default())
        .link_axis(group, [true, false])
        .link_cursor(group, [true, false])
        .y_axis_label("magnitude (dB)")
        .include_y(-40.0)
        .include_y(20.0)
        .show(ui, |p| {
            p.line(
                Line::new(
                    format!("open loop L = C·P ({})", model.name),
                    mag(|q| q.open_loop),
                )
                .color(OPEN),
            );
            p.line(Line::new("closed loop T = L/(1+L)", mag(|q| q.closed_loop)).color(CLOSED));
            p.line(Line::new("sensitivity S = 1/(1+L)", mag(|q| q.sensitivity)).color(SENS));
            p.hline(
                HLine::new("0 dB", 0.0)
                    .color(Color32::GRAY)
                    .style(LineStyle::dashed_loose()),
            );
            // (frequency, level, legend name, on-plot label, label below the point?)
            let mut marks = Vec::new();
            if c.crossover_hz.is_finite() {
                marks.push((
                    c.crossover_hz,
                    0.0,
                    format!(
                        "gain crossover {:.1} Hz: PM {:.1}°",
                        c.crossover_hz, c.phase_margin_deg
                    ),
                    format!("PM {:.1}°", c.phase_margin_deg),
                    true,
                ));
            }
            if c.gain_margin_hz.is_finite() && c.gain_margin_db.is_finite() {
                marks.push((
                    c.gain_margin_hz,
                    -c.gain_margin_db,
                    format!(
                        "phase crossover {:.1} Hz: GM {:.1} dB",
                        c.gain_margin_hz, c.gain_margin_db
                    ),
                    format!("GM {:.1} dB", c.gain_margin_db),
                    false,
                ));
            }
            marks.push((
                ms_at,
                20.0 * c.ms.log10(),
                format!("peak of S at {:.1} Hz: Ms {:.2}", ms_at, c.ms),
                format!("Ms {:.2}", c.ms),
                false,
            ));
            for (f, y, name, label, below) in marks {
                p.points(
                    Points::new(name.clone(), vec![[x(f), y]])
                        .shape(MarkerShape::Diamond)
                        .radius(6.0)
                        .color(MARK),
                );
                let (dy, anchor) = if below {
                    (-4.0, egui::Align2::LEFT_TOP)
                } else {
                    (4.0, egui::Align2::CENTER_BOTTOM)
                };
                p.text(
                    Text::new(name, PlotPoint::new(x(f), y + dy), label)
                        .color(MARK)
                        .anchor(anchor),
                );
            }
        });
    frequency_axis(Plot::new("loop_phase"), Some("frequency (Hz)"), "°")
        .height((ui.available_height() - 6.0).max(120.0))
        .legend(Legend::default())
        .link_axis(group, [true, false])
        .link_cursor(group, [true, false])
        .y_axis_label("phase of L (°)")
        .y_grid_spacer(degree_marks)
        .show(ui, |p| {
            p.line(
                Line::new(
                    "phase of L",
                    points
                        .iter()
                        .zip(&phase)
                        .map(|(q, &ph)| [x(q.f_hz), ph])
                        .collect::<Vec<_>>(),
                )
                .color(OPEN),
            );
            // −180° (and the turn the unwrapped phase crosses it on).
            let turns: Vec<f64> = [c.gain_margin_hz, c.crossover_hz]
                .iter()
                .filter(|f| f.is_finite())
                .map(|&f| -180.0 + 360.0 * ((phase_at(f) + 180.0) / 360.0).round())
                .collect();
            let mut lines = turns.clone();
            lines.push(-180.0);
            lines.sort_by(f64::total_cmp);
            lines.dedup();
            for y in lines {
                p.hline(
                    HLine::new("−180°", y)
                        .color(Color32::GRAY)
                        .style(LineStyle::dashed_loose()),
                );
            }
            if c.crossover_hz.is_finite() {
                let f = c.crossover_hz;
                let label = format!("PM {:.1}° at {:.1} Hz", c.phase_margin_deg, f);
                p.points(
                    Points::new(label.clone(), vec![[x(f), phase_at(f)]])
                        .shape(MarkerShape::Diamond)
                        .radius(6.0)
                        .color(MARK),
                );
                p.text(
                    Text::new(
                        label.clone(),
                        PlotPoint::new(x(f), phase_at(f) + 8.0),
                        label,
                    )
                    .color(MARK)
                    .anchor(egui::Align2::CENTER_BOTTOM),
                );
            }
            if c.gain_margin_hz.is_finite() {
                let f = c.gain_margin_hz;
                let label = format!("GM {:.1} dB at {:.1} Hz", c.gain_margin_db, f);
                p.points(
                    Points::new(label.clone(), vec![[x(f), phase_at(f)]])
                        .shape(MarkerShape::Diamond)
                        .radius(6.0)
                        .color(MARK),
                );
                p.text(
                    Text::new(
                        label.clone(),
                        PlotPoint::new(x(f), phase_at(f) - 8.0),
                        label,
                    )
                    .color(MARK)
                    .anchor(egui::Align2::CENTER_TOP),
                );
            }
        });
}

/// A phase grid on multiples of 90°, labelled (and stronger) at multiples of 180°.
fn degree_marks(input: egui_plot::GridInput) -> Vec<egui_plot::GridMark> {
    let (lo, hi) = input.bounds;
    if !(lo.is_finite() && hi.is_finite()) || hi - lo > 1e5 {
        return Vec::new();
    }
    let (a, b) = ((lo / 90.0).floor() as i64, (hi / 90.0).ceil() as i64);
    (a..=b)
        .map(|k| egui_plot::GridMark {
            value: 90.0 * k as f64,
            step_size: if k % 2 == 0 { 180.0 } else { 90.0 },
        })
        .collect()
}

/// The check's colour and word.
pub fn verdict_word(v: Verdict) -> (Color32, &'static str) {
    match v {
        Verdict::Green => (Color32::from_rgb(90, 190, 110), "GREEN"),
        Verdict::Amber => (Color32::from_rgb(220, 170, 50), "AMBER"),
        Verdict::Red => (Color32::from_rgb(235, 90, 80), "RED"),
    }
}

/// The check's figures in words, as the controller panel prints them.
pub fn check_text(c: &LoopCheck) -> String {
    format!(
        "{} · GM {:.1} dB at {:.1} Hz · PM {:.1}° at {:.1} Hz · Ms {:.2}",
        if c.stable { "stable" } else { "UNSTABLE" },
        c.gain_margin_db,
        c.gain_margin_hz,
        c.phase_margin_deg,
        c.crossover_hz,
        c.ms
    )
}
