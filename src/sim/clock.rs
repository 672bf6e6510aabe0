//! The simulator's two clocks: as fast as possible (tests, tuning) and paced at real time
//! (interactive use), with the measured real-time factor.

use std::time::{Duration, Instant};

/// How simulated time relates to wall time: the link's device server paces the same way.
pub use crate::link::Pacing;

/// Paces ticks of a fixed period and measures the real-time factor (simulated seconds per
/// wall second).
#[derive(Debug)]
pub struct Clock {
    pacing: Pacing,
    period: Duration,
    start: Instant,
    ticks: u64,
}

impl Clock {
    /// A clock ticking every `period_s` seconds (1e-3 for the servo unit).
    pub fn new(pacing: Pacing, period_s: f64) -> Self {
        Self {
            pacing,
            period: Duration::from_secs_f64(period_s),
            start: Instant::now(),
            ticks: 0,
        }
    }

    /// Waits (if paced) until the next tick is due, then counts it. A paced clock that fell
    /// behind does not sleep: it catches up, so long-run time stays exact.
    pub fn wait_tick(&mut self) {
        self.ticks += 1;
        if self.pacing == Pacing::RealTime {
            let due = self.start + self.period * self.ticks as u32;
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }

    /// Ticks counted so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Simulated time so far, in seconds.
    pub fn simulated_s(&self) -> f64 {
        self.ticks as f64 * self.period.as_secs_f64()
    }

    /// Simulated seconds per wall second since the clock started.
    pub fn real_time_factor(&self) -> f64 {
        // Floored at 1 ns so the factor stays finite (JSON has no infinity).
        let wall = self.start.elapsed().as_secs_f64().max(1e-9);
        self.simulated_s() / wall
    }

    /// The pacing.
    pub fn pacing(&self) -> Pacing {
        self.pacing
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paced_clock_does_not_run_ahead_of_wall_time() {
        let mut c = Clock::new(Pacing::RealTime, 1e-3);
        let t0 = Instant::now();
        for _ in 0..30 {
            c.wait_tick();
        }
        // 30 ticks of 1 ms can never take less than 30 ms of wall time when paced.
        assert!(t0.elapsed() >= Duration::from_millis(29));
        assert!((c.simulated_s() - 0.03).abs() < 1e-12);
        assert!(c.real_time_factor() <= 1.05);
    }
}
