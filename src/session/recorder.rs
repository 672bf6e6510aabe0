//! The recorder: on its own thread, stores every byte a connected [`Client`] receives,
//! exactly as received, in a session folder, with the command log, and stops on request,
//! after a set duration, or when the device is lost.
//!
//! Start-up order matters for replay: the link unpacks telemetry only after the layout was
//! announced (Config ACK or ChannelConfig event). The recorder therefore taps the client
//! first, then asks for all parameters and (re)configures the test channel, so the Config
//! ACK — the layout — is inside the recording before the first telemetry frame it governs.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use crossbeam_channel::{Receiver, Sender, select, unbounded};

use crate::link::{ChannelConfig, Client, CommandRecord};
use crate::session::describe::{
    catalogue_json, channel_json, command_json, hello_json, outcome_json, params_json,
};
use crate::session::manifest::{CommandLogEntry, Manifest, Summary};
use crate::session::stream::{StreamDecoder, StreamStats};
use crate::session::writer::SessionWriter;

/// The recorder loop wakes at least this often, so `SessionWriter::tick` keeps the
/// recording on disk within its 100 ms bound even when nothing arrives.
pub const TICK: Duration = Duration::from_millis(10);

/// What to record.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// The new session folder (must not exist; its parent is created if needed).
    pub dir: PathBuf,
    /// Test channel to configure at the start; `None` re-applies the one in force (so its
    /// layout is in the recording).
    pub channel: Option<ChannelConfig>,
    /// Stop by itself this long after the channel was configured.
    pub duration: Option<Duration>,
}

/// A recording's progress.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecorderStatus {
    pub running: bool,
    /// Decoded from the bytes recorded so far.
    pub stream: StreamStats,
    /// Commands logged.
    pub commands: u64,
    /// Host time since the session's start, s.
    pub host_time_s: f64,
    /// Why it stopped, once stopped.
    pub stop_reason: Option<String>,
    /// The totals at the close, once stopped: known even when they could not be written into
    /// the manifest (a full disk).
    pub summary: Option<Summary>,
}

enum Control {
    Started {
        params: serde_json::Value,
        channel: serde_json::Value,
        deadline: Option<Instant>,
    },
    Note(String),
    Stop(&'static str),
}

/// A running recording. Dropping it stops and closes the session cleanly.
pub struct Recorder {
    dir: PathBuf,
    control: Sender<Control>,
    status: Arc<Mutex<RecorderStatus>>,
    thread: Option<JoinHandle<Result<Manifest>>>,
}

impl Recorder {
    /// Creates the session folder and starts recording what `client` receives; then reads all
    /// parameters and configures the test channel through the same client (both logged).
    /// Fails without touching the device if the folder exists or cannot be created.
    pub fn start(client: &Client, options: RecorderOptions) -> Result<Recorder> {
        if client.is_passive() {
            bail!("cannot record a replay: the client is passive");
        }
        let name = options
            .dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "session".into());
        let manifest = Manifest::new(
            &name,
            hello_json(&client.hello()),
            catalogue_json(),
            serde_json::Value::Null,
        );
        let mut writer = SessionWriter::create(&options.dir, manifest)?;
        let raw = client.raw_tap();
        let commands = client.command_tap();
        // Read after tapping: any telemetry in the recording before the recorder's own Config
        // ACK follows this layout or one announced later in the stream.
        let (id0, layout0) = client.channel_config();
        if !layout0.is_off() {
            writer.update_manifest(|m| m.layout_at_start = channel_json(id0, &layout0))?;
        }
        let (control, control_rx) = unbounded();
        let status = Arc::new(Mutex::new(RecorderStatus {
            running: true,
            ..Default::default()
        }));
        let writer_layouts = writer.manifest().known_layouts();
        let worker = Worker {
            writer,
            raw,
            commands,
            control: control_rx,
            client: client.clone(),
            status: status.clone(),
            decoder: StreamDecoder::with_layouts(&writer_layouts),
            logged: 0,
        };
        let thread = std::thread::Builder::new()
            .name("session-recorder".into())
            .spawn(move || worker.run())
            .context("cannot start the recorder thread")?;
        let mut rec = Recorder {
            dir: options.dir.clone(),
            control,
            status,
            thread: Some(thread),
        };
        match rec.configure(client, &options) {
            Ok(()) => Ok(rec),
            Err(e) => {
                // Keep what was recorded (never delete data), closed with the reason.
                let _ = rec.control.send(Control::Stop("failed to start"));
                let _ = rec.join();
                Err(e)
            }
        }
    }

    fn configure(&mut self, client: &Client, options: &RecorderOptions) -> Result<()> {
        let params = client
            .get_all_params()
            .map_err(|e| anyhow!("reading all parameters at the start: {e}"))?;
        let channel = options.channel.unwrap_or(client.channel_config().1);
        client
            .configure_channel(channel)
            .map_err(|e| anyhow!("configuring the test channel: {e}"))?;
        let (id, applied) = client.channel_config();
        let _ = self.control.send(Control::Started {
            params: params_json(&params),
            channel: channel_json(id, &applied),
            deadline: options.duration.map(|d| Instant::now() + d),
        });
        Ok(())
    }

    /// The session folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Progress now.
    pub fn status(&self) -> RecorderStatus {
        self.status
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// False once it stopped by itself (duration reached, device lost, write error).
    pub fn is_running(&self) -> bool {
        self.status().running
    }

    /// Adds a user note at the current host time.
    pub fn note(&self, text: &str) {
        let _ = self.control.send(Control::Note(text.to_string()));
    }

    /// Stops (if still running), closes the session cleanly and returns its manifest.
    pub fn stop(mut self) -> Result<Manifest> {
        let _ = self.control.send(Control::Stop("requested"));
        self.join()
    }

    /// Stops (if still running) and closes the session; returns the totals at the close with
    /// the outcome of the close. The totals are there even when the close failed (a full disk:
    /// the session keeps what was written, without its summary), so a caller can still report
    /// them; `None` only if the recorder thread panicked.
    pub fn stop_with_summary(mut self) -> (Option<Summary>, Result<Manifest>) {
        let _ = self.control.send(Control::Stop("requested"));
        let closed = self.join();
        (self.status().summary, closed)
    }

    /// Waits until the recording stops by itself, then returns the manifest.
    pub fn wait(mut self) -> Result<Manifest> {
        self.join()
    }

    fn join(&mut self) -> Result<Manifest> {
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| anyhow!("the recorder thread panicked"))?,
            None => bail!("the recording was already closed"),
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.control.send(Control::Stop("requested"));
            let _ = self.join();
        }
    }
}

struct Worker {
    writer: SessionWriter,
    raw: Receiver<Vec<u8>>,
    commands: Receiver<CommandRecord>,
    control: Receiver<Control>,
    client: Client,
    status: Arc<Mutex<RecorderStatus>>,
    decoder: StreamDecoder,
    logged: u64,
}

impl Worker {
    fn run(mut self) -> Result<Manifest> {
        let result = self.record();
        let reason = match &result {
            Ok(r) => r.to_string(),
            Err(e) => format!("error: {e:#}"),
        };
        let status = self.status.clone();
        let closed = self.close(&reason);
        {
            let mut st = status.lock().unwrap_or_else(|e| e.into_inner());
            st.running = false;
            st.stop_reason = Some(reason);
        }
        result.and(closed)
    }

    /// Records until a stop condition; returns its reason.
    fn record(&mut self) -> Result<&'static str> {
        let mut deadline: Option<Instant> = None;
        let mut started = false;
        loop {
            select! {
                recv(self.raw) -> m => if let Ok(bytes) = m { self.bytes(&bytes)? },
                recv(self.commands) -> m => if let Ok(rec) = m { self.command(rec)? },
                recv(self.control) -> m => match m {
                    Ok(Control::Started { params, channel, deadline: d }) => {
                        self.writer.update_manifest(|m| {
                            m.parameters_at_start = params;
                            m.test_channel = channel;
                        })?;
                        deadline = d;
                        started = true;
                    }
                    Ok(Control::Note(text)) => self.writer.note(&text)?,
                    Ok(Control::Stop(why)) => return Ok(why),
                    Err(_) => return Ok("requested"),
                },
                default(TICK) => {},
            }
            self.writer.tick()?;
            self.publish();
            if deadline.is_some_and(|d| Instant::now() >= d) {
                return Ok("duration");
            }
            // Lost only counts once started: a start-up failure is reported by `start`.
            if started && !self.client.is_connected() {
                return Ok("device lost");
            }
        }
    }

    fn bytes(&mut self, bytes: &[u8]) -> Result<()> {
        self.writer.append(bytes)?;
        self.decoder.feed(bytes, |_| {});
        Ok(())
    }

    fn command(&mut self, rec: CommandRecord) -> Result<()> {
        let entry = CommandLogEntry {
            host_time_us: self.writer.host_time_us(rec.sent_at),
            cmd_id: Some(rec.cmd_id),
            command: command_json(&rec.command),
            outcome: outcome_json(&rec.outcome),
            round_trip_us: Some(
                rec.finished_at
                    .saturating_duration_since(rec.sent_at)
                    .as_micros() as u64,
            ),
        };
        self.logged += 1;
        self.writer.log_command(entry)
    }

    fn publish(&self) {
        let mut st = self.status.lock().unwrap_or_else(|e| e.into_inner());
        st.stream = self.decoder.stats();
        st.commands = self.logged;
        st.host_time_s = self.writer.now_us() as f64 / 1e6;
    }

    /// Takes what is already queued, then closes with the summary. The summary is published
    /// first, and the close is tried even when taking the queue failed (a full disk): the
    /// first error is returned.
    fn close(mut self, reason: &str) -> Result<Manifest> {
        let drained = self.drain();
        self.publish();
        let s = self.decoder.stats();
        let summary = Summary {
            frames: s.telemetry + s.unknown_layout,
            lost: s.lost,
            crc_errors: s.crc_errors,
            duration_s: self.writer.now_us() as f64 / 1e6,
            bytes: self.writer.bytes(),
            messages: s.messages,
            framing_errors: s.framing_errors,
            unknown_layout: s.unknown_layout,
            leading_fragment: s.leading_fragment,
            stop_reason: reason.to_string(),
        };
        self.status
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .summary = Some(summary.clone());
        let closed = self.writer.close(summary);
        drained.and(closed)
    }

    /// Appends the bytes and commands already queued.
    fn drain(&mut self) -> Result<()> {
        while let Ok(b) = self.raw.try_recv() {
            self.writer.append(&b)?;
            self.decoder.feed(&b, |_| {});
        }
        while let Ok(c) = self.commands.try_recv() {
            self.command(c)?;
        }
        Ok(())
    }
}
