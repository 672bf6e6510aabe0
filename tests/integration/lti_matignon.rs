//! Matignon's test: known root sectors, the Hurwitz case q = 1, commensurate-order search, and
//! agreement with the exact frequency-domain gain margin on a fractional loop.

use std::f64::consts::PI;

use gimbal_bench::lti::{Complex64, Domain};
use gimbal_bench::lti::{
    FrequencyModel, GridOptions, Zpk, commensurate_order, matignon, matignon_pseudo,
    stability_margins,
};

#[test]
fn q_one_is_hurwitz() {
    // λ² + 3λ + 2 = (λ+1)(λ+2): stable; λ² − 3λ + 2: unstable; λ² + 1: marginal, not stable.
    let r = matignon(1.0, &[1.0, 3.0, 2.0]).unwrap();
    assert!(r.stable);
    assert!((r.margin - PI / 2.0).abs() < 1e-14); // roots on the negative real axis: |arg| = π
    assert!(!matignon(1.0, &[1.0, -3.0, 2.0]).unwrap().stable);
    assert!(!matignon(1.0, &[1.0, 0.0, 1.0]).unwrap().stable);
}

#[test]
fn sector_of_roots_at_sixty_degrees() {
    // λ² − λ + 1 has roots e^{±jπ/3}: stable iff π/3 > qπ/2, i.e. q < 2/3.
    for (q, want) in [(0.5, true), (0.66, true), (0.67, false), (1.0, false)] {
        let r = matignon(q, &[1.0, -1.0, 1.0]).unwrap();
        assert_eq!(r.stable, want, "q = {q}");
        assert!(
            (r.margin - (PI / 3.0 - q * PI / 2.0)).abs() < 1e-12,
            "q = {q}"
        );
    }
    // q > 1: λ² + 1 (roots ±j, |arg| = π/2) is unstable for every q ≥ 1, and s^{2q} + 1 with
    // q = 0.9 is stable.
    assert!(matignon(0.9, &[1.0, 0.0, 1.0]).unwrap().stable);
    assert!(!matignon(1.5, &[1.0, 0.0, 1.0]).unwrap().stable);
    // λ + 1 (root −1) is stable for every q < 2 and not at q = 2.
    assert!(matignon(1.99, &[1.0, 1.0]).unwrap().stable);
    assert!(!matignon(2.0, &[1.0, 1.0]).unwrap().stable);
    assert!(matignon(0.0, &[1.0, 1.0]).is_err());
    assert!(matignon(2.5, &[1.0, 1.0]).is_err());
    assert!(matignon(0.5, &[0.0, 0.0]).is_err());
}

#[test]
fn commensurate_orders() {
    let c = commensurate_order(&[1.8, 0.9, 0.0], 1000, 1e-9).unwrap();
    assert!((c.q - 0.9).abs() < 1e-15);
    assert_eq!(c.multiples, vec![2, 1, 0]);
    let c = commensurate_order(&[2.5, 1.5, 0.5], 1000, 1e-9).unwrap();
    assert!((c.q - 1.0).abs() < 1e-15 && c.shift == 0.5);
    assert_eq!(c.multiples, vec![2, 1, 0]);
    let c = commensurate_order(&[3.0, 0.0], 10, 1e-9).unwrap();
    assert!(c.q <= 2.0 && (c.q * c.multiples[0] as f64 - 3.0).abs() < 1e-15);
    // Four decimals: q = 1/10000.
    let c = commensurate_order(&[1.9799, 0.9799, 0.0], 10_000, 1e-9).unwrap();
    assert!((c.q - 1e-4).abs() < 1e-18);
    assert_eq!(c.multiples, vec![19799, 9799, 0]);
    // An irrational exponent has no small-denominator representation.
    let e = commensurate_order(&[2f64.sqrt(), 0.0], 100, 1e-9).unwrap_err();
    assert!(e.to_string().contains("exponent"), "{e}");
    // And a too-fine q is refused by the pseudo-polynomial test with the reason.
    let e = matignon_pseudo(&[(1.0, 1.9799), (1.0, 0.9799), (1.0, 0.0)], 10_000, 1e-9).unwrap_err();
    assert!(e.to_string().contains("degree"), "{e}");
}

#[test]
fn matignon_agrees_with_exact_gain_margin() {
    // L = (Kp + Ki s^{−1/2}) / (s (s+1)²). Characteristic equation × s^{1/2}:
    // s^{3.5} + 2 s^{2.5} + s^{1.5} + Kp s^{0.5} + Ki = 0, a polynomial in λ = s^{1/2}.
    // L is open-loop stable (no RHP poles) with a single phase crossover, so by Nyquist the loop
    // is stable iff gm > 1: two independent routes must agree.
    let kp = 0.3;
    let mut seen = (false, false);
    for ki in [0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5] {
        let r = matignon_pseudo(
            &[(1.0, 3.5), (2.0, 2.5), (1.0, 1.5), (kp, 0.5), (ki, 0.0)],
            100,
            1e-12,
        )
        .unwrap();
        assert!((r.q - 0.5).abs() < 1e-15);
        assert_eq!(r.roots.len(), 7);
        let g = Zpk::new(
            vec![],
            vec![
                Complex64::new(0.0, 0.0),
                Complex64::new(-1.0, 0.0),
                Complex64::new(-1.0, 0.0),
            ],
            1.0,
            Domain::Continuous,
        )
        .unwrap();
        let l = FrequencyModel::fopid_parallel(kp, ki, -0.5, 0.0, 0.0)
            .unwrap()
            .times(FrequencyModel::from(g));
        let m = stability_margins(&l, &GridOptions::default()).unwrap();
        assert_eq!(
            r.stable,
            m.gm > 1.0,
            "Ki = {ki}: Matignon {r:?}, gm {}",
            m.gm
        );
        if r.stable {
            seen.0 = true;
        } else {
            seen.1 = true;
        }
    }
    assert!(
        seen.0 && seen.1,
        "the gains must straddle the stability boundary"
    );
}
