//! Identification of an axis model from a measured FRF (thesis 4.3, done better): the FRF read
//! and checked (`data`), a bounded Levenberg–Marquardt solver (`lm`), and the joint fit of J,
//! the delay and the bi-quads on the model's sampled response (`fit`), and the validation of a
//! model against a recorded session (`validate`). See
//! docs/identification.md.
//!
//! The solver is our own because the `levenberg-marquardt` crate pins nalgebra 0.34, which
//! would put a second nalgebra (and a second set of matrix types that do not mix with ours) in
//! the dependency tree; it also has no bounds, which identification needs (the model schema's
//! ranges of frequencies, dampings, J and the delay).

pub mod data;
pub mod fit;
pub mod lm;
pub mod validate;

pub use data::{load_frf, parse_frf};
pub use fit::{Fit, FitOptions, FitReport, identify, model_response, record_sources};
pub use validate::{Validation, validate};
