//! `gimbal-bench sweep`: runs the stepped-sine sweep — or, with `excitation=multisine`, the
//! periodic multisine (`StartMultisine`) — on a device (a serial port, or the built-in
//! simulator served in-process at real time as the console does) through the client API,
//! records the whole session while it runs, shows the progress on stderr, and prints the FRF
//! (torque command → gyro rate) read back from the recorded session
//! ([`crate::session::sweeps`], which reads both kinds).
//!
//! Every argument is checked before anything is opened or created (`--sweep` by the parser
//! `sim` uses); the plan's peak is checked again against the device's torque or speed limit,
//! and a multisine against the device's capabilities, before the session folder is created, so
//! nothing invalid reaches a device. Ctrl-C (SIGINT, or SIGTERM) and a lost device abort the
//! excitation (AbortSweep stops either kind), stop the axis (demand 0, mode off), close the
//! session cleanly and exit non-zero.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use clap::Args as ClapArgs;
use crossbeam_channel::RecvTimeoutError;
use serde_json::json;

use super::frf::Measured;
use super::record::{on_interrupt, open_source};
use super::sim::SweepRequest;
use crate::error::Error;
use crate::excitation::{
    DeviceFacts, PreflightError, SampleZero, amplitude_limit, check_plan, preflight,
};
use crate::link::channel::check_baud;
use crate::link::{
    Axis, AxisSignal, ChannelConfig, Client, Command, DEFAULT_BAUD, Event, GlobalSignal, Mode,
    ParamId, SignalId, SweepLoop, SweepSpec, frame_budget,
};
use crate::session::sweeps::{
    RecordedSchedule, SweepExcitation, find_sweeps, loop_name, plan_note,
};
use crate::session::{Recorder, RecorderOptions, SessionReader};
use crate::sim::generator::SweepLoop as SimSweepLoop;
use crate::source::{SourceChoice, simulated_gimbal};

/// Arguments of `sweep`.
#[derive(Debug, ClapArgs)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["port", "sim"])))]
pub struct Args {
    /// Serial port of the servo unit (or the path `device --pty` printed).
    #[arg(long)]
    pub port: Option<String>,
    /// Line rate of the port, 8N1.
    #[arg(long, default_value_t = DEFAULT_BAUD)]
    pub baud: u32,
    /// Sweep the built-in simulator (served in-process at real time, as the console does).
    #[arg(long)]
    pub sim: bool,
    /// With --sim: the swept axis's model file (JSON, docs/model-schema.md).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// With --sim: noise seed of the simulator (default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Axis to sweep: traverse or elevation.
    #[arg(long)]
    pub axis: String,
    /// start=HZ,end=HZ,step=HZ,cycles=N,amplitude=A[,settle=N][,loop=torque|speed]; excitation=multisine[,periods=P][,transient=T] for a multisine on the same grid and peak (unnamed keys: the axis's thesis plan).
    #[arg(long)]
    pub sweep: Option<String>,
    /// New session folder, e.g. sessions/sweep-01 (must not exist).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Without a telemetry frame for this long the device counts as lost.
const SILENCE: Duration = Duration::from_millis(500);

/// After the device reports the sweep's end, wait at most this long for its last frame.
const LAST_FRAME_WAIT: Duration = Duration::from_millis(500);

/// The test channel: the speed loop of both axes (as `record`) and the sweep frequency, or,
/// on a line too slow for that, the swept axis's signals the FRF needs.
fn sweep_channel(axis: Axis, baud: u32) -> Result<ChannelConfig> {
    let sweep_hz = SignalId::global(GlobalSignal::SweepFrequency);
    let mut full: Vec<SignalId> = Vec::new();
    for a in Axis::ALL {
        for s in [
            AxisSignal::SpeedDemand,
            AxisSignal::GyroRate,
            AxisSignal::SpeedError,
            AxisSignal::TorqueCommand,
            AxisSignal::EncoderPosition,
            AxisSignal::Saturation,
            AxisSignal::Mode,
        ] {
            full.push(SignalId::axis(a, s));
        }
    }
    full.push(sweep_hz);
    let minimal = [
        SignalId::axis(axis, AxisSignal::TorqueCommand),
        SignalId::axis(axis, AxisSignal::GyroRate),
        sweep_hz,
    ];
    let mut last_err = String::new();
    for ids in [&full[..], &minimal[..]] {
        let config = ChannelConfig::new(1, ids).map_err(|e| anyhow!("test channel: {e}"))?;
        match frame_budget(&config, baud).check(&config) {
            Ok(_) => return Ok(config),
            Err(e) => last_err = e,
        }
    }
    bail!(
        "invalid --baud = {baud}: the sweep needs {axis}.torque_command, {axis}.gyro_rate and \
         sweep_frequency at 1 kHz, which does not fit the line ({last_err}); allowed a faster \
         line, e.g. the servo unit's 921600"
    )
}

/// What ended the monitoring of a running sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Ending {
    /// The device reported the end (completed or not).
    Done {
        completed: bool,
    },
    Interrupted,
    Lost(&'static str),
}

/// Runs `sweep`.
pub fn run(args: Args) -> Result<()> {
    // Everything that can be checked without a device, before anything is opened or created.
    let axis: Axis = args
        .axis
        .parse()
        .map_err(|e: Error| anyhow!("invalid --axis: {e}"))?;
    let (request, sim_loop) = super::sim::parse_sweep(axis, args.sweep.as_deref())?;
    let excitation = match request {
        SweepRequest::Stepped(plan) => SweepExcitation::Stepped(plan),
        SweepRequest::Multisine(plan) => SweepExcitation::Multisine(plan),
    };
    let sweep_loop = match sim_loop {
        SimSweepLoop::OpenTorque => SweepLoop::OpenTorque,
        SimSweepLoop::ClosedSpeed => SweepLoop::ClosedSpeed,
    };
    let schedule = check_plan(&excitation).map_err(|e| preflight_error(e, ""))?;
    check_baud(args.baud).map_err(|e| anyhow!("invalid --baud: {e}"))?;
    let channel = sweep_channel(axis, args.baud)?;
    if !args.sim {
        if args.model.is_some() {
            bail!(
                "invalid --model with --port: allowed only with --sim (a device has its own plant)"
            );
        }
        if args.seed.is_some() {
            bail!("invalid --seed with --port: allowed only with --sim");
        }
    }
    let model = match (&args.model, args.sim) {
        (Some(path), true) => Some(super::sim::load_model(Some(path), axis)?),
        _ => None,
    };
    if args.out.exists() {
        bail!(
            "invalid --out = {}: the session folder exists already (nothing was overwritten); \
             allowed a new folder",
            args.out.display()
        );
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    on_interrupt(interrupted.clone());

    // Connect: the simulator exactly as the console's default backend serves it (in-process,
    // real time), or the port.
    let (choice, source) = if args.sim {
        let mut models = [None, None];
        models[axis as usize] = model;
        let device =
            simulated_gimbal(args.seed.unwrap_or(1), models).map_err(|e| anyhow!("--sim: {e}"))?;
        (
            SourceChoice::Simulator(Box::new(device)),
            "the simulator".to_string(),
        )
    } else {
        let port = args.port.clone().unwrap_or_default();
        (SourceChoice::Serial { port: port.clone() }, port)
    };
    let opened = open_source(choice, args.baud)?;
    let run = Run {
        client: &opened.client,
        args: &args,
        source: &source,
        axis,
        excitation: &excitation,
        sweep_loop,
        schedule: &schedule,
        interrupted: &interrupted,
    };
    let result = run.sweep(&channel);
    // Leave the channel off: the next user of the port starts from a quiet line.
    let _ = opened.client.configure_channel(ChannelConfig::off());
    opened.close();
    result
}

/// A preflight refusal in the words of `sweep`'s options; `source` names the device.
fn preflight_error(e: PreflightError, source: &str) -> anyhow::Error {
    match e {
        PreflightError::Plan(e) => anyhow!("invalid --sweep: {e}"),
        PreflightError::Cycles(n) => anyhow!(
            "invalid --sweep cycles={n}: allowed at most {} (the StartSweep command carries a \
             u16)",
            u16::MAX
        ),
        PreflightError::NoSweeps => anyhow!(
            "the device on {source} does not offer frequency sweeps (its hello lacks the sweep capability)"
        ),
        PreflightError::NoMultisine => anyhow!(
            "invalid --sweep excitation=multisine: the device on {source} does not offer the \
             multisine (its hello lacks capability bit 7); allowed excitation=stepped"
        ),
        PreflightError::Amplitude {
            axis,
            amplitude,
            limit,
            quantity,
            unit,
            what,
        } => anyhow!(
            "invalid --sweep amplitude={amplitude}: allowed at most the device's \
             {axis}.{quantity}_limit = {limit} {unit} (the {what} would saturate)"
        ),
    }
}

/// One sweep on a connected device: what it runs, where, and the flag that interrupts it.
struct Run<'a> {
    client: &'a Client,
    args: &'a Args,
    source: &'a str,
    axis: Axis,
    excitation: &'a SweepExcitation,
    sweep_loop: SweepLoop,
    schedule: &'a RecordedSchedule,
    interrupted: &'a AtomicBool,
}

/// What the monitoring saw: how it ended, and the last sample reached.
struct Followed {
    ending: Ending,
    last_k: Option<u64>,
}

impl Run<'_> {
    /// Checks the plan against the device, records, sweeps, stops the axis, reports.
    fn sweep(&self, channel: &ChannelConfig) -> Result<()> {
        self.preflight()?;
        let recorder = Recorder::start(
            self.client,
            RecorderOptions {
                dir: self.args.out.clone(),
                channel: Some(*channel),
                duration: None,
            },
        )
        .map_err(|e| anyhow!("recording --out {}: {e:#}", self.args.out.display()))?;
        self.announce(&recorder)?;
        let out = self.args.out.display().to_string();
        if self.interrupted.load(Ordering::Relaxed) {
            let _ = recorder.stop();
            bail!(
                "interrupted before the sweep started (nothing was sent to the axis); the session is in {out}"
            );
        }
        // Subscribed before the start, so that no frame of the excitation is missed.
        let telemetry = self.client.telemetry();
        let events = self.client.events();
        if let Err(e) = self.start() {
            let _ = recorder.stop();
            bail!(
                "the device refused the {}: {e} (the session with the refusal is in {out})",
                self.excitation.name_in_words()
            );
        }
        let followed = self.follow(&telemetry, &events, &recorder);
        let stop_errors = self.stop_axis(followed.ending);
        // Let the frames that show the axis stopped reach the recording.
        let lost = matches!(followed.ending, Ending::Lost(_));
        std::thread::sleep(Duration::from_millis(if lost { 0 } else { 50 }));
        let manifest = recorder.stop()?;
        self.report(
            &followed,
            &stop_errors,
            manifest.summary.unwrap_or_default(),
        )
    }

    /// The shared preflight ([`preflight`]) with what the device says of itself: its hello's
    /// capabilities and the axis's torque (or speed) limit.
    fn preflight(&self) -> Result<()> {
        let mut facts = DeviceFacts {
            capabilities: self.client.hello().capabilities,
            limit: None,
        };
        let check = |facts: &DeviceFacts| {
            preflight(self.axis, self.excitation, self.sweep_loop, facts)
                .map(|_| ())
                .map_err(|e| preflight_error(e, self.source))
        };
        // The capabilities first: a device without sweeps is not asked for its limit.
        check(&facts)?;
        let (param, quantity, _) = amplitude_limit(self.sweep_loop);
        let axis = self.axis;
        facts.limit = Some(
            self.client
                .get_param(ParamId::axis(axis, param))
                .map_err(|e| anyhow!("reading {axis}.{quantity}_limit from the device: {e}"))?,
        );
        check(&facts)
    }

    /// The plan note (a stepped sine's settling allowance) and the line on stderr.
    fn announce(&self, recorder: &Recorder) -> Result<()> {
        let (axis, source, schedule) = (self.axis, self.source, self.schedule);
        let out = self.args.out.display().to_string();
        let n_freq = schedule.points();
        let unit_of_loop = amplitude_limit(self.sweep_loop).2;
        let loop_ = loop_name(self.sweep_loop);
        match (self.excitation, schedule) {
            (SweepExcitation::Stepped(plan), _) => {
                recorder.note(&plan_note(axis, plan, self.sweep_loop));
                eprintln!(
                    "sweep: {axis}, loop {loop_}, {}–{} Hz in {} Hz steps ({n_freq} frequencies), \
                     {} cycles, {} {unit_of_loop}: {} on {source}; recording to {out}",
                    plan.start_hz,
                    plan.end_hz,
                    plan.step_hz,
                    plan.cycles,
                    plan.amplitude,
                    clock(schedule.duration_s()),
                );
            }
            // No plan note: `StartMultisine` carries all six numbers of the plan, periods and
            // transient periods included, and the command log keeps them.
            (SweepExcitation::Multisine(plan), RecordedSchedule::Multisine(ms)) => eprintln!(
                "sweep: {axis}, loop {loop_}, multisine {}–{} Hz in {} Hz lines ({n_freq} lines, \
                 crest factor {:.2}), {} transient + {} analysed periods of {} s, peak {} \
                 {unit_of_loop}: {} on {source}; recording to {out}",
                plan.start_hz,
                plan.end_hz,
                plan.step_hz,
                ms.crest_factor(),
                plan.transient_periods,
                plan.periods,
                ms.period_s(),
                plan.amplitude,
                clock(schedule.duration_s()),
            ),
            (SweepExcitation::Multisine(_), RecordedSchedule::Stepped(_)) => {
                bail!("internal: a multisine with a stepped schedule")
            }
        }
        Ok(())
    }

    /// Sends the start command (acknowledged when it returns).
    fn start(&self) -> Result<(), crate::link::LinkError> {
        let axis = self.axis;
        match self.excitation {
            SweepExcitation::Stepped(plan) => self
                .client
                .call(Command::StartSweep(SweepSpec {
                    axis,
                    start_hz: plan.start_hz,
                    end_hz: plan.end_hz,
                    step_hz: plan.step_hz,
                    // The preflight checked that the cycles fit.
                    cycles: plan.cycles.min(u16::MAX as u32) as u16,
                    amplitude: plan.amplitude,
                    loop_kind: self.sweep_loop,
                }))
                .map(|_| ()),
            SweepExcitation::Multisine(plan) => self
                .client
                .start_multisine(axis, plan, self.sweep_loop)
                .map(|_| ()),
        }
    }

    /// Follows the excitation in the telemetry from its sample 0 ([`SampleZero`]) until the
    /// device reports its end, the user interrupts, or the device or the recording is lost;
    /// shows the progress meanwhile.
    fn follow(
        &self,
        telemetry: &crossbeam_channel::Receiver<crate::link::TelemetrySample>,
        events: &crossbeam_channel::Receiver<Event>,
        recorder: &Recorder,
    ) -> Followed {
        let (axis, client) = (self.axis, self.client);
        let mut progress = Progress::of(self.schedule, std::io::stderr().is_terminal());
        let total = self.schedule.total_samples();
        let mut zero = SampleZero::new(axis);
        let mut last_k: Option<u64> = None;
        let mut last_frame = Instant::now();
        let mut ended_at: Option<Instant> = None;
        let mut reported: Option<Ending> = None;
        let started = Instant::now();
        let ending = loop {
            match telemetry.recv_timeout(Duration::from_millis(20)) {
                Ok(first) => {
                    for s in std::iter::once(first).chain(telemetry.try_iter()) {
                        last_frame = Instant::now();
                        zero.is_sample_zero(s.time_us, s.status);
                        if let Some(t0) = zero.time_us() {
                            let k = s.time_us.saturating_sub(t0) / 1000;
                            last_k = Some(k);
                            if !SampleZero::shows_running(axis, s.status) && reported.is_none() {
                                // The last sample's frame shows the sweep already off the axis.
                                reported = Some(Ending::Done {
                                    completed: k + 1 >= total,
                                });
                            }
                        }
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break Ending::Lost("the link closed"),
            }
            for e in events.try_iter() {
                if let Event::SweepDone { axis: a, completed } = e
                    && a == axis
                {
                    reported = Some(Ending::Done { completed });
                }
            }
            if let Some(k) = last_k {
                progress.show(k);
            }
            if self.interrupted.load(Ordering::Relaxed) {
                break Ending::Interrupted;
            }
            if !client.is_connected() {
                break Ending::Lost("the link went silent");
            }
            if last_frame.elapsed() > SILENCE {
                break Ending::Lost("telemetry stopped");
            }
            if !recorder.is_running() {
                break Ending::Lost("the recording stopped");
            }
            if zero.time_us().is_none() && started.elapsed() > Duration::from_secs(2) {
                break Ending::Lost(
                    "no telemetry frame showed the sweep running within 2 s of its ACK",
                );
            }
            if let Some(e) = reported {
                // The device announces the end before it sends the last frame: wait for it.
                let at = *ended_at.get_or_insert_with(Instant::now);
                if last_k.is_some_and(|k| k + 1 >= total) || at.elapsed() > LAST_FRAME_WAIT {
                    break e;
                }
            }
        };
        progress.finish();
        Followed { ending, last_k }
    }

    /// Stops the axis: abort (if still running), demand 0, mode off — also after a completed
    /// sweep, which leaves the axis in torque (or speed) mode. Gives what failed.
    fn stop_axis(&self, ending: Ending) -> Vec<String> {
        let (axis, client) = (self.axis, self.client);
        let lost = matches!(ending, Ending::Lost(_));
        let mut stop_errors = Vec::new();
        let mut stop = |cmd: Command| {
            let r = if lost {
                client.submit(cmd).wait(Duration::from_millis(300))
            } else {
                client.call(cmd)
            };
            if let Err(e) = r {
                stop_errors.push(format!("{cmd:?}: {e}"));
            }
        };
        if !matches!(ending, Ending::Done { .. }) {
            stop(Command::AbortSweep { axis });
        }
        stop(Command::SetDemand { axis, value: 0.0 });
        stop(Command::SetMode {
            axis,
            mode: Mode::Off,
        });
        stop_errors
    }

    /// The FRF read back from what was recorded (the same path as `gimbal-bench frf`),
    /// printed; an error unless the excitation completed and every point was measured.
    fn report(
        &self,
        followed: &Followed,
        stop_errors: &[String],
        summary: crate::session::manifest::Summary,
    ) -> Result<()> {
        let (axis, schedule, args) = (self.axis, self.schedule, self.args);
        let out = args.out.display().to_string();
        let n_freq = schedule.points();
        let reader = SessionReader::open(&args.out)?;
        let found = find_sweeps(&reader, None)?;
        let sweep = found
            .sweeps
            .into_iter()
            .next_back()
            .ok_or_else(|| anyhow!("the session {out} holds no sweep"))?;
        let measured = Measured::of(sweep)?;
        let mut stdout = std::io::stdout().lock();
        if args.json {
            let mut v = measured.json();
            v["session"] = json!(out);
            v["frames"] = json!(summary.frames);
            v["lost"] = json!(summary.lost);
            v["crc_errors"] = json!(summary.crc_errors);
            v["duration_s"] = json!(summary.duration_s);
            writeln!(stdout, "{v}")?;
        } else {
            measured.table(
                &mut stdout,
                &format!("--json, or gimbal-bench frf --session {out} --csv FILE,"),
            )?;
            writeln!(
                stdout,
                "session {out}: {} frames, {} lost, {} CRC errors, {:.1} s",
                summary.frames, summary.lost, summary.crc_errors, summary.duration_s
            )?;
        }
        drop(stdout);
        let where_ = match (followed.last_k, schedule) {
            (None, _) => "before it started".to_string(),
            (Some(k), RecordedSchedule::Stepped(sch)) => match sch.step_at_sample(k) {
                Some(s) => format!("at {} Hz (frequency {} of {n_freq})", s.f_hz, s.index + 1),
                None => "before it started".to_string(),
            },
            (Some(k), RecordedSchedule::Multisine(_)) => {
                format!("at the multisine's {}", schedule.position(k))
            }
        };
        let stopped = if stop_errors.is_empty() {
            format!("the sweep was aborted and the {axis} axis set to demand 0, mode off")
        } else {
            format!(
                "stopping the {axis} axis failed ({}); the device's watchdog sets torque 0 and \
                 every axis off after 250 ms without the host",
                stop_errors.join("; ")
            )
        };
        let measured_part = format!(
            "{} of {n_freq} frequencies measured; the session is in {out}",
            measured.frf.len()
        );
        let what = self.excitation.name_in_words();
        match followed.ending {
            Ending::Done { completed: true } if measured.frf.len() == n_freq => {
                if !stop_errors.is_empty() {
                    eprintln!(
                        "warning: switching the {axis} axis off failed: {}",
                        stop_errors.join("; ")
                    );
                }
                Ok(())
            }
            Ending::Done { .. } => bail!(
                "the device ended the {what} early {where_} ({}); {measured_part}",
                measured
                    .sweep
                    .reason
                    .as_deref()
                    .unwrap_or("not all frequencies were recorded")
            ),
            Ending::Interrupted => bail!("interrupted {where_}: {stopped}; {measured_part}"),
            Ending::Lost(why) => {
                bail!("the device was lost {where_} ({why}): {stopped}; {measured_part}")
            }
        }
    }
}

/// What a progress display says about a sample: (in the bar, in a line).
type Label<'a> = Box<dyn Fn(u64) -> Option<(String, String)> + 'a>;

/// Progress on stderr over `total` samples at `ts` (s): a bar redrawn in place on a terminal,
/// else a line per 10 %, each naming where the excitation is through `label`.
struct Progress<'a> {
    total: u64,
    ts: f64,
    label: Label<'a>,
    tty: bool,
    last_draw: Option<Instant>,
    decile: u64,
    drawn: bool,
}

impl<'a> Progress<'a> {
    fn new(total: u64, ts: f64, label: Label<'a>, tty: bool) -> Self {
        Progress {
            total,
            ts,
            label,
            tty,
            last_draw: None,
            decile: 0,
            drawn: false,
        }
    }

    /// The progress of a schedule: a stepped sine's frequency, a multisine's period.
    fn of(schedule: &'a RecordedSchedule, tty: bool) -> Self {
        let label: Label<'a> = match schedule {
            RecordedSchedule::Stepped(s) => Box::new(move |k| {
                let step = s.step_at_sample(k)?;
                let n = s.steps().len();
                Some((
                    format!("{:7.2} Hz  {}/{n}", step.f_hz, step.index + 1),
                    format!("{} Hz (frequency {} of {n})", step.f_hz, step.index + 1),
                ))
            }),
            RecordedSchedule::Multisine(s) => Box::new(move |k| {
                let p = s.period_at_sample(k)? + 1;
                let n = s.total_periods();
                Some((
                    format!("period {p}/{n}"),
                    format!("multisine period {p} of {n}"),
                ))
            }),
        };
        let ts = match schedule {
            RecordedSchedule::Stepped(s) => s.sample_period(),
            RecordedSchedule::Multisine(s) => s.sample_period(),
        };
        Self::new(schedule.total_samples(), ts, label, tty)
    }

    fn show(&mut self, k: u64) {
        let total = self.total.max(1);
        let done = (k + 1).min(total);
        let Some((in_bar, in_line)) = (self.label)(done - 1) else {
            return;
        };
        let left = clock((total - done) as f64 * self.ts);
        let pct = done * 100 / total;
        if self.tty {
            if self
                .last_draw
                .is_some_and(|t| t.elapsed() < Duration::from_millis(100))
                && done < total
            {
                return;
            }
            self.last_draw = Some(Instant::now());
            const WIDTH: u64 = 30;
            let filled = (done * WIDTH / total) as usize;
            let bar = format!(
                "{}{}",
                "#".repeat(filled),
                "-".repeat(WIDTH as usize - filled)
            );
            eprint!("\r\x1b[K[{bar}] {pct:3}%  {in_bar}  {left} left");
            let _ = std::io::stderr().flush();
            self.drawn = true;
        } else {
            let decile = done * 10 / total;
            if decile > self.decile {
                self.decile = decile;
                eprintln!("sweep: {:3}% done, {in_line}, {left} left", decile * 10);
            }
        }
    }

    fn finish(&mut self) {
        if self.tty && self.drawn {
            eprintln!();
        }
    }
}

/// Seconds as `42.0 s`, `6:09` or `1:02:03`.
fn clock(s: f64) -> String {
    if s < 60.0 {
        return format!("{s:.1} s");
    }
    let t = s.round() as u64;
    if t < 3600 {
        format!("{}:{:02}", t / 60, t % 60)
    } else {
        format!("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60)
    }
}
