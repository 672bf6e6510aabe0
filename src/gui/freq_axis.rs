//! Log-frequency axes for the console's Bode plots: the plots' x is log10(f / Hz), and this
//! module gives them a 1-2-5 grid labelled in Hz (…, 5, 10, 20, 50, 100, 200, …), minor lines
//! at the other integers of each decade, and a hover readout in Hz. Used through
//! [`frequency_axis`] on an `egui_plot::Plot`.

use egui_plot::{GridInput, GridMark, Plot};

/// `step_size` of a decade line (1, 10, 100, … Hz): the strongest line.
const DECADE: f64 = 1.0;
/// `step_size` of a 2 or 5 line: about a third of a decade to its neighbours.
const ONE_TWO_FIVE: f64 = 0.3;
/// `step_size` of a labelled in-between line (3, 4, 6, 7, 8, 9) when the view is too narrow to
/// hold three 1-2-5 marks.
const FINE_LABELLED: f64 = 0.1;
/// `step_size` of an unlabelled minor line.
const MINOR: f64 = 0.04;

/// The grid marks over `lo..=hi` (log10 Hz): every integer multiple of each decade, 1-2-5 ones
/// labelled and stronger; when fewer than three 1-2-5 marks are in view, the others are labelled
/// too.
pub fn log_marks(lo: f64, hi: f64) -> Vec<GridMark> {
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    if !(lo.is_finite() && hi.is_finite()) || hi - lo > 30.0 {
        return Vec::new();
    }
    let mut marks = Vec::new();
    for decade in (lo.floor() as i32 - 1)..=(hi.ceil() as i32) {
        for m in 1..=9 {
            let value = (m as f64).log10() + decade as f64;
            if value < lo - 1e-9 || value > hi + 1e-9 {
                continue;
            }
            let step_size = match m {
                1 => DECADE,
                2 | 5 => ONE_TWO_FIVE,
                _ => MINOR,
            };
            marks.push(GridMark { value, step_size });
        }
    }
    if marks.iter().filter(|g| g.step_size >= ONE_TWO_FIVE).count() < 3 {
        for g in &mut marks {
            if g.step_size == MINOR {
                g.step_size = FINE_LABELLED;
            }
        }
    }
    marks
}

/// True for a mark that carries a label.
pub fn is_labelled(mark: &GridMark) -> bool {
    mark.step_size >= FINE_LABELLED
}

/// A frequency in Hz as an axis label: "5", "20", "0.5", "0.01", "1000".
pub fn hz_label(f_hz: f64) -> String {
    if !f_hz.is_finite() || f_hz <= 0.0 {
        return String::new();
    }
    // Marks sit on 1…9 × 10^k: round to the digits that the decade needs.
    let decimals = (-f_hz.log10().floor()).max(0.0) as usize;
    let s = format!("{f_hz:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// The labelled frequencies (Hz) of a view `f_lo..=f_hi` Hz, as the axis shows them.
pub fn labelled_hz(f_lo: f64, f_hi: f64) -> Vec<String> {
    log_marks(f_lo.log10(), f_hi.log10())
        .iter()
        .filter(|g| is_labelled(g))
        .map(|g| hz_label(10f64.powf(g.value)))
        .collect()
}

/// A frequency in Hz for a hover readout, to about four significant digits.
pub fn hz_readout(f_hz: f64) -> String {
    if f_hz >= 100.0 {
        format!("{f_hz:.1}")
    } else if f_hz >= 10.0 {
        format!("{f_hz:.2}")
    } else {
        format!("{f_hz:.3}")
    }
}

/// Gives `plot` the 1-2-5 log-frequency x axis (labels in Hz, named `x_label` when given) and a
/// hover readout "f Hz, y `y_unit`".
pub fn frequency_axis<'a>(plot: Plot<'a>, x_label: Option<&str>, y_unit: &'a str) -> Plot<'a> {
    let plot = plot
        .x_grid_spacer(|input: GridInput| log_marks(input.bounds.0, input.bounds.1))
        .x_axis_formatter(|mark, _range| {
            if is_labelled(&mark) {
                hz_label(10f64.powf(mark.value))
            } else {
                String::new()
            }
        })
        .label_formatter(move |pos| {
            let (name, p) = match pos {
                egui_plot::HoverPosition::NearDataPoint {
                    plot_name,
                    position,
                    ..
                } => (*plot_name, *position),
                egui_plot::HoverPosition::Elsewhere { position } => ("", *position),
            };
            let f = hz_readout(10f64.powf(p.x));
            let head = if name.is_empty() {
                String::new()
            } else {
                format!("{name}\n")
            };
            Some(format!("{head}{f} Hz, {:.2} {y_unit}", p.y))
        });
    match x_label {
        Some(l) => plot.x_axis_label(l.to_string()),
        None => plot,
    }
}

/// `n` frequencies spaced evenly in log between `f_lo` and `f_hi` (Hz), both included.
pub fn log_space(f_lo: f64, f_hi: f64, n: usize) -> Vec<f64> {
    let (a, b) = (f_lo.log10(), f_hi.log10());
    let n = n.max(2);
    let mut f: Vec<f64> = (0..n)
        .map(|k| 10f64.powf(a + (b - a) * k as f64 / (n - 1) as f64))
        .collect();
    // The ends exactly as given.
    f[0] = f_lo;
    f[n - 1] = f_hi;
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_band_is_labelled_1_2_5_in_hz() {
        assert_eq!(
            labelled_hz(5.0, 200.0),
            ["5", "10", "20", "50", "100", "200"]
        );
        // The old formatter's labels were 10^x at the default grid: 19.953, 25.119, 31.623.
        for l in labelled_hz(5.0, 200.0) {
            assert!(!l.contains('.'), "{l}");
        }
    }

    #[test]
    fn other_bands() {
        assert_eq!(
            labelled_hz(0.01, 450.0),
            [
                "0.01", "0.02", "0.05", "0.1", "0.2", "0.5", "1", "2", "5", "10", "20", "50",
                "100", "200"
            ]
        );
        assert_eq!(labelled_hz(10.0, 200.0), ["10", "20", "50", "100", "200"]);
        // Zoomed in between two 1-2-5 marks: the other integers get labels.
        assert_eq!(labelled_hz(20.0, 45.0), ["20", "30", "40"]);
    }

    #[test]
    fn minor_lines_sit_on_every_integer_and_decades_are_strongest() {
        let marks = log_marks(5f64.log10(), 200f64.log10());
        let hz: Vec<f64> = marks.iter().map(|g| 10f64.powf(g.value)).collect();
        let want = [
            5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0,
            200.0,
        ];
        assert_eq!(hz.len(), want.len(), "{hz:?}");
        for (h, w) in hz.iter().zip(want) {
            assert!((h / w - 1.0).abs() < 1e-9, "{h} vs {w}");
        }
        let step = |f: f64| {
            marks
                .iter()
                .find(|g| (10f64.powf(g.value) / f - 1.0).abs() < 1e-9)
                .unwrap()
                .step_size
        };
        assert!(step(10.0) > step(20.0) && step(20.0) > step(30.0));
        assert_eq!(step(20.0), step(50.0));
    }

    #[test]
    fn labels_and_readouts() {
        assert_eq!(hz_label(5.0), "5");
        assert_eq!(hz_label(0.5), "0.5");
        assert_eq!(hz_label(0.02), "0.02");
        assert_eq!(hz_label(1000.0), "1000");
        assert_eq!(hz_label(10f64.powf(2f64.log10() + 1.0)), "20");
        assert_eq!(hz_readout(37.512), "37.51");
        assert!(log_marks(f64::NAN, 1.0).is_empty());
        let f = log_space(5.0, 200.0, 3);
        assert!((f[1] - (5.0f64 * 200.0).sqrt()).abs() < 1e-9);
        assert_eq!((f[0], f[2]), (5.0, 200.0));
    }
}
