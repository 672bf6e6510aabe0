//! The time-domain plant against the analytic frequency response (open-loop torque sines),
//! and the gyro's asynchronous clock producing the saw-tooth phase of thesis 4.3.1.

use std::f64::consts::PI;

use gimbal_bench::plant::{Axis, AxisModel, AxisPlant, PlantConfig};
use num_complex::Complex64;

/// The thesis's linear model without sensor errors; the cable coupling off so the 1/(Js)
/// integrator is pure and its start-up offset is a constant (orthogonal to the sine over an
/// integer number of periods).
fn linear_model(axis: Axis) -> AxisModel {
    let mut m = AxisModel::default_for(axis)
        .linear()
        .without_sensor_errors();
    m.base_coupling.enabled = false;
    m
}

/// Gain/phase of (true rate, gyro rate) per torque command at `f_hz`, measured by correlating
/// over 1 s (an integer number of periods) after 1 s of settling.
fn measure(model: &AxisModel, config: PlantConfig, f_hz: f64, amp: f64) -> (Complex64, Complex64) {
    let mut p = AxisPlant::new(model, config).unwrap();
    let dt = config.dt_s;
    let w = 2.0 * PI * f_hz;
    let settle = (1.0 / dt).round() as usize;
    let n = (1.0 / dt).round() as usize;
    let (mut u_ph, mut y_ph, mut g_ph) = (
        Complex64::new(0.0, 0.0),
        Complex64::new(0.0, 0.0),
        Complex64::new(0.0, 0.0),
    );
    for k in 0..settle + n {
        let t = k as f64 * dt;
        let u = amp * (w * t).sin();
        if k >= settle {
            u_ph += u * Complex64::from_polar(1.0, -w * t);
        }
        p.step(u);
        // Output read after the step, at time (k+1) dt, paired with the command of that index.
        let t1 = (k + 1) as f64 * dt;
        if k + 1 >= settle && k + 1 < settle + n {
            y_ph += p.true_rate_rad_s() * Complex64::from_polar(1.0, -w * t1);
            g_ph += p.gyro_rate_rad_s() * Complex64::from_polar(1.0, -w * t1);
        }
    }
    (y_ph / u_ph, g_ph / u_ph)
}

fn db(z: Complex64) -> f64 {
    20.0 * z.norm().log10()
}

fn phase_err_deg(a: Complex64, b: Complex64) -> f64 {
    (a / b).arg().to_degrees()
}

#[test]
fn open_loop_sines_match_the_sampled_frequency_response() {
    let mut worst_db: f64 = 0.0;
    let mut worst_deg: f64 = 0.0;
    for axis in Axis::ALL {
        let model = linear_model(axis);
        for substeps in [4, 8, 3] {
            let config = PlantConfig {
                dt_s: 1e-3,
                substeps,
                seed: 1,
            };
            for f in [5.0, 20.0, 50.0, 110.0, 150.0] {
                let (y, g) = measure(&model, config, f, 1.0);
                // Analytic: G(s) with the 1 ms zero-order hold on the command and the output
                // sampled at the tick (aliases summed), independent of the simulator's matrices.
                let expect = model.sampled_frequency_response(2.0 * PI * f, 1e-3, 0.0, 4000);
                for (name, got) in [("true rate", y), ("gyro", g)] {
                    let e_db = (db(got) - db(expect)).abs();
                    let e_deg = phase_err_deg(got, expect).abs();
                    assert!(
                        e_db < 0.1 && e_deg < 1.0,
                        "{axis} {substeps} substeps {f} Hz {name}: {e_db} dB {e_deg}°"
                    );
                    worst_db = worst_db.max(e_db);
                    worst_deg = worst_deg.max(e_deg);
                }
            }
        }
    }
    println!("FRF agreement: worst {worst_db:.3e} dB, {worst_deg:.3e} deg");
}

#[test]
fn fine_tick_matches_the_continuous_frequency_response() {
    // At a 0.1 ms tick the hold is nearly transparent: compare with the continuous G(jω) times
    // the hold's own e^{-jωT/2} sinc, aliases being negligible there (< 1e-4 dB).
    let model = linear_model(Axis::Traverse);
    let config = PlantConfig {
        dt_s: 1e-4,
        substeps: 1,
        seed: 1,
    };
    for f in [5.0, 50.0, 150.0] {
        let w = 2.0 * PI * f;
        let (y, _) = measure(&model, config, f, 1.0);
        let hold = (Complex64::new(1.0, 0.0) - Complex64::from_polar(1.0, -w * 1e-4))
            / Complex64::new(0.0, w * 1e-4);
        let expect = model.frequency_response(w) * hold;
        let (e_db, e_deg) = ((db(y) - db(expect)).abs(), phase_err_deg(y, expect).abs());
        assert!(e_db < 0.01 && e_deg < 0.1, "{f} Hz: {e_db} dB {e_deg}°");
    }
}

/// One stepped-sine sweep (25 cycles per frequency, thesis table 4.1 style) of the traverse
/// with the gyro on `period_s`: per frequency, the phase of the gyro reading relative to the
/// true rate at the tick, the phase predicted from the read samples' ages, and the number of
/// ticks whose read sample index advanced by 2 (skipped sample) or by 0 (repeated sample).
struct Sweep {
    freqs: Vec<f64>,
    phase_deg: Vec<f64>,
    predicted_deg: Vec<f64>,
    skips: usize,
    repeats: usize,
    duration_s: f64,
}

fn gyro_clock_sweep(period_s: f64) -> Sweep {
    let mut model = linear_model(Axis::Traverse);
    model.gyro.period_s = period_s;
    let mut p = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    let dt = 1e-3;
    let mut phase: f64 = 0.0;
    let mut out = Sweep {
        freqs: vec![],
        phase_deg: vec![],
        predicted_deg: vec![],
        skips: 0,
        repeats: 0,
        duration_s: 0.0,
    };
    let mut last_index: Option<u64> = None;
    let mut f = 100.0;
    while f <= 150.0 + 1e-9 {
        let w = 2.0 * PI * f;
        let ticks = (25.0 / f / dt).round() as usize;
        let (mut yt, mut yg, mut pred) = (
            Complex64::new(0.0, 0.0),
            Complex64::new(0.0, 0.0),
            Complex64::new(0.0, 0.0),
        );
        for _ in 0..ticks {
            p.step(7.5 * phase.sin());
            phase += w * dt;
            let t = p.time_s();
            let rot = Complex64::from_polar(1.0, -w * t);
            yt += p.true_rate_rad_s() * rot;
            yg += p.gyro_rate_rad_s() * rot;
            let s = p.gyro_sample().unwrap();
            pred += Complex64::from_polar(1.0, -w * (t - s.time_s));
            if let Some(prev) = last_index {
                match s.index - prev {
                    0 => out.repeats += 1,
                    1 => {}
                    2 => out.skips += 1,
                    d => panic!("read index advanced by {d}"),
                }
            }
            last_index = Some(s.index);
        }
        out.freqs.push(f);
        out.phase_deg.push((yg / yt).arg().to_degrees());
        out.predicted_deg.push(pred.arg().to_degrees());
        f += 0.25;
    }
    out.duration_s = p.time_s();
    out
}

fn jumps(v: &[f64]) -> Vec<f64> {
    v.windows(2).map(|w| w[1] - w[0]).collect()
}

#[test]
fn gyro_on_the_servo_clock_has_no_phase_artifact() {
    let s = gyro_clock_sweep(1.000e-3);
    assert_eq!((s.skips, s.repeats), (0, 0));
    let worst = s.phase_deg.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    assert!(worst < 0.01, "phase artifact {worst}° with a 1.000 ms gyro");
}

#[test]
fn fast_gyro_clock_gives_the_saw_tooth_of_section_4_3_1() {
    let s = gyro_clock_sweep(0.999e-3);
    // Mechanism: the 0.999 ms gyro gains one sample per 999 servo ticks, so the 1 kHz reader
    // skips one sample about every second; the read sample's age ramps 0 → 1 ms and resets.
    let expected_skips = s.duration_s * (1.0 / 0.999e-3 - 1.0 / 1e-3);
    assert!(
        (s.skips as f64 - expected_skips).abs() <= 1.0,
        "{} skips, expected {expected_skips}",
        s.skips
    );
    assert_eq!(s.repeats, 0);
    // The measured phase is that of the mean sample age: −ω·age, window by window.
    for ((f, m), p) in s.freqs.iter().zip(&s.phase_deg).zip(&s.predicted_deg) {
        assert!(
            (m - p).abs() < 1.0,
            "{f} Hz: measured {m}° vs age-predicted {p}°"
        );
    }
    // Saw-tooth: a large spread growing with frequency, slow downward ramps and sudden
    // upward jumps (fast gyro: "downward triangles, then a positive jump").
    let spread = |lo: f64, hi: f64| {
        let v: Vec<f64> = s
            .freqs
            .iter()
            .zip(&s.phase_deg)
            .filter(|(f, _)| **f >= lo && **f < hi)
            .map(|(_, p)| *p)
            .collect();
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    let (low, high) = (spread(100.0, 110.0), spread(140.0, 150.01));
    assert!(
        low > 20.0 && high > low * 1.2,
        "spread {low}° at 100-110 Hz, {high}° at 140-150 Hz"
    );
    let d = jumps(&s.phase_deg);
    let up = d.iter().filter(|j| **j > 10.0).count();
    let down = d.iter().filter(|j| **j < -10.0).count();
    assert!(
        up as f64 >= 0.5 * expected_skips && down == 0,
        "{up} upward, {down} downward jumps"
    );
}

#[test]
fn slow_gyro_clock_turns_the_saw_tooth_over() {
    let s = gyro_clock_sweep(1.001e-3);
    let expected_repeats = s.duration_s * (1.0 / 1e-3 - 1.0 / 1.001e-3);
    assert!(
        (s.repeats as f64 - expected_repeats).abs() <= 1.0,
        "{} repeats vs {expected_repeats}",
        s.repeats
    );
    assert_eq!(s.skips, 0);
    let d = jumps(&s.phase_deg);
    let up = d.iter().filter(|j| **j > 10.0).count();
    let down = d.iter().filter(|j| **j < -10.0).count();
    assert!(
        down as f64 >= 0.5 * expected_repeats && up == 0,
        "{up} upward, {down} downward jumps"
    );
}
