//! End-to-end over a real pseudo-terminal: the device server on the pty master, the client on
//! the slave path through the serial-port transport, exactly as a host talks to hardware.

use crate::link_support::TestDevice;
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
    assert!(
        wall > Duration::from_millis(1900) && wall < Duration::from_millis(2300),
        "{wall:?}"
    );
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
    c.configure_channel(ChannelConfig::new(5, &[mode]).unwrap())
        .unwrap();
    c.call(Command::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    let rx = c.telemetry();
    c.set_heartbeat(false);
    let t0 = Instant::now();
    let s = loop {
        let s = rx.recv_timeout(Duration::from_secs(1)).unwrap();
        if s.status.has(StatusFlags::WATCHDOG) {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(1),
            "watchdog never tripped"
        );
    };
    assert!(
        t0.elapsed() >= Duration::from_millis(200),
        "{:?}",
        t0.elapsed()
    );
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
    // Released again once closed (the reader thread lets go within its 20 ms timeout).
    std::thread::sleep(Duration::from_millis(100));
    assert!(serial::open(&path, DEFAULT_BAUD).is_ok());
    let _ = serial::list_ports();
}
