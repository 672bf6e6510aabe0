//! Unwrapping of the device's telemetry clock: a 32-bit microsecond counter that wraps after
//! 2^32 µs (71.6 min) becomes a continuous time in seconds for the store.

/// Period of the device counter, µs.
const WRAP_US: u64 = 1 << 32;

/// Turns successive 32-bit µs stamps into increasing seconds since the first stamp seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeviceClock {
    first: Option<u32>,
    last: u32,
    wraps: u64,
}

impl DeviceClock {
    /// A clock that has seen no stamp.
    pub fn new() -> Self {
        Self::default()
    }

    /// The time of `stamp_us` in seconds since the first stamp. A stamp below the previous one
    /// by more than half the counter range counts as a wrap; a smaller step back (reordering)
    /// gives a time before the previous one, which the store then refuses.
    pub fn unwrap(&mut self, stamp_us: u32) -> f64 {
        let first = *self.first.get_or_insert(stamp_us);
        if stamp_us < self.last && self.last - stamp_us > u32::MAX / 2 {
            self.wraps += 1;
        } else if stamp_us > self.last && stamp_us - self.last > u32::MAX / 2 && self.wraps > 0 {
            // A late stamp from before the last wrap.
            let total = (self.wraps - 1) * WRAP_US + stamp_us as u64;
            return (total as f64 - first as f64) * 1e-6;
        }
        self.last = stamp_us;
        let total = self.wraps * WRAP_US + stamp_us as u64;
        (total as f64 - first as f64) * 1e-6
    }

    /// Forgets everything (new session).
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps_after_71_minutes_and_stays_continuous() {
        let mut c = DeviceClock::new();
        let start = u32::MAX - 1_500; // 1.5 ms before the wrap
        assert_eq!(c.unwrap(start), 0.0);
        assert!((c.unwrap(u32::MAX - 500) - 1e-3).abs() < 1e-12);
        // 1 ms later the counter has wrapped to 499.
        assert!((c.unwrap(499) - 2e-3).abs() < 1e-12);
        assert!((c.unwrap(1_499) - 3e-3).abs() < 1e-12);
        c.reset();
        assert_eq!(c.unwrap(10), 0.0);
    }
}
