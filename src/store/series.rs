//! One signal's samples in a bounded ring, with a min/max pyramid over aligned blocks so that
//! the minimum and maximum of any index range cost a few dozen reads instead of a scan.
//!
//! Samples are addressed by their absolute frame index `n` (0, 1, 2, … since the store was
//! created); the ring keeps the last `capacity` of them. Missing samples are NaN and every
//! aggregate skips them.

/// Block sizes of the pyramid levels above the raw samples. Each is 16 times the previous one,
/// so any range decomposes into at most 15 pieces per level on each side.
pub const LEVEL_BLOCKS: [usize; 3] = [16, 256, 4096];
/// Ratio between consecutive levels.
const FANOUT: usize = 16;

/// Running minimum and maximum; empty is `(+inf, -inf)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinMax {
    /// Smallest value seen (`+inf` if none).
    pub min: f32,
    /// Largest value seen (`-inf` if none).
    pub max: f32,
}

impl MinMax {
    /// No values.
    pub const EMPTY: MinMax = MinMax {
        min: f32::INFINITY,
        max: f32::NEG_INFINITY,
    };

    /// True when no finite value was folded in.
    pub fn is_empty(&self) -> bool {
        self.min > self.max
    }

    /// Folds one value in (NaN is skipped: `f32::min` returns the other operand).
    #[inline]
    pub fn add(&mut self, v: f32) {
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    /// Folds another aggregate in.
    #[inline]
    pub fn merge(&mut self, o: MinMax) {
        self.min = self.min.min(o.min);
        self.max = self.max.max(o.max);
    }
}

/// One pyramid level: the min/max of each aligned block of `block` samples.
#[derive(Debug, Clone)]
struct Level {
    block: usize,
    min: Vec<f32>,
    max: Vec<f32>,
}

/// A bounded series of `f32` samples with a min/max pyramid.
#[derive(Debug, Clone)]
pub struct Series {
    values: Vec<f32>,
    levels: Vec<Level>,
}

impl Series {
    /// An empty series for a ring of `capacity` samples (a multiple of the largest block).
    pub fn new(capacity: usize) -> Self {
        debug_assert!(capacity.is_multiple_of(LEVEL_BLOCKS[LEVEL_BLOCKS.len() - 1]));
        let levels = LEVEL_BLOCKS
            .iter()
            .map(|&b| Level {
                block: b,
                min: vec![f32::INFINITY; capacity / b],
                max: vec![f32::NEG_INFINITY; capacity / b],
            })
            .collect();
        Series {
            values: vec![f32::NAN; capacity],
            levels,
        }
    }

    /// Grows the ring to `capacity` samples (a multiple of the largest block, not smaller than
    /// now). Only valid while no sample was overwritten (`n < capacity` for every `n` written):
    /// then ring slot = absolute index and the new slots are simply empty.
    pub fn grow(&mut self, capacity: usize) {
        if capacity <= self.values.len() {
            return;
        }
        self.values.reserve_exact(capacity - self.values.len());
        self.values.resize(capacity, f32::NAN);
        for l in &mut self.levels {
            let n = capacity / l.block;
            l.min.reserve_exact(n.saturating_sub(l.min.len()));
            l.max.reserve_exact(n.saturating_sub(l.max.len()));
            l.min.resize(n, f32::INFINITY);
            l.max.resize(n, f32::NEG_INFINITY);
        }
    }

    /// Bytes held by this series (values and pyramid).
    pub fn memory_bytes(&self) -> usize {
        let levels: usize = self
            .levels
            .iter()
            .map(|l| (l.min.len() + l.max.len()) * 4)
            .sum();
        self.values.len() * 4 + levels
    }

    /// Writes sample `n` (absolute index); `lap` is `n` rounded down to a multiple of the ring
    /// length. Indices must be written in increasing order without gaps (the store writes NaN
    /// for frames that lack this signal).
    #[inline]
    pub fn write(&mut self, n: u64, lap: u64, v: f32) {
        let pos = ring_pos(n, lap, self.values.len());
        self.values[pos] = v;
        for l in &mut self.levels {
            let sh = l.block.trailing_zeros();
            let j = ring_pos(n >> sh, lap >> sh, l.min.len());
            if n & (l.block as u64 - 1) == 0 {
                l.min[j] = f32::INFINITY;
                l.max[j] = f32::NEG_INFINITY;
            }
            l.min[j] = l.min[j].min(v);
            l.max[j] = l.max[j].max(v);
        }
    }

    /// Sample `n`; the caller guarantees it is still in the ring and passes the store's
    /// [`lap`](crate::store::TelemetryStore) base (so that no division is needed).
    #[inline]
    pub fn get(&self, n: u64, lap: u64) -> f32 {
        self.values[ring_pos(n, lap, self.values.len())]
    }

    /// Min/max of samples `[a, b)` (absolute indices, all still in the ring; `lap` as for
    /// [`get`](Self::get)). Blocks only partly inside `[a, b)` are never used whole: their
    /// ends come from the finer levels.
    pub fn min_max(&self, a: u64, b: u64, lap: u64) -> MinMax {
        let mut acc = MinMax::EMPTY;
        if a >= b {
            return acc;
        }
        self.range_level(0, a, b, lap, &mut acc);
        acc
    }

    /// Adds `[a, b)` using level `lvl` (0 = raw samples) and the finer ones at the ragged ends.
    fn range_level(&self, lvl: usize, a: u64, b: u64, lap: u64, acc: &mut MinMax) {
        // Block size of the level above `lvl`; ranges shorter than two of its blocks are done here.
        let block = if lvl == 0 {
            1
        } else {
            self.levels[lvl - 1].block as u64
        };
        let up = block * FANOUT as u64;
        if lvl < self.levels.len() {
            let a_up = a.div_ceil(up) * up;
            let b_up = b / up * up;
            if a_up < b_up {
                self.scan(lvl, a, a_up, lap, acc);
                self.range_level(lvl + 1, a_up, b_up, lap, acc);
                self.scan(lvl, b_up, b, lap, acc);
                return;
            }
        }
        self.scan(lvl, a, b, lap, acc);
    }

    /// Folds the level-`lvl` entries covering `[a, b)`; both ends are multiples of its block.
    fn scan(&self, lvl: usize, a: u64, b: u64, lap: u64, acc: &mut MinMax) {
        if a >= b {
            return;
        }
        if lvl == 0 {
            let (s1, s2) = ring_slices(&self.values, a, b, lap);
            for &v in s1.iter().chain(s2) {
                acc.add(v);
            }
        } else {
            let l = &self.levels[lvl - 1];
            // Block sizes are powers of two: shifts, not divisions.
            let sh = l.block.trailing_zeros();
            let (ja, jb, jl) = (a >> sh, b >> sh, lap >> sh);
            let (m1, m2) = ring_slices(&l.min, ja, jb, jl);
            let (x1, x2) = ring_slices(&l.max, ja, jb, jl);
            for &v in m1.iter().chain(m2) {
                acc.min = acc.min.min(v);
            }
            for &v in x1.iter().chain(x2) {
                acc.max = acc.max.max(v);
            }
        }
    }
}

/// Ring slot of absolute index `n`, given `lap`: the largest multiple of the ring length not
/// above the newest index. Every held index is in `[lap - len, lap + len)`, so one comparison
/// replaces a division.
#[inline]
pub fn ring_pos(n: u64, lap: u64, len: usize) -> usize {
    if n >= lap {
        (n - lap) as usize
    } else {
        (n + len as u64 - lap) as usize
    }
}

/// The ring entries `[a, b)` (absolute indices, `b - a <= buf.len()`, `lap` as for
/// [`ring_pos`]) as at most two slices.
#[inline]
pub fn ring_slices<T>(buf: &[T], a: u64, b: u64, lap: u64) -> (&[T], &[T]) {
    let cap = buf.len();
    if cap == 0 || a >= b {
        return (&[], &[]);
    }
    let len = ((b - a) as usize).min(cap);
    let start = ring_pos(a, lap, cap).min(cap - 1);
    let first = len.min(cap - start);
    (&buf[start..start + first], &buf[..len - first])
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn lap(next: u64, cap: usize) -> u64 {
        next.saturating_sub(1) / cap as u64 * cap as u64
    }

    fn brute(s: &Series, a: u64, b: u64, lap: u64) -> MinMax {
        let mut m = MinMax::EMPTY;
        for n in a..b {
            m.add(s.get(n, lap));
        }
        m
    }

    #[test]
    fn pyramid_matches_scan_across_wrap() {
        let cap = 4096 * 2;
        let mut s = Series::new(cap);
        // 2.6 ring lengths of a deterministic, non-monotonic sequence with NaN holes.
        let total = (cap as u64) * 26 / 10;
        for n in 0..total {
            let v = if n % 97 == 13 {
                f32::NAN
            } else {
                ((n as f32) * 0.37).sin() * (n % 1000) as f32
            };
            s.write(n, n / cap as u64 * cap as u64, v);
        }
        let oldest = total - cap as u64;
        for &(a, b) in &[
            (oldest, total),
            (oldest + 5, total - 3),
            (total - 17, total),
            (oldest + 4095, oldest + 4097),
        ] {
            let l = lap(total, cap);
            assert_eq!(s.min_max(a, b, l), brute(&s, a, b, l), "range {a}..{b}");
            // The ring slot arithmetic agrees with the modulo it replaces.
            assert_eq!(ring_pos(a, l, cap), (a % cap as u64) as usize);
        }
    }

    proptest! {
        #[test]
        fn any_range_matches_brute_force(vals in proptest::collection::vec(-1e3f32..1e3, 9000..20000),
                                         a in 0usize..8192, len in 0usize..8192) {
            let cap = 8192;
            let mut s = Series::new(cap);
            for (n, &v) in vals.iter().enumerate() {
                s.write(n as u64, n as u64 / cap as u64 * cap as u64, v);
            }
            let total = vals.len() as u64;
            let oldest = total - cap as u64;
            let a = oldest + a as u64;
            let b = (a + len as u64).min(total);
            let l = lap(total, cap);
            prop_assert_eq!(s.min_max(a, b, l), brute(&s, a, b, l));
        }
    }
}
