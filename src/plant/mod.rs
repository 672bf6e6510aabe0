//! Plant: the gimbal axis model (inertia, delay, bi-quads, torque loop), its sensors,
//! nonlinearities and disturbances, discretized exactly.
//!
//! - [`AxisModel`]: the model file (JSON; `docs/model-schema.md`), validation, defaults, and
//!   the analytic frequency responses ([`AxisModel::frequency_response`],
//!   [`AxisModel::sampled_frequency_response`]).
//! - [`AxisPlant`]: the time-domain plant stepped by the 1 kHz firmware, with its readers.
//! - [`BaseMotion`], [`Sine`]: base motion and torque disturbances.

mod axis_plant;
pub mod discretize;
mod disturbance;
mod model;
pub mod nonlinear;
mod response;
pub mod sensors;

pub use crate::axis::Axis;
pub use axis_plant::{AxisPlant, PlantConfig};
pub use disturbance::{BaseMotion, Sine, SineBank};
pub use model::{
    Actuator, AxisModel, Backlash, BaseCoupling, Biquad, Encoder, EndStops, Friction, Gyro,
    GyroBias, GyroNoise, MAX_BIQUAD_FREQ_HZ, MAX_BIQUADS, Quantization, TorqueLoop,
};
pub use sensors::GyroSample;
