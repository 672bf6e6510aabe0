//! `gimbal-bench frf`: the FRF (torque command → gyro rate, with coherence) of every sweep in a
//! recorded session — stepped sines and multisines, the plan from the command log, the signals
//! through the session reader, `analysis::frf::estimate_frf` or
//! `analysis::multisine_frf::estimate_multisine_frf` — as a table, JSON or CSV.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use clap::Args as ClapArgs;
use serde_json::{Value, json};

use crate::analysis::FrfPoint;
use crate::error::Error;
use crate::link::Axis;
use crate::session::SessionReader;
use crate::session::sweeps::{RecordedSweep, SweepExcitation, find_sweeps, loop_name};

/// Arguments of `frf`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// The session folder.
    #[arg(long)]
    pub session: PathBuf,
    /// Only the sweeps of this axis: traverse or elevation.
    #[arg(long)]
    pub axis: Option<String>,
    /// Print {sweeps: [...]} as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Write the last sweep's (of --axis) FRF as CSV to FILE (refused if FILE exists).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Settling cycles the estimator skips at each frequency of a stepped sweep (default: the
    /// plan `sweep` noted, else 5, at most cycles − 1; a multisine's transient periods are its
    /// command's).
    #[arg(long, value_name = "N")]
    pub settle: Option<u32>,
}

/// A sweep with its FRF.
pub(crate) struct Measured {
    pub sweep: RecordedSweep,
    pub frf: Vec<FrfPoint>,
    pub planned: usize,
}

impl Measured {
    /// Estimates the FRF of a recorded sweep.
    pub(crate) fn of(sweep: RecordedSweep) -> Result<Measured> {
        let planned = sweep.schedule()?.points();
        let frf = sweep.frf()?;
        Ok(Measured {
            sweep,
            frf,
            planned,
        })
    }

    /// The sweep as JSON: axis, plan, loop, how it ended, and its FRF.
    pub(crate) fn json(&self) -> Value {
        let s = &self.sweep;
        let mut v = json!({
            "axis": s.axis.name(),
            "excitation": s.excitation.name(),
            "plan": s.excitation.plan_json(),
            "loop": loop_name(s.sweep_loop),
            "complete": s.is_complete(),
            "gaps": s.gaps,
            "end": s.end,
            "frequencies_completed": self.frf.len(),
            "frequencies_planned": self.planned,
            "settle_from": s.settle_from,
            "start_device_time_s": s.start_time_us.map(|t| t as f64 / 1e6),
            "samples": s.samples(),
            "filled_samples": s.filled_samples,
            "frf": self.frf,
        });
        if let Some(r) = &s.reason {
            v["reason"] = json!(r);
        }
        if s.frequency_checked > 0 {
            v["sweep_frequency_checked"] = json!(s.frequency_checked);
            v["sweep_frequency_mismatches"] = json!(s.frequency_mismatches);
        }
        v
    }

    /// One line naming the sweep: axis, loop, plan, how it ended.
    pub(crate) fn title(&self) -> String {
        let s = &self.sweep;
        let unit = match s.sweep_loop {
            crate::link::SweepLoop::OpenTorque => "Nm",
            crate::link::SweepLoop::ClosedSpeed => "rad/s",
        };
        let p = match &s.excitation {
            SweepExcitation::Stepped(p) => p,
            SweepExcitation::Multisine(p) => {
                return format!(
                    "{} multisine, loop {}: {}–{} Hz in {} Hz lines, {} transient + {} analysed \
                     periods of {} s, peak {} {unit}: {}, {} of {} frequencies",
                    s.axis,
                    loop_name(s.sweep_loop),
                    p.start_hz,
                    p.end_hz,
                    p.step_hz,
                    p.transient_periods,
                    p.periods,
                    1.0 / p.step_hz,
                    p.amplitude,
                    s.end_in_words(),
                    self.frf.len(),
                    self.planned
                );
            }
        };
        format!(
            "{} sweep, loop {}: {}–{} Hz in {} Hz steps, {} cycles ({} settling), {} {unit}: {}, \
             {} of {} frequencies",
            s.axis,
            loop_name(s.sweep_loop),
            p.start_hz,
            p.end_hz,
            p.step_hz,
            p.cycles,
            p.settle_cycles,
            p.amplitude,
            s.end_in_words(),
            self.frf.len(),
            self.planned
        )
    }

    /// A short table: every point up to 40, else about 20 evenly spaced ones and the last.
    pub(crate) fn table(&self, out: &mut impl Write, full_hint: &str) -> std::io::Result<()> {
        writeln!(out, "{}", self.title())?;
        if self.frf.is_empty() {
            return writeln!(out, "  (no frequency completed)");
        }
        writeln!(
            out,
            "  {:>8}  {:>10}  {:>11}  {:>9}",
            "f [Hz]", "|G| [dB]", "phase [deg]", "coherence"
        )?;
        let n = self.frf.len();
        let every = if n <= 40 { 1 } else { n.div_ceil(20) };
        let mut shown = 0;
        for (i, p) in self.frf.iter().enumerate() {
            if i % every == 0 || i + 1 == n {
                shown += 1;
                writeln!(
                    out,
                    "  {:>8.2}  {:>10.3}  {:>11.2}  {:>9.4}",
                    p.f_hz, p.mag_db, p.phase_deg, p.coherence
                )?;
            }
        }
        if shown < n {
            writeln!(
                out,
                "  ({shown} of {n} frequencies shown; {full_hint} gives all)"
            )?;
        }
        Ok(())
    }
}

/// Writes `f_hz,mag_db,phase_deg,coherence` rows to a new file, atomically (never
/// overwrites; complete or not at all).
pub(crate) fn write_csv(path: &Path, frf: &[FrfPoint]) -> Result<()> {
    super::write_output("csv", path, None, |w| {
        Ok(crate::ident::data::write_csv(frf, w)?)
    })
}

/// Runs `frf`.
pub fn run(args: Args) -> Result<()> {
    let axis: Option<Axis> = args
        .axis
        .as_deref()
        .map(|a| a.parse().map_err(|e: Error| anyhow!("invalid --axis: {e}")))
        .transpose()?;
    if let Some(csv) = &args.csv {
        super::check_output("csv", csv, crate::output::Kind::File, None)?;
    }
    let session = args.session.display().to_string();
    let reader = SessionReader::open(&args.session)
        .map_err(|e| anyhow!("invalid --session = {session}: {e:#}"))?;
    let found = find_sweeps(&reader, args.settle).map_err(|e| {
        if e.to_string().starts_with("invalid --settle") {
            e
        } else {
            anyhow!("invalid --session = {session}: {e:#}")
        }
    })?;
    let on_axes: Vec<Axis> = found.sweeps.iter().map(|s| s.axis).collect();
    let chosen: Vec<RecordedSweep> = found
        .sweeps
        .into_iter()
        .filter(|s| axis.is_none_or(|a| s.axis == a))
        .collect();
    if chosen.is_empty() {
        let mut axes: Vec<&str> = on_axes.iter().map(|a| a.name()).collect();
        axes.sort_unstable();
        axes.dedup();
        bail!(
            "invalid --axis = {}: the session's sweeps are on {} only",
            axis.map_or("?", |a| a.name()),
            axes.join(" and ")
        );
    }
    let measured = chosen
        .into_iter()
        .map(Measured::of)
        .collect::<Result<Vec<_>>>()?;
    if !found.integrity.clean {
        super::export::note_integrity(&found.integrity);
    }
    for r in &found.remarks {
        eprintln!("note: {r}");
    }
    let total = measured.len();
    for (i, m) in measured.iter().enumerate() {
        if let Some(reason) = &m.sweep.reason {
            eprintln!(
                "note: sweep {} of {total} ({}) {}: {reason}; its FRF has the {} of {} frequencies \
                 it completed",
                i + 1,
                m.sweep.axis,
                m.sweep.end_in_words(),
                m.frf.len(),
                m.planned
            );
        }
        if m.sweep.frequency_mismatches > 0 {
            eprintln!(
                "note: sweep {} of {total}: {} of {} samples carry a sweep_frequency other than the \
                 logged plan's: the device did not follow that schedule",
                i + 1,
                m.sweep.frequency_mismatches,
                m.sweep.frequency_checked
            );
        }
    }
    if let Some(csv) = &args.csv {
        // The last sweep (of --axis): with several, --axis or the order chooses.
        let last = measured.last().expect("at least one sweep");
        if last.frf.is_empty() {
            bail!(
                "invalid --csv = {}: sweep {total} of {total} ({}) completed no frequency; nothing \
                 was written",
                csv.display(),
                last.sweep.axis
            );
        }
        write_csv(csv, &last.frf)?;
        let n = last.frf.len();
        let line = format!(
            "wrote {n} {} of sweep {total} of {total} ({}) to {}",
            if n == 1 { "frequency" } else { "frequencies" },
            last.title(),
            csv.display()
        );
        if args.json {
            eprintln!("{line}");
        } else {
            println!("{line}");
            return Ok(());
        }
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        let v = json!({
            "session": session,
            "integrity": found.integrity,
            "sweeps": measured.iter().map(Measured::json).collect::<Vec<_>>(),
        });
        writeln!(out, "{v}")?;
    } else {
        for (i, m) in measured.iter().enumerate() {
            if i > 0 {
                writeln!(out)?;
            }
            write!(out, "{}. ", i + 1)?;
            m.table(&mut out, "--json or --csv FILE")?;
        }
    }
    Ok(())
}
