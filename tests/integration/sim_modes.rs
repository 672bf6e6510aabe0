//! Position and track modes of the simulated servo unit, driven through `sim::unit` as its
//! users drive it: a position step (settling, overshoot, the ±180° wrap taken the short way),
//! a move under the speed limiter, and both axes tracking the shipped aircraft pass through
//! the video tracker.
//!
//! Every bound is derived from the loop's own parameters — the position gain, the realized
//! speed controller's gain, the model's inertia and cable spring, the tracker's delay, field
//! period and pixel size, the trajectory's kinematics — not read off the run it bounds. The
//! one behaviour bounds take from a run is the speed loop's own step response (overshoot and
//! lag), measured in speed mode on the same axis: the inner loop the position loop closes
//! around.

use std::f64::consts::PI;
use std::sync::Arc;

use gimbal_bench::plant::Axis;
use gimbal_bench::sim::axis::TS;
use gimbal_bench::sim::tracker::TrackerParams;
use gimbal_bench::sim::trajectory::LosTrajectory;
use gimbal_bench::sim::{Mode, ServoUnit, UnitConfig};

const DEG: f64 = PI / 180.0;

/// The figures of an axis's loops that the bounds are derived from.
#[derive(Debug, Clone, Copy)]
struct Loop {
    /// Position-loop gain (1/s).
    kp: f64,
    /// Gain of the realized speed controller at DC, Nm/(rad/s). Muir's N = 5 recursion of
    /// s^λ is no integrator at low frequency (DOMAIN.md, sim-report §1), so the speed loop
    /// meets a steady torque with a steady rate error of torque / c0.
    c0: f64,
    /// Cable spring to the base (Nm/rad) and cable damping (Nm s/rad).
    k_cable: f64,
    c_cable: f64,
    /// Speed-demand limiter (rad/s) and acceleration limiter (rad/s²) in force.
    speed_limit: f64,
    accel_limit: f64,
}

fn loop_of(unit: &ServoUnit, axis: Axis) -> Loop {
    let a = unit.axis(axis);
    let m = a.plant().model();
    let s = a.settings();
    Loop {
        kp: s.position_kp,
        c0: a.controller().freq_response(1e-6).norm(),
        k_cable: m.linear_stiffness_nm_per_rad(),
        c_cable: m.linear_damping_nm_s_per_rad(),
        speed_limit: s.speed_limit.unwrap_or(m.actuator.speed_limit_rad_s),
        accel_limit: s.accel_limit.unwrap_or(m.actuator.accel_limit_rad_s2),
    }
}

impl Loop {
    /// Steady position error while holding the axis `theta` rad from its cable's rest angle:
    /// the spring torque k·θ needs a rate error k·θ/c0 at the speed controller, and the P
    /// position loop makes that rate demand from a position error k·θ/(c0·kp).
    fn static_error(&self, theta: f64) -> f64 {
        self.k_cable * theta.abs() / (self.c0 * self.kp)
    }

    /// Time (s) for a first-order P loop to bring an error `e0` within `band` of its static
    /// error `e_ss`: the speed-limited slew first, at `speed_limit` until the error is
    /// speed_limit/kp, then e^{−kp t}.
    fn predicted_settling(&self, e0: f64, e_ss: f64, band: f64) -> f64 {
        let linear = self.speed_limit / self.kp;
        let slew = ((e0 - linear) / self.speed_limit).max(0.0);
        slew + ((e0.min(linear) - e_ss) / band).ln() / self.kp
    }
}

/// What a run records at each tick.
#[derive(Debug, Default)]
struct Trace {
    /// The position loop's error (rad).
    error: Vec<f64>,
    /// True angle moved since the start of the run (rad, unwrapped).
    moved: Vec<f64>,
    /// True inertial rate and the limited speed demand (rad/s).
    rate: Vec<f64>,
    speed_demand: Vec<f64>,
    /// True angle (rad).
    angle: Vec<f64>,
}

fn run(unit: &mut ServoUnit, axis: Axis, ticks: usize) -> Trace {
    let start = unit.axis(axis).signals().true_angle;
    let mut tr = Trace::default();
    for _ in 0..ticks {
        unit.tick();
        let s = unit.axis(axis).signals();
        tr.error.push(s.position_error);
        tr.moved.push(s.true_angle - start);
        tr.rate.push(s.true_rate);
        tr.speed_demand.push(s.speed_demand);
        tr.angle.push(s.true_angle);
    }
    tr
}

/// First tick from which `|x − target| <= band` holds to the end.
fn settled_from(x: &[f64], target: f64, band: f64) -> Option<usize> {
    match x.iter().rposition(|v| (v - target).abs() > band) {
        None => Some(0),
        Some(k) if k + 1 < x.len() => Some(k + 1),
        Some(_) => None,
    }
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn max_of(x: &[f64]) -> f64 {
    x.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
}

fn min_of(x: &[f64]) -> f64 {
    x.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// Gyro-integral drift allowance on a settled error (rad): the gyro's initial bias (1e-5
/// rad/s) over the few seconds of a run plus its angle random walk, doubled.
const DRIFT: f64 = 1e-4;

/// Checks one settled position step of `step` rad ending `theta_end` rad from the cable's
/// rest angle; returns (settling time s, overshoot %, final error rad).
fn check_step(l: &Loop, tr: &Trace, step: f64, theta_end: f64, what: &str) -> (f64, f64, f64) {
    let e_ss = l.static_error(theta_end);
    // Settled: within the customary 2 % of the step of the final (static) error.
    let band = 0.02 * step.abs();
    let predicted = l.predicted_settling(step.abs(), e_ss, band);
    let settled = settled_from(&tr.error, e_ss * step.signum(), band)
        .unwrap_or_else(|| panic!("{what}: never settled within {band} rad of {e_ss}"))
        as f64
        * TS;
    // The speed loop between the P loop and the axis only delays it: its step rises in
    // 63.5 ms (sim-report §1) after the 40 ms acceleration ramp; 0.25 s is about twice that.
    assert!(
        settled <= predicted + 0.25 && settled >= 0.5 * predicted,
        "{what}: settled after {settled:.3} s, first-order prediction {predicted:.3} s"
    );
    // Overshoot beyond the demand, in % of the step. A P loop around a much faster speed loop
    // is first order and does not overshoot; 5 % admits a second-order-like loop down to a
    // damping ratio of 0.69.
    let peak = if step > 0.0 {
        max_of(&tr.moved) - step
    } else {
        step - min_of(&tr.moved)
    };
    let overshoot = 100.0 * peak.max(0.0) / step.abs();
    assert!(overshoot <= 5.0, "{what}: overshoot {overshoot:.2} %");
    // At rest the loop holds the static error (it stops short: the spring pulls back).
    let tail = &tr.error[tr.error.len() - 500..];
    let fin = mean(tail);
    assert!(
        (fin - e_ss * step.signum()).abs() <= 0.2 * e_ss + DRIFT,
        "{what}: final error {fin:.3e} rad, static error of the loop {e_ss:.3e} rad"
    );
    (settled, overshoot, fin)
}

#[test]
fn position_step_settles_without_overshoot_on_both_axes() {
    let mut unit = ServoUnit::new(UnitConfig::thesis_defaults(1).unwrap()).unwrap();
    for axis in [Axis::Traverse, Axis::Elevation] {
        let l = loop_of(&unit, axis);
        let step = 20.0 * DEG;
        unit.set_mode(axis, Mode::Position).unwrap();
        assert!(unit.axis(axis).demand().abs() < 1e-3, "starts at rest at 0");
        unit.set_demand(axis, step).unwrap();
        let tr = run(&mut unit, axis, 4000);
        let (settled, overshoot, fin) = check_step(&l, &tr, step, step, &format!("{axis}"));
        println!(
            "{axis} 20° position step: settled (2 %) after {:.0} ms (first order {:.0} ms), \
             overshoot {overshoot:.2} %, final error {:.3} mrad (static {:.3} mrad), kp {} 1/s",
            settled * 1e3,
            l.predicted_settling(step, l.static_error(step), 0.02 * step) * 1e3,
            fin * 1e3,
            l.static_error(step) * 1e3,
            l.kp
        );
        unit.set_mode(axis, Mode::Off).unwrap();
    }
}

#[test]
fn position_demand_across_180_degrees_takes_the_short_way() {
    let mut unit = ServoUnit::new(UnitConfig::thesis_defaults(1).unwrap()).unwrap();
    let axis = Axis::Traverse; // the traverse turns continuously (no end-stops)
    let l = loop_of(&unit, axis);
    unit.set_mode(axis, Mode::Position).unwrap();
    unit.set_demand(axis, 170.0 * DEG).unwrap();
    let to_170 = run(&mut unit, axis, 5000);
    check_step(&l, &to_170, 170.0 * DEG, 170.0 * DEG, "0 → 170°");
    let at_170 = *to_170.angle.last().unwrap();

    // −170° is 20° further on through ±180°, or 340° back.
    unit.set_demand(axis, -170.0 * DEG).unwrap();
    let tr = run(&mut unit, axis, 4000);
    let s = unit.axis(axis).signals();
    assert!((s.position_demand + 170.0 * DEG).abs() < 1e-12);
    // The loop sees +20° (plus the static error it was holding at 170°), not −340°.
    let e0 = tr.error[0];
    let expected = 20.0 * DEG + l.static_error(at_170);
    assert!(
        (e0 - expected).abs() < 0.1 * DEG,
        "first error {}°",
        e0 / DEG
    );
    // It never heads the long way: the angle only grows (beyond the gyro drift).
    assert!(
        min_of(&tr.moved) > -DRIFT,
        "moved back {} rad",
        min_of(&tr.moved)
    );
    check_step(&l, &tr, 20.0 * DEG, 190.0 * DEG, "170° → −170°");
    let end = *tr.angle.last().unwrap();
    assert!(end > PI, "ends at {}° unwrapped", end / DEG);
    println!(
        "170° → −170°: first error {:.3}°, moved {:.3}° (min {:.2e} rad), ends at {:.3}° unwrapped",
        e0 / DEG,
        tr.moved.last().unwrap() / DEG,
        min_of(&tr.moved),
        end / DEG
    );
}

#[test]
fn position_move_under_the_speed_limiter_slews_at_the_limit() {
    let limit = 0.5; // rad/s, a quarter of the actuator's 2 rad/s
    let config = || {
        let mut c = UnitConfig::thesis_defaults(1).unwrap();
        c.traverse_loops.speed_limit = Some(limit);
        c
    };
    let axis = Axis::Traverse;

    // The speed loop's own overshoot to the limited demand: a speed-mode step to the limit.
    let mut unit = ServoUnit::new(config()).unwrap();
    unit.set_mode(axis, Mode::Speed).unwrap();
    unit.set_demand(axis, limit).unwrap();
    let speed_step = run(&mut unit, axis, 1000);
    let speed_overshoot = max_of(&speed_step.rate) / limit - 1.0;

    let mut unit = ServoUnit::new(config()).unwrap();
    let l = loop_of(&unit, axis);
    assert_eq!(l.speed_limit, limit);
    let d = 90.0 * DEG;
    assert!(l.kp * d > 10.0 * limit, "most of the move is speed-limited");
    unit.set_mode(axis, Mode::Position).unwrap();
    unit.set_demand(axis, d).unwrap();
    let tr = run(&mut unit, axis, 5000);

    // The limiter's contract: the speed demand never exceeds the limit, and changes by at
    // most accel_limit per second.
    let max_demand = tr.speed_demand.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(max_demand <= limit + 1e-12, "speed demand {max_demand}");
    let max_step = tr
        .speed_demand
        .windows(2)
        .fold(0.0f64, |m, w| m.max((w[1] - w[0]).abs()));
    assert!(
        max_step <= l.accel_limit * TS + 1e-12,
        "demand step {max_step}"
    );
    // The axis itself overshoots the limited demand only as its speed loop does on a speed
    // step: position mode adds nothing to it.
    let peak_rate = max_of(&tr.rate);
    assert!(
        peak_rate <= limit * (1.0 + speed_overshoot) + 1e-3,
        "peak rate {peak_rate} rad/s; the speed loop's own step peaks at {}",
        limit * (1.0 + speed_overshoot)
    );

    // The slew: over the middle of the move (20 % → 70 % of the way) the mean rate is the
    // limit, less at most the rate error the cable spring costs the speed loop there.
    let cross = |f: f64| tr.moved.iter().position(|&m| m >= f * d).unwrap();
    let (a, b) = (cross(0.2), cross(0.7));
    let slew_rate = 0.5 * d / ((b - a) as f64 * TS);
    let spring_deficit = l.k_cable * 0.7 * d / l.c0;
    assert!(
        slew_rate <= limit * 1.005 && slew_rate >= limit - spring_deficit - 0.005 * limit,
        "slew at {slew_rate} rad/s, limit {limit}, spring deficit ≤ {spring_deficit}"
    );
    // The whole move takes about distance / limit: the slew, then the linear approach.
    let (settled, overshoot, _) = check_step(&l, &tr, d, d, "90° under the limiter");
    println!(
        "90° at ≤ {limit} rad/s: demand ≤ {max_demand}, peak rate {peak_rate:.4} rad/s \
         (speed-mode step overshoot {:.1} %), slew {slew_rate:.4} rad/s, settled after \
         {settled:.3} s (distance/limit {:.3} s), overshoot {overshoot:.2} %",
        speed_overshoot * 100.0,
        d / limit
    );
}

/// The speed loop's own response to a small rate step `a` (rad/s) on `axis`, in speed mode:
/// its overshoot (fraction) and its lag (s) — the area between the demand and the rate until
/// the rate first reaches the demand, i.e. how much angle a rate step leaves behind, per
/// rad/s of step. Measured on its own, not in track mode.
fn speed_loop_step(axis: Axis, a: f64) -> (f64, f64) {
    let mut unit = ServoUnit::new(UnitConfig::thesis_defaults(1).unwrap()).unwrap();
    unit.set_mode(axis, Mode::Speed).unwrap();
    unit.set_demand(axis, a).unwrap();
    let tr = run(&mut unit, axis, 1000);
    let overshoot = max_of(&tr.rate) / a - 1.0;
    let reach = tr.rate.iter().position(|&w| w >= a).unwrap();
    let lag = tr.rate[..reach].iter().map(|w| 1.0 - w / a).sum::<f64>() * TS;
    (overshoot, lag)
}

/// The derived bound of one axis's true LOS error, (during acquisition, 0–1 s; after it).
///
/// The tracker hands the servo unit the bore-sight error and the target's rate as measured
/// one delay (40 ms) to one delay plus a field (60 ms) earlier, the error quantized to whole
/// pixels; the speed loop then takes its own lag (measured above) to follow a change of its
/// demand, and falls short by the external torque over its DC gain c0. So the target rate
/// the feed-forward delivers is stale by up to τ = 40 ms + 20 ms + lag + one tick, and the
/// P position loop must make up, as a rate,
///   u(t) = |v(t) − v(t − τ)|                     (stale feed-forward; v = 0 before the start:
///                                                 at acquisition the axis is at rest)
///        + (k·|θ(t) − θ(0)| + c·|v(t)|) / c0     (the cable's spring and damping torque)
/// with v, θ the target's LOS rate and angle of the axis. A P loop of gain kp turns a rate
/// shortfall into an error that relaxes as e^{−kp t}: |e(t)| ≤ ∫ e^{−kp (t−s)} u(s) ds. It
/// closes through the speed loop, whose step response overshoots by `speed_overshoot`, so the
/// error may swing past that by the same factor; the quantization adds half a pixel. The
/// bound of a window is the largest value of that over it.
fn tracking_bounds(
    l: &Loop,
    traj: &LosTrajectory,
    elevation_axis: bool,
    pixel: f64,
    (speed_overshoot, speed_lag): (f64, f64),
) -> (f64, f64) {
    let tracker = TrackerParams::default();
    let tau = tracker.delay_s + 1.0 / tracker.field_rate_hz + speed_lag + TS;
    let sample = |t: f64| {
        let s = traj.sample(t);
        if elevation_axis {
            (s.elevation, s.elevation_rate)
        } else {
            (s.azimuth, s.azimuth_rate)
        }
    };
    let theta0 = sample(0.0).0;
    let rate = |t: f64| if t < 0.0 { 0.0 } else { sample(t).1 };
    let decay = (-l.kp * TS).exp();
    let n = (traj.duration_s() / TS) as usize;
    let skip = (1.0 / TS) as usize;
    let (mut x, mut acquisition, mut pass) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..n {
        let t = k as f64 * TS;
        let (theta, v) = sample(t);
        let u = (v - rate(t - tau)).abs()
            + (l.k_cable * (theta - theta0).abs() + l.c_cable * v.abs()) / l.c0;
        x = x * decay + u * TS;
        if k < skip {
            acquisition = acquisition.max(x);
        } else {
            pass = pass.max(x);
        }
    }
    let f = 1.0 + speed_overshoot.max(0.0);
    (f * acquisition + pixel / 2.0, f * pass + pixel / 2.0)
}

/// Both axes track the shipped aircraft; returns per axis the true LOS error (target − gimbal)
/// at every tick.
fn track_shipped(feedforward: f64) -> ([Vec<f64>; 2], ServoUnit) {
    let mut cfg = UnitConfig::thesis_defaults(1).unwrap();
    cfg.traverse_loops.feedforward_gain = feedforward;
    cfg.elevation_loops.feedforward_gain = feedforward;
    let mut unit = ServoUnit::new(cfg).unwrap();
    let traj = Arc::new(LosTrajectory::shipped().unwrap());
    let first = traj.sample(0.0);
    unit.start_tracking(traj.clone());
    unit.set_mode(Axis::Traverse, Mode::Track).unwrap();
    unit.set_mode(Axis::Elevation, Mode::Track).unwrap();
    let n = (traj.duration_s() / TS) as usize;
    let mut err = [Vec::with_capacity(n), Vec::with_capacity(n)];
    for k in 0..n {
        unit.tick();
        // The target as the tracker sees it after this tick (start_tracking puts its first
        // LOS on the gimbal's bore-sight, which starts at 0).
        let tg = traj.sample((k + 1) as f64 * TS);
        let (az, el) = (
            unit.axis(Axis::Traverse).signals(),
            unit.axis(Axis::Elevation).signals(),
        );
        err[0].push(tg.azimuth - first.azimuth - az.true_angle);
        err[1].push(tg.elevation - first.elevation - el.true_angle);
    }
    (err, unit)
}

#[test]
fn both_axes_track_the_shipped_aircraft_within_the_derived_bound() {
    let traj = LosTrajectory::shipped().unwrap();
    let (err, unit) = track_shipped(1.0);
    let tracker = TrackerParams::default();
    let (px_h, px_v) = tracker.pixel_rad();
    // The gimbal's elevation (the elevation axis starts at 0 with the target on the
    // bore-sight); the horizontal pixel, in azimuth, grows as 1/cos of it.
    let el_max = err[1]
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let s = traj.sample((k + 1) as f64 * TS);
            (s.elevation - traj.sample(0.0).elevation - e).abs()
        })
        .fold(0.0f64, f64::max);
    let pixels = [px_h / el_max.cos(), px_v];
    // The derivation assumes the target stays in the field of view (the tracker reports
    // nothing otherwise): every bound must be inside half the field.
    let half_fov = [
        0.5 * tracker.fov_h_deg.to_radians() / el_max.cos(),
        0.5 * tracker.fov_v_deg.to_radians(),
    ];
    let skip = (1.0 / TS) as usize;
    for (i, axis) in [Axis::Traverse, Axis::Elevation].into_iter().enumerate() {
        let l = loop_of(&unit, axis);
        let speed = speed_loop_step(axis, 0.05);
        let (b_acq, b_pass) = tracking_bounds(&l, &traj, i == 1, pixels[i], speed);
        let e = &err[i];
        let peak = |r: &[f64]| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let (acq, pass) = (peak(&e[..skip]), peak(&e[skip..]));
        let rms = (e[skip..].iter().map(|v| v * v).sum::<f64>() / (e.len() - skip) as f64).sqrt();
        println!(
            "{axis}: true LOS error peak {:.3} mrad in the first second (bound {:.3}), \
             {:.3} mrad after it (bound {:.3}), rms after it {:.3} mrad = {:.1} px; speed loop \
             overshoot {:.1} %, lag {:.1} ms; kp {} 1/s",
            acq * 1e3,
            b_acq * 1e3,
            pass * 1e3,
            b_pass * 1e3,
            rms * 1e3,
            rms / pixels[i],
            speed.0 * 100.0,
            speed.1 * 1e3,
            l.kp
        );
        assert!(
            b_acq.max(b_pass) < half_fov[i],
            "{axis}: bound {} rad reaches the edge of the field ({} rad)",
            b_acq.max(b_pass),
            half_fov[i]
        );
        assert!(
            acq <= b_acq,
            "{axis}: acquisition error {acq} rad, bound {b_acq}"
        );
        assert!(
            pass <= b_pass,
            "{axis}: tracking error {pass} rad, bound {b_pass}"
        );
    }
}

#[test]
fn track_mode_applies_the_feed_forward_gain() {
    // With a feed-forward gain g the P loop must make up (1 − g) of the target's rate: in the
    // quasi-steady parts of the pass the error grows by (1 − g)·v/kp over the full feed-forward.
    let g = 0.75;
    let (full, unit) = track_shipped(1.0);
    let (part, _) = track_shipped(g);
    let traj = LosTrajectory::shipped().unwrap();
    let kp = unit.axis(Axis::Traverse).settings().position_kp;
    // Around the fastest azimuth rate, ±0.5 s.
    let k_peak = (0..full[0].len())
        .max_by(|&a, &b| {
            let r = |k: usize| traj.sample(k as f64 * TS).azimuth_rate.abs();
            r(a).total_cmp(&r(b))
        })
        .unwrap();
    let w = (0.5 / TS) as usize;
    let range = k_peak.saturating_sub(w)..(k_peak + w).min(full[0].len());
    let diff = mean(&part[0][range.clone()]) - mean(&full[0][range.clone()]);
    let v = mean(
        &range
            .clone()
            .map(|k| traj.sample(k as f64 * TS).azimuth_rate)
            .collect::<Vec<_>>(),
    );
    let expected = (1.0 - g) * v / kp;
    println!(
        "feed-forward 0.75 vs 1 at {:.1} s: extra error {:.3} mrad, (1 − g)·v/kp = {:.3} mrad",
        k_peak as f64 * TS,
        diff * 1e3,
        expected * 1e3
    );
    assert!(
        (diff - expected).abs() <= 0.3 * expected.abs(),
        "extra error {diff} rad, expected {expected} rad"
    );
}
