//! The suite's device sections, through the host's own [`Client`]: identity (5), the test
//! channel and its budget (6), parameters (7), modes and demands (8), excitations against
//! their schedules (9), loop shaping (10), second-order sections (11), the e-stop (12), the
//! watchdog (13) and, last, that the device still answers a Hello (14). A check whose
//! capability the device lacks is skipped, saying so; motion checks are skipped without
//! `Options::motion`.

use std::time::{Duration, Instant};

use super::{MOTION_SPEED_RAD_S, MOTION_TORQUE_NM, Options, Recorder};
use crate::analysis::{MultisinePlan, SweepPlan};
use crate::link::message::{
    Capabilities, Command, DeviceKind, Event, Mode, MultisineSpec, NackCode, StatusFlags,
    SweepLoop, SweepSpec,
};
use crate::link::{
    Axis, AxisParam, AxisSignal, ChannelConfig, Client, ClientConfig, Hello, LinkError, PARAMS,
    ParamId, ParamKind, Reply, SIGNALS, SignalId, SosWhich, TelemetrySample, Transport,
    WireSections, WireSos, frame_budget,
};

const S_CHANNEL: &str = "protocol.md §1 Line budget, §4 Telemetry";
const S_PARAMS: &str = "protocol.md §6 Parameters";
const S_MODES: &str = "protocol.md §4 Messages";
const S_SWEEP: &str = "protocol.md §4 StartSweep";
const S_MULTI: &str = "protocol.md §4 The multisine";
const S_SHAPING: &str = "protocol.md §4 Loop shaping";
const S_SOS: &str = "protocol.md §4 Second-order sections";
const S_WATCHDOG: &str = "protocol.md §3 Watchdog";
const S_HELLO: &str = "protocol.md §4 ACK values, capabilities";

/// Every device check: id, what is required, where the spec says so.
const CHECKS: &[(&str, &str, &str)] = &[
    (
        "5.1",
        "the Hello names the device: kind, firmware, known capability bits",
        S_HELLO,
    ),
    (
        "5.2",
        "status bit 19 (simulated) agrees with the Hello's device kind",
        S_HELLO,
    ),
    (
        "6.1",
        "a configuration that fits is acknowledged with a new config_id and announced",
        S_CHANNEL,
    ),
    (
        "6.2",
        "telemetry comes every divider ticks with time_us stepping by 1000·divider µs",
        S_CHANNEL,
    ),
    (
        "6.3",
        "a configuration over the line budget is refused OverBudget with the numbers",
        S_CHANNEL,
    ),
    (
        "6.4",
        "a real device refuses the simulator-only signals",
        S_CHANNEL,
    ),
    (
        "7.1",
        "GetAllParams lists every parameter of the table",
        S_PARAMS,
    ),
    ("7.2", "GetParam reads what GetAllParams listed", S_PARAMS),
    (
        "7.3",
        "every parameter refuses values outside its range, NaN and non-integers of integral kinds, naming itself",
        S_PARAMS,
    ),
    (
        "7.4",
        "a value within the table is acknowledged with the value held",
        S_PARAMS,
    ),
    (
        "7.5",
        "inconsistent values are refused Conflict (ORA band, travel limits)",
        S_PARAMS,
    ),
    (
        "7.6",
        "an unknown parameter id is refused UnknownParam",
        S_PARAMS,
    ),
    (
        "8.1",
        "mode Off on both axes is acknowledged and shown in the status",
        S_MODES,
    ),
    (
        "8.2",
        "speed mode follows a small demand, acknowledged with the value applied",
        S_MODES,
    ),
    (
        "9.1",
        "a stepped sine is acknowledged with its duration and plays its schedule sample for sample",
        S_SWEEP,
    ),
    (
        "9.2",
        "a sweep sends SweepProgress per frequency, sets status bit 5, and ends with SweepDone",
        S_SWEEP,
    ),
    (
        "9.3",
        "a second sweep on the busy axis is refused Busy; AbortSweep ends it with SweepDone{aborted}",
        S_SWEEP,
    ),
    (
        "9.4",
        "an invalid sweep plan is refused OutOfRange",
        S_SWEEP,
    ),
    (
        "9.5",
        "a multisine is acknowledged with its duration and plays MultisineSchedule::value_at_sample",
        S_MULTI,
    ),
    (
        "9.6",
        "a multisine announces each period (MultisineProgress) and ends with SweepDone",
        S_MULTI,
    ),
    (
        "9.7",
        "an invalid multisine plan is refused OutOfRange naming the field",
        S_MULTI,
    ),
    (
        "10.1",
        "SetShaping is acknowledged with the shaping applied, and GetShaping reads it",
        S_SHAPING,
    ),
    (
        "10.2",
        "an invalid shaping is refused OutOfRange naming the filter and field",
        S_SHAPING,
    ),
    (
        "11.1",
        "SetControllerSos is acknowledged with the sections in force, equal to those sent",
        S_SOS,
    ),
    ("11.2", "GetSos reads the sections in force", S_SOS),
    (
        "11.3",
        "unstable or ill-formed sections are refused OutOfRange naming section and coefficient",
        S_SOS,
    ),
    (
        "11.4",
        "a realization parameter after an upload: realized anew, or status bit 7 until the next upload",
        S_SOS,
    ),
    (
        "11.5",
        "SetChainSos is acknowledged; GetShaping then answers Conflict (with bit 8)",
        S_SOS,
    ),
    (
        "12.1",
        "EStop engages: event, status bit 17, torque zero, motion commands refused NotAllowed",
        S_MODES,
    ),
    (
        "12.2",
        "EStop releases: event, status bit 17 clear",
        S_MODES,
    ),
    (
        "13.1",
        "the watchdog trips 250 ms (device time) after the host's last frame: torque off, axes off, event",
        S_WATCHDOG,
    ),
    (
        "13.2",
        "the next command clears the watchdog (event), the axes stay off",
        S_WATCHDOG,
    ),
    (
        "14.1",
        "after everything above, the device still answers a Hello",
        S_HELLO,
    ),
];

fn put(rec: &mut Recorder, id: &str, ok: bool, evidence: impl Into<String>) -> bool {
    let (_, title, spec) = CHECKS.iter().find(|c| c.0 == id).expect("a listed check");
    rec.check(id, title, spec, ok, evidence)
}

fn skip(rec: &mut Recorder, id: &str, why: impl Into<String>) {
    let (_, title, spec) = CHECKS.iter().find(|c| c.0 == id).expect("a listed check");
    rec.skip(id, title, spec, why);
}

/// Records every device check as skipped.
pub fn skip_all(rec: &mut Recorder, why: &str) {
    for (id, _, _) in CHECKS {
        skip(rec, id, why);
    }
}

fn nack(r: &Result<Reply, LinkError>) -> Option<(NackCode, String)> {
    match r {
        Err(LinkError::Nack { code, reason }) => Some((*code, reason.clone())),
        _ => None,
    }
}

fn said(r: &Result<Reply, LinkError>) -> String {
    match r {
        Ok(Reply::None) => "ACK".into(),
        Ok(other) => format!("ACK {other:?}"),
        Err(LinkError::Nack { code, reason }) => format!("NACK {code:?} \"{reason}\""),
        Err(e) => e.to_string(),
    }
}

/// Telemetry received for `d`.
fn collect(client: &Client, d: Duration) -> Vec<TelemetrySample> {
    let rx = client.telemetry();
    let end = Instant::now() + d;
    let mut out = Vec::new();
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        match rx.recv_timeout(left) {
            Ok(s) => out.push(s),
            Err(_) => break,
        }
    }
    out
}

fn drain(client: &Client) {
    while client.telemetry().try_recv().is_ok() {}
    while client.events().try_recv().is_ok() {}
}

fn events(client: &Client) -> Vec<Event> {
    client.events().try_iter().collect()
}

/// The device's state every check leaves behind it: a quiet, fast test channel of the
/// signals the checks read.
fn channel(axis: Axis) -> ChannelConfig {
    let ids = [
        SignalId::axis(axis, AxisSignal::SpeedDemand),
        SignalId::axis(axis, AxisSignal::GyroRate),
        SignalId::axis(axis, AxisSignal::TorqueCommand),
        SignalId::axis(axis, AxisSignal::Mode),
    ];
    ChannelConfig::new(1, &ids).expect("four signals fit")
}

/// Connects and runs sections 5–14; returns the device's identity.
pub fn run(transport: Transport, opts: &Options, rec: &mut Recorder) -> Option<super::DeviceId> {
    let client = match Client::connect(
        transport,
        ClientConfig {
            baud: opts.baud,
            ..ClientConfig::default()
        },
    ) {
        Ok(c) => c,
        Err(e) => {
            skip_all(rec, &format!("the host's client could not connect: {e}"));
            return None;
        }
    };
    let hello = client.hello();
    identity(&client, &hello, rec);
    let axis = Axis::Traverse;
    channel_checks(&client, &hello, opts, rec);
    params(&client, rec);
    modes(&client, opts, axis, rec);
    excitations(&client, &hello, opts, axis, rec);
    shaping(&client, &hello, axis, rec);
    sections(&client, &hello, axis, rec);
    estop(&client, &hello, opts, axis, rec);
    watchdog(&client, opts, axis, rec);
    let last = client.call(Command::Hello);
    put(
        rec,
        "14.1",
        matches!(last, Ok(Reply::Hello(_))),
        format!("Hello: {}", said(&last)),
    );
    let _ = client.configure_channel(ChannelConfig::off());
    client.close();
    Some(super::DeviceId::from(&hello))
}

fn identity(client: &Client, hello: &Hello, rec: &mut Recorder) {
    let known = (1u32 << 10) - 1;
    let unknown = hello.capabilities.0 & !known;
    let mut names = Vec::new();
    for (bit, name) in [
        "sweep",
        "fractional",
        "tracking",
        "disturbance",
        "base motion",
        "link faults",
        "simulator signals",
        "multisine",
        "loop shaping",
        "sections",
    ]
    .iter()
    .enumerate()
    {
        if hello.capabilities.0 & (1 << bit) != 0 {
            names.push(format!("{bit} {name}"));
        }
    }
    put(
        rec,
        "5.1",
        !hello.firmware.as_str().is_empty() && unknown == 0,
        format!(
            "{:?} device \"{}\", protocol version {}, capabilities 0x{:08x} ({}){}",
            hello.kind,
            hello.firmware,
            hello.protocol_version,
            hello.capabilities.0,
            names.join(", "),
            if unknown != 0 {
                format!("; unknown bits 0x{unknown:08x}")
            } else {
                String::new()
            }
        ),
    );
    let _ = client;
}

fn channel_checks(client: &Client, hello: &Hello, opts: &Options, rec: &mut Recorder) {
    drain(client);
    let cfg = ChannelConfig::new(
        2,
        &[
            SignalId::axis(Axis::Traverse, AxisSignal::GyroRate),
            SignalId::axis(Axis::Elevation, AxisSignal::GyroRate),
            SignalId::axis(Axis::Traverse, AxisSignal::Mode),
        ],
    )
    .expect("three signals fit");
    let before = client.channel_config().0;
    let r = client.call(Command::ConfigureChannel(cfg));
    let acked = match &r {
        Ok(Reply::Config { config_id, config }) if *config == cfg => Some(*config_id),
        _ => None,
    };
    std::thread::sleep(Duration::from_millis(50));
    let announced = events(client)
        .iter()
        .any(|e| matches!(e, Event::ChannelConfig { config_id, .. } if Some(*config_id) == acked));
    put(
        rec,
        "6.1",
        acked.is_some_and(|id| id != before) && announced,
        format!(
            "ConfigureChannel(divider 2, 3 signals): {}; ChannelConfig event {}",
            said(&r),
            if announced { "received" } else { "missing" }
        ),
    );
    let frames = collect(client, Duration::from_millis(500));
    let frames: Vec<_> = frames
        .into_iter()
        .filter(|s| Some(s.config_id) == acked)
        .collect();
    let steps: Vec<u64> = frames
        .windows(2)
        .map(|w| w[1].time_us.wrapping_sub(w[0].time_us))
        .collect();
    let wrong = steps.iter().filter(|&&d| d != 2000).count();
    let n = frames.len();
    // 500 ms at one frame every 2 ms; the host's clock and the line buffer allow slack.
    put(
        rec,
        "6.2",
        (200..=300).contains(&n) && wrong == 0,
        format!(
            "{n} frames in 500 ms at divider 2 (about 250 expected); {wrong} time steps ≠ 2000 µs{}",
            steps
                .iter()
                .find(|&&d| d != 2000)
                .map_or(String::new(), |d| format!(" (e.g. {d} µs)"))
        ),
    );
    if let Some(s) = frames.last() {
        let sim = s.status.has(StatusFlags::SIMULATED);
        put(
            rec,
            "5.2",
            sim == (hello.kind == DeviceKind::Simulated),
            format!("status 0x{:08x}, Hello kind {:?}", s.status.0, hello.kind),
        );
    } else {
        put(
            rec,
            "5.2",
            false,
            "no telemetry frame to read the status from",
        );
    }
    // 6.3: over the budget at divider 1 — every non-simulator signal.
    let real: Vec<SignalId> = SIGNALS
        .iter()
        .filter(|s| !s.sim_only)
        .map(|s| s.id)
        .collect();
    match ChannelConfig::new(1, &real) {
        Ok(big) if !frame_budget(&big, opts.baud).fits => {
            let r = client.call(Command::ConfigureChannel(big));
            let ok = nack(&r).is_some_and(|(c, reason)| {
                c == NackCode::OverBudget && reason.chars().any(|ch| ch.is_ascii_digit())
            });
            put(
                rec,
                "6.3",
                ok,
                format!("{} signals at divider 1: {}", real.len(), said(&r)),
            );
        }
        _ => skip(rec, "6.3", "the whole catalogue fits this line rate"),
    }
    if hello.kind == DeviceKind::Real {
        let sim_only: Vec<SignalId> = SIGNALS
            .iter()
            .filter(|s| s.sim_only)
            .map(|s| s.id)
            .collect();
        let cfg = ChannelConfig::new(10, &sim_only[..1]).expect("one signal");
        let r = client.call(Command::ConfigureChannel(cfg));
        put(
            rec,
            "6.4",
            nack(&r).is_some_and(|(c, _)| c == NackCode::Unsupported),
            format!("{}: {}", sim_only[0], said(&r)),
        );
    } else {
        skip(rec, "6.4", "a simulated device supplies them");
    }
    let _ = client.configure_channel(ChannelConfig::off());
}

fn params(client: &Client, rec: &mut Recorder) {
    let all = match client.get_all_params() {
        Ok(v) => v,
        Err(e) => {
            put(rec, "7.1", false, format!("GetAllParams: {e}"));
            for id in ["7.2", "7.3", "7.4", "7.5", "7.6"] {
                skip(rec, id, "GetAllParams failed");
            }
            return;
        }
    };
    let missing: Vec<&str> = PARAMS
        .iter()
        .filter(|p| !all.iter().any(|(id, _)| *id == p.id))
        .map(|p| p.name)
        .collect();
    put(
        rec,
        "7.1",
        missing.is_empty(),
        if missing.is_empty() {
            format!("{} of {} parameters", all.len(), PARAMS.len())
        } else {
            format!("missing: {}", missing.join(", "))
        },
    );
    let mut differ = Vec::new();
    for &(id, v) in &all {
        match client.get_param(id) {
            Ok(g) if g == v => {}
            other => differ.push(format!("{id}: {other:?} vs {v}")),
        }
    }
    put(
        rec,
        "7.2",
        differ.is_empty(),
        if differ.is_empty() {
            format!("{} parameters read back equal", all.len())
        } else {
            differ.join("; ")
        },
    );
    // 7.3 / 7.4: every parameter the device has, refused outside, held inside.
    let mut not_refused = Vec::new();
    let mut unnamed = Vec::new();
    let mut not_held = Vec::new();
    let mut tried = 0;
    for p in PARAMS {
        let Some(&(_, current)) = all.iter().find(|(id, _)| *id == p.id) else {
            continue;
        };
        let mut bad = vec![p.min - 1.0, p.max + 1.0, f64::NAN, f64::INFINITY];
        if !matches!(p.kind, ParamKind::Real) {
            bad.push((p.min + 0.5).min(p.max - 0.5));
        }
        for v in bad {
            tried += 1;
            let r = client.call(Command::SetParam { id: p.id, value: v });
            match nack(&r) {
                Some((NackCode::OutOfRange, reason)) => {
                    if !reason.contains(p.name) {
                        unnamed.push(format!("{} = {v}: \"{reason}\"", p.name));
                    }
                }
                _ => not_refused.push(format!("{} = {v}: {}", p.name, said(&r))),
            }
        }
        match client.set_param(p.id, current) {
            Ok(h) if h == current => {}
            other => not_held.push(format!("{} = {current}: {other:?}", p.name)),
        }
    }
    put(
        rec,
        "7.3",
        not_refused.is_empty() && unnamed.is_empty(),
        if not_refused.is_empty() && unnamed.is_empty() {
            format!("{tried} out-of-table values refused OutOfRange, each naming its parameter")
        } else {
            [not_refused, unnamed].concat().join("; ")
        },
    );
    put(
        rec,
        "7.4",
        not_held.is_empty(),
        if not_held.is_empty() {
            format!(
                "{} parameters set to their value and acknowledged with it",
                all.len()
            )
        } else {
            not_held.join("; ")
        },
    );
    // 7.5: Conflict rules, on the traverse axis; restored after.
    let get = |k| {
        let id = ParamId::axis(Axis::Traverse, k);
        all.iter().find(|(i, _)| *i == id).map(|&(_, v)| (id, v))
    };
    let mut conflicts = Vec::new();
    let mut pairs_tried = 0;
    for (lo_k, hi_k) in [
        (AxisParam::OraLowHz, AxisParam::OraHighHz),
        (AxisParam::PositionMin, AxisParam::PositionMax),
    ] {
        let (Some((lo, lo_v)), Some((hi, hi_v))) = (get(lo_k), get(hi_k)) else {
            continue;
        };
        pairs_tried += 1;
        let (lo_i, hi_i) = (
            lo.info().expect("in the table"),
            hi.info().expect("in the table"),
        );
        // Bring the high edge within the low edge's range first (allowed: still above the low
        // edge), then ask for a low edge equal to it: inconsistent, never out of range.
        let h = hi_v.min(lo_i.max).clamp(hi_i.min, hi_i.max);
        let moved = h == hi_v || client.set_param(hi, h).is_ok();
        let r = client.call(Command::SetParam { id: lo, value: h });
        if !moved || !nack(&r).is_some_and(|(c, _)| c == NackCode::Conflict) {
            conflicts.push(format!(
                "{} = {h} with {} = {h}: {}",
                lo_i.name,
                hi_i.name,
                said(&r)
            ));
        }
        let _ = client.set_param(hi, hi_v);
        let _ = client.set_param(lo, lo_v);
    }
    put(
        rec,
        "7.5",
        pairs_tried > 0 && conflicts.is_empty(),
        if conflicts.is_empty() {
            format!("{pairs_tried} inconsistent pairs refused Conflict")
        } else {
            conflicts.join("; ")
        },
    );
    let r = client.call(Command::SetParam {
        id: ParamId(0x0150),
        value: 1.0,
    });
    put(
        rec,
        "7.6",
        nack(&r).is_some_and(|(c, _)| c == NackCode::UnknownParam),
        format!("SetParam 0x0150: {}", said(&r)),
    );
}

fn modes(client: &Client, opts: &Options, axis: Axis, rec: &mut Recorder) {
    let _ = client.configure_channel(channel(axis));
    let mut r = Vec::new();
    for a in Axis::ALL {
        r.push(client.call(Command::SetMode {
            axis: a,
            mode: Mode::Off,
        }));
    }
    drain(client);
    let t = collect(client, Duration::from_millis(60));
    let off = t.last().is_some_and(|s| {
        Axis::ALL
            .iter()
            .all(|&a| !s.status.axis_has(a, StatusFlags::AXIS_ENABLED))
            && s.get(SignalId::axis(axis, AxisSignal::Mode)) == Some(0.0)
    });
    put(
        rec,
        "8.1",
        r.iter().all(|r| r.is_ok()) && off,
        format!(
            "SetMode Off: {}; status shows both axes {}",
            r.iter().map(said).collect::<Vec<_>>().join(", "),
            if off { "off" } else { "not off" }
        ),
    );
    if !opts.motion {
        skip(rec, "8.2", "motion checks left out (--no-motion)");
        return;
    }
    let m = client.call(Command::SetMode {
        axis,
        mode: Mode::Speed,
    });
    let d = client.call(Command::SetDemand {
        axis,
        value: MOTION_SPEED_RAD_S,
    });
    drain(client);
    let t = collect(client, Duration::from_millis(300));
    let demand = t
        .last()
        .and_then(|s| s.get(SignalId::axis(axis, AxisSignal::SpeedDemand)));
    let mode = t
        .last()
        .and_then(|s| s.get(SignalId::axis(axis, AxisSignal::Mode)));
    let _ = client.call(Command::SetDemand { axis, value: 0.0 });
    std::thread::sleep(Duration::from_millis(100));
    let _ = client.call(Command::SetMode {
        axis,
        mode: Mode::Off,
    });
    let applied = matches!(d, Ok(Reply::Value(v)) if (v - MOTION_SPEED_RAD_S).abs() < 1e-12);
    put(
        rec,
        "8.2",
        m.is_ok()
            && applied
            && mode == Some(2.0)
            && demand.is_some_and(|v| (v - MOTION_SPEED_RAD_S).abs() <= 2e-6),
        format!(
            "SetMode Speed: {}; SetDemand {MOTION_SPEED_RAD_S}: {}; after 300 ms the telemetry \
             shows mode {} and speed_demand {}",
            said(&m),
            said(&d),
            mode.map_or("—".into(), |v| v.to_string()),
            demand.map_or("—".into(), |v| format!("{v:.6}"))
        ),
    );
}

/// Telemetry of `axis` while an excitation runs until it ends (SweepDone) or `limit`.
fn record_excitation(
    client: &Client,
    axis: Axis,
    limit: Duration,
) -> (Vec<TelemetrySample>, Vec<Event>) {
    let tel = client.telemetry();
    let ev = client.events();
    let end = Instant::now() + limit;
    let (mut samples, mut events) = (Vec::new(), Vec::new());
    let mut done_at: Option<Instant> = None;
    while Instant::now() < end {
        while let Ok(e) = ev.try_recv() {
            if matches!(e, Event::SweepDone { axis: a, .. } if a == axis) {
                done_at.get_or_insert_with(Instant::now);
            }
            events.push(e);
        }
        if let Ok(s) = tel.recv_timeout(Duration::from_millis(5)) {
            samples.push(s);
        }
        // Frames of the last ticks may follow the event on the line: keep 50 ms more.
        if done_at.is_some_and(|t| t.elapsed() > Duration::from_millis(50)) {
            break;
        }
    }
    (samples, events)
}

/// How the recorded torque follows `value(k)` from the first frame with the axis's status bit
/// 5: (samples compared, worst difference, the first index where it is beyond `tol`).
fn compare_schedule(
    samples: &[TelemetrySample],
    axis: Axis,
    total: u64,
    value: impl Fn(u64) -> f64,
    tol: f64,
) -> (usize, f64, Option<u64>) {
    let sig = SignalId::axis(axis, AxisSignal::TorqueCommand);
    let Some(start) = samples
        .iter()
        .position(|s| s.status.axis_has(axis, StatusFlags::SWEEP_ACTIVE))
    else {
        return (0, f64::INFINITY, Some(0));
    };
    let t0 = samples[start].time_us;
    let (mut n, mut worst, mut first_bad) = (0, 0.0f64, None);
    for s in &samples[start..] {
        let k = (s.time_us - t0) / 1000;
        if k >= total {
            break;
        }
        let Some(got) = s.get(sig) else { continue };
        let d = (got - value(k)).abs();
        n += 1;
        worst = worst.max(d);
        if d > tol && first_bad.is_none() {
            first_bad = Some(k);
        }
    }
    (n, worst, first_bad)
}

fn excitations(client: &Client, hello: &Hello, opts: &Options, axis: Axis, rec: &mut Recorder) {
    let caps = hello.capabilities;
    // Refusals need no motion.
    if caps.has(Capabilities::SWEEP) {
        let bad = SweepSpec {
            axis,
            start_hz: 40.0,
            end_hz: 20.0,
            step_hz: 10.0,
            cycles: 5,
            amplitude: MOTION_TORQUE_NM,
            loop_kind: SweepLoop::OpenTorque,
        };
        let r1 = client.call(Command::StartSweep(bad));
        let r2 = client.call(Command::StartSweep(SweepSpec {
            cycles: 0,
            start_hz: 20.0,
            end_hz: 40.0,
            ..bad
        }));
        put(
            rec,
            "9.4",
            [&r1, &r2]
                .iter()
                .all(|r| nack(r).is_some_and(|(c, _)| c == NackCode::OutOfRange)),
            format!("end below start: {}; cycles 0: {}", said(&r1), said(&r2)),
        );
    } else {
        for id in ["9.1", "9.2", "9.3", "9.4"] {
            skip(rec, id, "no sweep (capability bit 0)");
        }
    }
    if caps.has(Capabilities::MULTISINE) {
        let bad = MultisineSpec {
            axis,
            start_hz: 10.0,
            end_hz: 50.0,
            step_hz: 0.3,
            amplitude: MOTION_TORQUE_NM,
            periods: 2,
            transient_periods: 1,
            loop_kind: SweepLoop::OpenTorque,
        };
        let r = client.call(Command::StartMultisine(bad));
        put(
            rec,
            "9.7",
            nack(&r)
                .is_some_and(|(c, reason)| c == NackCode::OutOfRange && reason.contains("step_hz")),
            format!("step 0.3 Hz (not a whole number of samples): {}", said(&r)),
        );
    } else {
        for id in ["9.5", "9.6", "9.7"] {
            skip(rec, id, "no multisine (capability bit 7)");
        }
    }
    if !opts.motion {
        for id in ["9.1", "9.2", "9.3", "9.5", "9.6"] {
            if rec.checks.iter().all(|c| c.id != id) {
                skip(rec, id, "motion checks left out (--no-motion)");
            }
        }
        return;
    }
    let _ = client.configure_channel(channel(axis));
    // Torque LSB on the channel is 1 mNm: half of it plus the device's own rounding.
    let tol = 0.6e-3;
    if caps.has(Capabilities::SWEEP) {
        let plan = SweepPlan {
            start_hz: 20.0,
            end_hz: 40.0,
            step_hz: 10.0,
            cycles: 5,
            amplitude: MOTION_TORQUE_NM,
            settle_cycles: 1,
        };
        let schedule = plan.schedule(crate::sim::axis::TS).expect("a valid plan");
        let spec = SweepSpec {
            axis,
            start_hz: plan.start_hz,
            end_hz: plan.end_hz,
            step_hz: plan.step_hz,
            cycles: plan.cycles as u16,
            amplitude: plan.amplitude,
            loop_kind: SweepLoop::OpenTorque,
        };
        drain(client);
        let r = client.call(Command::StartSweep(spec));
        let (samples, evs) = record_excitation(client, axis, Duration::from_secs(3));
        let want_d = schedule.duration_s();
        let dur_ok = matches!(r, Ok(Reply::Value(d)) if (d - want_d).abs() < 1e-9);
        let (n, worst, bad) = compare_schedule(
            &samples,
            axis,
            schedule.total_samples(),
            |k| schedule.value_at_sample(k).map_or(0.0, |v| v.1),
            tol,
        );
        put(
            rec,
            "9.1",
            dur_ok && n as u64 + 5 >= schedule.total_samples() && bad.is_none(),
            format!(
                "StartSweep 20–40 Hz step 10, 5 cycles, {MOTION_TORQUE_NM} Nm: {} (host: {want_d} s); \
                 {n} of {} samples compared, worst |torque − schedule| {:.2e} Nm{}",
                said(&r),
                schedule.total_samples(),
                worst,
                bad.map_or(String::new(), |k| format!(
                    ", first beyond {tol:.1e} at sample {k}"
                ))
            ),
        );
        let progress: Vec<u16> = evs
            .iter()
            .filter_map(|e| match e {
                Event::SweepProgress { axis: a, index, .. } if *a == axis => Some(*index),
                _ => None,
            })
            .collect();
        let done = evs
            .iter()
            .any(|e| matches!(e, Event::SweepDone { axis: a, completed: true } if *a == axis));
        let active = samples
            .iter()
            .any(|s| s.status.axis_has(axis, StatusFlags::SWEEP_ACTIVE));
        let cleared = samples
            .last()
            .is_some_and(|s| !s.status.axis_has(axis, StatusFlags::SWEEP_ACTIVE));
        // Repeats while a step dwells are allowed; the indexes never go back.
        let mut distinct = progress.clone();
        distinct.dedup();
        let ordered = progress.windows(2).all(|w| w[0] <= w[1]);
        put(
            rec,
            "9.2",
            distinct == [0, 1, 2] && ordered && done && active && cleared,
            format!(
                "SweepProgress indexes {progress:?} (want 0, 1, 2 in order); SweepDone{{completed}} {}; \
                 status bit 5 {} while it ran and {} after",
                if done { "received" } else { "missing" },
                if active { "set" } else { "never set" },
                if cleared { "clear" } else { "still set" }
            ),
        );
        // 9.3: Busy, then aborted.
        let long = SweepSpec {
            start_hz: 20.0,
            end_hz: 40.0,
            cycles: 50,
            ..spec
        };
        drain(client);
        let a = client.call(Command::StartSweep(long));
        let b = client.call(Command::StartSweep(long));
        let c = client.call(Command::AbortSweep { axis });
        std::thread::sleep(Duration::from_millis(50));
        let aborted = events(client)
            .iter()
            .any(|e| matches!(e, Event::SweepDone { axis: x, completed: false } if *x == axis));
        put(
            rec,
            "9.3",
            a.is_ok() && nack(&b).is_some_and(|(k, _)| k == NackCode::Busy) && c.is_ok() && aborted,
            format!(
                "first: {}; second: {}; AbortSweep: {}; SweepDone{{aborted}} {}",
                said(&a),
                said(&b),
                said(&c),
                if aborted { "received" } else { "missing" }
            ),
        );
        let _ = client.call(Command::SetMode {
            axis,
            mode: Mode::Off,
        });
    }
    if caps.has(Capabilities::MULTISINE) {
        let plan = MultisinePlan {
            start_hz: 10.0,
            end_hz: 50.0,
            step_hz: 5.0,
            amplitude: MOTION_TORQUE_NM,
            periods: 2,
            transient_periods: 1,
        };
        let schedule = plan.schedule(crate::sim::axis::TS).expect("a valid plan");
        let spec = MultisineSpec::new(axis, &plan, SweepLoop::OpenTorque).expect("a valid plan");
        drain(client);
        let r = client.call(Command::StartMultisine(spec));
        let (samples, evs) = record_excitation(client, axis, Duration::from_secs(3));
        let want_d = schedule.duration_s();
        let dur_ok = matches!(r, Ok(Reply::Value(d)) if (d - want_d).abs() < 1e-9);
        let (n, worst, bad) = compare_schedule(
            &samples,
            axis,
            schedule.total_samples(),
            |k| schedule.value_at_sample(k).unwrap_or(0.0),
            tol,
        );
        put(
            rec,
            "9.5",
            dur_ok && n as u64 + 5 >= schedule.total_samples() && bad.is_none(),
            format!(
                "StartMultisine 10–50 Hz step 5, 2 + 1 periods, {MOTION_TORQUE_NM} Nm peak: {} \
                 (host: {want_d} s); {n} of {} samples compared, worst |torque − schedule| {:.2e} Nm{}",
                said(&r),
                schedule.total_samples(),
                worst,
                bad.map_or(String::new(), |k| format!(
                    ", first beyond {tol:.1e} at sample {k}"
                ))
            ),
        );
        let periods: Vec<u16> = evs
            .iter()
            .filter_map(|e| match e {
                Event::MultisineProgress {
                    axis: a, period, ..
                } if *a == axis => Some(*period),
                _ => None,
            })
            .collect();
        let done = evs
            .iter()
            .any(|e| matches!(e, Event::SweepDone { axis: a, completed: true } if *a == axis));
        put(
            rec,
            "9.6",
            periods == [0, 1, 2] && done,
            format!(
                "MultisineProgress periods {periods:?} (want [0, 1, 2]); SweepDone {}",
                if done { "received" } else { "missing" }
            ),
        );
        let _ = client.call(Command::SetMode {
            axis,
            mode: Mode::Off,
        });
    }
}

fn shaping(client: &Client, hello: &Hello, axis: Axis, rec: &mut Recorder) {
    use crate::shaping::{FilterSpec, Shaping};
    if !hello.capabilities.has(Capabilities::SHAPING) || hello.protocol_version < 2 {
        skip(
            rec,
            "10.1",
            "no loop shaping (capability bit 8, protocol version 2)",
        );
        skip(
            rec,
            "10.2",
            "no loop shaping (capability bit 8, protocol version 2)",
        );
        return;
    }
    let s = Shaping {
        filters: vec![
            FilterSpec::notch(45.0, 10.0, -20.0).expect("a valid notch"),
            FilterSpec::LowPass1 { f_hz: 300.0 },
        ],
        observer: None,
    };
    let set = client.set_shaping(axis, &s);
    let got = client.get_shaping(axis);
    put(
        rec,
        "10.1",
        set.as_ref().is_ok_and(|a| *a == s) && got.as_ref().is_ok_and(|g| *g == s),
        format!("SetShaping notch 45 Hz + low-pass 300 Hz: {set:?}; GetShaping: {got:?}"),
    );
    let bad = crate::link::WireShaping::from_shaping(&Shaping {
        filters: vec![FilterSpec::LowPass1 { f_hz: 600.0 }],
        observer: None,
    })
    .expect("one filter");
    let r = client.call(Command::SetShaping { axis, shaping: bad });
    put(
        rec,
        "10.2",
        nack(&r)
            .is_some_and(|(c, reason)| c == NackCode::OutOfRange && reason.contains("filter 1")),
        format!("a low-pass at 600 Hz (above Nyquist): {}", said(&r)),
    );
    let _ = client.set_shaping(axis, &Shaping::none());
}

/// Whether two cascades are equal within a single-precision unit's rounding.
fn same_rows(a: &WireSections, b: &WireSections) -> bool {
    a.len() == b.len()
        && a.rows().iter().zip(b.rows()).all(|(x, y)| {
            x.iter()
                .zip(y)
                .all(|(p, q)| (p - q).abs() <= 1e-6 * p.abs().max(q.abs()).max(1e-30))
        })
}

fn same_sos(a: &WireSos, b: &WireSos) -> bool {
    match (a, b) {
        (
            WireSos::Controller {
                integral: i1,
                derivative: d1,
            },
            WireSos::Controller {
                integral: i2,
                derivative: d2,
            },
        ) => same_rows(i1, i2) && same_rows(d1, d2),
        (WireSos::Chain(x), WireSos::Chain(y)) => same_rows(x, y),
        _ => false,
    }
}

/// The device's controller as parameters (tuning form), from what it holds.
fn device_controller(client: &Client, axis: Axis) -> Option<crate::control::FopidParams> {
    let all = client.get_all_params().ok()?;
    crate::link::controller::controller_from_params(axis, |id| {
        all.iter().find(|(i, _)| *i == id).map(|&(_, v)| v)
    })
    .ok()
}

fn sections(client: &Client, hello: &Hello, axis: Axis, rec: &mut Recorder) {
    if !hello.capabilities.has(Capabilities::SOS) {
        for id in ["11.1", "11.2", "11.3", "11.4", "11.5"] {
            skip(rec, id, "takes no sections (capability bit 9)");
        }
        return;
    }
    let Some(params) = device_controller(client, axis) else {
        put(
            rec,
            "11.1",
            false,
            "the device's controller parameters do not form a valid controller",
        );
        for id in ["11.2", "11.3", "11.4", "11.5"] {
            skip(rec, id, "no valid controller to realize");
        }
        return;
    };
    let cmd = Client::controller_sos_command(axis, &params);
    let (sent, r) = match cmd {
        Ok(
            c @ Command::SetControllerSos {
                integral,
                derivative,
                ..
            },
        ) => (
            Some(WireSos::Controller {
                integral,
                derivative,
            }),
            client.call(c),
        ),
        Ok(_) => unreachable!("controller_sos_command builds SetControllerSos"),
        Err(e) => (None, Err(e)),
    };
    let acked = match &r {
        Ok(Reply::Sos { axis: a, sos }) if *a == axis => Some(*sos),
        _ => None,
    };
    let equal = matches!((&sent, &acked), (Some(s), Some(a)) if same_sos(s, a));
    let n = |s: &Option<WireSos>| match s {
        Some(WireSos::Controller {
            integral,
            derivative,
        }) => format!("{} + {} sections", integral.len(), derivative.len()),
        _ => "—".into(),
    };
    put(
        rec,
        "11.1",
        equal,
        format!(
            "the realization of the device's own parameters ({}): {}",
            n(&sent),
            if equal {
                "acknowledged equal".to_string()
            } else {
                said(&r)
            }
        ),
    );
    let got = client.get_sos(axis, SosWhich::Controller);
    put(
        rec,
        "11.2",
        matches!((&got, &acked), (Ok(g), Some(a)) if same_sos(g, a)),
        format!(
            "GetSos: {}",
            got.as_ref()
                .map_or_else(|e| e.to_string(), |g| n(&Some(*g)))
        ),
    );
    // 11.3: refusals.
    let unstable = WireSections::from_rows(&[[1.0, 0.0, 0.0, 0.0, 1.2]]).expect("one row");
    let two_integrators = WireSections::from_rows(&[
        [0.0005, 0.0005, 0.0, -1.0, 0.0],
        [0.0005, 0.0005, 0.0, -1.0, 0.0],
    ])
    .expect("two rows");
    let nan = WireSections::from_rows(&[[f64::NAN, 0.0, 0.0, 0.5, 0.0]]).expect("one row");
    let cases = [
        (
            "an unstable chain section (a2 = 1.2)",
            Command::SetChainSos {
                axis,
                sections: unstable,
            },
            "chain section 1",
        ),
        (
            "two integrators",
            Command::SetControllerSos {
                axis,
                integral: two_integrators,
                derivative: WireSections::empty(),
            },
            "integral section 2",
        ),
        (
            "a NaN coefficient",
            Command::SetControllerSos {
                axis,
                integral: nan,
                derivative: WireSections::empty(),
            },
            "integral section 1",
        ),
        (
            "no integral section",
            Command::SetControllerSos {
                axis,
                integral: WireSections::empty(),
                derivative: WireSections::empty(),
            },
            "integral",
        ),
    ];
    let mut bad = Vec::new();
    let mut seen = Vec::new();
    for (what, c, name) in cases {
        let r = client.call(c);
        let ok =
            nack(&r).is_some_and(|(k, reason)| k == NackCode::OutOfRange && reason.contains(name));
        if !ok {
            bad.push(format!("{what}: {}", said(&r)));
        }
        seen.push(format!("{what}: {}", said(&r)));
    }
    put(
        rec,
        "11.3",
        bad.is_empty(),
        if bad.is_empty() {
            seen.join("; ")
        } else {
            bad.join("; ")
        },
    );
    // 11.4: change a realization parameter a little — λ where the structure lets it be free,
    // else the approximation order — and the device realizes it itself or flags its sections
    // stale until the next upload.
    let (what, id, old, new, want) = if params.structure.free_lambda() {
        let old = params.lambda;
        let new = if old > -0.95 { old - 0.02 } else { old + 0.02 };
        let want = crate::control::FopidParams {
            lambda: new,
            ..params.clone()
        };
        ("λ", AxisParam::Lambda, old, new, want)
    } else {
        let old = params.integral.order as f64;
        let new = if old < 20.0 { old + 1.0 } else { old - 1.0 };
        let mut want = params.clone();
        want.integral.order = new as usize;
        want.derivative.order = new as usize;
        (
            "approximation_order",
            AxisParam::ApproximationOrder,
            old,
            new,
            want,
        )
    };
    let param_id = ParamId::axis(axis, id);
    let _ = client.configure_channel(channel(axis));
    let set = client.set_param(param_id, new);
    drain(client);
    let stale_now = collect(client, Duration::from_millis(40))
        .last()
        .is_some_and(|s| s.status.axis_has(axis, StatusFlags::SECTIONS_STALE));
    let realized_anew = match (
        Client::controller_sos_command(axis, &want),
        client.get_sos(axis, SosWhich::Controller),
    ) {
        (
            Ok(Command::SetControllerSos {
                integral,
                derivative,
                ..
            }),
            Ok(got),
        ) => same_sos(
            &WireSos::Controller {
                integral,
                derivative,
            },
            &got,
        ),
        _ => false,
    };
    let reupload = client.set_controller_sos(axis, &want);
    drain(client);
    let stale_after = collect(client, Duration::from_millis(40))
        .last()
        .is_some_and(|s| s.status.axis_has(axis, StatusFlags::SECTIONS_STALE));
    let _ = client.set_param(param_id, old);
    let _ = client.set_controller_sos(axis, &params);
    put(
        rec,
        "11.4",
        set.is_ok() && (realized_anew || stale_now) && reupload.is_ok() && !stale_after,
        format!(
            "{what} {old} → {new}: {}; then {}; after a new upload status bit 7 is {}",
            set.as_ref()
                .map_or_else(|e| e.to_string(), |v| format!("held {v}")),
            if realized_anew {
                "the device runs its own realization of the new parameters"
            } else if stale_now {
                "status bit 7 (sections stale) set"
            } else {
                "neither realized anew nor flagged stale"
            },
            if stale_after { "still set" } else { "clear" }
        ),
    );
    // 11.5: the chain as sections.
    let chain = Client::chain_sos_command(
        axis,
        &[crate::shaping::FilterSpec::LowPass1 { f_hz: 300.0 }],
    );
    let r = match chain {
        Ok(c) => client.call(c),
        Err(e) => Err(e),
    };
    let chain_ok = matches!(&r, Ok(Reply::Sos { sos: WireSos::Chain(s), .. }) if s.len() == 1);
    let conflict = if hello.capabilities.has(Capabilities::SHAPING) {
        let g = client.call(Command::GetShaping { axis });
        Some((
            nack(&g).is_some_and(|(c, _)| c == NackCode::Conflict),
            said(&g),
        ))
    } else {
        None
    };
    let _ = client.call(Command::SetChainSos {
        axis,
        sections: WireSections::empty(),
    });
    if hello.capabilities.has(Capabilities::SHAPING) {
        let _ = client.set_shaping(axis, &crate::shaping::Shaping::none());
    }
    put(
        rec,
        "11.5",
        chain_ok && conflict.as_ref().is_none_or(|c| c.0),
        format!(
            "SetChainSos low-pass 300 Hz: {}; GetShaping then: {}",
            said(&r),
            conflict.map_or("not tried (no bit 8)".to_string(), |c| c.1)
        ),
    );
}

fn estop(client: &Client, hello: &Hello, opts: &Options, axis: Axis, rec: &mut Recorder) {
    let _ = client.configure_channel(channel(axis));
    drain(client);
    let e = client.call(Command::EStop { engage: true });
    std::thread::sleep(Duration::from_millis(30));
    let evs = events(client);
    let t = collect(client, Duration::from_millis(40));
    let bit = t.last().is_some_and(|s| s.status.has(StatusFlags::ESTOP));
    let torque = t
        .last()
        .and_then(|s| s.get(SignalId::axis(axis, AxisSignal::TorqueCommand)));
    let mode = client.call(Command::SetMode {
        axis,
        mode: Mode::Speed,
    });
    let sweep = if hello.capabilities.has(Capabilities::SWEEP) && opts.motion {
        Some(client.call(Command::StartSweep(SweepSpec {
            axis,
            start_hz: 20.0,
            end_hz: 40.0,
            step_hz: 10.0,
            cycles: 5,
            amplitude: MOTION_TORQUE_NM,
            loop_kind: SweepLoop::OpenTorque,
        })))
    } else {
        None
    };
    let event = evs
        .iter()
        .any(|e| matches!(e, Event::EStop { engaged: true }));
    let refused = nack(&mode).is_some_and(|(c, _)| c == NackCode::NotAllowed)
        && sweep
            .as_ref()
            .is_none_or(|s| nack(s).is_some_and(|(c, _)| c == NackCode::NotAllowed));
    put(
        rec,
        "12.1",
        e.is_ok() && event && bit && torque == Some(0.0) && refused,
        format!(
            "EStop: {}; event {}; status bit 17 {}; torque {}; SetMode Speed: {}; StartSweep: {}",
            said(&e),
            if event { "received" } else { "missing" },
            if bit { "set" } else { "clear" },
            torque.map_or("—".into(), |v| format!("{v} Nm")),
            said(&mode),
            sweep.as_ref().map_or("not tried".into(), said)
        ),
    );
    let r = client.call(Command::EStop { engage: false });
    std::thread::sleep(Duration::from_millis(30));
    let evs = events(client);
    drain(client);
    let t = collect(client, Duration::from_millis(40));
    let clear = t.last().is_some_and(|s| !s.status.has(StatusFlags::ESTOP));
    let event = evs
        .iter()
        .any(|e| matches!(e, Event::EStop { engaged: false }));
    put(
        rec,
        "12.2",
        r.is_ok() && event && clear,
        format!(
            "release: {}; event {}; status bit 17 {}",
            said(&r),
            if event { "received" } else { "missing" },
            if clear { "clear" } else { "still set" }
        ),
    );
}

fn watchdog(client: &Client, opts: &Options, axis: Axis, rec: &mut Recorder) {
    let _ = client.configure_channel(channel(axis));
    // Under speed with a zero demand (no motion), or simply off.
    let speed = opts.motion
        && client
            .call(Command::SetMode {
                axis,
                mode: Mode::Speed,
            })
            .is_ok();
    drain(client);
    client.set_heartbeat(false);
    // The last frame the host sends: the device must trip 250 ms of its time after it.
    let last = client.call(Command::Heartbeat);
    let acked_at = Instant::now();
    let tel = client.telemetry();
    let ev = client.events();
    let mut first_after: Option<u64> = None;
    let mut trip: Option<TelemetrySample> = None;
    let mut tripped_event = false;
    while acked_at.elapsed() < Duration::from_millis(800) {
        if let Ok(s) = tel.recv_timeout(Duration::from_millis(5)) {
            // The first frame after the ACK shows the command applied (one queued before it
            // would read a tick or two early: within the slack below).
            if first_after.is_none() {
                first_after = Some(s.time_us);
            }
            if s.status.has(StatusFlags::WATCHDOG) && trip.is_none() {
                trip = Some(s);
            }
        }
        while let Ok(e) = ev.try_recv() {
            if matches!(e, Event::Watchdog { tripped: true }) {
                tripped_event = true;
            }
        }
        if trip.is_some() && tripped_event {
            break;
        }
    }
    let after_ms = match (first_after, &trip) {
        (Some(a), Some(t)) => Some((t.time_us as f64 - a as f64) / 1000.0),
        _ => None,
    };
    let off = trip.as_ref().is_some_and(|s| {
        s.get(SignalId::axis(axis, AxisSignal::TorqueCommand)) == Some(0.0)
            && s.get(SignalId::axis(axis, AxisSignal::Mode)) == Some(0.0)
    });
    // Three frames of slack each side: the host cannot see where between two frames the
    // device handled its last command.
    let timely = after_ms.is_some_and(|ms| (247.0..=253.0).contains(&ms));
    put(
        rec,
        "13.1",
        last.is_ok() && timely && off && tripped_event,
        format!(
            "{}; the first frame with status bit 16 came {} after the first frame that followed \
             the host's last command (device time); it shows {}; Watchdog{{tripped}} event {}",
            if speed {
                "speed mode, demand 0"
            } else {
                "axes off"
            },
            after_ms.map_or("never".into(), |ms| format!("{ms:.0} ms")),
            if off {
                "torque 0 and mode off"
            } else {
                "the axis not off"
            },
            if tripped_event { "received" } else { "missing" }
        ),
    );
    client.set_heartbeat(true);
    let r = client.call(Command::Heartbeat);
    std::thread::sleep(Duration::from_millis(40));
    let cleared = events(client)
        .iter()
        .any(|e| matches!(e, Event::Watchdog { tripped: false }));
    drain(client);
    let t = collect(client, Duration::from_millis(40));
    let still_off = t.last().is_some_and(|s| {
        !s.status.has(StatusFlags::WATCHDOG)
            && s.get(SignalId::axis(axis, AxisSignal::Mode)) == Some(0.0)
    });
    put(
        rec,
        "13.2",
        r.is_ok() && cleared && still_off,
        format!(
            "Heartbeat: {}; Watchdog{{cleared}} event {}; then status bit 16 clear and the axis \
             off: {}",
            said(&r),
            if cleared { "received" } else { "missing" },
            still_off
        ),
    );
}
