//! `gimbal-bench ident`: identifies an axis model (J, delay, bi-quads) from a measured FRF and
//! writes it as a model file; the fit's figures on stdout. A thin wrapper over `ident::identify`.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Result, anyhow, bail};
use clap::Args as ClapArgs;

use crate::ident::{FitOptions, identify, load_frf, record_sources};
use crate::plant::{Axis, AxisModel};

/// Arguments of `ident`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The measured FRF: the JSON `sim --json` prints for a sweep (or its `frf` array), or a
    /// CSV `f_hz,mag_db,phase_deg[,coherence]`.
    #[arg(long, required_unless_present = "session", conflicts_with = "session")]
    pub frf: Option<PathBuf>,
    /// A recorded session: the FRF of its last sweep of --axis (as `frf --session` finds it).
    #[arg(long)]
    pub session: Option<PathBuf>,
    /// The axis the FRF was measured on: traverse or elevation.
    #[arg(long)]
    pub axis: String,
    /// Where to write the identified model (refused if it exists, unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// The model whose other fields (limits, sensors, friction, torque loop) the identified one
    /// keeps; default the axis's shipped model.
    #[arg(long)]
    pub base: Option<PathBuf>,
    /// A fixed number of bi-quads, 0 to 4 (default: chosen from the data).
    #[arg(long)]
    pub biquads: Option<usize>,
    /// Starting anti-resonance:resonance pairs, ZERO_HZ:POLE_HZ,... (default: from the FRF's
    /// dips and peaks).
    #[arg(long)]
    pub init: Option<String>,
    /// Fit only the points inside LO_HZ:HI_HZ.
    #[arg(long)]
    pub band: Option<String>,
    /// Replace an existing --out file (kept until the new one is complete).
    #[arg(long)]
    pub force: bool,
    /// Print the fit's figures as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `A:B` as two numbers, naming the option on error.
fn pair(option: &str, text: &str, what: &str) -> Result<(f64, f64)> {
    let parsed = text
        .split_once(':')
        .and_then(|(a, b)| Some((a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?)));
    parsed.ok_or_else(|| anyhow!("invalid --{option} '{text}': allowed {what}"))
}

/// Runs `ident`.
pub fn run(args: Args) -> Result<()> {
    let axis: Axis = args.axis.parse().map_err(|_| {
        anyhow!(
            "invalid --axis '{}': allowed traverse or elevation",
            args.axis
        )
    })?;
    super::check_output(
        "out",
        &args.out,
        crate::output::Kind::File,
        Some(args.force),
    )?;
    let base = match &args.base {
        Some(path) => AxisModel::load(path).map_err(|e| anyhow!("invalid --base: {e}"))?,
        None => AxisModel::default_for(axis),
    };
    if base.axis != axis {
        bail!(
            "invalid --base: its axis is {}, not --axis {axis}: allowed a model of the same axis",
            base.axis
        );
    }
    if let Some(n) = args.biquads
        && n > crate::plant::MAX_BIQUADS
    {
        bail!(
            "invalid --biquads {n}: allowed 0 to {}",
            crate::plant::MAX_BIQUADS
        );
    }
    let init = args
        .init
        .as_deref()
        .map(|text| {
            text.split(',')
                .map(|p| {
                    pair(
                        "init",
                        p.trim(),
                        "ZERO_HZ:POLE_HZ pairs separated by commas",
                    )
                })
                .collect::<Result<Vec<_>>>()
        })
        .transpose()?;
    let band = args
        .band
        .as_deref()
        .map(|b| pair("band", b, "LO_HZ:HI_HZ"))
        .transpose()?;
    let (frf, source) = match (&args.frf, &args.session) {
        (Some(path), _) => (
            load_frf(path).map_err(|e| anyhow!("invalid --frf: {e}"))?,
            path.display().to_string(),
        ),
        (None, Some(dir)) => session_frf(dir, axis)?,
        (None, None) => bail!("ident needs --frf FILE or --session DIR"),
    };
    let options = FitOptions {
        biquads: args.biquads,
        init,
        band,
        ..FitOptions::default()
    };
    let fit = identify(&frf, &base, &options).map_err(|e| anyhow!("ident: {e}"))?;
    let mut model = fit.model;
    let r = &fit.report;
    let date = humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string();
    let base_name = args
        .base
        .as_ref()
        .map_or(format!("the shipped {axis} model"), |p| {
            p.display().to_string()
        });
    record_sources(&mut model, r, &source, &base_name, &date[..10]);
    write_model(&args.out, &model, args.force)?;
    if args.json {
        let out = serde_json::json!({
            "model": args.out,
            "fit": r,
        });
        println!("{out}");
    } else {
        println!(
            "wrote {} ({} bi-quads; rms {:.3} dB / {:.2}°, worst {:.3} dB / {:.2}° over {:.1}–{:.1} Hz)",
            args.out.display(),
            r.biquads,
            r.residual.rms_db,
            r.residual.rms_deg,
            r.residual.worst_db,
            r.residual.worst_deg,
            r.band_hz.0,
            r.band_hz.1
        );
        for p in &r.parameters {
            let se = p
                .std_error
                .map_or(p.note.unwrap_or("").to_string(), |s| format!("± {s:.3e}"));
            println!("  {:28} {:>12.6e} {:6} {se}", p.name, p.value, p.unit);
        }
        println!("  bi-quads: {}", r.biquads_reason);
    }
    Ok(())
}

/// The FRF of the session's last sweep on `axis`, and a name for it in the model's sources.
fn session_frf(
    dir: &std::path::Path,
    axis: Axis,
) -> Result<(Vec<crate::analysis::frf::FrfPoint>, String)> {
    let reader = crate::session::SessionReader::open(dir)
        .map_err(|e| anyhow!("invalid --session = {}: {e:#}", dir.display()))?;
    let found = crate::session::sweeps::find_sweeps(&reader, None)
        .map_err(|e| anyhow!("invalid --session = {}: {e:#}", dir.display()))?;
    if !found.integrity.clean {
        super::export::note_integrity(&found.integrity);
    }
    let count = found.sweeps.iter().filter(|s| s.axis == axis).count();
    let Some(sweep) = found.sweeps.into_iter().rev().find(|s| s.axis == axis) else {
        bail!(
            "invalid --session = {}: it holds no sweep of the {axis} axis",
            dir.display()
        );
    };
    if let Some(reason) = &sweep.reason {
        eprintln!(
            "note: the session's last {axis} sweep {}: {reason}",
            sweep.end.describe()
        );
    }
    let frf = sweep
        .frf()
        .map_err(|e| anyhow!("invalid --session = {}: {e}", dir.display()))?;
    Ok((
        frf,
        format!(
            "the last of {count} {axis} sweeps in session {}",
            dir.display()
        ),
    ))
}

/// Writes the model file atomically; a file that exists is refused unless `force`, and then
/// kept until the new one is complete.
fn write_model(path: &std::path::Path, model: &AxisModel, force: bool) -> Result<()> {
    super::write_output("out", path, Some(force), |f| {
        f.write_all(model.to_json_string().as_bytes())?;
        f.write_all(b"\n")?;
        Ok(())
    })
}
