//! The model in use, one per axis: the single place the closed-loop check, the loop's Bode
//! plot, the identification's base and the simulated gimbal take their axis model from, with
//! the name every view shows beside what it computed from it ("shipped traverse model", a
//! file's name, "identified 2026-12-15 (unsaved)"). Changing it is the app's job
//! ([`super::app::BenchApp::use_model`]); this module holds the values, loads model files and
//! draws the one-line "Model in use" row with its Load model… / Use shipped model buttons.

use eframe::egui;

use super::job::{Job, Repaint};
use crate::link::Axis;
use crate::plant::AxisModel;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Revisions handed out so far (every model put in use gets a new one; caches key on it).
static REVISIONS: AtomicU64 = AtomicU64::new(1);

/// A fresh revision number.
pub fn next_revision() -> u64 {
    REVISIONS.fetch_add(1, Ordering::Relaxed)
}

/// An axis model and the name it is shown by.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInUse {
    pub model: AxisModel,
    pub name: String,
    /// Unique to this model value: what a cached figure was computed from.
    pub revision: u64,
    /// True for the axis's built-in model.
    pub shipped: bool,
}

impl ModelInUse {
    /// The axis's shipped model (`assets/models/*.json`).
    pub fn shipped(axis: Axis) -> Self {
        ModelInUse {
            model: AxisModel::default_for(axis),
            name: format!("shipped {axis} model"),
            revision: next_revision(),
            shipped: true,
        }
    }

    /// A model with a name (an identified one, or one read from a file).
    pub fn named(model: AxisModel, name: impl Into<String>) -> Self {
        ModelInUse {
            model,
            name: name.into(),
            revision: next_revision(),
            shipped: false,
        }
    }

    /// Reads a model file for `axis`; refuses a file of the other axis, naming both.
    pub fn from_file(axis: Axis, path: &Path) -> Result<Self, String> {
        let model = AxisModel::load(path).map_err(|e| e.to_string())?;
        if model.axis != axis {
            return Err(format!(
                "{} is a model of the {} axis, not the {axis}: choose the {} axis to use it",
                path.display(),
                model.axis,
                model.axis
            ));
        }
        Ok(Self::named(model, file_name(path)))
    }

    /// The axis this model is of.
    pub fn axis(&self) -> Axis {
        self.model.axis
    }
}

/// The last component of a path, for a model's name.
pub fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// What the model row asks the app to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelRequest {
    /// Open the file dialog and load a model file for the axis.
    Load(Axis),
    /// Go back to the axis's shipped model.
    UseShipped(Axis),
}

/// The models in use of both axes, and the model-file dialog in flight.
#[derive(Debug)]
pub struct ModelsInUse {
    axes: [ModelInUse; 2],
    dialog: Option<(Axis, Job<Option<PathBuf>>)>,
}

impl Default for ModelsInUse {
    fn default() -> Self {
        ModelsInUse {
            axes: [
                ModelInUse::shipped(Axis::Traverse),
                ModelInUse::shipped(Axis::Elevation),
            ],
            dialog: None,
        }
    }
}

impl ModelsInUse {
    /// The model in use of `axis`.
    pub fn get(&self, axis: Axis) -> &ModelInUse {
        &self.axes[axis as usize]
    }

    /// Replaces the model in use of its axis; returns the one it replaced.
    pub fn set(&mut self, m: ModelInUse) -> ModelInUse {
        let i = m.axis() as usize;
        std::mem::replace(&mut self.axes[i], m)
    }

    /// Renames the model in use of `axis` if it is still `revision` (a fit saved to a file
    /// after it was put in use); true when it was.
    pub fn rename(&mut self, axis: Axis, revision: u64, name: &str) -> bool {
        let m = &mut self.axes[axis as usize];
        if m.revision == revision {
            m.name = name.to_string();
            true
        } else {
            false
        }
    }

    /// Both models, traverse first (what a simulated gimbal is built on).
    pub fn models(&self) -> [AxisModel; 2] {
        [self.axes[0].model.clone(), self.axes[1].model.clone()]
    }

    /// Both names, traverse first.
    pub fn names(&self) -> [String; 2] {
        [self.axes[0].name.clone(), self.axes[1].name.clone()]
    }

    /// Opens the model-file dialog for `axis` as a background job (never in tests).
    pub fn open_dialog(&mut self, axis: Axis, repaint: &Repaint) {
        let job = Job::spawn("model-dialog", repaint, move |_| {
            rfd::FileDialog::new()
                .set_title(format!("Load a {axis} model"))
                .add_filter("model JSON", &["json"])
                .pick_file()
        });
        self.dialog = Some((axis, job));
    }

    /// The file the dialog returned, when it has (`Ok(None)`: cancelled; `Err`: the dialog's
    /// thread failed).
    pub fn poll_dialog(&mut self) -> Option<(Axis, Result<Option<PathBuf>, String>)> {
        let (axis, job) = self.dialog.as_mut()?;
        let r = job.poll()?;
        let axis = *axis;
        self.dialog = None;
        Some((axis, r))
    }
}

/// The "Model in use" row of `axis`: its name and the Load model… / Use shipped model buttons.
pub fn show_row(ui: &mut egui::Ui, axis: Axis, m: &ModelInUse) -> Option<ModelRequest> {
    let mut request = None;
    ui.horizontal_wrapped(|ui| {
        ui.label(format!("Model in use ({axis}):"));
        ui.strong(&m.name).on_hover_text(format!(
            "J = {} kg·m², delay {} ms, {} bi-quads: {}",
            m.model.inertia_kg_m2,
            m.model.delay_s * 1e3,
            m.model.biquads.len(),
            m.model
                .biquads
                .iter()
                .map(|b| format!("{:.1}/{:.1} Hz", b.zero_freq_hz, b.pole_freq_hz))
                .collect::<Vec<_>>()
                .join(", ")
        ));
        if ui
            .button("Load model…")
            .on_hover_text("Use a model file (gimbal-bench ident writes them) for this axis")
            .clicked()
        {
            request = Some(ModelRequest::Load(axis));
        }
        if ui
            .add_enabled(!m.shipped, egui::Button::new("Use shipped model"))
            .on_hover_text("Go back to the built-in model of this axis")
            .clicked()
        {
            request = Some(ModelRequest::UseShipped(axis));
        }
    });
    request
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_model_per_axis_renamed_only_while_it_is_in_use() {
        let mut ms = ModelsInUse::default();
        assert_eq!(ms.get(Axis::Traverse).name, "shipped traverse model");
        assert!(ms.get(Axis::Elevation).shipped);
        let mut m = AxisModel::default_for(Axis::Traverse);
        m.inertia_kg_m2 = 0.07;
        let fit = ModelInUse::named(m, "identified 2026-12-15 (unsaved)");
        let rev = fit.revision;
        let old = ms.set(fit);
        assert!(old.shipped);
        assert_eq!(ms.models()[0].inertia_kg_m2, 0.07);
        assert!(ms.rename(Axis::Traverse, rev, "t.json"));
        assert_eq!(ms.names()[0], "t.json");
        ms.set(ModelInUse::shipped(Axis::Traverse));
        assert!(!ms.rename(Axis::Traverse, rev, "other.json"));
    }

    #[test]
    fn a_model_file_of_the_other_axis_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("el.json");
        std::fs::write(&p, AxisModel::default_for(Axis::Elevation).to_json_string()).unwrap();
        let e = ModelInUse::from_file(Axis::Traverse, &p).unwrap_err();
        assert!(e.contains("elevation axis, not the traverse"), "{e}");
        let m = ModelInUse::from_file(Axis::Elevation, &p).unwrap();
        assert_eq!((m.name.as_str(), m.shipped), ("el.json", false));
    }
}
