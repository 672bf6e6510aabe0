//! The suite's first sections, on the raw line: the line check in a person's words (1), the
//! framing (2), versions (3) and command decoding, retries and de-duplication (4). Everything
//! here is sent byte for byte, so a device is also tried with what no client sends.

use std::time::{Duration, Instant};

use super::Recorder;
use super::raw::{Answer, RawLink};
use crate::link::message::{AckValue, Capabilities, Event, NackCode, kind};

const WAIT: Duration = Duration::from_millis(400);
const SILENT: Duration = Duration::from_millis(300);

const S_FRAMING: &str = "protocol.md §2 Framing";
const S_VERSIONS: &str = "protocol.md §2 Versions";
const S_COMMANDS: &str = "protocol.md §3 Commands and acknowledgement";
const S_SESSION: &str = "protocol.md §7 Session";

/// The capabilities of the device's `Hello`, once answered.
fn hello_of(a: &Answer) -> Option<(u8, Capabilities)> {
    a.ack_value(|v| match v {
        AckValue::Hello(h) => Some((h.protocol_version, h.capabilities)),
        _ => None,
    })
}

fn config_id_of(a: &Answer) -> Option<u8> {
    a.ack_value(|v| match v {
        AckValue::Config { config_id, .. } => Some(*config_id),
        _ => None,
    })
}

fn code_name(code: u8) -> &'static str {
    match code {
        1 => "UnknownCommand",
        2 => "Malformed",
        3 => "UnknownParam",
        4 => "OutOfRange",
        5 => "NotAllowed",
        6 => "Unsupported",
        7 => "Busy",
        8 => "OverBudget",
        9 => "Conflict",
        _ => "Internal",
    }
}

/// What an answer was, for evidence.
fn describe(a: &Option<Answer>) -> String {
    match a {
        None => "no answer".into(),
        Some(Answer::Ack(_)) => "ACK".into(),
        Some(Answer::Nack(_, n)) => {
            format!("NACK {} \"{}\"", code_name(n.code as u8), n.reason.as_str())
        }
    }
}

/// Runs sections 1–4; false when the line check failed (nothing else can run).
pub fn run(raw: &mut RawLink, rec: &mut Recorder) -> bool {
    let Some((version, caps)) = line_check(raw, rec) else {
        return false;
    };
    framing(raw, rec);
    versions(raw, rec);
    // Commands go in the device's version (a version-1 device drops version-2 frames).
    commands(raw, rec, version.clamp(1, 2), caps);
    // What the decoder saw over all of it: the device's own frames must be clean.
    let st = raw.stats();
    rec.check(
        "2.1",
        "every frame the device sends is valid COBS with a matching CRC-32",
        S_FRAMING,
        st.crc_errors == 0 && st.framing_errors == 0 && st.version_errors == 0,
        format!(
            "{} frames, {} CRC errors, {} framing errors, {} of another version, {} bytes",
            st.frames, st.crc_errors, st.framing_errors, st.version_errors, st.bytes
        ),
    );
    rec.check(
        "2.2",
        "sequence numbers count up by one per frame sent (no gap, no reset)",
        S_FRAMING,
        st.lost_frames == 0 && st.seq_resets == 0,
        format!(
            "{} frames lost by sequence gaps, {} resets",
            st.lost_frames, st.seq_resets
        ),
    );
    true
}

/// 1.1: a Hello answered at all, or what is wrong in a person's words.
fn line_check(raw: &mut RawLink, rec: &mut Recorder) -> Option<(u8, Capabilities)> {
    let title = "the line carries frames: a Hello is answered";
    let start = Instant::now();
    for _ in 0..3 {
        let (_, a) = raw.call(1, kind::HELLO, &[], Duration::from_millis(500));
        if let Some(a) = a
            && let Some((version, caps)) = hello_of(&a)
        {
            let st = raw.stats();
            rec.check(
                "1.1",
                title,
                S_SESSION,
                true,
                format!(
                    "Hello answered in {:.0} ms (protocol version {version}, capabilities \
                     0x{:08x}); {} bytes, {} frames, {} CRC errors so far",
                    start.elapsed().as_secs_f64() * 1e3,
                    caps.0,
                    raw.bytes,
                    st.frames,
                    st.crc_errors
                ),
            );
            return Some((version, caps));
        }
    }
    let st = raw.stats();
    let why = if raw.bytes == 0 {
        "nothing received in 1.5 s: check the port name, that the unit is powered and its \
         firmware running, the cable, and that TX and RX are crossed (host TX to unit RX)"
            .to_string()
    } else if st.frames == 0 && st.crc_errors == 0 {
        format!(
            "{} bytes received but no frame: the baud rate or the parity differs (this host \
             sends 8N1 at the rate of --baud), or the unit does not speak this protocol",
            raw.bytes
        )
    } else if st.crc_errors > 0 {
        format!(
            "{} of {} frames failed their CRC: noise on the line — check the ground between \
             host and unit, the shield and the RS422 termination",
            st.crc_errors,
            st.crc_errors + st.frames
        )
    } else {
        format!(
            "{} frames received but none answers the Hello: the unit's firmware does not \
             implement Hello (type 0x01) as docs/protocol.md §4 says",
            st.frames
        )
    };
    rec.check("1.1", title, S_SESSION, false, why);
    None
}

/// Section 2: framing, CRC, resynchronization.
fn framing(raw: &mut RawLink, rec: &mut Recorder) {
    // 2.3: a Hello whose CRC is wrong is dropped (never answered); the next one is.
    let id = raw.id();
    let from = raw.frames.len();
    let mut payload = id.to_le_bytes().to_vec();
    payload.truncate(4);
    let bad = raw.encode(1, kind::HELLO, &payload, true);
    raw.send_bytes(&bad);
    let spoiled = raw.answer(id, from, SILENT);
    let (_, good) = raw.call(1, kind::HELLO, &[], WAIT);
    rec.check(
        "2.3",
        "a frame with a wrong CRC is dropped; the next frame is served",
        S_FRAMING,
        spoiled.is_none() && good.is_some(),
        format!(
            "spoiled Hello: {}; next Hello: {}",
            describe(&spoiled),
            describe(&good)
        ),
    );

    // 2.4: garbage without and with zeros, then a frame: served at once.
    let mut noise: Vec<u8> = (0..300u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 11) as u8 | 1)
        .collect();
    noise.push(0);
    raw.send_bytes(&noise);
    let (_, after_noise) = raw.call(1, kind::HELLO, &[], WAIT);
    let mixed: Vec<u8> = (0..300u32)
        .map(|i| (i.wrapping_mul(40_503) >> 3) as u8)
        .collect();
    raw.send_bytes(&mixed);
    raw.send_bytes(&[0]);
    let (_, after_mixed) = raw.call(1, kind::HELLO, &[], WAIT);
    rec.check(
        "2.4",
        "after garbage the device is back in sync at the next 0x00",
        S_FRAMING,
        after_noise.is_some() && after_mixed.is_some(),
        format!(
            "Hello after 300 non-zero bytes: {}; after 300 bytes with zeros: {}",
            describe(&after_noise),
            describe(&after_mixed)
        ),
    );

    // 2.5: idle fill.
    raw.send_bytes(&[0, 0, 0, 0]);
    let (_, after_idle) = raw.call(1, kind::HELLO, &[], WAIT);
    rec.check(
        "2.5",
        "consecutive 0x00 bytes are idle fill",
        S_FRAMING,
        after_idle.is_some(),
        format!("Hello after four 0x00: {}", describe(&after_idle)),
    );

    // 2.6: a block longer than any frame is dropped, the next frame served.
    let mut long = vec![0x55u8; 1200];
    long.push(0);
    raw.send_bytes(&long);
    let (_, after_long) = raw.call(1, kind::HELLO, &[], WAIT);
    rec.check(
        "2.6",
        "a block longer than 1024 body bytes is a framing error; the next frame is served",
        S_FRAMING,
        after_long.is_some(),
        format!("Hello after a 1200-byte block: {}", describe(&after_long)),
    );
}

/// Section 3: versions.
fn versions(raw: &mut RawLink, rec: &mut Recorder) {
    let from = raw.frames.len();
    let (_, a1) = raw.call(1, kind::HELLO, &[], WAIT);
    let v = a1.as_ref().and_then(hello_of).map(|(v, _)| v);
    rec.check(
        "3.1",
        "the Hello says protocol version 1 or 2 (this host speaks both)",
        S_VERSIONS,
        matches!(v, Some(1 | 2)),
        match v {
            Some(2) => "protocol version 2".to_string(),
            Some(1) => "protocol version 1 (no loop shaping; everything else works)".into(),
            Some(n) => format!("protocol version {n}: this host speaks 1 and 2"),
            None => format!("Hello: {}", describe(&a1)),
        },
    );
    let in_v1 = a1.as_ref().map(|a| a.raw().version);
    // The ChannelConfig event follows the Hello's ACK (§7 step 1).
    raw.pump(Duration::from_millis(50));
    let config_event = raw
        .events_since(from)
        .iter()
        .any(|e| matches!(e, Event::ChannelConfig { .. }));
    rec.check(
        "3.4",
        "the Hello's ACK is followed by the ChannelConfig event in force",
        S_SESSION,
        config_event,
        if config_event {
            "ChannelConfig event received after the Hello".to_string()
        } else {
            "no ChannelConfig event within 50 ms of the Hello's ACK".into()
        },
    );
    let (_, a2) = if v == Some(2) {
        raw.call(2, kind::HELLO, &[], WAIT)
    } else {
        (0, None)
    };
    let in_v2 = a2.as_ref().map(|a| a.raw().version);
    let ok = in_v1 == Some(1) && (v != Some(2) || in_v2 == Some(2));
    rec.check(
        "3.2",
        "the device answers in the version of the host's frame",
        S_VERSIONS,
        ok,
        format!(
            "Hello in a version-1 frame answered in version {}; in a version-2 frame: {}",
            in_v1.map_or("—".to_string(), |v| v.to_string()),
            in_v2.map_or("not tried (a version-1 device)".to_string(), |v| format!(
                "version {v}"
            ))
        ),
    );
    let (_, a3) = raw.call(3, kind::HELLO, &[], SILENT);
    let (_, after) = raw.call(1, kind::HELLO, &[], WAIT);
    rec.check(
        "3.3",
        "a frame of an unknown version (3) is dropped; the next frame is served",
        S_VERSIONS,
        a3.is_none() && after.is_some(),
        format!(
            "version-3 Hello: {}; next Hello: {}",
            describe(&a3),
            describe(&after)
        ),
    );
}

/// Section 4: command decoding, field checks, retries.
fn commands(raw: &mut RawLink, rec: &mut Recorder, version: u8, caps: Capabilities) {
    let (id, a) = raw.call(version, 0x7f, &[], WAIT);
    let ok = matches!(&a, Some(Answer::Nack(_, n)) if n.code == NackCode::UnknownCommand)
        && a.as_ref().and_then(|a| a.raw().reply_id()) == Some(id);
    rec.check(
        "4.1",
        "an unknown command type is answered NACK UnknownCommand with its cmd_id",
        S_COMMANDS,
        ok,
        format!("type 0x7f: {}", describe(&a)),
    );

    // 4.2: fields out of their range or cut short; each refused, none applied, and a field
    // out of its range named in the reason (§3: "invalid axis = 7: allowed …").
    let mo: &[NackCode] = &[NackCode::Malformed, NackCode::OutOfRange];
    let f64s = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    // (what, type, arguments, codes allowed, the field a reason must name)
    type Case<'a> = (&'a str, u8, Vec<u8>, &'a [NackCode], &'a str);
    let mut cases: Vec<Case> = vec![
        ("SetMode axis 7", kind::SET_MODE, vec![7, 0], mo, "axis"),
        ("SetMode mode 9", kind::SET_MODE, vec![0, 9], mo, "mode"),
        ("EStop engage 2", kind::ESTOP, vec![2], mo, "engage"),
        (
            "SetDemand cut short",
            kind::SET_DEMAND,
            vec![0, 1, 2],
            &[NackCode::Malformed],
            "",
        ),
        (
            "SetGenerator kind 9",
            kind::SET_GENERATOR,
            [vec![0, 9], vec![0; 16]].concat(),
            mo,
            "generator",
        ),
        (
            "ConfigureChannel with 65 signals",
            kind::CONFIGURE_CHANNEL,
            [vec![1, 0, 65], (0..65).collect()].concat(),
            mo,
            "signal",
        ),
        (
            "ConfigureChannel with signal id 99",
            kind::CONFIGURE_CHANNEL,
            vec![1, 0, 1, 99],
            &[
                NackCode::Malformed,
                NackCode::OutOfRange,
                NackCode::Unsupported,
            ],
            "signal",
        ),
        (
            "ConfigureChannel with divider 0",
            kind::CONFIGURE_CHANNEL,
            vec![0, 0, 1, 1],
            mo,
            "divider",
        ),
        // Refused by the simulator (OutOfRange, naming the field) and by hardware (Unsupported):
        // never ACKed (a 4e9 ms stall left the simulator mute).
        (
            "SetLinkFaults drop rate NaN",
            kind::LINK_FAULTS,
            [f64s(&[0.0, f64::NAN, 0.0]), 0u32.to_le_bytes().to_vec()].concat(),
            &[NackCode::OutOfRange, NackCode::Unsupported],
            "drop_rate",
        ),
        (
            "SetLinkFaults stall 4e9 ms",
            kind::LINK_FAULTS,
            [
                f64s(&[0.0, 0.0, 0.0]),
                4_000_000_000u32.to_le_bytes().to_vec(),
            ]
            .concat(),
            &[NackCode::OutOfRange, NackCode::Unsupported],
            "stall_ms",
        ),
    ];
    let sos = caps.has(Capabilities::SOS);
    let sos_codes: &[NackCode] = if sos {
        &[NackCode::Malformed]
    } else {
        &[
            NackCode::Malformed,
            NackCode::UnknownCommand,
            NackCode::Unsupported,
        ]
    };
    cases.push((
        "SetControllerSos with 13 integral sections",
        kind::SET_CONTROLLER_SOS,
        vec![0, 13],
        sos_codes,
        "integral",
    ));
    cases.push((
        "SetChainSos with 9 sections",
        kind::SET_CHAIN_SOS,
        vec![0, 9],
        sos_codes,
        "chain",
    ));
    let mut bad = Vec::new();
    let mut seen = Vec::new();
    for (what, k, args, codes, field) in &cases {
        let (_, a) = raw.call(version, *k, args, WAIT);
        let ok = matches!(&a, Some(Answer::Nack(_, n)) if codes.contains(&n.code)
            && !n.reason.as_str().is_empty()
            && (!matches!(n.code, NackCode::Malformed | NackCode::OutOfRange)
                || n.reason.as_str().contains(field)));
        if !ok {
            bad.push(format!("{what}: {}", describe(&a)));
        }
        seen.push(format!("{what}: {}", describe(&a)));
    }
    rec.check(
        "4.2",
        "every command's fields are checked: out of range or cut short is refused with a reason naming the field",
        S_COMMANDS,
        bad.is_empty(),
        if bad.is_empty() {
            format!("{} cases refused: {}", cases.len(), seen.join("; "))
        } else {
            format!("not refused as required: {}", bad.join("; "))
        },
    );

    // 4.3: a retried cmd_id is answered from memory, not applied again. ConfigureChannel
    // shows it: every application takes a new config_id.
    let cfg = [10u8, 0, 1, 1]; // traverse.gyro_rate at 100 Hz
    let id = raw.id();
    let from = raw.frames.len();
    raw.send_command(version, kind::CONFIGURE_CHANNEL, id, &cfg);
    let first = raw.answer(id, from, WAIT);
    let from2 = raw.frames.len();
    raw.send_command(version, kind::CONFIGURE_CHANNEL, id, &cfg);
    let again = raw.answer(id, from2, WAIT);
    let (_, fresh) = raw.call(version, kind::CONFIGURE_CHANNEL, &cfg, WAIT);
    let (c1, c2, c3) = (
        first.as_ref().and_then(config_id_of),
        again.as_ref().and_then(config_id_of),
        fresh.as_ref().and_then(config_id_of),
    );
    rec.check(
        "4.3",
        "a retried cmd_id is answered with the remembered reply and not applied again",
        S_COMMANDS,
        c1.is_some() && c1 == c2 && c3.is_some() && c3 != c1,
        format!(
            "ConfigureChannel: config_id {} first, {} for the retry, {} for a new cmd_id",
            opt(c1),
            opt(c2),
            opt(c3)
        ),
    );
    // 4.4: Hello clears that memory: the same cmd_id is a new command after it.
    let _ = raw.call(1, kind::HELLO, &[], WAIT);
    let from3 = raw.frames.len();
    raw.send_command(version, kind::CONFIGURE_CHANNEL, id, &cfg);
    let after_hello = raw.answer(id, from3, WAIT);
    let c4 = after_hello.as_ref().and_then(config_id_of);
    rec.check(
        "4.4",
        "a Hello clears the retry memory: an old cmd_id is applied anew",
        S_COMMANDS,
        c4.is_some() && c4 != c3 && c4 != c1,
        format!(
            "the first cmd_id again after a Hello: config_id {}",
            opt(c4)
        ),
    );
    // Telemetry off again for the client phase.
    let _ = raw.call(version, kind::CONFIGURE_CHANNEL, &[1, 0, 0], WAIT);
    raw.pump(Duration::from_millis(30));
}

fn opt(v: Option<u8>) -> String {
    v.map_or("—".into(), |v| v.to_string())
}
