//! The session reader: opens a session folder, recovers every intact chunk of a truncated or
//! damaged recording, and reports what was lost and where.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::link::ParamId;
use crate::session::describe::params_from_json;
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

    /// The parameters in force at host time `t_us`: those read at the start, then every value
    /// the device acknowledged (a `SetParam` or a `GetAllParams`) logged at or before `t_us`.
    /// Sorted by id. A refused or unanswered command changes nothing, as on the device.
    pub fn parameters_at(&self, t_us: u64) -> Vec<(ParamId, f64)> {
        let mut now: BTreeMap<ParamId, f64> = params_from_json(&self.manifest.parameters_at_start)
            .into_iter()
            .collect();
        for c in self.commands.iter().filter(|c| c.host_time_us <= t_us) {
            let Some(ack) = c.outcome.get("ack") else {
                continue;
            };
            if let Some(all) = ack.get("params") {
                now.extend(params_from_json(all));
            } else if let (Some(id), Some(v)) = (
                ack.get("param")
                    .and_then(|p| p.as_str())
                    .and_then(ParamId::from_name),
                ack.get("value").and_then(|v| v.as_f64()),
            ) {
                now.insert(id, v);
            }
        }
        now.into_iter().collect()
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
pub(crate) fn read_commands(path: &Path) -> (Vec<CommandLogEntry>, usize) {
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
    use crate::link::{Command, LinkError, Reply};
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

    #[test]
    fn parameters_at_follow_the_acknowledged_changes_only() {
        use crate::session::describe::{command_json, outcome_json};
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("params");
        let mut m = manifest();
        let (kp, ki) = (ParamId(0x0101), ParamId(0x0102));
        m.parameters_at_start = serde_json::json!({"traverse.kp": 1.0, "traverse.ki": 5.0});
        let mut w = SessionWriter::create(&dir, m).unwrap();
        let mut log = |t: u64, command: Command, outcome: Result<Reply, LinkError>| {
            w.log_command(CommandLogEntry {
                host_time_us: t,
                cmd_id: None,
                command: command_json(&command),
                outcome: outcome_json(&outcome),
                round_trip_us: Some(100),
            })
            .unwrap()
        };
        let set = |value| Command::SetParam { id: kp, value };
        log(100, set(2.0), Ok(Reply::Param(kp, 2.0)));
        let refused = LinkError::Nack {
            code: crate::link::NackCode::OutOfRange,
            reason: "too large".into(),
        };
        log(200, set(9.0), Err(refused));
        log(
            250,
            set(8.0),
            Err(LinkError::Timeout {
                tries: 3,
                command: "SetParam",
            }),
        );
        let all = vec![(kp, 3.0), (ki, 6.0)];
        log(300, Command::GetAllParams, Ok(Reply::Params(all)));
        w.append_at(400, &[0u8]).unwrap();
        w.close(Summary::default()).unwrap();
        let r = SessionReader::open(&dir).unwrap();
        let at = |t| r.parameters_at(t);
        assert_eq!(at(50), vec![(kp, 1.0), (ki, 5.0)]);
        assert_eq!(at(100), vec![(kp, 2.0), (ki, 5.0)]);
        assert_eq!(
            at(299),
            vec![(kp, 2.0), (ki, 5.0)],
            "a NACK or a timeout changes nothing"
        );
        assert_eq!(at(300), vec![(kp, 3.0), (ki, 6.0)]);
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
