//! Speed of tuning (docs/tuning.md, "Speed"): one cost evaluation of the traverse step
//! scenario (1.6 s simulated) on the linear loop and on the full simulator, the parts of a
//! candidate's score (realizing the controller, the grid margins, the stability test), one
//! whole penalized objective, and one thesis-size run (5000 evaluations) per optimizer.

use std::hint::black_box;

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};

#[path = "support/cpu.rs"]
mod cpu;
use cpu::CpuTime;
use gimbal_bench::analysis::PerformanceIndex;
use gimbal_bench::analysis::signal::uniform_times;
use gimbal_bench::control::FopidParams;
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::sim::axis::TS;
use gimbal_bench::tune::margins::PlantGrid;
use gimbal_bench::tune::optim::Optimizer;
use gimbal_bench::tune::run::{TuneOptions, tune};
use gimbal_bench::tune::{Constraints, Evaluator, LinearLoop, Problem, TuneScenario, full_run};

/// CPU time per iteration in µs.
struct MicrosCpu;

impl ValueFormatter for MicrosCpu {
    fn scale_values(&self, _typical_ns: f64, values: &mut [f64]) -> &'static str {
        values.iter_mut().for_each(|v| *v *= 1e-3);
        "µs CPU"
    }
    fn scale_throughputs(&self, _t: f64, _th: &Throughput, _v: &mut [f64]) -> &'static str {
        "per CPU second"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

/// The single-threaded cases: one evaluation and its parts.
fn evaluations<M: Measurement>(g: &mut BenchmarkGroup<'_, M>) {
    let model = AxisModel::default_for(Axis::Traverse);
    let linear = model.linear().without_sensor_errors();
    let p = FopidParams::pi_lambda(0.6395, 19.6296, -0.9799);
    let s = TuneScenario::step_default();
    let lin = LinearLoop::new(&linear, None, None, None, s.max_excursion_rad()).unwrap();
    let demand = lin.limited_demand(&s.linear_demand().unwrap()).unwrap();
    let k0 = s.first_scored();
    let t = uniform_times(TS, demand.len() - k0);
    let mut e = Vec::new();
    g.bench_function("linear_step_cost", |b| {
        let proto = lin.controller(&p).unwrap();
        b.iter(|| {
            let mut ctl = proto.clone();
            lin.run(&mut ctl, &demand, &mut e);
            black_box(PerformanceIndex::Itse.evaluate(&t, &e[k0..]).unwrap())
        })
    });
    g.bench_function("full_step_cost", |b| {
        b.iter(|| {
            let r = full_run(Axis::Traverse, &model, &p, &s, 1).unwrap();
            black_box(PerformanceIndex::Itse.evaluate(&t, &r.error[k0..]).unwrap())
        })
    });
    // The controller's share of the linear loop: its 1600 updates alone.
    g.bench_function("controller_1600_updates", |b| {
        let proto = lin.controller(&p).unwrap();
        b.iter(|| {
            let mut ctl = proto.clone();
            let mut acc = 0.0;
            for (k, d) in demand.iter().enumerate() {
                acc += ctl.update_with_saturation(d - 1e-4 * k as f64, false);
            }
            black_box(acc)
        })
    });
    g.bench_function("realize_controller", |b| {
        b.iter(|| black_box(lin.controller(&p).unwrap()))
    });
    let grid = PlantGrid::new(&model).unwrap();
    let ctl = lin.controller(&p).unwrap();
    g.bench_function("grid_margins", |b| {
        b.iter(|| black_box(grid.margins(&ctl, Some(100.0))))
    });
    for (name, constraints) in [
        ("objective_constrained", Constraints::default()),
        ("objective_unconstrained", Constraints::none()),
    ] {
        let mut problem = Problem::thesis(Axis::Traverse);
        problem.constraints = constraints;
        let ev = Evaluator::new(&problem).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| black_box(ev.objective(&[0.6395, 19.6296, -0.9799])))
        });
    }
}

/// Whole runs (multi-threaded: wall clock).
fn runs(c: &mut Criterion) {
    let mut g = c.benchmark_group("tune_run");
    g.sample_size(10);
    for opt in Optimizer::ALL {
        let problem = Problem::thesis(Axis::Traverse);
        g.bench_function(format!("run_5000_{}", opt.name()), |b| {
            b.iter(|| {
                black_box(
                    tune(
                        &problem,
                        &TuneOptions {
                            optimizer: opt,
                            budget: 5000,
                            seed: 1,
                        },
                        &(),
                    )
                    .unwrap(),
                )
            })
        });
    }
    g.finish();
}

fn wall(c: &mut Criterion) {
    let mut g = c.benchmark_group("tune");
    evaluations(&mut g);
    g.finish();
}

fn cpu_time(c: &mut Criterion<CpuTime>) {
    let mut g = c.benchmark_group("tune_cpu");
    evaluations(&mut g);
    g.finish();
}

criterion_group!(benches, wall, runs);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(CpuTime { formatter: &MicrosCpu });
    targets = cpu_time
}
criterion_main!(benches, cpu_benches);
