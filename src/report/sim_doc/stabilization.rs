//! Section 2 of the simulated gimbal's report, stabilization under the table 7.6 base motion:
//! the accuracy beside the thesis's table 7.7, the sensitivity runs (one thing changed each),
//! the reading against the hardware (shipped models only), and the gyro-rate figures.

use std::fmt::Write as _;

use super::{BASE, GYRO, cap, min_max, mrad, over_time};
use crate::plant::Axis;
use crate::report::figures::{AxisSpec, Figure, Series, Style};
use crate::report::markdown::{figure, fixed, table};
use crate::report::sim::{Run, SimReport, Variant, thesis};

/// A row of table 7.7 as the run gives it: (given disturbance, axis, FOC run, IOC run).
type Row = (&'static str, Axis, Run, Run);

/// The section: the accuracy table, the sensitivity runs, the figures, the reading.
pub(super) fn section(r: &SimReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## 2. Stabilization accuracy under the table 7.6 base motion\n"
    );
    let _ = writeln!(
        s,
        "`--scenario stewart`, 20 s, zero speed demand, hand-tuned gains of tables 7.4/7.5, \
         accuracy = 1σ of the detrended, integrated gyro rate (thesis 7.2), whole record; the \
         thesis's values are its table 7.7:\n"
    );
    s.push_str(&accuracy_table(r));
    let _ = writeln!(
        s,
        "\nSensitivity runs (same scenario and gains, one thing changed):\n"
    );
    s.push_str(&sensitivity_table(r));
    s.push('\n');
    for axis in Axis::ALL {
        s.push_str(&figure(
            &format!("stabilization-{}", axis.name()),
            &format!(
                "{} gyro rate under the whole table 7.6 base motion (dashed: the base rate about the axis)",
                cap(axis.name())
            ),
        ));
        s.push('\n');
    }
    if r.models.shipped {
        let floor = noise_floor(r);
        s.push_str(&coupling_reading(r, floor));
        s.push_str(&friction_reading(r));
        s.push_str(&model_parameters_reading(floor));
    }
    s
}

/// Table 7.7's rows: the model's FOC and IOC beside the thesis's.
fn accuracy_table(r: &SimReport) -> String {
    let rows: Vec<Vec<String>> = r
        .stabilization
        .iter()
        .zip(thesis::STABILIZATION_MRAD)
        .map(|((given, axis, f, i), (_, _, tf, ti))| {
            vec![
                given.to_string(),
                axis.name().into(),
                fixed(mrad(f), 3),
                fixed(mrad(i), 3),
                fixed(tf, 3),
                fixed(ti, 3),
            ]
        })
        .collect();
    table(
        &[
            "given disturbance",
            "axis",
            "model FOC (mrad)",
            "model IOC (mrad)",
            "thesis FOC (mrad)",
            "thesis IOC (mrad)",
        ],
        &rows,
    )
}

/// The sensitivity runs: per change, the four loops' accuracy.
fn sensitivity_table(r: &SimReport) -> String {
    let t = &r.models.traverse;
    let rows: Vec<Vec<String>> = r
        .sensitivity
        .iter()
        .map(|x| {
            let (label, d) = match x.what {
                Variant::RollOnly => (
                    "no base motion reaching the axis (`--stewart roll`): sensor-noise floor"
                        .to_string(),
                    4,
                ),
                Variant::NoCable => ("`base_coupling.enabled = false`".to_string(), 4),
                Variant::Friction => (
                    format!(
                        "`friction.enabled = true` (model values: Coulomb {} Nm, breakaway {} Nm)",
                        t.friction.coulomb_nm, t.friction.breakaway_nm
                    ),
                    3,
                ),
            };
            let mut row = vec![label];
            row.extend(x.runs.iter().map(|run| fixed(mrad(run), d)));
            row
        })
        .collect();
    table(
        &[
            "run",
            "traverse FOC",
            "traverse IOC",
            "elevation FOC",
            "elevation IOC",
        ],
        &rows,
    )
}

/// The lowest and highest accuracy of the runs without friction in the sensitivity table,
/// mrad: the sensor-noise floor.
fn noise_floor(r: &SimReport) -> (f64, f64) {
    let floor: Vec<f64> = r
        .sensitivity
        .iter()
        .filter(|x| x.what != Variant::Friction)
        .flat_map(|x| x.runs.iter().map(mrad))
        .collect();
    min_max(&floor)
}

/// The reading's heading and its bullets on the axes' coupling and on the cable spring as the
/// only path of the base motion (shipped models).
fn coupling_reading(r: &SimReport, (flo, fhi): (f64, f64)) -> String {
    let mut s = String::new();
    let t = &r.models.traverse;
    let get =
        |given: &str, axis: Axis| r.stabilization.iter().find(|x| x.0 == given && x.1 == axis);
    let all_t = get("all", Axis::Traverse);
    let yaw_t = get("yaw only", Axis::Traverse);
    let all_e = get("all", Axis::Elevation);
    let pitch_e = get("pitch only", Axis::Elevation);
    let same = |a: Option<&Row>, b: Option<&Row>| matches!((a, b), (Some(a), Some(b)) if mrad(&a.2) == mrad(&b.2) && mrad(&a.3) == mrad(&b.3));
    let yaw = crate::plant::BaseMotion::table_7_6().yaw;
    let yaw_angle = yaw.amplitude / (2.0 * std::f64::consts::PI * yaw.freq_hz);
    let ratio = |f: f64, t: f64| f / t;
    let (tf, ti) = all_t.map_or((f64::NAN, f64::NAN), |x| (mrad(&x.2), mrad(&x.3)));
    let (ef, ei) = all_e.map_or((f64::NAN, f64::NAN), |x| (mrad(&x.2), mrad(&x.3)));
    let th = thesis::STABILIZATION_MRAD;
    let _ = writeln!(
        s,
        "How to read this (written for the shipped models):\n\n\
         - All four loops stay stable under the base motion (also asserted by \
         tests/integration/sim_stabilization.rs: the gyro peak well below the base-rate peak, \
         no growth between halves of the record).\n\
         - \"All\" {} the single-axis row: the model projects yaw on the traverse and pitch \
         (and roll × sin ψ, ψ = 0) on the elevation, with no cross-axis coupling. The thesis's \
         hardware shows a small coupling ({} → {} mrad on the traverse when roll and pitch are \
         added); the model would need a kinematic coupling term to show it (BaseMotion's \
         `traverse_angle_rad` only rotates roll into the elevation).\n\
         - In the model the base motion reaches the payload **only through the assumed cable \
         spring-damper**: switched off, the accuracy drops to the sensor-noise floor ({}–{} \
         mrad). The figures of the table are therefore the loops' rejection of a small, slow \
         ({}–{} Hz) cable torque ({} Nm/rad × the {} rad amplitude of the yaw angle ≈ {} mNm \
         of spring torque on the traverse), i.e. of their gain at those frequencies, where \
         Muir's N = 5 FOC has little integral action: the elevation FOC is {}× the IOC ({} vs \
         {}), {} the thesis; the traverse FOC is {}× the IOC ({} vs {}), and the traverse \
         figures are {}× (FOC) and {}× (IOC) the thesis's.",
        if same(all_t, yaw_t) && same(all_e, pitch_e) {
            "equals"
        } else {
            "differs from"
        },
        th[0].2,
        th[2].2,
        fixed(flo, 4),
        fixed(fhi, 4),
        crate::plant::BaseMotion::table_7_6().roll.freq_hz,
        yaw.freq_hz,
        t.base_coupling.cable_stiffness_nm_per_rad,
        fixed(yaw_angle, 4),
        fixed(
            t.base_coupling.cable_stiffness_nm_per_rad * yaw_angle * 1e3,
            1
        ),
        fixed(ratio(ef, ei), 1),
        fixed(ef, 3),
        fixed(ei, 3),
        if ef > ei { "the opposite of" } else { "as in" },
        fixed(ratio(tf, ti), 2),
        fixed(tf, 3),
        fixed(ti, 3),
        fixed(tf / th[2].2, 1),
        fixed(ti / th[2].3, 1),
    );
    s
}

/// The bullet on the friction run (shipped models, when the run is there).
fn friction_reading(r: &SimReport) -> String {
    let mut s = String::new();
    let t = &r.models.traverse;
    let th = thesis::STABILIZATION_MRAD;
    let Some(fr) = r.sensitivity.iter().find(|x| x.what == Variant::Friction) else {
        return s;
    };
    let _ = writeln!(
        s,
        "- With friction on, the traverse torque command peaks at {} Nm FOC / {} Nm IOC \
         (breakaway {} Nm); the payload's gyro peaks at {} °/s for a {} °/s base, and the \
         controllers give {} and {} mrad. The hardware's {} mrad says that the friction the \
         real loop sees at these rates is far below the assumed {} Nm, or the real loop's \
         low-frequency gain far above the model's.\n",
        fixed(fr.runs[0].max_abs_torque_nm, 3),
        fixed(fr.runs[1].max_abs_torque_nm, 3),
        t.friction.breakaway_nm,
        fixed(fr.runs[0].max_abs_gyro_deg_s, 2),
        fixed(fr.runs[0].max_abs_base_deg_s, 2),
        fixed(mrad(&fr.runs[0]), 1),
        fixed(mrad(&fr.runs[1]), 1),
        th[2].2,
        t.friction.coulomb_nm,
    );
    s
}

/// Which of the model's parameters would move it towards the hardware (shipped models).
fn model_parameters_reading((flo, fhi): (f64, f64)) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Which parameters would move the model towards the hardware (not tuned here, on \
         purpose): `base_coupling` stiffness/damping and `friction` (the disturbance path: on \
         the hardware the base drags the payload through bearing friction and cables, of \
         unknown size), the realization order and band of s^λ (low-frequency gain: `order`, \
         or `method=oustaloup,wb=…` with a low `wb`), and gyro noise/bias (the floor, {}–{} \
         mrad here).\n",
        fixed(flo, 4),
        fixed(fhi, 4),
    );
    s
}

/// Per axis with an "all" row, the gyro rate of the FOC and the IOC under the whole base
/// motion, and the base rate (dashed).
pub(super) fn figures(r: &SimReport) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    for axis in Axis::ALL {
        let Some((_, _, foc, ioc)) = r.stabilization.iter().find(|x| x.0 == "all" && x.1 == axis)
        else {
            continue;
        };
        let series = vec![
            Series::new(
                &format!("FOC ({} mrad)", fixed(mrad(foc), 3)),
                over_time(foc, GYRO),
                Style::Line,
                0,
            ),
            Series::new(
                &format!("IOC ({} mrad)", fixed(mrad(ioc), 3)),
                over_time(ioc, GYRO),
                Style::Line,
                1,
            ),
            Series::new("base rate", over_time(foc, BASE), Style::Dashed, 7),
        ];
        out.push((
            format!("stabilization-{}", axis.name()),
            Figure::single(
                &format!(
                    "{} stabilization, table 7.6 base motion, tables 7.4/7.5 gains",
                    cap(axis.name())
                ),
                AxisSpec::linear("time (s)"),
                AxisSpec::linear("rate (°/s)"),
                series,
            ),
        ));
    }
    out
}
