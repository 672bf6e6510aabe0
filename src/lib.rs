//! gimbal-bench: a tuning bench for the fractional-order PI^λD^μ servo loops of a two-axis
//! stabilized gimbal.
//!
//! The crate is a library first: the CLI, the tests and the GUI (feature `gui`) are all thin
//! clients of the modules below. See `docs/ARCHITECTURE.md` for what each part does and how data
//! and commands flow between them.
//!
//! Sign convention, everywhere: λ and μ are the exponents of s (λ = -0.9 is s^-0.9, a fractional
//! integral of order 0.9). See `docs/conventions.md`.

pub mod analysis;
pub mod axis;
pub mod cli;
pub mod conform;
pub mod control;
pub mod error;
pub mod excitation;
pub mod fractional;
#[cfg(feature = "gui")]
pub mod gui;
pub mod ident;
pub mod input;
pub mod link;
pub mod lti;
pub mod output;
pub mod plant;
pub mod report;
pub mod review;
pub mod session;
pub mod shaping;
pub mod sim;
pub mod source;
pub mod store;
pub mod table;
pub mod tune;
pub mod unit;

pub use error::{Error, Result};
