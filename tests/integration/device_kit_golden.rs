//! The device kit's golden vectors (`device-kit/test/golden/vectors.txt`, format in
//! `device-kit/test/golden/FORMAT.md`): frames, commands, device messages, sample packing,
//! budgets, parameter checks, excitations and second-order-section runs, all computed here by
//! the host's own code. The test fails when the committed file differs from what the host
//! computes today, so the C kit (whose tests read the file) and the host cannot drift apart.
//! Regenerate with `GOLDEN_UPDATE=1 cargo test --test integration device_kit_golden`.

use std::fmt::Write as _;
use std::path::PathBuf;

use gimbal_bench::analysis::{MultisinePlan, SweepPlan};
use gimbal_bench::control::{AntiWindup, Fopid, FopidParams, OutputLimits, Structure};
use gimbal_bench::error::Error;
use gimbal_bench::fractional::approx::Method;
use gimbal_bench::link::message::ParamList;
use gimbal_bench::link::*;
use gimbal_bench::lti::Sos;
use gimbal_bench::shaping::{FilterChain, FilterSpec};

const TS: f64 = 1e-3;

fn path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("device-kit/test/golden/vectors.txt")
}

fn hex(bytes: &[u8]) -> String {
    let mut s = String::from("h:");
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

fn f(v: f64) -> String {
    format!("f:{:016x}", v.to_bits())
}

fn list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|&x| f(x)).collect();
    format!("l:{}", items.join(","))
}

fn rows(r: &[[f64; 5]]) -> String {
    let flat: Vec<f64> = r.iter().flatten().copied().collect();
    list(&flat)
}

fn ints<T: std::fmt::Display>(v: impl IntoIterator<Item = T>) -> String {
    v.into_iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// The command's fields as FORMAT.md lists them.
fn command_fields(c: &Command) -> String {
    match *c {
        Command::Hello => "name=Hello".into(),
        Command::Heartbeat => "name=Heartbeat".into(),
        Command::GetAllParams => "name=GetAllParams".into(),
        Command::SetMode { axis, mode } => {
            format!("name=SetMode axis={} mode={}", axis as u8, mode as u8)
        }
        Command::SetDemand { axis, value } => {
            format!("name=SetDemand axis={} value={}", axis as u8, f(value))
        }
        Command::SetGenerator { axis, generator } => {
            let (k, a, b) = match generator {
                Generator::Off => (0, 0.0, 0.0),
                Generator::Step { amplitude } => (1, amplitude, 0.0),
                Generator::Ramp { slope, target } => (2, slope, target),
                Generator::Sine {
                    amplitude,
                    frequency_hz,
                } => (3, amplitude, frequency_hz),
            };
            format!(
                "name=SetGenerator axis={} kind={k} a={} b={}",
                axis as u8,
                f(a),
                f(b)
            )
        }
        Command::GetParam { id } => format!("name=GetParam id={}", id.0),
        Command::SetParam { id, value } => format!("name=SetParam id={} value={}", id.0, f(value)),
        Command::StartSweep(s) => format!(
            "name=StartSweep axis={} start_hz={} end_hz={} step_hz={} cycles={} amplitude={} loop={}",
            s.axis as u8,
            f(s.start_hz),
            f(s.end_hz),
            f(s.step_hz),
            s.cycles,
            f(s.amplitude),
            s.loop_kind as u8
        ),
        Command::AbortSweep { axis } => format!("name=AbortSweep axis={}", axis as u8),
        Command::ConfigureChannel(cfg) => format!(
            "name=ConfigureChannel divider={} signals={}",
            cfg.divider,
            ints(cfg.signals().iter().map(|s| s.0))
        ),
        Command::EStop { engage } => format!("name=EStop engage={}", engage as u8),
        Command::Stabilization { on } => format!("name=Stabilization on={}", on as u8),
        Command::SetDisturbance(d) => format!(
            "name=SetDisturbance axis={} slot={} amplitude={} frequency_hz={} phase={}",
            d.axis as u8,
            d.slot,
            f(d.amplitude_nm),
            f(d.frequency_hz),
            f(d.phase_rad)
        ),
        Command::BaseMotion { on } => format!("name=BaseMotion on={}", on as u8),
        Command::SetLinkFaults(l) => format!(
            "name=SetLinkFaults bit_flip={} drop={} insert={} stall_ms={}",
            f(l.bit_flip_rate),
            f(l.drop_rate),
            f(l.insert_rate),
            l.stall_ms
        ),
        Command::StartMultisine(s) => format!(
            "name=StartMultisine axis={} start_hz={} end_hz={} step_hz={} amplitude={} periods={} transient={} loop={}",
            s.axis as u8,
            f(s.start_hz),
            f(s.end_hz),
            f(s.step_hz),
            f(s.amplitude),
            s.periods,
            s.transient_periods,
            s.loop_kind as u8
        ),
        Command::SetShaping { axis, shaping } => {
            let filters: Vec<String> = shaping
                .filters()
                .iter()
                .map(|fs| {
                    let (k, a, b, c) = match *fs {
                        FilterSpec::Notch {
                            f_hz,
                            zeta_zero,
                            zeta_pole,
                        } => (1, f_hz, zeta_zero, zeta_pole),
                        FilterSpec::LowPass1 { f_hz } => (2, f_hz, 0.0, 0.0),
                        FilterSpec::LowPass2 { f_hz, zeta } => (3, f_hz, zeta, 0.0),
                        FilterSpec::LeadLag { zero_hz, pole_hz } => (4, zero_hz, pole_hz, 0.0),
                    };
                    format!("{k}:{}:{}:{}", f(a), f(b), f(c))
                })
                .collect();
            let o = shaping.observer;
            format!(
                "name=SetShaping axis={} filters={} observer_on={} j={} delay={} order={} cutoff={}",
                axis as u8,
                filters.join(","),
                o.is_some() as u8,
                f(o.map_or(0.0, |o| o.inertia_kg_m2)),
                f(o.map_or(0.0, |o| o.delay_s)),
                o.map_or(0, |o| o.order),
                f(o.map_or(0.0, |o| o.cutoff_hz))
            )
        }
        Command::GetShaping { axis } => format!("name=GetShaping axis={}", axis as u8),
        Command::SetControllerSos {
            axis,
            integral,
            derivative,
        } => format!(
            "name=SetControllerSos axis={} integral={} derivative={}",
            axis as u8,
            rows(integral.rows()),
            rows(derivative.rows())
        ),
        Command::SetChainSos { axis, sections } => format!(
            "name=SetChainSos axis={} sections={}",
            axis as u8,
            rows(sections.rows())
        ),
        Command::GetSos { axis, which } => {
            format!("name=GetSos axis={} which={}", axis as u8, which as u8)
        }
    }
}

fn device_fields(m: &DeviceMsg<'_>) -> String {
    match *m {
        DeviceMsg::Ack { cmd_id, value } => match value {
            AckValue::None => format!("name=AckNone cmd_id={cmd_id}"),
            AckValue::Value(v) => format!("name=AckValue cmd_id={cmd_id} value={}", f(v)),
            AckValue::Param(id, v) => {
                format!("name=AckParam cmd_id={cmd_id} id={} value={}", id.0, f(v))
            }
            AckValue::Hello(h) => format!(
                "name=AckHello cmd_id={cmd_id} protocol={} kind={} capabilities={} firmware={}",
                h.protocol_version,
                h.kind as u8,
                h.capabilities.0,
                hex(h.firmware.as_str().as_bytes())
            ),
            AckValue::Params(l) => {
                let (ids, vals): (Vec<u16>, Vec<f64>) = l.iter().map(|(id, v)| (id.0, v)).unzip();
                format!(
                    "name=AckParams cmd_id={cmd_id} ids={} values={}",
                    ints(ids),
                    list(&vals)
                )
            }
            AckValue::Config { config_id, config } => format!(
                "name=AckConfig cmd_id={cmd_id} config_id={config_id} divider={} signals={}",
                config.divider,
                ints(config.signals().iter().map(|s| s.0))
            ),
            AckValue::Sos { axis, sos } => match sos {
                WireSos::Controller {
                    integral,
                    derivative,
                } => format!(
                    "name=AckSos cmd_id={cmd_id} axis={} which=0 integral={} derivative={}",
                    axis as u8,
                    rows(integral.rows()),
                    rows(derivative.rows())
                ),
                WireSos::Chain(s) => format!(
                    "name=AckSos cmd_id={cmd_id} axis={} which=1 sections={}",
                    axis as u8,
                    rows(s.rows())
                ),
            },
            AckValue::Shaping { .. } => unreachable!("the kit has no loop shaping (bit 8)"),
        },
        DeviceMsg::Nack { cmd_id, nack } => format!(
            "name=Nack cmd_id={cmd_id} code={} reason={}",
            nack.code as u8,
            hex(nack.reason.as_str().as_bytes())
        ),
        DeviceMsg::Telemetry(t) => format!(
            "name=Telemetry config_id={} time_us={} status={} data={}",
            t.config_id,
            t.time_us,
            t.status.0,
            hex(t.data)
        ),
        DeviceMsg::Event(e) => match e {
            Event::SweepProgress {
                axis,
                index,
                total,
                frequency_hz,
            } => format!(
                "name=EventSweepProgress axis={} index={index} total={total} frequency_hz={}",
                axis as u8,
                hex(&frequency_hz.to_le_bytes())
            ),
            Event::SweepDone { axis, completed } => format!(
                "name=EventSweepDone axis={} completed={}",
                axis as u8, completed as u8
            ),
            Event::Watchdog { tripped } => format!("name=EventWatchdog tripped={}", tripped as u8),
            Event::EStop { engaged } => format!("name=EventEStop engaged={}", engaged as u8),
            Event::ChannelConfig { config_id, config } => format!(
                "name=EventChannelConfig config_id={config_id} divider={} signals={}",
                config.divider,
                ints(config.signals().iter().map(|s| s.0))
            ),
            Event::MultisineProgress {
                axis,
                period,
                total,
                transient,
            } => format!(
                "name=EventMultisineProgress axis={} period={period} total={total} transient={transient}",
                axis as u8
            ),
        },
    }
}

fn framing(out: &mut String) {
    out.push_str("# CRC-32/ISO-HDLC\n");
    let mut bytes: Vec<u8> = (0..=255u8).collect();
    bytes.extend((0..300u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8));
    for data in [&b""[..], b"123456789", &[0u8; 7], &bytes[..256], &bytes[..]] {
        let crc = gimbal_bench::link::frame::CRC32.checksum(data);
        let _ = writeln!(out, "crc data={} crc={crc}", hex(data));
    }
    out.push_str("# COBS with the 0x00 delimiter\n");
    let long: Vec<u8> = (1..=255u32).map(|i| (i % 255 + 1) as u8).collect();
    let mut zeros_between = long.clone();
    zeros_between[100] = 0;
    zeros_between[253] = 0;
    for body in [
        &b"\x01"[..],
        &[0u8],
        &[0, 0],
        &[0x11, 0x22, 0x00, 0x33],
        &long[..253],
        &long[..254],
        &long[..],
        &zeros_between[..],
    ] {
        let mut wire = vec![0u8; gimbal_bench::link::cobs::max_encoded_len(body.len()) + 1];
        let n = gimbal_bench::link::cobs::encode(body, &mut wire);
        wire.truncate(n);
        wire.push(0);
        let _ = writeln!(out, "cobs body={} wire={}", hex(body), hex(&wire));
    }
    out.push_str("# Frames: header, payload, CRC, COBS\n");
    let mut buf = [0u8; MAX_ENCODED];
    let payloads: [(u8, u8, u16, Vec<u8>); 5] = [
        (2, 0x02, 0, vec![1, 0, 0, 0]),
        (1, 0x01, 7, vec![0xff, 0xff, 0xff, 0xff]),
        (2, 0x82, 65535, (0..40).collect()),
        (2, 0x80, 300, vec![0; 30]),
        (2, 0x83, 12345, (0..=255).cycle().take(600).collect()),
    ];
    for (version, kind, seq, payload) in payloads {
        let mut enc = Encoder::with_version(version);
        // The encoder numbers from 0: advance it to the sequence number wanted.
        for _ in 0..seq {
            let _ = enc.encode_with(kind, &mut buf, |_| {});
        }
        let n = enc
            .encode_with(kind, &mut buf, |w| w.put(&payload))
            .unwrap();
        let _ = writeln!(
            out,
            "frame version={version} type={kind} seq={seq} payload={} wire={}",
            hex(&payload),
            hex(&buf[..n])
        );
    }
}

fn commands(out: &mut String) {
    out.push_str("# Commands host → device, and what they decode to\n");
    let mut enc = Encoder::new();
    let mut buf = [0u8; MAX_ENCODED];
    for (i, c) in super::link_codec::all_commands().iter().enumerate() {
        let cmd_id = 0x1000_0000 + i as u32 * 7919;
        let n = encode_command(&mut enc, cmd_id, c, &mut buf).unwrap();
        let _ = writeln!(
            out,
            "command wire={} cmd_id={cmd_id} {}",
            hex(&buf[..n]),
            command_fields(c)
        );
    }
    out.push_str("# Commands a device refuses while decoding (1 unknown command, 2 malformed)\n");
    let mut bad = |kind: u8, cmd_id: u32, args: &[u8]| {
        let n = enc
            .encode_with(kind, &mut buf, |w| {
                w.u32(cmd_id);
                w.put(args);
            })
            .unwrap();
        // What the host's device server answers (`server::receive`).
        let mut dec = Decoder::new();
        let mut code = 0;
        dec.feed(&buf[..n], |fr| {
            code = match parse_command(&fr) {
                Ok(_) => 0,
                Err(DecodeError::UnknownType(_)) => NackCode::UnknownCommand as u8,
                Err(_) => NackCode::Malformed as u8,
            };
        });
        assert_ne!(code, 0, "kind {kind:#x} args {args:?} decoded");
        let _ = writeln!(
            out,
            "bad_command wire={} cmd_id={cmd_id} code={code}",
            hex(&buf[..n])
        );
    };
    bad(0x7f, 11, &[]);
    bad(0x17, 12, &[0]);
    bad(0x03, 13, &[7, 2]); // SetMode axis 7
    bad(0x03, 14, &[0, 5]); // SetMode mode 5
    bad(0x03, 15, &[0]); // SetMode cut short
    bad(0x0C, 16, &[2]); // EStop engage 2
    bad(
        0x05,
        17,
        &[0, 4, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    ); // generator kind 4
    bad(0x09, 18, &[0; 10]); // StartSweep cut short
    let mut cfg = vec![1, 0, 65];
    cfg.extend(0..65u8);
    bad(0x0B, 19, &cfg); // ConfigureChannel with 65 signals
    bad(0x14, 20, &[0, 13]); // SetControllerSos with 13 integral sections
    bad(0x15, 21, &[1, 9]); // SetChainSos with 9 sections
    bad(0x16, 22, &[0, 2]); // GetSos which 2
    bad(0x14, 23, &[0, 1, 0, 0, 0]); // a section cut short
}

fn device_messages(out: &mut String) {
    out.push_str("# Device → host messages the kit encodes\n");
    let cfg =
        ChannelConfig::new(2, &[SignalId(1), SignalId(3), SignalId(35), SignalId(64)]).unwrap();
    let mut data = [0u8; 10];
    SignalId(1).info().unwrap().encode(0.25, &mut data[0..4]);
    SignalId(3).info().unwrap().encode(-1.5, &mut data[4..6]);
    SignalId(35).info().unwrap().encode(0.75, &mut data[6..8]);
    SignalId(64).info().unwrap().encode(12.25, &mut data[8..10]);
    let pairs = [
        (ParamId(0x0101), 0.6395),
        (ParamId(0x0104), -0.9799),
        (ParamId(0x0207), 5.0),
    ];
    let hello = Hello {
        protocol_version: PROTOCOL_VERSION,
        kind: DeviceKind::Real,
        firmware: ShortStr::new("gimbal-link kit 1.0"),
        capabilities: Capabilities(
            Capabilities::SWEEP
                | Capabilities::FRACTIONAL
                | Capabilities::MULTISINE
                | Capabilities::SOS,
        ),
    };
    let integral = WireSections::from_rows(&[
        [0.0005, 0.0005, 0.0, -1.0, 0.0],
        [0.7, -0.6, 0.0, -0.95, 0.0],
    ])
    .unwrap();
    let chain = WireSections::from_rows(&[[0.95, -1.8, 0.9, -1.8, 0.85]]).unwrap();
    let msgs = vec![
        DeviceMsg::Ack {
            cmd_id: 1,
            value: AckValue::None,
        },
        DeviceMsg::Ack {
            cmd_id: 0xdead_beef,
            value: AckValue::Value(373.5),
        },
        DeviceMsg::Ack {
            cmd_id: 3,
            value: AckValue::Param(ParamId(0x0102), 19.6296),
        },
        DeviceMsg::Ack {
            cmd_id: 4,
            value: AckValue::Hello(hello),
        },
        DeviceMsg::Ack {
            cmd_id: 5,
            value: AckValue::Params(ParamList::Pairs(&pairs)),
        },
        DeviceMsg::Ack {
            cmd_id: 6,
            value: AckValue::Config {
                config_id: 7,
                config: cfg,
            },
        },
        DeviceMsg::Ack {
            cmd_id: 7,
            value: AckValue::Sos {
                axis: Axis::Traverse,
                sos: WireSos::Controller {
                    integral,
                    derivative: WireSections::empty(),
                },
            },
        },
        DeviceMsg::Ack {
            cmd_id: 8,
            value: AckValue::Sos {
                axis: Axis::Elevation,
                sos: WireSos::Chain(chain),
            },
        },
        DeviceMsg::Nack {
            cmd_id: 9,
            nack: Nack::new(
                NackCode::OutOfRange,
                "invalid traverse.kp = 12: allowed a finite number in [0, 10] Nm/(rad/s)",
            ),
        },
        DeviceMsg::Telemetry(TelemetryView {
            config_id: 7,
            time_us: 4_000_000_123,
            status: StatusFlags(
                StatusFlags::HOST_CONNECTED
                    | StatusFlags::axis(Axis::Elevation, StatusFlags::TORQUE_SATURATED),
            ),
            data: &data,
        }),
        DeviceMsg::Event(Event::SweepProgress {
            axis: Axis::Traverse,
            index: 3,
            total: 781,
            frequency_hz: 5.75,
        }),
        DeviceMsg::Event(Event::MultisineProgress {
            axis: Axis::Elevation,
            period: 3,
            total: 7,
            transient: 1,
        }),
        DeviceMsg::Event(Event::SweepDone {
            axis: Axis::Elevation,
            completed: false,
        }),
        DeviceMsg::Event(Event::Watchdog { tripped: true }),
        DeviceMsg::Event(Event::EStop { engaged: true }),
        DeviceMsg::Event(Event::ChannelConfig {
            config_id: 7,
            config: cfg,
        }),
    ];
    let mut buf = [0u8; MAX_ENCODED];
    for (i, m) in msgs.iter().enumerate() {
        // Version 1 for one message: a device answers in the version of the host's last frame.
        let version = if i == 3 { 1 } else { 2 };
        let mut enc = Encoder::with_version(version);
        let seq = (i as u16) * 4099;
        for _ in 0..seq {
            let _ = enc.encode_with(0x83, &mut buf, |_| {});
        }
        let n = encode_device(&mut enc, m, &mut buf).unwrap();
        let _ = writeln!(
            out,
            "device wire={} version={version} seq={seq} {}",
            hex(&buf[..n]),
            device_fields(m)
        );
    }
}

// 3.14159265 is a value to pack, not π.
#[allow(clippy::approx_constant)]
fn samples_and_budgets(out: &mut String) {
    out.push_str("# Packing one sample (round to the nearest LSB, clamp, NaN as 0)\n");
    let values = [
        0.0,
        1e-7,
        4.9e-7,
        5e-7,
        -5e-7,
        0.6395,
        -1.25,
        3.14159265,
        40.0,
        -40.0,
        1e9,
        -1e9,
        f64::NAN,
        f64::INFINITY,
    ];
    for info in SIGNALS {
        for &v in &values {
            let mut b = [0u8; 4];
            info.encode(v, &mut b);
            let _ = writeln!(
                out,
                "sample signal={} value={} bytes={}",
                info.id.0,
                f(v),
                hex(&b[..info.wire.size()])
            );
        }
    }
    out.push_str("# Test-channel budgets\n");
    let sets: [&[u8]; 3] = [&[1], &[1, 3, 35, 33], &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9]];
    let all: Vec<u8> = SIGNALS.iter().map(|s| s.id.0).collect();
    for (divider, baud) in [
        (1u16, DEFAULT_BAUD),
        (2, DEFAULT_BAUD),
        (1, 115_200),
        (10, 115_200),
    ] {
        for set in sets.iter().copied().chain([&all[..]]) {
            let ids: Vec<SignalId> = set.iter().map(|&i| SignalId(i)).collect();
            let Ok(cfg) = ChannelConfig::new(divider, &ids) else {
                continue;
            };
            let b = frame_budget(&cfg, baud);
            let _ = writeln!(
                out,
                "budget divider={divider} baud={baud} signals={} bytes={} capacity={} reserve={} fits={}",
                ints(set.iter()),
                b.bytes_per_frame,
                b.capacity_per_frame,
                b.reserve_per_frame,
                b.fits as u8
            );
        }
    }
}

fn params(out: &mut String) {
    out.push_str("# Parameter checks of the table (§6): range, integral kinds\n");
    let probes = [
        0.0,
        -0.5,
        0.5,
        1.0,
        2.5,
        5.0,
        7.0,
        12.0,
        20.0,
        21.0,
        -1.0,
        -1.5,
        1e-4,
        3.2,
        500.0,
        1000.5,
        f64::NAN,
        f64::INFINITY,
    ];
    for info in PARAMS {
        for &v in &probes {
            match info.check(v) {
                Ok(held) => {
                    let _ = writeln!(
                        out,
                        "param id={} value={} result=ok held={}",
                        info.id.0,
                        f(v),
                        f(held)
                    );
                }
                Err(_) => {
                    let _ = writeln!(
                        out,
                        "param id={} value={} result=nack code={}",
                        info.id.0,
                        f(v),
                        NackCode::OutOfRange as u8
                    );
                }
            }
        }
    }
}

fn excitations(out: &mut String) {
    out.push_str(
        "# Stepped sines as the device plays them (settle cycles = min(cycles/5, cycles−1))\n",
    );
    let sweeps = [
        (10.0, 20.0, 5.0, 5u32, 1.0),
        (5.0, 200.0, 0.25, 25, 7.5),
        (3.0, 7.5, 1.5, 3, 0.2),
        (100.0, 400.0, 150.0, 40, 2.5),
    ];
    for (start_hz, end_hz, step_hz, cycles, amplitude) in sweeps {
        let plan = SweepPlan {
            start_hz,
            end_hz,
            step_hz,
            cycles,
            amplitude,
            settle_cycles: (cycles / 5).min(cycles - 1),
        };
        let schedule = plan.schedule(TS).unwrap();
        let total = schedule.total_samples();
        let _ = writeln!(
            out,
            "sweep start_hz={} end_hz={} step_hz={} cycles={cycles} amplitude={} samples={total}",
            f(start_hz),
            f(end_hz),
            f(step_hz),
            f(amplitude)
        );
        // Every sample of a short plan; a long plan at a prime stride and around each step.
        let mut ks: Vec<u64> = if total <= 3000 {
            (0..total).collect()
        } else {
            (0..total).step_by(997).collect()
        };
        if total > 3000 {
            for s in schedule.steps().iter().take(6) {
                ks.extend([
                    s.start_sample.saturating_sub(1),
                    s.start_sample,
                    s.start_sample + 1,
                ]);
            }
            ks.push(total - 1);
            ks.sort_unstable();
            ks.dedup();
        }
        for k in ks {
            let (fh, v) = schedule.value_at_sample(k).unwrap();
            let _ = writeln!(out, "sweep_sample k={k} f_hz={} value={}", f(fh), f(v));
        }
    }
    out.push_str("# Multisines as the device plays them (MultisineSchedule::value_at_sample)\n");
    let plans = [
        (10.0, 50.0, 5.0, 2.0, 2u32, 1u32),
        (4.0, 60.0, 2.0, 0.5, 3, 0),
        (5.0, 200.0, 0.25, 3.0, 2, 1),
    ];
    for (start_hz, end_hz, step_hz, amplitude, periods, transient) in plans {
        let plan = MultisinePlan {
            start_hz,
            end_hz,
            step_hz,
            amplitude,
            periods,
            transient_periods: transient,
        };
        let s = plan.schedule(TS).unwrap();
        let total = s.total_samples();
        let _ = writeln!(
            out,
            "multisine start_hz={} end_hz={} step_hz={} amplitude={} periods={periods} transient={transient} samples={total} period={}",
            f(start_hz),
            f(end_hz),
            f(step_hz),
            f(amplitude),
            s.period_samples()
        );
        let ks: Vec<u64> = if total <= 3000 {
            (0..total).collect()
        } else {
            let mut k: Vec<u64> = (0..total).step_by(13).collect();
            k.push(total - 1);
            k
        };
        for k in ks {
            let v = s.value_at_sample(k).unwrap();
            let _ = writeln!(out, "multisine_sample k={k} value={}", f(v));
        }
    }
    out.push_str("# Multisine plans a device refuses, and the field it names\n");
    let bad = [
        (10.0, 50.0, 0.3, 2.0, 2u32, 1u32),
        (10.0, 50.0, 5.0, 2.0, 1, 1),
        (12.5, 50.0, 5.0, 2.0, 2, 1),
        (10.0, 600.0, 5.0, 2.0, 2, 1),
        (10.0, 50.0, 5.0, -1.0, 2, 1),
        (50.0, 10.0, 5.0, 2.0, 2, 1),
        (0.0, 50.0, 5.0, 2.0, 2, 1),
    ];
    for (start_hz, end_hz, step_hz, amplitude, periods, transient) in bad {
        let plan = MultisinePlan {
            start_hz,
            end_hz,
            step_hz,
            amplitude,
            periods,
            transient_periods: transient,
        };
        let Err(Error::Param(p)) = plan.schedule(TS) else {
            panic!("plan {plan:?} should be refused naming a field");
        };
        let _ = writeln!(
            out,
            "bad_multisine start_hz={} end_hz={} step_hz={} amplitude={} periods={periods} transient={transient} field={}",
            f(start_hz),
            f(end_hz),
            f(step_hz),
            f(amplitude),
            p.name
        );
    }
}

/// The controller's sections as wire rows.
fn wire_rows(s: &Sos) -> Vec<[f64; 5]> {
    WireSections::from_sos(s, "golden").unwrap().rows().to_vec()
}

fn to_sos(r: &[[f64; 5]]) -> Sos {
    WireSections::from_rows(r).unwrap().to_sos(TS)
}

/// An error signal that exercises the controller: steps, a ramp, a sine and a large error that
/// saturates.
fn error_at(k: usize) -> f64 {
    let t = k as f64 * TS;
    match k {
        0..=49 => 0.2,
        50..=99 => -0.05 + 0.5 * t,
        100..=199 => 0.3 * (std::f64::consts::TAU * 13.0 * t).sin(),
        200..=259 => 40.0,
        _ => 0.01 * ((k % 17) as f64 - 8.0),
    }
}

fn controllers(out: &mut String) {
    out.push_str("# Speed controllers running uploaded sections (control::Fopid::from_sections)\n");
    let thesis = FopidParams::default();
    let mut ora = FopidParams {
        structure: Structure::PiLambdaDmu,
        kd: 0.002,
        mu: 0.6,
        kp: 0.4141,
        ki: 14.5674,
        lambda: -0.9481,
        ..FopidParams::default()
    };
    ora.integral.method = Method::Oustaloup;
    ora.integral.order = 3;
    ora.integral.band = Some((0.01 * std::f64::consts::TAU, 400.0 * std::f64::consts::TAU));
    ora.derivative = ora.integral;
    let pi = FopidParams::pi(0.6562, 19.998);
    let mut no_aw = pi.clone();
    no_aw.anti_windup = AntiWindup::None;
    // (params, torque limit, the change at tick 150: new params or none).
    let cases: [(FopidParams, f64, Option<FopidParams>); 4] = [
        (
            thesis.clone(),
            5.0,
            Some(FopidParams {
                kp: 0.7,
                lambda: -0.9,
                ..thesis.clone()
            }),
        ),
        (
            ora.clone(),
            2.0,
            Some(FopidParams {
                kd: 0.004,
                ..ora.clone()
            }),
        ),
        (pi.clone(), 8.0, Some(thesis.clone())),
        (no_aw, 3.0, None),
    ];
    for (p, limit, change) in cases {
        let p = FopidParams {
            limits: Some(OutputLimits::symmetric(limit)),
            ..p
        };
        let g = p.parallel_gains();
        let integral = wire_rows(&gimbal_bench::control::integral_sos(&p, TS).unwrap());
        let derivative = gimbal_bench::control::derivative_sos(&p, TS)
            .unwrap()
            .map(|d| wire_rows(&d))
            .unwrap_or_default();
        let kd = if p.structure.has_derivative() {
            g.kd
        } else {
            0.0
        };
        let mut c = Fopid::from_sections(
            p.clone(),
            TS,
            to_sos(&integral),
            (!derivative.is_empty()).then(|| to_sos(&derivative)),
        )
        .unwrap();
        let _ = writeln!(
            out,
            "controller kp={} ki={} kd={} limit={} anti_windup={} integral={} derivative={}",
            f(g.kp),
            f(g.ki),
            f(kd),
            f(limit),
            (p.anti_windup == AntiWindup::Clamp) as u8,
            rows(&integral),
            rows(&derivative)
        );
        for k in 0..300 {
            if k == 150
                && let Some(new) = &change
            {
                let new = FopidParams {
                    limits: p.limits,
                    ..new.clone()
                };
                let ng = new.parallel_gains();
                let ni = wire_rows(&gimbal_bench::control::integral_sos(&new, TS).unwrap());
                let nd = gimbal_bench::control::derivative_sos(&new, TS)
                    .unwrap()
                    .map(|d| wire_rows(&d))
                    .unwrap_or_default();
                let nkd = if new.structure.has_derivative() {
                    ng.kd
                } else {
                    0.0
                };
                // The gains first (a parameter change keeping the running sections), then the
                // sections: as a device that takes SetParam, then SetControllerSos.
                let gains_only = FopidParams {
                    lambda: p.lambda,
                    mu: p.mu,
                    integral: p.integral,
                    derivative: p.derivative,
                    derivative_filter: p.derivative_filter,
                    structure: p.structure,
                    kd: if p.structure.has_derivative() {
                        new.kd
                    } else {
                        0.0
                    },
                    ..new.clone()
                };
                c.set_params(gains_only).unwrap();
                c.set_sections(to_sos(&ni), (!nd.is_empty()).then(|| to_sos(&nd)))
                    .unwrap();
                let _ = writeln!(
                    out,
                    "controller_change kp={} ki={} kd={} integral={} derivative={}",
                    f(ng.kp),
                    f(ng.ki),
                    f(if p.structure.has_derivative() {
                        nkd
                    } else {
                        0.0
                    }),
                    rows(&ni),
                    rows(&nd)
                );
            }
            let e = error_at(k);
            // The previous tick's saturation flag as the servo unit feeds it back.
            let sat = (220..240).contains(&k);
            let u = c.update_with_saturation(e, sat);
            let t = c.terms();
            let _ = writeln!(
                out,
                "controller_step e={} sat={} u={} p={} i={} d={}",
                f(e),
                sat as u8,
                f(u),
                f(t.p),
                f(t.i),
                f(t.d)
            );
        }
    }
}

fn chains(out: &mut String) {
    out.push_str(
        "# Filter chains running uploaded sections (shaping::FilterChain::set_sections)\n",
    );
    let designs: [Vec<FilterSpec>; 2] = [
        vec![
            FilterSpec::notch(32.0, 8.0, -20.0).unwrap(),
            FilterSpec::LowPass2 {
                f_hz: 150.0,
                zeta: 0.7,
            },
        ],
        vec![
            FilterSpec::LeadLag {
                zero_hz: 20.0,
                pole_hz: 60.0,
            },
            FilterSpec::LowPass1 { f_hz: 200.0 },
            FilterSpec::notch(112.0, 15.0, -30.0).unwrap(),
        ],
    ];
    let sections = |specs: &[FilterSpec]| -> Vec<[f64; 5]> {
        let chain = FilterChain::new(specs, TS).unwrap();
        chain.sections().map(wire_rows).unwrap_or_default()
    };
    let first = sections(&designs[0]);
    let second = sections(&designs[1]);
    let mut chain = FilterChain::empty(TS);
    chain.set_sections(&to_sos(&first).sections).unwrap();
    let _ = writeln!(out, "chain sections={}", rows(&first));
    for k in 0..200 {
        if k == 120 {
            chain.set_sections(&to_sos(&second).sections).unwrap();
            let _ = writeln!(out, "chain_change sections={}", rows(&second));
        }
        if k == 170 {
            chain.set_sections(&[]).unwrap();
            let _ = writeln!(out, "chain_change sections=l:");
        }
        let x = error_at(k);
        let y = chain.process(x);
        let _ = writeln!(out, "chain_step x={} y={}", f(x), f(y));
    }
    out.push_str("# Sections a device refuses, and the cascade it names\n");
    let bad: [(&str, Cascade, Vec<[f64; 5]>); 7] = [
        ("integral", Cascade::Integral, vec![]),
        (
            "integral",
            Cascade::Integral,
            vec![[1.0, 0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, -1.0, 0.0]],
        ),
        (
            "integral",
            Cascade::Integral,
            vec![[1.0, 0.0, 0.0, 1.0, 0.0]],
        ),
        (
            "derivative",
            Cascade::Derivative,
            vec![[1.0, 0.0, 0.0, -1.0, 0.0]],
        ),
        (
            "derivative",
            Cascade::Derivative,
            vec![[1.0, f64::INFINITY, 0.0, 0.5, 0.0]],
        ),
        ("chain", Cascade::Chain, vec![[1.0, 0.0, 0.0, 0.0, 1.0]]),
        ("chain", Cascade::Chain, vec![[1.0, 0.0, 0.0, 0.5, 0.0]; 9]),
    ];
    for (name, cascade, r) in bad {
        let w = WireSections::from_rows(&r).unwrap();
        assert!(w.check(cascade).is_err(), "{name} {r:?} passed");
        let _ = writeln!(
            out,
            "bad_sections which={name} sections={} field={name}",
            rows(&r)
        );
    }
}

/// The whole file as the host computes it today.
fn golden() -> String {
    let mut out = String::from(
        "# gimbal-bench device-kit golden vectors: generated by the host \
         (tests/integration/device_kit_golden.rs), format in FORMAT.md. Do not edit: \
         regenerate with GOLDEN_UPDATE=1 cargo test --test integration device_kit_golden\n",
    );
    framing(&mut out);
    commands(&mut out);
    device_messages(&mut out);
    samples_and_budgets(&mut out);
    params(&mut out);
    excitations(&mut out);
    controllers(&mut out);
    chains(&mut out);
    out
}

#[test]
fn golden_vectors_match_the_host() {
    let want = golden();
    let path = path();
    if std::env::var_os("GOLDEN_UPDATE").is_some() {
        let tmp = path.with_extension("txt.tmp");
        std::fs::write(&tmp, &want).unwrap();
        std::fs::rename(&tmp, &path).unwrap();
        return;
    }
    let have = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; regenerate with GOLDEN_UPDATE=1 cargo test --test integration \
             device_kit_golden",
            path.display()
        )
    });
    if have != want {
        let line = have
            .lines()
            .zip(want.lines())
            .position(|(a, b)| a != b)
            .map_or(have.lines().count().min(want.lines().count()), |i| i);
        panic!(
            "{} differs from what the host computes today from line {} on (have {} lines, \
             want {}): the protocol or the numerics changed — regenerate with GOLDEN_UPDATE=1 \
             cargo test --test integration device_kit_golden and make the C kit pass \
             `make -C device-kit test`",
            path.display(),
            line + 1,
            have.lines().count(),
            want.lines().count()
        );
    }
}

#[test]
fn every_record_kind_of_the_format_is_generated() {
    let text = golden();
    let format = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("device-kit/test/golden/FORMAT.md"),
    )
    .unwrap();
    for kind in [
        "crc",
        "cobs",
        "frame",
        "command",
        "bad_command",
        "device",
        "sample",
        "budget",
        "param",
        "sweep",
        "sweep_sample",
        "multisine",
        "multisine_sample",
        "bad_multisine",
        "controller",
        "controller_step",
        "controller_change",
        "chain",
        "chain_step",
        "chain_change",
        "bad_sections",
    ] {
        assert!(
            format.contains(&format!("| `{kind}` |")),
            "FORMAT.md lacks {kind}"
        );
        assert!(
            text.lines().any(|l| l.starts_with(&format!("{kind} "))),
            "no {kind} record"
        );
    }
    // Every command name of the format appears.
    for name in [
        "SetControllerSos",
        "SetChainSos",
        "GetSos",
        "StartMultisine",
        "SetShaping",
    ] {
        assert!(text.contains(&format!("name={name} ")), "no {name}");
    }
}
