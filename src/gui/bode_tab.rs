//! The Bode tab: a choice between the identification workspace (the measured FRF, its fit,
//! residuals and bi-quads: [`super::ident_view`]) and the speed loop's Bode plot (the typed
//! controller × the model in use: [`super::loop_bode`]). It reads a [`BodeContext`] and hands
//! each view only the parts of it that view reads and writes; the workspace's wishes go back
//! to the app as its `requests`.

use eframe::egui;

use super::controller::ControllerUi;
use super::ident_view::{self, IdentContext};
use super::ident_workspace::IdentWorkspace;
use super::log::Log;
use super::loop_bode::{self, LoopBode, LoopContext};
use super::model_in_use::ModelsInUse;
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

/// What the tab reads and changes.
pub struct BodeContext<'a> {
    /// The view shown (a setting kept between runs).
    pub view: &'a mut BodeView,
    /// The selected axis (of the loop view).
    pub axis: Axis,
    pub ident: &'a mut IdentWorkspace,
    pub models: &'a ModelsInUse,
    /// The loop's cached figures and the controller typed, of `axis`.
    pub loop_bode: &'a mut LoopBode,
    pub controller: &'a mut ControllerUi,
    pub log: &'a mut Log,
}

/// Draws the tab.
pub fn show(cx: BodeContext<'_>, ui: &mut egui::Ui) {
    let BodeContext {
        view,
        axis,
        ident,
        models,
        loop_bode,
        controller,
        log,
    } = cx;
    ui.horizontal(|ui| {
        ui.selectable_value(
            &mut *view,
            BodeView::Identification,
            "Plant FRF and identification",
        );
        ui.selectable_value(
            &mut *view,
            BodeView::Loop,
            format!("Speed loop ({axis}): controller × model in use"),
        );
    });
    ui.separator();
    match *view {
        BodeView::Identification => ident_view::show(
            IdentContext {
                ws: ident,
                models,
                log,
            },
            ui,
        ),
        BodeView::Loop => loop_bode::show(
            LoopContext {
                cache: loop_bode,
                controller,
                model: models.get(axis),
            },
            ui,
        ),
    }
}
