//! The side panel's Tune tab: optimal tuning of the chosen axis's speed controller
//! (`tune::run::tune`) on the model in use, named in the tab. The inputs are the structure,
//! the realization (method and order, following the controller panel's until changed here),
//! the cost (one of the seven indexes) or frequency-domain specifications (crossover, phase
//! margin), one bound pair per free parameter (the thesis's by default), the constraints (the
//! console's GREEN by default, or none), robust mode, the optimizer and the budget; a field
//! that does not parse or is out of range gives one message naming it and what is allowed,
//! and nothing runs. A run goes off the UI thread ([`super::tune_job`]) with a progress bar,
//! the best-so-far cost (log scale) and Cancel; each finished run becomes a row of the results
//! table (newest first). The selected row's predicted step response is drawn over the current
//! controller's and over the last measured step of the axis, and "Load into controller" fills
//! the controller panel's fields only: its closed-loop check and Apply follow there, so every
//! change still goes to the device through the controller panel's command path.
//!
//! It takes a narrow context: its own state, the axis's controller panel (read for the
//! realization and the current controller, written only by Load), the model in use and the
//! captured steps it reads, and the log; the tab switch and model changes go back to the app
//! as requests.

use eframe::egui;

use super::controller::ControllerUi;
use super::job::{Latest, Repaint};
use super::log::{Log, LogKind};
use super::loop_bode::verdict_word;
use super::model_in_use::{ModelInUse, ModelRequest, show_row};
use super::tune_job::TuneJob;
use crate::analysis::PerformanceIndex;
use crate::control::{FopidParams, Structure};
use crate::link::controller::with_wire_param;
use crate::link::params::REALIZATIONS;
use crate::link::{Axis, AxisParam, ParamId};
use crate::sim::axis::TS;
use crate::store::StepRecord;
use crate::tune::optim::{Optimizer, Progress};
use crate::tune::run::{TuneOptions, TuneResult};
use crate::tune::{Constraints, Objective, Param, ParamBounds, Problem, RobustMode, Specs};
use crate::tune::{TuneScenario, full_run};
use egui::{Color32, RichText};
use egui_plot::{Legend, Line, LineStyle, Plot};

/// Budgets accepted: the smallest covers every optimizer's first generation on the main box
/// and on each integer face; the largest is about a minute of robust tuning.
const BUDGET_MIN: usize = 100;
const BUDGET_MAX: usize = 200_000;
/// The noise seed of the final check and the optimizer's seed (as `gimbal-bench tune`).
const SEED: u64 = 1;

const ERROR: Color32 = Color32::from_rgb(235, 90, 80);

/// One bound pair as typed.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundEdit {
    pub param: Param,
    pub lo: String,
    pub hi: String,
}

/// Whether a run minimises a cost index or the specifications' error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObjectiveKind {
    Cost,
    Specs,
}

/// A finished run, as the results table shows it.
#[derive(Debug, Clone)]
pub struct TuneRow {
    /// Run number on this axis, from 1.
    pub id: u64,
    pub result: TuneResult,
    /// The realization it was tuned with: the protocol's index and the order.
    pub realization: usize,
    pub order: usize,
    pub budget: usize,
    /// Best cost against evaluations, as the run reported it.
    pub curve: Vec<[f64; 2]>,
}

/// A run in flight.
#[derive(Debug)]
struct Running {
    job: TuneJob,
    id: u64,
    realization: usize,
    order: usize,
    budget: usize,
}

/// What the preview draws (computed in the background from its key: the controller's typed
/// texts, the run, the model and the measured step).
#[derive(Debug, Clone, Default)]
struct Preview {
    candidate: Option<Result<Vec<[f64; 2]>, String>>,
    current: Option<Result<Vec<[f64; 2]>, String>>,
    /// The measured step: label and response.
    measured: Option<(String, Vec<[f64; 2]>)>,
    /// The predicted demand (the step the predictions answer).
    demand: Vec<[f64; 2]>,
}

/// The Tune tab of one axis.
#[derive(Debug)]
pub struct TuneUi {
    pub axis: Axis,
    pub structure: Structure,
    /// The realization's protocol index (`link::params::REALIZATIONS`).
    pub realization: usize,
    pub order: String,
    /// True once the realization was chosen here: it no longer follows the controller panel.
    pub realization_edited: bool,
    /// Whether the problem's fields are shown (collapsed, the results and preview fit the
    /// panel's height).
    pub show_inputs: bool,
    pub objective: ObjectiveKind,
    pub index: PerformanceIndex,
    pub wc_hz: String,
    pub pm_deg: String,
    pub bounds: Vec<BoundEdit>,
    pub constrained: bool,
    pub gm_db: String,
    pub pm_min_deg: String,
    pub ms_max: String,
    pub robust: Option<RobustMode>,
    pub optimizer: Optimizer,
    pub budget: String,
    /// Why the last Run was refused (a field and what it allows).
    pub error: Option<String>,
    /// The last run's outcome in words.
    pub status: Option<String>,
    running: Option<Running>,
    /// Where the tab's jobs ask for a frame (the app's, or attached when shown).
    pub(crate) repaint: Repaint,
    /// The running job's last progress and its best cost against evaluations.
    pub progress: Option<Progress>,
    pub live: Vec<[f64; 2]>,
    /// Finished runs, newest first.
    pub rows: Vec<TuneRow>,
    pub selected: Option<u64>,
    runs: u64,
    preview: Latest<Vec<String>, Preview>,
}

impl TuneUi {
    /// The tab with the thesis's problem: PI^λ, ITSE, its bounds, GREEN constraints, DE.
    pub fn new(axis: Axis) -> Self {
        let d = FopidParams::default();
        let mut t = TuneUi {
            axis,
            structure: Structure::PiLambda,
            realization: realization_index_of(&d),
            order: d.integral.order.to_string(),
            realization_edited: false,
            show_inputs: true,
            objective: ObjectiveKind::Cost,
            index: PerformanceIndex::Itse,
            wc_hz: "5".into(),
            pm_deg: "60".into(),
            bounds: Vec::new(),
            constrained: true,
            gm_db: String::new(),
            pm_min_deg: String::new(),
            ms_max: String::new(),
            robust: None,
            optimizer: Optimizer::De,
            budget: "5000".into(),
            error: None,
            status: None,
            running: None,
            repaint: Repaint::default(),
            progress: None,
            live: Vec::new(),
            rows: Vec::new(),
            selected: None,
            runs: 0,
            preview: Latest::default(),
        };
        let c = Constraints::default();
        t.gm_db = fmt_opt(c.gm_db, 6.0);
        t.pm_min_deg = fmt_opt(c.pm_deg, 40.0);
        t.ms_max = fmt_opt(c.ms, 2.0);
        t.set_structure(Structure::PiLambda);
        t
    }

    /// Changes the structure: its free parameters get bounds, the ones shared with the old
    /// structure keep what was typed, the others start from the defaults.
    pub fn set_structure(&mut self, s: Structure) {
        let old = std::mem::take(&mut self.bounds);
        self.structure = s;
        self.bounds = Param::of(s)
            .iter()
            .map(|&p| {
                old.iter()
                    .find(|b| b.param == p)
                    .cloned()
                    .unwrap_or_else(|| {
                        let (lo, hi) = p.default_bounds();
                        BoundEdit {
                            param: p,
                            lo: format!("{lo}"),
                            hi: format!("{hi}"),
                        }
                    })
            })
            .collect();
    }

    /// True while a run is in flight.
    pub fn is_running(&self) -> bool {
        self.running.is_some()
    }

    /// Follows the controller panel's realization until one is chosen here.
    pub fn follow_controller(&mut self, controller: &ControllerUi) {
        if self.realization_edited || self.running.is_some() {
            return;
        }
        let text = |k: AxisParam| {
            controller
                .fields
                .get(&ParamId::axis(self.axis, k).0)
                .and_then(|f| f.text.trim().parse::<f64>().ok())
        };
        if let Some(r) = text(AxisParam::Realization)
            && r >= 0.0
            && (r as usize) < REALIZATIONS.len()
        {
            self.realization = r as usize;
        }
        if let Some(n) = text(AxisParam::ApproximationOrder)
            && n >= 1.0
        {
            self.order = format!("{}", n as usize);
        }
    }

    /// The problem and the options the fields describe, on `model` with the rest of the
    /// controller (band, anti-windup, filter) as the controller panel holds it; the error names
    /// the first bad field and what it allows.
    pub fn problem(
        &self,
        model: &ModelInUse,
        controller: &ControllerUi,
    ) -> Result<(Problem, TuneOptions, usize), String> {
        let order_info = ParamId::axis(self.axis, AxisParam::ApproximationOrder)
            .info()
            .ok_or("no approximation order parameter")?;
        let order = self
            .order
            .trim()
            .parse::<usize>()
            .ok()
            .filter(|n| (order_info.min..=order_info.max).contains(&(*n as f64)))
            .ok_or_else(|| {
                format!(
                    "realization order \"{}\": allowed a whole number from {} to {}",
                    self.order.trim(),
                    order_info.min,
                    order_info.max
                )
            })?;
        // The servo unit's settings besides the tuned terms come from the controller panel
        // (the shipped defaults before the device reported them).
        let base = controller.candidate().unwrap_or_default();
        let refused = |n: crate::link::Nack| format!("realization: {}", n.reason);
        let realized = with_wire_param(&base, AxisParam::Realization, self.realization as f64)
            .map_err(refused)?;
        let template = realized
            .with_param(crate::control::ControllerParam::Order(order))
            .map_err(|e| format!("realization: {e}"))?;
        let mut pairs = Vec::new();
        for b in &self.bounds {
            let num = |which: &str, s: &str| -> Result<f64, String> {
                s.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        format!(
                            "bounds {} {which} \"{}\": not a number",
                            b.param.name(),
                            s.trim()
                        )
                    })
            };
            let (lo, hi) = (num("low", &b.lo)?, num("high", &b.hi)?);
            // What the device accepts, so a result always loads into the controller panel.
            if let Some(k) = device_param(b.param)
                && let Some(info) = ParamId::axis(self.axis, k).info()
                && (lo < info.min || hi > info.max)
            {
                return Err(format!(
                    "bounds {} {lo} to {hi}: allowed within [{}, {}] (what the device accepts)",
                    b.param.name(),
                    info.min,
                    info.max
                ));
            }
            pairs.push((b.param, lo, hi));
        }
        let bounds = ParamBounds::with_ranges(self.structure, &pairs).map_err(|e| e.to_string())?;
        let objective = match self.objective {
            ObjectiveKind::Cost => Objective::Cost { index: self.index },
            ObjectiveKind::Specs => {
                let wc = named_number("specs wc (Hz)", &self.wc_hz)?;
                let pm = named_number("specs pm (degrees)", &self.pm_deg)?;
                let specs = Specs::margins(wc, pm).map_err(|e| e.to_string())?;
                Objective::Specs { specs }
            }
        };
        let constraints = if self.constrained {
            let gm = named_number("constraint GM (dB)", &self.gm_db)?;
            let pm = named_number("constraint PM (degrees)", &self.pm_min_deg)?;
            let ms = named_number("constraint Ms", &self.ms_max)?;
            Constraints::margins(gm, pm, ms).map_err(|e| e.to_string())?
        } else {
            Constraints::none()
        };
        let budget = self
            .budget
            .trim()
            .parse::<usize>()
            .ok()
            .filter(|b| (BUDGET_MIN..=BUDGET_MAX).contains(b))
            .ok_or_else(|| {
                format!(
                    "budget \"{}\": allowed a whole number of evaluations from {BUDGET_MIN} to \
                     {BUDGET_MAX}",
                    self.budget.trim()
                )
            })?;
        let problem = Problem {
            axis: self.axis,
            model: model.model.clone(),
            model_name: model.name.clone(),
            scenario: TuneScenario::step_default(),
            structure: self.structure,
            template,
            objective,
            bounds,
            constraints,
            robust: self.robust,
            seed: SEED,
            // The Filters tab's chain is not in the loop here yet: the tab tunes the bare loop.
            shaping: crate::shaping::Shaping::none(),
        };
        problem.validate().map_err(|e| e.to_string())?;
        let options = TuneOptions {
            optimizer: self.optimizer,
            budget,
            seed: SEED,
        };
        Ok((problem, options, order))
    }

    /// Starts a run from the fields; refused (the reason kept in `error`) when one is invalid
    /// or a run is already going.
    pub fn start(&mut self, model: &ModelInUse, controller: &ControllerUi, log: &mut Log) {
        if self.running.is_some() {
            return;
        }
        match self.problem(model, controller) {
            Ok((problem, options, order)) => {
                self.error = None;
                self.runs += 1;
                log.push(
                    LogKind::Info,
                    format!(
                        "tuning {} run {}: {} on {}, {} evaluations of {}",
                        self.axis,
                        self.runs,
                        problem.structure.name(),
                        problem.model_name,
                        options.budget,
                        options.optimizer
                    ),
                );
                self.status = Some(format!("run {} on {}…", self.runs, problem.model_name));
                self.progress = None;
                self.live.clear();
                self.running = Some(Running {
                    job: TuneJob::start(problem, options, &self.repaint),
                    id: self.runs,
                    realization: self.realization,
                    order,
                    budget: options.budget,
                });
            }
            Err(e) => self.error = Some(e),
        }
    }

    /// Asks the run in flight to stop (its best so far still becomes a row).
    pub fn cancel(&mut self) {
        if let Some(r) = &self.running {
            r.job.cancel();
            self.status = Some(format!("run {}: cancelling…", r.id));
        }
    }

    /// Per-frame work (the app's `logic`): the progress and the result of the run in flight.
    pub fn poll(&mut self, log: &mut Log) {
        let Some(r) = &mut self.running else { return };
        for p in r.job.drain_progress() {
            if p.best_cost.is_finite() && p.best_cost > 0.0 {
                self.live.push([p.evaluations as f64, p.best_cost]);
            }
            self.progress = Some(p);
        }
        let Some(result) = r.job.poll() else { return };
        let Some(r) = self.running.take() else { return };
        let cancel_asked = r.job.is_cancelled();
        match result {
            Ok(result) => {
                let verdict = verdict_word(result.constraints.loop_check.verdict).1;
                let what = if result.cancelled {
                    "cancelled, best so far"
                } else {
                    "finished"
                };
                let text = format!(
                    "run {} {what}: {} = {:.4e}, {verdict}, {} evaluations in {:.1} s",
                    r.id, result.cost_index, result.cost, result.evaluations, result.wall_s
                );
                log.push(LogKind::Info, format!("tuning {}: {text}", self.axis));
                if let Some(n) = &result.note {
                    log.push(
                        LogKind::Info,
                        format!("tuning {} run {}: {n}", self.axis, r.id),
                    );
                }
                self.status = Some(text);
                self.rows.insert(
                    0,
                    TuneRow {
                        id: r.id,
                        result,
                        realization: r.realization,
                        order: r.order,
                        budget: r.budget,
                        curve: std::mem::take(&mut self.live),
                    },
                );
                self.selected = Some(r.id);
            }
            Err(e) => {
                let text = if cancel_asked {
                    format!("run {} cancelled before a result: {e}", r.id)
                } else {
                    format!("run {} failed: {e}", r.id)
                };
                log.push(LogKind::Error, format!("tuning {}: {text}", self.axis));
                self.status = Some(text);
            }
        }
        self.progress = None;
    }

    /// The selected row.
    pub fn selected_row(&self) -> Option<&TuneRow> {
        self.rows.iter().find(|r| Some(r.id) == self.selected)
    }

    /// Fills the controller panel's fields with the row's controller (nothing is sent: the
    /// panel's check and Apply follow).
    pub fn load_into(&self, row: &TuneRow, controller: &mut ControllerUi) {
        let p = &row.result.best.controller;
        let structure = Structure::ALL
            .iter()
            .position(|s| *s == p.structure)
            .unwrap_or(0);
        for (k, v) in [
            (AxisParam::ControllerStructure, structure as f64),
            (AxisParam::Kp, p.kp),
            (AxisParam::Ki, p.ki),
            (AxisParam::Lambda, p.lambda),
            (AxisParam::Kd, p.kd),
            (AxisParam::Mu, p.mu),
            (AxisParam::Realization, row.realization as f64),
            (AxisParam::ApproximationOrder, row.order as f64),
        ] {
            controller.field_mut(k).text = format!("{v}");
        }
    }
}

/// "6" from a default constraint, or the console's figure when the default has none.
fn fmt_opt(v: Option<f64>, fallback: f64) -> String {
    format!("{}", v.unwrap_or(fallback))
}

/// A typed number, or a message naming the field.
fn named_number(name: &str, text: &str) -> Result<f64, String> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("{name} \"{}\": not a number", text.trim()))
}

/// The device parameter a tuned parameter is loaded into.
fn device_param(p: Param) -> Option<AxisParam> {
    Some(match p {
        Param::Kp => AxisParam::Kp,
        Param::Ki => AxisParam::Ki,
        Param::Lambda => AxisParam::Lambda,
        Param::Kd => AxisParam::Kd,
        Param::Mu => AxisParam::Mu,
        // Loop-shaping parameters are not controller parameters.
        Param::NotchF(_) | Param::NotchDepth(_) => return None,
    })
}

/// The protocol index of `p`'s realization (the device's own mapping, found by applying each).
fn realization_index_of(p: &FopidParams) -> usize {
    (0..REALIZATIONS.len())
        .find(|&i| {
            with_wire_param(p, AxisParam::Realization, i as f64).is_ok_and(|q| {
                q.integral.method == p.integral.method && q.integral.rule == p.integral.rule
            })
        })
        .unwrap_or(0)
}

/// What the tab asks the app to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TuneRequest {
    /// Load a model file, or go back to the shipped model.
    Model(ModelRequest),
    /// Show the controller panel (after Load into controller).
    ShowController,
}

/// What the tab reads and writes.
pub struct TuneContext<'a> {
    pub tune: &'a mut TuneUi,
    /// The axis's controller panel: its realization and controller are read, Load writes its
    /// fields.
    pub controller: &'a mut ControllerUi,
    pub model: &'a ModelInUse,
    /// The captured measured steps (of both axes; the tab picks its axis's).
    pub captures: &'a [StepRecord],
    pub log: &'a mut Log,
}

/// Draws the tab; returns what the app must do.
pub fn show(cx: TuneContext<'_>, ui: &mut egui::Ui) -> Vec<TuneRequest> {
    let TuneContext {
        tune,
        controller,
        model,
        captures,
        log,
    } = cx;
    let mut requests = Vec::new();
    let axis = tune.axis;
    tune.repaint.attach(ui.ctx());
    tune.follow_controller(controller);
    ui.heading(format!("Tune — {axis}"));
    if let Some(r) = show_row(ui, axis, model) {
        requests.push(TuneRequest::Model(r));
    }
    ui.label(format!(
        "Tunes on {} with {} (the full simulator checks the best).",
        model.name,
        TuneScenario::step_default().describe()
    ));
    ui.add_space(4.0);
    let header =
        egui::CollapsingHeader::new("Problem: structure, realization, cost, bounds, constraints")
            .id_salt(("tune_problem", axis as usize))
            .open(Some(tune.show_inputs))
            .show(ui, |ui| inputs(tune, ui));
    if header.header_response.clicked() {
        tune.show_inputs = !tune.show_inputs;
    }
    ui.add_space(4.0);
    run_controls(tune, model, controller, log, ui);
    ui.separator();
    results(tune, ui);
    if let Some(row) = tune.selected_row().cloned() {
        if ui
            .button("Load into controller")
            .on_hover_text(
                "Fill the controller panel's fields with the selected result (not applied: \
                 check and Apply there)",
            )
            .clicked()
        {
            tune.load_into(&row, controller);
            log.push(
                LogKind::Info,
                format!(
                    "{axis}: tuning run {} loaded into the controller fields (not applied yet)",
                    row.id
                ),
            );
            requests.push(TuneRequest::ShowController);
        }
        ui.add_space(4.0);
        preview(tune, &row, controller, model, captures, ui);
    }
    requests
}

/// The problem's fields.
fn inputs(t: &mut TuneUi, ui: &mut egui::Ui) {
    let busy = t.running.is_some();
    ui.add_enabled_ui(!busy, |ui| {
        egui::Grid::new(("tune_inputs", t.axis as usize))
            .num_columns(2)
            .spacing([8.0, 4.0])
            .show(ui, |ui| {
                ui.label("structure");
                let mut s = t.structure;
                egui::ComboBox::from_id_salt(("tune_structure", t.axis as usize))
                    .selected_text(s.name())
                    .show_ui(ui, |ui| {
                        for c in Structure::ALL {
                            ui.selectable_value(&mut s, c, c.name());
                        }
                    });
                if s != t.structure {
                    t.set_structure(s);
                }
                ui.end_row();

                ui.label("realization");
                ui.horizontal(|ui| {
                    let before = (t.realization, t.order.clone());
                    egui::ComboBox::from_id_salt(("tune_realization", t.axis as usize))
                        .selected_text(REALIZATIONS.get(t.realization).copied().unwrap_or("?"))
                        .show_ui(ui, |ui| {
                            for (i, name) in REALIZATIONS.iter().enumerate() {
                                ui.selectable_value(&mut t.realization, i, *name);
                            }
                        });
                    let l = ui.label("order");
                    ui.add(egui::TextEdit::singleline(&mut t.order).desired_width(36.0))
                        .labelled_by(l.id);
                    if before != (t.realization, t.order.clone()) {
                        t.realization_edited = true;
                    }
                });
                ui.end_row();

                ui.label("objective");
                ui.horizontal(|ui| {
                    ui.selectable_value(&mut t.objective, ObjectiveKind::Cost, "cost");
                    ui.selectable_value(&mut t.objective, ObjectiveKind::Specs, "specs");
                });
                ui.end_row();
                match t.objective {
                    ObjectiveKind::Cost => {
                        ui.label("cost index");
                        egui::ComboBox::from_id_salt(("tune_index", t.axis as usize))
                            .selected_text(t.index.label())
                            .show_ui(ui, |ui| {
                                for i in PerformanceIndex::ALL {
                                    ui.selectable_value(&mut t.index, i, i.label());
                                }
                            });
                        ui.end_row();
                    }
                    ObjectiveKind::Specs => {
                        ui.label("crossover wc (Hz)");
                        ui.add(egui::TextEdit::singleline(&mut t.wc_hz).desired_width(60.0));
                        ui.end_row();
                        ui.label("phase margin (°)");
                        ui.add(egui::TextEdit::singleline(&mut t.pm_deg).desired_width(60.0));
                        ui.end_row();
                    }
                }

                ui.label("bounds");
                ui.weak("low : high");
                ui.end_row();
                for b in &mut t.bounds {
                    ui.label(format!("  {}", b.param.name()));
                    ui.horizontal(|ui| {
                        ui.add(egui::TextEdit::singleline(&mut b.lo).desired_width(60.0));
                        ui.label(":");
                        ui.add(egui::TextEdit::singleline(&mut b.hi).desired_width(60.0));
                    });
                    ui.end_row();
                }

                ui.label("constraints");
                ui.checkbox(&mut t.constrained, "on (stable, margins, no saturation)");
                ui.end_row();
                if t.constrained {
                    ui.label("");
                    ui.horizontal(|ui| {
                        ui.label("GM ≥");
                        ui.add(egui::TextEdit::singleline(&mut t.gm_db).desired_width(36.0));
                        ui.label("dB  PM ≥");
                        ui.add(egui::TextEdit::singleline(&mut t.pm_min_deg).desired_width(36.0));
                        ui.label("°  Ms ≤");
                        ui.add(egui::TextEdit::singleline(&mut t.ms_max).desired_width(36.0));
                    });
                    ui.end_row();
                }

                ui.label("robust");
                ui.horizontal(|ui| {
                    ui.selectable_value(&mut t.robust, None, "off");
                    ui.selectable_value(&mut t.robust, Some(RobustMode::Worst), "worst");
                    ui.selectable_value(&mut t.robust, Some(RobustMode::Mean), "mean");
                });
                ui.end_row();

                ui.label("optimizer");
                ui.horizontal(|ui| {
                    ui.selectable_value(&mut t.optimizer, Optimizer::De, "DE");
                    ui.selectable_value(&mut t.optimizer, Optimizer::Ga, "GA");
                    ui.selectable_value(&mut t.optimizer, Optimizer::GlobalSearch, "global search");
                });
                ui.end_row();

                let l = ui.label("budget");
                ui.horizontal(|ui| {
                    ui.add(egui::TextEdit::singleline(&mut t.budget).desired_width(60.0))
                        .labelled_by(l.id);
                    ui.weak("evaluations");
                });
                ui.end_row();
            });
    });
}

/// Run, Cancel, the progress bar, the status and the best-so-far curve.
fn run_controls(
    t: &mut TuneUi,
    model: &ModelInUse,
    controller: &ControllerUi,
    log: &mut Log,
    ui: &mut egui::Ui,
) {
    ui.horizontal(|ui| {
        let busy = t.running.is_some();
        if ui
            .add_enabled(
                !busy,
                egui::Button::new(RichText::new("Run tuning").strong()),
            )
            .clicked()
        {
            t.start(model, controller, log);
        }
        if ui
            .add_enabled(busy, egui::Button::new("Cancel tuning"))
            .clicked()
        {
            t.cancel();
        }
    });
    if let Some(e) = &t.error {
        ui.label(RichText::new(format!("not run: {e}")).color(ERROR));
    }
    if let Some(r) = &t.running {
        let (done, budget) = t
            .progress
            .as_ref()
            .map_or((0, r.budget), |p| (p.evaluations, p.budget.max(1)));
        let frac = (done as f32 / budget as f32).clamp(0.0, 1.0);
        let text = if done >= budget || r.job.is_cancelled() {
            format!(
                "checking the best on the full simulator… ({:.1} s)",
                r.job.elapsed().as_secs_f64()
            )
        } else {
            format!("{done} / {budget} evaluations")
        };
        ui.add(egui::ProgressBar::new(frac).text(text));
    }
    if let Some(s) = &t.status {
        ui.label(s);
    }
    let curve: &[[f64; 2]] = if t.running.is_some() {
        &t.live
    } else {
        t.selected_row().map_or(&[], |r| r.curve.as_slice())
    };
    if !curve.is_empty() {
        let pts: Vec<[f64; 2]> = curve.iter().map(|&[e, c]| [e, c.log10()]).collect();
        Plot::new(("tune_progress", t.axis as usize))
            .height(110.0)
            .allow_scroll(false)
            .x_axis_label("evaluations")
            .y_axis_label("best cost (log)")
            .y_axis_formatter(|m, _| format!("{:.1e}", 10f64.powf(m.value)))
            .show(ui, |p| p.line(Line::new("best so far", pts)));
    }
}

/// The results table, newest first; a click on a run selects it.
fn results(t: &mut TuneUi, ui: &mut egui::Ui) {
    if t.rows.is_empty() {
        ui.weak("No tuning results yet.");
        return;
    }
    ui.strong("Results");
    let mut select = None;
    egui::ScrollArea::horizontal()
        .id_salt(("tune_results", t.axis as usize))
        .show(ui, |ui| {
            egui::Grid::new(("tune_table", t.axis as usize))
                .striped(true)
                .num_columns(8)
                .show(ui, |ui| {
                    for h in [
                        "run",
                        "parameters",
                        "cost",
                        "GM",
                        "PM",
                        "Ms",
                        "verdict",
                        "robust",
                    ] {
                        ui.strong(h);
                    }
                    ui.end_row();
                    for row in &t.rows {
                        let r = &row.result;
                        let name = if r.cancelled {
                            format!("run {} (cancelled)", row.id)
                        } else {
                            format!("run {}", row.id)
                        };
                        if ui
                            .selectable_label(t.selected == Some(row.id), name)
                            .on_hover_text(format!(
                                "{} on {}, {} ({} evaluations of {}), realization {} order {}{}",
                                r.structure,
                                r.model,
                                r.optimizer,
                                r.evaluations,
                                row.budget,
                                REALIZATIONS.get(row.realization).copied().unwrap_or("?"),
                                row.order,
                                r.note.as_ref().map_or(String::new(), |n| format!("\n{n}"))
                            ))
                            .clicked()
                        {
                            select = Some(row.id);
                        }
                        ui.label(
                            r.best
                                .params
                                .iter()
                                .map(|p| format!("{} {:.4}", p.name, p.value))
                                .collect::<Vec<_>>()
                                .join(", "),
                        );
                        ui.label(format!("{} {:.3e}", r.cost_index, r.cost));
                        let lc = &r.constraints.loop_check;
                        ui.label(format!("{:.1} dB", lc.gain_margin_db));
                        ui.label(format!("{:.1}°", lc.phase_margin_deg));
                        ui.label(format!("{:.2}", lc.ms));
                        let (color, word) = verdict_word(lc.verdict);
                        let pass = if r.constraints.pass {
                            "constraints met"
                        } else {
                            "constraints not met"
                        };
                        ui.label(RichText::new(format!("{word}, {pass}")).color(color));
                        ui.label(r.robust.as_ref().map_or("—".to_string(), |rb| {
                            format!(
                                "worst {:.3e}, {}/{} pass",
                                rb.worst_cost,
                                rb.variants.iter().filter(|v| v.pass).count(),
                                rb.variants.len()
                            )
                        }));
                        ui.end_row();
                    }
                });
        });
    if select.is_some() {
        t.selected = select;
    }
}

/// A speed step the predictions answer: the level before it, the change, the time after it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StepShape {
    base: f64,
    amplitude: f64,
    after_s: f64,
}

/// Where the predicted step starts in its scenario (as `sim --scenario step`).
const PREVIEW_AT_S: f64 = 0.1;

/// `params`' predicted step on `model` (full simulator, from rest, noise seed as the tuner's),
/// time from the step and gyro rate shifted to `shape.base`.
fn predicted_step(
    axis: Axis,
    model: &crate::plant::AxisModel,
    params: &FopidParams,
    shape: StepShape,
) -> Result<Vec<[f64; 2]>, String> {
    let scenario = TuneScenario::Step {
        amplitude_rad_s: shape.amplitude,
        at_s: PREVIEW_AT_S,
        duration_s: PREVIEW_AT_S + shape.after_s,
    };
    let run = full_run(axis, model, params, &scenario, SEED).map_err(|e| e.to_string())?;
    let k0 = scenario.first_scored();
    let pts: Vec<[f64; 2]> = run
        .error
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let demand = if k >= k0 { shape.amplitude } else { 0.0 };
            [(k as f64 - k0 as f64) * TS, shape.base + demand - e]
        })
        .collect();
    if run.diverged {
        return Err(format!(
            "diverges after {:.2} s",
            pts.last().map_or(0.0, |p| p[0])
        ));
    }
    Ok(pts)
}

/// The selected run's predicted step over the current controller's and the last measured step
/// of the axis (computed again only when one of them changes).
fn preview(
    t: &mut TuneUi,
    row: &TuneRow,
    controller: &ControllerUi,
    model: &ModelInUse,
    captures: &[StepRecord],
    ui: &mut egui::Ui,
) {
    let axis = t.axis;
    // A capture's label starts with its axis ("traverse speed step …").
    let measured = captures
        .iter()
        .rev()
        .find(|c| c.label.starts_with(axis.name()));
    let mut key = controller.typed_texts();
    key.push(row.id.to_string());
    key.push(model.revision.to_string());
    key.push(measured.map_or(String::new(), |m| format!("{}@{}", m.label, m.step_time_s)));
    {
        let default_amplitude = match TuneScenario::step_default() {
            TuneScenario::Step {
                amplitude_rad_s, ..
            } => amplitude_rad_s,
            _ => 0.1745,
        };
        let shape = measured
            .and_then(|m| {
                let base = *m.demand.first()?;
                let amplitude = m.reference - base;
                (amplitude.abs() > 1e-6).then(|| StepShape {
                    base,
                    amplitude,
                    after_s: m.t.last().copied().unwrap_or(1.0).clamp(0.3, 5.0),
                })
            })
            .unwrap_or(StepShape {
                base: 0.0,
                amplitude: default_amplitude,
                after_s: 1.5,
            });
        // Two full simulator runs: in the background, the last preview shown meanwhile.
        let current_params = controller.candidate();
        let run_params = row.result.best.controller.clone();
        let plant = model.model.clone();
        let measured = measured.map(|m| {
            let response = m.t.iter().zip(&m.response).map(|(&t, &y)| [t, y]).collect();
            (m.label.clone(), response)
        });
        t.preview.update(
            &key,
            &t.repaint,
            |e| Preview {
                candidate: Some(Err(e)),
                ..Preview::default()
            },
            move || Preview {
                candidate: Some(predicted_step(axis, &plant, &run_params, shape)),
                current: Some(current_params.and_then(|p| predicted_step(axis, &plant, &p, shape))),
                measured,
                demand: vec![
                    [-PREVIEW_AT_S, shape.base],
                    [0.0, shape.base],
                    [0.0, shape.base + shape.amplitude],
                    [shape.after_s, shape.base + shape.amplitude],
                ],
            },
        );
    }
    ui.strong(format!(
        "Predicted step on {}: run {} against the current controller",
        model.name, row.id
    ));
    if t.preview.is_stale(&key) {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.weak("computing the predicted step…");
        });
    }
    let Some(p) = t.preview.value() else { return };
    for (what, r) in [("run", &p.candidate), ("current controller", &p.current)] {
        if let Some(Err(e)) = r {
            ui.label(RichText::new(format!("{what}: {e}")).color(ERROR));
        }
    }
    if p.measured.is_none() {
        ui.weak(
            "No measured step of this axis yet (a speed step in the Commands tab captures one).",
        );
    }
    Plot::new(("tune_preview", axis as usize))
        .height(190.0)
        .legend(Legend::default())
        .allow_scroll(false)
        .x_axis_label("time from the step (s)")
        .y_axis_label("gyro rate (rad/s)")
        .show(ui, |plot| {
            plot.line(Line::new("demand", p.demand.clone()).style(LineStyle::dashed_dense()));
            if let Some(Ok(c)) = &p.current {
                plot.line(
                    Line::new("current controller (predicted)", c.clone())
                        .color(Color32::from_rgb(110, 160, 230)),
                );
            }
            if let Some(Ok(c)) = &p.candidate {
                plot.line(
                    Line::new(format!("run {} (predicted)", row.id), c.clone())
                        .color(Color32::from_rgb(90, 200, 110)),
                );
            }
            // Last, so the measurement shows where a prediction lies on it.
            if let Some((label, response)) = &p.measured {
                plot.line(
                    Line::new(format!("measured: {label}"), response.clone())
                        .color(Color32::from_rgb(170, 170, 170)),
                );
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fields_make_the_problem_asked_for() {
        let model = ModelInUse::shipped(Axis::Elevation);
        let controller = ControllerUi::new(Axis::Elevation);
        let mut t = TuneUi::new(Axis::Elevation);
        // The defaults: the thesis's problem, on the model in use, under GREEN.
        let (p, o, order) = t.problem(&model, &controller).unwrap();
        assert_eq!(p.model_name, "shipped elevation model");
        assert_eq!(p.structure, Structure::PiLambda);
        assert_eq!(p.bounds, ParamBounds::defaults(Structure::PiLambda));
        assert_eq!(p.constraints, Constraints::default());
        assert_eq!((o.optimizer, o.budget, order), (Optimizer::De, 5000, 5));
        // A structure change keeps the shared bounds typed and adds the new ones' defaults.
        t.bounds[0].hi = "1.5".into();
        t.set_structure(Structure::PiLambdaDmu);
        t.objective = ObjectiveKind::Specs;
        t.constrained = false;
        t.robust = Some(RobustMode::Worst);
        let (p, _, _) = t.problem(&model, &controller).unwrap();
        assert_eq!(p.bounds.params, Param::of(Structure::PiLambdaDmu));
        assert_eq!((p.bounds.hi[0], p.bounds.hi[4]), (1.5, 1.0));
        assert!(matches!(p.objective, Objective::Specs { specs } if specs.wc_hz == 5.0));
        assert_eq!(p.constraints, Constraints::none());
        assert_eq!(p.robust, Some(RobustMode::Worst));
        // Out of range fields are named.
        t.wc_hz = "-3".into();
        assert!(t.problem(&model, &controller).unwrap_err().contains("wc"));
        t.wc_hz = "5".into();
        t.constrained = true;
        t.ms_max = "0.5".into();
        assert!(t.problem(&model, &controller).unwrap_err().contains("ms"));
    }

    #[test]
    fn a_result_loads_the_controller_fields_only() {
        let mut t = TuneUi::new(Axis::Traverse);
        t.realization = 1;
        let model = ModelInUse::shipped(Axis::Traverse);
        let controller = ControllerUi::new(Axis::Traverse);
        let (problem, _, _) = t.problem(&model, &controller).unwrap();
        let params = problem.params_at(&[0.7, 12.0, -0.8]).unwrap();
        let lc = crate::sim::loop_check::check_speed_loop(&model.model, &params).unwrap();
        let result = TuneResult {
            axis: "traverse".into(),
            model: model.name.clone(),
            scenario: String::new(),
            structure: "PI^λ".into(),
            optimizer: Optimizer::De,
            seed: 1,
            filters: None,
            best: crate::tune::run::Best {
                params: Vec::new(),
                spec: String::new(),
                controller: params.clone(),
            },
            cost: 1.0,
            cost_index: "ITSE".into(),
            search_cost: 1.0,
            constraints: crate::tune::run::ConstraintReport {
                pass: true,
                loop_check: lc,
                saturated: false,
                peak_torque_nm: 0.0,
                hf_gain_db: f64::NAN,
                checks: Vec::new(),
            },
            robust: None,
            specs: None,
            evaluations: 1,
            wall_s: 0.0,
            history: Vec::new(),
            basins: Vec::new(),
            cancelled: false,
            candidates_checked: 1,
            note: None,
        };
        let row = TuneRow {
            id: 1,
            result,
            realization: 1,
            order: 7,
            budget: 300,
            curve: Vec::new(),
        };
        let mut c = ControllerUi::new(Axis::Traverse);
        // Load leaves the band as the panel has it (as the device reported it).
        c.field_mut(AxisParam::OraLowHz).text = "0.01".into();
        c.field_mut(AxisParam::OraHighHz).text = "500".into();
        t.load_into(&row, &mut c);
        let got = c.candidate().unwrap();
        assert_eq!((got.kp, got.ki, got.lambda), (0.7, 12.0, -0.8));
        assert_eq!(got.structure, Structure::PiLambda);
        assert_eq!(got.integral.order, 7);
        assert_eq!(realization_index_of(&got), 1);
        assert!(c.fields.values().all(|f| f.acked.is_none()));
    }
}
