//! The review workspace: a whole recorded session at once (`review::Review`, loaded off the
//! UI thread by [`super::review_job`]). A timeline overview of the whole recording to scrub
//! (click sets the cursor and centres the span) over the live view's plots of the span
//! (min/max-decimated per pixel column, so an hour draws like a second); the command log as
//! markers on the time axis (hover: the command and its ACK/NACK; click: jump there); the
//! parameters in force at the cursor; the speed steps with their metrics, overlaid; the FRF of
//! every sweep, to open in the identification workspace; two step groups (of two sessions or
//! two parameter sets) side by side; export of the span as CSV and of a plot as PNG/SVG.
//!
//! The view reads a [`ReviewContext`] (its own state, the session folder typed, the live plots'
//! extra signals, the log) and returns [`ReviewRequest`]s: opening a session, or a sweep's FRF
//! in the identification workspace, are the app's to do (`BenchApp::open_review`,
//! `BenchApp::compare_review` are the entry points for other views).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use eframe::egui;
use egui::{Color32, RichText};
use egui_plot::{Legend, Line, Plot, Span, VLine};

use super::job::Repaint;
use super::log::{Log, LogKind};
use super::plots::plot_specs;
use super::review_job::{LoadJob, WriteJob};
use crate::link::{Axis, AxisSignal, SignalId};
use crate::review::compare::{self, StepGroup, Summary};
use crate::review::figure::{PlotFigure, Series};
use crate::review::{LoadOptions, Outcome, Review};
use crate::store::StepRecord;

/// Spans offered for the zoomed plots, s (0 = the whole recording).
pub const REVIEW_SPANS: [f64; 8] = [1.0, 5.0, 10.0, 30.0, 60.0, 300.0, 600.0, 0.0];
/// Pixels within which the pointer is on a command marker.
const MARKER_PX: f64 = 4.0;

/// Which review a comparison side takes its steps from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The session under review.
    This,
    /// The session opened to compare with.
    Other,
}

/// The review workspace's state.
pub struct ReviewUi {
    pub load: Option<LoadJob>,
    pub load_other: Option<LoadJob>,
    pub review: Option<Arc<Review>>,
    pub other: Option<Arc<Review>>,
    /// Why the last load failed.
    pub error: Option<String>,
    /// 0 traverse, 1 elevation, 2 both.
    pub axes: usize,
    /// The span the plots show, device time s.
    pub view: (f64, f64),
    pub cursor_s: Option<f64>,
    /// The cursor field's text.
    pub cursor_text: String,
    /// Per step of the review: overlaid in the step plot.
    pub overlay: Vec<bool>,
    /// The two groups compared: (side, index into that review's step groups).
    pub compare: [(Side, usize); 2],
    /// Folder the exports are written to.
    pub export_dir: PathBuf,
    /// The plot a PNG/SVG export draws (index into the plots).
    pub export_plot: usize,
    write: Option<WriteJob>,
    /// The last export's message or error.
    pub last_export: Option<Result<String, String>>,
    /// The path typed for a comparison session.
    pub other_text: String,
    /// The command under the pointer (index into the review's commands).
    pub hovered_command: Option<usize>,
    /// The points last drawn per trace (tests read them).
    pub last_points: Vec<(String, usize)>,
    pub options: LoadOptions,
    /// Where the workspace's jobs ask for a frame (the app's, or attached when shown).
    pub(crate) repaint: Repaint,
}

impl Default for ReviewUi {
    fn default() -> Self {
        ReviewUi {
            load: None,
            load_other: None,
            review: None,
            other: None,
            error: None,
            axes: 0,
            view: (0.0, 1.0),
            cursor_s: None,
            cursor_text: String::new(),
            overlay: Vec::new(),
            compare: [(Side::This, 0), (Side::This, 1)],
            export_dir: PathBuf::from("."),
            export_plot: 0,
            write: None,
            last_export: None,
            other_text: String::new(),
            hovered_command: None,
            last_points: Vec::new(),
            options: LoadOptions::default(),
            repaint: Repaint::default(),
        }
    }
}

impl ReviewUi {
    /// Starts loading `dir` for review (replacing the one shown).
    pub fn open(&mut self, dir: PathBuf) {
        self.error = None;
        self.load = Some(LoadJob::start(dir, self.options.clone(), &self.repaint));
    }

    /// Starts loading `dir` as the session to compare with.
    pub fn open_other(&mut self, dir: PathBuf) {
        self.error = None;
        self.load_other = Some(LoadJob::start(dir, self.options.clone(), &self.repaint));
    }

    /// Drains the background jobs (once per frame).
    pub fn poll(&mut self, log: &mut Log) {
        if let Some(job) = &mut self.load
            && let Some(result) = job.poll()
        {
            let secs = job.elapsed().as_secs_f64();
            self.load = None;
            match result {
                Ok(r) => {
                    announce(&r, secs, log);
                    self.show(Arc::new(r));
                }
                Err(e) => {
                    log.push(LogKind::Error, format!("review: {e}"));
                    self.error = Some(e.to_string());
                }
            }
        }
        if let Some(job) = &mut self.load_other
            && let Some(result) = job.poll()
        {
            let secs = job.elapsed().as_secs_f64();
            self.load_other = None;
            match result {
                Ok(r) => {
                    announce(&r, secs, log);
                    self.other = Some(Arc::new(r));
                    self.compare = [(Side::This, 0), (Side::Other, 0)];
                }
                Err(e) => {
                    log.push(LogKind::Error, format!("review (comparison): {e}"));
                    self.error = Some(e.to_string());
                }
            }
        }
        if let Some(w) = &mut self.write
            && let Some(r) = w.poll()
        {
            self.write = None;
            match &r {
                Ok(m) => log.push(LogKind::Info, m.clone()),
                Err(e) => log.push(LogKind::Error, format!("export: {e}")),
            }
            self.last_export = Some(r);
        }
    }

    fn show(&mut self, r: Arc<Review>) {
        let (t0, t1) = r.span().unwrap_or((0.0, 1.0));
        self.view = (t0, t1.max(t0 + 1e-3));
        self.overlay = vec![true; r.steps.len()];
        self.review = Some(r);
        self.compare = [(Side::This, 0), (Side::This, 1)];
        self.set_cursor(t0);
    }

    /// Moves the cursor to `t` (clamped to the recording); the span follows when `t` is
    /// outside it.
    pub fn set_cursor(&mut self, t: f64) {
        let Some((a, b)) = self.review.as_ref().and_then(|r| r.span()) else {
            return;
        };
        if !t.is_finite() {
            return;
        }
        let t = t.clamp(a, b);
        self.cursor_s = Some(t);
        self.cursor_text = format!("{t:.3}");
        let (v0, v1) = self.view;
        if t < v0 || t > v1 {
            self.center_on(t);
        }
    }

    /// Centres the span on `t`, keeping its width, inside the recording.
    pub fn center_on(&mut self, t: f64) {
        let Some((a, b)) = self.review.as_ref().and_then(|r| r.span()) else {
            return;
        };
        let w = (self.view.1 - self.view.0).min(b - a).max(1e-3);
        let t0 = (t - w / 2.0).clamp(a, (b - w).max(a));
        self.view = (t0, t0 + w);
    }

    /// Sets the span's width (0: the whole recording), around its centre.
    pub fn set_width(&mut self, w: f64) {
        let Some((a, b)) = self.review.as_ref().and_then(|r| r.span()) else {
            return;
        };
        let centre = (self.view.0 + self.view.1) / 2.0;
        let w = if w <= 0.0 { b - a } else { w.min(b - a) };
        self.view = (centre - w / 2.0, centre + w / 2.0);
        self.center_on(centre);
    }

    /// Jumps to command `i`: cursor on it, span centred on it.
    pub fn jump_to_command(&mut self, i: usize) {
        let Some(t) = self
            .review
            .as_ref()
            .and_then(|r| r.commands.get(i))
            .map(|c| c.device_s)
        else {
            return;
        };
        self.center_on(t);
        self.set_cursor(t);
    }

    /// Writes the span as CSV into [`export_dir`](Self::export_dir), off the UI thread.
    pub fn export_csv(&mut self) {
        let Some(r) = self.review.clone() else { return };
        let (t0, t1) = self.view;
        let path = free_path(
            &self.export_dir,
            &format!("{}_{t0:.3}-{t1:.3}s", r.name()),
            "csv",
        );
        self.write = Some(WriteJob::start(
            move || {
                crate::review::export::export_span_csv(&r, t0, t1, &path)
                    .map(|n| {
                        format!(
                            "exported {n} rows ({t0:.3} … {t1:.3} s) to {}",
                            path.display()
                        )
                    })
                    .map_err(|e| format!("{e:#}"))
            },
            &self.repaint,
        ));
    }

    /// Writes plot `k` of the span as PNG and SVG, off the UI thread.
    pub fn export_figure(&mut self, k: usize) {
        let Some(r) = self.review.clone() else { return };
        let specs = plot_specs(&self.axes_shown(), &[]);
        let Some((title, unit, traces)) = specs.get(k) else {
            return;
        };
        let (t0, t1) = self.view;
        let fig = PlotFigure {
            title: format!("{} — {title}", r.name()),
            x_label: "device time (s)".into(),
            y_label: format!("{title} ({unit})"),
            x_range: Some((t0, t1)),
            series: traces
                .iter()
                .map(|tr| Series {
                    name: tr.name.clone(),
                    points: r.decimated(tr.id.0, t0, t1, 1200),
                })
                .collect(),
        };
        let stem = format!("{}_{}_{t0:.3}-{t1:.3}s", r.name(), title.replace(' ', "_"));
        let (png, svg) = (
            free_path(&self.export_dir, &stem, "png"),
            free_path(&self.export_dir, &stem, "svg"),
        );
        let title = title.clone();
        self.write = Some(WriteJob::start(
            move || {
                fig.write_png(&png).map_err(|e| format!("{e:#}"))?;
                // Both or neither: the PNG (a new file, never a replaced one) goes with the SVG.
                fig.write_svg(&svg).map_err(|e| {
                    let _ = std::fs::remove_file(&png);
                    format!("{e:#}")
                })?;
                Ok(format!(
                    "exported the {title} plot to {} and {}",
                    png.display(),
                    svg.display()
                ))
            },
            &self.repaint,
        ));
    }

    fn axes_shown(&self) -> Vec<Axis> {
        match self.axes {
            0 => vec![Axis::Traverse],
            1 => vec![Axis::Elevation],
            _ => vec![Axis::Traverse, Axis::Elevation],
        }
    }

    fn side(&self, s: Side) -> Option<&Arc<Review>> {
        match s {
            Side::This => self.review.as_ref(),
            Side::Other => self.other.as_ref(),
        }
    }
}

/// `dir/stem.ext`, or `dir/stem-2.ext`, … : the first that does not exist (nothing is
/// overwritten).
fn free_path(dir: &Path, stem: &str, ext: &str) -> PathBuf {
    let mut p = dir.join(format!("{stem}.{ext}"));
    let mut k = 2;
    while p.exists() {
        p = dir.join(format!("{stem}-{k}.{ext}"));
        k += 1;
    }
    p
}

fn announce(r: &Review, secs: f64, log: &mut Log) {
    let (t0, t1) = r.span().unwrap_or((0.0, 0.0));
    log.push(
        LogKind::Info,
        format!(
            "review of {}: {} frames over {:.1} s, {} commands, {} speed steps, {} sweeps; opened in {secs:.2} s ({:.1} MB)",
            r.name(),
            r.store.len(),
            t1 - t0,
            r.commands.len(),
            r.steps.len(),
            r.sweeps.len(),
            r.memory_bytes() as f64 / 1e6
        ),
    );
    let lost = r.loss_report();
    if !lost.is_empty() {
        log.push(
            LogKind::Error,
            format!(
                "review of {}: opened with what was recovered; lost: {}",
                r.name(),
                lost.join("; ")
            ),
        );
    }
}

/// One row of the comparison table: a summary in words.
type SummaryCell = fn(&Summary) -> String;

fn command_color(o: &Outcome) -> Color32 {
    match o {
        Outcome::Ack(_) => Color32::from_rgb(110, 200, 120),
        Outcome::Nack(_) => Color32::from_rgb(235, 90, 80),
        _ => Color32::from_rgb(150, 150, 150),
    }
}

/// Draws the workspace.
/// What the review workspace reads and may change.
pub struct ReviewContext<'a> {
    pub review: &'a mut ReviewUi,
    /// The session folder typed (the connection bar's session field too).
    pub session_text: &'a mut String,
    /// The live plots' extra signals (the review plots them too).
    pub extra: &'a [u8],
    pub log: &'a mut Log,
}

/// What the review workspace asks the app for.
#[derive(Debug, Clone, PartialEq)]
pub enum ReviewRequest {
    /// Open this session folder for review.
    Open(PathBuf),
    /// Show this FRF (a recorded sweep's) in the identification workspace.
    Identify {
        axis: Axis,
        points: Vec<crate::analysis::FrfPoint>,
        origin: String,
    },
}

/// The context and the requests gathered while drawing.
struct Cx<'a> {
    review: &'a mut ReviewUi,
    session_text: &'a mut String,
    extra: &'a [u8],
    log: &'a mut Log,
    requests: Vec<ReviewRequest>,
}

/// Draws the workspace; returns what the app must do.
pub fn show(cx: ReviewContext<'_>, ui: &mut egui::Ui) -> Vec<ReviewRequest> {
    let ReviewContext {
        review,
        session_text,
        extra,
        log,
    } = cx;
    review.repaint.attach(ui.ctx());
    let mut app = Cx {
        review,
        session_text,
        extra,
        log,
        requests: Vec::new(),
    };
    draw(&mut app, ui);
    app.requests
}

fn draw(app: &mut Cx<'_>, ui: &mut egui::Ui) {
    let Some(r) = app.review.review.clone() else {
        empty(app, ui);
        return;
    };
    header(app, ui, &r);
    egui::Panel::right("review_side")
        .resizable(true)
        .default_size(560.0)
        .show(ui, |ui| {
            egui::ScrollArea::vertical()
                .auto_shrink([false, false])
                .show(ui, |ui| side_panel(app, ui, &r));
        });
    overview(app, ui, &r);
    plots(app, ui, &r);
}

fn empty(app: &mut Cx<'_>, ui: &mut egui::Ui) {
    if let Some(job) = &app.review.load {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label(format!("loading {} …", job.dir.display()));
        });
        ui.add(egui::ProgressBar::new(job.fraction()).show_percentage());
    } else if let Some(e) = &app.review.error {
        ui.colored_label(Color32::from_rgb(235, 90, 80), e);
    }
    ui.weak("Open a recorded session for review: `gimbal-bench --review sessions/NAME`, or type its folder here.");
    ui.horizontal(|ui| {
        let l = ui.label("session folder:");
        ui.text_edit_singleline(&mut *app.session_text)
            .labelled_by(l.id);
        if ui.button("Review").clicked() && !app.session_text.trim().is_empty() {
            let dir = PathBuf::from(app.session_text.trim());
            app.requests.push(ReviewRequest::Open(dir));
        }
    });
}

fn header(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Review) {
    let (t0, t1) = r.span().unwrap_or((0.0, 0.0));
    ui.horizontal_wrapped(|ui| {
        ui.strong(format!("Review: {}", r.name()));
        ui.label(format!(
            "{:.1} s, {} frames, {} commands, {} steps, {} sweeps · {:.1} MB",
            t1 - t0,
            r.store.len(),
            r.commands.len(),
            r.steps.len(),
            r.sweeps.len(),
            r.memory_bytes() as f64 / 1e6
        ));
        if app.review.load.is_some() {
            ui.spinner();
        }
        ui.separator();
        ui.label("Axis:");
        let u = &mut app.review;
        ui.selectable_value(&mut u.axes, 0, "Traverse");
        ui.selectable_value(&mut u.axes, 1, "Elevation");
        ui.selectable_value(&mut u.axes, 2, "Both");
        ui.separator();
        let l = ui.label("Span:");
        let w = u.view.1 - u.view.0;
        egui::ComboBox::from_id_salt("review_span")
            .selected_text(format!("{w:.1} s"))
            .show_ui(ui, |ui| {
                for s in REVIEW_SPANS {
                    let text = if s == 0.0 {
                        "whole recording".to_string()
                    } else {
                        format!("{s} s")
                    };
                    if ui.selectable_label(false, text).clicked() {
                        u.set_width(s);
                    }
                }
            })
            .response
            .labelled_by(l.id);
        ui.separator();
        let l = ui.label("cursor at (s):");
        let resp = ui
            .add(egui::TextEdit::singleline(&mut u.cursor_text).desired_width(80.0))
            .labelled_by(l.id);
        let enter = resp.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
        if (ui.button("Go").clicked() || enter)
            && let Ok(t) = u.cursor_text.trim().parse::<f64>()
        {
            u.set_cursor(t);
            u.center_on(t);
        }
    });
    let lost = r.loss_report();
    if !lost.is_empty() {
        ui.colored_label(
            Color32::from_rgb(240, 180, 60),
            format!("Opened with what was recovered. Lost: {}", lost.join("; ")),
        );
    }
    if let Some(e) = &app.review.error {
        ui.colored_label(Color32::from_rgb(235, 90, 80), e);
    }
}

/// The whole recording, one speed plot high: click or drag to move the cursor and the span.
fn overview(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Review) {
    let Some((a, b)) = r.span() else {
        ui.weak("The session holds no telemetry.");
        return;
    };
    let axis = app.review.axes_shown()[0];
    let px = ui.available_width().max(100.0) as usize;
    let (v0, v1) = app.review.view;
    let cursor = app.review.cursor_s;
    let resp = Plot::new("review_overview")
        .height(70.0)
        .show_axes([true, false])
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .allow_boxed_zoom(false)
        .show_x(false)
        .show_y(false)
        .show(ui, |p| {
            p.set_plot_bounds_x(a..=b);
            p.set_auto_bounds([false, true]);
            for (k, color) in [
                (AxisSignal::SpeedDemand, Color32::from_rgb(80, 160, 255)),
                (AxisSignal::GyroRate, Color32::from_rgb(255, 140, 60)),
            ] {
                let id = SignalId::axis(axis, k);
                p.line(Line::new(id.to_string(), r.decimated(id.0, a, b, px)).color(color));
            }
            p.span(
                Span::new("span", v0..=v1).fill(Color32::from_rgba_unmultiplied(120, 120, 255, 40)),
            );
            if let Some(c) = cursor {
                p.vline(VLine::new("cursor", c).color(Color32::WHITE));
            }
            p.pointer_coordinate().map(|c| c.x)
        });
    let pressed = resp.response.clicked() || resp.response.dragged();
    if pressed && let Some(t) = resp.inner {
        app.review.center_on(t);
        app.review.set_cursor(t);
    }
}

fn plots(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Review) {
    let axes = app.review.axes_shown();
    let specs = plot_specs(&axes, app.extra);
    let (t0, t1) = app.review.view;
    let width_px = ui.available_width().max(100.0);
    let cols = crate::store::decimate::Columns::new(&r.store, t0, t1, width_px as usize);
    let readout_h = 70.0;
    let h = ((ui.available_height() - readout_h) / specs.len() as f32 - 4.0).max(70.0);
    let group = egui::Id::unique("review_time");
    let tol = MARKER_PX * (t1 - t0) / width_px as f64;
    let in_view: Vec<usize> = (0..r.commands.len())
        .filter(|&i| (t0..=t1).contains(&r.commands[i].device_s))
        .collect();
    app.review.last_points.clear();
    let mut hover_t = None;
    let mut clicked_t = None;
    let n = specs.len();
    for (k, (title, unit, traces)) in specs.iter().enumerate() {
        let mut lines = Vec::new();
        for tr in traces {
            let pts = crate::store::decimate::decimate(&r.store, tr.id.0, &cols);
            app.review.last_points.push((tr.name.clone(), pts.len()));
            lines.push(Line::new(tr.name.clone(), pts).color(tr.color));
        }
        let cursor = app.review.cursor_s;
        let resp = Plot::new(("review", k))
            .height(h)
            .legend(Legend::default())
            .link_axis(group, [true, false])
            .link_cursor(group, [true, false])
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .allow_boxed_zoom(false)
            .y_axis_label(format!("{title} ({unit})"))
            .x_axis_label(if k + 1 == n { "device time (s)" } else { "" })
            .show(ui, |p| {
                p.set_plot_bounds_x(t0..=t1);
                p.set_auto_bounds([false, true]);
                for l in lines {
                    p.line(l);
                }
                for &i in &in_view {
                    let c = &r.commands[i];
                    p.vline(
                        VLine::new(format!("command {i}"), c.device_s)
                            .color(command_color(&c.outcome)),
                    );
                }
                if let Some(c) = cursor {
                    p.vline(VLine::new("cursor", c).color(Color32::WHITE));
                }
                p.pointer_coordinate().map(|c| c.x)
            });
        if let Some(x) = resp.inner {
            hover_t = Some(x);
            if resp.response.clicked() {
                clicked_t = Some(x);
            }
        }
        let near = resp.inner.and_then(|x| r.command_near(x, tol));
        if let Some(i) = near {
            let c = &r.commands[i];
            resp.response.on_hover_ui_at_pointer(|ui| {
                ui.label(format!("{:.3} s: {}", c.device_s, c.text));
                ui.label(c.outcome.describe());
            });
        }
    }
    app.review.hovered_command = hover_t.and_then(|x| r.command_near(x, tol));
    if let Some(x) = clicked_t {
        match r.command_near(x, tol) {
            Some(i) => app.review.jump_to_command(i),
            None => app.review.set_cursor(x),
        }
    }
    readout(app, ui, r);
}

/// Values and parameters at the cursor.
fn readout(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Review) {
    let Some(t) = app.review.cursor_s else { return };
    ui.horizontal_wrapped(|ui| {
        ui.monospace(format!("cursor t = {t:.3} s:"));
        for axis in app.review.axes_shown() {
            for k in [
                AxisSignal::SpeedDemand,
                AxisSignal::GyroRate,
                AxisSignal::TorqueCommand,
            ] {
                let id = SignalId::axis(axis, k);
                if let Some((_, v)) = r.store.sample_near(id.0, t).filter(|(_, v)| !v.is_nan()) {
                    let unit = id.info().map_or("", |i| i.unit);
                    ui.monospace(format!("{id} = {v:.5} {unit}"));
                }
            }
        }
    });
}

fn side_panel(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Arc<Review>) {
    exports(app, ui);
    ui.separator();
    parameters(app, ui, r);
    ui.separator();
    steps(app, ui, r);
    ui.separator();
    comparison(app, ui);
    ui.separator();
    sweeps(app, ui, r);
    ui.separator();
    commands(app, ui, r);
}

fn parameters(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Review) {
    let t = app.review.cursor_s.unwrap_or(0.0);
    let set = r.param_set_at(t);
    ui.strong(format!(
        "Parameters in force at {t:.3} s (set {} of {})",
        set + 1,
        r.param_sets.len()
    ));
    let start = &r.param_sets[0].params;
    let axes = app.review.axes_shown();
    egui::CollapsingHeader::new("parameters")
        .id_salt("review_params")
        .default_open(true)
        .show(ui, |ui| {
            egui::Grid::new("review_param_grid")
                .striped(true)
                .num_columns(2)
                .show(ui, |ui| {
                    for &(id, v) in r.parameters_at(t) {
                        if id.axis_of().is_some_and(|a| !axes.contains(&a)) {
                            continue;
                        }
                        ui.label(id.to_string());
                        let changed = start.iter().find(|p| p.0 == id).map(|p| p.1) != Some(v);
                        let text = RichText::new(format!("{v}"));
                        ui.label(if changed {
                            text.strong().color(Color32::from_rgb(240, 200, 80))
                        } else {
                            text
                        });
                        ui.end_row();
                    }
                });
        });
}

fn metric_cells(ui: &mut egui::Ui, rec: &Result<StepRecord, String>) {
    let cells = match rec {
        Ok(c) => crate::store::step_row::row(c),
        Err(e) => crate::store::step_row::failed_row(e),
    };
    for cell in cells {
        ui.label(cell);
    }
}

fn steps(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Review) {
    ui.strong(format!("Speed steps ({})", r.steps.len()));
    if r.steps.is_empty() {
        ui.weak(
            "No speed step in this session (a demand change or a step generator in speed mode).",
        );
        return;
    }
    let mut jump = None;
    egui::Grid::new("review_steps")
        .striped(true)
        .num_columns(8)
        .show(ui, |ui| {
            let headers = ["", "step"]
                .into_iter()
                .chain(crate::store::step_row::HEADERS);
            for h in headers.chain([""]) {
                ui.strong(h);
            }
            ui.end_row();
            for (i, s) in r.steps.iter().enumerate() {
                if let Some(o) = app.review.overlay.get_mut(i) {
                    ui.checkbox(o, "");
                } else {
                    ui.label("");
                }
                ui.label(format!(
                    "{:.2} s: {} (set {})",
                    s.commanded_s,
                    s.label,
                    s.param_set + 1
                ));
                metric_cells(ui, &s.record);
                if ui.small_button("go to").clicked() {
                    jump = Some(s.command);
                }
                ui.end_row();
            }
        });
    if let Some(i) = jump {
        app.review.jump_to_command(i);
    }
    Plot::new("review_step_overlay")
        .height(200.0)
        .legend(Legend::default())
        .x_axis_label("time from the step (s)")
        .y_axis_label("gyro rate (rad/s)")
        .show(ui, |p| {
            for (i, s) in r.steps.iter().enumerate() {
                if !app.review.overlay.get(i).copied().unwrap_or(false) {
                    continue;
                }
                if let Ok(c) = &s.record {
                    let pts: Vec<[f64; 2]> =
                        c.t.iter().zip(&c.response).map(|(&t, &y)| [t, y]).collect();
                    p.line(Line::new(
                        format!("{:.2} s {}", s.commanded_s, s.label),
                        pts,
                    ));
                }
            }
        });
}

/// The groups a comparison side can take: (label, review side, group).
fn choices(app: &Cx<'_>) -> Vec<(String, Side, usize)> {
    let mut out = Vec::new();
    for side in [Side::This, Side::Other] {
        if let Some(r) = app.review.side(side) {
            for (k, g) in compare::step_groups(r).iter().enumerate() {
                out.push((format!("{}: {}", r.name(), g.label), side, k));
            }
        }
    }
    out
}

fn comparison(app: &mut Cx<'_>, ui: &mut egui::Ui) {
    ui.strong("Compare steps");
    ui.horizontal(|ui| {
        let l = ui.label("with session:");
        ui.text_edit_singleline(&mut app.review.other_text)
            .labelled_by(l.id);
        if ui.button("Open").clicked() && !app.review.other_text.trim().is_empty() {
            let dir = PathBuf::from(app.review.other_text.trim());
            app.review.open_other(dir);
        }
        if app.review.load_other.is_some() {
            ui.spinner();
        }
    });
    let options = choices(app);
    if options.len() < 2 {
        ui.weak("Two groups of steps are needed: two parameter sets in this session, or a second session.");
        return;
    }
    for (k, name) in ["A", "B"].iter().enumerate() {
        let cur = app.review.compare[k];
        let text = options
            .iter()
            .find(|o| (o.1, o.2) == cur)
            .map_or("choose…".to_string(), |o| o.0.clone());
        ui.horizontal(|ui| {
            let l = ui.label(format!("{name}:"));
            egui::ComboBox::from_id_salt(("review_compare", k))
                .selected_text(text)
                .width(420.0)
                .show_ui(ui, |ui| {
                    for o in &options {
                        if ui.selectable_label((o.1, o.2) == cur, &o.0).clicked() {
                            app.review.compare[k] = (o.1, o.2);
                        }
                    }
                })
                .response
                .labelled_by(l.id);
        });
    }
    let pick = |k: usize| -> Option<(Arc<Review>, StepGroup)> {
        let (side, g) = app.review.compare[k];
        let r = app.review.side(side)?.clone();
        let group = compare::step_groups(&r).get(g)?.clone();
        Some((r, group))
    };
    let (Some((ra, ga)), Some((rb, gb))) = (pick(0), pick(1)) else {
        return;
    };
    let (sa, sb) = (
        compare::group_summary(&ra, &ga),
        compare::group_summary(&rb, &gb),
    );
    egui::Grid::new("review_compare_grid")
        .striped(true)
        .num_columns(3)
        .show(ui, |ui| {
            ui.strong("");
            ui.strong("A");
            ui.strong("B");
            ui.end_row();
            let rows: [(&str, SummaryCell); 6] = [
                ("steps measured", |s| s.steps.to_string()),
                ("rise 10–90 %", |s| crate::store::step_row::ms(s.rise_s)),
                ("overshoot", |s| {
                    crate::store::step_row::overshoot(s.overshoot_pct)
                }),
                ("settling 2 %", |s| crate::store::step_row::ms(s.settling_s)),
                ("|ss error|", |s| {
                    s.steady_state_error
                        .map_or("—".into(), |e| format!("{e:.4} rad/s"))
                }),
                ("ITSE", |s| {
                    s.itse.map_or("—".into(), |e| format!("{e:.3e}"))
                }),
            ];
            for (name, f) in rows {
                ui.label(name);
                ui.label(f(&sa));
                ui.label(f(&sb));
                ui.end_row();
            }
            for (id, a, b) in compare::param_diff(&ga.params, &gb.params) {
                ui.label(id.to_string());
                ui.label(a.map_or("—".into(), |v| v.to_string()));
                ui.label(b.map_or("—".into(), |v| v.to_string()));
                ui.end_row();
            }
        });
    Plot::new("review_compare_plot")
        .height(200.0)
        .legend(Legend::default())
        .x_axis_label("time from the step (s)")
        .y_axis_label("gyro rate (rad/s)")
        .show(ui, |p| {
            for (tag, r, g, color) in [
                ("A", &ra, &ga, Color32::from_rgb(80, 160, 255)),
                ("B", &rb, &gb, Color32::from_rgb(255, 140, 60)),
            ] {
                for &i in &g.steps {
                    if let Some(Ok(c)) = r.steps.get(i).map(|s| &s.record) {
                        let pts: Vec<[f64; 2]> =
                            c.t.iter().zip(&c.response).map(|(&t, &y)| [t, y]).collect();
                        p.line(Line::new(tag, pts).color(color));
                    }
                }
            }
        });
}

fn sweeps(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Review) {
    ui.strong(format!("Sweeps ({})", r.sweeps.len()));
    for remark in &r.sweep_remarks {
        ui.weak(remark);
    }
    let mut open = None;
    for (i, s) in r.sweeps.iter().enumerate() {
        ui.horizontal_wrapped(|ui| {
            let at = s
                .start_s
                .map_or("not seen running".into(), |t| format!("{t:.2} s"));
            ui.label(format!(
                "{} {} at {at}, {}",
                s.axis,
                s.title,
                s.end.describe()
            ));
            match &s.frf {
                Ok(p) if !p.is_empty() => {
                    ui.label(format!("FRF: {} frequencies", p.len()));
                    if ui.button("Open in identification").clicked() {
                        open = Some(i);
                    }
                }
                Ok(_) => {
                    ui.weak("no frequency complete");
                }
                Err(e) => {
                    ui.colored_label(Color32::from_rgb(235, 90, 80), e);
                }
            }
        });
    }
    if let Some(i) = open
        && let Some(s) = r.sweeps.get(i)
        && let Ok(points) = &s.frf
    {
        let origin = format!("the {} {} of {}", s.axis, s.title, r.name());
        app.log.push(
            LogKind::Info,
            format!("FRF of {origin} opened in the identification workspace"),
        );
        app.requests.push(ReviewRequest::Identify {
            axis: s.axis,
            points: points.clone(),
            origin,
        });
    }
}

fn commands(app: &mut Cx<'_>, ui: &mut egui::Ui, r: &Review) {
    let mut jump = None;
    egui::CollapsingHeader::new(format!("Command log ({})", r.commands.len()))
        .id_salt("review_commands")
        .show(ui, |ui| {
            egui::Grid::new("review_command_grid")
                .striped(true)
                .num_columns(3)
                .show(ui, |ui| {
                    for (i, c) in r.commands.iter().enumerate() {
                        if ui.small_button(format!("{:.3} s", c.device_s)).clicked() {
                            jump = Some(i);
                        }
                        ui.label(&c.text);
                        ui.colored_label(command_color(&c.outcome), c.outcome.describe());
                        ui.end_row();
                    }
                });
        });
    if let Some(i) = jump {
        app.review.jump_to_command(i);
    }
}

fn exports(app: &mut Cx<'_>, ui: &mut egui::Ui) {
    ui.strong("Export");
    let u = &mut app.review;
    ui.horizontal(|ui| {
        let l = ui.label("to folder:");
        let mut text = u.export_dir.display().to_string();
        if ui
            .text_edit_singleline(&mut text)
            .labelled_by(l.id)
            .changed()
        {
            u.export_dir = PathBuf::from(text);
        }
    });
    let busy = u.write.is_some();
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!busy, egui::Button::new("Export span as CSV"))
            .on_hover_text(
                "the frames of the span, row for row as `gimbal-bench export` writes them",
            )
            .clicked()
        {
            u.export_csv();
        }
        let specs = plot_specs(&u.axes_shown(), &[]);
        let l = ui.label("plot:");
        let k = u.export_plot.min(specs.len().saturating_sub(1));
        egui::ComboBox::from_id_salt("review_export_plot")
            .selected_text(specs.get(k).map_or(String::new(), |s| s.0.clone()))
            .show_ui(ui, |ui| {
                for (i, s) in specs.iter().enumerate() {
                    ui.selectable_value(&mut u.export_plot, i, &s.0);
                }
            })
            .response
            .labelled_by(l.id);
        if ui
            .add_enabled(!busy, egui::Button::new("Export plot as PNG and SVG"))
            .clicked()
        {
            u.export_figure(k);
        }
        if busy {
            ui.spinner();
        }
    });
    match &u.last_export {
        Some(Ok(m)) => {
            ui.weak(m);
        }
        Some(Err(e)) => {
            ui.colored_label(Color32::from_rgb(235, 90, 80), e);
        }
        None => {}
    }
}
