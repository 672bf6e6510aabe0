//! Benchmarks of the analysis library on records of realistic size: the FRF of a full traverse
//! sweep (table 4.1, ~370 k samples), the seven performance indexes of a 2 s speed-step error
//! (one optimiser cost evaluation), step metrics, and a 60 s stabilization-accuracy record.

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::analysis::{
    SweepPlan, estimate_frf, performance_indexes_uniform, stabilization_accuracy, step_metrics,
};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let ts = 1e-3;
    let schedule = SweepPlan::traverse().schedule(ts).unwrap();
    let u: Vec<f64> = schedule.generator().map(|s| s.value).collect();
    // Output: the input delayed by 6 samples and scaled (the estimator's cost does not depend on
    // the system).
    let y: Vec<f64> = (0..u.len())
        .map(|k| if k >= 6 { 0.3 * u[k - 6] } else { 0.0 })
        .collect();
    c.bench_function("frf_traverse_sweep_781_steps", |b| {
        b.iter(|| estimate_frf(black_box(&schedule), black_box(&u), black_box(&y)).unwrap())
    });

    let e: Vec<f64> = (0..2000)
        .map(|k| {
            let t = k as f64 * ts;
            (-8.0 * t).exp() * (40.0 * t).cos()
        })
        .collect();
    c.bench_function("performance_indexes_2000_samples", |b| {
        b.iter(|| performance_indexes_uniform(black_box(ts), black_box(&e)).unwrap())
    });

    let t: Vec<f64> = (0..2000).map(|k| k as f64 * ts).collect();
    let step: Vec<f64> = e.iter().map(|v| 1.0 - v).collect();
    c.bench_function("step_metrics_2000_samples", |b| {
        b.iter(|| step_metrics(black_box(&t), black_box(&step), 1.0, 0.0).unwrap())
    });

    let rate: Vec<f64> = (0..60_000)
        .map(|k| 0.157 * (std::f64::consts::TAU * 0.4 * k as f64 * ts).cos())
        .collect();
    c.bench_function("stabilization_accuracy_60s", |b| {
        b.iter(|| stabilization_accuracy(black_box(ts), black_box(&rate)).unwrap())
    });
}

criterion_group!(analysis, benches);
criterion_main!(analysis);
