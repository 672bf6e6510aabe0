//! What a panel asks the app to do with the device: values, carried out by the app through
//! the client API (`BenchApp::send`: submit, log, track the answer), the one path of a command
//! (view → app → client → link → device → ACK → the view shows it).

use super::app::Purpose;
use crate::link::Command;
use crate::store::StepCaptureSpec;

/// A panel's request that reaches the device.
#[derive(Debug, Clone)]
pub enum AppCommand {
    /// Submit `Command`; its answer updates what `Purpose` names (boxed: a command can carry
    /// a whole shaping or a set of sections).
    Send(Box<Command>, Purpose),
    /// Arm a step-response capture on the telemetry (before the speed step is sent).
    ArmCapture(StepCaptureSpec),
}
