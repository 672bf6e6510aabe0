//! Serial-port transport (real hardware over RS422, or any tty such as a pseudo-terminal):
//! list ports, open one at a baud rate, 8N1, no flow control, with clear errors.

use super::channel::check_baud;
use super::error::LinkError;
use super::transport::{Transport, spawn_port_threads};
use std::time::Duration;

/// Read timeout of the port; bounds how long the reader thread takes to notice a close.
const READ_TIMEOUT: Duration = Duration::from_millis(20);

/// Names of the serial ports the system reports (may be empty; pseudo-terminals are not listed).
pub fn list_ports() -> Result<Vec<String>, LinkError> {
    serialport::available_ports()
        .map(|v| v.into_iter().map(|p| p.port_name).collect())
        .map_err(|e| LinkError::Io(format!("listing serial ports: {e}")))
}

/// What to check when nothing answers on a port opened at `baud`: a wrong baud rate reads as
/// silence (the bytes never frame), so it is named first when it is not the servo unit's.
pub fn silence_hint(baud: u32) -> String {
    use super::channel::DEFAULT_BAUD;
    if baud == DEFAULT_BAUD {
        "check the cable, the RS422 adapter and the servo unit's power".to_string()
    } else {
        format!("the servo unit talks at {DEFAULT_BAUD} baud 8N1, this port was opened at {baud}")
    }
}

/// Opens `path` at `baud` (one of `STANDARD_BAUDS`), 8N1, exclusive, flushes stale input and
/// starts the reader and writer threads.
pub fn open(path: &str, baud: u32) -> Result<Transport, LinkError> {
    check_baud(baud)?;
    if !std::path::Path::new(path).exists() {
        return Err(LinkError::PortNotFound(path.to_string()));
    }
    let port = serialport::new(path, baud)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(READ_TIMEOUT)
        .open_native()
        .map_err(|e| classify(path, e))?;
    let _ = serialport::SerialPort::clear(&port, serialport::ClearBuffer::Input);
    let writer = port.try_clone_native().map_err(|e| classify(path, e))?;
    Ok(spawn_port_threads(
        Box::new(port),
        Box::new(writer),
        format!("serial {path} @ {baud} 8N1"),
        None,
    ))
}

fn classify(path: &str, e: serialport::Error) -> LinkError {
    use serialport::ErrorKind as K;
    let text = e.to_string();
    match e.kind() {
        // serialport reports both "gone" and "locked by another opener" (TIOCEXCL's EBUSY,
        // flock's EWOULDBLOCK) as NoDevice; the path still existing tells them apart.
        K::NoDevice if std::path::Path::new(path).exists() => LinkError::PortBusy(path.to_string()),
        K::NoDevice => LinkError::PortNotFound(path.to_string()),
        K::Io(std::io::ErrorKind::NotFound) => LinkError::PortNotFound(path.to_string()),
        K::Io(std::io::ErrorKind::WouldBlock) | K::Io(std::io::ErrorKind::ResourceBusy) => {
            LinkError::PortBusy(path.to_string())
        }
        _ if text.contains("busy")
            || text.contains("EBUSY")
            || text.contains("temporarily unavailable") =>
        {
            LinkError::PortBusy(path.to_string())
        }
        _ => LinkError::Io(format!("opening serial port {path}: {text}")),
    }
}
