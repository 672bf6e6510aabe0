//! Real-coded genetic algorithm in the spirit of MATLAB's `ga`, the optimizer the thesis tuned
//! with; kept as the reference the other optimizers are compared to.
//!
//! As `ga`'s defaults: population 50 (fewer for a budget under 1000, so that there are still
//! some twenty generations), elite count 5 % of the population, crossover fraction 0.8, the rest
//! of each generation made by Gaussian mutation whose scale shrinks linearly to nothing over the
//! planned generations (`mutationgaussian`, scale 1, shrink 1, but half the width to start, as a
//! full width is mostly clamped away). Selection is by tournaments of 4 (`selectiontournament`);
//! crossover is BLX-0.5 (a blend, which keeps real genes real where `crossoverscattered` only
//! swaps them). Children are mirrored back into the box at the bound they cross. Elites are not
//! re-evaluated, so population 50 × 100 generations is 50 + 99 × 47 ≈ 4700 evaluations.

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

use super::{Outcome, Run, argsort};

/// Smallest budget: a population of 8 and a couple of generations.
pub const MIN_BUDGET: usize = 20;

/// Default population (MATLAB's for up to 5 variables).
pub const POPULATION: usize = 50;

const ELITE_FRACTION: f64 = 0.05;
const CROSSOVER_FRACTION: f64 = 0.8;
const TOURNAMENT: usize = 4;
const BLX_ALPHA: f64 = 0.5;
const MUTATION_SCALE: f64 = 0.5;

pub(crate) fn run<F: Fn(&[f64]) -> f64 + Sync>(r: &mut Run<'_, F>, seed: u64) -> Outcome {
    let bounds = r.bounds;
    let dim = bounds.dim();
    let widths = bounds.widths();
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let size = (r.budget() / 20).clamp(8, POPULATION);
    let elites = ((ELITE_FRACTION * size as f64).ceil() as usize).max(1);
    let n_cross = (CROSSOVER_FRACTION * (size - elites) as f64).round() as usize;
    let generations = 1 + (r.budget() - size) / (size - elites);

    // Initial population: uniform over the box, as `ga` draws it over the initial range.
    let mut pop: Vec<Vec<f64>> = (0..size)
        .map(|_| {
            (0..dim)
                .map(|i| bounds.lo[i] + rng.random::<f64>() * widths[i])
                .collect()
        })
        .collect();
    let mut cost = r.evaluate(&mut pop);
    pop.truncate(cost.len());
    if !r.end_iteration() || pop.is_empty() {
        return r.finish(Vec::new());
    }

    for g in 1.. {
        let order = argsort(&cost);
        let sigma = MUTATION_SCALE * (1.0 - g as f64 / generations as f64).max(0.0);
        let tournament = |rng: &mut Pcg64Mcg| {
            // The lowest cost of TOURNAMENT random members (ranks compare like costs).
            (0..TOURNAMENT)
                .map(|_| order[rng.random_range(0..order.len())])
                .min_by(|&a, &b| cost[a].total_cmp(&cost[b]).then(a.cmp(&b)))
                .unwrap_or(order[0])
        };
        let mut children: Vec<Vec<f64>> = Vec::with_capacity(size - elites);
        for k in 0..size.saturating_sub(elites) {
            let p1 = tournament(&mut rng);
            let child: Vec<f64> = if k < n_cross {
                let p2 = tournament(&mut rng);
                (0..dim)
                    .map(|i| {
                        let (a, b) = (pop[p1][i], pop[p2][i]);
                        let (lo, hi) = (a.min(b), a.max(b));
                        let d = hi - lo;
                        let u: f64 = rng.random();
                        bounds.reflect(i, lo - BLX_ALPHA * d + u * (1.0 + 2.0 * BLX_ALPHA) * d)
                    })
                    .collect()
            } else {
                (0..dim)
                    .map(|i| {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        bounds.reflect(i, pop[p1][i] + sigma * widths[i] * z)
                    })
                    .collect()
            };
            children.push(child);
        }
        let child_cost = r.evaluate(&mut children);
        children.truncate(child_cost.len());
        // Next generation: the elites, the children, and (only when the budget cut the last
        // batch short) the best of the rest to keep the size.
        let mut next: Vec<Vec<f64>> = order[..elites].iter().map(|&i| pop[i].clone()).collect();
        let mut next_cost: Vec<f64> = order[..elites].iter().map(|&i| cost[i]).collect();
        next.extend(children);
        next_cost.extend(child_cost);
        for &i in &order[elites..] {
            if next.len() >= size {
                break;
            }
            next.push(pop[i].clone());
            next_cost.push(cost[i]);
        }
        pop = next;
        cost = next_cost;
        if !r.end_iteration() {
            break;
        }
    }
    r.finish(Vec::new())
}

#[cfg(test)]
mod tests {
    use super::super::Optimizer;
    use super::super::testfns::*;

    const OPT: Optimizer = Optimizer::Ga;

    // The GA is the weak reference (as `ga` was in the thesis): on 4-D Rastrigin and Rosenbrock
    // it is only required to reach the optimum in some of its seeds, and to stay below a ceiling
    // (a few wrong Rastrigin coordinates, one Rosenbrock valley) in all.

    #[test]
    fn finds_rastrigin_2d_and_4d() {
        let (f, s) = (rastrigin, &RASTRIGIN_SHIFT);
        check_finds(
            OPT,
            &f,
            &rastrigin_box(2),
            5000,
            0..3,
            &[0.0; 2],
            0.0,
            (1e-4, 1e-6),
        );
        let f = rastrigin_shifted;
        check_finds_some(
            OPT,
            &f,
            &rastrigin_box(2),
            5000,
            0..6,
            3,
            &s[..2],
            0.0,
            (1e-4, 1e-6),
            1.0,
        );
        check_finds_some(
            OPT,
            &f,
            &rastrigin_box(4),
            20000,
            0..6,
            2,
            s,
            0.0,
            (1e-2, 1e-2),
            5.5,
        );
    }

    #[test]
    fn finds_rosenbrock_2d_and_4d() {
        let f = rosenbrock;
        check_finds(
            OPT,
            &f,
            &rosenbrock_box(2),
            5000,
            0..6,
            &[1.0; 2],
            0.0,
            (5e-2, 1e-3),
        );
        check_finds_some(
            OPT,
            &f,
            &rosenbrock_box(4),
            20000,
            0..6,
            1,
            &[1.0; 4],
            0.0,
            (0.7, 0.1),
            4.0,
        );
    }

    #[test]
    fn finds_an_optimum_on_a_bound() {
        let (f, b) = (shifted_sphere, shifted_sphere_box());
        check_finds(
            OPT,
            &f,
            &b,
            5000,
            0..6,
            &SHIFTED_SPHERE_OPT,
            4.0,
            (6e-2, 5e-3),
        );
    }

    #[test]
    fn escapes_the_wide_basin_for_the_narrow_deep_one() {
        let (f, b) = (two_basin, two_basin_box());
        check_finds(OPT, &f, &b, 5000, 0..6, &TWO_BASIN_OPT, -2.0, (1e-2, 1e-3));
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
        check_nan(OPT, (3e-2, 1e-3));
    }

    #[test]
    fn cancellation_is_prompt() {
        check_cancel(OPT);
    }
}
