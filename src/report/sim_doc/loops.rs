//! Section 1b of the simulated gimbal's report, the speed loops: every controller's loop check
//! on its axis's model (stability, margins, Ms, verdict) and the open-loop and sensitivity
//! Bode figures with their crossovers and peaks marked.

use std::fmt::Write as _;

use super::{cap, frequency_axis, unwrap};
use crate::plant::Axis;
use crate::report::figures::{AxisSpec, Figure, Marker, Series, Style};
use crate::report::markdown::{figure, fixed, table, yes_no};
use crate::report::sim::{LoopFigures, SimReport};

/// The section: the loop check of every controller, then the figures.
pub(super) fn section(r: &SimReport) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## 1b. The speed loops: margins and sensitivity\n");
    let _ = writeln!(
        s,
        "Each controller realized at 1 ms on its axis's model (`sim::loop_check::check_speed_loop`: \
         stability by simulating the sampled-data loop, margins and Ms from the realized \
         controller times the plant's sampled response; the Bode plots from `loop_bode`, the \
         same loop). Verdict green: gain margin ≥ 6 dB, phase margin ≥ 40°, Ms ≤ 2.\n"
    );
    let rows: Vec<Vec<String>> = r
        .loops
        .iter()
        .map(|l| {
            let c = &l.check;
            vec![
                l.axis.name().into(),
                l.controller.label(l.axis),
                yes_no(c.stable).into(),
                fixed(c.gain_margin_db, 1),
                fixed(c.gain_margin_hz, 1),
                fixed(c.phase_margin_deg, 1),
                fixed(c.crossover_hz, 1),
                fixed(c.ms, 2),
                format!("{:?}", c.verdict).to_lowercase(),
            ]
        })
        .collect();
    s.push_str(&table(
        &[
            "axis",
            "controller",
            "stable",
            "gain margin (dB)",
            "at (Hz)",
            "phase margin (°)",
            "crossover (Hz)",
            "Ms",
            "verdict",
        ],
        &rows,
    ));
    s.push('\n');
    for axis in Axis::ALL {
        s.push_str(&figure(
            &format!("open-loop-{}", axis.name()),
            &format!(
                "{} open loop L = C·P (crosses: the gain crossovers, labelled with the phase margin)",
                cap(axis.name())
            ),
        ));
        s.push('\n');
    }
    for axis in Axis::ALL {
        s.push_str(&figure(
            &format!("sensitivity-{}", axis.name()),
            &format!(
                "{} sensitivity |S| = |1/(1 + L)| (crosses: the peak Ms)",
                cap(axis.name())
            ),
        ));
        s.push('\n');
    }
    s
}

/// Per axis, the open loop and the sensitivity.
pub(super) fn figures(r: &SimReport) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    for axis in Axis::ALL {
        let loops: Vec<&LoopFigures> = r.loops.iter().filter(|l| l.axis == axis).collect();
        out.push((
            format!("open-loop-{}", axis.name()),
            open_loop_figure(axis, &loops),
        ));
        out.push((
            format!("sensitivity-{}", axis.name()),
            sensitivity_figure(axis, &loops),
        ));
    }
    out
}

/// The Bode plot of L = C·P of an axis's loops, each gain crossover marked with the phase
/// margin.
fn open_loop_figure(axis: Axis, loops: &[&LoopFigures]) -> Figure {
    let mut mag = Vec::new();
    let mut ph = Vec::new();
    let mut markers = Vec::new();
    for (k, l) in loops.iter().enumerate() {
        let label = l.controller.label(axis);
        mag.push(Series::new(
            &label,
            l.bode
                .iter()
                .map(|p| (p.f_hz, 20.0 * p.open_loop.norm().log10()))
                .collect(),
            Style::Line,
            k,
        ));
        ph.push(Series::new(
            "",
            unwrap(
                l.bode
                    .iter()
                    .map(|p| (p.f_hz, p.open_loop.arg().to_degrees()))
                    .collect(),
            ),
            Style::Line,
            k,
        ));
        if l.check.crossover_hz.is_finite() {
            markers.push(Marker {
                x: l.check.crossover_hz,
                y: 0.0,
                label: format!("PM {}°", fixed(l.check.phase_margin_deg, 0)),
            });
        }
    }
    let mut f = Figure::bode(
        &format!("{} open loop L = C·P", cap(axis.name())),
        frequency_axis(),
        "|L| (dB)",
        mag,
        ph,
    );
    f.panels[0].markers = markers;
    f
}

/// |S| of an axis's loops, each peak marked with its Ms.
fn sensitivity_figure(axis: Axis, loops: &[&LoopFigures]) -> Figure {
    let series: Vec<Series> = loops
        .iter()
        .enumerate()
        .map(|(k, l)| {
            Series::new(
                &l.controller.label(axis),
                l.bode
                    .iter()
                    .map(|p| (p.f_hz, 20.0 * p.sensitivity.norm().log10()))
                    .collect(),
                Style::Line,
                k,
            )
        })
        .collect();
    let markers = loops
        .iter()
        .filter_map(|l| {
            let peak = l
                .bode
                .iter()
                .max_by(|a, b| a.sensitivity.norm().total_cmp(&b.sensitivity.norm()))?;
            Some(Marker {
                x: peak.f_hz,
                y: 20.0 * peak.sensitivity.norm().log10(),
                label: format!("Ms {}", fixed(l.check.ms, 2)),
            })
        })
        .collect();
    let mut f = Figure::single(
        &format!("{} sensitivity S = 1/(1 + L)", cap(axis.name())),
        frequency_axis(),
        AxisSpec::linear("|S| (dB)"),
        series,
    );
    f.panels[0].markers = markers;
    f
}
