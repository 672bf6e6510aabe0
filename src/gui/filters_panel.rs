//! The Filters tab: one axis's loop shaping — the chain of up to four filters (notch,
//! low-pass, lead-lag) between the speed controller and the torque saturation, and the
//! disturbance observer — edited, checked and applied.
//!
//! Every figure is of the controller typed in the Controller tab on the axis's model in use
//! (named in the tab): each filter's Bode, the loop's Bode with and without the chain
//! (`sim::loop_check::loop_bode_shaped` / `loop_bode`) and the closed-loop check
//! (`check_speed_loop_shaped`), shown before anything is applied. Auto-notch lists the
//! proposals of `sim::auto_notch` to accept (they join the chain, to edit) or drop. Apply
//! sends the whole shaping through the client API (`Client::submit_shaping`: checked on the
//! host, then `SetShaping` over the link); the ACK's applied values are shown. An invalid field
//! gives one message naming it and what is allowed, and disables Apply; so does a replay.

use eframe::egui;

use super::controller::ControllerUi;
use super::freq_axis::{frequency_axis, log_space};
use super::job::{Latest, Repaint};
use super::loop_bode::{check_text, verdict_word};
use super::model_in_use::{ModelInUse, ModelRequest, show_row};
use crate::control::FopidParams;
use crate::link::Axis;
use crate::shaping::{FilterChain, FilterSpec, MAX_FILTERS, ObserverSpec, Shaping};
use crate::sim::auto_notch::{NotchProposal, auto_notch};
use crate::sim::axis::TS;
use crate::sim::loop_check::{
    LoopCheck, LoopPoint, Verdict, check_speed_loop_shaped, loop_bode, loop_bode_shaped,
};
use egui::{Color32, RichText};
use egui_plot::{HLine, Legend, Line, LineStyle, Plot};

/// The plots' band, as the loop's Bode plot of the Bode tab.
const BAND_HZ: (f64, f64) = (0.05, 490.0);
const POINTS: usize = 400;

const ERROR: Color32 = Color32::from_rgb(235, 90, 80);
const OK: Color32 = Color32::from_rgb(90, 190, 110);
const WITHOUT: Color32 = Color32::from_rgb(150, 150, 150);
const WITH: Color32 = Color32::from_rgb(110, 160, 230);
const SENS: Color32 = Color32::from_rgb(230, 150, 60);
const FILTER_COLORS: [Color32; MAX_FILTERS] = [
    Color32::from_rgb(200, 120, 220),
    Color32::from_rgb(90, 200, 170),
    Color32::from_rgb(230, 200, 80),
    Color32::from_rgb(240, 120, 120),
];

/// The kinds a row can be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FilterKind {
    Notch,
    LowPass1,
    LowPass2,
    LeadLag,
}

impl FilterKind {
    pub const ALL: [FilterKind; 4] = [
        FilterKind::Notch,
        FilterKind::LowPass1,
        FilterKind::LowPass2,
        FilterKind::LeadLag,
    ];

    /// The name the text form (`sim --filters`) uses.
    pub fn name(self) -> &'static str {
        match self {
            FilterKind::Notch => "notch",
            FilterKind::LowPass1 => "lowpass1",
            FilterKind::LowPass2 => "lowpass2",
            FilterKind::LeadLag => "leadlag",
        }
    }

    /// The fields the row edits: (label, unit).
    pub fn fields(self) -> &'static [(&'static str, &'static str)] {
        match self {
            FilterKind::Notch => &[("f", "Hz"), ("width", "Hz"), ("depth", "dB")],
            FilterKind::LowPass1 => &[("f", "Hz")],
            FilterKind::LowPass2 => &[("f", "Hz"), ("zeta", "")],
            FilterKind::LeadLag => &[("zero", "Hz"), ("pole", "Hz")],
        }
    }

    /// A sensible new filter of this kind (as texts).
    fn defaults(self) -> [String; 3] {
        let t = |a: &str, b: &str, c: &str| [a.to_string(), b.to_string(), c.to_string()];
        match self {
            FilterKind::Notch => t("40", "8", "-20"),
            FilterKind::LowPass1 => t("150", "", ""),
            FilterKind::LowPass2 => t("150", "0.7071", ""),
            FilterKind::LeadLag => t("20", "60", ""),
        }
    }
}

/// One filter as typed.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterRow {
    pub kind: FilterKind,
    /// The texts of `kind.fields()`, in order (unused ones empty).
    pub texts: [String; 3],
}

impl FilterRow {
    /// A new filter of `kind` with default values.
    pub fn new(kind: FilterKind) -> Self {
        Self {
            kind,
            texts: kind.defaults(),
        }
    }

    /// The row that edits `spec` (a notch by its centre, width and depth).
    pub fn from_spec(spec: &FilterSpec) -> Self {
        let s = |v: f64| format!("{}", round_sig(v));
        match *spec {
            FilterSpec::Notch {
                f_hz,
                zeta_zero,
                zeta_pole,
            } => {
                // FilterSpec::notch's inverse; a zero ζz (infinitely deep) shows as −80 dB.
                let depth = (20.0 * (zeta_zero / zeta_pole).log10()).max(-80.0);
                Self {
                    kind: FilterKind::Notch,
                    texts: [s(f_hz), s(2.0 * zeta_pole * f_hz), s(depth)],
                }
            }
            FilterSpec::LowPass1 { f_hz } => Self {
                kind: FilterKind::LowPass1,
                texts: [s(f_hz), String::new(), String::new()],
            },
            FilterSpec::LowPass2 { f_hz, zeta } => Self {
                kind: FilterKind::LowPass2,
                texts: [s(f_hz), s(zeta), String::new()],
            },
            FilterSpec::LeadLag { zero_hz, pole_hz } => Self {
                kind: FilterKind::LeadLag,
                texts: [s(zero_hz), s(pole_hz), String::new()],
            },
        }
    }

    /// The filter the texts describe, checked at the servo unit's 1 ms; the error names the
    /// filter's place, the field and what is allowed.
    pub fn spec(&self, index: usize) -> Result<FilterSpec, String> {
        let name = self.kind.name();
        let fields = self.kind.fields();
        let mut v = [0.0; 3];
        for (k, (label, _)) in fields.iter().enumerate() {
            v[k] = number(
                &format!("filter {} {name} {label}", index + 1),
                &self.texts[k],
            )?;
        }
        let spec = match self.kind {
            FilterKind::Notch => FilterSpec::notch(v[0], v[1], v[2]),
            FilterKind::LowPass1 => Ok(FilterSpec::LowPass1 { f_hz: v[0] }),
            FilterKind::LowPass2 => Ok(FilterSpec::LowPass2 {
                f_hz: v[0],
                zeta: v[1],
            }),
            FilterKind::LeadLag => Ok(FilterSpec::LeadLag {
                zero_hz: v[0],
                pole_hz: v[1],
            }),
        }
        .and_then(|s| s.validate(TS).map(|()| s));
        spec.map_err(|e| format!("filter {}: {e}", index + 1))
    }
}

/// The observer as typed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObserverFields {
    pub on: bool,
    pub cutoff: String,
    pub order: String,
    /// Prefilled from the model in use.
    pub inertia: String,
    pub delay_ms: String,
}

impl ObserverFields {
    /// J and the delay from `model` (what "From the model in use" does).
    pub fn fill_from(&mut self, model: &ModelInUse) {
        self.inertia = format!("{}", model.model.inertia_kg_m2);
        self.delay_ms = format!("{}", round_sig(model.model.delay_s * 1e3));
    }

    /// The observer the texts describe (`None` when switched off).
    pub fn spec(&self) -> Result<Option<ObserverSpec>, String> {
        if !self.on {
            return Ok(None);
        }
        let order = number("observer order", &self.order)?;
        if order.fract() != 0.0 || !(1.0..=3.0).contains(&order) {
            return Err(format!(
                "invalid observer order = {order}: allowed 1, 2 or 3"
            ));
        }
        let o = ObserverSpec {
            inertia_kg_m2: number("observer J (kg·m²)", &self.inertia)?,
            delay_s: number("observer delay (ms)", &self.delay_ms)? * 1e-3,
            order: order as u8,
            cutoff_hz: number("observer cutoff (Hz)", &self.cutoff)?,
        };
        o.validate(TS).map_err(|e| e.to_string())?;
        Ok(Some(o))
    }

    /// The fields that show `spec` (or the switch off, values kept).
    pub fn show_spec(&mut self, spec: Option<&ObserverSpec>) {
        match spec {
            Some(o) => {
                self.on = true;
                self.cutoff = format!("{}", round_sig(o.cutoff_hz));
                self.order = o.order.to_string();
                self.inertia = format!("{}", o.inertia_kg_m2);
                self.delay_ms = format!("{}", round_sig(o.delay_s * 1e3));
            }
            None => self.on = false,
        }
    }
}

/// What the figures are computed from: the controller's typed texts, the shaping (as its
/// debug text) and the model's revision.
type Key = (Vec<String>, String, u64);

/// The tab's figures, computed in the background ([`Latest`]) from a [`Key`].
#[derive(Debug, Default)]
struct Figures {
    /// The check with the chain.
    check: Option<Result<LoopCheck, String>>,
    /// The loop without and with the chain.
    without: Vec<LoopPoint>,
    with: Vec<LoopPoint>,
    /// Each filter's response (f, F) and the chain's.
    filters: Vec<Vec<(f64, num_complex::Complex64)>>,
    chain: Vec<(f64, num_complex::Complex64)>,
}

/// The Filters tab of one axis.
#[derive(Debug)]
pub struct FiltersUi {
    pub axis: Axis,
    pub rows: Vec<FilterRow>,
    pub observer: ObserverFields,
    /// The shaping the device acknowledged last (the ACK's applied values).
    pub acked: Option<Shaping>,
    /// The device's (or the client's) reason for refusing the last Apply.
    pub nack: Option<String>,
    /// The auto-notch proposals not yet accepted or dropped, or why there are none.
    pub proposals: Option<Result<Vec<NotchProposal>, String>>,
    /// Apply although the check is RED (ticked by the user, cleared by any change).
    pub confirm_red: bool,
    /// The editor was filled from the device (once per connection).
    pub loaded: bool,
    /// The figures last computed, and the computation of newer ones.
    figures: Latest<Key, Figures>,
    /// The key of what the fields describe now (the figures are current when theirs is it).
    key: Option<Key>,
    /// Where the figures' jobs ask for a frame (attached when shown).
    repaint: Repaint,
}

impl FiltersUi {
    /// An empty chain, observer off.
    pub fn new(axis: Axis) -> Self {
        Self {
            axis,
            rows: Vec::new(),
            observer: ObserverFields {
                cutoff: "30".into(),
                order: "2".into(),
                ..Default::default()
            },
            acked: None,
            nack: None,
            proposals: None,
            confirm_red: false,
            loaded: false,
            figures: Latest::default(),
            key: None,
            repaint: Repaint::default(),
        }
    }

    /// The shaping the fields describe; the error is one message naming the field.
    pub fn candidate(&self) -> Result<Shaping, String> {
        let filters = self
            .rows
            .iter()
            .enumerate()
            .map(|(i, r)| r.spec(i))
            .collect::<Result<Vec<_>, _>>()?;
        let s = Shaping {
            filters,
            observer: self.observer.spec()?,
        };
        s.validate(TS).map_err(|e| e.to_string())?;
        Ok(s)
    }

    /// Adds a filter of `kind` at the end (refused past [`MAX_FILTERS`]).
    pub fn add(&mut self, kind: FilterKind) -> bool {
        self.add_row(FilterRow::new(kind))
    }

    fn add_row(&mut self, row: FilterRow) -> bool {
        if self.rows.len() >= MAX_FILTERS {
            return false;
        }
        self.rows.push(row);
        self.confirm_red = false;
        true
    }

    /// Fills the editor with `shaping` (what the device holds).
    pub fn show_shaping(&mut self, shaping: &Shaping) {
        self.rows = shaping.filters.iter().map(FilterRow::from_spec).collect();
        self.observer.show_spec(shaping.observer.as_ref());
    }

    /// The device acknowledged `applied`.
    pub fn acknowledged(&mut self, applied: Shaping) {
        self.acked = Some(applied);
        self.nack = None;
    }

    /// Runs auto-notch for `controller` on `model`, on top of the typed chain.
    pub fn propose(&mut self, model: &ModelInUse, controller: Result<FopidParams, String>) {
        let r = controller.and_then(|c| {
            let base = self.candidate()?;
            auto_notch(&model.model, &c, &base)
                .map(|a| a.proposals)
                .map_err(|e| e.to_string())
        });
        self.proposals = Some(r);
    }

    /// Accepts proposal `k`: its notch joins the chain (to edit). False when the chain is full.
    pub fn accept(&mut self, k: usize) -> bool {
        let Some(Ok(list)) = &mut self.proposals else {
            return false;
        };
        if k >= list.len() || self.rows.len() >= MAX_FILTERS {
            return false;
        }
        let p = list.remove(k);
        self.add_row(FilterRow::from_spec(&p.notch))
    }

    /// Drops proposal `k`.
    pub fn drop_proposal(&mut self, k: usize) {
        if let Some(Ok(list)) = &mut self.proposals
            && k < list.len()
        {
            list.remove(k);
        }
    }

    /// The closed-loop check with the typed chain, computed now on the calling thread (what
    /// the tab shows once its background computation of the same fields arrives).
    pub fn loop_check(
        &self,
        controller: Result<FopidParams, String>,
        model: &ModelInUse,
    ) -> Result<LoopCheck, String> {
        check_of(&model.model, &controller, &self.candidate())
    }

    /// True while the figures shown are not of the fields as they are now (a computation of
    /// the new ones runs, or starts on the next frame).
    pub fn is_computing(&self) -> bool {
        self.key.as_ref().is_none_or(|k| self.figures.is_stale(k))
    }

    /// Takes in finished figures and starts computing those of the fields as they are now,
    /// unless current or already being computed; the last ones stay shown meanwhile.
    fn refresh(
        &mut self,
        controller_texts: Vec<String>,
        controller: Result<FopidParams, String>,
        model: &ModelInUse,
    ) {
        let shaping = self.candidate();
        let key = (controller_texts, format!("{shaping:?}"), model.revision);
        let plant = model.model.clone();
        self.figures.update(
            &key,
            &self.repaint,
            |e| Figures {
                check: Some(Err(e)),
                ..Figures::default()
            },
            move || figures(&plant, &controller, &shaping),
        );
        self.key = Some(key);
    }

    /// The closed-loop check of the figures shown (of the fields as they were when computed).
    fn shown_check(&self) -> Result<LoopCheck, String> {
        self.figures
            .value()
            .and_then(|f| f.check.clone())
            .unwrap_or_else(|| Err("being computed…".into()))
    }
}

/// The check with the chain, or why there is none.
fn check_of(
    plant: &crate::plant::AxisModel,
    controller: &Result<FopidParams, String>,
    shaping: &Result<Shaping, String>,
) -> Result<LoopCheck, String> {
    match (controller, shaping) {
        (Err(e), _) => Err(format!("the controller typed in the Controller tab: {e}")),
        // The field's message is shown once, above the check.
        (_, Err(_)) => Err("none until the field above is fixed".into()),
        (Ok(c), Ok(s)) => check_speed_loop_shaped(plant, c, s).map_err(|e| e.to_string()),
    }
}

/// Every figure of the tab (each filter's response, the chain's, the loop without and with it,
/// the check): what a background job computes.
fn figures(
    plant: &crate::plant::AxisModel,
    controller: &Result<FopidParams, String>,
    shaping: &Result<Shaping, String>,
) -> Figures {
    {
        let f = log_space(BAND_HZ.0, BAND_HZ.1, POINTS);
        let w = |f: f64| 2.0 * std::f64::consts::PI * f;
        let mut fig = Figures::default();
        if let Ok(s) = shaping {
            for spec in &s.filters {
                if let Ok(c) = FilterChain::new(std::slice::from_ref(spec), TS) {
                    fig.filters
                        .push(f.iter().map(|&f| (f, c.freq_response(w(f)))).collect());
                }
            }
            if let Ok(c) = FilterChain::new(&s.filters, TS) {
                fig.chain = f.iter().map(|&f| (f, c.freq_response(w(f)))).collect();
            }
        }
        if let (Ok(c), Ok(s)) = (controller, shaping) {
            fig.without = loop_bode(plant, c, &f).unwrap_or_default();
            fig.with = loop_bode_shaped(plant, c, s, &f).unwrap_or_default();
        }
        fig.check = Some(check_of(plant, controller, shaping));
        fig
    }
}

/// A field's text as a finite number; the error names the field.
fn number(name: &str, text: &str) -> Result<f64, String> {
    let t = text.trim();
    t.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("invalid {name} = \"{t}\": allowed a finite number"))
}

/// `v` rounded to 9 significant digits (for showing derived values such as a notch's width).
fn round_sig(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let d = 9 - 1 - v.abs().log10().floor() as i32;
    let m = 10f64.powi(d.clamp(-300, 300));
    (v * m).round() / m
}

/// A shaping in words (the applied values of an ACK, the log).
pub fn shaping_words(s: &Shaping) -> String {
    if s.is_none() {
        return "no filters, observer off".into();
    }
    let mut parts: Vec<String> = s
        .filters
        .iter()
        .map(|f| match *f {
            FilterSpec::Notch {
                f_hz,
                zeta_zero,
                zeta_pole,
            } => {
                let r = FilterRow::from_spec(f);
                format!(
                    "notch {:.2} Hz, width {} Hz, depth {} dB (ζz {:.4}, ζp {:.4})",
                    f_hz, r.texts[1], r.texts[2], zeta_zero, zeta_pole
                )
            }
            FilterSpec::LowPass1 { f_hz } => format!("low-pass 1 at {f_hz:.2} Hz"),
            FilterSpec::LowPass2 { f_hz, zeta } => {
                format!("low-pass 2 at {f_hz:.2} Hz, ζ {zeta:.3}")
            }
            FilterSpec::LeadLag { zero_hz, pole_hz } => {
                format!("lead-lag zero {zero_hz:.2} Hz, pole {pole_hz:.2} Hz")
            }
        })
        .collect();
    match &s.observer {
        Some(o) => parts.push(format!(
            "observer cutoff {:.1} Hz, order {}, J {} kg·m², delay {} ms",
            o.cutoff_hz,
            o.order,
            o.inertia_kg_m2,
            round_sig(o.delay_s * 1e3)
        )),
        None => parts.push("observer off".into()),
    }
    parts.join("; ")
}

/// Draws the Filters tab for the selected axis.
/// What the Filters tab reads and changes: the selected axis, that axis's tab, its controller
/// as typed (the figures' controller) and its model in use, and why Apply is not possible now
/// (the source's state, worked out by the app).
pub struct FiltersContext<'a> {
    /// The selected axis (0 traverse, 1 elevation), which the tab can change.
    pub axis_index: &'a mut usize,
    pub filters: &'a mut FiltersUi,
    pub controller: &'a mut ControllerUi,
    pub model: &'a ModelInUse,
    /// Why Apply is not possible now (no device, a replay, no filter support), if it is not.
    pub blocked: Option<String>,
}

/// What the Filters tab asks the app for.
#[derive(Debug, Clone, PartialEq)]
pub enum FiltersRequest {
    /// What the "Model in use" row asked for.
    Model(ModelRequest),
    /// Send this shaping to the axis (through `Client::submit_shaping`).
    Apply(Axis, Shaping),
}

/// Draws the Filters tab for the axis of its context (the app hands it the selected axis's
/// parts); returns what the app must do.
pub fn show(cx: FiltersContext<'_>, ui: &mut egui::Ui) -> Vec<FiltersRequest> {
    let FiltersContext {
        axis_index,
        filters: fu,
        controller: ctl,
        model,
        blocked,
    } = cx;
    let mut requests = Vec::new();
    ui.horizontal(|ui| {
        ui.label("Axis:");
        ui.selectable_value(axis_index, 0, "Traverse");
        ui.selectable_value(axis_index, 1, "Elevation");
    });
    let axis = fu.axis;
    let i = axis as usize;
    let model = model.clone();
    if let Some(r) = show_row(ui, axis, &model) {
        requests.push(FiltersRequest::Model(r));
    }
    let texts = ctl.typed_texts();
    let controller = ctl.candidate();
    let without = ctl.loop_check(&model);
    fu.repaint.attach(ui.ctx());
    if fu.observer.inertia.is_empty() {
        fu.observer.fill_from(&model);
    }
    fu.refresh(texts, controller.clone(), &model);
    let check = fu.shown_check();
    let mut apply = None;
    ui.columns(2, |cols| {
        egui::ScrollArea::vertical()
            .id_salt(("filters_left", i))
            .auto_shrink([false, false])
            .show(&mut cols[0], |ui| {
                apply = editor(ui, fu, &model, controller, &without, &check, blocked);
            });
        plots(&mut cols[1], fu, &model);
    });
    if let Some(s) = apply {
        requests.push(FiltersRequest::Apply(axis, s));
    }
    requests
}

/// The left column: chain, observer, check, auto-notch, Apply. Returns the shaping to apply.
fn editor(
    ui: &mut egui::Ui,
    fu: &mut FiltersUi,
    model: &ModelInUse,
    controller: Result<FopidParams, String>,
    without: &Result<LoopCheck, String>,
    check: &Result<LoopCheck, String>,
    blocked: Option<String>,
) -> Option<Shaping> {
    let axis = fu.axis;
    ui.heading(format!("Loop-shaping filters — {axis}"));
    ui.label(
        "Between the speed controller and the torque saturation, in this order; every filter \
         has unit DC gain. Figures: the controller typed in the Controller tab × the model in use.",
    );
    ui.add_space(4.0);
    let before = (fu.rows.clone(), fu.observer.clone());
    let n = fu.rows.len();
    let mut action: Option<(usize, i32)> = None; // (row, −1 up / +1 down / 0 remove)
    for (k, row) in fu.rows.iter_mut().enumerate() {
        ui.push_id(("filter_row", k), |ui| {
            ui.group(|ui| {
                ui.horizontal(|ui| {
                    ui.strong(format!("{}.", k + 1));
                    egui::ComboBox::from_id_salt(("filter_kind", axis as u8, k))
                        .selected_text(row.kind.name())
                        .show_ui(ui, |ui| {
                            for kind in FilterKind::ALL {
                                if ui.selectable_label(row.kind == kind, kind.name()).clicked()
                                    && row.kind != kind
                                {
                                    *row = FilterRow::new(kind);
                                }
                            }
                        });
                    if ui
                        .add_enabled(k > 0, egui::Button::new("Up"))
                        .on_hover_text("Move up (earlier in the chain)")
                        .clicked()
                    {
                        action = Some((k, -1));
                    }
                    if ui
                        .add_enabled(k + 1 < n, egui::Button::new("Down"))
                        .on_hover_text("Move down (later in the chain)")
                        .clicked()
                    {
                        action = Some((k, 1));
                    }
                    if ui
                        .button("Remove")
                        .on_hover_text("Take this filter out of the chain")
                        .clicked()
                    {
                        action = Some((k, 0));
                    }
                });
                ui.horizontal_wrapped(|ui| {
                    for (j, (label, unit)) in row.kind.fields().iter().enumerate() {
                        let l = ui.label(if unit.is_empty() {
                            label.to_string()
                        } else {
                            format!("{label} ({unit})")
                        });
                        ui.add(egui::TextEdit::singleline(&mut row.texts[j]).desired_width(60.0))
                            .labelled_by(l.id);
                    }
                });
            })
        });
    }
    match action {
        Some((k, 0)) => {
            fu.rows.remove(k);
        }
        Some((k, d)) => fu.rows.swap(k, (k as i32 + d) as usize),
        None => {}
    }
    // Own id scopes, so the widgets below keep their ids when rows come and go.
    ui.push_id("add_filters", |ui| {
        ui.horizontal_wrapped(|ui| {
            let room = fu.rows.len() < MAX_FILTERS;
            for (kind, label) in [
                (FilterKind::Notch, "Add notch"),
                (FilterKind::LowPass1, "Add low-pass 1"),
                (FilterKind::LowPass2, "Add low-pass 2"),
                (FilterKind::LeadLag, "Add lead-lag"),
            ] {
                if ui.add_enabled(room, egui::Button::new(label)).clicked() {
                    fu.add(kind);
                }
            }
            if !room {
                ui.weak(format!("the chain holds {MAX_FILTERS} filters at most"));
            }
        })
    });

    ui.separator();
    ui.push_id("observer_section", |ui| observer_section(ui, fu, model));
    if (fu.rows.clone(), fu.observer.clone()) != before {
        fu.confirm_red = false;
    }
    ui.push_id("check_section", |ui| {
        check_section(ui, fu, model, controller, without, check, blocked)
    })
    .inner
}

fn observer_section(ui: &mut egui::Ui, fu: &mut FiltersUi, model: &ModelInUse) {
    let axis = fu.axis;
    ui.horizontal(|ui| {
        ui.checkbox(&mut fu.observer.on, "Disturbance observer");
        ui.weak("estimates the torque acting besides the command and subtracts it");
    });
    ui.add_enabled_ui(fu.observer.on, |ui| {
        egui::Grid::new(("observer", axis as u8))
            .num_columns(2)
            .show(ui, |ui| {
                for (label, text) in [
                    ("cutoff (Hz)", &mut fu.observer.cutoff),
                    ("order (1–3)", &mut fu.observer.order),
                    ("J (kg·m²)", &mut fu.observer.inertia),
                    ("delay (ms)", &mut fu.observer.delay_ms),
                ] {
                    let l = ui.label(label);
                    ui.add(egui::TextEdit::singleline(text).desired_width(80.0))
                        .labelled_by(l.id);
                    ui.end_row();
                }
            });
        if ui
            .button("J and delay from the model in use")
            .on_hover_text(format!("{}: J and delay of {}", axis, model.name))
            .clicked()
        {
            fu.observer.fill_from(model);
        }
    });
}

/// The check, auto-notch and Apply. Returns the shaping to apply.
fn check_section(
    ui: &mut egui::Ui,
    fu: &mut FiltersUi,
    model: &ModelInUse,
    controller: Result<FopidParams, String>,
    without: &Result<LoopCheck, String>,
    check: &Result<LoopCheck, String>,
    blocked: Option<String>,
) -> Option<Shaping> {
    ui.separator();
    let candidate = fu.candidate();
    if let Err(e) = &candidate {
        ui.label(RichText::new(e).color(ERROR).strong());
    }
    ui.horizontal(|ui| {
        ui.strong(format!("Closed-loop check on {}", model.name));
        if fu.is_computing() {
            ui.spinner();
            ui.weak("computing… (the last figures are shown)");
        }
    });
    let line = |ui: &mut egui::Ui, what: &str, c: &Result<LoopCheck, String>| match c {
        Ok(c) => {
            let (color, word) = verdict_word(c.verdict);
            ui.horizontal_wrapped(|ui| {
                ui.label(what);
                ui.label(RichText::new(word).color(color).strong());
                ui.label(check_text(c));
            });
        }
        Err(e) => {
            ui.horizontal_wrapped(|ui| {
                ui.label(what);
                ui.weak(e);
            });
        }
    };
    line(ui, "without the chain:", without);
    line(ui, "with the chain:", check);

    auto_notch_rows(ui, fu, model, controller);
    ui.separator();
    let red = matches!(check, Ok(c) if c.verdict == Verdict::Red);
    if red {
        ui.checkbox(
            &mut fu.confirm_red,
            "apply although the closed-loop check is RED",
        );
    }
    let why_not = blocked.clone().or_else(|| match &candidate {
        Err(_) => Some("fix the field above first".into()),
        // Apply acts on the check it shows: never on one of other fields.
        Ok(_) if fu.is_computing() => Some("the check is being computed".into()),
        Ok(_) if red && !fu.confirm_red => Some("the check is RED: confirm above first".into()),
        Ok(_) => None,
    });
    let mut apply = None;
    ui.horizontal_wrapped(|ui| {
        let r = ui
            .add_enabled(why_not.is_none(), egui::Button::new("Apply"))
            .on_hover_text("Send the whole chain and the observer to the device at once");
        if r.clicked()
            && let Ok(s) = &candidate
        {
            apply = Some(s.clone());
        }
        if let Some(w) = &why_not {
            ui.weak(format!("Apply disabled: {w}"));
        }
    });
    match &fu.acked {
        Some(a) => {
            let same = candidate.as_ref().is_ok_and(|c| shaping_close(c, a));
            ui.label(
                RichText::new(format!("device applied: {}", shaping_words(a))).color(if same {
                    OK
                } else {
                    Color32::from_rgb(200, 170, 60)
                }),
            );
        }
        None => {
            ui.weak("device: nothing applied from this tab yet");
        }
    }
    if let Some(n) = &fu.nack {
        ui.label(RichText::new(format!("refused: {n}")).color(SENS));
    }
    apply
}

/// Auto-notch: the button and the proposals to accept or drop.
fn auto_notch_rows(
    ui: &mut egui::Ui,
    fu: &mut FiltersUi,
    model: &ModelInUse,
    controller: Result<FopidParams, String>,
) {
    ui.separator();
    ui.horizontal(|ui| {
        if ui
            .button("Auto-notch")
            .on_hover_text(
                "Propose a notch at every resonance of the model in use that limits the loop",
            )
            .clicked()
        {
            fu.propose(model, controller);
        }
        ui.weak("proposals from the model in use and the typed controller");
    });
    let mut accept = None;
    let mut drop = None;
    match &fu.proposals {
        Some(Ok(list)) if list.is_empty() => {
            ui.weak("no resonance limits the loop: nothing to propose");
        }
        Some(Ok(list)) => {
            for (k, p) in list.iter().enumerate() {
                ui.horizontal_wrapped(|ui| {
                    let r = FilterRow::from_spec(&p.notch);
                    ui.label(format!(
                        "notch at {:.2} Hz, width {} Hz, depth {} dB — {}",
                        p.resonance_hz, r.texts[1], r.texts[2], p.reason
                    ));
                    if ui.button(format!("Accept {}", k + 1)).clicked() {
                        accept = Some(k);
                    }
                    if ui.button(format!("Drop {}", k + 1)).clicked() {
                        drop = Some(k);
                    }
                });
            }
        }
        Some(Err(e)) => {
            ui.label(RichText::new(format!("auto-notch: {e}")).color(ERROR));
        }
        None => {}
    }
    if let Some(k) = accept {
        fu.accept(k);
    }
    if let Some(k) = drop {
        fu.drop_proposal(k);
    }
}

/// Equal up to the rounding of the shown texts.
fn shaping_close(a: &Shaping, b: &Shaping) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-5 * x.abs().max(y.abs()).max(1e-9);
    let fv = |f: &FilterSpec| -> [f64; 3] {
        match *f {
            FilterSpec::Notch {
                f_hz,
                zeta_zero,
                zeta_pole,
            } => [f_hz, zeta_zero, zeta_pole],
            FilterSpec::LowPass1 { f_hz } => [f_hz, 0.0, 0.0],
            FilterSpec::LowPass2 { f_hz, zeta } => [f_hz, zeta, 0.0],
            FilterSpec::LeadLag { zero_hz, pole_hz } => [zero_hz, pole_hz, 0.0],
        }
    };
    a.filters.len() == b.filters.len()
        && a.filters.iter().zip(&b.filters).all(|(x, y)| {
            x.kind_name() == y.kind_name() && fv(x).iter().zip(fv(y)).all(|(p, q)| close(*p, q))
        })
        && match (&a.observer, &b.observer) {
            (None, None) => true,
            (Some(x), Some(y)) => {
                x.order == y.order
                    && close(x.cutoff_hz, y.cutoff_hz)
                    && close(x.inertia_kg_m2, y.inertia_kg_m2)
                    && close(x.delay_s, y.delay_s)
            }
            _ => false,
        }
}

/// The right column: the filters' Bode and the loop's with and without the chain.
fn plots(ui: &mut egui::Ui, fu: &FiltersUi, model: &ModelInUse) {
    let empty = Figures::default();
    let fig = fu.figures.value().unwrap_or(&empty);
    let h = ((ui.available_height() - 40.0) / 4.0).max(110.0);
    let group = egui::Id::unique(("filters_x", fu.axis as u8));
    filter_plots(ui, fu, fig, h, group);
    ui.strong(format!(
        "The speed loop: controller × {} without and with the chain",
        model.name
    ));
    if fig.with.is_empty() {
        ui.weak("no loop to draw (see the check's message)");
        return;
    }
    loop_plots(ui, fu, fig, h, group);
}

/// Magnitude in dB.
fn db(z: num_complex::Complex64) -> f64 {
    20.0 * z.norm().log10()
}

/// The plots' x: log10 of the frequency.
fn x(f: f64) -> f64 {
    f.log10()
}

/// The unwrapped phase of a response, in degrees, against [`x`].
fn phase(pts: &[(f64, num_complex::Complex64)]) -> Vec<[f64; 2]> {
    let mut p: Vec<f64> = pts.iter().map(|(_, z)| z.arg().to_degrees()).collect();
    crate::analysis::frf::unwrap_phase_deg(&mut p);
    pts.iter().zip(p).map(|((f, _), p)| [x(*f), p]).collect()
}

/// Each filter's Bode and the chain's.
fn filter_plots(ui: &mut egui::Ui, fu: &FiltersUi, fig: &Figures, h: f32, group: egui::Id) {
    ui.strong("The filters (discrete, at 1 ms)");
    frequency_axis(Plot::new(("filters_mag", fu.axis as u8)), None, "dB")
        .height(h)
        .legend(Legend::default())
        .link_axis(group, [true, false])
        .y_axis_label("|F| (dB)")
        .include_y(-30.0)
        .include_y(5.0)
        .show(ui, |p| {
            for (k, pts) in fig.filters.iter().enumerate() {
                let name = format!(
                    "{}. {}",
                    k + 1,
                    fu.rows.get(k).map_or("", |r| r.kind.name())
                );
                p.line(
                    Line::new(
                        name,
                        pts.iter().map(|(f, z)| [x(*f), db(*z)]).collect::<Vec<_>>(),
                    )
                    .color(FILTER_COLORS[k % MAX_FILTERS]),
                );
            }
            if fig.filters.len() > 1 {
                p.line(
                    Line::new(
                        "the chain",
                        fig.chain
                            .iter()
                            .map(|(f, z)| [x(*f), db(*z)])
                            .collect::<Vec<_>>(),
                    )
                    .color(WITH),
                );
            }
            p.hline(
                HLine::new("0 dB", 0.0)
                    .color(Color32::GRAY)
                    .style(LineStyle::dashed_loose()),
            );
        });
    frequency_axis(Plot::new(("filters_phase", fu.axis as u8)), None, "°")
        .height(h)
        .link_axis(group, [true, false])
        .y_axis_label("phase of F (°)")
        .show(ui, |p| {
            for (k, pts) in fig.filters.iter().enumerate() {
                p.line(
                    Line::new(format!("{}.", k + 1), phase(pts))
                        .color(FILTER_COLORS[k % MAX_FILTERS]),
                );
            }
        });
}

/// The loop's Bode without and with the chain (and the sensitivity with it).
fn loop_plots(ui: &mut egui::Ui, fu: &FiltersUi, fig: &Figures, h: f32, group: egui::Id) {
    let mag = |pts: &[LoopPoint], pick: fn(&LoopPoint) -> num_complex::Complex64| {
        pts.iter()
            .map(|q| [x(q.f_hz), db(pick(q))])
            .collect::<Vec<_>>()
    };
    frequency_axis(Plot::new(("filters_loop_mag", fu.axis as u8)), None, "dB")
        .height(h)
        .legend(Legend::default())
        .link_axis(group, [true, false])
        .y_axis_label("magnitude (dB)")
        .include_y(-40.0)
        .include_y(20.0)
        .show(ui, |p| {
            p.line(
                Line::new("L without the chain", mag(&fig.without, |q| q.open_loop)).color(WITHOUT),
            );
            p.line(Line::new("L with the chain", mag(&fig.with, |q| q.open_loop)).color(WITH));
            p.line(
                Line::new("S with the chain", mag(&fig.with, |q| q.sensitivity))
                    .color(SENS)
                    .style(LineStyle::dashed_dense()),
            );
            p.hline(
                HLine::new("0 dB", 0.0)
                    .color(Color32::GRAY)
                    .style(LineStyle::dashed_loose()),
            );
        });
    let lp = |pts: &[LoopPoint]| -> Vec<(f64, num_complex::Complex64)> {
        pts.iter().map(|q| (q.f_hz, q.open_loop)).collect()
    };
    frequency_axis(
        Plot::new(("filters_loop_phase", fu.axis as u8)),
        Some("frequency (Hz)"),
        "°",
    )
    .height((ui.available_height() - 6.0).max(110.0))
    .legend(Legend::default())
    .link_axis(group, [true, false])
    .y_axis_label("phase of L (°)")
    .show(ui, |p| {
        p.line(Line::new("L without the chain", phase(&lp(&fig.without))).color(WITHOUT));
        p.line(Line::new("L with the chain", phase(&lp(&fig.with))).color(WITH));
        p.hline(
            HLine::new("−180°", -180.0)
                .color(Color32::GRAY)
                .style(LineStyle::dashed_loose()),
        );
    });
}
