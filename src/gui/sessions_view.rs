//! The Sessions view (central tab "Sessions"): the sessions under `sessions/` and under any
//! folder opened with "Open folder…", listed by [`crate::session::library`] from their
//! manifests (off the UI thread: a folder of hundreds of manifests never stalls the window).
//! A table sortable by clicking a header, a text filter, per-session notes and tags saved to the
//! session's sidecar file, a damaged session's recovery (what the reader recovers and why, also
//! checked off the UI thread), and the requests the app carries out: open one session (a
//! replay) or compare two.
//!
//! The view owns only its own state; it reaches the rest of the console through
//! [`SessionsView::requests`], which the app drains after each frame.

use std::path::{Path, PathBuf};

use super::job::{Job, Repaint};
use eframe::egui;
use egui::{Color32, RichText};

use crate::session::Recovery;
use crate::session::library::{
    self, Annotations, Column, Condition, Listing, SessionEntry, SessionInfo,
};

/// What the view asks the app to do.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LibraryRequest {
    /// Open one whole session in the review workspace.
    Open(PathBuf),
    /// Replay one session at its recorded pace through the live views.
    Replay(PathBuf),
    /// Compare two sessions' steps side by side in the review workspace.
    Compare(PathBuf, PathBuf),
}

/// The notes and tags being edited for one session.
#[derive(Debug, Clone, PartialEq)]
pub struct Editor {
    pub dir: PathBuf,
    pub notes: String,
    /// Tags as typed, comma-separated.
    pub tags: String,
    /// The last save's outcome.
    pub message: Option<Result<String, String>>,
}

/// A recovery check of one session (`SessionReader::open`, which reads the whole recording).
struct RecoveryCheck {
    dir: PathBuf,
    job: Option<Job<Result<Recovery, String>>>,
    result: Option<Result<Recovery, String>>,
}

/// The Sessions view's state.
pub struct SessionsView {
    /// The folders listed: `sessions/` first, then those the user opened.
    roots: Vec<PathBuf>,
    /// Every readable or unreadable folder of every root, in the current order.
    pub entries: Vec<SessionEntry>,
    /// Roots that could not be listed, in words.
    pub root_errors: Vec<String>,
    /// Folders beyond the library's bound, not read.
    pub left_out: usize,
    pub filter: String,
    pub sort: Column,
    pub ascending: bool,
    /// Checked sessions (at most two: what Compare takes), oldest first.
    pub selected: Vec<PathBuf>,
    pub editor: Option<Editor>,
    /// Requests for the app, drained after each frame.
    pub requests: Vec<LibraryRequest>,
    listing: Option<Job<Vec<Result<Listing, String>>>>,
    loaded: bool,
    dialog: Option<Job<Option<PathBuf>>>,
    recovery: Option<RecoveryCheck>,
    /// Where the view's jobs ask for a frame (the app's, or attached when shown).
    pub(crate) repaint: Repaint,
}

impl SessionsView {
    /// A view of `home` (the console's `sessions/`), listed when first shown.
    pub fn new(home: PathBuf) -> Self {
        SessionsView {
            roots: vec![home],
            entries: Vec::new(),
            root_errors: Vec::new(),
            left_out: 0,
            filter: String::new(),
            sort: Column::Started,
            ascending: false,
            selected: Vec::new(),
            editor: None,
            requests: Vec::new(),
            listing: None,
            loaded: false,
            dialog: None,
            recovery: None,
            repaint: Repaint::default(),
        }
    }

    /// The folder new recordings go to.
    pub fn home(&self) -> &Path {
        &self.roots[0]
    }

    /// The folders listed.
    pub fn roots(&self) -> &[PathBuf] {
        &self.roots
    }

    /// Makes `home` the folder new recordings go to (and the first one listed).
    pub fn set_home(&mut self, home: PathBuf) {
        self.roots[0] = home;
        if self.loaded || self.listing.is_some() {
            self.refresh();
        }
    }

    /// Adds a folder to the list (once) and lists again.
    pub fn add_root(&mut self, dir: PathBuf) {
        if !self.roots.contains(&dir) {
            self.roots.push(dir);
        }
        self.refresh();
    }

    /// Lists every root again, as a background job.
    pub fn refresh(&mut self) {
        let roots = self.roots.clone();
        self.listing = Some(Job::spawn("sessions-list", &self.repaint, move |_| {
            roots
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    // No home folder yet is no sessions yet: the first recording makes it.
                    if i == 0 && !r.exists() {
                        return Ok(Listing {
                            root: r.clone(),
                            ..Listing::default()
                        });
                    }
                    library::list_sessions(r).map_err(|e| e.to_string())
                })
                .collect()
        }));
    }

    /// Lists again if the list was shown before (e.g. a recording just closed).
    pub fn refresh_if_shown(&mut self) {
        if self.loaded {
            self.refresh();
        }
    }

    /// True while the listing, a recovery check or the folder dialog is running (what a test
    /// waits for; the jobs ask for their own repaints).
    pub fn is_waiting(&self) -> bool {
        self.listing.is_some()
            || self.dialog.is_some()
            || self.recovery.as_ref().is_some_and(|r| r.job.is_some())
    }

    /// True while listing.
    pub fn is_listing(&self) -> bool {
        self.listing.is_some()
    }

    /// Takes in what the background work finished.
    pub fn poll(&mut self) {
        if let Some(job) = &mut self.listing
            && let Some(all) = job.poll()
        {
            self.listing = None;
            let all = all.unwrap_or_else(|e| vec![Err(format!("cannot list the sessions: {e}"))]);
            self.loaded = true;
            self.entries.clear();
            self.root_errors.clear();
            self.left_out = 0;
            for r in all {
                match r {
                    Ok(l) => {
                        self.entries.extend(l.entries);
                        self.left_out += l.left_out;
                    }
                    Err(e) => self.root_errors.push(e),
                }
            }
            library::sort(&mut self.entries, self.sort, self.ascending);
            // A selection or an edit of a session that went away goes with it.
            let present = |d: &PathBuf| self.entries.iter().any(|e| &e.dir == d);
            self.selected.retain(present);
            if self.editor.as_ref().is_some_and(|e| !present(&e.dir)) {
                self.editor = None;
            }
        }
        if let Some(job) = &mut self.dialog
            && let Some(picked) = job.poll()
        {
            self.dialog = None;
            let picked = picked.unwrap_or_else(|e| {
                self.root_errors.push(format!("folder dialog: {e}"));
                None
            });
            if let Some(dir) = picked {
                self.add_root(dir);
            }
        }
        if let Some(check) = &mut self.recovery
            && let Some(job) = &mut check.job
            && let Some(r) = job.poll()
        {
            check.job = None;
            check.result = Some(r.and_then(|r| r));
        }
    }

    /// The entry of `dir`.
    pub fn entry(&self, dir: &Path) -> Option<&SessionEntry> {
        self.entries.iter().find(|e| e.dir == dir)
    }

    /// Sorts by `column`; the same column again reverses the order.
    pub fn sort_by(&mut self, column: Column) {
        if self.sort == column {
            self.ascending = !self.ascending;
        } else {
            self.sort = column;
            self.ascending = true;
        }
        library::sort(&mut self.entries, self.sort, self.ascending);
    }

    /// Checks or unchecks a session; checking a third drops the oldest (Compare takes two).
    /// A checked session becomes the one whose notes are edited.
    pub fn toggle(&mut self, dir: &Path) {
        if let Some(i) = self.selected.iter().position(|d| d == dir) {
            self.selected.remove(i);
            return;
        }
        self.selected.push(dir.to_path_buf());
        if self.selected.len() > 2 {
            self.selected.remove(0);
        }
        self.edit(dir);
    }

    /// Starts editing the notes and tags of `dir` (as last saved).
    pub fn edit(&mut self, dir: &Path) {
        if self.editor.as_ref().is_some_and(|e| e.dir == dir) {
            return;
        }
        let Some(Ok(info)) = self.entry(dir).map(|e| e.info.clone()) else {
            return;
        };
        self.editor = Some(Editor {
            dir: dir.to_path_buf(),
            notes: info.annotations.notes.clone(),
            tags: info.annotations.tags.join(", "),
            message: None,
        });
        // What a damaged session recovers needs its whole recording read: in the background.
        if info.condition != Condition::Clean {
            let d = dir.to_path_buf();
            let job = Job::spawn("sessions-recovery", &self.repaint, move |_| {
                crate::session::SessionReader::open(&d)
                    .map(|r| r.recovery)
                    .map_err(|e| format!("{e:#}"))
            });
            self.recovery = Some(RecoveryCheck {
                dir: dir.to_path_buf(),
                job: Some(job),
                result: None,
            });
        }
    }

    /// Saves the edited notes and tags to the session's sidecar; the outcome is shown under
    /// the editor and returned.
    pub fn save_editor(&mut self) -> Result<(), String> {
        let Some(ed) = &mut self.editor else {
            return Err("no session chosen".into());
        };
        let a = Annotations {
            notes: ed.notes.clone(),
            tags: Annotations::parse_tags(&ed.tags),
        };
        let r = library::save_annotations(&ed.dir, &a).map_err(|e| e.to_string());
        ed.message = Some(
            r.clone()
                .map(|_| format!("saved to {}", library::ANNOTATIONS_FILE)),
        );
        if r.is_ok() {
            ed.tags = a.tags.join(", ");
            let dir = ed.dir.clone();
            if let Some(SessionEntry { info: Ok(i), .. }) =
                self.entries.iter_mut().find(|e| e.dir == dir)
            {
                i.annotations = a;
            }
        }
        r
    }

    /// The entries the filter lets through (indexes into `entries`).
    pub fn shown(&self) -> Vec<usize> {
        library::filter(&self.entries, &self.filter)
    }

    fn open_dialog(&mut self) {
        self.dialog = Some(Job::spawn("sessions-dialog", &self.repaint, |_| {
            rfd::FileDialog::new().pick_folder()
        }));
    }

    /// The checked sessions that can be opened.
    fn openable(&self) -> Vec<PathBuf> {
        self.selected
            .iter()
            .filter(|d| self.entry(d).is_some_and(|e| e.info.is_ok()))
            .cloned()
            .collect()
    }
}

const WARN: Color32 = Color32::from_rgb(230, 150, 60);
const BAD: Color32 = Color32::from_rgb(235, 90, 80);
const GOOD: Color32 = Color32::from_rgb(90, 190, 110);

fn condition_color(c: Condition) -> Color32 {
    match c {
        Condition::Clean => GOOD,
        Condition::NotClosed => WARN,
        Condition::Damaged => BAD,
    }
}

fn count(v: Option<u64>) -> String {
    v.map_or("—".into(), |v| v.to_string())
}

/// "2026-12-15 17:12:58" from the manifest's RFC 3339 time.
fn started(i: &SessionInfo) -> String {
    i.created
        .replace('T', " ")
        .trim_end_matches('Z')
        .to_string()
}

/// The first line of the notes, shortened for a cell.
fn notes_cell(notes: &str) -> String {
    let first = notes.lines().next().unwrap_or("");
    let short: String = first.chars().take(40).collect();
    if short.len() < first.len() || notes.lines().count() > 1 {
        format!("{short}…")
    } else {
        short
    }
}

/// Draws the view.
pub fn show(view: &mut SessionsView, ui: &mut egui::Ui) {
    view.repaint.attach(ui.ctx());
    if !view.loaded && view.listing.is_none() {
        view.refresh();
    }
    ui.horizontal(|ui| {
        ui.heading("Sessions");
        let roots: Vec<String> = view.roots.iter().map(|r| r.display().to_string()).collect();
        ui.weak(format!("in {}", roots.join(", ")));
        if ui
            .add_enabled(view.dialog.is_none(), egui::Button::new("Open folder…"))
            .on_hover_text("List the sessions of another folder too")
            .clicked()
        {
            view.open_dialog();
        }
        if ui
            .add_enabled(view.listing.is_none(), egui::Button::new("Refresh"))
            .clicked()
        {
            view.refresh();
        }
        if view.listing.is_some() {
            ui.spinner();
            ui.label("listing…");
        }
    });
    let shown = view.shown();
    let sessions = view.entries.iter().filter(|e| e.info.is_ok()).count();
    ui.horizontal(|ui| {
        let l = ui.label("filter");
        ui.add(
            egui::TextEdit::singleline(&mut view.filter)
                .desired_width(220.0)
                .hint_text("name, device, notes, tags"),
        )
        .labelled_by(l.id);
        let shown_ok = shown
            .iter()
            .filter(|&&i| view.entries[i].info.is_ok())
            .count();
        ui.label(format!("{shown_ok} of {sessions} sessions"));
        ui.separator();
        let openable = view.openable();
        if ui
            .add_enabled(openable.len() == 1, egui::Button::new("Open"))
            .on_hover_text("Open the whole checked session in the review workspace")
            .on_disabled_hover_text("Check one session to open it")
            .clicked()
        {
            view.requests
                .push(LibraryRequest::Open(openable[0].clone()));
        }
        if ui
            .add_enabled(openable.len() == 1, egui::Button::new("Replay"))
            .on_hover_text("Replay the checked session at its recorded pace in the live views")
            .on_disabled_hover_text("Check one session to replay it")
            .clicked()
        {
            view.requests
                .push(LibraryRequest::Replay(openable[0].clone()));
        }
        if ui
            .add_enabled(openable.len() == 2, egui::Button::new("Compare"))
            .on_hover_text("Compare the two checked sessions (review workspace)")
            .on_disabled_hover_text("Check two sessions to compare them")
            .clicked()
        {
            view.requests.push(LibraryRequest::Compare(
                openable[0].clone(),
                openable[1].clone(),
            ));
        }
    });
    if view.loaded && view.entries.is_empty() && view.root_errors.is_empty() {
        ui.weak(format!(
            "No sessions yet: recordings (Record, in the connection bar) go to {}.",
            view.home().display()
        ));
    }
    for e in &view.root_errors {
        ui.colored_label(BAD, e);
    }
    if view.left_out > 0 {
        ui.colored_label(
            WARN,
            format!(
                "{} more folders not listed (at most {} per folder)",
                view.left_out,
                library::MAX_ENTRIES
            ),
        );
    }
    ui.separator();
    let table_height = (ui.available_height() * 0.55).max(120.0);
    ui.scope(|ui| {
        // Solid scroll bars: a floating one would lie over the last row and take its clicks.
        ui.spacing_mut().scroll = egui::style::ScrollStyle::solid();
        egui::ScrollArea::both()
            .id_salt("sessions_table")
            .max_height(table_height)
            .auto_shrink([false, true])
            .show(ui, |ui| table(view, ui, &shown));
    });
    let unreadable: Vec<usize> = shown
        .iter()
        .copied()
        .filter(|&i| view.entries[i].info.is_err())
        .collect();
    if !unreadable.is_empty() {
        ui.separator();
        ui.label(RichText::new("Folders that are not listed:").strong());
        for i in unreadable {
            let e = &view.entries[i];
            if let Err(why) = &e.info {
                ui.colored_label(BAD, format!("{}: {why}", e.folder))
                    .on_hover_text(e.dir.display().to_string());
            }
        }
    }
    ui.separator();
    egui::ScrollArea::vertical()
        .id_salt("sessions_detail")
        .auto_shrink([false, false])
        .show(ui, |ui| detail(view, ui));
}

fn table(view: &mut SessionsView, ui: &mut egui::Ui, shown: &[usize]) {
    let mut sort = None;
    let mut toggle = None;
    egui::Grid::new("sessions_grid")
        .striped(true)
        .spacing([14.0, 4.0])
        .show(ui, |ui| {
            for c in Column::ALL {
                let arrow = if view.sort == c {
                    if view.ascending { " (asc)" } else { " (desc)" }
                } else {
                    ""
                };
                if ui
                    .add(
                        egui::Button::new(RichText::new(format!("{}{arrow}", c.title())).strong())
                            .frame(false),
                    )
                    .on_hover_text("Sort by this column (again: the other way)")
                    .clicked()
                {
                    sort = Some(c);
                }
            }
            ui.end_row();
            for &i in shown {
                let e = &view.entries[i];
                let Ok(info) = &e.info else { continue };
                let mut checked = view.selected.contains(&e.dir);
                if ui
                    .checkbox(&mut checked, &e.folder)
                    .on_hover_text(format!(
                        "{}{}",
                        e.dir.display(),
                        if info.name != e.folder {
                            format!(" (recorded as {})", info.name)
                        } else {
                            String::new()
                        }
                    ))
                    .changed()
                {
                    toggle = Some(e.dir.clone());
                }
                ui.label(started(info));
                ui.label(info.device.describe());
                ui.label(info.duration_text());
                ui.label(count(info.frames));
                ui.label(count(info.lost));
                ui.label(count(info.crc_errors));
                let cond = ui.colored_label(condition_color(info.condition), info.condition.word());
                if !info.remarks.is_empty() {
                    cond.on_hover_text(info.remarks.join("\n"));
                }
                ui.label(info.modes_text());
                ui.label(info.sweeps.to_string());
                ui.label(info.speed_steps.to_string());
                ui.label(info.annotations.tags.join(", "));
                ui.label(notes_cell(&info.annotations.notes));
                ui.end_row();
            }
        });
    if let Some(c) = sort {
        view.sort_by(c);
    }
    if let Some(d) = toggle {
        view.toggle(&d);
    }
}

/// The chosen session: its condition and recovery, and its notes and tags.
fn detail(view: &mut SessionsView, ui: &mut egui::Ui) {
    let Some(dir) = view.editor.as_ref().map(|e| e.dir.clone()) else {
        ui.weak("Check a session to see its details and edit its notes and tags.");
        return;
    };
    let Some(SessionEntry { info: Ok(info), .. }) = view.entry(&dir).cloned() else {
        return;
    };
    ui.horizontal(|ui| {
        ui.strong(format!("Session {}", info.name));
        ui.weak(dir.display().to_string());
    });
    ui.label(format!(
        "recorded {} UTC by gimbal-bench {} from {}; {} commands{}",
        started(&info),
        info.tool_version,
        info.device.describe(),
        info.commands,
        info.stop_reason
            .as_ref()
            .map_or(String::new(), |r| format!("; stopped: {r}"))
    ));
    ui.horizontal(|ui| {
        ui.label("condition:");
        ui.colored_label(condition_color(info.condition), info.condition.word());
        if info.condition != Condition::Clean {
            ui.weak("(still openable: the replay uses every intact chunk)");
        }
    });
    for r in &info.remarks {
        ui.label(format!("• {r}"));
    }
    if let Some(check) = view.recovery.as_ref().filter(|c| c.dir == dir) {
        match &check.result {
            None if check.job.is_some() => {
                ui.horizontal(|ui| {
                    ui.spinner();
                    ui.label("reading the recording to see what it recovers…");
                });
            }
            None => {}
            Some(Ok(r)) => {
                ui.label(recovery_text(r));
            }
            Some(Err(e)) => {
                ui.colored_label(BAD, format!("cannot be opened: {e}"));
            }
        }
    }
    for n in &info.recorded_notes {
        ui.weak(format!("recorder's note: {n}"));
    }
    if let Some(e) = &info.annotations_error {
        ui.colored_label(BAD, format!("notes and tags not readable: {e}"));
    }
    ui.separator();
    let Some(ed) = &mut view.editor else { return };
    let l = ui.label("notes");
    ui.add(
        egui::TextEdit::multiline(&mut ed.notes)
            .desired_rows(4)
            .desired_width(f32::INFINITY),
    )
    .labelled_by(l.id);
    ui.horizontal(|ui| {
        let l = ui.label("tags (comma-separated)");
        ui.add(egui::TextEdit::singleline(&mut ed.tags).desired_width(320.0))
            .labelled_by(l.id);
    });
    let mut save = false;
    ui.horizontal(|ui| {
        save = ui
            .button("Save notes and tags")
            .on_hover_text(format!(
                "Saved to {} in the session folder; the recording itself is never changed",
                library::ANNOTATIONS_FILE
            ))
            .clicked();
        match &ed.message {
            Some(Ok(m)) => {
                ui.colored_label(GOOD, m);
            }
            Some(Err(e)) => {
                ui.colored_label(BAD, e);
            }
            None => {}
        }
    });
    if save {
        let _ = view.save_editor();
    }
}

/// What the reader recovers, in words.
pub fn recovery_text(r: &Recovery) -> String {
    let mut s = format!(
        "recovered {} intact chunk{} ({} bytes received)",
        r.chunks,
        if r.chunks == 1 { "" } else { "s" },
        r.bytes
    );
    if !r.damaged.is_empty() {
        let lost: u64 = r.damaged.iter().map(|d| d.1).sum();
        s += &format!(
            "; {} damaged region{} skipped ({lost} bytes, first at byte {})",
            r.damaged.len(),
            if r.damaged.len() == 1 { "" } else { "s" },
            r.damaged[0].0
        );
    }
    if r.truncated_tail > 0 {
        s += &format!("; a torn last write of {} bytes", r.truncated_tail);
    }
    if r.index_rebuilt {
        s += "; index rebuilt";
    }
    if r.bad_command_lines > 0 {
        s += &format!("; {} unreadable command lines", r.bad_command_lines);
    }
    if !r.closed_cleanly {
        s += "; not closed cleanly";
    }
    s
}
