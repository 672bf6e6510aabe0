//! The session reader: opens a session folder, recovers every intact chunk of a truncated or
//! damaged recording, and reports what was lost and where.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::session::format::{CHUNK_MAGIC, ChunkRef, FILE_MAGIC, INDEX_ENTRY, Parse, parse_chunk};
use crate::session::manifest::{CommandLogEntry, Manifest};
use crate::session::{COMMANDS_FILE, INDEX_FILE, MANIFEST_FILE, TELEMETRY_FILE};

/// What recovery found.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Recovery {
    /// Intact chunks and the bytes they carry.
    pub chunks: usize,
    pub bytes: u64,
    /// Damaged regions skipped: (file offset, length in bytes).
    pub damaged: Vec<(u64, u64)>,
    /// Bytes at the end of the file that form no complete chunk (a torn last write).
    pub truncated_tail: u64,
    /// The index was missing, short or inconsistent and was rebuilt from the telemetry.
    pub index_rebuilt: bool,
    /// Lines of `commands.jsonl` that could not be read (a torn last line after a crash).
    pub bad_command_lines: usize,
    /// Whether the session was closed cleanly (the manifest has a summary).
    pub closed_cleanly: bool,
}

impl Recovery {
    /// Whether nothing at all was lost.
    pub fn is_clean(&self) -> bool {
        self.damaged.is_empty() && self.truncated_tail == 0 && self.bad_command_lines == 0
    }
}

/// An opened session.
#[derive(Debug)]
pub struct SessionReader {
    pub dir: PathBuf,
    pub manifest: Manifest,
    pub commands: Vec<CommandLogEntry>,
    pub recovery: Recovery,
    data: Vec<u8>,
    chunks: Vec<ChunkRef>,
}

impl SessionReader {
    /// Opens a session folder, recovering what it can.
    pub fn open(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            bail!(
                "{} is not a session folder (no such directory)",
                dir.display()
            );
        }
        let mpath = dir.join(MANIFEST_FILE);
        let text = fs::read(&mpath).with_context(|| format!("cannot read {}", mpath.display()))?;
        let manifest: Manifest = serde_json::from_slice(&text)
            .with_context(|| format!("{} is not a valid session manifest", mpath.display()))?;
        let tpath = dir.join(TELEMETRY_FILE);
        let data = fs::read(&tpath).with_context(|| format!("cannot read {}", tpath.display()))?;
        if data.len() < FILE_MAGIC.len() || &data[..FILE_MAGIC.len()] != FILE_MAGIC {
            bail!(
                "{} is not a gimbal-bench telemetry file (bad magic)",
                tpath.display()
            );
        }
        let (chunks, mut recovery) = scan(&data);
        recovery.index_rebuilt = !index_matches(&dir.join(INDEX_FILE), &chunks);
        let (commands, bad) = read_commands(&dir.join(COMMANDS_FILE));
        recovery.bad_command_lines = bad;
        recovery.closed_cleanly = manifest.summary.is_some();
        // The manifest's log is complete after a clean close; otherwise commands.jsonl is.
        let commands = if manifest.commands.len() >= commands.len() {
            manifest.commands.clone()
        } else {
            commands
        };
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest,
            commands,
            recovery,
            data,
            chunks,
        })
    }

    /// The intact chunks: host time (µs since the session's start) and bytes as received.
    pub fn chunks(&self) -> impl Iterator<Item = (u64, &[u8])> + '_ {
        self.chunks.iter().map(|c| {
            (
                c.host_time_us,
                &self.data[c.payload_offset as usize..c.payload_offset as usize + c.len],
            )
        })
    }

    /// Index of the first chunk at or after host time `t_us` (binary search).
    pub fn seek(&self, t_us: u64) -> usize {
        self.chunks.partition_point(|c| c.host_time_us < t_us)
    }

    /// Number of intact chunks.
    pub fn chunk_count(&self) -> usize {
        self.chunks.len()
    }

    /// Host time span of the recording, µs.
    pub fn duration_us(&self) -> u64 {
        self.chunks.last().map(|c| c.host_time_us).unwrap_or(0)
    }
}

/// Walks the telemetry file chunk by chunk; on damage, scans forward for the next valid chunk.
fn scan(data: &[u8]) -> (Vec<ChunkRef>, Recovery) {
    let mut chunks = Vec::new();
    let mut rec = Recovery::default();
    let mut pos = FILE_MAGIC.len();
    let magic = CHUNK_MAGIC.to_le_bytes();
    while pos < data.len() {
        match parse_chunk(&data[pos..]) {
            Parse::Chunk {
                host_time_us,
                len,
                total,
            } => {
                chunks.push(ChunkRef {
                    offset: pos as u64,
                    host_time_us,
                    payload_offset: (pos + 20) as u64,
                    len,
                });
                rec.chunks += 1;
                rec.bytes += len as u64;
                pos += total;
            }
            Parse::Truncated => {
                // Could also be damage followed by more chunks: look for a later valid one.
                match next_valid(data, pos + 1, &magic) {
                    Some(next) => {
                        rec.damaged.push((pos as u64, (next - pos) as u64));
                        pos = next;
                    }
                    None => {
                        rec.truncated_tail = (data.len() - pos) as u64;
                        break;
                    }
                }
            }
            Parse::Invalid => match next_valid(data, pos + 1, &magic) {
                Some(next) => {
                    rec.damaged.push((pos as u64, (next - pos) as u64));
                    pos = next;
                }
                None => {
                    rec.damaged.push((pos as u64, (data.len() - pos) as u64));
                    break;
                }
            },
        }
    }
    (chunks, rec)
}

/// The offset of the next chunk at or after `from` whose CRC checks.
fn next_valid(data: &[u8], from: usize, magic: &[u8; 4]) -> Option<usize> {
    let mut i = from;
    while i + 4 <= data.len() {
        if &data[i..i + 4] == magic && matches!(parse_chunk(&data[i..]), Parse::Chunk { .. }) {
            return Some(i);
        }
        i += 1;
    }
    None
}

/// Whether `index.bin` lists exactly the recovered chunks.
fn index_matches(path: &Path, chunks: &[ChunkRef]) -> bool {
    let Ok(bytes) = fs::read(path) else {
        return false;
    };
    if bytes.len() != chunks.len() * INDEX_ENTRY {
        return false;
    }
    bytes.chunks_exact(INDEX_ENTRY).zip(chunks).all(|(e, c)| {
        let t = u64::from_le_bytes(e[..8].try_into().unwrap_or([0; 8]));
        let o = u64::from_le_bytes(e[8..].try_into().unwrap_or([0; 8]));
        t == c.host_time_us && o == c.offset
    })
}

/// Reads `commands.jsonl`, counting lines that do not parse.
fn read_commands(path: &Path) -> (Vec<CommandLogEntry>, usize) {
    let Ok(text) = fs::read_to_string(path) else {
        return (Vec::new(), 0);
    };
    let mut bad = 0;
    let entries = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .filter_map(|l| match serde_json::from_str(l) {
            Ok(e) => Some(e),
            Err(_) => {
                bad += 1;
                None
            }
        })
        .collect();
    (entries, bad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::manifest::Summary;
    use crate::session::writer::SessionWriter;
    use std::io::Write;

    fn manifest() -> Manifest {
        Manifest::new(
            "t",
            serde_json::json!({"kind": "simulated"}),
            serde_json::json!([]),
            serde_json::json!({}),
        )
    }

    fn record(dir: &Path, n: u64) -> Vec<u8> {
        let mut w = SessionWriter::create(dir, manifest()).unwrap();
        let mut all = Vec::new();
        for k in 0..n {
            let bytes: Vec<u8> = (0..92)
                .map(|i| (k as u8).wrapping_mul(31).wrapping_add(i))
                .collect();
            w.append_at(k * 1000, &bytes).unwrap();
            all.extend_from_slice(&bytes);
        }
        w.close(Summary {
            frames: n,
            lost: 0,
            crc_errors: 0,
            duration_s: n as f64 / 1e3,
            ..Default::default()
        })
        .unwrap();
        all
    }

    #[test]
    fn clean_session_round_trips_every_byte() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s1");
        let sent = record(&dir, 1000);
        let r = SessionReader::open(&dir).unwrap();
        assert!(
            r.recovery.is_clean() && r.recovery.closed_cleanly && !r.recovery.index_rebuilt,
            "{:?}",
            r.recovery
        );
        let got: Vec<u8> = r.chunks().flat_map(|(_, b)| b.iter().copied()).collect();
        assert_eq!(got, sent);
        // A chunk closes once its first byte is 20 ms old: 21 frames of 1 ms each, so 1000
        // frames make 47 full chunks and one of 13; chunk i starts at 21·i ms.
        assert_eq!(r.chunk_count(), 48);
        assert_eq!(r.seek(500_000), 24);
        assert!(
            SessionWriter::create(&dir, manifest()).is_err(),
            "an existing session must never be overwritten"
        );
    }

    #[test]
    fn damaged_and_truncated_sessions_recover_every_intact_chunk() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s2");
        record(&dir, 1000);
        let path = dir.join(TELEMETRY_FILE);
        let mut data = fs::read(&path).unwrap();
        let chunk_len = 20 + 21 * 92;
        // Flip a byte inside chunk 10, then tear the file in the middle of the last chunk.
        data[8 + 10 * chunk_len + 100] ^= 0xFF;
        data.truncate(data.len() - 500);
        fs::write(&path, &data).unwrap();
        let mut f = fs::OpenOptions::new()
            .append(true)
            .open(dir.join(COMMANDS_FILE))
            .unwrap();
        f.write_all(b"{\"host_time_us\": 12, \"comm").unwrap();
        let r = SessionReader::open(&dir).unwrap();
        assert_eq!(r.recovery.chunks, 46);
        assert_eq!(
            r.recovery.damaged,
            vec![((8 + 10 * chunk_len) as u64, chunk_len as u64)]
        );
        assert_eq!(r.recovery.truncated_tail, (20 + 13 * 92 - 500) as u64);
        assert!(r.recovery.index_rebuilt);
        assert_eq!(r.recovery.bad_command_lines, 1);
    }
}
