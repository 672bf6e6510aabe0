//! Reports: the thesis's experiments on the simulated gimbal (or on given models) and the
//! reports of recorded sessions, as one Markdown document with figures in SVG and PNG.
//!
//! - [`figures`]: a figure as plain data, drawn to SVG or PNG (shared with any plot export).
//! - [`sim`]: the experiments and their figures, computed by the library in the run.
//! - [`sim_doc`]: the simulated gimbal's document (docs/sim-report.md is its output).
//! - [`session`]: a recorded session's report, gathered from the recording.
//! - [`session_doc`]: that report as a document (its Markdown section and figures).
//! - [`markdown`]: tables and number formats.
//!
//! [`write`] puts a document and its figures into a new output folder.

pub mod figures;
pub mod markdown;
pub mod session;
pub mod session_doc;
pub mod sim;
pub mod sim_doc;

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use crate::output::{Kind, NewFile, NewFolder};
use figures::Figure;

/// The report's files: `dir/report.md` and `dir/fig/NAME.svg`, `.png`.
#[derive(Debug, Clone)]
pub struct Written {
    pub markdown: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// Writes `markdown` to `out/report.md` and every figure as `out/fig/NAME.svg` and `.png`,
/// atomically ([`crate::output`]): all or nothing. An existing `out` is refused (nothing is
/// written) unless `force`, which replaces the report's own entries, `report.md` and the
/// folder `fig/` (whole), and leaves anything else in the folder alone. Every figure is drawn
/// before any file is written; a new `out` is built under a temporary name and renamed into
/// place when complete; in an existing one the new `fig/` and `report.md` are built beside the
/// old ones and put in place only when both are complete (the old `fig/` comes back if the
/// new `report.md` cannot be put in place).
pub fn write(
    out: &Path,
    force: bool,
    markdown: &str,
    figs: &[(String, Figure)],
) -> Result<Written> {
    crate::output::check(out, Kind::Folder, force).map_err(|e| e.for_option("out", true))?;
    let svgs = figs
        .iter()
        .map(|(name, f)| figures::to_svg(f).with_context(|| format!("figure {name}")))
        .collect::<Result<Vec<String>>>()?;
    let draw = |fig_dir: &Path| -> Result<Vec<String>> {
        let mut names = Vec::new();
        for ((name, f), svg) in figs.iter().zip(&svgs) {
            let svg_name = format!("{name}.svg");
            std::fs::write(fig_dir.join(&svg_name), svg).context(svg_name.clone())?;
            let png_name = format!("{name}.png");
            let png = figures::to_png(f).with_context(|| format!("figure {name}"))?;
            std::fs::write(fig_dir.join(&png_name), png).context(png_name.clone())?;
            names.push(svg_name);
            names.push(png_name);
        }
        Ok(names)
    };
    let names = if out.exists() {
        let fig =
            NewFolder::create(&out.join("fig"), true).map_err(|e| e.for_option("out", true))?;
        let names = match draw(fig.path()) {
            Ok(n) => n,
            Err(e) => return Err(fig.fail(format!("{e:#}")).into()),
        };
        let mut md =
            NewFile::create(&out.join("report.md"), true).map_err(|e| e.for_option("out", true))?;
        if let Err(e) = md.write_all(markdown.as_bytes()) {
            return Err(md.fail(e).into());
        }
        let swapped = fig.swap()?;
        // A report.md that cannot be put in place drops `swapped`: the old fig/ comes back.
        md.commit()?;
        swapped.finish();
        names
    } else {
        let folder = NewFolder::create(out, false).map_err(|e| e.for_option("out", true))?;
        let fig_dir = folder.path().join("fig");
        let drawn = std::fs::create_dir(&fig_dir)
            .context("fig")
            .and_then(|()| draw(&fig_dir))
            .and_then(|n| {
                std::fs::write(folder.path().join("report.md"), markdown).context("report.md")?;
                Ok(n)
            });
        match drawn {
            Ok(n) => {
                folder.commit()?;
                n
            }
            Err(e) => return Err(folder.fail(format!("{e:#}")).into()),
        }
    };
    let fig_dir = out.join("fig");
    Ok(Written {
        markdown: out.join("report.md"),
        figures: names.iter().map(|n| fig_dir.join(n)).collect(),
    })
}
