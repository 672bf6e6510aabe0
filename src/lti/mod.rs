//! Linear time-invariant systems: transfer functions held as zeros/poles/gain and as
//! second-order sections, frequency response, connections, time responses, discretization,
//! stability and margins.
//!
//! Zeros/poles/gain ([`Zpk`]) and second-order sections ([`Sos`]) are the working forms;
//! coefficient polynomials ([`Zpk::to_tf`]) are produced only for display and export, because
//! expanding high-order products is what made the reference work's Oustaloup realizations
//! unusable above N = 3.

pub mod discretize;
pub mod poly;
pub mod sos;
pub mod ss;
pub mod zpk;

pub use discretize::{Discretization, discretize};
pub use sos::{Sos, SosFilter};
pub use ss::StateSpace;
pub use zpk::{Domain, Zpk};

pub use num_complex::Complex64;
