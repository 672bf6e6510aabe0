//! Tests of the PI^λD^μ runtime (`control::Fopid`) against analytic and independently built
//! references: the exact discrete PI, the realization's zpk, the fractional integral of a
//! step, a closed loop with anti-windup, bumpless live changes of every parameter, validation,
//! and that `update` never allocates.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use gimbal_bench::control::{
    AntiWindup, Fopid, FopidParams, Form, OutputLimits, Structure, TermRealization,
};
use gimbal_bench::fractional::approx::{ApproxSpec, Method, Rule, realize};
use gimbal_bench::lti::{Complex64, Discretization};
use proptest::prelude::*;

const TS: f64 = 1e-3;

// ---- allocation counter (per thread, so parallel tests do not disturb each other) ----

struct Counting;
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

// ---- helpers ----

/// Ramp plus sine: an error signal whose value and slope are both non-zero at most samples.
fn error_signal(k: usize) -> f64 {
    let t = k as f64 * TS;
    0.3 + 0.4 * t + 0.5 * (2.0 * std::f64::consts::PI * 3.0 * t).sin()
}

fn muir_pi_lambda(kp: f64, ki: f64, lambda: f64) -> FopidParams {
    let mut p = FopidParams::pi_lambda(kp, ki, lambda);
    p.integral.method = Method::Muir;
    p.integral.order = 5;
    p
}

fn fopid_d(kp: f64, ki: f64, lambda: f64, kd: f64, mu: f64) -> FopidParams {
    let mut p = FopidParams::pi_lambda_d_mu(kp, ki, lambda, kd, mu);
    p.derivative_filter = 2e-3;
    p
}

// ---- 1. integer PI equals the exact discrete PI ----

#[test]
fn pi_with_lambda_minus_one_is_the_tustin_pi_sample_by_sample() {
    // IOC traverse gains (table 6.1), tuning form: parallel Ki = Kp · Ki.
    let (kp, ki_t) = (0.6562, 19.998);
    let ki = kp * ki_t;
    let mut exact = FopidParams::pi(kp, ki_t);
    exact.integral.exact_integer = true;
    let mut muir1 = exact.clone();
    muir1.integral.exact_integer = false;
    muir1.integral.order = 1; // Muir n = 1 of s^-1 is the Tustin integrator itself
    let mut a = Fopid::new(exact, TS).unwrap();
    let mut b = Fopid::new(muir1, TS).unwrap();
    let (mut integ, mut e_prev) = (0.0, 0.0);
    let mut worst: f64 = 0.0;
    for k in 0..5000 {
        let e = error_signal(k);
        integ += ki * TS / 2.0 * (e + e_prev);
        e_prev = e;
        let want = kp * e + integ;
        let (ua, ub) = (a.update(e), b.update(e));
        assert!(
            (ua - want).abs() <= 1e-12 * (1.0 + want.abs()),
            "k={k}: {ua} vs {want}"
        );
        worst = worst.max((ub - want).abs() / (1.0 + want.abs()));
        assert_eq!(a.terms().p, kp * e);
        assert!((a.terms().i - integ).abs() <= 1e-12 * (1.0 + integ.abs()));
    }
    assert!(worst <= 1e-9, "Muir n=1 relative deviation {worst:e}");
}

// ---- 2. frequency response of the realization ----

/// z-transform of the controller's impulse response at z = ρ e^{jωT}, ρ > 1 so the sum
/// converges whatever the slowest pole (ρ^-N = e^-30 at the end).
fn impulse_z_transform(mut c: Fopid, zs: &[Complex64]) -> Vec<Complex64> {
    let n = 30_000;
    let mut acc = vec![Complex64::new(0.0, 0.0); zs.len()];
    let mut zk: Vec<Complex64> = vec![Complex64::new(1.0, 0.0); zs.len()];
    let inv: Vec<Complex64> = zs.iter().map(|z| 1.0 / z).collect();
    for k in 0..n {
        let h = c.update(if k == 0 { 1.0 } else { 0.0 });
        for j in 0..zs.len() {
            acc[j] += zk[j] * h;
            zk[j] *= inv[j];
        }
    }
    acc
}

#[test]
fn fopid_realizes_kp_plus_ki_muir_plus_kd_muir_filtered() {
    let (kp, ki, lambda, kd, mu, tf) = (0.4, 12.0, -0.7, 0.01, 0.6, 2e-3);
    let mut p = FopidParams::pi_lambda_d_mu(kp, ki, lambda, kd, mu)
        .to_form(Form::Parallel)
        .unwrap();
    p.ki = ki;
    p.derivative_filter = tf;
    let c = Fopid::new(p, TS).unwrap();
    let spec = |alpha| ApproxSpec {
        method: Method::Muir,
        alpha,
        order: 5,
        rule: None,
        band: None,
        discretization: Discretization::Tustin,
    };
    let hi = realize(&spec(lambda), Some(TS)).unwrap().zpk;
    let hd = realize(&spec(mu), Some(TS)).unwrap().zpk;
    let rho = 1.001;
    let ws = [0.5, 3.0, 20.0, 150.0, 900.0, 2500.0];
    let zs: Vec<Complex64> = ws
        .iter()
        .map(|w| Complex64::from_polar(rho, w * TS))
        .collect();
    let got = impulse_z_transform(c.clone(), &zs);
    for (j, z) in zs.iter().enumerate() {
        let lp = (z + 1.0) * TS / (z * (TS + 2.0 * tf) + (TS - 2.0 * tf));
        let want = kp + hi.eval(*z) * ki + hd.eval(*z) * lp * kd;
        let err = (got[j] - want).norm() / want.norm();
        assert!(err < 1e-9, "w={}: {} vs {want}, rel {err:e}", ws[j], got[j]);
    }
    // And the controller's own frequency response is the same function on the unit circle.
    for w in ws {
        let z = Complex64::from_polar(1.0, w * TS);
        let lp = (z + 1.0) * TS / (z * (TS + 2.0 * tf) + (TS - 2.0 * tf));
        let want = kp + hi.eval(z) * ki + hd.eval(z) * lp * kd;
        assert!(
            (c.freq_response(w) - want).norm() < 1e-10 * want.norm(),
            "w={w}"
        );
    }
}

// ---- 3. step response of the fractional integral ----

#[test]
fn pi_lambda_step_integral_follows_t_to_minus_lambda() {
    // e = 1: the ideal I term is Ki t^{-λ} / Γ(1 − λ). Muir's recursion is accurate only at
    // high frequency, i.e. short times: within 10 % from 5 ms to about 10 ms for N = 5 and to a
    // few tens of ms for N = 15 (the first samples carry Tustin's start-up error: +25 % to
    // +44 % at 1 ms), then it falls well short of the ideal integral (DOMAIN: −11 dB at 1 Hz).
    let cases = [
        // (λ, N, t_lo, t_hi, tolerance)
        (-0.5, 5, 0.005, 0.010, 0.08),
        (-0.9, 5, 0.005, 0.012, 0.10),
        (-0.5, 15, 0.005, 0.025, 0.10),
        (-0.9, 15, 0.005, 0.050, 0.10),
    ];
    let ki = 2.0;
    for (lambda, order, t_lo, t_hi, tol) in cases {
        let mut p = muir_pi_lambda(1.0, ki, lambda)
            .to_form(Form::Parallel)
            .unwrap();
        p.ki = ki;
        p.integral.order = order;
        let mut c = Fopid::new(p, TS).unwrap();
        let (mut worst, mut at_100ms): (f64, f64) = (0.0, 0.0);
        for k in 0..=100 {
            c.update(1.0);
            let t = k as f64 * TS;
            let ideal = ki * t.powf(-lambda) / libm::tgamma(1.0 - lambda);
            let rel = (c.terms().i - ideal) / ideal;
            if t >= t_lo - 1e-12 && t <= t_hi + 1e-12 {
                worst = worst.max(rel.abs());
            }
            at_100ms = rel;
        }
        println!(
            "λ={lambda} N={order}: max |relative error| over [{t_lo}, {t_hi}] s = {worst:.3}, at 100 ms {at_100ms:+.3}"
        );
        assert!(worst < tol, "λ={lambda} N={order}: {worst}");
        if order == 5 {
            assert!(at_100ms < -0.5, "Muir N=5 at 100 ms: {at_100ms}");
        }
    }
}

#[test]
fn oustaloup_pi_lambda_step_integral_follows_over_its_band() {
    // ORA of s^λ over [0.01, 1000] rad/s (N = 5, 11 pole/zero pairs, Tustin at 1 ms): the
    // step response follows Ki t^{-λ}/Γ(1 − λ) within the figures docs/controller.md quotes,
    // 1.0 % (λ = −0.5) and 2.5 % (λ = −0.9), from 50 ms to 3 s (the first samples are high by
    // +25 % to +62 % at 2 ms, from the band edge and the discretization), where Muir N = 5 is
    // already 60 % short at 100 ms.
    let ki = 2.0;
    for (lambda, documented) in [(-0.5, 0.010), (-0.9, 0.025)] {
        let mut p = FopidParams::pi_lambda(1.0, ki, lambda)
            .to_form(Form::Parallel)
            .unwrap();
        p.ki = ki;
        p.integral.method = Method::Oustaloup;
        p.integral.order = 5;
        p.integral.band = Some((0.01, 1000.0));
        let mut c = Fopid::new(p, TS).expect("Oustaloup PI^λ is a supported realization");
        let mut worst: f64 = 0.0;
        for k in 0..=3000 {
            c.update(1.0);
            let t = k as f64 * TS;
            if t >= 0.05 - 1e-12 {
                let ideal = ki * t.powf(-lambda) / libm::tgamma(1.0 - lambda);
                worst = worst.max(((c.terms().i - ideal) / ideal).abs());
            }
        }
        println!("Oustaloup λ={lambda}: max |relative error| over [50 ms, 3 s] = {worst:.4}");
        assert!(
            worst <= documented,
            "λ={lambda}: {worst} against the documented {documented}"
        );
    }
}

// ---- 4. anti-windup in a closed loop ----

/// Speed step on an inertia 1/(J s) with torque limit; returns (overshoot fraction, time to
/// enter and stay within 2 %).
fn closed_loop(mut p: FopidParams, aw: AntiWindup, external: bool) -> (f64, f64) {
    let (j, tau_max, r) = (0.0567, 0.3, 1.0);
    p.anti_windup = aw;
    p.limits = if external {
        None
    } else {
        Some(OutputLimits::symmetric(tau_max))
    };
    let mut c = Fopid::new(p, TS).unwrap();
    let (mut w, mut peak, mut settle, mut sat) = (0.0f64, 0.0f64, 0.0, false);
    let n = 4000;
    for k in 0..n {
        let e = r - w;
        let u = if external {
            let u = c.update_with_saturation(e, sat);
            let tau = u.clamp(-tau_max, tau_max);
            sat = tau != u;
            tau
        } else {
            c.update(e)
        };
        w += TS * u / j;
        peak = peak.max(w);
        if (w - r).abs() > 0.02 * r {
            settle = (k + 1) as f64 * TS;
        }
    }
    ((peak - r) / r, settle)
}

#[test]
fn clamping_anti_windup_reduces_overshoot_in_a_saturating_loop() {
    for (name, p) in [
        ("PI", FopidParams::pi(0.6562, 19.998)),
        ("PI^λ", muir_pi_lambda(0.6395, 19.6296, -0.9799)),
    ] {
        let none = closed_loop(p.clone(), AntiWindup::None, false);
        let clamp = closed_loop(p.clone(), AntiWindup::Clamp, false);
        let back = closed_loop(
            p.clone(),
            AntiWindup::BackCalculation {
                tracking_gain: 30.0,
            },
            false,
        );
        let ext = closed_loop(p.clone(), AntiWindup::Clamp, true);
        println!(
            "{name}: overshoot/settling none {:.3}/{:.3}s clamp {:.3}/{:.3}s back-calc {:.3}/{:.3}s external-flag clamp {:.3}/{:.3}s",
            none.0, none.1, clamp.0, clamp.1, back.0, back.1, ext.0, ext.1
        );
        assert!(
            none.0 > 0.15,
            "{name}: the test loop must wind up: {none:?}"
        );
        assert!(clamp.0 < 0.5 * none.0, "{name}: {clamp:?} vs {none:?}");
        assert!(back.0 < 0.5 * none.0, "{name}: {back:?} vs {none:?}");
        assert!(ext.0 < 0.5 * none.0, "{name}: {ext:?} vs {none:?}");
        assert!(clamp.1 < none.1 && back.1 < none.1, "{name}: settling");
    }
}

// ---- 5. bumpless live change ----

struct SwitchReport {
    /// |u_switched − u_old − ΔKp e| at the switch sample.
    bump: f64,
    /// Largest |Δd| over the last second, d = u_switched − u_fresh (fresh: new controller run
    /// from the start): the switched controller has the new controller's dynamics.
    tail_drift: f64,
    /// Largest |Δu_switched − Δu_old| over the last second: the change took effect (the
    /// switched controller must be far closer to the new one than to the old).
    tail_effect: f64,
    /// Largest |Δu| of the fresh controller over the last second (the scale).
    tail_scale: f64,
}

fn switch(old: FopidParams, new: FopidParams, k_switch: usize, n: usize) -> SwitchReport {
    let mut a = Fopid::new(old.clone(), TS).unwrap();
    let mut fresh = Fopid::new(new.clone(), TS).unwrap();
    for k in 0..k_switch {
        let e = error_signal(k);
        a.update(e);
        fresh.update(e);
    }
    let mut b = a.clone();
    b.set_params(new.clone()).unwrap();
    let dkp = new.kp - old.kp;
    let mut rep = SwitchReport {
        bump: 0.0,
        tail_drift: 0.0,
        tail_effect: 0.0,
        tail_scale: 0.0,
    };
    let (mut ua_prev, mut ub_prev, mut d_prev) = (0.0, 0.0, 0.0);
    for k in k_switch..n {
        let e = error_signal(k);
        let (ua, ub, uf) = (a.update(e), b.update(e), fresh.update(e));
        assert!(ub.is_finite());
        if k == k_switch {
            rep.bump = (ub - ua - dkp * e).abs();
        }
        let d = ub - uf;
        if k + 1000 >= n {
            rep.tail_drift = rep.tail_drift.max((d - d_prev).abs());
            rep.tail_effect = rep.tail_effect.max(((ub - ub_prev) - (ua - ua_prev)).abs());
            rep.tail_scale = rep.tail_scale.max((ub - ub_prev).abs());
        }
        (ua_prev, ub_prev, d_prev) = (ua, ub, d);
    }
    rep
}

#[test]
fn every_parameter_changes_bumplessly() {
    let base = fopid_d(0.6, 15.0, -0.9, 0.01, 0.6);
    let mut cases: Vec<(&str, FopidParams)> = Vec::new();
    let mut p = base.clone();
    p.kp = 0.9;
    cases.push(("kp", p));
    let mut p = base.clone();
    p.ki = 25.0;
    cases.push(("ki", p));
    let mut p = base.clone();
    p.kd = 0.03;
    cases.push(("kd", p));
    let mut p = base.clone();
    p.lambda = -0.6;
    cases.push(("lambda", p));
    let mut p = base.clone();
    p.mu = 0.9;
    cases.push(("mu", p));
    let mut p = base.clone();
    p.integral.order = 9;
    p.derivative.order = 3;
    cases.push(("order", p));
    let mut p = base.clone();
    p.derivative_filter = 5e-3;
    cases.push(("derivative_filter", p));
    let mut p = base.clone();
    p.form = Form::Parallel; // same numbers, new meaning: Ki 15 instead of 0.6 · 15
    cases.push(("form", p));
    let mut p = base.clone();
    p.structure = Structure::Pid;
    p.lambda = -1.0;
    p.mu = 1.0;
    cases.push(("structure to PID (exact integer terms)", p));
    let mut p = base.clone();
    p.structure = Structure::PiLambda;
    p.kd = 0.0;
    cases.push(("structure without D", p));
    let mut p = base.clone();
    p.lambda = -1.0;
    p.integral.exact_integer = false;
    cases.push(("method (exact Tustin integrator → Muir of s^-1)", p));
    for m in [Method::Oustaloup, Method::Cfe, Method::Carlson] {
        let mut p = base.clone();
        p.integral.method = m;
        p.integral.order = 3;
        if m == Method::Carlson {
            // Carlson reaches only s^(±1/q): λ = −0.5, two iterations.
            p.lambda = -0.5;
            p.integral.order = 2;
        }
        if m == Method::Oustaloup {
            p.integral.band = Some((0.01, 3000.0));
        }
        // Each of these is a supported realization whose result docs/controller.md quotes.
        Fopid::new(p.clone(), TS).unwrap_or_else(|e| panic!("{}: {e}", m.name()));
        cases.push((m.name(), p));
    }
    let expected = cases.len();
    let mut ran = 0;
    // Long enough after the switch for the slowest modes (Carlson, Oustaloup) to settle.
    let (ks, n) = (1500, 20_000);
    for (name, new) in cases {
        let r = switch(base.clone(), new.clone(), ks, n);
        let u_scale = 1.0 + error_signal(ks).abs();
        println!(
            "{name:45}: bump {:.2e}  tail drift {:.2e}  effect {:.2e}  scale {:.2e}",
            r.bump, r.tail_drift, r.tail_effect, r.tail_scale
        );
        assert!(r.bump <= 1e-9 * u_scale, "{name}: bump {}", r.bump);
        assert!(
            r.tail_effect > 1e-3 * r.tail_scale,
            "{name}: the change had no visible effect"
        );
        assert!(
            r.tail_drift <= 0.01 * r.tail_effect,
            "{name}: not converging to the new controller: drift {} vs effect {}",
            r.tail_drift,
            r.tail_effect
        );
        // And back again, from the new to the old.
        let r = switch(new, base.clone(), ks, n);
        assert!(r.bump <= 1e-9 * u_scale, "{name} (back): bump {}", r.bump);
        ran += 1;
    }
    assert_eq!(ran, expected, "every case ran");
    assert_eq!(expected, 14, "the cases docs/controller.md describes");
}

#[test]
fn bumpless_with_saturation_and_several_changes_between_samples() {
    let mut p = fopid_d(0.6, 15.0, -0.9, 0.01, 0.6);
    p.limits = Some(OutputLimits::symmetric(5.0));
    let mut a = Fopid::new(p.clone(), TS).unwrap();
    for k in 0..800 {
        a.update(error_signal(k));
    }
    let mut b = a.clone();
    let mut q = p.clone();
    q.lambda = -0.5;
    b.set_params(q.clone()).unwrap();
    q.kp = 0.8;
    q.mu = 0.4;
    b.set_params(q.clone()).unwrap();
    let e = error_signal(800);
    let (ua, ub) = (a.update(e), b.update(e));
    assert!((ub - ua - 0.2 * e).abs() < 1e-9, "{ua} {ub}");
}

#[test]
fn a_realization_change_keeps_the_held_integral_action() {
    // PI^λ (Muir) builds up an integral under a constant error, then λ becomes −1 (exact
    // Tustin integrator) and the error vanishes: the integrator must hold the I term's value
    // (the torque that holds the load), not let it decay with the transfer offset.
    let p = muir_pi_lambda(0.6, 15.0, -0.9);
    let mut c = Fopid::new(p.clone(), TS).unwrap();
    for _ in 0..500 {
        c.update(1.0);
    }
    let held = c.terms().i;
    let mut q = p.clone();
    q.structure = Structure::Pi;
    q.lambda = -1.0;
    c.set_params(q).unwrap();
    for _ in 0..1000 {
        c.update(0.0);
    }
    // 1 s = 50 transfer time constants later.
    assert!(held > 0.1, "{held}");
    assert!(
        (c.terms().i - held).abs() < 1e-9 * held,
        "{} vs {held}",
        c.terms().i
    );
}

// ---- 6. validation ----

#[test]
fn validation_errors_name_the_parameter() {
    let base = fopid_d(0.6, 15.0, -0.9, 0.01, 0.6);
    type Mutation = fn(&mut FopidParams);
    let cases: [(Mutation, &str); 13] = [
        (|p| p.kp = -1.0, "kp"),
        (|p| p.ki = f64::NAN, "ki"),
        (|p| p.kd = f64::INFINITY, "kd"),
        (|p| p.lambda = 0.5, "lambda"),
        (|p| p.lambda = -2.0, "lambda"),
        (|p| p.mu = 2.0, "mu"),
        (|p| p.integral.order = 0, "integral.order"),
        (|p| p.derivative.order = 1000, "derivative.order"),
        (|p| p.integral.band = Some((10.0, 1.0)), "integral.band"),
        (|p| p.derivative_filter = -1e-3, "derivative_filter"),
        (
            |p| {
                p.limits = Some(OutputLimits {
                    min: 1.0,
                    max: -1.0,
                })
            },
            "limits",
        ),
        (
            |p| p.anti_windup = AntiWindup::BackCalculation { tracking_gain: 0.0 },
            "anti_windup.tracking_gain",
        ),
        (|p| p.transfer_time = 0.0, "transfer_time"),
    ];
    for (m, name) in cases {
        let mut p = base.clone();
        m(&mut p);
        let e = Fopid::new(p.clone(), TS).unwrap_err().to_string();
        assert!(e.starts_with(&format!("invalid {name} = ")), "{name}: {e}");
        // A live change to invalid parameters is refused and changes nothing.
        let mut c = Fopid::new(base.clone(), TS).unwrap();
        assert!(c.set_params(p).is_err());
        assert_eq!(c.params(), &base);
    }
    let mut pi = FopidParams::pi(1.0, 2.0);
    pi.lambda = -0.9;
    let e = pi.validate().unwrap_err().to_string();
    assert!(e.contains("lambda") && e.contains("PI"), "{e}");
    let mut pil = FopidParams::pi_lambda(1.0, 2.0, -0.9);
    pil.kd = 0.1;
    assert!(
        pil.validate()
            .unwrap_err()
            .to_string()
            .starts_with("invalid kd")
    );
    assert!(
        Fopid::new(base, 0.0)
            .unwrap_err()
            .to_string()
            .starts_with("invalid ts")
    );
}

#[test]
fn forms_convert_exactly_and_serde_round_trips() {
    let t = fopid_d(0.6395, 19.6296, -0.9799, 0.01, 0.6);
    let par = t.to_form(Form::Parallel).unwrap();
    assert_eq!(par.ki, 0.6395 * 19.6296);
    let back = par.to_form(Form::Tuning).unwrap();
    assert!((back.ki - t.ki).abs() <= 1e-15 * t.ki);
    // Same controller, both forms: identical frequency response.
    let (a, b) = (
        Fopid::new(t.clone(), TS).unwrap(),
        Fopid::new(par.clone(), TS).unwrap(),
    );
    for w in [0.1, 10.0, 1000.0] {
        assert!(
            (a.freq_response(w) - b.freq_response(w)).norm() < 1e-12 * a.freq_response(w).norm()
        );
        assert!(
            (t.ideal_response(w) - par.ideal_response(w)).norm()
                < 1e-12 * t.ideal_response(w).norm()
        );
    }
    let mut zero_kp = par.clone();
    zero_kp.kp = 0.0;
    assert!(
        zero_kp
            .to_form(Form::Tuning)
            .unwrap_err()
            .to_string()
            .starts_with("invalid kp")
    );
    let json = serde_json::to_string(&t).unwrap();
    let r: FopidParams = serde_json::from_str(&json).unwrap();
    assert_eq!(r, t);
    // Missing fields take the defaults.
    let r: FopidParams =
        serde_json::from_str(r#"{"structure":"pi","kp":1.0,"ki":2.0,"lambda":-1.0}"#).unwrap();
    assert_eq!(r.structure, Structure::Pi);
    assert_eq!(r.ki, 2.0);
}

// ---- 7. no allocation per sample ----

#[test]
fn update_does_not_allocate() {
    let mut p = fopid_d(0.6, 15.0, -0.9, 0.01, 0.6);
    p.limits = Some(OutputLimits::symmetric(1.0));
    let mut c = Fopid::new(p.clone(), TS).unwrap();
    let mut q = p.clone();
    q.lambda = -0.7;
    q.kp = 0.7;
    c.update(0.1);
    c.set_params(q).unwrap();
    let before = allocs();
    let mut s = 0.0;
    for k in 0..2000 {
        s += c.update(error_signal(k));
        s += c.update_with_saturation(error_signal(k), k % 7 == 0);
        s += c.update_with_tracking(error_signal(k), 0.5);
    }
    assert_eq!(allocs(), before, "update allocated");
    assert!(s.is_finite());
}

// ---- 8. property: random live changes never jump, never NaN ----

/// A realization of one term: method, order, and for the band-limited methods a band (rad/s,
/// up to beyond Nyquist, as Tustin allows), for CFE/PSE a generating function.
fn term_strategy() -> impl Strategy<Value = TermRealization> {
    let methods = [
        Method::Muir,
        Method::Oustaloup,
        Method::RefinedOustaloup,
        Method::Cfe,
        Method::Pse,
        Method::Matsuda,
    ];
    (
        0usize..methods.len(),
        1usize..8,
        proptest::option::of((-3.0..0.0f64, 2.0..3.7f64)),
        0usize..Rule::ALL.len(),
    )
        .prop_map(move |(m, order, band, rule)| {
            let method = methods[m];
            TermRealization {
                method,
                order,
                band: band
                    .filter(|_| method.is_continuous())
                    .map(|(lo, hi)| (10f64.powf(lo), 10f64.powf(hi))),
                rule: matches!(method, Method::Cfe | Method::Pse).then_some(Rule::ALL[rule]),
                ..TermRealization::default()
            }
        })
}

fn params_strategy() -> impl Strategy<Value = FopidParams> {
    (
        (0usize..4, any::<bool>()),
        (0.0..2.0f64, 0.0..20.0f64, 0.0..0.05f64),
        (-1.5..-0.05f64, 0.05..1.5f64),
        (term_strategy(), term_strategy()),
        0.0..0.01f64,
    )
        .prop_map(
            |((s, tuning), (kp, ki, kd), (lambda, mu), (integral, derivative), tf)| {
                let structure = Structure::ALL[s];
                let mut p = FopidParams::pi_lambda_d_mu(kp, ki, lambda, kd, mu);
                p.structure = structure;
                p.form = if tuning { Form::Tuning } else { Form::Parallel };
                if !structure.free_lambda() {
                    p.lambda = -1.0;
                }
                if !structure.free_mu() {
                    p.mu = 1.0;
                }
                if !structure.has_derivative() {
                    p.kd = 0.0;
                }
                p.integral = integral;
                p.derivative = derivative;
                p.derivative_filter = tf;
                p
            },
        )
        // Forward Euler's (z − 1)/T to a power ≥ 1 is not causal: refused (see below).
        .prop_filter("causal", |p| {
            !(p.structure.has_derivative() && p.mu >= 1.0 && p.derivative.rule == Some(Rule::Euler))
        })
}

#[test]
fn a_non_causal_realization_is_refused_by_name() {
    let mut p = FopidParams::pi_lambda_d_mu(0.6, 15.0, -0.9, 0.01, 1.2);
    p.derivative.method = Method::Pse;
    p.derivative.rule = Some(Rule::Euler);
    let e = Fopid::new(p, TS).unwrap_err().to_string();
    assert!(
        e.contains("derivative.method")
            && e.contains("pse with rule euler")
            && e.contains("causal"),
        "{e}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]
    #[test]
    fn random_live_changes_are_bumpless_and_finite(
        old in params_strategy(),
        new in params_strategy(),
        ks in 1usize..600,
    ) {
        let mut a = Fopid::new(old.clone(), TS).unwrap();
        for k in 0..ks {
            a.update(error_signal(k));
        }
        let mut b = a.clone();
        b.set_params(new.clone()).unwrap();
        let e = error_signal(ks);
        let (ua, ub) = (a.update(e), b.update(e));
        let bound = 1e-9 * (1.0 + ua.abs() + ub.abs());
        prop_assert!((ub - ua - (new.kp - old.kp) * e).abs() <= bound, "{} vs {}", ub, ua);
        for k in ks + 1..ks + 400 {
            prop_assert!(b.update(error_signal(k)).is_finite());
        }
    }
}
