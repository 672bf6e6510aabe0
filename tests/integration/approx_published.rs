//! The thesis's published realizations of s^α, reproduced to their printed digits: eq 5.1
//! (ORA, continuous), eq 5.2 (eq 5.1 by Tustin at T = 1 ms), eq 5.4 (Muir, α = −1), eq 6.3 and
//! eq 6.6 (Muir, with the errata of DOMAIN.md: labels swapped, "0.14007" is 0.1407), how eq 5.3
//! (CFE, "0.001/(z^5 − z^4)") arises, and the measured slow convergence of the Muir recursion.

use std::f64::consts::PI;

use gimbal_bench::fractional::approx::{
    ApproxSpec, Method, Rule, cfe, muir, realize, response_error,
};
use gimbal_bench::lti::{Discretization, Domain, Zpk};
use num_complex::Complex64;

/// Half a unit of the last printed digit of `printed` (e.g. "0.006402" → 5e-7, "67.61" → 5e-3).
fn half_unit(printed: &str) -> f64 {
    let decimals = printed.split('.').nth(1).map_or(0, |d| d.len());
    0.5 * 10f64.powi(-(decimals as i32))
}

/// Asserts that every coefficient equals the printed one to the printed precision.
fn assert_printed(what: &str, got: &[f64], printed: &[&str], scale: f64) {
    assert_eq!(got.len(), printed.len(), "{what}: {got:?} vs {printed:?}");
    for (k, (g, p)) in got.iter().zip(printed).enumerate() {
        let want: f64 = p.parse().unwrap();
        let g = g * scale;
        assert!(
            (g - want).abs() <= half_unit(p) * (1.0 + 1e-9),
            "{what}[{k}] = {g} does not round to printed {p}"
        );
    }
}

fn ora_eq51() -> ApproxSpec {
    let mut s = ApproxSpec::new(Method::Oustaloup, -1.0, 2);
    s.band = Some((1e-3, 1e3));
    s
}

#[test]
fn eq_5_1_ora_continuous() {
    let r = realize(&ora_eq51(), None).unwrap();
    let (num, den) = r.zpk.to_tf();
    assert_printed(
        "num",
        &num,
        &["0.001", "1.067", "67.61", "269.2", "67.34", "1"],
        1.0,
    );
    assert_printed(
        "den",
        &den,
        &["1", "67.34", "269.2", "67.61", "1.067", "0.001"],
        1.0,
    );
}

#[test]
fn eq_5_2_ora_tustin_1ms_no_prewarp() {
    let mut s = ora_eq51();
    s.discretization = Discretization::Tustin;
    let r = realize(&s, Some(1e-3)).unwrap();
    let (num, den) = r.zpk.to_tf();
    assert_printed(
        "num",
        &num,
        &[
            "0.0015",
            "-0.006402",
            "0.01067",
            "-0.008608",
            "0.003304",
            "-0.0004674",
        ],
        1.0,
    );
    assert_printed(
        "den",
        &den,
        &["1", "-4.935", "9.739", "-9.608", "4.739", "-0.9349"],
        1.0,
    );
}

#[test]
fn eq_5_4_muir_integrator() {
    let h = muir(-1.0, 5, 1e-3).unwrap();
    let (num, den) = h.to_tf();
    assert_printed(
        "num",
        &num,
        &["0.0005", "0.0005", "0.0002", "0.0002", "0.0001", "0.0001"],
        1.0,
    );
    assert_printed("den", &den, &["1", "-1", "0.4", "-0.4", "0.2", "-0.2"], 1.0);
}

/// Whether every coefficient rounds to the printed one.
fn matches_printed(got: &[f64], printed: &[&str], scale: f64) -> bool {
    got.len() == printed.len()
        && got.iter().zip(printed).all(|(g, p)| {
            (g * scale - p.parse::<f64>().unwrap()).abs() <= half_unit(p) * (1.0 + 1e-9)
        })
}

const EQ_6_3_NUM: [&str; 6] = ["0.742", "0.7034", "0.2668", "0.2766", "0.1334", "0.1407"];
const EQ_6_3_DEN: [&str; 6] = ["1", "-0.9481", "0.3595", "-0.3728", "0.1798", "-0.1896"];

#[test]
fn eq_6_3_is_muir_of_s_pow_minus_0_9481() {
    // Printed under "s^-0.9799"; the coefficients are those of s^-0.9481 (errata), and the last
    // numerator coefficient printed "0.14007" is 0.1407. With λ = −0.9481 exactly, nine of the
    // twelve coefficients round to the print and three are one unit of the last digit off
    // (num z⁴ 0.70331 vs 0.7034, num z³ 0.26672 vs 0.2668, den z³ 0.35956 vs 0.3595). The
    // optimizer's λ had more digits than the table shows: the λ that round to −0.9481 and
    // reproduce *all* twelve printed values form an interval around −0.94808 (found below).
    let coeffs = |alpha: f64| {
        let h = realize(&ApproxSpec::new(Method::Muir, alpha, 5), Some(1e-3))
            .unwrap()
            .zpk;
        h.to_tf()
    };
    let (num, den) = coeffs(-0.9481);
    let off = |got: &[f64], printed: &[&str], scale: f64| -> Vec<usize> {
        (0..got.len())
            .filter(|&k| !matches_printed(&got[k..=k], &printed[k..=k], scale))
            .collect()
    };
    assert_eq!(off(&num, &EQ_6_3_NUM, 1e3), vec![1, 2], "num = {num:?}");
    assert_eq!(off(&den, &EQ_6_3_DEN, 1.0), vec![2], "den = {den:?}");
    for (g, p) in [
        (num[1] * 1e3, 0.7034),
        (num[2] * 1e3, 0.2668),
        (den[2], 0.3595),
    ] {
        assert!((g - p).abs() < 1.5e-4, "{g} vs {p}: more than one unit off");
    }
    // Scan the λ that print as −0.9481.
    let hits: Vec<f64> = (0..=1000)
        .map(|i| -0.94815 + 1e-7 * i as f64)
        .filter(|&a| {
            let (n, d) = coeffs(a);
            matches_printed(&n, &EQ_6_3_NUM, 1e3) && matches_printed(&d, &EQ_6_3_DEN, 1.0)
        })
        .collect();
    assert!(
        !hits.is_empty(),
        "no λ rounding to -0.9481 reproduces eq 6.3"
    );
    let (lo, hi) = (hits[0], hits[hits.len() - 1]);
    assert!(lo > -0.94815 && hi < -0.94805, "{lo}..{hi}");
    println!("eq 6.3 reproduced exactly for λ in [{lo:.7}, {hi:.7}]");
}

#[test]
fn eq_6_6_is_muir_of_s_pow_minus_0_9799() {
    let h = muir(-0.9799, 5, 1e-3).unwrap();
    let (num, den) = h.to_tf();
    assert_printed(
        "num·1e3",
        &num,
        &["0.5825", "0.5708", "0.2237", "0.2268", "0.1119", "0.1142"],
        1e3,
    );
    assert_printed(
        "den",
        &den,
        &["1", "-0.9799", "0.3841", "-0.3894", "0.192", "-0.196"],
        1.0,
    );
}

#[test]
fn eq_5_3_cfe_integrator_is_euler_integrator_plus_four_samples_of_delay() {
    let ts = 1e-3;
    // Our CFE of either Euler rule at α = −1 is the exact integer integrator.
    let be = cfe(-1.0, 5, Rule::BackwardEuler, ts).unwrap();
    let (num, den) = be.to_tf();
    assert_printed("BE num", &num, &["0.001", "0"], 1.0);
    assert_printed("BE den", &den, &["1", "-1"], 1.0);
    let fe = cfe(-1.0, 5, Rule::Euler, ts).unwrap();
    let (num, den) = fe.to_tf();
    assert_printed("FE num", &num, &["0.001"], 1.0);
    assert_printed("FE den", &den, &["1", "-1"], 1.0);
    // The printed 0.001/(z^5 − z^4) has the Euler integrator's magnitude exactly, and four
    // extra samples of delay: it is T/(z − 1) · z⁻⁴, i.e. T/(1 − z⁻¹) with its z⁻¹ coefficient
    // vectors [T] and [1, −1, 0, 0, 0, 0] read as descending powers of z.
    let printed = Zpk::from_tf(
        &[0.001],
        &[1.0, -1.0, 0.0, 0.0, 0.0, 0.0],
        Domain::Discrete { ts },
    )
    .unwrap();
    for f in [0.1, 1.0, 10.0, 100.0] {
        let w = 2.0 * PI * f;
        let ratio = printed.freq_response(w) / fe.freq_response(w);
        assert!((ratio.norm() - 1.0).abs() < 1e-9, "f={f}: {ratio}");
        let delay = Complex64::from_polar(1.0, -4.0 * w * ts);
        assert!((ratio - delay).norm() < 1e-9, "f={f}: {ratio}");
    }
}

#[test]
fn muir_converges_slowly_near_dc_measured() {
    // DOMAIN.md: α = −0.9, T = 1 ms, n = 5: ≈ −29 dB at 0.1 Hz, −11 dB at 1 Hz; n = 15: −4 dB
    // at 1 Hz.
    let e = |n: usize, f: f64| {
        let h = muir(-0.9, n, 1e-3).unwrap();
        response_error(&h, -0.9, 2.0 * PI * f).0
    };
    for (n, f, want) in [(5, 0.1, -29.0), (5, 1.0, -11.0), (15, 1.0, -4.0)] {
        let got = e(n, f);
        assert!(
            (got - want).abs() <= 1.5,
            "n={n}, f={f} Hz: {got} dB, want {want} ± 1.5"
        );
    }
}
