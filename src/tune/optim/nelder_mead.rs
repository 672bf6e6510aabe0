//! Bounded Nelder–Mead as an ask/tell state machine: the local refinement of the global search.
//!
//! Ask/tell (rather than a loop that calls the objective) lets the global search advance many
//! local runs in lockstep and evaluate all their points as one parallel batch, which keeps the
//! result independent of the thread count. Points are projected onto the box; a simplex that
//! meets a bound collapses onto it, which is where such an optimum lies. The coefficients are the
//! dimension-adaptive ones of Gao and Han (2012), better than the classic ones beyond 2-D.

use super::Bounds;

#[derive(Clone, Debug)]
enum Phase {
    Init,
    Reflect,
    Expand { xr: Vec<f64>, fr: f64 },
    ContractOutside { xr: Vec<f64>, fr: f64 },
    ContractInside,
    Shrink,
}

/// One local run.
#[derive(Clone, Debug)]
pub(crate) struct NelderMead {
    /// Vertices, sorted by cost once initialised.
    simplex: Vec<Vec<f64>>,
    costs: Vec<f64>,
    phase: Phase,
    centroid: Vec<f64>,
    /// Evaluations spent and allowed.
    spent: usize,
    cap: usize,
    pub(crate) start: Vec<f64>,
    x_tol: f64,
    f_tol: f64,
    finished: bool,
}

impl NelderMead {
    /// A run from `start` with an initial simplex of `step` × the width along each free
    /// parameter (stepping inwards at an upper bound), ending when the simplex is smaller than
    /// `x_tol` (relative) and flat to `f_tol`, or after `cap` evaluations.
    pub(crate) fn new(
        bounds: &Bounds,
        start: Vec<f64>,
        step: f64,
        cap: usize,
        x_tol: f64,
        f_tol: f64,
    ) -> Self {
        let mut simplex = vec![start.clone()];
        for i in bounds.free() {
            let w = bounds.hi[i] - bounds.lo[i];
            let mut v = start.clone();
            v[i] = if start[i] + step * w <= bounds.hi[i] {
                start[i] + step * w
            } else {
                start[i] - step * w
            };
            simplex.push(v);
        }
        NelderMead {
            simplex,
            costs: Vec::new(),
            phase: Phase::Init,
            centroid: start.clone(),
            spent: 0,
            cap,
            start,
            x_tol,
            f_tol,
            finished: false,
        }
    }

    pub(crate) fn finished(&self) -> bool {
        self.finished
    }

    /// The best vertex and its cost (+∞ before the first evaluation).
    pub(crate) fn best(&self) -> (&[f64], f64) {
        match self.costs.first() {
            Some(&c) => (&self.simplex[0], c),
            None => (&self.start, f64::INFINITY),
        }
    }

    fn coefficients(&self) -> (f64, f64, f64, f64) {
        let n = (self.simplex.len() - 1).max(1) as f64;
        let (reflect, expand) = (1.0, 1.0 + 2.0 / n);
        let contract = 0.75 - 1.0 / (2.0 * n);
        let shrink = 1.0 - 1.0 / n;
        (reflect, expand, contract, shrink.max(0.5))
    }

    fn along(&self, t: f64, to: &[f64], bounds: &Bounds) -> Vec<f64> {
        // centroid + t (to − centroid), projected onto the box.
        let mut x: Vec<f64> = self
            .centroid
            .iter()
            .zip(to)
            .map(|(&c, &v)| c + t * (v - c))
            .collect();
        bounds.clamp(&mut x);
        x
    }

    /// The points to evaluate next (empty once finished).
    pub(crate) fn ask(&mut self, bounds: &Bounds) -> Vec<Vec<f64>> {
        if self.finished {
            return Vec::new();
        }
        let (reflect, expand, contract, shrink) = self.coefficients();
        let worst = self.simplex.len() - 1;
        match &self.phase {
            Phase::Init => self.simplex.clone(),
            Phase::Reflect => {
                let n = worst as f64;
                self.centroid = (0..self.start.len())
                    .map(|i| self.simplex[..worst].iter().map(|v| v[i]).sum::<f64>() / n)
                    .collect();
                vec![self.along(-reflect, &self.simplex[worst].clone(), bounds)]
            }
            Phase::Expand { .. } => vec![self.along(-expand, &self.simplex[worst].clone(), bounds)],
            Phase::ContractOutside { xr, .. } => vec![self.along(contract, &xr.clone(), bounds)],
            Phase::ContractInside => {
                vec![self.along(contract, &self.simplex[worst].clone(), bounds)]
            }
            Phase::Shrink => {
                let best = &self.simplex[0];
                self.simplex[1..]
                    .iter()
                    .map(|v| {
                        let mut x: Vec<f64> = best
                            .iter()
                            .zip(v)
                            .map(|(&b, &v)| b + shrink * (v - b))
                            .collect();
                        bounds.clamp(&mut x);
                        x
                    })
                    .collect()
            }
        }
    }

    /// The costs of the points of the last `ask`, as evaluated (possibly moved onto the box).
    pub(crate) fn tell(&mut self, bounds: &Bounds, xs: Vec<Vec<f64>>, costs: &[f64]) {
        self.spent += costs.len();
        if costs.is_empty() || costs.len() < xs.len() {
            // A batch cut short (budget or cancellation): nothing to continue from.
            self.finished = true;
            return;
        }
        let worst = self.simplex.len() - 1;
        let phase = std::mem::replace(&mut self.phase, Phase::Reflect);
        match phase {
            Phase::Init => {
                self.simplex = xs;
                self.costs = costs.to_vec();
            }
            Phase::Reflect => {
                let (xr, fr) = (xs.into_iter().next().unwrap_or_default(), costs[0]);
                if fr < self.costs[0] {
                    self.phase = Phase::Expand { xr, fr };
                    return self.check_cap();
                } else if fr < self.costs[worst - 1] {
                    self.replace_worst(xr, fr);
                } else if fr < self.costs[worst] {
                    self.phase = Phase::ContractOutside { xr, fr };
                    return self.check_cap();
                } else {
                    self.phase = Phase::ContractInside;
                    return self.check_cap();
                }
            }
            Phase::Expand { xr, fr } => {
                let (xe, fe) = (xs.into_iter().next().unwrap_or_default(), costs[0]);
                if fe < fr {
                    self.replace_worst(xe, fe);
                } else {
                    self.replace_worst(xr, fr);
                }
            }
            Phase::ContractOutside { fr, .. } => {
                let (xc, fc) = (xs.into_iter().next().unwrap_or_default(), costs[0]);
                if fc <= fr {
                    self.replace_worst(xc, fc);
                } else {
                    self.phase = Phase::Shrink;
                    return self.check_cap();
                }
            }
            Phase::ContractInside => {
                let (xc, fc) = (xs.into_iter().next().unwrap_or_default(), costs[0]);
                if fc < self.costs[worst] {
                    self.replace_worst(xc, fc);
                } else {
                    self.phase = Phase::Shrink;
                    return self.check_cap();
                }
            }
            Phase::Shrink => {
                for (k, (x, &c)) in xs.into_iter().zip(costs).enumerate() {
                    self.simplex[k + 1] = x;
                    self.costs[k + 1] = c;
                }
            }
        }
        self.sort();
        self.check_converged(bounds);
        self.check_cap();
    }

    fn replace_worst(&mut self, x: Vec<f64>, c: f64) {
        let worst = self.simplex.len() - 1;
        self.simplex[worst] = x;
        self.costs[worst] = c;
    }

    fn sort(&mut self) {
        let order = super::argsort(&self.costs);
        self.simplex = order.iter().map(|&i| self.simplex[i].clone()).collect();
        self.costs = order.iter().map(|&i| self.costs[i]).collect();
    }

    fn check_converged(&mut self, bounds: &Bounds) {
        let best = &self.simplex[0];
        let x_spread = self.simplex[1..]
            .iter()
            .map(|v| bounds.relative_distance(v, best))
            .fold(0.0, f64::max);
        let (f0, fw) = (self.costs[0], self.costs[self.costs.len() - 1]);
        let flat = fw - f0 <= self.f_tol * (1.0 + f0.abs());
        // A simplex collapsed far below the tolerance ends even if not flat (e.g. all +∞).
        if (x_spread <= self.x_tol && flat) || x_spread <= 1e-3 * self.x_tol {
            self.finished = true;
        }
    }

    fn check_cap(&mut self) {
        if self.spent >= self.cap {
            self.finished = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testfns::*;
    use super::*;

    fn drive(f: impl Fn(&[f64]) -> f64, b: &Bounds, start: Vec<f64>, cap: usize) -> NelderMead {
        let mut nm = NelderMead::new(b, start, 0.1, cap, 1e-8, 1e-12);
        while !nm.finished() {
            let mut xs = nm.ask(b);
            for x in &mut xs {
                assert!(b.contains(x));
                b.clamp(x);
            }
            let c: Vec<f64> = xs.iter().map(|x| f(x)).collect();
            nm.tell(b, xs, &c);
        }
        nm
    }

    #[test]
    fn converges_on_rosenbrock_and_on_a_bound() {
        let b = rosenbrock_box(2);
        let nm = drive(rosenbrock, &b, vec![-1.5, 1.8], 2000);
        let (x, c) = nm.best();
        assert!(
            c < 1e-12 && (x[0] - 1.0).abs() < 1e-5 && (x[1] - 1.0).abs() < 1e-5,
            "{x:?} {c}"
        );
        assert!(nm.spent < 2000, "{}", nm.spent);

        let b = shifted_sphere_box();
        let nm = drive(shifted_sphere, &b, vec![0.0, 0.0, 0.0], 2000);
        let (x, c) = nm.best();
        assert!((c - 4.0).abs() < 1e-10, "{x:?} {c}");
        assert!((x[0] - 5.0).abs() < 1e-9 && (x[1] + 1.0).abs() < 1e-5);
    }

    #[test]
    fn stops_at_its_cap_even_where_everything_is_infinite() {
        let b = rastrigin_box(3);
        let nm = drive(|_| f64::INFINITY, &b, vec![1.0, 2.0, 3.0], 50);
        assert!(nm.finished() && nm.spent <= 53);
        assert_eq!(nm.best().1, f64::INFINITY);
    }
}
