//! Comparison of steps: those of two sessions, or of two parameter sets in one session. Steps
//! are grouped by axis and by the axis's parameters in force; a [`Summary`] gives each group's
//! metrics (means over its measured steps) for a side-by-side table, and [`param_diff`] what
//! differs between two groups' parameters.

use super::Review;
use crate::link::{Axis, ParamId};
use crate::store::StepRecord;

/// Steps of one axis taken with one set of that axis's parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct StepGroup {
    pub axis: Axis,
    /// The axis's parameters in force (sorted by id).
    pub params: Vec<(ParamId, f64)>,
    /// Indices into [`Review::steps`].
    pub steps: Vec<usize>,
    /// E.g. "traverse, parameter set 2 (3 steps)".
    pub label: String,
}

/// The steps of `review` grouped by axis and parameters, in order of first step.
pub fn step_groups(review: &Review) -> Vec<StepGroup> {
    let mut groups: Vec<StepGroup> = Vec::new();
    for (i, s) in review.steps.iter().enumerate() {
        let params = s.axis_params(review);
        match groups
            .iter_mut()
            .find(|g| g.axis == s.axis && g.params == params)
        {
            Some(g) => g.steps.push(i),
            None => groups.push(StepGroup {
                axis: s.axis,
                params,
                steps: vec![i],
                label: String::new(),
            }),
        }
    }
    for axis in Axis::ALL {
        let mut k = 0;
        for g in groups.iter_mut().filter(|g| g.axis == axis) {
            k += 1;
            g.label = format!(
                "{axis}, parameter set {k} ({} step{})",
                g.steps.len(),
                if g.steps.len() == 1 { "" } else { "s" }
            );
        }
    }
    groups
}

/// Mean metrics of a set of steps (each over the steps where it is defined).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Steps measured (with metrics).
    pub steps: usize,
    pub rise_s: Option<f64>,
    pub overshoot_pct: Option<f64>,
    pub settling_s: Option<f64>,
    /// Mean |steady-state error|, rad/s.
    pub steady_state_error: Option<f64>,
    pub itse: Option<f64>,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (n, s) = v.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x));
    (n > 0).then(|| s / n as f64)
}

/// The summary of `records`.
pub fn summarize<'a>(records: impl IntoIterator<Item = &'a StepRecord> + Clone) -> Summary {
    let ms = || {
        records
            .clone()
            .into_iter()
            .filter_map(|r| r.metrics.as_ref().ok())
    };
    Summary {
        steps: ms().count(),
        rise_s: mean(ms().filter_map(|m| m.rise_time_s)),
        overshoot_pct: mean(ms().map(|m| m.overshoot_pct)),
        settling_s: mean(ms().filter_map(|m| m.settling_time_s)),
        steady_state_error: mean(ms().filter_map(|m| m.steady_state_error.map(f64::abs))),
        itse: mean(
            records
                .into_iter()
                .filter_map(|r| r.indexes.as_ref().ok().map(|i| i.itse)),
        ),
    }
}

/// The summary of a group's steps.
pub fn group_summary(review: &Review, group: &StepGroup) -> Summary {
    let recs: Vec<&StepRecord> = group
        .steps
        .iter()
        .filter_map(|&i| review.steps.get(i)?.record.as_ref().ok())
        .collect();
    summarize(recs.iter().copied())
}

/// The parameters that differ between `a` and `b`: (id, value in a, value in b).
pub fn param_diff(
    a: &[(ParamId, f64)],
    b: &[(ParamId, f64)],
) -> Vec<(ParamId, Option<f64>, Option<f64>)> {
    let mut ids: Vec<ParamId> = a.iter().chain(b).map(|p| p.0).collect();
    ids.sort();
    ids.dedup();
    let get = |s: &[(ParamId, f64)], id| s.iter().find(|p| p.0 == id).map(|p| p.1);
    ids.into_iter()
        .map(|id| (id, get(a, id), get(b, id)))
        .filter(|(_, x, y)| x != y)
        .collect()
}
