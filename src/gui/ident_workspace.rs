//! The identification workspace's state, without drawing: the FRF shown (the last sweep's, or
//! one opened from a file), the bi-quad pairs the next fit starts from (edited or dragged by
//! the user, or automatic), the identification in flight, the fit shown with its residuals, and
//! saving the identified model (never over an existing file without asking). What it asks of
//! the rest of the console — put a model in use, load one — it queues as [`IdentRequest`]s that
//! the app carries out; it reads the model in use only as the base it is handed.

use crate::analysis::FrfPoint;
use crate::ident::{Fit, FitOptions, record_sources};
use crate::link::Axis;
use crate::plant::{AxisModel, MAX_BIQUADS};
use std::path::{Path, PathBuf};

use super::frf_curves::{Curve, Residual};
use super::ident_job::{IdentJob, Identified};
use super::job::{Job, Repaint};
use super::log::{Log, LogKind};
use super::model_in_use::{ModelInUse, ModelRequest, file_name, next_revision};

/// A measured FRF and where it came from.
#[derive(Debug, Clone)]
pub struct FrfData {
    /// The axis it was measured on (the base model and the identified one are of this axis).
    pub axis: Axis,
    pub points: Vec<FrfPoint>,
    /// In words: "the traverse sweep at 10:42:07", or the file's name.
    pub origin: String,
    /// Unique per FRF shown (caches key on it).
    pub revision: u64,
    /// True for an FRF read from a file (whose axis the user states); false for a sweep's.
    pub from_file: bool,
}

/// The identified model shown in the workspace.
#[derive(Debug, Clone)]
pub struct FitShown {
    pub fit: Fit,
    pub axis: Axis,
    /// The FRF it was fitted to (its revision) and that FRF's origin.
    pub frf_revision: u64,
    pub origin: String,
    /// The base it was fitted on (the model in use then).
    pub base_name: String,
    /// "identified 2026-12-15 (unsaved)", or the file's name once saved.
    pub name: String,
    /// The revision it has as a model in use ("Use this model").
    pub revision: u64,
    pub saved_to: Option<PathBuf>,
    pub residuals: Vec<Residual>,
    pub curve: Curve,
    /// How long the identification took (wall clock of the worker).
    pub wall_s: f64,
}

impl FitShown {
    /// The fit as a model in use, by its name.
    pub fn as_model_in_use(&self) -> ModelInUse {
        ModelInUse {
            model: self.fit.model.clone(),
            name: self.name.clone(),
            revision: self.revision,
            shipped: false,
        }
    }
}

/// One bi-quad the next fit starts from, as typed (or dragged): zero and pole frequency, Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct PairEdit {
    pub zero: String,
    pub pole: String,
}

impl PairEdit {
    /// A pair from two frequencies (shown to 0.01 Hz).
    pub fn new(zero_hz: f64, pole_hz: f64) -> Self {
        PairEdit {
            zero: format!("{zero_hz:.2}"),
            pole: format!("{pole_hz:.2}"),
        }
    }

    /// The two frequencies, checked against the model schema's range.
    pub fn parse(&self, i: usize) -> Result<(f64, f64), String> {
        let one = |what: &str, s: &str| -> Result<f64, String> {
            let v: f64 = s.trim().parse().map_err(|_| {
                format!("bi-quad {}: {what} \"{}\" is not a number", i + 1, s.trim())
            })?;
            if !(v.is_finite() && (1e-3..=crate::plant::MAX_BIQUAD_FREQ_HZ).contains(&v)) {
                return Err(format!(
                    "bi-quad {}: {what} {v} Hz: allowed 0.001 to {} Hz",
                    i + 1,
                    crate::plant::MAX_BIQUAD_FREQ_HZ
                ));
            }
            Ok(v)
        };
        Ok((one("zero", &self.zero)?, one("pole", &self.pole)?))
    }
}

/// Which end of a bi-quad a marker is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    Zero,
    Pole,
}

/// What the workspace asks the app to do.
#[derive(Debug, Clone)]
pub enum IdentRequest {
    /// Put this model in use for its axis.
    UseModel(Box<ModelInUse>),
    /// Load a model file, or go back to the shipped model.
    Model(ModelRequest),
    /// The fit with this revision was saved as `name`: rename the model in use if it is it.
    Renamed {
        axis: Axis,
        revision: u64,
        name: String,
    },
}

/// An identification in flight and what it was started on.
#[derive(Debug)]
struct Running {
    job: IdentJob,
    axis: Axis,
    frf_revision: u64,
    origin: String,
    base_name: String,
}

/// The workspace.
#[derive(Debug, Default)]
pub struct IdentWorkspace {
    pub frf: Option<FrfData>,
    /// The axis an FRF opened from a file is taken to be of.
    pub file_axis: Option<Axis>,
    /// Starting pairs of the next fit; used only when `manual`.
    pub pairs: Vec<PairEdit>,
    /// True once the user edited, dragged, added or removed a pair: the next fit starts from
    /// `pairs` with their count fixed. False: pairs detected from the FRF, count by BIC.
    pub manual: bool,
    running: Option<Running>,
    pub fit: Option<FitShown>,
    /// The last failure (identification, file), in words.
    pub error: Option<String>,
    /// The marker being dragged: (pair index, which end).
    pub dragging: Option<(usize, Marker)>,
    /// Where each marker was drawn last frame (screen points), for hit tests and tests.
    pub marker_screen: Vec<(usize, Marker, eframe::egui::Pos2)>,
    /// A save that would replace this file, waiting for the user's answer.
    pub confirm_overwrite: Option<PathBuf>,
    open_dialog: Option<Job<Option<PathBuf>>>,
    save_dialog: Option<Job<Option<PathBuf>>>,
    /// Where the workspace's jobs ask for a frame (the app's, or attached by the view).
    pub(crate) repaint: Repaint,
    /// Requests for the app, drained each frame.
    pub requests: Vec<IdentRequest>,
    /// The model in use's curve over the FRF's band: (model revision, FRF revision, curve).
    base_curve: Option<(u64, u64, Curve)>,
}

impl IdentWorkspace {
    /// Shows `frf` (a new sweep, or a file): the previous fit no longer belongs to what is
    /// shown and is dropped; the starting pairs stay.
    pub fn set_frf(&mut self, axis: Axis, points: Vec<FrfPoint>, origin: String) {
        self.frf = Some(FrfData {
            axis,
            points,
            origin,
            revision: next_revision(),
            from_file: false,
        });
        self.fit = None;
        self.error = None;
        self.dragging = None;
    }

    /// Opens an FRF file (`ident::load_frf`: the JSON of `sim --json`, or a CSV) as an FRF of
    /// `axis`.
    pub fn open_frf_file(&mut self, path: &Path, axis: Axis) -> Result<usize, String> {
        let points = crate::ident::load_frf(path).map_err(|e| e.to_string())?;
        let n = points.len();
        self.set_frf(axis, points, file_name(path));
        if let Some(f) = &mut self.frf {
            f.from_file = true;
        }
        Ok(n)
    }

    /// True while an identification runs.
    pub fn is_running(&self) -> bool {
        self.running.is_some()
    }

    /// Seconds the running identification has taken so far.
    pub fn running_s(&self) -> Option<f64> {
        self.running.as_ref().map(|r| r.job.elapsed().as_secs_f64())
    }

    /// What the next fit is told: automatic, or the typed pairs with their count.
    pub fn fit_options(&self) -> Result<FitOptions, String> {
        if !self.manual {
            return Ok(FitOptions::default());
        }
        let pairs = self
            .pairs
            .iter()
            .enumerate()
            .map(|(i, p)| p.parse(i))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(FitOptions {
            biquads: Some(pairs.len()),
            init: (!pairs.is_empty()).then_some(pairs),
            ..FitOptions::default()
        })
    }

    /// Starts identifying the FRF shown on `base` (the model in use of its axis).
    pub fn start_identify(&mut self, base: &ModelInUse) -> Result<(), String> {
        let frf = self.frf.as_ref().ok_or("no FRF to identify")?;
        if base.axis() != frf.axis {
            return Err(format!(
                "the base model is of the {} axis, the FRF of the {}",
                base.axis(),
                frf.axis
            ));
        }
        let options = self.fit_options()?;
        self.running = Some(Running {
            job: IdentJob::start(
                frf.points.clone(),
                base.model.clone(),
                options,
                &self.repaint,
            ),
            axis: frf.axis,
            frf_revision: frf.revision,
            origin: frf.origin.clone(),
            base_name: base.name.clone(),
        });
        self.error = None;
        Ok(())
    }

    /// Per-frame work (the app's `logic`): the identification's result, the file dialogs'.
    pub fn poll(&mut self, log: &mut Log) {
        if let Some(r) = &mut self.running
            && let Some(result) = r.job.poll()
        {
            let r = self.running.take().expect("running");
            match result {
                Ok(fit) => self.fit_arrived(fit, r, log),
                Err(e) => {
                    log.push(LogKind::Error, format!("identification failed: {e}"));
                    self.error = Some(e);
                }
            }
        }
        if let Some(job) = &mut self.open_dialog
            && let Some(p) = job.poll()
        {
            self.open_dialog = None;
            if let Some(p) = dialog_answer(p, log) {
                let axis = self.file_axis.unwrap_or(Axis::Traverse);
                match self.open_frf_file(&p, axis) {
                    Ok(n) => log.push(
                        LogKind::Info,
                        format!("FRF opened from {} ({n} points, as {axis})", p.display()),
                    ),
                    Err(e) => {
                        log.push(LogKind::Error, format!("FRF not opened: {e}"));
                        self.error = Some(e);
                    }
                }
            }
        }
        if let Some(job) = &mut self.save_dialog
            && let Some(p) = job.poll()
        {
            self.save_dialog = None;
            if let Some(p) = dialog_answer(p, log) {
                self.save_model(&p, false, log);
            }
        }
    }

    fn fit_arrived(&mut self, done: Identified, r: Running, log: &mut Log) {
        let Identified {
            fit,
            residuals,
            curve,
        } = done;
        let Some(frf) = self.frf.as_ref().filter(|f| f.revision == r.frf_revision) else {
            log.push(
                LogKind::Info,
                "identification finished for an FRF no longer shown: result dropped",
            );
            return;
        };
        debug_assert_eq!(residuals.len(), frf.points.len());
        let date = today();
        let rep = &fit.report;
        log.push(
            LogKind::Info,
            format!(
                "identified a {} model from {}: {} bi-quads, rms {:.3} dB / {:.2}°, worst {:.3} dB / {:.2}° ({:.2} s)",
                r.axis,
                r.origin,
                rep.biquads,
                rep.residual.rms_db,
                rep.residual.rms_deg,
                rep.residual.worst_db,
                rep.residual.worst_deg,
                rep.wall_s
            ),
        );
        // The pairs shown become the fit's, so a change starts from where it ended.
        self.pairs = fit
            .model
            .biquads
            .iter()
            .map(|b| PairEdit::new(b.zero_freq_hz, b.pole_freq_hz))
            .collect();
        self.fit = Some(FitShown {
            wall_s: rep.wall_s,
            axis: r.axis,
            frf_revision: r.frf_revision,
            origin: r.origin,
            base_name: r.base_name,
            name: format!("identified {date} (unsaved)"),
            revision: next_revision(),
            saved_to: None,
            residuals,
            curve,
            fit,
        });
    }

    /// Adds a starting pair (up to four): where the fit's residual is worst, else mid-band.
    pub fn add_pair(&mut self) {
        if self.pairs.len() >= MAX_BIQUADS {
            return;
        }
        let f = self
            .fit
            .as_ref()
            .and_then(|s| {
                s.residuals
                    .iter()
                    .max_by(|a, b| a.db.abs().total_cmp(&b.db.abs()))
                    .map(|r| r.f_hz)
            })
            .or_else(|| {
                let p = &self.frf.as_ref()?.points;
                Some((p.first()?.f_hz * p.last()?.f_hz).sqrt())
            })
            .unwrap_or(50.0);
        self.pairs.push(PairEdit::new(0.9 * f, f));
        self.manual = true;
    }

    /// Removes starting pair `i`.
    pub fn remove_pair(&mut self, i: usize) {
        if i < self.pairs.len() {
            self.pairs.remove(i);
            self.manual = true;
            self.dragging = None;
        }
    }

    /// Moves one end of pair `i` to `f_hz` (a drag on the plot).
    pub fn move_marker(&mut self, i: usize, which: Marker, f_hz: f64) {
        let f = f_hz.clamp(1e-3, crate::plant::MAX_BIQUAD_FREQ_HZ);
        if let Some(p) = self.pairs.get_mut(i) {
            let text = format!("{f:.2}");
            match which {
                Marker::Zero => p.zero = text,
                Marker::Pole => p.pole = text,
            }
            self.manual = true;
        }
    }

    /// Back to automatic pairs (detected from the FRF, count by BIC).
    pub fn automatic(&mut self) {
        self.manual = false;
        self.dragging = None;
    }

    /// The model in use's curve over the FRF's band (cached per model and FRF).
    pub fn base_curve(&mut self, base: &ModelInUse) -> Option<&Curve> {
        let frf = self.frf.as_ref()?;
        let fresh = self
            .base_curve
            .as_ref()
            .is_some_and(|(m, f, _)| *m == base.revision && *f == frf.revision);
        if !fresh {
            self.base_curve = Some((
                base.revision,
                frf.revision,
                super::frf_curves::curve(&base.model, &frf.points),
            ));
        }
        self.base_curve.as_ref().map(|(_, _, c)| c)
    }

    /// Opens the FRF file dialog (never in tests).
    pub fn open_frf_dialog(&mut self, axis: Axis) {
        self.file_axis = Some(axis);
        self.open_dialog = Some(Job::spawn("frf-dialog", &self.repaint, |_| {
            rfd::FileDialog::new()
                .set_title("Open a measured FRF")
                .add_filter("FRF (sim --json, CSV)", &["json", "csv"])
                .pick_file()
        }));
    }

    /// Opens the save dialog for the fit (never in tests).
    pub fn save_dialog(&mut self) {
        let Some(fit) = &self.fit else { return };
        let name = format!("{}-identified.json", fit.axis);
        self.save_dialog = Some(Job::spawn("model-dialog", &self.repaint, |_| {
            rfd::FileDialog::new()
                .set_title("Save the identified model")
                .add_filter("model JSON", &["json"])
                .set_file_name(name)
                .save_file()
        }));
    }

    /// Writes the fit as a model file at `path`. An existing file is replaced only when
    /// `overwrite` (the user confirmed); otherwise the question is put and nothing is written.
    pub fn save_model(&mut self, path: &Path, overwrite: bool, log: &mut Log) {
        let Some(fit) = &mut self.fit else {
            log.push(LogKind::Error, "no identified model to save");
            return;
        };
        if path.exists() && !overwrite {
            self.confirm_overwrite = Some(path.to_path_buf());
            return;
        }
        self.confirm_overwrite = None;
        let mut model: AxisModel = fit.fit.model.clone();
        record_sources(
            &mut model,
            &fit.fit.report,
            &fit.origin,
            &fit.base_name,
            &today(),
        );
        let text = model.to_json_string() + "\n";
        // Atomic: a failed save leaves the old file (or none), never a partial one; without
        // `overwrite` a file that appeared meanwhile is not replaced either.
        match crate::output::write_file(path, overwrite, text.as_bytes()) {
            Ok(()) => {
                let name = file_name(path);
                log.push(
                    LogKind::Info,
                    format!("identified {} model saved to {}", fit.axis, path.display()),
                );
                fit.name = name.clone();
                fit.saved_to = Some(path.to_path_buf());
                self.requests.push(IdentRequest::Renamed {
                    axis: fit.axis,
                    revision: fit.revision,
                    name,
                });
            }
            Err(e) => log.push(
                LogKind::Error,
                format!("model not saved to {}: {e}", path.display()),
            ),
        }
    }

    /// The user answered the overwrite question.
    pub fn answer_overwrite(&mut self, replace: bool, log: &mut Log) {
        let Some(p) = self.confirm_overwrite.take() else {
            return;
        };
        if replace {
            self.save_model(&p, true, log);
        } else {
            log.push(
                LogKind::Info,
                format!("{} exists: not replaced (save cancelled)", p.display()),
            );
        }
    }
}

/// Today's date, YYYY-MM-DD (UTC).
fn today() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()[..10].to_string()
}

/// The path a file dialog answered, or `None` (cancelled, or the dialog's thread failed:
/// logged).
fn dialog_answer(answer: Result<Option<PathBuf>, String>, log: &mut Log) -> Option<PathBuf> {
    answer.unwrap_or_else(|e| {
        log.push(LogKind::Error, format!("file dialog: {e}"));
        None
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Axis as PlantAxis;

    fn frf_of(model: &AxisModel) -> Vec<FrfPoint> {
        use crate::ident::model_response;
        const TS: f64 = crate::sim::axis::TS;
        (0..100)
            .map(|k| {
                let f = 5.0 + 2.0 * k as f64;
                let g = model_response(model, f, TS);
                FrfPoint {
                    f_hz: f,
                    mag_db: 20.0 * g.norm().log10(),
                    phase_deg: g.arg().to_degrees(),
                    coherence: 1.0,
                }
            })
            .collect()
    }

    #[test]
    fn pairs_become_the_fits_options_and_a_save_never_replaces_silently() {
        let mut ws = IdentWorkspace::default();
        assert_eq!(ws.fit_options().unwrap(), FitOptions::default());
        ws.frf = Some(FrfData {
            axis: Axis::Traverse,
            points: frf_of(&AxisModel::default_for(PlantAxis::Traverse)),
            origin: "test".into(),
            revision: 1,
            from_file: true,
        });
        ws.add_pair();
        ws.move_marker(0, Marker::Pole, 33.0);
        ws.move_marker(0, Marker::Zero, 27.5);
        let o = ws.fit_options().unwrap();
        assert_eq!((o.biquads, o.init), (Some(1), Some(vec![(27.5, 33.0)])));
        ws.pairs[0].zero = "x".into();
        assert!(ws.fit_options().unwrap_err().contains("not a number"));
        ws.remove_pair(0);
        assert_eq!(ws.fit_options().unwrap().biquads, Some(0));
        ws.automatic();
        assert_eq!(ws.fit_options().unwrap(), FitOptions::default());
        // Saving: nothing to save yet; then an existing file is asked about, not replaced.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.json");
        std::fs::write(&p, "keep").unwrap();
        let mut log = Log::default();
        ws.save_model(&p, false, &mut log);
        assert!(ws.confirm_overwrite.is_none());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "keep");
    }
}
