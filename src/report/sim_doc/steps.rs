//! Section 1 of the simulated gimbal's report, the speed steps: the conditions of the step,
//! the metrics of every controller on both records (default and long), the reading against
//! the thesis (shipped models only), and the step figures.

use std::fmt::Write as _;

use super::{DEMAND, GYRO, cap, over_time};
use crate::plant::Axis;
use crate::report::figures::{AxisSpec, Figure, Panel, Series, Style};
use crate::report::markdown::{exp, figure, fixed, table};
use crate::report::sim::{Run, SimReport, StepRow, inputs, thesis};

/// The default record's length, s (the step plus 1.5 s).
const DEFAULT_RECORD_S: f64 = inputs::STEP_AT_S + 1.5;

fn ms(x: Option<f64>) -> String {
    x.map_or_else(|| "not settled".into(), |s| fixed(s * 1e3, 1))
}

fn step_cells(r: &StepRow, run: &Run, long: bool) -> Vec<String> {
    let Some(s) = &run.step else {
        return vec![r.axis.name().into(), r.controller.label(r.axis)];
    };
    let m = &s.metrics;
    let stable = if s.stable {
        "yes".to_string()
    } else if m.settling_time_s.is_none() && !long {
        format!(
            "no (not settled in {} s)",
            fixed(
                run.trace.last().map_or(0.0, |t| t[0]) + 1e-3 - inputs::STEP_AT_S,
                1
            )
        )
    } else if m.settling_time_s.is_none() {
        "no (drifts out of the band)".into()
    } else {
        "no (oscillates)".into()
    };
    vec![
        r.axis.name().into(),
        r.controller.label(r.axis),
        stable,
        fixed(m.overshoot_pct, 1),
        ms(m.rise_time_s),
        ms(m.settling_time_s),
        m.steady_state_value
            .map_or_else(|| "n/a".into(), |v| fixed(v.to_degrees(), 3)),
        exp(s.indexes.itse, 3),
    ]
}

fn step_of<'a>(r: &'a SimReport, axis: Axis, table_kind: (&str, &str)) -> Option<&'a StepRow> {
    r.steps.iter().find(|s| {
        s.axis == axis
            && s.controller.kind == table_kind.1
            && (s.controller.tables.0 == table_kind.0 || s.controller.tables.1 == table_kind.0)
    })
}

fn metric(row: Option<&StepRow>, long: bool, f: impl Fn(&Run) -> Option<f64>) -> f64 {
    row.and_then(|r| f(r.record(long))).unwrap_or(f64::NAN)
}

fn overshoot(run: &Run) -> Option<f64> {
    run.step.as_ref().map(|s| s.metrics.overshoot_pct)
}
fn rise(run: &Run) -> Option<f64> {
    run.step.as_ref().and_then(|s| s.metrics.rise_time_s)
}
fn settle(run: &Run) -> Option<f64> {
    run.step.as_ref().and_then(|s| s.metrics.settling_time_s)
}
fn final_deg(run: &Run) -> Option<f64> {
    run.step
        .as_ref()
        .and_then(|s| s.metrics.steady_state_value)
        .map(f64::to_degrees)
}

/// The section: conditions, the two tables, the figures, the loop check, the reading.
pub(super) fn section(r: &SimReport) -> String {
    let mut s = conditions(r);
    let _ = writeln!(s, "Default record (the step plus 1.5 s):\n");
    s.push_str(&step_table(r, false));
    let _ = writeln!(
        s,
        "\nLong record (`--duration {}`, the step plus {} s):\n",
        inputs::LONG_STEP_S,
        fixed(inputs::LONG_STEP_S - inputs::STEP_AT_S, 1)
    );
    s.push_str(&step_table(r, true));
    s.push('\n');
    for axis in Axis::ALL {
        s.push_str(&figure(
            &format!("step-{}", axis.name()),
            &format!(
                "{} speed step of {} °/s, default record",
                cap(axis.name()),
                inputs::STEP_DEG_S
            ),
        ));
        s.push('\n');
    }
    s.push_str(&figure(
        "step-long",
        &format!("The same steps over {} s", inputs::LONG_STEP_S),
    ));
    s.push('\n');
    let all_stable = r.loops.iter().all(|l| l.check.stable);
    let _ = writeln!(
        s,
        "The loop check (`sim::loop_check`, section 1b) finds {} eight loops stable on the model \
         (bounded, no sustained oscillation; \"no\" in the tables above means only \"not inside \
         the 2 % band at the end of the record\").\n",
        if all_stable { "all" } else { "not all" }
    );
    if r.models.shipped {
        s.push_str(&sim_optimal_reading(r));
        s.push_str(&hand_tuned_reading(r));
    }
    s
}

/// The heading and the step's conditions: size, limiter, torque limits, what was measured.
fn conditions(r: &SimReport) -> String {
    let mut s = String::new();
    let t = &r.models.traverse;
    let e = &r.models.elevation;
    let max_torque = r
        .steps
        .iter()
        .flat_map(|x| [&x.default_record, &x.long_record])
        .fold(0.0f64, |m, x| m.max(x.max_abs_torque_nm));
    let saturated = r
        .steps
        .iter()
        .flat_map(|x| [&x.default_record, &x.long_record])
        .any(|x| x.any_saturated);
    let step_rad = inputs::STEP_DEG_S.to_radians();
    let _ = writeln!(s, "## 1. Speed step\n");
    let _ = writeln!(
        s,
        "The thesis never states the size of its speed steps numerically: the simulations of \
         chapters 5–6 and the hardware tests of 7.1 (\"high speed demand\", \"lower velocity \
         demands\", figures 7.8–7.15) give them only as plots. We used **{} °/s** ({} rad/s, the \
         CLI default), applied at t = {} s through the model's speed/acceleration limiter \
         ({} rad/s, {} rad/s²: the demand ramps to {} °/s in {} ms), torque limits {} Nm / {} Nm \
         ({}: the largest torque command of these runs is {} Nm, and {} row has the `saturated` \
         flag). Rise time 10–90 %, settling time into the 2 % band, measured from the step; ITSE \
         of the speed error in rad/s over the record after the step; \"final\" is the mean rate \
         over the record's tail.\n",
        inputs::STEP_DEG_S,
        fixed(step_rad, 4),
        inputs::STEP_AT_S,
        t.actuator.speed_limit_rad_s,
        t.actuator.accel_limit_rad_s2,
        inputs::STEP_DEG_S,
        fixed(step_rad / t.actuator.accel_limit_rad_s2 * 1e3, 1),
        t.actuator.torque_limit_nm,
        e.actuator.torque_limit_nm,
        if max_torque < t.actuator.torque_limit_nm.min(e.actuator.torque_limit_nm) {
            "never reached"
        } else {
            "reached"
        },
        fixed(max_torque, 3),
        if saturated { "some" } else { "no" },
    );
    s
}

/// The metrics of every step row on the default or the long record.
fn step_table(r: &SimReport, long: bool) -> String {
    let header = [
        "axis",
        "controller",
        "stable",
        "overshoot (%)",
        "rise (ms)",
        "settling (ms)",
        "final (°/s)",
        "ITSE",
    ];
    let rows: Vec<Vec<String>> = r
        .steps
        .iter()
        .map(|x| step_cells(x, x.record(long), long))
        .collect();
    table(&header, &rows)
}

/// The reading of the simulation-optimal gains (tables 6.1/6.2) against the thesis, under its
/// heading (shipped models).
fn sim_optimal_reading(r: &SimReport) -> String {
    let mut s = String::new();
    let (t, e) = (&r.models.traverse, &r.models.elevation);
    let (tr, el) = (Axis::Traverse, Axis::Elevation);
    let t61f = step_of(r, tr, ("6.1", "FOC"));
    let t61i = step_of(r, tr, ("6.1", "IOC"));
    let t62f = step_of(r, el, ("6.2", "FOC"));
    let t62i = step_of(r, el, ("6.2", "IOC"));
    let nocable = &r.nocable_long_step;
    let _ = writeln!(
        s,
        "Against the thesis (this reading is written for the shipped models):\n\n\
         - **Simulation-optimal gains (6.1/6.2)**: as in the thesis, the FOC overshoots less than \
         the IOC (traverse {} % vs {} %; elevation {} % vs {} %; the thesis reports the IOC's \
         overshoot {} % resp. {} % larger) with a similar rise time. Unlike the thesis, the FOC \
         does not settle faster: it creeps away from the demand ({} °/s after {} s, {} °/s after \
         {} s on the traverse). Two model facts make this: (1) Muir's N = 5 recursion of \
         s^λ is not an integrator at low frequency (at 0.1 Hz its realization of s^{} is {} dB \
         below the exact operator, that of s^−0.9 {} dB, section 4), so the FOC loop is type 0 against slow \
         disturbances; (2) the model's cable coupling (`base_coupling`, {} Nm/rad on the \
         traverse, {} on the elevation, *assumed*) is such a disturbance: a spring torque \
         growing with the angle the step turns through. With `base_coupling.enabled = false` \
         the same traverse FOC step ends at {} °/s and settles in {} ms (long record). The \
         thesis's plant model has no such spring.",
        fixed(metric(t61f, false, overshoot), 1),
        fixed(metric(t61i, false, overshoot), 1),
        fixed(metric(t62f, false, overshoot), 1),
        fixed(metric(t62i, false, overshoot), 1),
        thesis::IOC_EXTRA_OVERSHOOT_PCT.0,
        thesis::IOC_EXTRA_OVERSHOOT_PCT.1,
        fixed(metric(t61f, false, final_deg), 2),
        fixed(DEFAULT_RECORD_S - inputs::STEP_AT_S, 1),
        fixed(metric(t61f, true, final_deg), 2),
        fixed(inputs::LONG_STEP_S - inputs::STEP_AT_S, 1),
        fixed(
            crate::control::spec::parse_controller(thesis::CONTROLLERS[0].traverse)
                .map(|p| p.lambda)
                .unwrap_or(f64::NAN),
            4
        ),
        fixed(-r.muir_gap_db_at_0_1_hz.0, 1),
        fixed(-r.muir_gap_db_at_0_1_hz.1, 1),
        t.base_coupling.cable_stiffness_nm_per_rad,
        e.base_coupling.cable_stiffness_nm_per_rad,
        fixed(final_deg(nocable).unwrap_or(f64::NAN), 4),
        ms(settle(nocable)),
    );
    s
}

/// The reading of the hand-tuned hardware gains (tables 7.4/7.5) on the model (shipped models).
fn hand_tuned_reading(r: &SimReport) -> String {
    let mut s = String::new();
    let t = &r.models.traverse;
    let (tr, el) = (Axis::Traverse, Axis::Elevation);
    let t74f = step_of(r, tr, ("7.4", "FOC"));
    let t74i = step_of(r, tr, ("7.4", "IOC"));
    let t75f = step_of(r, el, ("7.5", "FOC"));
    let t75i = step_of(r, el, ("7.5", "IOC"));
    let ki74 = crate::control::spec::parse_controller(thesis::CONTROLLERS[3].traverse)
        .map(|p| p.kp * p.ki)
        .unwrap_or(f64::NAN);
    let _ = writeln!(
        s,
        "- **Hand-tuned hardware gains (7.4/7.5)**: on the model they are slow (traverse rise \
         {} ms FOC, {} ms IOC; the traverse IOC, with an integral gain of only Kp·Ki = {} \
         Nm/rad, needs {} s to settle in the long record) — they were detuned for a real \
         system whose optimized gains oscillated (7.1: friction, backlash, noise, \
         quantization), and the model has friction {} and backlash {}. Their ranking differs \
         from the hardware's: on the model the traverse FOC overshoots {} % and creeps (same \
         two causes as above), the elevation FOC overshoots {} than the IOC ({} % vs {} %) \
         and settles {} ({} ms vs {} ms).\n",
        fixed(metric(t74f, false, rise) * 1e3, 0),
        fixed(metric(t74i, false, rise) * 1e3, 0),
        fixed(ki74, 2),
        fixed(metric(t74i, true, settle), 1),
        if t.friction.enabled { "on" } else { "off" },
        if t.backlash.enabled { "on" } else { "off" },
        fixed(metric(t74f, false, overshoot), 1),
        if metric(t75f, false, overshoot) < metric(t75i, false, overshoot) {
            "less"
        } else {
            "more"
        },
        fixed(metric(t75f, false, overshoot), 1),
        fixed(metric(t75i, false, overshoot), 1),
        if metric(t75f, false, settle) > metric(t75i, false, settle) {
            "later"
        } else {
            "earlier"
        },
        fixed(metric(t75f, false, settle) * 1e3, 1),
        fixed(metric(t75i, false, settle) * 1e3, 1),
    );
    s
}

/// The step figures: one per axis on the default record (with the demand), then both axes'
/// long records stacked.
pub(super) fn figures(r: &SimReport) -> Vec<(String, Figure)> {
    let mut out: Vec<(String, Figure)> = Axis::ALL
        .iter()
        .map(|&axis| {
            (
                format!("step-{}", axis.name()),
                default_record_figure(r, axis),
            )
        })
        .collect();
    out.push(("step-long".into(), long_record_figure(r)));
    out
}

/// An axis's steps on the default record, every controller's gyro rate and the speed demand
/// (dashed).
fn default_record_figure(r: &SimReport, axis: Axis) -> Figure {
    let rows: Vec<&StepRow> = r.steps.iter().filter(|x| x.axis == axis).collect();
    let mut series: Vec<Series> = rows
        .iter()
        .enumerate()
        .map(|(k, x)| {
            Series::new(
                &x.controller.label(axis),
                over_time(&x.default_record, GYRO),
                Style::Line,
                k,
            )
        })
        .collect();
    if let Some(x) = rows.first() {
        series.push(Series::new(
            "speed demand",
            over_time(&x.default_record, DEMAND),
            Style::Dashed,
            7,
        ));
    }
    Figure::single(
        &format!("{} speed step", cap(axis.name())),
        AxisSpec::linear("time (s)"),
        AxisSpec::linear("gyro rate (°/s)"),
        series,
    )
}

/// Every controller's gyro rate over the long record, one panel per axis.
fn long_record_figure(r: &SimReport) -> Figure {
    let panels: Vec<Panel> = Axis::ALL
        .iter()
        .map(|&axis| {
            let series = r
                .steps
                .iter()
                .filter(|x| x.axis == axis)
                .enumerate()
                .map(|(k, x)| {
                    Series::new(
                        &x.controller.label(axis),
                        over_time(&x.long_record, GYRO),
                        Style::Line,
                        k,
                    )
                })
                .collect();
            Panel::new(
                AxisSpec::linear(&format!("{} rate (°/s)", axis.name())),
                series,
            )
        })
        .collect();
    Figure::stacked(
        &format!("Speed steps over {} s", inputs::LONG_STEP_S),
        AxisSpec::linear("time (s)"),
        panels,
    )
}
