//! A plot of a reviewed span written as PNG or SVG, drawn by the report's figure module
//! (`report::figures`), so the console's export and the reports share one drawing path (pure
//! Rust, the embedded font). Series take the report palette's colours in order.

use std::path::Path;

use anyhow::{Result, bail};

use crate::report::figures::{self, AxisSpec, Figure, Style};

/// One line of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<[f64; 2]>,
}

/// A plot: one panel of lines over device time.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotFigure {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// The x span shown (the data's own range when `None`).
    pub x_range: Option<(f64, f64)>,
    pub series: Vec<Series>,
}

/// Pixel size of an exported plot.
pub const SIZE: (u32, u32) = (1200, 500);

impl PlotFigure {
    /// The plot as the report's figure.
    fn figure(&self) -> Result<Figure> {
        if !self
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .any(|p| p[0].is_finite() && p[1].is_finite())
        {
            bail!("the plot has no finite points to draw");
        }
        let mut x = AxisSpec::linear(&self.x_label);
        if let Some((a, b)) = self.x_range
            && b > a
        {
            x = x.with_range(a, b);
        }
        let series = self
            .series
            .iter()
            .enumerate()
            .map(|(i, s)| {
                figures::Series::new(
                    &s.name,
                    s.points.iter().map(|p| (p[0], p[1])).collect(),
                    Style::Line,
                    i,
                )
            })
            .collect();
        let mut fig = Figure::single(&self.title, x, AxisSpec::linear(&self.y_label), series);
        (fig.width, fig.height) = SIZE;
        Ok(fig)
    }

    /// The plot as an SVG document.
    pub fn to_svg_string(&self) -> Result<String> {
        figures::to_svg(&self.figure()?)
    }

    /// Writes the plot as SVG to a new file, atomically (an existing one is never
    /// overwritten; complete or not at all).
    pub fn write_svg(&self, path: &Path) -> Result<()> {
        let svg = self.to_svg_string()?;
        Ok(crate::output::write_file(path, false, svg.as_bytes())?)
    }

    /// Writes the plot as PNG to a new file, atomically (an existing one is never
    /// overwritten; complete or not at all).
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let png = figures::to_png(&self.figure()?)?;
        Ok(crate::output::write_file(path, false, &png)?)
    }
}
