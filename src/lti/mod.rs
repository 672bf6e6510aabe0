//! Linear time-invariant systems: transfer functions held as zeros/poles/gain and as
//! second-order sections, frequency response, connections, time responses, discretization,
//! stability and margins.
//!
//! Zeros/poles/gain ([`Zpk`]) and second-order sections ([`Sos`]) are the working forms;
//! coefficient polynomials ([`Zpk::to_tf`]) are produced only for display and export, because
//! expanding high-order products is what made the reference work's Oustaloup realizations
//! unusable above N = 3.

pub mod connect;
pub mod discretize;
pub mod filter;
pub mod fractional_model;
pub mod frequency;
pub mod margins;
pub mod matignon;
pub mod poly;
pub mod response;
pub mod sos;
pub mod ss;
pub mod zpk;

pub use connect::{FeedbackSign, feedback, minreal, parallel, series, unity};
pub use discretize::{Discretization, discretize};
pub use filter::SosFilter;
pub use fractional_model::FrequencyModel;
pub use frequency::{FnResponse, FrequencyResponse, logspace};
pub use margins::{
    GridOptions, Margins, Peak, bandwidth, closed_loop_bandwidth, is_stable,
    peak_complementary_sensitivity, peak_gain, peak_sensitivity, poles, stability_margins,
};
pub use matignon::{Commensurate, MatignonReport, commensurate_order, matignon, matignon_pseudo};
pub use response::{TimeResponse, forced_response, impulse_response, step_response};
pub use sos::Sos;
pub use ss::StateSpace;
pub use zpk::{Domain, Zpk};

pub use num_complex::Complex64;
