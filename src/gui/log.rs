//! The console log: every command sent with its ACK or NACK, and every error, in words, with
//! the wall-clock time since the console started. Bounded, newest last.

use eframe::egui;

use std::collections::VecDeque;
use std::time::Instant;

/// Entries kept.
const MAX_ENTRIES: usize = 5000;

/// What an entry reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogKind {
    Info,
    Sent,
    Ack,
    Nack,
    Error,
}

/// One line.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEntry {
    /// Seconds since the console started.
    pub t_s: f64,
    pub kind: LogKind,
    pub text: String,
}

/// The log.
#[derive(Debug, Clone)]
pub struct Log {
    start: Instant,
    entries: VecDeque<LogEntry>,
}

impl Default for Log {
    fn default() -> Self {
        Log {
            start: Instant::now(),
            entries: VecDeque::new(),
        }
    }
}

impl Log {
    /// Adds a line.
    pub fn push(&mut self, kind: LogKind, text: impl Into<String>) {
        if self.entries.len() == MAX_ENTRIES {
            self.entries.pop_front();
        }
        self.entries.push_back(LogEntry {
            t_s: self.start.elapsed().as_secs_f64(),
            kind,
            text: text.into(),
        });
    }

    /// All lines, oldest first.
    pub fn entries(&self) -> impl DoubleEndedIterator<Item = &LogEntry> {
        self.entries.iter()
    }

    /// The newest line of a kind.
    pub fn last_of(&self, kind: LogKind) -> Option<&LogEntry> {
        self.entries.iter().rev().find(|e| e.kind == kind)
    }

    /// Shows the log in a scroll area that follows the newest line.
    pub fn show(&self, ui: &mut egui::Ui) {
        egui::ScrollArea::vertical()
            .stick_to_bottom(true)
            .auto_shrink([false, false])
            .show(ui, |ui| {
                for e in &self.entries {
                    let (tag, color) = match e.kind {
                        LogKind::Info => ("info ", ui.visuals().text_color()),
                        LogKind::Sent => ("sent ", egui::Color32::from_rgb(120, 160, 220)),
                        LogKind::Ack => ("ACK  ", egui::Color32::from_rgb(90, 190, 110)),
                        LogKind::Nack => ("NACK ", egui::Color32::from_rgb(230, 150, 60)),
                        LogKind::Error => ("error", egui::Color32::from_rgb(235, 80, 80)),
                    };
                    ui.label(
                        egui::RichText::new(format!("{:9.3} s  {tag}  {}", e.t_s, e.text))
                            .monospace()
                            .color(color),
                    );
                }
            });
    }
}
