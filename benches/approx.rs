//! Cost of building each approximation of s^α at N = 5 (α = −0.9, T = 1 ms, default band),
//! zpk and second-order sections included.

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::fractional::approx::{ApproxSpec, Method, Rule, realize};

fn build(c: &mut Criterion) {
    let mut g = c.benchmark_group("approx_n5");
    let mut cases: Vec<(String, ApproxSpec)> = Vec::new();
    for m in [
        Method::Oustaloup,
        Method::RefinedOustaloup,
        Method::Muir,
        Method::Matsuda,
    ] {
        cases.push((m.name().to_string(), ApproxSpec::new(m, -0.9, 5)));
    }
    for m in [Method::Cfe, Method::Pse] {
        for r in Rule::ALL {
            let mut s = ApproxSpec::new(m, -0.9, 5);
            s.rule = Some(r);
            cases.push((format!("{}-{}", m.name(), r.name()), s));
        }
    }
    // Carlson reaches only ±1/q; N = 3 is its degree-13 iterate for q = 2.
    cases.push((
        "carlson-q2-n3".into(),
        ApproxSpec::new(Method::Carlson, -0.5, 3),
    ));
    for (name, spec) in cases {
        g.bench_function(name, |b| {
            b.iter(|| realize(std::hint::black_box(&spec), Some(1e-3)))
        });
    }
    g.finish();
}

criterion_group!(benches, build);
criterion_main!(benches);
