//! Pseudo-terminal transport for the device side: a device server serves on the pty master
//! so that any serial client (this crate's serial transport, a terminal program, a recorder)
//! can connect to the slave path it reports, e.g. `/dev/pts/3`.

use super::error::LinkError;
use super::transport::{Transport, spawn_port_threads};
use std::time::Duration;

/// A pty whose master end is a [`Transport`]; connect a client to `slave_path`.
pub struct PtyDevice {
    pub transport: Transport,
    /// The path a serial client opens.
    pub slave_path: String,
}

/// Opens a pseudo-terminal pair in raw mode (no echo, no line editing, 8-bit clean).
///
/// The slave end is held open for the life of the transport so the master never reads EIO
/// between clients; a client that connects later should flush stale input (the serial
/// transport does).
pub fn open() -> Result<PtyDevice, LinkError> {
    let (master, slave) = serialport::TTYPort::pair()
        .map_err(|e| LinkError::Io(format!("opening a pseudo-terminal: {e}")))?;
    let slave_path = serialport::SerialPort::name(&slave)
        .ok_or_else(|| LinkError::Io("pseudo-terminal has no slave path".into()))?;
    let mut reader = master;
    serialport::SerialPort::set_timeout(&mut reader, Duration::from_millis(20))
        .map_err(|e| LinkError::Io(format!("pty timeout: {e}")))?;
    let mut writer = reader
        .try_clone_native()
        .map_err(|e| LinkError::Io(format!("pty clone: {e}")))?;
    serialport::SerialPort::set_timeout(&mut writer, Duration::from_millis(50))
        .map_err(|e| LinkError::Io(format!("pty timeout: {e}")))?;
    // The slave is released (and its exclusive flag cleared) when the transport goes.
    let keep: Box<dyn Send + Sync> = Box::new(std::sync::Mutex::new(slave));
    let transport = spawn_port_threads(
        Box::new(reader),
        Box::new(writer),
        format!("pty {slave_path}"),
        Some(keep),
    );
    Ok(PtyDevice {
        transport,
        slave_path,
    })
}
