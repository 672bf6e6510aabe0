//! Analyses of measured or simulated data: FRF estimation, step metrics, performance indexes,
//! stabilization and tracking accuracies. Library functions shared by the CLI, the tests and
//! the GUI.
//!
//! - [`sweep`]: the stepped-sine sweep plan (tables 4.1, 4.2) and its sample-exact schedule.
//! - [`frf`]: frequency response from a sweep record, or from one steady sine.
//! - [`multisine`]: the Schroeder-phased periodic multisine on a sweep's grid and its schedule.
//! - [`multisine_frf`]: frequency response from a multisine record, with its noise from the
//!   scatter between periods.
//! - [`step`]: step-response metrics (rise time, overshoot, settling time, …).
//! - [`indexes`]: the performance indexes of eq 5.6–5.12 (IAE, ISE, ITAE, ITSE and the custom ones).
//! - [`accuracy`]: stabilization and tracking accuracies of section 7.2–7.3, in mrad.
//! - [`signal`]: validation, detrending, integration and differentiation shared by the above.
//!
//! All functions are pure, validate their inputs and return errors as values; none panics.

pub mod accuracy;
pub mod frf;
pub mod indexes;
pub mod multisine;
pub mod multisine_frf;
pub mod signal;
pub mod step;
pub mod sweep;

pub use accuracy::{
    StabilizationAccuracy, TrackingAccuracy, stabilization_accuracy, tracking_accuracy,
};
pub use frf::{FrfPoint, SineFit, estimate_frf, fit_sine, sine_response, unwrap_phase_deg};
pub use indexes::{
    PerformanceIndex, PerformanceIndexes, performance_indexes, performance_indexes_uniform,
};
pub use multisine::{MultisineLine, MultisinePlan, MultisineSchedule, MultisineSummary};
pub use multisine_frf::{MultisineFrf, estimate_multisine_frf};
pub use step::{StepMetrics, StepOptions, step_metrics, step_metrics_with};
pub use sweep::{SweepGenerator, SweepPlan, SweepSample, SweepSchedule, SweepStep};
