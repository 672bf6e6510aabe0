//! End-to-end over a real pseudo-terminal: the device server on the pty master, the client on
//! the slave path through the serial-port transport, exactly as a host talks to hardware.

use crate::link_support::TestDevice;
use crate::support::{assert_watchdog_trip, watchdog_trip};
use gimbal_bench::link::*;
use std::time::{Duration, Instant};

fn serve() -> (String, ServerHandle<TestDevice>) {
    let pty = pty::open().unwrap();
    assert!(
        pty.slave_path.starts_with("/dev/pts/"),
        "{}",
        pty.slave_path
    );
    let server = DeviceServer::new(
        TestDevice::new(DeviceKind::Simulated),
        pty.transport,
        ServerConfig::default(),
    )
    .spawn();
    (pty.slave_path, server)
}

#[test]
fn pty_session_hello_params_and_two_seconds_of_lossless_telemetry() {
    let started = Instant::now();
    let (path, server) = serve();
    let c = Client::connect(
        serial::open(&path, DEFAULT_BAUD).unwrap(),
        ClientConfig::default(),
    )
    .unwrap();
    assert_eq!(c.hello().kind, DeviceKind::Simulated);
    let kp = ParamId::axis(Axis::Elevation, AxisParam::Kp);
    assert_eq!(c.set_param(kp, 0.4111).unwrap(), 0.4111);
    match c.set_param(ParamId::axis(Axis::Elevation, AxisParam::Lambda), 0.5) {
        Err(LinkError::Nack {
            code: NackCode::OutOfRange,
            reason,
        }) => {
            assert_eq!(
                reason,
                "invalid elevation.lambda = 0.5: allowed a finite number in [-1, 0] -"
            )
        }
        other => panic!("{other:?}"),
    }
    // A full 1 kHz channel: 16 signals, close to the 90-byte limit.
    let mut ids = Vec::new();
    for axis in Axis::ALL {
        for k in [
            AxisSignal::SpeedDemand,
            AxisSignal::GyroRate,
            AxisSignal::SpeedError,
            AxisSignal::TorqueCommand,
            AxisSignal::PTerm,
            AxisSignal::ITerm,
            AxisSignal::EncoderPosition,
            AxisSignal::Saturation,
        ] {
            ids.push(SignalId::axis(axis, k));
        }
    }
    let cfg = ChannelConfig::new(1, &ids).unwrap();
    let b = c.configure_channel(cfg).unwrap();
    assert!(b.bytes_per_frame <= 90 && b.bytes_per_frame > 60, "{b:?}");
    c.call(Command::SetMode {
        axis: Axis::Elevation,
        mode: Mode::Speed,
    })
    .unwrap();
    c.call(Command::SetDemand {
        axis: Axis::Elevation,
        value: 0.2,
    })
    .unwrap();
    let rx = c.telemetry();
    // Skip frames already queued, then take 2 s worth.
    while rx.try_recv().is_ok() {}
    let first = rx.recv_timeout(Duration::from_secs(1)).unwrap();
    let lost_before = c.health().rx.lost_frames;
    let mut n = 1;
    let mut prev = first;
    let t0 = Instant::now();
    while n < 2000 {
        let s = rx
            .recv_timeout(Duration::from_secs(1))
            .expect("telemetry stopped");
        // Consecutive telemetry frames are 1 ms apart in device time: none missing.
        assert_eq!(s.time_us - prev.time_us, 1000, "gap after seq {}", prev.seq);
        prev = s;
        n += 1;
    }
    let wall = t0.elapsed();
    let h = c.health();
    assert_eq!(h.rx.lost_frames, lost_before, "{h:?}");
    assert_eq!(
        (h.rx.crc_errors, h.rx.framing_errors, h.telemetry_dropped),
        (0, 0, 0),
        "{h:?}"
    );
    // Two seconds of device time (checked frame by frame above). In wall time, the device
    // paces in real time so it can never be ahead of the clock, whatever the load; the host
    // only has to keep up (a generous bound).
    let since_start = started.elapsed();
    assert!(
        since_start >= Duration::from_micros(prev.time_us),
        "device time {} µs after {since_start:?}",
        prev.time_us
    );
    assert!(wall < Duration::from_secs(10), "{wall:?} for 2000 frames");
    let w = prev
        .get(SignalId::axis(Axis::Elevation, AxisSignal::GyroRate))
        .unwrap();
    assert!((w - 0.2).abs() < 2e-3, "{w}");
    c.close();
    let _ = server.stop();
}

#[test]
fn pty_watchdog_trips_when_heartbeat_stops() {
    let (path, server) = serve();
    let c = Client::connect(
        serial::open(&path, DEFAULT_BAUD).unwrap(),
        ClientConfig::default(),
    )
    .unwrap();
    let mode = SignalId::axis(Axis::Traverse, AxisSignal::Mode);
    let demand = SignalId::axis(Axis::Traverse, AxisSignal::SpeedDemand);
    c.configure_channel(ChannelConfig::new(1, &[mode, demand]).unwrap())
        .unwrap();
    let rx = c.telemetry();
    c.call(Command::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    let set = |value| Command::SetDemand {
        axis: Axis::Traverse,
        value,
    };
    let trip = watchdog_trip(&c, &rx, set(0.1), set(0.2), |s| {
        s.get(demand).is_some_and(|v| (v - 0.2).abs() < 1e-3)
    });
    println!(
        "over the pty: tripped {} device ms after the last command ({:?} wall)",
        trip.device_ms(),
        trip.wall
    );
    assert_watchdog_trip(&trip, ServerConfig::default().watchdog);
    let s = trip.frames.last().unwrap();
    assert_eq!(s.get(mode), Some(0.0), "axis must be switched off");
    assert!(!s.status.has(StatusFlags::HOST_CONNECTED));
    let dev = server.stop().unwrap();
    assert_eq!(dev.watchdog_calls, 1);
}

#[test]
fn serial_errors_are_clear() {
    match serial::open("/dev/does-not-exist-42", DEFAULT_BAUD) {
        Err(e @ LinkError::PortNotFound(_)) => assert_eq!(
            e.to_string(),
            "serial port /dev/does-not-exist-42 does not exist"
        ),
        other => panic!("{other:?}"),
    }
    let (path, _server) = serve();
    match serial::open(&path, 12345) {
        Err(LinkError::Param(p)) => assert!(
            p.to_string()
                .starts_with("invalid baud = 12345: allowed one of [9600"),
            "{p}"
        ),
        other => panic!("{other:?}"),
    }
    let first = serial::open(&path, DEFAULT_BAUD).unwrap();
    match serial::open(&path, DEFAULT_BAUD) {
        Err(e @ LinkError::PortBusy(_)) => assert!(e.to_string().contains("busy")),
        other => panic!("{other:?}"),
    }
    drop(first);
    // Released again once closed (the reader thread lets go within its 20 ms read timeout):
    // poll for it, with a generous deadline; until then the port is only busy.
    let closed = Instant::now();
    let reopened = loop {
        match serial::open(&path, DEFAULT_BAUD) {
            Ok(t) => break t,
            Err(LinkError::PortBusy(_)) if closed.elapsed() < Duration::from_secs(10) => {
                std::thread::sleep(Duration::from_millis(1))
            }
            other => panic!("{:?} after {:?}", other.err(), closed.elapsed()),
        }
    };
    println!("port free again {:?} after closing", closed.elapsed());
    drop(reopened);
    // The port list is the kernel's serial devices (sysfs /sys/class/tty entries with a device
    // behind them): on Linux it lists without error, every entry is a device node, and a
    // pseudo-terminal is never among them — which is why the console and the CLI take a typed
    // path besides the list.
    let ports = serial::list_ports().unwrap();
    for p in &ports {
        assert!(
            p.starts_with("/dev/") && std::path::Path::new(p).exists(),
            "{p} in {ports:?}"
        );
    }
    assert!(!ports.contains(&path), "{path} listed: {ports:?}");
}
