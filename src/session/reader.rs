//! The session reader: opens a session folder, recovers every intact chunk of a truncated or
//! damaged recording, and reports what was lost and where.

use std::collections::BTreeMap;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

use std::collections::HashSet;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use crate::link::ParamId;
use crate::session::describe::params_from_json;
use crate::session::format::{
    CHUNK_HEADER, CHUNK_MAGIC, ChunkRef, FILE_MAGIC, INDEX_ENTRY, MAX_CHUNK, Parse, parse_chunk,
};
use crate::session::integrity::{Integrity, LossKind};
pub use crate::session::manifest::check_readable;
use crate::session::manifest::{CommandLogEntry, Manifest};
use crate::session::stream::{StreamDecoder, StreamItem, StreamStats};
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
    /// Chunks found a second time (the host time and checksum of one already read): (file
    /// offset, host time µs). The repeat is skipped.
    #[serde(default)]
    pub repeated: Vec<(u64, u64)>,
    /// Chunks out of order in the file that were put back in the order recorded (host time).
    #[serde(default)]
    pub reordered: usize,
    /// Chunks found after chunks recorded later, too far from their place to put back: (file
    /// offset, host time µs). Left out (their place shows as a gap).
    #[serde(default)]
    pub misplaced: Vec<(u64, u64)>,
    /// Chunks `index.bin` lists that `telemetry.bin` does not hold, outside its damaged and
    /// torn stretches: (host time µs, offset the index gives). Removed, or the file was cut
    /// short after a chunk.
    #[serde(default)]
    pub missing: Vec<(u64, u64)>,
    /// `index.bin` does not list its chunks in order, so it cannot say which are missing.
    #[serde(default)]
    pub index_unusable: bool,
}

impl Recovery {
    /// Whether nothing at all was lost or out of place (the index may have been rebuilt).
    pub fn is_clean(&self) -> bool {
        self.damaged.is_empty()
            && self.truncated_tail == 0
            && self.bad_command_lines == 0
            && self.repeated.is_empty()
            && self.reordered == 0
            && self.misplaced.is_empty()
            && self.missing.is_empty()
    }
}

/// A break in the recorded stream that the reader met between two chunks it delivers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Break {
    /// [`LossKind::Damaged`], [`LossKind::TruncatedTail`] or [`LossKind::MissingChunk`].
    pub kind: LossKind,
    /// File offset (for a missing chunk, the one the index gives) and bytes.
    pub offset: u64,
    pub len: u64,
    /// Host time of the chunk(s) lost, when the index knows it.
    pub host_time_us: Option<u64>,
}

/// What the reader delivers, in order: the intact chunks in the order recorded, with the
/// breaks between them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Piece {
    Chunk(ChunkRef),
    Break(Break),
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
    pieces: Vec<Piece>,
}

impl SessionReader {
    /// Opens a session folder, recovering what it can. A session of a newer format, or
    /// recorded with a newer link protocol, is refused (see [`check_readable`]).
    pub fn open(dir: &Path) -> Result<Self> {
        check_dir(dir)?;
        let manifest = read_manifest(dir)?;
        let tpath = dir.join(TELEMETRY_FILE);
        let data = fs::read(&tpath).with_context(|| format!("cannot read {}", tpath.display()))?;
        let index = read_index(&dir.join(INDEX_FILE));
        let (recovery, pieces) = sequence_bytes(&data, index.as_deref())
            .with_context(|| format!("{}", tpath.display()))?;
        Ok(Self::finish(dir, manifest, recovery, data, pieces, index))
    }

    /// A session from its parts in memory, read exactly as [`open`](Self::open) reads a folder:
    /// the manifest, the bytes of `telemetry.bin` and of `index.bin` (if any); no command log
    /// beyond the manifest's. For tools that hold a recording already, and for the fuzz
    /// targets (`fuzz/`).
    pub fn from_bytes(
        manifest: Manifest,
        telemetry: Vec<u8>,
        index: Option<&[u8]>,
    ) -> Result<Self> {
        let index = index.map(parse_index);
        let (recovery, pieces) = sequence_bytes(&telemetry, index.as_deref())?;
        Ok(Self::assemble(
            PathBuf::new(),
            manifest,
            recovery,
            telemetry,
            pieces,
            index,
            (Vec::new(), 0),
        ))
    }

    /// Opens a session like [`open`](Self::open) but streams its telemetry instead of holding
    /// it: the file is read in windows of a few MB and every intact chunk and every break goes
    /// to `on` in the order [`open`](Self::open) delivers them. The reader returned holds no
    /// telemetry bytes ([`chunks`](Self::chunks) yields nothing;
    /// [`holds_telemetry`](Self::holds_telemetry) is false) but everything else: manifest,
    /// command log, recovery, chunk times, [`parameters_at`](Self::parameters_at).
    /// For sessions too long to hold twice (the file and what is built from it).
    pub fn open_streaming(dir: &Path, on: impl FnMut(ScanEvent<'_>)) -> Result<Self> {
        check_dir(dir)?;
        let manifest = read_manifest(dir)?;
        let tpath = dir.join(TELEMETRY_FILE);
        let file =
            fs::File::open(&tpath).with_context(|| format!("cannot read {}", tpath.display()))?;
        let index = read_index(&dir.join(INDEX_FILE));
        let (recovery, pieces) = sequence_stream(file, index.as_deref(), on)
            .with_context(|| format!("{}", tpath.display()))?;
        Ok(Self::finish(
            dir,
            manifest,
            recovery,
            Vec::new(),
            pieces,
            index,
        ))
    }

    /// [`open_streaming`](Self::open_streaming) of a telemetry stream and index held by the
    /// caller (see [`from_bytes`](Self::from_bytes)).
    pub fn from_stream(
        manifest: Manifest,
        telemetry: impl Read,
        index: Option<&[u8]>,
        on: impl FnMut(ScanEvent<'_>),
    ) -> Result<Self> {
        let index = index.map(parse_index);
        let (recovery, pieces) = sequence_stream(telemetry, index.as_deref(), on)?;
        Ok(Self::assemble(
            PathBuf::new(),
            manifest,
            recovery,
            Vec::new(),
            pieces,
            index,
            (Vec::new(), 0),
        ))
    }

    fn finish(
        dir: &Path,
        manifest: Manifest,
        recovery: Recovery,
        data: Vec<u8>,
        pieces: Vec<Piece>,
        index: Option<Vec<(u64, u64)>>,
    ) -> Self {
        let commands = read_commands(&dir.join(COMMANDS_FILE));
        Self::assemble(
            dir.to_path_buf(),
            manifest,
            recovery,
            data,
            pieces,
            index,
            commands,
        )
    }

    fn assemble(
        dir: PathBuf,
        manifest: Manifest,
        mut recovery: Recovery,
        data: Vec<u8>,
        pieces: Vec<Piece>,
        index: Option<Vec<(u64, u64)>>,
        (commands, bad): (Vec<CommandLogEntry>, usize),
    ) -> Self {
        let chunks: Vec<ChunkRef> = pieces
            .iter()
            .filter_map(|p| match p {
                Piece::Chunk(c) => Some(*c),
                Piece::Break(_) => None,
            })
            .collect();
        recovery.index_rebuilt = !index.is_some_and(|i| index_matches(&i, &chunks));
        recovery.bad_command_lines = bad;
        recovery.closed_cleanly = manifest.summary.is_some();
        // The manifest's log is complete after a clean close; otherwise commands.jsonl is.
        let commands = if manifest.commands.len() >= commands.len() {
            manifest.commands.clone()
        } else {
            commands
        };
        Self {
            dir,
            manifest,
            commands,
            recovery,
            data,
            chunks,
            pieces,
        }
    }

    /// Decodes the whole recording once, in the order recorded, through one
    /// [`StreamDecoder`] that is told of every break: `on_item` gets each message with the
    /// host time of its chunk, and the result holds the counters and the session's
    /// [`Integrity`] (every gap, repeat and reordering, with frames and seconds lost, against
    /// the manifest and the index). Every reader of a whole session decodes through here. (A
    /// reader from [`open_streaming`](Self::open_streaming) holds no bytes: its consumer
    /// decodes the [`ScanEvent`]s instead, with [`StreamDecoder::mark_loss`] at each break.)
    pub fn decode_items(&self, mut on_item: impl FnMut(u64, StreamItem<'_>)) -> Decoding {
        let mut d = StreamDecoder::with_layouts(&self.manifest.known_layouts());
        for p in &self.pieces {
            match *p {
                Piece::Chunk(c) => {
                    let a = c.payload_offset as usize;
                    let Some(bytes) = self.data.get(a..a + c.len) else {
                        continue;
                    };
                    d.feed_chunk(c.host_time_us, bytes, |item| on_item(c.host_time_us, item));
                }
                Piece::Break(b) => d.mark_loss(b.kind, b.len, b.host_time_us),
            }
        }
        d.end();
        let stats = d.stats();
        let integrity = Integrity::assess(&self.recovery, &self.manifest, &stats, d.losses());
        Decoding { stats, integrity }
    }

    /// The session's [`Integrity`] (decodes the recording once; see
    /// [`decode_items`](Self::decode_items)).
    pub fn integrity(&self) -> Integrity {
        self.decode_items(|_, _| {}).integrity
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

/// What the scan of `telemetry.bin` delivers, in the order recorded (see
/// [`SessionReader::open_streaming`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ScanEvent<'a> {
    /// An intact chunk: its file offset, host time and payload (bytes as received).
    Chunk {
        offset: u64,
        host_time_us: u64,
        bytes: &'a [u8],
    },
    /// A damaged region skipped: file offset and length, and the host time of the first
    /// chunk the index lists inside it (if any).
    Damaged {
        offset: u64,
        len: u64,
        host_time_us: Option<u64>,
    },
    /// Bytes at the end of the file that form no complete chunk (a torn last write), and the
    /// host time of the chunk the index lists there (if any).
    TruncatedTail {
        offset: u64,
        len: u64,
        host_time_us: Option<u64>,
    },
    /// Chunks `index.bin` lists here that the file does not hold: the offset the index gives,
    /// their bytes as it spans them, and the host time of the first.
    Missing {
        offset: u64,
        len: u64,
        host_time_us: u64,
    },
}

impl ScanEvent<'_> {
    /// The break this event is, if it is one.
    pub fn as_break(&self) -> Option<Break> {
        match *self {
            ScanEvent::Chunk { .. } => None,
            ScanEvent::Damaged {
                offset,
                len,
                host_time_us,
            } => Some(Break {
                kind: LossKind::Damaged,
                offset,
                len,
                host_time_us,
            }),
            ScanEvent::TruncatedTail {
                offset,
                len,
                host_time_us,
            } => Some(Break {
                kind: LossKind::TruncatedTail,
                offset,
                len,
                host_time_us,
            }),
            ScanEvent::Missing {
                offset,
                len,
                host_time_us,
            } => Some(Break {
                kind: LossKind::MissingChunk,
                offset,
                len,
                host_time_us: Some(host_time_us),
            }),
        }
    }
}

/// The counters and integrity of a whole decode ([`SessionReader::decode_items`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Decoding {
    pub stats: StreamStats,
    pub integrity: Integrity,
}

/// What the file scan meets, in file order, before the [`Sequencer`] puts it in order.
enum Raw<'a> {
    Chunk {
        offset: u64,
        host_time_us: u64,
        crc: u32,
        bytes: &'a [u8],
    },
    Damaged {
        offset: u64,
        len: u64,
    },
    TruncatedTail {
        offset: u64,
        len: u64,
    },
}

/// Bytes the streaming scan reads ahead beyond the largest chunk.
const SCAN_WINDOW: usize = 4 << 20;
/// Bytes a parse needs in view to decide (a whole chunk of the largest size).
const SCAN_NEED: usize = CHUNK_HEADER + MAX_CHUNK;
/// Bytes read into the window at a time.
const READ_STEP: usize = 256 << 10;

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
            // Grown a step at a time, so a small file never costs the whole window.
            self.buf.resize(target.min(have + READ_STEP), 0);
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
fn scan_stream<R: Read>(src: R, start: u64, mut on: impl FnMut(Raw<'_>)) -> std::io::Result<()> {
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
            let crc = u32::from_le_bytes(w.buf[pos + 16..pos + 20].try_into().unwrap_or([0; 4]));
            on(Raw::Chunk {
                offset: w.base + pos as u64,
                host_time_us,
                crc,
                bytes: &w.buf[pos + CHUNK_HEADER..pos + CHUNK_HEADER + len],
            });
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
                on(Raw::Damaged {
                    offset: bad_at,
                    len,
                });
                pos = n;
            }
            None => {
                // At the end of the source: everything from `bad_at` on is lost.
                let len = w.base + w.buf.len() as u64 - bad_at;
                if matches!(parsed, Parse::Truncated) {
                    on(Raw::TruncatedTail {
                        offset: bad_at,
                        len,
                    });
                } else {
                    on(Raw::Damaged {
                        offset: bad_at,
                        len,
                    });
                }
                break;
            }
        }
    }
    Ok(())
}

/// Chunks the reader holds back to put a chunk that comes early in the file back in its place
/// (a swap of neighbours, a chunk written twice around another). A chunk that comes later
/// than this many chunks recorded after it is left out ([`Recovery::misplaced`]).
pub const REORDER_WINDOW: usize = 32;

/// An entry of `index.bin` and what became of it.
#[derive(Debug, Clone, Copy)]
struct IndexEntry {
    host_time_us: u64,
    offset: u64,
    state: Listed,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Listed {
    /// Not met yet.
    Pending,
    /// A chunk of that host time was read.
    Found,
    /// Inside a damaged or torn stretch: that loss accounts for it.
    InLoss,
}

/// What the sequencer holds back: a chunk (its payload as `P`: nothing when the file is held,
/// a copy when streamed) or a break.
enum Held<P> {
    Chunk { r: ChunkRef, payload: P, seq: u64 },
    Break(Break),
}

/// What the sequencer delivers.
struct Out<P> {
    held: Held<P>,
}

impl<P: AsRef<[u8]>> Out<P> {
    fn event(&self) -> ScanEvent<'_> {
        match &self.held {
            Held::Chunk { r, payload, .. } => ScanEvent::Chunk {
                offset: r.offset,
                host_time_us: r.host_time_us,
                bytes: payload.as_ref(),
            },
            Held::Break(b) => match b.kind {
                LossKind::TruncatedTail => ScanEvent::TruncatedTail {
                    offset: b.offset,
                    len: b.len,
                    host_time_us: b.host_time_us,
                },
                LossKind::MissingChunk => ScanEvent::Missing {
                    offset: b.offset,
                    len: b.len,
                    host_time_us: b.host_time_us.unwrap_or(0),
                },
                _ => ScanEvent::Damaged {
                    offset: b.offset,
                    len: b.len,
                    host_time_us: b.host_time_us,
                },
            },
        }
    }
}

impl<P> Out<P> {
    fn piece(&self) -> Piece {
        match &self.held {
            Held::Chunk { r, .. } => Piece::Chunk(*r),
            Held::Break(b) => Piece::Break(*b),
        }
    }
}

/// A payload the sequencer can hold: nothing (the file is in memory) or a copy.
trait Payload: Sized {
    fn from_bytes(bytes: &[u8]) -> Self;
}

impl Payload for () {
    fn from_bytes(_: &[u8]) -> Self {}
}

impl Payload for Vec<u8> {
    fn from_bytes(bytes: &[u8]) -> Self {
        bytes.to_vec()
    }
}

/// Puts the scan's chunks in the order recorded: skips repeats (a chunk with the host time and
/// checksum of one already read), puts back a chunk that comes early (held back up to
/// [`REORDER_WINDOW`] chunks), leaves out one that comes too late, and places the breaks
/// between the chunks — damaged and torn stretches, and the chunks `index.bin` lists that the
/// file lacks. The same for a file held whole and one streamed, so both deliver the same.
struct Sequencer<P> {
    window: BTreeMap<(u64, u64), Held<P>>,
    next_seq: u64,
    /// Host time of the last intact chunk in file order (a break found after it sorts after it).
    file_host: u64,
    released: Option<(u64, u64)>,
    max_released_seq: Option<u64>,
    seen: HashSet<(u64, u32)>,
    index: Vec<IndexEntry>,
    next_index: usize,
    rec: Recovery,
}

impl<P: Payload> Sequencer<P> {
    fn new(index: Option<&[(u64, u64)]>) -> Self {
        let mut rec = Recovery::default();
        let entries = match index {
            Some(e) if index_in_order(e) => e
                .iter()
                .map(|&(host_time_us, offset)| IndexEntry {
                    host_time_us,
                    offset,
                    state: Listed::Pending,
                })
                .collect(),
            Some(_) => {
                rec.index_unusable = true;
                Vec::new()
            }
            None => Vec::new(),
        };
        Sequencer {
            window: BTreeMap::new(),
            next_seq: 0,
            file_host: 0,
            released: None,
            max_released_seq: None,
            seen: HashSet::new(),
            index: entries,
            next_index: 0,
            rec,
        }
    }

    fn arrive(&mut self, raw: Raw<'_>, emit: &mut impl FnMut(Out<P>)) {
        let seq = self.next_seq;
        self.next_seq += 1;
        match raw {
            Raw::Chunk {
                offset,
                host_time_us: t,
                crc,
                bytes,
            } => {
                if !self.seen.insert((t, crc)) {
                    self.rec.repeated.push((offset, t));
                    return;
                }
                if self.released.is_some_and(|(r, _)| t < r) {
                    self.rec.misplaced.push((offset, t));
                    return;
                }
                // The index entry of this host time is found.
                let i = self.index.partition_point(|e| e.host_time_us < t);
                if let Some(e) = self.index[i..]
                    .iter_mut()
                    .take_while(|e| e.host_time_us == t)
                    .find(|e| e.state == Listed::Pending)
                {
                    e.state = Listed::Found;
                }
                self.file_host = t;
                let r = ChunkRef {
                    offset,
                    host_time_us: t,
                    payload_offset: offset + CHUNK_HEADER as u64,
                    len: bytes.len(),
                };
                self.window.insert(
                    (t, seq),
                    Held::Chunk {
                        r,
                        payload: P::from_bytes(bytes),
                        seq,
                    },
                );
            }
            Raw::Damaged { offset, len } | Raw::TruncatedTail { offset, len } => {
                let kind = if matches!(raw, Raw::TruncatedTail { .. }) {
                    self.rec.truncated_tail = len;
                    LossKind::TruncatedTail
                } else {
                    self.rec.damaged.push((offset, len));
                    LossKind::Damaged
                };
                // The index entries inside the stretch: this loss accounts for them, and the
                // first says when it was recorded.
                let end = offset.saturating_add(len);
                let a = self.index.partition_point(|e| e.offset < offset);
                let mut host = None;
                for e in self.index[a..].iter_mut().take_while(|e| e.offset < end) {
                    if e.state == Listed::Pending {
                        e.state = Listed::InLoss;
                        host.get_or_insert(e.host_time_us);
                    }
                }
                let b = Break {
                    kind,
                    offset,
                    len,
                    host_time_us: host,
                };
                let key = (host.unwrap_or(self.file_host).max(self.file_host), seq);
                if self.released.is_some_and(|r| key < r) {
                    self.release(Held::Break(b), emit);
                } else {
                    self.window.insert(key, Held::Break(b));
                }
            }
        }
        while self.window.len() > REORDER_WINDOW {
            if let Some((key, held)) = self.window.pop_first() {
                self.released = Some(key);
                self.release(held, emit);
            }
        }
    }

    /// Delivers one item: first the chunks the index lists before it that were never found.
    fn release(&mut self, held: Held<P>, emit: &mut impl FnMut(Out<P>)) {
        if let Held::Chunk { r, seq, .. } = &held {
            self.missing_before(Some(r.host_time_us), emit);
            if self.max_released_seq.is_some_and(|m| m > *seq) {
                self.rec.reordered += 1;
            }
            self.max_released_seq = Some(self.max_released_seq.map_or(*seq, |m| m.max(*seq)));
            self.rec.chunks += 1;
            self.rec.bytes += r.len as u64;
        }
        emit(Out { held });
    }

    /// Breaks for the index entries before host time `before` (all of them: `None`) that no
    /// chunk and no loss accounts for, one per run.
    fn missing_before(&mut self, before: Option<u64>, emit: &mut impl FnMut(Out<P>)) {
        let mean_chunk = if self.rec.chunks > 0 {
            self.rec.bytes / self.rec.chunks as u64 + CHUNK_HEADER as u64
        } else {
            CHUNK_HEADER as u64
        };
        let mut run: Option<Break> = None;
        while let Some(e) = self.index.get(self.next_index).copied() {
            if before.is_some_and(|t| e.host_time_us >= t) {
                break;
            }
            self.next_index += 1;
            if e.state != Listed::Pending {
                if let Some(b) = run.take() {
                    self.emit_missing(b, emit);
                }
                continue;
            }
            self.rec.missing.push((e.host_time_us, e.offset));
            let len = self
                .index
                .get(self.next_index)
                .map_or(mean_chunk, |n| n.offset.saturating_sub(e.offset));
            match &mut run {
                Some(b) => b.len = b.len.saturating_add(len),
                None => {
                    run = Some(Break {
                        kind: LossKind::MissingChunk,
                        offset: e.offset,
                        len,
                        host_time_us: Some(e.host_time_us),
                    })
                }
            }
        }
        if let Some(b) = run {
            self.emit_missing(b, emit);
        }
    }

    fn emit_missing(&mut self, b: Break, emit: &mut impl FnMut(Out<P>)) {
        emit(Out {
            held: Held::Break(b),
        });
    }

    /// Delivers what is held back, then the chunks the index lists after the last one read.
    fn finish(mut self, emit: &mut impl FnMut(Out<P>)) -> Recovery {
        while let Some((key, held)) = self.window.pop_first() {
            self.released = Some(key);
            self.release(held, emit);
        }
        self.missing_before(None, emit);
        self.rec
    }
}

/// Whether index entries can be trusted to say which chunks exist: offsets past the file magic
/// and increasing, host times not decreasing.
fn index_in_order(entries: &[(u64, u64)]) -> bool {
    entries
        .first()
        .is_none_or(|e| e.1 >= FILE_MAGIC.len() as u64)
        && entries
            .windows(2)
            .all(|w| w[1].1 > w[0].1 && w[1].0 >= w[0].0)
}

/// The entries of `index.bin`, or `None` without the file.
fn read_index(path: &Path) -> Option<Vec<(u64, u64)>> {
    fs::read(path).ok().map(|b| parse_index(&b))
}

/// Index entries from the bytes of `index.bin` (a torn last entry left out).
fn parse_index(bytes: &[u8]) -> Vec<(u64, u64)> {
    bytes
        .chunks_exact(INDEX_ENTRY)
        .map(|e| {
            (
                u64::from_le_bytes(e[..8].try_into().unwrap_or([0; 8])),
                u64::from_le_bytes(e[8..].try_into().unwrap_or([0; 8])),
            )
        })
        .collect()
}

/// The pieces of a telemetry file held in memory, in order (see [`Sequencer`]).
fn sequence_bytes(data: &[u8], index: Option<&[(u64, u64)]>) -> Result<(Recovery, Vec<Piece>)> {
    if data.len() < FILE_MAGIC.len() || &data[..FILE_MAGIC.len()] != FILE_MAGIC {
        bail!("not a gimbal-bench telemetry file (bad magic)");
    }
    let mut seq = Sequencer::new(index);
    let mut pieces = Vec::new();
    let start = FILE_MAGIC.len();
    // Reading from memory cannot fail.
    let _ = scan_stream(&data[start..], start as u64, |raw| {
        seq.arrive(raw, &mut |out: Out<()>| pieces.push(out.piece()));
    });
    let recovery = seq.finish(&mut |out: Out<()>| pieces.push(out.piece()));
    Ok((recovery, pieces))
}

/// The pieces of a telemetry stream, in order, each also handed to `on` as it is delivered.
fn sequence_stream(
    mut src: impl Read,
    index: Option<&[(u64, u64)]>,
    mut on: impl FnMut(ScanEvent<'_>),
) -> Result<(Recovery, Vec<Piece>)> {
    let mut magic = [0u8; FILE_MAGIC.len()];
    if src.read_exact(&mut magic).is_err() || &magic != FILE_MAGIC {
        bail!("not a gimbal-bench telemetry file (bad magic)");
    }
    let mut seq = Sequencer::<Vec<u8>>::new(index);
    let mut pieces = Vec::new();
    let mut emit = |out: Out<Vec<u8>>| {
        pieces.push(out.piece());
        on(out.event());
    };
    scan_stream(src, FILE_MAGIC.len() as u64, |raw| {
        seq.arrive(raw, &mut emit)
    })?;
    let recovery = seq.finish(&mut emit);
    Ok((recovery, pieces))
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

/// Reads the manifest, refusing first (before its fields are read, which a newer layout may
/// have changed) a session this build cannot read: see [`check_readable`].
fn read_manifest(dir: &Path) -> Result<Manifest> {
    let mpath = dir.join(MANIFEST_FILE);
    let text = crate::input::read_capped(&mpath, &crate::input::SESSION_JSON)
        .with_context(|| format!("cannot read {}", mpath.display()))?;
    let value: serde_json::Value = serde_json::from_slice(&text)
        .with_context(|| format!("{} is not a valid session manifest", mpath.display()))?;
    if let Err(why) = check_readable(&value) {
        bail!("{}: {why}", dir.display());
    }
    serde_json::from_value(value)
        .with_context(|| format!("{} is not a valid session manifest", mpath.display()))
}

/// Whether the index lists exactly the recovered chunks.
fn index_matches(index: &[(u64, u64)], chunks: &[ChunkRef]) -> bool {
    index.len() == chunks.len()
        && index
            .iter()
            .zip(chunks)
            .all(|(&(t, o), c)| t == c.host_time_us && o == c.offset)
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
            ScanEvent::Damaged { offset, len, .. } => losses.push((offset, len, false)),
            ScanEvent::TruncatedTail { offset, len, .. } => losses.push((offset, len, true)),
            ScanEvent::Missing { offset, len, .. } => losses.push((offset, len, false)),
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

    /// The chunks of a recording's file: (offset, bytes of the whole chunk).
    fn chunk_spans(data: &[u8]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut pos = FILE_MAGIC.len();
        while let Parse::Chunk { total, .. } = parse_chunk(&data[pos..]) {
            out.push((pos, total));
            pos += total;
        }
        out
    }

    /// The file with chunk `i` cut out, or put twice, or chunks `i` and `j` swapped.
    fn edit(data: &[u8], f: impl Fn(&[&[u8]]) -> Vec<Vec<u8>>) -> Vec<u8> {
        let spans = chunk_spans(data);
        let chunks: Vec<&[u8]> = spans.iter().map(|&(o, n)| &data[o..o + n]).collect();
        let mut out = FILE_MAGIC.to_vec();
        for c in f(&chunks) {
            out.extend_from_slice(&c);
        }
        out
    }

    /// Both ways of opening give the same chunks, bytes and recovery.
    fn open_both(dir: &Path) -> (SessionReader, Vec<u8>) {
        let full = SessionReader::open(dir).unwrap();
        let mut streamed_bytes = Vec::new();
        let streamed = SessionReader::open_streaming(dir, |e| {
            if let ScanEvent::Chunk { bytes, .. } = e {
                streamed_bytes.extend_from_slice(bytes);
            }
        })
        .unwrap();
        let held: Vec<u8> = full.chunks().flat_map(|(_, b)| b.iter().copied()).collect();
        assert_eq!(streamed_bytes, held);
        assert_eq!(streamed.recovery, full.recovery);
        assert_eq!(streamed.pieces, full.pieces);
        (full, held)
    }

    #[test]
    fn repeated_swapped_removed_and_cut_chunks_are_found_and_put_right_where_they_can_be() {
        let tmp = tempfile::tempdir().unwrap();
        let base = tmp.path().join("base");
        let sent = record(&base, 1000);
        let data = fs::read(base.join(TELEMETRY_FILE)).unwrap();
        type Damage<'a> = &'a dyn Fn(&[&[u8]]) -> Vec<Vec<u8>>;
        let case = |name: &str, f: Damage<'_>| {
            let dir = tmp.path().join(name);
            fs::create_dir(&dir).unwrap();
            for file in [MANIFEST_FILE, INDEX_FILE, COMMANDS_FILE] {
                fs::copy(base.join(file), dir.join(file)).unwrap();
            }
            fs::write(dir.join(TELEMETRY_FILE), edit(&data, f)).unwrap();
            open_both(&dir)
        };
        let per_chunk = 21 * 92;
        // A repeat: skipped, every byte once.
        let (r, got) = case("repeat", &|c| {
            let mut v: Vec<Vec<u8>> = c.iter().map(|x| x.to_vec()).collect();
            v.insert(11, c[10].to_vec());
            v
        });
        assert_eq!(got, sent);
        assert_eq!(r.recovery.repeated.len(), 1);
        assert!(!r.recovery.is_clean() && r.recovery.missing.is_empty());
        // Neighbours swapped, and a chunk moved 20 places early: put back.
        let (r, got) = case("swap", &|c| {
            let mut v: Vec<Vec<u8>> = c.iter().map(|x| x.to_vec()).collect();
            v.swap(5, 6);
            let late = v.remove(30);
            v.insert(10, late);
            v
        });
        assert_eq!(got, sent);
        assert_eq!(r.recovery.reordered, 2, "{:?}", r.recovery);
        assert!(r.recovery.misplaced.is_empty() && !r.recovery.is_clean());
        // A chunk moved far later than the window: left out, its place reported missing.
        let (r, got) = case("late", &|c| {
            let mut v: Vec<Vec<u8>> = c.iter().map(|x| x.to_vec()).collect();
            let early = v.remove(2);
            v.insert(2 + REORDER_WINDOW + 5, early);
            v
        });
        assert_eq!(got.len(), sent.len() - per_chunk);
        assert_eq!(r.recovery.misplaced.len(), 1);
        assert_eq!(r.recovery.missing.len(), 1);
        assert_eq!(r.recovery.missing[0].0, 2 * 21_000);
        // A chunk removed from the middle: the index names it, at its host time.
        let (r, got) = case("removed", &|c| {
            let mut v: Vec<Vec<u8>> = c.iter().map(|x| x.to_vec()).collect();
            v.remove(20);
            v
        });
        assert_eq!(got.len(), sent.len() - per_chunk);
        assert_eq!(
            r.recovery.missing,
            vec![(20 * 21_000, (8 + 20 * (20 + per_chunk)) as u64)]
        );
        assert!(
            r.pieces
                .iter()
                .any(|p| matches!(p, Piece::Break(b) if b.kind == LossKind::MissingChunk))
        );
        // Cut just after a chunk, and to the file magic alone: every chunk after it missing.
        let (r, _) = case("cut", &|c| c[..30].iter().map(|x| x.to_vec()).collect());
        assert_eq!((r.recovery.chunks, r.recovery.missing.len()), (30, 18));
        assert_eq!(r.recovery.truncated_tail, 0);
        assert!(
            matches!(r.pieces.last(), Some(Piece::Break(b)) if b.kind == LossKind::MissingChunk)
        );
        let (r, _) = case("magic", &|_| Vec::new());
        assert_eq!((r.recovery.chunks, r.recovery.missing.len()), (0, 48));
        assert!(!r.recovery.is_clean());
    }
}
