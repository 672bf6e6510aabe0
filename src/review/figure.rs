//! A plot of a reviewed span written as PNG or SVG with `plotters` (pure Rust; text through
//! `ab_glyph` with the embedded DejaVu Sans, so no system font library is needed). Minimal on
//! purpose — linear axes, lines with a legend — until the report's shared figure module
//! (`report::figures`) is in this branch; the review's export should then draw through it.

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Result, anyhow, bail};
use plotters::prelude::*;

/// DejaVu Sans (Bitstream Vera licence, assets/fonts/LICENSE-DejaVu.txt).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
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

/// One line of a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub name: String,
    pub rgb: [u8; 3],
    /// `[x, y]`; NaN points are skipped.
    pub points: Vec<[f64; 2]>,
}

/// A plot: title, axis labels with units, lines.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotFigure {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// The x range shown (`None`: from the data).
    pub x_range: Option<(f64, f64)>,
    pub series: Vec<Series>,
}

/// Pixel size of an exported figure.
pub const SIZE: (u32, u32) = (1200, 500);

impl PlotFigure {
    fn ranges(&self) -> Result<((f64, f64), (f64, f64))> {
        let pts = || {
            self.series
                .iter()
                .flat_map(|s| s.points.iter())
                .filter(|p| p[0].is_finite() && p[1].is_finite())
        };
        let fold = |f: fn(&[f64; 2]) -> f64| {
            pts()
                .map(f)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                })
        };
        let x = self.x_range.unwrap_or_else(|| fold(|p| p[0]));
        let (y0, y1) = fold(|p| p[1]);
        if !(x.0.is_finite() && x.1.is_finite() && y0.is_finite() && y1.is_finite()) {
            bail!("the plot has no finite points to draw");
        }
        let widen = |(a, b): (f64, f64)| {
            let m = if b > a {
                (b - a) * 0.05
            } else {
                a.abs().max(1e-3) * 0.1
            };
            (a - m, b + m)
        };
        let x = if x.1 > x.0 { x } else { widen(x) };
        Ok((x, widen((y0, y1))))
    }

    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, plotters::coord::Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing the plot: {e}");
        let ((x0, x1), (y0, y1)) = self.ranges()?;
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&self.title, (FAMILY, 20).into_font())
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(&self.x_label)
            .y_desc(&self.y_label)
            .label_style((FAMILY, 13).into_font())
            .axis_desc_style((FAMILY, 14).into_font())
            .draw()
            .map_err(err)?;
        for s in &self.series {
            let color = RGBColor(s.rgb[0], s.rgb[1], s.rgb[2]);
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p[0].is_finite() && p[1].is_finite())
                .map(|p| (p[0], p[1]))
                .collect();
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(err)?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 13).into_font())
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
        Ok(())
    }

    /// The plot as an SVG document.
    pub fn to_svg_string(&self) -> Result<String> {
        register_font()?;
        let mut out = String::new();
        self.draw(SVGBackend::with_string(&mut out, SIZE).into_drawing_area())?;
        Ok(out)
    }

    /// Writes the plot as SVG to a new file (an existing one is never overwritten).
    pub fn write_svg(&self, path: &Path) -> Result<()> {
        let svg = self.to_svg_string()?;
        write_new(path, svg.as_bytes())
    }

    /// Writes the plot as PNG to a new file (an existing one is never overwritten).
    pub fn write_png(&self, path: &Path) -> Result<()> {
        register_font()?;
        if path.exists() {
            bail!(
                "cannot create {}: the file exists (an existing file is never overwritten)",
                path.display()
            );
        }
        // plotters' bitmap encoder writes the PNG when the area is presented.
        self.draw(BitMapBackend::new(path, SIZE).into_drawing_area())
    }
}

fn write_new(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|e| {
            anyhow!(
                "cannot create {} ({e}; an existing file is never overwritten)",
                path.display()
            )
        })?;
    f.write_all(bytes)
        .map_err(|e| anyhow!("writing {}: {e}", path.display()))
}
