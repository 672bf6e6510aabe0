//! Outputs are written atomically (docs/cli.md, "Conventions"; `gimbal_bench::output`), shown by
//! damaging them for real. Each test mounts its own small tmpfs and fills it, so writes fail
//! with "No space left on device" half-way; one kills a writer in the middle of its file with
//! RLIMIT_FSIZE (SIGXFSZ). The tests run as root, as CI does: one that cannot mount fails.
//! After every failure the old output is byte for byte what it was, no partial file or folder
//! (nor a temporary) is left, and a retry succeeds; `record` still prints its summary line.

use std::collections::BTreeMap;
use std::ffi::CString;
use std::fs;
use std::io::Write;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use gimbal_bench::cli::record::DEFAULT_SIGNALS;
use gimbal_bench::link::{Axis, Command as DeviceCommand, Mode, SweepLoop, SweepSpec};
use gimbal_bench::plant::AxisModel;
use gimbal_bench::report::figures::{AxisSpec, Figure, Series, Style};
use gimbal_bench::session::{Annotations, load_annotations, save_annotations};

use crate::support::{BIN, record, run_bin, sim_client};

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// A tmpfs of a few hundred KiB of our own, unmounted when the test ends.
struct SmallFs {
    root: PathBuf,
    _dir: tempfile::TempDir,
}

impl SmallFs {
    fn mount(bytes: u64) -> SmallFs {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("small");
        fs::create_dir(&root).unwrap();
        let c = |s: &str| CString::new(s).unwrap();
        let (target, kind, opts) = (c(p(&root)), c("tmpfs"), c(&format!("size={bytes}")));
        // SAFETY: valid NUL-terminated strings that live across the call.
        let rc = unsafe {
            libc::mount(
                kind.as_ptr(),
                target.as_ptr(),
                kind.as_ptr(),
                0,
                opts.as_ptr().cast(),
            )
        };
        assert_eq!(
            rc,
            0,
            "cannot mount a {bytes}-byte tmpfs at {}: {} (these tests fill a real file system \
             and need root, as CI has)",
            root.display(),
            std::io::Error::last_os_error()
        );
        SmallFs { root, _dir: dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    /// Bytes free.
    fn free(&self) -> u64 {
        // SAFETY: a zeroed statvfs is a valid out-parameter; the path is NUL-terminated.
        let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
        let path = CString::new(p(&self.root)).unwrap();
        assert_eq!(unsafe { libc::statvfs(path.as_ptr(), &mut s) }, 0);
        s.f_bavail as u64 * s.f_frsize as u64
    }

    /// Fills the file system (file `filler`) until at most `leave` bytes are free.
    fn fill_leaving(&self, leave: u64) {
        let mut f = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.path("filler"))
            .unwrap();
        let page = [0x55u8; 4096];
        while self.free() > leave {
            if f.write_all(&page).and_then(|_| f.flush()).is_err() {
                break;
            }
        }
        assert!(self.free() <= leave, "filled to {} free", self.free());
    }

    fn unfill(&self) {
        fs::remove_file(self.path("filler")).unwrap();
    }

    /// Every name in the root, hidden ones included, the filler left out.
    fn names(&self) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(&self.root)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n != "filler")
            .collect();
        v.sort();
        v
    }
}

impl Drop for SmallFs {
    fn drop(&mut self) {
        let target = CString::new(p(&self.root)).unwrap();
        // SAFETY: a NUL-terminated path; the mount is ours.
        unsafe { libc::umount2(target.as_ptr(), libc::MNT_DETACH) };
    }
}

/// Every file under `dir` (hidden ones included) with its bytes, by path relative to it.
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for e in fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            let rel = e.path().strip_prefix(base).unwrap().display().to_string();
            if e.file_type().unwrap().is_dir() {
                out.insert(format!("{rel}/"), Vec::new());
                walk(base, &e.path(), out);
            } else {
                out.insert(rel, fs::read(e.path()).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn tree_bytes(t: &BTreeMap<String, Vec<u8>>) -> u64 {
    t.values().map(|v| v.len() as u64).sum()
}

/// A failure: exit status 1 and one line on stderr saying the disk is full and what is left.
fn full_disk(code: i32, err: &str, left: &str) {
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("No space left on device") && err.contains(left),
        "{err}"
    );
}

fn sim_step(out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "sim",
        "--axis",
        "traverse",
        "--scenario",
        "step",
        "--out",
        p(out),
    ];
    args.extend_from_slice(extra);
    run_bin(&args)
}

#[test]
fn sim_on_a_full_disk_keeps_the_old_csv_leaves_no_partial_one_and_a_retry_succeeds() {
    // Room for the old CSV and the new one at once: the old stays until the new is complete.
    let small = SmallFs::mount(2 << 20);
    let csv = small.path("step.csv");
    // A full disk and no file before: none after, not even a partial one (the 1.6 s step's CSV
    // is 390 KB, 100 KB fit).
    small.fill_leaving(100 << 10);
    let (code, _, err) = sim_step(&csv, &[]);
    full_disk(code, &err, "no partial file was left");
    assert!(small.names().is_empty(), "{:?}", small.names());
    // The retry is not refused as "exists": it writes the whole file.
    small.unfill();
    let (code, _, err) = sim_step(&csv, &[]);
    assert_eq!(code, 0, "{err}");
    let good = fs::read(&csv).unwrap();
    assert_eq!(good.iter().filter(|&&b| b == b'\n').count(), 1 + 1600);
    // --force on a full disk: the old file stays, byte for byte, the new one (1.2 MB) fails.
    small.fill_leaving(100 << 10);
    let (code, _, err) = sim_step(&csv, &["--duration", "5", "--force"]);
    full_disk(code, &err, "the previous file is unchanged");
    assert_eq!(fs::read(&csv).unwrap(), good);
    assert_eq!(small.names(), ["step.csv"]);
    // Without --force it is refused before the simulation, as always.
    let (code, _, err) = sim_step(&csv, &["--duration", "5"]);
    assert_eq!(code, 1);
    assert!(
        err.contains("the file exists (nothing was overwritten)") && err.contains("--force"),
        "{err}"
    );
    // With room again --force replaces it whole.
    small.unfill();
    let (code, _, err) = sim_step(&csv, &["--duration", "5", "--force"]);
    assert_eq!(code, 0, "{err}");
    let text = fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 1 + 5000);
    assert_eq!(small.names(), ["step.csv"]);
}

/// Runs `sim` limited to files of `limit` bytes: the kernel kills it (SIGXFSZ) in the middle
/// of writing its CSV, before it can clean anything up.
fn sim_killed_mid_file(out: &Path, limit: u64, extra: &[&str]) {
    let mut cmd = Command::new(BIN);
    cmd.args([
        "sim",
        "--axis",
        "traverse",
        "--scenario",
        "step",
        "--out",
        p(out),
    ])
    .args(extra);
    // SAFETY: only setrlimit, async-signal-safe, between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            let fsize = libc::rlimit {
                rlim_cur: limit,
                rlim_max: limit,
            };
            let core = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &fsize) != 0
                || libc::setrlimit(libc::RLIMIT_CORE, &core) != 0
            {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let o = cmd.output().unwrap();
    assert_eq!(
        o.status.signal(),
        Some(libc::SIGXFSZ),
        "{:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_writer_killed_mid_file_leaves_only_a_temporary_that_blocks_no_retry() {
    let dir = tempfile::tempdir().unwrap();
    let names = || -> Vec<(String, u64)> {
        let mut v: Vec<(String, u64)> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    e.metadata().unwrap().len(),
                )
            })
            .collect();
        v.sort();
        v
    };
    // Killed over an old file (--force): the old one is intact; the killed process's
    // temporary, hidden, is all that is new.
    let csv = dir.path().join("step.csv");
    fs::write(&csv, "the previous run\n").unwrap();
    sim_killed_mid_file(&csv, 64 << 10, &["--force"]);
    assert_eq!(fs::read_to_string(&csv).unwrap(), "the previous run\n");
    let left = names();
    assert_eq!(left.len(), 2, "{left:?}");
    let (tmp, size) = &left[0];
    assert!(
        tmp.starts_with(".step.partial-") && tmp.ends_with(".csv") && *size == 64 << 10,
        "{left:?}"
    );
    // The retry writes the whole file and removes the dead process's temporary.
    let (code, _, err) = sim_step(&csv, &["--force"]);
    assert_eq!(code, 0, "{err}");
    let whole = fs::read_to_string(&csv).unwrap();
    assert_eq!(whole.lines().count(), 1 + 1600);
    assert_eq!(names(), [("step.csv".to_string(), whole.len() as u64)]);
    // Killed writing a new file: no file; the retry without --force is not refused.
    let new = dir.path().join("new.csv");
    sim_killed_mid_file(&new, 32 << 10, &[]);
    assert!(!new.exists());
    let (code, _, err) = sim_step(&new, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(fs::read_to_string(&new).unwrap(), whole);
    let left: Vec<String> = names().into_iter().map(|(n, _)| n).collect();
    assert_eq!(left, ["new.csv", "step.csv"]);
}

/// The exact FRF of the shipped traverse model at 100 frequencies, as a CSV `ident` reads.
fn frf_csv() -> String {
    let model = AxisModel::default_for(gimbal_bench::plant::Axis::Traverse);
    let mut s = String::from("f_hz,mag_db,phase_deg,coherence\n");
    for k in 0..100 {
        let f = 5.0 + 2.0 * k as f64;
        let g = gimbal_bench::ident::model_response(&model, f, 1e-3);
        s.push_str(&format!(
            "{f},{},{},1\n",
            20.0 * g.norm().log10(),
            g.arg().to_degrees()
        ));
    }
    s
}

#[test]
fn ident_and_study_on_a_full_disk_keep_the_old_file() {
    let small = SmallFs::mount(512 << 10);
    let frf = small.path("frf.csv");
    fs::write(&frf, frf_csv()).unwrap();
    let ident = |force: bool| {
        let model = small.path("model.json");
        let mut args = vec![
            "ident",
            "--frf",
            p(&frf),
            "--axis",
            "traverse",
            "--out",
            p(&model),
        ];
        if force {
            args.push("--force");
        }
        run_bin(&args)
    };
    let study_csv = small.path("study.csv");
    let study = || {
        run_bin(&[
            "study",
            "--axis",
            "traverse",
            "--controller",
            "pi:kp=0.25,ki=1",
            "--vary",
            "ki=1:10:2",
            "--csv",
            p(&study_csv),
            "--force",
        ])
    };
    let (code, _, err) = ident(false);
    assert_eq!(code, 0, "{err}");
    let model = fs::read(small.path("model.json")).unwrap();
    fs::write(&study_csv, "the previous study\n").unwrap();
    // Full to the last page: the model file (a few KB) and the study's CSV cannot be written.
    small.fill_leaving(0);
    let (code, _, err) = ident(true);
    full_disk(code, &err, "the previous file is unchanged");
    assert_eq!(fs::read(small.path("model.json")).unwrap(), model);
    let (code, _, err) = study();
    full_disk(code, &err, "the previous file is unchanged");
    assert_eq!(
        fs::read_to_string(&study_csv).unwrap(),
        "the previous study\n"
    );
    assert_eq!(small.names(), ["frf.csv", "model.json", "study.csv"]);
    small.unfill();
    let (code, _, err) = ident(true);
    assert_eq!(code, 0, "{err}");
    assert_eq!(fs::read(small.path("model.json")).unwrap(), model);
    let (code, _, err) = study();
    assert_eq!(code, 0, "{err}");
    assert!(
        fs::read_to_string(&study_csv)
            .unwrap()
            .starts_with("time [s],gyro_rate ki=1 [deg/s],gyro_rate ki=10 [deg/s]\n")
    );
    assert_eq!(small.names(), ["frf.csv", "model.json", "study.csv"]);
}

/// Records a short session from the in-process simulator: a traverse speed step and a short
/// elevation sweep (a figure of each in its report, an FRF for `frf`).
fn record_session(dir: &Path) {
    let (c, _server) = sim_client(1);
    let signals: Vec<&str> = DEFAULT_SIGNALS.split(',').collect();
    let rec = record(&c, dir, Some(&signals), None);
    c.call(DeviceCommand::SetMode {
        axis: Axis::Traverse,
        mode: Mode::Speed,
    })
    .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    c.call(DeviceCommand::SetDemand {
        axis: Axis::Traverse,
        value: 0.1745,
    })
    .unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    let events = c.events();
    c.call(DeviceCommand::StartSweep(SweepSpec {
        axis: Axis::Elevation,
        start_hz: 20.0,
        end_hz: 40.0,
        step_hz: 20.0,
        cycles: 10,
        amplitude: 2.5,
        loop_kind: SweepLoop::OpenTorque,
    }))
    .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match events.recv_timeout(left) {
            Ok(gimbal_bench::link::Event::SweepDone {
                axis: Axis::Elevation,
                completed,
            }) => {
                assert!(completed);
                break;
            }
            Ok(_) => {}
            Err(_) => panic!("no SweepDone within 20 s"),
        }
    }
    std::thread::sleep(Duration::from_millis(100));
    rec.stop().unwrap();
}

#[test]
fn export_frf_and_report_on_a_full_disk_are_all_or_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("s1");
    record_session(&session);
    // The sizes on a roomy disk.
    let roomy = tmp.path().join("rep");
    let (code, _, err) = run_bin(&["report", "--session", p(&session), "--out", p(&roomy)]);
    assert_eq!(code, 0, "{err}");
    let report_size = tree_bytes(&tree(&roomy));
    let figures = tree(&roomy)
        .keys()
        .filter(|k| k.starts_with("fig/") && k.len() > 4)
        .count();
    assert!(figures >= 4, "{:?}", tree(&roomy).keys());
    let export = |csv: &Path, force: bool| {
        let mut args = vec!["export", "--session", p(&session), "--csv", p(csv)];
        if force {
            args.push("--force");
        }
        run_bin(&args)
    };
    let roomy_csv = tmp.path().join("s1.csv");
    let (code, _, err) = export(&roomy_csv, false);
    assert_eq!(code, 0, "{err}");
    let csv_size = fs::metadata(&roomy_csv).unwrap().len();

    let small = SmallFs::mount(csv_size + 2 * report_size + (256 << 10));
    // export --force: the old CSV stays whole.
    let csv = small.path("s1.csv");
    fs::write(&csv, "the previous export\n").unwrap();
    small.fill_leaving(csv_size / 3);
    let (code, _, err) = export(&csv, true);
    full_disk(code, &err, "the previous file is unchanged");
    assert_eq!(fs::read_to_string(&csv).unwrap(), "the previous export\n");
    // frf --csv on a disk full to the last page: no file, and the retry is not refused.
    small.unfill();
    small.fill_leaving(0);
    let frf_csv = small.path("frf.csv");
    let frf = || run_bin(&["frf", "--session", p(&session), "--csv", p(&frf_csv)]);
    let (code, _, err) = frf();
    full_disk(code, &err, "no partial file was left");
    assert_eq!(small.names(), ["s1.csv"]);
    small.unfill();
    let (code, _, err) = frf();
    assert_eq!(code, 0, "{err}");
    assert!(
        fs::read_to_string(&frf_csv)
            .unwrap()
            .starts_with("f_hz,mag_db,phase_deg,coherence\n")
    );
    let (code, _, err) = export(&csv, true);
    assert_eq!(code, 0, "{err}");
    assert_eq!(fs::read(&csv).unwrap(), fs::read(&roomy_csv).unwrap());

    // report: a new --out on a disk with room for half of it leaves no folder at all.
    let rep = small.path("rep");
    let report = |force: bool| {
        let mut args = vec!["report", "--session", p(&session), "--out", p(&rep)];
        if force {
            args.push("--force");
        }
        run_bin(&args)
    };
    small.fill_leaving(report_size / 2);
    let (code, _, err) = report(false);
    full_disk(code, &err, "no partial folder was left");
    assert_eq!(small.names(), ["frf.csv", "s1.csv"]);
    small.unfill();
    let (code, _, err) = report(false);
    assert_eq!(code, 0, "{err}");
    assert_eq!(tree(&rep), tree(&roomy));
    // --force on a full disk: report.md and fig/ stay as they were, a file of the user's too.
    fs::write(rep.join("notes.txt"), "mine").unwrap();
    let before = tree(&rep);
    for leave in [0, report_size / 4, report_size * 3 / 4] {
        small.fill_leaving(leave);
        let (code, _, err) = report(true);
        full_disk(code, &err, "the previous folder is unchanged");
        assert_eq!(tree(&rep), before, "left {leave} bytes");
        assert_eq!(small.names(), ["frf.csv", "rep", "s1.csv"]);
        small.unfill();
    }
    let (code, _, err) = report(true);
    assert_eq!(code, 0, "{err}");
    assert_eq!(tree(&rep), before);
    assert_eq!(small.names(), ["frf.csv", "rep", "s1.csv"]);

    // The console's exports: a span's CSV, a plot's PNG and SVG, the notes.
    let r = gimbal_bench::review::load(&session).unwrap();
    let (t0, t1) = r.span().unwrap();
    let span = small.path("span.csv");
    let fig = gimbal_bench::review::figure::PlotFigure {
        title: "traverse speed".into(),
        x_label: "device time (s)".into(),
        y_label: "rad/s".into(),
        x_range: Some((t0, t1)),
        series: vec![gimbal_bench::review::figure::Series {
            name: "traverse.gyro_rate".into(),
            points: r.decimated(
                gimbal_bench::link::SignalId::axis(
                    Axis::Traverse,
                    gimbal_bench::link::AxisSignal::GyroRate,
                )
                .0,
                t0,
                t1,
                800,
            ),
        }],
    };
    let png = small.path("plot.png");
    let svg = small.path("plot.svg");
    let notes = Annotations {
        notes: "first".into(),
        tags: vec!["kept".into()],
    };
    save_annotations(&session, &notes).unwrap();
    let names = small.names();
    small.fill_leaving(0);
    let e = gimbal_bench::review::export::export_span_csv(&r, t0, t1, &span).unwrap_err();
    assert!(format!("{e:#}").contains("No space left"), "{e:#}");
    let e = fig.write_png(&png).unwrap_err();
    assert!(
        format!("{e:#}").contains("no partial file was left"),
        "{e:#}"
    );
    let e = fig.write_svg(&svg).unwrap_err();
    assert!(format!("{e:#}").contains("No space left"), "{e:#}");
    assert_eq!(small.names(), names);
    small.unfill();
    let rows = gimbal_bench::review::export::export_span_csv(&r, t0, t1, &span).unwrap();
    assert!(rows > 1000);
    fig.write_png(&png).unwrap();
    assert_eq!(&fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    fig.write_svg(&svg).unwrap();
    assert_eq!(load_annotations(&session).unwrap(), notes);
}

#[test]
fn annotations_on_a_full_disk_keep_the_old_notes() {
    let small = SmallFs::mount(1 << 20);
    let session = small.path("s1");
    let (c, _server) = sim_client(3);
    record(&c, &session, None, Some(Duration::from_millis(300)))
        .wait()
        .unwrap();
    let first = Annotations {
        notes: "first".into(),
        tags: vec!["kept".into()],
    };
    save_annotations(&session, &first).unwrap();
    let before = tree(&session);
    small.fill_leaving(0);
    let second = Annotations {
        notes: "x".repeat(20_000),
        tags: vec![],
    };
    let e = save_annotations(&session, &second).unwrap_err().to_string();
    assert!(
        e.contains("No space left") && e.contains("the previous file is unchanged"),
        "{e}"
    );
    assert_eq!(tree(&session), before, "no temporary in the session folder");
    small.unfill();
    save_annotations(&session, &second).unwrap();
    assert_eq!(load_annotations(&session).unwrap(), second);
}

#[test]
fn record_on_a_full_disk_prints_its_summary_and_keeps_what_it_wrote() {
    let small = SmallFs::mount(1 << 20);
    let session = small.path("s1");
    // About a second of recording (the default channel is ~60 KB/s) fits.
    small.fill_leaving(64 << 10);
    let (code, out, err) = run_bin(&["record", "--sim", "--duration", "10", "--out", p(&session)]);
    assert_eq!(code, 1, "{out}{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("No space left on device") && err.contains("the session up to then is in"),
        "{err}"
    );
    assert_eq!(out.trim().lines().count(), 1, "{out}");
    let line: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let frames = line["frames"].as_u64().unwrap();
    assert!(frames > 100, "{line}");
    let reason = line["stop_reason"].as_str().unwrap();
    assert!(
        reason.starts_with("error: ") && reason.contains("No space left on device"),
        "{line}"
    );
    assert!(line["duration_s"].as_f64().unwrap() < 9.0, "{line}");
    assert_eq!(line["path"], p(&session));
    // No temporary is left beside the recording's files, and what was written reads back.
    let names: Vec<String> = fs::read_dir(&session)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.starts_with('.')), "{names:?}");
    small.unfill();
    let (code, out, err) = run_bin(&["export", "--session", p(&session), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let decoded = v["decoded"]["telemetry"].as_u64().unwrap();
    assert!(decoded > 100 && decoded <= frames, "{decoded} of {frames}");
}

#[test]
fn the_report_writer_is_all_or_nothing_wherever_the_disk_fills() {
    let fig = |k: usize| {
        let points = (0..2000)
            .map(|i| (i as f64 * 1e-3, ((i * (k + 1)) as f64 * 1e-2).sin()))
            .collect();
        (
            format!("f{k}"),
            Figure::single(
                &format!("figure {k}"),
                AxisSpec::linear("t (s)"),
                AxisSpec::linear("y"),
                vec![Series::new("y", points, Style::Line, k)],
            ),
        )
    };
    let figs: Vec<(String, Figure)> = (0..6).map(fig).collect();
    let tmp = tempfile::tempdir().unwrap();
    let roomy = tmp.path().join("r");
    gimbal_bench::report::write(&roomy, false, "# one\n", &figs).unwrap();
    let size = tree_bytes(&tree(&roomy));
    let small = SmallFs::mount(3 * size + (256 << 10));
    let out = small.path("r");
    // A new report: nothing at all wherever it stops.
    for k in 0..4 {
        small.fill_leaving(size * k / 4);
        let e = gimbal_bench::report::write(&out, false, "# one\n", &figs).unwrap_err();
        assert!(
            format!("{e:#}").contains("no partial folder was left"),
            "{e:#}"
        );
        assert!(small.names().is_empty(), "{k}: {:?}", small.names());
        small.unfill();
    }
    gimbal_bench::report::write(&out, false, "# one\n", &figs).unwrap();
    assert_eq!(tree(&out), tree(&roomy));
    // Replacing it: the old report.md and fig/ whole wherever it stops.
    let before = tree(&out);
    for k in 0..4 {
        small.fill_leaving(size * k / 4);
        let e = gimbal_bench::report::write(&out, true, "# two\n", &figs[1..]).unwrap_err();
        assert!(format!("{e:#}").contains("No space left"), "{e:#}");
        assert_eq!(tree(&out), before, "{k}");
        assert_eq!(small.names(), ["r"]);
        small.unfill();
    }
    gimbal_bench::report::write(&out, true, "# two\n", &figs[1..]).unwrap();
    let after = tree(&out);
    assert_eq!(after["report.md"], b"# two\n");
    assert!(!after.contains_key("fig/f0.svg"), "fig/ is replaced whole");
    assert!(after.contains_key("fig/f5.png"));
    assert_eq!(small.names(), ["r"]);
}
