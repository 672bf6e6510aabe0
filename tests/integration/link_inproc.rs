//! End-to-end over the in-process transport: the client against the device server with the
//! test device — hello, parameters (ACK value, NACK reasons), closed-loop physics seen in
//! telemetry, sweeps (and a multisine refused by a device without it), retries with
//! de-duplication over a faulty line, budget refusal, watchdog.

use crate::link_support::TestDevice;
use crate::support::{assert_watchdog_trip, watchdog_trip};
use gimbal_bench::link::*;
use std::time::Duration;

fn start(kind: DeviceKind, pacing: Pacing) -> (Client, ServerHandle<TestDevice>) {
    let (host, dev) = in_process_pair();
    let server = DeviceServer::new(
        TestDevice::new(kind),
        dev,
        ServerConfig {
            pacing,
            ..Default::default()
        },
    )
    .spawn();
    let client = Client::connect(host, ClientConfig::default()).unwrap();
    (client, server)
}

const KP_T: ParamId = ParamId::axis(Axis::Traverse, AxisParam::Kp);

#[test]
fn hello_params_and_nacks() {
    let (c, server) = start(DeviceKind::Real, Pacing::RealTime);
    let h = c.hello();
    assert_eq!(h.kind, DeviceKind::Real);
    assert_eq!(h.firmware.as_str(), "link-test-device 1");
    assert_eq!(c.get_param(KP_T).unwrap(), 0.6395);
    assert_eq!(c.set_param(KP_T, 0.12).unwrap(), 0.12);
    assert_eq!(c.get_param(KP_T).unwrap(), 0.12);
    match c.set_param(KP_T, 12.0) {
        Err(LinkError::Nack {
            code: NackCode::OutOfRange,
            reason,
        }) => {
            assert_eq!(
                reason,
                "invalid traverse.kp = 12: allowed a finite number in [0, 10] Nm/(rad/s)"
            )
        }
        other => panic!("{other:?}"),
    }
    // The refused value was not applied.
    assert_eq!(c.get_param(KP_T).unwrap(), 0.12);
    let order = ParamId::axis(Axis::Elevation, AxisParam::ApproximationOrder);
    assert!(matches!(
        c.set_param(order, 2.5),
        Err(LinkError::Nack {
            code: NackCode::OutOfRange,
            ..
        })
    ));
    let lo = ParamId::axis(Axis::Elevation, AxisParam::OraLowHz);
    match c.set_param(lo, 99.0) {
        Ok(v) => assert_eq!(v, 99.0),
        Err(e) => panic!("{e}"),
    }
    let hi = ParamId::axis(Axis::Elevation, AxisParam::OraHighHz);
    assert!(matches!(
        c.set_param(hi, 50.0),
        Err(LinkError::Nack {
            code: NackCode::Conflict,
            ..
        })
    ));
    assert!(matches!(
        c.get_param(ParamId(0x0999)),
        Err(LinkError::Nack {
            code: NackCode::UnknownParam,
            ..
        })
    ));
    let all = c.get_all_params().unwrap();
    assert_eq!(all.len(), PARAMS.len());
    assert!(all.contains(&(KP_T, 0.12)));
    // Simulator-only commands are refused by a real device.
    let r = c.call(Command::SetLinkFaults(LinkFaults::default()));
    assert!(
        matches!(
            r,
            Err(LinkError::Nack {
                code: NackCode::Unsupported,
                ..
            })
        ),
        "{r:?}"
    );
    let r = c.call(Command::BaseMotion { on: true });
    assert!(matches!(
        r,
        Err(LinkError::Nack {
            code: NackCode::Unsupported,
            ..
        })
    ));
    let true_rate = SignalId::axis(Axis::Traverse, AxisSignal::TrueRate);
    let r = c.configure_channel(ChannelConfig::new(1, &[true_rate]).unwrap());
    assert!(
        matches!(
            r,
            Err(LinkError::Nack {
                code: NackCode::Unsupported,
                ..
            })
        ),
        "{r:?}"
    );
    assert!(c.health().rtt_max_s > 0.0);
    let _ = server.stop();
}

#[test]
fn speed_loop_converges_in_telemetry() {
    let (c, server) = start(DeviceKind::Simulated, Pacing::RealTime);
    let gyro = SignalId::axis(Axis::Traverse, AxisSignal::GyroRate);
    let torque = SignalId::axis(Axis::Traverse, AxisSignal::TorqueCommand);
    let cfg = ChannelConfig::new(10, &[gyro, torque]).unwrap();
    let budget = c.configure_channel(cfg).unwrap();
    assert_eq!(budget.capacity_per_frame, 921);
    c.call(Command::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    assert_eq!(
        c.call(Command::SetDemand {
            axis: Axis::Traverse,
            value: 0.5
        })
        .unwrap(),
        Reply::Value(0.5)
    );
    let rx = c.telemetry();
    // 1.5 s of device time after the first frame (the wait is on the frames, not the clock).
    let first = rx.recv_timeout(Duration::from_secs(10)).unwrap();
    let s = loop {
        let s = rx.recv_timeout(Duration::from_secs(10)).unwrap();
        if s.time_us >= first.time_us + 1_500_000 {
            break s;
        }
    };
    assert!(
        s.status
            .has(StatusFlags::SIMULATED | StatusFlags::HOST_CONNECTED)
    );
    assert!(s.status.axis_has(Axis::Traverse, StatusFlags::AXIS_ENABLED));
    // PI loop on J = 0.0567: after > 1 s the rate sits at the demand, within the 1e-6 LSB
    // plus a small residual.
    assert!(
        (s.get(gyro).unwrap() - 0.5).abs() < 5e-3,
        "{:?}",
        s.values()
    );
    assert_eq!(s.time_us % 10_000, 0);
    let _ = server.stop();
}

#[test]
fn sweep_reports_progress_and_completion() {
    let (c, server) = start(DeviceKind::Simulated, Pacing::AsFastAsPossible);
    let ev = c.events();
    c.call(Command::StartSweep(SweepSpec {
        axis: Axis::Elevation,
        start_hz: 50.0,
        end_hz: 100.0,
        step_hz: 25.0,
        cycles: 5,
        amplitude: 1.0,
        loop_kind: SweepLoop::OpenTorque,
    }))
    .unwrap();
    let mut progress = Vec::new();
    loop {
        match ev.recv_timeout(Duration::from_secs(5)).unwrap() {
            Event::SweepProgress {
                index,
                total,
                frequency_hz,
                ..
            } => progress.push((index, total, frequency_hz)),
            Event::SweepDone { axis, completed } => {
                assert_eq!(axis, Axis::Elevation);
                assert!(completed);
                break;
            }
            _ => {}
        }
    }
    assert_eq!(progress, vec![(0, 3, 50.0), (1, 3, 75.0), (2, 3, 100.0)]);
    let _ = server.stop();
}

/// A device that does not announce the multisine (the test device, like firmware older than
/// it): the client refuses `start_multisine` without sending anything; a raw `StartMultisine`
/// is answered with a NACK, never applied.
#[test]
fn multisine_needs_the_capability() {
    let (c, server) = start(DeviceKind::Simulated, Pacing::RealTime);
    assert!(!c.hello().capabilities.has(Capabilities::MULTISINE));
    let plan = gimbal_bench::analysis::MultisinePlan::elevation();
    match c.start_multisine(Axis::Elevation, &plan, SweepLoop::OpenTorque) {
        Err(LinkError::Protocol(m)) => assert!(m.contains("offers no multisine"), "{m}"),
        other => panic!("{other:?}"),
    }
    let spec = MultisineSpec::new(Axis::Elevation, &plan, SweepLoop::OpenTorque).unwrap();
    match c.call(Command::StartMultisine(spec)) {
        Err(LinkError::Nack { code, .. }) => assert_eq!(code, NackCode::Unsupported),
        other => panic!("{other:?}"),
    }
    let _ = server.stop();
}

#[test]
fn over_budget_configuration_is_refused_by_host_and_device() {
    let (c, server) = start(DeviceKind::Simulated, Pacing::RealTime);
    let ids: Vec<SignalId> = SIGNALS.iter().map(|s| s.id).collect();
    let cfg = ChannelConfig::new(1, &ids).unwrap();
    match c.configure_channel(cfg) {
        Err(LinkError::OverBudget(reason)) => {
            assert!(reason.contains("115 bytes per frame"), "{reason}")
        }
        other => panic!("{other:?}"),
    }
    // Sent anyway (bypassing the host check), the device refuses it too.
    match c.call(Command::ConfigureChannel(cfg)) {
        Err(LinkError::Nack {
            code: NackCode::OverBudget,
            reason,
        }) => assert!(reason.contains("92 bytes per 1 ms")),
        other => panic!("{other:?}"),
    }
    assert!(c.channel_config().1.is_off());
    let _ = server.stop();
}

#[test]
fn retries_over_a_faulty_line_apply_each_command_once() {
    let (c, server) = start(DeviceKind::Simulated, Pacing::RealTime);
    // Drop 2 % of the device's bytes and flip 0.2 % of its bits: about half of the replies
    // are lost and the host must retry.
    c.call(Command::SetLinkFaults(LinkFaults {
        drop_rate: 0.02,
        bit_flip_rate: 0.002,
        ..Default::default()
    }))
    .unwrap();
    let mut acked = 0;
    for i in 0..40 {
        let v = 0.01 * i as f64;
        match c.set_param(KP_T, v) {
            Ok(got) => {
                assert_eq!(got, v);
                acked += 1;
            }
            Err(LinkError::Timeout { .. }) => {}
            Err(e) => panic!("{e}"),
        }
    }
    let h = c.health();
    assert!(h.retries > 0, "{h:?}");
    assert!(h.rx.crc_errors + h.rx.framing_errors > 0);
    c.call(Command::SetLinkFaults(LinkFaults::default()))
        .unwrap();
    let dev = server.stop().unwrap();
    // Every SetParam reached the device (host → device is clean), each applied exactly once
    // however often it was sent.
    assert_eq!(dev.applied["SetParam"], 40);
    assert!(acked > 20, "{acked}");
}

#[test]
fn watchdog_trips_when_heartbeat_stops() {
    let (c, server) = start(DeviceKind::Simulated, Pacing::RealTime);
    let ev = c.events();
    let demand = SignalId::axis(Axis::Elevation, AxisSignal::SpeedDemand);
    let mode = SignalId::axis(Axis::Elevation, AxisSignal::Mode);
    c.configure_channel(ChannelConfig::new(1, &[demand, mode]).unwrap())
        .unwrap();
    let rx = c.telemetry();
    c.call(Command::SetMode {
        axis: Axis::Elevation,
        mode: Mode::Speed,
    })
    .unwrap();
    let set = |value| Command::SetDemand {
        axis: Axis::Elevation,
        value,
    };
    // Measured in device time: from the tick that applied the host's last frame to the tick
    // that tripped (docs/protocol.md: 250 ms of host silence).
    let trip = watchdog_trip(&c, &rx, set(0.1), set(0.2), |s| {
        s.get(demand).is_some_and(|v| (v - 0.2).abs() < 1e-3)
    });
    println!(
        "tripped {} device ms after the last command ({:?} wall)",
        trip.device_ms(),
        trip.wall
    );
    assert_watchdog_trip(&trip, ServerConfig::default().watchdog);
    // The frame of the trip already shows the axis off.
    assert_eq!(trip.frames.last().unwrap().get(mode), Some(0.0));
    assert!(
        trip.frames[..trip.frames.len() - 1]
            .iter()
            .all(|s| s.get(mode) == Some(2.0))
    );
    let next_watchdog_event = || loop {
        match ev.recv_timeout(Duration::from_secs(10)).unwrap() {
            Event::Watchdog { tripped } => break tripped,
            _ => continue,
        }
    };
    assert!(next_watchdog_event(), "the trip is announced");
    // The next command clears the flag.
    c.set_heartbeat(true);
    assert!(!next_watchdog_event(), "and so is its clearing");
    let dev = server.stop().unwrap();
    assert_eq!(dev.watchdog_calls, 1);
    assert_eq!(dev.mode(Axis::Elevation), 0);
}
