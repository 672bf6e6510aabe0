//! Test functions with known bounded optima, and the contract checks every optimizer's tests run
//! (one copy, so the three optimizers are held to exactly the same contract).

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use super::*;

pub fn rastrigin(x: &[f64]) -> f64 {
    10.0 * x.len() as f64
        + x.iter()
            .map(|&v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos())
            .sum::<f64>()
}

pub fn rastrigin_box(n: usize) -> Bounds {
    Bounds::new(vec![-5.12; n], vec![5.12; n]).unwrap()
}

/// Rastrigin moved so that its optimum is [`RASTRIGIN_SHIFT`] instead of the box centre: the
/// global search evaluates the centre, which would otherwise hand it the optimum outright.
pub fn rastrigin_shifted(x: &[f64]) -> f64 {
    let y: Vec<f64> = x.iter().zip(RASTRIGIN_SHIFT).map(|(v, s)| v - s).collect();
    rastrigin(&y)
}

pub const RASTRIGIN_SHIFT: [f64; 4] = [1.23, -2.34, 0.56, -3.45];

pub fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

pub fn rosenbrock_box(n: usize) -> Bounds {
    Bounds::new(vec![-2.048; n], vec![2.048; n]).unwrap()
}

/// A sphere centred at (7, −1, 0.5), outside the box [−5, 5]³: the optimum is the projection
/// (5, −1, 0.5), on the bound, with cost 4.
pub fn shifted_sphere(x: &[f64]) -> f64 {
    let c = [7.0, -1.0, 0.5];
    x.iter().zip(c).map(|(&v, c)| (v - c) * (v - c)).sum()
}

pub const SHIFTED_SPHERE_OPT: [f64; 3] = [5.0, -1.0, 0.5];

pub fn shifted_sphere_box() -> Bounds {
    Bounds::new(vec![-5.0; 3], vec![5.0; 3]).unwrap()
}

/// The multimodal trap of the tuning landscape, on [−5, 5]²: a wide shallow basin (depth −1)
/// around the centre and a narrow deep one (depth −2, about 1 % of the box) near the corner
/// (3.8, −3.6). The global optimum is that corner point, cost −2.
pub fn two_basin(x: &[f64]) -> f64 {
    let wide = -1.0 + 0.02 * (x[0] * x[0] + x[1] * x[1]);
    let (a, b) = (x[0] - TWO_BASIN_OPT[0], x[1] - TWO_BASIN_OPT[1]);
    let narrow = -2.0 + 5.0 * (a * a + b * b);
    wide.min(narrow)
}

pub const TWO_BASIN_OPT: [f64; 2] = [3.8, -3.6];

pub fn two_basin_box() -> Bounds {
    Bounds::new(vec![-5.0; 2], vec![5.0; 2]).unwrap()
}

/// Runs `opt` for `seeds` and asserts each finds `x_opt` within `x_tol` (max norm) and `f_opt`
/// within `f_tol`.
#[allow(clippy::too_many_arguments)]
pub fn check_finds(
    opt: Optimizer,
    f: &(dyn Fn(&[f64]) -> f64 + Sync),
    bounds: &Bounds,
    budget: usize,
    seeds: std::ops::Range<u64>,
    x_opt: &[f64],
    f_opt: f64,
    (x_tol, f_tol): (f64, f64),
) {
    for seed in seeds {
        let out = minimize(opt, &f, bounds, &Options { budget, seed }, &()).unwrap();
        let dx = out
            .x
            .iter()
            .zip(x_opt)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            dx <= x_tol && (out.cost - f_opt).abs() <= f_tol,
            "{opt} seed {seed}: x = {:?} (|Δx| = {dx:.2e} > {x_tol:.0e}?), cost = {} \
             (want {f_opt} ± {f_tol:.0e})",
            out.x,
            out.cost
        );
        assert!(bounds.contains(&out.x));
        assert!(out.evaluations <= budget);
    }
}

/// Runs `opt` for `seeds` and asserts that at least `need` of them find `x_opt` and `f_opt`
/// within the tolerances, and that none ends above `ceiling`.
#[allow(clippy::too_many_arguments)]
pub fn check_finds_some(
    opt: Optimizer,
    f: &(dyn Fn(&[f64]) -> f64 + Sync),
    bounds: &Bounds,
    budget: usize,
    seeds: std::ops::Range<u64>,
    need: usize,
    x_opt: &[f64],
    f_opt: f64,
    (x_tol, f_tol): (f64, f64),
    ceiling: f64,
) {
    let mut found = 0;
    let mut costs = Vec::new();
    for seed in seeds {
        let out = minimize(opt, &f, bounds, &Options { budget, seed }, &()).unwrap();
        let dx = out
            .x
            .iter()
            .zip(x_opt)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        found += usize::from(dx <= x_tol && (out.cost - f_opt).abs() <= f_tol);
        costs.push(out.cost);
        assert!(bounds.contains(&out.x) && out.evaluations <= budget);
    }
    assert!(
        found >= need && costs.iter().all(|&c| c <= ceiling),
        "{opt}: {found} found (want ≥ {need}), costs {costs:?} (want all ≤ {ceiling})"
    );
}

fn bits(o: &Outcome) -> Vec<u64> {
    let mut b: Vec<u64> = o.x.iter().map(|v| v.to_bits()).collect();
    b.push(o.cost.to_bits());
    b.push(o.evaluations as u64);
    b.extend(o.history.iter().map(|v| v.to_bits()));
    for basin in &o.basins {
        b.extend(basin.x.iter().map(|v| v.to_bits()));
        b.push(basin.cost.to_bits());
        b.push(basin.starts as u64);
    }
    b
}

/// The same seed gives bit-identical outcomes, in a pool of 1 thread and in a pool of 4; another
/// seed gives another outcome.
pub fn check_reproducible(opt: Optimizer) {
    let b = rastrigin_box(3);
    let o = Options {
        budget: 3000,
        seed: 42,
    };
    let run = |threads: usize, o: Options| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| minimize(opt, &rastrigin, &b, &o, &()).unwrap())
    };
    let one = run(1, o);
    let four = run(4, o);
    let default = minimize(opt, &rastrigin, &b, &o, &()).unwrap();
    assert_eq!(bits(&one), bits(&four), "{opt}: 1 vs 4 threads");
    assert_eq!(
        bits(&one),
        bits(&default),
        "{opt}: 1 thread vs default pool"
    );
    let other = run(4, Options { seed: 43, ..o });
    assert_ne!(bits(&one), bits(&other), "{opt}: seeds 42 and 43");
}

/// The evaluations counted in the objective equal `Outcome::evaluations` and the budget exactly,
/// every evaluated point is inside the box, and the history has one entry per progress report,
/// never increasing.
pub fn check_budget_and_bounds(opt: Optimizer, bounds: &Bounds, budget: usize, seed: u64) {
    let count = AtomicUsize::new(0);
    let outside = AtomicBool::new(false);
    let f = |x: &[f64]| {
        count.fetch_add(1, Ordering::Relaxed);
        if !bounds.contains(x) {
            outside.store(true, Ordering::Relaxed);
        }
        rastrigin(x) + x.iter().sum::<f64>()
    };
    let reports = AtomicUsize::new(0);
    struct Count<'a>(&'a AtomicUsize);
    impl Monitor for Count<'_> {
        fn progress(&self, _: &Progress) {
            self.0.fetch_add(1, Ordering::Relaxed);
        }
    }
    let out = minimize(opt, &f, bounds, &Options { budget, seed }, &Count(&reports)).unwrap();
    let n = count.load(Ordering::Relaxed);
    assert_eq!(n, out.evaluations, "{opt}: counted vs reported");
    assert_eq!(n, budget, "{opt}: the whole budget, no more");
    assert!(!outside.load(Ordering::Relaxed), "{opt}: a point outside");
    assert!(bounds.contains(&out.x));
    assert!(!out.cancelled);
    assert_eq!(reports.load(Ordering::Relaxed), out.history.len());
    assert!(out.history.windows(2).all(|w| w[1] <= w[0]), "{opt}");
    assert_eq!(out.history.last().copied(), Some(out.cost));
    assert_eq!(f(&out.x) - out.cost, 0.0);
}

/// NaN and ∞ (half of the box infeasible) are never taken as best, the optimum (0.3, 1) next to
/// the NaN region is found within `x_tol` and cost `f_tol`; an objective that is NaN everywhere
/// gives cost +∞ without failing.
pub fn check_nan(opt: Optimizer, (x_tol, f_tol): (f64, f64)) {
    let b = Bounds::new(vec![-3.0, -3.0], vec![3.0, 3.0]).unwrap();
    let f = |x: &[f64]| {
        if x[0] > 0.5 {
            f64::NAN
        } else if x[1] > 2.0 {
            f64::INFINITY
        } else {
            (x[0] - 0.3).powi(2) + (x[1] - 1.0).powi(2)
        }
    };
    let out = minimize(
        opt,
        &f,
        &b,
        &Options {
            budget: 2000,
            seed: 5,
        },
        &(),
    )
    .unwrap();
    assert!(out.cost.is_finite() && out.cost < f_tol, "{opt}: {out:?}");
    assert!(
        out.x[0] <= 0.5 && (out.x[0] - 0.3).abs() < x_tol,
        "{opt}: {:?}",
        out.x
    );
    assert!(out.history.iter().all(|c| !c.is_nan()));

    let nan = |_: &[f64]| f64::NAN;
    let out = minimize(
        opt,
        &nan,
        &b,
        &Options {
            budget: 500,
            seed: 5,
        },
        &(),
    )
    .unwrap();
    assert_eq!(out.cost, f64::INFINITY);
    assert_eq!(out.evaluations, 500);
    assert!(b.contains(&out.x));
}

/// A flag raised from inside the objective after 300 evaluations stops the run within the batch
/// in flight, with `cancelled: true` and the best so far; the callback saw every generation.
pub fn check_cancel(opt: Optimizer) {
    let b = rastrigin_box(4);
    let reports = std::sync::Arc::new(AtomicUsize::new(0));
    let r = reports.clone();
    let flag = CancelFlag::with_progress(move |_| {
        r.fetch_add(1, Ordering::Relaxed);
    });
    let count = AtomicUsize::new(0);
    let f = |x: &[f64]| {
        if count.fetch_add(1, Ordering::Relaxed) + 1 >= 300 {
            flag.cancel();
        }
        rastrigin(x)
    };
    let out = minimize(
        opt,
        &f,
        &b,
        &Options {
            budget: 1_000_000,
            seed: 9,
        },
        &flag,
    )
    .unwrap();
    assert!(out.cancelled, "{opt}");
    let n = count.load(Ordering::Relaxed);
    assert_eq!(n, out.evaluations);
    // Only the points already running on other threads when the flag went up may follow.
    assert!(
        n < 300 + rayon::current_num_threads(),
        "{opt}: {n} evaluations"
    );
    assert!(out.cost.is_finite() && b.contains(&out.x));
    assert_eq!(reports.load(Ordering::Relaxed), out.history.len());

    // Raised before the start: nothing is evaluated.
    let out = minimize(opt, &rastrigin, &b, &Options::default(), &flag).unwrap();
    assert!(out.cancelled && out.evaluations == 0, "{opt}: {out:?}");
}

/// Mean best cost over seeds 0..n at `budget`.
pub fn mean_cost(
    opt: Optimizer,
    f: &(dyn Fn(&[f64]) -> f64 + Sync),
    b: &Bounds,
    budget: usize,
    n: u64,
) -> f64 {
    (0..n)
        .map(|seed| {
            minimize(opt, &f, b, &Options { budget, seed }, &())
                .unwrap()
                .cost
        })
        .sum::<f64>()
        / n as f64
}
