//! The simulated servo unit behind the link: when the host's heartbeat stops, the device
//! server's watchdog (250 ms) makes the unit stop safely — axis off, torque command zero.

use gimbal_bench::link::message::{Command, Mode as WireMode};
use gimbal_bench::link::signals::{Axis as WireAxis, AxisSignal, SignalId};
use gimbal_bench::link::{
    ChannelConfig, Client, ClientConfig, DeviceServer, Pacing, ServerConfig, in_process_pair,
};
use gimbal_bench::plant::Axis;
use gimbal_bench::sim::Mode;
use gimbal_bench::sim::device::SimDevice;

use crate::support::{assert_watchdog_trip, watchdog_trip};

#[test]
fn watchdog_stops_the_simulated_unit_when_the_heartbeat_stops() {
    let (host, dev) = in_process_pair();
    let config = ServerConfig {
        pacing: Pacing::RealTime,
        ..ServerConfig::default()
    };
    let watchdog = config.watchdog;
    let server = DeviceServer::new(SimDevice::new(3).unwrap(), dev, config).spawn();
    let c = Client::connect(host, ClientConfig::default()).unwrap();
    let torque = SignalId::axis(WireAxis::Traverse, AxisSignal::TorqueCommand);
    let mode = SignalId::axis(WireAxis::Traverse, AxisSignal::Mode);
    c.configure_channel(ChannelConfig::new(1, &[torque, mode]).unwrap())
        .unwrap();
    let rx = c.telemetry();
    c.call(Command::SetMode {
        axis: WireAxis::Traverse,
        mode: WireMode::Torque,
    })
    .unwrap();
    let set = |value| Command::SetDemand {
        axis: WireAxis::Traverse,
        value,
    };
    let trip = watchdog_trip(&c, &rx, set(0.9), set(1.0), |s| {
        s.get(torque).is_some_and(|v| (v - 1.0).abs() < 1e-3)
    });
    println!(
        "watchdog tripped {} device ms after the host's last frame ({:?} wall)",
        trip.device_ms(),
        trip.wall
    );
    assert_watchdog_trip(&trip, watchdog);
    // The 1 Nm acted until the trip, and the trip's own millisecond already has zero torque
    // with the axis off (the watchdog is checked before the loop runs).
    let (before, at) = trip.frames.split_at(trip.frames.len() - 1);
    let applied = before
        .iter()
        .filter(|s| s.time_us >= trip.last_command_us)
        .count();
    assert_eq!(
        applied as f64,
        trip.device_ms(),
        "ms of 1 Nm before the trip"
    );
    assert!(
        applied > 0
            && before[before.len() - applied..].iter().all(|s| {
                s.get(torque).is_some_and(|v| (v - 1.0).abs() < 1e-3) && s.get(mode) == Some(1.0)
            })
    );
    assert_eq!((at[0].get(torque), at[0].get(mode)), (Some(0.0), Some(0.0)));
    // Look behind the protocol.
    let device = server.stop().unwrap();
    let unit = device.unit();
    let axis = unit.axis(Axis::Traverse);
    assert_eq!(axis.mode(), Mode::Off);
    assert_eq!(axis.signals().torque_command, 0.0);
    assert!(!unit.status().estop, "a safe stop latches nothing");
    // The torque did act before the trip: 1 Nm for 250 ms on the 0.0567 kg m² axis alone
    // gives it 4.4 rad/s.
    assert!(
        axis.plant().true_rate_rad_s().abs() > 1.0,
        "rate {} rad/s",
        axis.plant().true_rate_rad_s()
    );
    assert_eq!(unit.axis(Axis::Elevation).mode(), Mode::Off);
}

/// docs/protocol.md: the device acknowledges `StartSweep` with a Value, the sweep's duration
/// (s), as it does `StartMultisine`.
#[test]
fn start_sweep_is_acknowledged_with_the_sweep_duration() {
    use gimbal_bench::analysis::sweep::SweepPlan;
    use gimbal_bench::link::{Reply, SweepLoop, SweepSpec};
    let (host, dev) = in_process_pair();
    let _server =
        DeviceServer::new(SimDevice::new(3).unwrap(), dev, ServerConfig::default()).spawn();
    let c = Client::connect(host, ClientConfig::default()).unwrap();
    // 10 Hz and 20 Hz, 4 cycles each: 0.4 s + 0.2 s.
    let plan = SweepPlan {
        start_hz: 10.0,
        end_hz: 20.0,
        step_hz: 10.0,
        cycles: 4,
        amplitude: 0.5,
        settle_cycles: 0,
    };
    let reply = c
        .call(Command::StartSweep(SweepSpec {
            axis: WireAxis::Traverse,
            start_hz: plan.start_hz,
            end_hz: plan.end_hz,
            step_hz: plan.step_hz,
            cycles: plan.cycles as u16,
            amplitude: plan.amplitude,
            loop_kind: SweepLoop::OpenTorque,
        }))
        .unwrap();
    match reply {
        Reply::Value(d) => {
            assert!((d - 0.6).abs() < 1e-12, "{d}");
            assert!((d - plan.duration_s().unwrap()).abs() < 1e-12);
        }
        other => panic!("StartSweep answered with {other:?}"),
    }
}
