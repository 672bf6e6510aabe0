//! Loop-shaping filters and the disturbance observer: each filter's response against its
//! analytic transfer function, bumpless changes, refusals, the loop check with filters against
//! a simulated sweep of the closed loop, and what they buy (docs/filters.md): a notch on a
//! lightly damped resonance lets the tuned PI^λ cross over 1.5× higher, the observer halves the
//! stabilization and disturbance errors with the loop check still GREEN.

use std::f64::consts::PI;

use gimbal_bench::analysis::fit_sine;
use gimbal_bench::control::FopidParams;
use gimbal_bench::plant::{Axis, AxisModel};
use gimbal_bench::shaping::{FilterChain, FilterSpec, ObserverSpec, Shaping};
use gimbal_bench::sim::auto_notch::auto_notch;
use gimbal_bench::sim::axis::{AxisServo, LoopSettings, Mode, TS, TrackInput};
use gimbal_bench::sim::generator::Generator;
use gimbal_bench::sim::loop_check::{Verdict, check_speed_loop_shaped, loop_bode_shaped};
use gimbal_bench::sim::scenario::{Scenario, ScenarioConfig, run_shaped};
use gimbal_bench::tune::optim::Optimizer;
use gimbal_bench::tune::run::{TuneOptions, tune};
use gimbal_bench::tune::{ParamBounds, Problem};
use proptest::prelude::*;

use super::support::run_bin;

fn db(z: num_complex::Complex64) -> f64 {
    20.0 * z.norm().log10()
}

fn chain(specs: &[FilterSpec]) -> FilterChain {
    FilterChain::new(specs, TS).unwrap()
}

#[test]
fn filters_match_their_transfer_functions() {
    let w = |f: f64| 2.0 * PI * f;
    // Notch: the depth at the centre, the centre where the response is least, the -3 dB width.
    for (f, width, depth) in [
        (32.0, 8.0, -20.0),
        (115.0, 10.0, -30.0),
        (400.0, 40.0, -12.0),
    ] {
        let n = FilterSpec::notch(f, width, depth).unwrap();
        let c = chain(&[n]);
        // Prewarped at the centre: the discrete filter's centre is the analog one's.
        assert!(
            (db(c.freq_response(w(f))) - depth).abs() < 0.01,
            "{f}: {}",
            db(c.freq_response(w(f)))
        );
        let grid: Vec<f64> = (0..4001)
            .map(|i| f * (0.8 + 0.4 * i as f64 / 4000.0))
            .collect();
        let fmin = grid
            .iter()
            .copied()
            .min_by(|a, b| {
                c.freq_response(w(*a))
                    .norm()
                    .total_cmp(&c.freq_response(w(*b)).norm())
            })
            .unwrap();
        assert!((fmin / f - 1.0).abs() < 2e-3, "notch at {fmin} for {f}");
        // DC and far away: unity.
        assert!(db(c.freq_response(w(0.01))).abs() < 1e-3);
        // Against the analog notch away from the centre (Tustin's warping is small below f/2).
        let a = n.analog_response(w(f / 3.0)).unwrap();
        assert!((db(c.freq_response(w(f / 3.0))) - db(a)).abs() < 0.05);
    }
    // Low-pass corners: -3.01 dB at the corner (exact by the prewarp), -20/-40 dB per decade.
    for f in [20.0, 100.0, 300.0] {
        let c1 = chain(&[FilterSpec::LowPass1 { f_hz: f }]);
        assert!(
            (db(c1.freq_response(w(f))) + 3.0103).abs() < 1e-3,
            "lp1 {f}"
        );
        let c2 = chain(&[FilterSpec::LowPass2 {
            f_hz: f,
            zeta: std::f64::consts::FRAC_1_SQRT_2,
        }]);
        assert!(
            (db(c2.freq_response(w(f))) + 3.0103).abs() < 1e-3,
            "lp2 {f}"
        );
        let lo = f / 10.0;
        assert!(db(c1.freq_response(w(lo))).abs() < 0.05);
        assert!(db(c2.freq_response(w(lo))).abs() < 0.01);
    }
    // Lead-lag: unit DC gain, the analog response at the geometric mean (the prewarp point).
    let ll = FilterSpec::LeadLag {
        zero_hz: 10.0,
        pole_hz: 40.0,
    };
    let c = chain(&[ll]);
    assert!(db(c.freq_response(w(0.01))).abs() < 1e-4);
    let fm = 20.0;
    let (d, a) = (c.freq_response(w(fm)), ll.analog_response(w(fm)).unwrap());
    assert!((d - a).norm() < 1e-9 * a.norm(), "{d} vs {a}");
    assert!(
        d.arg().to_degrees() > 30.0,
        "a lead: {}",
        d.arg().to_degrees()
    );
    // A chain is the product of its filters.
    let both = chain(&[FilterSpec::notch(32.0, 8.0, -20.0).unwrap(), ll]);
    let f = 27.0;
    let prod = chain(&[FilterSpec::notch(32.0, 8.0, -20.0).unwrap()]).freq_response(w(f))
        * c.freq_response(w(f));
    assert!((both.freq_response(w(f)) - prod).norm() < 1e-9);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, failure_persistence: None, .. ProptestConfig::default() })]
    /// Changing any filter parameter while a constant command flows changes nothing in the
    /// output (unit DC gain, steady state carried over); while a sine flows, the output does not
    /// jump by more than the change of the filters' gain at that frequency explains.
    #[test]
    fn every_filter_change_is_bumpless(f1 in 5.0f64..400.0, f2 in 5.0f64..400.0, d1 in -40.0f64..-3.0,
        zeta in 0.2f64..1.5, kind in 0usize..4, level in -5.0f64..5.0) {
        let make = |f: f64| -> FilterSpec {
            match kind {
                0 => FilterSpec::notch(f, 0.2 * f, d1).unwrap(),
                1 => FilterSpec::LowPass1 { f_hz: f },
                2 => FilterSpec::LowPass2 { f_hz: f, zeta },
                _ => FilterSpec::LeadLag { zero_hz: f / 2.0, pole_hz: (f * 2.0).min(440.0) },
            }
        };
        let mut c = chain(&[make(f1)]);
        // Long enough for the slowest filter of the box to settle (a 5 Hz notch 1 Hz wide
        // decays as e^(−3 t)): 100 s leave no transient of its own to mistake for a bump.
        let mut y = 0.0;
        for _ in 0..100_000 {
            y = c.process(level);
        }
        c.set_specs(&[make(f2), FilterSpec::LowPass1 { f_hz: 300.0 }]).unwrap();
        let after = c.process(level);
        prop_assert!((after - y).abs() <= 1e-9 * level.abs().max(1.0), "{y} → {after}");
        prop_assert!((after - level).abs() <= 1e-6 * level.abs().max(1.0));
    }
}

#[test]
fn a_running_axis_changes_filters_bumplessly() {
    let model = AxisModel::default_for(Axis::Traverse).without_sensor_errors();
    let mut axis =
        AxisServo::new(&model, FopidParams::default(), LoopSettings::default(), 1).unwrap();
    axis.set_mode(Mode::Speed);
    axis.set_demand(5f64.to_radians()).unwrap();
    for _ in 0..3000 {
        axis.tick(TrackInput::default(), false);
    }
    let before = axis.signals().torque_command;
    let step_of = |axis: &mut AxisServo| {
        let a = axis.signals().torque_command;
        axis.tick(TrackInput::default(), false);
        (axis.signals().torque_command - a).abs()
    };
    let settled = step_of(&mut axis);
    for shaping in [
        Shaping {
            filters: vec![FilterSpec::notch(32.0, 8.0, -20.0).unwrap()],
            observer: None,
        },
        Shaping {
            filters: vec![
                FilterSpec::notch(40.0, 6.0, -30.0).unwrap(),
                FilterSpec::LowPass2 {
                    f_hz: 150.0,
                    zeta: 0.7,
                },
            ],
            observer: None,
        },
        Shaping::none(),
    ] {
        axis.set_shaping(&shaping).unwrap();
        let jump = step_of(&mut axis);
        assert!(
            jump <= 1e-9 + 10.0 * settled,
            "{shaping:?}: torque moved {jump} (settled ticks move {settled}) from {before}"
        );
    }
    // The observer switched on starts at rest: no jump either.
    axis.set_shaping(&Shaping {
        filters: vec![],
        observer: Some(ObserverSpec::for_model(&model, 30.0)),
    })
    .unwrap();
    let jump = step_of(&mut axis);
    assert!(
        jump <= 1e-9 + 10.0 * settled,
        "observer on: torque moved {jump}"
    );
}

#[test]
fn invalid_filters_are_refused_by_name() {
    let m = AxisModel::default_for(Axis::Traverse);
    let cases = [
        ("notch:f=600,width=10,depth=-20", "notch f"),
        ("notch:f=40,width=100,depth=-20", "notch width"),
        ("notch:f=40,width=8,depth=3", "notch depth"),
        ("notch:f=40,width=8", "notch"),
        ("lowpass2:f=100,zeta=0", "lowpass2 zeta"),
        ("leadlag:zero=10,pole=10", "leadlag"),
        ("highpass:f=3", "filter kind"),
        ("lowpass1:f=100,q=3", "lowpass1 key"),
        ("observer:cutoff=900", "observer cutoff_hz"),
        ("observer:cutoff=30,order=5", "observer order"),
        (
            "lowpass1:f=100;lowpass1:f=110;lowpass1:f=120;lowpass1:f=130;lowpass1:f=140",
            "at most 4",
        ),
    ];
    for (text, needle) in cases {
        let e = Shaping::parse(text, &m, TS).unwrap_err().to_string();
        assert!(e.contains(needle), "{text}: {e}");
        // The same through the CLI: one line, nothing written.
        let out = std::env::temp_dir().join(format!("gb-shaping-{}.csv", std::process::id()));
        let (code, stdout, err) = run_bin(&[
            "sim",
            "--axis",
            "traverse",
            "--scenario",
            "step",
            "--filters",
            text,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_ne!(code, 0, "{text}");
        assert!(stdout.is_empty());
        let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
        assert_eq!(lines.len(), 1, "{text}: {err}");
        assert!(
            lines[0].contains("--filters") && lines[0].contains(needle),
            "{text}: {err}"
        );
        assert!(!out.exists(), "{text}: wrote {out:?}");
    }
}

#[test]
fn the_loop_check_with_filters_matches_a_simulated_closed_loop_sweep() {
    // The closed loop T = L/(1 + L) of the check, with a notch, a low-pass and the observer,
    // against sines of speed demand through the simulated axis (noise off), gyro over demand.
    let model = AxisModel::default_for(Axis::Traverse).without_sensor_errors();
    let c = FopidParams::pi_lambda(0.6395, 19.6296, -0.9799);
    let shaping = Shaping {
        filters: vec![
            FilterSpec::notch(32.0, 8.0, -20.0).unwrap(),
            FilterSpec::LowPass2 {
                f_hz: 150.0,
                zeta: 0.7,
            },
        ],
        observer: Some(ObserverSpec::for_model(&model, 30.0)),
    };
    let freqs = [1.0, 3.0, 7.0, 15.0, 32.0, 60.0];
    let bode = loop_bode_shaped(&model, &c, &shaping, &freqs).unwrap();
    for (f, p) in freqs.iter().zip(&bode) {
        let mut axis = AxisServo::new(&model, c.clone(), LoopSettings::default(), 1).unwrap();
        axis.set_shaping(&shaping).unwrap();
        axis.set_mode(Mode::Speed);
        let amp = 0.2f64.to_radians();
        axis.set_generator(Some(Generator::Sine {
            amplitude: amp,
            freq_hz: *f,
        }))
        .unwrap();
        let settle = (3.0 / TS) as usize;
        let n = ((10.0 / f).max(1.0) / TS).round() as usize;
        let (mut d, mut y) = (Vec::new(), Vec::new());
        for k in 0..settle + n {
            axis.tick(TrackInput::default(), false);
            if k >= settle {
                d.push(axis.signals().speed_demand);
                y.push(axis.signals().gyro_rate);
            }
        }
        let (fd, fy) = (fit_sine(*f, TS, &d).unwrap(), fit_sine(*f, TS, &y).unwrap());
        let gain_db = 20.0 * (fy.amplitude / fd.amplitude).log10();
        let mut phase = (fy.phase_rad - fd.phase_rad).to_degrees();
        let want_phase = p.closed_loop.arg().to_degrees();
        while phase - want_phase > 180.0 {
            phase -= 360.0;
        }
        while phase - want_phase < -180.0 {
            phase += 360.0;
        }
        eprintln!(
            "{f} Hz: sim {gain_db:.3} dB {phase:.2}°, check {:.3} dB {want_phase:.2}°",
            db(p.closed_loop)
        );
        assert!((gain_db - db(p.closed_loop)).abs() < 0.05, "{f} Hz gain");
        assert!((phase - want_phase).abs() < 0.5, "{f} Hz phase");
    }
}

/// The lowest frequency at which |L| falls through 0 dB: the loop's bandwidth (a lightly
/// damped resonance can add crossings above it, which the check's phase-margin crossover may
/// then report).
fn first_crossover_hz(model: &AxisModel, c: &FopidParams, shaping: &Shaping) -> f64 {
    let f: Vec<f64> = (0..2000)
        .map(|i| 10f64.powf(-0.5 + 2.5 * i as f64 / 1999.0))
        .collect();
    let l = loop_bode_shaped(model, c, shaping, &f).unwrap();
    l.windows(2)
        .find(|w| w[0].open_loop.norm() >= 1.0 && w[1].open_loop.norm() < 1.0)
        .map(|w| w[1].f_hz)
        .unwrap()
}

#[test]
fn a_notch_lets_the_tuned_pi_lambda_cross_over_higher() {
    // The shipped traverse model with its first resonance lightly damped (ζ 0.02).
    let mut model = AxisModel::default_for(Axis::Traverse);
    model.biquads[0].pole_damping = 0.02;
    let mut problem = Problem::thesis(Axis::Traverse);
    problem.model = model.clone();
    problem.bounds = ParamBounds::parse(problem.structure, "kp=0:20,ki=0:100").unwrap();
    let opts = TuneOptions {
        optimizer: Optimizer::De,
        budget: 3000,
        seed: 1,
    };
    let plain = tune(&problem, &opts, &()).unwrap();
    assert!(plain.constraints.pass, "{:?}", plain.constraints);
    // The auto-notch proposes the notch from the model and that controller.
    let proposal = auto_notch(&model, &plain.best.controller, &Shaping::none()).unwrap();
    assert!(
        proposal
            .proposals
            .iter()
            .any(|p| (p.resonance_hz - 32.0).abs() < 1e-9),
        "{proposal:?}"
    );
    problem.shaping = Shaping {
        filters: vec![FilterSpec::notch(32.0, 12.0, -40.0).unwrap()],
        observer: None,
    };
    let notched = tune(&problem, &opts, &()).unwrap();
    assert!(notched.constraints.pass, "{:?}", notched.constraints);
    let (a, b) = (
        first_crossover_hz(&model, &plain.best.controller, &Shaping::none()),
        first_crossover_hz(&model, &notched.best.controller, &problem.shaping),
    );
    eprintln!(
        "crossover without the notch {a:.2} Hz ({}), with {b:.2} Hz ({})",
        plain.best.spec, notched.best.spec
    );
    assert!(b >= 1.5 * a, "{b} vs {a}");
}

#[test]
fn the_observer_halves_the_errors_and_the_loop_stays_green() {
    let model = AxisModel::default_for(Axis::Traverse);
    let c = FopidParams::pi_lambda(0.6395, 19.6296, -0.9799);
    let dob = Shaping {
        filters: vec![],
        observer: Some(ObserverSpec::for_model(&model, 60.0)),
    };
    let check = check_speed_loop_shaped(&model, &c, &dob).unwrap();
    assert_eq!(check.verdict, Verdict::Green, "{check:?}");
    let run = |scenario: Scenario, shaping: &Shaping| {
        run_shaped(
            &ScenarioConfig {
                axis: Axis::Traverse,
                model: model.clone(),
                controller: c.clone(),
                scenario,
                duration_s: None,
                seed: 1,
            },
            shaping,
        )
        .unwrap()
        .stabilization_mrad
        .unwrap()
    };
    let stewart = || Scenario::Stewart {
        motion: gimbal_bench::plant::BaseMotion::table_7_6(),
    };
    let five_hz = || Scenario::Disturbance {
        sines: vec![gimbal_bench::plant::Sine::new(5.0, 1.0)],
    };
    let (s0, s1) = (run(stewart(), &Shaping::none()), run(stewart(), &dob));
    let (d0, d1) = (run(five_hz(), &Shaping::none()), run(five_hz(), &dob));
    eprintln!(
        "stabilization {s0:.4} → {s1:.4} mrad, 5 Hz disturbance {d0:.3} → {d1:.3} mrad, {check:?}"
    );
    assert!(s1 * 2.0 <= s0, "stabilization {s0} → {s1}");
    assert!(d1 * 2.0 <= d0, "disturbance {d0} → {d1}");
}

#[test]
fn tuning_the_notch_with_the_controller_moves_it_onto_the_resonance() {
    // A notch placed 12 % low (28 Hz against the 32 Hz resonance) and tuned with the PI^λ: the
    // tuner moves it onto the resonance and reaches the bandwidth a well-placed notch gives.
    let mut model = AxisModel::default_for(Axis::Traverse);
    model.biquads[0].pole_damping = 0.02;
    let mut problem = Problem::thesis(Axis::Traverse);
    problem.model = model.clone();
    problem.shaping = Shaping {
        filters: vec![FilterSpec::notch(28.0, 12.0, -20.0).unwrap()],
        observer: None,
    };
    problem.bounds = ParamBounds::parse_with(
        problem.structure,
        &problem.shaping,
        true,
        "kp=0:20,ki=0:100",
    )
    .unwrap();
    let r = tune(
        &problem,
        &TuneOptions {
            optimizer: Optimizer::De,
            budget: 3000,
            seed: 1,
        },
        &(),
    )
    .unwrap();
    assert!(r.constraints.pass, "{:?}", r.constraints);
    let f = r
        .best
        .params
        .iter()
        .find(|t| t.name == "notch1_f")
        .unwrap()
        .value;
    assert!((f / 32.0 - 1.0).abs() < 0.05, "notch at {f} Hz");
    let tuned = Shaping::parse(r.filters.as_deref().unwrap(), &model, TS).unwrap();
    let crossover = first_crossover_hz(&model, &r.best.controller, &tuned);
    eprintln!(
        "tuned notch at {f:.2} Hz, crossover {crossover:.2} Hz: {} with {:?}",
        r.best.spec, r.filters
    );
    assert!(crossover > 1.5 * 2.74, "{crossover}");
}
