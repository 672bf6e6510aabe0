//! The telemetry store: every received telemetry sample, per signal, in bounded rings, and the
//! preparation of plot data from it. Headless (no GUI types), so the views, the tests and the
//! benches share it.
//!
//! - [`TelemetryStore`]: one shared time ring (device time, s) and one value ring per signal,
//!   fed one decoded telemetry frame at a time. Memory is fixed once the signals are known:
//!   see [`TelemetryStore::memory_bytes`] and [`bytes_for`].
//! - [`decimate`]: min/max decimation per pixel column of a visible time window, so a plot gets
//!   about two points per column however long the window is.
//! - [`view`]: the visible window (1 s … 10 min), pause and scroll-back.
//! - [`step`]: capture of a step response after a step the user commanded, with its metrics;
//!   [`step_row`]: one row of its metrics, with one set of units, for every table of steps.

pub mod decimate;
pub mod series;
pub mod step;
pub mod step_row;
pub mod view;

pub use decimate::{Columns, PlotPoints};
pub use series::MinMax;
pub use step::{CaptureState, StepCapture, StepCaptureSpec, StepRecord};
pub use view::ViewWindow;

use series::{LEVEL_BLOCKS, Series};
use std::collections::BTreeMap;

/// A signal's key in the store: its wire id in the link's signal catalogue (`SignalId.0`).
pub type SignalKey = u8;

/// Default ring length: 10 minutes at 1 kHz, rounded up to a whole top-level block.
pub const DEFAULT_CAPACITY: usize = 600_000;

/// Bytes a store of `capacity` frames holds with `signals` signals (time ring, values and
/// pyramids). With the default capacity: 4,816,896 B (4.8 MB) for the time ring plus 2,729,496 B (2.7 MB) per signal, e.g.
/// 26.7 MB for eight signals, whatever the session's length.
pub fn bytes_for(capacity: usize, signals: usize) -> usize {
    let cap = round_capacity(capacity);
    let per_signal = cap * 4 + LEVEL_BLOCKS.iter().map(|b| cap / b * 8).sum::<usize>();
    cap * 8 + signals * per_signal
}

fn round_capacity(capacity: usize) -> usize {
    let top = LEVEL_BLOCKS[LEVEL_BLOCKS.len() - 1];
    capacity.max(1).div_ceil(top) * top
}

/// Why a frame was not stored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PushError {
    /// The frame's time is not after the newest stored time (device restart or reordering);
    /// the caller should [`TelemetryStore::clear`] on a new session.
    NotIncreasing { time_s: f64, newest_s: f64 },
    /// The time is NaN or infinite.
    BadTime,
}

impl std::fmt::Display for PushError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PushError::NotIncreasing { time_s, newest_s } => write!(
                f,
                "telemetry time {time_s:.6} s is not after the newest stored time {newest_s:.6} s"
            ),
            PushError::BadTime => f.write_str("telemetry time is not a finite number"),
        }
    }
}

/// Bounded per-signal time series fed from decoded telemetry frames.
///
/// All signals share one time ring: frame `n` has one time and one value per known signal (NaN
/// when the frame did not carry it, e.g. before the signal was added to the test channel).
/// Values are stored as `f32` (24-bit mantissa: finer than every wire LSB of the catalogue
/// except the encoder angle's, where it is 2.4e-7 rad near π against a 3e-6 rad encoder
/// resolution).
#[derive(Debug, Clone)]
pub struct TelemetryStore {
    capacity: usize,
    times: Vec<f64>,
    /// Absolute index of the next frame; frames `[next - len, next)` are held.
    next: u64,
    len: usize,
    series: BTreeMap<SignalKey, Series>,
    rejected: u64,
}

impl Default for TelemetryStore {
    fn default() -> Self {
        TelemetryStore::new(DEFAULT_CAPACITY)
    }
}

impl TelemetryStore {
    /// A store keeping the last `capacity` frames (rounded up to a multiple of 4096).
    pub fn new(capacity: usize) -> Self {
        let capacity = round_capacity(capacity);
        TelemetryStore {
            capacity,
            times: vec![f64::NAN; capacity],
            next: 0,
            len: 0,
            series: BTreeMap::new(),
            rejected: 0,
        }
    }

    /// Frames the rings hold at most.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Grows the rings to hold `capacity` frames (rounded up to a multiple of 4096) while
    /// none has been overwritten yet, so a store filled from a recording of unknown length
    /// can start small and end sized to it. Returns false (and changes nothing) once the ring
    /// has wrapped.
    pub fn grow(&mut self, capacity: usize) -> bool {
        let capacity = round_capacity(capacity);
        if self.next > self.capacity as u64 {
            return false;
        }
        if capacity <= self.capacity {
            return true;
        }
        self.times.reserve_exact(capacity - self.times.len());
        self.times.resize(capacity, f64::NAN);
        for s in self.series.values_mut() {
            s.grow(capacity);
        }
        self.capacity = capacity;
        true
    }

    /// Frames held now.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no frame is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Frames refused by [`push_frame`](Self::push_frame) since creation or [`clear`](Self::clear).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Total frames stored since creation or clear (including those overwritten).
    pub fn total_frames(&self) -> u64 {
        self.next
    }

    /// Bytes held by the rings (fixed for a given set of signals).
    pub fn memory_bytes(&self) -> usize {
        self.times.len() * 8
            + self
                .series
                .values()
                .map(Series::memory_bytes)
                .sum::<usize>()
    }

    /// Forgets every frame and signal (a new session).
    pub fn clear(&mut self) {
        self.next = 0;
        self.len = 0;
        self.series.clear();
        self.rejected = 0;
    }

    /// The signals seen so far.
    pub fn signals(&self) -> impl Iterator<Item = SignalKey> + '_ {
        self.series.keys().copied()
    }

    /// True when `key` has been seen.
    pub fn has_signal(&self, key: SignalKey) -> bool {
        self.series.contains_key(&key)
    }

    /// Stores one telemetry frame: its device time (s, increasing) and its samples (SI units).
    /// Known signals absent from the frame get NaN.
    pub fn push_frame(
        &mut self,
        time_s: f64,
        samples: impl IntoIterator<Item = (SignalKey, f64)>,
    ) -> Result<(), PushError> {
        if !time_s.is_finite() {
            self.rejected += 1;
            return Err(PushError::BadTime);
        }
        if let Some(newest) = self.newest_time()
            && time_s <= newest
        {
            self.rejected += 1;
            return Err(PushError::NotIncreasing {
                time_s,
                newest_s: newest,
            });
        }
        let n = self.next;
        let lap = n / self.capacity as u64 * self.capacity as u64;
        self.times[(n - lap) as usize] = time_s;
        // Write the frame's samples, remembering which series got one.
        let mut written: u128 = 0;
        let mut extra: Vec<SignalKey> = Vec::new();
        for (key, v) in samples {
            let cap = self.capacity;
            let s = self.series.entry(key).or_insert_with(|| Series::new(cap));
            s.write(n, lap, v as f32);
            if key < 128 {
                written |= 1 << key;
            } else {
                extra.push(key);
            }
        }
        for (&key, s) in self.series.iter_mut() {
            let done = if key < 128 {
                written & (1 << key) != 0
            } else {
                extra.contains(&key)
            };
            if !done {
                s.write(n, lap, f32::NAN);
            }
        }
        self.next += 1;
        self.len = (self.len + 1).min(self.capacity);
        Ok(())
    }

    /// Absolute index of the oldest held frame.
    pub fn first_index(&self) -> u64 {
        self.next - self.len as u64
    }

    /// Absolute index one past the newest held frame.
    pub fn end_index(&self) -> u64 {
        self.next
    }

    /// The largest multiple of the capacity not above the newest index: lets ring slots be
    /// found without a division (see [`series::ring_pos`]).
    #[inline]
    pub(crate) fn lap(&self) -> u64 {
        self.next.saturating_sub(1) / self.capacity as u64 * self.capacity as u64
    }

    /// Time of frame `n` (absolute index, must be held).
    #[inline]
    pub fn time_at(&self, n: u64) -> f64 {
        self.times[series::ring_pos(n, self.lap(), self.capacity)]
    }

    #[inline]
    pub(crate) fn time_at_lap(&self, n: u64, lap: u64) -> f64 {
        self.times[series::ring_pos(n, lap, self.capacity)]
    }

    /// Value of `key` at frame `n` (NaN when absent or `n` not held).
    pub fn value_at(&self, key: SignalKey, n: u64) -> f64 {
        if n < self.first_index() || n >= self.next {
            return f64::NAN;
        }
        let lap = self.lap();
        self.series
            .get(&key)
            .map_or(f64::NAN, |s| s.get(n, lap) as f64)
    }

    /// Time of the oldest held frame.
    pub fn oldest_time(&self) -> Option<f64> {
        (self.len > 0).then(|| self.time_at(self.first_index()))
    }

    /// Time of the newest held frame.
    pub fn newest_time(&self) -> Option<f64> {
        (self.len > 0).then(|| self.time_at(self.next - 1))
    }

    /// First held index whose time is `>= t` (binary search; times increase).
    pub fn index_at_or_after(&self, t: f64) -> u64 {
        self.search_from(self.first_index(), t)
    }

    /// First index `>= from` whose time is `>= t`: gallops forward from `from` then bisects,
    /// so successive searches for increasing times (plot columns) stay within a few cache
    /// lines instead of probing the whole ring.
    pub fn search_from(&self, from: u64, t: f64) -> u64 {
        let lap = self.lap();
        let mut lo = from.max(self.first_index());
        let end = self.next;
        if lo >= end || self.time_at_lap(lo, lap) >= t {
            return lo.min(end);
        }
        // time(lo) < t: find hi with time(hi) >= t (or end).
        let mut step = 1u64;
        let mut hi = lo + 1;
        while hi < end && self.time_at_lap(hi, lap) < t {
            lo = hi;
            step *= 2;
            hi = (lo + step).min(end);
        }
        // Invariant: time(lo) < t, and hi == end or time(hi) >= t.
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if self.time_at_lap(mid, lap) < t {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi
    }

    /// The held sample of `key` nearest to time `t` (cursor readout): (time, value), skipping
    /// none; `None` when the store is empty or the signal unknown.
    pub fn sample_near(&self, key: SignalKey, t: f64) -> Option<(f64, f64)> {
        let s = self.series.get(&key)?;
        if self.len == 0 {
            return None;
        }
        let i = self.index_at_or_after(t);
        let candidates = [i.checked_sub(1), Some(i)];
        candidates
            .into_iter()
            .flatten()
            .filter(|&n| n >= self.first_index() && n < self.next)
            .map(|n| (self.time_at(n), s.get(n, self.lap()) as f64))
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
    }

    /// Min/max of `key` over frames `[a, b)` (clamped to the held range).
    pub fn min_max(&self, key: SignalKey, a: u64, b: u64) -> MinMax {
        let a = a.max(self.first_index());
        let b = b.min(self.next);
        self.series
            .get(&key)
            .map_or(MinMax::EMPTY, |s| s.min_max(a, b, self.lap()))
    }

    /// Copies `key`'s samples with `t0 <= t <= t1` into `(t, v)` vectors (NaN kept), for
    /// analyses of a captured window.
    pub fn window(&self, key: SignalKey, t0: f64, t1: f64) -> (Vec<f64>, Vec<f64>) {
        let (mut t, mut v) = (Vec::new(), Vec::new());
        let Some(s) = self.series.get(&key) else {
            return (t, v);
        };
        let a = self.index_at_or_after(t0);
        let lap = self.lap();
        let mut n = a;
        while n < self.next && self.time_at_lap(n, lap) <= t1 {
            t.push(self.time_at_lap(n, lap));
            v.push(s.get(n, lap) as f64);
            n += 1;
        }
        (t, v)
    }

    pub(crate) fn series(&self, key: SignalKey) -> Option<&Series> {
        self.series.get(&key)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_is_bounded_while_streaming_past_capacity() {
        // A small ring streamed for six ring lengths: memory never grows after the first frame,
        // and exactly the newest `capacity` frames are held.
        let mut s = TelemetryStore::new(8192);
        s.push_frame(0.0, [(1u8, 0.0), (2, 0.0)]).unwrap();
        let bytes = s.memory_bytes();
        assert_eq!(bytes, bytes_for(8192, 2));
        for n in 1..6 * 8192u64 {
            s.push_frame(n as f64 * 1e-3, [(1u8, n as f64), (2, -(n as f64))])
                .unwrap();
            if n % 4096 == 0 {
                assert_eq!(s.memory_bytes(), bytes);
            }
        }
        assert_eq!(s.len(), 8192);
        let last = 6 * 8192 - 1;
        assert_eq!(s.value_at(1, last), last as f64);
        assert_eq!(s.value_at(2, last - 8191), -((last - 8191) as f64));
        assert!(
            s.value_at(1, last - 8192).is_nan(),
            "overwritten frame must be gone"
        );
        assert!((s.oldest_time().unwrap() - (last - 8191) as f64 * 1e-3).abs() < 1e-12);
    }

    #[test]
    fn default_capacity_bytes_are_as_documented() {
        // 602,112 frames (600,000 rounded up to 4096): 8 B time + 4 B value + pyramid.
        let cap = round_capacity(DEFAULT_CAPACITY);
        assert_eq!(cap, 602_112);
        assert_eq!(bytes_for(DEFAULT_CAPACITY, 0), 4_816_896);
        assert_eq!(
            bytes_for(DEFAULT_CAPACITY, 1) - bytes_for(DEFAULT_CAPACITY, 0),
            2_729_496
        );
        // Eight signals for an hour (3.6 M frames) hold the same 26.7 MB as after 10 minutes.
        assert_eq!(bytes_for(DEFAULT_CAPACITY, 8), 26_652_864);
    }

    #[test]
    fn absent_signals_are_nan_and_late_signals_start_empty() {
        let mut s = TelemetryStore::new(4096);
        s.push_frame(0.001, [(1u8, 1.0)]).unwrap();
        s.push_frame(0.002, [(1u8, 2.0), (40, 5.0)]).unwrap();
        s.push_frame(0.003, [(40u8, 6.0)]).unwrap();
        assert!(s.value_at(40, 0).is_nan());
        assert_eq!(s.value_at(40, 1), 5.0);
        assert!(s.value_at(1, 2).is_nan());
        let mm = s.min_max(1, 0, 3);
        assert_eq!((mm.min, mm.max), (1.0, 2.0));
        assert!(matches!(
            s.push_frame(0.003, [(1u8, 0.0)]),
            Err(PushError::NotIncreasing { .. })
        ));
        assert_eq!(
            s.push_frame(f64::NAN, [(1u8, 0.0)]),
            Err(PushError::BadTime)
        );
        assert_eq!(s.rejected(), 2);
        assert_eq!(s.sample_near(40, 0.0021), Some((0.002, 5.0)));
        assert_eq!(s.search_from(0, 0.0025), 2);
        assert_eq!(s.search_from(2, 0.0015), 2, "never before `from`");
        assert_eq!(s.search_from(0, 1.0), 3);
        assert_eq!(s.index_at_or_after(0.0), 0);
    }

    #[test]
    fn a_store_grows_until_it_wraps() {
        let mut s = TelemetryStore::new(4096);
        for n in 0..4096u64 {
            s.push_frame(n as f64 * 1e-3, [(1u8, n as f64)]).unwrap();
        }
        assert!(s.grow(10_000));
        assert_eq!(s.capacity(), 12_288);
        for n in 4096..12_288u64 {
            s.push_frame(n as f64 * 1e-3, [(1u8, n as f64), (2, 1.0)])
                .unwrap();
        }
        assert_eq!(
            (s.len(), s.value_at(1, 0), s.value_at(1, 12_287)),
            (12_288, 0.0, 12_287.0)
        );
        assert_eq!(s.memory_bytes(), bytes_for(12_288, 2));
        let mm = s.min_max(1, 100, 9000);
        assert_eq!((mm.min, mm.max), (100.0, 8999.0));
        s.push_frame(13.0, [(1u8, 0.0)]).unwrap();
        assert!(!s.grow(50_000), "a wrapped ring cannot grow");
    }
}
