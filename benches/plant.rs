//! Speed of one axis plant with sensors and noise on: one iteration is one simulated second
//! (1000 firmware ticks), so simulated seconds per wall second = 1 / (time per iteration).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gimbal_bench::plant::{Axis, AxisModel, AxisPlant, BaseMotion, PlantConfig, Sine};
use std::hint::black_box;

fn one_second(p: &mut AxisPlant) -> f64 {
    let mut acc = 0.0;
    for k in 0..1000 {
        p.step(black_box(0.3 * (k as f64 * 0.05).sin()));
        acc += p.gyro_rate_rad_s() + p.encoder_angle_rad();
    }
    acc
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant");
    g.throughput(Throughput::Elements(1000));
    for (name, substeps) in [
        ("elevation_sensors_4sub_default", 4),
        ("elevation_sensors_8sub", 8),
    ] {
        let model = AxisModel::default_for(Axis::Elevation);
        let mut p = AxisPlant::new(
            &model,
            PlantConfig {
                substeps,
                ..PlantConfig::default()
            },
        )
        .unwrap();
        g.bench_function(name, |b| b.iter(|| one_second(&mut p)));
    }
    let mut model = AxisModel::default_for(Axis::Elevation);
    model.friction.enabled = true;
    model.backlash.enabled = true;
    let mut p = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    p.set_base_motion(&BaseMotion::table_7_6()).unwrap();
    p.set_torque_disturbance(&[Sine::new(20.0, 0.1), Sine::new(40.0, 0.1)])
        .unwrap();
    g.bench_function("elevation_everything_on_4sub", |b| {
        b.iter(|| one_second(&mut p))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
