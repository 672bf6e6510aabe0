//! Test channel configuration (which signals, at which rate divider) and its line budget.
//!
//! The host computes [`frame_budget`] before sending a configuration and the device checks it
//! again: a configuration whose telemetry frames would not fit the line is refused with a
//! reason instead of silently losing samples.

use super::frame::encoded_len_worst;
use super::signals::SignalId;
use std::fmt;

/// Most signals one configuration may carry.
pub const MAX_SIGNALS: usize = 64;
/// Telemetry payload bytes before the samples: config id u8, time µs u32, status u32.
pub const TELEMETRY_HEADER: usize = 9;
/// Bytes per 1 ms frame period held back for replies and events, so that they drain even
/// while telemetry runs (a 20-byte ACK drains in 10 ms, all parameters in about 0.2 s).
pub const RESERVE_PER_MS: usize = 2;
/// Bits per byte on the line: 8N1 is start + 8 data + stop.
pub const BITS_PER_BYTE: u32 = 10;
/// The bench's baud rate.
pub const DEFAULT_BAUD: u32 = 921_600;
/// Baud rates a port may be opened with (8N1).
pub const STANDARD_BAUDS: &[u32] = &[
    9_600, 19_200, 38_400, 57_600, 115_200, 230_400, 460_800, 500_000, 576_000, 921_600, 1_000_000,
    1_152_000, 1_500_000, 2_000_000, 2_500_000, 3_000_000, 3_500_000, 4_000_000,
];

/// Checks a baud rate against [`STANDARD_BAUDS`].
pub fn check_baud(baud: u32) -> Result<u32, crate::error::ParamError> {
    if STANDARD_BAUDS.contains(&baud) {
        Ok(baud)
    } else {
        Err(crate::error::ParamError::new(
            "baud",
            baud,
            format!("one of {:?}", STANDARD_BAUDS),
        ))
    }
}

/// Which signals the test channel carries and how often: one telemetry frame every
/// `divider` ticks of 1 ms. An empty signal list switches telemetry off.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct ChannelConfig {
    /// Rate divider, ≥ 1: a frame every `divider` ms.
    pub divider: u16,
    len: u8,
    signals: [SignalId; MAX_SIGNALS],
}

impl fmt::Debug for ChannelConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ChannelConfig")
            .field("divider", &self.divider)
            .field("signals", &self.signals())
            .finish()
    }
}

impl Default for ChannelConfig {
    fn default() -> Self {
        ChannelConfig::off()
    }
}

impl ChannelConfig {
    /// No telemetry.
    pub const fn off() -> Self {
        ChannelConfig {
            divider: 1,
            len: 0,
            signals: [SignalId(0); MAX_SIGNALS],
        }
    }

    /// A configuration; fails on more than `MAX_SIGNALS` signals, a divider of 0, an id not
    /// in the catalogue or a repeated id.
    pub fn new(divider: u16, signals: &[SignalId]) -> Result<Self, crate::error::ParamError> {
        use crate::error::ParamError;
        if divider == 0 {
            return Err(ParamError::new(
                "divider",
                divider,
                "an integer >= 1 (frame every divider ms)",
            ));
        }
        if signals.len() > MAX_SIGNALS {
            return Err(ParamError::new(
                "signals",
                signals.len(),
                format!("at most {MAX_SIGNALS} signals"),
            ));
        }
        let mut c = ChannelConfig {
            divider,
            len: signals.len() as u8,
            signals: [SignalId(0); MAX_SIGNALS],
        };
        for (i, &s) in signals.iter().enumerate() {
            if s.info().is_none() {
                return Err(ParamError::new(
                    "signal",
                    s.0,
                    "an id of the signal catalogue",
                ));
            }
            if signals[..i].contains(&s) {
                return Err(ParamError::new("signal", s, "each signal at most once"));
            }
            c.signals[i] = s;
        }
        Ok(c)
    }

    /// The configured signals, in wire order.
    pub fn signals(&self) -> &[SignalId] {
        &self.signals[..self.len as usize]
    }

    /// True when telemetry is off.
    pub fn is_off(&self) -> bool {
        self.len == 0
    }

    /// Sample bytes of one telemetry frame.
    pub fn sample_bytes(&self) -> usize {
        self.signals()
            .iter()
            .filter_map(|s| s.info())
            .map(|i| i.wire.size())
            .sum()
    }

    /// Position of a signal in the frame.
    pub fn index_of(&self, id: SignalId) -> Option<usize> {
        self.signals().iter().position(|&s| s == id)
    }
}

/// How a configuration uses the line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget {
    /// Worst-case wire bytes of one telemetry frame (header, samples, CRC, COBS, delimiter).
    pub bytes_per_frame: usize,
    /// Bytes the line carries in one frame period (`divider` ms) at the baud rate, 8N1.
    pub capacity_per_frame: usize,
    /// Bytes per frame period held back for replies and events.
    pub reserve_per_frame: usize,
    /// True when `bytes_per_frame + reserve_per_frame <= capacity_per_frame`.
    pub fits: bool,
}

impl Budget {
    /// The budget as a result: `Err` with a one-line reason when it does not fit.
    pub fn check(self, config: &ChannelConfig) -> Result<Budget, String> {
        if self.fits {
            Ok(self)
        } else {
            Err(format!(
                "test channel over budget: {} signal{} need{} {} bytes per frame (worst case with \
                 framing) but the line carries {} bytes per {} ms frame, of which {} are reserved \
                 for replies; remove signals or raise the divider",
                config.signals().len(),
                if config.signals().len() == 1 { "" } else { "s" },
                if config.signals().len() == 1 { "s" } else { "" },
                self.bytes_per_frame,
                self.capacity_per_frame,
                config.divider,
                self.reserve_per_frame
            ))
        }
    }
}

/// The line budget of `config` at `baud` (8N1). Telemetry off always fits.
pub fn frame_budget(config: &ChannelConfig, baud: u32) -> Budget {
    let divider = config.divider.max(1) as u64;
    let capacity = (baud as u64 * divider / (BITS_PER_BYTE as u64 * 1000)) as usize;
    let reserve = RESERVE_PER_MS * divider as usize;
    if config.is_off() {
        return Budget {
            bytes_per_frame: 0,
            capacity_per_frame: capacity,
            reserve_per_frame: reserve,
            fits: true,
        };
    }
    let bytes = encoded_len_worst(TELEMETRY_HEADER + config.sample_bytes());
    Budget {
        bytes_per_frame: bytes,
        capacity_per_frame: capacity,
        reserve_per_frame: reserve,
        fits: bytes + reserve <= capacity,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::signals::SIGNALS;

    #[test]
    fn bench_line_carries_92_bytes_per_ms() {
        let c = ChannelConfig::new(1, &[SignalId(1)]).unwrap();
        let b = frame_budget(&c, DEFAULT_BAUD);
        assert_eq!(b.capacity_per_frame, 92);
        // 4 header + 9 telemetry header + 4 gyro + 4 CRC = 21, +1 COBS, +1 delimiter.
        assert_eq!(b.bytes_per_frame, 23);
        assert!(b.fits);
    }

    #[test]
    fn all_signals_do_not_fit_at_1khz_but_do_at_divider_2() {
        let ids: Vec<SignalId> = SIGNALS.iter().map(|s| s.id).collect();
        let c = ChannelConfig::new(1, &ids).unwrap();
        let b = frame_budget(&c, DEFAULT_BAUD);
        assert!(!b.fits);
        assert!(b.check(&c).unwrap_err().contains("over budget"));
        let c2 = ChannelConfig::new(2, &ids).unwrap();
        assert!(frame_budget(&c2, DEFAULT_BAUD).fits);
        assert!(check_baud(921_601).is_err());
        assert!(ChannelConfig::new(1, &[SignalId(1), SignalId(1)]).is_err());
    }
}
