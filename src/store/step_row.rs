//! One step-metrics row, with one set of units, for every table of captured speed steps (the
//! console's Steps view, the review's steps and its A/B comparison): rise and settling time in
//! ms, overshoot in % of the step, the steady-state error in rad/s, the ITSE of the error.

use super::step::StepRecord;

/// The column headers of [`row`], in its order.
pub const HEADERS: [&str; 5] = [
    "rise 10–90 %",
    "overshoot",
    "settling 2 %",
    "steady-state error",
    "ITSE",
];

/// What a table shows where a value is missing (a level never reached).
pub const MISSING: &str = "—";

/// A time (s) in ms, two decimals; [`MISSING`] when there is none.
pub fn ms(t_s: Option<f64>) -> String {
    t_s.map_or(MISSING.into(), |t| format!("{:.2} ms", t * 1e3))
}

/// An overshoot in % of the step, one decimal.
pub fn overshoot(pct: Option<f64>) -> String {
    pct.map_or(MISSING.into(), |p| format!("{p:.1} %"))
}

/// A steady-state error of the speed loop (rad/s); `not settled` when there is none.
pub fn steady_state_error(e: Option<f64>) -> String {
    e.map_or("not settled".into(), |e| format!("{e:.4} rad/s"))
}

/// An ITSE, three significant decimals in exponent form.
pub fn itse(v: f64) -> String {
    format!("{v:.3e}")
}

/// The row of a capture: metrics (or why they could not be computed, in the first cell) and
/// the ITSE (or why not).
pub fn row(rec: &StepRecord) -> [String; 5] {
    let mut cells = match &rec.metrics {
        Ok(m) => [
            ms(m.rise_time_s),
            overshoot(Some(m.overshoot_pct)),
            ms(m.settling_time_s),
            steady_state_error(m.steady_state_error),
            String::new(),
        ],
        Err(e) => [
            e.clone(),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
        ],
    };
    cells[4] = rec
        .indexes
        .as_ref()
        .map_or_else(|e| e.clone(), |i| itse(i.itse));
    cells
}

/// The row of a step that was not captured: why, in the first cell.
pub fn failed_row(why: &str) -> [String; 5] {
    [
        why.to_string(),
        String::new(),
        String::new(),
        String::new(),
        String::new(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_set_of_units() {
        assert_eq!(ms(Some(0.01234)), "12.34 ms");
        assert_eq!(ms(None), "—");
        assert_eq!(overshoot(Some(4.25)), "4.2 %");
        assert_eq!(steady_state_error(Some(0.001)), "0.0010 rad/s");
        assert_eq!(steady_state_error(None), "not settled");
        assert_eq!(itse(0.000123), "1.230e-4");
        let rec = StepRecord {
            label: "x".into(),
            step_time_s: 0.0,
            t: vec![],
            demand: vec![],
            response: vec![],
            reference: 1.0,
            metrics: Err("never reached 90 %".into()),
            indexes: Err("no samples".into()),
        };
        assert_eq!(
            row(&rec),
            ["never reached 90 %", "", "", "", "no samples"].map(String::from)
        );
        assert_eq!(failed_row("lost")[0], "lost");
    }
}
