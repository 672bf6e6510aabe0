//! Speed of the simulated servo unit: one iteration is one simulated second (1000 firmware
//! ticks), so simulated seconds per wall second = 1 / (time per iteration), and criterion's
//! element throughput (ticks/s) divided by 1000 is the real-time factor.
//!
//! - `traverse_cascade`: one traverse axis, speed loop closed with the table 6.1 PI^λ (Muir
//!   N = 5), the default model (4 plant substeps per tick, gyro noise, bias and quantization,
//!   encoder quantization on), a 2 Hz sine speed demand.
//! - `unit_both_axes`: the whole unit (both axes in speed mode) under the table 7.6 base motion.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gimbal_bench::plant::{Axis, AxisModel, BaseMotion};
use gimbal_bench::sim::axis::TrackInput;
use gimbal_bench::sim::generator::Generator;
use gimbal_bench::sim::{AxisServo, LoopSettings, Mode, ServoUnit, UnitConfig};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    g.throughput(Throughput::Elements(1000));

    let cfg = UnitConfig::thesis_defaults(1).unwrap();
    let mut axis = AxisServo::new(
        &AxisModel::default_for(Axis::Traverse),
        cfg.traverse_controller.clone(),
        LoopSettings::default(),
        1,
    )
    .unwrap();
    axis.set_mode(Mode::Speed);
    axis.set_generator(Some(Generator::Sine {
        amplitude: 0.2,
        freq_hz: 2.0,
    }))
    .unwrap();
    g.bench_function("traverse_cascade", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for _ in 0..1000 {
                axis.tick(TrackInput::default(), false);
                acc += axis.signals().gyro_rate;
            }
            black_box(acc)
        })
    });

    let mut unit = ServoUnit::new(cfg).unwrap();
    unit.set_base_motion(&BaseMotion::table_7_6()).unwrap();
    unit.set_mode(Axis::Traverse, Mode::Speed).unwrap();
    unit.set_mode(Axis::Elevation, Mode::Speed).unwrap();
    g.bench_function("unit_both_axes", |b| {
        b.iter(|| {
            for _ in 0..1000 {
                unit.tick();
            }
            black_box(unit.axis(Axis::Traverse).signals().gyro_rate)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
