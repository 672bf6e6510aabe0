//! The sessions library: every session under a folder, described from its manifest, its
//! command log and the sizes of its files — **without decoding the recording** — so that a
//! folder of hundreds of sessions lists in a moment; plus the user's notes and tags, kept in a
//! sidecar file beside the recording.
//!
//! - [`list_sessions`] lists the sub-folders of a folder (bounded by [`MAX_ENTRIES`]); each one
//!   is a [`SessionEntry`] whose `info` is either a [`SessionInfo`] or one clear line saying
//!   why it cannot be listed (not a session, a newer format or protocol, an unreadable
//!   manifest). One bad folder never hides the others.
//! - What the list tells: name, start, device (kind, firmware, protocol from the hello),
//!   duration, frames, lost frames and CRC errors (from the summary of a clean close), the
//!   [`Condition`] (clean, not closed, damaged) with what the index and telemetry sizes reveal,
//!   the axes and modes used, and the number of sweeps and speed steps (from the command log).
//! - [`load_annotations`] / [`save_annotations`]: the sidecar `annotations.json`
//!   ([`ANNOTATIONS_FILE`]), written atomically (temporary file, sync, rename). It is the only
//!   file the library writes; the recorded files are only ever read.
//! - [`filter`] and [`sort`] work on a listing, for the console's Sessions view.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{self, File};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, ParamError, Result};
use crate::session::format::{CHUNK_HEADER, CHUNK_MAGIC, FILE_MAGIC, INDEX_ENTRY};
use crate::session::manifest::{CommandLogEntry, Manifest};
use crate::session::{COMMANDS_FILE, INDEX_FILE, MANIFEST_FILE, TELEMETRY_FILE};

/// The sidecar file of the user's notes and tags, beside the recording.
pub const ANNOTATIONS_FILE: &str = "annotations.json";
/// Most tags a session carries.
pub const MAX_TAGS: usize = 20;
/// Longest tag, in characters.
pub const MAX_TAG_CHARS: usize = 32;
/// Longest notes, in characters (a page of text; bounds what a listing holds in memory).
pub const MAX_NOTES_CHARS: usize = 20_000;
/// Most folders one listing reads (the rest are counted in [`Listing::left_out`]), so a
/// mistaken "open folder" on a huge tree stays bounded.
pub const MAX_ENTRIES: usize = 5_000;
/// Largest manifest read (a manifest holds the command log: big, but never this big).
const MAX_MANIFEST_BYTES: u64 = 256 << 20;

/// The user's notes and tags of a session (the content of `annotations.json`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Annotations {
    #[serde(default)]
    pub notes: String,
    #[serde(default)]
    pub tags: Vec<String>,
}

impl Annotations {
    /// Checks the notes and tags: tags non-empty, without commas or line breaks, at most
    /// [`MAX_TAG_CHARS`] characters, at most [`MAX_TAGS`] of them, no tag twice.
    pub fn validate(&self) -> Result<()> {
        if self.notes.chars().count() > MAX_NOTES_CHARS {
            return Err(ParamError::new(
                "notes",
                format!("{} characters", self.notes.chars().count()),
                format!("at most {MAX_NOTES_CHARS} characters"),
            )
            .into());
        }
        if self.tags.len() > MAX_TAGS {
            return Err(ParamError::new(
                "tags",
                format!("{} tags", self.tags.len()),
                format!("at most {MAX_TAGS} tags"),
            )
            .into());
        }
        let mut seen = BTreeSet::new();
        for t in &self.tags {
            let bad = |allowed: &str| -> Error {
                ParamError::new("tag", format!("\"{}\"", t.escape_debug()), allowed).into()
            };
            if t.trim().is_empty() {
                return Err(bad("a non-empty word"));
            }
            if t.contains(',') || t.chars().any(char::is_control) {
                return Err(bad("no commas, line breaks or control characters"));
            }
            if t.chars().count() > MAX_TAG_CHARS {
                return Err(bad(&format!("at most {MAX_TAG_CHARS} characters")));
            }
            if t.trim() != t {
                return Err(bad("no leading or trailing spaces"));
            }
            if !seen.insert(t.as_str()) {
                return Err(bad("each tag once"));
            }
        }
        Ok(())
    }

    /// Tags typed as one comma-separated line: trimmed, empty pieces and repeats dropped
    /// (what a text field gives; [`Annotations::validate`] still checks the rest).
    pub fn parse_tags(line: &str) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for t in line.split(',').map(str::trim).filter(|t| !t.is_empty()) {
            if !out.iter().any(|o| o == t) {
                out.push(t.to_string());
            }
        }
        out
    }
}

/// The user's notes and tags of the session in `dir` (none yet: empty). A sidecar that does
/// not parse is an error, never silently replaced.
pub fn load_annotations(dir: &Path) -> Result<Annotations> {
    let path = dir.join(ANNOTATIONS_FILE);
    let text = match crate::input::read_capped(&path, &crate::input::SESSION_JSON) {
        Ok(t) => t,
        Err(crate::input::ReadError::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Annotations::default());
        }
        Err(e) => return Err(Error::Other(format!("cannot read {}: {e}", path.display()))),
    };
    serde_json::from_slice(&text).map_err(|e| {
        Error::Other(format!(
            "{} is not a notes-and-tags file: {e}",
            path.display()
        ))
    })
}

/// Saves the notes and tags of the session in `dir` into its sidecar, atomically: a temporary
/// file, synced, renamed over `annotations.json` ([`crate::output`]). Refused (nothing written)
/// when they do not pass [`Annotations::validate`] or `dir` is not a session. The recorded
/// files are not opened.
pub fn save_annotations(dir: &Path, a: &Annotations) -> Result<()> {
    a.validate()?;
    if !dir.join(MANIFEST_FILE).is_file() {
        return Err(Error::Other(format!(
            "{} is not a session folder (no {MANIFEST_FILE}): notes not saved",
            dir.display()
        )));
    }
    let path = dir.join(ANNOTATIONS_FILE);
    let text = serde_json::to_vec_pretty(a).map_err(|e| Error::Other(e.to_string()))?;
    crate::output::write_file(&path, true, &text).map_err(|e| Error::Other(e.to_string()))
}

/// Whether a session closed cleanly and whether its files look intact, from sizes alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub enum Condition {
    /// Closed cleanly, and the files are the sizes the summary and the index say.
    Clean,
    /// No summary (the recorder was killed or the machine went down) but the files agree with
    /// their index: opening it recovers everything written.
    NotClosed,
    /// The sizes disagree (a torn tail, a truncated file, a missing part): opening it recovers
    /// every intact chunk and reports the rest.
    Damaged,
}

impl Condition {
    /// In words, for the list.
    pub fn word(self) -> &'static str {
        match self {
            Condition::Clean => "clean",
            Condition::NotClosed => "not closed",
            Condition::Damaged => "damaged",
        }
    }
}

/// The device a session was recorded from, as its hello says.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct DeviceInfo {
    /// `simulated`, `real` (hardware), or what the hello says.
    pub kind: String,
    pub firmware: String,
    pub protocol: Option<u64>,
}

impl DeviceInfo {
    /// "simulated · sim-1.0 · protocol 1".
    pub fn describe(&self) -> String {
        let kind = match self.kind.as_str() {
            "real" => "hardware",
            "" => "unknown device",
            k => k,
        };
        let mut s = kind.to_string();
        if !self.firmware.is_empty() {
            s += &format!(" · {}", self.firmware);
        }
        if let Some(p) = self.protocol {
            s += &format!(" · protocol {p}");
        }
        s
    }
}

/// What a session's manifest, command log and file sizes tell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionInfo {
    /// The name in the manifest (normally the folder's).
    pub name: String,
    /// Creation time, RFC 3339 UTC, as in the manifest.
    pub created: String,
    pub started_unix_us: u64,
    pub tool_version: String,
    pub device: DeviceInfo,
    /// From the summary; for a session that did not close, the host time of its last indexed
    /// chunk (a lower bound, [`SessionInfo::duration_is_lower_bound`]).
    pub duration_s: Option<f64>,
    pub duration_is_lower_bound: bool,
    /// Telemetry frames, lost frames, CRC errors: known from a clean close's summary only.
    pub frames: Option<u64>,
    pub lost: Option<u64>,
    pub crc_errors: Option<u64>,
    pub stop_reason: Option<String>,
    pub condition: Condition,
    /// What is known about the condition without decoding, one sentence each.
    pub remarks: Vec<String>,
    /// Per axis, the modes an accepted SetMode put it in (Off left out), in log order.
    pub modes: BTreeMap<String, Vec<String>>,
    /// Accepted StartSweep and StartMultisine commands.
    pub sweeps: usize,
    /// Accepted SetDemand commands given while the axis was in speed mode.
    pub speed_steps: usize,
    /// Commands in the log.
    pub commands: usize,
    /// Notes the recorder put in the manifest (e.g. `gimbal-bench sweep`'s plan).
    pub recorded_notes: Vec<String>,
    /// The user's notes and tags from the sidecar.
    pub annotations: Annotations,
    /// Why the sidecar could not be read, if it could not (the entry lists anyway).
    pub annotations_error: Option<String>,
}

impl SessionInfo {
    /// "traverse: Speed, Torque; elevation: Position", or "—".
    pub fn modes_text(&self) -> String {
        if self.modes.is_empty() {
            return "—".into();
        }
        self.modes
            .iter()
            .map(|(axis, modes)| format!("{axis}: {}", modes.join(", ")))
            .collect::<Vec<_>>()
            .join("; ")
    }

    /// The duration as the list shows it: "12.3 s", "≥ 4.0 s", "—".
    pub fn duration_text(&self) -> String {
        match self.duration_s {
            Some(d) if self.duration_is_lower_bound => format!("≥ {d:.1} s"),
            Some(d) => format!("{d:.1} s"),
            None => "—".into(),
        }
    }
}

/// One folder of a listing.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionEntry {
    pub dir: PathBuf,
    /// The folder's name.
    pub folder: String,
    /// What it holds, or why it cannot be listed (one line).
    pub info: std::result::Result<SessionInfo, String>,
}

/// The sessions under a folder.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Listing {
    pub root: PathBuf,
    /// By folder name.
    pub entries: Vec<SessionEntry>,
    /// Folders beyond [`MAX_ENTRIES`], not read.
    pub left_out: usize,
}

/// Lists every sub-folder of `root` as a session entry, by folder name. Files beside them
/// (a README) are not entries. Only an unreadable `root` is an error.
pub fn list_sessions(root: &Path) -> Result<Listing> {
    let rd = fs::read_dir(root)
        .map_err(|e| Error::Other(format!("cannot list {}: {e}", root.display())))?;
    let mut dirs: Vec<PathBuf> = rd
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    dirs.sort();
    let left_out = dirs.len().saturating_sub(MAX_ENTRIES);
    dirs.truncate(MAX_ENTRIES);
    Ok(Listing {
        root: root.to_path_buf(),
        entries: dirs.iter().map(|d| read_session(d)).collect(),
        left_out,
    })
}

/// Describes one session folder (never fails: an unreadable one says why in `info`).
pub fn read_session(dir: &Path) -> SessionEntry {
    let folder = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    SessionEntry {
        dir: dir.to_path_buf(),
        folder,
        info: describe(dir),
    }
}

fn describe(dir: &Path) -> std::result::Result<SessionInfo, String> {
    let mpath = dir.join(MANIFEST_FILE);
    if !mpath.is_file() {
        return Err(format!("not a session: no {MANIFEST_FILE}"));
    }
    let size = fs::metadata(&mpath)
        .map_err(|e| format!("cannot read {MANIFEST_FILE}: {e}"))?
        .len();
    if size > MAX_MANIFEST_BYTES {
        return Err(format!(
            "{MANIFEST_FILE} is {size} bytes, more than a manifest can be ({MAX_MANIFEST_BYTES})"
        ));
    }
    let text = crate::input::read_capped(&mpath, &crate::input::SESSION_JSON)
        .map_err(|e| format!("cannot read {MANIFEST_FILE}: {e}"))?;
    // The format is checked before the fields: a newer layout may have changed them.
    let value: serde_json::Value = serde_json::from_slice(&text)
        .map_err(|e| format!("{MANIFEST_FILE} is not valid JSON: {e}"))?;
    crate::session::manifest::check_readable(&value)?;
    let protocol = value
        .get("hello")
        .and_then(|h| h.get("protocol_version"))
        .and_then(|p| p.as_u64());
    let m: Manifest = serde_json::from_value(value)
        .map_err(|e| format!("{MANIFEST_FILE} is not a valid session manifest: {e}"))?;
    let hello_str = |k: &str| {
        m.hello
            .get(k)
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string()
    };
    let device = DeviceInfo {
        kind: hello_str("kind"),
        firmware: hello_str("firmware"),
        protocol,
    };
    let mut remarks = Vec::new();
    // The manifest's log is complete after a clean close; otherwise commands.jsonl is.
    let (jsonl, bad_lines) = crate::session::reader::read_commands(&dir.join(COMMANDS_FILE));
    let commands = if m.commands.len() >= jsonl.len() {
        &m.commands
    } else {
        &jsonl
    };
    if bad_lines > 0 {
        remarks.push(format!(
            "{bad_lines} line{} of {COMMANDS_FILE} unreadable (a torn last line)",
            plural(bad_lines)
        ));
    }
    let usage = command_usage(commands);
    let files = inspect_files(dir, &m);
    remarks.extend(files.remarks);
    let closed = m.summary.is_some();
    let condition = if files.damaged || bad_lines > 0 {
        Condition::Damaged
    } else if closed {
        Condition::Clean
    } else {
        Condition::NotClosed
    };
    if !closed {
        remarks.insert(
            0,
            "not closed cleanly (no summary): the recorder was stopped abruptly; frame counts \
             are known once it is opened, which recovers every intact chunk"
                .into(),
        );
    }
    let (annotations, annotations_error) = match load_annotations(dir) {
        Ok(a) => (a, None),
        Err(e) => (Annotations::default(), Some(e.to_string())),
    };
    let s = m.summary.as_ref();
    Ok(SessionInfo {
        name: m.name.clone(),
        created: m.created.clone(),
        started_unix_us: m.started_unix_us,
        tool_version: m.tool_version.clone(),
        device,
        duration_s: s.map(|s| s.duration_s).or(files.last_chunk_s),
        duration_is_lower_bound: s.is_none() && files.last_chunk_s.is_some(),
        frames: s.map(|s| s.frames),
        lost: s.map(|s| s.lost),
        crc_errors: s.map(|s| s.crc_errors),
        stop_reason: s.map(|s| s.stop_reason.clone()).filter(|r| !r.is_empty()),
        condition,
        remarks,
        modes: usage.modes,
        sweeps: usage.sweeps,
        speed_steps: usage.speed_steps,
        commands: commands.len(),
        recorded_notes: m.notes.iter().map(|n| n.text.clone()).collect(),
        annotations,
        annotations_error,
    })
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// What the command log says was done.
#[derive(Debug, Default, PartialEq)]
struct Usage {
    modes: BTreeMap<String, Vec<String>>,
    sweeps: usize,
    speed_steps: usize,
}

/// Walks the command log: only what the device accepted (an ACK) counts, as only that
/// happened on the device. The mode of an axis is unknown until an accepted SetMode.
fn command_usage(log: &[CommandLogEntry]) -> Usage {
    let mut u = Usage::default();
    let mut mode_now: BTreeMap<String, String> = BTreeMap::new();
    for e in log.iter().filter(|e| e.outcome.get("ack").is_some()) {
        let c = &e.command;
        let s = |k: &str| c.get(k).and_then(|v| v.as_str()).unwrap_or("").to_string();
        match c.get("type").and_then(|t| t.as_str()) {
            Some("SetMode") => {
                let (axis, mode) = (s("axis"), s("mode"));
                if mode != "Off" {
                    let used = u.modes.entry(axis.clone()).or_default();
                    if !used.contains(&mode) {
                        used.push(mode.clone());
                    }
                }
                mode_now.insert(axis, mode);
            }
            Some("SetDemand") if mode_now.get(&s("axis")).is_some_and(|m| m == "Speed") => {
                u.speed_steps += 1
            }
            Some("StartSweep" | "StartMultisine") => u.sweeps += 1,
            // The device stops every axis on an E-STOP: later demands are in mode Off.
            Some("EStop") if c.get("engage").and_then(|v| v.as_bool()) == Some(true) => {
                mode_now.clear()
            }
            _ => {}
        }
    }
    u
}

/// What the file sizes say.
#[derive(Debug, Default)]
struct FileCheck {
    damaged: bool,
    remarks: Vec<String>,
    /// Host time of the last indexed chunk, s.
    last_chunk_s: Option<f64>,
}

/// Compares `telemetry.bin` with `index.bin` and the summary, reading only the file magic,
/// the last index entry and the chunk header it points at: a torn tail, a truncated file or
/// bytes changed since the close show without decoding anything.
fn inspect_files(dir: &Path, m: &Manifest) -> FileCheck {
    let mut fc = FileCheck::default();
    let tpath = dir.join(TELEMETRY_FILE);
    let mut t = match File::open(&tpath) {
        Ok(f) => f,
        Err(e) => {
            fc.damaged = true;
            fc.remarks.push(format!(
                "{TELEMETRY_FILE} cannot be read ({e}): nothing to replay"
            ));
            return fc;
        }
    };
    let tsize = t.metadata().map(|md| md.len()).unwrap_or(0);
    let mut magic = [0u8; 8];
    if t.read_exact(&mut magic).is_err() || &magic != FILE_MAGIC {
        fc.damaged = true;
        fc.remarks.push(format!(
            "{TELEMETRY_FILE} does not start with the file magic: not a gimbal-bench recording"
        ));
        return fc;
    }
    let ipath = dir.join(INDEX_FILE);
    let Ok(mut index) = File::open(&ipath) else {
        fc.remarks.push(format!(
            "no {INDEX_FILE}: rebuilt from {TELEMETRY_FILE} when opened"
        ));
        // Without an index only the summary can say whether the size is right.
        if let Some(s) = &m.summary
            && tsize < FILE_MAGIC.len() as u64 + s.bytes
        {
            fc.damaged = true;
            fc.remarks.push(format!(
                "{TELEMETRY_FILE} is {tsize} bytes, fewer than the {} bytes received the \
                 summary counts",
                s.bytes
            ));
        }
        return fc;
    };
    let isize = index.metadata().map(|md| md.len()).unwrap_or(0);
    let n = isize / INDEX_ENTRY as u64;
    if isize % INDEX_ENTRY as u64 != 0 {
        fc.damaged = true;
        fc.remarks.push(format!(
            "{INDEX_FILE} ends in a torn entry ({} stray bytes)",
            isize % INDEX_ENTRY as u64
        ));
    }
    let mut last_end = FILE_MAGIC.len() as u64;
    if n > 0 {
        let mut e = [0u8; INDEX_ENTRY];
        let read = index
            .seek(SeekFrom::Start((n - 1) * INDEX_ENTRY as u64))
            .and_then(|_| index.read_exact(&mut e));
        if read.is_err() {
            fc.damaged = true;
            fc.remarks.push(format!("{INDEX_FILE} cannot be read"));
            return fc;
        }
        let t_us = u64::from_le_bytes(e[..8].try_into().unwrap_or([0; 8]));
        let off = u64::from_le_bytes(e[8..].try_into().unwrap_or([0; 8]));
        fc.last_chunk_s = Some(t_us as f64 * 1e-6);
        let mut h = [0u8; CHUNK_HEADER];
        let header = if off.saturating_add(CHUNK_HEADER as u64) <= tsize {
            t.seek(SeekFrom::Start(off))
                .and_then(|_| t.read_exact(&mut h))
                .ok()
                .filter(|_| u32::from_le_bytes([h[0], h[1], h[2], h[3]]) == CHUNK_MAGIC)
        } else {
            None
        };
        match header {
            None if off >= tsize => {
                fc.damaged = true;
                fc.remarks.push(format!(
                    "{TELEMETRY_FILE} is truncated: {tsize} bytes, but its index lists chunks up \
                     to byte {off}"
                ));
                return fc;
            }
            None if off + CHUNK_HEADER as u64 > tsize => {
                fc.damaged = true;
                fc.remarks.push(format!(
                    "{TELEMETRY_FILE} is truncated: it ends inside the header of its last chunk \
                     (a torn last write)"
                ));
                return fc;
            }
            None => {
                fc.damaged = true;
                fc.remarks.push(format!(
                    "the last chunk the index lists (at byte {off}) is not where it says: the \
                     file is damaged there"
                ));
                return fc;
            }
            Some(()) => {
                let len = u32::from_le_bytes([h[12], h[13], h[14], h[15]]) as u64;
                last_end = off + CHUNK_HEADER as u64 + len;
            }
        }
    }
    if last_end > tsize {
        fc.damaged = true;
        fc.remarks.push(format!(
            "{TELEMETRY_FILE} is truncated: its last chunk lacks {} bytes (a torn last write)",
            last_end - tsize
        ));
    } else if last_end < tsize {
        // After a crash the last chunk may be written but not yet indexed; after a clean
        // close every chunk is indexed, so extra bytes are damage.
        let extra = tsize - last_end;
        if m.summary.is_some() {
            fc.damaged = true;
        }
        fc.remarks.push(format!(
            "{extra} bytes of {TELEMETRY_FILE} after the last indexed chunk (recovered if intact \
             when opened)"
        ));
    }
    if let Some(s) = &m.summary
        && !fc.damaged
    {
        let expected = FILE_MAGIC.len() as u64 + n * CHUNK_HEADER as u64 + s.bytes;
        if expected != tsize {
            fc.damaged = true;
            fc.remarks.push(format!(
                "{TELEMETRY_FILE} is {tsize} bytes, but the summary's {} bytes in {n} chunks \
                 make {expected}: changed since it was closed",
                s.bytes
            ));
        }
    }
    fc
}

/// A column of the list: what [`sort`] orders by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Column {
    Name,
    Started,
    Device,
    Duration,
    Frames,
    Lost,
    CrcErrors,
    Condition,
    Modes,
    Sweeps,
    SpeedSteps,
    Tags,
    Notes,
}

impl Column {
    /// Every column, in the list's order.
    pub const ALL: [Column; 13] = [
        Column::Name,
        Column::Started,
        Column::Device,
        Column::Duration,
        Column::Frames,
        Column::Lost,
        Column::CrcErrors,
        Column::Condition,
        Column::Modes,
        Column::Sweeps,
        Column::SpeedSteps,
        Column::Tags,
        Column::Notes,
    ];

    /// The column's header.
    pub fn title(self) -> &'static str {
        match self {
            Column::Name => "name",
            Column::Started => "started (UTC)",
            Column::Device => "device",
            Column::Duration => "duration",
            Column::Frames => "frames",
            Column::Lost => "lost",
            Column::CrcErrors => "CRC errors",
            Column::Condition => "condition",
            Column::Modes => "modes used",
            Column::Sweeps => "sweeps",
            Column::SpeedSteps => "speed steps",
            Column::Tags => "tags",
            Column::Notes => "notes",
        }
    }
}

fn compare(a: &SessionInfo, b: &SessionInfo, c: Column) -> std::cmp::Ordering {
    let num = |x: Option<f64>, y: Option<f64>| {
        // Unknown sorts before any number, like an empty cell.
        x.unwrap_or(f64::NEG_INFINITY)
            .total_cmp(&y.unwrap_or(f64::NEG_INFINITY))
    };
    match c {
        Column::Name => a.name.cmp(&b.name),
        Column::Started => a
            .created
            .cmp(&b.created)
            .then(a.started_unix_us.cmp(&b.started_unix_us)),
        Column::Device => a.device.describe().cmp(&b.device.describe()),
        Column::Duration => num(a.duration_s, b.duration_s),
        Column::Frames => a.frames.cmp(&b.frames),
        Column::Lost => a.lost.cmp(&b.lost),
        Column::CrcErrors => a.crc_errors.cmp(&b.crc_errors),
        Column::Condition => a.condition.cmp(&b.condition),
        Column::Modes => a.modes_text().cmp(&b.modes_text()),
        Column::Sweeps => a.sweeps.cmp(&b.sweeps),
        Column::SpeedSteps => a.speed_steps.cmp(&b.speed_steps),
        Column::Tags => a.annotations.tags.cmp(&b.annotations.tags),
        Column::Notes => a.annotations.notes.cmp(&b.annotations.notes),
    }
}

/// Sorts entries by `column`, ascending or not; ties keep the folder order. Entries that
/// could not be read go last either way (by folder name).
pub fn sort(entries: &mut [SessionEntry], column: Column, ascending: bool) {
    use std::cmp::Ordering;
    entries.sort_by(|x, y| match (&x.info, &y.info) {
        (Ok(a), Ok(b)) => {
            let o = compare(a, b, column);
            let o = if ascending { o } else { o.reverse() };
            o.then_with(|| x.folder.cmp(&y.folder))
        }
        (Ok(_), Err(_)) => Ordering::Less,
        (Err(_), Ok(_)) => Ordering::Greater,
        (Err(_), Err(_)) => x.folder.cmp(&y.folder),
    });
}

impl SessionEntry {
    /// Whether the entry matches a text filter: every word of `query` (case-insensitive) is in
    /// its folder or session name, device, notes (the user's or the recorder's) or a tag. An
    /// empty query matches everything; an unreadable entry matches by folder name and error.
    pub fn matches(&self, query: &str) -> bool {
        let mut hay = self.folder.to_lowercase();
        match &self.info {
            Ok(i) => {
                for part in [&i.name, &i.device.describe(), &i.annotations.notes]
                    .into_iter()
                    .chain(&i.annotations.tags)
                    .chain(&i.recorded_notes)
                {
                    hay.push('\n');
                    hay.push_str(&part.to_lowercase());
                }
            }
            Err(e) => {
                hay.push('\n');
                hay.push_str(&e.to_lowercase());
            }
        }
        query
            .split_whitespace()
            .all(|w| hay.contains(&w.to_lowercase()))
    }
}

/// The indexes of the entries matching `query` (see [`SessionEntry::matches`]), in order.
pub fn filter(entries: &[SessionEntry], query: &str) -> Vec<usize> {
    entries
        .iter()
        .enumerate()
        .filter(|(_, e)| e.matches(query))
        .map(|(i, _)| i)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{Axis, Command, Mode, Reply, SweepLoop, SweepSpec};
    use crate::session::describe::{command_json, outcome_json};
    use crate::session::manifest::Summary;
    use crate::session::writer::SessionWriter;

    fn manifest(name: &str) -> Manifest {
        Manifest::new(
            name,
            serde_json::json!({"kind": "simulated", "firmware": "sim-7", "protocol_version": 1,
                               "capabilities": 0}),
            serde_json::json!([]),
            serde_json::json!({}),
        )
    }

    fn log(w: &mut SessionWriter, t: u64, c: Command, ok: bool) {
        let outcome = if ok {
            Ok(Reply::None)
        } else {
            Err(crate::link::LinkError::Nack {
                code: crate::link::NackCode::OutOfRange,
                reason: "no".into(),
            })
        };
        w.log_command(CommandLogEntry {
            host_time_us: t,
            cmd_id: None,
            command: command_json(&c),
            outcome: outcome_json(&outcome),
            round_trip_us: None,
        })
        .unwrap();
    }

    /// A session of `n` 1 ms "frames" with a few commands; closed cleanly when `close`.
    fn record(dir: &Path, n: u64, close: bool) {
        let mut w =
            SessionWriter::create(dir, manifest(&dir.file_name().unwrap().to_string_lossy()))
                .unwrap();
        let speed = Command::SetMode {
            axis: Axis::Traverse,
            mode: Mode::Speed,
        };
        let demand = |v| Command::SetDemand {
            axis: Axis::Traverse,
            value: v,
        };
        // Before speed mode a demand is no speed step; a refused one is none either.
        log(&mut w, 10, demand(0.1), true);
        log(&mut w, 20, speed, true);
        log(&mut w, 30, demand(0.2), true);
        log(&mut w, 40, demand(9.0), false);
        log(&mut w, 50, demand(0.3), true);
        let sweep = Command::StartSweep(SweepSpec {
            axis: Axis::Elevation,
            start_hz: 1.0,
            end_hz: 10.0,
            step_hz: 1.0,
            cycles: 3,
            amplitude: 0.1,
            loop_kind: SweepLoop::OpenTorque,
        });
        log(&mut w, 60, sweep, true);
        log(&mut w, 70, sweep, false);
        log(
            &mut w,
            80,
            Command::SetMode {
                axis: Axis::Elevation,
                mode: Mode::Torque,
            },
            true,
        );
        for k in 0..n {
            w.append_at(k * 1000, &[k as u8; 40]).unwrap();
        }
        if close {
            w.close(Summary {
                frames: n,
                lost: 2,
                crc_errors: 1,
                duration_s: n as f64 / 1e3,
                stop_reason: "requested".into(),
                ..Default::default()
            })
            .unwrap();
        } else {
            w.sync().unwrap();
            std::mem::forget(w); // a killed recorder: no close, no summary
        }
    }

    fn info(e: &SessionEntry) -> &SessionInfo {
        e.info
            .as_ref()
            .unwrap_or_else(|err| panic!("{}: {err}", e.folder))
    }

    #[test]
    fn a_folder_lists_clean_damaged_and_foreign_entries_each_on_its_own() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        record(&root.join("a-clean"), 500, true);
        // Damaged: closed, then telemetry.bin cut in its last chunk.
        record(&root.join("b-truncated"), 500, true);
        let t = root.join("b-truncated").join(TELEMETRY_FILE);
        let len = fs::metadata(&t).unwrap().len();
        let f = fs::OpenOptions::new().write(true).open(&t).unwrap();
        f.set_len(len - 100).unwrap();
        // A recorder that never closed.
        record(&root.join("c-killed"), 300, false);
        // A closed session whose summary was removed afterwards.
        record(&root.join("d-nosummary"), 200, true);
        let mpath = root.join("d-nosummary").join(MANIFEST_FILE);
        let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&mpath).unwrap()).unwrap();
        v.as_object_mut().unwrap().remove("summary");
        fs::write(&mpath, serde_json::to_vec(&v).unwrap()).unwrap();
        // Not sessions, and a newer format and protocol.
        fs::create_dir(root.join("e-photos")).unwrap();
        fs::write(root.join("e-photos").join("x.jpg"), b"x").unwrap();
        record(&root.join("f-newer"), 10, true);
        let mpath = root.join("f-newer").join(MANIFEST_FILE);
        let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&mpath).unwrap()).unwrap();
        v["format"] = serde_json::json!(crate::session::manifest::SESSION_FORMAT + 1);
        v["summary"] = serde_json::json!("a field of the future");
        fs::write(&mpath, serde_json::to_vec(&v).unwrap()).unwrap();
        record(&root.join("g-protocol"), 10, true);
        let mpath = root.join("g-protocol").join(MANIFEST_FILE);
        let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&mpath).unwrap()).unwrap();
        v["hello"]["protocol_version"] = serde_json::json!(99);
        fs::write(&mpath, serde_json::to_vec(&v).unwrap()).unwrap();
        fs::create_dir(root.join("h-garbage")).unwrap();
        fs::write(root.join("h-garbage").join(MANIFEST_FILE), b"{not json").unwrap();
        fs::write(root.join("README.md"), b"not a folder").unwrap();

        let l = list_sessions(root).unwrap();
        let folders: Vec<&str> = l.entries.iter().map(|e| e.folder.as_str()).collect();
        assert_eq!(
            folders,
            [
                "a-clean",
                "b-truncated",
                "c-killed",
                "d-nosummary",
                "e-photos",
                "f-newer",
                "g-protocol",
                "h-garbage"
            ]
        );
        let a = info(&l.entries[0]);
        assert_eq!(a.condition, Condition::Clean, "{:?}", a.remarks);
        assert!(a.remarks.is_empty(), "{:?}", a.remarks);
        assert_eq!(
            (a.frames, a.lost, a.crc_errors),
            (Some(500), Some(2), Some(1))
        );
        assert_eq!(a.duration_text(), "0.5 s");
        assert_eq!(a.device.describe(), "simulated · sim-7 · protocol 1");
        assert_eq!(a.modes_text(), "elevation: Torque; traverse: Speed");
        assert_eq!((a.sweeps, a.speed_steps, a.commands), (1, 2, 8));
        assert_eq!(a.stop_reason.as_deref(), Some("requested"));

        let b = info(&l.entries[1]);
        assert_eq!(b.condition, Condition::Damaged);
        assert!(
            b.remarks
                .iter()
                .any(|r| r.contains("truncated: its last chunk lacks 100 bytes")),
            "{:?}",
            b.remarks
        );
        // What the summary says is still shown; the reader recovers the intact chunks.
        assert_eq!(b.frames, Some(500));
        let r = crate::session::SessionReader::open(&l.entries[1].dir).unwrap();
        assert!(r.recovery.truncated_tail > 0);

        let c = info(&l.entries[2]);
        assert_eq!(c.condition, Condition::NotClosed, "{:?}", c.remarks);
        assert!(c.remarks[0].starts_with("not closed cleanly"));
        assert_eq!(c.frames, None);
        assert!(c.duration_is_lower_bound && c.duration_text() == "≥ 0.3 s");
        // The log comes from commands.jsonl when the manifest has none.
        assert_eq!((c.sweeps, c.speed_steps), (1, 2));

        let d = info(&l.entries[3]);
        assert_eq!(d.condition, Condition::NotClosed);
        assert_eq!(d.sweeps, 1, "the manifest's own log still counts");

        let err = |i: usize| l.entries[i].info.as_ref().unwrap_err().as_str();
        assert_eq!(err(4), "not a session: no session.json");
        assert!(
            err(5).starts_with("session format 2 is newer"),
            "{}",
            err(5)
        );
        assert!(
            err(6).starts_with("recorded with protocol version 99, newer"),
            "{}",
            err(6)
        );
        assert!(
            err(7).starts_with("session.json is not valid JSON"),
            "{}",
            err(7)
        );
        assert_eq!(l.left_out, 0);
        assert!(list_sessions(&root.join("nowhere")).is_err());
    }

    #[test]
    fn an_index_longer_than_the_telemetry_says_the_file_is_truncated() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s");
        record(&dir, 500, true);
        let t = dir.join(TELEMETRY_FILE);
        let f = fs::OpenOptions::new().write(true).open(&t).unwrap();
        f.set_len(1000).unwrap();
        let e = read_session(&dir);
        let i = info(&e);
        assert_eq!(i.condition, Condition::Damaged);
        assert!(
            i.remarks[0].starts_with("telemetry.bin is truncated: 1000 bytes"),
            "{:?}",
            i.remarks
        );
        // Cut inside the last chunk's header.
        let idx = fs::read(dir.join(INDEX_FILE)).unwrap();
        let last = u64::from_le_bytes(idx[idx.len() - 8..].try_into().unwrap());
        record(&tmp.path().join("h"), 500, true);
        let t2 = tmp.path().join("h").join(TELEMETRY_FILE);
        fs::OpenOptions::new()
            .write(true)
            .open(&t2)
            .unwrap()
            .set_len(last + 10)
            .unwrap();
        let i = read_session(&tmp.path().join("h")).info.unwrap();
        assert_eq!(i.condition, Condition::Damaged);
        assert!(
            i.remarks[0].contains("ends inside the header of its last chunk"),
            "{:?}",
            i.remarks
        );
        // No telemetry at all.
        fs::remove_file(&t).unwrap();
        let i = read_session(&dir).info.unwrap();
        assert_eq!(i.condition, Condition::Damaged);
        assert!(i.remarks[0].contains("cannot be read"), "{:?}", i.remarks);
    }

    fn crcs(dir: &Path) -> Vec<(String, u32, u64)> {
        const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
        [MANIFEST_FILE, TELEMETRY_FILE, INDEX_FILE, COMMANDS_FILE]
            .iter()
            .map(|f| {
                let b = fs::read(dir.join(f)).unwrap();
                (f.to_string(), CRC.checksum(&b), b.len() as u64)
            })
            .collect()
    }

    #[test]
    fn notes_and_tags_go_beside_the_recording_and_never_change_it() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s");
        record(&dir, 300, true);
        let before = crcs(&dir);
        assert_eq!(load_annotations(&dir).unwrap(), Annotations::default());
        let a = Annotations {
            notes: "Kp 0.8 rings at 7 Hz.\nRetry with the notch.".into(),
            tags: vec!["ringing".into(), "notch wanted".into()],
        };
        save_annotations(&dir, &a).unwrap();
        let b = Annotations {
            notes: "second thoughts".into(),
            tags: vec!["ringing".into()],
        };
        save_annotations(&dir, &b).unwrap();
        assert_eq!(crcs(&dir), before, "the recorded files are untouched");
        let partial = fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
            .count();
        assert_eq!(partial, 0, "no temporary is left");
        assert_eq!(load_annotations(&dir).unwrap(), b);
        // They survive re-listing, and the filter finds them.
        let l = list_sessions(tmp.path()).unwrap();
        assert_eq!(info(&l.entries[0]).annotations, b);
        assert_eq!(filter(&l.entries, "THOUGHTS ringing"), vec![0]);
        assert!(filter(&l.entries, "notch").is_empty());
        // The recording still opens exactly as before.
        let r = crate::session::SessionReader::open(&dir).unwrap();
        assert!(r.recovery.is_clean() && !r.recovery.index_rebuilt);
    }

    #[test]
    fn bad_notes_and_tags_are_refused_and_nothing_is_written() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s");
        record(&dir, 10, true);
        let good = Annotations {
            notes: "ok".into(),
            tags: vec!["a".into()],
        };
        save_annotations(&dir, &good).unwrap();
        let with = |tags: Vec<&str>| Annotations {
            notes: String::new(),
            tags: tags.into_iter().map(String::from).collect(),
        };
        let long = "x".repeat(33);
        let long_msg = format!("invalid tag = \"{long}\": allowed at most 32 characters");
        let many: Vec<String> = (0..21).map(|i| format!("t{i}")).collect();
        let cases = [
            (
                with(vec![""]),
                "invalid tag = \"\": allowed a non-empty word",
            ),
            (
                with(vec!["a,b"]),
                "invalid tag = \"a,b\": allowed no commas, line breaks or control characters",
            ),
            (
                with(vec!["a\nb"]),
                "invalid tag = \"a\\nb\": allowed no commas, line breaks or control characters",
            ),
            (with(vec![&long]), long_msg.as_str()),
            (
                with(vec!["a", "a"]),
                "invalid tag = \"a\": allowed each tag once",
            ),
            (
                with(many.iter().map(String::as_str).collect()),
                "invalid tags = 21 tags: allowed at most 20 tags",
            ),
        ];
        for (a, msg) in cases {
            assert_eq!(save_annotations(&dir, &a).unwrap_err().to_string(), msg);
        }
        assert_eq!(load_annotations(&dir).unwrap(), good, "nothing was written");
        // 32 characters and 20 tags are allowed.
        let ok = Annotations {
            notes: String::new(),
            tags: (0..20).map(|i| format!("{i:0>32}")).collect(),
        };
        save_annotations(&dir, &ok).unwrap();
        // Not a session folder: refused.
        let other = tmp.path().join("other");
        fs::create_dir(&other).unwrap();
        assert!(save_annotations(&other, &good).is_err());
        assert!(!other.join(ANNOTATIONS_FILE).exists());
        // A sidecar that does not parse is reported, and the entry still lists.
        fs::write(dir.join(ANNOTATIONS_FILE), b"[1,2").unwrap();
        assert!(load_annotations(&dir).is_err());
        let i = read_session(&dir).info.unwrap();
        assert!(i.annotations_error.is_some());
        assert_eq!(
            Annotations::parse_tags(" a, b ,,a, c d "),
            ["a", "b", "c d"]
        );
    }

    #[test]
    fn sort_by_any_column_and_filter_by_words() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        record(&root.join("x-long"), 900, true);
        record(&root.join("y-short"), 100, true);
        record(&root.join("z-mid"), 400, false);
        fs::create_dir(root.join("a-not")).unwrap();
        save_annotations(
            &root.join("y-short"),
            &Annotations {
                notes: "baseline".into(),
                tags: vec!["good".into()],
            },
        )
        .unwrap();
        let mut l = list_sessions(root).unwrap().entries;
        let order = |l: &[SessionEntry]| l.iter().map(|e| e.folder.clone()).collect::<Vec<_>>();
        sort(&mut l, Column::Duration, true);
        assert_eq!(order(&l), ["y-short", "z-mid", "x-long", "a-not"]);
        sort(&mut l, Column::Duration, false);
        assert_eq!(order(&l), ["x-long", "z-mid", "y-short", "a-not"]);
        sort(&mut l, Column::Frames, false);
        assert_eq!(order(&l), ["x-long", "y-short", "z-mid", "a-not"]);
        sort(&mut l, Column::Condition, false);
        assert_eq!(order(&l)[0], "z-mid");
        sort(&mut l, Column::Tags, false);
        assert_eq!(order(&l)[0], "y-short");
        for c in Column::ALL {
            // Every column sorts, both ways, and keeps the unreadable entry last.
            for asc in [true, false] {
                sort(&mut l, c, asc);
                assert_eq!(l.last().unwrap().folder, "a-not", "{c:?}");
                assert_eq!(l.len(), 4);
            }
        }
        sort(&mut l, Column::Name, true);
        assert_eq!(order(&l), ["x-long", "y-short", "z-mid", "a-not"]);
        assert_eq!(filter(&l, ""), vec![0, 1, 2, 3]);
        assert_eq!(filter(&l, "GOOD"), vec![1]);
        assert_eq!(filter(&l, "simulated sim-7"), vec![0, 1, 2]);
        assert_eq!(filter(&l, "hardware"), Vec::<usize>::new());
        assert_eq!(filter(&l, "not a session"), vec![3]);
        assert_eq!(filter(&l, "mid"), vec![2]);
    }
}
