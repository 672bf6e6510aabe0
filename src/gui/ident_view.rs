//! The identification workspace drawn (the Bode tab's first view): the measured FRF as points
//! (those of low coherence marked) with its coherence in a plot of its own, the model in use
//! and the fitted model overlaid, the residuals (dB and degrees) below, the bi-quads as zero
//! (circle) and pole (cross) markers that the mouse drags along frequency, and beside the plots the
//! controls: Open FRF…, Identify, the bi-quad pairs (editable, add, remove, automatic), the
//! fit's report, Save model… and Use this model.
//!
//! It takes a narrow context: the workspace it edits, the models in use it reads, and the log
//! it writes; everything else it wants goes back to the app as a request.

use eframe::egui;

use super::freq_axis::frequency_axis;
use super::frf_curves::{Curve, Residual, measured_db_at};
use super::ident_workspace::{IdentRequest, IdentWorkspace, Marker};
use super::log::{Log, LogKind};
use super::model_in_use::{ModelsInUse, show_row};
use crate::link::Axis;
use egui::{Color32, RichText};
use egui_plot::{Legend, Line, LineStyle, MarkerShape, Plot, PlotPoint, Points};

/// Coherence below which a measured point is drawn as doubtful.
const LOW_COHERENCE: f64 = 0.9;
/// How near (screen points) a press must be to a marker to grab it.
const GRAB_PX: f32 = 12.0;

const MEASURED: Color32 = Color32::from_rgb(110, 160, 230);
const DOUBTFUL: Color32 = Color32::from_rgb(230, 150, 60);
const FITTED: Color32 = Color32::from_rgb(90, 200, 110);
const IN_USE: Color32 = Color32::from_rgb(170, 170, 170);
const ZERO: Color32 = Color32::from_rgb(240, 200, 80);
const POLE: Color32 = Color32::from_rgb(240, 90, 90);

/// What the workspace view reads and writes.
pub struct IdentContext<'a> {
    pub ws: &'a mut IdentWorkspace,
    pub models: &'a ModelsInUse,
    pub log: &'a mut Log,
}

/// Draws the workspace.
pub fn show(cx: IdentContext<'_>, ui: &mut egui::Ui) {
    let IdentContext { ws, models, log } = cx;
    ws.repaint.attach(ui.ctx());
    egui::Panel::right("ident_controls")
        .resizable(true)
        .default_size(390.0)
        .min_size(330.0)
        .show(ui, |ui| {
            egui::ScrollArea::vertical()
                .auto_shrink([false, false])
                .show(ui, |ui| controls(ws, models, log, ui));
        });
    egui::CentralPanel::default().show(ui, |ui| plots(ws, models, ui));
}

/// The column of controls and the report.
fn controls(ws: &mut IdentWorkspace, models: &ModelsInUse, log: &mut Log, ui: &mut egui::Ui) {
    ui.heading("Identification");
    let frf_axis = ws.frf.as_ref().map(|f| f.axis);
    match &ws.frf {
        Some(f) => {
            let (lo, hi) = (
                f.points.first().map_or(0.0, |p| p.f_hz),
                f.points.last().map_or(0.0, |p| p.f_hz),
            );
            ui.label(format!(
                "FRF: {} — {}, {} points, {}–{} Hz",
                f.origin,
                f.axis,
                f.points.len(),
                lo,
                hi
            ));
        }
        None => {
            ui.weak("No FRF yet: run a sweep (side panel, Sweep) or open one from a file.");
        }
    }
    // The axis an FRF file is of (a file does not say); a sweep's is known.
    let mut file_axis = ws.file_axis.or(frf_axis).unwrap_or(Axis::Traverse);
    ui.horizontal(|ui| {
        if ui
            .button("Open FRF…")
            .on_hover_text("The JSON of `gimbal-bench sim --json` for a sweep, or a CSV f_hz,mag_db,phase_deg[,coherence]")
            .clicked()
        {
            ws.open_frf_dialog(file_axis);
        }
        ui.label("of axis");
        let before = file_axis;
        ui.selectable_value(&mut file_axis, Axis::Traverse, "traverse");
        ui.selectable_value(&mut file_axis, Axis::Elevation, "elevation");
        if file_axis != before {
            ws.file_axis = Some(file_axis);
            // An FRF file shown is re-assigned to the axis chosen (its fit no longer holds); a
            // sweep's axis is known and stays.
            if let Some(f) = ws.frf.take_if(|f| f.from_file) {
                ws.set_frf(file_axis, f.points, f.origin);
                if let Some(g) = &mut ws.frf {
                    g.from_file = true;
                }
                log.push(
                    LogKind::Info,
                    format!("the FRF shown is taken as of the {file_axis} axis"),
                );
            }
        }
    });
    let axis = ws.frf.as_ref().map_or(file_axis, |f| f.axis);
    let base = models.get(axis);
    if let Some(r) = show_row(ui, axis, base) {
        ws.requests.push(IdentRequest::Model(r));
    }
    ui.add_space(4.0);
    ui.horizontal(|ui| {
        let can = ws.frf.is_some() && !ws.is_running();
        if ui
            .add_enabled(can, egui::Button::new(RichText::new("Identify").strong()))
            .on_hover_text(format!(
                "Fit J, the delay and the bi-quads to the FRF shown (ident::identify), everything else from {}",
                base.name
            ))
            .clicked()
        {
            match ws.start_identify(base) {
                Ok(()) => log.push(
                    LogKind::Info,
                    format!(
                        "identifying the {axis} FRF on {} ({})",
                        base.name,
                        if ws.manual {
                            format!("{} bi-quads from the pairs given", ws.pairs.len())
                        } else {
                            "bi-quads detected, count by BIC".to_string()
                        }
                    ),
                ),
                Err(e) => {
                    log.push(LogKind::Error, format!("not identified: {e}"));
                    ws.error = Some(e);
                }
            }
        }
        if let Some(s) = ws.running_s() {
            ui.spinner();
            ui.label(format!("identifying… {s:.1} s"));
        }
    });
    if let Some(e) = &ws.error {
        ui.colored_label(Color32::from_rgb(235, 90, 80), e);
    }
    ui.separator();
    report(ws, models, log, ui);
    ui.separator();
    pairs_editor(ws, ui);
    ui.separator();
    details(ws, ui);
}

/// The starting bi-quads of the next fit: one row per pair, add, remove, automatic.
fn pairs_editor(ws: &mut IdentWorkspace, ui: &mut egui::Ui) {
    ui.strong("Bi-quads for the next fit");
    if ws.manual {
        ui.label(format!(
            "from these {} pairs (count fixed): drag the zero (circle) and pole (cross) markers along the magnitude plot, or type",
            ws.pairs.len()
        ));
    } else {
        ui.label("automatic: detected from the FRF's peaks and dips, count by BIC");
    }
    let mut remove = None;
    let mut edited = false;
    let h = ui.spacing().interact_size.y;
    egui::Grid::new("ident_pairs")
        .num_columns(4)
        .spacing([8.0, 4.0])
        .show(ui, |ui| {
            if !ws.pairs.is_empty() {
                ui.label("");
                ui.weak("zero (Hz)");
                ui.weak("pole (Hz)");
                ui.label("");
                ui.end_row();
            }
            for (i, p) in ws.pairs.iter_mut().enumerate() {
                ui.label(format!("{}", i + 1));
                // Sized: a grid cell offers only last frame's column width.
                let z = ui.add_sized(
                    [80.0, h],
                    egui::TextEdit::singleline(&mut p.zero).id_salt(("zero", i)),
                );
                // Sized: a grid cell offers only last frame's column width.
                let q = ui.add_sized(
                    [80.0, h],
                    egui::TextEdit::singleline(&mut p.pole).id_salt(("pole", i)),
                );
                edited |= z.changed() || q.changed();
                if ui
                    .small_button("remove")
                    .on_hover_text(format!("remove bi-quad {}", i + 1))
                    .clicked()
                {
                    remove = Some(i);
                }
                ui.end_row();
            }
        });
    if edited {
        ws.manual = true;
    }
    if let Some(i) = remove {
        ws.remove_pair(i);
    }
    for (i, p) in ws.pairs.iter().enumerate() {
        if let Err(e) = p.parse(i) {
            ui.colored_label(Color32::from_rgb(235, 90, 80), e);
        }
    }
    ui.horizontal(|ui| {
        if ui
            .add_enabled(
                ws.pairs.len() < crate::plant::MAX_BIQUADS,
                egui::Button::new("Add bi-quad"),
            )
            .on_hover_text("A pair where the fit misses most (or mid-band); at most four")
            .clicked()
        {
            ws.add_pair();
        }
        if ui
            .add_enabled(ws.manual, egui::Button::new("Automatic"))
            .on_hover_text("Detect the pairs from the FRF and choose their count by BIC")
            .clicked()
        {
            ws.automatic();
        }
    });
}

/// The fit's summary: its name, Save model… and Use this model (with the overwrite question),
/// the residual, the bi-quad count, J and the delay with their standard errors.
fn report(ws: &mut IdentWorkspace, models: &ModelsInUse, log: &mut Log, ui: &mut egui::Ui) {
    let Some(fit) = &ws.fit else {
        ui.weak("No fit yet: Identify fits the FRF shown.");
        return;
    };
    let r = &fit.fit.report;
    ui.strong(format!("Fit: {}", fit.name));
    ui.label(format!(
        "on {} from {} ({} points, {:.1}–{:.1} Hz, {:.2} s)",
        fit.base_name, fit.origin, r.points, r.band_hz.0, r.band_hz.1, fit.wall_s
    ));
    let in_use = models.get(fit.axis).revision == fit.revision;
    let mut use_it = false;
    let mut save = false;
    ui.horizontal(|ui| {
        if ui
            .button("Save model…")
            .on_hover_text("Write the identified model file (an existing file is replaced only if you confirm)")
            .clicked()
        {
            save = true;
        }
        if ui
            .add_enabled(!in_use, egui::Button::new("Use this model"))
            .on_hover_text("Make it the model in use of the axis: the loop check, the loop Bode and, on the simulator, the simulated gimbal")
            .on_disabled_hover_text("It is the model in use")
            .clicked()
        {
            use_it = true;
        }
        if in_use {
            ui.label(
                RichText::new(format!("in use for the {} axis", fit.axis))
                    .color(Color32::from_rgb(90, 190, 110)),
            );
        }
    });
    if let Some(p) = &ws.confirm_overwrite {
        let mut answer = None;
        ui.group(|ui| {
            ui.colored_label(
                Color32::from_rgb(230, 150, 60),
                format!("{} exists. Replace it?", p.display()),
            );
            ui.horizontal(|ui| {
                if ui.button("Replace").clicked() {
                    answer = Some(true);
                }
                if ui.button("Keep the file").clicked() {
                    answer = Some(false);
                }
            });
        });
        if let Some(a) = answer {
            ws.answer_overwrite(a, log);
        }
    }
    let Some(fit) = &ws.fit else { return };
    let r = &fit.fit.report;
    ui.label(format!(
        "residual: rms {:.3} dB / {:.2}°, worst {:.3} dB / {:.2}°",
        r.residual.rms_db, r.residual.rms_deg, r.residual.worst_db, r.residual.worst_deg
    ));
    ui.label(format!("bi-quads: {}", r.biquads));
    estimates_grid(ui, "ident_body", r.parameters.iter().take(2));
    if use_it {
        let m = Box::new(fit.as_model_in_use());
        ws.requests.push(IdentRequest::UseModel(m));
    }
    if save {
        ws.save_dialog();
    }
}

/// The fit's details: why this many bi-quads, and each bi-quad's numbers.
fn details(ws: &IdentWorkspace, ui: &mut egui::Ui) {
    let Some(fit) = &ws.fit else { return };
    let r = &fit.fit.report;
    egui::CollapsingHeader::new("Fit details")
        .default_open(true)
        .show(ui, |ui| {
            ui.label(RichText::new(&r.biquads_reason).small());
            estimates_grid(ui, "ident_biquads", r.parameters.iter().skip(2));
        });
}

/// Identified numbers, one a row: name, value, ± standard error (or why there is none).
fn estimates_grid<'p>(
    ui: &mut egui::Ui,
    id: &str,
    params: impl Iterator<Item = &'p crate::ident::fit::Estimate>,
) {
    egui::Grid::new(id)
        .num_columns(3)
        .striped(true)
        .spacing([10.0, 2.0])
        .show(ui, |ui| {
            for p in params {
                let (name, value, se) = shown_estimate(p);
                ui.monospace(name);
                ui.monospace(value);
                ui.monospace(se);
                ui.end_row();
            }
        });
}

/// One identified number as (name, value, ± standard error or why there is none), in the
/// units a user reads: ms for the delay.
pub fn shown_estimate(p: &crate::ident::fit::Estimate) -> (String, String, String) {
    let (scale, unit) = match p.name.as_str() {
        "delay_s" => (1e3, "ms"),
        _ => (1.0, p.unit),
    };
    let name = match p.name.as_str() {
        "inertia_kg_m2" => "J".to_string(),
        "delay_s" => "delay".to_string(),
        // biquads[0].zero_freq_hz → "bq 1 zero": numbered from 1, as the pairs are.
        n => match n
            .strip_prefix("biquads[")
            .and_then(|r| r.split_once("]."))
            .and_then(|(k, field)| Some((k.parse::<usize>().ok()?, field)))
        {
            Some((k, field)) => {
                let what = match field {
                    "zero_freq_hz" => "zero",
                    "pole_freq_hz" => "pole",
                    "zero_damping" => "ζ zero",
                    "pole_damping" => "ζ pole",
                    other => other,
                };
                format!("bq {} {what}", k + 1)
            }
            None => n.to_string(),
        },
    };
    let sig = |x: f64| format!("{:.5}", x * scale);
    let value = format!("{} {unit}", sig(p.value)).trim_end().to_string();
    let se = match (p.std_error, p.note) {
        (Some(s), _) => format!("± {:.2e}", s * scale),
        (None, Some(n)) => n.to_string(),
        (None, None) => String::new(),
    };
    (name, value, se)
}

/// The stacked plots: magnitude (with the markers), phase, residuals, coherence.
fn plots(ws: &mut IdentWorkspace, models: &ModelsInUse, ui: &mut egui::Ui) {
    let Some(frf) = ws.frf.clone() else {
        ui.weak("The measured FRF, its fit and residuals show here.");
        return;
    };
    let base = models.get(frf.axis);
    let base_curve = ws.base_curve(base).cloned().unwrap_or_default();
    let fit = ws.fit.as_ref().filter(|f| f.frf_revision == frf.revision);
    let fit_curve = fit.map(|f| f.curve.clone());
    let fit_name = fit.map(|f| f.name.clone()).unwrap_or_default();
    let residuals = fit.map(|f| f.residuals.clone()).unwrap_or_default();
    let pt = |f: f64, y: f64| [f.log10(), y];
    let (good, doubtful): (Vec<&crate::analysis::FrfPoint>, Vec<_>) = frf
        .points
        .iter()
        .partition(|p| p.coherence >= LOW_COHERENCE);
    let group = egui::Id::unique("ident_x");
    let avail = ui.available_height();
    let h_mag = (avail * 0.34).max(140.0);
    let h_ph = (avail * 0.24).max(100.0);
    let h_small = (avail * 0.12).max(60.0);
    let curve_line = |c: &Curve, name: String, phase: bool| {
        Line::new(
            name,
            c.f_hz
                .iter()
                .zip(if phase { &c.phase_deg } else { &c.mag_db })
                .map(|(&f, &y)| pt(f, y))
                .collect::<Vec<_>>(),
        )
    };
    // The measured points (doubtful ones apart), the model in use and the fit, in magnitude or
    // phase: what the two plots share.
    let measured_and_models = |p: &mut egui_plot::PlotUi<'_>, phase: bool| {
        let y = |q: &crate::analysis::FrfPoint| if phase { q.phase_deg } else { q.mag_db };
        p.points(
            Points::new(
                "measured",
                good.iter().map(|q| pt(q.f_hz, y(q))).collect::<Vec<_>>(),
            )
            .radius(1.8)
            .color(MEASURED),
        );
        if !doubtful.is_empty() {
            p.points(
                Points::new(
                    format!("measured, coherence < {LOW_COHERENCE}"),
                    doubtful
                        .iter()
                        .map(|q| pt(q.f_hz, y(q)))
                        .collect::<Vec<_>>(),
                )
                .radius(2.2)
                .color(DOUBTFUL),
            );
        }
        p.line(
            curve_line(&base_curve, format!("in use: {}", base.name), phase)
                .color(IN_USE)
                .style(LineStyle::dashed_loose()),
        );
        if let Some(c) = &fit_curve {
            p.line(curve_line(c, format!("fit: {fit_name}"), phase).color(FITTED));
        }
    };
    // Markers of the starting pairs, on the measured magnitude.
    let markers: Vec<(usize, Marker, f64, f64)> = ws
        .pairs
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.parse(i).ok().map(|(z, q)| (i, z, q)))
        .flat_map(|(i, z, q)| {
            [
                (i, Marker::Zero, z, measured_db_at(&frf.points, z)),
                (i, Marker::Pole, q, measured_db_at(&frf.points, q)),
            ]
        })
        .collect();
    // Panning is off while the pointer is on a marker (a press there grabs it).
    let hover = ui.input(|i| i.pointer.hover_pos());
    let on_marker = hover.is_some_and(|h| {
        ws.marker_screen
            .iter()
            .any(|(_, _, s)| s.distance(h) <= GRAB_PX)
    });
    let allow_pan = !on_marker && ws.dragging.is_none();
    let title_mag = format!(
        "{} axis, torque command to gyro rate: measured (points), in use: {} (dashed){}",
        frf.axis,
        base.name,
        if fit.is_some() {
            format!(", fit: {fit_name} (solid)")
        } else {
            String::new()
        }
    );
    ui.label(RichText::new(title_mag).small());
    let dragging = ws.dragging;
    // The mouse, read here (not through egui's drag decision, which a plot also uses to pan):
    // a primary press on a marker grabs it, the held button moves it, the release lets go.
    let (pressed_at, held, released, pointer) = ui.input(|i| {
        (
            i.pointer
                .primary_pressed()
                .then(|| i.pointer.press_origin())
                .flatten(),
            i.pointer.primary_down(),
            i.pointer.primary_released(),
            i.pointer.latest_pos(),
        )
    });
    let resp = frequency_axis(Plot::new("ident_mag"), None, "dB")
        .height(h_mag)
        .legend(Legend::default())
        .link_axis(group, [true, false])
        .link_cursor(group, [true, false])
        .allow_drag(allow_pan)
        .y_axis_label("magnitude (dB)")
        .show(ui, |p| {
            measured_and_models(p, false);
            let mut screen = Vec::new();
            for &(i, which, f, db) in &markers {
                let at = PlotPoint::new(f.log10(), db);
                screen.push((i, which, p.screen_from_plot(at)));
                let held = dragging == Some((i, which));
                let (shape, color, name) = match which {
                    Marker::Zero => (MarkerShape::Circle, ZERO, "bi-quad zero (drag)"),
                    Marker::Pole => (MarkerShape::Cross, POLE, "bi-quad pole (drag)"),
                };
                p.points(
                    Points::new(name, vec![[at.x, at.y]])
                        .shape(shape)
                        .filled(false)
                        .radius(if held { 9.0 } else { 7.0 })
                        .color(color),
                );
            }
            // Dragging a marker: grab on a press near it, follow the pointer's frequency.
            let inside = p.response().contains_pointer();
            let grab = pressed_at.filter(|_| inside).and_then(|o| {
                screen
                    .iter()
                    .map(|(i, w, s)| (s.distance(o), *i, *w))
                    .filter(|(d, _, _)| *d <= GRAB_PX)
                    .min_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(_, i, w)| (i, w))
            });
            let to = pointer.map(|pos| 10f64.powf(p.plot_from_screen(pos).x));
            (screen, grab, to)
        });
    let (screen, grab, to) = resp.inner;
    ws.marker_screen = screen;
    if let Some(g) = grab {
        ws.dragging = Some(g);
    }
    if let Some((i, which)) = ws.dragging {
        // Moved only once the pointer has left the press (a click on a marker changes nothing).
        let moved = pointer
            .zip(ui.input(|i| i.pointer.press_origin()))
            .is_some_and(|(p, o)| p.distance(o) > 2.0);
        if let Some(f) = to.filter(|_| moved && (held || released)) {
            ws.move_marker(i, which, f);
        }
        if released || !held {
            ws.dragging = None;
        }
    }
    if ws.dragging.is_some() {
        ui.ctx().request_repaint();
    }
    frequency_axis(Plot::new("ident_phase"), None, "°")
        .height(h_ph)
        .link_axis(group, [true, false])
        .link_cursor(group, [true, false])
        .y_axis_label("phase (°)")
        .show(ui, |p| measured_and_models(p, true));
    for (id, label, unit, pick) in [
        (
            "ident_res_db",
            "residual (dB)",
            "dB",
            (|r: &Residual| r.db) as fn(&_) -> f64,
        ),
        ("ident_res_deg", "residual (°)", "°", |r| r.deg),
    ] {
        frequency_axis(Plot::new(id), None, unit)
            .height(h_small)
            .link_axis(group, [true, false])
            .link_cursor(group, [true, false])
            .y_axis_label(label)
            .include_y(0.0)
            .show(ui, |p| {
                if !residuals.is_empty() {
                    p.points(
                        Points::new(
                            format!("fit − measured, {label}"),
                            residuals
                                .iter()
                                .map(|r| pt(r.f_hz, pick(r)))
                                .collect::<Vec<_>>(),
                        )
                        .radius(1.6)
                        .color(FITTED),
                    );
                }
            });
    }
    frequency_axis(Plot::new("ident_coherence"), Some("frequency (Hz)"), "")
        .height(h_small)
        .link_axis(group, [true, false])
        .link_cursor(group, [true, false])
        .y_axis_label("coherence")
        .include_y(1.0)
        .show(ui, |p| {
            p.points(
                Points::new(
                    "coherence",
                    frf.points
                        .iter()
                        .map(|q| pt(q.f_hz, q.coherence))
                        .collect::<Vec<_>>(),
                )
                .radius(1.6)
                .color(MEASURED),
            );
        });
}
