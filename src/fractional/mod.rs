//! Fractional calculus: special functions (Gamma, Beta, Mittag-Leffler), numerical
//! differintegrals of sampled signals, and the approximations of s^α realized as zpk / SOS.

pub mod approx;
pub mod differint;
pub mod special;
