//! Identification recovers a known model: a traverse model with its own J, delay, three
//! bi-quads (frequencies and dampings none of the shipped ones), swept on the simulator with
//! its sensor noise on, is identified back within the tolerances (J 2 %, each
//! frequency 1 %, T_d 0.2 ms, the identified FRF within 1 dB / 5° of the true one over the
//! band); and `gimbal-bench ident` writes that model from the sweep's JSON, or refuses bad
//! input with one line and writes nothing.

use std::f64::consts::PI;

use gimbal_bench::analysis::frf::FrfPoint;
use gimbal_bench::analysis::sweep::SweepPlan;
use gimbal_bench::control::spec::parse_controller;
use gimbal_bench::ident::{FitOptions, identify};
use gimbal_bench::plant::{Axis, AxisModel, Biquad};
use gimbal_bench::sim::generator::SweepLoop;
use gimbal_bench::sim::scenario::{self, Scenario, ScenarioConfig};

use crate::support::run_bin;

/// The model to recover (`support::recovery_model`).
fn truth() -> AxisModel {
    crate::support::recovery_model()
}

/// An open-loop torque sweep of `model` on the simulator, 5–200 Hz in 0.5 Hz steps, the
/// thesis's 25 cycles a step. The 15 settling cycles matter: the 104 Hz resonance (ζ 0.035)
/// rings with a time constant 1/(ζω) = 44 ms, and with only 3 settling cycles (29 ms) its
/// transient biases the FRF there, which the fit then reads as 0.7 % higher frequencies and
/// 15 % higher dampings (measured).
fn sweep(model: &AxisModel) -> Vec<FrfPoint> {
    sweep_in(model, SweepLoop::OpenTorque, 7.5)
}

/// The same sweep in either loop: `amplitude` Nm (open torque) or rad/s (closed speed loop).
fn sweep_in(model: &AxisModel, sweep_loop: SweepLoop, amplitude: f64) -> Vec<FrfPoint> {
    let plan = SweepPlan {
        start_hz: 5.0,
        end_hz: 200.0,
        step_hz: 0.5,
        cycles: 25,
        amplitude,
        settle_cycles: 15,
    };
    let r = scenario::run(&ScenarioConfig {
        axis: Axis::Traverse,
        model: model.clone(),
        controller: parse_controller("pi:kp=0.6562,ki=19.998").unwrap(),
        scenario: Scenario::Sweep { plan, sweep_loop },
        duration_s: None,
        seed: 7,
    })
    .unwrap();
    r.frf.unwrap()
}

#[test]
fn a_three_biquad_model_is_recovered_from_its_noisy_sweep() {
    let truth = truth();
    let frf = sweep(&truth);
    let fit = identify(
        &frf,
        &AxisModel::default_for(Axis::Traverse),
        &FitOptions::default(),
    )
    .unwrap();
    let (m, r) = (&fit.model, &fit.report);
    println!(
        "{} bi-quads ({}); rms {:.4} dB {:.3}°, {} iterations, {:.3} s",
        r.biquads, r.biquads_reason, r.residual.rms_db, r.residual.rms_deg, r.iterations, r.wall_s
    );
    assert_eq!(r.biquads, 3, "{}", r.biquads_reason);
    let j_err = m.inertia_kg_m2 / truth.inertia_kg_m2 - 1.0;
    let td_err = m.delay_s - truth.delay_s;
    println!("J {:+.3} %, T_d {:+.4} ms", 100.0 * j_err, 1e3 * td_err);
    assert!(
        j_err.abs() < 0.02,
        "J {} vs {}",
        m.inertia_kg_m2,
        truth.inertia_kg_m2
    );
    assert!(
        td_err.abs() < 2e-4,
        "T_d {} vs {}",
        m.delay_s,
        truth.delay_s
    );
    for (g, t) in m.biquads.iter().zip(&truth.biquads) {
        let (ez, ep) = (
            g.zero_freq_hz / t.zero_freq_hz - 1.0,
            g.pole_freq_hz / t.pole_freq_hz - 1.0,
        );
        println!(
            "{:.2}/{:.2} Hz (ζ {:.3}/{:.3}) for {}/{} (ζ {}/{}): {:+.3} % / {:+.3} %",
            g.zero_freq_hz,
            g.pole_freq_hz,
            g.zero_damping,
            g.pole_damping,
            t.zero_freq_hz,
            t.pole_freq_hz,
            t.zero_damping,
            t.pole_damping,
            100.0 * ez,
            100.0 * ep
        );
        assert!(ez.abs() < 0.01 && ep.abs() < 0.01, "{g:?} vs {t:?}");
    }
    // The identified sampled FRF against the true one over the band.
    let (mut worst_db, mut worst_deg) = (0.0f64, 0.0f64);
    for k in 0..=390 {
        let w = 2.0 * PI * (5.0 + 0.5 * k as f64);
        let q = m.sampled_frequency_response(w, 1e-3, 0.0, 20)
            / truth.sampled_frequency_response(w, 1e-3, 0.0, 20);
        worst_db = worst_db.max((20.0 * q.norm().log10()).abs());
        worst_deg = worst_deg.max(q.arg().to_degrees().abs());
    }
    println!("identified vs true FRF: worst {worst_db:.4} dB, {worst_deg:.3}°");
    assert!(
        worst_db < 1.0 && worst_deg < 5.0,
        "{worst_db} dB, {worst_deg}°"
    );
}

/// With the speed loop closed (the table 6.1 IOC), the plant FRF is torque command → gyro rate
/// estimated inside the loop. The torque the loop puts into the plant falls with frequency (the
/// demand passes through C, not 7.5 Nm), so the gyro noise fed back through the loop is a
/// larger share of the output there: coherence falls from 0.993 or more at 5–15 Hz to 0.77 near
/// 200 Hz (0.24 at its lowest) at a 0.05 rad/s demand, and the fit, weighted by it, still finds J and the three
/// resonances. Ten times less demand buries the FRF in that noise (coherence below 0.5 almost
/// everywhere): refused, no model.
#[test]
fn a_closed_loop_sweep_identifies_the_plant_or_is_refused_when_noise_buries_it() {
    let truth = truth();
    let frf = sweep_in(&truth, SweepLoop::ClosedSpeed, 0.05);
    let coherence_low = frf
        .iter()
        .rev()
        .take(20)
        .map(|p| p.coherence)
        .fold(1.0, f64::min);
    let coherence_high = frf.iter().take(20).map(|p| p.coherence).fold(1.0, f64::min);
    println!(
        "closed loop 0.05 rad/s: coherence ≥ {coherence_high:.3} over 5–15 Hz, down to {coherence_low:.3} near 200 Hz"
    );
    assert!(
        coherence_high > 0.99 && coherence_low < 0.9,
        "{coherence_high} {coherence_low}"
    );
    let base = AxisModel::default_for(Axis::Traverse);
    let fit = identify(&frf, &base, &FitOptions::default()).unwrap();
    let m = &fit.model;
    println!(
        "{} bi-quads, rms {:.3} dB / {:.2}°, J {:+.3} %, T_d {:+.4} ms",
        fit.report.biquads,
        fit.report.residual.rms_db,
        fit.report.residual.rms_deg,
        100.0 * (m.inertia_kg_m2 / truth.inertia_kg_m2 - 1.0),
        1e3 * (m.delay_s - truth.delay_s)
    );
    assert!((m.inertia_kg_m2 / truth.inertia_kg_m2 - 1.0).abs() < 0.02);
    assert!((m.delay_s - truth.delay_s).abs() < 2e-4);
    // Every true anti-resonance and resonance has an identified one within 1 % (a fourth,
    // near-cancelling section may fit the noisy top of the band).
    let nearest = |f: f64, of: &dyn Fn(&Biquad) -> f64| {
        m.biquads.iter().map(of).fold(f64::INFINITY, |best, g| {
            if (g / f - 1.0).abs() < (best / f - 1.0).abs() {
                g
            } else {
                best
            }
        })
    };
    for t in &truth.biquads {
        let (z, p) = (
            nearest(t.zero_freq_hz, &|b| b.zero_freq_hz),
            nearest(t.pole_freq_hz, &|b| b.pole_freq_hz),
        );
        println!(
            "{}/{} Hz → {z:.2}/{p:.2} Hz",
            t.zero_freq_hz, t.pole_freq_hz
        );
        assert!(
            (z / t.zero_freq_hz - 1.0).abs() < 0.01,
            "zero {z} for {t:?}"
        );
        assert!(
            (p / t.pole_freq_hz - 1.0).abs() < 0.01,
            "pole {p} for {t:?}"
        );
    }
    let buried = sweep_in(&truth, SweepLoop::ClosedSpeed, 0.005);
    let e = identify(&buried, &base, &FitOptions::default())
        .unwrap_err()
        .to_string();
    println!("0.005 rad/s: {e}");
    assert!(
        e.contains("no model written") && e.contains("coherence below 0.5"),
        "{e}"
    );
}

#[test]
fn ident_writes_the_model_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let frf = sweep(&truth());
    let json = serde_json::json!({ "simulated_s": 1.0, "frf": frf }).to_string();
    std::fs::write(d("sweep.json"), &json).unwrap();
    let (code, out, err) = run_bin(&[
        "ident",
        "--frf",
        &d("sweep.json"),
        "--axis",
        "traverse",
        "--out",
        &d("m.json"),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["fit"]["biquads"], 3);
    let params = v["fit"]["parameters"].as_array().unwrap();
    assert_eq!(params.len(), 2 + 4 * 3);
    assert!(
        params
            .iter()
            .all(|p| p["std_error"].as_f64().is_some_and(|s| s > 0.0))
    );
    let model = AxisModel::load(d("m.json")).unwrap();
    assert_eq!(model.biquads.len(), 3);
    assert!(model.sources["inertia_kg_m2"].contains("identified"));
    // What a sweep cannot see comes from the base model.
    let base = AxisModel::default_for(Axis::Traverse);
    assert_eq!(model.actuator, base.actuator);
    assert_eq!(model.gyro, base.gyro);
    // Never overwritten.
    let before = std::fs::read(d("m.json")).unwrap();
    let (code, _, err) = run_bin(&[
        "ident",
        "--frf",
        &d("sweep.json"),
        "--axis",
        "traverse",
        "--out",
        &d("m.json"),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("exists"), "{err}");
    assert_eq!(std::fs::read(d("m.json")).unwrap(), before);
    // Bad input: one line naming what is wrong, no model written.
    let few = serde_json::to_string(&frf[..5]).unwrap();
    std::fs::write(d("few.json"), few).unwrap();
    let deaf: Vec<FrfPoint> = frf
        .iter()
        .map(|p| FrfPoint {
            coherence: 0.0,
            ..*p
        })
        .collect();
    std::fs::write(d("deaf.json"), serde_json::to_string(&deaf).unwrap()).unwrap();
    let flat: Vec<FrfPoint> = frf
        .iter()
        .map(|p| FrfPoint {
            mag_db: -20.0,
            ..*p
        })
        .collect();
    std::fs::write(d("flat.json"), serde_json::to_string(&flat).unwrap()).unwrap();
    std::fs::write(
        d("nan.csv"),
        "f_hz,mag_db,phase_deg\n5,NaN,-90\n6,-20,-91\n",
    )
    .unwrap();
    let cases: [(&[&str], &str); 7] = [
        (&["--frf", &d("few.json")], "at least 8"),
        (&["--frf", &d("deaf.json")], "coherence"),
        (&["--frf", &d("flat.json")], "flat"),
        (&["--frf", &d("nan.csv")], "finite magnitude"),
        (&["--frf", &d("sweep.json"), "--band", "300:400"], "band"),
        (
            &[
                "--frf",
                &d("sweep.json"),
                "--biquads",
                "2",
                "--init",
                "40:47",
            ],
            "as many pairs",
        ),
        (&["--frf", &d("missing.json")], "missing.json"),
    ];
    for (extra, says) in cases {
        let mut args = vec!["ident", "--axis", "traverse", "--out"];
        let out = d("bad.json");
        args.push(&out);
        args.extend_from_slice(extra);
        let (code, stdout, err) = run_bin(&args);
        assert_ne!(code, 0, "{extra:?}: {stdout}");
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: {err}");
        assert!(err.contains(says), "{extra:?}: {err}");
        assert!(
            !dir.path().join("bad.json").exists(),
            "{extra:?} wrote a model"
        );
    }
}

/// `validate`: speed steps recorded on the simulator running the true model are predicted by the
/// true model within a few % (what is left is the recorded gyro noise, fed back through the loop
/// on the bench and absent from the noise-free replay), and visibly worse by the shipped model,
/// whose J and resonances are not the axis's. Then the CLI on the same session.
#[test]
fn validate_predicts_recorded_steps_on_the_true_model_and_not_on_another() {
    use gimbal_bench::ident::validate;
    use gimbal_bench::link::{Client, ClientConfig, DeviceServer, ServerConfig, in_process_pair};
    use gimbal_bench::session::SessionReader;
    use gimbal_bench::sim::device::SimDevice;
    use gimbal_bench::sim::unit::UnitConfig;
    use std::time::Duration;

    let truth = truth();
    let mut config = UnitConfig::thesis_defaults(3).unwrap();
    config.traverse = truth.clone();
    let (host, dev) = in_process_pair();
    let server = DeviceServer::new(
        SimDevice::with_config(config).unwrap(),
        dev,
        ServerConfig::default(),
    )
    .spawn();
    let client = Client::connect(host, ClientConfig::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let session = dir.path().join("steps");
    let signals = [
        "traverse.mode",
        "traverse.speed_demand",
        "traverse.torque_command",
        "traverse.gyro_rate",
    ];
    let rec = crate::support::record(&client, &session, Some(&signals), None);
    std::thread::sleep(Duration::from_millis(200));
    crate::support::traverse_speed_step(&client, 0.2);
    std::thread::sleep(Duration::from_millis(1200));
    crate::support::traverse_speed_step(&client, -0.1);
    std::thread::sleep(Duration::from_millis(1200));
    rec.stop().unwrap();
    drop(client);
    let _ = server.stop();

    let reader = SessionReader::open(&session).unwrap();
    let good = validate(&reader, Axis::Traverse, &truth).unwrap();
    let other = validate(
        &reader,
        Axis::Traverse,
        &AxisModel::default_for(Axis::Traverse),
    )
    .unwrap();
    for (name, v) in [("true model", &good), ("shipped model", &other)] {
        println!(
            "{name}: rms {:.2} %, worst {:.2} % over {} frames",
            v.rms_pct, v.worst_pct, v.frames
        );
        for s in &v.steps {
            println!(
                "  step to {:?} rad/s, {} frames: rms {:.2} %, worst {:.2} %",
                s.demand_rad_s, s.frames, s.rms_pct, s.worst_pct
            );
        }
    }
    let steps: Vec<_> = good
        .steps
        .iter()
        .filter(|s| s.demand_rad_s.is_some_and(|d| d.abs() > 0.05))
        .collect();
    assert_eq!(steps.len(), 2, "{:?}", good.steps);
    for s in &steps {
        assert!(s.rms_pct < 3.0 && s.worst_pct < 15.0, "{s:?}");
    }
    assert!(
        other.rms_pct > 2.0 * good.rms_pct,
        "{} vs {}",
        other.rms_pct,
        good.rms_pct
    );

    // The CLI: the model file, the session, the same figures.
    let model_path = dir.path().join("truth.json");
    std::fs::write(&model_path, truth.to_json_string()).unwrap();
    let (code, out, err) = run_bin(&[
        "validate",
        "--model",
        model_path.to_str().unwrap(),
        "--session",
        session.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((v["rms_pct"].as_f64().unwrap() - good.rms_pct).abs() < 1e-9);
    let (code, _, err) = run_bin(&[
        "validate",
        "--model",
        model_path.to_str().unwrap(),
        "--session",
        "/nonexistent",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("invalid --session"), "{err}");
    let (code, _, err) = run_bin(&[
        "validate",
        "--model",
        model_path.to_str().unwrap(),
        "--session",
        session.to_str().unwrap(),
        "--axis",
        "elevation",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("model of the elevation axis"), "{err}");
}

/// The hardware path: the recovery model served by `device --pty --model`, swept by `sweep
/// --port` (real time: a 20–190 Hz plan in 2 Hz steps, 10 cycles, about 12 s), identified by
/// `ident --session` from the recorded session. The coarser, shorter plan than the library
/// test's still gives J, T_d and every frequency within the tolerances.
#[test]
fn the_hardware_path_device_pty_sweep_port_ident_session_recovers_the_model() {
    let truth = truth();
    let dir = tempfile::tempdir().unwrap();
    let model_path = dir.path().join("truth.json");
    std::fs::write(&model_path, truth.to_json_string()).unwrap();
    let (_device, pty) =
        crate::support::device_pty_with(&["--model", model_path.to_str().unwrap(), "--seed", "5"]);
    let session = dir.path().join("sweep");
    let (code, _, err) = run_bin(&[
        "sweep",
        "--port",
        &pty,
        "--axis",
        "traverse",
        "--sweep",
        "start=20,end=190,step=2,cycles=10,settle=6,amplitude=7.5",
        "--out",
        session.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "sweep: {err}");
    let out = dir.path().join("id.json");
    let (code, _, err) = run_bin(&[
        "ident",
        "--session",
        session.to_str().unwrap(),
        "--axis",
        "traverse",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "ident: {err}");
    let m = AxisModel::load(&out).unwrap();
    println!(
        "J {:+.3} %, T_d {:+.4} ms, {} bi-quads: {:?}",
        100.0 * (m.inertia_kg_m2 / truth.inertia_kg_m2 - 1.0),
        1e3 * (m.delay_s - truth.delay_s),
        m.biquads.len(),
        m.biquads
            .iter()
            .map(|b| (b.zero_freq_hz, b.pole_freq_hz))
            .collect::<Vec<_>>()
    );
    assert!(m.sources["inertia_kg_m2"].contains("session"));
    assert!((m.inertia_kg_m2 / truth.inertia_kg_m2 - 1.0).abs() < 0.02);
    assert!((m.delay_s - truth.delay_s).abs() < 2e-4);
    assert_eq!(m.biquads.len(), 3);
    for (g, t) in m.biquads.iter().zip(&truth.biquads) {
        assert!(
            (g.zero_freq_hz / t.zero_freq_hz - 1.0).abs() < 0.01,
            "{g:?} vs {t:?}"
        );
        assert!(
            (g.pole_freq_hz / t.pole_freq_hz - 1.0).abs() < 0.01,
            "{g:?} vs {t:?}"
        );
    }
}

/// The multisine path: `sweep --sim --model` with `excitation=multisine` (20–190 Hz in 1 Hz
/// lines, one transient and four analysed 1 s periods: 5 s at real time), then `ident
/// --session` on that session: the same tolerances as the stepped sine's hardware path.
#[test]
fn a_multisine_session_identifies_the_model_through_ident_session() {
    let truth = truth();
    let dir = tempfile::tempdir().unwrap();
    let model_path = dir.path().join("truth.json");
    std::fs::write(&model_path, truth.to_json_string()).unwrap();
    let session = dir.path().join("multisine");
    let (code, _, err) = run_bin(&[
        "sweep",
        "--sim",
        "--model",
        model_path.to_str().unwrap(),
        "--seed",
        "5",
        "--axis",
        "traverse",
        "--sweep",
        "start=20,end=190,step=1,amplitude=7.5,excitation=multisine,periods=4,transient=1",
        "--out",
        session.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "sweep: {err}");
    let out = dir.path().join("id.json");
    let (code, _, err) = run_bin(&[
        "ident",
        "--session",
        session.to_str().unwrap(),
        "--axis",
        "traverse",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "ident: {err}");
    let m = AxisModel::load(&out).unwrap();
    println!(
        "multisine: J {:+.3} %, T_d {:+.4} ms, {} bi-quads: {:?}",
        100.0 * (m.inertia_kg_m2 / truth.inertia_kg_m2 - 1.0),
        1e3 * (m.delay_s - truth.delay_s),
        m.biquads.len(),
        m.biquads
            .iter()
            .map(|b| (b.zero_freq_hz, b.pole_freq_hz))
            .collect::<Vec<_>>()
    );
    assert!(m.sources["inertia_kg_m2"].contains("session"));
    assert!((m.inertia_kg_m2 / truth.inertia_kg_m2 - 1.0).abs() < 0.02);
    assert!((m.delay_s - truth.delay_s).abs() < 2e-4);
    assert_eq!(m.biquads.len(), 3);
    for (g, t) in m.biquads.iter().zip(&truth.biquads) {
        assert!(
            (g.zero_freq_hz / t.zero_freq_hz - 1.0).abs() < 0.01,
            "{g:?} vs {t:?}"
        );
        assert!(
            (g.pole_freq_hz / t.pole_freq_hz - 1.0).abs() < 0.01,
            "{g:?} vs {t:?}"
        );
    }
}
