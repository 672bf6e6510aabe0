//! Bounded, derivative-free global optimizers for the tuning costs.
//!
//! A tuning cost is a black box (a closed-loop simulation per candidate), often non-smooth,
//! multimodal and undefined where the loop is unstable, so the optimizers only ever evaluate it
//! and treat a non-finite value as the worst possible. Three are offered:
//!
//! * [`Optimizer::Ga`] — a real-coded genetic algorithm in the spirit of MATLAB's `ga`, the one
//!   the thesis tuned with (`ga.rs`);
//! * [`Optimizer::GlobalSearch`] — scattered starts plus parallel bounded Nelder–Mead, in the
//!   spirit of MATLAB's `GlobalSearch` (`global_search.rs`);
//! * [`Optimizer::De`] — L-SHADE differential evolution, the default, which reaches lower costs
//!   than both for the same number of evaluations (`de.rs`).
//!
//! All three share the contract of [`minimize`]: every evaluated point lies in the box, never
//! more than `budget` evaluations, one [`Outcome::history`] entry and one [`Monitor::progress`]
//! call per generation (iteration), cancellation honoured within a batch, and bit-identical
//! results for a seed whatever the number of threads — batches are evaluated in parallel with
//! rayon, but every random draw happens sequentially on one seeded RNG.

use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use crate::error::{Error, Result};

pub mod de;
pub mod ga;
pub mod global_search;
mod nelder_mead;

/// The box the parameters are searched in: `lo[i] ≤ x[i] ≤ hi[i]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl Bounds {
    /// Checks the box: same length ≥ 1, finite, `lo ≤ hi` (`lo == hi` fixes a parameter).
    pub fn new(lo: Vec<f64>, hi: Vec<f64>) -> Result<Bounds> {
        let b = Bounds { lo, hi };
        b.validate()?;
        Ok(b)
    }

    /// The checks of [`Bounds::new`], repeated by [`minimize`] since the fields are public.
    pub fn validate(&self) -> Result<()> {
        if self.lo.is_empty() {
            return Err(Error::param("bounds.lo", "[]", "at least one parameter"));
        }
        if self.lo.len() != self.hi.len() {
            return Err(Error::param(
                "bounds.hi",
                format!("{} values", self.hi.len()),
                format!("as many values as bounds.lo ({})", self.lo.len()),
            ));
        }
        for (i, (&l, &h)) in self.lo.iter().zip(&self.hi).enumerate() {
            if !l.is_finite() {
                return Err(Error::param(
                    format!("bounds.lo[{i}]"),
                    l,
                    "a finite number",
                ));
            }
            if !h.is_finite() {
                return Err(Error::param(
                    format!("bounds.hi[{i}]"),
                    h,
                    "a finite number",
                ));
            }
            if l > h {
                return Err(Error::param(
                    format!("bounds.hi[{i}]"),
                    h,
                    format!("a number ≥ bounds.lo[{i}] = {l}"),
                ));
            }
        }
        Ok(())
    }

    /// Number of parameters.
    pub fn dim(&self) -> usize {
        self.lo.len()
    }

    /// Moves `x` onto the box (a NaN coordinate goes to the middle of its range).
    pub fn clamp(&self, x: &mut [f64]) {
        for ((v, &l), &h) in x.iter_mut().zip(&self.lo).zip(&self.hi) {
            *v = if v.is_nan() {
                0.5 * (l + h)
            } else {
                v.clamp(l, h)
            };
        }
    }

    /// Whether `x` has the box's dimension and lies in it.
    pub fn contains(&self, x: &[f64]) -> bool {
        x.len() == self.dim()
            && x.iter()
                .zip(&self.lo)
                .zip(&self.hi)
                .all(|((&v, &l), &h)| v >= l && v <= h)
    }

    /// The centre of the box.
    pub fn centre(&self) -> Vec<f64> {
        self.lo
            .iter()
            .zip(&self.hi)
            .map(|(&l, &h)| 0.5 * (l + h))
            .collect()
    }

    /// `hi − lo` per parameter.
    pub fn widths(&self) -> Vec<f64> {
        self.lo.iter().zip(&self.hi).map(|(&l, &h)| h - l).collect()
    }

    /// Indices of the parameters that are free to move (`lo < hi`).
    pub fn free(&self) -> Vec<usize> {
        (0..self.dim())
            .filter(|&i| self.lo[i] < self.hi[i])
            .collect()
    }

    /// Root-mean-square distance of `a` and `b` relative to the widths (fixed parameters
    /// ignored), so a tolerance means the same whatever the units of the parameters.
    pub fn relative_distance(&self, a: &[f64], b: &[f64]) -> f64 {
        let mut sum = 0.0;
        let mut n = 0usize;
        for i in 0..self.dim() {
            let w = self.hi[i] - self.lo[i];
            if w > 0.0 {
                let d = (a[i] - b[i]) / w;
                sum += d * d;
                n += 1;
            }
        }
        if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
    }

    /// Mirrors `v` back into `[lo[i], hi[i]]` at the bound it crossed (then clamps, for a step
    /// longer than the range), which keeps the distribution of a mutation near a bound.
    pub(crate) fn reflect(&self, i: usize, v: f64) -> f64 {
        let (l, h) = (self.lo[i], self.hi[i]);
        let r = if v < l {
            2.0 * l - v
        } else if v > h {
            2.0 * h - v
        } else {
            v
        };
        if r.is_nan() {
            0.5 * (l + h)
        } else {
            r.clamp(l, h)
        }
    }
}

/// The optimizers [`minimize`] offers.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Optimizer {
    /// Real-coded genetic algorithm (MATLAB `ga`'s spirit; the thesis's).
    Ga,
    /// Scattered starts and parallel bounded Nelder–Mead (MATLAB `GlobalSearch`'s spirit).
    GlobalSearch,
    /// L-SHADE differential evolution, the default.
    #[default]
    De,
}

impl Optimizer {
    /// All optimizers, in the order the CLI lists them.
    pub const ALL: [Optimizer; 3] = [Optimizer::Ga, Optimizer::GlobalSearch, Optimizer::De];

    /// The CLI name.
    pub fn name(&self) -> &'static str {
        match self {
            Optimizer::Ga => "ga",
            Optimizer::GlobalSearch => "global-search",
            Optimizer::De => "de",
        }
    }

    /// The smallest budget the optimizer accepts: enough for a first population (or the
    /// scattered starts and one local simplex) and one generation after it.
    pub fn min_budget(&self) -> usize {
        match self {
            Optimizer::Ga => ga::MIN_BUDGET,
            Optimizer::GlobalSearch => global_search::MIN_BUDGET,
            Optimizer::De => de::MIN_BUDGET,
        }
    }
}

impl FromStr for Optimizer {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Optimizer::ALL
            .iter()
            .copied()
            .find(|o| o.name() == s)
            .ok_or_else(|| Error::param("optimizer", s, "one of ga, global-search, de"))
    }
}

impl std::fmt::Display for Optimizer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How long to search and from which seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Options {
    /// Maximum number of objective evaluations (at least [`Optimizer::min_budget`]).
    pub budget: usize,
    /// Seed of the optimizer's random generator: the same seed, the same result.
    pub seed: u64,
}

impl Default for Options {
    /// The thesis's run size: population 50 × 100 generations.
    fn default() -> Self {
        Options {
            budget: 5000,
            seed: 0,
        }
    }
}

/// What a [`Monitor`] is told after each generation (iteration).
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    pub evaluations: usize,
    pub budget: usize,
    /// Generations (iterations) completed, counting the initial population as the first.
    pub iteration: usize,
    pub best_cost: f64,
    pub best_x: Vec<f64>,
}

/// A distinct local minimum found by the global search.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Basin {
    pub x: Vec<f64>,
    pub cost: f64,
    /// How many local runs ended in this basin.
    pub starts: usize,
}

/// The result of [`minimize`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    /// The best point evaluated.
    pub x: Vec<f64>,
    /// Its cost (+∞ if every evaluation was non-finite).
    pub cost: f64,
    pub evaluations: usize,
    /// Best cost after each generation (iteration).
    pub history: Vec<f64>,
    /// Whether the run stopped because the monitor asked it to.
    pub cancelled: bool,
    /// Global search: the distinct local minima found, lowest cost first; others: empty.
    pub basins: Vec<Basin>,
}

/// Watches a run: told the progress once per generation, asked whether to stop.
pub trait Monitor: Sync {
    fn progress(&self, _p: &Progress) {}
    fn cancelled(&self) -> bool {
        false
    }
}

/// No monitoring.
impl Monitor for () {}

/// A progress callback of a [`CancelFlag`].
pub type ProgressFn = Box<dyn Fn(&Progress) + Send + Sync>;

/// A ready-made monitor: a cancel flag any thread may raise, and an optional progress callback.
#[derive(Default)]
pub struct CancelFlag {
    flag: AtomicBool,
    on_progress: Option<ProgressFn>,
}

impl CancelFlag {
    pub fn new() -> Self {
        Self::default()
    }

    /// A flag that also hands every [`Progress`] to `f` (e.g. to send it to the GUI).
    pub fn with_progress(f: impl Fn(&Progress) + Send + Sync + 'static) -> Self {
        CancelFlag {
            flag: AtomicBool::new(false),
            on_progress: Some(Box::new(f)),
        }
    }

    /// Asks the run to stop; it returns the best so far with `cancelled: true`.
    pub fn cancel(&self) {
        self.flag.store(true, Ordering::Relaxed);
    }

    pub fn is_cancelled(&self) -> bool {
        self.flag.load(Ordering::Relaxed)
    }

    /// Lowers the flag, for reuse in another run.
    pub fn reset(&self) {
        self.flag.store(false, Ordering::Relaxed);
    }
}

impl std::fmt::Debug for CancelFlag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CancelFlag")
            .field("cancelled", &self.is_cancelled())
            .field("on_progress", &self.on_progress.is_some())
            .finish()
    }
}

impl Monitor for CancelFlag {
    fn progress(&self, p: &Progress) {
        if let Some(f) = &self.on_progress {
            f(p);
        }
    }
    fn cancelled(&self) -> bool {
        self.is_cancelled()
    }
}

/// Minimises `f` over `bounds` with `optimizer`, within `options.budget` evaluations.
///
/// A non-finite `f` (an infeasible or unstable candidate) counts as +∞. Errors name the bad
/// bound or option; the objective itself cannot make this fail.
pub fn minimize<F: Fn(&[f64]) -> f64 + Sync>(
    optimizer: Optimizer,
    f: &F,
    bounds: &Bounds,
    options: &Options,
    monitor: &dyn Monitor,
) -> Result<Outcome> {
    bounds.validate()?;
    let min = optimizer.min_budget();
    if options.budget < min {
        return Err(Error::param(
            "budget",
            options.budget,
            format!("an evaluation count ≥ {min} for {optimizer}"),
        ));
    }
    let mut run = Run::new(f, bounds, options.budget, monitor);
    if bounds.free().is_empty() {
        // Every parameter fixed: there is one candidate, evaluate it once.
        run.evaluate(&mut [bounds.centre()]);
        run.end_iteration();
        return Ok(run.finish(Vec::new()));
    }
    Ok(match optimizer {
        Optimizer::Ga => ga::run(&mut run, options.seed),
        Optimizer::GlobalSearch => global_search::run(&mut run, options.seed),
        Optimizer::De => de::run(&mut run, options.seed),
    })
}

/// Converts an objective value to a cost: non-finite is the worst.
fn sanitize(c: f64) -> f64 {
    if c.is_finite() { c } else { f64::INFINITY }
}

/// The bookkeeping every optimizer shares: the budget, the best so far, the history, the
/// monitor. Keeping it in one place is what makes the contract of [`minimize`] hold for all.
pub(crate) struct Run<'a, F> {
    f: &'a F,
    pub(crate) bounds: &'a Bounds,
    budget: usize,
    evaluations: usize,
    best_x: Vec<f64>,
    best_cost: f64,
    history: Vec<f64>,
    monitor: &'a dyn Monitor,
    cancelled: bool,
}

impl<'a, F: Fn(&[f64]) -> f64 + Sync> Run<'a, F> {
    fn new(f: &'a F, bounds: &'a Bounds, budget: usize, monitor: &'a dyn Monitor) -> Self {
        Run {
            f,
            bounds,
            budget,
            evaluations: 0,
            best_x: Vec::new(),
            best_cost: f64::INFINITY,
            history: Vec::new(),
            monitor,
            cancelled: false,
        }
    }

    pub(crate) fn budget(&self) -> usize {
        self.budget
    }

    pub(crate) fn evaluations(&self) -> usize {
        self.evaluations
    }

    pub(crate) fn remaining(&self) -> usize {
        self.budget - self.evaluations
    }

    /// Whether the run must stop: budget spent or cancelled.
    pub(crate) fn done(&self) -> bool {
        self.cancelled || self.remaining() == 0
    }

    /// Evaluates as many of `xs` as the budget allows, in parallel, and returns their costs in
    /// order (shorter than `xs` when the budget or a cancellation cut the batch). Each point is
    /// first moved onto the box, in place, so the caller keeps exactly what was evaluated.
    pub(crate) fn evaluate(&mut self, xs: &mut [Vec<f64>]) -> Vec<f64> {
        if self.monitor.cancelled() {
            self.cancelled = true;
        }
        if self.cancelled {
            return Vec::new();
        }
        let n = xs.len().min(self.remaining());
        let xs = &mut xs[..n];
        for x in xs.iter_mut() {
            self.bounds.clamp(x);
        }
        let (f, monitor) = (self.f, self.monitor);
        // Order is kept by collect; a cancellation mid-batch skips the points not yet started.
        let costs: Vec<Option<f64>> = xs
            .par_iter()
            .map(|x| (!monitor.cancelled()).then(|| sanitize(f(x))))
            .collect();
        let done = costs.iter().take_while(|c| c.is_some()).count();
        if done < n {
            self.cancelled = true;
        }
        // Points evaluated after a skipped one count too (they were evaluated), but only the
        // unbroken prefix goes back to the optimizer, which stops anyway.
        for (x, c) in xs.iter().zip(&costs) {
            if let &Some(c) = c {
                self.evaluations += 1;
                if c < self.best_cost || self.best_x.is_empty() {
                    self.best_cost = c;
                    self.best_x.clone_from(x);
                }
            }
        }
        costs.into_iter().take(done).flatten().collect()
    }

    /// Closes a generation (iteration): records the best cost, reports progress and polls the
    /// monitor. Returns whether to go on.
    pub(crate) fn end_iteration(&mut self) -> bool {
        self.history.push(self.best_cost);
        self.monitor.progress(&Progress {
            evaluations: self.evaluations,
            budget: self.budget,
            iteration: self.history.len(),
            best_cost: self.best_cost,
            best_x: self.best_x.clone(),
        });
        if self.monitor.cancelled() {
            self.cancelled = true;
        }
        !self.done()
    }

    pub(crate) fn finish(&mut self, basins: Vec<Basin>) -> Outcome {
        let x = if self.best_x.is_empty() {
            self.bounds.centre()
        } else {
            self.best_x.clone()
        };
        Outcome {
            x,
            cost: self.best_cost,
            evaluations: self.evaluations,
            history: std::mem::take(&mut self.history),
            cancelled: self.cancelled,
            basins,
        }
    }
}

/// Latin hypercube sample of `n` points in the box: each free parameter's range cut into `n`
/// strata, one point per stratum, strata paired at random — even cover with few points.
pub(crate) fn latin_hypercube(
    bounds: &Bounds,
    n: usize,
    rng: &mut impl rand::Rng,
) -> Vec<Vec<f64>> {
    let mut xs = vec![bounds.centre(); n];
    let mut perm: Vec<usize> = (0..n).collect();
    for i in 0..bounds.dim() {
        let (l, w) = (bounds.lo[i], bounds.hi[i] - bounds.lo[i]);
        for k in (1..n).rev() {
            perm.swap(k, rng.random_range(0..=k));
        }
        for (x, &s) in xs.iter_mut().zip(&perm) {
            let u: f64 = rng.random();
            x[i] = (l + w * (s as f64 + u) / n as f64).clamp(l, bounds.hi[i]);
        }
    }
    xs
}

/// Indices of `costs` from lowest to highest (ties by index, so the order is deterministic).
pub(crate) fn argsort(costs: &[f64]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..costs.len()).collect();
    idx.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)));
    idx
}

#[cfg(test)]
pub(crate) mod testfns;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_reject_bad_boxes_and_name_the_field() {
        let name = |r: Result<Bounds>| match r {
            Err(Error::Param(p)) => p.name,
            other => panic!("expected a parameter error, got {other:?}"),
        };
        assert_eq!(name(Bounds::new(vec![], vec![])), "bounds.lo");
        assert_eq!(name(Bounds::new(vec![0.0], vec![1.0, 2.0])), "bounds.hi");
        assert_eq!(name(Bounds::new(vec![f64::NAN], vec![1.0])), "bounds.lo[0]");
        assert_eq!(
            name(Bounds::new(vec![0.0, 0.0], vec![1.0, f64::INFINITY])),
            "bounds.hi[1]"
        );
        assert_eq!(
            name(Bounds::new(vec![0.0, 2.0], vec![1.0, 1.0])),
            "bounds.hi[1]"
        );
        let b = Bounds::new(vec![0.0, 1.0], vec![1.0, 1.0]).unwrap();
        assert_eq!(b.dim(), 2);
        assert_eq!(b.free(), vec![0]);
        let mut x = vec![f64::NAN, 5.0];
        b.clamp(&mut x);
        assert_eq!(x, vec![0.5, 1.0]);
        assert!(b.contains(&x));
        assert!(!b.contains(&[0.5]));
        assert!(!b.contains(&[1.5, 1.0]));
    }

    #[test]
    fn invalid_inputs_give_param_errors_naming_the_field() {
        let f = |x: &[f64]| x[0];
        let good = Bounds::new(vec![0.0], vec![1.0]).unwrap();
        for opt in Optimizer::ALL {
            let name = |r: Result<Outcome>| match r {
                Err(Error::Param(p)) => p.name,
                other => panic!("{opt}: expected a parameter error, got {other:?}"),
            };
            for budget in [0, opt.min_budget() - 1] {
                let o = Options { budget, seed: 1 };
                assert_eq!(name(minimize(opt, &f, &good, &o, &())), "budget");
            }
            let o = Options::default();
            let inverted = Bounds {
                lo: vec![1.0],
                hi: vec![0.0],
            };
            assert_eq!(name(minimize(opt, &f, &inverted, &o, &())), "bounds.hi[0]");
            let nan = Bounds {
                lo: vec![f64::NAN],
                hi: vec![0.0],
            };
            assert_eq!(name(minimize(opt, &f, &nan, &o, &())), "bounds.lo[0]");
            let mismatch = Bounds {
                lo: vec![0.0, 0.0],
                hi: vec![1.0],
            };
            assert_eq!(name(minimize(opt, &f, &mismatch, &o, &())), "bounds.hi");
            let empty = Bounds {
                lo: vec![],
                hi: vec![],
            };
            assert_eq!(name(minimize(opt, &f, &empty, &o, &())), "bounds.lo");
        }
    }

    #[test]
    fn optimizer_names_round_trip_and_the_error_lists_them() {
        for o in Optimizer::ALL {
            assert_eq!(o.name().parse::<Optimizer>().unwrap(), o);
            assert_eq!(o.to_string(), o.name());
            let json = serde_json::to_string(&o).unwrap();
            assert_eq!(json, format!("\"{}\"", o.name()));
        }
        assert_eq!(Optimizer::default(), Optimizer::De);
        let e = "pso".parse::<Optimizer>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid optimizer = pso: allowed one of ga, global-search, de"
        );
    }

    #[test]
    fn all_fixed_parameters_evaluate_the_one_candidate_once() {
        let b = Bounds::new(vec![1.0, 2.0], vec![1.0, 2.0]).unwrap();
        for opt in Optimizer::ALL {
            let o = Options {
                budget: 100,
                seed: 3,
            };
            let out = minimize(opt, &|x: &[f64]| x[0] + x[1], &b, &o, &()).unwrap();
            assert_eq!(out.evaluations, 1);
            assert_eq!(out.x, vec![1.0, 2.0]);
            assert_eq!(out.cost, 3.0);
        }
    }

    #[test]
    fn latin_hypercube_puts_one_point_per_stratum() {
        use rand::SeedableRng;
        let b = Bounds::new(vec![-1.0, 10.0], vec![1.0, 20.0]).unwrap();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        let xs = latin_hypercube(&b, 10, &mut rng);
        for i in 0..2 {
            let mut strata: Vec<usize> = xs
                .iter()
                .map(|x| ((x[i] - b.lo[i]) / (b.hi[i] - b.lo[i]) * 10.0) as usize)
                .collect();
            strata.sort();
            assert_eq!(strata, (0..10).collect::<Vec<_>>());
        }
    }

    mod prop {
        use super::super::*;
        use proptest::prelude::*;
        use std::sync::atomic::{AtomicBool, AtomicUsize};

        fn boxes() -> impl Strategy<Value = Bounds> {
            proptest::collection::vec(
                (-100.0f64..100.0, prop_oneof![Just(0.0), 1e-6f64..50.0]),
                1..5,
            )
            .prop_map(|v| Bounds {
                lo: v.iter().map(|p| p.0).collect(),
                hi: v.iter().map(|p| p.0 + p.1).collect(),
            })
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(48))]

            /// Any box, budget and seed: every point evaluated inside the box, the result inside,
            /// the evaluations counted by the objective equal to those reported and ≤ the budget.
            #[test]
            fn inside_bounds_and_within_budget(
                b in boxes(),
                opt in 0usize..3,
                budget in 20usize..600,
                seed in any::<u64>(),
                nan_above in -1.0f64..1.5,
            ) {
                let opt = Optimizer::ALL[opt];
                let count = AtomicUsize::new(0);
                let outside = AtomicBool::new(false);
                let f = |x: &[f64]| {
                    count.fetch_add(1, Ordering::Relaxed);
                    if !b.contains(x) {
                        outside.store(true, Ordering::Relaxed);
                    }
                    // Non-finite on part of the box, multimodal elsewhere.
                    let u = (x[0] - b.lo[0]) / (b.hi[0] - b.lo[0]).max(1e-300);
                    if u > nan_above { f64::NAN } else { x.iter().map(|v| v.sin() + 0.01 * v * v).sum() }
                };
                let out = minimize(opt, &f, &b, &Options { budget, seed }, &()).unwrap();
                let n = count.load(Ordering::Relaxed);
                prop_assert!(!outside.load(Ordering::Relaxed));
                prop_assert!(b.contains(&out.x));
                prop_assert_eq!(n, out.evaluations);
                prop_assert!(n <= budget);
                prop_assert!(!out.cost.is_nan());
            }
        }
    }
}
