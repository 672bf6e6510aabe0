//! Review: a whole recorded session loaded at once — not paced like a replay — for looking
//! back over it: its telemetry through the live link's decoder into a
//! [`TelemetryStore`] sized to the session (min/max pyramids, so the hour draws as fast as a
//! second), the command log on the device time axis with each ACK/NACK, the parameters in
//! force at any time, every speed step measured as the live capture measures it, every
//! sweep's FRF, and what recovery lost. Headless: the console's review workspace
//! (`gui::review_view`) and the tests read the same [`Review`].
//!
//! - [`load`] / [`load_with`]: open a session folder (errors as [`LoadError`] values).
//! - [`ingest`]: the streaming decode into the store.
//! - [`steps`]: speed steps found from the command log and measured by `store::step`.
//! - [`compare`]: steps grouped by the parameter set in force, and side-by-side summaries.
//! - [`export`]: CSV of a span, row for row as `gimbal-bench export` writes it.
//! - [`figure`]: a plot of a span as PNG or SVG.
//!
//! Memory: the file is streamed in windows of a few MB (never held whole), so a review holds
//! the store (8 B per frame for the time, 4.5 B per frame and signal for the value and its
//! pyramid) plus small tables. A session with sweeps is opened a second time, whole, for the
//! FRF estimator while the store exists (see `docs/sessions.md`, "Review").

pub mod compare;
pub mod export;
pub mod figure;
pub mod ingest;
pub mod steps;

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::analysis::FrfPoint;
use crate::link::{Axis, ParamId, SignalId};
use crate::session::integrity::Integrity;
use crate::session::manifest::{Manifest, SESSION_FORMAT};
use crate::session::reader::{Recovery, SessionReader};
use crate::session::stream::StreamStats;
use crate::session::sweeps::{SweepEnd, find_sweeps, loop_name};
use crate::session::{CommandLogEntry, MANIFEST_FILE, TELEMETRY_FILE};
use crate::store::decimate::{Columns, decimate};
use crate::store::{PlotPoints, SignalKey, TelemetryStore};

pub use ingest::{LossKind, LostRegion};
pub use steps::ReviewStep;

/// Why a folder cannot be reviewed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoadError {
    /// Not a session folder at all (missing, not a folder, no manifest or telemetry).
    #[error("{dir} is not a session folder: {why}")]
    NotASession { dir: PathBuf, why: String },
    /// A session written by a newer gimbal-bench, in a layout this build does not know.
    #[error(
        "{dir} is a session of format {found}, newer than this gimbal-bench reads (format {supported}, tool {tool}); open it with a newer gimbal-bench"
    )]
    NewerFormat {
        dir: PathBuf,
        found: u64,
        supported: u32,
        tool: String,
    },
    /// Recorded from a device speaking a newer link protocol than this build decodes.
    #[error(
        "{dir} was recorded with link protocol {found}, newer than this gimbal-bench decodes (protocol {supported}); open it with a newer gimbal-bench"
    )]
    NewerProtocol {
        dir: PathBuf,
        found: u64,
        supported: u8,
    },
    /// A session whose files cannot be read (I/O error, a manifest that does not parse).
    #[error("{dir}: {why}")]
    Unreadable { dir: PathBuf, why: String },
}

/// How to load.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadOptions {
    /// Seconds kept after each speed step (the live console's default capture length).
    pub step_duration_s: f64,
    /// Seconds kept before each step.
    pub step_pre_s: f64,
    /// Estimate the FRF of every recorded sweep.
    pub sweeps: bool,
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            step_duration_s: 1.0,
            step_pre_s: 0.1,
            sweeps: true,
        }
    }
}

/// Progress of a load, for a progress bar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Telemetry bytes read of the file's.
    pub bytes: u64,
    pub total: u64,
}

/// How a command was placed on the device time axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// By its ACK/NACK among the telemetry frames (exact to a frame).
    Answer,
    /// By its host time through the chunk times (no answer in the recording).
    HostTime,
    /// Before the first or after the last telemetry frame.
    Outside,
}

/// What the device answered.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    Ack(String),
    Nack(String),
    Timeout,
    Error(String),
}

impl Outcome {
    fn from_json(v: &Value) -> Outcome {
        if let Some(a) = v.get("ack") {
            let text = match a {
                Value::Null => String::new(),
                Value::Object(m) if m.contains_key("params") => "all parameters".into(),
                Value::Object(m) if m.contains_key("param") => format!(
                    "{} = {}",
                    m["param"].as_str().unwrap_or("?"),
                    m.get("value").unwrap_or(&Value::Null)
                ),
                Value::Object(m) if m.contains_key("value") => format!("applied {}", m["value"]),
                Value::Object(m) if m.contains_key("config") => "configuration in force".into(),
                other => other.to_string(),
            };
            Outcome::Ack(text)
        } else if let Some(n) = v.get("nack") {
            Outcome::Nack(format!(
                "{}: {}",
                n.get("code").and_then(Value::as_str).unwrap_or("?"),
                n.get("reason").and_then(Value::as_str).unwrap_or("")
            ))
        } else if v.get("timeout").is_some() {
            Outcome::Timeout
        } else {
            Outcome::Error(
                v.get("error")
                    .and_then(Value::as_str)
                    .unwrap_or("unknown outcome")
                    .to_string(),
            )
        }
    }

    /// In words: "ACK applied 0.2", "NACK OutOfRange: too large", "no answer".
    pub fn describe(&self) -> String {
        match self {
            Outcome::Ack(t) if t.is_empty() => "ACK".into(),
            Outcome::Ack(t) => format!("ACK {t}"),
            Outcome::Nack(t) => format!("NACK {t}"),
            Outcome::Timeout => "no answer (timed out)".into(),
            Outcome::Error(e) => format!("failed: {e}"),
        }
    }

    /// Whether the device acknowledged it.
    pub fn is_ack(&self) -> bool {
        matches!(self, Outcome::Ack(_))
    }
}

/// One command of the log, placed on the device time axis.
#[derive(Debug, Clone, PartialEq)]
pub struct ReviewCommand {
    pub host_time_us: u64,
    /// Device time, s (the newest frame before its answer, or estimated from host time).
    pub device_s: f64,
    pub placement: Placement,
    /// The command in words, e.g. "SetDemand traverse value=0.2".
    pub text: String,
    pub outcome: Outcome,
    /// The log entry as recorded.
    pub entry: CommandLogEntry,
}

impl ReviewCommand {
    /// The command's type ("SetDemand", …).
    pub fn kind(&self) -> &str {
        self.entry
            .command
            .get("type")
            .and_then(Value::as_str)
            .unwrap_or("?")
    }

    /// The axis it addresses, if any.
    pub fn axis(&self) -> Option<Axis> {
        self.entry
            .command
            .get("axis")
            .and_then(Value::as_str)
            .and_then(|a| a.parse().ok())
    }
}

/// The parameters in force from a device time on.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    /// From this device time (the session's first frame for the set at the start), s.
    pub from_s: f64,
    /// Sorted by id ([`SessionReader::parameters_at`]).
    pub params: Vec<(ParamId, f64)>,
}

/// A recorded sweep and its FRF.
#[derive(Debug, Clone)]
pub struct ReviewSweep {
    pub axis: Axis,
    /// "stepped sine" or "multisine", with its loop.
    pub title: String,
    /// Device time of its first sample, s (when seen running).
    pub start_s: Option<f64>,
    pub end: SweepEnd,
    pub reason: Option<String>,
    /// Torque command → gyro rate, or why not.
    pub frf: Result<Vec<FrfPoint>, String>,
}

/// A whole session, loaded.
#[derive(Debug, Clone)]
pub struct Review {
    pub dir: PathBuf,
    pub manifest: Manifest,
    /// Every frame, by device time (s).
    pub store: TelemetryStore,
    pub stats: StreamStats,
    pub recovery: Recovery,
    /// What is not in the review: damaged and torn parts of the file, chunks missing, telemetry
    /// gaps, frames left out because their device time went back — the session's
    /// [`Integrity`]'s losses.
    pub lost: Vec<LostRegion>,
    /// Frames not stored because device time did not increase (left out by the decoder, see
    /// [`LossKind::TimeBackwards`], or refused by the store).
    pub not_increasing: u64,
    /// The session's integrity, as every reader reports it.
    pub integrity: Integrity,
    /// In log order.
    pub commands: Vec<ReviewCommand>,
    /// Parameter sets in order of time; the first from the start.
    pub param_sets: Vec<ParamSet>,
    pub steps: Vec<ReviewStep>,
    pub sweeps: Vec<ReviewSweep>,
    /// Remarks of the sweep finder (refused sweeps, sweeps the log lacks), or why it failed.
    pub sweep_remarks: Vec<String>,
    /// CSV columns, as `gimbal-bench export` finds them.
    pub columns: Vec<SignalId>,
    /// (host time µs, device time s) of each chunk's first frame.
    chunk_times: Vec<(u64, f64)>,
}

/// Loads a whole session (default options).
pub fn load(dir: &Path) -> Result<Review, LoadError> {
    load_with(dir, &LoadOptions::default(), |_| {})
}

/// Loads a whole session, reporting progress as the file is read.
pub fn load_with(
    dir: &Path,
    options: &LoadOptions,
    mut progress: impl FnMut(Progress),
) -> Result<Review, LoadError> {
    let file_len = precheck(dir)?;
    let unreadable = |e: anyhow::Error| LoadError::Unreadable {
        dir: dir.to_path_buf(),
        why: format!("{e:#}"),
    };
    // The manifest is read twice (here for the layouts and the size, then by the reader):
    // it is small, and the ingest must exist before the scan starts.
    let manifest: Manifest =
        crate::input::read_capped(&dir.join(MANIFEST_FILE), &crate::input::SESSION_JSON)
            .map_err(anyhow::Error::from)
            .and_then(|b| Ok(serde_json::from_slice(&b)?))
            .map_err(|e| LoadError::NotASession {
                dir: dir.to_path_buf(),
                why: format!("{MANIFEST_FILE} is not a session manifest ({e})"),
            })?;
    let expected = manifest.summary.as_ref().map(|s| s.frames);
    let mut ing = ingest::Ingest::new(&manifest.known_layouts(), file_len, expected);
    let mut last_report = 0u64;
    let reader = SessionReader::open_streaming(dir, |e| {
        ing.on_event(e);
        if ing.bytes_seen - last_report >= 4 << 20 {
            last_report = ing.bytes_seen;
            progress(Progress {
                bytes: ing.bytes_seen,
                total: file_len,
            });
        }
    })
    .map_err(unreadable)?;
    ing.finish();
    progress(Progress {
        bytes: file_len,
        total: file_len,
    });
    let stats = ing.stats();
    let integrity = Integrity::assess(&reader.recovery, &reader.manifest, &stats, ing.losses());
    let mut review = Review {
        dir: dir.to_path_buf(),
        stats,
        recovery: reader.recovery.clone(),
        lost: integrity.losses.clone(),
        not_increasing: ing.not_increasing + stats.out_of_order,
        integrity,
        commands: Vec::new(),
        param_sets: Vec::new(),
        steps: Vec::new(),
        sweeps: Vec::new(),
        sweep_remarks: Vec::new(),
        columns: std::mem::take(&mut ing.columns),
        chunk_times: std::mem::take(&mut ing.chunk_times),
        manifest: reader.manifest.clone(),
        store: std::mem::take(&mut ing.store),
    };
    review.commands = place_commands(&reader.commands, &ing.answers, &review);
    review.param_sets = param_sets(&reader, &review);
    review.steps = steps::find_steps(&review, options);
    if options.sweeps && review.commands.iter().any(|c| is_sweep_start(c.kind())) {
        drop(reader);
        review.load_sweeps(dir);
    }
    Ok(review)
}

fn is_sweep_start(kind: &str) -> bool {
    kind == "StartSweep" || kind == "StartMultisine"
}

/// The checks before reading: a session folder, of a format and protocol this build reads.
/// Returns the telemetry file's length.
fn precheck(dir: &Path) -> Result<u64, LoadError> {
    let not = |why: String| LoadError::NotASession {
        dir: dir.to_path_buf(),
        why,
    };
    if !dir.is_dir() {
        return Err(not("no such folder".into()));
    }
    let mpath = dir.join(MANIFEST_FILE);
    if !mpath.is_file() {
        return Err(not(format!("it has no {MANIFEST_FILE}")));
    }
    let text = crate::input::read_capped(&mpath, &crate::input::SESSION_JSON).map_err(|e| {
        LoadError::Unreadable {
            dir: dir.to_path_buf(),
            why: format!("cannot read {MANIFEST_FILE}: {e}"),
        }
    })?;
    // Read loosely first: a newer format may not parse as this build's manifest, and must be
    // named as newer, not as broken.
    let v: Value = serde_json::from_slice(&text)
        .map_err(|e| not(format!("{MANIFEST_FILE} is not JSON ({e})")))?;
    let Some(format) = v.get("format").and_then(Value::as_u64) else {
        return Err(not(format!("{MANIFEST_FILE} has no session format")));
    };
    if format > u64::from(SESSION_FORMAT) {
        return Err(LoadError::NewerFormat {
            dir: dir.to_path_buf(),
            found: format,
            supported: SESSION_FORMAT,
            tool: v
                .get("tool_version")
                .and_then(Value::as_str)
                .unwrap_or("unknown")
                .to_string(),
        });
    }
    if let Some(p) = v
        .get("hello")
        .and_then(|h| h.get("protocol_version"))
        .and_then(Value::as_u64)
        && p > u64::from(crate::link::frame::PROTOCOL_VERSION)
    {
        return Err(LoadError::NewerProtocol {
            dir: dir.to_path_buf(),
            found: p,
            supported: crate::link::frame::PROTOCOL_VERSION,
        });
    }
    let tpath = dir.join(TELEMETRY_FILE);
    match std::fs::metadata(&tpath) {
        Ok(m) if m.is_file() => Ok(m.len()),
        _ => Err(not(format!("it has no {TELEMETRY_FILE}"))),
    }
}

/// "SetDemand traverse value=0.2" from a logged command.
fn command_text(c: &Value) -> String {
    let Some(obj) = c.as_object() else {
        return c.to_string();
    };
    let mut out = obj
        .get("type")
        .and_then(Value::as_str)
        .unwrap_or("?")
        .to_string();
    if let Some(a) = obj.get("axis").and_then(Value::as_str) {
        out.push(' ');
        out.push_str(a);
    }
    for (k, v) in obj {
        if k == "type" || k == "axis" {
            continue;
        }
        let v = match v {
            Value::String(s) => s.clone(),
            Value::Object(m) => m
                .iter()
                .map(|(k, v)| format!("{k}={}", v.as_str().map_or(v.to_string(), str::to_string)))
                .collect::<Vec<_>>()
                .join(" "),
            other => other.to_string(),
        };
        out.push_str(&format!(" {k}={v}"));
    }
    out
}

fn place_commands(
    log: &[CommandLogEntry],
    answers: &std::collections::HashMap<u32, ingest::Answer>,
    review: &Review,
) -> Vec<ReviewCommand> {
    let (first, last) = (
        review.store.oldest_time().unwrap_or(0.0),
        review.store.newest_time().unwrap_or(0.0),
    );
    log.iter()
        .map(|e| {
            let answered = e.cmd_id.and_then(|id| answers.get(&id));
            let (device_s, placement) = match answered {
                Some(ingest::Answer {
                    device_s: Some(t), ..
                }) => (*t, Placement::Answer),
                Some(ingest::Answer { device_s: None, .. }) => (first, Placement::Outside),
                None => match review.device_time_of_host(e.host_time_us) {
                    Some(t) => (t, Placement::HostTime),
                    None => {
                        let before = review
                            .chunk_times
                            .first()
                            .is_none_or(|c| e.host_time_us < c.0);
                        (if before { first } else { last }, Placement::Outside)
                    }
                },
            };
            ReviewCommand {
                host_time_us: e.host_time_us,
                device_s,
                placement,
                text: command_text(&e.command),
                outcome: Outcome::from_json(&e.outcome),
                entry: e.clone(),
            }
        })
        .collect()
}

/// The parameter set at the start, then one at every acknowledged change, by
/// [`SessionReader::parameters_at`] at the command's host time.
fn param_sets(reader: &SessionReader, review: &Review) -> Vec<ParamSet> {
    let start = review.store.oldest_time().unwrap_or(0.0);
    let mut sets = vec![ParamSet {
        from_s: start,
        params: reader.parameters_at(0),
    }];
    for c in &review.commands {
        if !c.outcome.is_ack() || !matches!(c.kind(), "SetParam" | "GetAllParams") {
            continue;
        }
        let params = reader.parameters_at(c.host_time_us);
        if sets.last().is_some_and(|s| s.params == params) {
            continue;
        }
        sets.push(ParamSet {
            from_s: c.device_s.max(start),
            params,
        });
    }
    sets
}

impl Review {
    /// The session's name (its folder's).
    pub fn name(&self) -> String {
        self.dir.file_name().map_or_else(
            || self.dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    }

    /// Device time span of the telemetry, s.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((self.store.oldest_time()?, self.store.newest_time()?))
    }

    /// Bytes the review's structures hold (store, commands, tables; the manifest's JSON not
    /// counted).
    pub fn memory_bytes(&self) -> usize {
        self.store.memory_bytes()
            + self.chunk_times.capacity() * std::mem::size_of::<(u64, f64)>()
            + self.commands.capacity() * std::mem::size_of::<ReviewCommand>()
            + self
                .steps
                .iter()
                .map(|s| {
                    s.record
                        .as_ref()
                        .map_or(0, |r| (r.t.len() + r.demand.len() + r.response.len()) * 8)
                })
                .sum::<usize>()
            + self
                .sweeps
                .iter()
                .map(|s| {
                    s.frf
                        .as_ref()
                        .map_or(0, |f| f.len() * std::mem::size_of::<FrfPoint>())
                })
                .sum::<usize>()
    }

    /// Whether recovery lost anything (damage, a torn end, unreadable command lines, gaps,
    /// disagreement with the manifest).
    pub fn lost_anything(&self) -> bool {
        !self.integrity.clean || !self.lost.is_empty() || self.not_increasing > 0
    }

    /// What was lost, in sentences (empty when nothing): the session's integrity remarks
    /// (as every reader gives them), then the link's errors.
    pub fn loss_report(&self) -> Vec<String> {
        let mut out = self.integrity.remarks.clone();
        if self.not_increasing > self.stats.out_of_order {
            out.push(format!(
                "{} frames not shown: their device time did not increase",
                self.not_increasing - self.stats.out_of_order
            ));
        }
        if self.stats.crc_errors + self.stats.framing_errors > 0 {
            out.push(format!(
                "{} frames failed their CRC or framing on the link",
                self.stats.crc_errors + self.stats.framing_errors
            ));
        }
        out
    }

    /// The device time at host time `t_us`, through the chunk times (`None` outside them).
    pub fn device_time_of_host(&self, t_us: u64) -> Option<f64> {
        let i = self.chunk_times.partition_point(|c| c.0 <= t_us);
        let (h, d) = *self.chunk_times.get(i.checked_sub(1)?)?;
        let est = d + t_us.saturating_sub(h) as f64 / 1e6;
        // Not past the next chunk's first frame (the host may have waited between chunks).
        Some(match self.chunk_times.get(i) {
            Some(&(_, next)) => est.min(next),
            None => est.min(self.store.newest_time().unwrap_or(est)),
        })
    }

    /// The parameters in force at device time `t_s`.
    pub fn parameters_at(&self, t_s: f64) -> &[(ParamId, f64)] {
        let i = self.param_sets.partition_point(|s| s.from_s <= t_s);
        &self.param_sets[i.saturating_sub(1).min(self.param_sets.len() - 1)].params
    }

    /// Index of the parameter set in force at `t_s`.
    pub fn param_set_at(&self, t_s: f64) -> usize {
        self.param_sets
            .partition_point(|s| s.from_s <= t_s)
            .saturating_sub(1)
    }

    /// The command nearest to device time `t_s` within `tolerance_s`.
    pub fn command_near(&self, t_s: f64, tolerance_s: f64) -> Option<usize> {
        self.commands
            .iter()
            .enumerate()
            .map(|(i, c)| (i, (c.device_s - t_s).abs()))
            .filter(|&(_, d)| d <= tolerance_s)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// Min/max-decimated points of `key` over `[t0, t1]` in `px` columns.
    pub fn decimated(&self, key: SignalKey, t0: f64, t1: f64, px: usize) -> PlotPoints {
        let cols = Columns::new(&self.store, t0, t1, px);
        decimate(&self.store, key, &cols)
    }

    /// The overview of the whole recording: every signal min/max-decimated into `px` columns.
    pub fn overview(&self, px: usize) -> Vec<(SignalKey, PlotPoints)> {
        let Some((t0, t1)) = self.span() else {
            return Vec::new();
        };
        let cols = Columns::new(&self.store, t0, t1, px);
        self.store
            .signals()
            .map(|k| (k, decimate(&self.store, k, &cols)))
            .collect()
    }

    /// Estimates every sweep's FRF (opens the session whole: the sweep finder reads its
    /// bytes).
    fn load_sweeps(&mut self, dir: &Path) {
        let found = SessionReader::open(dir)
            .map_err(|e| format!("{e:#}"))
            .and_then(|r| find_sweeps(&r, None).map_err(|e| format!("{e:#}")));
        match found {
            Ok(found) => {
                self.sweep_remarks = found.remarks;
                self.sweeps = found
                    .sweeps
                    .iter()
                    .map(|s| ReviewSweep {
                        axis: s.axis,
                        title: format!(
                            "{} ({} loop)",
                            s.excitation.name_in_words(),
                            loop_name(s.sweep_loop)
                        ),
                        start_s: s.start_time_us.map(|t| t as f64 / 1e6),
                        end: s.end,
                        reason: s.reason.clone(),
                        frf: s.frf().map_err(|e| e.to_string()),
                    })
                    .collect();
            }
            Err(e) => self.sweep_remarks = vec![format!("the sweeps could not be read: {e}")],
        }
    }
}
