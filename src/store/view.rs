//! The visible time window of the live plots: its span (1 s … 10 min), live following or
//! paused, and the scroll-back offset from the newest sample.

use crate::error::{Result, check_range};

/// Shortest visible window, s.
pub const MIN_SPAN_S: f64 = 1.0;
/// Longest visible window, s (the store's ring holds 10 min at 1 kHz).
pub const MAX_SPAN_S: f64 = 600.0;

/// Which part of the stored history the plots show.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ViewWindow {
    span_s: f64,
    /// How far the window's right edge lies before the newest sample, s (≥ 0).
    offset_s: f64,
    /// Newest time frozen at the moment of pausing; `None` while live.
    paused_at: Option<f64>,
}

impl Default for ViewWindow {
    fn default() -> Self {
        ViewWindow {
            span_s: 10.0,
            offset_s: 0.0,
            paused_at: None,
        }
    }
}

impl ViewWindow {
    /// A live window of `span_s` seconds (1 … 600).
    pub fn new(span_s: f64) -> Result<Self> {
        Ok(ViewWindow {
            span_s: check_range("window span (s)", span_s, MIN_SPAN_S, MAX_SPAN_S)?,
            ..Default::default()
        })
    }

    /// The span, s.
    pub fn span_s(&self) -> f64 {
        self.span_s
    }

    /// Sets the span (1 … 600 s).
    pub fn set_span(&mut self, span_s: f64) -> Result<()> {
        self.span_s = check_range("window span (s)", span_s, MIN_SPAN_S, MAX_SPAN_S)?;
        Ok(())
    }

    /// True while paused.
    pub fn is_paused(&self) -> bool {
        self.paused_at.is_some()
    }

    /// Scroll-back offset, s.
    pub fn offset_s(&self) -> f64 {
        self.offset_s
    }

    /// Freezes the window at the current newest time (no effect when already paused).
    pub fn pause(&mut self, newest_s: f64) {
        if self.paused_at.is_none() {
            self.paused_at = Some(newest_s);
        }
    }

    /// Follows the newest data again and drops the scroll-back.
    pub fn resume(&mut self) {
        self.paused_at = None;
        self.offset_s = 0.0;
    }

    /// Scrolls back (positive) or forward (negative) by `ds` seconds; pauses first so the view
    /// stays put while data arrives. The offset never goes below zero.
    pub fn scroll(&mut self, ds: f64, newest_s: f64) {
        self.pause(newest_s);
        if ds.is_finite() {
            self.offset_s = (self.offset_s + ds).max(0.0);
        }
    }

    /// The visible `[t0, t1]` given the stored history `[oldest_s, newest_s]`: the right edge
    /// is the newest (or frozen) time minus the offset, kept inside the history so the window
    /// never scrolls past the oldest held sample. A history shorter than the window fills it
    /// from the left, as an oscilloscope's first sweep does, rather than showing time before
    /// the first sample.
    pub fn range(&mut self, oldest_s: f64, newest_s: f64) -> (f64, f64) {
        let anchor = self.paused_at.unwrap_or(newest_s).min(newest_s);
        let earliest_right = oldest_s + self.span_s;
        let right = (anchor - self.offset_s).max(earliest_right);
        self.offset_s = (anchor - right).max(0.0);
        (right - self.span_s, right)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_follows_paused_freezes_scroll_is_clamped() {
        let mut v = ViewWindow::new(10.0).unwrap();
        assert_eq!(v.range(0.0, 100.0), (90.0, 100.0));
        v.pause(100.0);
        assert_eq!(
            v.range(0.0, 120.0),
            (90.0, 100.0),
            "paused view must not move"
        );
        v.scroll(30.0, 120.0);
        assert_eq!(v.range(0.0, 120.0), (60.0, 70.0));
        // Scrolling past the oldest held sample stops at the oldest full window.
        v.scroll(1000.0, 120.0);
        assert_eq!(v.range(5.0, 120.0), (5.0, 15.0));
        assert_eq!(v.offset_s(), 85.0);
        v.resume();
        assert_eq!(v.range(5.0, 130.0), (120.0, 130.0));
        assert!(
            ViewWindow::new(0.5)
                .unwrap_err()
                .to_string()
                .contains("window span")
        );
        assert!(v.set_span(601.0).is_err());
    }

    #[test]
    fn a_short_history_fills_the_window_from_the_left() {
        let mut v = ViewWindow::new(10.0).unwrap();
        assert_eq!(v.range(0.0, 3.0), (0.0, 10.0));
        assert_eq!(v.offset_s(), 0.0);
        // A replay that starts 5 s into its recording.
        assert_eq!(v.range(5.0, 7.5), (5.0, 15.0));
        v.scroll(2.0, 7.5);
        assert_eq!(
            v.range(5.0, 7.5),
            (5.0, 15.0),
            "nothing older to scroll back to"
        );
        v.resume();
        assert_eq!(v.range(5.0, 25.0), (15.0, 25.0));
    }
}
