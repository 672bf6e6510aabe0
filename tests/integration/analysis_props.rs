//! Property tests: every public analysis function, fed random slices (NaN, infinities, huge and
//! tiny values, mismatched lengths, unsorted times), returns a value or an error and never panics;
//! and what it returns is never NaN.

use gimbal_bench::analysis::accuracy::{stabilization_accuracy, tracking_accuracy};
use gimbal_bench::analysis::frf::{estimate_frf, fit_sine, sine_response, unwrap_phase_deg};
use gimbal_bench::analysis::indexes::{
    PerformanceIndex, performance_indexes, performance_indexes_uniform,
};
use gimbal_bench::analysis::signal::{cumulative_trapezoid, derivative, detrend_linear, std_dev};
use gimbal_bench::analysis::step::{StepOptions, step_metrics, step_metrics_with};
use gimbal_bench::analysis::sweep::SweepPlan;
use proptest::prelude::*;

/// Mostly ordinary numbers, sometimes the awkward ones.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -1e3..1e3f64,
        1 => any::<f64>(),
        1 => prop_oneof![Just(0.0), Just(f64::NAN), Just(f64::INFINITY), Just(1e300), Just(-1e-300)],
    ]
}

fn slice(max: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(value(), 0..max)
}

/// Increasing times (the common valid case), possibly with a repeated sample.
fn times(max: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.0..0.1f64, 0..max).prop_map(|steps| {
        steps
            .iter()
            .scan(0.0, |acc, s| {
                *acc += s;
                Some(*acc)
            })
            .collect()
    })
}

fn not_nan(v: f64) -> bool {
    !v.is_nan()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn signal_helpers_never_panic(ts in value(), y in slice(40), t in times(40)) {
        if let Ok((r, trend)) = detrend_linear(ts, &y) {
            prop_assert!(r.iter().all(|v| not_nan(*v)) && not_nan(trend.slope));
        }
        if let Ok(c) = cumulative_trapezoid(ts, &y) {
            prop_assert!(c.iter().all(|v| not_nan(*v)));
        }
        if let Ok(d) = derivative(&t, &y) {
            prop_assert!(d.iter().all(|v| v.is_finite()));
        }
        let _ = std_dev(&y);
    }

    #[test]
    fn frf_never_panics(f in value(), ts in value(), u in slice(300), y in slice(300)) {
        if let Ok(fit) = fit_sine(f, ts, &y) {
            prop_assert!((0.0..=1.0).contains(&fit.explained) && fit.amplitude >= 0.0);
        }
        if let Ok(p) = sine_response(f, ts, &u, &y) {
            prop_assert!(p.mag_db.is_finite() && p.phase_deg.is_finite());
            prop_assert!((0.0..=1.0).contains(&p.coherence));
        }
        let mut ph = y.clone();
        unwrap_phase_deg(&mut ph);
    }

    #[test]
    fn sweep_and_frf_estimate_never_panic(
        start in prop_oneof![value(), 20.0..200.0f64],
        end in prop_oneof![value(), 200.0..499.0f64],
        step in prop_oneof![value(), 1.0..100.0f64],
        amp in prop_oneof![value(), 0.1..10.0f64],
        cycles in 0u32..5, settle in 0u32..5, ts in prop_oneof![Just(1e-3), value()],
        u in slice(400), y in slice(400),
    ) {
        let plan = SweepPlan {
            start_hz: start, end_hz: end, step_hz: step, cycles, amplitude: amp,
            settle_cycles: settle,
        };
        let _ = plan.validate();
        let _ = plan.frequencies();
        // A schedule can be long; only build it when it has a bounded number of steps.
        if let Ok(s) = plan.schedule(ts) {
            prop_assert!(s.total_samples() > 0);
            for smp in s.generator().take(50) {
                prop_assert!(smp.value.is_finite());
            }
            let _ = s.value_at(0.37);
            let _ = s.value_at(f64::NAN);
            if let Ok(points) = estimate_frf(&s, &u, &y) {
                for p in points {
                    prop_assert!(p.mag_db.is_finite() && p.phase_deg.is_finite());
                }
            }
        }
    }

    #[test]
    fn step_metrics_never_panic(
        t in prop_oneof![times(60), slice(60)], y in slice(60),
        reference in value(), step_time in prop_oneof![value(), 0.0..1.0f64],
        band in prop_oneof![value(), 0.0..0.5f64],
        low in prop_oneof![value(), 0.0..0.5f64],
        high in prop_oneof![value(), 0.5..1.0f64],
        window in prop_oneof![value(), 0.0..1.0f64],
    ) {
        if let Ok(m) = step_metrics(&t, &y, reference, step_time) {
            prop_assert!(not_nan(m.overshoot_pct) && not_nan(m.peak_time_s));
            for v in [m.rise_time_s, m.settling_time_s, m.steady_state_error, m.dead_time_s] {
                prop_assert!(v.is_none_or(|x| x.is_finite()));
            }
        }
        let opts = StepOptions {
            initial_value: None, departure: 0.02, rise_low: low, rise_high: high,
            settling_band: band, final_window: window,
        };
        if let Ok(m) = step_metrics_with(&t, &y, reference, step_time, &opts) {
            prop_assert!(m.settling_time_s.is_none_or(|x| x.is_finite()));
        }
    }

    #[test]
    fn indexes_and_accuracies_never_panic(
        t in prop_oneof![times(60), slice(60)], e in slice(60), ts in value(),
    ) {
        if let Ok(p) = performance_indexes(&t, &e) {
            for idx in PerformanceIndex::ALL {
                prop_assert!(p.get(idx).is_finite());
            }
        }
        for idx in PerformanceIndex::ALL {
            if let Ok(v) = idx.evaluate(&t, &e) {
                prop_assert!(v.is_finite());
            }
        }
        let _ = performance_indexes_uniform(ts, &e);
        if let Ok(a) = stabilization_accuracy(ts, &e) {
            prop_assert!(a.sigma_mrad.is_finite());
        }
        if let Ok(a) = tracking_accuracy(&e) {
            prop_assert!(a.sigma_mrad.is_finite() && a.rms_mrad.is_finite());
        }
    }
}
