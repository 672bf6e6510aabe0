//! Reports: the thesis's experiments on the simulated gimbal (or on given models) and the
//! reports of recorded sessions, as one Markdown document with figures in SVG and PNG.
//!
//! - [`figures`]: a figure as plain data, drawn to SVG or PNG (shared with any plot export).
//! - [`sim`]: the experiments and their figures, computed by the library in the run.
//! - [`sim_doc`]: the simulated gimbal's document (docs/sim-report.md is its output).
//! - [`session`]: a recorded session's report.
//! - [`markdown`]: tables and number formats.
//!
//! [`write`] puts a document and its figures into a new output folder.

pub mod figures;
pub mod markdown;
pub mod session;
pub mod sim;
pub mod sim_doc;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

use figures::Figure;

/// The report's files: `dir/report.md` and `dir/fig/NAME.svg`, `.png`.
#[derive(Debug, Clone)]
pub struct Written {
    pub markdown: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// Writes `markdown` to `out/report.md` and every figure as `out/fig/NAME.svg` and `.png`.
/// An existing `out` is refused (nothing is written) unless `force`, which replaces the
/// report's own files and leaves anything else in the folder alone. Every figure is drawn
/// before any file is written, so a figure that cannot be drawn leaves no half report.
pub fn write(
    out: &Path,
    force: bool,
    markdown: &str,
    figs: &[(String, Figure)],
) -> Result<Written> {
    if out.exists() && !force {
        bail!(
            "invalid --out {}: it exists already: choose another --out or pass --force (nothing was overwritten)",
            out.display()
        );
    }
    if out.exists() && !out.is_dir() {
        bail!(
            "invalid --out {}: it is a file, not a folder",
            out.display()
        );
    }
    let svgs = figs
        .iter()
        .map(|(name, f)| figures::to_svg(f).with_context(|| format!("figure {name}")))
        .collect::<Result<Vec<String>>>()?;
    let fig_dir = out.join("fig");
    std::fs::create_dir_all(&fig_dir)
        .with_context(|| format!("invalid --out {}: cannot create the folder", out.display()))?;
    let mut written = Vec::new();
    for ((name, f), svg) in figs.iter().zip(svgs) {
        let svg_path = fig_dir.join(format!("{name}.svg"));
        std::fs::write(&svg_path, svg)
            .with_context(|| format!("cannot write {}", svg_path.display()))?;
        let png_path = fig_dir.join(format!("{name}.png"));
        figures::to_png(f, &png_path).with_context(|| format!("figure {name}"))?;
        written.push(svg_path);
        written.push(png_path);
    }
    let md = out.join("report.md");
    std::fs::write(&md, markdown).with_context(|| format!("cannot write {}", md.display()))?;
    Ok(Written {
        markdown: md,
        figures: written,
    })
}
