//! The test channel: which signals the 1 kHz channel carries and its rate divider, with a
//! live bar of bytes per frame against the line's budget (computed by the link's
//! `frame_budget`). A selection over budget cannot be sent, nor any on a read-only source (a
//! replay: its test channel is the recorded one).

use eframe::egui;

use super::source_view::SourceView;
use crate::link::{Budget, ChannelConfig, SIGNALS, SignalId, frame_budget};
use egui::{Color32, RichText};
use std::collections::BTreeSet;

/// The test channel panel.
#[derive(Debug, Clone)]
pub struct ChannelUi {
    pub selected: BTreeSet<u8>,
    pub divider: u16,
    /// The configuration the device acknowledged, with its id.
    pub applied: Option<(u8, ChannelConfig)>,
    pub error: Option<String>,
}

impl ChannelUi {
    /// A panel with a selection (unknown ids dropped) and a divider (≥ 1).
    pub fn new(signals: &[u8], divider: u16) -> Self {
        let selected = signals
            .iter()
            .copied()
            .filter(|&s| SignalId(s).info().is_some())
            .collect();
        ChannelUi {
            selected,
            divider: divider.max(1),
            applied: None,
            error: None,
        }
    }

    /// The selection as (ids, divider), for the settings.
    pub fn selection(&self) -> (Vec<u8>, u16) {
        (self.selected.iter().copied().collect(), self.divider)
    }

    /// The selection as a configuration and its budget at `baud`.
    pub fn budget(&self, baud: u32) -> Result<(ChannelConfig, Budget), String> {
        let ids: Vec<SignalId> = self.selected.iter().map(|&s| SignalId(s)).collect();
        let cfg = ChannelConfig::new(self.divider, &ids).map_err(|e| e.to_string())?;
        Ok((cfg, frame_budget(&cfg, baud)))
    }

    /// The configuration to send, or why it cannot be sent (over budget, invalid).
    pub fn config(&self, baud: u32) -> Result<ChannelConfig, String> {
        let (cfg, b) = self.budget(baud)?;
        b.check(&cfg)?;
        Ok(cfg)
    }
}

/// What the panel reads and changes: its selection, and the source (its line rate, whether
/// it can be sent to).
pub struct ChannelContext<'a> {
    pub channel: &'a mut ChannelUi,
    pub source: SourceView<'a>,
}

/// What the panel asks the app for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChannelRequest {
    /// Send the selection to the device (`ConfigureChannel`).
    Send,
}

/// Draws the panel; returns what the app must do.
pub fn show(cx: ChannelContext<'_>, ui: &mut egui::Ui) -> Vec<ChannelRequest> {
    let ChannelContext { channel, source } = cx;
    let mut requests = Vec::new();
    ui.heading("Test channel");
    let baud = source.baud;
    ui.horizontal(|ui| {
        let l = ui.label("rate divider (frame every n ms):");
        ui.add(egui::DragValue::new(&mut channel.divider).range(1..=1000))
            .labelled_by(l.id);
    });
    match channel.budget(baud) {
        Ok((cfg, b)) => {
            let usable = b
                .capacity_per_frame
                .saturating_sub(b.reserve_per_frame)
                .max(1);
            let used = b.bytes_per_frame;
            let frac = used as f32 / usable as f32;
            let color = if b.fits {
                Color32::from_rgb(70, 150, 90)
            } else {
                Color32::from_rgb(200, 60, 50)
            };
            ui.add(
                egui::ProgressBar::new(frac.min(1.0))
                    .fill(color)
                    .text(format!(
                        "{used} / {usable} bytes per {} ms frame",
                        cfg.divider
                    )),
            );
            ui.weak(format!(
                "{} signals, worst case with framing; the line carries {} B per frame at {baud} baud, {} B of them reserved for replies",
                cfg.signals().len(),
                b.capacity_per_frame,
                b.reserve_per_frame
            ));
            if let Err(e) = b.check(&cfg) {
                ui.label(RichText::new(e).color(Color32::from_rgb(235, 90, 80)));
            }
            ui.horizontal(|ui| {
                let read_only = source.read_only();
                let can = b.fits && source.has_connection() && read_only.is_none();
                let why_not = match read_only {
                    Some(why) => format!("{why}: the test channel is as recorded"),
                    None if !source.has_connection() => "connect to a device first".into(),
                    None => "the selection is over the line's budget".into(),
                };
                if ui
                    .add_enabled(can, egui::Button::new("Send to device"))
                    .on_disabled_hover_text(why_not)
                    .clicked()
                {
                    channel.error = None;
                    requests.push(ChannelRequest::Send);
                }
                if ui.button("Standard set").clicked() {
                    channel.selected = super::app::default_channel().iter().map(|s| s.0).collect();
                }
            });
        }
        Err(e) => {
            ui.label(RichText::new(e).color(Color32::from_rgb(235, 90, 80)));
        }
    }
    if let Some(e) = &channel.error {
        ui.colored_label(
            Color32::from_rgb(230, 150, 60),
            format!("device refused: {e}"),
        );
    }
    match &channel.applied {
        Some((id, c)) => ui.label(format!(
            "in force: configuration {id}, {} signals, divider {}",
            c.signals().len(),
            c.divider
        )),
        None => ui.weak("in force: nothing acknowledged yet"),
    };
    ui.separator();
    signal_groups(ui, channel, source);
    requests
}

/// The signals by group, each a checkbox (simulator-only ones disabled on a device).
fn signal_groups(ui: &mut egui::Ui, channel: &mut ChannelUi, source: SourceView<'_>) {
    let sim = source.is_simulated();
    for group in ["traverse.", "elevation.", ""] {
        let title = match group {
            "traverse." => "Traverse",
            "elevation." => "Elevation",
            _ => "Global",
        };
        egui::CollapsingHeader::new(title)
            .default_open(group != "elevation.")
            .show(ui, |ui| {
                for s in SIGNALS.iter().filter(|s| {
                    if group.is_empty() {
                        !s.name.contains('.')
                    } else {
                        s.name.starts_with(group)
                    }
                }) {
                    let mut on = channel.selected.contains(&s.id.0);
                    let label = format!(
                        "{} ({}, {} B){}",
                        s.name.trim_start_matches(group),
                        s.unit,
                        s.wire.size(),
                        if s.sim_only {
                            " — simulator only"
                        } else {
                            ""
                        }
                    );
                    let enabled = !s.sim_only || sim || !source.has_connection();
                    if ui
                        .add_enabled(enabled, egui::Checkbox::new(&mut on, label))
                        .on_hover_text(s.description)
                        .changed()
                    {
                        if on {
                            channel.selected.insert(s.id.0);
                        } else {
                            channel.selected.remove(&s.id.0);
                        }
                    }
                }
            });
    }
}
