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

use crate::support::{
    assert_watchdog_trip, record, signal_ids as ids, traverse_speed_step, watchdog_trip,
};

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
        "traverse.speed_demand",
    ];
    let rec = record(&c, &dir, Some(&names), None);
    let tel = c.telemetry();
    let events = c.events();
    // Speed mode and a speed step, then silence: the step's SetDemand is the host's last frame.
    let speed_demand = traverse(AxisSignal::SpeedDemand);
    let trip = watchdog_trip(
        &c,
        &tel,
        Command::SetMode {
            axis: Axis::Traverse,
            mode: Mode::Speed,
        },
        Command::SetDemand {
            axis: Axis::Traverse,
            value: 0.3,
        },
        |s| s.get(speed_demand).is_some_and(|v| v > 1e-3),
    );
    println!(
        "tripped {} device ms after the last command ({:?} wall)",
        trip.device_ms(),
        trip.wall
    );
    // The device trips 250 ms of its own time after the host's last frame.
    assert_watchdog_trip(&trip, ServerConfig::default().watchdog);
    let (before, at) = trip.frames.split_at(trip.frames.len() - 1);
    let last = before.last().unwrap();
    assert_eq!(last.get(traverse(AxisSignal::Mode)), Some(2.0));
    assert!(
        last.get(traverse(AxisSignal::TorqueCommand)).unwrap().abs() > 1e-3,
        "a speed step needs torque: {last:?}"
    );
    let a = &at[0];
    assert_eq!(a.get(traverse(AxisSignal::Mode)), Some(0.0));
    assert_eq!(a.get(traverse(AxisSignal::TorqueCommand)), Some(0.0));
    assert!(a.status.has(StatusFlags::WATCHDOG));
    let watchdog_event = || loop {
        match events.recv_timeout(Duration::from_secs(10)) {
            Ok(Event::Watchdog { tripped }) => break tripped,
            Ok(_) => continue,
            Err(e) => panic!("no watchdog event: {e}"),
        }
    };
    assert!(watchdog_event(), "the trip is announced");
    c.set_heartbeat(true);
    assert!(!watchdog_event(), "the heartbeat clears it");
    // Wait for a frame without the flag: it is in the recorder's queue by then.
    let cleared = Instant::now() + Duration::from_secs(10);
    while tel
        .recv_deadline(cleared)
        .expect("the WATCHDOG bit never cleared")
        .status
        .has(StatusFlags::WATCHDOG)
    {}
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
    // Telemetry flows: 200 frames of it have arrived.
    let tel = c.telemetry();
    let deadline = Instant::now() + Duration::from_secs(10);
    for _ in 0..200 {
        tel.recv_deadline(deadline).expect("telemetry stopped");
    }
    drop(tel);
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
    // It ran its 500 ms of host time (a generous bound above); the device, pacing 1 kHz in real
    // time, cannot have sent many more frames in it (it catches up at most 100 ms it fell
    // behind), and every one it sent is there (below). How many fewer a loaded machine lets
    // it send is not this test's claim.
    assert!((0.5..5.0).contains(&s.duration_s), "{} s", s.duration_s);
    let n = with.samples.len();
    assert!(
        n > 0 && n as f64 <= s.duration_s * 1e3 + 125.0,
        "{n} frames"
    );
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
    let tel = c.telemetry();
    traverse_speed_step(&c, 0.5);
    // 400 ms of device time at 1 kHz (waiting on the frames, not the clock) …
    let device_ms = |config_id: u8, ms: u64| {
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut first = None;
        loop {
            let s = tel.recv_deadline(deadline).expect("telemetry stopped");
            if s.config_id != config_id {
                continue;
            }
            let t0 = *first.get_or_insert(s.time_us);
            if s.time_us >= t0 + ms * 1000 {
                break;
            }
        }
    };
    let (first_id, _) = c.channel_config();
    device_ms(first_id, 400);
    // … then a second configuration mid-session (export gets the union of columns) for
    // 200 ms of device time at 500 Hz.
    let second = ChannelConfig::new(2, &ids(&["traverse.gyro_rate", "elevation.mode"])).unwrap();
    c.configure_channel(second).unwrap();
    let (second_id, _) = c.channel_config();
    device_ms(second_id, 200);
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
    // At least the 400 device ms at 1 kHz, then the 200 at 500 Hz, every frame of each there.
    for (id, step_us, at_least) in [(first_id, 1000, 400), (second_id, 2000, 100)] {
        let of: Vec<&TelemetrySample> = decoded
            .samples
            .iter()
            .filter(|s| s.config_id == id)
            .collect();
        assert!(of.len() > at_least, "{} frames of layout {id}", of.len());
        assert!(
            of.windows(2)
                .all(|w| w[1].time_us - w[0].time_us == step_us),
            "a frame of layout {id} is missing"
        );
    }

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
    // The seek starts at the first chunk recorded at or after `from` (host time), less the
    // frame that chunk begins inside of: count what the chunks before it complete.
    let chunks: Vec<(u64, &[u8])> = r.chunks().collect();
    let at = r.seek((from * 1e6).round() as u64);
    let mut dec = StreamDecoder::with_layouts(&r.manifest.known_layouts());
    let mut before = 0;
    for (_, b) in &chunks[..at] {
        dec.feed(b, |_| before += 1);
    }
    let head = chunks[at].1;
    let boundary = head.iter().position(|&b| b == 0).unwrap();
    let mut straddling = 0;
    if at > 0 && chunks[at - 1].1.last() != Some(&0) {
        dec.feed(&head[..=boundary], |_| straddling += 1);
    }
    assert_eq!(
        tail.len(),
        decoded.samples.len() - before - straddling,
        "samples from chunk {at} of {} on",
        chunks.len()
    );
    assert!(!tail.is_empty());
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
    // Until 250 frames are recorded (waiting on them, not the clock).
    let deadline = Instant::now() + Duration::from_secs(10);
    while rec.status().stream.telemetry < 250 {
        assert!(Instant::now() < deadline, "{:?}", rec.status());
        std::thread::sleep(Duration::from_millis(5));
    }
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
