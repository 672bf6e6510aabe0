//! Sessions end to end through the binary: ten seconds at 1 kHz over a real pseudo-terminal
//! (`device --pty` → `record --port`) without a frame lost, and a recorder killed with
//! SIGKILL that leaves all but the last few tens of milliseconds on disk.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use gimbal_bench::session::{SessionReader, StreamDecoder, decode};
use serde_json::Value;

use crate::support::{BIN, Reap, device_pty};

#[test]
fn ten_seconds_at_1khz_over_a_pty_lose_nothing() {
    let (_device, path) = device_pty();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sessions/pty10");
    let o = Command::new(BIN)
        .args(["record", "--port", &path, "--duration", "10", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    let v: Value = serde_json::from_str(stdout.trim()).unwrap();
    eprintln!("record over {path}: {v}");
    let frames = v["frames"].as_u64().unwrap();
    assert_eq!(v["lost"], 0);
    assert_eq!(v["crc_errors"], 0);
    assert_eq!(v["framing_errors"], 0);
    // Ten seconds of the host's clock (`--duration 10`), generously bounded; the frames are
    // counted in device time below (every device millisecond there, none lost). The device
    // paces its 1 kHz in real time: it cannot be ahead of the clock (beyond catching up the
    // at most 100 ms it fell behind), and a device that kept less than 90 % of it would not
    // be serving 1 kHz.
    let duration_s = v["duration_s"].as_f64().unwrap();
    assert!((10.0..12.0).contains(&duration_s), "{duration_s} s");
    assert!(
        (frames as f64) <= duration_s * 1000.0 + 125.0
            && (frames as f64) >= 0.9 * duration_s * 1000.0,
        "frames {frames} in {duration_s} s"
    );
    // The session holds exactly that: every device millisecond from first to last frame.
    let r = SessionReader::open(&out).unwrap();
    assert!(r.recovery.is_clean() && r.recovery.closed_cleanly);
    let d = decode(&r);
    assert_eq!(d.samples.len() as u64, frames);
    let span_ms = (d.samples.last().unwrap().time_us - d.samples[0].time_us) / 1000;
    assert_eq!(span_ms + 1, frames);
    assert_eq!(r.manifest.hello["kind"], "simulated");
    assert_eq!(v["bytes"].as_u64().unwrap(), r.recovery.bytes);
}

/// Host time (µs since the session's start) up to which the recovered session holds every
/// received byte: the host time of its last chunk (each chunk is stamped with the arrival of
/// its first byte, and the chunks are the stream without a gap), with the device time of the
/// last frame in it. (Adding the device time elapsed within that chunk would estimate the
/// last frame's arrival more closely, but under load the device's frames arrive in bursts
/// and that estimate can run past the kill.)
fn held_up_to_host_time_us(r: &SessionReader) -> (u64, u64) {
    let mut dec = StreamDecoder::with_layouts(&r.manifest.known_layouts());
    let mut last = (0, 0);
    for (t, bytes) in r.chunks() {
        let mut last_in_chunk = None;
        dec.feed(bytes, |s| last_in_chunk = Some(s.time_us));
        if let Some(d) = last_in_chunk {
            last = (t, d);
        }
    }
    last
}

#[test]
fn a_recorder_killed_with_sigkill_loses_at_most_the_last_100_ms() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("killed");
    let child = Command::new(BIN)
        .args(["record", "--sim", "--duration", "30", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = Reap(child);
    let spawned = Instant::now();
    // Kill it once its session holds 2600 frames (2.6 s of device time), whatever the
    // process start and the machine's load take: wait on the session, not the clock.
    let deadline = spawned + Duration::from_secs(60);
    let on_disk = loop {
        if let Ok(r) = SessionReader::open(Path::new(&out)) {
            let n = decode(&r).samples.len();
            if n >= 2600 {
                break n;
            }
        }
        assert!(Instant::now() < deadline, "no 2600 frames within 60 s");
        std::thread::sleep(Duration::from_millis(20));
    };
    child.0.kill().unwrap(); // SIGKILL on Unix
    let killed_unix_us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_micros() as u64;
    let since_spawn = spawned.elapsed();
    let _ = child.0.wait();

    let r = SessionReader::open(Path::new(&out)).unwrap();
    assert!(!r.recovery.closed_cleanly, "a killed recorder cannot close");
    assert!(r.recovery.damaged.is_empty(), "{:?}", r.recovery);
    let (host_us, device_us) = held_up_to_host_time_us(&r);
    let killed_at_us = killed_unix_us - r.manifest.started_unix_us;
    let lost_ms = (killed_at_us as f64 - host_us as f64) / 1e3;
    eprintln!(
        "killed {:.0} ms after spawn, {:.1} ms after the session start ({on_disk} frames on \
         disk); everything received up to host {:.1} ms recovered (last frame device {:.1} ms): \
         at most {lost_ms:.1} ms lost; \
         tail {} bytes",
        since_spawn.as_secs_f64() * 1e3,
        killed_at_us as f64 / 1e3,
        host_us as f64 / 1e3,
        device_us as f64 / 1e3,
        r.recovery.truncated_tail
    );
    assert!(
        (0.0..100.0).contains(&lost_ms),
        "lost {lost_ms} ms of the recording"
    );
    assert!(killed_at_us <= since_spawn.as_micros() as u64);
    // Every recovered frame decodes: nothing corrupt, no gap, every layout known.
    let d = decode(&r);
    let s = d.stats;
    assert_eq!(
        (
            s.crc_errors,
            s.framing_errors,
            s.lost,
            s.unknown_layout,
            s.malformed
        ),
        (0, 0, 0, 0, 0),
        "{s:?}"
    );
    // Append-only: everything that was on disk before the kill is still there.
    assert!(
        d.samples.len() >= on_disk,
        "{} frames recovered, {on_disk} were on disk before the kill",
        d.samples.len()
    );
    for w in d.samples.windows(2) {
        assert_eq!(w[1].time_us - w[0].time_us, 1000);
    }
    // The crash-safe command log survived too (GetAllParams, ConfigureChannel).
    assert_eq!(r.commands.len(), 2);
}
