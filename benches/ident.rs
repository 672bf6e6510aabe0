//! Identification of a thesis-size sweep: 761 frequencies (the elevation's 10–200 Hz in
//! 0.25 Hz steps, table 4.2), the shipped elevation model (four bi-quads) swept on the simulator with its sensor noise on.
//! `identify_auto` chooses the bi-quad count (fits 0…4, two starts each, as `ident` does by
//! default); `identify_fixed_4` is `--biquads 4` (the ladder up to 4, the count fixed).

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::analysis::sweep::SweepPlan;
use gimbal_bench::ident::{FitOptions, identify};
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::sim::generator::SweepLoop;
use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig};
use gimbal_bench::sim::unit::UnitConfig;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let model = AxisModel::default_for(Axis::Elevation);
    let plan = SweepPlan {
        cycles: 10,
        settle_cycles: 6,
        ..SweepPlan::elevation()
    };
    let frf = scenario::run(&ScenarioConfig {
        axis: Axis::Elevation,
        model: model.clone(),
        controller: UnitConfig::thesis_defaults(1).unwrap().elevation_controller,
        scenario: Scenario::Sweep {
            plan,
            sweep_loop: SweepLoop::OpenTorque,
        },
        duration_s: None,
        seed: 1,
    })
    .unwrap()
    .frf
    .unwrap();
    assert_eq!(frf.len(), 761);
    let frf = &frf[..];
    let mut g = c.benchmark_group("ident");
    g.sample_size(10);
    g.bench_function("identify_auto_761", |b| {
        b.iter(|| identify(black_box(frf), &model, &FitOptions::default()).unwrap())
    });
    let fixed = FitOptions {
        biquads: Some(4),
        ..FitOptions::default()
    };
    g.bench_function("identify_fixed_4_761", |b| {
        b.iter(|| identify(black_box(frf), &model, &fixed).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
