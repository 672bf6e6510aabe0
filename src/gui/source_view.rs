//! What a panel may know of the console's source (device, simulator or replay): a read-only
//! view the app hands to the panels' contexts, so a panel can say why a control is disabled
//! without holding the link (it asks the app to send instead).

use super::backend::Connection;
use crate::link::DeviceKind;

/// The source as the panels see it.
#[derive(Clone, Copy)]
pub struct SourceView<'a> {
    /// The connection, when connected.
    pub connection: Option<&'a Connection>,
    /// True when the device stopped answering.
    pub lost: bool,
    /// The line rate of the connection (or the one chosen).
    pub baud: u32,
}

impl SourceView<'_> {
    /// Why commands cannot be sent now, when the source is read-only (a replay).
    pub fn read_only(&self) -> Option<&'static str> {
        match self.connection {
            Some(c) if c.client.is_passive() => {
                Some("a replay is read-only: nothing is sent to a device")
            }
            _ => None,
        }
    }

    /// True when connected (answering or not).
    pub fn has_connection(&self) -> bool {
        self.connection.is_some()
    }

    /// True when a device is connected and answering.
    pub fn is_connected(&self) -> bool {
        self.connection.is_some() && !self.lost
    }

    /// True when connected to a simulated servo unit.
    pub fn is_simulated(&self) -> bool {
        self.connection
            .is_some_and(|c| c.hello.kind == DeviceKind::Simulated)
    }
}
