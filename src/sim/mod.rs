//! The simulated servo unit: the 1 kHz firmware model (torque, speed and position loops,
//! modes, generators, safety) over the plant model, with its clocks.

pub mod clock;
pub mod tracker;
pub mod trajectory;
