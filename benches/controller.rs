//! Criterion bench: one sample of the PI^λD^μ runtime (`control::Fopid::update`), PI^λ with
//! N = 5 for every approximation method this build realizes, plus the integer PI and a
//! PI^λD^μ for scale. Figures are ns per sample.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::control::{Fopid, FopidParams, OutputLimits};
use gimbal_bench::fractional::approx::Method;

const TS: f64 = 1e-3;

fn run(c: &mut Criterion, name: &str, p: FopidParams) {
    let p_err = p.clone();
    let Ok(mut f) = Fopid::new(p, TS) else {
        if let Err(e) = Fopid::new(p_err, TS) {
            eprintln!("{name}: not realized in this build ({e}), skipped");
        }
        return;
    };
    let mut k = 0u32;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            // A bounded, varying error so the state stays in a realistic range.
            let e = if k & 64 == 0 { 0.01 } else { -0.01 };
            black_box(f.update(black_box(e)))
        })
    });
}

fn bench(c: &mut Criterion) {
    for m in Method::ALL {
        let mut p = FopidParams::pi_lambda(0.6395, 19.6296, -0.9799);
        p.integral.method = m;
        p.integral.order = 5;
        if m == Method::Carlson {
            // Carlson reaches only s^(±1/q); two iterations give degree 4.
            p.lambda = -0.5;
            p.integral.order = 2;
        }
        p.limits = Some(OutputLimits::symmetric(10.0));
        run(c, &format!("fopid_sample/pi_lambda/{m}/N5"), p);
    }
    let mut pi = FopidParams::pi(0.6562, 19.998);
    pi.limits = Some(OutputLimits::symmetric(10.0));
    run(c, "fopid_sample/pi/exact", pi);
    let mut d = FopidParams::pi_lambda_d_mu(0.6, 15.0, -0.9, 0.01, 0.6);
    d.derivative_filter = 2e-3;
    d.limits = Some(OutputLimits::symmetric(10.0));
    run(c, "fopid_sample/pi_lambda_d_mu/muir/N5", d);
}

criterion_group!(benches, bench);
criterion_main!(benches);
