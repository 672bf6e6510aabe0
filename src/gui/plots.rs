//! The live plots: stacked plots with linked time axes (speed demand vs gyro rate, torque
//! command vs torque feedback, position, speed error, and any signal the user adds), a window
//! of 1 s to 10 min, pause and scroll-back, a cursor with readouts, legends and units.
//! Plot data come from the store, decimated per pixel column.

use eframe::egui;

use crate::link::{Axis, AxisSignal, SIGNALS, SignalId};
use crate::store::TelemetryStore;
use crate::store::decimate::{Columns, decimate_into};
use crate::store::{PlotPoints, ViewWindow};
use egui::Color32;
use egui_plot::{Legend, Line, Plot};

/// Window spans offered, s.
pub const SPANS: [f64; 9] = [1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0, 600.0];

/// What the plots show (persisted).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PlotSettings {
    /// 0 traverse, 1 elevation, 2 both.
    pub axes: usize,
    pub span_s: f64,
    /// Extra signals (wire ids) in the last plot.
    pub extra: Vec<u8>,
}

impl Default for PlotSettings {
    fn default() -> Self {
        PlotSettings {
            axes: 0,
            span_s: 10.0,
            extra: Vec::new(),
        }
    }
}

/// Plot state.
pub struct PlotsUi {
    pub settings: PlotSettings,
    pub view: ViewWindow,
    /// The points last drawn, per trace name (tests read them).
    pub last_points: Vec<(String, usize)>,
    buf: PlotPoints,
}

impl PlotsUi {
    /// Plots with persisted settings.
    pub fn new(settings: PlotSettings) -> Self {
        let mut view = ViewWindow::default();
        let _ = view.set_span(settings.span_s);
        PlotsUi {
            settings,
            view,
            last_points: Vec::new(),
            buf: Vec::new(),
        }
    }
}

/// One line of a plot (the review workspace draws the same plots).
pub(crate) struct Trace {
    pub id: SignalId,
    pub name: String,
    pub color: Color32,
}

const PALETTE: [Color32; 8] = [
    Color32::from_rgb(80, 160, 255),
    Color32::from_rgb(255, 140, 60),
    Color32::from_rgb(110, 210, 120),
    Color32::from_rgb(230, 90, 200),
    Color32::from_rgb(240, 220, 80),
    Color32::from_rgb(90, 220, 220),
    Color32::from_rgb(200, 120, 90),
    Color32::from_rgb(170, 170, 255),
];

/// The plots of `axes`: (title, unit, traces), the added signals last.
pub(crate) fn plot_specs(axes: &[Axis], extra: &[u8]) -> Vec<(String, String, Vec<Trace>)> {
    let groups: [(&str, &str, &[AxisSignal]); 4] = [
        (
            "speed",
            "rad/s",
            &[AxisSignal::SpeedDemand, AxisSignal::GyroRate],
        ),
        (
            "torque",
            "Nm",
            &[AxisSignal::TorqueCommand, AxisSignal::TorqueFeedback],
        ),
        (
            "position",
            "rad",
            &[AxisSignal::PositionDemand, AxisSignal::EncoderPosition],
        ),
        ("speed error", "rad/s", &[AxisSignal::SpeedError]),
    ];
    let mut out = Vec::new();
    for (title, unit, sigs) in groups {
        let mut traces = Vec::new();
        for (ai, &a) in axes.iter().enumerate() {
            for (k, &s) in sigs.iter().enumerate() {
                let id = SignalId::axis(a, s);
                traces.push(Trace {
                    id,
                    name: id.to_string(),
                    color: PALETTE[(ai * 2 + k) % PALETTE.len()],
                });
            }
        }
        out.push((title.to_string(), unit.to_string(), traces));
    }
    if !extra.is_empty() {
        let traces: Vec<Trace> = extra
            .iter()
            .enumerate()
            .filter_map(|(k, &e)| {
                let info = SignalId(e).info()?;
                Some(Trace {
                    id: info.id,
                    name: format!("{} ({})", info.name, info.unit),
                    color: PALETTE[(k + 4) % PALETTE.len()],
                })
            })
            .collect();
        let units: Vec<&str> = extra
            .iter()
            .filter_map(|&e| SignalId(e).info().map(|i| i.unit))
            .collect();
        let mut u = units.clone();
        u.dedup();
        out.push(("added signals".into(), u.join(", "), traces));
    }
    out
}

/// Draws the plots.
/// What the live plots read and change: their own state and the telemetry store (read-only).
/// They ask the app for nothing.
pub struct PlotsContext<'a> {
    pub plots: &'a mut PlotsUi,
    pub store: &'a TelemetryStore,
}

/// Draws the live plots.
pub fn show(cx: PlotsContext<'_>, ui: &mut egui::Ui) {
    let PlotsContext { plots, store } = cx;
    let newest = store.newest_time();
    let oldest = store.oldest_time();
    toolbar(ui, plots, newest);
    let (Some(oldest), Some(newest)) = (oldest, newest) else {
        ui.weak("No telemetry yet. Connect to a device; the plots scroll as data arrive.");
        return;
    };
    let (t0, t1) = plots.view.range(oldest, newest);
    let axes: Vec<Axis> = match plots.settings.axes {
        0 => vec![Axis::Traverse],
        1 => vec![Axis::Elevation],
        _ => vec![Axis::Traverse, Axis::Elevation],
    };
    let specs = plot_specs(&axes, &plots.settings.extra);
    let width_px = ui.available_width().max(100.0) as usize;
    let cols = Columns::new(store, t0, t1, width_px);
    let readout_h = 44.0;
    let h = ((ui.available_height() - readout_h) / specs.len() as f32 - 4.0).max(80.0);
    let group = egui::Id::unique("live_time");
    let mut hover_t = None;
    plots.last_points.clear();
    let n = specs.len();
    for (k, (title, unit, traces)) in specs.iter().enumerate() {
        let mut lines = Vec::new();
        for tr in traces {
            decimate_into(store, tr.id.0, &cols, &mut plots.buf);
            plots.last_points.push((tr.name.clone(), plots.buf.len()));
            lines.push(Line::new(tr.name.clone(), plots.buf.clone()).color(tr.color));
        }
        let last = k + 1 == n;
        let resp = Plot::new(("live", k))
            .height(h)
            .legend(Legend::default())
            .link_axis(group, [true, false])
            .link_cursor(group, [true, false])
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .y_axis_label(format!("{title} ({unit})"))
            .x_axis_label(if last { "device time (s)" } else { "" })
            .show_x(true)
            .show(ui, |p| {
                p.set_plot_bounds_x(t0..=t1);
                p.set_auto_bounds([false, true]);
                for l in lines {
                    p.line(l);
                }
                p.pointer_coordinate().map(|c| c.x)
            });
        if let Some(x) = resp.inner {
            hover_t = Some(x);
        }
    }
    // Cursor readout of every trace at the hovered time.
    ui.horizontal_wrapped(|ui| match hover_t {
        Some(t) => {
            ui.monospace(format!("cursor t = {t:.3} s:"));
            for (_, _, traces) in &specs {
                for tr in traces {
                    if let Some((_, v)) = store.sample_near(tr.id.0, t).filter(|(_, v)| !v.is_nan())
                    {
                        let unit = tr.id.info().map_or("", |i| i.unit);
                        ui.monospace(format!("{} = {v:.5} {unit}", tr.name));
                    }
                }
            }
        }
        None => {
            ui.weak(format!(
                "hover a plot for a cursor readout · {} frames held ({:.1} s), store {:.1} MB",
                store.len(),
                newest - oldest,
                store.memory_bytes() as f64 / 1e6
            ));
        }
    });
}

/// The toolbar: axes, window, pause and scroll, extra signals.
fn toolbar(ui: &mut egui::Ui, p: &mut PlotsUi, newest: Option<f64>) {
    ui.horizontal(|ui| {
        ui.label("Axis:");
        ui.selectable_value(&mut p.settings.axes, 0, "Traverse");
        ui.selectable_value(&mut p.settings.axes, 1, "Elevation");
        ui.selectable_value(&mut p.settings.axes, 2, "Both");
        ui.separator();
        let l = ui.label("Window:");
        egui::ComboBox::from_id_salt("span")
            .selected_text(span_text(p.settings.span_s))
            .show_ui(ui, |ui| {
                for s in SPANS {
                    if ui
                        .selectable_label(p.settings.span_s == s, span_text(s))
                        .clicked()
                    {
                        p.settings.span_s = s;
                        let _ = p.view.set_span(s);
                    }
                }
            })
            .response
            .labelled_by(l.id);
        ui.separator();
        let now = newest.unwrap_or(0.0);
        if p.view.is_paused() {
            if ui.button("Live").clicked() {
                p.view.resume();
            }
        } else if ui.button("Pause").clicked() {
            p.view.pause(now);
        }
        let step = p.view.span_s() / 2.0;
        if ui
            .button("<< Back")
            .on_hover_text("scroll back half a window")
            .clicked()
        {
            p.view.scroll(step, now);
        }
        if ui
            .add_enabled(p.view.offset_s() > 0.0, egui::Button::new("Forward >>"))
            .on_hover_text("scroll forward")
            .clicked()
        {
            p.view.scroll(-step, now);
        }
        if p.view.is_paused() {
            ui.label(format!(
                "paused, {:.1} s before the newest sample",
                p.view.offset_s()
            ));
        }
        ui.separator();
        let l = ui.label("Plot also:");
        egui::ComboBox::from_id_salt("add_signal")
            .selected_text("add signal…")
            .show_ui(ui, |ui| {
                for s in SIGNALS {
                    if ui
                        .selectable_label(p.settings.extra.contains(&s.id.0), s.name)
                        .clicked()
                    {
                        if let Some(k) = p.settings.extra.iter().position(|&e| e == s.id.0) {
                            p.settings.extra.remove(k);
                        } else {
                            p.settings.extra.push(s.id.0);
                        }
                    }
                }
            })
            .response
            .labelled_by(l.id);
    });
}

fn span_text(s: f64) -> String {
    if s >= 60.0 {
        format!("{} min", s / 60.0)
    } else {
        format!("{s} s")
    }
}
