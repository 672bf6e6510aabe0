//! L-SHADE differential evolution with a final Nelder–Mead polish: the default optimizer, which
//! reaches lower costs than the GA and the global search for the same number of evaluations.
//!
//! L-SHADE (Tanabe and Fukunaga, 2014): current-to-pbest/1 mutation with an archive of replaced
//! parents, binomial crossover, F and CR drawn around a memory of the values that recently
//! improved (so the step sizes adapt to the landscape instead of being tuned per problem), and
//! the population shrinking linearly from 18 × dimension to 4 (explore first, converge last).
//! A mutant outside the box is repaired, at random, onto the bound or to the midpoint between
//! its parent and the bound: the faces of the box get explored (a tuning optimum often lies on
//! one) without the population piling onto them.
//!
//! The first population is the best of a Latin hypercube a fifth of the budget large (at most
//! 2000 points): a small deep basin far from the centre is then likely sampled near its bottom,
//! where a population of 18 × dimension alone would straddle it.
//!
//! The last [`POLISH_FRACTION`] of the budget refines the best members with bounded Nelder–Mead
//! in lockstep (as the global search does), restarted smaller each time it converges: DE gets
//! into the right basin fast but closes in on the minimum slowly, a simplex the reverse.

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

use super::nelder_mead::NelderMead;
use super::{Outcome, Run, argsort, latin_hypercube};

/// Smallest budget: a population of 4 and a few generations.
pub const MIN_BUDGET: usize = 20;

const POP_PER_DIM: usize = 18;
const POP_MIN: usize = 4;
const POP_MAX: usize = 500;
const SAMPLE_FRACTION: f64 = 0.2;
const SAMPLE_MAX: usize = 2000;
const MEMORY: usize = 6;
const P_BEST: f64 = 0.11;
const ARCHIVE_RATE: f64 = 2.6;

/// Fraction of the budget left to the Nelder–Mead polish.
pub const POLISH_FRACTION: f64 = 0.1;
/// Polish runs advanced together.
const POLISH_RUNS: usize = 2;

pub(crate) fn run<F: Fn(&[f64]) -> f64 + Sync>(r: &mut Run<'_, F>, seed: u64) -> Outcome {
    let bounds = r.bounds;
    let dim = bounds.dim();
    let n_free = bounds.free().len().max(1);
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let de_budget = r.budget() - (POLISH_FRACTION * r.budget() as f64) as usize;
    let n_init = (POP_PER_DIM * n_free)
        .min(de_budget / 10)
        .clamp(POP_MIN, POP_MAX);

    // The first population: the best of a Latin hypercube a fifth of the budget large, so that a
    // small deep basin is likely sampled near its bottom at least once (a tenth missed the 1 %
    // basin of the two-basin test for 2 seeds in 20 at 3000 evaluations; a fifth, none).
    let n_sample =
        ((SAMPLE_FRACTION * r.budget() as f64) as usize).clamp(n_init, SAMPLE_MAX.max(n_init));
    let mut sample = latin_hypercube(bounds, n_sample, &mut rng);
    let sample_cost = r.evaluate(&mut sample);
    if !r.end_iteration() || sample_cost.len() < POP_MIN {
        return r.finish(Vec::new());
    }
    let best = argsort(&sample_cost);
    let mut pop: Vec<Vec<f64>> = best
        .iter()
        .take(n_init)
        .map(|&i| sample[i].clone())
        .collect();
    let mut cost: Vec<f64> = best.iter().take(n_init).map(|&i| sample_cost[i]).collect();

    // Memories of successful F and CR; None is L-SHADE's "terminal" CR (then CR = 0).
    let mut m_f = [0.5; MEMORY];
    let mut m_cr = [Some(0.5); MEMORY];
    let mut k_mem = 0;
    let mut archive: Vec<Vec<f64>> = Vec::new();

    while r.evaluations() < de_budget {
        let n = pop.len();
        let order = argsort(&cost);
        let p_num = ((P_BEST * n as f64).round() as usize).clamp(2, n);
        let mut trials: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut params: Vec<(f64, f64)> = Vec::with_capacity(n);
        for i in 0..n {
            let h = rng.random_range(0..MEMORY);
            let cr = match m_cr[h] {
                None => 0.0,
                Some(m) => {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    (m + 0.1 * z).clamp(0.0, 1.0)
                }
            };
            let f = cauchy_positive(m_f[h], &mut rng);
            let pbest = order[rng.random_range(0..p_num)];
            let r1 = loop {
                let j = rng.random_range(0..n);
                if j != i {
                    break j;
                }
            };
            let r2 = loop {
                let j = rng.random_range(0..n + archive.len());
                if j != i && j != r1 {
                    break j;
                }
            };
            let x2 = if r2 < n { &pop[r2] } else { &archive[r2 - n] };
            let j_rand = rng.random_range(0..dim);
            let x = &pop[i];
            let trial: Vec<f64> = (0..dim)
                .map(|j| {
                    let take = j == j_rand || rng.random::<f64>() < cr;
                    if !take {
                        return x[j];
                    }
                    let v = x[j] + f * (pop[pbest][j] - x[j]) + f * (pop[r1][j] - x2[j]);
                    // Repair: half the time onto the bound itself, half the time to the
                    // midpoint towards the parent. The bound lets DE explore the box's faces
                    // (a tuning optimum often lies on one, and a realization may change there:
                    // λ = −1 exactly is the integer integrator), the midpoint keeps it from
                    // piling the population onto them.
                    let out_lo = v < bounds.lo[j];
                    if out_lo || v > bounds.hi[j] {
                        let b = if out_lo { bounds.lo[j] } else { bounds.hi[j] };
                        if rng.random::<f64>() < 0.5 {
                            b
                        } else {
                            0.5 * (b + x[j])
                        }
                    } else {
                        v
                    }
                })
                .collect();
            trials.push(trial);
            params.push((f, cr));
        }
        let trial_cost = r.evaluate(&mut trials);

        let (mut s_f, mut s_cr, mut s_df) = (Vec::new(), Vec::new(), Vec::new());
        for (i, (t, tc)) in trials.into_iter().zip(trial_cost).enumerate() {
            if tc <= cost[i] {
                if tc < cost[i] {
                    s_f.push(params[i].0);
                    s_cr.push(params[i].1);
                    s_df.push(cost[i] - tc);
                    archive.push(std::mem::replace(&mut pop[i], t));
                } else {
                    pop[i] = t;
                }
                cost[i] = tc;
            }
        }
        if !s_f.is_empty() {
            let w = weights(&s_df);
            m_f[k_mem] = lehmer(&w, &s_f).unwrap_or(m_f[k_mem]);
            m_cr[k_mem] = match m_cr[k_mem] {
                None => None,
                Some(_) if s_cr.iter().all(|&c| c == 0.0) => None,
                Some(old) => Some(lehmer(&w, &s_cr).unwrap_or(old)),
            };
            k_mem = (k_mem + 1) % MEMORY;
        }

        // Linear population size reduction over the DE part of the budget: drop the worst.
        let progress = r.evaluations() as f64 / de_budget as f64;
        let target = (n_init as f64 + (POP_MIN as f64 - n_init as f64) * progress).round();
        let target = (target.max(POP_MIN as f64) as usize).min(n);
        if target < n {
            let keep = argsort(&cost);
            pop = keep[..target].iter().map(|&i| pop[i].clone()).collect();
            cost = keep[..target].iter().map(|&i| cost[i]).collect();
        }
        let arc_max = (ARCHIVE_RATE * pop.len() as f64).round() as usize;
        while archive.len() > arc_max {
            let j = rng.random_range(0..archive.len());
            archive.swap_remove(j);
        }
        if !r.end_iteration() {
            return r.finish(Vec::new());
        }
    }

    polish(r, &pop, &cost);
    r.finish(Vec::new())
}

/// Nelder–Mead from the best members (distinct ones), restarted smaller from the best vertex each
/// time a run converges, until the budget is spent.
fn polish<F: Fn(&[f64]) -> f64 + Sync>(r: &mut Run<'_, F>, pop: &[Vec<f64>], cost: &[f64]) {
    let bounds = r.bounds;
    let order = argsort(cost);
    // The population's spread sets the first simplex: it is where DE still saw structure.
    let spread = pop
        .iter()
        .map(|x| bounds.relative_distance(x, &pop[order[0]]))
        .fold(0.0, f64::max)
        .clamp(1e-6, 0.05);
    let cap = usize::MAX;
    let mut runs: Vec<(NelderMead, f64)> = Vec::new();
    for &i in &order {
        if runs.len() == POLISH_RUNS {
            break;
        }
        if runs
            .iter()
            .all(|(nm, _)| bounds.relative_distance(&nm.start, &pop[i]) > 1e-9)
        {
            let nm = NelderMead::new(bounds, pop[i].clone(), spread, cap, 1e-10, 1e-15);
            runs.push((nm, spread));
        }
    }
    while !r.done() {
        let asks: Vec<Vec<Vec<f64>>> = runs.iter_mut().map(|(nm, _)| nm.ask(bounds)).collect();
        let mut batch: Vec<Vec<f64>> = asks.iter().flatten().cloned().collect();
        let costs = r.evaluate(&mut batch);
        let mut offset = 0;
        for ((nm, step), ask) in runs.iter_mut().zip(&asks) {
            let end = (offset + ask.len()).min(costs.len());
            let from = offset.min(end);
            nm.tell(bounds, batch[from..end].to_vec(), &costs[from..end]);
            offset += ask.len();
            if nm.finished() {
                // Restart around where it ended, a tenth the size (down to a floor).
                *step = (*step * 0.1).max(1e-9);
                let x = nm.best().0.to_vec();
                *nm = NelderMead::new(bounds, x, *step, cap, 1e-10, 1e-15);
            }
        }
        if !r.end_iteration() {
            break;
        }
    }
}

/// F from a Cauchy(m, 0.1), redrawn while ≤ 0, capped at 1 (as L-SHADE).
fn cauchy_positive(m: f64, rng: &mut Pcg64Mcg) -> f64 {
    for _ in 0..100 {
        let u: f64 = rng.random();
        let f = m + 0.1 * (std::f64::consts::PI * (u - 0.5)).tan();
        if f > 0.0 {
            return f.min(1.0);
        }
    }
    // Practically unreachable (m > 0 after the first success); a small step is harmless.
    0.01
}

/// Weights proportional to the improvements; an infinite improvement (from an infeasible
/// parent) outweighs every finite one.
fn weights(df: &[f64]) -> Vec<f64> {
    let w: Vec<f64> = if df.iter().any(|d| d.is_infinite()) {
        df.iter()
            .map(|d| if d.is_infinite() { 1.0 } else { 0.0 })
            .collect()
    } else {
        df.to_vec()
    };
    let sum: f64 = w.iter().sum();
    if sum > 0.0 {
        w.iter().map(|v| v / sum).collect()
    } else {
        vec![1.0 / df.len() as f64; df.len()]
    }
}

/// Weighted Lehmer mean Σw s² / Σw s (None if undefined).
fn lehmer(w: &[f64], s: &[f64]) -> Option<f64> {
    let num: f64 = w.iter().zip(s).map(|(w, s)| w * s * s).sum();
    let den: f64 = w.iter().zip(s).map(|(w, s)| w * s).sum();
    let m = num / den;
    (den > 0.0 && m.is_finite()).then_some(m)
}

#[cfg(test)]
mod tests {
    use super::super::testfns::*;
    use super::super::{Bounds, Optimizer};

    const OPT: Optimizer = Optimizer::De;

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
            (1e-6, 1e-9),
        );
        check_finds(
            OPT,
            &f,
            &rastrigin_box(2),
            3000,
            0..3,
            &[0.0; 2],
            0.0,
            (1e-6, 1e-9),
        );
        check_finds(
            OPT,
            &f,
            &rastrigin_box(4),
            10000,
            0..3,
            &[0.0; 4],
            0.0,
            (1e-6, 1e-9),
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
            (1e-6, 1e-10),
        );
        check_finds(
            OPT,
            &f,
            &rosenbrock_box(4),
            10000,
            0..3,
            &[1.0; 4],
            0.0,
            (1e-5, 1e-10),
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
            (1e-6, 1e-9),
        );
    }

    #[test]
    fn escapes_the_wide_basin_for_the_narrow_deep_one() {
        let (f, b) = (two_basin, two_basin_box());
        check_finds(OPT, &f, &b, 3000, 0..5, &TWO_BASIN_OPT, -2.0, (1e-6, 1e-9));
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
        check_nan(OPT, (1e-6, 1e-10));
    }

    #[test]
    fn cancellation_is_prompt() {
        check_cancel(OPT);
    }

    /// DE against the thesis's GA and the global search: lower mean best cost over 5 seeds at
    /// the same budget (the thesis's 5000 evaluations) on 4-D Rastrigin and 4-D Rosenbrock.
    /// The Rastrigin is the shifted one: on the plain one the global search's first point, the
    /// box centre, is the optimum (cost exactly 0, which nothing can beat); there DE is only
    /// required to beat the GA.
    #[test]
    fn beats_ga_and_global_search_at_the_same_budget() {
        type Case<'a> = (&'a str, &'a (dyn Fn(&[f64]) -> f64 + Sync), Bounds, bool);
        let cases: [Case; 3] = [
            (
                "shifted rastrigin 4-D",
                &rastrigin_shifted,
                rastrigin_box(4),
                true,
            ),
            ("rosenbrock 4-D", &rosenbrock, rosenbrock_box(4), true),
            ("plain rastrigin 4-D", &rastrigin, rastrigin_box(4), false),
        ];
        let mut means = Vec::new();
        for (name, f, b, vs_gs) in cases {
            let mean = |o| mean_cost(o, f, &b, 5000, 5);
            let (de, ga, gs) = (
                mean(OPT),
                mean(Optimizer::Ga),
                mean(Optimizer::GlobalSearch),
            );
            eprintln!("{name}: mean best cost de {de:.3e}, ga {ga:.3e}, global-search {gs:.3e}");
            means.push((name, de, ga, gs, vs_gs));
        }
        for (name, de, ga, gs, vs_gs) in means {
            assert!(de < ga, "{name}: de {de}, ga {ga}");
            assert!(!vs_gs || de < gs, "{name}: de {de}, global-search {gs}");
        }
    }
}
