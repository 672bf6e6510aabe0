//! A session's integrity, in one place: every gap, repeat and reordering a reader met, with the
//! device times around it and the frames and seconds lost, checked against the manifest and
//! the index.
//!
//! Three layers find them, and [`Integrity`] puts them together:
//! - the reader's scan of `telemetry.bin` ([`crate::session::reader`]): damaged and torn
//!   stretches, chunks the index lists that the file does not hold, repeated chunks (skipped),
//!   chunks out of order (put back, or left out when found too late), in [`Recovery`];
//! - the stream decoder ([`crate::session::StreamDecoder`]): the device time of the frames on
//!   either side of each of those, telemetry gaps inside intact data (frames the link lost
//!   while recording), frames whose device time does not increase (left out, never given a
//!   time of their own), as a list of [`Loss`];
//! - the manifest's summary (written at a clean close from the same decoder over the same
//!   bytes): the frames, bytes and errors it counts against what was read now.
//!
//! Every reader — export, frf, ident, validate, report, review — decodes through the same
//! path ([`crate::session::SessionReader::decode_items`], or the streaming scan for a review)
//! and gets the same [`Integrity`]; each command then decides whether its result still stands.

use serde::Serialize;

use crate::session::manifest::Manifest;
use crate::session::reader::Recovery;
use crate::session::stream::StreamStats;

/// What a loss is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LossKind {
    /// A stretch of `telemetry.bin` that failed its check and was skipped.
    Damaged,
    /// A torn end of `telemetry.bin`: bytes that form no complete chunk.
    TruncatedTail,
    /// Chunks the index lists that `telemetry.bin` does not hold (removed, or the file cut
    /// short after a chunk).
    MissingChunk,
    /// Telemetry frames missing between two intact neighbours in intact data: the link lost
    /// them while recording (the recording holds exactly what arrived).
    LinkGap,
    /// Frames whose device time does not come after the previous frame's (a repeated stretch
    /// or a device restart): left out, never moved to a time of their own.
    TimeBackwards,
    /// Telemetry frames the manifest's summary counts that the file does not hold, where
    /// nothing in the file marks the place: a gap between intact chunks when the summary says
    /// the link lost nothing (a chunk removed without a trace in the index), or frames missing
    /// with no gap to put them in (from/to unknown).
    MissingFrames,
}

impl LossKind {
    /// Whether the recording itself lost it (damage), rather than the link before it.
    pub fn is_damage(self) -> bool {
        !matches!(self, LossKind::LinkGap)
    }
}

/// One gap in a session's telemetry, in device time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Loss {
    pub kind: LossKind,
    /// Device time of the last frame before the loss, s (`None`: at the very start).
    pub from_s: Option<f64>,
    /// Device time of the first frame after it, s (`None`: at the very end).
    pub to_s: Option<f64>,
    /// Host time (s since the session's start) where the reader met it, when known.
    pub host_s: Option<f64>,
    /// Telemetry frames missing (from the device times and the frame period; at the start or
    /// the end, estimated from the summary or the index).
    pub frames: u64,
    /// Device seconds missing.
    pub seconds: f64,
    /// File bytes skipped (damaged, torn) or chunks' bytes the index lists and the file lacks.
    pub bytes: u64,
    /// Whether `frames` and `seconds` are estimates (a loss at the start or the end).
    pub estimated: bool,
    /// The frame period where it happened, s.
    #[serde(skip)]
    pub period_s: f64,
}

impl Loss {
    /// In words: "2068 damaged bytes of telemetry.bin skipped between 1.234 s and 1.256 s: 21
    /// frames (0.021 s) lost".
    pub fn describe(&self) -> String {
        let at = |t: Option<f64>| t.map_or("the start".to_string(), |t| format!("{t:.3} s"));
        let to = |t: Option<f64>| t.map_or("the end".to_string(), |t| format!("{t:.3} s"));
        let about = if self.estimated { "about " } else { "" };
        let lost = format!(
            "{about}{} frame{} ({about}{:.3} s) lost",
            self.frames,
            if self.frames == 1 { "" } else { "s" },
            self.seconds
        );
        match self.kind {
            LossKind::Damaged => format!(
                "{} damaged bytes of telemetry.bin skipped between {} and {}: {lost}",
                self.bytes,
                at(self.from_s),
                to(self.to_s)
            ),
            LossKind::TruncatedTail => format!(
                "a torn end of {} bytes of telemetry.bin after {}: {lost}",
                self.bytes,
                at(self.from_s)
            ),
            LossKind::MissingChunk if self.to_s.is_none() => format!(
                "telemetry.bin ends early: the index lists {} more bytes of chunks after {}: \
                 {lost}",
                self.bytes,
                at(self.from_s)
            ),
            LossKind::MissingChunk => format!(
                "chunks the index lists ({} bytes) are missing from telemetry.bin between {} \
                 and {}: {lost}",
                self.bytes,
                at(self.from_s),
                to(self.to_s)
            ),
            LossKind::LinkGap => format!(
                "{} telemetry frame{} ({:.3} s) missing between {} and {}: lost on the link \
                 while recording",
                self.frames,
                if self.frames == 1 { "" } else { "s" },
                self.seconds,
                at(self.from_s),
                to(self.to_s)
            ),
            LossKind::MissingFrames if self.from_s.is_none() && self.to_s.is_none() => format!(
                "{lost}: the manifest's summary counts {} more telemetry frame{} than \
                 telemetry.bin holds, and nothing in the file marks where they were",
                self.frames,
                if self.frames == 1 { "" } else { "s" }
            ),
            LossKind::MissingFrames => format!(
                "{} telemetry frame{} ({:.3} s) missing from the recording between {} and {} \
                 (the summary says the link lost none)",
                self.frames,
                if self.frames == 1 { "" } else { "s" },
                self.seconds,
                at(self.from_s),
                to(self.to_s)
            ),
            LossKind::TimeBackwards => format!(
                "{} frame{} after {} left out: their device time went back (to {}), a repeated \
                 stretch or a device restart",
                self.frames,
                if self.frames == 1 { "" } else { "s" },
                at(self.from_s),
                self.to_s.map_or("?".into(), |t| format!("{t:.3} s"))
            ),
        }
    }

    /// Whether the loss cuts the telemetry between `a_s` and `b_s` (device time).
    pub fn cuts(&self, a_s: f64, b_s: f64) -> bool {
        let from = self.from_s.unwrap_or(f64::NEG_INFINITY);
        let to = self.to_s.unwrap_or(f64::INFINITY);
        from < b_s && to > a_s
    }
}

/// A session's integrity: what every reader must say before its result.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Integrity {
    /// Nothing lost from the recording or out of place in it, and it agrees with its manifest
    /// and index. (Frames the link lost while recording do not make a session unclean: they
    /// are in its summary, and in `losses` as link gaps.)
    pub clean: bool,
    /// Every gap, in stream order.
    pub losses: Vec<Loss>,
    /// Telemetry frames read now (unpacked, or of an unknown layout).
    pub frames_read: u64,
    /// Of those, frames whose layout the recording does not announce (its announcement lost
    /// with a damaged start, say): read but not unpacked, so no rows.
    pub frames_without_layout: u64,
    /// Telemetry frames the summary counts (a clean close only).
    pub frames_expected: Option<u64>,
    /// Frames and device seconds the recording lost (damage; link gaps not counted).
    pub frames_lost: u64,
    pub seconds_lost: f64,
    /// Frames read but left out because their device time did not increase.
    pub frames_left_out: u64,
    /// Frames and device seconds the link lost while recording.
    pub link_frames_lost: u64,
    pub link_seconds_lost: f64,
    /// Chunks found twice (the repeat skipped), put back in their place, or found out of place
    /// too late and left out.
    pub repeated_chunks: usize,
    pub reordered_chunks: usize,
    pub misplaced_chunks: usize,
    /// Everything above in sentences, the damage first (empty when there is nothing to say).
    pub remarks: Vec<String>,
}

impl Integrity {
    /// Puts the layers together: the reader's `recovery`, the decoder's `stats` and `losses`
    /// (in stream order) and the `manifest`'s summary.
    pub fn assess(
        recovery: &Recovery,
        manifest: &Manifest,
        stats: &StreamStats,
        losses: &[Loss],
    ) -> Integrity {
        let mut losses = losses.to_vec();
        let summary = manifest.summary.as_ref();
        // A closed session's summary counts what the link lost while recording: when it says
        // nothing, a gap between intact frames is the file's, not the link's.
        if summary.is_some_and(|s| s.lost == 0) {
            for l in &mut losses {
                if l.kind == LossKind::LinkGap {
                    l.kind = LossKind::MissingFrames;
                }
            }
        }
        // A gap in the recording's telemetry (frames left out for their time are not missing).
        let gap = |l: &Loss| l.kind.is_damage() && l.kind != LossKind::TimeBackwards;
        let frames_read = stats.telemetry.saturating_add(stats.unknown_layout);
        let frames_expected = summary.map(|s| s.frames);
        // A loss at the start or the end has no frame on one side: its size is an estimate
        // from host time, and the summary, when there is one, says it exactly — what it counts
        // beyond the frames read and the gaps measured between frames (the end gets it first).
        if let Some(expected) = frames_expected {
            let exact = total(losses.iter().filter(|l| gap(l) && !l.estimated));
            let mut left = expected.saturating_sub(frames_read.saturating_add(exact));
            let end = losses.iter().rposition(|l| gap(l) && l.to_s.is_none());
            let start = losses
                .iter()
                .position(|l| gap(l) && l.from_s.is_none())
                .filter(|&i| Some(i) != end);
            // Exact when one loss takes it all; split between two, each is an estimate.
            let exact = start.is_none() || end.is_none();
            let set = |l: &mut Loss, frames: u64| {
                l.frames = frames;
                l.seconds = micro(std::iter::once(frames as f64 * l.period_s));
                l.estimated = !exact;
            };
            if let Some(i) = start {
                let f = if end.is_some() {
                    losses[i].frames.min(left)
                } else {
                    left
                };
                set(&mut losses[i], f);
                left -= f;
            }
            if let Some(i) = end {
                set(&mut losses[i], left);
                left = 0;
            }
            if left > 0 {
                // No loss in the file to put them in: the summary alone knows.
                losses.push(Loss {
                    kind: LossKind::MissingFrames,
                    from_s: None,
                    to_s: None,
                    host_s: None,
                    frames: left,
                    seconds: left as f64 * losses.last().map_or(1e-3, |l| l.period_s),
                    bytes: 0,
                    estimated: false,
                    period_s: 1e-3,
                });
            }
        }
        let damage = |l: &&Loss| l.kind.is_damage();
        let frames_lost = total(losses.iter().filter(|l| gap(l)));
        let seconds_lost = micro(losses.iter().filter(|l| gap(l)).map(|l| l.seconds));
        let frames_left_out = total(losses.iter().filter(|l| l.kind == LossKind::TimeBackwards));
        let link = |l: &&Loss| !l.kind.is_damage();
        let link_frames_lost = total(losses.iter().filter(link));
        let link_seconds_lost = micro(losses.iter().filter(link).map(|l| l.seconds));

        let mut remarks: Vec<String> = losses.iter().filter(damage).map(Loss::describe).collect();
        let mut disagrees = false;
        if !recovery.repeated.is_empty() {
            remarks.push(format!(
                "{} chunk{} of telemetry.bin found twice (first at byte {}): the repeat skipped",
                recovery.repeated.len(),
                plural(recovery.repeated.len()),
                recovery.repeated[0].0
            ));
        }
        if recovery.reordered > 0 {
            remarks.push(format!(
                "{} chunk{} of telemetry.bin out of order: put back in the order recorded",
                recovery.reordered,
                plural(recovery.reordered)
            ));
        }
        if !recovery.misplaced.is_empty() {
            remarks.push(format!(
                "{} chunk{} of telemetry.bin found out of place, after chunks recorded later \
                 (first at byte {}, recorded at {:.3} s): left out",
                recovery.misplaced.len(),
                plural(recovery.misplaced.len()),
                recovery.misplaced[0].0,
                recovery.misplaced[0].1 as f64 / 1e6
            ));
        }
        if recovery.index_unusable {
            remarks.push(
                "index.bin does not list chunks in order: not used to find missing chunks".into(),
            );
        }
        let announced_missing = summary.map_or(stats.unknown_layout, |s| {
            stats.unknown_layout.saturating_sub(s.unknown_layout)
        });
        if stats.unknown_layout > 0 {
            disagrees |= announced_missing > 0;
            remarks.push(format!(
                "{} telemetry frame{} of a layout the recording does not announce{}: read but \
                 not unpacked",
                stats.unknown_layout,
                plural(stats.unknown_layout as usize),
                if announced_missing > 0 && summary.is_some() {
                    " (its announcement was lost)"
                } else {
                    ""
                }
            ));
        }
        if stats.version_errors > 0 {
            disagrees = true;
            remarks.push(format!(
                "{} frame{} of a newer protocol version than this gimbal-bench decodes: left out",
                stats.version_errors,
                plural(stats.version_errors as usize)
            ));
        }
        if let Some(s) = summary {
            if frames_read != s.frames {
                disagrees = true;
                remarks.push(format!(
                    "the manifest's summary counts {} telemetry frames, {} were read ({})",
                    s.frames,
                    frames_read,
                    if frames_read < s.frames {
                        format!("{} missing", s.frames - frames_read)
                    } else {
                        format!(
                            "{} more: the file changed after it was closed",
                            frames_read - s.frames
                        )
                    }
                ));
            }
            if recovery.bytes != s.bytes {
                disagrees = true;
                remarks.push(format!(
                    "the manifest's summary counts {} bytes received, telemetry.bin holds {} in \
                     intact chunks",
                    s.bytes, recovery.bytes
                ));
            }
            if stats.crc_errors != s.crc_errors || stats.framing_errors != s.framing_errors {
                disagrees = true;
                remarks.push(format!(
                    "the manifest's summary counts {} CRC and {} framing errors, {} and {} were \
                     met now",
                    s.crc_errors, s.framing_errors, stats.crc_errors, stats.framing_errors
                ));
            }
        }
        if recovery.bad_command_lines > 0 {
            remarks.push(format!(
                "{} line{} of commands.jsonl could not be read (a torn last line)",
                recovery.bad_command_lines,
                plural(recovery.bad_command_lines)
            ));
        }
        let clean = recovery.is_clean() && !losses.iter().any(|l| l.kind.is_damage()) && !disagrees;
        remarks.extend(losses.iter().filter(link).map(Loss::describe));
        if !recovery.closed_cleanly {
            remarks.push(
                "the recording was not closed cleanly (no summary): the recorder stopped \
                 abruptly, so what it held last is unknown"
                    .into(),
            );
        }
        Integrity {
            clean,
            losses,
            frames_read,
            frames_without_layout: stats.unknown_layout,
            frames_expected,
            frames_lost,
            seconds_lost,
            frames_left_out,
            link_frames_lost,
            link_seconds_lost,
            repeated_chunks: recovery.repeated.len(),
            reordered_chunks: recovery.reordered,
            misplaced_chunks: recovery.misplaced.len(),
            remarks,
        }
    }

    /// The losses that cut the telemetry (damage and link gaps alike), in stream order.
    pub fn gaps(&self) -> impl Iterator<Item = &Loss> + '_ {
        self.losses.iter()
    }

    /// The losses that cut the device-time span `[a_s, b_s]`.
    pub fn gaps_within(&self, a_s: f64, b_s: f64) -> Vec<&Loss> {
        self.losses.iter().filter(|l| l.cuts(a_s, b_s)).collect()
    }

    /// One line: "clean", or what was lost in short.
    pub fn headline(&self) -> String {
        if self.clean && self.losses.is_empty() {
            return "clean".into();
        }
        let mut parts = Vec::new();
        let damage = self.losses.iter().filter(|l| l.kind.is_damage()).count();
        if damage > 0 {
            parts.push(format!(
                "{damage} gap{} in the recording, {} frames ({:.3} s) lost",
                plural(damage),
                self.frames_lost,
                self.seconds_lost
            ));
        }
        let link = self.losses.len() - damage;
        if link > 0 {
            parts.push(format!(
                "{link} gap{} from the link, {} frames ({:.3} s)",
                plural(link),
                self.link_frames_lost,
                self.link_seconds_lost
            ));
        }
        if let Some(e) = self.frames_expected
            && e != self.frames_read
        {
            parts.push(format!("{} of {e} frames read", self.frames_read));
        }
        if !self.clean && parts.is_empty() {
            parts.push(
                self.remarks
                    .first()
                    .cloned()
                    .unwrap_or_else(|| "damaged".into()),
            );
        }
        format!(
            "{}: {}",
            if self.clean { "intact" } else { "damaged" },
            parts.join("; ")
        )
    }
}

/// The frames of some losses (saturating: a damaged file's numbers can be anything).
fn total<'a>(losses: impl Iterator<Item = &'a Loss>) -> u64 {
    losses.fold(0u64, |a, l| a.saturating_add(l.frames))
}

/// A sum of seconds, to the µs (no `-0.0` for none, no float dust).
fn micro(seconds: impl Iterator<Item = f64>) -> f64 {
    (seconds.fold(0.0, |a, b| a + b) * 1e6).round() / 1e6 + 0.0
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}
