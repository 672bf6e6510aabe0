//! The plant against its model in the simulated gimbal's report: the open-loop FRF of the
//! simulated unit against the model's sampled response (the section before section 1 and the
//! plant Bode figure), and section 5, the simulator's own checks (the worst FRF errors, open
//! and closed loop).

use std::fmt::Write as _;

use super::{frequency_axis, onto, unwrap};
use crate::report::figures::{Figure, Series, Style};
use crate::report::markdown::{figure, short_exp, table};
use crate::report::sim::SimReport;

/// The section "The plant and its model": the worst errors of the FRF, then the figure.
pub(super) fn section(r: &SimReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## The plant and its model\n");
    let _ = writeln!(
        s,
        "Open-loop FRF of the whole simulated unit (torque command → gyro rate, stepped-sine \
         `sweep` scenario at 40 % of the torque limit, the linear model with sensor errors and the \
         cable coupling off: 5 and 10 Hz, then 20–140 Hz in 30 Hz steps) against the model's \
         sampled-data response `AxisModel::sampled_frequency_response(ω, 1 ms, age 0)`:\n"
    );
    let rows: Vec<Vec<String>> = r
        .plant_frf
        .iter()
        .map(|p| {
            vec![
                p.axis.name().into(),
                p.measured.len().to_string(),
                short_exp(p.worst_db, 1),
                short_exp(p.worst_deg, 1),
            ]
        })
        .collect();
    s.push_str(&table(
        &["axis", "frequencies", "worst error (dB)", "worst error (°)"],
        &rows,
    ));
    s.push('\n');
    s.push_str(&figure(
        "plant-bode",
        "Plant FRF: the simulated sweep (points) on the model's sampled response (lines)",
    ));
    s.push('\n');
    s
}

/// Section 5, the simulator's own checks: the worst FRF errors, open loop and closed loop.
pub(super) fn checks_section(r: &SimReport) -> String {
    let mut s = String::new();
    let c = &r.closed_loop_frf;
    let _ = writeln!(s, "## 5. The simulator's own checks\n");
    let _ = writeln!(
        s,
        "- Open-loop FRF of the whole unit against the sampled model (the section above): worst \
         **{} dB, {}°** over both axes. The firmware adds no read delay beyond the ZOH's: row k \
         pairs the gyro sample of t = k·T with the command held over [k·T, (k+1)·T); \
         tests/integration/sim_frf.rs also rejects the alternative (one more tick, off by ω·T).\n\
         - Closed speed loop (traverse table 6.1 FOC, `loop=speed` sweep of 0.02 rad/s, 10–130 \
         Hz): demand → gyro against `G C / (1 + G C)` (G the sampled plant, C the discrete \
         controller's response): worst {} dB, {}°; the plant measured inside the loop: {} dB, {}°.\n\
         - Measured by the integration tests only, which print them with `--nocapture` (cargo test \
         --release --no-default-features --test integration -- --nocapture sim_frf:: sim_loops:: \
         sim_link::): the gyro clock's saw-tooth with a 0.999 ms gyro (4.3.1, sim_frf.rs), \
         anti-windup under a torque limit, the elevation end-stops' penetration \
         (sim_loops.rs) and the watchdog through the link (sim_link.rs).\n",
        short_exp(r.plant_frf.iter().fold(0.0f64, |m, p| m.max(p.worst_db)), 1),
        short_exp(
            r.plant_frf.iter().fold(0.0f64, |m, p| m.max(p.worst_deg)),
            1
        ),
        short_exp(c.worst_db, 1),
        short_exp(c.worst_deg, 1),
        short_exp(c.plant_worst_db, 1),
        short_exp(c.plant_worst_deg, 1),
    );
    let _ = writeln!(
        s,
        "The exact figures depend on the seed only through the sensor noise; everything else is \
         deterministic."
    );
    s
}

/// The plant Bode figure: per axis the model's sampled response (lines) and the simulated
/// sweep (points, their phase on the line's branch).
pub(super) fn figures(r: &SimReport) -> Vec<(String, Figure)> {
    let mut mag = Vec::new();
    let mut ph = Vec::new();
    for (k, p) in r.plant_frf.iter().enumerate() {
        let name = p.axis.name();
        mag.push(Series::new(
            &format!("{name} model"),
            p.model.iter().map(|x| (x.0, x.1)).collect(),
            Style::Line,
            k,
        ));
        mag.push(Series::new(
            &format!("{name} simulated sweep"),
            p.measured.iter().map(|x| (x.f_hz, x.mag_db)).collect(),
            Style::Points,
            k + 2,
        ));
        let curve = unwrap(p.model.iter().map(|x| (x.0, x.2)).collect());
        ph.push(Series::new(
            "",
            onto(
                p.measured.iter().map(|x| (x.f_hz, x.phase_deg)).collect(),
                &curve,
            ),
            Style::Points,
            k + 2,
        ));
        ph.push(Series::new("", curve, Style::Line, k));
    }
    let figure = Figure::bode(
        "Plant: torque command → gyro rate",
        frequency_axis(),
        "magnitude (dB rad/s per Nm)",
        mag,
        ph,
    );
    vec![("plant-bode".into(), figure)]
}
