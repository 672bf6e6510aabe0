//! Errors of the link as values: transport problems, timeouts, refusals by the device.

use super::message::NackCode;

/// What went wrong on the link.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The device refused the command.
    #[error("device refused the command ({code:?}): {reason}")]
    Nack { code: NackCode, reason: String },
    /// No answer after all tries.
    #[error("no answer from the device to {command} after {tries} tries")]
    Timeout { command: &'static str, tries: u32 },
    /// The link is closed or the device went silent.
    #[error("link disconnected: {0}")]
    Disconnected(String),
    /// A serial port that does not exist.
    #[error("serial port {0} does not exist")]
    PortNotFound(String),
    /// A serial port another program holds.
    #[error("serial port {0} is busy (opened by another program)")]
    PortBusy(String),
    /// Bad input (baud rate, channel configuration, …), naming what is allowed.
    #[error(transparent)]
    Param(#[from] crate::error::ParamError),
    /// A test channel configuration over the line budget.
    #[error("{0}")]
    OverBudget(String),
    /// The device speaks another protocol or answered nonsense.
    #[error("protocol error: {0}")]
    Protocol(String),
    /// Any other operating-system error, with its context.
    #[error("{0}")]
    Io(String),
}

impl From<LinkError> for crate::error::Error {
    fn from(e: LinkError) -> Self {
        match e {
            LinkError::Param(p) => crate::error::Error::Param(p),
            other => crate::error::Error::Other(other.to_string()),
        }
    }
}
