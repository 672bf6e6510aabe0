//! Per-frame plot preparation of the live console: 8 signals at 1 kHz, a 10-minute window
//! (600,000 frames per signal) decimated into a 1600-pixel-wide plot. Target ≤ 4 ms per frame.

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::store::{Columns, TelemetryStore, decimate::decimate_into};
use std::hint::black_box;

const SIGNALS: u8 = 8;
const FRAMES: u64 = 600_000;
const WIDTH_PX: usize = 1600;

fn full_store() -> TelemetryStore {
    let mut s = TelemetryStore::default();
    let mut x = 0x2545_f491_4f6c_dd1du64;
    for n in 0..FRAMES {
        let t = n as f64 * 1e-3;
        s.push_frame(
            t,
            (0..SIGNALS).map(|k| {
                // A sine per signal plus xorshift noise, so no column is flat.
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let noise = (x >> 40) as f64 / (1u64 << 24) as f64 - 0.5;
                (k, (t * (1.0 + k as f64)).sin() + 0.01 * noise)
            }),
        )
        .expect("increasing times");
    }
    s
}

fn bench(c: &mut Criterion) {
    let store = full_store();
    let (t0, t1) = (
        store.oldest_time().unwrap_or(0.0),
        store.newest_time().unwrap_or(0.0),
    );
    let mut outs: Vec<Vec<[f64; 2]>> = vec![Vec::with_capacity(2 * WIDTH_PX); SIGNALS as usize];
    c.bench_function("plot_prep 8 signals, 10 min window, 1600 px", |b| {
        b.iter(|| {
            let cols = Columns::new(&store, black_box(t0), black_box(t1), WIDTH_PX);
            for (k, out) in outs.iter_mut().enumerate() {
                decimate_into(&store, k as u8, &cols, out);
            }
            black_box(outs.iter().map(Vec::len).sum::<usize>())
        })
    });
    c.bench_function("ingest one 8-signal frame", |b| {
        let mut s = TelemetryStore::default();
        let mut n = 0u64;
        b.iter(|| {
            n += 1;
            s.push_frame(
                n as f64 * 1e-3,
                (0..SIGNALS).map(|k| (k, n as f64 * k as f64)),
            )
            .ok();
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
