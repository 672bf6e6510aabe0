//! Differintegrals of sampled signals against analytic results: D^q t^k, D^q sin t and
//! D^q cos t (Mittag-Leffler forms), the integer cases, the streaming form and the short-memory
//! principle; with the measured order of convergence.

use gimbal_bench::fractional::differint::{
    Definition, GlDifferintegrator, differintegral, gl_weights, memory_samples,
};
use gimbal_bench::fractional::special::{gamma, ln_gamma, mittag_leffler, reciprocal_gamma};
use proptest::prelude::*;

use Definition::{Caputo, GrunwaldLetnikov as Gl, RiemannLiouville as Rl};

/// Samples of f on [0, t_end] with step dt (t_end a multiple of dt).
fn sample(f: impl Fn(f64) -> f64, dt: f64, t_end: f64) -> Vec<f64> {
    let n = (t_end / dt).round() as usize;
    (0..=n).map(|i| f(i as f64 * dt)).collect()
}

/// Exact D^q t^k = Γ(k+1)/Γ(k+1−q) t^(k−q) (RL and, for k ≥ ⌈q⌉, Caputo).
fn power_exact(k: f64, q: f64, t: f64) -> f64 {
    gamma(k + 1.0).unwrap() * reciprocal_gamma(k + 1.0 - q).unwrap() * t.powf(k - q)
}

/// |error| at t = 1 of the differintegral of t^k, for each dt.
fn power_errors(def: Definition, k: f64, q: f64, dts: &[f64]) -> Vec<f64> {
    dts.iter()
        .map(|&dt| {
            let y = differintegral(&sample(|t| t.powf(k), dt, 1.0), dt, q, def, None).unwrap();
            (y.last().unwrap() - power_exact(k, q, 1.0)).abs()
        })
        .collect()
}

/// Observed order of convergence from errors at dt halving each time (last pair).
fn observed_order(errors: &[f64]) -> f64 {
    let n = errors.len();
    (errors[n - 2] / errors[n - 1]).log2()
}

/// The order the module documentation promises for order q.
fn expected_order(def: Definition, q: f64) -> f64 {
    match def {
        Gl => 1.0,
        _ if q < 0.0 => 2.0,
        _ => {
            let r = if q > 1.0 { q - (q.ceil() - 1.0) } else { q };
            2.0 - r
        }
    }
}

const DTS: [f64; 4] = [1.0 / 50.0, 1.0 / 100.0, 1.0 / 200.0, 1.0 / 400.0];

#[test]
fn power_law_converges_at_the_documented_order() {
    let mut report = String::new();
    for def in [Gl, Rl, Caputo] {
        for q in [-1.5f64, -0.5, 0.3, 0.5, 0.8, 1.0, 1.5, 2.5] {
            // The three-point differences are exact up to quadratics, so for q > 1 only powers
            // above ⌈q⌉ exercise the L1 part of the RL/Caputo scheme.
            let ks = if q > 1.0 {
                [q.ceil() + 1.0, q.ceil() + 2.0]
            } else {
                [2.0, 3.0]
            };
            for k in ks {
                let errs = power_errors(def, k, q, &DTS);
                let p = observed_order(&errs);
                let want = expected_order(def, q);
                report.push_str(&format!(
                    "{def} q={q} k={k}: errors {:?} order {p:.3} (expected {want})\n",
                    errs.iter().map(|e| format!("{e:.2e}")).collect::<Vec<_>>()
                ));
                assert!(
                    (p - want).abs() < 0.12,
                    "{def} q={q} k={k}: order {p} vs {want}; errors {errs:?}"
                );
                // The finest error is small against the value too (GL, first order, is the worst).
                let scale = power_exact(k, q, 1.0).abs().max(1.0);
                assert!(
                    errs[3] < 0.01 * scale,
                    "{def} q={q} k={k}: error {}",
                    errs[3]
                );
            }
        }
    }
    println!("{report}");
}

#[test]
fn product_scheme_is_exact_for_linear_signals() {
    // The RL/Caputo schemes differentiate the piecewise-linear interpolant exactly.
    let dt = 0.01;
    let f = sample(|t| 1.0 + 2.0 * t, dt, 2.0);
    for q in [-1.7, -0.5, 0.4, 0.9, 1.0] {
        let rl = differintegral(&f, dt, q, Rl, None).unwrap();
        let cap = differintegral(&f, dt, q, Caputo, None).unwrap();
        for (i, (a, b)) in rl.iter().zip(&cap).enumerate().skip(1) {
            let t = i as f64 * dt;
            let exact_rl = power_exact(0.0, q, t) + 2.0 * power_exact(1.0, q, t);
            let exact_caputo = if q > 0.0 {
                2.0 * power_exact(1.0, q, t)
            } else {
                exact_rl
            };
            assert!(
                (a - exact_rl).abs() <= 1e-11 * (1.0 + exact_rl.abs()),
                "RL q={q} t={t}: {a} vs {exact_rl}"
            );
            assert!(
                (b - exact_caputo).abs() <= 1e-11 * (1.0 + exact_caputo.abs()),
                "Caputo q={q} t={t}: {b} vs {exact_caputo}"
            );
        }
    }
}

/// Max |error| over t ∈ [0.5, 4] of a differintegral of g against `exact`.
fn max_error(
    def: Definition,
    q: f64,
    dt: f64,
    g: fn(f64) -> f64,
    exact: &dyn Fn(f64) -> f64,
) -> f64 {
    let y = differintegral(&sample(g, dt, 4.0), dt, q, def, None).unwrap();
    y.iter()
        .enumerate()
        .filter(|(i, _)| *i as f64 * dt >= 0.5)
        .map(|(i, v)| (v - exact(i as f64 * dt)).abs())
        .fold(0.0, f64::max)
}

/// Definition, order, signal name, signal, exact differintegral.
type Case = (
    Definition,
    f64,
    &'static str,
    fn(f64) -> f64,
    Box<dyn Fn(f64) -> f64>,
);

#[test]
fn sine_and_cosine_match_their_mittag_leffler_forms() {
    // D^q sin t = t^(1−q) E_{2,2−q}(−t²), D^q cos t = t^(−q) E_{2,1−q}(−t²) (RL, from the series);
    // Caputo drops the initial-value terms f^(j)(0) t^(j−q)/Γ(j+1−q), j < ⌈q⌉.
    let sin_rl =
        |q: f64| move |t: f64| t.powf(1.0 - q) * mittag_leffler(2.0, 2.0 - q, -t * t).unwrap();
    let cos_rl = |q: f64| move |t: f64| t.powf(-q) * mittag_leffler(2.0, 1.0 - q, -t * t).unwrap();
    let mut report = String::new();
    let cases: Vec<Case> = vec![
        (Rl, 0.5, "sin", f64::sin, Box::new(sin_rl(0.5))),
        (Caputo, 0.5, "sin", f64::sin, Box::new(sin_rl(0.5))),
        (Rl, -0.5, "sin", f64::sin, Box::new(sin_rl(-0.5))),
        (Rl, 1.5, "sin", f64::sin, Box::new(sin_rl(1.5))),
        (
            Caputo,
            1.5,
            "sin",
            f64::sin,
            Box::new(move |t| sin_rl(1.5)(t) - t.powf(-0.5) * reciprocal_gamma(0.5).unwrap()),
        ),
        (Rl, 0.5, "cos", f64::cos, Box::new(cos_rl(0.5))),
        (
            Caputo,
            0.5,
            "cos",
            f64::cos,
            Box::new(move |t| cos_rl(0.5)(t) - t.powf(-0.5) * reciprocal_gamma(0.5).unwrap()),
        ),
        (Rl, -0.7, "cos", f64::cos, Box::new(cos_rl(-0.7))),
        (Gl, 0.5, "cos", f64::cos, Box::new(cos_rl(0.5))),
        (Gl, -0.5, "sin", f64::sin, Box::new(sin_rl(-0.5))),
    ];
    for (def, q, name, g, exact) in cases {
        let e1 = max_error(def, q, 2e-3, g, &*exact);
        let e2 = max_error(def, q, 1e-3, g, &*exact);
        let p = (e1 / e2).log2();
        let want = expected_order(def, q);
        report.push_str(&format!(
            "{def} D^{q} {name}: max error {e1:.2e} (dt 2e-3), {e2:.2e} (dt 1e-3), order {p:.3}\n"
        ));
        assert!(
            (p - want).abs() < 0.15,
            "{def} D^{q} {name}: order {p} vs {want} ({e1:e}, {e2:e})"
        );
        assert!(e2 < 5e-3, "{def} D^{q} {name}: error {e2}");
    }
    println!("{report}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn gl_of_order_one_is_the_backward_difference(f in prop::collection::vec(-10.0f64..10.0, 1..60), dt in 1e-4f64..1.0) {
        let d = differintegral(&f, dt, 1.0, Gl, None).unwrap();
        for (i, v) in d.iter().enumerate() {
            let prev = if i == 0 { 0.0 } else { f[i - 1] };
            let exact = (f[i] - prev) / dt;
            prop_assert!((v - exact).abs() <= 1e-12 * (1.0 + exact.abs()), "{} vs {}", v, exact);
        }
    }

    #[test]
    fn gl_of_order_minus_one_is_the_rectangle_integrator(f in prop::collection::vec(-10.0f64..10.0, 1..60), dt in 1e-4f64..1.0) {
        let y = differintegral(&f, dt, -1.0, Gl, None).unwrap();
        let mut sum = 0.0;
        for (v, x) in y.iter().zip(&f) {
            sum += x * dt;
            prop_assert!((v - sum).abs() <= 1e-12 * (1.0 + sum.abs()));
        }
    }

    #[test]
    fn order_zero_is_the_identity(f in prop::collection::vec(-10.0f64..10.0, 1..40)) {
        for def in [Gl, Rl, Caputo] {
            let y = differintegral(&f, 0.01, 0.0, def, None).unwrap();
            for (a, b) in y.iter().zip(&f) {
                prop_assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{}: {} vs {}", def, a, b);
            }
        }
    }

    #[test]
    fn streaming_gl_equals_batch(f in prop::collection::vec(-10.0f64..10.0, 1..80), q in -2.0f64..2.0, mem in prop::option::of(1usize..30)) {
        let dt = 1e-2;
        let memory = mem.map(|m| m as f64 * dt);
        let batch = differintegral(&f, dt, q, Gl, memory).unwrap();
        let mut filt = GlDifferintegrator::new(q, dt, memory).unwrap();
        for (x, want) in f.iter().zip(&batch) {
            let got = filt.step(*x);
            prop_assert!((got - want).abs() <= 1e-9 * (1.0 + want.abs()), "{} vs {}", got, want);
        }
    }

    #[test]
    fn memory_is_honored(f in prop::collection::vec(-1.0f64..1.0, 40..80), q in -1.5f64..1.5, m in 2usize..20, def_i in 0usize..3) {
        // With a memory of m samples, sample n depends only on samples n−m … n (one more for
        // the RL/Caputo differences of orders above 1, which look one sample ahead).
        let def = [Gl, Rl, Caputo][def_i];
        let dt = 1e-2;
        let base = differintegral(&f, dt, q, def, Some(m as f64 * dt)).unwrap();
        let mut g = f.clone();
        g[5] += 1.0;
        let pert = differintegral(&g, dt, q, def, Some(m as f64 * dt)).unwrap();
        let reach = if def != Gl && q > 1.0 { 2 } else { 0 };
        for n in (5 + m + 1 + reach)..f.len() {
            prop_assert_eq!(base[n], pert[n], "sample {} changed", n);
        }
        // … and does depend on it just inside the window.
        prop_assert!(base[5 + m] != pert[5 + m] || q == 0.0);
    }
}

#[test]
fn short_memory_error_is_within_podlubnys_bound() {
    // |D^q_0 f(t) − D^q_{t−L} f(t)| ≤ M L^(−q)/|Γ(1−q)| for 0 < q < 1, |f| ≤ M (Podlubny 1999,
    // eq 7.6), here with M = 1.
    let dt = 1e-3;
    let f = sample(|t| (3.0 * t).sin() * (0.5 * t).cos(), dt, 10.0);
    let mut report = String::new();
    for def in [Gl, Rl] {
        for (q, l) in [(0.3, 1.0), (0.5, 0.5), (0.8, 2.0)] {
            let full = differintegral(&f, dt, q, def, None).unwrap();
            let short = differintegral(&f, dt, q, def, Some(l)).unwrap();
            let bound = l.powf(-q) * reciprocal_gamma(1.0 - q).unwrap().abs();
            let worst = full
                .iter()
                .zip(&short)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            report.push_str(&format!(
                "{def} q={q} L={l}: max |full − short| {worst:.3e}, bound {bound:.3e}\n"
            ));
            assert!(worst <= bound, "{def} q={q} L={l}: {worst} > {bound}");
            // Not vacuous: the truncation does change the result by a visible fraction of it.
            assert!(
                worst > 0.01 * bound,
                "{def} q={q} L={l}: {worst} suspiciously small"
            );
        }
    }
    println!("{report}");
}

#[test]
fn memory_is_rounded_to_whole_samples() {
    assert_eq!(memory_samples(Some(0.0104), 1e-3).unwrap(), Some(10));
    assert_eq!(memory_samples(Some(1e-5), 1e-3).unwrap(), Some(1));
    assert_eq!(memory_samples(None, 1e-3).unwrap(), None);
    assert!(
        memory_samples(Some(0.0), 1e-3)
            .unwrap_err()
            .to_string()
            .contains("memory = 0")
    );
}

#[test]
fn gl_weight_partial_sums_match_the_closed_form() {
    // Σ_{k<N} w_k = (−1)^(N−1) C(q−1, N−1) = Γ(N−q)/(Γ(1−q) Γ(N)) → 0 like N^(−q)/Γ(1−q) for
    // q > 0: the GL derivative of a constant decays to zero.
    let n = 200_000usize;
    for q in [0.3, 0.9, 1.7, -0.4] {
        let s: f64 = gl_weights(q, n).iter().sum();
        let (lg_nq, sign_nq) = ln_gamma(n as f64 - q).unwrap();
        let (lg_n, _) = ln_gamma(n as f64).unwrap();
        let exact = sign_nq * (lg_nq - lg_n).exp() * reciprocal_gamma(1.0 - q).unwrap();
        // Rounding: the sum of O(1) terms cancels to 1e-10 for q = 1.7, hence the absolute part.
        assert!(
            (s - exact).abs() <= 1e-9 * exact.abs() + 1e-14,
            "q={q}: {s} vs {exact}"
        );
    }
}
