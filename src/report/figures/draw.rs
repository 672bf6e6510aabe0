//! A [`Figure`] drawn on any plotters backend: the embedded font, the palette, axes ranged
//! from the data with 1-2-5 ticks (linear or per decade), then each panel's mesh, series (lines
//! broken where a point cannot be shown), markers and legend.

use std::ops::Range;
use std::sync::OnceLock;

use anyhow::{Result, anyhow, bail};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::prelude::*;

use super::{AxisSpec, Figure, Marker, Panel, Scale, Series, Style};

/// DejaVu Sans (Bitstream Vera licence, assets/fonts/LICENSE-DejaVu.txt): it has the Greek
/// letters and symbols the labels use (λ, μ, °, ²).
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// The font family the figures name; registered once per process.
const FAMILY: &str = "sans-serif";

fn register_font() -> Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        bail!("the embedded figure font cannot be read")
    }
}

/// Colours of series 0, 1, …: distinguishable, and in the order the report uses them (ours
/// first, the reference after).
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(90, 90, 90),
];

fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// An axis range for plotters: linear or log10, with 1-2-5 key points.
#[derive(Debug, Clone, Copy)]
struct Axis125 {
    lo: f64,
    hi: f64,
    log: bool,
}

impl Axis125 {
    fn t(&self, v: f64) -> f64 {
        if self.log {
            (v.log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    /// Ticks at m·10^k with m in `mantissas`, inside the range.
    fn log_ticks(&self, mantissas: &[f64]) -> Vec<f64> {
        let (k0, k1) = (
            self.lo.log10().floor() as i32,
            self.hi.log10().ceil() as i32,
        );
        let mut out = Vec::new();
        for k in k0..=k1 {
            for m in mantissas {
                let v = m * 10f64.powi(k);
                // Relative slack: 10^k is not exact in binary.
                if v >= self.lo * (1.0 - 1e-9) && v <= self.hi * (1.0 + 1e-9) {
                    out.push(v);
                }
            }
        }
        out
    }

    /// Linear ticks at multiples of the largest 1-2-5 step giving at most `max` of them.
    fn linear_ticks(&self, max: usize) -> Vec<f64> {
        let span = self.hi - self.lo;
        if span.is_nan() || span <= 0.0 || max == 0 {
            return vec![self.lo];
        }
        let raw = span / max.max(1) as f64;
        let p = 10f64.powf(raw.log10().floor());
        let step = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * p)
            .find(|s| span / s <= max as f64)
            .unwrap_or(10.0 * p);
        let first = (self.lo / step).ceil() as i64;
        let last = (self.hi / step).floor() as i64;
        (first..=last).map(|i| i as f64 * step).collect()
    }
}

impl Ranged for Axis125 {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        let t = self.t(*v);
        (limit.0 as f64 + t * (limit.1 - limit.0) as f64).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        let max = hint.max_num_points();
        if self.log {
            let light = hint.weight().allow_light_points();
            for set in [&[1.0, 2.0, 5.0][..], &[1.0][..]] {
                let ticks = self.log_ticks(set);
                if ticks.len() <= max || set.len() == 1 {
                    // The light grid: every integer mantissa, when the bold ticks are 1-2-5.
                    if light {
                        let all = self.log_ticks(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
                        if all.len() <= max {
                            return all;
                        }
                    }
                    return ticks;
                }
            }
            Vec::new()
        } else {
            self.linear_ticks(max.min(12))
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

/// A tick label: 1-2-5 values print without trailing zeros (0.5, 2, 1000, 2e-05).
fn tick_label(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:e}");
    }
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Whether the axes can show the point: finite, and > 0 on a log axis.
fn shown(x: f64, y: f64, xlog: bool, ylog: bool) -> bool {
    x.is_finite() && y.is_finite() && (!xlog || x > 0.0) && (!ylog || y > 0.0)
}

/// The points of `s` the axes can show ([`shown`]).
fn visible(points: &[(f64, f64)], xlog: bool, ylog: bool) -> impl Iterator<Item = (f64, f64)> {
    points
        .iter()
        .copied()
        .filter(move |&(x, y)| shown(x, y, xlog, ylog))
}

/// The range of an axis: given, or from `values` (a 5 % margin on a linear axis; whole
/// decades' 1-2-5 ticks on a log one are left to the data's ends).
fn resolve(spec: &AxisSpec, values: impl Iterator<Item = f64>, what: &str) -> Result<Axis125> {
    let log = spec.scale == Scale::Log;
    let (lo, hi) = match spec.range {
        Some(r) => r,
        None => {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for v in values {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            if !(lo.is_finite() && hi.is_finite()) {
                bail!("figure axis '{}' ({what}) has no data to show", spec.label);
            }
            if log {
                // A tenth of a decade each side keeps end points off the frame.
                if hi <= lo {
                    (lo / 2.0, hi * 2.0)
                } else {
                    (lo / 1.26, hi * 1.26)
                }
            } else {
                let span = if hi > lo {
                    hi - lo
                } else {
                    lo.abs().max(1e-12)
                };
                (lo - 0.05 * span, hi + 0.05 * span)
            }
        }
    };
    let ok = lo.is_finite() && hi.is_finite() && hi > lo && (!log || lo > 0.0);
    if !ok {
        bail!(
            "figure axis '{}' ({what}): invalid range {lo} … {hi}",
            spec.label
        );
    }
    Ok(Axis125 { lo, hi, log })
}

fn draw_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("cannot draw the figure: {e:?}")
}

/// A chart of one panel: the figure's x axis against the panel's y axis.
type PanelChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<Axis125, Axis125>>;

/// Draws `fig` on any plotters backend: the title, then each panel top to bottom over the
/// shared x axis (labelled on the bottom panel only).
pub(super) fn draw<DB: DrawingBackend>(
    fig: &Figure,
    root: DrawingArea<DB, plotters::coord::Shift>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    register_font()?;
    if fig.panels.is_empty() {
        bail!("figure '{}' has no panel", fig.title);
    }
    let xlog = fig.x.scale == Scale::Log;
    let x = resolve(
        &fig.x,
        fig.panels
            .iter()
            .flat_map(|p| p.series.iter())
            .flat_map(|s| visible(&s.points, xlog, false).map(|p| p.0)),
        "x",
    )?;
    root.fill(&WHITE).map_err(draw_err)?;
    let root = root
        .titled(&fig.title, (FAMILY, 20).into_font())
        .map_err(draw_err)?;
    let areas = root.split_evenly((fig.panels.len(), 1));
    let last = fig.panels.len() - 1;
    for (i, (panel, area)) in fig.panels.iter().zip(areas).enumerate() {
        draw_panel(&fig.x, x, panel, &area, i == last)?;
    }
    root.present().map_err(draw_err)?;
    Ok(())
}

/// One panel: its grid and axes, its series (a legend if any is named), its markers.
fn draw_panel<DB: DrawingBackend>(
    x_spec: &AxisSpec,
    x: Axis125,
    panel: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
    bottom: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let ylog = panel.y.scale == Scale::Log;
    let y = resolve(
        &panel.y,
        panel
            .series
            .iter()
            .flat_map(|s| visible(&s.points, x.log, ylog).map(|p| p.1))
            .chain(panel.markers.iter().map(|m| m.y)),
        "y",
    )?;
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(if bottom { 44 } else { 14 })
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)
        .map_err(draw_err)?;
    draw_mesh(&mut chart, x_spec, &panel.y, bottom)?;
    let mut legend = false;
    for s in &panel.series {
        legend |= draw_series(&mut chart, s, x.log, ylog)?;
    }
    draw_markers(&mut chart, &panel.markers)?;
    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font((FAMILY, 13).into_font())
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

/// The grid, the tick labels and the axis descriptions (the x axis's on the bottom panel).
fn draw_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut PanelChart<'a, DB>,
    x_spec: &AxisSpec,
    y_spec: &AxisSpec,
    bottom: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let xl = |v: &f64| tick_label(*v);
    let yl = |v: &f64| tick_label(*v);
    let mut mesh = chart.configure_mesh();
    mesh.x_label_formatter(&xl)
        .y_label_formatter(&yl)
        .y_desc(y_spec.label.as_str())
        .label_style((FAMILY, 13).into_font())
        .axis_desc_style((FAMILY, 14).into_font())
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(200, 200, 200));
    if bottom {
        mesh.x_desc(x_spec.label.as_str());
    } else {
        mesh.x_labels(0);
    }
    mesh.draw().map_err(draw_err)
}

/// The runs of `points` a line can join: a line breaks where a point cannot be shown.
fn line_runs(points: &[(f64, f64)], xlog: bool, ylog: bool) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for &(px, py) in points {
        match (shown(px, py, xlog, ylog), runs.last_mut()) {
            (true, Some(r)) => r.push((px, py)),
            (false, Some(r)) if !r.is_empty() => runs.push(Vec::new()),
            _ => {}
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

/// One series in its style; true if it put an entry in the legend (it has a name and a point).
fn draw_series<'a, DB: DrawingBackend + 'a>(
    chart: &mut PanelChart<'a, DB>,
    s: &Series,
    xlog: bool,
    ylog: bool,
) -> Result<bool>
where
    DB::ErrorType: 'static,
{
    let c = color(s.color);
    let mut legend = false;
    for (k, run) in line_runs(&s.points, xlog, ylog).into_iter().enumerate() {
        let drawn = match s.style {
            Style::Line => chart
                .draw_series(LineSeries::new(run, c.stroke_width(2)))
                .map_err(draw_err)?,
            Style::Dashed => chart
                .draw_series(DashedLineSeries::new(run, 6, 4, c.stroke_width(2)))
                .map_err(draw_err)?,
            Style::Points => chart
                .draw_series(run.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                .map_err(draw_err)?,
        };
        if k == 0 && !s.name.is_empty() {
            legend = true;
            let style = s.style;
            drawn.label(s.name.as_str()).legend(move |(lx, ly)| {
                // One element type for both: a line sample, or a dot on no line.
                let (path, r) = if style == Style::Points {
                    (vec![(10, 0), (10, 0)], 3)
                } else {
                    (vec![(0, 0), (20, 0)], 0)
                };
                EmptyElement::at((lx, ly))
                    + PathElement::new(path, c.stroke_width(2))
                    + Circle::new((10, 0), r, c.filled())
            });
        }
    }
    Ok(legend)
}

/// Labelled crosses; labels staggered so that markers close together (crossovers) stay
/// readable.
fn draw_markers<'a, DB: DrawingBackend + 'a>(
    chart: &mut PanelChart<'a, DB>,
    markers: &[Marker],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    for (k, m) in markers.iter().enumerate() {
        let dy = -16 - 15 * (k as i32 % 4);
        chart
            .draw_series(std::iter::once(
                EmptyElement::at((m.x, m.y))
                    + Cross::new((0, 0), 5, BLACK.stroke_width(2))
                    + Text::new(m.label.clone(), (7, dy), (FAMILY, 13).into_font()),
            ))
            .map_err(draw_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_are_1_2_5_in_range() {
        let a = Axis125 {
            lo: 0.1,
            hi: 400.0,
            log: true,
        };
        let t = a.log_ticks(&[1.0, 2.0, 5.0]);
        let want = [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0];
        assert_eq!(t.len(), want.len(), "{t:?}");
        for (g, w) in t.iter().zip(want) {
            assert!((g / w - 1.0).abs() < 1e-12, "{t:?}");
        }
    }

    #[test]
    fn linear_ticks_are_round() {
        let a = Axis125 {
            lo: -0.03,
            hi: 1.62,
            log: false,
        };
        let t = a.linear_ticks(10);
        assert_eq!(t.first().copied(), Some(0.0));
        assert!(t.len() <= 10 && t.len() >= 4, "{t:?}");
        assert_eq!(tick_label(0.2), "0.2");
        assert_eq!(tick_label(1000.0), "1000");
    }
}
