//! Protocol version 2 over the link: `SetShaping` / `GetShaping` on the simulated servo unit
//! (applied values in the ACK, invalid filters refused by name on the host and on the device,
//! a device without the capability refused), the observer's estimate on the test channel, and
//! the version rules both ways — an old (version-1) host gets a `Hello` it can decode saying
//! "version 2", a version-2 host serves an old device in version-1 frames and says why it
//! cannot set filters on it, a newer device is refused with both versions named, and a
//! version-1 recording still replays.

use crate::link_codec::full_shaping;
use crate::link_support::TestDevice;
use gimbal_bench::link::message::kind;
use gimbal_bench::link::*;
use gimbal_bench::shaping::{FilterSpec, ObserverSpec, Shaping};
use gimbal_bench::sim::device::SimDevice;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

fn sim() -> (Client, ServerHandle<SimDevice>) {
    let (host, dev) = in_process_pair();
    let server =
        DeviceServer::new(SimDevice::new(5).unwrap(), dev, ServerConfig::default()).spawn();
    (
        Client::connect(host, ClientConfig::default()).unwrap(),
        server,
    )
}

fn notch_and_observer() -> Shaping {
    Shaping {
        filters: vec![
            FilterSpec::notch(32.0, 8.0, -20.0).unwrap(),
            FilterSpec::LowPass2 {
                f_hz: 150.0,
                zeta: 0.7,
            },
        ],
        observer: Some(ObserverSpec::for_model(
            &gimbal_bench::plant::AxisModel::default_for(Axis::Traverse),
            30.0,
        )),
    }
}

#[test]
fn set_shaping_is_acknowledged_with_the_applied_values_and_runs_on_the_axis() {
    let (c, server) = sim();
    let hello = c.hello();
    assert_eq!(hello.protocol_version, 2);
    assert!(hello.capabilities.has(Capabilities::SHAPING));
    assert_eq!(c.get_shaping(Axis::Traverse).unwrap(), Shaping::none());
    let s = notch_and_observer();
    let applied = c.set_shaping(Axis::Traverse, &s).unwrap();
    assert_eq!(applied, s);
    assert_eq!(c.get_shaping(Axis::Traverse).unwrap(), s);
    assert_eq!(c.get_shaping(Axis::Elevation).unwrap(), Shaping::none());
    // Back to none, atomically: the filters and the observer both go.
    assert_eq!(
        c.set_shaping(Axis::Traverse, &Shaping::none()).unwrap(),
        Shaping::none()
    );
    c.set_shaping(Axis::Elevation, &s).unwrap();
    c.close();
    let dev = server.stop().unwrap();
    assert_eq!(dev.unit().axis(Axis::Elevation).shaping(), s);
    assert_eq!(dev.unit().axis(Axis::Traverse).shaping(), Shaping::none());
}

#[test]
fn an_invalid_filter_is_refused_by_name_on_the_host_and_on_the_device() {
    let (c, server) = sim();
    let good = notch_and_observer();
    c.set_shaping(Axis::Traverse, &good).unwrap();
    let above_nyquist = Shaping {
        filters: vec![
            FilterSpec::LowPass1 { f_hz: 100.0 },
            FilterSpec::Notch {
                f_hz: 600.0,
                zeta_zero: 0.01,
                zeta_pole: 0.1,
            },
        ],
        observer: None,
    };
    // The client refuses it before sending: the error names the field and the range.
    let taps = c.command_tap();
    match c.set_shaping(Axis::Traverse, &above_nyquist) {
        Err(LinkError::Param(p)) => {
            let m = p.to_string();
            assert!(
                m.contains("filter 2 notch f") && m.contains("(0, 450]"),
                "{m}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(taps.try_recv().is_err(), "nothing was sent");
    // Sent anyway (a host that does not check), the device refuses it with the same reason.
    let wire = WireShaping::from_shaping(&above_nyquist).unwrap();
    match c.call(Command::SetShaping {
        axis: Axis::Traverse,
        shaping: wire,
    }) {
        Err(LinkError::Nack { code, reason }) => {
            assert_eq!(code, NackCode::OutOfRange);
            assert!(
                reason.contains("filter 2 notch f") && reason.contains("allowed Hz in (0, 450]"),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    // A bad observer too; and nothing invalid reached the axis.
    let mut bad_obs = good.clone();
    bad_obs.observer.as_mut().unwrap().order = 5;
    match c.call(Command::SetShaping {
        axis: Axis::Traverse,
        shaping: WireShaping::from_shaping(&bad_obs).unwrap(),
    }) {
        Err(LinkError::Nack { reason, .. }) => {
            assert!(reason.contains("observer order"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(c.get_shaping(Axis::Traverse).unwrap(), good);
    // Five filters do not fit the wire form, and the client says so by name.
    let five = Shaping {
        filters: vec![FilterSpec::LowPass1 { f_hz: 100.0 }; 5],
        observer: None,
    };
    assert!(WireShaping::from_shaping(&five).is_none());
    let e = c
        .set_shaping(Axis::Traverse, &five)
        .unwrap_err()
        .to_string();
    assert!(e.contains("at most 4"), "{e}");
    c.close();
    let dev = server.stop().unwrap();
    assert_eq!(dev.unit().axis(Axis::Traverse).shaping(), good);
}

#[test]
fn the_wire_layout_of_set_shaping() {
    let mut enc = Encoder::new();
    let mut out = [0u8; MAX_ENCODED];
    let cmd = Command::SetShaping {
        axis: Axis::Elevation,
        shaping: full_shaping(),
    };
    let n = encode_command(&mut enc, 0x0A0B_0C0D, &cmd, &mut out).unwrap();
    let mut payload = Vec::new();
    Decoder::new().feed(&out[..n], |f| {
        assert_eq!((f.version, f.kind), (2, kind::SET_SHAPING));
        assert_eq!(kind::SET_SHAPING, 0x12);
        payload = f.payload.to_vec();
    });
    // cmd_id | axis | count | 4 × (kind u8, 3 × f64) | on u8, J f64, delay f64, order u8, cutoff f64
    assert_eq!(payload.len(), 4 + 1 + 1 + 4 * 25 + 1 + 8 + 8 + 1 + 8);
    assert_eq!(&payload[..6], &[0x0D, 0x0C, 0x0B, 0x0A, 1, 4]);
    let kinds: Vec<u8> = (0..4).map(|k| payload[6 + 25 * k]).collect();
    assert_eq!(kinds, [1, 2, 3, 4]);
    let f64_at = |i: usize| f64::from_le_bytes(payload[i..i + 8].try_into().unwrap());
    assert_eq!(f64_at(7), 32.0);
    assert_eq!(f64_at(6 + 25 + 1), 200.0);
    let obs = 6 + 100;
    assert_eq!(payload[obs], 1);
    assert_eq!(f64_at(obs + 1), 0.0734);
    assert_eq!(f64_at(obs + 9), 0.0012);
    assert_eq!(payload[obs + 17], 2);
    assert_eq!(f64_at(obs + 18), 30.0);
    // GetShaping: cmd_id | axis.
    let n = encode_command(
        &mut enc,
        1,
        &Command::GetShaping {
            axis: Axis::Traverse,
        },
        &mut out,
    )
    .unwrap();
    Decoder::new().feed(&out[..n], |f| {
        assert_eq!((f.kind, f.payload.len()), (kind::GET_SHAPING, 5))
    });
    // A count above four or an unknown filter kind is malformed, not misread.
    for (count, fkind, want) in [
        (5u8, 1u8, "invalid filter count = 5: allowed 0 to 4 filters"),
        (
            1,
            9,
            "invalid filter kind = 9: allowed 1 notch, 2 low-pass, 3 second-order low-pass, 4 \
             lead-lag",
        ),
    ] {
        let n = enc
            .encode_with(kind::SET_SHAPING, &mut out, |w| {
                w.u32(3);
                w.u8(0);
                w.u8(count);
                w.u8(fkind);
                for _ in 0..3 {
                    w.f64(1.0);
                }
                w.put(&[0; 26]);
            })
            .unwrap();
        Decoder::new().feed(&out[..n], |f| {
            assert_eq!(parse_command(&f).unwrap_err().to_string(), want)
        });
    }
}

#[test]
fn a_device_without_the_capability_is_refused_clearly() {
    let (host, dev) = in_process_pair();
    let server = DeviceServer::new(
        TestDevice::new(DeviceKind::Simulated),
        dev,
        ServerConfig::default(),
    )
    .spawn();
    let c = Client::connect(host, ClientConfig::default()).unwrap();
    let e = c
        .set_shaping(Axis::Traverse, &notch_and_observer())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no loop-shaping filters") && e.contains("lack bit 8"),
        "{e}"
    );
    // Sent regardless, the device server refuses it (the backend never sees it).
    match c.call(Command::SetShaping {
        axis: Axis::Traverse,
        shaping: full_shaping(),
    }) {
        Err(LinkError::Nack { code, reason }) => {
            assert_eq!(code, NackCode::Unsupported);
            assert!(reason.contains("capability bit 8"), "{reason}");
        }
        other => panic!("{other:?}"),
    }
    c.close();
    drop(server);
}

#[test]
fn the_observer_s_estimate_is_on_the_test_channel() {
    let (c, server) = sim();
    let est = SignalId::axis(Axis::Traverse, AxisSignal::DisturbanceEstimate);
    assert_eq!(est, SignalId(15));
    assert_eq!(
        SignalId::from_name("elevation.disturbance_estimate"),
        Some(SignalId(47))
    );
    c.configure_channel(ChannelConfig::new(1, &[est]).unwrap())
        .unwrap();
    c.set_shaping(
        Axis::Traverse,
        &Shaping {
            filters: vec![],
            observer: notch_and_observer().observer,
        },
    )
    .unwrap();
    c.call(Command::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    c.call(Command::SetDisturbance(Disturbance {
        axis: Axis::Traverse,
        slot: 0,
        amplitude_nm: 1.0,
        frequency_hz: 2.0,
        phase_rad: 0.0,
    }))
    .unwrap();
    let rx = c.telemetry();
    let start = Instant::now();
    let mut peak: f64 = 0.0;
    while start.elapsed() < Duration::from_millis(1500) {
        if let Ok(s) = rx.recv_timeout(Duration::from_millis(50)) {
            peak = peak.max(s.get(est).unwrap_or(0.0).abs());
        }
    }
    // The 1 Nm sine is estimated (to the observer's lag and the plant's other torques).
    assert!(peak > 0.5 && peak < 2.0, "peak estimate {peak} Nm");
    c.close();
    drop(server);
}

/// What a fake device of `version` (only the frame layer and a few commands) saw.
struct FakeDevice {
    stop: Arc<AtomicBool>,
    /// Frames it dropped for their version (as a version-1 decoder does).
    dropped: Arc<AtomicU64>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for FakeDevice {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A device of protocol `version`: accepts only frames of its version (as firmware of that
/// version does), answers `Hello` with it, `GetParam` with 1.0, other commands known in
/// version 1 with a plain ACK and the rest with `UnknownCommand`.
fn fake_device(version: u8, transport: Transport) -> FakeDevice {
    let stop = Arc::new(AtomicBool::new(false));
    let dropped = Arc::new(AtomicU64::new(0));
    let (s, d) = (stop.clone(), dropped.clone());
    let thread = std::thread::spawn(move || {
        let mut dec = Decoder::new();
        let mut enc = Encoder::with_version(version);
        let mut out = [0u8; MAX_ENCODED];
        while !s.load(Ordering::Relaxed) {
            let Ok(chunk) = transport.rx.recv_timeout(Duration::from_millis(5)) else {
                continue;
            };
            let mut replies = Vec::new();
            dec.feed(&chunk, |f| {
                if f.version != version {
                    d.fetch_add(1, Ordering::Relaxed);
                    return;
                }
                let Ok((id, cmd)) = parse_command(&f) else {
                    return;
                };
                let msg = match cmd {
                    Command::Hello => DeviceMsg::Ack {
                        cmd_id: id,
                        value: AckValue::Hello(Hello {
                            protocol_version: version,
                            kind: DeviceKind::Real,
                            firmware: ShortStr::new("old firmware"),
                            capabilities: Capabilities(Capabilities::SWEEP),
                        }),
                    },
                    Command::GetParam { id: p } => DeviceMsg::Ack {
                        cmd_id: id,
                        value: AckValue::Param(p, 1.0),
                    },
                    c if c.kind() <= kind::START_MULTISINE => DeviceMsg::Ack {
                        cmd_id: id,
                        value: AckValue::None,
                    },
                    _ => DeviceMsg::Nack {
                        cmd_id: id,
                        nack: Nack::new(NackCode::UnknownCommand, "unknown command"),
                    },
                };
                replies.push(msg);
            });
            for m in replies {
                let n = encode_device(&mut enc, &m, &mut out).unwrap();
                let _ = transport.tx.send(out[..n].to_vec());
            }
        }
    });
    FakeDevice {
        stop,
        dropped,
        thread: Some(thread),
    }
}

#[test]
fn a_version_2_host_serves_a_version_1_device_and_says_why_it_cannot_set_filters() {
    let (host, dev) = in_process_pair();
    let device = fake_device(1, dev);
    let c = Client::connect(host, ClientConfig::default()).unwrap();
    assert_eq!(c.hello().protocol_version, 1);
    // Everything of version 1 works (in version-1 frames: the old decoder dropped none).
    assert_eq!(
        c.get_param(ParamId::axis(Axis::Traverse, AxisParam::Kp))
            .unwrap(),
        1.0
    );
    std::thread::sleep(Duration::from_millis(200));
    assert!(c.is_connected(), "heartbeats answered");
    let e = c
        .set_shaping(Axis::Traverse, &notch_and_observer())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("device speaks protocol version 1 (no loop-shaping filters): "),
        "{e}"
    );
    assert!(c.get_shaping(Axis::Traverse).is_err());
    assert_eq!(device.dropped.load(Ordering::Relaxed), 0);
    c.close();
}

#[test]
fn a_device_of_a_newer_version_is_refused_with_both_versions_named() {
    let (host, dev) = in_process_pair();
    let _device = answering_newer_device(dev);
    let e = Client::connect(host, ClientConfig::default())
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("device speaks protocol version 3, this host 2"),
        "{e}"
    );
}

/// A device that answers a version-1 `Hello` saying "version 3".
fn answering_newer_device(transport: Transport) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut dec = Decoder::new();
        let mut enc = Encoder::with_version(1);
        let mut out = [0u8; MAX_ENCODED];
        while let Ok(chunk) = transport.rx.recv_timeout(Duration::from_secs(2)) {
            let mut ids = Vec::new();
            dec.feed(&chunk, |f| {
                if let Ok((id, Command::Hello)) = parse_command(&f) {
                    ids.push(id);
                }
            });
            for id in ids {
                let m = DeviceMsg::Ack {
                    cmd_id: id,
                    value: AckValue::Hello(Hello {
                        protocol_version: 3,
                        kind: DeviceKind::Real,
                        firmware: ShortStr::new("future"),
                        capabilities: Capabilities(0),
                    }),
                };
                let n = encode_device(&mut enc, &m, &mut out).unwrap();
                if transport.tx.send(out[..n].to_vec()).is_err() {
                    return;
                }
            }
        }
    })
}

#[test]
fn an_old_host_gets_a_hello_it_can_decode_saying_version_2() {
    let (host, dev) = in_process_pair();
    let server =
        DeviceServer::new(SimDevice::new(5).unwrap(), dev, ServerConfig::default()).spawn();
    // The old host: version-1 frames, and a decoder that accepts only those.
    let mut enc = Encoder::with_version(1);
    let mut out = [0u8; MAX_ENCODED];
    let n = encode_command(&mut enc, 77, &Command::Hello, &mut out).unwrap();
    host.tx.send(out[..n].to_vec()).unwrap();
    let mut dec = Decoder::new();
    let mut hello = None;
    let mut versions = Vec::new();
    let start = Instant::now();
    while hello.is_none() && start.elapsed() < Duration::from_secs(2) {
        let Ok(chunk) = host.rx.recv_timeout(Duration::from_millis(50)) else {
            continue;
        };
        dec.feed(&chunk, |f| {
            versions.push(f.version);
            if let Ok(DeviceMsg::Ack {
                cmd_id: 77,
                value: AckValue::Hello(h),
            }) = parse_device(&f)
            {
                hello = Some(h);
            }
        });
    }
    let h = hello.expect("a Hello answer");
    assert!(versions.iter().all(|&v| v == 1), "{versions:?}");
    assert_eq!(h.protocol_version, 2);
    // What the version-1 host's check then prints (its Client::connect, version 1):
    let old_message = format!(
        "device speaks protocol version {}, this host {}",
        h.protocol_version, 1
    );
    assert_eq!(old_message, "device speaks protocol version 2, this host 1");
    drop(server);
}

#[test]
fn a_version_1_recording_still_replays() {
    // A recording made with version 1: a channel announcement and telemetry in v1 frames.
    let gyro = SignalId::axis(Axis::Traverse, AxisSignal::GyroRate);
    let cfg = ChannelConfig::new(1, &[gyro]).unwrap();
    let mut enc = Encoder::with_version(1);
    let mut out = [0u8; MAX_ENCODED];
    let mut bytes = Vec::new();
    let n = encode_device(
        &mut enc,
        &DeviceMsg::Event(Event::ChannelConfig {
            config_id: 1,
            config: cfg,
        }),
        &mut out,
    )
    .unwrap();
    bytes.extend_from_slice(&out[..n]);
    for k in 0..10u32 {
        let mut data = [0u8; 4];
        gyro.info().unwrap().encode(0.01 * k as f64, &mut data);
        let t = TelemetryView {
            config_id: 1,
            time_us: 1000 * k,
            status: StatusFlags(0),
            data: &data,
        };
        let n = encode_device(&mut enc, &DeviceMsg::Telemetry(t), &mut out).unwrap();
        bytes.extend_from_slice(&out[..n]);
    }
    // Frames of versions 0 and 3 are no frames of ours and are counted, not misread.
    for v in [0u8, 3] {
        let mut other = Encoder::with_version(v);
        let n = other
            .encode_with(kind::EVENT, &mut out, |w| w.u8(3))
            .unwrap();
        bytes.extend_from_slice(&out[..n]);
    }
    let (replay_end, client_end) = in_process_pair();
    let hello = Hello {
        protocol_version: 1,
        kind: DeviceKind::Simulated,
        firmware: ShortStr::new("gimbal-bench sim 0.1.0"),
        capabilities: Capabilities(Capabilities::SWEEP),
    };
    let c = Client::passive(replay_end, hello, &[], ClientConfig::default()).unwrap();
    client_end.tx.send(bytes).unwrap();
    let rx = c.telemetry();
    let got: Vec<f64> = (0..10)
        .map(|_| {
            rx.recv_timeout(Duration::from_secs(2))
                .unwrap()
                .get(gyro)
                .unwrap()
        })
        .collect();
    assert!((got[9] - 0.09).abs() < 1e-6, "{got:?}");
    let start = Instant::now();
    while c.health().rx.version_errors < 2 && start.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let h = c.health();
    assert_eq!((h.rx.frames, h.rx.version_errors), (11, 2));
    // A replay of a version-1 device says why no filters can be set on it.
    assert!(c.shaping_supported().is_err());
    c.close();
}
