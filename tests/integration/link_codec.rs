//! Codec tests: every message type round-trips; random bytes never panic the decoder; a
//! corrupted stream (bit flips, drops, insertions) yields only frames that were sent, and
//! the lost-frame count is exact.

use gimbal_bench::link::message::{ParamList, kind};
use gimbal_bench::link::*;
use gimbal_bench::shaping::{FilterSpec, ObserverSpec, Shaping};
use proptest::prelude::*;

/// A shaping with one filter of each kind and the observer on.
pub(crate) fn full_shaping() -> WireShaping {
    WireShaping::from_shaping(&Shaping {
        filters: vec![
            FilterSpec::notch(32.0, 8.0, -20.0).unwrap(),
            FilterSpec::LowPass1 { f_hz: 200.0 },
            FilterSpec::LowPass2 {
                f_hz: 150.0,
                zeta: 0.7,
            },
            FilterSpec::LeadLag {
                zero_hz: 20.0,
                pole_hz: 60.0,
            },
        ],
        observer: Some(ObserverSpec {
            inertia_kg_m2: 0.0734,
            delay_s: 0.0012,
            order: 2,
            cutoff_hz: 30.0,
        }),
    })
    .unwrap()
}

/// One command of each kind (several of some), for round trips and the device kit's golden
/// vectors (`device_kit_golden`).
pub(crate) fn all_commands() -> Vec<Command> {
    let cfg = ChannelConfig::new(2, &[SignalId(1), SignalId(33), SignalId(64)]).unwrap();
    vec![
        Command::Hello,
        Command::Heartbeat,
        Command::SetMode {
            axis: Axis::Elevation,
            mode: Mode::Track,
        },
        Command::SetDemand {
            axis: Axis::Traverse,
            value: -0.125,
        },
        Command::SetGenerator {
            axis: Axis::Traverse,
            generator: Generator::Off,
        },
        Command::SetGenerator {
            axis: Axis::Traverse,
            generator: Generator::Step { amplitude: 0.5 },
        },
        Command::SetGenerator {
            axis: Axis::Elevation,
            generator: Generator::Ramp {
                slope: 0.1,
                target: 1.0,
            },
        },
        Command::SetGenerator {
            axis: Axis::Elevation,
            generator: Generator::Sine {
                amplitude: 0.2,
                frequency_hz: 5.0,
            },
        },
        Command::GetParam {
            id: ParamId(0x0101),
        },
        Command::SetParam {
            id: ParamId(0x0204),
            value: -0.9481,
        },
        Command::GetAllParams,
        Command::StartSweep(SweepSpec {
            axis: Axis::Traverse,
            start_hz: 5.0,
            end_hz: 200.0,
            step_hz: 0.25,
            cycles: 25,
            amplitude: 7.5,
            loop_kind: SweepLoop::OpenTorque,
        }),
        Command::StartMultisine(MultisineSpec {
            axis: Axis::Elevation,
            start_hz: 10.0,
            end_hz: 200.0,
            step_hz: 0.25,
            amplitude: 0.02,
            periods: 6,
            transient_periods: 1,
            loop_kind: SweepLoop::ClosedSpeed,
        }),
        Command::AbortSweep {
            axis: Axis::Elevation,
        },
        Command::ConfigureChannel(cfg),
        Command::ConfigureChannel(ChannelConfig::off()),
        Command::EStop { engage: true },
        Command::Stabilization { on: false },
        Command::SetDisturbance(Disturbance {
            axis: Axis::Elevation,
            slot: 3,
            amplitude_nm: 0.4,
            frequency_hz: 20.0,
            phase_rad: 1.0,
        }),
        Command::BaseMotion { on: true },
        Command::SetLinkFaults(LinkFaults {
            bit_flip_rate: 1e-5,
            drop_rate: 1e-4,
            insert_rate: 0.0,
            stall_ms: 30,
        }),
        Command::SetShaping {
            axis: Axis::Elevation,
            shaping: full_shaping(),
        },
        Command::SetShaping {
            axis: Axis::Traverse,
            shaping: WireShaping::from_shaping(&Shaping::none()).unwrap(),
        },
        Command::GetShaping {
            axis: Axis::Traverse,
        },
        Command::SetControllerSos {
            axis: Axis::Traverse,
            integral: WireSections::from_rows(&[
                [0.0005, 0.0005, 0.0, -1.0, 0.0],
                [1.0, -0.9, 0.0, -0.5, 0.0625],
            ])
            .unwrap(),
            derivative: WireSections::from_rows(&[[1000.0, -1000.0, 0.0, 0.2, 0.0]]).unwrap(),
        },
        Command::SetControllerSos {
            axis: Axis::Elevation,
            integral: WireSections::from_rows(&[[0.0005, 0.0005, 0.0, -1.0, 0.0]]).unwrap(),
            derivative: WireSections::empty(),
        },
        Command::SetChainSos {
            axis: Axis::Elevation,
            sections: WireSections::from_rows(&[[0.9, -1.7, 0.9, -1.7, 0.8]]).unwrap(),
        },
        Command::SetChainSos {
            axis: Axis::Traverse,
            sections: WireSections::empty(),
        },
        Command::GetSos {
            axis: Axis::Elevation,
            which: SosWhich::Chain,
        },
    ]
}

#[test]
fn every_command_round_trips() {
    let mut enc = Encoder::new();
    let mut dec = Decoder::new();
    let mut out = [0u8; MAX_ENCODED];
    let cmds = all_commands();
    // One distinct type byte per command variant: 22 of them.
    let mut kinds: Vec<u8> = cmds.iter().map(|c| c.kind()).collect();
    kinds.dedup();
    assert_eq!(kinds.len(), 22);
    for (i, c) in cmds.iter().enumerate() {
        let n = encode_command(&mut enc, 1000 + i as u32, c, &mut out).unwrap();
        let mut got = None;
        dec.feed(&out[..n], |f| got = Some(parse_command(&f).unwrap()));
        assert_eq!(got, Some((1000 + i as u32, *c)), "command {i}");
    }
    assert_eq!(dec.stats().frames, cmds.len() as u64);
    assert_eq!(dec.stats().lost_frames, 0);
}

#[test]
fn every_device_message_round_trips() {
    let cfg = ChannelConfig::new(1, &[SignalId(1), SignalId(3), SignalId(11)]).unwrap();
    let mut data = [0u8; 7];
    SignalId(1).info().unwrap().encode(0.25, &mut data[0..4]);
    SignalId(3).info().unwrap().encode(-1.5, &mut data[4..6]);
    SignalId(11).info().unwrap().encode(1.0, &mut data[6..7]);
    let pairs = [(ParamId(0x0101), 0.6395), (ParamId(0x0104), -0.9799)];
    let hello = Hello {
        protocol_version: PROTOCOL_VERSION,
        kind: DeviceKind::Simulated,
        firmware: ShortStr::new("sim 0.1.0"),
        capabilities: Capabilities(Capabilities::SWEEP | Capabilities::LINK_FAULTS),
    };
    let msgs = vec![
        DeviceMsg::Ack {
            cmd_id: 1,
            value: AckValue::None,
        },
        DeviceMsg::Ack {
            cmd_id: 2,
            value: AckValue::Value(0.5),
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
            cmd_id: 8,
            value: AckValue::Shaping {
                axis: Axis::Elevation,
                shaping: full_shaping(),
            },
        },
        DeviceMsg::Ack {
            cmd_id: 9,
            value: AckValue::Sos {
                axis: Axis::Traverse,
                sos: WireSos::Controller {
                    integral: WireSections::from_rows(&[[0.0005, 0.0005, 0.0, -1.0, 0.0]]).unwrap(),
                    derivative: WireSections::empty(),
                },
            },
        },
        DeviceMsg::Ack {
            cmd_id: 10,
            value: AckValue::Sos {
                axis: Axis::Elevation,
                sos: WireSos::Chain(
                    WireSections::from_rows(&[[0.9, -1.7, 0.9, -1.7, 0.8]]).unwrap(),
                ),
            },
        },
        DeviceMsg::Nack {
            cmd_id: 7,
            nack: Nack::new(
                NackCode::OutOfRange,
                "invalid traverse.kp = 12: allowed [0, 10]",
            ),
        },
        DeviceMsg::Telemetry(TelemetryView {
            config_id: 7,
            time_us: 4_000_000_123,
            status: StatusFlags(
                StatusFlags::WATCHDOG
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
    let mut enc = Encoder::new();
    let mut dec = Decoder::new();
    let mut out = [0u8; MAX_ENCODED];
    for m in &msgs {
        let n = encode_device(&mut enc, m, &mut out).unwrap();
        let mut seen = 0;
        dec.feed(&out[..n], |f| {
            seen += 1;
            let got = parse_device(&f).unwrap();
            match (got, m) {
                (
                    DeviceMsg::Ack {
                        cmd_id: a,
                        value: AckValue::Params(l),
                    },
                    DeviceMsg::Ack {
                        cmd_id: b,
                        value: AckValue::Params(r),
                    },
                ) => {
                    assert_eq!(a, *b);
                    assert_eq!(l.iter().collect::<Vec<_>>(), r.iter().collect::<Vec<_>>());
                    assert!(matches!(l, ParamList::Wire(_)));
                }
                (g, m) => assert_eq!(g, *m),
            }
            if let DeviceMsg::Telemetry(t) = got {
                let mut v = [0.0; 3];
                assert_eq!(t.values_into(&cfg, &mut v).unwrap(), 3);
                assert_eq!(v, [0.25, -1.5, 1.0]);
                assert!(
                    t.status
                        .axis_has(Axis::Elevation, StatusFlags::TORQUE_SATURATED)
                );
                assert!(
                    !t.status
                        .axis_has(Axis::Traverse, StatusFlags::TORQUE_SATURATED)
                );
            }
        });
        assert_eq!(seen, 1);
    }
}

/// The multisine's wire layout byte by byte (docs/protocol.md §4): a new command type and a new
/// event tag, no existing layout changed, so it came within version 1; the host builds it only
/// from a plan that validates.
#[test]
fn multisine_layout_and_its_host_side_check() {
    let plan = gimbal_bench::analysis::MultisinePlan::traverse();
    let spec = MultisineSpec::new(Axis::Traverse, &plan, SweepLoop::OpenTorque).unwrap();
    assert_eq!(spec.plan(), plan);
    let mut enc = Encoder::new();
    let mut out = [0u8; MAX_ENCODED];
    let n = encode_command(
        &mut enc,
        0x0102_0304,
        &Command::StartMultisine(spec),
        &mut out,
    )
    .unwrap();
    let mut payload = Vec::new();
    Decoder::new().feed(&out[..n], |f| {
        assert_eq!((f.kind, kind::START_MULTISINE), (0x11, 0x11));
        payload = f.payload.to_vec();
    });
    let mut want = vec![0x04, 0x03, 0x02, 0x01, 0]; // cmd_id, axis traverse
    for v in [5.0f64, 200.0, 0.25, 7.5] {
        want.extend_from_slice(&v.to_le_bytes());
    }
    want.extend_from_slice(&6u16.to_le_bytes());
    want.extend_from_slice(&1u16.to_le_bytes());
    want.push(0); // open torque
    assert_eq!(payload, want);
    // A StartSweep frame is unchanged: its layout, and its decoding, are the ones before.
    let sweep = Command::StartSweep(SweepSpec {
        axis: Axis::Traverse,
        start_hz: 5.0,
        end_hz: 200.0,
        step_hz: 0.25,
        cycles: 25,
        amplitude: 7.5,
        loop_kind: SweepLoop::OpenTorque,
    });
    let n = encode_command(&mut enc, 1, &sweep, &mut out).unwrap();
    Decoder::new().feed(&out[..n], |f| {
        assert_eq!(f.payload.len(), 4 + 1 + 24 + 2 + 8 + 1)
    });
    // A plan that is not a whole number of samples per period is refused before any frame.
    let bad = gimbal_bench::analysis::MultisinePlan {
        step_hz: 0.3,
        ..plan
    };
    let e = MultisineSpec::new(Axis::Traverse, &bad, SweepLoop::OpenTorque).unwrap_err();
    assert!(
        e.to_string().starts_with("invalid step_hz = 0.3: allowed"),
        "{e}"
    );
    // A bad loop byte or a truncated payload is malformed, not misread.
    let mut dec = Decoder::new();
    let n = enc
        .encode_with(kind::START_MULTISINE, &mut out, |w| {
            w.u32(9);
            w.u8(0);
            for v in [5.0, 200.0, 0.25, 7.5] {
                w.f64(v);
            }
            w.u16(6);
            w.u16(1);
            w.u8(2);
        })
        .unwrap();
    dec.feed(&out[..n], |f| {
        assert_eq!(
            parse_command(&f),
            Err(DecodeError::Invalid {
                field: "loop",
                value: 2,
                allowed: "0 (open torque) or 1 (closed speed)"
            })
        )
    });
}

#[test]
fn unknown_type_and_trailing_bytes_are_rejected() {
    let mut enc = Encoder::new();
    let mut out = [0u8; MAX_ENCODED];
    let mut dec = Decoder::new();
    let n = enc.encode_with(0x7F, &mut out, |w| w.u32(5)).unwrap();
    dec.feed(&out[..n], |f| {
        assert_eq!(parse_command(&f), Err(DecodeError::UnknownType(0x7F)));
    });
    let mut out2 = [0u8; MAX_ENCODED];
    let n = enc
        .encode_with(kind::HEARTBEAT, &mut out2, |w| {
            w.u32(5);
            w.u8(9);
        })
        .unwrap();
    let mut hit = false;
    dec.feed(&out2[..n], |f| {
        hit = true;
        assert_eq!(parse_command(&f), Err(DecodeError::Trailing));
    });
    assert!(hit);
}

/// A stream of `n` telemetry frames with payloads derived from `seed`.
fn frames(n: usize, seed: u64) -> Vec<Vec<u8>> {
    let mut enc = Encoder::new();
    let mut out = [0u8; MAX_ENCODED];
    let mut x = seed | 1;
    (0..n)
        .map(|i| {
            let mut data = [0u8; 40];
            for d in &mut data {
                // xorshift: payloads full of zeros and 0xFF exercise COBS.
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *d = if x.is_multiple_of(5) { 0 } else { x as u8 };
            }
            let t = TelemetryView {
                config_id: 1,
                time_us: i as u32 * 1000,
                status: StatusFlags(0),
                data: &data,
            };
            let k = encode_device(&mut enc, &DeviceMsg::Telemetry(t), &mut out).unwrap();
            out[..k].to_vec()
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(10_000))]

    /// Arbitrary bytes in arbitrary chunks: no panic, and the counters add up.
    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600),
                                cut in 1usize..64) {
        let mut dec = Decoder::new();
        for chunk in bytes.chunks(cut) {
            dec.feed(chunk, |f| {
                let _ = parse_device(&f);
                let _ = parse_command(&f);
            });
        }
        prop_assert_eq!(dec.stats().bytes, bytes.len() as u64);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Bit flips, dropped bytes and inserted garbage: every accepted frame is one that was
    /// sent, unchanged; lost frames are exactly the sent frames not accepted; the decoder is
    /// back in sync one frame after the damage.
    #[test]
    fn corrupted_stream_accepts_only_sent_frames(seed in any::<u64>(),
                                                 damage in proptest::collection::vec((0usize..200, 0u8..3, any::<u16>(), any::<u8>()), 0..40),
                                                 cut in 1usize..300) {
        let sent = frames(200, seed);
        let mut stream = Vec::new();
        let mut damaged = vec![false; sent.len()];
        for (i, f) in sent.iter().enumerate() {
            let mut f = f.clone();
            // The first frame and the last two stay clean so the loss count is defined at both
            // ends: damage to frame i can also take frame i+1 (a flipped delimiter merges the
            // two), and a loss at the very end is invisible to any sequence-number scheme until
            // a later frame arrives.
            for &(_, what, pos, byte) in damage.iter().filter(|d| d.0 == i && i != 0 && i + 2 < sent.len()) {
                let p = pos as usize % f.len();
                damaged[i] = true;
                match what {
                    0 => f[p] ^= 1 << (byte % 8),
                    1 => { f.remove(p); }
                    _ => f.insert(p, byte),
                }
            }
            stream.extend_from_slice(&f);
        }
        let mut dec = Decoder::new();
        let mut accepted = Vec::new();
        for chunk in stream.chunks(cut) {
            dec.feed(chunk, |fr| {
                let seq = fr.seq as usize;
                // Compare against the sent frame's decoded payload.
                let mut d2 = Decoder::new();
                let mut same = false;
                d2.feed(&sent[seq], |orig| same = orig.payload == fr.payload && orig.kind == fr.kind);
                assert!(same, "accepted frame {seq} differs from the one sent");
                accepted.push(seq);
            });
        }
        prop_assert!(accepted.windows(2).all(|w| w[0] < w[1]));
        prop_assert_eq!(accepted.first(), Some(&0));
        prop_assert_eq!(accepted.last(), Some(&(sent.len() - 1)));
        let lost = sent.len() - accepted.len();
        prop_assert_eq!(dec.stats().lost_frames, lost as u64);
        // Damage to frame i costs at most frames i and i+1 (a dropped delimiter merges two).
        for (i, _) in sent.iter().enumerate() {
            let hit = damaged[i] || (i > 0 && damaged[i - 1]);
            if !hit {
                prop_assert!(accepted.contains(&i), "clean frame {} lost", i);
            }
        }
    }
}

#[test]
fn sequence_wraps_without_loss() {
    let mut enc = Encoder::new();
    let mut dec = Decoder::new();
    let mut out = [0u8; MAX_ENCODED];
    for _ in 0..70_000u32 {
        let n = encode_command(&mut enc, 0, &Command::Heartbeat, &mut out).unwrap();
        dec.feed(&out[..n], |_| {});
    }
    let s = dec.stats();
    assert_eq!((s.frames, s.lost_frames, s.seq_resets), (70_000, 0, 0));
}
