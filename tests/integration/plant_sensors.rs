//! Sensor noise: deterministic from the seed, different across seeds, with the documented
//! statistics and quantization.

use gimbal_bench::plant::{Axis, AxisModel, AxisPlant, BaseMotion, PlantConfig, Sine};

fn noisy_run(seed: u64, ticks: usize) -> Vec<(u64, u64, u64)> {
    let mut model = AxisModel::default_for(Axis::Elevation);
    model.friction.enabled = true;
    model.gyro.period_s = 0.999e-3;
    let mut p = AxisPlant::new(
        &model,
        PlantConfig {
            seed,
            ..PlantConfig::default()
        },
    )
    .unwrap();
    p.set_base_motion(&BaseMotion::table_7_6()).unwrap();
    p.set_torque_disturbance(&[Sine::new(20.0, 0.3)]).unwrap();
    (0..ticks)
        .map(|k| {
            p.step(0.5 * (k as f64 * 0.01).sin());
            (
                p.gyro_rate_rad_s().to_bits(),
                p.encoder_angle_rad().to_bits(),
                p.true_rate_rad_s().to_bits(),
            )
        })
        .collect()
}

#[test]
fn same_seed_is_bit_identical_and_another_seed_differs() {
    let a = noisy_run(42, 3000);
    assert_eq!(a, noisy_run(42, 3000));
    let b = noisy_run(43, 3000);
    let differing = a.iter().zip(&b).filter(|(x, y)| x.0 != y.0).count();
    assert!(
        differing > 2900,
        "only {differing} gyro readings differ across seeds"
    );
    // The truth does not depend on the seed.
    assert!(a.iter().zip(&b).all(|(x, y)| x.2 == y.2));
}

#[test]
fn reset_replays_the_same_noise() {
    let model = AxisModel::default_for(Axis::Traverse);
    let mut p = AxisPlant::new(
        &model,
        PlantConfig {
            seed: 7,
            ..PlantConfig::default()
        },
    )
    .unwrap();
    let run = |p: &mut AxisPlant| {
        (0..500)
            .map(|_| {
                p.step(0.1);
                p.gyro_rate_rad_s().to_bits()
            })
            .collect::<Vec<_>>()
    };
    let first = run(&mut p);
    p.reset();
    assert_eq!(first, run(&mut p));
}

#[test]
fn white_noise_has_the_documented_sigma_and_readings_are_quantized() {
    let mut model = AxisModel::default_for(Axis::Traverse).without_sensor_errors();
    model.gyro.noise.enabled = true;
    model.gyro.noise.density_rad_s_per_sqrt_hz = 1e-4;
    let sigma = 1e-4 / model.gyro.period_s.sqrt();
    let mut p = AxisPlant::new(
        &model,
        PlantConfig {
            seed: 3,
            ..PlantConfig::default()
        },
    )
    .unwrap();
    let n = 40_000;
    let (mut s1, mut s2) = (0.0, 0.0);
    for _ in 0..n {
        p.step(0.0);
        let e = p.gyro_rate_rad_s() - p.true_rate_rad_s();
        s1 += e;
        s2 += e * e;
    }
    let mean = s1 / n as f64;
    let sd = (s2 / n as f64 - mean * mean).sqrt();
    // 40 000 samples: the sample σ is within 2 % (≈ 6 standard errors) of the true one.
    assert!((sd / sigma - 1.0).abs() < 0.02, "σ {sd} vs {sigma}");
    assert!(mean.abs() < 5.0 * sigma / (n as f64).sqrt());

    model.gyro.quantization.enabled = true;
    let q = model.gyro.quantization.step;
    let mut p = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    for k in 0..1000 {
        p.step((k as f64 * 0.05).sin());
        let r = p.gyro_rate_rad_s() / q;
        assert!((r - r.round()).abs() < 1e-6, "{r}");
    }
}

#[test]
fn bias_random_walk_grows_like_sqrt_time() {
    // Many independent seeds: the spread of the bias after T is coefficient·√T.
    let mut model = AxisModel::default_for(Axis::Traverse).without_sensor_errors();
    model.gyro.bias.enabled = true;
    model.gyro.bias.initial_rad_s = 0.0;
    let coeff = model.gyro.bias.random_walk_rad_s_per_sqrt_s;
    let seeds = 200;
    let mut s2 = 0.0;
    for seed in 0..seeds {
        let mut p = AxisPlant::new(
            &model,
            PlantConfig {
                seed,
                ..PlantConfig::default()
            },
        )
        .unwrap();
        for _ in 0..1000 {
            p.step(0.0);
        }
        s2 += p.gyro_bias_rad_s().powi(2);
    }
    let sd = (s2 / seeds as f64).sqrt();
    let expect = coeff * 1.0f64.sqrt(); // after 1 s
    assert!((sd / expect - 1.0).abs() < 0.15, "{sd} vs {expect}");
}

#[test]
fn encoder_counts_in_thesis_resolution_steps() {
    let model = AxisModel::default_for(Axis::Elevation).linear();
    let res = model.encoder.resolution_deg.to_radians();
    let mut p = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    for _ in 0..200 {
        p.step(0.05);
        let c = p.encoder_angle_rad() / res;
        assert!((c - c.round()).abs() < 1e-9);
        assert!((p.encoder_angle_rad() - p.relative_angle_rad()).abs() <= 0.5 * res + 1e-15);
    }
}

#[test]
fn base_motion_reaches_the_gyro_through_the_cable_coupling() {
    // With zero torque the traverse is dragged by the yawing base (table 7.6, 9°/s at 0.4 Hz)
    // only through the cable spring-damper. Reference: the 1-DOF model
    // J ω' = −c (ω − ω_b) − k θ, θ' = ω − ω_b by fine RK4 (the structure and the torque loop
    // are transparent at 0.4 Hz to well under 0.1 %).
    let model = AxisModel::default_for(Axis::Traverse).without_sensor_errors();
    let mut p = AxisPlant::new(&model, PlantConfig::default()).unwrap();
    let motion = BaseMotion::table_7_6();
    p.set_base_motion(&motion).unwrap();
    let (j, c, k) = (
        model.inertia_kg_m2,
        model.base_coupling.cable_damping_nm_s_per_rad,
        model.base_coupling.cable_stiffness_nm_per_rad,
    );
    let wb = |t: f64| motion.yaw.value(t);
    let f = |t: f64, w: f64, th: f64| ((-c * (w - wb(t)) - k * th) / j, w - wb(t));
    let (mut w, mut th, mut t) = (0.0, 0.0, 0.0);
    let h = 1e-4;
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    for _ in 0..5000 {
        p.step(0.0);
        for _ in 0..10 {
            let (a1, b1) = f(t, w, th);
            let (a2, b2) = f(t + h / 2.0, w + a1 * h / 2.0, th + b1 * h / 2.0);
            let (a3, b3) = f(t + h / 2.0, w + a2 * h / 2.0, th + b2 * h / 2.0);
            let (a4, b4) = f(t + h, w + a3 * h, th + b3 * h);
            w += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            th += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
            t += h;
        }
        worst = worst.max((p.true_rate_rad_s() - w).abs());
        peak = peak.max(w.abs());
    }
    assert!(peak > 0.01, "the base drags the axis: peak {peak} rad/s");
    assert!(
        worst < 5e-3 * peak,
        "worst deviation {worst} rad/s of peak {peak}"
    );
    assert!((p.base_rate_rad_s() - wb(5.0 - 0.5 * p.substep_s())).abs() < 1e-9);
}
