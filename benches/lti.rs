//! Speed of the LTI analyses the tuner calls in loops: exact-model margins of a gimbal speed
//! loop (FOPID × plant × delay), the zpk feedback connection, and a step response.

use std::f64::consts::PI;

use criterion::{Criterion, criterion_group, criterion_main};
use gimbal_bench::lti::{
    Complex64, Domain, FeedbackSign, FrequencyModel, GridOptions, Zpk, feedback, series,
    stability_margins, step_response,
};

/// Traverse-axis plant from the domain brief's initial bi-quads: 1/(J s) · Π G_biquad.
fn plant() -> Zpk {
    let pairs = [(26.0, 32.0), (112.0, 115.0), (122.0, 125.0), (160.0, 195.0)];
    let mut g = Zpk::new(
        vec![],
        vec![Complex64::new(0.0, 0.0)],
        1.0 / 0.0567,
        Domain::Continuous,
    )
    .unwrap();
    for (fz, fp) in pairs {
        let (wz, wp) = (2.0 * PI * fz, 2.0 * PI * fp);
        let pair = |w: f64, z: f64| {
            let im = w * (1.0 - z * z).sqrt();
            vec![Complex64::new(-z * w, im), Complex64::new(-z * w, -im)]
        };
        let b = Zpk::new(
            pair(wz, 0.05),
            pair(wp, 0.1),
            wp * wp / (wz * wz),
            Domain::Continuous,
        )
        .unwrap();
        g = series(&g, &b).unwrap();
    }
    g
}

fn benches(c: &mut Criterion) {
    let g = plant();
    let loop_exact = FrequencyModel::fopid_tuning(0.6395, 19.6296, -0.9799, 0.0, 1.0)
        .unwrap()
        .times(FrequencyModel::from(g.clone()))
        .times(FrequencyModel::delay(6.402e-3).unwrap());
    c.bench_function("freq_response exact FOPID gimbal loop (1 point)", |b| {
        b.iter(|| loop_exact.eval(std::hint::black_box(150.0)))
    });
    let opts = GridOptions::default();
    c.bench_function(
        "stability_margins exact FOPID gimbal loop (3201 pts)",
        |b| b.iter(|| stability_margins(&loop_exact, &opts).unwrap()),
    );
    let pi = Zpk::new(
        vec![Complex64::new(-30.0, 0.0)],
        vec![Complex64::new(0.0, 0.0)],
        0.65,
        Domain::Continuous,
    )
    .unwrap();
    c.bench_function("feedback 9th-order plant with PI", |b| {
        b.iter(|| feedback(&g, &pi, FeedbackSign::Negative).unwrap())
    });
    let t = feedback(&g, &pi, FeedbackSign::Negative).unwrap();
    c.bench_function("step_response 10th order, 1000 samples", |b| {
        b.iter(|| step_response(&t, 0.999, 1e-3).unwrap())
    });
}

criterion_group!(group, benches);
criterion_main!(group);
