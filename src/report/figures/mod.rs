//! Figures as plain data, drawn to SVG or PNG.
//!
//! A [`Figure`] says what is plotted — a title, one or more panels stacked on a shared x axis
//! (a Bode plot is magnitude over phase), axes with units, linear or logarithmic scales, series
//! of (x, y) lines or points and labelled markers — and nothing about how; [`to_svg`] and
//! [`to_png`] draw it with `plotters` (pure Rust: text through `ab_glyph` with the embedded
//! DejaVu Sans, so no system font library is needed). The report draws every figure through
//! here, and an export of the console's plots can share it.
//!
//! Logarithmic axes are ticked 1-2-5 per decade (the labels of a Bode plot in Hz); linear ones
//! at 1-2-5 multiples of a power of ten.
//!
//! `draw` draws a figure on a plotters backend (the font, the palette, the 1-2-5 axes, each
//! panel's mesh, series and markers).

mod draw;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

/// How an axis maps values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    /// Base-10 logarithmic; every value must be > 0.
    Log,
}

/// One axis: its label (with the unit, e.g. "frequency (Hz)"), scale and range (`None`: from
/// the data, with a margin on a linear axis).
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSpec {
    pub label: String,
    pub scale: Scale,
    pub range: Option<(f64, f64)>,
}

impl AxisSpec {
    /// A linear axis ranged from the data.
    pub fn linear(label: &str) -> Self {
        Self {
            label: label.to_string(),
            scale: Scale::Linear,
            range: None,
        }
    }

    /// A logarithmic axis ranged from the data.
    pub fn log(label: &str) -> Self {
        Self {
            label: label.to_string(),
            scale: Scale::Log,
            range: None,
        }
    }

    /// The same axis with a fixed range.
    pub fn with_range(mut self, lo: f64, hi: f64) -> Self {
        self.range = Some((lo, hi));
        self
    }
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Line,
    /// Dashed line (a reference: the exact operator, the demand).
    Dashed,
    /// Filled circles (measured points).
    Points,
}

/// One series of (x, y) values; non-finite points (and, on a log axis, points ≤ 0) are left
/// out, breaking a line there.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend's text.
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    /// Index into the palette (the same index, the same colour, across panels).
    pub color: usize,
}

impl Series {
    pub fn new(name: &str, points: Vec<(f64, f64)>, style: Style, color: usize) -> Self {
        Self {
            name: name.to_string(),
            points,
            style,
            color,
        }
    }
}

/// A labelled point (a crossover, a margin).
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    pub x: f64,
    pub y: f64,
    pub label: String,
}

/// One panel: a y axis and what is drawn against it.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    pub y: AxisSpec,
    pub series: Vec<Series>,
    pub markers: Vec<Marker>,
}

impl Panel {
    /// A panel of `series` without markers.
    pub fn new(y: AxisSpec, series: Vec<Series>) -> Self {
        Self {
            y,
            series,
            markers: Vec::new(),
        }
    }
}

/// A figure: panels stacked top to bottom over one x axis.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub title: String,
    pub x: AxisSpec,
    pub panels: Vec<Panel>,
    /// Size in pixels (the SVG's user units).
    pub width: u32,
    pub height: u32,
}

impl Figure {
    /// A one-panel figure of the default size.
    pub fn single(title: &str, x: AxisSpec, y: AxisSpec, series: Vec<Series>) -> Self {
        Self {
            title: title.to_string(),
            x,
            panels: vec![Panel::new(y, series)],
            width: 900,
            height: 520,
        }
    }

    /// Panels stacked over one x axis, of the default size of a stacked figure.
    pub fn stacked(title: &str, x: AxisSpec, panels: Vec<Panel>) -> Self {
        Self {
            title: title.to_string(),
            x,
            panels,
            width: 900,
            height: 720,
        }
    }

    /// A Bode plot: the magnitude (its y axis labelled `mag_label`) over the phase in degrees.
    pub fn bode(
        title: &str,
        x: AxisSpec,
        mag_label: &str,
        mag: Vec<Series>,
        phase: Vec<Series>,
    ) -> Self {
        Self::stacked(
            title,
            x,
            vec![
                Panel::new(AxisSpec::linear(mag_label), mag),
                Panel::new(AxisSpec::linear("phase (°)"), phase),
            ],
        )
    }
}

/// The figure as an SVG document.
pub fn to_svg(fig: &Figure) -> Result<String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (fig.width, fig.height)).into_drawing_area();
        draw::draw(fig, root)?;
    }
    Ok(out)
}

/// The figure as a PNG image (8-bit RGB). plotters draws into a pixel buffer; the `png` crate
/// encodes it, so no image library is built for one encoder (plotters' own would bring a
/// second version of `image`).
pub fn to_png(fig: &Figure) -> Result<Vec<u8>> {
    let (w, h) = (fig.width, fig.height);
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw::draw(fig, root)?;
    }
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc
        .write_header()
        .map_err(|e| anyhow!("cannot encode PNG: {e}"))?;
    writer
        .write_image_data(&rgb)
        .map_err(|e| anyhow!("cannot encode PNG: {e}"))?;
    writer
        .finish()
        .map_err(|e| anyhow!("cannot encode PNG: {e}"))?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_has_an_svg_root_and_a_log_axis_refuses_zero_range() {
        let fig = Figure::single(
            "t",
            AxisSpec::log("f (Hz)"),
            AxisSpec::linear("dB"),
            vec![Series::new(
                "a",
                vec![(1.0, 0.0), (10.0, -20.0), (100.0, -40.0)],
                Style::Line,
                0,
            )],
        );
        let svg = to_svg(&fig).unwrap();
        assert!(svg.trim_start().starts_with("<svg"), "{}", &svg[..80]);
        let bad = Figure::single(
            "t",
            AxisSpec::log("f").with_range(0.0, 10.0),
            AxisSpec::linear("y"),
            vec![],
        );
        assert!(to_svg(&bad).is_err());
    }
}
