//! `gimbal-bench campaign`: the thesis's whole optimal-tuning campaign (tables 5.16–5.19 and
//! the integer PI of 6.1/6.2, [`crate::tune::campaign`]) on the shipped models or those of a
//! directory; `campaign.md` (ours beside the thesis's) and `campaign.json` (every run's full
//! result) in a new output directory; progress and the wall time on stderr.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args as ClapArgs;

use crate::plant::Axis;
use crate::tune::campaign::{self, CampaignOptions, Models};

/// Arguments of `campaign`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Output directory for campaign.md and campaign.json; must not exist yet (written whole
    /// once every run finished, or not at all).
    #[arg(long)]
    pub out: PathBuf,
    /// Directory holding traverse.json and elevation.json (model files, docs/model-schema.md);
    /// default the shipped models.
    #[arg(long)]
    pub model_dir: Option<PathBuf>,
    /// Objective evaluations per run (default 5000: the thesis's 50 × 100).
    #[arg(long, default_value_t = 5000)]
    pub budget: usize,
    /// Seed of every run's optimizer and of the simulator's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Fewest evaluations per run: the PI^λ runs give a fifth of the budget to the λ = −1 face,
/// and each part needs the optimizers' minimum (see `tune`).
pub const MIN_BUDGET: usize = 200;

/// Runs `campaign`.
pub fn run(args: Args) -> Result<()> {
    super::check_output("out", &args.out, crate::output::Kind::Folder, None)?;
    if !(MIN_BUDGET..=1_000_000).contains(&args.budget) {
        bail!(
            "invalid --budget {}: allowed [{MIN_BUDGET}, 1000000] evaluations per run",
            args.budget
        );
    }
    let models = match &args.model_dir {
        None => Models::shipped(),
        Some(dir) => {
            if !dir.is_dir() {
                bail!(
                    "invalid --model-dir {}: not a directory (allowed a directory holding traverse.json and elevation.json)",
                    dir.display()
                );
            }
            let load = |axis: Axis| -> Result<_> {
                let path = dir.join(format!("{axis}.json"));
                if !path.is_file() {
                    bail!(
                        "invalid --model-dir {}: no {} (allowed a directory holding traverse.json and elevation.json)",
                        dir.display(),
                        path.display()
                    );
                }
                let m = super::sim::load_model_of("model-dir", Some(&path), axis)?;
                Ok((m, path.display().to_string()))
            };
            Models {
                traverse: load(Axis::Traverse)?,
                elevation: load(Axis::Elevation)?,
            }
        }
    };
    let runs = campaign::thesis_runs();
    let options = CampaignOptions {
        budget: args.budget,
        seed: args.seed,
    };
    eprintln!(
        "campaign: {} runs of {} evaluations (traverse: {}, elevation: {}), {} threads",
        runs.len(),
        args.budget,
        models.traverse.1,
        models.elevation.1,
        rayon::current_num_threads()
    );
    let c = campaign::run(&runs, &models, &options, &|k, n, r| {
        eprintln!(
            "campaign: run {k} of {n} done: table {} {} {} {} {}, {} {:.4e} in {:.2} s",
            r.run.table,
            r.run.axis,
            r.run.cost.label(),
            r.run.realization.label(),
            r.run.optimizer,
            r.result.cost_index,
            r.result.cost,
            r.result.wall_s
        );
    })
    .map_err(|e| anyhow!("{e}"))?;
    // Written only once every run succeeded, into a temporary folder renamed into place when
    // both files are complete: no half campaign on disk.
    let folder = crate::output::NewFolder::create(&args.out, false)
        .map_err(|e| e.for_option("out", false))?;
    let written = (|| -> Result<()> {
        std::fs::write(folder.path().join("campaign.md"), campaign::markdown(&c))
            .context("campaign.md")?;
        let json =
            std::fs::File::create(folder.path().join("campaign.json")).context("campaign.json")?;
        let mut w = std::io::BufWriter::new(json);
        serde_json::to_writer(&mut w, &c).context("campaign.json")?;
        w.flush().context("campaign.json")?;
        Ok(())
    })();
    match written {
        Ok(()) => folder.commit(),
        Err(e) => Err(folder.fail(format!("{e:#}"))),
    }
    .map_err(|e| e.for_option("out", false))?;
    eprintln!(
        "campaign: {} runs in {:.1} s wall time; wrote {} and {}",
        c.runs.len(),
        c.wall_s,
        args.out.join("campaign.md").display(),
        args.out.join("campaign.json").display()
    );
    Ok(())
}
