//! Transports: a byte pipe to the other side as a pair of crossbeam channels of byte chunks,
//! fed by reader and writer threads (serial port, pseudo-terminal) or connected directly
//! (in-process). The codec above never knows which one it runs on.

use crossbeam_channel::{Receiver, RecvTimeoutError, SendTimeoutError, Sender, bounded};
use std::io::{ErrorKind, Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

/// Chunks buffered in each direction before a sender sees "full".
pub const CHANNEL_CHUNKS: usize = 4096;

/// One end of a byte link.
pub struct Transport {
    /// Bytes to send to the other side.
    pub tx: Sender<Vec<u8>>,
    /// Bytes received from the other side, in chunks as they arrived.
    pub rx: Receiver<Vec<u8>>,
    /// What this is ("in-process", "serial /dev/ttyUSB0 @ 921600", "pty /dev/pts/3").
    pub description: String,
    _guard: Option<Arc<Guard>>,
}

/// Stops the I/O threads when the last holder is dropped; keeps extra resources alive.
struct Guard {
    stop: Arc<AtomicBool>,
    _keep: Option<Box<dyn Send + Sync>>,
}

impl Drop for Guard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

impl std::fmt::Debug for Transport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.description)
    }
}

/// Two connected in-process ends: `(host, device)`. No OS port; the GUI's default and what
/// most tests use.
pub fn in_process_pair() -> (Transport, Transport) {
    let (a_tx, a_rx) = bounded(CHANNEL_CHUNKS);
    let (b_tx, b_rx) = bounded(CHANNEL_CHUNKS);
    (
        Transport {
            tx: a_tx,
            rx: b_rx,
            description: "in-process (host end)".into(),
            _guard: None,
        },
        Transport {
            tx: b_tx,
            rx: a_rx,
            description: "in-process (device end)".into(),
            _guard: None,
        },
    )
}

/// Runs a reader and a writer thread over a port: the reader sends what it reads, the writer
/// writes what it receives. `reader` must return `TimedOut`/`WouldBlock` periodically so the
/// threads notice when the transport is dropped. `keep` is held until then.
pub fn spawn_port_threads(
    mut reader: Box<dyn Read + Send>,
    mut writer: Box<dyn Write + Send>,
    description: String,
    keep: Option<Box<dyn Send + Sync>>,
) -> Transport {
    let stop = Arc::new(AtomicBool::new(false));
    let (in_tx, in_rx) = bounded::<Vec<u8>>(CHANNEL_CHUNKS);
    let (out_tx, out_rx) = bounded::<Vec<u8>>(CHANNEL_CHUNKS);
    let s = stop.clone();
    thread::Builder::new()
        .name("link-reader".into())
        .spawn(move || {
            let mut buf = vec![0u8; 4096];
            while !s.load(Ordering::Relaxed) {
                match reader.read(&mut buf) {
                    Ok(0) => break,
                    Ok(n) => {
                        let mut chunk = buf[..n].to_vec();
                        // Block while the consumer is behind (like a full UART FIFO), but
                        // notice a stop or a dropped consumer.
                        loop {
                            match in_tx.send_timeout(chunk, Duration::from_millis(50)) {
                                Ok(()) => break,
                                Err(SendTimeoutError::Timeout(c)) if !s.load(Ordering::Relaxed) => {
                                    chunk = c
                                }
                                Err(_) => return,
                            }
                        }
                    }
                    Err(e)
                        if matches!(
                            e.kind(),
                            ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                        ) => {}
                    Err(_) => break,
                }
            }
        })
        .expect("spawning the link reader thread");
    let s = stop.clone();
    thread::Builder::new()
        .name("link-writer".into())
        .spawn(move || {
            while !s.load(Ordering::Relaxed) {
                match out_rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(chunk) => match writer.write_all(&chunk) {
                        Ok(()) => {}
                        // Nobody drains the other side: drop the chunk, like a line with no
                        // listener, instead of blocking the sender.
                        Err(e) if e.kind() == ErrorKind::TimedOut => {}
                        Err(_) => break,
                    },
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => break,
                }
            }
            let _ = writer.flush();
        })
        .expect("spawning the link writer thread");
    Transport {
        tx: out_tx,
        rx: in_rx,
        description,
        _guard: Some(Arc::new(Guard { stop, _keep: keep })),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_process_pair_carries_bytes_both_ways() {
        let (h, d) = in_process_pair();
        h.tx.send(vec![1, 2, 3]).unwrap();
        d.tx.send(vec![9]).unwrap();
        assert_eq!(d.rx.recv().unwrap(), vec![1, 2, 3]);
        assert_eq!(h.rx.recv().unwrap(), vec![9]);
        drop(d);
        assert!(h.rx.recv().is_err());
    }
}
