//! Global search in the spirit of MATLAB's `GlobalSearch`: scatter trial points over the box,
//! then refine from the most promising of them with bounded local runs, and collect the distinct
//! local minima (basins) they reach.
//!
//! * Trial points: the box centre plus a Latin hypercube, a fifth of the budget (at most 2000),
//!   scored in one parallel batch.
//! * Starts: trial points from the lowest cost up, skipping those inside a known basin (closer to
//!   its minimum than 0.75 × the farthest start that already ran into it, as `GlobalSearch`'s
//!   distance threshold does) — so the budget goes to new basins, not the first one again.
//! * Local runs: bounded Nelder–Mead ([`super::nelder_mead`]), [`LOCAL_RUNS`] at a time in
//!   lockstep, each step's points of all runs evaluated as one parallel batch (an iteration).
//! * Basins: run ends closer than [`BASIN_TOL`] (relative to the box) are one basin; each counts
//!   the runs that reached it. When the trial points run out with budget left, a fresh scatter
//!   is drawn.

use rand::SeedableRng;
use rand_pcg::Pcg64Mcg;

use super::nelder_mead::NelderMead;
use super::{Basin, Bounds, Outcome, Run, argsort, latin_hypercube};

/// Smallest budget: a few trial points and a simplex in a few dimensions.
pub const MIN_BUDGET: usize = 20;

/// Local runs advanced together: a fixed number, not the thread count, so that the result does
/// not depend on the machine.
pub const LOCAL_RUNS: usize = 4;

/// Two local minima closer than this (RMS distance relative to the widths) are one basin.
pub const BASIN_TOL: f64 = 1e-2;

/// A trial point closer to a basin's minimum than this × the basin's radius is not started from.
const DISTANCE_THRESHOLD: f64 = 0.75;

/// Fraction of the box width of the initial simplex.
const SIMPLEX_STEP: f64 = 0.05;

struct Known {
    basin: Basin,
    /// Farthest start (relative distance) that ended in this basin.
    radius: f64,
}

pub(crate) fn run<F: Fn(&[f64]) -> f64 + Sync>(r: &mut Run<'_, F>, seed: u64) -> Outcome {
    let bounds = r.bounds;
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let n_free = bounds.free().len();
    let n_trial = (r.budget() / 5).clamp(2, 2000);
    // Enough for Nelder–Mead to converge on a smooth valley, few enough to leave budget for
    // other starts.
    let cap = 200 + 300 * n_free;

    let mut known: Vec<Known> = Vec::new();
    let mut active: Vec<NelderMead> = Vec::new();
    // Candidate starts, best first (popped from the back).
    let mut candidates: Vec<Vec<f64>> = Vec::new();
    let mut first_scatter = true;

    while !r.done() {
        if candidates.is_empty() && active.is_empty() {
            // Score a scatter of trial points (the centre first, on the first round): one iteration.
            let mut xs = latin_hypercube(bounds, n_trial - usize::from(first_scatter), &mut rng);
            if first_scatter {
                xs.insert(0, bounds.centre());
                first_scatter = false;
            }
            let costs = r.evaluate(&mut xs);
            let order = argsort(&costs);
            candidates = order.iter().rev().map(|&i| xs[i].clone()).collect();
            if !r.end_iteration() {
                break;
            }
        }
        while active.len() < LOCAL_RUNS {
            let Some(x) = candidates.pop() else { break };
            let inside = known
                .iter()
                .any(|k| bounds.relative_distance(&x, &k.basin.x) < DISTANCE_THRESHOLD * k.radius);
            if !inside {
                active.push(NelderMead::new(bounds, x, SIMPLEX_STEP, cap, 1e-6, 1e-10));
            }
        }
        if active.is_empty() {
            continue;
        }
        // One lockstep step of every active run, as one batch.
        let asks: Vec<Vec<Vec<f64>>> = active.iter_mut().map(|nm| nm.ask(bounds)).collect();
        let mut batch: Vec<Vec<f64>> = asks.iter().flatten().cloned().collect();
        let costs = r.evaluate(&mut batch);
        let mut offset = 0;
        for (nm, ask) in active.iter_mut().zip(&asks) {
            let end = (offset + ask.len()).min(costs.len());
            let from = offset.min(end);
            nm.tell(bounds, batch[from..end].to_vec(), &costs[from..end]);
            offset += ask.len();
        }
        // Finished runs become basins; the order of `active` is deterministic.
        let (finished, running): (Vec<_>, Vec<_>) = active.drain(..).partition(|nm| nm.finished());
        active = running;
        for nm in finished {
            merge(bounds, &mut known, &nm);
        }
        if !r.end_iteration() {
            break;
        }
    }
    // Runs cut off by the budget or a cancellation still report where they got to.
    for nm in &active {
        merge(bounds, &mut known, nm);
    }
    let mut basins: Vec<Basin> = known.into_iter().map(|k| k.basin).collect();
    basins.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    r.finish(basins)
}

fn merge(bounds: &Bounds, known: &mut Vec<Known>, nm: &NelderMead) {
    let (x, cost) = nm.best();
    if !cost.is_finite() {
        // Never got a feasible point (or was cut off before its first): no minimum to record.
        return;
    }
    let radius = bounds.relative_distance(&nm.start, x);
    match known
        .iter_mut()
        .find(|k| bounds.relative_distance(x, &k.basin.x) < BASIN_TOL)
    {
        Some(k) => {
            k.basin.starts += 1;
            k.radius = k.radius.max(radius);
            if cost < k.basin.cost {
                k.basin.x = x.to_vec();
                k.basin.cost = cost;
            }
        }
        None => known.push(Known {
            basin: Basin {
                x: x.to_vec(),
                cost,
                starts: 1,
            },
            radius,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::super::testfns::*;
    use super::super::{Optimizer, Options, minimize};

    const OPT: Optimizer = Optimizer::GlobalSearch;

    #[test]
    fn finds_rastrigin_2d_and_4d() {
        let f = rastrigin;
        let s = &RASTRIGIN_SHIFT[..2];
        check_finds(
            OPT,
            &rastrigin_shifted,
            &rastrigin_box(2),
            3000,
            0..3,
            s,
            0.0,
            (1e-4, 1e-6),
        );
        check_finds(
            OPT,
            &f,
            &rastrigin_box(2),
            3000,
            0..3,
            &[0.0; 2],
            0.0,
            (1e-4, 1e-6),
        );
        check_finds(
            OPT,
            &f,
            &rastrigin_box(4),
            20000,
            0..3,
            &[0.0; 4],
            0.0,
            (1e-4, 1e-6),
        );
    }

    #[test]
    fn finds_rosenbrock_2d_and_4d() {
        let f = rosenbrock;
        check_finds(
            OPT,
            &f,
            &rosenbrock_box(2),
            3000,
            0..3,
            &[1.0; 2],
            0.0,
            (1e-4, 1e-8),
        );
        check_finds(
            OPT,
            &f,
            &rosenbrock_box(4),
            10000,
            0..3,
            &[1.0; 4],
            0.0,
            (1e-3, 1e-6),
        );
    }

    #[test]
    fn finds_an_optimum_on_a_bound() {
        let (f, b) = (shifted_sphere, shifted_sphere_box());
        check_finds(
            OPT,
            &f,
            &b,
            2000,
            0..3,
            &SHIFTED_SPHERE_OPT,
            4.0,
            (1e-5, 1e-8),
        );
    }

    #[test]
    fn escapes_the_wide_basin_for_the_narrow_deep_one() {
        let (f, b) = (two_basin, two_basin_box());
        check_finds(OPT, &f, &b, 3000, 0..5, &TWO_BASIN_OPT, -2.0, (1e-4, 1e-8));
    }

    #[test]
    fn records_distinct_basins_with_their_starts() {
        let b = two_basin_box();
        let o = Options {
            budget: 3000,
            seed: 1,
        };
        let out = minimize(OPT, &two_basin, &b, &o, &()).unwrap();
        // Both basins found, the deep one first; all distinct; every start accounted to one.
        assert!(out.basins.len() >= 2, "{:?}", out.basins);
        assert!((out.basins[0].cost + 2.0).abs() < 1e-8);
        assert!(out.basins.iter().any(|k| (k.cost + 1.0).abs() < 1e-8));
        for (i, p) in out.basins.iter().enumerate() {
            assert!(p.starts >= 1 && b.contains(&p.x));
            for q in &out.basins[i + 1..] {
                assert!(b.relative_distance(&p.x, &q.x) >= super::BASIN_TOL);
            }
        }
        // 4-D Rastrigin: many basins, and starts within one merged.
        let out = minimize(OPT, &rastrigin, &rastrigin_box(4), &o, &()).unwrap();
        assert!(out.basins.len() >= 5, "{}", out.basins.len());
        assert!(out.basins.windows(2).all(|w| w[0].cost <= w[1].cost));
    }

    #[test]
    fn reproducible_across_thread_counts() {
        check_reproducible(OPT);
    }

    #[test]
    fn budget_exact_and_points_in_bounds() {
        check_budget_and_bounds(OPT, &rastrigin_box(3), 2500, 1);
        check_budget_and_bounds(OPT, &rastrigin_box(2), super::MIN_BUDGET, 2);
        let b = super::super::Bounds::new(vec![0.0, 1.0, -1.0], vec![0.0, 2.0, 1.0]).unwrap();
        check_budget_and_bounds(OPT, &b, 777, 3);
    }

    #[test]
    fn non_finite_costs_are_the_worst() {
        check_nan(OPT, (1e-4, 1e-8));
    }

    #[test]
    fn cancellation_is_prompt() {
        check_cancel(OPT);
    }
}
