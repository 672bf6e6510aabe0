//! Link-fault injection on the device side: bit flips, dropped bytes, inserted garbage and
//! stalls applied to what the device sends, so the host's decoder and retry logic can be
//! tested against a bad line (and the simulator can offer `SetLinkFaults`).

use super::message::LinkFaults;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::time::{Duration, Instant};

/// Applies [`LinkFaults`] to outgoing bytes.
pub struct FaultInjector {
    faults: LinkFaults,
    rng: Pcg64,
    stall_until: Option<Instant>,
    /// Bytes flipped, dropped, inserted so far, and chunks discarded by stalls.
    pub counts: FaultCounts,
}

/// What the injector has done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultCounts {
    pub bits_flipped: u64,
    pub bytes_dropped: u64,
    pub bytes_inserted: u64,
    pub chunks_stalled: u64,
}

impl FaultInjector {
    /// An injector that does nothing until configured; `seed` makes runs repeatable.
    pub fn new(seed: u64) -> Self {
        FaultInjector {
            faults: LinkFaults::default(),
            rng: Pcg64::seed_from_u64(seed),
            stall_until: None,
            counts: FaultCounts::default(),
        }
    }

    /// Sets the fault rates; a non-zero `stall_ms` starts one stall now. Rates are clamped
    /// to [0, 1].
    pub fn configure(&mut self, f: LinkFaults) {
        let clamp = |v: f64| {
            if v.is_finite() {
                v.clamp(0.0, 1.0)
            } else {
                0.0
            }
        };
        self.faults = LinkFaults {
            bit_flip_rate: clamp(f.bit_flip_rate),
            drop_rate: clamp(f.drop_rate),
            insert_rate: clamp(f.insert_rate),
            stall_ms: f.stall_ms,
        };
        if f.stall_ms > 0 {
            self.stall_until = Some(Instant::now() + Duration::from_millis(f.stall_ms as u64));
        }
    }

    /// Ends a stall in progress (a `Hello`: a host starting a session gets its answer).
    pub fn end_stall(&mut self) {
        self.stall_until = None;
    }

    /// True when any fault is configured or a stall runs.
    pub fn active(&self) -> bool {
        let f = &self.faults;
        f.bit_flip_rate > 0.0 || f.drop_rate > 0.0 || f.insert_rate > 0.0 || self.stalled()
    }

    fn stalled(&self) -> bool {
        self.stall_until.is_some_and(|t| Instant::now() < t)
    }

    /// Returns what actually goes on the line for `bytes`: `None` while stalled (the
    /// transmitter is silent, the bytes are lost), else the bytes with faults applied.
    pub fn apply(&mut self, bytes: &[u8]) -> Option<Vec<u8>> {
        if self.stalled() {
            self.counts.chunks_stalled += 1;
            return None;
        }
        let f = self.faults;
        if f.bit_flip_rate == 0.0 && f.drop_rate == 0.0 && f.insert_rate == 0.0 {
            return Some(bytes.to_vec());
        }
        let mut out = Vec::with_capacity(bytes.len() + 4);
        for &b in bytes {
            if f.insert_rate > 0.0 && self.rng.random_bool(f.insert_rate) {
                out.push(self.rng.random());
                self.counts.bytes_inserted += 1;
            }
            if f.drop_rate > 0.0 && self.rng.random_bool(f.drop_rate) {
                self.counts.bytes_dropped += 1;
                continue;
            }
            let mut b = b;
            if f.bit_flip_rate > 0.0 {
                for bit in 0..8 {
                    if self.rng.random_bool(f.bit_flip_rate) {
                        b ^= 1 << bit;
                        self.counts.bits_flipped += 1;
                    }
                }
            }
            out.push(b);
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_respected() {
        let mut f = FaultInjector::new(7);
        f.configure(LinkFaults {
            bit_flip_rate: 0.01,
            drop_rate: 0.02,
            insert_rate: 0.0,
            stall_ms: 0,
        });
        let data = vec![0x55u8; 100_000];
        let out = f.apply(&data).unwrap();
        // Binomial: 2000 ± 44 dropped, 8000 ± 89 bits flipped (of the bytes kept).
        let dropped = f.counts.bytes_dropped as f64;
        assert!((dropped - 2000.0).abs() < 250.0, "{dropped}");
        assert_eq!(out.len() as u64, 100_000 - f.counts.bytes_dropped);
        let flipped = f.counts.bits_flipped as f64;
        assert!(
            (flipped - 0.01 * 8.0 * out.len() as f64).abs() < 450.0,
            "{flipped}"
        );
        f.configure(LinkFaults {
            stall_ms: 200,
            ..Default::default()
        });
        assert!(f.active());
        assert!(f.apply(&data).is_none());
    }
}
