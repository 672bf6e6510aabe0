//! Section 3 of the simulated gimbal's report, disturbance rejection (tables 6.3/6.4): the
//! model's accuracy under a torque sine per frequency beside the thesis's, the amplitude the
//! thesis's numbers imply, the reading (shipped models only), and the figure.

use std::fmt::Write as _;

use super::{min_max, mrad};
use crate::plant::Axis;
use crate::report::figures::{AxisSpec, Figure, Panel, Series, Style};
use crate::report::markdown::{figure, fixed, table};
use crate::report::sim::{Run, SimReport, inputs, thesis};

/// A row of the experiment: (axis, Hz, FOC run, IOC run).
type Row = (Axis, f64, Run, Run);

/// The section: the conditions, the table, the figure, the reading.
pub(super) fn section(r: &SimReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## 3. Disturbance rejection (tables 6.3/6.4)\n");
    let _ = writeln!(
        s,
        "`--scenario disturbance`, torque sine on the body from t = 0, zero speed demand, 5 s, \
         simulation-optimal gains of tables 6.1/6.2. The thesis does not state the disturbance \
         amplitude; we used **{} Nm**. (Both tables are captioned \"Elevation Axis\" in the \
         thesis; the text puts table 6.3 on the traverse and 6.4 on the elevation.) \"whole\" is \
         the CLI's figure over the whole record; \"after {} s\" leaves out the engagement \
         transient of a sine switched on at t = 0 (the same accuracy over the gyro rate from t = \
         {} s). \"Implied amplitude\" = thesis FOC ÷ model FOC (whole) × {} Nm: the amplitude at \
         which the linear model would reproduce the thesis's FOC number.\n",
        inputs::DISTURBANCE_NM,
        inputs::DISTURBANCE_SKIP_S,
        inputs::DISTURBANCE_SKIP_S,
        inputs::DISTURBANCE_NM,
    );
    s.push_str(&rejection_table(r));
    let _ = writeln!(s, "\n(mrad unless stated.)\n");
    s.push_str(&figure(
        "disturbance",
        "Disturbance rejection per frequency: the model (lines) and the thesis's tables 6.3/6.4 (points)",
    ));
    s.push('\n');
    if r.models.shipped {
        s.push_str(&reading(r));
    }
    s
}

/// Per axis and frequency: the model's FOC and IOC (whole record and after the transient)
/// beside the thesis's, and the amplitude the thesis's FOC implies.
fn rejection_table(r: &SimReport) -> String {
    let rows: Vec<Vec<String>> = r
        .disturbance
        .iter()
        .map(|(axis, f, foc, ioc)| {
            let (tf, ti) = thesis_dist(*axis, *f);
            let (wf, wi) = (mrad(foc), mrad(ioc));
            vec![
                axis.name().into(),
                format!("{f}"),
                fixed(wf, 3),
                fixed(wi, 3),
                fixed(wf / wi, 3),
                fixed(foc.after_skip_mrad.unwrap_or(f64::NAN), 3),
                fixed(ioc.after_skip_mrad.unwrap_or(f64::NAN), 3),
                fixed(tf, 3),
                fixed(ti, 3),
                fixed(tf / ti, 3),
                fixed(tf / wf * inputs::DISTURBANCE_NM * 1e3, 1),
            ]
        })
        .collect();
    table(
        &[
            "axis",
            "f (Hz)",
            "model FOC whole",
            "model IOC whole",
            "FOC/IOC",
            "model FOC after 1 s",
            "model IOC after 1 s",
            "thesis FOC",
            "thesis IOC",
            "thesis FOC/IOC",
            "implied amplitude (mNm)",
        ],
        &rows,
    )
}

/// The reading against the thesis: the shape over frequency, FOC against IOC (shipped
/// models).
fn reading(r: &SimReport) -> String {
    let mut s = String::new();
    let per = |axis: Axis| -> Vec<&Row> { r.disturbance.iter().filter(|x| x.0 == axis).collect() };
    let (tr, el) = (per(Axis::Traverse), per(Axis::Elevation));
    let span = |v: &[&Row], g: &dyn Fn(&Row) -> f64| {
        (
            v.first().map_or(f64::NAN, |x| g(x)),
            v.last().map_or(f64::NAN, |x| g(x)),
        )
    };
    let (t_first, t_last) = span(&tr, &|x| mrad(&x.2));
    let implied = |x: &Row| thesis_dist(x.0, x.1).0 / mrad(&x.2) * 1e3;
    let (ti0, ti1) = span(&tr, &implied);
    let (ei0, ei1) = span(&el, &implied);
    let thesis_fall = {
        let v = thesis::DISTURBANCE_MRAD[0].1;
        v[0].1 / v[v.len() - 1].1
    };
    let better: Vec<f64> = thesis::DISTURBANCE_MRAD
        .iter()
        .flat_map(|(_, v)| v.iter().map(|(_, f, i)| (1.0 - f / i) * 100.0))
        .filter(|b| *b > 0.0)
        .collect();
    let (blo, bhi) = min_max(&better);
    let steady: Vec<String> = tr
        .iter()
        .filter(|x| x.1 >= 20.0)
        .map(|x| {
            format!(
                "{} vs {}",
                fixed(x.2.after_skip_mrad.unwrap_or(f64::NAN), 3),
                fixed(x.3.after_skip_mrad.unwrap_or(f64::NAN), 3)
            )
        })
        .collect();
    let el5 = el.first();
    let _ = writeln!(
        s,
        "Reading (written for the shipped models):\n\n\
         - **Shape**: in the model the error falls steeply with frequency (traverse {} → {} \
         mrad from {} to {} Hz: above the loop's bandwidth the disturbance sees the bare 1/(Js) \
         and the angle ~ 1/(J ω²)). The thesis's numbers fall only {}× on the traverse and rise \
         again at 40 Hz on the elevation. No single amplitude fits: the implied amplitude goes \
         from {} to {} mNm (traverse) and {} to {} mNm (elevation). A fixed-amplitude torque \
         sine through G_plant/(1 + G_plant G_cont) cannot produce the thesis's frequency shape \
         with these J and gains, so the thesis's experiment differed from the one described \
         (amplitude per frequency, measured quantity or record length are not stated). We did \
         not adjust the model to it.\n\
         - **FOC vs IOC**: the thesis finds the FOC {}–{} % better wherever it is better. On \
         the model, after the first second at 20 Hz and above on the traverse: {}; at 5 Hz on \
         the elevation {} vs {}; over the whole record the FOC/IOC column shows where the FOC's \
         weaker low-frequency action lets the engagement transient (a rate offset left by the \
         sine's start) decay more slowly.\n",
        fixed(t_first, 1),
        fixed(t_last, 2),
        inputs::DISTURBANCE_HZ[0],
        inputs::DISTURBANCE_HZ[inputs::DISTURBANCE_HZ.len() - 1],
        fixed(thesis_fall, 1),
        fixed(ti0, 1),
        fixed(ti1, 1),
        fixed(ei0, 1),
        fixed(ei1, 1),
        fixed(blo, 0),
        fixed(bhi, 0),
        steady.join(", "),
        fixed(el5.and_then(|x| x.2.after_skip_mrad).unwrap_or(f64::NAN), 1),
        fixed(el5.and_then(|x| x.3.after_skip_mrad).unwrap_or(f64::NAN), 1),
    );
    s
}

fn thesis_dist(axis: Axis, f: f64) -> (f64, f64) {
    thesis::DISTURBANCE_MRAD
        .iter()
        .find(|(a, _)| *a == axis)
        .and_then(|(_, v)| v.iter().find(|x| x.0 == f))
        .map_or((f64::NAN, f64::NAN), |x| (x.1, x.2))
}

/// The figure: per axis (a panel each, log-log), the model's FOC and IOC as lines and the
/// thesis's tables as points.
pub(super) fn figures(r: &SimReport) -> Vec<(String, Figure)> {
    let panels = Axis::ALL
        .iter()
        .map(|&axis| {
            let rows: Vec<_> = r.disturbance.iter().filter(|x| x.0 == axis).collect();
            let th: Vec<(f64, f64, f64)> = thesis::DISTURBANCE_MRAD
                .iter()
                .find(|x| x.0 == axis)
                .map(|x| x.1.to_vec())
                .unwrap_or_default();
            let series = vec![
                Series::new(
                    "model FOC",
                    rows.iter().map(|x| (x.1, mrad(&x.2))).collect(),
                    Style::Line,
                    0,
                ),
                Series::new(
                    "model IOC",
                    rows.iter().map(|x| (x.1, mrad(&x.3))).collect(),
                    Style::Line,
                    1,
                ),
                Series::new(
                    "thesis FOC",
                    th.iter().map(|x| (x.0, x.1)).collect(),
                    Style::Points,
                    0,
                ),
                Series::new(
                    "thesis IOC",
                    th.iter().map(|x| (x.0, x.2)).collect(),
                    Style::Points,
                    1,
                ),
            ];
            Panel::new(AxisSpec::log(&format!("{} (mrad)", axis.name())), series)
        })
        .collect();
    let figure = Figure::stacked(
        &format!(
            "Disturbance rejection, {} Nm torque sine, tables 6.1/6.2 gains",
            inputs::DISTURBANCE_NM
        ),
        AxisSpec::log("disturbance frequency (Hz)").with_range(4.0, 50.0),
        panels,
    );
    vec![("disturbance".into(), figure)]
}
