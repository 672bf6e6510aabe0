//! Sessions through the library, in-process with the real simulated servo unit: the watchdog
//! as the recorder sees it, recordings that start while telemetry already flows, and export
//! against replay through the client API.

use std::time::{Duration, Instant};

use gimbal_bench::link::*;
use gimbal_bench::session::*;
use gimbal_bench::sim::device::SimDevice;

fn sim() -> (Client, ServerHandle<SimDevice>) {
    crate::support::sim_client(3)
}

use crate::support::{record, signal_ids as ids, traverse_speed_step};

fn traverse(kind: AxisSignal) -> SignalId {
    SignalId::axis(Axis::Traverse, kind)
}

#[test]
fn watchdog_trips_when_the_heartbeat_stops_and_the_recording_shows_it() {
    let (c, _server) = sim();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("watchdog");
    let names = [
        "traverse.mode",
        "traverse.torque_command",
        "traverse.gyro_rate",
        "elevation.mode",
    ];
    let rec = record(&c, &dir, Some(&names), None);
    traverse_speed_step(&c, 0.3);
    std::thread::sleep(Duration::from_millis(300));
    let tel = c.telemetry();
    let events = c.events();
    while events.try_recv().is_ok() {}
    let live: Vec<TelemetrySample> = tel.try_iter().collect();
    let last = live.last().unwrap();
    assert_eq!(last.get(traverse(AxisSignal::Mode)), Some(2.0));
    assert!(
        last.get(traverse(AxisSignal::TorqueCommand)).unwrap().abs() > 1e-3,
        "a speed step needs torque: {last:?}"
    );
    let off = Instant::now();
    c.set_heartbeat(false);
    let tripped = loop {
        match events.recv_timeout(Duration::from_secs(2)) {
            Ok(Event::Watchdog { tripped: true }) => break off.elapsed(),
            Ok(_) => continue,
            Err(e) => panic!("no watchdog event: {e}"),
        }
    };
    // The device trips 250 ms after the last frame from the host; the last heartbeat went up
    // to 50 ms before `off`.
    assert!(
        tripped >= Duration::from_millis(195) && tripped <= Duration::from_millis(400),
        "tripped after {tripped:?}"
    );
    std::thread::sleep(Duration::from_millis(50));
    let after: Vec<TelemetrySample> = tel.try_iter().collect();
    let a = after.last().unwrap();
    assert_eq!(a.get(traverse(AxisSignal::Mode)), Some(0.0));
    assert_eq!(a.get(traverse(AxisSignal::TorqueCommand)), Some(0.0));
    assert!(a.status.has(StatusFlags::WATCHDOG));
    c.set_heartbeat(true);
    std::thread::sleep(Duration::from_millis(150));
    let manifest = rec.stop().unwrap();
    let summary = manifest.summary.clone().unwrap();
    assert_eq!(summary.stop_reason, "requested");
    assert_eq!((summary.lost, summary.crc_errors), (0, 0));

    // The recording tells the same story: speed mode, then the trip, then mode off and zero
    // torque on every later frame, the WATCHDOG status bit set until the heartbeat resumed.
    let r = SessionReader::open(&dir).unwrap();
    assert!(r.recovery.is_clean() && r.recovery.closed_cleanly);
    let d = decode(&r);
    assert_eq!(d.samples.len() as u64, summary.frames);
    let mode = |s: &TelemetrySample| s.get(traverse(AxisSignal::Mode)).unwrap();
    let first_off = d
        .samples
        .iter()
        .position(|s| s.status.has(StatusFlags::WATCHDOG))
        .expect("a frame with the watchdog bit");
    assert!(d.samples[..first_off].iter().any(|s| mode(s) == 2.0));
    for s in &d.samples[first_off..] {
        assert_eq!(
            mode(s),
            0.0,
            "axis re-enabled by itself at {} µs",
            s.time_us
        );
    }
    // The device checks the watchdog before its loop runs: the frame of the trip and every
    // later one carry zero torque.
    for s in &d.samples[first_off..] {
        assert_eq!(
            s.get(traverse(AxisSignal::TorqueCommand)),
            Some(0.0),
            "torque at {} µs, trip at {} µs",
            s.time_us,
            d.samples[first_off].time_us
        );
    }
    assert!(
        !d.samples.last().unwrap().status.has(StatusFlags::WATCHDOG),
        "the heartbeat clears the flag (the axis stays off)"
    );
    // Device time is contiguous at 1 ms: not one frame missing from the recording.
    for w in d.samples.windows(2) {
        assert_eq!(w[1].time_us - w[0].time_us, 1000);
    }
    // The command log: GetAllParams, ConfigureChannel, SetMode, SetDemand, all acknowledged,
    // in order of sending, with the applied demand.
    let kinds: Vec<&str> = r
        .commands
        .iter()
        .map(|e| e.command["type"].as_str().unwrap())
        .collect();
    assert_eq!(
        kinds,
        ["GetAllParams", "ConfigureChannel", "SetMode", "SetDemand"]
    );
    assert_eq!(r.commands[3].outcome["ack"]["value"], 0.3);
    assert!(
        r.commands
            .windows(2)
            .all(|w| w[0].host_time_us <= w[1].host_time_us)
    );
    assert_eq!(
        r.manifest.parameters_at_start["traverse.kp"], 0.6395,
        "all parameters at start"
    );
}

#[test]
fn a_recording_started_while_telemetry_flows_unpacks_every_frame() {
    let (c, _server) = sim();
    let cfg = ChannelConfig::new(1, &ids(&["traverse.gyro_rate", "elevation.gyro_rate"])).unwrap();
    c.configure_channel(cfg).unwrap();
    let (old_id, _) = c.channel_config();
    std::thread::sleep(Duration::from_millis(200));
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("midstream");
    // No channel given: the recorder re-applies the configuration in force.
    let rec = record(&c, &dir, None, Some(Duration::from_millis(500)));
    let m = rec.wait().unwrap();
    let s = m.summary.clone().unwrap();
    assert_eq!(s.stop_reason, "duration");
    assert_eq!((s.unknown_layout, s.lost, s.crc_errors), (0, 0, 0));
    let r = SessionReader::open(&dir).unwrap();
    assert_eq!(r.manifest.known_layouts(), vec![(old_id, cfg)]);
    assert_eq!(r.manifest.test_channel["config_id"], old_id as u64 + 1);
    let with = decode(&r);
    assert_eq!(with.stats.unknown_layout, 0);
    assert!(with.samples.len() >= 490, "{}", with.samples.len());
    for w in with.samples.windows(2) {
        assert_eq!(w[1].time_us - w[0].time_us, 1000, "a frame is missing");
    }
    // Frames before the recorder's Config ACK follow the old layout; only the manifest's
    // layout_at_start unpacks them.
    let old = with
        .samples
        .iter()
        .filter(|s| s.config_id == old_id)
        .count() as u64;
    let mut bare = StreamDecoder::new();
    r.chunks().for_each(|(_, b)| bare.feed(b, |_| {}));
    assert_eq!(bare.stats().unknown_layout, old);
    assert_eq!(bare.stats().telemetry + old, with.samples.len() as u64);
}

fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<Option<f64>>>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| (!c.is_empty()).then(|| c.parse::<f64>().unwrap()))
                .collect()
        })
        .collect();
    (header, rows)
}

#[test]
fn export_and_replay_through_the_client_yield_the_same_samples() {
    let (c, _server) = sim();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("roundtrip");
    let names = [
        "traverse.speed_demand",
        "traverse.gyro_rate",
        "traverse.torque_command",
        "elevation.encoder_position",
        "gyro_period",
    ];
    let rec = record(&c, &dir, Some(&names), None);
    traverse_speed_step(&c, 0.5);
    std::thread::sleep(Duration::from_millis(400));
    // A second configuration mid-session: export gets the union of columns.
    c.configure_channel(
        ChannelConfig::new(2, &ids(&["traverse.gyro_rate", "elevation.mode"])).unwrap(),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    rec.note("second layout");
    let m = rec.stop().unwrap();
    let summary = m.summary.unwrap();
    assert_eq!(m.notes.len(), 1);

    let r = SessionReader::open(&dir).unwrap();
    let decoded = decode(&r);
    let csv_path = tmp.path().join("roundtrip.csv");
    let mut f = std::fs::File::create(&csv_path).unwrap();
    let rows = write_csv(&decoded.samples, &mut f).unwrap();
    drop(f);
    let (header, table) = parse_csv(&std::fs::read_to_string(&csv_path).unwrap());
    let mut expect = vec!["time [s]".to_string()];
    for n in names.iter().chain(&["elevation.mode"]) {
        let info = SignalId::from_name(n).unwrap().info().unwrap();
        expect.push(format!("{} [{}]", info.name, info.unit));
    }
    assert_eq!(header, expect);
    assert_eq!(header[3], "traverse.torque_command [Nm]");
    assert_eq!(rows, table.len());
    assert_eq!(rows as u64, summary.frames);
    // 400 ms at 1 kHz, then 200 ms at 500 Hz (± edges).
    assert!((450..=720).contains(&rows), "{rows}");

    let replay = Replay::start(&r, ReplayPacing::AsFastAsPossible).unwrap();
    assert!(replay.client().is_passive());
    assert_eq!(replay.client().hello(), c.hello());
    assert!(matches!(
        replay.client().call(Command::Heartbeat),
        Err(LinkError::Protocol(_))
    ));
    let replayed: Vec<TelemetrySample> = replay.client().telemetry().iter().collect();
    assert_eq!(replayed.len(), table.len());
    assert_eq!(replayed, decoded.samples);
    let col = |id: SignalId| {
        header
            .iter()
            .position(|h| h.starts_with(&format!("{id} ")))
            .unwrap()
    };
    for (s, row) in replayed.iter().zip(&table) {
        assert_eq!(row[0], Some(s.time_us as f64 / 1e6));
        for &id in s.config.signals() {
            assert_eq!(row[col(id)], s.get(id), "{id} at {} µs", s.time_us);
        }
        if s.config.divider == 2 {
            assert_eq!(row[col(traverse(AxisSignal::TorqueCommand))], None);
        }
    }
    // The speed step is in there: the gyro rate approaches the 0.5 rad/s demand.
    let g = col(traverse(AxisSignal::GyroRate));
    let late = table[rows - 1][g].unwrap();
    assert!((late - 0.5).abs() < 0.1, "gyro rate {late}");
    let h = replay.client().health();
    assert_eq!((h.rx.crc_errors, h.rx.lost_frames), (0, 0));
    assert_eq!(h.rx.frames, summary.messages);
    assert!(!replay.client().is_connected(), "the stream has ended");

    // From a seek point in the last 200 ms: only the second layout is in force there, and it
    // was announced in the skipped part of the stream, not in the manifest.
    let from = r.duration_us() as f64 / 1e6 - 0.1;
    let seeked = Replay::start_at(&r, ReplayPacing::AsFastAsPossible, from).unwrap();
    let tail: Vec<TelemetrySample> = seeked.client().telemetry().iter().collect();
    let h = seeked.client().health();
    assert_eq!((h.rx.crc_errors, h.rx.framing_errors), (0, 0));
    assert_eq!(h.telemetry_unknown_layout, 0);
    assert!(
        (30..=70).contains(&tail.len()),
        "{} samples in 100 ms",
        tail.len()
    );
    assert!(tail.iter().all(|s| s.config_id == 2));
    assert!(
        decoded.samples.ends_with(&tail),
        "a seek yields the recording's own tail"
    );
    for bad in [-0.5, f64::NAN, from + 1.0] {
        let e = Replay::start_at(&r, ReplayPacing::AsFastAsPossible, bad)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("replay start") && e.contains("allowed 0 to"),
            "{e}"
        );
    }
}

#[test]
fn replay_at_recorded_time_takes_the_recorded_time() {
    let (c, _server) = sim();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("paced");
    let rec = record(
        &c,
        &dir,
        Some(&["traverse.gyro_rate"]),
        Some(Duration::from_millis(600)),
    );
    rec.wait().unwrap();
    let r = SessionReader::open(&dir).unwrap();
    let span = Duration::from_micros(r.duration_us());
    assert!(span >= Duration::from_millis(550), "{span:?}");
    let t0 = Instant::now();
    let replay = Replay::start(&r, ReplayPacing::RecordedTime { speed: 2.0 }).unwrap();
    let n = replay.client().telemetry().iter().count();
    let took = t0.elapsed();
    assert_eq!(n, decode(&r).samples.len());
    // The last chunk is delivered at its recorded host time / 2, not before.
    assert!(took >= span / 2, "replayed {span:?} at speed 2 in {took:?}");
    assert!(Replay::start(&r, ReplayPacing::RecordedTime { speed: 0.0 }).is_err());
}

#[test]
fn the_recorder_stops_and_closes_cleanly_when_the_device_is_lost() {
    let (c, server) = sim();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("lost");
    let rec = record(
        &c,
        &dir,
        Some(&["traverse.gyro_rate"]),
        Some(Duration::from_secs(30)),
    );
    std::thread::sleep(Duration::from_millis(300));
    let pulled = Instant::now();
    drop(server.stop()); // the device and its end of the link are gone
    let m = rec.wait().unwrap();
    let waited = pulled.elapsed();
    let s = m.summary.unwrap();
    assert_eq!(s.stop_reason, "device lost");
    assert!(waited < Duration::from_secs(2), "noticed after {waited:?}");
    assert_eq!((s.lost, s.crc_errors), (0, 0));
    let r = SessionReader::open(&dir).unwrap();
    assert!(r.recovery.closed_cleanly && r.recovery.is_clean());
    assert_eq!(decode(&r).samples.len() as u64, s.frames);
    assert!(s.frames >= 250, "{}", s.frames);
}
