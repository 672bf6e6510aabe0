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
    use super::*;

    // The watchdog spans many loop periods, or one late frame would trip it.
    const _: () = assert!(WATCHDOG_S > 100.0 * TS);

    #[test]
    fn the_simulator_and_the_link_take_the_units_figures() {
        assert_eq!(RATE_HZ, 1000.0);
        assert_eq!(crate::sim::axis::TS, TS);
        assert_eq!(crate::analysis::sweep::SERVO_SAMPLE_PERIOD_S, TS);
        assert_eq!(
            crate::link::ServerConfig::default().watchdog,
            std::time::Duration::from_secs_f64(WATCHDOG_S)
        );
    }
}
