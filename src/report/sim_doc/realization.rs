//! Section 4 of the simulated gimbal's report, the realized s^λ: every FOC's integral term as
//! the servo unit realizes it (Muir's recursive Tustin, N = 5, at 1 ms) against the exact
//! operator, as worst errors and as a Bode figure of each distinct λ.

use std::fmt::Write as _;

use super::{frequency_axis, unwrap};
use crate::report::figures::{Figure, Series, Style};
use crate::report::markdown::{figure, fixed, table};
use crate::report::sim::SimReport;

/// The section: the worst errors of every FOC's realized integral term, then the figure.
pub(super) fn section(r: &SimReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## 4. The realized s^λ against the exact operator\n");
    let _ = writeln!(
        s,
        "The FOCs' integral term as the servo unit realizes it (Muir's recursive Tustin, N = 5, at \
         1 ms; `control::realization::compare_terms`) against the exact s^λ; worst errors over \
         {}–{} Hz:\n",
        r.realization.first().map_or(0.0, |x| x.2.band_hz.0),
        r.realization.first().map_or(0.0, |x| x.2.band_hz.1),
    );
    let at = |c: &crate::control::realization::TermComparison, f: f64| {
        c.points
            .iter()
            .min_by(|a, b| (a.f_hz - f).abs().total_cmp(&(b.f_hz - f).abs()))
            .map_or(f64::NAN, |p| p.realized_db - p.exact_db)
    };
    let rows: Vec<Vec<String>> = r
        .realization
        .iter()
        .map(|(axis, c, t)| {
            vec![
                axis.name().into(),
                c.label(*axis),
                fixed(t.exponent, 4),
                fixed(t.worst_db, 1),
                fixed(t.worst_deg, 1),
                fixed(at(t, 0.1), 1),
            ]
        })
        .collect();
    s.push_str(&table(
        &[
            "axis",
            "controller",
            "λ",
            "worst gain error (dB)",
            "worst phase error (°)",
            "gain error near 0.1 Hz (dB)",
        ],
        &rows,
    ));
    s.push('\n');
    s.push_str(&figure(
        "realization",
        "The realized s^λ (solid) against the exact operator (dashed)",
    ));
    s.push('\n');
    s
}

/// The figure: one realized curve (solid) and the exact operator (dashed) per distinct λ.
pub(super) fn figures(r: &SimReport) -> Vec<(String, Figure)> {
    let mut mag = Vec::new();
    let mut ph = Vec::new();
    let mut seen: Vec<f64> = Vec::new();
    for (_, _, t) in &r.realization {
        if seen.contains(&t.exponent) {
            continue;
        }
        let k = seen.len();
        seen.push(t.exponent);
        let l = format!("λ = {}", t.exponent);
        mag.push(Series::new(
            &format!("{l} Muir N = 5"),
            t.points.iter().map(|p| (p.f_hz, p.realized_db)).collect(),
            Style::Line,
            k,
        ));
        mag.push(Series::new(
            &format!("{l} exact"),
            t.points.iter().map(|p| (p.f_hz, p.exact_db)).collect(),
            Style::Dashed,
            k,
        ));
        ph.push(Series::new(
            "",
            unwrap(t.points.iter().map(|p| (p.f_hz, p.realized_deg)).collect()),
            Style::Line,
            k,
        ));
        ph.push(Series::new(
            "",
            t.points.iter().map(|p| (p.f_hz, p.exact_deg)).collect(),
            Style::Dashed,
            k,
        ));
    }
    let figure = Figure::bode(
        "Integral term s^λ realized at 1 ms vs exact",
        frequency_axis(),
        "gain (dB)",
        mag,
        ph,
    );
    vec![("realization".into(), figure)]
}
