//! The step-response view: captured speed steps overlaid (time from the step), with their
//! metrics (rise time, overshoot, settling time, steady-state error, ITSE).

use eframe::egui;

use crate::store::StepRecord;
use crate::store::step_row;
use egui_plot::{Legend, Line, Plot};

/// Captures shown.
pub struct StepViewUi {
    pub captures: Vec<StepRecord>,
    /// Seconds captured after each step.
    pub duration_s: f64,
}

impl Default for StepViewUi {
    fn default() -> Self {
        StepViewUi {
            captures: Vec::new(),
            duration_s: 1.0,
        }
    }
}

/// What the view reads and changes: its captures, and whether a capture is armed. It asks
/// the app for nothing.
pub struct StepContext<'a> {
    pub steps: &'a mut StepViewUi,
    pub capturing: bool,
}

/// Draws the view.
pub fn show(cx: StepContext<'_>, ui: &mut egui::Ui) {
    let StepContext { steps, capturing } = cx;
    ui.horizontal(|ui| {
        ui.label("capture length after the step:");
        ui.add(
            egui::DragValue::new(&mut steps.duration_s)
                .range(0.1..=10.0)
                .suffix(" s")
                .speed(0.05),
        );
        if capturing {
            ui.spinner();
            ui.label("capturing…");
        }
        if ui.button("Clear").clicked() {
            steps.captures.clear();
        }
    });
    ui.weak("A speed step (new demand or step generator in speed mode) is captured automatically.");
    if steps.captures.is_empty() {
        ui.weak("No captures yet.");
        return;
    }
    egui::Grid::new("step_metrics")
        .striped(true)
        .num_columns(7)
        .show(ui, |ui| {
            let headers = std::iter::once("capture").chain(step_row::HEADERS);
            for h in headers.chain([""]) {
                ui.strong(h);
            }
            ui.end_row();
            for c in &steps.captures {
                ui.label(&c.label);
                for cell in step_row::row(c) {
                    ui.label(cell);
                }
                ui.label("");
                ui.end_row();
            }
        });
    Plot::new("steps")
        .legend(Legend::default())
        .x_axis_label("time from the step (s)")
        .y_axis_label("gyro rate (rad/s)")
        .show(ui, |p| {
            for c in &steps.captures {
                let pts: Vec<[f64; 2]> =
                    c.t.iter().zip(&c.response).map(|(&t, &y)| [t, y]).collect();
                p.line(Line::new(c.label.clone(), pts));
                let d: Vec<[f64; 2]> = c.t.iter().zip(&c.demand).map(|(&t, &y)| [t, y]).collect();
                p.line(
                    Line::new(format!("{} (demand)", c.label), d)
                        .style(egui_plot::LineStyle::dashed_dense()),
                );
            }
        });
}
