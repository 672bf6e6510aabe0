//! Control: the PI^λD^μ runtime as it runs in a servo loop (limits, anti-windup, bumpless
//! parameter changes), limiters, the servo cascade's building blocks, and each realized
//! fractional term beside its exact operator, and a controller with one parameter changed.

pub mod change;
pub mod fopid;
pub mod limiters;
pub mod params;
pub mod realization;
pub mod spec;

pub use change::{ControllerParam, ParamConflict};
pub use fopid::{Fopid, Terms, derivative_sos, integral_sos};
pub use limiters::{PositionP, RateLimiter, Saturation, SpeedLimiter, wrap_angle};
pub use params::{
    AntiWindup, FopidParams, Form, Gains, OutputLimits, Structure, TermRealization,
    parallel_to_tuning, tuning_to_parallel,
};
