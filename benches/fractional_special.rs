//! Speed of the special functions and differintegrals: one Mittag-Leffler evaluation (real and
//! complex), one step of the streaming GL differintegrator at 1 kHz with a 1 s memory (the
//! servo loop's budget is 1 ms), and batch differintegrals of 10 000 samples.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::fractional::differint::{Definition, GlDifferintegrator, differintegral};
use gimbal_bench::fractional::special::{gamma, mittag_leffler, mittag_leffler_complex};
use num_complex::Complex64;

fn bench(c: &mut Criterion) {
    c.bench_function("gamma", |b| b.iter(|| gamma(black_box(3.7))));
    c.bench_function("mittag_leffler real E_{0.8,1.2}(-2.5)", |b| {
        b.iter(|| mittag_leffler(black_box(0.8), black_box(1.2), black_box(-2.5)))
    });
    c.bench_function("mittag_leffler complex E_{0.8,1.2}(1+1j)", |b| {
        b.iter(|| {
            mittag_leffler_complex(
                black_box(0.8),
                black_box(1.2),
                black_box(Complex64::new(1.0, 1.0)),
            )
        })
    });
    let mut gl = GlDifferintegrator::new(-0.9, 1e-3, Some(1.0)).expect("valid");
    for i in 0..2000 {
        gl.step((i as f64 * 1e-3).sin());
    }
    c.bench_function("GL step, q=-0.9, 1000-sample memory", |b| {
        b.iter(|| gl.step(black_box(0.5)))
    });
    let signal: Vec<f64> = (0..10_000).map(|i| (i as f64 * 1e-3).sin()).collect();
    for def in [Definition::GrunwaldLetnikov, Definition::Caputo] {
        c.bench_function(&format!("{def} batch, 10k samples, 1 s memory"), |b| {
            b.iter(|| differintegral(black_box(&signal), 1e-3, 0.5, def, Some(1.0)))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
