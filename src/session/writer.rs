//! The session writer: creates a session folder without ever overwriting one, appends received
//! bytes and command outcomes, and keeps everything on disk at most ~100 ms behind.
//!
//! Policy: received bytes collect in memory and are written as one chunk every
//! [`CHUNK_PERIOD_US`]; written data is `fdatasync`ed every [`SYNC_PERIOD_US`]. The caller
//! drives the clock with [`SessionWriter::tick`] (a recorder loop calls it at least every
//! 20 ms, even when nothing arrives), so the worst-case loss on a kill is
//! `CHUNK_PERIOD_US + SYNC_PERIOD_US` plus one tick: under 100 ms.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::session::format::{FILE_MAGIC, MAX_CHUNK, encode_chunk, encode_index};
use crate::session::manifest::{CommandLogEntry, Manifest, Note, Summary};
use crate::session::{COMMANDS_FILE, INDEX_FILE, MANIFEST_FILE, TELEMETRY_FILE};

/// Bytes are written out as a chunk at least this often (µs).
pub const CHUNK_PERIOD_US: u64 = 20_000;
/// Written data is synced to the disk at least this often (µs).
pub const SYNC_PERIOD_US: u64 = 50_000;

/// An open session being recorded.
pub struct SessionWriter {
    dir: PathBuf,
    start: Instant,
    manifest: Manifest,
    telemetry: File,
    index: File,
    commands: File,
    offset: u64,
    pending: Vec<u8>,
    pending_since_us: Option<u64>,
    unsynced_since_us: Option<u64>,
    scratch: Vec<u8>,
    bytes: u64,
}

impl SessionWriter {
    /// Creates `dir` (its parent may not exist yet) and the session's files. Refuses a folder
    /// that exists already: nothing recorded is ever overwritten.
    pub fn create(dir: &Path, manifest: Manifest) -> Result<Self> {
        if dir.exists() {
            bail!(
                "session folder {} exists already: choose a new name (nothing was overwritten)",
                dir.display()
            );
        }
        if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
            fs::create_dir_all(parent).with_context(|| {
                format!("cannot create the sessions folder {}", parent.display())
            })?;
        }
        fs::create_dir(dir)
            .with_context(|| format!("cannot create session folder {}", dir.display()))?;
        let start = Instant::now();
        let mut manifest = manifest;
        manifest.started_unix_us = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_micros() as u64)
            .unwrap_or(0);
        write_manifest(dir, &manifest)?;
        let open = |name: &str| -> Result<File> {
            let path = dir.join(name);
            OpenOptions::new()
                .create_new(true)
                .append(true)
                .open(&path)
                .with_context(|| format!("cannot create {}", path.display()))
        };
        let mut telemetry = open(TELEMETRY_FILE)?;
        telemetry
            .write_all(FILE_MAGIC)
            .context("cannot write telemetry.bin")?;
        telemetry.sync_data().context("cannot sync telemetry.bin")?;
        let index = open(INDEX_FILE)?;
        let commands = open(COMMANDS_FILE)?;
        sync_dir(dir);
        Ok(Self {
            dir: dir.to_path_buf(),
            start,
            manifest,
            telemetry,
            index,
            commands,
            offset: FILE_MAGIC.len() as u64,
            pending: Vec::with_capacity(64 * 1024),
            pending_since_us: None,
            unsynced_since_us: None,
            scratch: Vec::with_capacity(64 * 1024),
            bytes: 0,
        })
    }

    /// The session folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Host time since the session was created, µs.
    pub fn now_us(&self) -> u64 {
        self.start.elapsed().as_micros() as u64
    }

    /// Host time of `at` since the session was created, µs (0 for an earlier instant).
    pub fn host_time_us(&self, at: Instant) -> u64 {
        at.saturating_duration_since(self.start).as_micros() as u64
    }

    /// Bytes appended so far.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// The manifest as it will be written.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Changes the manifest (e.g. to add what became known after the start) and rewrites it
    /// atomically.
    pub fn update_manifest(&mut self, change: impl FnOnce(&mut Manifest)) -> Result<()> {
        change(&mut self.manifest);
        write_manifest(&self.dir, &self.manifest)
    }

    /// Appends bytes received now.
    pub fn append(&mut self, bytes: &[u8]) -> Result<()> {
        let t = self.now_us();
        self.append_at(t, bytes)
    }

    /// Appends bytes received at host time `t_us`.
    pub fn append_at(&mut self, t_us: u64, bytes: &[u8]) -> Result<()> {
        if bytes.is_empty() {
            return Ok(());
        }
        self.pending_since_us.get_or_insert(t_us);
        self.pending.extend_from_slice(bytes);
        self.bytes += bytes.len() as u64;
        if self.pending.len() >= MAX_CHUNK / 2 {
            self.write_chunk(t_us)?;
        }
        self.tick_at(t_us)
    }

    /// Writes and syncs what is due at the current host time.
    pub fn tick(&mut self) -> Result<()> {
        let t = self.now_us();
        self.tick_at(t)
    }

    /// Writes and syncs what is due at host time `t_us`.
    pub fn tick_at(&mut self, t_us: u64) -> Result<()> {
        if self
            .pending_since_us
            .is_some_and(|t0| t_us.saturating_sub(t0) >= CHUNK_PERIOD_US)
        {
            self.write_chunk(t_us)?;
        }
        if self
            .unsynced_since_us
            .is_some_and(|t0| t_us.saturating_sub(t0) >= SYNC_PERIOD_US)
        {
            self.sync_written()?;
        }
        Ok(())
    }

    /// Logs a command and its outcome (appended and synced at once: commands are rare and
    /// precious).
    pub fn log_command(&mut self, entry: CommandLogEntry) -> Result<()> {
        let mut line = serde_json::to_vec(&entry).context("cannot encode a command log entry")?;
        line.push(b'\n');
        self.commands
            .write_all(&line)
            .context("cannot append to commands.jsonl")?;
        self.commands
            .sync_data()
            .context("cannot sync commands.jsonl")?;
        self.manifest.commands.push(entry);
        Ok(())
    }

    /// Adds a user note (kept in the manifest, rewritten atomically).
    pub fn note(&mut self, text: &str) -> Result<()> {
        let host_time_us = self.now_us();
        self.manifest.notes.push(Note {
            host_time_us,
            text: text.to_string(),
        });
        write_manifest(&self.dir, &self.manifest)
    }

    /// Writes pending bytes and syncs everything now.
    pub fn sync(&mut self) -> Result<()> {
        if self.pending_since_us.is_some() {
            let t = self.now_us();
            self.write_chunk(t)?;
        }
        self.sync_written()
    }

    /// Syncs the chunks written so far (pending bytes stay pending).
    fn sync_written(&mut self) -> Result<()> {
        self.telemetry
            .sync_data()
            .context("cannot sync telemetry.bin")?;
        self.index.sync_data().context("cannot sync index.bin")?;
        self.unsynced_since_us = None;
        Ok(())
    }

    /// Closes cleanly: flushes, syncs, and completes the manifest with the command log and a
    /// summary.
    pub fn close(mut self, mut summary: Summary) -> Result<Manifest> {
        self.sync()?;
        summary.bytes = self.bytes;
        self.manifest.summary = Some(summary);
        write_manifest(&self.dir, &self.manifest)?;
        Ok(self.manifest)
    }

    fn write_chunk(&mut self, t_us: u64) -> Result<()> {
        let Some(t0) = self.pending_since_us.take() else {
            return Ok(());
        };
        self.scratch.clear();
        encode_chunk(&mut self.scratch, t0, &self.pending);
        self.telemetry
            .write_all(&self.scratch)
            .context("cannot append to telemetry.bin")?;
        self.index
            .write_all(&encode_index(t0, self.offset))
            .context("cannot append to index.bin")?;
        self.offset += self.scratch.len() as u64;
        self.pending.clear();
        self.unsynced_since_us.get_or_insert(t_us);
        Ok(())
    }
}

/// Writes the manifest atomically (temporary file, sync, rename: [`crate::output`]); a write
/// that fails leaves the previous manifest and no temporary.
fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<()> {
    let text = serde_json::to_vec_pretty(manifest).context("cannot encode session.json")?;
    crate::output::write_file(&dir.join(MANIFEST_FILE), true, &text)?;
    Ok(())
}

/// Syncs a directory entry (best effort: not every file system supports it).
fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}
