//! The Bode tab: a choice between the identification workspace (the measured FRF, its fit,
//! residuals and bi-quads: [`super::ident_view`]) and the speed loop's Bode plot (the typed
//! controller × the model in use: [`super::loop_bode`]). It hands each view only the parts of
//! the app that view reads and writes.

use eframe::egui;

use super::app::BenchApp;
use super::ident_view::{self, IdentContext};
use super::loop_bode::{self, LoopContext};
use crate::link::Axis;

/// Which view the Bode tab shows.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum BodeView {
    /// The plant's FRF and its identification.
    #[default]
    Identification,
    /// The speed loop: open loop with margins, closed loop, sensitivity.
    Loop,
}

/// Draws the tab.
pub fn show(app: &mut BenchApp, ui: &mut egui::Ui) {
    let axis = Axis::ALL[app.settings.axis.min(1)];
    ui.horizontal(|ui| {
        ui.selectable_value(
            &mut app.settings.bode_view,
            BodeView::Identification,
            "Plant FRF and identification",
        );
        ui.selectable_value(
            &mut app.settings.bode_view,
            BodeView::Loop,
            format!("Speed loop ({axis}): controller × model in use"),
        );
    });
    ui.separator();
    match app.settings.bode_view {
        BodeView::Identification => ident_view::show(
            IdentContext {
                ws: &mut app.ident,
                models: &app.models,
                log: &mut app.log,
            },
            ui,
        ),
        BodeView::Loop => loop_bode::show(
            LoopContext {
                cache: &mut app.loop_bode[axis as usize],
                controller: &mut app.controller[axis as usize],
                model: app.models.get(axis),
            },
            ui,
        ),
    }
}
