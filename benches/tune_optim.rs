//! Criterion bench: one run of each tuning optimizer (`tune::optim::minimize`) at the thesis's
//! run size, 5000 evaluations, on 4-D Rastrigin. The objective costs nanoseconds, so the figures
//! are the optimizers' own overhead (plus rayon's batch dispatch) per run.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::tune::optim::{Bounds, Optimizer, Options, minimize};

fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|&v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos())
            .sum::<f64>()
}

fn bench(c: &mut Criterion) {
    let Ok(bounds) = Bounds::new(vec![-5.12; 4], vec![5.12; 4]) else {
        return;
    };
    let options = Options {
        budget: 5000,
        seed: 1,
    };
    for opt in Optimizer::ALL {
        c.bench_function(&format!("tune_optim/{opt}/rastrigin4/5000"), |b| {
            b.iter(|| black_box(minimize(opt, &rastrigin, &bounds, black_box(&options), &())))
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
