//! Speed of the simulated servo unit: one iteration is one simulated second (1000 firmware
//! ticks). Each case runs twice:
//! - `sim/…` on criterion's wall clock: throughput in ticks/s; divided by 1000 it is the
//!   real-time factor;
//! - `sim_cpu/…` on the benchmark thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), which a loaded
//!   shared machine does not inflate; its "throughput" line is the real-time factor directly.
//!
//! Cases:
//! - `traverse_cascade`: one traverse axis, speed loop closed with the table 6.1 PI^λ (Muir
//!   N = 5), the default model (4 plant substeps per tick, gyro noise, bias and quantization,
//!   encoder quantization on), a 2 Hz sine speed demand.
//! - `unit_both_axes`: the whole unit (both axes in speed mode) under the table 7.6 base motion.

use std::hint::black_box;

use criterion::measurement::{Measurement, ValueFormatter};

#[path = "support/cpu.rs"]
mod cpu;
use cpu::CpuTime;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use gimbal_bench::plant::{Axis, AxisModel, BaseMotion};
use gimbal_bench::sim::axis::TrackInput;
use gimbal_bench::sim::generator::Generator;
use gimbal_bench::sim::{AxisServo, LoopSettings, Mode, ServoUnit, UnitConfig};

/// Prints CPU time in µs, and a throughput of `Elements(1000)` (ticks of one simulated
/// second) as the real-time factor.
struct CpuFormatter;

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, _typical_ns: f64, values: &mut [f64]) -> &'static str {
        values.iter_mut().for_each(|v| *v *= 1e-3);
        "µs CPU"
    }

    fn scale_throughputs(&self, _typical: f64, t: &Throughput, values: &mut [f64]) -> &'static str {
        let elems = match *t {
            Throughput::Elements(e) | Throughput::ElementsAndBytes { elements: e, .. } => e as f64,
            _ => 1000.0,
        };
        // ticks per CPU second / 1000 ticks per simulated second.
        values
            .iter_mut()
            .for_each(|v| *v = elems * 1e9 / *v / 1000.0);
        "x real time (CPU)"
    }

    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

fn traverse_axis() -> AxisServo {
    let cfg = UnitConfig::thesis_defaults(1).unwrap();
    let mut axis = AxisServo::new(
        &AxisModel::default_for(Axis::Traverse),
        cfg.traverse_controller,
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
    axis
}

fn whole_unit() -> ServoUnit {
    let mut unit = ServoUnit::new(UnitConfig::thesis_defaults(1).unwrap()).unwrap();
    unit.set_base_motion(&BaseMotion::table_7_6()).unwrap();
    unit.set_mode(Axis::Traverse, Mode::Speed).unwrap();
    unit.set_mode(Axis::Elevation, Mode::Speed).unwrap();
    unit
}

fn cases<M: Measurement>(g: &mut BenchmarkGroup<'_, M>) {
    g.throughput(Throughput::Elements(1000));
    let mut axis = traverse_axis();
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
    let mut unit = whole_unit();
    g.bench_function("unit_both_axes", |b| {
        b.iter(|| {
            for _ in 0..1000 {
                unit.tick();
            }
            black_box(unit.axis(Axis::Traverse).signals().gyro_rate)
        })
    });
}

fn wall(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    cases(&mut g);
    g.finish();
}

fn cpu(c: &mut Criterion<CpuTime>) {
    let mut g = c.benchmark_group("sim_cpu");
    cases(&mut g);
    g.finish();
}

criterion_group!(benches, wall);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(CpuTime { formatter: &CpuFormatter });
    targets = cpu
}
criterion_main!(benches, cpu_benches);
