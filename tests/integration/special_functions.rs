//! Gamma, Beta and Mittag-Leffler against closed forms and functional identities, with the
//! measured relative errors printed (`cargo test --test integration special_functions:: -- --nocapture`).

use std::f64::consts::PI;

use gimbal_bench::fractional::special::{
    beta, gamma, ln_gamma, mittag_leffler, mittag_leffler_complex, reciprocal_gamma,
};
use num_complex::Complex64;
use proptest::prelude::*;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

fn crel(a: Complex64, b: Complex64) -> f64 {
    (a - b).norm() / b.norm().max(f64::MIN_POSITIVE)
}

/// erfcx(x) = e^(x²) erfc(x) for x ≥ 0: libm's erfc with x² split exactly (fma) below 6, the
/// Laplace continued fraction erfcx(x) = 1/√π · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + …))))
/// from 6 on (where erfc alone would underflow at 26.5).
fn erfcx(x: f64) -> f64 {
    if x < 6.0 {
        let hi = x * x;
        let lo = x.mul_add(x, -hi);
        libm::erfc(x) * hi.exp() * lo.exp()
    } else {
        let mut t = x;
        for n in (1..=200).rev() {
            t = x + (n as f64 / 2.0) / t;
        }
        1.0 / (PI.sqrt() * t)
    }
}

#[test]
fn erfcx_reference_agrees_with_itself_across_the_switch() {
    // Both branches evaluated on [4, 10]: the continued fraction is the one used from 6 on.
    for i in 0..=60 {
        let x = 4.0 + i as f64 * 0.1;
        let hi = x * x;
        let lo = x.mul_add(x, -hi);
        let by_erfc = libm::erfc(x) * hi.exp() * lo.exp();
        let mut t = x;
        for n in (1..=200).rev() {
            t = x + (n as f64 / 2.0) / t;
        }
        let by_cf = 1.0 / (PI.sqrt() * t);
        assert!(rel(by_cf, by_erfc) < 1e-14, "x={x}: {by_cf} vs {by_erfc}");
    }
}

#[test]
fn gamma_at_integers_halves_and_poles() {
    let mut factorial = 1.0f64;
    for n in 1..=25u32 {
        factorial *= f64::from(n);
        assert!(
            rel(gamma(f64::from(n) + 1.0).unwrap(), factorial) < 1e-15,
            "Gamma({})",
            n + 1
        );
    }
    assert!(rel(gamma(0.5).unwrap(), PI.sqrt()) < 1e-15);
    assert!(rel(gamma(-0.5).unwrap(), -2.0 * PI.sqrt()) < 1e-15);
    assert!(rel(gamma(-1.5).unwrap(), 4.0 / 3.0 * PI.sqrt()) < 1e-15);
    for pole in [0.0, -1.0, -2.0, -30.0] {
        let e = gamma(pole).unwrap_err().to_string();
        assert!(e.contains("poles"), "{e}");
        assert!(ln_gamma(pole).is_err());
        assert_eq!(reciprocal_gamma(pole).unwrap(), 0.0);
    }
    assert!(gamma(171.0).is_ok() && gamma(172.0).is_err());
    assert!(gamma(f64::NAN).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn gamma_recurrence(x in -20.0f64..150.0) {
        prop_assume!((x - x.round()).abs() > 1e-6 || x > 0.5);
        let g = gamma(x).unwrap();
        let g1 = gamma(x + 1.0).unwrap();
        prop_assert!(rel(g1, x * g) < 1e-13, "x={}: {} vs {}", x, g1, x * g);
    }

    #[test]
    fn gamma_reflection(x in -6.0f64..6.0) {
        prop_assume!((x - x.round()).abs() > 1e-3);
        let lhs = gamma(x).unwrap() * gamma(1.0 - x).unwrap();
        let rhs = PI / (PI * x).sin();
        // sin(πx) near an integer loses digits of x itself; 1e-12 covers |x − n| ≥ 1e-3.
        prop_assert!(rel(lhs, rhs) < 1e-12, "x={}: {} vs {}", x, lhs, rhs);
    }

    #[test]
    fn ln_gamma_matches_gamma(x in -30.0f64..170.0) {
        prop_assume!((x - x.round()).abs() > 1e-6 || x > 0.5);
        let (lg, sign) = ln_gamma(x).unwrap();
        let g = gamma(x).unwrap();
        prop_assert!(rel(sign * lg.exp(), g) < 1e-12 * (1.0 + lg.abs()));
    }

    #[test]
    fn beta_recurrence_and_symmetry(a in 0.05f64..40.0, b in 0.05f64..40.0) {
        let bab = beta(a, b).unwrap();
        prop_assert_eq!(bab, beta(b, a).unwrap());
        let sum = beta(a + 1.0, b).unwrap() + beta(a, b + 1.0).unwrap();
        prop_assert!(rel(sum, bab) < 1e-13, "B({}, {}) = {} vs {}", a, b, bab, sum);
    }
}

#[test]
fn beta_closed_forms() {
    assert!(rel(beta(0.5, 0.5).unwrap(), PI) < 1e-15);
    for a in [0.3, 1.0, 2.5, 17.0] {
        assert!(rel(beta(a, 1.0).unwrap(), 1.0 / a) < 1e-15);
    }
    // B(m, n) = (m−1)!(n−1)!/(m+n−1)!
    let fact = |n: u32| (1..=n).map(f64::from).product::<f64>();
    for (m, n) in [(1, 1), (3, 4), (7, 2), (10, 12)] {
        let exact = fact(m - 1) * fact(n - 1) / fact(m + n - 1);
        assert!(
            rel(beta(f64::from(m), f64::from(n)).unwrap(), exact) < 1e-14,
            "B({m},{n})"
        );
    }
    // Negative non-integer argument: B(−1/2, 2) = Γ(−1/2)Γ(2)/Γ(3/2) = −4.
    assert!(rel(beta(-0.5, 2.0).unwrap(), -4.0) < 1e-15);
    // Beyond Γ's range the logarithmic path: B(a, a) ~ via ln Γ, checked by the recurrence.
    let (a, b) = (300.0, 250.5);
    let lhs = beta(a, b).unwrap();
    let (la, _) = ln_gamma(a).unwrap();
    let (lb, _) = ln_gamma(b).unwrap();
    let (lab, _) = ln_gamma(a + b).unwrap();
    assert!(lhs > 0.0 && rel(lhs.ln(), la + lb - lab) < 1e-14);
    assert!(beta(0.0, 1.0).unwrap_err().to_string().contains("p = 0"));
    assert!(beta(1.0, -3.0).unwrap_err().to_string().contains("q = -3"));
}

/// Worst relative error of `f` against `g` over `points`, printed under `label`.
fn worst(label: &str, points: &[f64], f: impl Fn(f64) -> f64, g: impl Fn(f64) -> f64) -> f64 {
    let w = points.iter().map(|&x| rel(f(x), g(x))).fold(0.0, f64::max);
    println!(
        "{label}: worst relative error {w:.2e} over {} points",
        points.len()
    );
    w
}

fn grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect()
}

#[test]
fn ml_alpha_one_is_the_exponential() {
    let pts = grid(-30.0, 30.0, 241);
    assert!(
        worst(
            "E_1(x) = e^x",
            &pts,
            |x| mittag_leffler(1.0, 1.0, x).unwrap(),
            f64::exp
        ) < 1e-14
    );
    let mut w = 0.0f64;
    for &re in &grid(-10.0, 10.0, 20) {
        for &im in &grid(-10.0, 10.0, 20) {
            let z = Complex64::new(re, im);
            w = w.max(crel(mittag_leffler_complex(1.0, 1.0, z).unwrap(), z.exp()));
        }
    }
    println!("E_1(z) = e^z, complex grid: worst relative error {w:.2e}");
    assert!(w < 1e-14);
}

#[test]
fn ml_alpha_one_beta_two_and_three() {
    // E_{1,2}(z) = (e^z − 1)/z (a closed form in the crate) and E_{1,3}(z) = (e^z − 1 − z)/z²,
    // which goes through Garrappa's contour integral. Both with expm1 to avoid cancellation.
    let pts: Vec<f64> = grid(-20.0, 20.0, 160)
        .into_iter()
        .filter(|x| x.abs() > 0.05)
        .collect();
    let e12 = worst(
        "E_{1,2}(x) = (e^x - 1)/x",
        &pts,
        |x| mittag_leffler(1.0, 2.0, x).unwrap(),
        |x| x.exp_m1() / x,
    );
    assert!(e12 < 1e-14);
    let e13 = worst(
        "E_{1,3}(x) = (e^x - 1 - x)/x^2",
        &pts.iter()
            .copied()
            .filter(|x| x.abs() > 1.0)
            .collect::<Vec<_>>(),
        |x| mittag_leffler(1.0, 3.0, x).unwrap(),
        |x| (x.exp_m1() - x) / (x * x),
    );
    assert!(e13 < 1e-12);
    let mut w = 0.0f64;
    for &re in &grid(-8.0, 8.0, 16) {
        for &im in &grid(-8.0, 8.0, 16) {
            let z = Complex64::new(re, im);
            if z.norm() < 1.0 {
                continue;
            }
            let exact = (z.exp() - 1.0 - z) / (z * z);
            w = w.max(crel(mittag_leffler_complex(1.0, 3.0, z).unwrap(), exact));
        }
    }
    println!("E_{{1,3}}(z) complex grid, |z| >= 1: worst relative error {w:.2e}");
    assert!(w < 1e-12);
}

#[test]
fn ml_alpha_half_is_erfcx() {
    // E_{1/2}(−x) = erfcx(x) and E_{1/2}(x) = e^(x²) erfc(−x) = 2e^(x²) − erfcx(x), x ≥ 0.
    let mut pts = grid(0.0, 10.0, 200);
    pts.extend([15.0, 20.0, 30.0, 50.0, 100.0, 300.0]);
    let neg = worst(
        "E_{1/2}(-x) = erfcx(x)",
        &pts,
        |x| mittag_leffler(0.5, 1.0, -x).unwrap(),
        erfcx,
    );
    assert!(neg < 1e-13);
    let pos_pts = grid(0.05, 20.0, 200);
    let pos = worst(
        "E_{1/2}(x) = 2exp(x^2) - erfcx(x)",
        &pos_pts,
        |x| mittag_leffler(0.5, 1.0, x).unwrap(),
        |x| 2.0 * (x * x).exp() - erfcx(x),
    );
    assert!(pos < 1e-13);
}

#[test]
fn ml_alpha_two_is_the_cosine() {
    // E_2(−z²) = cos z, E_{2,2}(−z²) = sin z / z; measured where cos z is not near a zero
    // (relative error of a function at its zero is meaningless).
    let pts: Vec<f64> = grid(0.0, 30.0, 300)
        .into_iter()
        .filter(|x| x.cos().abs() > 0.1)
        .collect();
    let c = worst(
        "E_2(-x^2) = cos x",
        &pts,
        |x| mittag_leffler(2.0, 1.0, -x * x).unwrap(),
        f64::cos,
    );
    assert!(c < 1e-13);
    let pts: Vec<f64> = grid(0.05, 30.0, 300)
        .into_iter()
        .filter(|x| x.sin().abs() > 0.1)
        .collect();
    let s = worst(
        "E_{2,2}(-x^2) = sin x / x",
        &pts,
        |x| mittag_leffler(2.0, 2.0, -x * x).unwrap(),
        |x| x.sin() / x,
    );
    assert!(s < 1e-13);
    let mut w = 0.0f64;
    for &re in &grid(-6.0, 6.0, 24) {
        for &im in &grid(-3.0, 3.0, 12) {
            let z = Complex64::new(re, im);
            if z.cos().norm() < 0.1 {
                continue;
            }
            w = w.max(crel(
                mittag_leffler_complex(2.0, 1.0, -z * z).unwrap(),
                z.cos(),
            ));
        }
    }
    println!("E_2(-z^2) = cos z, complex grid: worst relative error {w:.2e}");
    assert!(w < 1e-13);
}

/// Σ_k z^k/Γ(αk + β) summed in f64 until the terms are negligible; exact to rounding where the
/// terms do not cancel (z ≥ 0, or |z| ≤ 1).
fn ml_series(alpha: f64, beta: f64, z: Complex64) -> Complex64 {
    let mut sum = Complex64::new(0.0, 0.0);
    let mut zk = Complex64::new(1.0, 0.0);
    for k in 0..2000 {
        let term = zk * reciprocal_gamma(alpha * k as f64 + beta).unwrap();
        sum += term;
        if k > 5
            && term.norm() < 1e-18 * sum.norm()
            && alpha * k as f64 + beta > 2.0 * z.norm().powf(1.0 / alpha)
        {
            break;
        }
        zk *= z;
    }
    sum
}

#[test]
fn ml_matches_its_series_where_the_series_is_exact() {
    let mut w_real = 0.0f64;
    let mut w_disc = 0.0f64;
    for alpha in [0.25, 0.5, 0.7, 0.9, 1.3, 1.7, 2.0, 2.6, 3.0, 3.5, 4.0] {
        for beta in [0.3, 1.0, 1.5, 2.2, 4.0] {
            for x in [0.01, 0.3, 1.0, 2.5, 5.0] {
                let got = mittag_leffler(alpha, beta, x).unwrap();
                let want = ml_series(alpha, beta, Complex64::new(x, 0.0)).re;
                w_real = w_real.max(rel(got, want));
            }
            for k in 0..12 {
                let z = Complex64::from_polar(0.9, 2.0 * PI * k as f64 / 12.0 + 0.1);
                let got = mittag_leffler_complex(alpha, beta, z).unwrap();
                w_disc = w_disc.max(crel(got, ml_series(alpha, beta, z)));
            }
        }
    }
    println!("series, 0 < x <= 5: worst relative error {w_real:.2e}");
    println!("series, |z| = 0.9: worst relative error {w_disc:.2e}");
    assert!(w_real < 1e-13 && w_disc < 1e-13);
}

#[test]
fn ml_alpha_three_closed_form_matches_the_series() {
    // E_3(z) = Σ z^k/(3k)!: mittagleffler 0.3.0's closed form for (3, 1) returns 3·E_3(z).
    let mut w = 0.0f64;
    for &re in &grid(-30.0, 30.0, 12) {
        for &im in &grid(-30.0, 30.0, 12) {
            let z = Complex64::new(re, im);
            // The series cancels for large |z| off the positive axis; its terms stay below
            // e^(|z|^(1/3)) ≈ 33 here, so f64 summation is exact to ~1e-14 of that.
            let got = mittag_leffler_complex(3.0, 1.0, z).unwrap();
            let want = ml_series(3.0, 1.0, z);
            let terms = z.norm().cbrt().exp();
            w = w.max((got - want).norm() / want.norm().max(terms * 1e-3));
        }
    }
    println!("E_3(z) against its series, |re|, |im| <= 30: worst relative error {w:.2e}");
    assert!(w < 1e-12, "{w}");
    for x in [-5.0, 0.5, 2.0] {
        let want = ml_series(3.0, 1.0, Complex64::new(x, 0.0)).re;
        assert!(rel(mittag_leffler(3.0, 1.0, x).unwrap(), want) < 1e-14);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn ml_recurrence_in_beta(alpha in 0.2f64..2.5, beta in 0.5f64..2.5, r in 0.0f64..8.0, theta in -PI..PI) {
        // E_{α,β}(z) = 1/Γ(β) + z E_{α,α+β}(z), relative to the size of the terms.
        // |E_{α,β}(z)| grows like e^(|z|^(1/α)) near the positive axis: keep it inside f64.
        prop_assume!(r.powf(1.0 / alpha) < 600.0);
        let z = Complex64::from_polar(r, theta);
        let lhs = mittag_leffler_complex(alpha, beta, z).unwrap();
        let tail = z * mittag_leffler_complex(alpha, alpha + beta, z).unwrap();
        let first = reciprocal_gamma(beta).unwrap();
        let rhs = tail + first;
        let size = lhs.norm().max(tail.norm()).max(first.abs());
        prop_assert!((lhs - rhs).norm() <= 1e-12 * size,
            "alpha={} beta={} z={}: {} vs {} (diff {:e})", alpha, beta, z, lhs, rhs, (lhs - rhs).norm() / size);
    }

    #[test]
    fn ml_duplication_formula(alpha in 0.4f64..5.0, beta in -0.9f64..2.5, r in 0.0f64..20.0, theta in -PI..PI) {
        // E_{α,β}(z) = ½[E_{α/2,β}(w) + E_{α/2,β}(−w)], w = √z: the odd terms cancel. Relates the
        // series, closed-form and contour-integral paths at different α.
        prop_assume!(r.powf(1.0 / alpha) < 600.0);
        let z = Complex64::from_polar(r, theta);
        let w = z.sqrt();
        let lhs = mittag_leffler_complex(alpha, beta, z).unwrap();
        let a = mittag_leffler_complex(alpha / 2.0, beta, w).unwrap();
        let b = mittag_leffler_complex(alpha / 2.0, beta, -w).unwrap();
        let rhs = (a + b) / 2.0;
        let size = lhs.norm().max(a.norm()).max(b.norm());
        prop_assert!((lhs - rhs).norm() <= 1e-12 * size,
            "alpha={} beta={} z={}: {} vs {} ({:e})", alpha, beta, z, lhs, rhs, (lhs - rhs).norm() / size);
    }

    #[test]
    fn ml_real_axis_is_real_and_conjugate_symmetric(alpha in 0.2f64..2.5, beta in 0.5f64..2.5, re in -10.0f64..4.0, im in 0.1f64..8.0) {
        let z = Complex64::new(re, im);
        prop_assume!(z.norm().powf(1.0 / alpha) < 600.0);
        let a = mittag_leffler_complex(alpha, beta, z).unwrap();
        let b = mittag_leffler_complex(alpha, beta, z.conj()).unwrap();
        prop_assert!((a - b.conj()).norm() <= 1e-13 * a.norm().max(1e-300));
    }
}

#[test]
fn ml_rejects_bad_parameters_by_name() {
    for (alpha, what) in [
        (0.0, "alpha = 0"),
        (-1.0, "alpha = -1"),
        (f64::NAN, "alpha = NaN"),
        (17.0, "alpha = 17"),
    ] {
        let e = mittag_leffler(alpha, 1.0, 0.5).unwrap_err().to_string();
        assert!(e.contains(what) && e.contains("(0, 16]"), "{e}");
    }
    assert!(
        mittag_leffler(1.0, f64::INFINITY, 0.5)
            .unwrap_err()
            .to_string()
            .contains("beta = inf")
    );
    let e = mittag_leffler_complex(1.0, 1.0, Complex64::new(f64::NAN, 0.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("invalid z"), "{e}");
    let e = mittag_leffler(0.5, 1.0, 30.0).unwrap_err().to_string();
    assert!(e.contains("overflows"), "{e}");
}

#[test]
fn ml_identities_on_a_grid() {
    // The recurrence and duplication identities on a fixed grid, to report the worst error
    // (relative to the largest quantity in each identity).
    let (mut rec, mut dup) = (0.0f64, 0.0f64);
    for alpha in [0.3, 0.5, 0.8, 1.2, 1.7, 2.4, 3.3, 4.5] {
        for beta in [-0.5, 0.5, 1.0, 1.7, 2.5] {
            for r in [0.5, 2.0, 6.0, 15.0] {
                if f64::powf(r, 1.0 / alpha) > 600.0 {
                    continue;
                }
                for k in 0..12 {
                    let z = Complex64::from_polar(r, -PI + 2.0 * PI * (k as f64 + 0.5) / 12.0);
                    let e = mittag_leffler_complex(alpha, beta, z).unwrap();
                    let tail = z * mittag_leffler_complex(alpha, alpha + beta, z).unwrap();
                    let first = reciprocal_gamma(beta).unwrap();
                    let size = e.norm().max(tail.norm()).max(first.abs());
                    rec = rec.max((e - tail - first).norm() / size);
                    let w = z.sqrt();
                    let a = mittag_leffler_complex(alpha / 2.0, beta, w).unwrap();
                    let b = mittag_leffler_complex(alpha / 2.0, beta, -w).unwrap();
                    let size = e.norm().max(a.norm()).max(b.norm());
                    dup = dup.max((e - (a + b) / 2.0).norm() / size);
                }
            }
        }
    }
    println!(
        "recurrence E_{{a,b}} = 1/G(b) + z E_{{a,a+b}}: worst {rec:.2e}; duplication: worst {dup:.2e}"
    );
    assert!(rec < 1e-12 && dup < 1e-12, "{rec} {dup}");
}
