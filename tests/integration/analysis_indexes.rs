//! Performance indexes (eq 5.6–5.12) against analytic integrals.

use gimbal_bench::analysis::indexes::{
    PerformanceIndex, performance_indexes, performance_indexes_uniform,
};
use num_complex::Complex64;
use std::f64::consts::FRAC_PI_2;

/// ∫_a^∞ t e^{ct} dt for Re c < 0: −e^{ca} (a/c − 1/c²).
fn tail_t_exp(c: Complex64, a: f64) -> Complex64 {
    -(c * a).exp() * (a / c - 1.0 / (c * c))
}

#[test]
fn decaying_exponential_gives_the_textbook_values() {
    // e = e^{-t} on [0, 30]: IAE 1, ISE 1/2, ITAE 1, ITSE 1/4, ISE+ė² 1, IAE+|ė| 2.
    let ts = 1e-3;
    let e: Vec<f64> = (0..=30_000).map(|k| (-(k as f64) * ts).exp()).collect();
    let p = performance_indexes_uniform(ts, &e).unwrap();
    let cases = [
        (p.iae, 1.0, "IAE"),
        (p.ise, 0.5, "ISE"),
        (p.itae, 1.0, "ITAE"),
        (p.itse, 0.25, "ITSE"),
        (p.ise_derivative, 1.0, "ISE+ė²"),
        (p.iae_derivative, 2.0, "IAE+|ė|"),
        // Never crosses zero: eq 5.12 falls back to the whole record.
        (p.itse_first_crossing, 0.25, "ITSE from crossing"),
    ];
    for (got, want, name) in cases {
        eprintln!("{name}: {got:.9} (exact {want}), error {:.1e}", got - want);
        assert!((got - want).abs() < 1e-6, "{name}: {got} vs {want}");
    }
    assert!(p.first_crossing_s.is_none());
}

#[test]
fn itse_from_the_first_crossing_of_a_damped_cosine() {
    // e = e^{-t} cos t crosses zero first at π/2.
    // t e² = t e^{-2t} (1 + cos 2t)/2, so ∫_a^∞ = ½ Re[T(-2, a) + T(-2 + 2i, a)].
    let ts = 1e-3;
    let t: Vec<f64> = (0..=30_000).map(|k| k as f64 * ts).collect();
    let e: Vec<f64> = t.iter().map(|&x| (-x).exp() * x.cos()).collect();
    let p = performance_indexes(&t, &e).unwrap();
    let c1 = Complex64::new(-2.0, 0.0);
    let c2 = Complex64::new(-2.0, 2.0);
    let from = |a: f64| 0.5 * (tail_t_exp(c1, a) + tail_t_exp(c2, a)).re;
    let t0 = p.first_crossing_s.unwrap();
    eprintln!(
        "crossing {t0:.9} (π/2 = {FRAC_PI_2:.9}); ITSE_fc {:.10} (exact {:.10}); ITSE {:.10} (exact {:.10})",
        p.itse_first_crossing,
        from(FRAC_PI_2),
        p.itse,
        from(0.0)
    );
    assert!((t0 - FRAC_PI_2).abs() < 1e-6);
    assert!((p.itse_first_crossing - from(FRAC_PI_2)).abs() < 1e-9);
    // The trapezoid's error is −h²/12 · f'(0) (Euler–Maclaurin, f' vanishing at the end): check
    // the integrals to that prediction. For ITSE f'(0) = 1; for ISE f = e^{-2t}cos²t, f'(0) = −2.
    let trap = |f_prime_0: f64| -ts * ts / 12.0 * f_prime_0;
    assert!(
        (p.itse - (from(0.0) + trap(1.0))).abs() < 1e-10,
        "{}",
        p.itse
    );
    // ISE: ∫_0^∞ e^{-2t}(1 + cos 2t)/2 dt = ½ (1/2 + Re 1/(2 - 2i)) = 3/8.
    assert!((p.ise - (0.375 + trap(-2.0))).abs() < 1e-10, "{}", p.ise);
    assert_eq!(
        PerformanceIndex::ItseFirstCrossing
            .evaluate(&t, &e)
            .unwrap(),
        p.itse_first_crossing
    );
}

#[test]
fn non_uniform_grid_agrees_with_uniform() {
    // A graded grid (fine at the start where e changes fastest) with non-uniform steps.
    let t: Vec<f64> = (0..=2000)
        .map(|k| 2.0 * (k as f64 / 2000.0).powi(2))
        .collect();
    let e: Vec<f64> = t.iter().map(|&x| (-3.0 * x).exp()).collect();
    let p = performance_indexes(&t, &e).unwrap();
    // ∫_0^2 e^{-3t} dt = (1 - e^{-6}) / 3; ∫_0^2 t e^{-6t} dt = (1 - 13 e^{-12}) / 36.
    let iae = (1.0 - (-6.0f64).exp()) / 3.0;
    let itse = (1.0 - 13.0 * (-12.0f64).exp()) / 36.0;
    assert!((p.iae - iae).abs() < 1e-5, "{} vs {iae}", p.iae);
    assert!((p.itse - itse).abs() < 1e-5, "{} vs {itse}", p.itse);
}

#[test]
fn labels_and_equations_follow_the_thesis() {
    let eqs: Vec<&str> = PerformanceIndex::ALL.iter().map(|i| i.equation()).collect();
    assert_eq!(eqs, ["5.6", "5.7", "5.8", "5.9", "5.10", "5.11", "5.12"]);
    assert_eq!(PerformanceIndex::Itse.label(), "ITSE");
    assert!(performance_indexes(&[0.0, 1.0], &[1.0]).is_err());
    assert!(performance_indexes(&[0.0, 0.0], &[1.0, 1.0]).is_err());
}
