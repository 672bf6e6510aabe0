//! Min/max decimation per pixel column: a visible time window of any length becomes at most
//! two points per column (the column's minimum and maximum, in the order they are likely to
//! have occurred), so a line through them draws the same envelope as all the samples would.
//!
//! When the window holds no more than two samples per column the samples are returned as they
//! are. NaN samples (frames without the signal) are skipped.

use super::{SignalKey, TelemetryStore};

/// Plot points `[t, value]`, ready for a plot line.
pub type PlotPoints = Vec<[f64; 2]>;

/// The frame-index boundaries of the pixel columns of one time window; computed once per
/// frame and shared by every signal of the plots (they share the time ring).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Columns {
    /// Window start, s.
    pub t0: f64,
    /// Column width, s.
    pub dt: f64,
    /// `bounds[k]..bounds[k + 1]` are the frames of column `k`.
    pub bounds: Vec<u64>,
    /// True when the window holds few enough frames to plot every sample.
    pub raw: bool,
}

impl Columns {
    /// Columns of `[t0, t1]` split into `n` equal parts (`n >= 1`; a reversed or empty window
    /// gives no frames).
    pub fn new(store: &TelemetryStore, t0: f64, t1: f64, n: usize) -> Columns {
        let n = n.max(1);
        let mut c = Columns {
            t0,
            dt: 0.0,
            bounds: Vec::with_capacity(n + 1),
            raw: false,
        };
        if t1.is_nan() || t0.is_nan() || t1 <= t0 || store.is_empty() {
            c.bounds.extend([store.end_index(), store.end_index()]);
            c.raw = true;
            return c;
        }
        c.dt = (t1 - t0) / n as f64;
        let first = store.index_at_or_after(t0);
        // Last boundary includes t1 itself.
        let last = store.index_at_or_after(t1 + f64::EPSILON * t1.abs().max(1.0));
        if last - first <= 2 * n as u64 {
            c.raw = true;
            c.bounds.extend([first, last]);
            return c;
        }
        c.bounds.push(first);
        let mut prev = first;
        for k in 1..n {
            prev = store.search_from(prev, t0 + k as f64 * c.dt);
            c.bounds.push(prev);
        }
        c.bounds.push(last);
        c
    }

    /// Frames inside the window.
    pub fn frames(&self) -> u64 {
        match (self.bounds.first(), self.bounds.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0,
        }
    }
}

/// Appends the decimated points of `key` over `cols` to `out` (cleared first).
pub fn decimate_into(store: &TelemetryStore, key: SignalKey, cols: &Columns, out: &mut PlotPoints) {
    out.clear();
    let Some(series) = store.series(key) else {
        return;
    };
    let (Some(&a), Some(&b)) = (cols.bounds.first(), cols.bounds.last()) else {
        return;
    };
    let lap = store.lap();
    if cols.raw {
        for n in a..b {
            let v = series.get(n, lap);
            if !v.is_nan() {
                out.push([store.time_at_lap(n, lap), v as f64]);
            }
        }
        return;
    }
    for (k, w) in cols.bounds.windows(2).enumerate() {
        let (lo, hi) = (w[0], w[1]);
        if lo >= hi {
            continue;
        }
        let mm = series.min_max(lo, hi, lap);
        if mm.is_empty() {
            continue;
        }
        let t_mid = cols.t0 + (k as f64 + 0.5) * cols.dt;
        if mm.min == mm.max {
            out.push([t_mid, mm.min as f64]);
            continue;
        }
        // Rising column: the minimum most likely came first.
        let rising = series.get(hi - 1, lap) >= series.get(lo, lap);
        let (p, q) = if rising {
            (mm.min, mm.max)
        } else {
            (mm.max, mm.min)
        };
        out.push([t_mid, p as f64]);
        out.push([t_mid, q as f64]);
    }
}

/// The decimated points of `key` over `cols`.
pub fn decimate(store: &TelemetryStore, key: SignalKey, cols: &Columns) -> PlotPoints {
    let mut out = Vec::with_capacity(2 * cols.bounds.len());
    decimate_into(store, key, cols, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(n: u64) -> TelemetryStore {
        let mut s = TelemetryStore::new(n as usize);
        for i in 0..n {
            let t = i as f64 * 1e-3;
            s.push_frame(t, [(1u8, (t * 7.0).sin() + 0.1 * ((i * 7919) % 13) as f64)])
                .unwrap();
        }
        s
    }

    #[test]
    fn envelope_equals_brute_force_per_column() {
        let s = filled(60_000);
        let (t0, t1, n) = (3.3, 57.1, 800);
        let cols = Columns::new(&s, t0, t1, n);
        assert!(!cols.raw);
        let pts = decimate(&s, 1, &cols);
        assert!(pts.len() <= 2 * n && pts.len() >= n);
        // Recompute each column's extremes by scanning the samples with t in the column.
        let dt = (t1 - t0) / n as f64;
        for k in [0usize, 1, 399, 799] {
            let (lo, hi) = (t0 + k as f64 * dt, t0 + (k + 1) as f64 * dt);
            let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
            for i in 0..60_000u64 {
                let t = s.time_at(i);
                let inside = t >= lo && (t < hi || (k == n - 1 && t <= hi));
                if inside {
                    let v = s.value_at(1, i);
                    mn = mn.min(v);
                    mx = mx.max(v);
                }
            }
            let tm = t0 + (k as f64 + 0.5) * dt;
            let col: Vec<f64> = pts
                .iter()
                .filter(|p| (p[0] - tm).abs() < 1e-9)
                .map(|p| p[1])
                .collect();
            let got_min = col.iter().cloned().fold(f64::INFINITY, f64::min);
            let got_max = col.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            assert!(
                (got_min - mn).abs() < 1e-6 && (got_max - mx).abs() < 1e-6,
                "column {k}"
            );
        }
    }

    #[test]
    fn short_window_returns_raw_samples() {
        let s = filled(10_000);
        let cols = Columns::new(&s, 1.0, 1.999_5, 1600);
        assert!(cols.raw);
        let pts = decimate(&s, 1, &cols);
        assert_eq!(pts.len(), 1000);
        assert!((pts[0][0] - 1.0).abs() < 1e-12);
        assert!((pts[999][1] - s.value_at(1, 1999)).abs() < 1e-6);
        assert!(decimate(&s, 99, &cols).is_empty());
        assert_eq!(Columns::new(&s, 2.0, 1.0, 10).frames(), 0);
    }
}
