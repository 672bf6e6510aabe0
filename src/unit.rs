//! The servo unit's fixed figures: its loop rate and the times its firmware keeps. They are
//! facts about the unit, not about the simulator or the link, so both `sim` (the firmware
//! model) and `link` (the protocol's checks, the device server) take them from here without
//! depending on each other.

/// Sample period of the servo unit's loops, its sweeps and its test channel (1 kHz), s.
pub const TS: f64 = 1e-3;

/// The unit's loop rate, Hz (1 / [`TS`]).
pub const RATE_HZ: f64 = 1.0 / TS;

/// Host silence after which the unit's watchdog sets every torque to 0 and every axis off, s
/// (docs/protocol.md, "Watchdog").
pub const WATCHDOG_S: f64 = 0.25;

#[cfg(test)]
mod tests {
    #[test]
    fn rate_and_period_agree() {
        assert_eq!(super::RATE_HZ, 1000.0);
        assert_eq!(super::TS * super::RATE_HZ, 1.0);
        assert!(super::WATCHDOG_S > 100.0 * super::TS);
    }
}
