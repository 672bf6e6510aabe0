//! Optimal tuning of the speed controller (thesis 5.3.2): a problem (model, scenario,
//! structure, realization, cost or frequency-domain specifications, bounds, constraints,
//! robust variants), bounded global optimizers, a lean linear loop for evaluating thousands of
//! candidates, and the full simulator for the robust variants and the final check of every
//! result.

pub mod campaign;
pub mod evaluate;
pub mod linear;
pub mod margins;
pub mod optim;
pub mod problem;
pub mod robust;
pub mod run;
pub mod specs;

pub use evaluate::{Evaluator, Score, SimPath, VariantScore, full_run, full_run_shaped};
pub use linear::LinearLoop;
pub use problem::{Constraints, Objective, Param, ParamBounds, Problem, RobustMode, TuneScenario};
pub use specs::Specs;
