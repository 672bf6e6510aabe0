//! Property tests: every public analysis function, fed random slices (NaN, infinities, huge and
//! tiny values, mismatched lengths, unsorted times), returns a value or an error and never panics;
//! every value it returns is checked (no NaN, finite where the function promises it); and the
//! inputs are mostly valid, so each function is seen succeeding on a fair share of them (counted
//! per function: a strategy that only ever produced errors would test nothing).

use std::cell::RefCell;
use std::collections::BTreeMap;

use gimbal_bench::analysis::accuracy::{stabilization_accuracy, tracking_accuracy};
use gimbal_bench::analysis::frf::{
    MAX_UNWRAP_DEG, estimate_frf, fit_sine, sine_response, unwrap_phase_deg,
};
use gimbal_bench::analysis::indexes::{
    PerformanceIndex, performance_indexes, performance_indexes_uniform,
};
use gimbal_bench::analysis::signal::{cumulative_trapezoid, derivative, detrend_linear, std_dev};
use gimbal_bench::analysis::step::{StepOptions, step_metrics, step_metrics_with};
use gimbal_bench::analysis::sweep::SweepPlan;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseResult, TestRunner};

/// Least share of the generated inputs each function must accept.
const FAIR_SHARE: f64 = 0.25;

/// Per function: (calls, accepted).
#[derive(Default)]
struct Tally(RefCell<BTreeMap<&'static str, (u32, u32)>>);

impl Tally {
    /// Counts one call and hands the result back.
    fn note<T, E>(&self, name: &'static str, r: Result<T, E>) -> Result<T, E> {
        let mut m = self.0.borrow_mut();
        let e = m.entry(name).or_default();
        e.0 += 1;
        e.1 += u32::from(r.is_ok());
        r
    }

    fn assert_fair(&self) {
        for (name, (calls, ok)) in self.0.borrow().iter() {
            let share = f64::from(*ok) / f64::from(*calls);
            println!(
                "{name:32} accepted {ok:4} of {calls:4} ({:.0} %)",
                share * 100.0
            );
            assert!(
                share >= FAIR_SHARE,
                "{name} accepted only {ok} of {calls} inputs: the strategy hardly tests it"
            );
        }
    }
}

/// Runs `test` over `cases` inputs of `strategy`, then checks the tally.
fn run<S: Strategy>(cases: u32, strategy: S, test: impl Fn(S::Value, &Tally) -> TestCaseResult) {
    let tally = Tally::default();
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    if let Err(e) = runner.run(&strategy, |v| test(v, &tally)) {
        panic!("{e}");
    }
    tally.assert_fair();
}

fn ordinary() -> impl Strategy<Value = f64> {
    -1e3..1e3f64
}

/// Mostly ordinary numbers, sometimes the awkward ones.
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => ordinary(),
        1 => any::<f64>(),
        1 => prop_oneof![Just(0.0), Just(f64::NAN), Just(f64::INFINITY), Just(1e300), Just(-1e-300)],
    ]
}

/// A slice of `n` values: mostly ordinary, sometimes with awkward values in it.
fn slice_of(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        4 => prop::collection::vec(ordinary(), n),
        1 => prop::collection::vec(value(), n),
    ]
}

/// Increasing times with steps of up to 0.1 s (the valid case), or arbitrary values.
fn times_of(n: usize) -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        4 => prop::collection::vec(1e-4..0.1f64, n).prop_map(|steps| {
            steps
                .iter()
                .scan(0.0, |acc, s| {
                    *acc += s;
                    Some(*acc)
                })
                .collect()
        }),
        1 => prop::collection::vec(value(), n),
    ]
}

/// A sample period: mostly a servo-like one, sometimes anything.
fn period() -> impl Strategy<Value = f64> {
    prop_oneof![4 => 1e-4..2e-3f64, 1 => value()]
}

/// Two slices of length `1..max`, mostly of equal length.
fn pair(max: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (1..max, prop_oneof![6 => Just(0usize), 1 => 1usize..5])
        .prop_flat_map(|(n, extra)| (slice_of(n), slice_of(n + extra)))
}

fn times_and_values(max: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (1..max, prop_oneof![6 => Just(0usize), 1 => 1usize..5])
        .prop_flat_map(|(n, extra)| (times_of(n), slice_of(n + extra)))
}

fn not_nan(v: f64) -> bool {
    !v.is_nan()
}

#[test]
fn signal_helpers_never_panic() {
    run(
        256,
        (period(), times_and_values(40)),
        |(ts, (t, y)), tally| {
            if let Ok((r, trend)) = tally.note("detrend_linear", detrend_linear(ts, &y)) {
                prop_assert_eq!(r.len(), y.len());
                prop_assert!(r.iter().all(|v| not_nan(*v)));
                prop_assert!(not_nan(trend.slope) && not_nan(trend.offset));
            }
            if let Ok(c) = tally.note("cumulative_trapezoid", cumulative_trapezoid(ts, &y)) {
                prop_assert_eq!(c.len(), y.len());
                prop_assert!(c.iter().all(|v| not_nan(*v)));
            }
            if let Ok(d) = tally.note("derivative", derivative(&t, &y)) {
                prop_assert_eq!(d.len(), y.len());
                prop_assert!(d.iter().all(|v| v.is_finite()));
            }
            if let Ok(s) = tally.note("std_dev", std_dev(&y)) {
                prop_assert!(s >= 0.0, "std_dev {}", s);
            }
            Ok(())
        },
    );
}

#[test]
fn frf_never_panics() {
    let f = prop_oneof![4 => 1.0..200.0f64, 1 => value()];
    run(256, (f, period(), pair(300)), |(f, ts, (u, y)), tally| {
        if let Ok(fit) = tally.note("fit_sine", fit_sine(f, ts, &y)) {
            prop_assert!((0.0..=1.0).contains(&fit.explained) && fit.amplitude >= 0.0);
            prop_assert!(fit.phase_rad.is_finite() && fit.offset.is_finite());
            prop_assert!(fit.slope.is_finite());
        }
        if let Ok(p) = tally.note("sine_response", sine_response(f, ts, &u, &y)) {
            prop_assert!(p.mag_db.is_finite() || p.mag_db == f64::NEG_INFINITY);
            prop_assert!(p.phase_deg.is_finite());
            prop_assert!((0.0..=1.0).contains(&p.coherence));
        }
        // Unwrapping keeps what is not a phase (non-finite, or beyond MAX_UNWRAP_DEG), moves
        // phases by whole turns, and leaves successive phases within 180° of each other.
        let mut ph = y.clone();
        unwrap_phase_deg(&mut ph);
        let mut last: Option<f64> = None;
        for (a, b) in y.iter().zip(&ph) {
            if a.is_nan() || a.abs() > MAX_UNWRAP_DEG {
                prop_assert!(a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()));
                continue;
            }
            let turns = (b - a) / 360.0;
            prop_assert!((turns - turns.round()).abs() < 1e-6, "{} → {}", a, b);
            if let Some(prev) = last {
                prop_assert!((b - prev).abs() <= 180.0 + 1e-9, "{} after {}", b, prev);
            }
            last = Some(*b);
        }
        Ok(())
    });
}

/// A sweep plan: mostly small valid ones (so a record of the schedule's length is cheap),
/// sometimes arbitrary fields.
fn plan() -> impl Strategy<Value = SweepPlan> {
    let valid = (
        20.0..200.0f64,
        0usize..4,
        1.0..50.0f64,
        1u32..5,
        0.1..10.0f64,
    )
        .prop_flat_map(|(start, k, step, cycles, amplitude)| {
            (0..cycles).prop_map(move |settle| SweepPlan {
                start_hz: start,
                end_hz: (start + step * k as f64).min(450.0) + 0.5,
                step_hz: step,
                cycles,
                amplitude,
                settle_cycles: settle,
            })
        });
    let any_plan = (value(), value(), value(), value(), 0u32..5, 0u32..5).prop_map(
        |(start_hz, end_hz, step_hz, amplitude, cycles, settle_cycles)| SweepPlan {
            start_hz,
            end_hz,
            step_hz,
            cycles,
            amplitude,
            settle_cycles,
        },
    );
    prop_oneof![3 => valid, 1 => any_plan]
}

#[test]
fn sweep_and_frf_estimate_never_panic() {
    let gain = prop_oneof![0.01..100.0f64, -100.0..-0.01f64];
    let ts = prop_oneof![4 => Just(1e-3), 1 => value()];
    run(
        256,
        (plan(), ts, gain, slice_of(64)),
        |(plan, ts, gain, noise), tally| {
            let valid = tally.note("SweepPlan::validate", plan.validate()).is_ok();
            let frequencies = tally.note("SweepPlan::frequencies", plan.frequencies());
            prop_assert_eq!(valid, frequencies.is_ok());
            if let Ok(f) = frequencies {
                prop_assert!(!f.is_empty() && f.iter().all(|x| x.is_finite() && *x > 0.0));
                prop_assert!(f.windows(2).all(|w| w[0] < w[1]));
            }
            let Ok(s) = tally.note("SweepPlan::schedule", plan.schedule(ts)) else {
                return Ok(());
            };
            prop_assert!(s.total_samples() > 0);
            prop_assert!(s.duration_s().is_finite() && s.duration_s() > 0.0);
            let u: Vec<f64> = s.generator().map(|smp| smp.value).collect();
            prop_assert_eq!(u.len() as u64, s.total_samples());
            prop_assert!(
                u.iter()
                    .all(|v| v.is_finite() && v.abs() <= plan.amplitude * (1.0 + 1e-12))
            );
            prop_assert!(s.value_at(0.37).is_none_or(|(_, v)| v.is_finite()));
            prop_assert!(s.value_at(f64::NAN).is_none());
            // The output is the input times a gain, with the random slice (mostly ordinary values,
            // sometimes NaN or huge) as a small disturbance cycled along it.
            let y: Vec<f64> = u
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    gain * (v + 1e-9 * noise.get(k % noise.len().max(1)).copied().unwrap_or(0.0))
                })
                .collect();
            if let Ok(points) = tally.note("estimate_frf", estimate_frf(&s, &u, &y)) {
                prop_assert_eq!(points.len(), s.steps().len());
                for p in points {
                    prop_assert!(p.mag_db.is_finite() && p.phase_deg.is_finite());
                    if noise.iter().all(|v| v.abs() <= 1e3) {
                        prop_assert!(
                            (p.mag_db - 20.0 * gain.abs().log10()).abs() < 1e-3,
                            "{:?}",
                            p
                        );
                    }
                }
            }
            // A record cut short by one sample loses at least the last step.
            if u.len() > 1
                && let Ok(points) = estimate_frf(&s, &u[..u.len() - 1], &y[..y.len() - 1])
            {
                prop_assert!(points.len() < s.steps().len());
            }
            Ok(())
        },
    );
}

#[test]
fn step_metrics_never_panic() {
    let inputs = (
        times_and_values(60),
        prop_oneof![4 => 1.0..100.0f64, 1 => value()],
        prop_oneof![4 => Just(0.0), 1 => value()],
        (
            prop_oneof![9 => 0.01..0.2f64, 1 => value()],
            prop_oneof![9 => 0.05..0.2f64, 1 => value()],
            prop_oneof![9 => 0.8..0.95f64, 1 => value()],
            prop_oneof![9 => 0.05..0.5f64, 1 => value()],
        ),
    );
    run(
        256,
        inputs,
        |((t, y), reference, step_time, (band, low, high, window)), tally| {
            if let Ok(m) = tally.note("step_metrics", step_metrics(&t, &y, reference, step_time)) {
                for v in [
                    m.initial_value,
                    m.peak_value,
                    m.peak_time_s,
                    m.overshoot_pct,
                ] {
                    prop_assert!(v.is_finite(), "{:?}", m);
                }
                for v in [
                    m.dead_time_s,
                    m.delay_time_s,
                    m.rise_time_s,
                    m.overshoot_final_pct,
                    m.settling_time_s,
                    m.steady_state_value,
                    m.steady_state_error,
                ] {
                    prop_assert!(v.is_none_or(|x| x.is_finite()), "{:?}", m);
                }
            }
            let opts = StepOptions {
                initial_value: None,
                departure: 0.02,
                rise_low: low,
                rise_high: high,
                settling_band: band,
                final_window: window,
            };
            let with = step_metrics_with(&t, &y, reference, step_time, &opts);
            if let Ok(m) = tally.note("step_metrics_with", with) {
                prop_assert!(m.overshoot_pct.is_finite() && m.peak_time_s.is_finite());
                prop_assert!(m.settling_time_s.is_none_or(|x| x.is_finite()));
                prop_assert!(m.rise_time_s.is_none_or(|x| x.is_finite() && x >= 0.0));
            }
            Ok(())
        },
    );
}

#[test]
fn indexes_and_accuracies_never_panic() {
    run(
        256,
        (times_and_values(60), period()),
        |((t, e), ts), tally| {
            if let Ok(p) = tally.note("performance_indexes", performance_indexes(&t, &e)) {
                for idx in PerformanceIndex::ALL {
                    prop_assert!(p.get(idx).is_finite(), "{}", idx.label());
                }
            }
            for idx in PerformanceIndex::ALL {
                if let Ok(v) = idx.evaluate(&t, &e) {
                    prop_assert!(v.is_finite() && v >= 0.0, "{}: {}", idx.label(), v);
                }
            }
            let uniform = performance_indexes_uniform(ts, &e);
            if let Ok(p) = tally.note("performance_indexes_uniform", uniform) {
                for idx in PerformanceIndex::ALL {
                    prop_assert!(p.get(idx).is_finite(), "{}", idx.label());
                }
            }
            if let Ok(a) = tally.note("stabilization_accuracy", stabilization_accuracy(ts, &e)) {
                prop_assert!(a.sigma_mrad.is_finite() && a.sigma_mrad >= 0.0);
                prop_assert!(a.peak_mrad.is_finite() && a.peak_mrad >= 0.0);
                prop_assert!(
                    a.removed_trend.slope.is_finite() && a.removed_trend.offset.is_finite()
                );
            }
            if let Ok(a) = tally.note("tracking_accuracy", tracking_accuracy(&e)) {
                prop_assert!(a.sigma_mrad.is_finite() && a.rms_mrad.is_finite());
                prop_assert!(a.mean_mrad.is_finite() && a.sigma_mrad >= 0.0);
            }
            Ok(())
        },
    );
}
