//! The session reader: opens a session folder, recovers every intact chunk of a truncated or
//! damaged recording, and reports what was lost and where.

use std::collections::BTreeMap;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::link::ParamId;
use crate::session::describe::params_from_json;
use crate::session::format::{
    CHUNK_HEADER, CHUNK_MAGIC, ChunkRef, FILE_MAGIC, INDEX_ENTRY, MAX_CHUNK, Parse, parse_chunk,
};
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
        check_dir(dir)?;
        let manifest = read_manifest(dir)?;
        let tpath = dir.join(TELEMETRY_FILE);
        let data = fs::read(&tpath).with_context(|| format!("cannot read {}", tpath.display()))?;
        if data.len() < FILE_MAGIC.len() || &data[..FILE_MAGIC.len()] != FILE_MAGIC {
            bail!(
                "{} is not a gimbal-bench telemetry file (bad magic)",
                tpath.display()
            );
        }
        let (chunks, recovery) = scan(&data);
        Ok(Self::finish(dir, manifest, recovery, data, chunks))
    }

    /// Opens a session like [`open`](Self::open) but streams its telemetry instead of holding
    /// it: the file is read in windows of a few MB and every intact chunk and every loss goes
    /// to `on` in file order. The reader returned holds no telemetry bytes ([`chunks`](Self::chunks)
    /// yields nothing; [`holds_telemetry`](Self::holds_telemetry) is false) but everything else:
    /// manifest, command log, recovery, chunk times, [`parameters_at`](Self::parameters_at).
    /// For sessions too long to hold twice (the file and what is built from it).
    pub fn open_streaming(dir: &Path, mut on: impl FnMut(ScanEvent<'_>)) -> Result<Self> {
        check_dir(dir)?;
        let manifest = read_manifest(dir)?;
        let tpath = dir.join(TELEMETRY_FILE);
        let mut file =
            fs::File::open(&tpath).with_context(|| format!("cannot read {}", tpath.display()))?;
        let mut magic = [0u8; FILE_MAGIC.len()];
        if file.read_exact(&mut magic).is_err() || &magic != FILE_MAGIC {
            bail!(
                "{} is not a gimbal-bench telemetry file (bad magic)",
                tpath.display()
            );
        }
        let mut chunks = Vec::new();
        let recovery = scan_stream(file, FILE_MAGIC.len() as u64, |e| {
            chunks.extend(chunk_ref(&e));
            on(e);
        })
        .with_context(|| format!("cannot read {}", tpath.display()))?;
        Ok(Self::finish(dir, manifest, recovery, Vec::new(), chunks))
    }

    fn finish(
        dir: &Path,
        manifest: Manifest,
        mut recovery: Recovery,
        data: Vec<u8>,
        chunks: Vec<ChunkRef>,
    ) -> Self {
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
        Self {
            dir: dir.to_path_buf(),
            manifest,
            commands,
            recovery,
            data,
            chunks,
        }
    }

    /// Whether the telemetry bytes are held (false after [`open_streaming`](Self::open_streaming)).
    pub fn holds_telemetry(&self) -> bool {
        !self.data.is_empty() || self.chunks.iter().all(|c| c.len == 0)
    }

    /// The intact chunks: host time (µs since the session's start) and bytes as received.
    pub fn chunks(&self) -> impl Iterator<Item = (u64, &[u8])> + '_ {
        // A streamed reader holds no bytes: its chunks are skipped rather than sliced.
        self.chunks.iter().filter_map(|c| {
            let a = c.payload_offset as usize;
            Some((c.host_time_us, self.data.get(a..a + c.len)?))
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

/// What the scan of `telemetry.bin` meets, in file order (see
/// [`SessionReader::open_streaming`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScanEvent<'a> {
    /// An intact chunk: its file offset, host time and payload (bytes as received).
    Chunk {
        offset: u64,
        host_time_us: u64,
        bytes: &'a [u8],
    },
    /// A damaged region skipped: file offset and length.
    Damaged { offset: u64, len: u64 },
    /// Bytes at the end of the file that form no complete chunk (a torn last write).
    TruncatedTail { offset: u64, len: u64 },
}

/// Bytes the streaming scan reads ahead beyond the largest chunk.
const SCAN_WINDOW: usize = 4 << 20;
/// Bytes a parse needs in view to decide (a whole chunk of the largest size).
const SCAN_NEED: usize = CHUNK_HEADER + MAX_CHUNK;

/// A window onto a byte source: `buf` holds the source from offset `base`.
struct Window<R> {
    src: R,
    buf: Vec<u8>,
    base: u64,
    eof: bool,
}

impl<R: Read> Window<R> {
    /// Makes `buf[pos..]` hold at least [`SCAN_NEED`] bytes, or everything to the end of the
    /// source; drops the bytes before `pos` (returns the new index of `pos`).
    fn ensure(&mut self, pos: usize) -> std::io::Result<usize> {
        if self.eof || self.buf.len() - pos >= SCAN_NEED {
            return Ok(pos);
        }
        self.buf.drain(..pos);
        self.base += pos as u64;
        let target = SCAN_NEED + SCAN_WINDOW;
        while self.buf.len() < target {
            let have = self.buf.len();
            self.buf.resize(target, 0);
            match self.src.read(&mut self.buf[have..]) {
                Ok(0) => {
                    self.buf.truncate(have);
                    self.eof = true;
                    break;
                }
                Ok(n) => self.buf.truncate(have + n),
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => self.buf.truncate(have),
                Err(e) => {
                    self.buf.truncate(have);
                    return Err(e);
                }
            }
        }
        Ok(0)
    }
}

/// Walks the chunks of `src` (the telemetry file from offset `start`, just after its magic)
/// in bounded memory; on damage, scans forward for the next valid chunk. Every intact chunk
/// and every loss goes to `on` in file order.
fn scan_stream<R: Read>(
    src: R,
    start: u64,
    mut on: impl FnMut(ScanEvent<'_>),
) -> std::io::Result<Recovery> {
    let mut rec = Recovery::default();
    let mut w = Window {
        src,
        buf: Vec::new(),
        base: start,
        eof: false,
    };
    let magic = CHUNK_MAGIC.to_le_bytes();
    let mut pos = 0usize;
    loop {
        pos = w.ensure(pos)?;
        if pos >= w.buf.len() {
            break;
        }
        let parsed = parse_chunk(&w.buf[pos..]);
        if let Parse::Chunk {
            host_time_us,
            len,
            total,
        } = parsed
        {
            on(ScanEvent::Chunk {
                offset: w.base + pos as u64,
                host_time_us,
                bytes: &w.buf[pos + CHUNK_HEADER..pos + CHUNK_HEADER + len],
            });
            rec.chunks += 1;
            rec.bytes += len as u64;
            pos += total;
            continue;
        }
        // Damage here (or a torn end): look for the next chunk whose CRC checks.
        let bad_at = w.base + pos as u64;
        let mut i = pos + 1;
        let next = loop {
            i = w.ensure(i)?;
            if i + 4 > w.buf.len() {
                break None;
            }
            if w.buf[i..i + 4] == magic && matches!(parse_chunk(&w.buf[i..]), Parse::Chunk { .. }) {
                break Some(i);
            }
            i += 1;
        };
        match next {
            Some(n) => {
                let len = w.base + n as u64 - bad_at;
                rec.damaged.push((bad_at, len));
                on(ScanEvent::Damaged {
                    offset: bad_at,
                    len,
                });
                pos = n;
            }
            None => {
                // At the end of the source: everything from `bad_at` on is lost.
                let len = w.base + w.buf.len() as u64 - bad_at;
                if matches!(parsed, Parse::Truncated) {
                    rec.truncated_tail = len;
                    on(ScanEvent::TruncatedTail {
                        offset: bad_at,
                        len,
                    });
                } else {
                    rec.damaged.push((bad_at, len));
                    on(ScanEvent::Damaged {
                        offset: bad_at,
                        len,
                    });
                }
                break;
            }
        }
    }
    Ok(rec)
}

/// Walks the telemetry file held in memory (see [`scan_stream`]).
/// Where an intact chunk of a scan lies (`None` for the other events).
fn chunk_ref(e: &ScanEvent<'_>) -> Option<ChunkRef> {
    match *e {
        ScanEvent::Chunk {
            offset,
            host_time_us,
            bytes,
        } => Some(ChunkRef {
            offset,
            host_time_us,
            payload_offset: offset + CHUNK_HEADER as u64,
            len: bytes.len(),
        }),
        _ => None,
    }
}

fn scan(data: &[u8]) -> (Vec<ChunkRef>, Recovery) {
    let mut chunks = Vec::new();
    let start = FILE_MAGIC.len().min(data.len());
    let rec = scan_stream(&data[start..], start as u64, |e| {
        chunks.extend(chunk_ref(&e));
    })
    // Reading from memory cannot fail.
    .unwrap_or_default();
    (chunks, rec)
}

fn check_dir(dir: &Path) -> Result<()> {
    if !dir.is_dir() {
        bail!(
            "{} is not a session folder (no such directory)",
            dir.display()
        );
    }
    Ok(())
}

fn read_manifest(dir: &Path) -> Result<Manifest> {
    let mpath = dir.join(MANIFEST_FILE);
    let text = crate::input::read_capped(&mpath, &crate::input::SESSION_JSON)
        .with_context(|| format!("cannot read {}", mpath.display()))?;
    serde_json::from_slice(&text)
        .with_context(|| format!("{} is not a valid session manifest", mpath.display()))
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

    #[test]
    fn streaming_open_meets_the_same_chunks_and_losses_as_open() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("s3");
        record(&dir, 1000);
        let path = dir.join(TELEMETRY_FILE);
        let mut data = fs::read(&path).unwrap();
        let chunk_len = 20 + 21 * 92;
        data[8 + 3 * chunk_len + 7] ^= 0x01;
        data[8 + 30 * chunk_len + 50] ^= 0x80;
        data.truncate(data.len() - 100);
        fs::write(&path, &data).unwrap();
        let full = SessionReader::open(&dir).unwrap();
        let mut bytes = Vec::new();
        let mut losses = Vec::new();
        let streamed = SessionReader::open_streaming(&dir, |e| match e {
            ScanEvent::Chunk { bytes: b, .. } => bytes.extend_from_slice(b),
            ScanEvent::Damaged { offset, len } => losses.push((offset, len, false)),
            ScanEvent::TruncatedTail { offset, len } => losses.push((offset, len, true)),
        })
        .unwrap();
        assert_eq!(streamed.recovery, full.recovery);
        assert_eq!(streamed.chunk_count(), full.chunk_count());
        assert_eq!(streamed.duration_us(), full.duration_us());
        assert!(full.holds_telemetry() && !streamed.holds_telemetry());
        assert_eq!(streamed.chunks().count(), 0);
        let held: Vec<u8> = full.chunks().flat_map(|(_, b)| b.iter().copied()).collect();
        assert_eq!(bytes, held);
        assert_eq!(losses.len(), 3);
        assert!(losses[2].2, "the torn end comes last");
    }
}
