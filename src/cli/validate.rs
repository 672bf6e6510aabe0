//! `gimbal-bench validate`: runs the inputs a recorded session holds through the simulator on a
//! model and compares the simulated gyro rate with the recorded one (`ident::validate`).

use std::path::PathBuf;

use anyhow::{Result, anyhow};
use clap::Args as ClapArgs;

use crate::ident::validate;
use crate::plant::{Axis, AxisModel};
use crate::session::SessionReader;

/// Arguments of `validate`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The model to validate (a model file, e.g. what `ident` wrote).
    #[arg(long)]
    pub model: PathBuf,
    /// The recorded session whose inputs are replayed.
    #[arg(long)]
    pub session: PathBuf,
    /// The axis to validate (default the model's).
    #[arg(long)]
    pub axis: Option<String>,
    /// Print the figures as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `validate`.
pub fn run(args: Args) -> Result<()> {
    let model = AxisModel::load(&args.model).map_err(|e| anyhow!("invalid --model: {e}"))?;
    let axis: Axis = match &args.axis {
        Some(a) => a
            .parse()
            .map_err(|_| anyhow!("invalid --axis '{a}': allowed traverse or elevation"))?,
        None => model.axis,
    };
    let reader = SessionReader::open(&args.session)
        .map_err(|e| anyhow!("invalid --session = {}: {e:#}", args.session.display()))?;
    let v = validate(&reader, axis, &model).map_err(|e| anyhow!("validate: {e}"))?;
    if !v.integrity.clean {
        super::export::note_integrity(&v.integrity);
    }
    if args.json {
        println!("{}", serde_json::to_string(&v)?);
        return Ok(());
    }
    println!(
        "{} on {}: {} frames ({} compared), simulated gyro rate against the recorded one: rms {:.2} %, worst {:.2} % of the peak rate",
        args.model.display(),
        args.session.display(),
        v.frames,
        v.frames_compared,
        v.rms_pct,
        v.worst_pct
    );
    println!("recording: {}", v.integrity.headline());
    if !v.gaps.is_empty() {
        println!(
            "gaps (the replay holds the last inputs through each; not compared after one until it lines up again if they changed):"
        );
        for g in &v.gaps {
            println!(
                "  {:>8.3}–{:<8.3} s {} frames ({:.3} s) missing: {}{}",
                g.from_s,
                g.to_s,
                g.frames,
                g.seconds,
                g.cause,
                if g.inputs_changed {
                    ", inputs changed across it"
                } else {
                    ""
                }
            );
        }
    }
    for (title, list) in [("segments", &v.segments), ("steps", &v.steps)] {
        println!("{title}:");
        for s in list {
            match &s.skipped {
                Some(why) => println!("  {:>8.3}–{:<8.3} s {:7} {why}", s.from_s, s.to_s, s.mode),
                None => println!(
                    "  {:>8.3}–{:<8.3} s {:7} {}peak {:.4} rad/s: rms {:.2} %, worst {:.2} %",
                    s.from_s,
                    s.to_s,
                    s.mode,
                    s.demand_rad_s
                        .map_or(String::new(), |d| format!("demand {d:.4} rad/s, ")),
                    s.peak_rad_s,
                    s.rms_pct,
                    s.worst_pct
                ),
            }
        }
    }
    Ok(())
}
