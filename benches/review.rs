//! Review of recorded sessions (`review::load`): synthetic sessions of 10 minutes and 1 hour
//! at 1 kHz (the simulated servo unit run as fast as it goes into a session writer, the
//! console's 15-signal test channel, a traverse speed step every 10 s) are recorded into a
//! temporary folder first; then
//! - `review/open_10min` (criterion): the whole 10-minute session opened;
//! - the 1-hour open, timed once by hand (criterion's ten samples would take minutes), with
//!   the bytes the review holds (`Review::memory_bytes`) and the peak RSS of the open
//!   (`VmHWM` of /proc/self/status, reset before it through /proc/self/clear_refs);
//! - `review/overview_*` (criterion): the min/max overview of every signal over the whole
//!   recording for 1500 px columns.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::link::ChannelConfig;

#[path = "support/synth_session.rs"]
mod synth_session;

/// The console's default test channel (src/gui/app.rs `default_channel`): seven signals per
/// axis and the sweep frequency.
fn console_channel() -> ChannelConfig {
    use gimbal_bench::link::{Axis, AxisSignal, GlobalSignal, SignalId};
    let mut v = Vec::new();
    for axis in Axis::ALL {
        for k in [
            AxisSignal::SpeedDemand,
            AxisSignal::GyroRate,
            AxisSignal::SpeedError,
            AxisSignal::TorqueCommand,
            AxisSignal::TorqueFeedback,
            AxisSignal::EncoderPosition,
            AxisSignal::PositionDemand,
        ] {
            v.push(SignalId::axis(axis, k));
        }
    }
    v.push(SignalId::global(GlobalSignal::SweepFrequency));
    ChannelConfig::new(1, &v).unwrap()
}

/// Peak resident set of this process, bytes (`VmHWM`).
fn peak_rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Resets the peak RSS to the current RSS (Linux ≥ 4.0).
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn benches(c: &mut Criterion) {
    let tmp = tempfile::tempdir().unwrap();
    let ch = console_channel();
    let mut made = Vec::new();
    for (name, seconds) in [("ten_minutes", 600u64), ("one_hour", 3600)] {
        let dir = tmp.path().join(name);
        let t = Instant::now();
        let frames = synth_session::record(&dir, seconds, &ch, 10);
        let bytes = std::fs::metadata(dir.join("telemetry.bin")).unwrap().len();
        println!(
            "recorded {name}: {frames} frames, telemetry.bin {:.1} MB, in {:.1} s",
            bytes as f64 / 1e6,
            t.elapsed().as_secs_f64()
        );
        made.push(dir);
    }
    let (ten, hour) = (&made[0], &made[1]);

    // The hour, once, with its memory.
    let reset = reset_peak_rss();
    let rss0 = peak_rss().unwrap_or(0);
    let t = Instant::now();
    let r = gimbal_bench::review::load(hour).unwrap();
    let open_s = t.elapsed().as_secs_f64();
    let peak = peak_rss().unwrap_or(0);
    println!(
        "open one_hour: {open_s:.2} s, {} frames, {} steps, review holds {:.1} MB, peak RSS {:.1} MB \
         ({:.1} MB before the open{})",
        r.store.len(),
        r.steps.len(),
        r.memory_bytes() as f64 / 1e6,
        peak as f64 / 1e6,
        rss0 as f64 / 1e6,
        if reset {
            ""
        } else {
            "; peak not reset: includes the recording"
        }
    );
    let t = Instant::now();
    let ov = r.overview(1500);
    println!(
        "overview one_hour (1500 px, {} signals): {:.2} ms",
        ov.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    let mut g = c.benchmark_group("review");
    g.sample_size(10);
    g.bench_function("overview_1h_1500px", |b| {
        b.iter(|| black_box(r.overview(1500)))
    });
    drop(r);

    reset_peak_rss();
    let t = Instant::now();
    let r10 = gimbal_bench::review::load(ten).unwrap();
    println!(
        "open ten_minutes (first): {:.2} s, {} frames, {} steps, review holds {:.1} MB, peak RSS {:.1} MB",
        t.elapsed().as_secs_f64(),
        r10.store.len(),
        r10.steps.len(),
        r10.memory_bytes() as f64 / 1e6,
        peak_rss().unwrap_or(0) as f64 / 1e6
    );
    g.bench_function("overview_10min_1500px", |b| {
        b.iter(|| black_box(r10.overview(1500)))
    });
    drop(r10);
    g.bench_function("open_10min", |b| {
        b.iter(|| black_box(gimbal_bench::review::load(ten).unwrap().store.len()))
    });
    g.finish();
}

criterion_group!(review, benches);
criterion_main!(review);
