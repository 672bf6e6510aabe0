//! `gimbal-bench export`: a recorded session's telemetry as CSV (decoded through the link's
//! decoder), and/or its manifest with the recovery report as JSON.

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow};
use clap::Args as ClapArgs;

use crate::session::{SessionReader, decode, write_csv};

/// Arguments of `export`.
#[derive(Debug, ClapArgs)]
#[command(group(clap::ArgGroup::new("what").required(true).multiple(true).args(["csv", "json"])))]
pub struct Args {
    /// The session folder.
    #[arg(long)]
    pub session: PathBuf,
    /// Write the telemetry to this CSV file (refused if it exists, unless --force).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Print the manifest with the recovery report and the decoded totals as JSON.
    #[arg(long)]
    pub json: bool,
    /// Replace an existing CSV file (kept until the new one is complete).
    #[arg(long)]
    pub force: bool,
}

/// Runs `export`.
pub fn run(args: Args) -> Result<()> {
    let reader = SessionReader::open(&args.session)
        .map_err(|e| anyhow!("invalid --session = {}: {e:#}", args.session.display()))?;
    if let Some(path) = &args.csv {
        super::check_output("csv", path, crate::output::Kind::File, Some(args.force))?;
    }
    let decoded = decode(&reader);
    let integrity = &decoded.integrity;
    let mut rows = None;
    if let Some(path) = &args.csv {
        rows = Some(super::write_output("csv", path, Some(args.force), |w| {
            write_csv(&decoded.samples, w)
        })?);
    }
    if args.json {
        let mut v = serde_json::to_value(&reader.manifest).context("encoding the manifest")?;
        if let Some(m) = v.as_object_mut() {
            m.insert("recovery".into(), serde_json::to_value(&reader.recovery)?);
            m.insert("decoded".into(), serde_json::to_value(decoded.stats)?);
            m.insert("integrity".into(), serde_json::to_value(integrity)?);
            // The command log of a crashed session lives in commands.jsonl.
            m.insert("commands".into(), serde_json::to_value(&reader.commands)?);
        }
        print_line(&serde_json::to_string_pretty(&v)?);
    } else if let (Some(path), Some(rows)) = (&args.csv, rows) {
        let cols = crate::session::export::columns(&decoded.samples);
        print_line(
            &serde_json::json!({
                "rows": rows,
                "columns": cols.len() + 1,
                "csv": path.display().to_string(),
                "crc_errors": decoded.stats.crc_errors,
                "lost": decoded.stats.lost,
                "recovered_cleanly": integrity.clean,
                "frames_expected": integrity.frames_expected,
                "frames_lost": integrity.frames_lost,
                "seconds_lost": integrity.seconds_lost,
                "gaps": integrity.losses.len(),
            })
            .to_string(),
        );
    }
    // What the rows lack, said where a person reads it (the JSON holds it too).
    if !integrity.clean {
        note_integrity(integrity);
    }
    Ok(())
}

/// One `note:` line on stderr per remark of a damaged session's integrity.
pub(crate) fn note_integrity(integrity: &crate::session::Integrity) {
    use std::io::Write;
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "note: the session is {}", integrity.headline());
    for r in &integrity.remarks {
        let _ = writeln!(err, "note: {r}");
    }
}

/// Prints to stdout; a closed pipe (`| head`) is not an error worth a panic.
fn print_line(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "{text}");
}
