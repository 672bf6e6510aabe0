//! Link benchmarks: streaming decoder throughput (criterion, MB/s) and command round trip
//! over a real pseudo-terminal (own loop; prints median and p99).

#[path = "../tests/integration/link_support/mod.rs"]
mod link_support;

use criterion::{Criterion, Throughput};
use gimbal_bench::link::*;
use std::hint::black_box;
use std::time::{Duration, Instant};

/// A realistic stream: full 1 kHz telemetry frames (about 85 bytes on the wire).
fn stream(frames: usize) -> Vec<u8> {
    let mut enc = Encoder::new();
    let mut out = [0u8; MAX_ENCODED];
    let mut v = Vec::new();
    let mut data = [0u8; 64];
    for i in 0..frames {
        for (k, d) in data.iter_mut().enumerate() {
            *d = (i * 31 + k * 7) as u8;
        }
        let t = TelemetryView {
            config_id: 1,
            time_us: i as u32 * 1000,
            status: StatusFlags(0),
            data: &data,
        };
        let n = encode_device(&mut enc, &DeviceMsg::Telemetry(t), &mut out).unwrap();
        v.extend_from_slice(&out[..n]);
    }
    v
}

fn decoder_throughput(c: &mut Criterion) {
    let s = stream(10_000);
    let mut g = c.benchmark_group("decoder");
    g.throughput(Throughput::Bytes(s.len() as u64));
    g.bench_function("feed_4k_chunks", |b| {
        b.iter(|| {
            let mut dec = Decoder::new();
            let mut sum = 0u64;
            for chunk in s.chunks(4096) {
                dec.feed(chunk, |f| sum += f.payload.len() as u64);
            }
            black_box((sum, dec.stats().frames))
        })
    });
    g.bench_function("feed_and_parse_4k_chunks", |b| {
        b.iter(|| {
            let mut dec = Decoder::new();
            let mut n = 0u64;
            for chunk in s.chunks(4096) {
                dec.feed(chunk, |f| {
                    if let Ok(DeviceMsg::Telemetry(t)) = parse_device(&f) {
                        n += t.time_us as u64;
                    }
                })
            }
            black_box(n)
        })
    });
    g.finish();
}

fn pty_round_trip() {
    let pty = pty::open().unwrap();
    let server = DeviceServer::new(
        link_support::TestDevice::new(DeviceKind::Simulated),
        pty.transport,
        ServerConfig::default(),
    )
    .spawn();
    let client = Client::connect(
        serial::open(&pty.slave_path, DEFAULT_BAUD).unwrap(),
        ClientConfig::default(),
    )
    .unwrap();
    let id = ParamId::axis(Axis::Traverse, AxisParam::Kp);
    let mut rtts: Vec<Duration> = Vec::new();
    for _ in 0..50 {
        client.get_param(id).unwrap();
    }
    for _ in 0..1000 {
        let t = Instant::now();
        client.get_param(id).unwrap();
        rtts.push(t.elapsed());
    }
    rtts.sort();
    let q = |p: f64| rtts[((rtts.len() - 1) as f64 * p) as usize];
    println!(
        "pty command round trip (GetParam, {} calls, device at 1 kHz real time): median {:.1} us, p99 {:.1} us, max {:.1} us",
        rtts.len(),
        q(0.5).as_secs_f64() * 1e6,
        q(0.99).as_secs_f64() * 1e6,
        rtts[rtts.len() - 1].as_secs_f64() * 1e6
    );
    client.close();
    let _ = server.stop();
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    decoder_throughput(&mut c);
    pty_round_trip();
    c.final_summary();
}
