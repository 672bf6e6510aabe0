//! The simulated servo unit: the 1 kHz firmware model (torque, speed and position loops,
//! modes, generators, safety) over the plant model, with its clocks.
//!
//! - [`unit`]: the servo unit (both axes, tracker, watchdog, e-stop, disturbances)
//! - [`axis`]: one axis's firmware loops over its plant
//! - [`generator`]: step / ramp / sine demand generators, the stepped-sine sweep and the
//!   periodic multisine
//! - [`tracker`]: the video tracker model, [`trajectory`]: target LOS trajectories
//! - [`clock`]: as-fast-as-possible and real-time pacing
//! - [`scenario`]: headless experiments (step, sweep or multisine, disturbance, Stewart, track)
//! - [`loop_check`]: the closed-loop check before a controller change; [`auto_notch`]: notches
//!   placed from a model and checked with it

pub mod auto_notch;
pub mod axis;
pub mod clock;
pub mod device;
pub mod generator;
pub mod loop_check;
pub mod scenario;
pub mod tracker;
pub mod trajectory;
pub mod unit;

pub use axis::{AxisServo, AxisSignals, LoopSettings, Mode};
pub use unit::{ServoUnit, UnitConfig, UnitEvent, UnitStatus};
