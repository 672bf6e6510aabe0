//! Identification of an axis model from a measured FRF.
//!
//! For now this holds only its numerical heart, [`lm`]: a bounded Levenberg–Marquardt
//! nonlinear least-squares solver on the crate's nalgebra. It is our own because the
//! `levenberg-marquardt` crate pins nalgebra 0.34, which would put a second nalgebra (and a
//! second set of matrix types that do not mix with ours) in the dependency tree; it also has
//! no bounds, which identification needs (time constants > 0, fractional orders in (0, 2)).

pub mod lm;
