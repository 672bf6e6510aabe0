//! The simulated servo unit behind the link: when the host's heartbeat stops, the device
//! server's watchdog (250 ms) makes the unit stop safely — axis off, torque command zero.

use std::time::{Duration, Instant};

use gimbal_bench::link::message::{Command, Event, Mode as WireMode};
use gimbal_bench::link::signals::Axis as WireAxis;
use gimbal_bench::link::{
    Client, ClientConfig, DeviceServer, Pacing, ServerConfig, in_process_pair,
};
use gimbal_bench::plant::Axis;
use gimbal_bench::sim::Mode;
use gimbal_bench::sim::device::SimDevice;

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
    let ev = c.events();
    c.call(Command::SetMode {
        axis: WireAxis::Traverse,
        mode: WireMode::Torque,
    })
    .unwrap();
    c.call(Command::SetDemand {
        axis: WireAxis::Traverse,
        value: 1.0,
    })
    .unwrap();
    c.set_heartbeat(false);
    let t0 = Instant::now();
    let tripped = loop {
        match ev.recv_timeout(Duration::from_secs(2)) {
            Ok(Event::Watchdog { tripped: true }) => break t0.elapsed(),
            Ok(_) => continue,
            Err(e) => panic!("no watchdog trip within 2 s: {e}"),
        }
    };
    println!("watchdog tripped {tripped:?} after the last heartbeat");
    assert!(
        tripped >= Duration::from_millis(200) && tripped < Duration::from_millis(600),
        "{tripped:?}"
    );
    // Stay silent past the watchdog time, then look behind the protocol.
    std::thread::sleep((watchdog + Duration::from_millis(50)).saturating_sub(t0.elapsed()));
    let device = server.stop().unwrap();
    let unit = device.unit();
    let axis = unit.axis(Axis::Traverse);
    assert_eq!(axis.mode(), Mode::Off);
    assert_eq!(axis.signals().torque_command, 0.0);
    assert!(!unit.status().estop, "a safe stop latches nothing");
    // The 1 Nm command did act before the trip (the 0.0567 kg m² axis got moving).
    assert!(
        axis.plant().true_rate_rad_s().abs() > 1.0,
        "rate {} rad/s",
        axis.plant().true_rate_rad_s()
    );
    assert_eq!(unit.axis(Axis::Elevation).mode(), Mode::Off);
}
